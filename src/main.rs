//! The `rdhslam` binary: parses the command line and prints the error chain on failure.

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    match cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("rdhslam: error: {error:#}");
            ExitCode::FAILURE
        }
    }
}
