//! The plant: servo-hydraulics (`hydraulics`), rapier multibody mechanics (`mechanics`),
//! transducers (`sensors`), the coupled twin (`twin`), and the paper's analytic linear
//! model (`linear_model`) against which the twin is checked.

pub mod envelope;
pub mod hydraulics;
pub mod hysteresis;
pub mod linear_model;
pub mod mechanics;
mod modal;
mod sensors;
mod twin;

pub use modal::{
    DerivedFigures, derived_figures, shear_building_frequencies_hz, shear_building_modes,
};
pub use sensors::{
    Measurement, NOISE_REFERENCE_RATE_HZ, SensorParams, Sensors, adc_lsb, noise_sigma_at_rate,
};
pub use twin::{Fidelity, PlantError, TrueState, Twin, TwinInit, actuator_params};
