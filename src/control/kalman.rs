//! Steady-state Kalman filter on the actuator displacement (paper eq 3.7): model = the
//! fitted valve → displacement transfer function (ZOH-discretised) with its identified
//! delay as an input shift register; measurement noise = the LVDT noise measured on the
//! twin at rest; process noise = a valve-command disturbance of stated σ.

use super::lti::zoh_discretise;
use crate::ident::RationalModel;
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Serialize;

/// Design of the steady-state filter.
#[derive(Clone, Debug)]
pub struct KalmanParams {
    pub phi: DMatrix<f64>,
    pub gamma: DVector<f64>,
    pub c: DVector<f64>,
    /// Steady-state gain L.
    pub gain: DVector<f64>,
    pub delay_samples: usize,
    pub measurement_sigma_m: f64,
    pub process_sigma_v: f64,
}

/// Printable summary of the design.
#[derive(Clone, Debug, Serialize)]
pub struct KalmanSummary {
    pub states: usize,
    pub delay_samples: usize,
    pub measurement_sigma_m: f64,
    pub process_sigma_v: f64,
    /// DC gain from measurement to estimate through the filter (≈ 1).
    pub gain_norm: f64,
}

/// Steady-state prior covariance P of the filter DARE
/// P = ΦPΦ' − ΦPc(c'Pc + r)⁻¹c'PΦ' + Q, by the structured doubling algorithm on its dual
/// (control) form with A = Φ', B = c: quadratic convergence, so ≈ 20 doublings where the
/// plain Riccati recursion needs tens of thousands of steps on a lightly damped plant with
/// an integrator sampled at 4 kHz. `None` if it does not converge.
fn prior_covariance(
    phi: &DMatrix<f64>,
    c: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
) -> Option<DMatrix<f64>> {
    let n = phi.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let mut a = phi.transpose();
    let mut g = c * c.transpose() / r;
    let mut h = q.clone();
    for _ in 0..100 {
        let w = (&id + &g * &h).lu();
        let wa = w.solve(&a)?;
        let wg = w.solve(&g)?;
        let h_next = &h + a.transpose() * &h * &wa;
        let g_next = &g + &a * &wg * a.transpose();
        a = &a * &wa;
        let change = (&h_next - &h).amax();
        h = (&h_next + h_next.transpose()) * 0.5;
        g = (&g_next + g_next.transpose()) * 0.5;
        if !h.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change <= 1e-15 * h.amax().max(1e-300) {
            return Some(h);
        }
    }
    None
}

/// A fitted u → x model ZOH-discretised with its delay as an input shift register: the
/// plant model of the Kalman filter and of the designed loops' closed-loop checks.
#[derive(Clone, Debug)]
pub struct DelayedPlant {
    /// x_{k+1} = Φ x_k + Γ u_k, y_k = c'x_k; the last `delay_samples` states hold past u.
    pub phi: DMatrix<f64>,
    pub gamma: DVector<f64>,
    pub c: DVector<f64>,
    /// Γ of the delay-free plant (the rows of its own states).
    pub plant_gamma: DVector<f64>,
    pub delay_samples: usize,
}

impl DelayedPlant {
    /// `model` at period `dt`; the delay rounds to d = round(τ/dt − ½) samples (the ZOH's
    /// half sample is in τ). `None` if the model cannot be realised.
    pub fn of(model: &RationalModel, dt: f64) -> Option<Self> {
        let ss = zoh_discretise(model, dt)?;
        let n0 = ss.phi.nrows();
        let d = (model.delay_s / dt - 0.5).round().max(0.0) as usize;
        let n = n0 + d;
        // Augment: input shift register w_1..w_d (w_d = u delayed by d), plant driven by w_d.
        let mut phi = DMatrix::<f64>::zeros(n, n);
        phi.view_mut((0, 0), (n0, n0)).copy_from(&ss.phi);
        let mut gamma = DVector::<f64>::zeros(n);
        if d == 0 {
            gamma.rows_mut(0, n0).copy_from(&ss.gamma);
        } else {
            for i in 0..n0 {
                phi[(i, n0 + d - 1)] = ss.gamma[i];
            }
            for j in 1..d {
                phi[(n0 + j, n0 + j - 1)] = 1.0;
            }
            gamma[n0] = 1.0;
        }
        let mut c = DVector::<f64>::zeros(n);
        c.rows_mut(0, n0).copy_from(&ss.c);
        Some(Self {
            phi,
            gamma,
            c,
            plant_gamma: ss.gamma,
            delay_samples: d,
        })
    }
}

impl KalmanParams {
    /// Design from the fitted u → x model; `None` if it cannot be realised.
    pub fn design(
        model: &RationalModel,
        dt: f64,
        measurement_sigma_m: f64,
        process_sigma_v: f64,
    ) -> Option<Self> {
        let DelayedPlant {
            phi,
            gamma,
            c,
            plant_gamma,
            delay_samples: d,
        } = DelayedPlant::of(model, dt)?;
        let n = phi.nrows();
        // Process noise enters with the command into the plant (its own states, not the
        // delay register).
        let mut g_noise = DVector::<f64>::zeros(n);
        g_noise.rows_mut(0, n - d).copy_from(&plant_gamma);
        let q = &g_noise * g_noise.transpose() * process_sigma_v.powi(2);
        let r = measurement_sigma_m.powi(2).max(1e-18);
        let pm = prior_covariance(&phi, &c, &q, r)?;
        let pc = &pm * &c;
        let gain = &pc / (c.dot(&pc) + r);
        if !gain.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(Self {
            phi,
            gamma,
            c,
            gain,
            delay_samples: d,
            measurement_sigma_m,
            process_sigma_v,
        })
    }

    /// The filter's responses at `f` Hz (period `dt`) from the previous command and from
    /// the reading to the estimate: x̄ = K_u(z)·u + K_y(z)·y (paper eq 3.7), with
    /// K_u = c'(zI − AΦ)⁻¹AΓ and K_y = z·c'(zI − AΦ)⁻¹L, A = I − Lc'.
    pub fn responses(&self, f: f64, dt: f64) -> (Complex64, Complex64) {
        self.responder(dt).at(f)
    }

    /// [`KalmanParams::responses`] with the frequency-independent work done once: AΦ is
    /// reduced to Hessenberg form H = Q'(AΦ)Q, so each frequency solves (zI − H) by
    /// O(n²) elimination instead of a dense O(n³) LU (the margin sweep evaluates 4000).
    pub fn responder(&self, dt: f64) -> KalmanResponder {
        let n = self.phi.nrows();
        let a = DMatrix::<f64>::identity(n, n) - &self.gain * self.c.transpose();
        let (q, h) = nalgebra::linalg::Hessenberg::new(&a * &self.phi).unpack();
        let qt = q.transpose();
        KalmanResponder {
            h,
            c: q.transpose() * &self.c,
            rhs_u: &qt * (&a * &self.gamma),
            gain: &qt * &self.gain,
            dt,
        }
    }

    pub fn summary(&self) -> KalmanSummary {
        KalmanSummary {
            states: self.phi.nrows(),
            delay_samples: self.delay_samples,
            measurement_sigma_m: self.measurement_sigma_m,
            process_sigma_v: self.process_sigma_v,
            gain_norm: self.c.dot(&self.gain),
        }
    }
}

/// The filter's frequency responses (see [`KalmanParams::responder`]), in the Hessenberg
/// basis: H, and Q'c, Q'AΓ, Q'L.
#[derive(Clone, Debug)]
pub struct KalmanResponder {
    h: DMatrix<f64>,
    c: DVector<f64>,
    rhs_u: DVector<f64>,
    gain: DVector<f64>,
    dt: f64,
}

impl KalmanResponder {
    /// (K_u, K_y) at `f` Hz: c'(zI − AΦ)⁻¹AΓ and z·c'(zI − AΦ)⁻¹L.
    pub fn at(&self, f: f64) -> (Complex64, Complex64) {
        let n = self.h.nrows();
        let z = Complex64::from_polar(1.0, std::f64::consts::TAU * f * self.dt);
        let nan = (Complex64::new(f64::NAN, 0.0), Complex64::new(f64::NAN, 0.0));
        // zI − H, and both right-hand sides as columns n and n+1.
        let mut m = DMatrix::<Complex64>::from_fn(n, n + 2, |i, j| match j {
            j if j == n => Complex64::new(self.rhs_u[i], 0.0),
            j if j == n + 1 => Complex64::new(self.gain[i], 0.0),
            j if j == i => z - self.h[(i, j)],
            j => Complex64::new(-self.h[(i, j)], 0.0),
        });
        // Elimination of the one sub-diagonal, pivoting between neighbouring rows.
        for k in 0..n.saturating_sub(1) {
            if m[(k + 1, k)].norm() > m[(k, k)].norm() {
                m.swap_rows(k, k + 1);
            }
            let p = m[(k, k)];
            if p.norm() == 0.0 {
                return nan;
            }
            let l = m[(k + 1, k)] / p;
            if l.norm() != 0.0 {
                for j in k..n + 2 {
                    let v = m[(k, j)];
                    m[(k + 1, j)] -= l * v;
                }
            }
        }
        // Back substitution for both columns at once.
        let mut y = [
            vec![Complex64::new(0.0, 0.0); n],
            vec![Complex64::new(0.0, 0.0); n],
        ];
        for i in (0..n).rev() {
            let d = m[(i, i)];
            if d.norm() == 0.0 {
                return nan;
            }
            for (col, yc) in y.iter_mut().enumerate() {
                let mut acc = m[(i, n + col)];
                for j in i + 1..n {
                    acc -= m[(i, j)] * yc[j];
                }
                yc[i] = acc / d;
            }
        }
        let dot = |v: &[Complex64]| {
            v.iter()
                .zip(self.c.iter())
                .fold(Complex64::new(0.0, 0.0), |s, (a, b)| s + a * *b)
        };
        (dot(&y[0]), z * dot(&y[1]))
    }
}

/// Filter state.
#[derive(Clone, Debug)]
pub struct KalmanState {
    x: DVector<f64>,
    pred: DVector<f64>,
    /// Φ's non-zero entries, from the parameters the state was made for: the shift
    /// register of the delay leaves most of Φ zero, its rows with one entry each. Rows of
    /// two or more entries by row (row, start offsets, columns, values); rows of one
    /// entry as (row, column, value); rows without any are zero.
    rows: Vec<usize>,
    row_start: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    singles: Vec<(usize, usize, f64)>,
    /// c's non-zero entries, for [`sparse_dot`].
    c_nz: SparseDot,
}

/// A dot product c·x over c's non-zero entries that sums in nalgebra's `dot` order: eight
/// accumulators over the whole blocks of eight (entry i into accumulator i mod 8), combined
/// as (a0+a4), (a1+a5), (a2+a6), (a3+a7), then the tail one by one. Left-out terms are
/// exact zeros (c_i·x_i = ±0 for finite x), which change no accumulator, so the result is
/// the dense dot's to the bit.
#[derive(Clone, Debug)]
struct SparseDot {
    /// (index, value) with index < the blocks' end, in index order.
    blocked: Vec<(usize, f64)>,
    /// The rest, in index order.
    tail: Vec<(usize, f64)>,
}

impl SparseDot {
    fn new(c: &DVector<f64>) -> Self {
        let end = c.len() / 8 * 8;
        let nz = c.iter().copied().enumerate().filter(|(_, v)| *v != 0.0);
        let (blocked, tail) = nz.partition(|(i, _)| *i < end);
        Self { blocked, tail }
    }

    fn dot(&self, x: &[f64]) -> f64 {
        let mut acc = [0.0f64; 8];
        for &(i, v) in &self.blocked {
            acc[i % 8] += v * x[i];
        }
        let mut res = 0.0;
        res += acc[0] + acc[4];
        res += acc[1] + acc[5];
        res += acc[2] + acc[6];
        res += acc[3] + acc[7];
        for &(i, v) in &self.tail {
            res += v * x[i];
        }
        res
    }
}

impl KalmanState {
    pub fn new(p: &KalmanParams) -> Self {
        let n = p.phi.nrows();
        let (mut rows, mut row_start) = (Vec::new(), Vec::new());
        let (mut cols, mut vals, mut singles) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..n {
            let nz: Vec<(usize, f64)> = (0..p.phi.ncols())
                .map(|j| (j, p.phi[(i, j)]))
                .filter(|(_, v)| *v != 0.0)
                .collect();
            match nz.as_slice() {
                [] => {}
                &[(j, v)] => singles.push((i, j, v)),
                more => {
                    rows.push(i);
                    row_start.push(cols.len());
                    for &(j, v) in more {
                        cols.push(j);
                        vals.push(v);
                    }
                }
            }
        }
        row_start.push(cols.len());
        Self {
            x: DVector::zeros(n),
            pred: DVector::zeros(n),
            rows,
            row_start,
            cols,
            vals,
            singles,
            c_nz: SparseDot::new(&p.c),
        }
    }

    /// One step: predict with the previous command, correct with the reading `y`;
    /// returns the current displacement estimate.
    pub fn step(&mut self, p: &KalmanParams, u_prev: f64, y: f64) -> f64 {
        // Φx over the non-zero entries, each row summed in column order as a dense
        // product sums it (the left-out terms are exact zeros), so the estimate is the
        // dense product's to the bit.
        let x = self.x.as_slice();
        let pred = self.pred.as_mut_slice();
        pred.fill(0.0);
        for &(i, j, v) in &self.singles {
            pred[i] = v * x[j];
        }
        for (&i, w) in self.rows.iter().zip(self.row_start.windows(2)) {
            let (cols, vals) = (&self.cols[w[0]..w[1]], &self.vals[w[0]..w[1]]);
            let mut acc = 0.0;
            for (k, (&j, &v)) in cols.iter().zip(vals).enumerate() {
                let t = v * x[j];
                acc = if k == 0 { t } else { t + acc };
            }
            pred[i] = acc;
        }
        // pred += u·γ and x = pred + innov·L, each entry as nalgebra's axpy forms it.
        for (o, g) in pred.iter_mut().zip(p.gamma.as_slice()) {
            *o += u_prev * g;
        }
        let innov = y - self.c_nz.dot(pred);
        let x = self.x.as_mut_slice();
        for ((o, pr), l) in x.iter_mut().zip(pred.iter()).zip(p.gain.as_slice()) {
            *o = innov * l + pr;
        }
        self.c_nz.dot(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::NoiseRng;

    /// The Hessenberg responses equal the dense solve c'(zI − AΦ)⁻¹(·) they stand for.
    #[test]
    fn hessenberg_responses_equal_the_dense_solve() {
        let dt = 1.0 / 4096.0;
        let m = RationalModel {
            num: vec![0.083 * 200.0 * 900.0],
            den: vec![1.0, 30.0, 900.0 + 200.0 * 0.0, 200.0 * 900.0],
            integrators: 1,
            delay_s: 0.005,
            fit_error: 0.0,
        };
        let kp = KalmanParams::design(&m, dt, 16e-6, 0.05).expect("design");
        let n = kp.phi.nrows();
        assert!(n > 20, "delay states included ({n})");
        let r = kp.responder(dt);
        for f in [0.01, 0.3, 3.0, 27.0, 150.0, 1900.0] {
            let z = Complex64::from_polar(1.0, std::f64::consts::TAU * f * dt);
            let a = DMatrix::<f64>::identity(n, n) - &kp.gain * kp.c.transpose();
            let mm = DMatrix::<Complex64>::identity(n, n) * z
                - (&a * &kp.phi).map(|v| Complex64::new(v, 0.0));
            let lu = mm.lu();
            let c = kp.c.map(|v| Complex64::new(v, 0.0));
            let ku = c.dot(
                &lu.solve(&(&a * &kp.gamma).map(|v| Complex64::new(v, 0.0)))
                    .expect("solve"),
            );
            let ky = c.dot(
                &lu.solve(&(kp.gain.map(|v| Complex64::new(v, 0.0)) * z))
                    .expect("solve"),
            );
            let (hu, hy) = r.at(f);
            assert!(
                (hu - ku).norm() <= 1e-9 * ku.norm().max(1e-12),
                "K_u at {f} Hz: {hu} vs {ku}"
            );
            assert!(
                (hy - ky).norm() <= 1e-9 * ky.norm().max(1e-12),
                "K_y at {f} Hz: {hy} vs {ky}"
            );
        }
    }

    /// Why: the tick's sparse step must be the dense filter x⁺ = Φx + γu, x = x⁺ + L(y − c'x⁺)
    /// (nalgebra's products) to the bit, or every run's numbers would move.
    #[test]
    fn sparse_step_is_the_dense_step_to_the_bit() {
        let dt = 1.0 / 4096.0;
        // Four modes and five zeros, as the 3-story fit has: c fills all eight
        // accumulators, and the delay's states make a tail.
        let modes = [(19.0, 0.02), (60.0, 0.05), (160.0, 0.2), (400.0, 0.5)];
        let zeros = [(25.0, 0.03), (90.0, 0.1)];
        let conv = |a: &[f64], b: &[f64]| {
            let mut c = vec![0.0; a.len() + b.len() - 1];
            for (i, x) in a.iter().enumerate() {
                for (j, y) in b.iter().enumerate() {
                    c[i + j] += x * y;
                }
            }
            c
        };
        let poly = |pairs: &[(f64, f64)], extra: &[f64]| {
            let mut c = vec![1.0];
            for &(w, z) in pairs {
                c = conv(&c, &[1.0, 2.0 * z * w, w * w]);
            }
            for &r in extra {
                c = conv(&c, &[1.0, r]);
            }
            c
        };
        let mut num = poly(&zeros, &[300.0]);
        let den = poly(&modes, &[]);
        let k = 0.083 * den[den.len() - 1] / num[num.len() - 1];
        num.iter_mut().for_each(|v| *v *= k);
        let m = RationalModel {
            num,
            den,
            integrators: 1,
            delay_s: 0.0052,
            fit_error: 0.0,
        };
        let kp = KalmanParams::design(&m, dt, 16e-6, 0.05).expect("design");
        assert!(kp.phi.nrows() > 16, "a tail beyond the blocks of eight");
        let nz = kp.c.iter().take(8).filter(|v| **v != 0.0).count();
        assert!(nz >= 6, "c fills the accumulators ({nz})");
        let mut ks = KalmanState::new(&kp);
        let mut x = DVector::<f64>::zeros(kp.phi.nrows());
        let mut rng = NoiseRng::new(3);
        let mut u_prev = 0.0;
        for k in 0..5000 {
            let u = (0.01 * k as f64).sin() + 0.1 * rng.normal();
            let y = 1e-3 * (0.003 * k as f64).cos() + 16e-6 * rng.normal();
            let est = ks.step(&kp, u_prev, y);
            let mut pred = &kp.phi * &x;
            pred.axpy(u_prev, &kp.gamma, 1.0);
            let innov = y - kp.c.dot(&pred);
            x.copy_from(&pred);
            x.axpy(innov, &kp.gain, 1.0);
            let dense = kp.c.dot(&x);
            assert_eq!(est.to_bits(), dense.to_bits(), "tick {k}: {est} vs {dense}");
            u_prev = u;
        }
    }

    /// On its own model with white LVDT noise, the filter reduces the noise and tracks.
    #[test]
    fn kalman_reduces_noise_on_its_own_model() {
        let dt = 1.0 / 4096.0;
        // k_v/A / (s (1 + s/200)): an actuator with a valve lag.
        let m = RationalModel {
            num: vec![0.083 * 200.0],
            den: vec![1.0, 200.0],
            integrators: 1,
            delay_s: 0.002,
            fit_error: 0.0,
        };
        let kp = KalmanParams::design(&m, dt, 16e-6, 0.05).expect("design");
        let mut ks = KalmanState::new(&kp);
        // Simulate the same model (truth) with the same delay.
        let mut truth = DVector::<f64>::zeros(kp.phi.nrows());
        let mut rng = NoiseRng::new(1);
        let (mut e_raw, mut e_est) = (0.0, 0.0);
        let mut u_prev = 0.0;
        let n = 40_000;
        for k in 0..n {
            let u = 0.5 * (std::f64::consts::TAU * 1.0 * k as f64 * dt).sin();
            let x_true = kp.c.dot(&truth);
            let y = x_true + 16e-6 * rng.normal();
            let est = ks.step(&kp, u_prev, y);
            if k > 4096 {
                e_raw += (y - x_true).powi(2);
                e_est += (est - x_true).powi(2);
            }
            truth = &kp.phi * &truth + &kp.gamma * u;
            u_prev = u;
        }
        let ratio = (e_est / e_raw).sqrt();
        assert!(ratio < 0.5, "noise ratio {ratio}");
    }

    /// Why: the doubling solution must be the fixed point of the Riccati recursion it
    /// replaces: 20 000 plain recursion steps from a small covariance arrive at the same
    /// gain (to 1e-6 relative; the recursion itself converges only that slowly).
    #[test]
    fn doubling_gain_is_the_riccati_fixed_point() {
        let dt = 1.0 / 4096.0;
        let m = RationalModel {
            num: vec![0.083 * 200.0],
            den: vec![1.0, 200.0],
            integrators: 1,
            delay_s: 0.002,
            fit_error: 0.0,
        };
        let kp = KalmanParams::design(&m, dt, 16e-6, 0.05).expect("design");
        let (phi, c, n) = (&kp.phi, &kp.c, kp.phi.nrows());
        let mut g_noise = DVector::<f64>::zeros(n);
        let ss = zoh_discretise(&m, dt).expect("ss");
        for i in 0..ss.gamma.len() {
            g_noise[i] = ss.gamma[i];
        }
        let q = &g_noise * g_noise.transpose() * 0.05f64.powi(2);
        let r = 16e-6f64.powi(2);
        let mut p = DMatrix::<f64>::identity(n, n) * 1e-6;
        let mut gain = DVector::<f64>::zeros(n);
        for _ in 0..20_000 {
            let pm = phi * &p * phi.transpose() + &q;
            let pc = &pm * c;
            gain = &pc / (c.dot(&pc) + r);
            let pn = &pm - &gain * pc.transpose();
            p = (&pn + pn.transpose()) * 0.5;
        }
        let rel = (&gain - &kp.gain).amax() / kp.gain.amax();
        assert!(rel < 1e-6, "recursion vs doubling: {rel:e}");
    }
}
