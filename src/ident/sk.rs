//! The Sanathanan–Koerner solver and its grid, shared by the single-channel and joint
//! fits: coherence weights, the log-spaced fitting grid, the linearised least-squares
//! problem over several channels with one monic denominator, and the change back from
//! the normalised variable x = s/ω₀.

use super::model::{poly_from_roots, roots};
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

/// Coherence weight γ²/(1 − γ²), capped.
pub(super) fn weights(coh: &[f64]) -> Vec<f64> {
    coh.iter()
        .map(|&c| {
            let c = c.clamp(0.0, 0.999);
            (c / (1.0 - c)).min(100.0)
        })
        .collect()
}

/// Lines per decade of the log-spaced fitting grid.
pub(super) const LINES_PER_DECADE: f64 = 100.0;

/// Spacing of the log-spaced fitting grid at `f_hz` (the fit sees no finer detail there
/// than this or the FRF's own line spacing, whichever is coarser).
pub fn fit_grid_spacing_hz(f_hz: f64) -> f64 {
    f_hz * (10f64.powf(1.0 / LINES_PER_DECADE) - 1.0)
}

/// SK fit of N/D (monic D) to `h` at normalised points `x`; returns (num, den) in x,
/// ascending powers, and the weighted relative error: the one-channel case of the joint
/// fit.
pub(super) fn sk(
    x: &[Complex64],
    h: &[Complex64],
    w: &[f64],
    nb: usize,
    na: usize,
    iters: usize,
    init_den: Option<&[f64]>,
) -> (Vec<f64>, Vec<f64>, f64) {
    let (mut nums, den, errs) =
        sk_joint(x, &[h.to_vec()], &[w.to_vec()], &[nb], na, iters, init_den);
    (nums.remove(0), den, errs[0])
}

/// Row pair 2k, 2k+1 (real, imaginary), columns col0..col0+count: scale·x^i, i = 0, 1, ….
pub(super) fn fill_powers(
    a: &mut DMatrix<f64>,
    k: usize,
    col0: usize,
    count: usize,
    x: Complex64,
    scale: f64,
) {
    let mut xp = Complex64::new(1.0, 0.0);
    for i in 0..count {
        let v = xp * scale;
        a[(2 * k, col0 + i)] = v.re;
        a[(2 * k + 1, col0 + i)] = v.im;
        xp *= x;
    }
}

pub(super) fn asc_eval(c: &[f64], x: Complex64) -> Complex64 {
    c.iter()
        .rev()
        .fold(Complex64::new(0.0, 0.0), |acc, &a| acc * x + a)
}

/// Indices of the lines in `o.band_hz` where `ok(k)`, on the log-spaced fitting grid (a
/// line is kept when it is at least 1/100 decade above the last kept).
pub(super) fn select_lines(
    f_hz: &[f64],
    band: (f64, f64),
    ok: impl Fn(usize) -> bool,
) -> Vec<usize> {
    let step = 10f64.powf(1.0 / LINES_PER_DECADE);
    let mut sel: Vec<usize> = Vec::new();
    for k in 0..f_hz.len() {
        let keep = f_hz[k] >= band.0 && f_hz[k] <= band.1 && ok(k);
        if keep && sel.last().is_none_or(|&j| f_hz[k] >= f_hz[j] * step) {
            sel.push(k);
        }
    }
    sel
}

/// The normalised fitting grid of the selected lines: (ω₀, s_k, x_k = s_k/ω₀) with ω₀ the
/// geometric mean of the band's ends.
pub(super) fn grid(f_hz: &[f64], sel: &[usize]) -> (f64, Vec<Complex64>, Vec<Complex64>) {
    let (f0, f1) = (f_hz[sel[0]], f_hz[sel[sel.len() - 1]]);
    let w0 = std::f64::consts::TAU * (f0 * f1).sqrt();
    let s: Vec<Complex64> = sel
        .iter()
        .map(|&k| Complex64::new(0.0, std::f64::consts::TAU * f_hz[k]))
        .collect();
    let x = s.iter().map(|&si| si / w0).collect();
    (w0, s, x)
}

/// Coefficients in x = s/ω₀ (ascending) back to s, highest power first:
/// a_i x^i = (a_i/ω₀^i) s^i.
pub(super) fn to_s(c: &[f64], w0: f64) -> Vec<f64> {
    c.iter()
        .enumerate()
        .map(|(i, &a)| a / w0.powi(i as i32))
        .rev()
        .collect()
}
/// A pole below `BELOW_BAND` × the lowest fitted line's frequency is not supported by
/// the data (a decade below the band: its effect on the lines is a fraction of a degree).
pub(super) const BELOW_BAND: f64 = 0.1;

/// SK iterations over several channels sharing a monic denominator (ascending powers in
/// x). Returns the numerators, the denominator and each channel's weighted relative RMS
/// error.
pub(super) fn sk_joint(
    x: &[Complex64],
    g: &[Vec<Complex64>],
    w: &[Vec<f64>],
    nbs: &[usize],
    na: usize,
    iters: usize,
    init_den: Option<&[f64]>,
) -> (Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let n = x.len();
    let nch = g.len();
    let ncols_num: usize = nbs.iter().map(|b| b + 1).sum();
    let cols = ncols_num + na;
    let mut dprev: Vec<Complex64> = match init_den {
        Some(d) => x.iter().map(|&xk| asc_eval(d, xk)).collect(),
        None => vec![Complex64::new(1.0, 0.0); n],
    };
    let mut nums: Vec<Vec<f64>> = nbs.iter().map(|b| vec![0.0; b + 1]).collect();
    let mut den = vec![0.0; na + 1];
    den[na] = 1.0;
    for _ in 0..iters {
        let mut a = DMatrix::<f64>::zeros(2 * n * nch, cols);
        let mut b = DVector::<f64>::zeros(2 * n * nch);
        let mut col0 = 0;
        for c in 0..nch {
            for k in 0..n {
                let row = c * n + k;
                let hk = g[c][k];
                let sc = w[c][k].sqrt() / (hk * dprev[k]).norm().max(1e-300);
                fill_powers(&mut a, row, col0, nbs[c] + 1, x[k], sc);
                let mut xp = Complex64::new(1.0, 0.0);
                for j in 0..na {
                    let v = -hk * xp * sc;
                    a[(2 * row, ncols_num + j)] = v.re;
                    a[(2 * row + 1, ncols_num + j)] = v.im;
                    xp *= x[k];
                }
                let rhs = hk * xp * sc;
                b[2 * row] = rhs.re;
                b[2 * row + 1] = rhs.im;
            }
            col0 += nbs[c] + 1;
        }
        let Ok(sol) = a.svd(true, true).solve(&b, 1e-14) else {
            break;
        };
        let mut col0 = 0;
        for c in 0..nch {
            nums[c].copy_from_slice(&sol.as_slice()[col0..col0 + nbs[c] + 1]);
            col0 += nbs[c] + 1;
        }
        den[..na].copy_from_slice(&sol.as_slice()[ncols_num..]);
        for k in 0..n {
            dprev[k] = asc_eval(&den, x[k]);
        }
    }
    // Reflect unstable poles and drop the poles far below the lowest line, then
    // refit each numerator with the denominator fixed. A spare pole of the structure can
    // settle below the band with a zero beside it (a dipole): in the band it is nearly
    // nothing, but it sets the model's gain and phase where no line was measured, and a
    // zero of the pair in the right half-plane makes the inverse's tail last minutes.
    // Each dropped pole takes one order off every numerator (the zero it paired with).
    let den_hi: Vec<f64> = den.iter().rev().copied().collect();
    let mut r = roots(&den_hi);
    let x_lo = x.iter().map(|v| v.norm()).fold(f64::INFINITY, f64::min);
    let below = |p: &Complex64| p.norm() < BELOW_BAND * x_lo;
    let dropped = r.iter().filter(|p| below(p)).count();
    if r.iter().any(|p| p.re > 0.0) || dropped > 0 {
        r.retain(|p| !below(p));
        for p in r.iter_mut() {
            if p.re > 0.0 {
                p.re = -p.re;
            }
        }
        den = poly_from_roots(&r, 1.0).into_iter().rev().collect();
        for c in 0..nch {
            let nb = nbs[c].saturating_sub(dropped);
            let mut a = DMatrix::<f64>::zeros(2 * n, nb + 1);
            let mut b = DVector::<f64>::zeros(2 * n);
            for k in 0..n {
                let dk = asc_eval(&den, x[k]);
                let sc = w[c][k].sqrt() / (g[c][k] * dk).norm().max(1e-300);
                fill_powers(&mut a, k, 0, nb + 1, x[k], sc);
                let rhs = g[c][k] * dk * sc;
                b[2 * k] = rhs.re;
                b[2 * k + 1] = rhs.im;
            }
            if let Ok(sol) = a.svd(true, true).solve(&b, 1e-14) {
                nums[c] = sol.as_slice().to_vec();
            }
        }
    }
    let errs = (0..nch)
        .map(|c| {
            let wsum: f64 = w[c].iter().sum::<f64>().max(1e-300);
            (x.iter()
                .zip(&g[c])
                .zip(&w[c])
                .map(|((&xk, &hk), &wk)| {
                    wk * ((asc_eval(&nums[c], xk) / asc_eval(&den, xk) - hk) / hk).norm_sqr()
                })
                .sum::<f64>()
                / wsum)
                .sqrt()
        })
        .collect();
    (nums, den, errs)
}
