//! `stretch-rig`: the command-line front end. Each subcommand is a thin adapter over the library.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // Log lines (this program's, RustDDS's, ros2-client's) on stderr, filtered by RUST_LOG.
    if let Err(error) = stretch_rig::app::console::init_logging() {
        eprintln!("stretch-rig: error: {error}");
        return ExitCode::from(2);
    }
    // `--ros-args -r __ns:=... -r __node:=...`, as ROS 2 launch tools pass them.
    let argv = match cli::ros_args::expand(std::env::args_os().collect()) {
        Ok(argv) => argv,
        Err(message) => {
            eprintln!("stretch-rig: error: {message}");
            return ExitCode::from(2);
        }
    };
    let args = cli::Args::parse_from(argv);
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("stretch-rig: error: {error}");
            ExitCode::from(error.exit_code())
        }
    }
}
