//! Real FFT helpers (realfft), unnormalised forward, 1/n-normalised inverse.

use num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use std::sync::{Arc, Mutex, OnceLock};

/// One planner for the whole process: it keeps each length's plan (twiddle factors, whose
/// `sincos` showed in the whole command's profile when every call planned afresh), and a
/// plan made on one thread serves every other (the conditioning's, the design's and the
/// metrics' transforms run side by side, and the reference is analysed on a spare core
/// while the twin runs). A cached plan is the same algorithm, so no result changes by a
/// bit.
fn planner() -> &'static Mutex<RealFftPlanner<f64>> {
    static PLANNER: OnceLock<Mutex<RealFftPlanner<f64>>> = OnceLock::new();
    PLANNER.get_or_init(|| Mutex::new(RealFftPlanner::new()))
}

fn forward_plan(n: usize) -> Arc<dyn RealToComplex<f64>> {
    // A planner poisoned by a panic elsewhere still holds valid plans.
    let mut p = planner().lock().unwrap_or_else(|e| e.into_inner());
    p.plan_fft_forward(n)
}

fn inverse_plan(n: usize) -> Arc<dyn ComplexToReal<f64>> {
    let mut p = planner().lock().unwrap_or_else(|e| e.into_inner());
    p.plan_fft_inverse(n)
}

/// Smallest length ≥ n whose only prime factors are 2, 3 and 5.
pub fn next_fast_len(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut k = m;
        for p in [2, 3, 5] {
            while k.is_multiple_of(p) {
                k /= p;
            }
        }
        if k == 1 {
            return m;
        }
        m += 1;
    }
}

/// Forward real FFT of `x` (length n) → n/2+1 bins.
pub fn rfft(x: &[f64]) -> Vec<Complex64> {
    let n = x.len();
    let fft = forward_plan(n);
    let mut input = x.to_vec();
    let mut out = fft.make_output_vec();
    // Lengths always match the plan, so the only error case cannot occur; fall back to zeros.
    if fft.process(&mut input, &mut out).is_err() {
        out.iter_mut().for_each(|c| *c = Complex64::new(0.0, 0.0));
    }
    out
}

/// Inverse real FFT of n/2+1 bins to a length-`n` signal, normalised so irfft(rfft(x)) = x.
pub fn irfft(spec: &[Complex64], n: usize) -> Vec<f64> {
    let ifft = inverse_plan(n);
    let mut input = spec.to_vec();
    input.resize(n / 2 + 1, Complex64::new(0.0, 0.0));
    // A real signal has real DC and (even n) Nyquist bins.
    input[0].im = 0.0;
    if n.is_multiple_of(2) {
        input[n / 2].im = 0.0;
    }
    let mut out = ifft.make_output_vec();
    if ifft.process(&mut input, &mut out).is_err() {
        out.iter_mut().for_each(|v| *v = 0.0);
    }
    let s = 1.0 / n as f64;
    out.iter_mut().for_each(|v| *v *= s);
    out
}

/// Frequencies (Hz) of the rfft bins for length n at sample rate fs.
pub fn rfft_freqs(n: usize, fs: f64) -> Vec<f64> {
    (0..=n / 2).map(|k| k as f64 * fs / n as f64).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inverse must undo the forward transform or every spectral filter is off.
    #[test]
    fn irfft_inverts_rfft() {
        let x: Vec<f64> = (0..90).map(|i| ((i * i) % 17) as f64 - 8.0).collect();
        let y = irfft(&rfft(&x), x.len());
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-10);
        }
    }

    /// Padding lengths must be FFT-friendly.
    #[test]
    fn next_fast_len_is_5_smooth() {
        assert_eq!(next_fast_len(7), 8);
        assert_eq!(next_fast_len(121), 125);
        assert_eq!(next_fast_len(1), 1);
    }
}
