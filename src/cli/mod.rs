//! Command-line edge: clap arguments are resolved into one validated configuration per
//! command, then handed to the command's pure-ish driver. Errors are `anyhow` here;
//! bad input exits with code 2, other failures with 1.

mod args;
pub mod commands;
mod exit;
mod invocation;
pub mod progress;
pub mod signals;

pub use args::{Cli, Command};
pub use exit::{BadInput, EnvelopeExceeded, exit_code};
pub(crate) use invocation::program;

use clap::Parser;
use std::process::ExitCode;

/// Parse the process arguments and run; the binary's whole `main`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match commands::dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", render(&e));
            ExitCode::from(exit_code(&e))
        }
    }
}

/// An error and its causes joined by ": ", each said once: a cause an error's own message
/// already quotes (`cannot read scene file F: No such file…`) is not repeated.
fn render(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.is_empty() {
            out = text;
        } else if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    /// Why: a library error that quotes its source (`cannot read scene file F: No such
    /// file…`) was printed with the source a second time by the chain.
    #[test]
    fn each_cause_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let e = anyhow::Error::new(crate::scene::SceneError::Io {
            what: "scene",
            file: "s.toml".into(),
            source: io,
        });
        assert_eq!(
            super::render(&e),
            "cannot read scene file s.toml: No such file"
        );
        let e = anyhow::anyhow!("inner cause").context("outer");
        assert_eq!(super::render(&e), "outer: inner cause");
    }
}
