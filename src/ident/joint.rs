//! Common-denominator fit of the two open-loop FRFs, as the analytic model has them
//! (seed paper eqs 2.8–2.10): valve → displacement and valve → acceleration share the
//! denominator (1 + τs)·D(s) and the delay, and differ in their numerators (and in the
//! integrator or zero at s = 0). Fitting them apart lets each channel place its own poles
//! — a specimen mode can land in one fit and not the other, and then the shaping filter
//! Ĥ_xu·Ĥ_au⁻¹ holds a pole-zero pair that the table does not have. One Sanathanan–Koerner
//! problem over both channels, with each channel's relative error and coherence weights,
//! fits one set of poles for both.

use super::fit::{FitOptions, delay_search, initial_den, model_at, resolved};
use super::model::{RationalModel, roots};
use super::sk::{grid, select_lines, sk_joint, to_s, weights};
use num_complex::Complex64;
use rayon::prelude::*;

/// One channel of a joint fit.
#[derive(Clone, Copy, Debug)]
pub struct JointChannel<'a> {
    pub h: &'a [Complex64],
    pub coh: &'a [f64],
    /// Numerator order (without the imposed integrators or zeros).
    pub num_order: usize,
    /// Poles (positive) or zeros (negative) imposed at the origin.
    pub integrators: i32,
}

/// RMS over channels of their fit errors: what the delay search and the extensions
/// minimise.
fn combined(errs: &[f64]) -> f64 {
    (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt()
}

/// [`combined`] over the fit errors of a joint fit's models: how two joint fits of the
/// same channels compare.
pub fn combined_fit_error(ms: &[RationalModel]) -> f64 {
    combined(&ms.iter().map(|m| m.fit_error).collect::<Vec<_>>())
}

/// Fit all `chans` with one denominator of order `o.den_order` (plus each channel's
/// imposed integrators) and one delay, searched coarse-to-fine in `o`'s range. Each
/// returned model carries its own channel's fit error.
pub fn fit_joint(
    f_hz: &[f64],
    chans: &[JointChannel],
    o: &FitOptions,
) -> Option<Vec<RationalModel>> {
    let sel = select_lines(f_hz, o.band_hz, |k| {
        chans
            .iter()
            .all(|c| c.h[k].norm() > 0.0 && c.h[k].is_finite())
    });
    let max_nb = chans.iter().map(|c| c.num_order).max().unwrap_or(0);
    if chans.is_empty() || sel.len() < max_nb + o.den_order + 2 {
        return None;
    }
    let (w0, s, x) = grid(f_hz, &sel);
    let w: Vec<Vec<f64>> = chans
        .iter()
        .map(|c| weights(&sel.iter().map(|&k| c.coh[k]).collect::<Vec<_>>()))
        .collect();
    let nbs: Vec<usize> = chans.iter().map(|c| c.num_order).collect();
    let init = initial_den(o, w0);
    let (_, tau, (nums, den_x, errs)) = delay_search(o, |tau| {
        let g: Vec<Vec<Complex64>> = chans
            .iter()
            .map(|c| {
                sel.iter()
                    .zip(&s)
                    .map(|(&k, &si)| c.h[k] * (si * tau).exp() * si.powi(c.integrators))
                    .collect()
            })
            .collect();
        let (nums, den, errs) =
            sk_joint(&x, &g, &w, &nbs, o.den_order, o.iterations, init.as_deref());
        (combined(&errs), (nums, den, errs))
    })?;
    let mut den = to_s(&den_x, w0);
    let lead = den[0];
    den.iter_mut().for_each(|a| *a /= lead);
    Some(
        chans
            .iter()
            .zip(nums)
            .zip(errs)
            .map(|((c, nx), err)| {
                let mut num = to_s(&nx, w0);
                num.iter_mut().for_each(|a| *a /= lead);
                RationalModel {
                    num,
                    den: den.clone(),
                    integrators: c.integrators,
                    delay_s: tau,
                    fit_error: err,
                }
            })
            .collect(),
    )
}

/// Joint fit with the base orders, then with 1..=`max_extra` added pole pairs (two zeros
/// more in every numerator: a specimen mode adds a pair of poles to the shared
/// denominator and a pair of zeros to each channel, eqs 2.7–2.10). An extension is kept
/// when it cuts the combined error by more than 5 % against the best so far and every
/// pole and zero it has in the band is resolved by the lines. Each extension is seeded
/// where each channel misses its data most, and its delay searched within ±2 steps of the
/// base fit's and of `o.delay_hint_s`.
pub fn fit_joint_auto(
    f_hz: &[f64],
    chans: &[JointChannel],
    o: &FitOptions,
    max_extra: usize,
) -> Option<Vec<RationalModel>> {
    let mut best = fit_joint(f_hz, chans, o)?;
    let err_of = combined_fit_error;
    let base_delay = best[0].delay_s;
    // Delay windows: around the base fit's, and around the hint when it differs (a base
    // structure too poor for the data can trade delay for phase).
    let mut centres = vec![base_delay];
    if let Some(hint) = o.delay_hint_s
        && (hint - base_delay).abs() > 2.0 * o.delay_step_s
    {
        centres.push(hint);
    }
    for extra in 1..=max_extra {
        // Seeds: a lightly damped pair where each channel's fit misses its data most.
        let mut seeds: Vec<f64> = Vec::new();
        for (c, m) in chans.iter().zip(&best) {
            let mut worst = (0.0, 0.0);
            for (k, &f) in f_hz.iter().enumerate() {
                if f >= o.band_hz.0 && f <= o.band_hz.1 && c.coh[k] > 0.9 && c.h[k].norm() > 0.0 {
                    let r = (model_at(m, f) / c.h[k] - 1.0).norm();
                    if r > worst.0 {
                        worst = (r, f);
                    }
                }
            }
            if !seeds.iter().any(|s| (s - worst.1).abs() < 1e-9) {
                seeds.push(worst.1);
            }
        }
        let ext: Vec<JointChannel> = chans
            .iter()
            .map(|c| JointChannel {
                num_order: c.num_order + 2 * extra,
                ..*c
            })
            .collect();
        // Every (seed, delay window) candidate is a fit of its own: made side by side,
        // gathered in the sequential order, so the choice below is the same.
        let jobs: Vec<(f64, f64)> = seeds
            .iter()
            .flat_map(|&fw| centres.iter().map(move |&c| (fw, c)))
            .collect();
        let base_roots = roots(&best[0].den);
        let cands: Vec<Vec<RationalModel>> = jobs
            .par_iter()
            .filter_map(|&(fw, c)| {
                let wr = std::f64::consts::TAU * fw.max(1e-3);
                let mut seed = base_roots.clone();
                seed.push(Complex64::new(-0.02 * wr, wr));
                seed.push(Complex64::new(-0.02 * wr, -wr));
                let oo = FitOptions {
                    den_order: o.den_order + 2 * extra,
                    delay_min_s: (c - 2.0 * o.delay_step_s).max(0.0),
                    delay_max_s: c + 2.0 * o.delay_step_s,
                    initial_poles: seed,
                    ..o.clone()
                };
                fit_joint(f_hz, &ext, &oo).filter(|ms| ms.iter().all(|m| resolved(m, o)))
            })
            .collect();
        if let Some(ms) = cands
            .into_iter()
            .min_by(|a, b| err_of(a).total_cmp(&err_of(b)))
            && err_of(&ms) < 0.95 * err_of(&best)
        {
            best = ms;
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::model::poly_from_roots;

    /// Two channels that share poles and delay (a valve→displacement-like and a
    /// valve→acceleration-like response) are recovered with one denominator.
    #[test]
    fn joint_fit_recovers_shared_poles_and_delay() {
        let w1 = std::f64::consts::TAU * 28.0;
        let wv = std::f64::consts::TAU * 30.0;
        let ws = std::f64::consts::TAU * 3.0;
        let poles = vec![
            Complex64::new(-0.06 * w1, w1),
            Complex64::new(-0.06 * w1, -w1),
            Complex64::new(-0.03 * ws, ws),
            Complex64::new(-0.03 * ws, -ws),
            Complex64::new(-wv, 0.0),
        ];
        let den = poly_from_roots(&poles, 1.0);
        let (za_w, zx_w) = (std::f64::consts::TAU * 2.9, std::f64::consts::TAU * 3.1);
        let za = vec![
            Complex64::new(-0.02 * za_w, za_w),
            Complex64::new(-0.02 * za_w, -za_w),
        ];
        let zx = vec![
            Complex64::new(-300.0, 0.0),
            Complex64::new(-0.05 * zx_w, zx_w),
            Complex64::new(-0.05 * zx_w, -zx_w),
        ];
        let ta = RationalModel {
            num: poly_from_roots(&za, 4e6),
            den: den.clone(),
            integrators: -1,
            delay_s: 0.005,
            fit_error: 0.0,
        };
        let tx = RationalModel {
            num: poly_from_roots(&zx, 3e4),
            den: den.clone(),
            integrators: 1,
            delay_s: 0.005,
            fit_error: 0.0,
        };
        let f: Vec<f64> = (1..1600).map(|i| i as f64 * 0.0625).collect();
        let ha: Vec<Complex64> = f.iter().map(|&v| model_at(&ta, v)).collect();
        let hx: Vec<Complex64> = f.iter().map(|&v| model_at(&tx, v)).collect();
        let coh = vec![0.99; f.len()];
        let o = FitOptions {
            num_order: 2,
            den_order: 5,
            band_hz: (0.3, 90.0),
            delay_step_s: 0.00025,
            ..Default::default()
        };
        let ms = fit_joint(
            &f,
            &[
                JointChannel {
                    h: &ha,
                    coh: &coh,
                    num_order: 2,
                    integrators: -1,
                },
                JointChannel {
                    h: &hx,
                    coh: &coh,
                    num_order: 3,
                    integrators: 1,
                },
            ],
            &o,
        )
        .expect("fit");
        assert!((ms[0].delay_s - 0.005).abs() < 1e-9 && ms[0].delay_s == ms[1].delay_s);
        assert_eq!(ms[0].den, ms[1].den);
        for (m, t) in ms.iter().zip([&ta, &tx]) {
            assert!(m.fit_error < 1e-6, "err {}", m.fit_error);
            for &v in &[1.0, 3.0, 28.0, 60.0] {
                let e = model_at(m, v) / model_at(t, v);
                assert!((e - 1.0).norm() < 1e-5, "{v} Hz: {e}");
            }
        }
    }
}
