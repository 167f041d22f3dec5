//! The controller interface.

use serde_json::Value;

/// One reference sample (table motion wanted at this tick).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceSample {
    /// Table acceleration, m/s².
    pub acceleration: f64,
    /// Table velocity, m/s.
    pub velocity: f64,
    /// Table displacement, m.
    pub displacement: f64,
}

/// What the controller reads from the transducers this tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sensed {
    /// Actuator displacement (LVDT), m.
    pub actuator_displacement_m: f64,
    /// Table acceleration (accelerometer), m/s².
    pub table_acceleration_m_per_s2: f64,
    /// Actuator force (load cell / ΔP), N.
    pub actuator_force_n: f64,
    /// Chamber pressures (transducers on the actuator's ports), Pa.
    pub pressure_1_pa: f64,
    pub pressure_2_pa: f64,
    /// Supply and return pressures at the valve manifold, Pa.
    pub supply_pressure_pa: f64,
    pub return_pressure_pa: f64,
}

impl Sensed {
    /// Load pressure P_L = P₁ − P₂, Pa.
    pub fn load_pressure_pa(&self) -> f64 {
        self.pressure_1_pa - self.pressure_2_pa
    }
}

/// Inputs of one control update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlInput {
    /// Control tick k (t = k/fs).
    pub tick: u64,
    pub reference: ReferenceSample,
    pub sensed: Sensed,
}

/// The valve command and its parts, V, plus the displacement signals a controller uses.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// Total valve command u = u_ff + u_fb, V.
    pub command_v: f64,
    pub feedforward_v: f64,
    pub feedback_v: f64,
    /// Displacement the feedback loop tracks, m.
    pub displacement_reference_m: f64,
    /// Displacement the feedback loop uses (measured or estimated), m.
    pub displacement_estimate_m: f64,
}

/// A table controller: immutable parameters plus mutable state, updated once per control
/// tick with the reference sample and the transducer readings (never the twin's state).
///
/// ```
/// use shakebench::control::{ControlInput, ControlOutput, Controller, ReferenceSample, Sensed};
/// /// Proportional displacement feedback, K_p in V/m.
/// struct P { kp: f64 }
/// impl Controller for P {
///     fn name(&self) -> &str { "p" }
///     fn update(&mut self, i: &ControlInput) -> ControlOutput {
///         let e = i.reference.displacement - i.sensed.actuator_displacement_m;
///         ControlOutput { command_v: self.kp * e, feedback_v: self.kp * e,
///             displacement_reference_m: i.reference.displacement,
///             displacement_estimate_m: i.sensed.actuator_displacement_m, ..Default::default() }
///     }
///     fn reset(&mut self) {}
///     fn design(&self) -> serde_json::Value { serde_json::json!({ "type": "p", "kp_v_per_m": self.kp }) }
/// }
/// let mut c = P { kp: 20.0 };
/// let out = c.update(&ControlInput {
///     tick: 0,
///     reference: ReferenceSample { displacement: 0.01, ..Default::default() },
///     sensed: Sensed::default(),
/// });
/// assert!((out.command_v - 0.2).abs() < 1e-12);
/// ```
pub trait Controller: Send + Sync {
    /// Short name (`pid`, `attc`, `dfcs`, …).
    fn name(&self) -> &str;
    /// One update at the control rate.
    fn update(&mut self, input: &ControlInput) -> ControlOutput;
    /// Reset the mutable state (parameters unchanged).
    fn reset(&mut self);
    /// The design, for printing and for `/controller` in the run file.
    fn design(&self) -> Value;
}
