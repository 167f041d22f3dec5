//! A fitted continuous-time model: H(s) = N(s)/D(s) · e^{−sτ} / s^m, coefficients in SI
//! (command in V), highest power first.

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

/// Rational model with optional pure delay and integrators.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RationalModel {
    /// Numerator coefficients, highest power first.
    pub num: Vec<f64>,
    /// Denominator coefficients, highest power first, excluding the s^m integrators.
    pub den: Vec<f64>,
    /// Poles at the origin kept outside `den` (negative: zeros at the origin outside `num`).
    pub integrators: i32,
    /// Pure delay, s.
    pub delay_s: f64,
    /// Relative RMS fit error over the fitted lines (weighted).
    pub fit_error: f64,
}

/// Evaluate a highest-first polynomial at `s` (Horner).
pub fn polyval(c: &[f64], s: Complex64) -> Complex64 {
    c.iter()
        .fold(Complex64::new(0.0, 0.0), |acc, &a| acc * s + a)
}

/// Roots of a highest-first polynomial (companion matrix eigenvalues).
pub fn roots(c: &[f64]) -> Vec<Complex64> {
    let first = c.iter().position(|&a| a != 0.0).unwrap_or(c.len());
    let c = &c[first..];
    let n = c.len().saturating_sub(1);
    if n == 0 {
        return Vec::new();
    }
    let mut m = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        m[(0, j)] = -c[j + 1] / c[0];
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    m.complex_eigenvalues().iter().copied().collect()
}

/// Highest-first real polynomial from roots (conjugate pairs assumed), times `lead`.
pub fn poly_from_roots(r: &[Complex64], lead: f64) -> Vec<f64> {
    let mut p = vec![Complex64::new(lead, 0.0)];
    for &z in r {
        let mut q = vec![Complex64::new(0.0, 0.0); p.len() + 1];
        for (i, &a) in p.iter().enumerate() {
            q[i] += a;
            q[i + 1] -= a * z;
        }
        p = q;
    }
    p.iter().map(|c| c.re).collect()
}

impl RationalModel {
    /// H(s) with delay and integrators.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        self.eval_rational(s) * (-s * self.delay_s).exp()
    }

    /// H(s) without the delay.
    pub fn eval_rational(&self, s: Complex64) -> Complex64 {
        let h = polyval(&self.num, s) / polyval(&self.den, s);
        h * s.powi(-self.integrators)
    }

    pub fn poles(&self) -> Vec<Complex64> {
        let mut p = roots(&self.den);
        p.extend(std::iter::repeat_n(
            Complex64::new(0.0, 0.0),
            self.integrators.max(0) as usize,
        ));
        p
    }

    pub fn zeros(&self) -> Vec<Complex64> {
        let mut z = roots(&self.num);
        z.extend(std::iter::repeat_n(
            Complex64::new(0.0, 0.0),
            (-self.integrators).max(0) as usize,
        ));
        z
    }

    /// Full numerator including zeros at the origin, highest first.
    pub fn full_num(&self) -> Vec<f64> {
        let mut n = self.num.clone();
        n.extend(std::iter::repeat_n(
            0.0,
            (-self.integrators).max(0) as usize,
        ));
        n
    }

    /// High-frequency gain: leading num / leading den coefficient.
    pub fn gain(&self) -> f64 {
        let n = self.num.iter().find(|a| **a != 0.0).copied().unwrap_or(0.0);
        let d = self.den.iter().find(|a| **a != 0.0).copied().unwrap_or(1.0);
        n / d
    }

    /// Numerator degree and full denominator degree (with integrators).
    pub fn orders(&self) -> (usize, usize) {
        (
            self.full_num().len().saturating_sub(1),
            self.full_den().len().saturating_sub(1),
        )
    }

    /// Full denominator including integrators, highest first.
    pub fn full_den(&self) -> Vec<f64> {
        let mut d = self.den.clone();
        d.extend(std::iter::repeat_n(0.0, self.integrators.max(0) as usize));
        d
    }

    /// The model without its delay.
    pub fn without_delay(&self) -> Self {
        Self {
            delay_s: 0.0,
            ..self.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Roots and poly_from_roots are inverse.
    #[test]
    fn roots_round_trip() {
        let p = [2.0, -6.0, 4.0]; // 2(s−1)(s−2)
        let mut r = roots(&p);
        r.sort_by(|a, b| a.re.total_cmp(&b.re));
        assert!((r[0].re - 1.0).abs() < 1e-12 && (r[1].re - 2.0).abs() < 1e-12);
        let q = poly_from_roots(&r, 2.0);
        for (a, b) in p.iter().zip(&q) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}
