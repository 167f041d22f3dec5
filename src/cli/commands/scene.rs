//! `bench scene show`.

use super::parse_sets;
use crate::lab::derived_figures;
use crate::scene::load_scene;

/// Print the resolved scene and its derived figures.
pub fn show(scene: &str, specimen: &str, sets: &[String], json: bool) -> anyhow::Result<()> {
    let sets = parse_sets(sets)?;
    let (p, src) = load_scene(scene, specimen, &sets)?;
    let d = derived_figures(&p);
    if json {
        let mut v = serde_json::to_value(&p)?;
        if let Some(m) = v.as_object_mut() {
            m.insert("derived".into(), serde_json::to_value(&d)?);
            m.insert("scene_file".into(), src.scene_file.clone().into());
            m.insert("specimen_file".into(), src.specimen_file.clone().into());
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "scene {} ({}), specimen {} ({})",
        p.scene, src.scene_file, p.specimen, src.specimen_file
    );
    println!(
        "  control rate          {:>10.1} Hz, {} physics substeps",
        p.control_rate_hz,
        p.substeps()
    );
    println!(
        "  table mass            {:>10.1} kg   payload {:.1} kg",
        p.table_mass_kg, d.payload_kg
    );
    println!(
        "  base support          {:>10.1} kg, {:.3e} N/m, {:.3e} N·s/m",
        p.base_mass_kg, p.base_stiffness_n_per_m, p.base_damping_ns_per_m
    );
    println!(
        "  actuator              A = {:.3e} m², V = {:.3e} m³, β = {:.3e} Pa, k_e = {:.3e} m³/(s·N)",
        p.piston_area_m2, p.chamber_volume_m3, p.bulk_modulus_pa, p.leakage_m3_per_s_per_n
    );
    println!(
        "  valve                 k_v = {:.3e} m³/(s·V), τ = {:.1} ms, dead time {:.1} ms, ±{} V",
        p.valve_gain_m3_per_s_per_v,
        1e3 * p.valve_time_constant_s,
        1e3 * p.valve_dead_time_s,
        p.command_limit_v
    );
    println!("derived");
    println!(
        "  oil column (bare, rigid base)   {:8.2} Hz  (ζ from leakage {:.1} %)",
        d.oil_column_frequency_hz,
        100.0 * d.oil_column_leakage_damping_ratio
    );
    println!(
        "  oil column (rigid payload)      {:8.2} Hz",
        d.oil_column_frequency_rigid_payload_hz
    );
    println!(
        "  base support alone              {:8.2} Hz",
        d.base_support_frequency_hz
    );
    println!(
        "  table/base modes (oil spring)   {}",
        d.table_base_modes_hz
            .iter()
            .map(|f| format!("{f:.2} Hz"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !d.specimen_frequencies_hz.is_empty() {
        println!(
            "  specimen (fixed base)           {}",
            d.specimen_frequencies_hz
                .iter()
                .map(|f| format!("{f:.2} Hz"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    println!("envelope");
    println!("  stroke   ±{:.3} m", d.stroke_m);
    println!(
        "  velocity ±{:.3} m/s (no-load, full valve)",
        d.max_velocity_m_per_s
    );
    println!(
        "  flow     ±{:.3e} m³/s ({:.1} L/min)",
        d.max_flow_m3_per_s,
        d.max_flow_m3_per_s * 60_000.0
    );
    println!(
        "  force    ±{:.1} kN (stall, A·(P_s − P_r))",
        d.max_force_n / 1e3
    );
    println!(
        "  bare-table acceleration at stall {:.2} g",
        d.max_bare_acceleration_m_per_s2 / 9.80665
    );
    Ok(())
}
