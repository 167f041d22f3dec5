//! Rational fitting of measured FRFs by Sanathanan–Koerner iterations.
//!
//! In the normalised variable x = s/ω₀ the model is N(x)/D(x) with D monic; each iteration
//! solves the linear least-squares problem Σ w_k |(N(x_k) − H_k D(x_k)) / (H_k D_prev(x_k))|²
//! (relative error, so every decade counts), with w_k = line density (1/f: a log-spaced
//! grid) × coherence weight γ²/(1 − γ²) (capped). Unstable poles are reflected into the
//! left half-plane and the numerator refitted. A pure delay is searched on a grid and the
//! best one kept. Poles at the origin (integrators) are imposed: H·s^m is fitted.

use super::model::{RationalModel, poly_from_roots, roots};
use super::sk::{grid, select_lines, sk, to_s, weights};
use num_complex::Complex64;

/// Fit settings.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    pub num_order: usize,
    /// Denominator order excluding the imposed integrators.
    pub den_order: usize,
    /// Poles (positive) or zeros (negative) imposed at the origin.
    pub integrators: i32,
    /// Fitted band, Hz.
    pub band_hz: (f64, f64),
    /// Delay search range and step, s.
    pub delay_min_s: f64,
    pub delay_max_s: f64,
    pub delay_step_s: f64,
    pub iterations: usize,
    /// Starting poles (s-domain) for the iterations, as in vector fitting; used when their
    /// count equals `den_order`.
    pub initial_poles: Vec<Complex64>,
    /// FRF line spacing, Hz: an extension whose poles or zeros are more lightly damped
    /// than the lines resolve (see `quality::worst_resolution`) is not taken. 0: no check.
    pub resolution_hz: f64,
    /// A second delay to search extensions around (e.g. the other channel's), s.
    pub delay_hint_s: Option<f64>,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            num_order: 3,
            den_order: 5,
            integrators: 0,
            band_hz: (0.5, 100.0),
            delay_min_s: 0.0,
            delay_max_s: 0.015,
            delay_step_s: 1.0 / 8192.0,
            iterations: 25,
            initial_poles: Vec::new(),
            resolution_hz: 0.0,
            delay_hint_s: None,
        }
    }
}

/// Starting denominator in x (ascending, monic) from `o.initial_poles`, when their count
/// equals the denominator order.
pub(super) fn initial_den(o: &FitOptions, w0: f64) -> Option<Vec<f64>> {
    (o.initial_poles.len() == o.den_order && o.den_order > 0).then(|| {
        let scaled: Vec<Complex64> = o.initial_poles.iter().map(|p| p / w0).collect();
        poly_from_roots(&scaled, 1.0).into_iter().rev().collect()
    })
}

/// Coarse-to-fine delay search over `o`'s range: 8 fine steps per coarse step, then ±7
/// fine steps around the best. `fit(τ)` returns (error, result); the best is returned
/// with its error and delay.
pub(super) fn delay_search<T>(
    o: &FitOptions,
    mut fit: impl FnMut(f64) -> (f64, T),
) -> Option<(f64, f64, T)> {
    let span = (o.delay_max_s - o.delay_min_s).max(0.0);
    let coarse = if span > 16.0 * o.delay_step_s {
        8.0 * o.delay_step_s
    } else {
        o.delay_step_s
    };
    let steps = (span / coarse).round() as usize;
    let mut taus: Vec<f64> = (0..=steps)
        .map(|i| o.delay_min_s + i as f64 * coarse)
        .collect();
    let mut best: Option<(f64, f64, T)> = None;
    let mut refined = false;
    let mut i = 0;
    while i < taus.len() {
        let tau = taus[i];
        i += 1;
        let (err, r) = fit(tau);
        if err.is_finite() && best.as_ref().is_none_or(|b| err < b.0) {
            best = Some((err, tau, r));
        }
        if i == taus.len() && !refined && coarse > o.delay_step_s {
            refined = true;
            if let Some(b) = &best {
                let c = b.1;
                taus.extend(
                    (-7..=7)
                        .filter(|j| *j != 0)
                        .map(|j| c + j as f64 * o.delay_step_s)
                        .filter(|t| *t >= 0.0),
                );
            }
        }
    }
    best
}

/// Fit a rational model to FRF lines `h` at `f_hz` with coherence `coh`.
pub fn fit_rational(
    f_hz: &[f64],
    h: &[Complex64],
    coh: &[f64],
    o: &FitOptions,
) -> Option<RationalModel> {
    let sel = select_lines(f_hz, o.band_hz, |k| h[k].norm() > 0.0 && h[k].is_finite());
    if sel.len() < o.num_order + o.den_order + 2 {
        return None;
    }
    let c: Vec<f64> = sel.iter().map(|&k| coh[k]).collect();
    let w = weights(&c);
    let (w0, s, x) = grid(f_hz, &sel);
    let init = initial_den(o, w0);
    let (err, tau, (num_x, den_x)) = delay_search(o, |tau| {
        let hh: Vec<Complex64> = sel
            .iter()
            .zip(&s)
            .map(|(&k, &si)| h[k] * (si * tau).exp() * si.powi(o.integrators))
            .collect();
        let (num, den, err) = sk(
            &x,
            &hh,
            &w,
            o.num_order,
            o.den_order,
            o.iterations,
            init.as_deref(),
        );
        (err, (num, den))
    })?;
    let mut num = to_s(&num_x, w0);
    let mut den = to_s(&den_x, w0);
    // Normalise so the denominator is monic in s.
    let lead = den[0];
    if lead != 0.0 {
        num.iter_mut().for_each(|a| *a /= lead);
        den.iter_mut().for_each(|a| *a /= lead);
    }
    Some(RationalModel {
        num,
        den,
        integrators: o.integrators,
        delay_s: tau,
        fit_error: err,
    })
}

/// Fit with the base orders, then with 1..=`max_extra` added pole/zero pairs — the
/// structure each specimen mode adds to eqs 2.8–2.10 (H_F,a is rational, two poles and two
/// zeros per mode) — and keep an extension only if it cuts the fit error by more than 10 %
/// against the best so far, and only if every pole and zero it has in the band is resolved
/// by the lines. All extensions are tried: a single pair can fail to lock onto one of
/// several modes while the full set fits. The delay belongs to valve and sensors, not to
/// the specimen: extensions search it within ±2 steps of the base fit's, and of
/// `delay_hint_s` when given (a base structure too poor for the data — a specimen mode it
/// cannot represent — can trade delay for phase; the extra poles then cannot undo it).
pub fn fit_rational_auto(
    f_hz: &[f64],
    h: &[Complex64],
    coh: &[f64],
    o: &FitOptions,
    max_extra: usize,
) -> Option<RationalModel> {
    let mut best = fit_rational(f_hz, h, coh, o)?;
    let base_delay = best.delay_s;
    for extra in 1..=max_extra {
        // Seed: the current poles (delay-free denominator, without imposed integrators)
        // plus a lightly damped pair where the current fit misses the data most.
        let mut worst = (0.0, 0.0);
        for (k, &f) in f_hz.iter().enumerate() {
            if f >= o.band_hz.0 && f <= o.band_hz.1 && coh[k] > 0.9 && h[k].norm() > 0.0 {
                let r = (model_at(&best, f) / h[k] - 1.0).norm();
                if r > worst.0 {
                    worst = (r, f);
                }
            }
        }
        let wr = std::f64::consts::TAU * worst.1.max(1e-3);
        let mut seed_poles = roots(&best.den);
        seed_poles.push(Complex64::new(-0.02 * wr, wr));
        seed_poles.push(Complex64::new(-0.02 * wr, -wr));
        let oo = FitOptions {
            num_order: o.num_order + 2 * extra,
            den_order: o.den_order + 2 * extra,
            initial_poles: seed_poles,
            ..o.clone()
        };
        // Delay windows: around the base fit's, and around the hint (the other channel's
        // delay: both transducers are sampled by one acquisition) when that differs.
        let mut centres = vec![base_delay];
        if let Some(hint) = o.delay_hint_s
            && (hint - base_delay).abs() > 2.0 * o.delay_step_s
        {
            centres.push(hint);
        }
        let cand = centres
            .iter()
            .filter_map(|&c| {
                let oo = FitOptions {
                    delay_min_s: (c - 2.0 * o.delay_step_s).max(0.0),
                    delay_max_s: c + 2.0 * o.delay_step_s,
                    ..oo.clone()
                };
                fit_rational(f_hz, h, coh, &oo)
            })
            .min_by(|a, b| a.fit_error.total_cmp(&b.fit_error));
        if let Some(m) = cand
            && m.fit_error < 0.9 * best.fit_error
            && resolved(&m, o)
        {
            best = m;
        }
    }
    Some(best)
}

/// Whether every pole and zero of `m` in the band is resolved by the lines (no damping
/// invented below what the data can show).
pub(super) fn resolved(m: &RationalModel, o: &FitOptions) -> bool {
    o.resolution_hz <= 0.0
        || super::quality::worst_resolution(m, o.band_hz, o.resolution_hz)
            .is_none_or(|(r, _, _)| r >= super::quality::QualityLimits::default().resolution_factor)
}

/// Evaluate a model at a frequency in Hz.
pub fn model_at(m: &RationalModel, f_hz: f64) -> Complex64 {
    m.eval(Complex64::new(0.0, std::f64::consts::TAU * f_hz))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exact 3/5 model with a delay is recovered: poles, delay and response.
    #[test]
    fn sk_recovers_a_known_model_and_delay() {
        // Lightly damped 28 Hz mode, 53 Hz mode, 30 Hz valve pole; zero at 0 and a pair at 50 Hz.
        let w1 = std::f64::consts::TAU * 28.0;
        let w2 = std::f64::consts::TAU * 53.0;
        let wv = std::f64::consts::TAU * 30.0;
        let zr = std::f64::consts::TAU * 50.0;
        let poles = vec![
            Complex64::new(-0.05 * w1, w1 * (1.0f64 - 0.0025).sqrt()),
            Complex64::new(-0.05 * w1, -w1 * (1.0f64 - 0.0025).sqrt()),
            Complex64::new(-0.06 * w2, w2),
            Complex64::new(-0.06 * w2, -w2),
            Complex64::new(-wv, 0.0),
        ];
        let zeros = vec![
            Complex64::new(0.0, 0.0),
            Complex64::new(-0.05 * zr, zr),
            Complex64::new(-0.05 * zr, -zr),
        ];
        let truth = RationalModel {
            num: poly_from_roots(&zeros, 3.0e6),
            den: poly_from_roots(&poles, 1.0),
            integrators: 0,
            delay_s: 0.005,
            fit_error: 0.0,
        };
        let f: Vec<f64> = (1..800).map(|i| i as f64 * 0.125).collect();
        let h: Vec<Complex64> = f.iter().map(|&x| model_at(&truth, x)).collect();
        let coh = vec![0.99; f.len()];
        let m = fit_rational(
            &f,
            &h,
            &coh,
            &FitOptions {
                delay_step_s: 0.00025,
                ..Default::default()
            },
        )
        .expect("fit");
        assert!((m.delay_s - 0.005).abs() < 1e-9, "delay {}", m.delay_s);
        assert!(m.fit_error < 1e-6, "err {}", m.fit_error);
        for &x in &[2.0, 28.0, 50.0, 90.0] {
            let e = model_at(&m, x) / model_at(&truth, x);
            assert!((e - 1.0).norm() < 1e-5, "{x} Hz: {e}");
        }
    }

    /// A pole a decade or more below the lowest line is not supported by the data: the fit
    /// drops it with the zero it pairs with (a dipole that would set the model's DC gain
    /// where nothing was measured), and still fits the band. A pole inside the band's
    /// reach is kept.
    #[test]
    fn pole_below_the_band_is_dropped_and_one_in_reach_is_kept() {
        let f: Vec<f64> = (1..400).map(|i| i as f64 * 0.25).collect();
        let fit = |p: f64, z: f64| {
            let h: Vec<Complex64> = f
                .iter()
                .map(|&x| {
                    let s = Complex64::new(0.0, std::f64::consts::TAU * x);
                    10.0 * (s + z) / ((s + p) * s * (s / 200.0 + 1.0))
                })
                .collect();
            let o = FitOptions {
                num_order: 1,
                den_order: 2,
                integrators: 1,
                delay_max_s: 0.0,
                ..Default::default()
            };
            let m = fit_rational(&f, &h, &vec![0.99; f.len()], &o).expect("fit");
            let err = f
                .iter()
                .zip(&h)
                .map(|(&x, hk)| (model_at(&m, x) / hk - 1.0).norm())
                .fold(0.0, f64::max);
            (m, err)
        };
        // Dipole at 0.01 / 0.02 rad/s, lines from 1.57 rad/s.
        let (m, err) = fit(0.01, 0.02);
        let low = m
            .poles()
            .iter()
            .filter(|p| p.norm() > 0.0 && p.norm() < 0.157)
            .count();
        assert_eq!(low, 0, "poles {:?}", m.poles());
        assert_eq!(m.den.len(), 2, "one pole left besides the integrator");
        assert!(err < 0.01, "in-band error {err}");
        // A real pair at 0.5 / 1.0 rad/s shapes the lowest lines: kept and fitted.
        let (m, err) = fit(0.5, 1.0);
        assert!(
            m.poles().iter().any(|p| (p.norm() - 0.5).abs() < 1e-3),
            "poles {:?}",
            m.poles()
        );
        assert!(err < 1e-6, "in-band error {err}");
    }

    /// Integrators are imposed: the fitted model keeps its pole at the origin.
    #[test]
    fn imposed_integrator_is_kept() {
        let f: Vec<f64> = (1..400).map(|i| i as f64 * 0.25).collect();
        let h: Vec<Complex64> = f
            .iter()
            .map(|&x| {
                let s = Complex64::new(0.0, std::f64::consts::TAU * x);
                10.0 / (s * (s / 200.0 + 1.0))
            })
            .collect();
        let o = FitOptions {
            num_order: 0,
            den_order: 1,
            integrators: 1,
            delay_max_s: 0.0,
            ..Default::default()
        };
        let m = fit_rational(&f, &h, &vec![0.99; f.len()], &o).expect("fit");
        assert_eq!(m.integrators, 1);
        assert!(m.poles().iter().any(|p| p.norm() == 0.0));
        assert!(m.fit_error < 1e-8);
    }
}
