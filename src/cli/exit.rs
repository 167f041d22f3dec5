//! Exit codes: 2 for bad input (arguments, scenes, records), 3 for a record beyond the
//! table's envelope, 4 for a run stopped by an interlock, 130 for a run stopped
//! by SIGINT/SIGTERM, 1 for everything else.

use crate::lab::LabError;
use crate::records::RecordError;
use crate::scene::SceneError;

/// Marks an error as bad user input (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// The record asks more of the table than its envelope allows (exit code 3).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct EnvelopeExceeded(pub String);

/// An interlock tripped during the run (exit code 4; the run file was written).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Tripped(pub String);

/// The run was stopped by SIGINT/SIGTERM (exit code 130; the run file was written).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Interrupted(pub String);

/// The process exit code for an error.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    for cause in e.chain() {
        if cause.is::<Interrupted>() {
            return 130;
        }
        if cause.is::<Tripped>() {
            return 4;
        }
        if cause.is::<EnvelopeExceeded>() {
            return 3;
        }
        if let Some(l) = cause.downcast_ref::<LabError>() {
            return l.exit_code();
        }
        if cause.is::<BadInput>()
            || cause.is::<SceneError>()
            || cause.is::<RecordError>()
            || matches!(
                cause.downcast_ref::<crate::io::H5Error>(),
                Some(
                    crate::io::H5Error::Read { .. }
                        | crate::io::H5Error::Missing { .. }
                        | crate::io::H5Error::NotRegular { .. }
                )
            )
        {
            return 2;
        }
    }
    1
}
