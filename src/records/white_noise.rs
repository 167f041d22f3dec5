//! The embedded broadband test motion: band-limited white noise, the random test a lab
//! runs on a specimen before and after each record to follow its frequencies and damping.
//! Unlike any earthquake record it is flat up to its upper band edge, so it meets the
//! table's oil column with full strength.

use super::Record;
use crate::signal::{NoiseRng, irfft, rfft};

/// Broadband test parameters (defaults: 0.5–30 Hz, 30 s, 0.05 g rms).
#[derive(Clone, Debug, PartialEq)]
pub struct WhiteNoiseParams {
    pub seed: u64,
    pub fs_hz: f64,
    pub duration_s: f64,
    /// Pass band, Hz: the Fourier amplitude is flat inside and zero outside.
    pub band_hz: (f64, f64),
    /// Raised-cosine ramp in and out, s.
    pub ramp_s: f64,
    /// RMS acceleration between the ramps, m/s².
    pub rms_m_per_s2: f64,
}

impl Default for WhiteNoiseParams {
    fn default() -> Self {
        Self {
            seed: 1,
            fs_hz: 200.0,
            duration_s: 30.0,
            band_hz: (0.5, 30.0),
            ramp_s: 2.0,
            rms_m_per_s2: 0.05 * super::G,
        }
    }
}

/// Generate the broadband test motion.
pub fn white_noise_motion(p: &WhiteNoiseParams) -> Record {
    let n = (p.duration_s * p.fs_hz).round().max(2.0) as usize;
    let mut rng = NoiseRng::new(p.seed);
    let w: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
    let mut spec = rfft(&w);
    let df = p.fs_hz / n as f64;
    for (k, c) in spec.iter_mut().enumerate() {
        let f = k as f64 * df;
        if f < p.band_hz.0 || f > p.band_hz.1 {
            *c *= 0.0;
        }
    }
    let x = irfft(&spec, n);
    let ramp = (p.ramp_s * p.fs_hz).round() as usize;
    let mut a: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let edge = i.min(n - 1 - i);
            let e = if edge < ramp {
                0.5 - 0.5 * (std::f64::consts::PI * edge as f64 / ramp as f64).cos()
            } else {
                1.0
            };
            e * v
        })
        .collect();
    let strong = &a[ramp.min(n / 2)..n - ramp.min(n / 2)];
    let rms = (strong.iter().map(|v| v * v).sum::<f64>() / strong.len().max(1) as f64).sqrt();
    if rms > 0.0 {
        let s = p.rms_m_per_s2 / rms;
        a.iter_mut().for_each(|v| *v *= s);
    }
    Record {
        name: "white-noise".into(),
        source: "embedded".into(),
        description: format!(
            "band-limited white noise {}–{} Hz, {} s, {:.3} g rms, seed {}",
            p.band_hz.0,
            p.band_hz.1,
            p.duration_s,
            p.rms_m_per_s2 / super::G,
            p.seed
        ),
        dt_s: 1.0 / p.fs_hz,
        acceleration_m_per_s2: a,
        note: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: a broadband test must be what it says: flat in its band (the smoothed Fourier
    /// amplitude over ±15 % of 1, 5, 15 and 26 Hz within 10 % of the band's mean), nothing outside it,
    /// its rms as asked, and the same numbers for the same seed.
    #[test]
    fn white_noise_is_flat_in_its_band_and_empty_outside() {
        let p = WhiteNoiseParams {
            duration_s: 400.0,
            ..Default::default()
        };
        let r = white_noise_motion(&p);
        assert_eq!(r, white_noise_motion(&p));
        assert_ne!(
            r.acceleration_m_per_s2,
            white_noise_motion(&WhiteNoiseParams {
                seed: 2,
                ..p.clone()
            })
            .acceleration_m_per_s2
        );
        let a = &r.acceleration_m_per_s2;
        let ramp = (p.ramp_s * p.fs_hz) as usize;
        let strong = &a[ramp..a.len() - ramp];
        let rms = (strong.iter().map(|v| v * v).sum::<f64>() / strong.len() as f64).sqrt();
        assert!((rms / p.rms_m_per_s2 - 1.0).abs() < 1e-9, "rms {rms}");
        let spec = rfft(a);
        let df = p.fs_hz / a.len() as f64;
        let mean = |lo: f64, hi: f64| {
            let (i, j) = ((lo / df) as usize, (hi / df) as usize);
            spec[i..=j].iter().map(|c| c.norm()).sum::<f64>() / (j - i + 1) as f64
        };
        let band = mean(0.6, 29.9);
        for f in [1.0, 5.0, 15.0, 26.0] {
            let m = mean(0.85 * f, 1.15 * f);
            assert!((m / band - 1.0).abs() < 0.1, "{f} Hz: {m} against {band}");
        }
        // Outside the band only the ramps' leakage: below 1 % of the band's level.
        assert!(mean(35.0, 90.0) < 0.01 * band && mean(0.0, 0.3) < 0.05 * band);
    }
}
