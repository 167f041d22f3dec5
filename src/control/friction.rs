//! Guide-friction feed-forward: the valve flow that builds, ahead of each velocity
//! reversal, the load pressure the guides' friction will take, so the table does not feel
//! the friction force step and the oil column does not ring at every reversal.
//!
//! The guides oppose the motion with F_f(v) ≈ F_c·sgn(v), smoothed over a transition
//! velocity. In pressure units the actuator must supply P_f(t) = (F_c/A)·tanh(v/v_t) on top
//! of what the motion needs. In the paper's flow equation (eq 2.9 with P_L)
//! q = A·v + C_h·Ṗ_L + k_e·P_L, pressure without motion costs the flow C_h·Ṗ_f (leakage
//! is two orders smaller here and left out), and the valve passes the command after its lag
//! and dead time. So, from the reference velocity, offline and with preview,
//!
//! u_fc = (1 + τ_v s)·e^{+s τ}·(C_h/k_v)·s·P_f(v_ref),
//!
//! every number measured: F_c/A and v_t by a slow friction test, C_h/k_v, τ_v and τ
//! from the identified FRFs (`lab::design_friction`). Nothing here reads the scene.

use super::lti::filter_offline;
use crate::signal::{butterworth_lowpass_gain, smooth_sign};
use num_complex::Complex64;
use serde::Serialize;

/// The measured friction and the valve's flow-to-pressure path.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrictionParams {
    /// Coulomb friction as load pressure, F_c/A, Pa.
    pub pressure_pa: f64,
    /// Transition velocity of the friction's sign, m/s.
    pub transition_m_per_s: f64,
    /// Oil compliance over valve flow gain, C_h/k_v, V·s/Pa.
    pub compliance_v_s_per_pa: f64,
    /// Valve lag τ_v, s.
    pub valve_lag_s: f64,
    /// Command-to-reading delay τ, s (the feed-forward leads by it).
    pub lead_s: f64,
}

/// Low-pass on the feed-forward (zero-phase Butterworth, |H|² of this order): it keeps the
/// inverted valve lag proper.
pub const FRICTION_LOWPASS_HZ: f64 = 200.0;
const FRICTION_LOWPASS_ORDER: u32 = 6;

impl FrictionParams {
    /// Friction as load pressure the table needs at velocity `v`, Pa.
    pub fn pressure_at(&self, v: f64) -> f64 {
        self.pressure_pa * smooth_sign(v / self.transition_m_per_s.max(1e-9))
    }

    /// The feed-forward for a reference velocity sampled at `fs`: the friction pressure
    /// expected at each sample and the command that builds it.
    pub fn feedforward(&self, reference_velocity: &[f64], fs: f64) -> FrictionFeedforward {
        let p: Vec<f64> = reference_velocity
            .iter()
            .map(|&v| self.pressure_at(v))
            .collect();
        let pad = (2.0 * fs) as usize;
        let command_v = filter_offline(&p, fs, pad, |f| {
            let s = Complex64::new(0.0, std::f64::consts::TAU * f);
            let lp = butterworth_lowpass_gain(f, FRICTION_LOWPASS_HZ, FRICTION_LOWPASS_ORDER);
            (1.0 + s * self.valve_lag_s)
                * (s * self.lead_s).exp()
                * s
                * self.compliance_v_s_per_pa
                * lp
                * lp
        });
        FrictionFeedforward {
            params: self.clone(),
            command_v,
            pressure_pa: p,
        }
    }
}

/// A friction feed-forward made for one reference, one value per control tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrictionFeedforward {
    /// The design it was made from.
    pub params: FrictionParams,
    /// Command added to the outer controller's, V.
    pub command_v: Vec<f64>,
    /// Load pressure the friction takes (the pressure feedback ignores it), Pa.
    pub pressure_pa: Vec<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: the feed-forward must be the flow that builds the friction pressure, so its
    /// integral over one reversal is C_h/k_v times the pressure swing 2·F_c/A, and it
    /// must come `lead_s` ahead of the reversal.
    #[test]
    fn feedforward_integrates_to_the_pressure_swing_ahead_of_the_reversal() {
        let fs = 4096.0;
        let p = FrictionParams {
            pressure_pa: 1.8e4,
            transition_m_per_s: 1e-3,
            compliance_v_s_per_pa: 1e-9,
            valve_lag_s: 0.0,
            lead_s: 0.005,
        };
        // Velocity −0.1 → +0.1 m/s through zero at t = 1 s (1 m/s² ramp).
        let v: Vec<f64> = (0..8192)
            .map(|k| ((k as f64 / fs - 1.0) * 1.0).clamp(-0.1, 0.1))
            .collect();
        let u = p.feedforward(&v, fs).command_v;
        // Around the reversal (the record's ends, at ±P without the rest a real
        // reference starts and ends at, step too).
        let area: f64 = u[2048..6144].iter().sum::<f64>() / fs;
        let want = 2.0 * p.pressure_pa * p.compliance_v_s_per_pa;
        assert!((area / want - 1.0).abs() < 0.01, "area {area} vs {want}");
        let k_peak = u
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, _)| k)
            .unwrap_or(0);
        let t_peak = k_peak as f64 / fs;
        assert!(
            (t_peak - (1.0 - p.lead_s)).abs() < 0.5e-3,
            "peak at {t_peak} s"
        );
    }

    /// Why: with the valve lag inverted, the feed-forward through the lag 1/(1 + τ_v s)
    /// is the lag-free one.
    #[test]
    fn the_valve_lag_is_inverted() {
        let fs = 4096.0;
        let mk = |lag: f64| FrictionParams {
            pressure_pa: 1e4,
            transition_m_per_s: 2e-3,
            compliance_v_s_per_pa: 1e-9,
            valve_lag_s: lag,
            lead_s: 0.0,
        };
        let v: Vec<f64> = (0..16384)
            .map(|k| 0.05 * (std::f64::consts::TAU * 1.3 * k as f64 / fs).sin())
            .collect();
        let with = mk(0.005).feedforward(&v, fs).command_v;
        let lagged = filter_offline(&with, fs, 8192, |f| {
            1.0 / (1.0 + Complex64::new(0.0, std::f64::consts::TAU * f * 0.005))
        });
        let plain = mk(0.0).feedforward(&v, fs).command_v;
        let peak = plain.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let err = lagged
            .iter()
            .zip(&plain)
            .skip(2048)
            .take(12288)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(err < 0.02 * peak, "lag not inverted: {err} of {peak}");
    }
}
