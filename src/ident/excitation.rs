//! Periodic band-limited random excitation (random-phase multisine): a flat amplitude
//! spectrum on every FFT line of the band, random phases, repeated period after period.
//! With segments equal to the period the FRF estimate has no leakage.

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
    /// RMS of the valve excitation, V.
    pub rms_v: f64,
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
            seed: 7,
        }
    }
}

/// The excitation signal, `periods × period` samples.
pub fn periodic_random(p: &ExcitationParams) -> Vec<f64> {
    let n = p.period;
    let mut rng = NoiseRng::new(p.seed);
    let mut spec = vec![Complex64::new(0.0, 0.0); n / 2 + 1];
    for (k, c) in spec.iter_mut().enumerate().skip(1) {
        let f = k as f64 * p.fs_hz / n as f64;
        let ph = std::f64::consts::TAU * rng.uniform();
        if f >= p.band_lo_hz && f <= p.band_hi_hz && k < n / 2 {
            *c = Complex64::from_polar(1.0, ph);
        }
    }
    let one = irfft(&spec, n);
    let rms = (one.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let s = if rms > 0.0 { p.rms_v / rms } else { 0.0 };
    (0..n * p.periods).map(|i| one[i % n] * s).collect()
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
}
