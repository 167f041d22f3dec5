//! Controllers: immutable design parameters plus separate mutable state behind one
//! [`Controller`] trait, so the schedule steps any of them unchanged. Controllers only
//! see what a real table controller sees — the reference and the transducer readings —
//! and are designed from identification results, never from the scene's true parameters.

mod pid;
mod traits;

pub use pid::{Pid, PidParams};
pub use traits::{ControlInput, ControlOutput, Controller, ReferenceSample, Sensed};
