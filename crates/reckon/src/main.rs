//! The `reckon` binary: the command line of the `reckon` library ([`reckon::run`]).

fn main() -> std::process::ExitCode {
    reckon::run(std::env::args_os())
}
