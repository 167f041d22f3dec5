//! Shared helpers for the integration tests.
#![allow(dead_code)]

use shakebench::scene::{SceneParams, load_scene};

/// Load the default table with a specimen and overrides.
pub fn scene(specimen: &str, sets: &[(&str, &str)]) -> SceneParams {
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    load_scene("jhu", specimen, &sets).expect("scene loads").0
}

/// Mean frequency (Hz) of a signal from its upward zero crossings (linear interpolation).
pub fn zero_crossing_frequency(x: &[f64], fs: f64) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    let mut t = Vec::new();
    for i in 1..x.len() {
        let (a, b) = (x[i - 1] - m, x[i] - m);
        if a < 0.0 && b >= 0.0 {
            t.push((i - 1) as f64 + a / (a - b));
        }
    }
    assert!(t.len() >= 3, "too few crossings");
    (t.len() - 1) as f64 / ((t[t.len() - 1] - t[0]) / fs)
}

/// Damping ratio from the logarithmic decrement of successive positive peaks of a free
/// vibration about zero.
pub fn log_decrement_damping(x: &[f64]) -> f64 {
    let m = 0.0;
    let mut peaks = Vec::new();
    for i in 1..x.len() - 1 {
        let (a, b, c) = (x[i - 1] - m, x[i] - m, x[i + 1] - m);
        if b > a && b >= c && b > 0.0 {
            // Parabolic refinement of the peak height.
            let den = a - 2.0 * b + c;
            let d = if den != 0.0 { 0.5 * (a - c) / den } else { 0.0 };
            peaks.push(b - 0.25 * (a - c) * d);
        }
    }
    assert!(peaks.len() >= 3, "too few peaks");
    let n = (peaks.len() - 1) as f64;
    let delta = (peaks[0] / peaks[peaks.len() - 1]).ln() / n;
    delta / (4.0 * std::f64::consts::PI * std::f64::consts::PI + delta * delta).sqrt()
}

/// The `bench` binary under test.
pub fn bench() -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_bench"));
    // Every test identifies for itself (timing- and signal-tests need the identification
    // to happen); the cache has its own test.
    c.env("SHAKEBENCH_NO_CACHE", "1");
    c
}

/// Run `bench ARGS --out OUT`: it must be refused as bad input (exit 2) with `needle` in
/// its message, and leave nothing at OUT.
pub fn assert_refused(args: &[&str], out: &std::path::Path, needle: &str) {
    let o = bench()
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(needle), "{args:?}: {err}");
    assert!(!out.exists(), "{args:?}: output left behind");
}

/// The six shared PEER records the record-based tests read (never copied into the repo).
pub const SHARED_RECORDS: [&str; 6] = [
    "RSN1106_KOBE_KJM000.AT2",
    "RSN1106_KOBE_KJM090.AT2",
    "KOBE_NIS090.AT2",
    "RSN753_LOMAP_CLS000.AT2",
    "RSN753_LOMAP_CLS090.AT2",
    "RSN787_LOMAP_SLC360.AT2",
];

/// Whether the shared records are on the search path. When one is missing the calling
/// test is skipped with a message naming it and where to get it, unless
/// `SHAKEBENCH_REQUIRE_RECORDS=1` (set by `.ci/run`), which makes it a failure.
pub fn records_available(test: &str) -> bool {
    let missing: Vec<&str> = SHARED_RECORDS
        .iter()
        .copied()
        .filter(|r| shakebench::records::resolve_record(r, None).is_err())
        .collect();
    if missing.is_empty() {
        return true;
    }
    let msg = format!(
        "{test}: shared record(s) {} not found on the record search path (--records, \
         $SHAKEBENCH_RECORDS, records/, ../shared/records); they are PEER NGA-West2 AT2 files \
         (see records/README.md for where to get them)",
        missing.join(", ")
    );
    assert!(
        std::env::var("SHAKEBENCH_REQUIRE_RECORDS").as_deref() != Ok("1"),
        "{msg} (SHAKEBENCH_REQUIRE_RECORDS=1)"
    );
    eprintln!("skipping {msg}");
    false
}

/// A whole other table, every key changed from `jhu`: 4 t on a 0.01 m² piston (204 kN),
/// ±0.25 m, 1 m/s, a 600 L/min valve with an 8 ms spool, a 40 t base at 50 Hz, a 50 µm
/// LVDT; its oil column sits at 17 Hz (README, "A whole other table").
pub const FOUR_TONNE_TABLE: &[(&str, &str)] = &[
    ("table_mass_kg", "4000"),
    ("table_size_m", "3"),
    ("stroke_m", "0.25"),
    ("rated_velocity_m_per_s", "1.0"),
    ("base_mass_kg", "40000"),
    ("base_stiffness_n_per_m", "4e9"),
    ("base_damping_ns_per_m", "1.26e6"),
    ("piston_area_m2", "1e-2"),
    ("chamber_volume_m3", "6e-3"),
    ("leakage_m3_per_s_per_n", "2.5e-9"),
    ("valve_gain_m3_per_s_per_v", "1e-3"),
    ("valve_time_constant_s", "0.008"),
    ("lvdt_noise_m", "5e-5"),
    ("lvdt_range_m", "0.3"),
    ("force_noise_n", "200"),
    ("force_range_n", "250000"),
];

/// The true table acceleration that a transducer's noise makes (the rms difference of two
/// runs of one design, with the noise and without, every other noise drawn alike) is the
/// `predicted` rms (m/s²) within ±20 %.
pub fn assert_noise_as_predicted(
    noisy: &shakebench::lab::RunOutcome,
    quiet: &shakebench::lab::RunOutcome,
    predicted: f64,
) {
    let (a, b) = (
        &noisy.data.table_acceleration_true,
        &quiet.data.table_acceleration_true,
    );
    let measured =
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
    assert!(
        (measured / predicted - 1.0).abs() < 0.2,
        "measured {measured:.3e} against predicted {predicted:.3e} m/s²"
    );
}
