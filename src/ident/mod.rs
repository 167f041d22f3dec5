//! System identification as a lab does it: excite the table under a weak stabilising
//! displacement loop (the open loop has a pole at the origin), record valve command and
//! responses, estimate open-loop FRFs (Welch, H1 with the excitation as instrument,
//! coherence). Pure: the run itself is orchestrated by the CLI through `sim`.

mod excitation;
mod fit;
mod frf;
mod joint;
mod loop_ctrl;
mod low_band;
mod model;
mod quality;
mod sk;

pub use excitation::{ExcitationParams, excitation_rms, periodic_random};
pub use fit::{FitOptions, fit_rational, fit_rational_auto, model_at};
pub use frf::{Frf, estimate_frf};
pub use joint::{JointChannel, combined_fit_error, fit_joint, fit_joint_auto, fits_a_miss_of};
pub use loop_ctrl::{ExcitationLoop, ExcitationLoopParams};
pub use low_band::{LOW_BAND_BIAS, LOW_BAND_HZ, acceleration_gain_bias, gain_bias_in};
pub use model::{RationalModel, poly_from_roots, polyval, roots};
pub use quality::{
    Gate, QualityLimits, QualityReport, coherence_stats, identification_gates, worst_resolution,
};
pub use sk::fit_grid_spacing_hz;
