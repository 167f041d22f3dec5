//! Periodic band-limited random excitation (random-phase multisine): one amplitude on
//! every FFT line of the band (optionally a larger one on the lines below an emphasis
//! corner), random phases, repeated period after period. With segments equal to the
//! period the FRF estimate has no leakage.

use crate::signal::{NoiseRng, irfft};
use num_complex::Complex64;

/// Excitation design.
#[derive(Clone, Debug, PartialEq)]
pub struct ExcitationParams {
    pub fs_hz: f64,
    /// Samples per period (the FRF resolution is fs/period).
    pub period: usize,
    pub periods: usize,
    pub band_lo_hz: f64,
    pub band_hi_hz: f64,
    /// RMS of the valve excitation, V, as a flat spectrum over the band would have it: the
    /// lines' base amplitude. With an emphasis the signal's own rms is higher
    /// ([`excitation_rms`]).
    pub rms_v: f64,
    /// Lines at or below this frequency, Hz, have [`Self::emphasis_gain`] × the base
    /// amplitude (0: none).
    pub emphasis_below_hz: f64,
    /// Amplitude factor of the emphasised lines (1: a flat spectrum).
    pub emphasis_gain: f64,
    pub seed: u64,
}

impl Default for ExcitationParams {
    fn default() -> Self {
        Self {
            fs_hz: 4096.0,
            period: 1 << 15,
            periods: 6,
            band_lo_hz: 0.1,
            band_hi_hz: 200.0,
            rms_v: 0.5,
            emphasis_below_hz: 0.0,
            emphasis_gain: 1.0,
            seed: 7,
        }
    }
}

/// The excitation signal, `periods × period` samples.
pub fn periodic_random(p: &ExcitationParams) -> Vec<f64> {
    let n = p.period;
    let mut rng = NoiseRng::new(p.seed);
    let mut spec = vec![Complex64::new(0.0, 0.0); n / 2 + 1];
    let (mut lines, mut emphasised) = (0usize, 0usize);
    for (k, c) in spec.iter_mut().enumerate().skip(1) {
        let f = k as f64 * p.fs_hz / n as f64;
        let ph = std::f64::consts::TAU * rng.uniform();
        if f >= p.band_lo_hz && f <= p.band_hi_hz && k < n / 2 {
            let a = if f <= p.emphasis_below_hz {
                emphasised += 1;
                p.emphasis_gain
            } else {
                1.0
            };
            *c = Complex64::from_polar(a, ph);
            lines += 1;
        }
    }
    let one = irfft(&spec, n);
    // The rms a flat spectrum of unit lines would have (Parseval: the power is the lines'
    // squared amplitudes summed): the base amplitude is scaled to it, so the emphasis adds
    // to the level (a flat spectrum is scaled by its own rms, exactly as before).
    let g2 = p.emphasis_gain * p.emphasis_gain;
    let power = (lines - emphasised) as f64 + emphasised as f64 * g2;
    let rms = excitation_rms(&one);
    let flat_rms = if power > 0.0 {
        rms * (lines as f64 / power).sqrt()
    } else {
        0.0
    };
    let s = if flat_rms > 0.0 {
        p.rms_v / flat_rms
    } else {
        0.0
    };
    (0..n * p.periods).map(|i| one[i % n] * s).collect()
}

/// The rms of an excitation signal, V (over whole periods: the signal's own level, the
/// emphasis included).
pub fn excitation_rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The excitation is periodic, has the requested RMS and no content out of band.
    #[test]
    fn excitation_is_periodic_band_limited_with_rms() {
        let p = ExcitationParams {
            period: 4096,
            periods: 2,
            band_lo_hz: 10.0,
            band_hi_hz: 100.0,
            ..Default::default()
        };
        let x = periodic_random(&p);
        assert_eq!(x.len(), 8192);
        assert!((x[5] - x[5 + 4096]).abs() < 1e-12);
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
        assert!((rms - 0.5).abs() < 1e-9);
        let spec = crate::signal::rfft(&x[..4096]);
        assert!(spec[5].norm() < 1e-9, "5 Hz is out of band");
        assert!(spec[50].norm() > 1.0, "50 Hz is in band");
    }

    /// An emphasis multiplies the lines below its corner by its gain and leaves the
    /// others at the flat excitation's amplitude, so the level above the corner (and the
    /// coherence there) is what the flat excitation of the same `rms_v` gives.
    #[test]
    fn an_emphasis_raises_the_lines_below_its_corner_and_leaves_the_rest() {
        let flat = ExcitationParams {
            period: 4096,
            periods: 1,
            band_lo_hz: 1.0,
            band_hi_hz: 200.0,
            rms_v: 0.25,
            ..Default::default()
        };
        let shaped = ExcitationParams {
            emphasis_below_hz: 20.0,
            emphasis_gain: 8.0,
            ..flat.clone()
        };
        let (a, b) = (periodic_random(&flat), periodic_random(&shaped));
        let (sa, sb) = (crate::signal::rfft(&a), crate::signal::rfft(&b));
        // 1 Hz lines: 1 … 20 emphasised, 21 … 200 not.
        for k in [1usize, 10, 20] {
            assert!((sb[k].norm() / sa[k].norm() - 8.0).abs() < 1e-9, "line {k}");
        }
        for k in [21usize, 50, 200] {
            assert!((sb[k].norm() / sa[k].norm() - 1.0).abs() < 1e-9, "line {k}");
        }
        // Parseval: 20 lines at 64× the power, 180 at 1×, of 200.
        let want = 0.25 * ((20.0 * 64.0 + 180.0) / 200.0f64).sqrt();
        assert!((excitation_rms(&b) - want).abs() < 1e-9 * want);
        assert!((excitation_rms(&a) - 0.25).abs() < 1e-9);
    }
}
