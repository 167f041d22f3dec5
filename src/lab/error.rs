//! Errors of the experiment layer, one enum for every entry point. The CLI maps them to
//! exit codes (see [`LabError::exit_code`]): the user's to fix (2), a record beyond the
//! table (3), anything else (1).

use crate::control::DesignError;
use crate::io::H5Error;
use crate::plant::PlantError;
use crate::records::RecordError;
use crate::scene::SceneError;
use crate::sim::SimError;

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
    /// The record asks more of the table than its envelope allows (the report says which
    /// limit, by how much and when).
    #[error("{0}")]
    EnvelopeExceeded(String),
    /// The work was stopped by its interrupt flag (SIGINT/SIGTERM at the CLI) between its
    /// units of work; nothing was written under the requested name.
    #[error("{0}")]
    Interrupted(String),
    /// A metric or result that came out NaN or infinite: an error, never a number.
    #[error("{0}")]
    NonFinite(String),
    /// A design that cannot be made from these fits (e.g. no phase crossover).
    #[error("{0}")]
    Design(String),
    /// A user's controller refused to build (its own message).
    #[error("controller {name}: {message}")]
    Controller { name: String, message: String },
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Plant(#[from] PlantError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Io(#[from] H5Error),
    #[error(transparent)]
    Control(#[from] DesignError),
    #[error("{context}: {source}")]
    File {
        context: String,
        #[source]
        source: std::io::Error,
    },
    #[error("encoding the run's metadata: {0}")]
    Json(#[from] serde_json::Error),
}

impl LabError {
    /// The process exit code a command should end with: 2 for input the user can fix
    /// (arguments, scenes, records, unreadable files, failed gates), 3 for a record beyond
    /// the table's envelope, 130 for an interrupted one, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            LabError::Interrupted(_) => 130,
            LabError::EnvelopeExceeded(_) => 3,
            LabError::InvalidInput(_)
            | LabError::QualityGate(_)
            | LabError::Record(_)
            | LabError::Scene(_)
            | LabError::Io(
                H5Error::Read { .. } | H5Error::Missing { .. } | H5Error::NotRegular { .. },
            ) => 2,
            _ => 1,
        }
    }
}

impl LabError {
    /// The message with every cause after it (`a: b: c`), as the CLI prints errors.
    pub fn full_message(&self) -> String {
        let mut s = self.to_string();
        let mut cause = std::error::Error::source(self);
        while let Some(c) = cause {
            s.push_str(": ");
            s.push_str(&c.to_string());
            cause = c.source();
        }
        s
    }
}

/// Results of the experiment layer.
pub type LabResult<T> = Result<T, LabError>;
