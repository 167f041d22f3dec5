//! FRF estimation with the excitation r as instrument: H_yu = S_ry / S_ru.
//!
//! Alignment: sample k of u is the command computed at tick k and held over
//! [kT, (k+1)T); sample k of an output is the transducer reading at tick k (the state at
//! kT, before u[k] acts, seen through the sensor delay of the plant). H therefore is the
//! ZOH-discretised open loop from command to reading, including any sensor delay.

use crate::signal::{Window, cross_spectra, rfft};
use num_complex::Complex64;

/// Estimated FRFs on the band's lines.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frf {
    pub frequency_hz: Vec<f64>,
    /// Valve command (V) → actuator displacement (m).
    pub valve_to_displacement: Vec<Complex64>,
    /// Valve command (V) → table acceleration (m/s²).
    pub valve_to_acceleration: Vec<Complex64>,
    /// Ordinary coherence u → displacement.
    pub coherence_displacement: Vec<f64>,
    /// Ordinary coherence u → acceleration.
    pub coherence_acceleration: Vec<f64>,
    /// Each line's random error, relative to |H|: the standard error of the mean of the
    /// per-period FRFs, the median over `ERROR_SMOOTHING_LINES` lines either side (one
    /// line's own estimate from a few periods scatters by half). Empty: not measured.
    pub error_displacement: Vec<f64>,
    pub error_acceleration: Vec<f64>,
}

/// Lines either side over which [`Frf::error_acceleration`] is smoothed.
pub const ERROR_SMOOTHING_LINES: usize = 5;

/// The relative standard error of the mean of per-period FRFs Y_p/U_p at each rfft bin
/// (infinite where a period's U_p is zero or fewer than two periods are given).
fn period_errors(u: &[f64], y: &[f64], period: usize) -> Vec<f64> {
    let n = u.len().min(y.len()) / period.max(1);
    let nb = period / 2 + 1;
    if n < 2 || period == 0 {
        return vec![f64::INFINITY; nb];
    }
    let per: Vec<Vec<Complex64>> = (0..n)
        .map(|p| {
            let uf = rfft(&u[p * period..(p + 1) * period]);
            let yf = rfft(&y[p * period..(p + 1) * period]);
            uf.iter()
                .zip(&yf)
                .map(|(a, b)| {
                    if a.norm() > 0.0 {
                        b / a
                    } else {
                        Complex64::new(f64::NAN, 0.0)
                    }
                })
                .collect()
        })
        .collect();
    (0..nb)
        .map(|k| {
            let mean = per.iter().map(|h| h[k]).sum::<Complex64>() / n as f64;
            let var = per.iter().map(|h| (h[k] - mean).norm_sqr()).sum::<f64>() / (n - 1) as f64;
            let e = (var / n as f64).sqrt() / mean.norm();
            if e.is_finite() { e } else { f64::INFINITY }
        })
        .collect()
}

/// The median of `v` over ±`half` entries around each.
fn running_median(v: &[f64], half: usize) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(v.len());
            let mut w: Vec<f64> = v[lo..hi].to_vec();
            w.sort_by(f64::total_cmp);
            w[w.len() / 2]
        })
        .collect()
}

impl Frf {
    /// The mean of FRFs measured on the same lines with independent excitations (random-
    /// phase realisations): H, coherence the mean of each line's; each line's random error
    /// the standard error of that mean from the realisations' scatter, which holds the
    /// periodic nonlinear distortion a single realisation's periods repeat (median over
    /// [`ERROR_SMOOTHING_LINES`] either side). One FRF is returned as it is; `None` when
    /// they are not on the same lines or none is given.
    pub fn mean_of(frfs: &[Frf]) -> Option<Frf> {
        let first = frfs.first()?;
        if frfs.len() == 1 {
            return Some(first.clone());
        }
        if frfs.iter().any(|f| {
            f.frequency_hz != first.frequency_hz
                || f.valve_to_displacement.len() != first.frequency_hz.len()
                || f.valve_to_acceleration.len() != first.frequency_hz.len()
                || f.coherence_displacement.len() != first.frequency_hz.len()
                || f.coherence_acceleration.len() != first.frequency_hz.len()
        }) {
            return None;
        }
        let n = frfs.len() as f64;
        let mean_h = |pick: fn(&Frf) -> &Vec<Complex64>| -> (Vec<Complex64>, Vec<f64>) {
            (0..first.frequency_hz.len())
                .map(|k| {
                    let m = frfs.iter().map(|f| pick(f)[k]).sum::<Complex64>() / n;
                    let var = frfs
                        .iter()
                        .map(|f| (pick(f)[k] - m).norm_sqr())
                        .sum::<f64>()
                        / (n - 1.0);
                    let e = (var / n).sqrt() / m.norm();
                    (m, if e.is_finite() { e } else { f64::INFINITY })
                })
                .unzip()
        };
        let mean_c = |pick: fn(&Frf) -> &Vec<f64>| -> Vec<f64> {
            (0..first.frequency_hz.len())
                .map(|k| frfs.iter().map(|f| pick(f)[k]).sum::<f64>() / n)
                .collect()
        };
        let (hx, ex) = mean_h(|f| &f.valve_to_displacement);
        let (ha, ea) = mean_h(|f| &f.valve_to_acceleration);
        Some(Frf {
            frequency_hz: first.frequency_hz.clone(),
            valve_to_displacement: hx,
            valve_to_acceleration: ha,
            coherence_displacement: mean_c(|f| &f.coherence_displacement),
            coherence_acceleration: mean_c(|f| &f.coherence_acceleration),
            error_displacement: running_median(&ex, ERROR_SMOOTHING_LINES),
            error_acceleration: running_median(&ea, ERROR_SMOOTHING_LINES),
        })
    }
}

/// Estimate from excitation `r`, command `u`, displacement `x`, acceleration `a`, using
/// segments of `period` samples after skipping `skip` leading samples (transient).
#[allow(clippy::too_many_arguments)]
pub fn estimate_frf(
    r: &[f64],
    u: &[f64],
    x: &[f64],
    a: &[f64],
    fs: f64,
    period: usize,
    skip: usize,
    band: (f64, f64),
) -> Frf {
    let s = skip.min(r.len());
    let (r, u, x, a) = (&r[s..], &u[s..], &x[s..], &a[s..]);
    let inst = cross_spectra(r, &[u, x, a], fs, period, 0, Window::Rectangular);
    let coh = cross_spectra(u, &[x, a], fs, period, 0, Window::Rectangular);
    let (ex, ea) = (period_errors(u, x, period), period_errors(u, a, period));
    let mut out = Frf::default();
    let mut kept = Vec::new();
    for k in 1..inst.frequency_hz.len() {
        let f = inst.frequency_hz[k];
        if f < band.0 || f > band.1 || inst.sxx[k] <= 0.0 {
            continue;
        }
        let sru = inst.sxy[0][k];
        if sru.norm() == 0.0 {
            continue;
        }
        out.frequency_hz.push(f);
        out.valve_to_displacement.push(inst.sxy[1][k] / sru);
        out.valve_to_acceleration.push(inst.sxy[2][k] / sru);
        let c = |j: usize| {
            let (sxy, sxx, syy) = (coh.sxy[j][k], coh.sxx[k], coh.syy[j][k]);
            if sxx > 0.0 && syy > 0.0 {
                (sxy.norm_sqr() / (sxx * syy)).min(1.0)
            } else {
                0.0
            }
        };
        out.coherence_displacement.push(c(0));
        out.coherence_acceleration.push(c(1));
        kept.push(k);
    }
    let on_lines = |e: &[f64]| {
        let v: Vec<f64> = kept
            .iter()
            .map(|&k| e.get(k).copied().unwrap_or(f64::INFINITY))
            .collect();
        running_median(&v, ERROR_SMOOTHING_LINES)
    };
    out.error_displacement = on_lines(&ex);
    out.error_acceleration = on_lines(&ea);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: the fit seeds modes only beyond the lines' random error, so that error must be
    /// what the periods' scatter says: a multisine of unit lines through a gain of 2 with
    /// white noise σ on the output has, per line and mean of n periods of P samples,
    /// relative standard error 2σ/(|h|·√P·√n).
    #[test]
    fn a_lines_random_error_is_the_scatter_of_its_periods() {
        let (p, n, sigma, h) = (1024usize, 8usize, 0.5, 2.0);
        let mut rng = crate::signal::NoiseRng::new(7);
        let phases: Vec<f64> = (0..p / 2)
            .map(|_| std::f64::consts::TAU * rng.uniform())
            .collect();
        let u: Vec<f64> = (0..p * n)
            .map(|t| {
                (1..p / 2)
                    .map(|k| {
                        (std::f64::consts::TAU * (k * (t % p)) as f64 / p as f64 + phases[k]).cos()
                    })
                    .sum()
            })
            .collect();
        let y: Vec<f64> = u.iter().map(|v| h * v + sigma * rng.normal()).collect();
        let frf = estimate_frf(&u, &u, &y, &y, p as f64, p, 0, (1.0, (p / 2 - 1) as f64));
        let expected = 2.0 * sigma / (h * (p as f64).sqrt() * (n as f64).sqrt());
        let mut e = frf.error_acceleration.clone();
        e.sort_by(f64::total_cmp);
        let median = e[e.len() / 2];
        assert!(
            (median / expected - 1.0).abs() < 0.1,
            "median error {median:.5} vs {expected:.5}"
        );
        // A noise-free output has no random error.
        let frf = estimate_frf(&u, &u, &u, &u, p as f64, p, 0, (1.0, 100.0));
        assert!(frf.error_displacement.iter().all(|&v| v < 1e-9));
    }

    /// Why: an identification over several realisations designs from their mean, and the
    /// fit seeds modes only beyond its error; both must be the textbook figures: the mean,
    /// and the standard error of the mean from the realisations' scatter (here two FRFs
    /// h·(1 ± δ): mean h, σ/√n = δ·√2/√2 = δ relative to |h|).
    #[test]
    fn the_mean_of_realisations_is_their_mean_with_its_standard_error() {
        let f: Vec<f64> = (1..=40).map(f64::from).collect();
        let h = Complex64::new(0.0, 2.0);
        let delta = 0.1;
        let one = |sign: f64| Frf {
            frequency_hz: f.clone(),
            valve_to_displacement: vec![h * (1.0 + sign * delta); f.len()],
            valve_to_acceleration: vec![h; f.len()],
            coherence_displacement: vec![0.5 + 0.25 * sign; f.len()],
            coherence_acceleration: vec![1.0; f.len()],
            ..Frf::default()
        };
        let m = Frf::mean_of(&[one(1.0), one(-1.0)]).expect("same lines");
        assert!(
            m.valve_to_displacement
                .iter()
                .all(|v| (v - h).norm() < 1e-12)
        );
        assert!(
            m.coherence_displacement
                .iter()
                .all(|c| (c - 0.5).abs() < 1e-12)
        );
        assert!(
            m.error_displacement
                .iter()
                .all(|e| (e - delta).abs() < 1e-12)
        );
        assert!(m.error_acceleration.iter().all(|&e| e < 1e-12));
        // One realisation is returned as it is; FRFs on other lines are refused.
        assert_eq!(Frf::mean_of(&[one(1.0)]), Some(one(1.0)));
        let mut other = one(-1.0);
        other.frequency_hz[3] += 0.5;
        assert_eq!(Frf::mean_of(&[one(1.0), other]), None);
    }
}
