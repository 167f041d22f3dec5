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
    /// Each line's random error relative to |H| (empty: not measured): a miss within
    /// `SIGNIFICANT_MISS` of it seeds no extension.
    pub err: &'a [f64],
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

/// `combined` over the fit errors of a joint fit's models: how two joint fits of the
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

/// An extension's fit and the frequency it was seeded at, Hz.
type Candidate = (f64, Vec<RationalModel>);

/// Half-width of the window around an extension's seed over which [`local_error`] is
/// taken, as a fraction of the seed frequency.
const LOCAL_WINDOW: f64 = 0.15;
/// An extension that does not raise the combined error is also kept when it cuts the
/// error around its seed by a third or more: a lightly damped specimen mode spans a
/// few lines, so fitting it moves a band-wide RMS little when the rest of the band holds
/// a larger misfit, yet the inverse built from a fit without it is wrong at that mode.
const LOCAL_GAIN: f64 = 2.0 / 3.0;

/// How many of a channel's largest misses seed extensions.
const SEEDS_PER_CHANNEL: usize = 3;
/// Seeds closer than this frequency ratio are one miss.
const SEED_SEPARATION: f64 = 1.25;
/// A miss seeds an extension only beyond this many times its line's random error: a
/// pole pair fitted to the scatter of noisy lines (the accelerometer's, below 1 Hz, where
/// the table's acceleration is small) is a mode the table does not have.
pub const SIGNIFICANT_MISS: f64 = 3.0;

/// The frequencies of the [`SEEDS_PER_CHANNEL`] largest local maxima of |model/H − 1| on
/// the coherent lines (γ² > 0.9) in the band, largest first, each at least
/// [`SEED_SEPARATION`] apart: the worst miss, and the misses a narrow mode makes where a
/// broad misfit elsewhere is larger.
fn misfit_peaks(f_hz: &[f64], c: &JointChannel, m: &RationalModel, band: (f64, f64)) -> Vec<f64> {
    let r: Vec<(f64, f64)> = misses(f_hz, c, m, band)
        .map(|(miss, f, k)| {
            // Within the line's random error the miss is the data's scatter, not a mode.
            let e = c.err.get(k).copied().unwrap_or(0.0);
            (
                if miss > SIGNIFICANT_MISS * e {
                    miss
                } else {
                    0.0
                },
                f,
            )
        })
        .collect();
    let mut peaks: Vec<(f64, f64)> = (0..r.len())
        .filter(|&i| r[i].0 > 0.0)
        .filter(|&i| (i == 0 || r[i].0 >= r[i - 1].0) && (i + 1 == r.len() || r[i].0 >= r[i + 1].0))
        .map(|i| r[i])
        .collect();
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<f64> = Vec::new();
    for (_, f) in peaks {
        if out.len() == SEEDS_PER_CHANNEL {
            break;
        }
        if out.iter().all(|&g| f.max(g) / f.min(g) >= SEED_SEPARATION) {
            out.push(f);
        }
    }
    out
}

/// (|model/H − 1|, f, line) on the coherent lines (γ² > 0.9) of `c` in `band`.
fn misses<'a>(
    f_hz: &'a [f64],
    c: &'a JointChannel,
    m: &'a RationalModel,
    band: (f64, f64),
) -> impl Iterator<Item = (f64, f64, usize)> + 'a {
    f_hz.iter()
        .enumerate()
        .filter(move |&(k, &f)| f >= band.0 && f <= band.1 && c.coh[k] > 0.9 && c.h[k].norm() > 0.0)
        .map(move |(k, &f)| ((model_at(m, f) / c.h[k] - 1.0).norm(), f, k))
}

/// Largest over channels of the RMS relative error |model/H − 1| on the coherent lines
/// (γ² > 0.9) within ±[`LOCAL_WINDOW`] of `f0`, in the band.
fn local_error(
    f_hz: &[f64],
    chans: &[JointChannel],
    ms: &[RationalModel],
    f0: f64,
    band: (f64, f64),
) -> f64 {
    let window = (
        band.0.max(f0 * (1.0 - LOCAL_WINDOW)),
        band.1.min(f0 * (1.0 + LOCAL_WINDOW)),
    );
    chans
        .iter()
        .zip(ms)
        .map(|(c, m)| {
            let (sum, n) = misses(f_hz, c, m, window)
                .fold((0.0, 0usize), |(s, n), (r, _, _)| (s + r * r, n + 1));
            if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
        })
        .fold(0.0, f64::max)
}

/// Where `other` fits a miss of `base` that `base` leaves: the first of `base`'s misfit
/// peaks (each channel's, as extensions are seeded) around which `other` cuts the error by
/// a third (`LOCAL_GAIN`), Hz; `None` where it cuts none. Why: two structures of one
/// order can spend their poles differently, one on the valve's spool and the other on a
/// specimen mode the first then misses; the band-wide RMS hardly tells them apart.
pub fn fits_a_miss_of(
    f_hz: &[f64],
    chans: &[JointChannel],
    base: &[RationalModel],
    other: &[RationalModel],
    band: (f64, f64),
) -> Option<f64> {
    chans
        .iter()
        .zip(base)
        .flat_map(|(c, m)| misfit_peaks(f_hz, c, m, band))
        .find(|&f| {
            local_error(f_hz, chans, other, f, band)
                < LOCAL_GAIN * local_error(f_hz, chans, base, f, band)
        })
}

/// Joint fit with the base orders, then with 1..=`max_extra` added pole pairs (two zeros
/// more in every numerator: a specimen mode adds a pair of poles to the shared
/// denominator and a pair of zeros to each channel, eqs 2.7–2.10). An extension is kept
/// when every pole and zero it has in the band is resolved by the lines and it does not
/// raise the combined error and cuts the error around its seed by a third
/// (`LOCAL_GAIN`), or else cuts the combined error by more than 5 % against the best so
/// far. Extensions are seeded at each channel's largest misses (`misfit_peaks`), and
/// their delay searched within ±2 steps of the base fit's and of `o.delay_hint_s`.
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
        // Seeds: a lightly damped pair at each of the largest misses of each channel's fit.
        let mut seeds: Vec<f64> = Vec::new();
        for (c, m) in chans.iter().zip(&best) {
            for f in misfit_peaks(f_hz, c, m, o.band_hz) {
                if !seeds.iter().any(|s| (s - f).abs() < 1e-9) {
                    seeds.push(f);
                }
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
        let cands: Vec<Candidate> = jobs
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
                fit_joint(f_hz, &ext, &oo)
                    .filter(|ms| ms.iter().all(|m| resolved(m, o)))
                    .map(|ms| (fw, ms))
            })
            .collect();
        // Kept: the candidate of least combined error among those that do not raise it
        // and cut the error around their own seed by a third, or else among those that
        // cut the combined error by 5 % (a candidate can lower the combined error by
        // bending the fit elsewhere while missing what it was seeded for).
        let (e0, base) = (err_of(&best), best.clone());
        let pick = |ok: &dyn Fn(&Candidate) -> bool| {
            cands
                .iter()
                .filter(|c| ok(c))
                .min_by(|a, b| err_of(&a.1).total_cmp(&err_of(&b.1)))
                .map(|c| c.1.clone())
        };
        if let Some(ms) = pick(&|(fw, ms)| {
            err_of(ms) <= e0
                && local_error(f_hz, chans, ms, *fw, o.band_hz)
                    < LOCAL_GAIN * local_error(f_hz, chans, &base, *fw, o.band_hz)
        })
        .or_else(|| pick(&|c| err_of(&c.1) < 0.95 * e0))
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

    /// Two channels "measured" on 0.0625 Hz lines to 100 Hz with coherence 0.99, each the
    /// model times `distortion(f)`.
    #[allow(clippy::type_complexity)]
    fn measured(
        ta: &RationalModel,
        tx: &RationalModel,
        distortion: impl Fn(f64) -> Complex64,
    ) -> (Vec<f64>, Vec<Complex64>, Vec<Complex64>, Vec<f64>) {
        let f: Vec<f64> = (1..1600).map(|i| i as f64 * 0.0625).collect();
        let ha = f.iter().map(|&v| model_at(ta, v) * distortion(v)).collect();
        let hx = f.iter().map(|&v| model_at(tx, v) * distortion(v)).collect();
        let coh = vec![0.99; f.len()];
        (f, ha, hx, coh)
    }

    /// A pole pair at ω rad/s with damping ratio ζ.
    fn pair(w: f64, z: f64) -> [Complex64; 2] {
        [Complex64::new(-z * w, w), Complex64::new(-z * w, -w)]
    }

    /// The table's base dynamics (valve pole at 30 Hz, oil column at 28 Hz, ζ 0.06) with
    /// `more` poles, and a model over them with `zeros`, gain `k` and `integrators`.
    fn table_model(more: &[Complex64]) -> impl Fn(&[Complex64], f64, i32) -> RationalModel + use<> {
        let mut poles = vec![Complex64::new(-std::f64::consts::TAU * 30.0, 0.0)];
        poles.extend(pair(std::f64::consts::TAU * 28.0, 0.06));
        poles.extend_from_slice(more);
        let den = poly_from_roots(&poles, 1.0);
        move |zeros: &[Complex64], k: f64, integrators: i32| RationalModel {
            num: poly_from_roots(zeros, k),
            den: den.clone(),
            integrators,
            delay_s: 0.005,
            fit_error: 0.0,
        }
    }

    /// Why: below 1 Hz the table's acceleration is small beside the accelerometer's
    /// noise, so those lines of u → a scatter by several per cent; a pole pair fitted to
    /// that scatter is a mode the table does not have, and the feed-forward that inverts it
    /// tracks worse (SLC360 3story with flow and friction: J2 2.3 → 3.2 % on two seeds of
    /// eight). A miss within three times its lines' random error must seed nothing.
    #[test]
    fn scatter_within_the_lines_random_error_seeds_no_mode() {
        let t = table_model(&[]);
        let ta = t(&[], 4e6, -1);
        let tx = t(&[Complex64::new(-300.0, 0.0)], 3e4, 1);
        let (f, mut ha, hx, coh) = measured(&ta, &tx, |_| Complex64::new(1.0, 0.0));
        // Up to 8 % of scatter on the acceleration's lines below 0.8 Hz, as its noise
        // makes (a few lines' run that a low pole pair can follow).
        let noisy = |v: f64| v < 0.8;
        for (k, h) in ha.iter_mut().enumerate() {
            if noisy(f[k]) {
                let v = f[k];
                *h *= Complex64::new(1.0 - 0.08 * (-((v - 0.35) / 0.08).powi(2)).exp(), 0.0);
            }
        }
        let err_a: Vec<f64> = f
            .iter()
            .map(|&v| if noisy(v) { 0.06 } else { 1e-3 })
            .collect();
        let err_x = vec![1e-3; f.len()];
        let o = FitOptions {
            num_order: 0,
            den_order: 3,
            band_hz: (0.1, 90.0),
            delay_step_s: 0.00025,
            resolution_hz: 0.0625,
            ..Default::default()
        };
        let fit = |ea: &[f64], ex: &[f64]| {
            let chans = [
                JointChannel {
                    h: &ha,
                    coh: &coh,
                    err: ea,
                    num_order: 0,
                    integrators: -1,
                },
                JointChannel {
                    h: &hx,
                    coh: &coh,
                    err: ex,
                    num_order: 1,
                    integrators: 1,
                },
            ];
            let ms = fit_joint_auto(&f, &chans, &o, 2).expect("fit");
            roots(&ms[0].den)
                .into_iter()
                .filter(|p| p.norm() > 0.0)
                .map(|p| p.norm() / std::f64::consts::TAU)
                .fold(f64::INFINITY, f64::min)
        };
        let lowest = fit(&err_a, &err_x);
        assert!(
            lowest > 5.0,
            "a pole at {lowest:.2} Hz fitted to the scatter"
        );
        // Without the lines' errors the same scatter seeds a mode (what the guard stops).
        let blind = fit(&[], &[]);
        assert!(
            blind < 1.0,
            "without errors the lowest pole is at {blind:.2} Hz"
        );
    }

    /// Why: `fit_models` keeps the spool's structure beside the paper's where it fits a
    /// specimen mode the paper's misses (a 20 Hz spool's table: the paper's structure spent
    /// its extension on the spool and left out the 3story's 3.0 Hz mode, 5.8 % against
    /// 3.2 % tracking); the comparison must find that mode, and nothing where the other
    /// fit misses what the first fits.
    #[test]
    fn a_fit_that_holds_a_mode_another_misses_is_found_at_that_mode() {
        let tau = std::f64::consts::TAU;
        let (base_t, mode_t) = (table_model(&[]), table_model(&pair(tau * 3.0, 0.02)));
        let zeros = pair(tau * 3.2, 0.02);
        let base = [
            base_t(&[], 4e6, -1),
            base_t(&[Complex64::new(-300.0, 0.0)], 3e4, 1),
        ];
        let with_mode = [
            mode_t(&zeros, 4e6, -1),
            mode_t(&[Complex64::new(-300.0, 0.0), zeros[0], zeros[1]], 3e4, 1),
        ];
        let (f, ha, hx, coh) = measured(&with_mode[0], &with_mode[1], |_| Complex64::new(1.0, 0.0));
        let err = vec![1e-3; f.len()];
        let chans = [
            JointChannel {
                h: &ha,
                coh: &coh,
                err: &err,
                num_order: 2,
                integrators: -1,
            },
            JointChannel {
                h: &hx,
                coh: &coh,
                err: &err,
                num_order: 3,
                integrators: 1,
            },
        ];
        let band = (0.3, 90.0);
        let found = fits_a_miss_of(&f, &chans, &base, &with_mode, band);
        assert!(
            found.is_some_and(|f0| (2.5..3.8).contains(&f0)),
            "found {found:?}"
        );
        assert_eq!(fits_a_miss_of(&f, &chans, &with_mode, &base, band), None);
    }

    /// Why: a lightly damped specimen mode spans a few lines; where the fit misses more
    /// elsewhere (distortion it cannot represent), the mode must still be seeded and kept,
    /// or the inverse built from the fit is wrong at that mode.
    #[test]
    fn a_narrow_mode_is_fitted_beside_a_larger_misfit_elsewhere() {
        let (wp, wz) = (std::f64::consts::TAU * 3.0, std::f64::consts::TAU * 3.06);
        let t = table_model(&pair(wp, 0.02));
        let ta = t(&pair(wz, 0.02), 4e6, -1);
        let mut zx = vec![Complex64::new(-300.0, 0.0)];
        zx.extend(pair(wz, 0.02));
        let tx = t(&zx, 3e4, 1);
        // A distortion around 75 Hz, its phase turning with frequency, that no rational
        // model of these orders follows: the fit's largest miss.
        let ripple = |f: f64| {
            Complex64::new(1.0, 0.0)
                + 3.0 * (-((f - 75.0) / 6.0).powi(2)).exp() * Complex64::from_polar(1.0, f / 2.0)
        };
        let (f, ha, hx, coh) = measured(&ta, &tx, ripple);
        let o = FitOptions {
            num_order: 0,
            den_order: 3,
            band_hz: (0.3, 90.0),
            delay_step_s: 0.00025,
            resolution_hz: 0.0625,
            ..Default::default()
        };
        let chans = [
            JointChannel {
                h: &ha,
                coh: &coh,
                err: &[],
                num_order: 0,
                integrators: -1,
            },
            JointChannel {
                h: &hx,
                coh: &coh,
                err: &[],
                num_order: 1,
                integrators: 1,
            },
        ];
        let ms = fit_joint_auto(&f, &chans, &o, 2).expect("fit");
        let near = roots(&ms[0].den)
            .into_iter()
            .filter(|p| p.im > 0.0)
            .map(|p| p.norm() / std::f64::consts::TAU)
            .fold(f64::INFINITY, |b, fp| {
                if (fp - 3.0).abs() < (b - 3.0).abs() {
                    fp
                } else {
                    b
                }
            });
        assert!(
            (near - 3.0).abs() < 0.05,
            "no pole pair at the 3 Hz mode: nearest {near} Hz"
        );
        // Around the mode, against the base structure's miss there.
        let base = fit_joint(&f, &chans, &o).expect("base fit");
        let (e, e0) = (
            local_error(&f, &chans, &ms, 3.0, o.band_hz),
            local_error(&f, &chans, &base, 3.0, o.band_hz),
        );
        assert!(
            e0 > 0.3 && e < 0.15,
            "around 3 Hz: {e} (base structure {e0})"
        );
    }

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
        let (f, ha, hx, coh) = measured(&ta, &tx, |_| Complex64::new(1.0, 0.0));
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
                    err: &[],
                    num_order: 2,
                    integrators: -1,
                },
                JointChannel {
                    h: &hx,
                    coh: &coh,
                    err: &[],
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
