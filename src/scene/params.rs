//! The resolved scene: one flat struct whose field names are the public JSON keys.

use serde::{Deserialize, Serialize};

/// Servo-valve spool model of the nonlinear plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValveModel {
    /// First-order lag with `valve_time_constant_s` (the paper's eq 2.1).
    FirstOrder,
    /// Second-order spool with `valve_natural_frequency_hz`, `valve_damping_ratio`.
    SecondOrder,
}

/// How the controller's output stage writes the valve command into the DAC's codes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DacCoding {
    /// Each code carries the last one's rounding error (first-order noise shaping), as a
    /// digital controller writes a coarse DAC.
    #[default]
    ErrorFeedback,
    /// Each command rounded on its own.
    Rounded,
}

/// How the multibody chain is stepped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MechanicsStepper {
    /// The rapier multibody's equations of motion in its own reduced (joint) coordinates,
    /// integrated directly with the same symplectic Euler step, skipping rapier's per-step
    /// pipeline (islands, broad phase, constraint assembly). Equal to `rapier` to
    /// round-off (tested); ~10× cheaper.
    Reduced,
    /// Rapier's full `PhysicsWorld::step` every substep: the reference implementation.
    Rapier,
}

/// A specimen: a shear building, stories listed bottom to top.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecimenParams {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Floor masses, kg (bottom to top). Empty for a bare table.
    pub story_mass_kg: Vec<f64>,
    /// Story shear stiffnesses, N/m.
    pub story_stiffness_n_per_m: Vec<f64>,
    /// Story dampers, N·s/m.
    pub story_damping_ns_per_m: Vec<f64>,
    /// Story height, m (drawing only).
    #[serde(default = "default_story_height")]
    pub story_height_m: f64,
    /// Bouc–Wen yield drift per story, m (empty: linear stories).
    #[serde(default)]
    pub story_yield_drift_m: Vec<f64>,
    /// Bouc–Wen post-yield stiffness ratio α, exponent n, β and γ (all stories).
    #[serde(default = "default_post_yield_ratio")]
    pub story_post_yield_ratio: f64,
    #[serde(default = "default_bw_n")]
    pub bouc_wen_n: f64,
    #[serde(default = "default_bw_half")]
    pub bouc_wen_beta: f64,
    #[serde(default = "default_bw_half")]
    pub bouc_wen_gamma: f64,
    /// A rigid block standing free on the table (rapier contact), kg; 0: none. The other
    /// `block_*` keys give its half-width b and half-height h (m), the friction
    /// coefficient μ and the restitution of its contact with the table.
    #[serde(default)]
    pub block_mass_kg: f64,
    #[serde(default = "default_block_half_width")]
    pub block_half_width_m: f64,
    #[serde(default = "default_block_half_height")]
    pub block_half_height_m: f64,
    #[serde(default = "default_block_friction")]
    pub block_friction: f64,
    #[serde(default)]
    pub block_restitution: f64,
}

/// Block defaults: 0.25 × 0.5 m half-sizes (b/h = 0.5), μ = 0.5.
pub fn default_block_half_width() -> f64 {
    0.25
}

pub fn default_block_half_height() -> f64 {
    0.5
}

pub fn default_block_friction() -> f64 {
    0.5
}

/// Bouc–Wen defaults: 5 % post-yield stiffness, n = 2, β = γ = ½ (z saturates at δ_y).
pub fn default_post_yield_ratio() -> f64 {
    0.05
}

pub fn default_bw_n() -> f64 {
    2.0
}

pub fn default_bw_half() -> f64 {
    0.5
}

fn default_story_height() -> f64 {
    0.6
}

/// The whole scene: table, base support, actuator, valve, sensors and specimen, SI units.
/// Field names are the keys of `scene show --json` and of `--set KEY=VALUE`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneParams {
    pub scene: String,
    // control
    pub control_rate_hz: f64,
    pub physics_substeps: f64,
    /// How the mechanics are stepped (`reduced` or `rapier`).
    pub physics_stepper: MechanicsStepper,
    // table and guides
    pub table_mass_kg: f64,
    pub table_size_m: f64,
    pub stroke_m: f64,
    /// Rated table velocity ±, m/s, from the table's data sheet (`None`: only the valve's
    /// no-load velocity limits it). The pre-test check refuses a record above it.
    #[serde(default)]
    pub rated_velocity_m_per_s: Option<f64>,
    pub guide_friction_coefficient: f64,
    pub guide_viscous_ns_per_m: f64,
    pub guide_friction_transition_m_per_s: f64,
    // base support
    pub base_mass_kg: f64,
    pub base_stiffness_n_per_m: f64,
    pub base_damping_ns_per_m: f64,
    // actuator and oil
    pub piston_area_m2: f64,
    pub chamber_volume_m3: f64,
    pub bulk_modulus_pa: f64,
    pub leakage_m3_per_s_per_n: f64,
    pub supply_pressure_pa: f64,
    pub return_pressure_pa: f64,
    // servo-valve
    pub valve_gain_m3_per_s_per_v: f64,
    pub valve_time_constant_s: f64,
    pub valve_dead_time_s: f64,
    pub valve_model: ValveModel,
    pub valve_natural_frequency_hz: f64,
    pub valve_damping_ratio: f64,
    pub command_limit_v: f64,
    pub dac_bits: f64,
    /// How the codes are written (`error_feedback`, the default, or `rounded`).
    #[serde(default)]
    pub dac_coding: DacCoding,
    // sensors: each noise figure is σ per sample at `plant::NOISE_REFERENCE_RATE_HZ`
    // (4096 Hz); the twin keeps the density at other control rates.
    pub lvdt_noise_m: f64,
    pub lvdt_range_m: f64,
    pub accelerometer_noise_m_per_s2: f64,
    pub accelerometer_range_m_per_s2: f64,
    pub force_noise_n: f64,
    pub force_range_n: f64,
    /// Pressure transducers (both chambers, supply, return): noise σ (at 4096 Hz, as the
    /// others) and ± range, Pa.
    #[serde(default = "default_pressure_noise_pa")]
    pub pressure_noise_pa: f64,
    #[serde(default = "default_pressure_range_pa")]
    pub pressure_range_pa: f64,
    pub adc_bits: f64,
    pub sensor_delay_samples: f64,
    // specimen
    pub specimen: String,
    pub story_mass_kg: Vec<f64>,
    pub story_stiffness_n_per_m: Vec<f64>,
    pub story_damping_ns_per_m: Vec<f64>,
    pub story_height_m: f64,
    /// Bouc–Wen stories (see `plant::hysteresis`): yield drift per story, m (empty: linear).
    #[serde(default)]
    pub story_yield_drift_m: Vec<f64>,
    #[serde(default = "default_post_yield_ratio")]
    pub story_post_yield_ratio: f64,
    #[serde(default = "default_bw_n")]
    pub bouc_wen_n: f64,
    #[serde(default = "default_bw_half")]
    pub bouc_wen_beta: f64,
    #[serde(default = "default_bw_half")]
    pub bouc_wen_gamma: f64,
    /// A free-standing rigid block (see `plant::mechanics::Block`): mass (0: none), kg.
    #[serde(default)]
    pub block_mass_kg: f64,
    #[serde(default = "default_block_half_width")]
    pub block_half_width_m: f64,
    #[serde(default = "default_block_half_height")]
    pub block_half_height_m: f64,
    #[serde(default = "default_block_friction")]
    pub block_friction: f64,
    #[serde(default)]
    pub block_restitution: f64,
}

/// The interlock's soft stroke limit as a fraction of the stroke: the pre-test check
/// holds a record to it, so a record that passes never trips the stroke interlock by
/// design.
pub const SOFT_STROKE_FRACTION: f64 = 0.97;

/// The interlock's pressure margin from supply and return, as a fraction of P_s − P_r.
pub const PRESSURE_MARGIN_FRACTION: f64 = 0.005;

impl SceneParams {
    /// The stroke the controllers can use ±, m: the actuator's, or the LVDT's range where
    /// that is shorter (a table set to a longer stroke than its LVDT reads: beyond the
    /// range the reading clips and no displacement loop holds the table).
    pub fn measured_stroke_m(&self) -> f64 {
        self.stroke_m.min(self.lvdt_range_m)
    }

    /// Soft stroke limit ±, m (interlock and pre-test check), within the LVDT's range.
    pub fn soft_stroke_m(&self) -> f64 {
        SOFT_STROKE_FRACTION * self.measured_stroke_m()
    }

    /// Highest chamber pressure the interlock allows, Pa (interlock and pre-test check).
    pub fn pressure_max_pa(&self) -> f64 {
        self.supply_pressure_pa
            - PRESSURE_MARGIN_FRACTION * (self.supply_pressure_pa - self.return_pressure_pa)
    }

    /// Lowest chamber pressure the interlock allows (cavitation), Pa.
    pub fn pressure_min_pa(&self) -> f64 {
        self.return_pressure_pa
            + PRESSURE_MARGIN_FRACTION * (self.supply_pressure_pa - self.return_pressure_pa)
    }

    /// Number of specimen floors.
    pub fn stories(&self) -> usize {
        self.story_mass_kg.len()
    }

    /// Total specimen mass, kg.
    pub fn specimen_mass_kg(&self) -> f64 {
        self.story_mass_kg.iter().sum::<f64>() + self.block_mass_kg
    }

    /// Whether a free-standing block stands on the table.
    pub fn has_block(&self) -> bool {
        self.block_mass_kg > 0.0
    }

    /// The same table with its block (if any) fixed to it: a rigid mass added to the
    /// table's, the total weight unchanged.
    pub fn with_block_held(&self) -> SceneParams {
        let mut p = self.clone();
        p.table_mass_kg += p.block_mass_kg;
        p.block_mass_kg = 0.0;
        p
    }

    /// Physics substeps per control tick (validated ≥ 1).
    pub fn substeps(&self) -> usize {
        self.physics_substeps.round().max(1.0) as usize
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.control_rate_hz
    }

    /// The paper's k_1 = V/(4βA), m/N·s⁻¹·… (m³/N).
    pub fn k1(&self) -> f64 {
        self.chamber_volume_m3 / (4.0 * self.bulk_modulus_pa * self.piston_area_m2)
    }

    /// Oil-column stiffness 4βA²/V, N/m.
    pub fn oil_stiffness_n_per_m(&self) -> f64 {
        4.0 * self.bulk_modulus_pa * self.piston_area_m2.powi(2) / self.chamber_volume_m3
    }

    /// All JSON keys that `--set` accepts.
    pub fn keys() -> &'static [&'static str] {
        &[
            "control_rate_hz",
            "physics_substeps",
            "physics_stepper",
            "table_mass_kg",
            "table_size_m",
            "stroke_m",
            "rated_velocity_m_per_s",
            "guide_friction_coefficient",
            "guide_viscous_ns_per_m",
            "guide_friction_transition_m_per_s",
            "base_mass_kg",
            "base_stiffness_n_per_m",
            "base_damping_ns_per_m",
            "piston_area_m2",
            "chamber_volume_m3",
            "bulk_modulus_pa",
            "leakage_m3_per_s_per_n",
            "supply_pressure_pa",
            "return_pressure_pa",
            "valve_gain_m3_per_s_per_v",
            "valve_time_constant_s",
            "valve_dead_time_s",
            "valve_model",
            "valve_natural_frequency_hz",
            "valve_damping_ratio",
            "command_limit_v",
            "dac_bits",
            "dac_coding",
            "lvdt_noise_m",
            "lvdt_range_m",
            "accelerometer_noise_m_per_s2",
            "accelerometer_range_m_per_s2",
            "force_noise_n",
            "force_range_n",
            "pressure_noise_pa",
            "pressure_range_pa",
            "adc_bits",
            "sensor_delay_samples",
            "story_mass_kg",
            "story_stiffness_n_per_m",
            "story_damping_ns_per_m",
            "story_height_m",
            "story_yield_drift_m",
            "story_post_yield_ratio",
            "bouc_wen_n",
            "bouc_wen_beta",
            "bouc_wen_gamma",
            "block_mass_kg",
            "block_half_width_m",
            "block_half_height_m",
            "block_friction",
            "block_restitution",
        ]
    }
}

/// A scene file without pressure transducers gets the default ones: 0.05 % of a 35 MPa
/// transducer's span as noise σ.
pub fn default_pressure_noise_pa() -> f64 {
    1.75e4
}

/// ± range of the default pressure transducers, Pa.
pub fn default_pressure_range_pa() -> f64 {
    3.5e7
}
