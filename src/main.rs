//! The `rdhslam` binary: parses the command line and prints the error chain on failure.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => match error.downcast_ref::<cli::signals::Interrupted>() {
            Some(interrupted) => {
                eprintln!("rdhslam: {interrupted}");
                ExitCode::from(interrupted.exit_code())
            }
            None => {
                eprintln!("rdhslam: error: {error:#}");
                ExitCode::FAILURE
            }
        },
    }
}
