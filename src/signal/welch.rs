//! Welch-averaged auto and cross spectra (one-sided, density in units²/Hz).
//!
//! With a periodic excitation whose period equals the segment length, a rectangular
//! window and no overlap give leakage-free estimates; for aperiodic data use Hann with
//! 50 % overlap.

use super::fft::rfft;
use num_complex::Complex64;

/// Segment window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Window {
    Rectangular,
    Hann,
}

/// Periodic Hann window of length n.
pub fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| 0.5 * (1.0 - (std::f64::consts::TAU * i as f64 / n as f64).cos()))
        .collect()
}

/// Averaged spectra of one input `x` against several outputs.
#[derive(Clone, Debug)]
pub struct CrossSpectra {
    pub frequency_hz: Vec<f64>,
    /// S_xx (real, ≥ 0).
    pub sxx: Vec<f64>,
    /// S_xy for each output, conj(X)·Y averaged.
    pub sxy: Vec<Vec<Complex64>>,
    /// S_yy for each output.
    pub syy: Vec<Vec<f64>>,
    pub segments: usize,
}

impl CrossSpectra {
    /// H1 estimate y/x for output `j`.
    pub fn h1(&self, j: usize) -> Vec<Complex64> {
        self.sxy[j]
            .iter()
            .zip(&self.sxx)
            .map(|(s, &p)| {
                if p > 0.0 {
                    s / p
                } else {
                    Complex64::new(0.0, 0.0)
                }
            })
            .collect()
    }

    /// Ordinary coherence between x and output `j`.
    pub fn coherence(&self, j: usize) -> Vec<f64> {
        self.sxy[j]
            .iter()
            .zip(&self.sxx)
            .zip(&self.syy[j])
            .map(|((s, &p), &q)| {
                if p > 0.0 && q > 0.0 {
                    (s.norm_sqr() / (p * q)).min(1.0)
                } else {
                    0.0
                }
            })
            .collect()
    }
}

/// Welch cross spectra of `x` against each of `ys` (all the same length).
pub fn cross_spectra(
    x: &[f64],
    ys: &[&[f64]],
    fs: f64,
    seg_len: usize,
    overlap: usize,
    window: Window,
) -> CrossSpectra {
    let w: Vec<f64> = match window {
        Window::Rectangular => vec![1.0; seg_len],
        Window::Hann => hann(seg_len),
    };
    let u: f64 = w.iter().map(|v| v * v).sum();
    let nb = seg_len / 2 + 1;
    let mut sxx = vec![0.0; nb];
    let mut sxy = vec![vec![Complex64::new(0.0, 0.0); nb]; ys.len()];
    let mut syy = vec![vec![0.0; nb]; ys.len()];
    let step = seg_len.saturating_sub(overlap).max(1);
    let mut segments = 0;
    let mut start = 0;
    let n = ys.iter().fold(x.len(), |m, y| m.min(y.len()));
    let mut buf = vec![0.0; seg_len];
    while start + seg_len <= n {
        for i in 0..seg_len {
            buf[i] = x[start + i] * w[i];
        }
        let xf = rfft(&buf);
        for (k, c) in xf.iter().enumerate() {
            sxx[k] += c.norm_sqr();
        }
        for (j, y) in ys.iter().enumerate() {
            for i in 0..seg_len {
                buf[i] = y[start + i] * w[i];
            }
            let yf = rfft(&buf);
            for k in 0..nb {
                sxy[j][k] += xf[k].conj() * yf[k];
                syy[j][k] += yf[k].norm_sqr();
            }
        }
        segments += 1;
        start += step;
    }
    // One-sided density scaling: 2/(fs·Σw²) except DC and Nyquist.
    let scale = |k: usize| {
        let one_sided = if k == 0 || (seg_len.is_multiple_of(2) && k == nb - 1) {
            1.0
        } else {
            2.0
        };
        one_sided / (fs * u * segments.max(1) as f64)
    };
    for k in 0..nb {
        let s = scale(k);
        sxx[k] *= s;
        for j in 0..ys.len() {
            sxy[j][k] *= s;
            syy[j][k] *= s;
        }
    }
    CrossSpectra {
        frequency_hz: (0..nb).map(|k| k as f64 * fs / seg_len as f64).collect(),
        sxx,
        sxy,
        syy,
        segments,
    }
}

/// One-sided Welch PSD of `x` with Hann segments of `segment` samples and 50 % overlap:
/// (frequencies, Hz; density, units²/Hz).
pub fn psd(x: &[f64], fs: f64, segment: usize) -> (Vec<f64>, Vec<f64>) {
    let seg = segment.min(x.len()).max(16);
    let s = cross_spectra(x, &[x], fs, seg, seg / 2, Window::Hann);
    (s.frequency_hz, s.sxx)
}

#[cfg(test)]
mod tests {

    /// Why: a PSD must integrate to the signal's variance (Parseval), or every spectrum
    /// plotted from it is mis-scaled.
    #[test]
    fn psd_integrates_to_the_variance() {
        let fs = 1000.0;
        let mut rng = crate::signal::NoiseRng::new(3);
        let x: Vec<f64> = (0..200_000).map(|_| rng.normal()).collect();
        let (f, p) = super::psd(&x, fs, 1024);
        let df = f[1] - f[0];
        let var: f64 = p.iter().sum::<f64>() * df;
        assert!((var - 1.0).abs() < 0.03, "∫PSD = {var}");
    }

    use super::*;
    use crate::signal::NoiseRng;

    /// Parseval: the PSD of white noise integrates to its variance.
    #[test]
    fn psd_of_white_noise_integrates_to_variance() {
        let mut r = NoiseRng::new(3);
        let fs = 1000.0;
        let x: Vec<f64> = (0..200_000).map(|_| 2.0 * r.normal()).collect();
        let s = cross_spectra(&x, &[&x], fs, 1024, 512, Window::Hann);
        let df = fs / 1024.0;
        let var: f64 = s.sxx.iter().sum::<f64>() * df;
        assert!((var - 4.0).abs() / 4.0 < 0.02, "var {var}");
    }

    /// H1 of a pure delay of one sample is e^{-jωT}, coherence 1.
    #[test]
    fn h1_recovers_a_one_sample_delay() {
        let mut r = NoiseRng::new(5);
        let x: Vec<f64> = (0..65_536).map(|_| r.normal()).collect();
        let mut y = vec![0.0; x.len()];
        y[1..].copy_from_slice(&x[..x.len() - 1]);
        let s = cross_spectra(&x, &[&y], 100.0, 256, 128, Window::Hann);
        let h = s.h1(0);
        let c = s.coherence(0);
        let k = 64; // 25 Hz
        let expect = -std::f64::consts::TAU * 25.0 / 100.0;
        assert!((h[k].arg() - expect).abs() < 0.02, "{}", h[k].arg());
        assert!((h[k].norm() - 1.0).abs() < 0.02);
        assert!(c[k] > 0.98);
    }
}
