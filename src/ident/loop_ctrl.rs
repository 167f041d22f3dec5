//! The identification loop: u = r[k] + K_p·(0 − x_meas), a weak proportional displacement
//! loop that keeps the table centred while the excitation r drives the valve.

use crate::control::{ControlInput, ControlOutput, Controller};
use serde::Serialize;

/// Identification loop parameters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExcitationLoopParams {
    /// Centring gain, V/m (crossover ≈ K_p·k_v/(2πA) Hz, far below the band of interest).
    pub kp_v_per_m: f64,
}

impl Default for ExcitationLoopParams {
    fn default() -> Self {
        Self { kp_v_per_m: 20.0 }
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
        let fb = -self.params.kp_v_per_m * y;
        ControlOutput {
            command_v: r + fb,
            feedforward_v: r,
            feedback_v: fb,
            displacement_reference_m: 0.0,
            displacement_estimate_m: y,
        }
    }

    fn reset(&mut self) {}

    fn design(&self) -> serde_json::Value {
        serde_json::json!({ "type": "identification-loop", "params": self.params })
    }
}
