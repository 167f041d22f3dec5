//! The `bench` binary end to end: outputs, files, exit codes, determinism.

use std::process::Command;

use crate::common::bench;

fn read_vec(f: &hdf5::File, path: &str) -> Vec<f64> {
    f.dataset(path)
        .and_then(|d| d.read_raw())
        .unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn units(f: &hdf5::File, path: &str) -> String {
    let d = f.dataset(path).expect("dataset");
    let a: hdf5::types::VarLenUnicode = d
        .attr("units")
        .and_then(|a| a.read_scalar())
        .expect("units");
    a.as_str().to_string()
}

/// `bench run` on the embedded motion prints one JSON object and writes a run file with
/// every documented dataset, each with units. Guards the run file schema.
#[test]
fn run_writes_documented_schema_and_json() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("r.h5");
    let o = bench()
        .args([
            "run",
            "--specimen",
            "3story",
            "--duration",
            "4",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    for k in [
        "record",
        "controller",
        "specimen",
        "scale",
        "seed",
        "out",
        "metrics",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert!(v["metrics"]["j2_nrmse_pct"].as_f64().is_some());
    let f = hdf5::File::open(&out).expect("h5");
    let n = read_vec(&f, "/time_s").len();
    // 4 s window + 2 × 5 s padding at 4096 Hz.
    assert_eq!(n, 14 * 4096);
    for (p, u) in [
        ("/time_s", "s"),
        ("/reference/acceleration", "m/s^2"),
        ("/reference/displacement", "m"),
        ("/table/acceleration", "m/s^2"),
        ("/table/acceleration_true", "m/s^2"),
        ("/actuator/displacement", "m"),
        ("/actuator/displacement_true", "m"),
        ("/actuator/force", "N"),
        ("/valve/command", "V"),
        ("/base/displacement", "m"),
    ] {
        assert_eq!(read_vec(&f, p).len(), n, "{p}");
        assert_eq!(units(&f, p), u, "{p}");
    }
    let fa = f.dataset("/specimen/floor_acceleration").expect("floors");
    assert_eq!(fa.shape(), vec![3, n]);
    assert_eq!(units(&f, "/specimen/drift"), "m");
    let status: hdf5::types::VarLenUnicode = f
        .attr("status")
        .and_then(|a| a.read_scalar())
        .expect("status");
    assert_eq!(status.as_str(), "completed");
    let j2: f64 = f
        .group("metrics")
        .and_then(|g| g.attr("j2_nrmse_pct"))
        .and_then(|a| a.read_scalar())
        .expect("metric");
    assert!((j2 - v["metrics"]["j2_nrmse_pct"].as_f64().unwrap_or(f64::NAN)).abs() < 1e-9);
}

/// Same seed → bit-identical datasets; another seed → different sensor noise.
#[test]
fn same_seed_gives_bit_identical_datasets() {
    let dir = tempfile::tempdir().expect("tmp");
    let run = |seed: &str, name: &str| {
        let out = dir.path().join(name);
        let s = bench()
            .args([
                "run",
                "--specimen",
                "1story",
                "--duration",
                "3",
                "--pad",
                "1",
                "--seed",
                seed,
                "--out",
            ])
            .arg(&out)
            .output()
            .expect("runs");
        assert!(s.status.success());
        hdf5::File::open(&out).expect("h5")
    };
    let (a, b, c) = (run("5", "a.h5"), run("5", "b.h5"), run("6", "c.h5"));
    for p in [
        "/table/acceleration",
        "/actuator/displacement",
        "/valve/command",
        "/specimen/floor_acceleration",
    ] {
        let (x, y) = (read_vec(&a, p), read_vec(&b, p));
        assert!(
            x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits()),
            "{p} differs"
        );
    }
    assert_ne!(
        read_vec(&a, "/actuator/displacement"),
        read_vec(&c, "/actuator/displacement")
    );
}

/// A run without --ident identifies once and then reuses the cached identification of
/// the same table: the second run says so and its run file is bit-identical to the first
/// and to a --no-cache run; another seed or a changed scene misses the cache; `bench
/// cache clear` empties it. Guards the cache against ever changing a result.
#[test]
fn cached_identification_gives_the_fresh_design_bit_for_bit() {
    let dir = tempfile::tempdir().expect("tmp");
    let cache = dir.path().join("cache");
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let s = bench()
            .env_remove("SHAKEBENCH_NO_CACHE")
            .env("SHAKEBENCH_CACHE_DIR", &cache)
            .args([
                "run",
                "--specimen",
                "1story",
                "--duration",
                "3",
                "--pad",
                "1",
                "--json",
                "--out",
            ])
            .arg(&out)
            .args(extra)
            .output()
            .expect("runs");
        assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
        let v: serde_json::Value = serde_json::from_slice(&s.stdout).expect("json");
        (v["design_source"].as_str().unwrap_or("").to_string(), out)
    };
    let entries = || std::fs::read_dir(&cache).map_or(0, |r| r.count());
    let (src1, f1) = run("a.h5", &[]);
    assert!(src1.contains("identified"), "{src1}");
    assert_eq!(entries(), 1);
    let (src2, f2) = run("b.h5", &[]);
    assert!(src2.contains("identification cache"), "{src2}");
    let (src3, f3) = run("c.h5", &["--no-cache"]);
    assert!(src3.contains("identified"), "{src3}");
    let (a, b, c) = (
        hdf5::File::open(&f1).expect("h5"),
        hdf5::File::open(&f2).expect("h5"),
        hdf5::File::open(&f3).expect("h5"),
    );
    for p in [
        "/table/acceleration",
        "/valve/command",
        "/command/feedforward",
    ] {
        let (x, y, z) = (read_vec(&a, p), read_vec(&b, p), read_vec(&c, p));
        assert!(
            x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits()),
            "{p}: cache"
        );
        assert!(
            x.iter().zip(&z).all(|(u, v)| u.to_bits() == v.to_bits()),
            "{p}: no-cache"
        );
    }
    let (src4, _) = run("d.h5", &["--seed", "2"]);
    assert!(
        src4.contains("identified"),
        "another seed hit the cache: {src4}"
    );
    let (src5, _) = run("e.h5", &["--set", "bulk_modulus_pa=6.0e8"]);
    assert!(
        src5.contains("identified"),
        "another table hit the cache: {src5}"
    );
    assert_eq!(entries(), 3);
    let s = bench()
        .env("SHAKEBENCH_CACHE_DIR", &cache)
        .args(["cache", "clear"])
        .output()
        .expect("runs");
    assert!(s.status.success());
    assert!(String::from_utf8_lossy(&s.stdout).contains("removed 3"));
    assert_eq!(entries(), 0);
}

/// A compact run file holds every series of the full one to float32 precision (6e-8
/// relative) with the same metrics; `/time_s` stays exact. Guards the README's claim.
#[test]
fn compact_run_file_matches_the_full_one_to_float32() {
    let dir = tempfile::tempdir().expect("tmp");
    let run = |store: &str| {
        let out = dir.path().join(format!("{store}.h5"));
        let s = bench()
            .args([
                "run",
                "--specimen",
                "3story",
                "--duration",
                "3",
                "--pad",
                "1",
                "--store",
                store,
                "--out",
            ])
            .arg(&out)
            .output()
            .expect("runs");
        assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
        hdf5::File::open(&out).expect("h5")
    };
    let (c, f) = (run("compact"), run("full"));
    let mut compared = 0;
    for name in c.member_names().expect("names") {
        let Ok(g) = c.group(&name) else { continue };
        for ds in g.member_names().expect("names") {
            let path = format!("/{name}/{ds}");
            let Ok(d) = c.dataset(&path) else { continue };
            if d.ndim() != 1 || d.size() < 100 || name == "identification" {
                continue;
            }
            let (x, y) = (read_vec(&c, &path), read_vec(&f, &path));
            assert_eq!(x.len(), y.len(), "{path}");
            let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, b) in x.iter().zip(&y) {
                assert!(
                    (a - b).abs() <= 6.0e-8 * b.abs().max(1e-30) || (a - b).abs() <= 1e-12 * scale,
                    "{path}: {a} vs {b}"
                );
            }
            compared += 1;
        }
    }
    assert!(compared >= 15, "compared {compared} datasets");
    let (tc, tf) = (read_vec(&c, "/time_s"), read_vec(&f, "/time_s"));
    assert!(tc.iter().zip(&tf).all(|(a, b)| a.to_bits() == b.to_bits()));
    let j2 = |h: &hdf5::File| -> f64 {
        h.group("metrics")
            .and_then(|g| g.attr("j2_nrmse_pct"))
            .and_then(|a| a.read_scalar())
            .expect("j2")
    };
    assert_eq!(j2(&c).to_bits(), j2(&f).to_bits());
}

/// `bench identify` writes complex FRFs (h5py's {r, i} compound) and coherences.
#[test]
fn identify_writes_complex_frfs() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("id.h5");
    let o = bench()
        .args([
            "identify",
            "--plant",
            "linear",
            "--band-hz",
            "0.5:100",
            "--duration",
            "10",
            "--period",
            "2",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = hdf5::File::open(&out).expect("h5");
    let fr = read_vec(&f, "/identification/frequency_hz");
    let h: Vec<num_complex::Complex64> = f
        .dataset("/identification/valve_to_displacement")
        .and_then(|d| d.read_raw())
        .expect("complex");
    assert_eq!(h.len(), fr.len());
    let coh = read_vec(&f, "/identification/coherence_displacement");
    // Noise-free linear plant: coherence 1 once the centring loop's slow transient is gone.
    let above: Vec<f64> = fr
        .iter()
        .zip(&coh)
        .filter(|(f, _)| **f >= 2.0)
        .map(|(_, c)| *c)
        .collect();
    assert!(
        above.iter().all(|c| *c > 0.99),
        "min coherence {:?}",
        above.iter().cloned().fold(1.0, f64::min)
    );
    // Low-frequency integrator: |x/u| ≈ k_v/(A·ω).
    let i = fr.iter().position(|&x| x >= 2.0).expect("2 Hz line");
    let ideal = 1.088e-4 / (1.31e-3 * std::f64::consts::TAU * fr[i]);
    assert!(
        (h[i].norm() / ideal - 1.0).abs() < 0.1,
        "{} vs {ideal}",
        h[i].norm()
    );
}

/// `scene show --json` carries the paper's linear-model parameters under the documented keys.
#[test]
fn scene_show_json_has_linear_model_keys() {
    let o = bench()
        .args(["scene", "show", "--specimen", "3story", "--json"])
        .output()
        .expect("runs");
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    for k in [
        "table_mass_kg",
        "base_mass_kg",
        "base_stiffness_n_per_m",
        "base_damping_ns_per_m",
        "piston_area_m2",
        "valve_gain_m3_per_s_per_v",
        "valve_time_constant_s",
        "leakage_m3_per_s_per_n",
        "bulk_modulus_pa",
        "chamber_volume_m3",
        "control_rate_hz",
    ] {
        assert!(v[k].as_f64().is_some(), "missing {k}");
    }
    assert_eq!(v["story_mass_kg"].as_array().map(|a| a.len()), Some(3));
    let o = bench()
        .args(["scene", "show", "--json", "--set", "table_mass_kg=700"])
        .output()
        .expect("runs");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["table_mass_kg"].as_f64(), Some(700.0));
    assert_eq!(v["story_mass_kg"].as_array().map(|a| a.len()), Some(0));
}

/// Bad input exits with code 2, names what is wrong, and leaves no run file.
#[test]
fn bad_input_exits_2_with_a_clear_message_and_no_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("x.h5");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["--set".into(), "table_mas_kg=1".into()],
            "table_mas_kg",
        ),
        (
            vec!["--set".into(), "base_mass_kg=-3".into()],
            "base_mass_kg",
        ),
        (vec!["--scale".into(), "0".into()], "--scale"),
        (vec!["--specimen".into(), "7story".into()], "7story"),
        (vec!["no-such-record".into()], "no-such-record"),
        // Hostile values (issue "safe, round two"): each is named, none panics or aborts.
        (
            vec!["--set".into(), "force_range_n=-5".into()],
            "force_range_n",
        ),
        (
            vec!["--set".into(), "valve_dead_time_s=1e9".into()],
            "valve_dead_time_s",
        ),
        (
            vec!["--set".into(), "table_mass_kg=1e308".into()],
            "table_mass_kg",
        ),
        (
            vec!["--set".into(), "bulk_modulus_pa=1e308".into()],
            "bulk_modulus_pa",
        ),
        (
            vec!["--highpass-hz".into(), "1e-300".into()],
            "--highpass-hz",
        ),
        (vec!["--highpass-hz=-5".into()], "--highpass-hz"),
        // A negative number after a space is the option's value (not an unknown flag
        // "-1" with clap's "use -- -1" tip), refused with its limit.
        (vec!["--scale".into(), "-1".into()], "--scale -1: must be"),
        (
            vec!["--start".into(), "-3".into()],
            "--start -3: must be ≥ 0 s",
        ),
        (
            vec![
                "--controller".into(),
                "pid".into(),
                "--kp".into(),
                "-1".into(),
            ],
            "--kp -1: must be finite and ≥ 0",
        ),
        (
            vec!["--crossover-hz".into(), "0".into()],
            "--crossover-hz 0: must be > 0 and ≤ 20 Hz",
        ),
        (
            vec![
                "--controller".into(),
                "dfcs".into(),
                "--crossover-hz".into(),
                "2".into(),
            ],
            "not --controller dfcs's",
        ),
        (vec!["--compensation".into(), "lqr".into()], "lqr"),
        (
            vec![
                "--compensation".into(),
                "flow".into(),
                "--controller".into(),
                "pid".into(),
            ],
            "--compensation",
        ),
        (
            vec!["--drive".into(), "no-such-drive.h5".into()],
            "no-such-drive.h5",
        ),
        (
            vec!["--set".into(), "pressure_noise_pa=-1".into()],
            "pressure_noise_pa",
        ),
        (vec!["--highpass-hz".into(), "NaN".into()], "--highpass-hz"),
        (vec!["--highpass-hz".into(), "5000".into()], "--highpass-hz"),
        (vec!["--scale".into(), "1e308".into()], "--scale"),
        (vec!["--pad".into(), "1e9".into()], "--pad"),
        (
            vec!["--set".into(), "valve_dead_time_s=1e308".into()],
            "valve_dead_time_s",
        ),
        (vec!["--highpass-hz".into(), "1e-9".into()], "--highpass-hz"),
        (vec!["--highpass-hz".into(), "inf".into()], "--highpass-hz"),
        (
            vec![
                "--set".into(),
                "guide_friction_transition_m_per_s=nan".into(),
            ],
            "guide_friction_transition_m_per_s",
        ),
        (
            vec![
                "--set".into(),
                format!("story_mass_kg={}", vec!["100.0"; 1000].join(",")),
                "--set".into(),
                format!("story_stiffness_n_per_m={}", vec!["1.0e6"; 1000].join(",")),
                "--set".into(),
                format!("story_damping_ns_per_m={}", vec!["100.0"; 1000].join(",")),
            ],
            "at most 100 stories",
        ),
        // A missing identification file is named as missing, not as "not HDF5".
        (
            vec!["--ident".into(), "no-such-ident.h5".into()],
            "no-such-ident.h5: no such file",
        ),
        // A PID gain given to a designed controller would be silently ignored.
        (
            vec![
                "--controller".into(),
                "dfcs".into(),
                "--kp".into(),
                "1e12".into(),
            ],
            "--controller pid only",
        ),
        // A huge value is shown as 1e30, not as thirty-one digits.
        (
            vec!["--set".into(), "table_mass_kg=1e30".into()],
            "`table_mass_kg` = 1e30:",
        ),
        // A scale that puts the reference below what the accelerometer resolves ran into
        // a NaN correlation (× 1e-320) or a J2 of 1e14 % (× 1e-12).
        (
            vec!["--scale".into(), "1e-320".into()],
            "below what the accelerometer resolves",
        ),
        (
            vec!["--scale".into(), "1e-12".into()],
            "the least scale it reads is",
        ),
        // A device named as the scene was read until memory ran out; as the record it
        // was "not found".
        (
            vec!["--scene".into(), "/dev/zero".into()],
            "not a regular file",
        ),
        (vec!["/dev/zero".into()], "not a regular file"),
        // The viewer's flags are checked without a viewer too, not ignored.
        (
            vec!["--rerun-rate-hz".into(), "3".into()],
            "--rerun-rate-hz 3: must divide the control rate",
        ),
        (
            vec!["--exaggeration".into(), "nan".into()],
            "--exaggeration",
        ),
        // A window that holds almost no motion: --scale fit would scale it × 76 000.
        (vec!["--duration".into(), "0.05".into()], "almost no motion"),
        // A block stands on the bare table, with finite, positive sizes.
        (
            vec![
                "--specimen".into(),
                "3story".into(),
                "--set".into(),
                "block_mass_kg=100".into(),
            ],
            "block_mass_kg",
        ),
        (
            vec![
                "--specimen".into(),
                "block".into(),
                "--set".into(),
                "block_friction=nan".into(),
            ],
            "block_friction",
        ),
        (
            vec![
                "--specimen".into(),
                "block".into(),
                "--set".into(),
                "block_half_height_m=0".into(),
            ],
            "block_half_height_m",
        ),
    ];
    // Exit 2 naming `needle`, nothing written under `out`.
    let refused = |args: Vec<std::ffi::OsString>, needle: &str| {
        let o = bench().args(&args).output().expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists());
    };
    let with_out = |cmd: &[&str], args: Vec<String>| -> Vec<std::ffi::OsString> {
        let mut v: Vec<std::ffi::OsString> = cmd.iter().map(|c| c.into()).collect();
        v.extend(args.into_iter().map(Into::into));
        v.push("--out".into());
        v.push(out.clone().into());
        v
    };
    for (args, needle) in cases {
        refused(with_out(&["run"], args), needle);
    }
    // Identification, closed-loop TF and perf arguments out of range are named too.
    for (cmd, args, needle) in [
        ("identify", ["--loop-kp", "NaN"], "--loop-kp"),
        ("identify", ["--amplitude-v", "1e308"], "--amplitude-v"),
        ("identify", ["--period", "1e-6"], "--period"),
        ("identify", ["--duration", "1e9"], "--duration"),
        ("identify", ["--emphasis", "5"], "--emphasis"),
        ("identify", ["--emphasis", "5:NaN"], "--emphasis"),
        ("identify", ["--emphasis", "5:1000"], "--emphasis"),
        ("identify", ["--off-centre", "0.7"], "--off-centre"),
        ("identify", ["--off-centre", "NaN"], "--off-centre"),
        ("tf", ["--rms", "NaN"], "--rms"),
        ("tf", ["--periods", "100000"], "--periods"),
        ("tf", ["--band-hz", "0.3:5000"], "--band-hz"),
    ] {
        refused(with_out(&[cmd], args.map(String::from).to_vec()), needle);
    }
    refused(
        vec!["perf".into(), "--seconds".into(), "1e9".into()],
        "--seconds",
    );
    // Hostile record files: a two-column record holding 1e308 g, one sampled at 1000 s.
    let huge = dir.path().join("huge.txt");
    std::fs::write(
        &huge,
        "0.0 0.0\n0.01 1e308\n0.02 0.0\n0.03 0.1\n0.04 0.0\n0.05 0.0\n",
    )
    .expect("write");
    refused(
        with_out(&["run"], vec![huge.display().to_string()]),
        "huge.txt",
    );
    let slow = dir.path().join("slow.txt");
    std::fs::write(
        &slow,
        "0 0.0\n1000 0.1\n2000 -0.1\n3000 0.05\n4000 0.0\n5000 0.0\n",
    )
    .expect("write");
    refused(
        with_out(&["run"], vec![slow.display().to_string()]),
        "slow.txt",
    );
    // A file that is not HDF5 where an identification or a run file is expected.
    let junk = dir.path().join("junk.h5");
    std::fs::write(&junk, "not an HDF5 file").expect("write");
    refused(
        with_out(&["run"], vec!["--ident".into(), junk.display().to_string()]),
        "junk.h5",
    );
    let o = bench().arg("view").arg(&junk).output().expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("junk.h5"), "{err}");
    // A scene file with an unknown key: the error names file and line.
    let bad = dir.path().join("bad.toml");
    let text = std::fs::read_to_string("scenes/jhu.toml")
        .expect("scene")
        .replace("stroke_m = 0.076", "stroke_m = 0.076\nstrok_mm = 76");
    std::fs::write(&bad, text).expect("write");
    let o = bench()
        .args(["scene", "show"])
        .arg(&bad)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("strok_mm") && err.contains("bad.toml") && err.contains("line"),
        "{err}"
    );
}

/// `bench run kobe` finds the shared PEER record and runs it with the 3-story specimen.
#[test]
fn kobe_runs_from_shared_records() {
    if !crate::common::records_available("kobe_runs_from_shared_records") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("k.h5");
    let o = bench()
        .args([
            "run",
            "kobe",
            "--controller",
            "pid",
            "--specimen",
            "3story",
            "--scale",
            "0.25",
            "--start",
            "5",
            "--duration",
            "6",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v["record"], "kobe");
    let pk = v["peaks"]["reference_acceleration_m_per_s2"]
        .as_f64()
        .unwrap_or(0.0);
    assert!(pk > 0.15 * 9.8, "Kobe strong motion window reached: {pk}");
}

/// Why: the product's headline command must run as typed — ATTC designed from an
/// identification, the whole Kobe record at `--scale fit` (the default) — and say which
/// scale it chose and why, in the output, `--json` and the run file.
#[test]
fn headline_command_runs_as_typed_and_states_its_scale() {
    if !crate::common::records_available("headline_command_runs_as_typed_and_states_its_scale") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("k.h5");
    let o = bench()
        .args([
            "run",
            "kobe",
            "--controller",
            "attc",
            "--specimen",
            "3story",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        text.contains("J2 NRMSE") && text.contains("--scale fit"),
        "{text}"
    );
    assert!(text.contains("bound by stroke"), "{text}");
    assert!(text.contains("bench view"), "{text}");
    let f = hdf5::File::open(&out).expect("h5");
    let why: hdf5::types::VarLenUnicode = f
        .attr("scale_reason")
        .and_then(|a| a.read_scalar())
        .expect("scale_reason");
    assert!(why.as_str().contains("largest scale"), "{}", why.as_str());
}

/// Why: the record folder option has one name on every command that reads a record
/// (`run`, `check` and `perf` also take `--records`; `sweep`'s `--records` is its record list).
#[test]
fn record_folder_option_has_one_name_everywhere() {
    for cmd in [
        "run", "check", "iterate", "compare", "report", "sweep", "ensemble", "perf",
    ] {
        let o = bench().args([cmd, "--help"]).output().expect("runs");
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success() && text.contains("--record-dir"),
            "{cmd}: {text}"
        );
    }
}

/// Why: `bench perf --seconds N` must time any window a user asks for; a 5 s window of the
/// synthetic motion needs more stroke than the table has at scale 1 (its baseline
/// correction), and perf used to stop there with the pre-test report.
#[test]
fn perf_times_any_window_length() {
    let o = bench()
        .args([
            "perf",
            "--specimens",
            "bare",
            "--controller",
            "pid",
            "--seconds",
            "5",
            "--repeat",
            "1",
            "--json",
        ])
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let row = &v.as_array().expect("rows")[0];
    let rt = row["real_time_factor"].as_f64().expect("rt");
    let sim = row["simulated_s"].as_f64().expect("simulated");
    assert!(rt > 1.0, "{row}");
    assert!(
        (sim - 7.0).abs() < 0.01,
        "5 s and 1 s of padding each side: {sim}"
    );
}

/// A record beyond the table's envelope is refused before the run: exit code 3, the
/// report names the failing limit, no file is written; `--scale fit` runs it at the
/// largest passing scale × 0.9.
#[test]
fn over_envelope_record_is_refused_and_scale_fit_runs() {
    if !crate::common::records_available("over_envelope_record_is_refused_and_scale_fit_runs") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("k.h5");
    let o = bench()
        .args(["run", "kobe", "--scale", "1", "--duration", "20", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("stroke") && err.contains("FAIL"), "{err}");
    assert!(!out.exists());
    let o = bench()
        .args([
            "check",
            "kobe",
            "--scale",
            "0.2",
            "--duration",
            "20",
            "--json",
        ])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let max = v["max_scale"].as_f64().expect("max_scale");
    let o = bench()
        .args([
            "run",
            "kobe",
            "--scale",
            "fit",
            "--duration",
            "20",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let s = v["scale"].as_f64().expect("scale");
    // Within target: the run's diagnosis is there, and empty.
    assert!(v.get("diagnosis").is_some_and(|d| d.is_null()), "{v}");
    assert!(
        (s - 0.9 * max).abs() < 1e-6 * max,
        "fit scale {s} vs 0.9 × {max}"
    );
    // A table that admits only a vanishing share of the record (a mistyped rated
    // velocity) is refused at `--scale fit` with the binding limit, not run at × 1e-300.
    let _ = std::fs::remove_file(&out);
    let o = bench()
        .args(["run", "kobe", "--scale", "fit", "--duration", "20"])
        .args(["--set", "rated_velocity_m_per_s=1e-300", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("admits this record only") && err.contains("velocity"),
        "{err}"
    );
    assert!(!out.exists());
}

/// An unstable loop trips an interlock: exit code 4, the run file is complete with
/// status "tripped", reason and tick, and the command ramps to 0 V without a step.
#[test]
fn interlock_trip_stops_in_a_controlled_way_and_writes_the_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("t.h5");
    let o = bench()
        .args([
            "run",
            "--controller",
            "pid",
            "--kp",
            "3000",
            "--duration",
            "5",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(err.contains("interlock tripped"), "{err}");
    let f = hdf5::File::open(&out).expect("file written");
    let status: hdf5::types::VarLenUnicode = f
        .attr("status")
        .and_then(|a| a.read_scalar())
        .expect("status");
    assert_eq!(status.as_str(), "tripped");
    let reason: hdf5::types::VarLenUnicode = f
        .attr("trip_reason")
        .and_then(|a| a.read_scalar())
        .expect("reason");
    assert!(!reason.as_str().is_empty());
    let tick: u64 = f
        .attr("trip_tick")
        .and_then(|a| a.read_scalar())
        .expect("tick");
    let u = read_vec(&f, "/valve/command");
    let k = tick as usize;
    let peak = u[k].abs();
    let max_step = u[k..]
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    // Linear ramp over 0.1 s: steps of at most |u|/(0.1·4096) (plus rounding).
    assert!(
        max_step <= 1.01 * peak / (0.1 * 4096.0),
        "step {max_step} from {peak}"
    );
    assert!(u[u.len() - 1].abs() < 1e-12, "valve nulled at the end");
    assert_eq!(read_vec(&f, "/time_s").len(), u.len());
}

fn signal(child: &std::process::Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(ok.success());
}

/// Why: output must never destroy data: `--out` that is a directory, the input record,
/// or an existing file (without `--overwrite`) is refused before anything runs; sweeps
/// refuse a name listed twice and keep every run file under `--out`; a file that is not
/// HDF5 is bad input (exit 2), not an internal error.
#[test]
fn outputs_never_overwrite_inputs_or_completed_runs() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec = dir.path().join("rec.txt");
    let text: String = (0..200)
        .map(|i| format!("{} {}\n", i as f64 * 0.01, 0.01 * (i as f64 * 0.3).sin()))
        .collect();
    std::fs::write(&rec, &text).expect("record");
    let existing = dir.path().join("old.h5");
    std::fs::write(&existing, b"precious").expect("write");
    let cases: Vec<(Vec<std::ffi::OsString>, &str)> = vec![
        (vec!["--out".into(), dir.path().into()], "is a directory"),
        (
            vec![rec.clone().into(), "--out".into(), rec.clone().into()],
            "is the input record",
        ),
        (vec!["--out".into(), existing.clone().into()], "--overwrite"),
    ];
    for (args, needle) in cases {
        let o = bench()
            .args(["run", "--controller", "pid", "--duration", "1"])
            .args(&args)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(&rec).expect("record"), text.as_bytes());
    assert_eq!(std::fs::read(&existing).expect("kept"), b"precious");
    // Sweeps: duplicates refused; a record given by path keeps its run file under --out.
    let out = dir.path().join("sw");
    let o = bench()
        .args(["sweep", "--records", "synthetic,synthetic", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("listed twice"));
    let sweep_rec = |extra: &[&str]| {
        bench()
            .args(["sweep", "--records"])
            .arg(&rec)
            .args([
                "--controllers",
                "pid",
                "--specimens",
                "bare",
                "--seeds",
                "1",
            ])
            .args(["--scale", "1", "--pad", "1"])
            .args(extra)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("runs")
    };
    let o = sweep_rec(&["--threads", "100000"]);
    assert_eq!(o.status.code(), Some(2), "--threads 100000 is refused");
    let o = sweep_rec(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("rec_pid_bare_s1.h5").exists());
    // Not HDF5: exit 2 naming the file.
    let o = bench()
        .args(["view"])
        .arg(&existing)
        .arg("--save")
        .arg(dir.path().join("v.rrd"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    if cfg!(feature = "rerun") {
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("old.h5"), "{err}");
    }
}

/// Why: every long command stops on SIGINT, not only `run`: an identification stopped
/// mid-way exits 130 and writes nothing under the requested name.
#[test]
fn interrupted_identification_exits_130_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("id.h5");
    let mut c = bench()
        .args(["identify", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    std::thread::sleep(std::time::Duration::from_millis(300));
    signal(&c, "-INT");
    let st = c.wait().expect("wait");
    assert_eq!(st.code(), Some(130));
    assert!(!out.exists());
    let left: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// Why: sweeps and comparisons stop on SIGINT too: the runs in flight stop like a trip,
/// the rest are not started, and the command exits 130 (a sweep still writes its summary
/// saying what ran). rapier's full pipeline makes each run last seconds, so the signal
/// lands mid-run.
#[test]
fn interrupted_sweep_and_compare_exit_130() {
    let dir = tempfile::tempdir().expect("tmp");
    let slow = [
        "--set",
        "physics_stepper=rapier",
        "--duration",
        "20",
        "--pad",
        "1",
    ];
    // Start `cmd`, SIGINT it after 1.5 s, and return its exit code.
    let interrupt = |cmd: &mut std::process::Command| {
        let c = cmd
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("spawn");
        std::thread::sleep(std::time::Duration::from_millis(1500));
        signal(&c, "-INT");
        let mut c = c;
        c.wait().expect("wait").code()
    };
    let code = interrupt(
        bench()
            .args(["sweep", "--records", "synthetic", "--controllers", "pid"])
            .args([
                "--specimens",
                "bare,1story,3story",
                "--seeds",
                "2",
                "--threads",
                "2",
            ])
            .args(slow)
            .arg("--out")
            .arg(dir.path().join("sweep")),
    );
    assert_eq!(code, Some(130));
    let md =
        std::fs::read_to_string(dir.path().join("sweep").join("summary.csv")).expect("summary");
    assert!(md.contains("interrupted"), "{md}");
    let code = interrupt(
        bench()
            .args([
                "compare",
                "synthetic",
                "--controllers",
                "pid,attc",
                "--specimen",
                "3story",
            ])
            .args(slow)
            .arg("--out")
            .arg(dir.path().join("cmp")),
    );
    assert_eq!(code, Some(130));
}

/// Killing runs at different moments never leaves a partial file under the requested
/// name: SIGINT stops like a trip (status "interrupted", exit 130, complete file); SIGKILL
/// leaves either no file or a complete, readable one.
#[test]
fn killed_runs_leave_no_partial_file() {
    if !crate::common::records_available("killed_runs_leave_no_partial_file") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let long = [
        "run",
        "kobe",
        "--controller",
        "pid",
        "--scale",
        "0.3",
        "--specimen",
        "1story",
        "--out",
    ];
    // SIGINT mid-run (rapier's full pipeline makes the run last ≈ 10 s, so 1.5 s is
    // surely inside it).
    let out = dir.path().join("int.h5");
    let mut c = bench()
        .args(long)
        .arg(&out)
        .args(["--set", "physics_stepper=rapier"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    signal(&c, "-INT");
    let st = c.wait().expect("wait");
    assert_eq!(st.code(), Some(130));
    let f = hdf5::File::open(&out).expect("complete file after SIGINT");
    let s: hdf5::types::VarLenUnicode = f
        .attr("status")
        .and_then(|a| a.read_scalar())
        .expect("status");
    assert_eq!(s.as_str(), "interrupted");
    assert!(
        read_vec(&f, "/valve/command")
            .last()
            .is_some_and(|u| u.abs() < 1e-12)
    );
    // SIGKILL at several moments, and (None) the moment the HDF5 write begins: the
    // hidden temporary file appearing.
    let moments = [
        Some(50u64),
        Some(400),
        Some(900),
        Some(1400),
        Some(2200),
        None,
        None,
    ];
    let mut during_write = 0;
    for (i, ms) in moments.iter().enumerate() {
        let out = dir.path().join(format!("kill{i}.h5"));
        let mut c = bench()
            .args(long)
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("spawn");
        match ms {
            Some(ms) => std::thread::sleep(std::time::Duration::from_millis(*ms)),
            None => {
                let prefix = format!(".kill{i}.h5.tmp-{}-", c.id());
                let tmp_exists = || {
                    std::fs::read_dir(dir.path()).is_ok_and(|d| {
                        d.flatten()
                            .any(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                    })
                };
                let t0 = std::time::Instant::now();
                while !tmp_exists() && t0.elapsed().as_secs() < 60 {
                    std::thread::sleep(std::time::Duration::from_micros(200));
                }
                if tmp_exists() {
                    during_write += 1;
                }
            }
        }
        let _ = Command::new("kill")
            .args(["-KILL", &c.id().to_string()])
            .status();
        let _ = c.wait();
        if out.exists() {
            let f = hdf5::File::open(&out).expect("a file under the requested name is complete");
            let n = read_vec(&f, "/time_s").len();
            assert_eq!(read_vec(&f, "/valve/command").len(), n);
            let s: hdf5::types::VarLenUnicode = f
                .attr("status")
                .and_then(|a| a.read_scalar())
                .expect("status");
            assert_eq!(s.as_str(), "completed");
        }
        // A killed write leaves its hidden temporary behind, never the requested name:
        // the requested name exists only if the rename (the last step) happened.
    }
    assert!(during_write >= 1, "never caught a write in progress");
}

/// Why: a specimen or record given as a path must name the run files by its stem; compare
/// joined the raw argument and wrote `kobe_attc_/tmp/…/5story.toml.h5`, a tree of folders.
#[test]
fn compare_names_files_by_the_specimen_stem_not_its_path() {
    let dir = tempfile::tempdir().expect("tmp");
    let spec = dir.path().join("my-1story.toml");
    std::fs::copy("scenes/specimens/1story.toml", &spec).expect("copy specimen");
    let out = dir.path().join("cmp");
    let o = bench()
        .args([
            "compare",
            "synthetic",
            "--controllers",
            "attc,dfcs",
            "--duration",
            "2",
        ])
        .arg("--specimen")
        .arg(&spec)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .expect("out dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["synthetic_attc_my-1story.h5", "synthetic_dfcs_my-1story.h5"]
    );
}

/// Why: `compare` puts runs side by side so a user can see which is better and why; it
/// said only the numbers, and the run's own diagnosis (what limits it) was `bench run`'s
/// alone. Loma Prieta SLC360 bare, 20 s at fit: DFCS's miss is mostly its LVDT's noise
/// (40 s: 15.6 % against ATTC's 3.9 %) and compare now says so under its column; ATTC,
/// within 8 %, gets no note.
#[test]
fn compare_says_what_limits_each_run() {
    if !crate::common::records_available("compare_says_what_limits_each_run") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let o = bench()
        .args([
            "compare",
            "RSN787_LOMAP_SLC360.AT2",
            "--controllers",
            "attc,dfcs",
            "--specimen",
            "bare",
            "--duration",
            "20",
        ])
        .arg("--out")
        .arg(dir.path().join("cmp"))
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("note (dfcs): ") && out.contains("LVDT"),
        "{out}"
    );
    assert!(!out.contains("note (attc)"), "{out}");
}

/// A table whose ATTC residual a stiffer loop takes out: the shipped table with a 1 µm
/// LVDT and 15 MPa of supply (the valve's square root bites harder).
const QUIET_WEAK_VALVE: [&str; 2] = ["lvdt_noise_m=1e-6", "supply_pressure_pa=1.5e7"];

/// Why: `compare` is where a user sees ATTC trail DFCS, so its ATTC lane makes the loop
/// trial `bench run` makes (the run kept is the one `--crossover-hz` at the tried loop
/// makes, bit for bit), and with the paper's loop asked for it says what `bench run` says
/// of it. Kobe KJM000 3story, 40 s at fit, on [`QUIET_WEAK_VALVE`]: the 0.3 Hz loop 7.89 %
/// against DFCS 8.16, a 5 Hz loop predicted 7.48 %, measured 7.80 (session 38; until then
/// the sensor table of `docs/random_tables.py --sensors` seed 8 on Loma Prieta SLC360
/// 3story). `--crossover-hz` with no ATTC lane is refused.
#[test]
fn compare_tries_attcs_suggested_crossover_and_keeps_the_lower_run() {
    if !crate::common::records_available(
        "compare_tries_attcs_suggested_crossover_and_keeps_the_lower_run",
    ) {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let compare = |extra: &[&str]| {
        let o = bench()
            .args([
                "compare",
                "RSN1106_KOBE_KJM000.AT2",
                "--specimen",
                "3story",
                "--duration",
                "40",
                "--json",
            ])
            .args(QUIET_WEAK_VALVE.iter().flat_map(|kv| ["--set", kv]))
            .args(extra)
            .arg("--out")
            .arg(dir.path().join("cmp"))
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        let j2 = |i: usize| {
            v["runs"][i]["metrics"]["j2_nrmse_pct"]
                .as_f64()
                .expect("j2")
        };
        (j2(0), j2(1), v)
    };
    let (attc, dfcs, v) = compare(&[]);
    assert_eq!(v["runs"][0]["controller"], "attc");
    let trial = &v["runs"][0]["loop_trial"];
    let f = |k: &str| trial[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    let (asked, tried) = (f("asked_j2_pct"), f("tried_j2_pct"));
    println!(
        "0.3 Hz {asked:.2} %, {} Hz predicted {:.2}, measured {tried:.2} (kept {} Hz); DFCS {dfcs:.2} %",
        f("tried_hz"),
        f("predicted_j2_pct"),
        f("kept_hz")
    );
    assert_eq!(f("asked_hz"), 0.3);
    assert_eq!(
        f("kept_hz"),
        f("tried_hz"),
        "the lower run is kept: {trial}"
    );
    assert_eq!(attc, tried, "the lane is the kept run");
    assert!(
        tried < asked && attc < dfcs,
        "{tried} against {asked} and {dfcs}"
    );
    assert!(
        v["runs"][0]["loop_trial_note"]
            .as_str()
            .is_some_and(|n| n.contains("loop trial")),
        "{v}"
    );
    assert!(
        v["runs"][1]["crossover_outlook"].is_null() && v["runs"][1]["loop_trial"].is_null(),
        "DFCS has no ATTC loop"
    );
    // Asked for the paper's loop, the lane is the trial's first run, and suggests the loop
    // the trial kept.
    let (paper, dfcs_again, v) = compare(&["--crossover-hz", "0.3"]);
    assert_eq!(dfcs, dfcs_again, "the crossover is ATTC's alone");
    assert_eq!(paper, asked, "the trial's first run is the paper's loop");
    assert!(
        v["runs"][0]["loop_trial"].is_null(),
        "a chosen loop makes no trial"
    );
    assert_eq!(
        v["runs"][0]["suggested_crossover_hz"].as_f64(),
        Some(f("tried_hz")),
        "{v}"
    );
    // At the tried loop, the same run the trial kept.
    let (tuned, _, _) = compare(&["--crossover-hz", &f("tried_hz").to_string()]);
    assert_eq!(tuned, tried, "the kept run is the one --crossover-hz makes");
    let o = bench()
        .args([
            "compare",
            "--controllers",
            "dfcs,pid",
            "--crossover-hz",
            "5",
            "--out",
        ])
        .arg(dir.path().join("none"))
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no lane runs ATTC"));
    assert!(!dir.path().join("none").exists());
}

/// Why: on a weak record the accelerometer's noise, not the table, makes most of the
/// measured J2, and a user would tune the controller against the sensor; `bench run`
/// prints the noise-free J2 and says so there, and only there. Measured (synthetic, 10 s):
/// × 0.02 J2 42.4 % against 12.7 % noise-free (note printed); at fit 2.9 against 2.7 %.
#[test]
fn a_weak_record_says_the_accelerometer_makes_its_measured_j2() {
    let dir = tempfile::tempdir().expect("tmp");
    let run = |scale: &str| {
        let o = bench()
            .args(["run", "--duration", "10", "--scale", scale, "--out"])
            .arg(dir.path().join(format!("r{scale}.h5")))
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let weak = run("0.02");
    assert!(weak.contains("noise-free"), "{weak}");
    assert!(weak.contains("note: the accelerometer's noise"), "{weak}");
    let fit = run("fit");
    assert!(fit.contains("noise-free"), "{fit}");
    assert!(!fit.contains("note: the accelerometer's noise"), "{fit}");
}

/// The pre-test check's valve-law line predicts, from the reference alone, the peak load
/// the run meets: on Loma Prieta CLS000 with the 3story at `--scale fit` (plain ATTC's
/// largest error among the shared records, where that load is 24 % of P_s − P_r) the
/// predicted |P_L|/(P_s − P_r) is within 1.5 points of the run's measured chamber
/// pressures, and the run's own note reads the miss back to it. Why: the line is what
/// tells a user, before the run, that a linear design will meet the valve's square-root
/// law, and the note what to change after it.
#[test]
fn the_checks_valve_law_load_is_the_runs_measured_load() {
    if !crate::common::records_available("the_checks_valve_law_load_is_the_runs_measured_load") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("cls.h5");
    let o = bench()
        .args([
            "run",
            "RSN753_LOMAP_CLS000",
            "--controller",
            "attc",
            "--specimen",
            "3story",
            "--scale",
            "fit",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("bound by velocity (rated)"), "{text}");
    // After the run, the miss (9.9 %, the table's) is read back to the same cause.
    assert!(
        text.contains("is the table's")
            && text.contains("at 2–10 Hz")
            && text.contains("--compensation flow"),
        "{text}"
    );
    let predicted: f64 = text
        .split("valve law: peak load ")
        .nth(1)
        .and_then(|t| t.split(" %").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no valve-law line: {text}"));
    let f = hdf5::File::open(&out).expect("h5");
    let (p1, p2) = (
        read_vec(&f, "actuator/pressure_1"),
        read_vec(&f, "actuator/pressure_2"),
    );
    let (ps, pr) = (2.07e7, 3.4e5); // jhu.toml
    let measured = p1
        .iter()
        .zip(&p2)
        .map(|(a, b)| (a - b).abs() / (ps - pr))
        .fold(0.0, f64::max)
        * 100.0;
    assert!((20.0..28.0).contains(&predicted), "predicted {predicted} %");
    assert!(
        (predicted - measured).abs() <= 1.5,
        "predicted {predicted} %, measured {measured:.2} %"
    );
}

/// Why: an output of the wrong kind (a folder where a file is written, a file where a
/// folder is made) and a list naming a controller twice are bad input, refused at once with
/// exit 2: `identify --out DIR` used to identify for a minute and then fail with exit 1,
/// and `sweep --out FILE` said only "File exists (os error 17)".
#[test]
fn outputs_of_the_wrong_kind_are_refused_before_any_work() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("taken");
    std::fs::write(&file, b"precious").expect("write");
    let d = dir.path().display().to_string();
    let f = file.display().to_string();
    for (args, needle) in [
        (
            vec!["identify", "--out", &d],
            "is a directory; name the file",
        ),
        (vec!["tf", "--out", &d], "is a directory; name the file"),
        (
            vec!["tf", "--controller", "attc,attc", "--out", "tf.h5"],
            "attc is listed twice",
        ),
        (
            vec!["sweep", "--records", "synthetic", "--out", &f],
            "is a file; name a folder",
        ),
        (
            vec![
                "sweep",
                "--records",
                "synthetic",
                "--specimens",
                "bare,bare",
                "--out",
                &d,
            ],
            "bare is listed twice",
        ),
        (
            vec![
                "ensemble",
                "synthetic",
                "--vary",
                "table_mass_kg=±2%",
                "--out",
                &f,
            ],
            "is a file; name a folder",
        ),
        (
            vec!["report", "synthetic", "--out", &f],
            "is a file; name a folder",
        ),
        // A folder nothing can be written in: the run went the whole record, then failed.
        (
            vec![
                "run",
                "synthetic",
                "--duration",
                "5",
                "--out",
                "/proc/bench-x.h5",
            ],
            "cannot write in /proc",
        ),
        // A run list too long to build: it was built until memory ran out.
        (
            vec![
                "sweep",
                "--records",
                "synthetic",
                "--seeds",
                "100000000",
                "--out",
                &d,
            ],
            "more than the 100000 a sweep may hold",
        ),
    ] {
        let o = bench().args(&args).output().expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(&file).expect("kept"), b"precious");
}

/// Why: an input that is not a regular file must be refused, not opened: HDF5 opening a
/// FIFO as `--ident` waited for a writer forever, deaf to SIGTERM, and `--scene /dev/zero`
/// was read until memory ran out.
#[test]
fn inputs_that_are_not_regular_files_are_refused_without_blocking() {
    let dir = tempfile::tempdir().expect("tmp");
    let mut fifos = Vec::new();
    for name in ["f.h5", "f.toml", "f.AT2"] {
        let p = dir.path().join(name);
        let made = std::process::Command::new("mkfifo").arg(&p).status();
        if !made.is_ok_and(|s| s.success()) {
            eprintln!("skipped: no mkfifo here");
            return;
        }
        fifos.push(p.display().to_string());
    }
    let out = dir.path().join("x.h5").display().to_string();
    let (h5, toml, at2) = (&fifos[0], &fifos[1], &fifos[2]);
    for args in [
        vec![
            "run",
            "synthetic",
            "--duration",
            "5",
            "--ident",
            h5,
            "--out",
            &out,
        ],
        vec![
            "run",
            "synthetic",
            "--duration",
            "5",
            "--drive",
            h5,
            "--out",
            &out,
        ],
        vec!["view", h5],
        vec!["scene", "show", "--scene", toml],
        vec!["scene", "show", "--specimen", toml],
        vec!["check", at2],
    ] {
        let mut child = bench()
            .args(&args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn");
        let t0 = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().expect("wait") {
                break s;
            }
            if t0.elapsed() > std::time::Duration::from_secs(60) {
                let _ = child.kill();
                panic!("{args:?}: still waiting after 60 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().expect("stderr"), &mut err)
            .expect("read");
        assert_eq!(status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
    }
}

/// Why: an ensemble sample the scene refuses (here a piston too large for the oil volume)
/// stopped the ensemble naming only the key a rule happened to name; it must name the
/// sample and its values, and run nothing.
#[test]
fn an_ensemble_sample_the_scene_refuses_is_named_before_any_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("en");
    let o = bench()
        .args(["ensemble", "synthetic", "--duration", "5", "--samples", "6"])
        .args(["--vary", "piston_area_m2=±90%", "--seed", "1", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("of 6 (piston_area_m2 = ") && err.contains("chamber_volume_m3"),
        "{err}"
    );
    assert!(!out.join("sample-00001.h5").exists());
}

/// Why: a table that moves less than its accelerometer resolves (an untuned PID loop on a
/// valve 230 × too small) gives metrics of nothing; the run must say that is why, not only
/// that a metric "came out NaN", and leave no file.
#[test]
fn a_table_the_accelerometer_cannot_see_move_is_named_as_such() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("x.h5");
    let o = bench()
        .args([
            "run",
            "synthetic",
            "--specimen",
            "1story",
            "--controller",
            "pid",
        ])
        .args([
            "--duration",
            "5",
            "--set",
            "accelerometer_noise_m_per_s2=0.000137",
        ])
        .args(["--set", "valve_gain_m3_per_s_per_v=5.447e-07", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the accelerometer read 0 m/s² throughout"),
        "{err}"
    );
    assert!(!out.exists());
}

/// Why: where the LVDT's coherence fails at every level (a 2e-5 m³/(s·V) valve, a 100 µm
/// LVDT), the protocol doubled its level to 2 V with the lines up to 5 Hz still 8 ×
/// stronger, and the run ended on "--amplitude-v 2 with --emphasis 5:8 … beyond the
/// valve's 10 V full scale", options nobody had given. The level stops below full scale,
/// and the refusal is the gates', with what the levels it tried gave.
#[test]
fn an_identification_no_level_supports_is_refused_by_its_gates() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("x.h5");
    let o = bench()
        .args(["run", "synthetic", "--duration", "5", "--no-cache"])
        .args(["--set", "lvdt_noise_m=1e-4"])
        .args(["--set", "valve_gain_m3_per_s_per_v=2e-5", "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("does not support a design"), "{err}");
    assert!(err.contains("coherence u→x"), "{err}");
    assert!(
        err.contains("higher excitation levels did not give a design either: at 0.5 V")
            && err.contains("at 1 V"),
        "{err}"
    );
    assert!(!err.contains("--amplitude-v 2 with"), "{err}");
    assert!(!out.exists());
}

/// Why: a drive iterated on one table and loop, replayed on another (a bare table's drive
/// with the 1story, an ATTC drive under DFCS), was taken silently; the run must say so,
/// and say nothing when it is replayed as iterated.
#[test]
fn a_drive_replayed_on_another_table_or_loop_says_so() {
    let dir = tempfile::tempdir().expect("tmp");
    let it = dir.path().join("it");
    let o = bench()
        .args([
            "iterate",
            "synthetic",
            "--controller",
            "attc",
            "--iterations",
            "1",
        ])
        .args(["--duration", "5", "--out"])
        .arg(&it)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let drive = it.join("drive.h5");
    let notes = |extra: &[&str]| -> Vec<String> {
        let o = bench()
            .args(["run", "synthetic", "--duration", "5", "--json", "--drive"])
            .arg(&drive)
            .args(extra)
            .arg("--out")
            .arg(dir.path().join("r.h5"))
            .arg("--overwrite")
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        v["record_notes"]
            .as_array()
            .expect("notes")
            .iter()
            .filter_map(|n| n.as_str().map(String::from))
            .filter(|n| n.contains("--drive"))
            .collect()
    };
    assert!(notes(&[]).is_empty(), "{:?}", notes(&[]));
    let other_table = notes(&["--specimen", "1story"]);
    assert!(
        other_table.len() == 1
            && other_table[0].contains("specimen (file: \"bare\", this run: \"1story\")"),
        "{other_table:?}"
    );
    let other_loop = notes(&["--controller", "dfcs"]);
    assert!(
        other_loop.len() == 1 && other_loop[0].contains("iterated with attc"),
        "{other_loop:?}"
    );
}
