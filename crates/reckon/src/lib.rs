//! `reckon`: dead reckoning for Ackermann-steered ground vehicles, as a library and a CLI.
//!
//! The engines every front end shares (the `reckon` binary, the Python package) are public:
//! [`replay`] drives any estimator over a recording, [`fusion`] runs a filter on simulated or
//! recorded data, [`study`] and [`study_recording`] the outage studies, [`advise`] the sensor
//! search, [`tune`] the noise tuning. The commands themselves (`cmd`, one module per
//! subcommand) parse flags, call an engine and print; [`run`] is the whole command line.
//!
//! Exit codes (DESIGN §3): 0 success, 1 user error (bad file, bad config, bad name),
//! 2 internal failure (a bug: an `Internal` error or a panic), 128 + N killed by signal
//! N after removing unfinished outputs (`signals`: 130 SIGINT, 143 SIGTERM).

#![warn(missing_docs)]

pub mod advise;
mod cmd;
pub mod estimate_file;
pub mod evaluate;
pub mod fuse;
pub mod fusion;
mod gnss;
pub mod gnss_feed;
mod limits;
mod outputs;
pub mod replay;
mod report;
pub mod setup;
mod signals;
mod spill;
mod stdout;
pub mod study;
pub mod study_options;
pub mod study_recording;
pub mod study_shard;
mod truth;
mod tum_behind;
pub mod tune;
pub mod twin_check;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Dead reckoning for Ackermann-steered ground vehicles: simulate sensors, fuse them with
/// robot_localization-compatible filters, and measure the drift against ground truth.
#[derive(Parser)]
#[command(name = "reckon", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Demo(cmd::demo::Args),
    Scenarios(cmd::scenarios::Args),
    Simulate(cmd::simulate::Args),
    Fuse(cmd::fuse::Args),
    Eval(cmd::eval::Args),
    Study(cmd::study::Args),
    Tune(cmd::tune::Args),
    Info(cmd::info::Args),
    Inspect(cmd::inspect::Args),
    Bench(cmd::bench::Args),
    Advise(cmd::advise::Args),
    Merge(cmd::merge::Args),
    Twin(cmd::twin::Args),
    #[cfg(feature = "ros2")]
    #[command(flatten)]
    Live(cmd::live::Command),
}

/// The error and its causes, each once (a cause already quoted by its parent is not repeated).
fn error_chain(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    msg
}

/// The live command a build without the `ros2` feature was asked for (`reckon node` there is
/// an unknown subcommand to clap), if that is what `e` is.
fn live_command(e: &clap::Error) -> Option<&'static str> {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if cfg!(feature = "ros2") || e.kind() != ErrorKind::InvalidSubcommand {
        return None;
    }
    match e.get(ContextKind::InvalidSubcommand) {
        Some(ContextValue::String(s)) => ["node", "play", "record"].into_iter().find(|n| n == s),
        _ => None,
    }
}

/// Runs the `reckon` command line on `args` (the program name first, as `std::env::args_os`
/// gives them) and returns the process exit code: 0 success, 1 user error, 2 internal failure.
///
/// It installs a panic hook and the signal handlers that remove unfinished outputs, so it is
/// meant to be the whole of a process (the `reckon` binary, the Python package's `reckon`
/// script), not a call inside a longer-lived program.
pub fn run<I, T>(args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    std::panic::set_hook(Box::new(|info| {
        // `reckon info x | head` closes stdout early: that is the reader's choice, not a bug.
        if info.to_string().contains("Broken pipe") {
            reckon_io::atomic::abandon_outputs();
            std::process::exit(0);
        }
        // no unfinished output is left behind (exit skips the temporaries' destructors)
        reckon_io::atomic::abandon_outputs();
        eprintln!("reckon: internal error (a bug, please report it): {info}");
        std::process::exit(2);
    }));
    signals::install();
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            if let Some(name) = live_command(&e) {
                eprintln!(
                    "reckon: error: `reckon {name}` is one of the live ROS 2 commands (node, play, \
                     record), which this build does not have: build reckon with the ros2 \
                     feature (cargo build --release -p reckon --features ros2)"
                );
                return ExitCode::from(1);
            }
            // --help and --version print and exit 0; usage errors are user errors (exit 1);
            // help that cannot be written (`--help > /dev/full`) is an error too.
            let code = if e.use_stderr() { 1 } else { 0 };
            let printed = e
                .print()
                .and_then(|()| std::io::Write::flush(&mut std::io::stdout()));
            return match printed {
                Err(err) if err.kind() != std::io::ErrorKind::BrokenPipe => {
                    eprintln!("reckon: error: writing to standard output: {err}");
                    ExitCode::from(1)
                }
                _ => ExitCode::from(code),
            };
        }
    };
    let result = match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Scenarios(a) => cmd::scenarios::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Fuse(a) => cmd::fuse::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Study(a) => cmd::study::run(a),
        Command::Tune(a) => cmd::tune::run(a),
        Command::Info(a) => cmd::info::run(a),
        Command::Inspect(a) => cmd::inspect::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Advise(a) => cmd::advise::run(a),
        Command::Merge(a) => cmd::merge::run(a),
        Command::Twin(a) => cmd::twin::run(a),
        #[cfg(feature = "ros2")]
        Command::Live(c) => cmd::live::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<stdout::Closed>().is_some() => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("reckon: error: {}", error_chain(&e));
            if e.downcast_ref::<cmd::Internal>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
