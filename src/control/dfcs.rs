//! Displacement feedback with command shaping (DFCS), the conventional baseline as labs
//! run it, designed from the same fits as ATTC:
//!
//! * reference actuator displacement = double integral of the high-passed reference
//!   acceleration (the conditioned reference displacement);
//! * PI displacement feedback tuned by the gain-margin rule: K_p gives 6 dB gain margin on
//!   the fitted open loop Ĥ_xu (with its delay); integral corner a decade below crossover;
//! * command shaping by the inverse of the closed-loop displacement transfer function
//!   T = CĤ_xu/(1 + CĤ_xu) predicted from the fit (Twitchell & Symans 2003), realised
//!   offline by FFT through the same zero-phase low-pass G_ff as ATTC.

use super::lti::filter_offline;
use super::pid::{Pid, PidParams};
use super::traits::{ControlInput, ControlOutput, Controller};
use crate::ident::RationalModel;
use crate::signal::butterworth_lowpass_gain;
use num_complex::Complex64;
use serde::Serialize;

/// DFCS design rules.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DfcsSettings {
    /// Gain margin of the displacement loop, dB.
    pub gain_margin_db: f64,
    /// Integral corner as a fraction of the crossover frequency.
    pub integral_fraction: f64,
    pub gff_corner_hz: f64,
    pub gff_order: u32,
}

impl Default for DfcsSettings {
    fn default() -> Self {
        Self {
            gain_margin_db: 6.0,
            integral_fraction: 0.1,
            gff_corner_hz: 80.0,
            gff_order: 6,
        }
    }
}

/// Designed DFCS.
#[derive(Clone, Debug)]
pub struct DfcsParams {
    pub settings: DfcsSettings,
    pub pid: PidParams,
    pub x_command: Vec<f64>,
    pub phase_crossover_hz: f64,
    pub h_xu: RationalModel,
}

fn jw(f: f64) -> Complex64 {
    Complex64::new(0.0, std::f64::consts::TAU * f)
}

impl DfcsParams {
    /// Design from the fitted open loop and the reference displacement.
    pub fn design(
        h_xu: &RationalModel,
        reference_displacement: &[f64],
        fs: f64,
        s: &DfcsSettings,
    ) -> Option<Self> {
        // Phase crossover of Ĥ_xu (phase −180°), scanning upward from 0.1 Hz.
        let mut prev = h_xu.eval(jw(0.1)).arg();
        let mut f180 = None;
        let mut f = 0.1;
        while f < 0.45 * fs {
            let next = f * 1.002;
            let ph = h_xu.eval(jw(next)).arg();
            if prev < 0.0 && ph > 0.0 && (ph - prev).abs() > std::f64::consts::PI {
                f180 = Some(next);
                break;
            }
            prev = ph;
            f = next;
        }
        let f180 = f180?;
        let gm = 10f64.powf(s.gain_margin_db / 20.0);
        let kp = 1.0 / (gm * h_xu.eval(jw(f180)).norm());
        let g = (jw(1e-4) * h_xu.eval(jw(1e-4))).norm();
        let wc = kp * g;
        let ki = kp * wc * s.integral_fraction;
        let pid = PidParams {
            kp_v_per_m: kp,
            ki_v_per_m_s: ki,
            kd_v_s_per_m: 0.0,
            derivative_filter_hz: 50.0,
            dt_s: 1.0 / fs,
        };
        let c = |f: f64| Complex64::new(kp, 0.0) + ki / jw(f.max(1e-6));
        let t = |f: f64| {
            let l = c(f) * h_xu.eval(jw(f.max(1e-6)));
            l / (1.0 + l)
        };
        let gff = |f: f64| butterworth_lowpass_gain(f, s.gff_corner_hz, s.gff_order).powi(2);
        let x_command = filter_offline(reference_displacement, fs, (2.0 * fs) as usize, |f| {
            gff(f) / t(f)
        });
        Some(Self {
            settings: s.clone(),
            pid,
            x_command,
            phase_crossover_hz: f180,
            h_xu: h_xu.clone(),
        })
    }
}

impl DfcsParams {
    /// Margins of the PI displacement loop C·Ĥ_xu on the fitted model (with its delay).
    pub fn margins(&self) -> super::margins::LoopMargins {
        let (kp, ki) = (self.pid.kp_v_per_m, self.pid.ki_v_per_m_s);
        super::margins::loop_margins(
            |f| (Complex64::new(kp, 0.0) + ki / jw(f)) * self.h_xu.eval(jw(f)),
            0.01,
            0.49 / self.pid.dt_s,
            4000,
        )
    }
}

/// DFCS: parameters + state.
pub struct Dfcs {
    pub params: DfcsParams,
    pid: Pid,
}

impl Dfcs {
    pub fn new(params: DfcsParams) -> Self {
        let pid = Pid::new(params.pid.clone());
        Self { params, pid }
    }
}

impl Controller for Dfcs {
    fn name(&self) -> &str {
        "dfcs"
    }

    fn update(&mut self, input: &ControlInput) -> ControlOutput {
        let r = self
            .params
            .x_command
            .get(input.tick as usize)
            .copied()
            .unwrap_or(0.0);
        let y = input.sensed.actuator_displacement_m;
        let u = self.pid.step(r - y);
        ControlOutput {
            command_v: u,
            feedforward_v: 0.0,
            feedback_v: u,
            displacement_reference_m: r,
            displacement_estimate_m: y,
        }
    }

    fn reset(&mut self) {
        self.pid.reset();
    }

    fn design(&self) -> serde_json::Value {
        let p = &self.params;
        serde_json::json!({
            "type": "dfcs",
            "settings": p.settings,
            "pid": p.pid,
            "phase_crossover_hz": p.phase_crossover_hz,
            "h_xu": p.h_xu,
        })
    }
}
