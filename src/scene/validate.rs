//! Physical sanity checks on a resolved scene; errors name the file, line and key.

use super::error::SceneError;
use super::params::{SceneParams, ValveModel};
use super::source::SceneSource;
use crate::signal::{num, num_sig};

/// Check that every value is physical. The first violation is reported.
pub fn validate(p: &SceneParams, src: &SceneSource) -> Result<(), SceneError> {
    let fail = |key: &str, value: String, reason: &str| {
        let (file, line) = src.locate(key);
        Err(SceneError::Invalid {
            location: if line > 0 {
                format!("{file}:{line}")
            } else {
                file
            },
            key: key.to_string(),
            value,
            reason: reason.to_string(),
        })
    };
    let positive: [(&str, f64); 17] = [
        ("control_rate_hz", p.control_rate_hz),
        ("physics_substeps", p.physics_substeps),
        ("table_mass_kg", p.table_mass_kg),
        ("table_size_m", p.table_size_m),
        ("stroke_m", p.stroke_m),
        ("base_mass_kg", p.base_mass_kg),
        ("base_stiffness_n_per_m", p.base_stiffness_n_per_m),
        ("piston_area_m2", p.piston_area_m2),
        ("chamber_volume_m3", p.chamber_volume_m3),
        ("bulk_modulus_pa", p.bulk_modulus_pa),
        ("supply_pressure_pa", p.supply_pressure_pa),
        ("valve_gain_m3_per_s_per_v", p.valve_gain_m3_per_s_per_v),
        ("valve_time_constant_s", p.valve_time_constant_s),
        ("valve_natural_frequency_hz", p.valve_natural_frequency_hz),
        ("command_limit_v", p.command_limit_v),
        ("lvdt_range_m", p.lvdt_range_m),
        (
            "accelerometer_range_m_per_s2",
            p.accelerometer_range_m_per_s2,
        ),
    ];
    for (k, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return fail(k, num(v), "must be a finite number > 0");
        }
    }
    if let Some(v) = p.rated_velocity_m_per_s
        && !(v.is_finite() && v > 0.0)
    {
        return fail(
            "rated_velocity_m_per_s",
            num(v),
            "must be a finite number > 0",
        );
    }
    let non_negative: [(&str, f64); 14] = [
        ("guide_friction_coefficient", p.guide_friction_coefficient),
        ("guide_viscous_ns_per_m", p.guide_viscous_ns_per_m),
        ("base_damping_ns_per_m", p.base_damping_ns_per_m),
        ("leakage_m3_per_s_per_n", p.leakage_m3_per_s_per_n),
        ("return_pressure_pa", p.return_pressure_pa),
        ("valve_dead_time_s", p.valve_dead_time_s),
        ("valve_damping_ratio", p.valve_damping_ratio),
        ("lvdt_noise_m", p.lvdt_noise_m),
        (
            "accelerometer_noise_m_per_s2",
            p.accelerometer_noise_m_per_s2,
        ),
        ("force_noise_n", p.force_noise_n),
        ("pressure_noise_pa", p.pressure_noise_pa),
        ("dac_bits", p.dac_bits),
        ("adc_bits", p.adc_bits),
        ("sensor_delay_samples", p.sensor_delay_samples),
    ];
    for (k, v) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            return fail(k, num(v), "must be a finite number ≥ 0");
        }
    }
    // Physical ranges: far beyond any real table, but finite, so nothing downstream
    // (delay buffers, stiffness, allocation) is asked for the absurd.
    let ranges: [(&str, f64, f64, f64); 35] = [
        ("table_mass_kg", p.table_mass_kg, 0.0, 2e6),
        ("table_size_m", p.table_size_m, 0.0, 100.0),
        ("stroke_m", p.stroke_m, 0.0, 5.0),
        (
            "guide_friction_coefficient",
            p.guide_friction_coefficient,
            0.0,
            1.0,
        ),
        ("guide_viscous_ns_per_m", p.guide_viscous_ns_per_m, 0.0, 1e8),
        (
            "guide_friction_transition_m_per_s",
            p.guide_friction_transition_m_per_s,
            0.0,
            10.0,
        ),
        ("base_mass_kg", p.base_mass_kg, 0.0, 1e9),
        (
            "base_stiffness_n_per_m",
            p.base_stiffness_n_per_m,
            0.0,
            1e13,
        ),
        ("base_damping_ns_per_m", p.base_damping_ns_per_m, 0.0, 1e12),
        ("piston_area_m2", p.piston_area_m2, 0.0, 10.0),
        ("chamber_volume_m3", p.chamber_volume_m3, 0.0, 100.0),
        ("bulk_modulus_pa", p.bulk_modulus_pa, 0.0, 1e11),
        (
            "leakage_m3_per_s_per_n",
            p.leakage_m3_per_s_per_n,
            0.0,
            1e-3,
        ),
        ("supply_pressure_pa", p.supply_pressure_pa, 0.0, 1e9),
        ("return_pressure_pa", p.return_pressure_pa, 0.0, 1e9),
        (
            "valve_gain_m3_per_s_per_v",
            p.valve_gain_m3_per_s_per_v,
            0.0,
            10.0,
        ),
        ("valve_time_constant_s", p.valve_time_constant_s, 0.0, 1.0),
        ("valve_dead_time_s", p.valve_dead_time_s, 0.0, 1.0),
        (
            "valve_natural_frequency_hz",
            p.valve_natural_frequency_hz,
            0.0,
            1e4,
        ),
        ("valve_damping_ratio", p.valve_damping_ratio, 0.0, 10.0),
        ("command_limit_v", p.command_limit_v, 0.0, 100.0),
        ("dac_bits", p.dac_bits, 0.0, 32.0),
        ("adc_bits", p.adc_bits, 0.0, 32.0),
        ("lvdt_noise_m", p.lvdt_noise_m, 0.0, 1.0),
        ("lvdt_range_m", p.lvdt_range_m, 0.0, 10.0),
        (
            "accelerometer_noise_m_per_s2",
            p.accelerometer_noise_m_per_s2,
            0.0,
            1e3,
        ),
        (
            "accelerometer_range_m_per_s2",
            p.accelerometer_range_m_per_s2,
            0.0,
            1e5,
        ),
        ("force_noise_n", p.force_noise_n, 0.0, 1e9),
        ("force_range_n", p.force_range_n, f64::MIN_POSITIVE, 1e10),
        ("pressure_noise_pa", p.pressure_noise_pa, 0.0, 1e8),
        (
            "pressure_range_pa",
            p.pressure_range_pa,
            f64::MIN_POSITIVE,
            1e10,
        ),
        ("story_height_m", p.story_height_m, 0.0, 100.0),
        (
            "rated_velocity_m_per_s",
            p.rated_velocity_m_per_s.unwrap_or(1.0),
            f64::MIN_POSITIVE,
            10.0,
        ),
        ("control_rate_hz", p.control_rate_hz, 100.0, 100_000.0),
        ("physics_substeps", p.physics_substeps, 1.0, 64.0),
    ];
    for (k, v, lo, hi) in ranges {
        if !(v.is_finite() && v >= lo && v <= hi) {
            // A lower bound of f64::MIN_POSITIVE is "> 0", not 300 digits of it.
            let reason = if lo > 0.0 && lo < 1e-300 {
                format!("must be a finite number > 0 and ≤ {} (SI units)", num(hi))
            } else {
                format!(
                    "must be a finite number from {} to {} (SI units)",
                    num(lo),
                    num(hi)
                )
            };
            return fail(k, num(v), &reason);
        }
    }
    if p.story_mass_kg.len() > MAX_STORIES {
        return fail(
            "story_mass_kg",
            format!("{} stories", p.story_mass_kg.len()),
            &format!("at most {MAX_STORIES} stories"),
        );
    }
    for (k, list, hi) in [
        ("story_mass_kg", &p.story_mass_kg, 1e7),
        ("story_stiffness_n_per_m", &p.story_stiffness_n_per_m, 1e13),
        ("story_damping_ns_per_m", &p.story_damping_ns_per_m, 1e12),
    ] {
        for (i, &v) in list.iter().enumerate() {
            if v > hi {
                return fail(
                    k,
                    format!("{} (story {})", num(v), i + 1),
                    &format!("must be ≤ {hi:e}"),
                );
            }
        }
    }
    if p.control_rate_hz < 100.0 || p.control_rate_hz > 100_000.0 {
        return fail(
            "control_rate_hz",
            num(p.control_rate_hz),
            "must lie in 100..100000 Hz (a servo-hydraulic controller's range)",
        );
    }
    if p.physics_substeps.fract() != 0.0 || p.physics_substeps > 64.0 {
        return fail(
            "physics_substeps",
            num(p.physics_substeps),
            "must be a whole number from 1 to 64",
        );
    }
    if p.sensor_delay_samples.fract() != 0.0 || p.sensor_delay_samples > 16.0 {
        return fail(
            "sensor_delay_samples",
            num(p.sensor_delay_samples),
            "must be a whole number from 0 to 16",
        );
    }
    if p.return_pressure_pa >= p.supply_pressure_pa {
        // Name the one given on the command line: `--set supply_pressure_pa=1e5` was
        // refused as the scene file's return pressure.
        let supply_set = src.locate("supply_pressure_pa").0.starts_with("--set");
        let return_set = src.locate("return_pressure_pa").0.starts_with("--set");
        return if supply_set && !return_set {
            fail(
                "supply_pressure_pa",
                num(p.supply_pressure_pa),
                &format!(
                    "must be above return_pressure_pa = {} Pa",
                    num(p.return_pressure_pa)
                ),
            )
        } else {
            fail(
                "return_pressure_pa",
                num(p.return_pressure_pa),
                &format!(
                    "must be below supply_pressure_pa = {} Pa",
                    num(p.supply_pressure_pa)
                ),
            )
        };
    }
    if p.guide_friction_coefficient > 0.0 && p.guide_friction_transition_m_per_s <= 0.0 {
        return fail(
            "guide_friction_transition_m_per_s",
            num(p.guide_friction_transition_m_per_s),
            "must be > 0 when there is Coulomb friction",
        );
    }
    let swept = p.piston_area_m2 * p.stroke_m;
    if p.chamber_volume_m3 <= 2.0 * swept {
        return fail(
            "chamber_volume_m3",
            num(p.chamber_volume_m3),
            &format!(
                "total volume must exceed twice the swept volume, 2 × piston_area_m2 {} × stroke_m {} = {:.3e} m³ \
                 (each chamber keeps oil at end of stroke); raise chamber_volume_m3 with the area or stroke",
                num(p.piston_area_m2),
                num(p.stroke_m),
                2.0 * swept
            ),
        );
    }
    let n = p.story_mass_kg.len();
    if p.story_stiffness_n_per_m.len() != n || p.story_damping_ns_per_m.len() != n {
        return fail(
            "story_stiffness_n_per_m",
            format!(
                "{} / {} entries",
                p.story_stiffness_n_per_m.len(),
                p.story_damping_ns_per_m.len()
            ),
            &format!("story_mass_kg has {n} entries; stiffness and damping must match"),
        );
    }
    for (k, list, strict) in [
        ("story_mass_kg", &p.story_mass_kg, true),
        ("story_stiffness_n_per_m", &p.story_stiffness_n_per_m, true),
        ("story_damping_ns_per_m", &p.story_damping_ns_per_m, false),
    ] {
        for (i, &v) in list.iter().enumerate() {
            let ok = v.is_finite() && if strict { v > 0.0 } else { v >= 0.0 };
            if !ok {
                return fail(
                    k,
                    format!("{} (story {})", num(v), i + 1),
                    if strict {
                        "must be > 0"
                    } else {
                        "must be ≥ 0"
                    },
                );
            }
        }
    }
    let y = &p.story_yield_drift_m;
    if !y.is_empty() && y.len() != n {
        return fail(
            "story_yield_drift_m",
            format!("{} entries", y.len()),
            &format!("story_mass_kg has {n} entries; give a yield drift per story, or none"),
        );
    }
    if let Some((i, v)) = y
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v > 0.0 && **v <= 1.0))
    {
        return fail(
            "story_yield_drift_m",
            format!("{} (story {})", num(*v), i + 1),
            "must be > 0 and ≤ 1 m",
        );
    }
    for (k, v, lo, hi) in [
        ("story_post_yield_ratio", p.story_post_yield_ratio, 0.0, 1.0),
        ("bouc_wen_n", p.bouc_wen_n, 1.0, 20.0),
        ("bouc_wen_beta", p.bouc_wen_beta, -10.0, 10.0),
        ("bouc_wen_gamma", p.bouc_wen_gamma, -10.0, 10.0),
    ] {
        if !(v.is_finite() && v >= lo && v <= hi) {
            return fail(k, num(v), &format!("must be within {lo} … {hi}"));
        }
    }
    if !y.is_empty() && p.bouc_wen_beta + p.bouc_wen_gamma <= 0.0 {
        return fail(
            "bouc_wen_beta",
            format!("{} + γ {}", p.bouc_wen_beta, p.bouc_wen_gamma),
            "β + γ must be > 0 (else the hysteretic force does not saturate)",
        );
    }
    for (k, v, lo, hi) in [
        ("block_mass_kg", p.block_mass_kg, 0.0, 1e5),
        ("block_half_width_m", p.block_half_width_m, 1e-3, 10.0),
        ("block_half_height_m", p.block_half_height_m, 1e-3, 10.0),
        ("block_friction", p.block_friction, 0.0, 5.0),
        ("block_restitution", p.block_restitution, 0.0, 1.0),
    ] {
        if !(v.is_finite() && v >= lo && v <= hi) {
            return fail(k, num(v), &format!("must be within {lo} … {hi}"));
        }
    }
    if p.has_block() && n > 0 {
        return fail(
            "block_mass_kg",
            format!("{} with {n} stories", p.block_mass_kg),
            "a block stands on the bare table: give no stories (story_mass_kg = [])",
        );
    }
    stiffness_within_step(p, &fail)?;
    damping_within_step(p, &fail)?;
    valve_within_step(p, &fail)?;
    Ok(())
}

/// The physics substep h = 1/(control rate × substeps), s, that every bound below is on.
fn physics_step_s(p: &SceneParams) -> f64 {
    1.0 / (p.control_rate_hz * p.physics_substeps)
}

/// Most a spool's fastest rate times the physics substep may be (see [`valve_within_step`]).
pub const SPOOL_STEP_BOUND: f64 = 2.5;

/// The spool must be resolved by the physics substep too: the hydraulic ODE is stepped by
/// RK4 over h, stable for a rate λ to |λ|·h ≈ 2.8 on the real axis and along the imaginary
/// one, and to no less than 2.62 between (a spool of ζ 0.5); a scene keeps
/// [`SPOOL_STEP_BOUND`]. A lag's rate is 1/τ; a second-order spool's fastest is
/// ω_n·(ζ + √(ζ² − 1)) past critical damping, ω_n below it. Why: `--set
/// valve_time_constant_s=1e-5` (h/τ = 12) passed, the spool rang from stop to stop every
/// step and no identification level gave a design; measured at 4096 Hz × 2, a lag runs
/// at h/τ = 2.44 and fails at 3.05, a 250 Hz, ζ 10 spool (3.84) diverged in 0.07 s and a
/// 150 Hz one (2.30) ran.
fn valve_within_step(
    p: &SceneParams,
    fail: &dyn Fn(&str, String, &str) -> Result<(), SceneError>,
) -> Result<(), SceneError> {
    let h = physics_step_s(p);
    let step = format!(
        "too fast for the physics step ({:.0} Hz × {} substeps, h = {} µs)",
        p.control_rate_hz,
        p.physics_substeps,
        num_sig(1e6 * h, 3)
    );
    // The paper's linear plant is a first-order lag whatever the nonlinear spool is.
    if h / p.valve_time_constant_s > SPOOL_STEP_BOUND {
        return fail(
            "valve_time_constant_s",
            num(p.valve_time_constant_s),
            &format!(
                "is {step}: h/τ = {} > {SPOOL_STEP_BOUND}; raise physics_substeps or control_rate_hz",
                num_sig(h / p.valve_time_constant_s, 3)
            ),
        );
    }
    if p.valve_model == ValveModel::SecondOrder {
        let (wn, z) = (
            std::f64::consts::TAU * p.valve_natural_frequency_hz,
            p.valve_damping_ratio,
        );
        let rate = if z > 1.0 {
            wn * (z + (z * z - 1.0).sqrt())
        } else {
            wn
        };
        if rate * h > SPOOL_STEP_BOUND {
            let (key, value) = if z > 1.0 {
                ("valve_damping_ratio", num(z))
            } else {
                (
                    "valve_natural_frequency_hz",
                    num(p.valve_natural_frequency_hz),
                )
            };
            return fail(
                key,
                value,
                &format!(
                    "gives a spool of {} Hz, ζ {}, whose fastest rate is {step}: {}·h = {} > {SPOOL_STEP_BOUND}; raise physics_substeps or control_rate_hz",
                    num(p.valve_natural_frequency_hz),
                    num(z),
                    if z > 1.0 {
                        "ω_n(ζ + √(ζ² − 1))"
                    } else {
                        "ω_n"
                    },
                    num_sig(rate * h, 3)
                ),
            );
        }
    }
    Ok(())
}

/// Share of the damped step's stability bound a scene may use (see
/// [`damping_within_step`]).
pub const DAMPING_STEP_MARGIN: f64 = 0.8;

/// The fastest damper must be resolved by the physics substep too. Dampers act through
/// the extrapolated velocity 1.5·v_{n−½} − 0.5·v_{n−3/2} (`plant::twin`), which for a mode
/// of damping rate λ (s⁻¹) and frequency ω is stable to h·λ ≤ 1 − (ω·h)²/4 (1 undamped,
/// 0.75 at ω·h = 1); a scene may use [`DAMPING_STEP_MARGIN`] of that. A story's damper acts
/// on both its floors, so a floor's rate is bounded by its row of M⁻¹C (Gershgorin):
/// λ ≤ 2(c_i + c_{i+1})/m_i, the dampers below and above floor i over its mass (4c/m in a
/// uniform building, as ω ≤ 2·sqrt(k/m)); the base's on the base mass. A uniform
/// 100-floor building of 3 kg floors (`shear-100`: c = 9259 N·s/m) has h·λ = 1.51 at
/// 4096 Hz × 2 and diverged within 0.2 s; a 10 kg floor under a 240 kg one whose story
/// damper is 89 150 N·s/m (session 34's fuzzing) passed the story's own 4c/m (1486 s⁻¹)
/// and diverged at 0.55 s: on the light floor the rate is 17 800 s⁻¹.
fn damping_within_step(
    p: &SceneParams,
    fail: &dyn Fn(&str, String, &str) -> Result<(), SceneError>,
) -> Result<(), SceneError> {
    let h = physics_step_s(p);
    let base = (
        "base_damping_ns_per_m",
        p.base_damping_ns_per_m,
        p.base_damping_ns_per_m / p.base_mass_kg,
        (p.base_stiffness_n_per_m / p.base_mass_kg).sqrt(),
        format!("base_mass_kg = {}", num(p.base_mass_kg)),
        "c/m",
    );
    let stories = floors(p).map(|f| {
        (
            "story_damping_ns_per_m",
            f.damper_value,
            f.damping_rate,
            f.omega,
            f.mass_text.clone(),
            if f.has_above {
                "2(c_i + c_{i+1})/m_i"
            } else {
                "2c/m"
            },
        )
    });
    for (key, c, rate, w, mass, form) in std::iter::once(base).chain(stories) {
        let bound = DAMPING_STEP_MARGIN * (1.0 - 0.25 * (w * h).powi(2));
        if rate * h > bound {
            return fail(
                key,
                num(c),
                &format!(
                    "with {mass} gives a damping rate {form} = {} s⁻¹, too fast for the physics step ({:.0} Hz × {} substeps): h·{form} = {} > {} ({DAMPING_STEP_MARGIN} of the dampers' bound 1 − (ω·h)²/4); raise physics_substeps or control_rate_hz",
                    num_sig(rate, 4),
                    p.control_rate_hz,
                    p.physics_substeps,
                    num_sig(rate * h, 3),
                    num_sig(bound, 3)
                ),
            );
        }
    }
    Ok(())
}

/// One floor's bounds on the physics step: its row sums of M⁻¹K and M⁻¹C (Gershgorin),
/// with the story (below or above it) that dominates each, to name in a refusal.
struct FloorBounds {
    /// ω ≤ sqrt(2(k_i + k_{i+1})/m_i), rad/s.
    omega: f64,
    /// λ ≤ 2(c_i + c_{i+1})/m_i, s⁻¹.
    damping_rate: f64,
    /// The larger of the two springs and of the two dampers, as set.
    spring_value: f64,
    damper_value: f64,
    /// `story_mass_kg = …` of this floor (and which floor, when it has a story above).
    mass_text: String,
    has_above: bool,
}

fn floors(p: &SceneParams) -> impl Iterator<Item = FloorBounds> + '_ {
    let (k, c, m) = (
        &p.story_stiffness_n_per_m,
        &p.story_damping_ns_per_m,
        &p.story_mass_kg,
    );
    (0..m.len().min(k.len()).min(c.len())).map(move |i| {
        let (k_up, c_up) = (
            k.get(i + 1).copied().unwrap_or(0.0),
            c.get(i + 1).copied().unwrap_or(0.0),
        );
        let has_above = i + 1 < m.len();
        let mass_text = if has_above {
            format!(
                "story_mass_kg = {} (floor {}, between stories {} and {})",
                num(m[i]),
                i + 1,
                i + 1,
                i + 2
            )
        } else {
            format!("story_mass_kg = {}", num(m[i]))
        };
        FloorBounds {
            omega: (2.0 * (k[i] + k_up) / m[i]).sqrt(),
            damping_rate: 2.0 * (c[i] + c_up) / m[i],
            spring_value: k[i].max(k_up),
            damper_value: c[i].max(c_up),
            mass_text,
            has_above,
        }
    })
}

/// Most stories a specimen may have (as `shear-N`).
pub const MAX_STORIES: usize = 100;

/// The stiffest element must be resolved by the physics substep: ω·h ≤ 1 for the oil
/// column, the base support and each story (the leapfrog/RK4 coupling is stable to ω·h = 2).
fn stiffness_within_step(
    p: &SceneParams,
    fail: &dyn Fn(&str, String, &str) -> Result<(), SceneError>,
) -> Result<(), SceneError> {
    let h = physics_step_s(p);
    let oil = (p.oil_stiffness_n_per_m() / p.table_mass_kg).sqrt();
    let base = (p.base_stiffness_n_per_m / p.base_mass_kg).sqrt();
    // (key, ω, value, the mass it acts on: the mode is stiffness over mass, and either may
    // be what was set).
    let mut worst = (
        "bulk_modulus_pa",
        oil,
        p.bulk_modulus_pa,
        format!("table_mass_kg = {}", num(p.table_mass_kg)),
    );
    if base > worst.1 {
        worst = (
            "base_stiffness_n_per_m",
            base,
            p.base_stiffness_n_per_m,
            format!("base_mass_kg = {}", num(p.base_mass_kg)),
        );
    }
    for f in floors(p) {
        // A story between two floors: its spring acts on both, so a floor's frequency is
        // bounded by its row of M⁻¹K, ω² ≤ 2(k_i + k_{i+1})/m_i (4k/m in a uniform building).
        if f.omega > worst.1 {
            worst = (
                "story_stiffness_n_per_m",
                f.omega,
                f.spring_value,
                f.mass_text,
            );
        }
    }
    if worst.1 * h > 1.0 {
        return fail(
            worst.0,
            num(worst.2),
            &format!(
                "with {} gives a {} Hz mode, too stiff for the physics step ({:.0} Hz × {} substeps): ω·h = {} > 1; raise physics_substeps or control_rate_hz",
                worst.3,
                num_sig(worst.1 / std::f64::consts::TAU, 3),
                p.control_rate_hz,
                p.physics_substeps,
                num_sig(worst.1 * h, 3)
            ),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::scene::{SceneError, load_scene};

    /// A negative mass is an error that names the key.
    #[test]
    fn negative_mass_is_rejected_with_key() {
        let sets = vec![("table_mass_kg".to_string(), "-5".to_string())];
        let e = load_scene("jhu", "bare", &sets).unwrap_err();
        match e {
            SceneError::Invalid { key, .. } => assert_eq!(key, "table_mass_kg"),
            other => panic!("unexpected {other}"),
        }
    }

    /// Why: absurd but finite values (1e308 kg, 1e9 s of dead time, a negative load-cell
    /// range) must be bad input naming the key, never a panic or an abort later.
    #[test]
    fn absurd_values_are_rejected_with_their_key() {
        for (k, v) in [
            ("table_mass_kg", "1e308"),
            ("bulk_modulus_pa", "1e308"),
            ("valve_dead_time_s", "1e9"),
            ("force_range_n", "-5"),
            ("adc_bits", "60"),
        ] {
            let sets = vec![(k.to_string(), v.to_string())];
            match load_scene("jhu", "bare", &sets) {
                Err(SceneError::Invalid { key, .. }) => assert_eq!(key, k),
                other => panic!("{k}={v}: {other:?}"),
            }
        }
        let many = vec!["100"; 101].join(",");
        let sets: Vec<(String, String)> = [
            "story_mass_kg",
            "story_stiffness_n_per_m",
            "story_damping_ns_per_m",
        ]
        .iter()
        .map(|k| (k.to_string(), many.clone()))
        .collect();
        assert!(load_scene("jhu", "bare", &sets).is_err());
    }

    /// Why: a refused value's limits are read by a person: a range that starts at
    /// f64::MIN_POSITIVE must say "> 0", not print its 300 digits, and 32 reads 32, not 3.2e1.
    #[test]
    fn a_range_limit_reads_as_a_short_number() {
        for (k, v, says) in [
            ("force_range_n", "0", "> 0 and ≤ 1e10"),
            ("adc_bits", "40", "from 0 to 32 "),
            ("story_height_m", "200", "from 0 to 100 "),
        ] {
            let sets = vec![(k.to_string(), v.to_string())];
            match load_scene("jhu", "bare", &sets) {
                Err(e @ SceneError::Invalid { .. }) => {
                    let m = e.to_string();
                    assert!(m.contains(says) && m.len() < 200, "{k}={v}: {m}");
                }
                other => panic!("{k}={v}: {other:?}"),
            }
        }
    }

    /// Why: the dampers act through the extrapolated velocity 1.5·v_{n−½} − 0.5·v_{n−3/2}
    /// with the springs on x_n and the symplectic step; for one mode (h = 1, damping rate
    /// a, frequency b) that recurrence's spectral radius passes 1 at a = 1 − b²/4, the
    /// bound `damping_within_step` takes 0.8 of. Checked here by bisection on the
    /// recurrence's companion matrix (its characteristic polynomial, via the Jury test).
    #[test]
    fn the_extrapolated_dampers_bound_is_one_minus_a_quarter_of_omega_h_squared() {
        // State (x_n, v_{n−½}, v_{n−3/2}); v⁺ = v − b²x − a(1.5v − 0.5v₋), x⁺ = x + v⁺.
        let stable = |a: f64, b: f64| {
            // Characteristic polynomial z³ + c2 z² + c1 z + c0 of the update.
            let m = [
                [1.0 - b * b, 1.0 - 1.5 * a, 0.5 * a],
                [-b * b, 1.0 - 1.5 * a, 0.5 * a],
                [0.0, 1.0, 0.0],
            ];
            let tr = m[0][0] + m[1][1] + m[2][2];
            let minors = m[0][0] * m[1][1] - m[0][1] * m[1][0] + m[0][0] * m[2][2]
                - m[0][2] * m[2][0]
                + m[1][1] * m[2][2]
                - m[1][2] * m[2][1];
            let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
            let (c2, c1, c0) = (-tr, minors, -det);
            // Jury conditions for a monic cubic: all roots strictly inside the unit circle.
            let p1 = 1.0 + c2 + c1 + c0;
            let pm1 = -1.0 + c2 - c1 + c0;
            p1 > 0.0 && pm1 < 0.0 && c0.abs() < 1.0 && (c0 * c0 - 1.0).abs() > (c0 * c2 - c1).abs()
        };
        for b in [0.05f64, 0.29, 0.5, 1.0] {
            let (mut lo, mut hi) = (0.01, 2.0);
            assert!(stable(lo, b) && !stable(hi, b), "b = {b}");
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if stable(mid, b) { lo = mid } else { hi = mid }
            }
            let want = 1.0 - 0.25 * b * b;
            assert!(
                (lo - want).abs() < 0.01,
                "b = {b}: bound {lo:.4}, formula {want:.4}"
            );
        }
    }

    /// Why: `shear-100` (3 kg floors, c = 9259 N·s/m: h·4c/m = 1.51 at 4096 Hz × 2)
    /// diverged within 0.2 s of a run; it is refused naming the damper and the remedy, and
    /// runs with more substeps. `shear-72`, the tallest generated building within the
    /// bound at the default step, and every shipped specimen pass.
    #[test]
    fn a_damper_too_fast_for_the_physics_step_is_refused() {
        match load_scene("jhu", "shear-100", &[]) {
            Err(SceneError::Invalid { key, reason, .. }) => {
                assert_eq!(key, "story_damping_ns_per_m");
                assert!(reason.contains("physics_substeps"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        let more = vec![("physics_substeps".to_string(), "4".to_string())];
        assert!(load_scene("jhu", "shear-100", &more).is_ok());
        for s in ["shear-72", "bare", "1story", "3story", "3story-bw", "block"] {
            assert!(load_scene("jhu", s, &[]).is_ok(), "{s}");
        }
        assert!(load_scene("jhu", "shear-73", &[]).is_err());
    }

    /// Why: `--set supply_pressure_pa=1e5` was refused as the scene file's
    /// `return_pressure_pa`, a key the user had not touched; the key given is named, with
    /// the other's value.
    #[test]
    fn a_supply_below_the_return_names_the_key_that_was_set() {
        let one = |k: &str, v: &str| vec![(k.to_string(), v.to_string())];
        match load_scene("jhu", "bare", &one("supply_pressure_pa", "1e5")) {
            Err(SceneError::Invalid {
                location,
                key,
                reason,
                ..
            }) => {
                assert_eq!(key, "supply_pressure_pa");
                assert!(location.starts_with("--set"), "{location}");
                assert!(
                    reason.contains("return_pressure_pa = 340000 Pa"),
                    "{reason}"
                );
            }
            other => panic!("{other:?}"),
        }
        match load_scene("jhu", "bare", &one("return_pressure_pa", "3e7")) {
            Err(SceneError::Invalid { key, reason, .. }) => {
                assert_eq!(key, "return_pressure_pa");
                assert!(reason.contains("supply_pressure_pa = "), "{reason}");
            }
            other => panic!("{other:?}"),
        }
    }

    /// Why: a 10 µs lag (h/τ = 12 at 4096 Hz × 2) rang from stop to stop under RK4 and a
    /// 250 Hz, ζ 10 spool diverged; each is refused naming its key and the remedy, runs
    /// with the step it asks for, and the spools that ran (h/τ 2.44; 150 Hz, ζ 10) pass.
    #[test]
    fn a_spool_too_fast_for_the_physics_step_is_refused() {
        let set = |kv: &[(&str, &str)]| -> Vec<(String, String)> {
            kv.iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect()
        };
        let refused = |kv: &[(&str, &str)], want: &str| match load_scene("jhu", "bare", &set(kv)) {
            Err(SceneError::Invalid { key, reason, .. }) => {
                assert_eq!(key, want, "{kv:?}");
                assert!(
                    reason.contains("physics_substeps") && reason.contains("> 2"),
                    "{reason}"
                );
            }
            other => panic!("{kv:?}: {other:?}"),
        };
        refused(
            &[("valve_time_constant_s", "1e-5")],
            "valve_time_constant_s",
        );
        refused(
            &[("valve_time_constant_s", "4e-5")],
            "valve_time_constant_s",
        );
        let spool = [
            ("valve_model", "second_order"),
            ("valve_damping_ratio", "10"),
        ];
        refused(
            &[spool[0], spool[1], ("valve_natural_frequency_hz", "250")],
            "valve_damping_ratio",
        );
        refused(
            &[spool[0], ("valve_natural_frequency_hz", "5000")],
            "valve_natural_frequency_hz",
        );
        for ok in [
            vec![("valve_time_constant_s", "5e-5")],
            vec![
                ("valve_time_constant_s", "1e-5"),
                ("physics_substeps", "16"),
            ],
            vec![spool[0], spool[1], ("valve_natural_frequency_hz", "150")],
            vec![spool[0], ("valve_natural_frequency_hz", "3000")],
            // A second-order spool leaves the lag to the paper's linear plant.
            vec![spool[0], ("valve_time_constant_s", "0.005")],
        ] {
            assert!(load_scene("jhu", "bare", &set(&ok)).is_ok(), "{ok:?}");
        }
    }

    /// Why: a story's damper acts on both its floors, so a light floor under a heavy one
    /// feels the damper above it at its own mass. Session 34's fuzzing: a 10 kg floor under
    /// a 240 kg one, story 2's damper 89 150 N·s/m, passed the story's own 4c/m and
    /// diverged at 0.55 s. It is refused naming that damper and floor 1; the same building
    /// with the damper a tenth as strong passes, as a uniform one does.
    #[test]
    fn a_damper_too_fast_for_the_lighter_of_its_floors_is_refused() {
        let sets = |c2: &str| {
            vec![
                ("story_mass_kg".to_string(), "10.0,240.0".to_string()),
                (
                    "story_stiffness_n_per_m".to_string(),
                    "3472.0,1315.0".to_string(),
                ),
                ("story_damping_ns_per_m".to_string(), format!("28.0,{c2}")),
                ("story_height_m".to_string(), "0.6".to_string()),
            ]
        };
        match load_scene("jhu", "bare", &sets("89150.0")) {
            Err(SceneError::Invalid { key, reason, .. }) => {
                assert_eq!(key, "story_damping_ns_per_m");
                assert!(reason.contains("floor 1"), "{reason}");
            }
            other => panic!("{other:?}"),
        }
        assert!(load_scene("jhu", "bare", &sets("8915.0")).is_ok());
    }

    /// A zero control rate is an error, not a division by zero later.
    #[test]
    fn zero_rate_is_rejected() {
        let sets = vec![("control_rate_hz".to_string(), "0".to_string())];
        assert!(load_scene("jhu", "bare", &sets).is_err());
    }
}
