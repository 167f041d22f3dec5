//! Ground-motion records: readers (PEER AT2, two-column text), the record search path,
//! lab conditioning (band-limited resampling to the control rate, zero-phase high-pass,
//! taper, padding, scale), an embedded synthetic motion and an embedded broadband test.

mod at2;
mod condition;
mod error;
mod lookup;
mod synthetic;
mod twocol;
mod white_noise;

pub use at2::parse_at2;
pub use condition::{
    ConditionParams, Conditioner, MAX_SCALE, Reference, baseline_correct, condition, record_notes,
    window_past_end,
};
pub use error::RecordError;
pub use lookup::{
    ALIASES, Alias, RecordSpec, all_records, load_record, resolve_record, search_path,
};
pub use synthetic::{SyntheticParams, synthetic_motion};
pub use twocol::parse_two_column;
pub use white_noise::{WhiteNoiseParams, white_noise_motion};

/// A raw ground-motion record: uniformly sampled acceleration.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Short name (alias, file stem or `synthetic`).
    pub name: String,
    /// Where it came from (path or `embedded`).
    pub source: String,
    /// Header description (event, station, component).
    pub description: String,
    /// Sample interval, s.
    pub dt_s: f64,
    /// Acceleration, m/s².
    pub acceleration_m_per_s2: Vec<f64>,
    /// What the reader assumed that the file does not say (a two-column file that names no
    /// unit is read as g), for the run to tell the user; `None` where nothing was assumed.
    pub note: Option<String>,
}

/// A number as record files write it: Rust's float syntax, and also the Fortran double
/// exponent (`.4088733D-03`) that older processing codes print. `None` when it is not
/// a finite number.
pub(crate) fn parse_value(tok: &str) -> Option<f64> {
    let v: f64 = match tok.parse() {
        Ok(v) => v,
        Err(_) => tok.replace(['D', 'd'], "E").parse().ok()?,
    };
    v.is_finite().then_some(v)
}

/// Standard gravity, m/s² (PEER records are in g).
pub const G: f64 = 9.80665;
