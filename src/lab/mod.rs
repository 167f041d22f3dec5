//! The experiment as a library: the identification protocol, the fits and their quality
//! gates, and the design inputs every model-based controller is made from. Pure of
//! argument parsing and printing; the CLI turns arguments into these configs, calls them
//! and prints.

mod design_inputs;
mod error;
mod protocol;

pub use design_inputs::{
    DesignInputs, FIT_BAND_HZ, check_design_margins, fit_models, identification_quality, prepare,
    read_design_inputs, write_design_inputs, write_identification, write_model,
};
pub use error::LabError;
pub use protocol::{
    ALIGNMENT, IDENT_SEED_OFFSET, Identification, IdentifyOptions, LVDT_SEED_OFFSET, SETTLE_S,
    identify, measure_lvdt_noise,
};
