//! Linear time-invariant helpers: a well-scaled state-space realisation of a rational
//! model, its zero-order-hold discretisation, and offline frequency-domain filtering.

use crate::ident::RationalModel;
use crate::signal::{irfft, next_fast_len, rfft};
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

/// Discrete state space x⁺ = Φx + Γu, y = Cx + Du.
#[derive(Clone, Debug, PartialEq)]
pub struct DiscreteSs {
    pub phi: DMatrix<f64>,
    pub gamma: DVector<f64>,
    pub c: DVector<f64>,
    pub d: f64,
}

/// ZOH discretisation (period `dt`) of the rational part of `m` (no delay), realised in
/// controllable canonical form in the normalised variable s/ω₀ (ω₀ = geometric mean of the
/// pole magnitudes) so the companion coefficients stay O(1).
pub fn zoh_discretise(m: &RationalModel, dt: f64) -> Option<DiscreteSs> {
    let den = m.full_den();
    let num = m.full_num();
    let n = den.len().checked_sub(1)?;
    if n == 0 || num.len() > den.len() {
        return None;
    }
    let mags: Vec<f64> = m
        .poles()
        .iter()
        .map(|p| p.norm())
        .filter(|x| *x > 0.0)
        .collect();
    let w0 = if mags.is_empty() {
        1.0
    } else {
        (mags.iter().map(|x| x.ln()).sum::<f64>() / mags.len() as f64).exp()
    };
    // Ascending coefficients in x = s/ω₀: a_i s^i = a_i ω₀^i x^i.
    let asc = |c: &[f64]| -> Vec<f64> {
        c.iter()
            .rev()
            .enumerate()
            .map(|(i, &a)| a * w0.powi(i as i32))
            .collect()
    };
    let mut a = asc(&den);
    let mut b = asc(&num);
    b.resize(n + 1, 0.0);
    let lead = a[n];
    a.iter_mut().for_each(|v| *v /= lead);
    b.iter_mut().for_each(|v| *v /= lead);
    // Controllable canonical form in x: states ẋ_n = A_n x_n + B_n u.
    let mut an = DMatrix::<f64>::zeros(n, n);
    for i in 0..n - 1 {
        an[(i, i + 1)] = 1.0;
    }
    for j in 0..n {
        an[(n - 1, j)] = -a[j];
    }
    let mut bn = DVector::<f64>::zeros(n);
    bn[n - 1] = 1.0;
    let d = b[n];
    let c = DVector::from_iterator(n, (0..n).map(|j| b[j] - d * a[j]));
    // Continuous in s: A = ω₀ A_n, B = ω₀ B_n.
    let mut aug = DMatrix::<f64>::zeros(n + 1, n + 1);
    for i in 0..n {
        for j in 0..n {
            aug[(i, j)] = w0 * an[(i, j)] * dt;
        }
        aug[(i, n)] = w0 * bn[i] * dt;
    }
    let e = aug.exp();
    let phi = e.view((0, 0), (n, n)).into_owned();
    let gamma = e.view((0, n), (n, 1)).column(0).into_owned();
    Some(DiscreteSs { phi, gamma, c, d })
}

/// Filter `x` (sampled at `fs`) offline by the frequency response `h(f_hz)`, zero-padded to
/// avoid circular wrap. Non-causal responses (advances, stable inverses of non-minimum-
/// phase models, zero-phase gains) are realised exactly. `h(0)` is used for the DC bin
/// (a non-finite value is taken as 0).
pub fn filter_offline(x: &[f64], fs: f64, pad: usize, h: impl Fn(f64) -> Complex64) -> Vec<f64> {
    let n = next_fast_len(x.len() + 2 * pad);
    let mut buf = vec![0.0; n];
    buf[pad..pad + x.len()].copy_from_slice(x);
    let mut spec = rfft(&buf);
    for (k, c) in spec.iter_mut().enumerate() {
        let f = k as f64 * fs / n as f64;
        let g = h(f);
        *c *= if g.is_finite() {
            g
        } else {
            Complex64::new(0.0, 0.0)
        };
    }
    let y = irfft(&spec, n);
    y[pad..pad + x.len()].to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ZOH of an integrator k/s: Φ = 1, Γ·C = kT.
    #[test]
    fn zoh_of_integrator() {
        let m = RationalModel {
            num: vec![3.0],
            den: vec![1.0],
            integrators: 1,
            delay_s: 0.0,
            fit_error: 0.0,
        };
        let ss = zoh_discretise(&m, 0.01).expect("ss");
        assert!((ss.phi[(0, 0)] - 1.0).abs() < 1e-12);
        assert!((ss.gamma[0] * ss.c[0] - 0.03).abs() < 1e-12);
    }

    /// The discretised first-order lag matches the exact step response.
    #[test]
    fn zoh_of_first_order_lag_matches_exact_step() {
        let tau = 0.005;
        let m = RationalModel {
            num: vec![2.0 / tau],
            den: vec![1.0, 1.0 / tau],
            integrators: 0,
            delay_s: 0.0,
            fit_error: 0.0,
        };
        let dt = 1.0 / 4096.0;
        let ss = zoh_discretise(&m, dt).expect("ss");
        let mut x = DVector::<f64>::zeros(1);
        for _ in 0..20 {
            x = &ss.phi * &x + &ss.gamma * 1.0;
        }
        let y = ss.c.dot(&x);
        let exact = 2.0 * (1.0 - (-20.0 * dt / tau).exp());
        assert!((y - exact).abs() < 1e-10, "{y} vs {exact}");
    }

    /// Offline filtering by e^{+jωτ} advances a pulse by τ exactly.
    #[test]
    fn offline_advance_shifts_exactly() {
        let fs = 1000.0;
        let mut x = vec![0.0; 1000];
        x[500] = 1.0;
        let y = filter_offline(&x, fs, 100, |f| {
            Complex64::from_polar(1.0, std::f64::consts::TAU * f * 0.010)
        });
        let imax = y
            .iter()
            .enumerate()
            .fold(0, |b, (i, v)| if *v > y[b] { i } else { b });
        assert_eq!(imax, 490);
    }
}
