//! Raw command-line arguments (clap derive).

mod command;
mod common;
mod measure;
mod series;

pub use command::*;
pub use common::*;
pub use measure::*;
pub use series::*;
