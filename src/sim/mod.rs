//! The scheduler: a bevy_ecs `World` + `Schedule` stepping reference → sense → control →
//! hydraulics → physics → record once per control tick, with integer ticks. This is the
//! only module that knows bevy_ecs.

mod data;
mod schedule;

pub use data::{COLUMNS, MATRICES, RunData, RunStatus};
pub use schedule::{InterlockParams, RunInputs, STAGES, SimError, StageTimes, run, run_profiled};
