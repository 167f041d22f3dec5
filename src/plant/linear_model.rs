//! The paper's linear model (seed paper §2–3) evaluated analytically.
//!
//! From eqs 2.4–2.6 with the specimen's apparent mass H_F,a(s) (base shear per unit table
//! acceleration, the shear building's dynamic mass):
//!
//! * eq 2.8/2.9: `x_a/u = k_v/(s(1+τs)) · ((m_t+m_b+H)s² + c_b s + k_b) / D`,
//!   `D = s(k_e + k_1 s)(m_t+H)(m_b s² + c_b s + k_b) + A((m_t+m_b+H)s² + c_b s + k_b)`;
//! * table acceleration: `a_t/u = k_v s (m_b s² + c_b s + k_b) / ((1+τs) D)`.
//!
//! Note: the printed eq 2.10 has `(m_b + H_F,a)s²` in the numerator; deriving from eqs
//! 2.4–2.6 gives `m_b s²` (a_t = F_a/(m_t+H), F_a = x_a·(m_t+H)s²·B/((m_t+H)s² + B)),
//! which is also what eq 3.2 reduces to for the bare table. We use the derivation.

use crate::scene::SceneParams;
use num_complex::Complex64;

/// The linear-model parameters, read from a scene.
#[derive(Clone, Debug)]
pub struct LinearModel {
    pub mt: f64,
    pub mb: f64,
    pub kb: f64,
    pub cb: f64,
    pub area: f64,
    pub kv: f64,
    pub tau: f64,
    pub ke: f64,
    pub k1: f64,
    pub story_m: Vec<f64>,
    pub story_k: Vec<f64>,
    pub story_c: Vec<f64>,
}

impl LinearModel {
    pub fn from_scene(p: &SceneParams) -> Self {
        Self {
            mt: p.table_mass_kg,
            mb: p.base_mass_kg,
            kb: p.base_stiffness_n_per_m,
            cb: p.base_damping_ns_per_m,
            area: p.piston_area_m2,
            kv: p.valve_gain_m3_per_s_per_v,
            tau: p.valve_time_constant_s,
            ke: p.leakage_m3_per_s_per_n,
            k1: p.k1(),
            story_m: p.story_mass_kg.clone(),
            story_k: p.story_stiffness_n_per_m.clone(),
            story_c: p.story_damping_ns_per_m.clone(),
        }
    }

    /// H_F,a(s): the specimen's apparent (dynamic) mass, kg. Zero for a bare table.
    pub fn specimen_apparent_mass(&self, s: Complex64) -> Complex64 {
        let mut above = Complex64::new(0.0, 0.0);
        for i in (0..self.story_m.len()).rev() {
            let z = Complex64::new(self.story_k[i], 0.0) + s * self.story_c[i];
            let m = above + self.story_m[i];
            above = m * z / (m * s * s + z);
        }
        above
    }

    fn base_poly(&self, s: Complex64) -> Complex64 {
        s * s * self.mb + s * self.cb + self.kb
    }

    fn d(&self, s: Complex64, h: Complex64) -> Complex64 {
        let mt = h + self.mt;
        let b = self.base_poly(s);
        s * (s * self.k1 + self.ke) * mt * b + (mt * s * s + b) * self.area
    }

    /// Eq 2.8: valve command (V) → actuator displacement (m).
    pub fn h_xa_u(&self, s: Complex64) -> Complex64 {
        let h = self.specimen_apparent_mass(s);
        let num = (h + self.mt) * s * s + self.base_poly(s);
        self.kv / (s * (s * self.tau + 1.0)) * num / self.d(s, h)
    }

    /// Valve command (V) → absolute table acceleration (m/s²) (eq 2.10 as derived above).
    pub fn h_a_u(&self, s: Complex64) -> Complex64 {
        let h = self.specimen_apparent_mass(s);
        self.kv * s * self.base_poly(s) / ((s * self.tau + 1.0) * self.d(s, h))
    }
}

/// Frequency response at `f_hz` of the zero-order-hold discretisation (period `dt`) of a
/// continuous system `h(s)`: `H_zoh(e^{jωT}) = (1 − e^{−jωT}) Σ_k H(jω_k)/(jω_k T)`,
/// ω_k = ω + 2πk/T, summed over |k| ≤ `terms` (the tail falls as k^−(r+1)).
pub fn zoh_response(
    h: impl Fn(Complex64) -> Complex64,
    f_hz: f64,
    dt: f64,
    terms: i64,
) -> Complex64 {
    let w = std::f64::consts::TAU * f_hz;
    let ws = std::f64::consts::TAU / dt;
    let mut sum = Complex64::new(0.0, 0.0);
    for k in -terms..=terms {
        let wk = w + ws * k as f64;
        let s = Complex64::new(0.0, wk);
        sum += h(s) / (s * dt);
    }
    (Complex64::new(1.0, 0.0) - Complex64::from_polar(1.0, -w * dt)) * sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_scene;

    fn model(spec: &str) -> LinearModel {
        let (p, _) = load_scene("jhu", spec, &[]).expect("scene");
        LinearModel::from_scene(&p)
    }

    /// The specimen's apparent mass is its total mass at DC (rigid-body limit).
    #[test]
    fn apparent_mass_is_total_mass_at_dc() {
        let m = model("3story");
        let h = m.specimen_apparent_mass(Complex64::new(0.0, 1e-6));
        assert!((h.re - 300.0).abs() < 1e-6 && h.im.abs() < 1e-3, "{h}");
    }

    /// Bare table: the transfer functions reduce to the paper's eqs 3.1–3.3 exactly.
    #[test]
    fn bare_model_equals_paper_eq_3_1_and_3_2() {
        let m = model("bare");
        for f in [0.5, 3.0, 27.0, 80.0] {
            let s = Complex64::new(0.0, std::f64::consts::TAU * f);
            let db = s * s * m.mb + s * m.cb + m.kb;
            let dbar = s * m.mt * (s * m.k1 + m.ke) * db
                + m.area * ((m.mt + m.mb) * s * s + s * m.cb + m.kb);
            let h31 =
                m.kv / (s * (s * m.tau + 1.0)) * ((m.mt + m.mb) * s * s + s * m.cb + m.kb) / dbar;
            let h32 = m.kv * s / (s * m.tau + 1.0) * db / dbar;
            assert!(((m.h_xa_u(s) - h31) / h31).norm() < 1e-12);
            assert!(((m.h_a_u(s) - h32) / h32).norm() < 1e-12);
        }
    }

    /// Far below the oil column the actuator is an integrator: x_a/u → k_v/(A s).
    #[test]
    fn low_frequency_displacement_is_an_integrator() {
        let m = model("bare");
        let s = Complex64::new(0.0, std::f64::consts::TAU * 0.05);
        let h = m.h_xa_u(s);
        let ideal = m.kv / (m.area * s);
        assert!(((h - ideal) / ideal).norm() < 0.01);
    }

    /// ZOH of an integrator k/s is kT/(z−1) exactly.
    #[test]
    fn zoh_of_integrator_is_exact() {
        let dt = 1.0 / 100.0;
        let f = 7.0;
        let h = zoh_response(|s| 2.0 / s, f, dt, 20_000);
        let z = Complex64::from_polar(1.0, std::f64::consts::TAU * f * dt);
        let exact = 2.0 * dt / (z - 1.0);
        assert!(((h - exact) / exact).norm() < 1e-4, "{h} vs {exact}");
    }
}
