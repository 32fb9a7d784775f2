//! `stretch-rig`: the command-line front end. Each subcommand is a thin adapter over the library.

mod cli;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = cli::Args::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("stretch-rig: error: {error}");
            ExitCode::from(error.exit_code())
        }
    }
}
