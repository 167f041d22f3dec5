//! The identification loop: u = r[k] + K_p·(x₀ − x_meas), a weak proportional displacement
//! loop that keeps the table at x₀ (mid stroke, or an offset reached over a smooth ramp)
//! while the excitation r drives the valve.

use crate::control::{ControlInput, ControlOutput, Controller};
use serde::Serialize;

/// Identification loop parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExcitationLoopParams {
    /// Centring gain, V/m (crossover ≈ K_p·k_v/(2πA) Hz, far below the band of interest).
    pub kp_v_per_m: f64,
    /// Where the loop holds the piston, m from mid stroke.
    pub offset_m: f64,
    /// Ticks over which the hold point ramps (smoothstep) from mid stroke to `offset_m`.
    pub offset_ramp_ticks: u64,
}

impl Default for ExcitationLoopParams {
    fn default() -> Self {
        Self {
            kp_v_per_m: 20.0,
            offset_m: 0.0,
            offset_ramp_ticks: 0,
        }
    }
}

impl ExcitationLoopParams {
    /// The hold point at tick `k`, m.
    pub fn hold_at(&self, k: u64) -> f64 {
        if self.offset_m == 0.0 {
            return 0.0;
        }
        let t = if self.offset_ramp_ticks == 0 {
            1.0
        } else {
            (k as f64 / self.offset_ramp_ticks as f64).min(1.0)
        };
        self.offset_m * t * t * (3.0 - 2.0 * t)
    }
}

/// The identification loop controller.
pub struct ExcitationLoop {
    pub params: ExcitationLoopParams,
    excitation: Vec<f64>,
}

impl ExcitationLoop {
    pub fn new(params: ExcitationLoopParams, excitation: Vec<f64>) -> Self {
        Self { params, excitation }
    }
}

impl Controller for ExcitationLoop {
    fn name(&self) -> &str {
        "identification-loop"
    }

    fn update(&mut self, input: &ControlInput) -> ControlOutput {
        let r = self
            .excitation
            .get(input.tick as usize)
            .copied()
            .unwrap_or(0.0);
        let y = input.sensed.actuator_displacement_m;
        let x0 = self.params.hold_at(input.tick);
        let fb = if x0 == 0.0 {
            -self.params.kp_v_per_m * y
        } else {
            self.params.kp_v_per_m * (x0 - y)
        };
        ControlOutput {
            command_v: r + fb,
            feedforward_v: r,
            feedback_v: fb,
            displacement_reference_m: x0,
            displacement_estimate_m: y,
        }
    }

    fn reset(&mut self) {}

    fn design(&self) -> serde_json::Value {
        serde_json::json!({ "type": "identification-loop", "params": self.params })
    }
}
