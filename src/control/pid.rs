//! Plain displacement PID: u = K_p e + K_i ∫e dt + K_d ė_f, with the derivative through a
//! first-order low-pass (backward Euler), tracking the reference table displacement
//! (doubly integrated, high-passed reference acceleration) with the LVDT.

use super::traits::{ControlInput, ControlOutput, Controller};
use serde::Serialize;

/// PID gains (SI, command in V).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PidParams {
    /// V/m.
    pub kp_v_per_m: f64,
    /// V/(m·s).
    pub ki_v_per_m_s: f64,
    /// V·s/m.
    pub kd_v_s_per_m: f64,
    /// Derivative low-pass corner, Hz.
    pub derivative_filter_hz: f64,
    /// Control period, s.
    pub dt_s: f64,
}

impl Default for PidParams {
    fn default() -> Self {
        // A lab tuning for the default table by the gain-margin rule: the lightly damped
        // oil column limits K_p; 180 V/m keeps ≥ 6 dB gain margin with every shipped
        // specimen (1story is the binding case, phase crossover ≈ 14.5 Hz, including the
        // 5 ms valve dead time and one sample of sensor delay). Crossover ≈ K_p·k_v/A ≈ 2.4 Hz.
        Self {
            kp_v_per_m: 180.0,
            ki_v_per_m_s: 0.0,
            kd_v_s_per_m: 0.0,
            derivative_filter_hz: 50.0,
            dt_s: 1.0 / 4096.0,
        }
    }
}

/// PID controller: parameters + state.
#[derive(Clone, Debug)]
pub struct Pid {
    pub params: PidParams,
    integral: f64,
    prev_error: f64,
    deriv: f64,
}

impl Pid {
    pub fn new(params: PidParams) -> Self {
        Self {
            params,
            integral: 0.0,
            prev_error: 0.0,
            deriv: 0.0,
        }
    }

    /// One PID step on an error (m) → command (V).
    pub fn step(&mut self, e: f64) -> f64 {
        let p = &self.params;
        self.integral += e * p.dt_s;
        let tf = 1.0 / (std::f64::consts::TAU * p.derivative_filter_hz);
        let raw = (e - self.prev_error) / p.dt_s;
        self.deriv += (raw - self.deriv) * p.dt_s / (tf + p.dt_s);
        self.prev_error = e;
        p.kp_v_per_m * e + p.ki_v_per_m_s * self.integral + p.kd_v_s_per_m * self.deriv
    }
}

impl Controller for Pid {
    fn name(&self) -> &str {
        "pid"
    }

    fn update(&mut self, input: &ControlInput) -> ControlOutput {
        let r = input.reference.displacement;
        let y = input.sensed.actuator_displacement_m;
        let u = self.step(r - y);
        ControlOutput {
            command_v: u,
            feedforward_v: 0.0,
            feedback_v: u,
            displacement_reference_m: r,
            displacement_estimate_m: y,
        }
    }

    fn reset(&mut self) {
        self.integral = 0.0;
        self.prev_error = 0.0;
        self.deriv = 0.0;
    }

    fn design(&self) -> serde_json::Value {
        serde_json::json!({ "type": "pid", "pid": self.params })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// P-only: u = K_p e; the integral term ramps at K_i e.
    #[test]
    fn pid_terms_have_the_stated_gains() {
        let mut p = Pid::new(PidParams {
            kp_v_per_m: 2.0,
            ki_v_per_m_s: 0.0,
            ..Default::default()
        });
        assert_eq!(p.step(0.5), 1.0);
        let dt = 0.01;
        let mut i = Pid::new(PidParams {
            kp_v_per_m: 0.0,
            ki_v_per_m_s: 3.0,
            kd_v_s_per_m: 0.0,
            dt_s: dt,
            ..Default::default()
        });
        let mut u = 0.0;
        for _ in 0..100 {
            u = i.step(1.0);
        }
        assert!((u - 3.0).abs() < 1e-9, "{u}");
    }
}
