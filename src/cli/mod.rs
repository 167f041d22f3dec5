//! Command-line edge: clap arguments are resolved into one validated configuration per
//! command, then handed to the command's pure-ish driver. Errors are `anyhow` here;
//! bad input exits with code 2, other failures with 1.

mod args;
pub mod commands;
mod exit;
pub mod progress;
pub mod signals;

pub use args::{Cli, Command};
pub use exit::{BadInput, EnvelopeExceeded, exit_code};

use clap::Parser;
use std::process::ExitCode;

/// Parse the process arguments and run; the binary's whole `main`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match commands::dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}
