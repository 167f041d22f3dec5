//! Tracking metrics of achieved vs reference table acceleration (RTHS benchmark's J1–J3
//! plus peak and correlation).

use super::fft::{irfft, next_fast_len, rfft};
use super::welch::{Window, cross_spectra};
use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;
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
    /// Band average of |10·log10(P_a/P_r)| of the acceleration PSDs, 1–10 Hz, over the
    /// lines where the reference has content (≥ −40 dB of its peak density) (dB).
    pub psd_error_db_1_10hz: f64,
    /// Same, 10–50 Hz (dB) — where displacement feedback's "pitching" shows. 0 when the
    /// reference has no content there.
    pub psd_error_db_10_50hz: f64,
    /// RMS of the achieved acceleration on the lines where the reference has no content,
    /// as % of σ(r): energy the table adds outside the record's band.
    pub out_of_band_pct: f64,
    /// J2 split by frequency band of the error: 100·σ(e_band)/σ(r) per band of
    /// [`J2_BANDS_HZ`] (their squares add up to J2²).
    pub j2_band_pct: Vec<f64>,
    /// Each band's share of the error variance σ(e)², %.
    pub j2_band_share_pct: Vec<f64>,
    /// Min and max over 1.3–33 Hz of the ratio of 5 %-damped pseudo-acceleration spectra.
    pub rs_ratio_min: f64,
    pub rs_ratio_max: f64,
}

/// Band edges of the J2 split, Hz: < 2, 2–10, 10–20, 20–35, > 35 Hz.
pub const J2_BANDS_HZ: [(f64, f64); 5] = [
    (0.0, 2.0),
    (2.0, 10.0),
    (10.0, 20.0),
    (20.0, 35.0),
    (35.0, f64::INFINITY),
];

/// A line of the reference PSD "has content" at or above this fraction of its peak (−40 dB).
pub const CONTENT_FLOOR: f64 = 1e-4;

/// Welch PSDs (Hann, 2 s segments, 50 % overlap) of reference and achieved.
fn psds(reference: &[f64], achieved: &[f64], fs: f64) -> super::welch::CrossSpectra {
    let seg = (2.0 * fs).round() as usize;
    let seg = seg.min(reference.len()).max(16);
    cross_spectra(reference, &[achieved], fs, seg, seg / 2, Window::Hann)
}

fn psd_error_from(s: &super::welch::CrossSpectra, lo: f64, hi: f64) -> f64 {
    let peak = s.sxx.iter().cloned().fold(0.0, f64::max);
    let floor = 1e-6 * peak;
    let (mut sum, mut n) = (0.0, 0usize);
    for (k, &f) in s.frequency_hz.iter().enumerate() {
        if f >= lo && f <= hi && s.sxx[k] >= CONTENT_FLOOR * peak && peak > 0.0 {
            sum += (10.0 * ((s.syy[0][k] + floor) / (s.sxx[k] + floor)).log10()).abs();
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// Band-averaged |dB| difference of two PSDs over [lo, hi] Hz, on the lines where the
/// reference has content (PSD ≥ [`CONTENT_FLOOR`] × its peak); 0 if there are none.
pub fn psd_error_db(reference: &[f64], achieved: &[f64], fs: f64, lo: f64, hi: f64) -> f64 {
    psd_error_from(&psds(reference, achieved, fs), lo, hi)
}

/// RMS of `achieved` on the lines where the reference has no content, as % of σ(r).
fn out_of_band_from(s: &super::welch::CrossSpectra) -> f64 {
    let peak = s.sxx.iter().cloned().fold(0.0, f64::max);
    let (mut out, mut tot) = (0.0, 0.0);
    for k in 1..s.frequency_hz.len() {
        tot += s.sxx[k];
        if s.sxx[k] < CONTENT_FLOOR * peak {
            out += s.syy[0][k];
        }
    }
    if tot > 0.0 {
        100.0 * (out / tot).sqrt()
    } else {
        0.0
    }
}

/// σ of `e` per band of [`J2_BANDS_HZ`] by Parseval on its FFT (mean removed), so the
/// squares add up to the variance of `e`.
pub fn band_rms(e: &[f64], fs: f64) -> [f64; 5] {
    let n = e.len();
    let mut out = [0.0; 5];
    if n < 2 {
        return out;
    }
    let m = e.iter().sum::<f64>() / n as f64;
    let x: Vec<f64> = e.iter().map(|v| v - m).collect();
    let spec = rfft(&x);
    for (k, c) in spec.iter().enumerate().skip(1) {
        let f = k as f64 * fs / n as f64;
        // One-sided: every bin but Nyquist stands for two.
        let w = if 2 * k == n { 1.0 } else { 2.0 };
        let p = w * c.norm_sqr() / (n as f64 * n as f64);
        if let Some(b) = J2_BANDS_HZ.iter().position(|(lo, hi)| f >= *lo && f < *hi) {
            out[b] += p;
        }
    }
    out.map(f64::sqrt)
}

/// 5 %-damped (or `zeta`) pseudo-acceleration response spectrum ω²·max|x| of ground
/// acceleration `a` at frequencies `f_hz`; exact discrete SDOF transition with the input
/// held over each sample.
pub fn response_spectrum(a: &[f64], fs: f64, f_hz: &[f64], zeta: f64) -> Vec<f64> {
    // Oscillators in groups of OSC_GROUP, each group in one pass over the record: their
    // recursions are independent, so the core overlaps them (one alone waits on its own
    // multiply-add chain). Each oscillator computes exactly what it did alone.
    f_hz.par_chunks(OSC_GROUP)
        .flat_map_iter(|group| oscillator_peaks(a, 1.0 / fs, group, zeta))
        .collect()
}

/// Oscillators a response spectrum runs side by side in one pass.
const OSC_GROUP: usize = 4;

/// Discrete oscillator x⁺ = Φx + Γa (ZOH) at `f` Hz: (Φ, Γ).
fn oscillator(f: f64, dt: f64, zeta: f64) -> (Matrix2<f64>, Vector2<f64>) {
    let w = std::f64::consts::TAU * f;
    let am = Matrix2::new(0.0, 1.0, -w * w, -2.0 * zeta * w);
    let phi = (am * dt).exp();
    // Γ = A⁻¹(Φ − I)B with B = (0, −1).
    let gamma = am
        .try_inverse()
        .map(|ai| ai * (phi - Matrix2::identity()) * Vector2::new(0.0, -1.0))
        .unwrap_or_else(|| Vector2::new(0.0, -dt));
    (phi, gamma)
}

/// Peak pseudo-acceleration ω²·max|x| of each oscillator of `group` (at most
/// [`OSC_GROUP`]) under ground acceleration `a`; x⁺ = Φx + Γa entry by entry as
/// nalgebra's `phi * x + gamma * a` forms it.
fn oscillator_peaks(a: &[f64], dt: f64, group: &[f64], zeta: f64) -> Vec<f64> {
    let mut p = [[0.0f64; 6]; OSC_GROUP];
    for (pk, &f) in p.iter_mut().zip(group) {
        let (phi, g) = oscillator(f, dt, zeta);
        *pk = [
            phi[(0, 0)],
            phi[(0, 1)],
            phi[(1, 0)],
            phi[(1, 1)],
            g[0],
            g[1],
        ];
    }
    let mut x = [[0.0f64; 2]; OSC_GROUP];
    let mut peak = [0.0f64; OSC_GROUP];
    for &ag in a {
        for k in 0..OSC_GROUP {
            let [p00, p01, p10, p11, g0, g1] = p[k];
            let [x0, x1] = x[k];
            x[k] = [p00 * x0 + p01 * x1 + g0 * ag, p10 * x0 + p11 * x1 + g1 * ag];
            peak[k] = peak[k].max(x[k][0].abs());
        }
    }
    group
        .iter()
        .zip(peak)
        .map(|(&f, pk)| {
            let w = std::f64::consts::TAU * f;
            w * w * pk
        })
        .collect()
}

/// Log-spaced frequencies from lo to hi (n points).
pub fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n.max(2) - 1) as f64))
        .collect()
}

/// Standard deviation about the mean (population, 1/n).
pub fn std_dev(x: &[f64]) -> f64 {
    let n = x.len().max(1) as f64;
    let m = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// Median of a list (NaN when empty).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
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
    xcorr_lag_from(&padded_spectrum(&x[..n]), y, n, max_lag)
}

/// The spectrum of `x` zero-padded to the cross-correlation's length for its own length.
fn padded_spectrum(x: &[f64]) -> Vec<num_complex::Complex64> {
    let mut xp = x.to_vec();
    xp.resize(next_fast_len(2 * x.len()), 0.0);
    rfft(&xp)
}

/// [`xcorr_lag`] of `x` (through its [`padded_spectrum`] `xf`, n samples) and `y`.
fn xcorr_lag_from(xf: &[num_complex::Complex64], y: &[f64], n: usize, max_lag: usize) -> f64 {
    let len = next_fast_len(2 * n);
    let mut yp = y[..n].to_vec();
    yp.resize(len, 0.0);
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
/// J2 alone: the RMS of the error over the standard deviation of the reference, % (the
/// same figure, to the bit, as [`tracking_metrics`]' `j2_nrmse_pct`).
pub fn j2_nrmse_pct(reference: &[f64], achieved: &[f64]) -> f64 {
    let n = reference.len().min(achieved.len());
    let (r, a) = (&reference[..n], &achieved[..n]);
    let e: Vec<f64> = a.iter().zip(r).map(|(x, y)| x - y).collect();
    let sr = std_dev(r);
    if sr > 0.0 {
        100.0 * std_dev(&e) / sr
    } else {
        f64::NAN
    }
}

pub fn tracking_metrics(reference: &[f64], achieved: &[f64], fs: f64) -> TrackingMetrics {
    tracking_metrics_with(reference, achieved, fs, None)
}

/// What the tracking metrics compute from the reference alone (its response spectrum and
/// padded spectrum), made before the run ends, e.g. on a spare core while the twin runs.
/// [`tracking_metrics_with`] uses it only for the very reference (same samples, bit for
/// bit, and rate) and otherwise computes afresh, so the metrics are the same either way.
#[derive(Clone, Debug)]
pub struct ReferenceAnalysis {
    reference: Vec<f64>,
    fs: f64,
    rs: Vec<f64>,
    spectrum: Vec<num_complex::Complex64>,
}

/// Response spectrum frequencies of the tracking metrics, Hz.
fn rs_frequencies() -> Vec<f64> {
    log_space(1.3, 33.0, 40)
}

/// Response-spectrum damping of the tracking metrics.
const RS_ZETA: f64 = 0.05;

impl ReferenceAnalysis {
    /// The analysis of `reference` at `fs` Hz, on the calling thread alone.
    pub fn new(reference: &[f64], fs: f64) -> Self {
        let rs = rs_frequencies()
            .chunks(OSC_GROUP)
            .flat_map(|g| oscillator_peaks(reference, 1.0 / fs, g, RS_ZETA))
            .collect();
        let spectrum = if reference.len() >= 3 {
            padded_spectrum(reference)
        } else {
            Vec::new()
        };
        Self {
            reference: reference.to_vec(),
            fs,
            rs,
            spectrum,
        }
    }

    fn is_for(&self, reference: &[f64], fs: f64) -> bool {
        self.fs.to_bits() == fs.to_bits()
            && self.reference.len() == reference.len()
            && self
                .reference
                .iter()
                .zip(reference)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

/// [`tracking_metrics`], taking what `pre` holds when it was made for this reference.
pub fn tracking_metrics_with(
    reference: &[f64],
    achieved: &[f64],
    fs: f64,
    pre: Option<&ReferenceAnalysis>,
) -> TrackingMetrics {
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
    // The independent parts side by side (each computes what it did alone).
    let fr = rs_frequencies();
    let pre = pre.filter(|p| p.is_for(r, fs));
    let max_lag = (0.5 * fs) as usize;
    let ((lag, bands), ((rs_r, rs_a), spectra)) = rayon::join(
        || {
            rayon::join(
                || match pre {
                    Some(p) if n >= 3 => xcorr_lag_from(&p.spectrum, a, n, max_lag),
                    _ => xcorr_lag(r, a, max_lag),
                },
                || band_rms(&e, fs),
            )
        },
        || {
            rayon::join(
                || {
                    (
                        pre.map_or_else(
                            || response_spectrum(r, fs, &fr, RS_ZETA),
                            |p| p.rs.clone(),
                        ),
                        response_spectrum(a, fs, &fr, RS_ZETA),
                    )
                },
                || psds(r, a, fs),
            )
        },
    );
    let pct = |num: f64, den: f64| {
        if den > 0.0 {
            100.0 * num / den
        } else {
            f64::NAN
        }
    };
    let ratios: Vec<f64> = rs_a.iter().zip(&rs_r).map(|(x, y)| x / y).collect();
    let se = std_dev(&e);
    TrackingMetrics {
        psd_error_db_1_10hz: psd_error_from(&spectra, 1.0, 10.0),
        psd_error_db_10_50hz: psd_error_from(&spectra, 10.0, 50.0),
        out_of_band_pct: out_of_band_from(&spectra),
        j2_band_pct: bands.iter().map(|b| pct(*b, sr)).collect(),
        j2_band_share_pct: bands
            .iter()
            .map(|b| {
                if se > 0.0 {
                    100.0 * b * b / (se * se)
                } else {
                    0.0
                }
            })
            .collect(),
        rs_ratio_min: ratios.iter().cloned().fold(f64::INFINITY, f64::min),
        rs_ratio_max: ratios.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        j1_delay_ms: 1000.0 * lag / fs,
        j2_nrmse_pct: pct(se, sr),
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

    /// Why: the response spectrum runs its oscillators side by side; each must still be
    /// nalgebra's lone recursion x ← Φx + Γa, or every run's spectra would move.
    #[test]
    fn grouped_oscillators_are_the_lone_oscillator_to_the_bit() {
        let fs = 4096.0;
        let mut rng = crate::signal::NoiseRng::new(5);
        let a: Vec<f64> = (0..20_000).map(|_| rng.normal()).collect();
        let f = log_space(1.3, 33.0, 11);
        let grouped = response_spectrum(&a, fs, &f, 0.05);
        for (&fi, g) in f.iter().zip(&grouped) {
            let (phi, gamma) = oscillator(fi, 1.0 / fs, 0.05);
            let mut x = Vector2::zeros();
            let mut peak: f64 = 0.0;
            for &ag in &a {
                x = phi * x + gamma * ag;
                peak = peak.max(x[0].abs());
            }
            let w = std::f64::consts::TAU * fi;
            assert_eq!((w * w * peak).to_bits(), g.to_bits(), "{fi} Hz");
        }
    }

    /// Why: the metrics of a run are the same whether its reference was analysed ahead
    /// (beside the twin) or not, and an analysis made for another reference is not used.
    #[test]
    fn reference_analysis_ahead_gives_the_same_metrics() {
        let fs = 1000.0;
        let r = chirpish(30_000);
        let a: Vec<f64> = r
            .iter()
            .enumerate()
            .map(|(i, v)| 0.97 * v + 1e-3 * (i as f64).sin())
            .collect();
        let fresh = serde_json::to_string(&tracking_metrics(&r, &a, fs)).expect("json");
        let pre = ReferenceAnalysis::new(&r, fs);
        let ahead =
            serde_json::to_string(&tracking_metrics_with(&r, &a, fs, Some(&pre))).expect("json");
        assert_eq!(fresh, ahead);
        let other = ReferenceAnalysis::new(&a, fs);
        let wrong =
            serde_json::to_string(&tracking_metrics_with(&r, &a, fs, Some(&other))).expect("json");
        assert_eq!(fresh, wrong, "an analysis of another signal is ignored");
        assert!(!other.is_for(&r, fs) && pre.is_for(&r, fs) && !pre.is_for(&r, 2.0 * fs));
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

    /// The band split of J2 adds up to J2 (Parseval) and puts a pure tone's error in its band.
    #[test]
    fn j2_band_split_adds_up_and_locates_the_error() {
        let fs = 1000.0;
        let r = chirpish(8000);
        let a: Vec<f64> = r
            .iter()
            .enumerate()
            .map(|(i, v)| v + 0.05 * (std::f64::consts::TAU * 25.0 * i as f64 / fs).sin())
            .collect();
        let m = tracking_metrics(&r, &a, fs);
        let sum2: f64 = m.j2_band_pct.iter().map(|b| b * b).sum();
        assert!((sum2.sqrt() - m.j2_nrmse_pct).abs() < 1e-9 * m.j2_nrmse_pct);
        assert!(m.j2_band_share_pct[3] > 99.9, "{:?}", m.j2_band_share_pct);
    }

    /// Lines without reference content are left out of the PSD error and counted as
    /// out-of-band energy instead.
    #[test]
    fn out_of_band_energy_is_separate_from_psd_error() {
        let fs = 1000.0;
        let mut rng = crate::signal::NoiseRng::new(3);
        // Reference: 1–10 Hz tones only; achieved adds a 40 Hz tone of 10 % of σ(r).
        let r: Vec<f64> = (0..20_000)
            .map(|i| {
                let t = i as f64 / fs;
                (std::f64::consts::TAU * 3.0 * t).sin()
                    + 0.5 * (std::f64::consts::TAU * 7.0 * t).sin()
            })
            .collect();
        let sr = std_dev(&r);
        let a: Vec<f64> = r
            .iter()
            .enumerate()
            .map(|(i, v)| {
                v + 0.1 * sr * 2f64.sqrt() * (std::f64::consts::TAU * 40.0 * i as f64 / fs).sin()
                    + 1e-9 * rng.normal()
            })
            .collect();
        let m = tracking_metrics(&r, &a, fs);
        assert!(
            (m.out_of_band_pct - 10.0).abs() < 0.5,
            "{}",
            m.out_of_band_pct
        );
        assert!(
            m.psd_error_db_10_50hz.abs() < 1e-9,
            "{}",
            m.psd_error_db_10_50hz
        );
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
