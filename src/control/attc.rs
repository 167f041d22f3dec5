//! Acceleration trajectory tracking control (seed paper §3.2), designed from fits only.
//!
//! * Feed-forward (eq 3.4) u_ff = G_ff · Ĥ_au⁻¹ · ã, computed offline over the whole
//!   conditioned record by FFT: a zero-phase, non-causal realisation. Offline this is
//!   allowed and it is the sensible pseudo-inverse: the zero of Ĥ_au at s = 0 becomes an
//!   exact integration of the band-limited (high-passed, zero-mean) reference, any
//!   right-half-plane zero of the fit gets its stable two-sided inverse, and the fitted
//!   delay is cancelled by preview. G_ff is a zero-phase Butterworth low-pass (|H|² of the
//!   stated order): it makes the inverse proper and removes content above the band.
//! * Command shaping (eq 3.5) x̃_a = Ĥ_xu Ĥ_au⁻¹ G_ff ã with the delay-free rational fits.
//! * Intentional delay (eq 3.6) x̂_a = G_t x̃_a, G_t = (1 − τs)/(1 + τs), τ from
//!   identification: half the residual delay between the displacement reading and the
//!   preview-compensated feed-forward (first-order Padé of e^{−s(τ_x − τ_a)}).
//! * Steady-state Kalman filter on the LVDT (eq 3.7), see `kalman`.
//! * PD feedback (eq 3.8) u_fb = K_p e + K_d ė, e = x̂_a − x̄_a, with a low crossover so the
//!   loop only prevents drift; ė by backward difference through a first-order low-pass.
//! * u = u_ff + u_fb (eq 3.9) at the control rate.

use super::kalman::{KalmanParams, KalmanResponder, KalmanState};
use super::lti::filter_offline;
use super::traits::{ControlInput, ControlOutput, Controller};
use crate::ident::RationalModel;
use crate::signal::butterworth_lowpass_gain;
use num_complex::Complex64;
use serde::Serialize;

/// Design settings of ATTC (the rules; the numbers come from the fits).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AttcSettings {
    /// G_ff corner, Hz, and order of each (zero-phase) pass.
    pub gff_corner_hz: f64,
    pub gff_order: u32,
    /// Displacement-loop crossover K_p·g/(2π), Hz (g = fitted low-frequency x/u integrator gain).
    pub feedback_crossover_hz: f64,
    /// Zero of the PD, Hz: K_d = K_p/(2π f); `None`: no derivative (K_d = 0). Measured on
    /// the nonlinear twin: the derivative with its zero at 2 Hz (through the 20 Hz
    /// low-pass) raised the loop gain at the oil column 11×, leaving 8.4 dB gain margin
    /// there, and the 20–35 Hz share of J2 from 2.4 % to 8.7 % (Kobe KJM090, bare).
    pub pd_zero_hz: Option<f64>,
    /// Derivative low-pass, Hz.
    pub derivative_filter_hz: f64,
    /// Kalman process noise (valve command disturbance) σ, V.
    pub kalman_process_sigma_v: f64,
    /// Least gain margin of the displacement loop on the fits, dB: where the crossover
    /// rule leaves less (a lightly damped oil column low in the band), K_p and K_d are
    /// lowered together until the loop has it, as DFCS lowers its K_p.
    pub min_gain_margin_db: f64,
    /// Schedule the feed-forward along the reference's position where the design has
    /// off-centre identifications and was made along the trajectory (the lab layer's
    /// `schedule_feedforward`); `false` keeps the inverse of the trajectory's mean FRF.
    pub schedule_along_trajectory: bool,
    /// Scale the feed-forward by the fit's gain against the FRF over 0.5–10 Hz where the
    /// fit sits below it (the lab layer's `scale_low_band`); `false` inverts the fit as
    /// it is.
    pub scale_low_band: bool,
}

impl Default for AttcSettings {
    fn default() -> Self {
        Self {
            gff_corner_hz: 80.0,
            gff_order: 6,
            feedback_crossover_hz: 0.3,
            pd_zero_hz: None,
            derivative_filter_hz: 20.0,
            kalman_process_sigma_v: 0.05,
            min_gain_margin_db: 6.0,
            schedule_along_trajectory: true,
            scale_low_band: true,
        }
    }
}

/// The designed controller's parameters.
#[derive(Clone, Debug)]
pub struct AttcParams {
    pub settings: AttcSettings,
    pub dt_s: f64,
    pub u_ff: Vec<f64>,
    pub x_tilde: Vec<f64>,
    pub x_hat: Vec<f64>,
    pub kalman: KalmanParams,
    pub kp_v_per_m: f64,
    pub kd_v_s_per_m: f64,
    /// K_p of the crossover rule alone, V/m (`kp_v_per_m` is lower where the rule left
    /// less than `settings.min_gain_margin_db`).
    pub rule_kp_v_per_m: f64,
    pub intentional_delay_tau_s: f64,
    pub integrator_gain_m_per_s_per_v: f64,
    pub h_au: RationalModel,
    pub h_xu: RationalModel,
    /// Rms, V, of what scheduling the feed-forward along the position changed in `u_ff`
    /// (`None`: not scheduled).
    pub scheduled_correction_rms_v: Option<f64>,
    /// The scale the feed-forward was given over 0.5–10 Hz, where the fit's gain sat below
    /// the FRF there (`None`: inverted as fitted).
    pub low_band_gain: Option<f64>,
}

/// Margin a lowered loop is given above the least, dB, and how often it is lowered.
const MARGIN_ROOM_DB: f64 = 0.01;
const LOWERING_PASSES: usize = 3;

/// Design errors.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    #[error("the fitted {0} model cannot be realised")]
    Unrealisable(&'static str),
    #[error("the fitted valve→displacement model has no usable low-frequency gain")]
    NoGain,
}

/// Zero padding for the offline inverse filters, samples: 2 s, or 5 time constants of the
/// slowest pole of Ĥ_au⁻¹ (the slowest zero of Ĥ_au, the imposed one at s = 0 excepted)
/// when longer, so the inverse's tail decays to < 1 % before it could wrap around.
pub fn inverse_padding(h_au: &RationalModel, fs: f64) -> usize {
    let slowest = h_au
        .zeros()
        .iter()
        .filter(|z| z.norm() > 1e-9)
        .map(|z| 1.0 / z.re.abs().max(1e-3))
        .fold(0.0, f64::max);
    (fs * (5.0 * slowest).clamp(2.0, 120.0)).round() as usize
}

fn jw(f: f64) -> Complex64 {
    Complex64::new(0.0, std::f64::consts::TAU * f)
}

impl AttcParams {
    /// Design ATTC from the fits, the measured LVDT noise and the reference motion.
    ///
    /// The inverses are applied to the reference velocity (u_ff = G_ff·(s/Ĥ_au)·ṽ) and
    /// displacement (x̃_a = G_ff·(s²Ĥ_xu/Ĥ_au)·d̃) rather than to ã: the same signals, but
    /// each filter is finite at DC, so the table starts and ends at rest.
    pub fn design(
        h_au: &RationalModel,
        h_xu: &RationalModel,
        lvdt_sigma_m: f64,
        reference_velocity: &[f64],
        reference_displacement: &[f64],
        fs: f64,
        settings: &AttcSettings,
    ) -> Result<Self, DesignError> {
        let s = settings;
        let gff = |f: f64| butterworth_lowpass_gain(f, s.gff_corner_hz, s.gff_order).powi(2);
        let pad = inverse_padding(h_au, fs);
        // Evaluate at a tiny frequency instead of exactly 0 (the models have poles/zeros there).
        let at = |f: f64| jw(f.max(1e-6));
        let (xr, ar) = (h_xu.without_delay(), h_au.without_delay());
        let tau_t = (h_xu.delay_s - h_au.delay_s).max(0.0) / 2.0;
        // The feed-forward, the shaped displacement reference and the loop do not depend
        // on each other: made side by side, each as it would be alone.
        let (u_ff, ((x_tilde, x_hat), looped)) = rayon::join(
            || {
                filter_offline(reference_velocity, fs, pad, |f| {
                    gff(f) * at(f) / h_au.eval(at(f))
                })
            },
            || {
                rayon::join(
                    || {
                        let x_tilde = filter_offline(reference_displacement, fs, pad, |f| {
                            gff(f) * at(f) * at(f) * xr.eval(at(f)) / ar.eval(at(f))
                        });
                        let x_hat = filter_offline(&x_tilde, fs, pad, |f| {
                            let st = jw(f) * tau_t;
                            (1.0 - st) / (1.0 + st)
                        });
                        (x_tilde, x_hat)
                    },
                    || Self::design_loop(h_au, h_xu, lvdt_sigma_m, fs, settings),
                )
            },
        );
        Ok(Self {
            u_ff,
            x_tilde,
            x_hat,
            ..looped?
        })
    }

    /// The displacement loop alone, as [`AttcParams::design`] makes it (the intentional
    /// delay, the Kalman filter on the LVDT, K_p from the crossover, K_d, both lowered to
    /// the gain margin), with no reference: empty feed-forward and shaped reference. What
    /// another crossover would make of a run is read from it ([`AttcParams::sensitivity`]).
    pub fn design_loop(
        h_au: &RationalModel,
        h_xu: &RationalModel,
        lvdt_sigma_m: f64,
        fs: f64,
        settings: &AttcSettings,
    ) -> Result<Self, DesignError> {
        let s = settings.clone();
        let xr = h_xu.without_delay();
        let tau_t = (h_xu.delay_s - h_au.delay_s).max(0.0) / 2.0;
        let kalman = KalmanParams::design(h_xu, 1.0 / fs, lvdt_sigma_m, s.kalman_process_sigma_v)
            .ok_or(DesignError::Unrealisable("valve→displacement"))?;
        // Low-frequency integrator gain g = lim s·H_xu(s).
        let g = (jw(1e-4) * xr.eval(jw(1e-4))).norm();
        if !(g.is_finite() && g > 0.0) {
            return Err(DesignError::NoGain);
        }
        let kp = std::f64::consts::TAU * s.feedback_crossover_hz / g;
        let kd = s
            .pd_zero_hz
            .map_or(0.0, |fz| kp / (std::f64::consts::TAU * fz));
        let mut p = Self {
            settings: s,
            dt_s: 1.0 / fs,
            u_ff: Vec::new(),
            x_tilde: Vec::new(),
            x_hat: Vec::new(),
            kalman,
            kp_v_per_m: kp,
            kd_v_s_per_m: kd,
            rule_kp_v_per_m: kp,
            intentional_delay_tau_s: tau_t,
            integrator_gain_m_per_s_per_v: g,
            h_au: h_au.clone(),
            h_xu: h_xu.clone(),
            scheduled_correction_rms_v: None,
            low_band_gain: None,
        };
        p.lower_to_margin();
        Ok(p)
    }

    /// Lower K_p and K_d together where the loop's gain margin is short of
    /// `settings.min_gain_margin_db`: L = C(z)·(K_u + K_y·H) is proportional to them (the
    /// Kalman filter does not depend on them), so the margin rises by the dB they fall. A
    /// crossing that lowering brings below |L| = 1 is caught on the next of a few passes.
    fn lower_to_margin(&mut self) {
        let want = self.settings.min_gain_margin_db + MARGIN_ROOM_DB;
        for _ in 0..LOWERING_PASSES {
            let gm = self.loop_scan().gain_margin_db;
            if !gm.is_finite() || gm >= self.settings.min_gain_margin_db {
                return;
            }
            let f = 10f64.powf((gm - want) / 20.0);
            self.kp_v_per_m *= f;
            self.kd_v_s_per_m *= f;
        }
    }
}

impl AttcParams {
    /// The table acceleration (rms, m/s²) that the LVDT's noise makes through this loop,
    /// as the run's metrics see it: white noise of σ `lvdt_sigma_m` at the control rate
    /// (one-sided density 2σ²/f_s) enters the Kalman filter, x̄ = K_u·u + K_y·(Ĥ_xu·u + n),
    /// the PD feeds it back, u = −C·K_y·n/(1 + L), and Ĥ_au moves the table by it,
    /// through the metrics' zero-phase 4th-order low-pass at `lowpass_hz`.
    pub fn lvdt_noise_acceleration(&self, lvdt_sigma_m: f64, lowpass_hz: f64) -> f64 {
        let k = self.kalman.responder(self.dt_s);
        let t = |f: f64| {
            let (ku, ky) = k.at(f);
            let c = self.pd_response(f);
            let l = c * (ku + ky * self.h_xu.eval(jw(f)));
            c * ky * self.h_au.eval(jw(f)) / (1.0 + l)
        };
        super::margins::white_noise_rms(t, lvdt_sigma_m, self.dt_s, lowpass_hz)
    }

    /// The displacement loop's sensitivity S = 1/(1 + L) on the fits at each of
    /// `freqs_hz`: what the loop leaves of a disturbance its feed-forward does not foresee
    /// (the valve's square-root flow, the guides' friction, the specimen's modes); where
    /// |S| > 1 it amplifies it.
    pub fn sensitivity(&self, freqs_hz: &[f64]) -> Vec<Complex64> {
        let k = self.kalman.responder(self.dt_s);
        freqs_hz
            .iter()
            .map(|&f| 1.0 / (1.0 + self.loop_gain_with(&k, |f| self.h_xu.eval(jw(f)), f)))
            .collect()
    }
}

impl AttcParams {
    /// The discrete PD with its derivative low-pass, C(z) at frequency `f` Hz.
    pub fn pd_response(&self, f: f64) -> Complex64 {
        let dt = self.dt_s;
        let zi = Complex64::from_polar(1.0, -std::f64::consts::TAU * f * dt); // z⁻¹
        let tf = 1.0 / (std::f64::consts::TAU * self.settings.derivative_filter_hz);
        let beta = dt / (tf + dt);
        let d = beta * (1.0 - zi) / (dt * (1.0 - (1.0 - beta) * zi));
        self.kp_v_per_m + self.kd_v_s_per_m * d
    }

    /// Loop transfer of the displacement loop, L = C(z)·(K_u(z) + K_y(z)·H(f)) (the
    /// denominator of eq 3.10), with H the plant's command → LVDT response.
    pub fn loop_gain(&self, h: impl Fn(f64) -> Complex64, f: f64) -> Complex64 {
        self.loop_gain_with(&self.kalman.responder(self.dt_s), h, f)
    }

    /// [`AttcParams::loop_gain`] with the Kalman filter's responder made beforehand (for
    /// evaluation on a grid).
    fn loop_gain_with(
        &self,
        k: &KalmanResponder,
        h: impl Fn(f64) -> Complex64,
        f: f64,
    ) -> Complex64 {
        let (ku, ky) = k.at(f);
        self.pd_response(f) * (ku + ky * h(f))
    }

    /// Margins of the displacement loop on the fitted model (with its delay), 0.01 Hz to
    /// Nyquist, and the spectral radius of the discrete closed loop on the Kalman
    /// filter's own model of the plant.
    pub fn margins(&self) -> super::margins::LoopMargins {
        let mut m = self.loop_scan();
        m.closed_loop_spectral_radius = self.closed_loop_spectral_radius();
        m
    }

    /// The gain and phase margins of [`AttcParams::margins`] alone (no eigenvalues).
    fn loop_scan(&self) -> super::margins::LoopMargins {
        let k = self.kalman.responder(self.dt_s);
        let l = |f: f64| self.loop_gain_with(&k, |f| self.h_xu.eval(jw(f)), f);
        super::margins::loop_margins(l, 0.01, 0.49 / self.dt_s, 4000)
    }

    /// Largest |eigenvalue| of the closed loop: plant = the Kalman model, the filter, the
    /// filtered PD. State (plant p, filter x, u_prev, e_prev, ė).
    pub fn closed_loop_spectral_radius(&self) -> f64 {
        use nalgebra::DMatrix;
        let k = &self.kalman;
        let n = k.phi.nrows();
        let big = 2 * n + 3;
        let (iu, ie, ide) = (2 * n, 2 * n + 1, 2 * n + 2);
        let dt = self.dt_s;
        let tf = 1.0 / (std::f64::consts::TAU * self.settings.derivative_filter_hz);
        let beta = dt / (tf + dt);
        // A = I − L c'.
        let a = DMatrix::<f64>::identity(n, n) - &k.gain * k.c.transpose();
        let aphi = &a * &k.phi;
        let agam = &a * &k.gamma;
        // Filter update row block: x_new = L c' p + AΦ x + AΓ u.
        let mut xnew = DMatrix::<f64>::zeros(n, big);
        xnew.view_mut((0, 0), (n, n))
            .copy_from(&(&k.gain * k.c.transpose()));
        xnew.view_mut((0, n), (n, n)).copy_from(&aphi);
        xnew.view_mut((0, iu), (n, 1)).copy_from(&agam);
        // e_new = −c' x_new.
        let enew = -(k.c.transpose() * &xnew);
        // ė_new = (1−β) ė + (β/dt)(e_new − e_old).
        let mut denew = &enew * (beta / dt);
        denew[(0, ie)] -= beta / dt;
        denew[(0, ide)] += 1.0 - beta;
        let unew = &enew * self.kp_v_per_m + &denew * self.kd_v_s_per_m;
        let mut m = DMatrix::<f64>::zeros(big, big);
        // p_new = Φ p + Γ u_new.
        m.view_mut((0, 0), (n, n)).copy_from(&k.phi);
        let gu = &k.gamma * &unew;
        let mut top = m.view_mut((0, 0), (n, big)).into_owned();
        top += gu;
        m.view_mut((0, 0), (n, big)).copy_from(&top);
        m.view_mut((n, 0), (n, big)).copy_from(&xnew);
        m.view_mut((iu, 0), (1, big)).copy_from(&unew);
        m.view_mut((ie, 0), (1, big)).copy_from(&enew);
        m.view_mut((ide, 0), (1, big)).copy_from(&denew);
        m.complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max)
    }
}

/// ATTC: parameters + state.
pub struct Attc {
    pub params: AttcParams,
    kf: KalmanState,
    u_prev: f64,
    e_prev: f64,
    de: f64,
}

impl Attc {
    pub fn new(params: AttcParams) -> Self {
        let kf = KalmanState::new(&params.kalman);
        Self {
            params,
            kf,
            u_prev: 0.0,
            e_prev: 0.0,
            de: 0.0,
        }
    }
}

impl Controller for Attc {
    fn name(&self) -> &str {
        "attc"
    }

    fn update(&mut self, input: &ControlInput) -> ControlOutput {
        let p = &self.params;
        let k = input.tick as usize;
        let uff = p.u_ff.get(k).copied().unwrap_or(0.0);
        let xhat = p.x_hat.get(k).copied().unwrap_or(0.0);
        let xbar = self
            .kf
            .step(&p.kalman, self.u_prev, input.sensed.actuator_displacement_m);
        let e = xhat - xbar;
        let tf = 1.0 / (std::f64::consts::TAU * p.settings.derivative_filter_hz);
        let raw = (e - self.e_prev) / p.dt_s;
        self.de += (raw - self.de) * p.dt_s / (tf + p.dt_s);
        self.e_prev = e;
        let ufb = p.kp_v_per_m * e + p.kd_v_s_per_m * self.de;
        let u = uff + ufb;
        self.u_prev = u;
        ControlOutput {
            command_v: u,
            feedforward_v: uff,
            feedback_v: ufb,
            displacement_reference_m: xhat,
            displacement_estimate_m: xbar,
        }
    }

    fn reset(&mut self) {
        self.kf = KalmanState::new(&self.params.kalman);
        self.u_prev = 0.0;
        self.e_prev = 0.0;
        self.de = 0.0;
    }

    fn design(&self) -> serde_json::Value {
        let p = &self.params;
        serde_json::json!({
            "type": "attc",
            "settings": p.settings,
            "kp_v_per_m": p.kp_v_per_m,
            "kd_v_s_per_m": p.kd_v_s_per_m,
            "rule_kp_v_per_m": p.rule_kp_v_per_m,
            "intentional_delay_tau_s": p.intentional_delay_tau_s,
            "integrator_gain_m_per_s_per_v": p.integrator_gain_m_per_s_per_v,
            "scheduled_correction_rms_v": p.scheduled_correction_rms_v,
            "low_band_gain": p.low_band_gain,
            "kalman": p.kalman.summary(),
            "kalman_gain": p.kalman.gain.as_slice(),
            "h_au": p.h_au,
            "h_xu": p.h_xu,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::poly_from_roots;

    /// A table-like pair of fits: u → x an integrator with a 5 ms valve lag and a 26 Hz
    /// oil column (ζ 5 %), 5.4 ms of delay; u → a = s²·(u → x) with 1 ms less.
    fn fits() -> (RationalModel, RationalModel) {
        let w = std::f64::consts::TAU * 26.0;
        let tau_v = 0.005;
        let poles = [
            Complex64::new(-1.0 / tau_v, 0.0),
            Complex64::new(-0.05 * w, w),
            Complex64::new(-0.05 * w, -w),
        ];
        let den = poly_from_roots(&poles, 1.0);
        let k = 0.083 / tau_v * w * w;
        let h_xu = RationalModel {
            num: vec![k],
            den: den.clone(),
            integrators: 1,
            delay_s: 0.0054,
            fit_error: 0.0,
        };
        let h_au = RationalModel {
            num: vec![0.0, k],
            den,
            integrators: 0,
            delay_s: 0.0044,
            fit_error: 0.0,
        };
        (h_au, h_xu)
    }

    /// What another crossover would make of a run is read from `design_loop`: it must be
    /// the loop `design` closes, to the bit.
    #[test]
    fn the_loop_alone_is_the_designs_loop() {
        let (h_au, h_xu) = fits();
        let r = vec![0.0; 4096];
        let s = AttcSettings::default();
        let full = AttcParams::design(&h_au, &h_xu, 1.6e-5, &r, &r, 4096.0, &s).expect("design");
        let alone = AttcParams::design_loop(&h_au, &h_xu, 1.6e-5, 4096.0, &s).expect("loop");
        assert_eq!(full.kp_v_per_m.to_bits(), alone.kp_v_per_m.to_bits());
        assert_eq!(full.kalman.gain, alone.kalman.gain);
        assert_eq!(full.intentional_delay_tau_s, alone.intentional_delay_tau_s);
        assert!(alone.u_ff.is_empty() && full.u_ff.len() == r.len());
    }

    /// A loop closed at f_c on an integrator plant is L ≈ f_c/(jf) low in the band, so its
    /// sensitivity there is |S| = f/√(f² + f_c²): 1/√2 at the crossover, f/f_c well below.
    #[test]
    fn the_loops_sensitivity_is_the_integrator_loops() {
        let (h_au, h_xu) = fits();
        let s = AttcSettings::default();
        let p = AttcParams::design_loop(&h_au, &h_xu, 1.6e-5, 4096.0, &s).expect("loop");
        let fc = s.feedback_crossover_hz;
        let got = p.sensitivity(&[fc, 0.1 * fc]);
        assert!(
            (got[0].norm() - 0.5f64.sqrt()).abs() < 0.03,
            "|S(f_c)| {}",
            got[0].norm()
        );
        let want = 0.1 / (1.01f64).sqrt();
        assert!(
            (got[1].norm() / want - 1.0).abs() < 0.05,
            "|S(f_c/10)| {}",
            got[1].norm()
        );
    }

    /// Above its crossover the loop is open, and the LVDT's noise reaches the table as
    /// Ĥ_au·K_p·K_y·n, where the record's content is: four times the crossover is four
    /// times the noise (measured on the twin, 0.3 → 1 Hz: 3.3×; 1 → 3 Hz: 3.1×). A noisier
    /// LVDT is trusted less by the filter (K_y falls), so ten times σ is less than ten times
    /// the noise.
    #[test]
    fn the_loops_lvdt_noise_grows_with_its_crossover_and_sigma() {
        let (h_au, h_xu) = fits();
        let at = |fc: f64, sigma: f64| {
            let s = AttcSettings {
                feedback_crossover_hz: fc,
                ..AttcSettings::default()
            };
            AttcParams::design_loop(&h_au, &h_xu, sigma, 4096.0, &s)
                .expect("loop")
                .lvdt_noise_acceleration(sigma, 100.0)
        };
        let (low, high) = (at(0.3, 1.6e-5), at(1.2, 1.6e-5));
        let ratio = high / low;
        assert!((ratio / 4.0 - 1.0).abs() < 0.1, "0.3 → 1.2 Hz: ×{ratio:.2}");
        // The Kalman gain itself depends on σ: the noise is not exactly proportional.
        let ten = at(0.3, 1.6e-4) / low;
        assert!((3.0..4.5).contains(&ten), "σ × 10: noise × {ten:.2}");
    }
}
