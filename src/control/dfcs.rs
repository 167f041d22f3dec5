//! Displacement feedback with command shaping (DFCS), the conventional baseline as labs
//! run it, designed from the same fits as ATTC:
//!
//! * reference actuator displacement = double integral of the high-passed reference
//!   acceleration (the conditioned reference displacement);
//! * PI displacement feedback tuned by the gain-margin rule: K_p gives 6 dB gain margin on
//!   the fitted open loop Ĥ_xu (with its delay), lowered where the whole PI loop would
//!   then have less; integral corner a decade below crossover;
//! * command shaping by the inverse of the closed-loop displacement transfer function
//!   T = CĤ_xu/(1 + CĤ_xu) predicted from the fit (Twitchell & Symans 2003), realised
//!   offline by FFT through the same zero-phase low-pass G_ff as ATTC.

use super::kalman::DelayedPlant;
use super::lti::filter_offline;
use super::margins::{LoopMargins, loop_margins};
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
    /// Least phase margin of the whole PI loop, degrees: where the gain-margin rule leaves
    /// less (a specimen's anti-resonance dips Ĥ_xu's phase near the gain crossover), K_p
    /// is lowered until the loop has it, as a lab detunes a loop that rings.
    pub min_phase_margin_deg: f64,
    /// Integral corner as a fraction of the crossover frequency.
    pub integral_fraction: f64,
    pub gff_corner_hz: f64,
    pub gff_order: u32,
}

impl Default for DfcsSettings {
    fn default() -> Self {
        Self {
            gain_margin_db: 6.0,
            min_phase_margin_deg: 30.0,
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
    /// K_p of the plain rule (6 dB on Ĥ_xu alone), V/m; `pid.kp_v_per_m` is lower where
    /// the whole loop needed it.
    pub rule_kp_v_per_m: f64,
    pub h_xu: RationalModel,
    /// The table acceleration the LVDT's noise makes through the loop, rms m/s², where the
    /// designer predicted it ([`DfcsParams::lvdt_noise_acceleration`]).
    pub lvdt_noise_table_acceleration_m_s2: Option<f64>,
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
        let g = (jw(1e-4) * h_xu.eval(jw(1e-4))).norm();
        let ki_of = |kp: f64| kp * (kp * g) * s.integral_fraction;
        // The rule: K_p from Ĥ_xu alone at its phase crossover. Where the whole loop then
        // has less than the stated margins (the PI's lag moves the crossover down: a slow
        // valve; a specimen's anti-resonance near the gain crossover takes its phase),
        // K_p is lowered until it has them.
        let rule_kp = 1.0 / (gm * h_xu.eval(jw(f180)).norm());
        let meets = |kp: f64| {
            let m = pi_loop_margins(h_xu, kp, ki_of(kp), 1.0 / fs);
            m.gain_margin_db >= s.gain_margin_db - MARGIN_TOLERANCE_DB
                && m.phase_margin_deg >= s.min_phase_margin_deg + PHASE_ROOM_DEG
        };
        let mut kp = rule_kp;
        if !meets(kp) {
            // Bracket [lo, hi] with lo meeting the margin, then bisect (in log K_p).
            let (mut lo, mut hi) = (kp * 0.9, kp);
            for _ in 0..MARGIN_ITERATIONS {
                if meets(lo) {
                    break;
                }
                hi = lo;
                lo *= 0.7;
            }
            for _ in 0..MARGIN_ITERATIONS {
                if hi / lo < 1.0 + 1e-4 {
                    break;
                }
                let mid = (lo * hi).sqrt();
                if meets(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            kp = lo;
        }
        let ki = ki_of(kp);
        // Where the margin is taken: the whole loop's phase crossover.
        let at = pi_loop_margins(h_xu, kp, ki, 1.0 / fs).phase_crossover_hz;
        let f180 = if at.is_finite() { at } else { f180 };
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
            rule_kp_v_per_m: rule_kp,
            h_xu: h_xu.clone(),
            lvdt_noise_table_acceleration_m_s2: None,
        })
    }
}

/// Bracketing and bisection steps at most, and the gain margin's tolerance, dB.
const MARGIN_ITERATIONS: usize = 30;
const MARGIN_TOLERANCE_DB: f64 = 0.01;
/// Phase margin a lowered loop is given above the least, degrees.
const PHASE_ROOM_DEG: f64 = 0.05;

/// Margins of the PI loop (K_p + K_i/s)·Ĥ_xu (with its delay), 0.01 Hz to Nyquist.
fn pi_loop_margins(h_xu: &RationalModel, kp: f64, ki: f64, dt: f64) -> LoopMargins {
    loop_margins(
        |f| (Complex64::new(kp, 0.0) + ki / jw(f)) * h_xu.eval(jw(f)),
        0.01,
        0.49 / dt,
        4000,
    )
}

impl DfcsParams {
    /// The table acceleration (rms, m/s²) that the LVDT's noise makes through this loop,
    /// as the run's metrics see it: white noise of σ `lvdt_sigma_m` at the control rate
    /// (one-sided density 2σ²/f_s), fed back as u = −C·n/(1 + C·Ĥ_xu) and moving the table
    /// by Ĥ_au·u, through the metrics' zero-phase 4th-order low-pass at `lowpass_hz`.
    /// The loop has nothing between the LVDT and the valve but its PI: a stiff loop on a
    /// light table with a large valve puts the LVDT's noise on the table (session 34,
    /// random table 183: predicted 0.099 m/s², 128 % of a weak record's σ; measured 140 %).
    pub fn lvdt_noise_acceleration(
        &self,
        h_au: &RationalModel,
        lvdt_sigma_m: f64,
        lowpass_hz: f64,
    ) -> f64 {
        let (kp, ki) = (self.pid.kp_v_per_m, self.pid.ki_v_per_m_s);
        let t = |f: f64| {
            let c = Complex64::new(kp, 0.0) + ki / jw(f);
            c * h_au.eval(jw(f)) / (1.0 + c * self.h_xu.eval(jw(f)))
        };
        super::margins::white_noise_rms(t, lvdt_sigma_m, self.pid.dt_s, lowpass_hz)
    }

    /// Margins of the PI displacement loop C·Ĥ_xu on the fitted model (with its delay),
    /// and the spectral radius of the discrete closed loop: the fitted plant with its
    /// delay (ZOH, as the Kalman filter of ATTC has it) under the PI as the controller
    /// steps it.
    pub fn margins(&self) -> LoopMargins {
        let (kp, ki) = (self.pid.kp_v_per_m, self.pid.ki_v_per_m_s);
        let mut m = pi_loop_margins(&self.h_xu, kp, ki, self.pid.dt_s);
        m.closed_loop_spectral_radius = self.closed_loop_spectral_radius();
        m
    }

    /// Largest |eigenvalue| of the discrete closed loop, state (plant p, integral I):
    /// e_k = −c'p_k, I_{k+1} = I_k + dt·e_k, u_k = K_p e_k + K_i I_{k+1},
    /// p_{k+1} = Φp_k + Γu_k (the PID's step with K_d = 0). NaN if the fit cannot be
    /// realised.
    pub fn closed_loop_spectral_radius(&self) -> f64 {
        use nalgebra::DMatrix;
        let Some(pl) = DelayedPlant::of(&self.h_xu, self.pid.dt_s) else {
            return f64::NAN;
        };
        let (kp, ki, dt) = (self.pid.kp_v_per_m, self.pid.ki_v_per_m_s, self.pid.dt_s);
        let n = pl.phi.nrows();
        let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
        let top = &pl.phi - &pl.gamma * pl.c.transpose() * (kp + ki * dt);
        m.view_mut((0, 0), (n, n)).copy_from(&top);
        m.view_mut((0, n), (n, 1)).copy_from(&(&pl.gamma * ki));
        m.view_mut((n, 0), (1, n))
            .copy_from(&(pl.c.transpose() * -dt));
        m[(n, n)] = 1.0;
        m.complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max)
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
        let m = pi_loop_margins(&p.h_xu, p.pid.kp_v_per_m, p.pid.ki_v_per_m_s, p.pid.dt_s);
        serde_json::json!({
            "type": "dfcs",
            "settings": p.settings,
            "pid": p.pid,
            "phase_crossover_hz": p.phase_crossover_hz,
            "rule_kp_v_per_m": p.rule_kp_v_per_m,
            "gain_margin_db": m.gain_margin_db,
            "phase_margin_deg": m.phase_margin_deg,
            "lvdt_noise_table_acceleration_m_s2": p.lvdt_noise_table_acceleration_m_s2,
            "h_xu": p.h_xu,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::poly_from_roots;

    /// A table-like u → x model: integrator, valve lag τ_v, a 26 Hz oil column (ζ 5 %) and
    /// a delay.
    fn table(tau_v: f64, delay_s: f64) -> RationalModel {
        let w = std::f64::consts::TAU * 26.0;
        let poles = [
            Complex64::new(-1.0 / tau_v, 0.0),
            Complex64::new(-0.05 * w, w),
            Complex64::new(-0.05 * w, -w),
        ];
        RationalModel {
            num: vec![0.083 / tau_v * w * w],
            den: poly_from_roots(&poles, 1.0),
            integrators: 1,
            delay_s,
            fit_error: 0.0,
        }
    }

    /// The gain-margin rule holds for the whole PI loop, not only for Ĥ_xu: with a slow
    /// valve the PI's lag cost the plain rule 0.27 dB and the design failed its own gate;
    /// now it has at least the stated margin and, where it was lowered, the margin itself.
    #[test]
    fn designed_loop_has_the_stated_gain_margin() {
        let fs = 4096.0;
        let r = vec![0.0; 4096];
        for (tau_v, delay) in [(0.005, 0.00537), (0.01, 0.00837), (0.02, 0.015)] {
            let h = table(tau_v, delay);
            let p = DfcsParams::design(&h, &r, fs, &DfcsSettings::default()).expect("design");
            let m = p.margins();
            let lowered = p.pid.kp_v_per_m < p.rule_kp_v_per_m;
            assert_eq!(
                lowered,
                tau_v > 0.005,
                "τ_v {tau_v}: the slow valves need it"
            );
            assert!(
                m.gain_margin_db > 6.0 - 0.02 && (!lowered || m.gain_margin_db < 6.02),
                "τ_v {tau_v}: {} dB (K_p lowered: {lowered})",
                m.gain_margin_db
            );
            assert!(m.closed_loop_spectral_radius < 1.0, "{m:?}");
            assert!((m.phase_crossover_hz - p.phase_crossover_hz).abs() < 1e-9);
        }
    }

    /// Ĥ_xu as fitted on random table 176 (`docs/random_tables.py` seed 176's table with a
    /// 4-story specimen, 338 kg, its first coupled mode at 17 Hz; fit 6/11, error 0.031).
    fn table_176() -> RationalModel {
        RationalModel {
            num: vec![
                6224941125.201088,
                823190946547.9956,
                1908767368112120.2,
                1.3870105849689024e+17,
                1.5172942026431965e+20,
                2.467257193485578e+21,
                1.5578728307151438e+24,
            ],
            den: vec![
                1.0,
                1357.9662594860567,
                1212879.2660738437,
                952015453.3032687,
                419222343687.23895,
                193473270203680.06,
                5.214129829609192e+16,
                1.2803917338249413e+19,
                2.1884411848454397e+21,
                1.3647762184350375e+23,
                1.775444576934907e+25,
            ],
            integrators: 1,
            delay_s: 0.002197265625,
            fit_error: 0.031,
        }
    }

    /// A specimen's mode near the gain crossover takes the PI loop's phase: on random table
    /// 176 the gain-margin rule alone left the loop 3.8° of phase margin, and the design was
    /// refused by its own gate. K_p is now lowered until the loop has both margins.
    #[test]
    fn designed_loop_has_the_stated_phase_margin() {
        let fs = 4096.0;
        let h = table_176();
        let p = DfcsParams::design(&h, &[0.0; 4096], fs, &DfcsSettings::default()).expect("design");
        let (kp, g) = (p.rule_kp_v_per_m, (jw(1e-4) * h.eval(jw(1e-4))).norm());
        let rule = pi_loop_margins(&h, kp, kp * kp * g * 0.1, 1.0 / fs);
        assert!(rule.phase_margin_deg < 10.0, "the rule alone: {rule:?}");
        let m = p.margins();
        assert!(p.pid.kp_v_per_m < 0.8 * kp, "{} of {kp}", p.pid.kp_v_per_m);
        assert!(
            (30.0..31.0).contains(&m.phase_margin_deg),
            "lowered to the margin, not past it: {m:?}"
        );
        assert!(m.gain_margin_db >= 6.0 - 0.02, "{m:?}");
        assert!(m.closed_loop_spectral_radius < 1.0, "{m:?}");
    }

    /// The discrete closed loop's spectral radius tells a stable loop from an unstable one:
    /// K_p × 2.5 (+8 dB, past the 6 dB margin) is unstable.
    #[test]
    fn spectral_radius_flags_a_loop_past_its_margin() {
        let fs = 4096.0;
        let h = table(0.01, 0.00837);
        let mut p =
            DfcsParams::design(&h, &[0.0; 64], fs, &DfcsSettings::default()).expect("design");
        assert!(p.closed_loop_spectral_radius() < 1.0);
        p.pid.kp_v_per_m *= 2.5;
        assert!(
            p.closed_loop_spectral_radius() > 1.0,
            "{}",
            p.closed_loop_spectral_radius()
        );
    }
}
