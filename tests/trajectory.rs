//! The plant along the record's trajectory (session 38): the identification repeated with
//! the piston held off mid stroke, and ATTC designed from the FRF weighed by where the
//! record's motion takes the table. Limits are measured values plus a stated margin
//! (README, "The plant along the record's trajectory").

use crate::common::{bench, records_available};

/// A table whose oil column stiffens sharply off mid stroke: 2.2e-4 m³ of oil over the
/// 1.31e-3 m² piston is a half column of 84 mm on the ±76 mm stroke (the shipped 114 mm).
const SHORT_COLUMN: [&str; 2] = ["--set", "chamber_volume_m3=2.2e-4"];

/// `bench identify --specimen 1story` on the short column with `extra` into `dir/name`:
/// the file and the JSON.
fn identify(
    dir: &std::path::Path,
    name: &str,
    extra: &[&str],
) -> (std::path::PathBuf, serde_json::Value) {
    let file = dir.join(name);
    let o = bench()
        .args(["identify", "--specimen", "1story", "--json"])
        .args(SHORT_COLUMN)
        .args(extra)
        .arg("--out")
        .arg(&file)
        .output()
        .expect("identify");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (file, serde_json::from_slice(&o.stdout).expect("json"))
}

/// `controller` on `record` (40 s at fit) from `ident`: J2 (%) and the run's JSON.
fn run(
    dir: &std::path::Path,
    record: &str,
    controller: &str,
    ident: &std::path::Path,
) -> (f64, serde_json::Value) {
    let out = dir.join(format!(
        "{record}-{controller}-{}.h5",
        ident.file_stem().and_then(|s| s.to_str()).unwrap_or("id")
    ));
    let o = bench()
        .args([
            "run",
            record,
            "--specimen",
            "1story",
            "--duration",
            "40",
            "--json",
        ])
        .arg("--controller")
        .arg(controller)
        .args(SHORT_COLUMN)
        .arg("--ident")
        .arg(ident)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    (v["metrics"]["j2_nrmse_pct"].as_f64().expect("j2"), v)
}

/// Why: off mid stroke the oil column stiffens and the table's coupled mode moves up; a
/// design that inverts only the mid-stroke plant leaves that difference in the record's
/// strong motion, which is what the off-centre identification is for. Were the design
/// along the trajectory no better, the two identifications would only cost time. Measured
/// on the short column with the 1story (40 s at fit, plain ATTC, mid stroke → along the
/// trajectory): Kobe KJM000 4.26 → 4.13 % (0.970 ×), NIS090 5.11 → 4.98 % (0.975 ×); the
/// limits are 0.985 × and 0.99 ×. DFCS keeps the mid-stroke fits: it must not move by a bit.
#[test]
fn a_design_along_the_trajectory_lowers_plain_attc_where_the_column_stiffens_off_mid_stroke() {
    if !records_available(
        "a_design_along_the_trajectory_lowers_plain_attc_where_the_column_stiffens_off_mid_stroke",
    ) {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let (mid, mid_json) = identify(dir.path(), "mid.h5", &["--off-centre", "0"]);
    let (along, json) = identify(dir.path(), "along.h5", &[]);
    assert!(
        mid_json["off_centre"].is_null(),
        "--off-centre 0 identified off mid stroke"
    );
    let d = json["off_centre"]["offset_m"].as_f64().expect("offset");
    assert!(
        (d - 0.4 * 0.076).abs() < 1e-12,
        "offset {d} m, not 0.4 of the stroke"
    );
    for (record, limit) in LIMITS {
        let (j_mid, _) = run(dir.path(), record, "attc", &mid);
        let (j_along, v) = run(dir.path(), record, "attc", &along);
        assert!(
            j_along <= limit * j_mid,
            "{record}: along the trajectory {j_along:.3} %, mid stroke {j_mid:.3} % (limit {limit} ×)"
        );
        let notes = v["design_notes"].to_string();
        assert!(
            notes.contains("along this reference's trajectory"),
            "{notes}"
        );
    }
    let (record, _) = LIMITS[0];
    let (d_mid, _) = run(dir.path(), record, "dfcs", &mid);
    let (d_along, _) = run(dir.path(), record, "dfcs", &along);
    assert_eq!(
        d_mid.to_bits(),
        d_along.to_bits(),
        "DFCS moved: {d_mid} → {d_along}"
    );
}

/// The records and limits of the test above: the measured ratios with about half their
/// gain as margin (session 38).
const LIMITS: [(&str, f64); 2] = [
    ("RSN1106_KOBE_KJM000.AT2", 0.985),
    ("KOBE_NIS090.AT2", 0.99),
];

/// A 30 s record (0.005 s) whose strong motion sways ±50 mm off mid stroke at 0.2 Hz while
/// it shakes at 6–23 Hz (the 1story's coupled mode among them): what the near-fault unseen
/// records do, written as an AT2 file into `dir`.
fn write_sway(dir: &std::path::Path) -> std::path::PathBuf {
    let (dt, n) = (0.005, 6000);
    let tau = std::f64::consts::TAU;
    let shakes = [
        (1.0, 6.3, 0.1),
        (0.8, 9.7, 1.0),
        (1.0, 13.1, 2.0),
        (0.9, 14.6, 0.5),
        (0.7, 17.9, 1.3),
        (0.5, 23.3, 0.7),
    ];
    let g: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            let env = (std::f64::consts::PI * t / (n as f64 * dt)).sin().powi(2);
            let sway = 0.05 * (tau * 0.2).powi(2) * (tau * 0.2 * t).sin();
            let fast: f64 = shakes
                .iter()
                .map(|(a, f, p)| a * (tau * f * t + p).sin())
                .sum();
            env * (sway + 0.1 * fast) / 9.80665
        })
        .collect();
    let mut doc = format!(
        "PEER NGA STRONG MOTION DATABASE RECORD\nsynthetic sway\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS=  {n}, DT=  {dt:.4} SEC,\n"
    );
    for row in g.chunks(5) {
        doc.extend(row.iter().map(|v| format!("{v:15.7E}")));
        doc.push('\n');
    }
    let path = dir.join("SWAY.AT2");
    std::fs::write(&path, doc).expect("write the record");
    path
}

/// Why: the table's plant changes along the stroke within one record, and the inverse of
/// its mean leaves what the position adds at each instant; the scheduled feed-forward
/// ([`shakebench::lab::schedule_feedforward`]) is there to take it out. Were it no better,
/// it would only cost design time. Measured (session 39, 1story, the shipped table, the
/// sway record at fit, plain ATTC designed along the trajectory): 17.50 % unscheduled,
/// 15.90 % scheduled (0.909 ×; the 10–20 Hz band 14.72 → 12.76 %); the limit is 0.95 ×.
#[test]
fn scheduling_the_feedforward_along_the_stroke_lowers_plain_attc_on_a_swaying_record() {
    use shakebench::control::AttcSettings;
    use shakebench::lab::{ControllerChoice, RunConfig, execute_with, prepare_for};
    let dir = tempfile::tempdir().expect("tmp");
    let record = write_sway(dir.path());
    let config = |schedule: bool| {
        RunConfig::new(
            record.to_str().expect("utf-8 path"),
            "1story",
            ControllerChoice::Attc(AttcSettings {
                schedule_along_trajectory: schedule,
                ..AttcSettings::default()
            }),
            dir.path().join("unused.h5"),
        )
        .expect("config")
    };
    let d = prepare_for(&config(true)).expect("design");
    let j2 = |schedule: bool| {
        let o = execute_with(&config(schedule), Some(d.clone())).expect("run");
        let notes = o.design_inputs.as_ref().map(|d| d.notes.join(" | "));
        assert!(
            notes
                .as_deref()
                .is_some_and(|n| n.contains("along this reference's trajectory")),
            "{notes:?}"
        );
        assert_eq!(
            o.design["scheduled_correction_rms_v"].is_f64(),
            schedule,
            "{}",
            o.design
        );
        o.metrics.tracking.j2_nrmse_pct
    };
    let (plain, scheduled) = (j2(false), j2(true));
    println!("sway 1story: unscheduled {plain:.3} %, scheduled {scheduled:.3} %");
    assert!(
        scheduled <= 0.95 * plain,
        "scheduled {scheduled:.3} %, unscheduled {plain:.3} % (limit 0.95 ×)"
    );
}
