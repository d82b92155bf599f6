//! SIGINT, SIGTERM and SIGHUP: an interrupted command leaves nothing behind.
//!
//! A watcher thread waits for the signals; on one it calls
//! [`reckon_io::atomic::abandon_outputs`] (every temporary output file is removed and no output
//! is committed after that) and exits with the shell convention 128 + signal number: 130 for
//! SIGINT, 143 for SIGTERM, 129 for SIGHUP. Outputs already renamed into place by a commit
//! that finished before the signal stay: they are complete.

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

/// Starts the watcher thread. Failing to install it is not fatal (the command then runs with
/// the default signal behaviour), so the error is only reported.
pub fn install() {
    let mut signals = match Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("reckon: warning: cannot watch for SIGINT/SIGTERM: {e}");
            return;
        }
    };
    let spawned = std::thread::Builder::new()
        .name("reckon-signals".into())
        .spawn(move || {
            if let Some(sig) = signals.forever().next() {
                let removed = reckon_io::atomic::abandon_outputs();
                let name = match sig {
                    SIGINT => "SIGINT",
                    SIGTERM => "SIGTERM",
                    _ => "SIGHUP",
                };
                eprintln!(
                    "\nreckon: interrupted by {name}; {removed} unfinished output file(s) removed, \
                     no output written"
                );
                std::process::exit(128 + sig);
            }
        });
    if let Err(e) = spawned {
        eprintln!("reckon: warning: cannot watch for SIGINT/SIGTERM: {e}");
    }
}
