//! Filter responses used for zero-phase (frequency-domain) conditioning, and tapers.

/// Magnitude of an n-th order Butterworth high-pass at `f` with corner `fc`.
pub fn butterworth_highpass_gain(f: f64, fc: f64, order: u32) -> f64 {
    if f <= 0.0 {
        return 0.0;
    }
    let r = (fc / f).powi(2 * order as i32);
    1.0 / (1.0 + r).sqrt()
}

/// Magnitude of an n-th order Butterworth low-pass at `f` with corner `fc`.
pub fn butterworth_lowpass_gain(f: f64, fc: f64, order: u32) -> f64 {
    let r = (f.abs() / fc).powi(2 * order as i32);
    1.0 / (1.0 + r).sqrt()
}

/// Apply a half-cosine (Tukey) taper of `n_taper` samples at both ends, in place.
pub fn cosine_taper(x: &mut [f64], n_taper: usize) {
    let n = x.len();
    let m = n_taper.min(n / 2);
    for i in 0..m {
        let w = 0.5 * (1.0 - (std::f64::consts::PI * i as f64 / m as f64).cos());
        x[i] *= w;
        x[n - 1 - i] *= w;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Butterworth filter is −3 dB at its corner.
    #[test]
    fn butterworth_is_minus_3db_at_corner() {
        let g = butterworth_highpass_gain(0.1, 0.1, 4);
        assert!((20.0 * g.log10() + 3.0103).abs() < 1e-3);
        let g = butterworth_lowpass_gain(50.0, 50.0, 2);
        assert!((20.0 * g.log10() + 3.0103).abs() < 1e-3);
    }

    /// A taper must leave the middle untouched and zero the ends.
    #[test]
    fn taper_zeroes_ends_keeps_middle() {
        let mut x = vec![1.0; 100];
        cosine_taper(&mut x, 10);
        assert_eq!(x[0], 0.0);
        assert_eq!(x[99], 0.0);
        assert_eq!(x[50], 1.0);
    }
}
