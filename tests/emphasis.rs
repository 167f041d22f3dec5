//! The identification's emphasised drive (session 37): the lines up to 5 Hz 8 × stronger
//! than the rest, as a record drives the valve, and the guard that keeps it within the
//! stroke of a table nobody tuned for. Limits are measured values plus a stated margin
//! (README, "Identification protocol").

use crate::common::{bench, records_available};

/// `bench identify` with `args` into `dir/name`, then plain ATTC from it on `run` (40 s):
/// its J2, %, and the identification's JSON.
fn attc_from_identify(
    dir: &std::path::Path,
    name: &str,
    identify: &[&str],
    run: &[&str],
) -> (f64, serde_json::Value) {
    let file = dir.join(name);
    let o = bench()
        .args(["identify", "--json"])
        .args(identify)
        .arg("--out")
        .arg(&file)
        .output()
        .expect("identify");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let id: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let o = bench()
        .args(["run", "--controller", "attc", "--duration", "40", "--json"])
        .args(run)
        .arg("--ident")
        .arg(&file)
        .arg("--out")
        .arg(dir.join(format!("{name}.run.h5")))
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    (v["metrics"]["j2_nrmse_pct"].as_f64().expect("j2"), id)
}

/// Why: the emphasis is the protocol because it linearises the valve as a record opens
/// it; were it no better than the flat drive it would only cost stroke. Measured (40 s at
/// fit, plain ATTC): Kobe NIS090 1story 5.21 % from the flat 0.25 V, 4.85 % emphasised
/// (0.93 ×); Kobe KJM000 bare 3.04 → 2.87 % (0.94 ×). The protocol's file says what it
/// drove (0.40 V rms in all). Limits: 0.96 × and 0.97 × the flat drive's.
#[test]
fn the_emphasised_drive_lowers_plain_attc_against_the_flat_one() {
    if !records_available("the_emphasised_drive_lowers_plain_attc_against_the_flat_one") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    for (record, spec, ratio) in [
        ("KOBE_NIS090.AT2", "1story", 0.96),
        ("RSN1106_KOBE_KJM000.AT2", "bare", 0.97),
    ] {
        let base = ["--specimen", spec];
        let run = [record, "--specimen", spec];
        let flat_args = [base.as_slice(), &["--emphasis", "0:1"]].concat();
        let (flat, flat_id) =
            attc_from_identify(dir.path(), &format!("{spec}-flat.h5"), &flat_args, &run);
        let (shaped, id) =
            attc_from_identify(dir.path(), &format!("{spec}-protocol.h5"), &base, &run);
        println!("{record} {spec}: flat {flat:.2} %, emphasised {shaped:.2} %");
        assert_eq!(id["protocol"]["emphasis_below_hz"], 5.0);
        assert_eq!(id["protocol"]["emphasis_gain"], 8.0);
        let rms = |v: &serde_json::Value| {
            v["identified"]["excitation_signal_rms_v"]
                .as_f64()
                .expect("rms")
        };
        assert!((rms(&flat_id) - 0.25).abs() < 1e-6, "{}", rms(&flat_id));
        assert!((rms(&id) - 0.40).abs() < 0.01, "{}", rms(&id));
        assert!(
            shaped < ratio * flat,
            "{record} {spec}: emphasised {shaped:.2} % against flat {flat:.2} %"
        );
    }
}

/// Random table 131 of `docs/random_tables.py` (seeds 101–150): 1.6 × the shipped table's
/// displacement per volt on a ±34.5 mm stroke.
const TABLE_131: [&str; 12] = [
    "table_mass_kg=545.8",
    "piston_area_m2=0.001865",
    "stroke_m=0.03454",
    "chamber_volume_m3=0.000189",
    "bulk_modulus_pa=6.524e+08",
    "valve_gain_m3_per_s_per_v=0.0002536",
    "supply_pressure_pa=1.782e+07",
    "valve_time_constant_s=0.005201",
    "valve_dead_time_s=0.00235",
    "rated_velocity_m_per_s=0.369",
    "guide_friction_coefficient=0.00428",
    "base_stiffness_n_per_m=1.579e+08",
];

/// Why: the emphasis was sized on the shipped table (5.2 % of its stroke rms); on a table
/// with more displacement per volt on less stroke the same drive takes the piston far off
/// mid stroke and the fits linearise a table no test sees. Measured (table 131, 3story,
/// Loma Prieta CLS000 40 s at fit): ×8 moved it by 5.3 mm rms (15 % of ±34.5 mm), ATTC
/// 6.01 % (the flat drive 4.68 %); the protocol lowers it to ×3.14 and says so, 4.47 %.
/// Limits: the note, a gain within 2.5–4, and below 0.85 × the unsized ×8 design.
#[test]
fn an_emphasis_that_takes_the_piston_far_off_mid_stroke_is_lowered() {
    if !records_available("an_emphasis_that_takes_the_piston_far_off_mid_stroke_is_lowered") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let sets: Vec<&str> = TABLE_131.iter().flat_map(|kv| ["--set", kv]).collect();
    let base = [["--specimen", "3story"].as_slice(), &sets].concat();
    let run = [["RSN753_LOMAP_CLS000.AT2"].as_slice(), &base].concat();
    // An explicit --emphasis is taken as given (a user's choice is not adapted).
    let unsized_args = [base.as_slice(), &["--emphasis", "5:8"]].concat();
    let (unsized_j2, unsized_id) = attc_from_identify(dir.path(), "x8.h5", &unsized_args, &run);
    let (sized_j2, id) = attc_from_identify(dir.path(), "protocol.h5", &base, &run);
    println!(
        "×8 {unsized_j2:.2} %, sized {sized_j2:.2} %: {}",
        id["notes"]
    );
    assert_eq!(unsized_id["identified"]["amplitude_v"], 0.25);
    let notes = id["notes"].as_array().expect("notes");
    let note = notes
        .iter()
        .filter_map(|n| n.as_str())
        .find(|n| n.contains("Hz identified") && n.contains("not the protocol's 8×"))
        .unwrap_or_else(|| panic!("the lowered emphasis is named: {notes:?}"));
    assert!(note.contains("of the ±34.5 mm stroke"), "{note}");
    let g: f64 = note
        .split("Hz identified ")
        .nth(1)
        .and_then(|t| t.split('×').next())
        .and_then(|t| t.parse().ok())
        .expect("the gain in the note");
    assert!((2.5..=4.0).contains(&g), "{g}: {note}");
    let used = id["identified"]["emphasis_gain"].as_f64().expect("gain");
    assert!((used - g).abs() < 0.01, "{used} against the note's {g}");
    assert!(
        sized_j2 < 0.85 * unsized_j2,
        "sized {sized_j2:.2} % against ×8 {unsized_j2:.2} %"
    );
}

/// Random table 682 of `docs/random_tables.py --specimens` (session 45): 818 kg on a
/// 0.9e-3 m² piston over 0.13 L of stiff oil, ±32.6 mm, with a 4-story random building
/// ([`BUILDING_682`]).
const TABLE_682: [&str; 12] = [
    "table_mass_kg=818.3",
    "piston_area_m2=0.000903",
    "stroke_m=0.03261",
    "chamber_volume_m3=0.0001258",
    "bulk_modulus_pa=1.05e+09",
    "valve_gain_m3_per_s_per_v=0.0002371",
    "supply_pressure_pa=1.922e+07",
    "valve_time_constant_s=0.003188",
    "valve_dead_time_s=0.002908",
    "rated_velocity_m_per_s=0.4948",
    "guide_friction_coefficient=0.003601",
    "base_stiffness_n_per_m=3.55e+08",
];

/// Draw 682's building: 291 kg in four stories, its first mode at 3.2 Hz.
const BUILDING_682: &str = r#"name = "rand682"
description = "random"
story_mass_kg = [101.29919949042531, 70.5245015517477, 56.975721834338344, 62.55592968953968]
story_stiffness_n_per_m = [199740.77255455847, 246016.27170235594, 248198.81131508376, 298971.51082987315]
story_damping_ns_per_m = [360.9021573246705, 444.5151686298824, 448.4586962562455, 540.1974862575689]
story_height_m = 0.6
"#;

/// Why: the fits are the valve linearised under the identification's own load, and a
/// drive that rings a light table's modes loads it as no test does: the feed-forward then
/// inverts a valve weaker than the run's. Measured (table 682, Loma Prieta CLS090 40 s at
/// fit): the protocol's 0.25 V loaded the valve by 31.2 % of P_s − P_r rms, and the table
/// answered 1.06–1.07 × the fit from 0.2 to 10 Hz, plain ATTC 9.12 %; the protocol now
/// halves the level while the load is above 15 % (0.125 V 18.0 %, 62.5 mV 9.9 %), 5.67 %,
/// and DFCS from the same file 19.65 %. Limits: the level and its load, the note, ATTC ≤
/// 6.5 % and ≤ 0.75 × the 0.25 V design's.
#[test]
fn an_identification_that_loads_the_valve_heavily_is_made_at_a_lower_level() {
    if !records_available("an_identification_that_loads_the_valve_heavily_is_made_at_a_lower_level")
    {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let building = dir.path().join("rand682.toml");
    std::fs::write(&building, BUILDING_682).expect("building");
    let building = building.to_str().expect("path");
    let sets: Vec<&str> = TABLE_682.iter().flat_map(|kv| ["--set", kv]).collect();
    let base = [["--specimen", building].as_slice(), &sets].concat();
    let run = [["RSN753_LOMAP_CLS090.AT2"].as_slice(), &base].concat();
    // An explicit --amplitude-v is taken as given: the protocol's level, unadapted.
    let loud_args = [base.as_slice(), &["--amplitude-v", "0.25"]].concat();
    let (loud, loud_id) = attc_from_identify(dir.path(), "loud.h5", &loud_args, &run);
    let (low, id) = attc_from_identify(dir.path(), "protocol.h5", &base, &run);
    println!("0.25 V {loud:.2} %, protocol {low:.2} %: {}", id["notes"]);
    let share = |v: &serde_json::Value| {
        v["identified"]["valve_load_share"]
            .as_f64()
            .expect("load share")
    };
    assert!(share(&loud_id) > 0.25, "{}", share(&loud_id));
    assert_eq!(id["identified"]["amplitude_v"], 0.0625);
    assert!(share(&id) <= 0.15, "{}", share(&id));
    let notes = id["notes"].as_array().expect("notes");
    assert!(
        notes
            .iter()
            .filter_map(|n| n.as_str())
            .any(|n| n.starts_with("identified at 0.0625 V rms, not 0.25 V")
                && n.contains("loaded the valve")),
        "{notes:?}"
    );
    assert!(
        low <= 6.5 && low <= 0.75 * loud,
        "protocol {low:.2} % against 0.25 V {loud:.2} %"
    );
}
