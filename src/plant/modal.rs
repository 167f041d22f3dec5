//! Derived figures of a scene: modal frequencies and the table's envelope.

use crate::scene::SceneParams;
use nalgebra::{DMatrix, SymmetricEigen};
use serde::Serialize;

/// Modes of the fixed-base shear building: (ω_j in rad/s ascending, mass-normalised
/// shapes φ_j with φᵀMφ = 1, one Vec per mode).
pub fn shear_building_modes(masses: &[f64], springs: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = masses.len();
    if n == 0 {
        return (Vec::new(), Vec::new());
    }
    let mut a = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        a[(i, i)] += springs[i];
        if i > 0 {
            a[(i - 1, i - 1)] += springs[i];
            a[(i - 1, i)] -= springs[i];
            a[(i, i - 1)] -= springs[i];
        }
    }
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] /= (masses[i] * masses[j]).sqrt();
        }
    }
    let eig = SymmetricEigen::new(a);
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let w = idx
        .iter()
        .map(|&i| eig.eigenvalues[i].max(0.0).sqrt())
        .collect();
    let shapes = idx
        .iter()
        .map(|&j| {
            let mut phi: Vec<f64> = (0..n)
                .map(|i| eig.eigenvectors[(i, j)] / masses[i].sqrt())
                .collect();
            if phi[n - 1] < 0.0 {
                phi.iter_mut().for_each(|v| *v = -*v);
            }
            phi
        })
        .collect();
    (w, shapes)
}

/// Natural frequencies (Hz) of undamped chain `masses` linked by `springs`, where spring i
/// joins mass i−1 to mass i and spring 0 joins mass 0 to ground (a fixed-base shear
/// building). Sorted ascending.
pub fn shear_building_frequencies_hz(masses: &[f64], springs: &[f64]) -> Vec<f64> {
    let (w, _) = shear_building_modes(masses, springs);
    w.iter().map(|w| w / std::f64::consts::TAU).collect()
}

/// Figures derived from a scene that a table engineer checks first.
#[derive(Clone, Debug, Serialize)]
pub struct DerivedFigures {
    /// sqrt(4βA²/(V m_t))/(2π), bare table on a rigid base, Hz.
    pub oil_column_frequency_hz: f64,
    /// Same with the specimen mass rigidly attached, Hz.
    pub oil_column_frequency_rigid_payload_hz: f64,
    /// sqrt(k_b/m_b)/(2π), Hz.
    pub base_support_frequency_hz: f64,
    /// Coupled table/base modes with locked valve (oil spring), bare table, Hz.
    pub table_base_modes_hz: Vec<f64>,
    /// Specimen fixed-base modal frequencies, Hz.
    pub specimen_frequencies_hz: Vec<f64>,
    /// Oil-column damping ratio from leakage alone, bare table on a rigid base.
    pub oil_column_leakage_damping_ratio: f64,
    pub oil_column_stiffness_n_per_m: f64,
    /// k_1 = V/(4βA), m³/N.
    pub k1_m3_per_n: f64,
    /// Stall force A·(P_s − P_r), N.
    pub max_force_n: f64,
    /// No-load velocity 10 V·k_v/A, m/s.
    pub max_velocity_m_per_s: f64,
    /// Full-open no-load flow, m³/s.
    pub max_flow_m3_per_s: f64,
    pub stroke_m: f64,
    pub payload_kg: f64,
    /// Bare-table peak acceleration at stall force, m/s².
    pub max_bare_acceleration_m_per_s2: f64,
}

/// Compute the derived figures of a scene.
pub fn derived_figures(p: &SceneParams) -> DerivedFigures {
    let k_oil = p.oil_stiffness_n_per_m();
    let tau = std::f64::consts::TAU;
    let f_oil = (k_oil / p.table_mass_kg).sqrt() / tau;
    let payload = p.specimen_mass_kg();
    let f_oil_payload = (k_oil / (p.table_mass_kg + payload)).sqrt() / tau;
    // Table on the oil spring, which reacts on the base; base on its spring to ground.
    // Coordinates (x_b, x_t): a chain ground–k_b–base–k_oil–table.
    let modes = shear_building_frequencies_hz(
        &[p.base_mass_kg, p.table_mass_kg],
        &[p.base_stiffness_n_per_m, k_oil],
    );
    let wn = tau * f_oil;
    let zeta = p.leakage_m3_per_s_per_n / (2.0 * p.k1() * wn);
    let max_force = p.piston_area_m2 * (p.supply_pressure_pa - p.return_pressure_pa);
    let q_max = p.command_limit_v * p.valve_gain_m3_per_s_per_v;
    DerivedFigures {
        oil_column_frequency_hz: f_oil,
        oil_column_frequency_rigid_payload_hz: f_oil_payload,
        base_support_frequency_hz: (p.base_stiffness_n_per_m / p.base_mass_kg).sqrt() / tau,
        table_base_modes_hz: modes,
        specimen_frequencies_hz: shear_building_frequencies_hz(
            &p.story_mass_kg,
            &p.story_stiffness_n_per_m,
        ),
        oil_column_leakage_damping_ratio: zeta,
        oil_column_stiffness_n_per_m: k_oil,
        k1_m3_per_n: p.k1(),
        max_force_n: max_force,
        max_velocity_m_per_s: q_max / p.piston_area_m2,
        max_flow_m3_per_s: q_max,
        stroke_m: p.stroke_m,
        payload_kg: payload,
        max_bare_acceleration_m_per_s2: max_force / p.table_mass_kg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A uniform 3-story shear building has ω² = 4 sin²((2j−1)π/14)·k/m.
    #[test]
    fn uniform_three_story_matches_closed_form() {
        let f = shear_building_frequencies_hz(&[100.0; 3], &[1.794e5; 3]);
        for (j, fj) in f.iter().enumerate() {
            let lam = 4.0
                * (((2 * j + 1) as f64) * std::f64::consts::PI / 14.0)
                    .sin()
                    .powi(2);
            let exact = (lam * 1.794e5 / 100.0).sqrt() / std::f64::consts::TAU;
            assert!((fj - exact).abs() / exact < 1e-10);
        }
        assert!((f[0] - 3.0).abs() < 0.01, "first mode {}", f[0]);
    }
}
