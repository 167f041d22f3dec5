//! Errors of the experiment layer. Both kinds are the user's to fix (the CLI maps them to
//! exit code 2): an argument out of range, or data that do not support a design.

/// An experiment that cannot be made as asked.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    /// An option or argument outside its range (names it, its value and the limit).
    #[error("{0}")]
    InvalidInput(String),
    /// The identification or a design failed a quality gate (names the gate, the value,
    /// the limit and what to change).
    #[error("{0}")]
    QualityGate(String),
}
