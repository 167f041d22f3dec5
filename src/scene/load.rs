//! Reading scene and specimen TOML (embedded defaults or files), applying `--set`.

use super::error::SceneError;
use super::extends;
use super::params::{DacCoding, MechanicsStepper, SceneParams, SpecimenParams, ValveModel};
use super::source::SceneSource;
use super::validate::validate;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Scenes shipped inside the binary: (name, file name, text).
pub const EMBEDDED_SCENES: &[(&str, &str, &str)] = &[(
    "jhu",
    "scenes/jhu.toml",
    include_str!("../../scenes/jhu.toml"),
)];

/// Specimens shipped inside the binary: (name, file name, text).
pub const EMBEDDED_SPECIMENS: &[(&str, &str, &str)] = &[
    (
        "bare",
        "scenes/specimens/bare.toml",
        include_str!("../../scenes/specimens/bare.toml"),
    ),
    (
        "1story",
        "scenes/specimens/1story.toml",
        include_str!("../../scenes/specimens/1story.toml"),
    ),
    (
        "3story",
        "scenes/specimens/3story.toml",
        include_str!("../../scenes/specimens/3story.toml"),
    ),
    (
        "3story-bw",
        "scenes/specimens/3story-bw.toml",
        include_str!("../../scenes/specimens/3story-bw.toml"),
    ),
    (
        "block",
        "scenes/specimens/block.toml",
        include_str!("../../scenes/specimens/block.toml"),
    ),
];

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    name: String,
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    control: ControlSection,
    table: TableSection,
    base: BaseSection,
    actuator: ActuatorSection,
    valve: ValveSection,
    sensors: SensorSection,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ControlSection {
    control_rate_hz: f64,
    physics_substeps: f64,
    #[serde(default = "default_stepper")]
    physics_stepper: MechanicsStepper,
}

fn default_stepper() -> MechanicsStepper {
    MechanicsStepper::Reduced
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TableSection {
    table_mass_kg: f64,
    table_size_m: f64,
    stroke_m: f64,
    #[serde(default)]
    rated_velocity_m_per_s: Option<f64>,
    guide_friction_coefficient: f64,
    guide_viscous_ns_per_m: f64,
    guide_friction_transition_m_per_s: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BaseSection {
    base_mass_kg: f64,
    base_stiffness_n_per_m: f64,
    base_damping_ns_per_m: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ActuatorSection {
    piston_area_m2: f64,
    chamber_volume_m3: f64,
    bulk_modulus_pa: f64,
    leakage_m3_per_s_per_n: f64,
    supply_pressure_pa: f64,
    return_pressure_pa: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ValveSection {
    valve_gain_m3_per_s_per_v: f64,
    valve_time_constant_s: f64,
    valve_dead_time_s: f64,
    valve_model: ValveModel,
    valve_natural_frequency_hz: f64,
    valve_damping_ratio: f64,
    command_limit_v: f64,
    dac_bits: f64,
    #[serde(default)]
    dac_coding: DacCoding,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorSection {
    lvdt_noise_m: f64,
    lvdt_range_m: f64,
    accelerometer_noise_m_per_s2: f64,
    accelerometer_range_m_per_s2: f64,
    force_noise_n: f64,
    force_range_n: f64,
    #[serde(default = "super::params::default_pressure_noise_pa")]
    pressure_noise_pa: f64,
    #[serde(default = "super::params::default_pressure_range_pa")]
    pressure_range_pa: f64,
    adc_bits: f64,
    sensor_delay_samples: f64,
}

pub(super) fn key_lines(text: &str, file: &str, origin: &mut BTreeMap<String, (String, usize)>) {
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if t.starts_with('#') || t.starts_with('[') {
            continue;
        }
        if let Some((k, _)) = t.split_once('=') {
            let k = k.trim();
            if !k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                origin.insert(k.to_string(), (file.to_string(), i + 1));
            }
        }
    }
}

fn read_named(
    what: &'static str,
    name: &str,
    embedded: &[(&str, &str, &'static str)],
) -> Result<(String, String), SceneError> {
    // A name is always the embedded scene or specimen, wherever `bench` runs: results
    // never depend on the working directory. To use an edited copy, pass its path.
    if let Some((_, file, text)) = embedded.iter().find(|(n, _, _)| *n == name) {
        return Ok((format!("{file} (embedded)"), text.to_string()));
    }
    let p = Path::new(name);
    if p.extension().is_some_and(|e| e == "toml") || p.exists() {
        let text = crate::textfile::read_text_bounded(p, crate::textfile::MAX_CONFIG_BYTES)
            .map_err(|source| SceneError::Io {
                what,
                file: name.to_string(),
                source,
            })?;
        return Ok((name.to_string(), text));
    }
    Err(SceneError::UnknownName {
        what,
        name: name.to_string(),
        known: embedded
            .iter()
            .map(|(n, _, _)| *n)
            .chain((what == "specimen").then_some("shear-N (N = 1…100, generated)"))
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// Floors allowed in a generated `shear-N` specimen.
pub const MAX_GENERATED_STORIES: usize = 100;

/// A generated uniform shear building `shear-N` (N = 1…100): the 3-story specimen's
/// 300 kg payload split over N floors, uniform story stiffness for a 3.0 Hz first mode on a
/// fixed base (ω₁² = 4 sin²(π/(2(2N+1)))·k/m) and stiffness-proportional dampers for 2 % in
/// mode 1. For cost-scaling measurements and studies of taller specimens.
pub fn generated_specimen(name: &str) -> Option<String> {
    let n: usize = name.strip_prefix("shear-")?.parse().ok()?;
    if n == 0 || n > MAX_GENERATED_STORIES {
        return None;
    }
    let m = 300.0 / n as f64;
    let w1 = std::f64::consts::TAU * 3.0;
    let s = (std::f64::consts::PI / (2.0 * (2 * n + 1) as f64)).sin();
    let k = m * w1 * w1 / (4.0 * s * s);
    let c = 2.0 * 0.02 * k / w1;
    let list = |v: f64| vec![format!("{v:.6e}"); n].join(", ");
    Some(format!(
        "# generated: uniform {n}-story shear building, 300 kg, f1 = 3.0 Hz, zeta1 = 2 %\n\
         name = \"{name}\"\n\
         description = \"{n} floors x {m:.3} kg, f1 = 3.0 Hz, zeta1 = 2 % (generated)\"\n\
         story_mass_kg = [{}]\n\
         story_stiffness_n_per_m = [{}]\n\
         story_damping_ns_per_m = [{}]\n\
         story_height_m = {:.4}\n",
        list(m),
        list(k),
        list(c),
        (1.8 / n as f64).max(0.05)
    ))
}

/// The file an `extends = NAME|PATH` names: an embedded name, else a path taken relative
/// to the extending file's folder (or as given, when that is not a file on disk).
fn read_base(
    what: &'static str,
    name: &str,
    from: &str,
    embedded: &[(&str, &str, &'static str)],
) -> Result<(String, String), SceneError> {
    if embedded.iter().any(|(n, _, _)| *n == name) {
        return read_named(what, name, embedded);
    }
    let beside = Path::new(from)
        .parent()
        .filter(|d| !d.as_os_str().is_empty() && Path::new(from).is_file())
        .map(|d| d.join(name));
    match beside {
        Some(p) if p.exists() => read_named(what, &p.to_string_lossy(), embedded),
        _ => read_named(what, name, embedded),
    }
}

/// Load scene `scene` (name or .toml path) with specimen `specimen` (name or path), apply
/// `--set` overrides in order, then validate.
///
/// ```
/// use shakebench::scene::load_scene;
/// let sets = [("table_mass_kg".to_string(), "700".to_string())];
/// let (p, src) = load_scene("jhu", "3story", &sets)?;
/// assert_eq!(p.table_mass_kg, 700.0);
/// assert_eq!(p.stories(), 3);
/// assert!(src.scene_file.ends_with("(embedded)"));
/// assert!(load_scene("jhu", "3story", &[("table_mass_kg".into(), "-1".into())]).is_err());
/// # Ok::<(), shakebench::scene::SceneError>(())
/// ```
pub fn load_scene(
    scene: &str,
    specimen: &str,
    sets: &[(String, String)],
) -> Result<(SceneParams, SceneSource), SceneError> {
    let (scene_file, scene_text) = read_named("scene", scene, EMBEDDED_SCENES)?;
    let (spec_file, spec_text) = match generated_specimen(specimen) {
        Some(text) => (format!("{specimen} (generated)"), text),
        None => read_named("specimen", specimen, EMBEDDED_SPECIMENS)?,
    };
    load_scene_text((&scene_file, &scene_text), (&spec_file, &spec_text), sets)
}

/// As [`load_scene`], from the texts of a scene and a specimen file (names for messages).
pub fn load_scene_text(
    (scene_file, scene_text): (&str, &str),
    (spec_file, spec_text): (&str, &str),
    sets: &[(String, String)],
) -> Result<(SceneParams, SceneSource), SceneError> {
    let (scene_file, spec_file) = (scene_file.to_string(), spec_file.to_string());
    let scene = extends::resolve(&scene_file, scene_text, &|name, from| {
        read_base("scene", name, from, EMBEDDED_SCENES)
    })?;
    let spec = extends::resolve(&spec_file, spec_text, &|name, from| {
        read_base("specimen", name, from, EMBEDDED_SPECIMENS)
    })?;
    let sf: SceneFile = extends::into(&scene)?;
    let sp: SpecimenParams = extends::into(&spec)?;
    let mut source = SceneSource {
        scene_file: scene.chain.join(" extending "),
        specimen_file: spec.chain.join(" extending "),
        origin: scene.origin,
    };
    source.origin.extend(spec.origin);

    let mut p = SceneParams {
        scene: sf.name,
        control_rate_hz: sf.control.control_rate_hz,
        physics_substeps: sf.control.physics_substeps,
        physics_stepper: sf.control.physics_stepper,
        table_mass_kg: sf.table.table_mass_kg,
        table_size_m: sf.table.table_size_m,
        stroke_m: sf.table.stroke_m,
        rated_velocity_m_per_s: sf.table.rated_velocity_m_per_s,
        guide_friction_coefficient: sf.table.guide_friction_coefficient,
        guide_viscous_ns_per_m: sf.table.guide_viscous_ns_per_m,
        guide_friction_transition_m_per_s: sf.table.guide_friction_transition_m_per_s,
        base_mass_kg: sf.base.base_mass_kg,
        base_stiffness_n_per_m: sf.base.base_stiffness_n_per_m,
        base_damping_ns_per_m: sf.base.base_damping_ns_per_m,
        piston_area_m2: sf.actuator.piston_area_m2,
        chamber_volume_m3: sf.actuator.chamber_volume_m3,
        bulk_modulus_pa: sf.actuator.bulk_modulus_pa,
        leakage_m3_per_s_per_n: sf.actuator.leakage_m3_per_s_per_n,
        supply_pressure_pa: sf.actuator.supply_pressure_pa,
        return_pressure_pa: sf.actuator.return_pressure_pa,
        valve_gain_m3_per_s_per_v: sf.valve.valve_gain_m3_per_s_per_v,
        valve_time_constant_s: sf.valve.valve_time_constant_s,
        valve_dead_time_s: sf.valve.valve_dead_time_s,
        valve_model: sf.valve.valve_model,
        valve_natural_frequency_hz: sf.valve.valve_natural_frequency_hz,
        valve_damping_ratio: sf.valve.valve_damping_ratio,
        command_limit_v: sf.valve.command_limit_v,
        dac_bits: sf.valve.dac_bits,
        dac_coding: sf.valve.dac_coding,
        lvdt_noise_m: sf.sensors.lvdt_noise_m,
        lvdt_range_m: sf.sensors.lvdt_range_m,
        accelerometer_noise_m_per_s2: sf.sensors.accelerometer_noise_m_per_s2,
        accelerometer_range_m_per_s2: sf.sensors.accelerometer_range_m_per_s2,
        force_noise_n: sf.sensors.force_noise_n,
        force_range_n: sf.sensors.force_range_n,
        pressure_noise_pa: sf.sensors.pressure_noise_pa,
        pressure_range_pa: sf.sensors.pressure_range_pa,
        adc_bits: sf.sensors.adc_bits,
        sensor_delay_samples: sf.sensors.sensor_delay_samples,
        specimen: sp.name,
        story_mass_kg: sp.story_mass_kg,
        story_stiffness_n_per_m: sp.story_stiffness_n_per_m,
        story_damping_ns_per_m: sp.story_damping_ns_per_m,
        story_height_m: sp.story_height_m,
        story_yield_drift_m: sp.story_yield_drift_m,
        story_post_yield_ratio: sp.story_post_yield_ratio,
        bouc_wen_n: sp.bouc_wen_n,
        bouc_wen_beta: sp.bouc_wen_beta,
        bouc_wen_gamma: sp.bouc_wen_gamma,
        block_mass_kg: sp.block_mass_kg,
        block_half_width_m: sp.block_half_width_m,
        block_half_height_m: sp.block_half_height_m,
        block_friction: sp.block_friction,
        block_restitution: sp.block_restitution,
    };
    for (k, v) in sets {
        apply_set(&mut p, k, v)?;
        source
            .origin
            .insert(k.clone(), (format!("--set {k}={v}"), 0));
    }
    validate(&p, &source)?;
    Ok((p, source))
}

/// Override one parameter by its JSON key. Lists are comma separated.
pub fn apply_set(p: &mut SceneParams, key: &str, value: &str) -> Result<(), SceneError> {
    if !SceneParams::keys().contains(&key) {
        return Err(SceneError::UnknownKey {
            key: key.to_string(),
            known: SceneParams::keys().join(", "),
        });
    }
    let bad = |reason: &str| SceneError::BadOverride {
        key: key.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    };
    let mut json = serde_json::to_value(&*p).map_err(|e| bad(&e.to_string()))?;
    let slot = json
        .get_mut(key)
        .ok_or_else(|| bad("key not present in the resolved scene"))?;
    let new = match slot {
        serde_json::Value::Array(_) => {
            let items: Result<Vec<f64>, _> = if value.trim().is_empty() {
                Ok(Vec::new())
            } else {
                value.split(',').map(|s| s.trim().parse::<f64>()).collect()
            };
            let items = items.map_err(|_| bad("expected a comma-separated list of numbers"))?;
            serde_json::json!(items)
        }
        serde_json::Value::String(_) => serde_json::Value::String(value.to_string()),
        _ => {
            let x: f64 = value.trim().parse().map_err(|_| bad("expected a number"))?;
            if !x.is_finite() {
                return Err(bad("value must be finite"));
            }
            serde_json::json!(x)
        }
    };
    *slot = new;
    *p = serde_json::from_value(json).map_err(|e| bad(&e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {

    /// Why: generated `shear-N` specimens are used for scaling studies; each must be the
    /// documented building (300 kg, first mode 3.0 Hz) for every N.
    #[test]
    fn generated_shear_buildings_have_a_3hz_first_mode() {
        for n in [1usize, 3, 10, 30] {
            let (p, _) = load_scene("jhu", &format!("shear-{n}"), &[]).expect("generated");
            assert_eq!(p.stories(), n);
            let total: f64 = p.story_mass_kg.iter().sum();
            assert!((total - 300.0).abs() < 1e-6);
            let f = crate::plant::shear_building_frequencies_hz(
                &p.story_mass_kg,
                &p.story_stiffness_n_per_m,
            );
            assert!((f[0] - 3.0).abs() < 1e-4, "shear-{n}: f1 = {}", f[0]);
        }
        assert!(load_scene("jhu", "shear-0", &[]).is_err());
        assert!(load_scene("jhu", "shear-101", &[]).is_err());
    }

    use super::*;

    /// Every embedded scene and specimen must load and validate.
    #[test]
    fn embedded_scenes_and_specimens_load() {
        for (s, _, _) in EMBEDDED_SPECIMENS {
            let (p, _) = load_scene("jhu", s, &[]).expect("loads");
            assert_eq!(&p.specimen, s);
        }
    }

    /// Why: a lab's file that extends `jhu` and states two values is that table with those
    /// two values, exactly what `--set` gives, and its messages name its own lines.
    #[test]
    fn a_file_extending_jhu_is_jhu_with_its_values_set() {
        let text = "extends = \"jhu\"\nname = \"jhu\"\n[table]\ntable_mass_kg = 700\n[actuator]\nbulk_modulus_pa = 4.1e8\n";
        let spec = "extends = \"3story\"\nname = \"3story\"\n";
        let (p, src) = load_scene_text(("lab.toml", text), ("s.toml", spec), &[]).expect("loads");
        let sets = vec![
            ("table_mass_kg".to_string(), "700".to_string()),
            ("bulk_modulus_pa".to_string(), "4.1e8".to_string()),
        ];
        let (q, _) = load_scene("jhu", "3story", &sets).expect("loads");
        assert_eq!(p, q);
        assert_eq!(src.origin["table_mass_kg"], ("lab.toml".to_string(), 4));
        assert!(
            src.scene_file
                .starts_with("lab.toml extending scenes/jhu.toml")
        );
        let bad = text.replace("700", "-1");
        let e = load_scene_text(("lab.toml", &bad), ("s.toml", spec), &[]).expect_err("neg");
        assert!(e.to_string().contains("lab.toml:4"), "{e}");
    }

    /// `--set` must change exactly the named value and reject unknown keys.
    #[test]
    fn set_overrides_by_json_key_and_rejects_unknown() {
        let sets = vec![
            ("table_mass_kg".to_string(), "700".to_string()),
            ("bulk_modulus_pa".to_string(), "4.1e8".to_string()),
        ];
        let (p, _) = load_scene("jhu", "3story", &sets).expect("loads");
        assert_eq!(p.table_mass_kg, 700.0);
        assert_eq!(p.bulk_modulus_pa, 4.1e8);
        let bad = vec![("table_mas_kg".to_string(), "1".to_string())];
        let e = load_scene("jhu", "bare", &bad).unwrap_err();
        assert!(matches!(e, SceneError::UnknownKey { .. }));
    }
}
