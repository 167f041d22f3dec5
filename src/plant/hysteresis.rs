//! Bouc–Wen hysteretic story spring (displacement form):
//!
//!   F = α·k·δ + (1 − α)·k·z,   ż = δ̇ · [1 − (β·sgn(δ̇·z) + γ)·|z/δ_y|ⁿ]
//!
//! with δ the story drift, δ_y the yield drift, α the post-yield stiffness ratio. At small
//! drift z ≈ δ and F ≈ k·δ (the linear story); at large drift z tends to ±δ_y/(β+γ)^{1/n}
//! and the tangent stiffness to α·k. Energy: the work ∫F dδ splits into the stored
//! ½αkδ² + ½(1−α)kz² and the hysteretic dissipation, accumulated here.

/// One story's Bouc–Wen parameters (SI).
#[derive(Clone, Debug, PartialEq)]
pub struct BoucWenParams {
    /// Initial stiffness k, N/m.
    pub stiffness_n_per_m: f64,
    /// Post-yield stiffness ratio α.
    pub alpha: f64,
    /// Yield drift δ_y, m.
    pub yield_drift_m: f64,
    pub n: f64,
    pub beta: f64,
    pub gamma: f64,
}

/// Mutable state: the hysteretic displacement z and the energy dissipated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BoucWen {
    pub z: f64,
    /// Energy dissipated by hysteresis so far, J.
    pub dissipated_j: f64,
}

impl BoucWenParams {
    fn zdot_per_ddelta(&self, z: f64, dd: f64) -> f64 {
        let r = (z / self.yield_drift_m).abs().powf(self.n);
        1.0 - (self.beta * (dd * z).signum() + self.gamma) * r
    }

    /// Restoring force at drift `delta` with hysteretic state `s`, N.
    pub fn force(&self, s: &BoucWen, delta: f64) -> f64 {
        let k = self.stiffness_n_per_m;
        self.alpha * k * delta + (1.0 - self.alpha) * k * s.z
    }
}

/// Largest drift increment of one midpoint step, as a share of the yield drift: the
/// rule is stable and does not overshoot z's bound while |dδ| ≤ δ_y/4.
pub const MAX_STEP_PER_YIELD_DRIFT: f64 = 0.25;

/// Most midpoint steps one drift increment is split into; beyond, z is held to its bound.
pub const MAX_PIECES: usize = 256;

impl BoucWenParams {
    /// The bound of |z|, m: δ_y/(β+γ)^{1/n}, where ż vanishes on loading.
    pub fn z_bound_m(&self) -> f64 {
        self.yield_drift_m / (self.beta + self.gamma).powf(1.0 / self.n)
    }
}

impl BoucWen {
    /// Advance over a drift increment `dd` (m): midpoint rule in the drift, split into
    /// pieces of at most [`MAX_STEP_PER_YIELD_DRIFT`] × δ_y (a story yielding at 1e-7 m
    /// took 600 δ_y in one step and diverged), z held within its bound, and the
    /// dissipation ∫(1−α)k·z dδ minus the change of the stored ½(1−α)k·z². A shipped
    /// specimen's increments are far below δ_y/4: one piece, as before.
    pub fn step(&mut self, p: &BoucWenParams, dd: f64) {
        if dd == 0.0 {
            return;
        }
        let pieces = (dd.abs() / (MAX_STEP_PER_YIELD_DRIFT * p.yield_drift_m))
            .ceil()
            .clamp(1.0, MAX_PIECES as f64) as usize;
        let d = dd / pieces as f64;
        let bound = p.z_bound_m();
        let kh = (1.0 - p.alpha) * p.stiffness_n_per_m;
        let z_start = self.z;
        let mut work = 0.0;
        let mut z0 = z_start;
        for _ in 0..pieces {
            let zm = z0 + 0.5 * d * p.zdot_per_ddelta(z0, d);
            let z1 = (z0 + d * p.zdot_per_ddelta(zm, d)).clamp(-bound, bound);
            work += kh * 0.5 * (z0 + z1) * d;
            z0 = z1;
        }
        let stored = 0.5 * kh * (z0 * z0 - z_start * z_start);
        self.dissipated_j += work - stored;
        self.z = z0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> BoucWenParams {
        BoucWenParams {
            stiffness_n_per_m: 1.794e5,
            alpha: 0.05,
            yield_drift_m: 0.004,
            n: 2.0,
            beta: 0.5,
            gamma: 0.5,
        }
    }

    /// Drive the element through `cycles` sine cycles of amplitude `a`; returns the loop
    /// work ∮F dδ over the last cycle and the dissipation over it.
    fn cycle(a: f64, cycles: usize) -> (f64, f64, BoucWen) {
        let p = params();
        let mut s = BoucWen::default();
        let n = 20_000;
        let (mut w, mut d0) = (0.0, 0.0);
        let mut delta = 0.0;
        for c in 0..cycles {
            if c + 1 == cycles {
                w = 0.0;
                d0 = s.dissipated_j;
            }
            for i in 1..=n {
                let next = a * (std::f64::consts::TAU * i as f64 / n as f64).sin();
                let f0 = p.force(&s, delta);
                s.step(&p, next - delta);
                let f1 = p.force(&s, next);
                w += 0.5 * (f0 + f1) * (next - delta);
                delta = next;
            }
        }
        (w, s.dissipated_j - d0, s)
    }

    /// Why: a story yielding at 1e-7 m, stepped 6e-5 m of drift at a time (0.5 m/s at the
    /// default substep, 600 δ_y), diverged the twin within 0.6 s; split into pieces and held
    /// to its bound, z stays within ±δ_y/(β+γ)^{1/n}, and a cycle's loop work is still the
    /// energy it dissipates.
    #[test]
    fn a_drift_step_far_beyond_the_yield_drift_stays_bounded() {
        let p = BoucWenParams {
            yield_drift_m: 1e-7,
            ..params()
        };
        let mut s = BoucWen::default();
        let (mut w, mut delta) = (0.0, 0.0);
        let n = 400;
        for i in 1..=n {
            let next = 6e-5 * n as f64 / std::f64::consts::TAU
                * (std::f64::consts::TAU * i as f64 / n as f64).sin();
            let f0 = p.force(&s, delta);
            s.step(&p, next - delta);
            assert!(s.z.abs() <= p.z_bound_m(), "z = {}", s.z);
            w += 0.5 * (f0 + p.force(&s, next)) * (next - delta);
            delta = next;
        }
        assert!(w > 0.0 && s.dissipated_j.is_finite());
        assert!(
            (w - s.dissipated_j).abs() < 1e-2 * w,
            "loop work {w} J vs dissipated {} J",
            s.dissipated_j
        );
    }

    /// Why: at small drift the story must be the linear one (the FRFs of the yielding
    /// specimen at small amplitude equal the linear specimen's).
    #[test]
    fn small_drift_is_the_linear_story() {
        let p = params();
        let mut s = BoucWen::default();
        let d = 1e-5; // 0.25 % of the yield drift
        s.step(&p, d);
        let f = p.force(&s, d);
        assert!((f / (p.stiffness_n_per_m * d) - 1.0).abs() < 1e-5, "{f}");
    }

    /// Why: the loop work ∮F dδ of a closed cycle is the energy the hysteresis dissipates
    /// (the stored energy returns to its value), so the run's energy balance can close.
    #[test]
    fn loop_work_equals_dissipated_energy() {
        let (w, e, _) = cycle(0.012, 3);
        assert!(w > 0.0, "a yielding cycle dissipates: {w}");
        assert!(
            (w - e).abs() < 1e-3 * w,
            "loop work {w} J vs dissipated {e} J"
        );
        // Within the yield drift the loop is thin: far less dissipated per cycle.
        let (w_small, _, _) = cycle(0.0004, 3);
        assert!(w_small < 0.01 * w, "{w_small} vs {w}");
    }

    /// Why: past yield z saturates at δ_y/(β+γ)^{1/n} and the force follows α·k·δ + the
    /// saturated part: the post-yield stiffness is α·k.
    #[test]
    fn post_yield_stiffness_is_alpha_k() {
        let p = params();
        let mut s = BoucWen::default();
        let mut delta = 0.0;
        for _ in 0..40_000 {
            s.step(&p, 1e-6);
            delta += 1e-6;
        }
        let zmax = p.yield_drift_m / (p.beta + p.gamma).powf(1.0 / p.n);
        assert!((s.z - zmax).abs() < 1e-3 * zmax, "{} vs {zmax}", s.z);
        let f0 = p.force(&s, delta);
        s.step(&p, 1e-6);
        let kt = (p.force(&s, delta + 1e-6) - f0) / 1e-6;
        assert!(
            (kt / (p.alpha * p.stiffness_n_per_m) - 1.0).abs() < 0.01,
            "{kt}"
        );
    }
}
