//! Tracking metrics of achieved vs reference table acceleration (RTHS benchmark's J1–J3
//! plus peak and correlation).

use super::fft::{irfft, next_fast_len, rfft};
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
    TrackingMetrics {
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
