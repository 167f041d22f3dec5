//! ATTC's feed-forward scheduled along the trajectory: the inverse of the plant at each
//! instant's position, not only of its mean over the record.
//!
//! [`super::design_along`] inverts H̄, the FRF weighed over where the record takes the table.
//! Each instant the table sits at its own x, and with the quadratic model of
//! [`super::trajectory`] the plant's acceleration is, to first order in the slow motion,
//!
//!   a = H₀u + (x/d)·(C₁u) + (x/d)²·(C₂u),  C_k = c_k·g  (each filter applied to u),
//!
//! while the design's fit answers Ĥu ≈ H̄u = H₀u + (c₁·E_w[x/d] + c₂·E_w[(x/d)²])·g·u. What
//! the position adds beyond the mean, z(u) = a − H̄u, is known before the run from the
//! reference's displacement, so the feed-forward takes it out as it takes out the rest:
//! u = u₀ − G_ff·g·Ĥ⁻¹·z(u), by [`SCHEDULE_PASSES`] fixed-point passes from u₀ = the
//! designed feed-forward (z is a tenth of the motion, so each pass gains a decade).
//!
//! Measured offline on plain ATTC runs (the run's own command and the table's true
//! acceleration against the FRFs identified at 0 and ±30.4 mm, 1story at fit, whole
//! records): the position terms take the model's 10–20 Hz error from 8.73 to 7.28 % of
//! σ(r) on Manjil Abbar L, 8.09 → 7.26 on Manjil Abbar T, 6.33 → 5.75 on Imperial Valley
//! CPEDWN, and change nothing on Kobe KJM000 or Loma Prieta CLS000 3story (near mid
//! stroke): the part of the error a time-varying inverse can reach, no more.

use super::trajectory::{OffCentreFrf, TrajectoryMoments, off_centre_share_at};
use crate::control::{AttcSettings, inverse_padding};
use crate::ident::{Frf, RationalModel, excitation_rms as rms};
use crate::signal::{butterworth_lowpass_gain, irfft, next_fast_len, rfft};
use num_complex::Complex64;

/// How far from mid stroke the schedule follows the table, in units of the off-centre
/// offset d (45.6 mm of the shipped table's ±30.4 mm): the quadratic model interpolates
/// within ±d and predicts 50 mm (1.6 d) to 5 % at 14–16 Hz; beyond, its (x/d)² grows
/// without anything measured to hold it. Offline (San Fernando L01DWN 1story, whose table
/// reaches 2.2 d): unclipped, the position terms raised the model's error 11.0 → 13.2 % of
/// σ(r); clipped at 1.5 d they lowered it to 11.0 → 10.96 %, at 1 d to 11.97 → 11.78 %.
pub const SCHEDULE_CLIP_SHARE: f64 = 1.5;

/// Fixed-point passes of the scheduled inverse (see the module's docs).
pub const SCHEDULE_PASSES: usize = 2;

/// What scheduling made of a feed-forward.
#[derive(Clone, Debug, PartialEq)]
pub struct ScheduledFeedforward {
    /// The scheduled feed-forward, V.
    pub u_ff: Vec<f64>,
    /// Rms of its change from the designed one, V.
    pub correction_rms_v: f64,
    /// Rms of the last pass's change, V (how far the passes are from converged).
    pub last_pass_rms_v: f64,
}

/// `lines` (ascending) at `f`: linear between lines; zero outside them.
fn on_lines(f_lines: &[f64], h: &[Complex64], f: f64) -> Complex64 {
    let zero = Complex64::new(0.0, 0.0);
    let (Some(&lo), Some(&hi)) = (f_lines.first(), f_lines.last()) else {
        return zero;
    };
    if !(lo..=hi).contains(&f) || h.len() != f_lines.len() {
        return zero;
    }
    let j = f_lines
        .partition_point(|fl| *fl < f)
        .max(1)
        .min(f_lines.len() - 1);
    let (f0, f1) = (f_lines[j - 1], f_lines[j]);
    let t = if f1 > f0 { (f - f0) / (f1 - f0) } else { 0.0 };
    h[j - 1] + (h[j] - h[j - 1]) * t
}

/// The plant along the stroke a schedule follows: the identification's FRFs and the
/// trajectory's moments the design's H̄ weighed them with.
#[derive(Clone, Copy, Debug)]
pub struct AlongStroke<'a> {
    /// The mid-stroke FRF.
    pub h0: &'a Frf,
    /// The FRFs identified off mid stroke.
    pub off_centre: &'a OffCentreFrf,
    /// E_w[x/d], E_w[(x/d)²] of the design's H̄.
    pub moments: &'a TrajectoryMoments,
}

/// Schedule `u_ff` (designed at `fs` from `h_au` with `settings`) along `displacement`
/// (the reference's, m, on the same ticks) on the plant `along`. `None` where the inputs
/// do not line up (lengths, an empty FRF) or a pass is not finite.
pub fn schedule_feedforward(
    u_ff: &[f64],
    displacement: &[f64],
    fs: f64,
    h_au: &RationalModel,
    settings: &AttcSettings,
    along: AlongStroke<'_>,
) -> Option<ScheduledFeedforward> {
    let AlongStroke {
        h0,
        off_centre: oc,
        moments: m,
    } = along;
    let n = u_ff.len();
    if n < 4 || displacement.len() != n || oc.offset_m.is_nan() || oc.offset_m <= 0.0 {
        return None;
    }
    let f_lines = &h0.frequency_hz;
    let (h, hp, hm) = (
        &h0.valve_to_acceleration,
        &oc.plus.valve_to_acceleration,
        &oc.minus.valve_to_acceleration,
    );
    if f_lines.is_empty() || hp.len() != h.len() || hm.len() != h.len() {
        return None;
    }
    let c1: Vec<Complex64> = hp.iter().zip(hm).map(|(p, q)| 0.5 * (p - q)).collect();
    let c2: Vec<Complex64> = hp
        .iter()
        .zip(hm)
        .zip(h)
        .map(|((p, q), h)| 0.5 * (p + q) - h)
        .collect();
    let band = super::FIT_BAND_HZ;
    let share = |f: f64| {
        if (band.0..=band.1).contains(&f) {
            off_centre_share_at(f)
        } else {
            0.0
        }
    };
    let x1: Vec<f64> = displacement
        .iter()
        .map(|x| (x / oc.offset_m).clamp(-SCHEDULE_CLIP_SHARE, SCHEDULE_CLIP_SHARE))
        .collect();
    let pad = inverse_padding(h_au, fs);
    let gff =
        |f: f64| butterworth_lowpass_gain(f, settings.gff_corner_hz, settings.gff_order).powi(2);
    let at = |f: f64| Complex64::new(0.0, std::f64::consts::TAU * f.max(1e-6));
    // Every filter below runs on one padded FFT grid (as `filter_offline`'s): each gain is
    // made once, each pass transforms u and z once.
    let nfft = next_fast_len(n + 2 * pad);
    let finite = |g: Complex64| {
        if g.is_finite() {
            g
        } else {
            Complex64::new(0.0, 0.0)
        }
    };
    let (mut g1, mut g2, mut g_mean, mut g_inverse) = (vec![], vec![], vec![], vec![]);
    for k in 0..=nfft / 2 {
        let f = k as f64 * fs / nfft as f64;
        let (a, b) = (on_lines(f_lines, &c1, f), on_lines(f_lines, &c2, f));
        let (m1, m2) = m.at(f);
        g1.push(finite(a * share(f)));
        g2.push(finite(b * share(f)));
        g_mean.push(finite((a * m1 + b * m2) * share(f)));
        g_inverse.push(finite(-gff(f) * share(f) / h_au.eval(at(f))));
    }
    let spectrum = |x: &[f64]| {
        let mut buf = vec![0.0; nfft];
        buf[pad..pad + n].copy_from_slice(x);
        rfft(&buf)
    };
    let through = |spec: &[Complex64], g: &[Complex64]| {
        let y: Vec<Complex64> = spec.iter().zip(g).map(|(s, g)| s * g).collect();
        irfft(&y, nfft)[pad..pad + n].to_vec()
    };
    // z(u) = (x/d)·C₁u + (x/d)²·C₂u − (c₁M₁ + c₂M₂)·g·u.
    let z = |u: &[f64]| -> Vec<f64> {
        let spec = spectrum(u);
        let (u1, u2, mean) = (
            through(&spec, &g1),
            through(&spec, &g2),
            through(&spec, &g_mean),
        );
        (0..n)
            .map(|k| x1[k] * u1[k] + x1[k] * x1[k] * u2[k] - mean[k])
            .collect()
    };
    let mut u = u_ff.to_vec();
    let mut last = 0.0;
    for _ in 0..SCHEDULE_PASSES {
        let zk = z(&u);
        let du = through(&spectrum(&zk), &g_inverse);
        let next: Vec<f64> = u_ff.iter().zip(&du).map(|(a, b)| a + b).collect();
        if next.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let step: Vec<f64> = next.iter().zip(&u).map(|(a, b)| a - b).collect();
        last = rms(&step);
        u = next;
    }
    let change: Vec<f64> = u.iter().zip(u_ff).map(|(a, b)| a - b).collect();
    Some(ScheduledFeedforward {
        correction_rms_v: rms(&change),
        last_pass_rms_v: last,
        u_ff: u,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::filter_offline;

    const FS: f64 = 1000.0;
    const N: usize = 8192;
    const D: f64 = 0.03;

    /// A table whose valve → acceleration is k·(1 + b·x/d + c·(x/d)²) on lines 0.5–100 Hz.
    fn table(k: f64, b: f64, c: f64) -> (Frf, OffCentreFrf) {
        let f: Vec<f64> = (1..=200).map(|j| 0.5 * j as f64).collect();
        let at = |x: f64| Frf {
            valve_to_displacement: vec![Complex64::new(0.0, 0.0); f.len()],
            valve_to_acceleration: vec![
                Complex64::new(k * (1.0 + b * x + c * x * x), 0.0);
                f.len()
            ],
            coherence_displacement: vec![1.0; f.len()],
            coherence_acceleration: vec![1.0; f.len()],
            error_displacement: Vec::new(),
            error_acceleration: Vec::new(),
            frequency_hz: f.clone(),
        };
        let oc = OffCentreFrf {
            offset_m: D,
            plus: at(1.0),
            minus: at(-1.0),
        };
        (at(0.0), oc)
    }

    fn gain(k: f64) -> RationalModel {
        RationalModel {
            num: vec![k],
            den: vec![1.0],
            integrators: 0,
            delay_s: 0.0,
            fit_error: 0.0,
        }
    }

    /// The frozen-position plant of the module's docs: a = H₀u + (x/d)·C₁u + (x/d)²·C₂u.
    fn plant(h0: &Frf, oc: &OffCentreFrf, u: &[f64], x: &[f64]) -> Vec<f64> {
        let f = &h0.frequency_hz;
        let line = |h: &[Complex64], fq: f64| on_lines(f, h, fq);
        let c1: Vec<Complex64> = (0..f.len())
            .map(|j| 0.5 * (oc.plus.valve_to_acceleration[j] - oc.minus.valve_to_acceleration[j]))
            .collect();
        let c2: Vec<Complex64> = (0..f.len())
            .map(|j| {
                0.5 * (oc.plus.valve_to_acceleration[j] + oc.minus.valve_to_acceleration[j])
                    - h0.valve_to_acceleration[j]
            })
            .collect();
        let a0 = filter_offline(u, FS, 2000, |fq| line(&h0.valve_to_acceleration, fq));
        let u1 = filter_offline(u, FS, 2000, |fq| line(&c1, fq) * off_centre_share_at(fq));
        let u2 = filter_offline(u, FS, 2000, |fq| line(&c2, fq) * off_centre_share_at(fq));
        (0..u.len())
            .map(|k| {
                let m = x[k] / D;
                a0[k] + m * u1[k] + m * m * u2[k]
            })
            .collect()
    }

    /// A 10–30 Hz reference acceleration on a 0.2 Hz sway of ±`sway` (m).
    fn motion(sway: f64) -> (Vec<f64>, Vec<f64>) {
        let tau = std::f64::consts::TAU;
        let t = |k: usize| k as f64 / FS;
        let r = (0..N)
            .map(|k| {
                let w = (std::f64::consts::PI * k as f64 / N as f64).sin().powi(2);
                w * (3.0 * (tau * 11.0 * t(k)).sin()
                    + 2.0 * (tau * 17.3 * t(k)).cos()
                    + (tau * 26.1 * t(k)).sin())
            })
            .collect();
        let x = (0..N).map(|k| sway * (tau * 0.2 * t(k)).sin()).collect();
        (r, x)
    }

    fn rms_diff(a: &[f64], b: &[f64]) -> f64 {
        let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
        rms(&d)
    }

    /// Why: on a table that is exactly the quadratic model, the scheduled feed-forward must
    /// take out what the position adds beyond the trajectory's mean (the inverse of the mean
    /// FRF leaves it), to what two passes of a ~12 % contraction leave.
    #[test]
    fn the_scheduled_feedforward_tracks_a_table_whose_plant_changes_along_the_stroke() {
        let (k, b, c) = (2.0, 0.1, 0.05);
        let (h0, oc) = table(k, b, c);
        let (r, x) = motion(D);
        // The sway's moments: E[x/d] = 0, E[(x/d)²] = ½; the design inverts H̄ = k(1 + c/2).
        let m = TrajectoryMoments::uniform(0.0, 0.5);
        let hbar = gain(k * (1.0 + 0.5 * c));
        let u0: Vec<f64> = r.iter().map(|a| a / hbar.num[0]).collect();
        let along = AlongStroke {
            h0: &h0,
            off_centre: &oc,
            moments: &m,
        };
        let s = schedule_feedforward(&u0, &x, FS, &hbar, &AttcSettings::default(), along)
            .expect("schedules");
        let e0 = rms_diff(&plant(&h0, &oc, &u0, &x), &r) / rms(&r);
        let e1 = rms_diff(&plant(&h0, &oc, &s.u_ff, &x), &r) / rms(&r);
        assert!(e0 > 0.05, "the mean's inverse leaves {e0}");
        assert!(e1 < 0.05 * e0, "scheduled {e1} against {e0}");
        assert!(s.last_pass_rms_v < 0.2 * s.correction_rms_v, "{s:?}");
    }

    /// Why: a table that stays at mid stroke, designed for a trajectory at mid stroke, has
    /// nothing to schedule: the feed-forward must come back as it went in.
    #[test]
    fn a_table_at_mid_stroke_schedules_nothing() {
        let (h0, oc) = table(2.0, 0.1, 0.05);
        let (r, x) = motion(0.0);
        let u0: Vec<f64> = r.iter().map(|a| a / 2.0).collect();
        let m = TrajectoryMoments::uniform(0.0, 0.0);
        let along = AlongStroke {
            h0: &h0,
            off_centre: &oc,
            moments: &m,
        };
        let s = schedule_feedforward(&u0, &x, FS, &gain(2.0), &AttcSettings::default(), along)
            .expect("schedules");
        assert!(
            s.correction_rms_v < 1e-12 * rms(&u0),
            "{}",
            s.correction_rms_v
        );
    }
}
