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
