//! SIGINT, SIGTERM and SIGHUP: an interrupted command leaves nothing behind, and a command
//! that runs until stopped finishes its output.
//!
//! A watcher thread waits for the signals. By default, on one it calls
//! [`reckon_io::atomic::abandon_outputs`] (every temporary output file is removed and no output
//! is committed after that) and exits with the shell convention 128 + signal number: 130 for
//! SIGINT, 143 for SIGTERM, 129 for SIGHUP. Outputs already renamed into place by a commit
//! that finished before the signal stay: they are complete.
//!
//! A command whose normal end is being stopped (`record`, `play`, `node`: Ctrl-C, `timeout`,
//! `docker stop`, systemd, a dropped SSH session) asks for `stop_flag` instead: the first of
//! the three signals only sets that flag, the command leaves its loop, finishes and commits its
//! output as on any other end, and exits 0. A second signal abandons and exits as above.
//! SIGKILL cannot be caught: what it leaves is described in [`reckon_io::atomic`].

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;
use std::sync::atomic::{AtomicBool, Ordering};

/// Whether the running command asked to be stopped rather than abandoned (`stop_flag`).
static GRACEFUL: AtomicBool = AtomicBool::new(false);
/// Set by the first signal while [`GRACEFUL`].
static STOP: AtomicBool = AtomicBool::new(false);

/// The signal's name in messages.
fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "SIGHUP",
    }
}

/// What the watcher does on signal `sig`: true when it only asked the command to stop.
fn on_signal(sig: i32) -> bool {
    if GRACEFUL.load(Ordering::SeqCst) && !STOP.swap(true, Ordering::SeqCst) {
        eprintln!(
            "\nreckon: {}: stopping and finishing the output (send it again to abandon it)",
            name(sig)
        );
        return true;
    }
    false
}

/// Starts the watcher thread. Failing to install it is not fatal (the command then runs with
/// the default signal behaviour), so the error is only reported.
pub fn install() {
    let mut signals = match Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("reckon: warning: cannot watch for SIGINT/SIGTERM/SIGHUP: {e}");
            return;
        }
    };
    let spawned = std::thread::Builder::new()
        .name("reckon-signals".into())
        .spawn(move || {
            for sig in signals.forever() {
                if on_signal(sig) {
                    continue;
                }
                let removed = reckon_io::atomic::abandon_outputs();
                eprintln!(
                    "\nreckon: interrupted by {}; {removed} unfinished output file(s) removed, \
                     no output written",
                    name(sig)
                );
                std::process::exit(128 + sig);
            }
        });
    if let Err(e) = spawned {
        eprintln!("reckon: warning: cannot watch for SIGINT/SIGTERM/SIGHUP: {e}");
    }
}

/// Switches the watcher to stopping (see the module docs) and returns the flag the first
/// SIGINT, SIGTERM or SIGHUP sets; the caller checks it every iteration of its loop.
#[cfg(any(feature = "ros2", test))]
pub fn stop_flag() -> &'static AtomicBool {
    GRACEFUL.store(true, Ordering::SeqCst);
    &STOP
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn issue34_the_first_signal_only_stops_a_command_that_asked_the_second_abandons() {
        // not asked: every signal abandons
        assert!(!on_signal(SIGTERM));
        let stop = stop_flag();
        assert!(!stop.load(Ordering::SeqCst));
        assert!(on_signal(SIGHUP));
        assert!(stop.load(Ordering::SeqCst));
        assert!(!on_signal(SIGTERM));
        assert!(!on_signal(SIGINT));
    }
}
