//! Tracking metrics of achieved vs reference table acceleration (RTHS benchmark's J1–J3
//! plus peak and correlation).

use super::fft::{irfft, next_fast_len, rfft};
use super::welch::{Window, cross_spectra};
use nalgebra::{Matrix2, Vector2};
use serde::Serialize;

/// Tracking metrics of `achieved` against `reference`.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct TrackingMetrics {
    /// Lag of achieved behind reference at the peak of the cross-correlation (ms).
    pub j1_delay_ms: f64,
    /// 100·σ(e)/σ(r) (%).
    pub j2_nrmse_pct: f64,
    /// 100·max|e|/max|r| (%).
    pub j3_peak_error_pct: f64,
    /// 100·(max|a| − max|r|)/max|r| (%).
    pub pga_error_pct: f64,
    /// Pearson correlation of achieved and reference.
    pub correlation: f64,
    /// Peak |reference| (m/s²).
    pub reference_peak: f64,
    /// Peak |achieved| (m/s²).
    pub achieved_peak: f64,
    /// Band average of |10·log10(P_a/P_r)| of the acceleration PSDs, 1–10 Hz (dB).
    pub psd_error_db_1_10hz: f64,
    /// Same, 10–50 Hz (dB) — where displacement feedback's "pitching" shows.
    pub psd_error_db_10_50hz: f64,
    /// Min and max over 1.3–33 Hz of the ratio of 5 %-damped pseudo-acceleration spectra.
    pub rs_ratio_min: f64,
    pub rs_ratio_max: f64,
}

/// Band-averaged |dB| difference of two PSDs over [lo, hi] Hz. A floor of 1e-6 of the
/// reference's peak density keeps bins without reference content finite.
pub fn psd_error_db(reference: &[f64], achieved: &[f64], fs: f64, lo: f64, hi: f64) -> f64 {
    let seg = (2.0 * fs).round() as usize;
    let seg = seg.min(reference.len()).max(16);
    let s = cross_spectra(reference, &[achieved], fs, seg, seg / 2, Window::Hann);
    let floor = 1e-6 * s.sxx.iter().cloned().fold(0.0, f64::max);
    let (mut sum, mut n) = (0.0, 0usize);
    for (k, &f) in s.frequency_hz.iter().enumerate() {
        if f >= lo && f <= hi {
            sum += (10.0 * ((s.syy[0][k] + floor) / (s.sxx[k] + floor)).log10()).abs();
            n += 1;
        }
    }
    if n == 0 { f64::NAN } else { sum / n as f64 }
}

/// 5 %-damped (or `zeta`) pseudo-acceleration response spectrum ω²·max|x| of ground
/// acceleration `a` at frequencies `f_hz`; exact discrete SDOF transition with the input
/// held over each sample.
pub fn response_spectrum(a: &[f64], fs: f64, f_hz: &[f64], zeta: f64) -> Vec<f64> {
    let dt = 1.0 / fs;
    f_hz.iter()
        .map(|&f| {
            let w = std::f64::consts::TAU * f;
            let am = Matrix2::new(0.0, 1.0, -w * w, -2.0 * zeta * w);
            let phi = (am * dt).exp();
            // Γ = A⁻¹(Φ − I)B with B = (0, −1).
            let gamma = am
                .try_inverse()
                .map(|ai| ai * (phi - Matrix2::identity()) * Vector2::new(0.0, -1.0))
                .unwrap_or_else(|| Vector2::new(0.0, -dt));
            let mut x = Vector2::zeros();
            let mut peak: f64 = 0.0;
            for &ag in a {
                x = phi * x + gamma * ag;
                peak = peak.max(x[0].abs());
            }
            w * w * peak
        })
        .collect()
}

/// Log-spaced frequencies from lo to hi (n points).
pub fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n.max(2) - 1) as f64))
        .collect()
}

fn std_dev(x: &[f64]) -> f64 {
    let n = x.len().max(1) as f64;
    let m = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt()
}

fn peak(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// Lag (samples, sub-sample by parabolic interpolation) of `y` behind `x` at the peak of
/// their cross-correlation, searched within ±max_lag.
pub fn xcorr_lag(x: &[f64], y: &[f64], max_lag: usize) -> f64 {
    let n = x.len().min(y.len());
    if n < 3 {
        return 0.0;
    }
    let len = next_fast_len(2 * n);
    let mut xp = x[..n].to_vec();
    xp.resize(len, 0.0);
    let mut yp = y[..n].to_vec();
    yp.resize(len, 0.0);
    let xf = rfft(&xp);
    let yf = rfft(&yp);
    let prod: Vec<_> = xf.iter().zip(&yf).map(|(a, b)| a.conj() * b).collect();
    let r = irfft(&prod, len); // r[k] = Σ x[i] y[i+k]
    let at = |lag: i64| -> f64 {
        let idx = if lag >= 0 {
            lag as usize
        } else {
            (len as i64 + lag) as usize
        };
        r[idx]
    };
    let ml = max_lag.min(n - 2) as i64;
    let mut best = 0i64;
    for lag in -ml..=ml {
        if at(lag) > at(best) {
            best = lag;
        }
    }
    if best.abs() < ml {
        let (a, b, c) = (at(best - 1), at(best), at(best + 1));
        let den = a - 2.0 * b + c;
        if den.abs() > 0.0 {
            return best as f64 + 0.5 * (a - c) / den;
        }
    }
    best as f64
}

/// Compute the tracking metrics at sample rate `fs`.
pub fn tracking_metrics(reference: &[f64], achieved: &[f64], fs: f64) -> TrackingMetrics {
    let n = reference.len().min(achieved.len());
    let r = &reference[..n];
    let a = &achieved[..n];
    let e: Vec<f64> = a.iter().zip(r).map(|(x, y)| x - y).collect();
    let sr = std_dev(r);
    let sa = std_dev(a);
    let pr = peak(r);
    let pa = peak(a);
    let mr = r.iter().sum::<f64>() / n.max(1) as f64;
    let ma = a.iter().sum::<f64>() / n.max(1) as f64;
    let cov = r
        .iter()
        .zip(a)
        .map(|(x, y)| (x - mr) * (y - ma))
        .sum::<f64>()
        / n.max(1) as f64;
    let lag = xcorr_lag(r, a, (0.5 * fs) as usize);
    let pct = |num: f64, den: f64| {
        if den > 0.0 {
            100.0 * num / den
        } else {
            f64::NAN
        }
    };
    let fr = log_space(1.3, 33.0, 40);
    let rs_r = response_spectrum(r, fs, &fr, 0.05);
    let rs_a = response_spectrum(a, fs, &fr, 0.05);
    let ratios: Vec<f64> = rs_a.iter().zip(&rs_r).map(|(x, y)| x / y).collect();
    TrackingMetrics {
        psd_error_db_1_10hz: psd_error_db(r, a, fs, 1.0, 10.0),
        psd_error_db_10_50hz: psd_error_db(r, a, fs, 10.0, 50.0),
        rs_ratio_min: ratios.iter().cloned().fold(f64::INFINITY, f64::min),
        rs_ratio_max: ratios.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        j1_delay_ms: 1000.0 * lag / fs,
        j2_nrmse_pct: pct(std_dev(&e), sr),
        j3_peak_error_pct: pct(peak(&e), pr),
        pga_error_pct: pct(pa - pr, pr),
        correlation: if sr > 0.0 && sa > 0.0 {
            cov / (sr * sa)
        } else {
            f64::NAN
        },
        reference_peak: pr,
        achieved_peak: pa,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chirpish(n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 1000.0;
                (6.0 * t).sin() + 0.5 * (37.0 * t).sin() + 0.2 * (91.0 * t * (1.0 + t)).sin()
            })
            .collect()
    }

    /// J1 must read a known delay; J2 = 0 for a perfect copy.
    #[test]
    fn j1_measures_a_known_delay_and_j2_is_zero_for_a_copy() {
        let r = chirpish(4000);
        let m = tracking_metrics(&r, &r, 1000.0);
        assert!(m.j2_nrmse_pct.abs() < 1e-12);
        assert!(m.j1_delay_ms.abs() < 1e-9);
        let mut d = vec![0.0; 4000];
        d[7..].copy_from_slice(&r[..4000 - 7]);
        let m = tracking_metrics(&r, &d, 1000.0);
        assert!((m.j1_delay_ms - 7.0).abs() < 0.05, "{}", m.j1_delay_ms);
    }

    /// A 5 %-damped SDOF driven at resonance by a long sine reaches the steady amplitude
    /// 1/(2ζ): the response spectrum integrator is right.
    #[test]
    fn response_spectrum_matches_resonant_amplification() {
        let fs = 2000.0;
        let a: Vec<f64> = (0..(60.0 * fs) as usize)
            .map(|i| (std::f64::consts::TAU * 5.0 * i as f64 / fs).sin())
            .collect();
        let rs = response_spectrum(&a, fs, &[5.0], 0.05);
        assert!((rs[0] - 10.0).abs() / 10.0 < 0.01, "{}", rs[0]);
    }

    /// Identical signals have 0 dB PSD error; a 2× gain has 6.02 dB.
    #[test]
    fn psd_error_of_a_gain_is_its_db() {
        let mut rng = crate::signal::NoiseRng::new(9);
        let r: Vec<f64> = (0..20_000).map(|_| rng.normal()).collect();
        assert!(psd_error_db(&r, &r, 1000.0, 1.0, 10.0).abs() < 1e-9);
        let a: Vec<f64> = r.iter().map(|v| 2.0 * v).collect();
        assert!((psd_error_db(&r, &a, 1000.0, 1.0, 10.0) - 6.0206).abs() < 0.05);
    }

    /// J2 of a 10 % gain error is 10 %.
    #[test]
    fn j2_of_a_gain_error_equals_the_error() {
        let r = chirpish(4000);
        let a: Vec<f64> = r.iter().map(|v| 1.1 * v).collect();
        let m = tracking_metrics(&r, &a, 1000.0);
        assert!((m.j2_nrmse_pct - 10.0).abs() < 1e-9);
        assert!((m.pga_error_pct - 10.0).abs() < 1e-9);
        assert!((m.correlation - 1.0).abs() < 1e-12);
    }
}
