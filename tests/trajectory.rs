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
