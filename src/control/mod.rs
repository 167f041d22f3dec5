//! Controllers: immutable design parameters plus separate mutable state behind one
//! [`Controller`] trait, so the schedule steps any of them unchanged. Controllers only
//! see what a real table controller sees — the reference and the transducer readings —
//! and are designed from identification results, never from the scene's true parameters.

mod attc;
mod compensation;
mod dfcs;
mod flow;
mod friction;
mod kalman;
mod lti;
mod margins;
mod pid;
mod traits;

pub use attc::{Attc, AttcParams, AttcSettings, DesignError, inverse_padding};
pub use compensation::{Compensated, Compensation, CompensationPreview, DpParams};
pub use dfcs::{Dfcs, DfcsParams, DfcsSettings};
pub use flow::{FlowInputs, FlowParams, FlowState};
pub use friction::{FRICTION_LOWPASS_HZ, FrictionFeedforward, FrictionParams};
pub use kalman::{DelayedPlant, KalmanParams, KalmanState, KalmanSummary};
pub use lti::{DiscreteSs, filter_offline, zoh_discretise};
pub use margins::{LoopMargins, loop_margins};
pub use pid::{Pid, PidParams};
pub use traits::{ControlInput, ControlOutput, Controller, ReferenceSample, Sensed};
