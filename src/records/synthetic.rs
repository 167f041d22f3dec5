//! The embedded default motion: a seeded, time-modulated Kanai–Tajimi / Clough–Penzien
//! filtered white noise, so `bench run` works without any record file.

use super::Record;
use crate::signal::{NoiseRng, irfft, next_fast_len, rfft};

/// Synthetic-motion parameters (defaults: firm soil, moderate event).
#[derive(Clone, Debug, PartialEq)]
pub struct SyntheticParams {
    pub seed: u64,
    pub fs_hz: f64,
    pub duration_s: f64,
    /// Kanai–Tajimi ground frequency and damping.
    pub ground_hz: f64,
    pub ground_zeta: f64,
    /// Clough–Penzien high-pass frequency and damping.
    pub cp_hz: f64,
    pub cp_zeta: f64,
    /// Jennings envelope: quadratic rise to t1, strong to t2, then exp(−c(t − t2)).
    pub rise_s: f64,
    pub strong_end_s: f64,
    pub decay_per_s: f64,
    /// Peak ground acceleration, m/s².
    pub pga_m_per_s2: f64,
    /// High-frequency diminution κ, s: the Fourier amplitude falls as e^{−πκf} (Anderson &
    /// Hough 1984), as recorded motions and stochastic ground-motion models have it. Without
    /// it the Kanai–Tajimi spectrum falls only as f⁻², and the motion carries 20–50 Hz
    /// content real records lack. 0 gives the plain filtered noise.
    pub kappa_s: f64,
}

impl Default for SyntheticParams {
    fn default() -> Self {
        Self {
            seed: 1,
            fs_hz: 200.0,
            duration_s: 20.0,
            ground_hz: 2.5,
            ground_zeta: 0.6,
            cp_hz: 0.6,
            cp_zeta: 0.6,
            rise_s: 2.0,
            strong_end_s: 8.0,
            decay_per_s: 0.4,
            pga_m_per_s2: 0.25 * super::G,
            kappa_s: 0.04,
        }
    }
}

/// Generate the synthetic motion.
pub fn synthetic_motion(p: &SyntheticParams) -> Record {
    let n = (p.duration_s * p.fs_hz).round() as usize;
    let nf = next_fast_len(2 * n);
    let mut rng = NoiseRng::new(p.seed);
    let w: Vec<f64> = (0..nf).map(|_| rng.normal()).collect();
    let mut spec = rfft(&w);
    let wg = std::f64::consts::TAU * p.ground_hz;
    let wf = std::f64::consts::TAU * p.cp_hz;
    for (k, c) in spec.iter_mut().enumerate() {
        let om = std::f64::consts::TAU * k as f64 * p.fs_hz / nf as f64;
        let (o2, g2, f2) = (om * om, wg * wg, wf * wf);
        let kt = (g2 * g2 + 4.0 * p.ground_zeta.powi(2) * g2 * o2)
            / ((g2 - o2).powi(2) + 4.0 * p.ground_zeta.powi(2) * g2 * o2);
        let cp = o2 * o2 / ((f2 - o2).powi(2) + 4.0 * p.cp_zeta.powi(2) * f2 * o2);
        let kappa = (-0.5 * p.kappa_s * om).exp(); // e^{−πκf}, ω = 2πf
        *c *= (kt * cp).sqrt() * kappa;
    }
    let x = irfft(&spec, nf);
    let mut a: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 / p.fs_hz;
            let e = if t < p.rise_s {
                (t / p.rise_s).powi(2)
            } else if t < p.strong_end_s {
                1.0
            } else {
                (-p.decay_per_s * (t - p.strong_end_s)).exp()
            };
            e * x[i]
        })
        .collect();
    let peak = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak > 0.0 {
        let s = p.pga_m_per_s2 / peak;
        a.iter_mut().for_each(|v| *v *= s);
    }
    Record {
        name: "synthetic".into(),
        source: "embedded".into(),
        description: format!(
            "synthetic Kanai–Tajimi/Clough–Penzien motion, κ = {} s, seed {}, PGA {:.3} g",
            p.kappa_s,
            p.seed,
            p.pga_m_per_s2 / super::G
        ),
        dt_s: 1.0 / p.fs_hz,
        acceleration_m_per_s2: a,
        note: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The synthetic motion is deterministic per seed and hits its PGA.
    #[test]
    fn synthetic_is_seeded_and_scaled() {
        let p = SyntheticParams::default();
        let a = synthetic_motion(&p);
        let b = synthetic_motion(&p);
        assert_eq!(a, b);
        let pga = a
            .acceleration_m_per_s2
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!((pga - p.pga_m_per_s2).abs() < 1e-12);
        let c = synthetic_motion(&SyntheticParams { seed: 2, ..p });
        assert_ne!(a.acceleration_m_per_s2, c.acceleration_m_per_s2);
    }

    /// The κ filter is the analytic e^{−πκf}: the smoothed Fourier amplitude of the motion
    /// with κ over the same seed's without it follows it at 5, 10, 20 and 40 Hz (normalised
    /// at 1 Hz, since each is scaled to its PGA).
    #[test]
    fn kappa_diminishes_high_frequencies_as_exp_minus_pi_kappa_f() {
        let long = SyntheticParams {
            duration_s: 200.0,
            strong_end_s: 190.0,
            ..Default::default()
        };
        let amp = |kappa: f64| {
            let r = synthetic_motion(&SyntheticParams {
                kappa_s: kappa,
                ..long.clone()
            });
            let a = &r.acceleration_m_per_s2;
            let spec = rfft(a);
            let df = long.fs_hz / a.len() as f64;
            move |f: f64| {
                // Mean |A| over ±5 % of f.
                let (lo, hi) = ((0.95 * f / df) as usize, (1.05 * f / df) as usize);
                spec[lo..=hi].iter().map(|c| c.norm()).sum::<f64>() / (hi - lo + 1) as f64
            }
        };
        let (with, without) = (amp(0.04), amp(0.0));
        let norm = with(1.0) / without(1.0);
        for f in [5.0, 10.0, 20.0, 40.0] {
            let ratio = with(f) / without(f) / norm;
            let expect = (-std::f64::consts::PI * 0.04 * (f - 1.0)).exp();
            assert!(
                (ratio / expect - 1.0).abs() < 0.05,
                "{f} Hz: ratio {ratio:.4}, e^(-πκΔf) {expect:.4}"
            );
        }
    }
}
