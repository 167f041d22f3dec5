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

/// Zero-phase Butterworth low-pass (|H|² of `order`, i.e. forward-backward) by FFT with
/// `pad` zeros at each end.
pub fn lowpass_zero_phase(x: &[f64], fs: f64, fc: f64, order: u32) -> Vec<f64> {
    use super::fft::{irfft, next_fast_len, rfft};
    let pad = (fs / fc.max(1e-3)).ceil() as usize * 4;
    let n = next_fast_len(x.len() + 2 * pad);
    let mut buf = vec![0.0; n];
    // Hold the end values in the padding so the ends do not ring.
    let (first, last) = (
        x.first().copied().unwrap_or(0.0),
        x.last().copied().unwrap_or(0.0),
    );
    for (i, b) in buf.iter_mut().enumerate() {
        *b = if i < pad {
            first
        } else if i < pad + x.len() {
            x[i - pad]
        } else {
            last
        };
    }
    let mut spec = rfft(&buf);
    for (k, c) in spec.iter_mut().enumerate() {
        let f = k as f64 * fs / n as f64;
        *c *= butterworth_lowpass_gain(f, fc, order).powi(2);
    }
    irfft(&spec, n)[pad..pad + x.len()].to_vec()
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

/// tanh(x), exact to the last bit, skipping libm where the result is ±1.0 in f64
/// (|x| ≥ 19.1 rounds to ±1); the smooth sign used by friction laws on hot paths.
#[inline]
pub fn smooth_sign(x: f64) -> f64 {
    if x.abs() > 20.0 { x.signum() } else { x.tanh() }
}

#[cfg(test)]
mod tests {

    /// Why: the friction fast path must not change any result: it equals libm's tanh bit
    /// for bit everywhere, including around the ±20 switch.
    #[test]
    fn smooth_sign_is_tanh_bit_for_bit() {
        for k in -400_000..=400_000 {
            let x = k as f64 * 1e-4;
            assert_eq!(smooth_sign(x).to_bits(), x.tanh().to_bits(), "x = {x}");
        }
        assert_eq!(smooth_sign(1e300), 1.0);
        assert_eq!(smooth_sign(-1e300), -1.0);
    }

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
