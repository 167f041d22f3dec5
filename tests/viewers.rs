//! What users look at: Rerun recordings read back by the official Python SDK, run files
//! read by h5py, and the report's figures. The Python packages come from `.ci/run`
//! (`rerun-sdk[datafusion]==0.36.3`, h5py); a missing package fails the test with a hint
//! unless SHAKEBENCH_SKIP_PYTHON=1 says this machine has none on purpose.

use std::path::Path;
use std::process::Command;

use crate::common::bench;

/// Run a checker script; `None` only when the Python tools are deliberately absent.
fn python(script: &str, arg: &Path) -> Option<serde_json::Value> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(script);
    let o = Command::new("python3")
        .arg(&path)
        .arg(arg)
        .output()
        .expect("python3 starts");
    if !o.status.success() {
        let err = String::from_utf8_lossy(&o.stderr);
        if std::env::var_os("SHAKEBENCH_SKIP_PYTHON").is_some()
            && err.contains("ModuleNotFoundError")
        {
            eprintln!("skipping {script}: {err}");
            return None;
        }
        panic!(
            "{script} failed (install with: pip install \"rerun-sdk[datafusion]==0.36.3\" h5py numpy):\n{err}"
        );
    }
    Some(serde_json::from_slice(&o.stdout).expect("checker prints JSON"))
}

#[cfg(feature = "rerun")]
fn ticks(h5: &Path) -> usize {
    let f = hdf5::File::open(h5).expect("h5");
    f.dataset("/valve/command").expect("valve").size()
}

/// Why: a compare recording must hold both controllers under their own entity paths with
/// every sample, and the shared reference once, as the official SDK reads it.
#[cfg(feature = "rerun")]
#[test]
fn compare_recording_holds_both_controllers_for_the_python_sdk() {
    let dir = tempfile::tempdir().expect("tmp");
    let rrd = dir.path().join("cmp.rrd");
    let o = bench()
        .args([
            "compare",
            "synthetic",
            "--controllers",
            "pid,attc",
            "--specimen",
            "1story",
            "--duration",
            "2",
            "--pad",
            "0.5",
            "--scale",
            "1",
            "--json",
            "--rerun-save",
        ])
        .arg(&rrd)
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("compare runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let runs = v["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 2);
    assert!(runs[1]["metrics"]["j2_nrmse_pct"].as_f64().expect("j2") > 0.0);
    let h5 = Path::new(runs[0]["file"].as_str().expect("file")).to_path_buf();
    // The viewer gets every 4th tick by default (--rerun-rate-hz 1024 at 4096 Hz).
    let n = ticks(&h5).div_ceil(4);
    assert!(rrd.exists());
    let Some(r) = python("check_rrd.py", &rrd) else {
        return;
    };
    assert_eq!(r["version"], "0.36.3");
    let counts = &r["scalar_rows"];
    let mut expected = vec![("/reference/acceleration".to_string(), 1)];
    for lane in ["pid", "attc"] {
        for (p, k) in [
            ("table/acceleration", 1),
            ("table/acceleration_error", 1),
            ("actuator/displacement", 3),
            ("valve/command", 3),
            ("actuator/force", 1),
            ("actuator/pressure", 2),
            ("specimen/floor_acceleration", 1),
            ("specimen/story_drift", 1),
        ] {
            expected.push((format!("/{lane}/{p}"), k));
        }
    }
    for (e, k) in &expected {
        assert_eq!(
            counts[e].as_u64(),
            Some(n as u64),
            "{e}: {} samples in the recording, expected {n}; columns {}",
            counts[e],
            r["columns"]
        );
        assert_eq!(
            r["series"][e].as_u64(),
            Some(*k as u64),
            "{e}: series per row"
        );
    }
    let cols = r["columns"].to_string();
    for body in [
        "/attc/scene/table",
        "/attc/scene/floor_1",
        "/pid/scene/base",
    ] {
        assert!(cols.contains(body), "no {body} in {cols}");
    }
}

/// Why: `bench view` must turn an old run file into the same recording a live run gives.
#[cfg(feature = "rerun")]
#[test]
fn view_replays_a_stored_run_into_a_recording() {
    let dir = tempfile::tempdir().expect("tmp");
    let h5 = dir.path().join("r.h5");
    let o = bench()
        .args([
            "run",
            "--controller",
            "pid",
            "--specimen",
            "3story",
            "--duration",
            "2",
            "--pad",
            "0.5",
            "--json",
            "--out",
        ])
        .arg(&h5)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rrd = dir.path().join("v.rrd");
    let o = bench()
        .arg("view")
        .arg(&h5)
        .arg("--save")
        .arg(&rrd)
        .output()
        .expect("view");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let Some(r) = python("check_rrd.py", &rrd) else {
        return;
    };
    let n = ticks(&h5).div_ceil(4) as u64;
    for (e, k) in [
        ("/reference/acceleration", 1),
        ("/pid/table/acceleration", 1),
        ("/pid/specimen/floor_acceleration", 3),
        ("/pid/specimen/story_drift", 3),
    ] {
        assert_eq!(r["scalar_rows"][e].as_u64(), Some(n), "{e}");
        assert_eq!(r["series"][e].as_u64(), Some(k), "{e}: series per row");
    }
}

/// Why: run files are for other tools too; h5py must read every dataset, each with units,
/// all finite, with the documented paths.
#[test]
fn h5py_reads_every_dataset_with_units() {
    let dir = tempfile::tempdir().expect("tmp");
    let h5 = dir.path().join("r.h5");
    let o = bench()
        .args([
            "run",
            "--specimen",
            "1story",
            "--duration",
            "2",
            "--pad",
            "0.5",
            "--json",
            "--out",
        ])
        .arg(&h5)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let Some(r) = python("check_h5.py", &h5) else {
        return;
    };
    let ds = r["datasets"].as_object().expect("datasets");
    for (path, units) in shakebench::sim::COLUMNS
        .iter()
        .chain(&shakebench::sim::MATRICES)
    {
        let d = &ds[*path];
        assert_eq!(d["units"], *units, "{path}");
    }
    for (path, d) in ds {
        assert!(d["units"].is_string(), "{path} has no units");
        assert_eq!(d["finite"], true, "{path} has non-finite values");
    }
    assert_eq!(r["attrs"]["status"], "completed");
}

/// Decode a PNG; return (width, height, number of distinct grey levels seen).
fn png_stats(p: &Path) -> (u32, u32, usize) {
    let dec = png::Decoder::new(std::fs::File::open(p).expect("png"));
    let mut reader = dec.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let mut levels = std::collections::BTreeSet::new();
    for px in buf[..info.buffer_size()].chunks(3) {
        levels.insert(px.iter().map(|&c| c as u32).sum::<u32>() / 3);
    }
    (info.width, info.height, levels.len())
}

/// Why: `bench report` is how the paper's figures are made; each must exist, be a real
/// picture (many tones, not a blank canvas), and the index must list the metrics.
#[test]
fn report_writes_the_papers_figures_and_an_index() {
    let dir = tempfile::tempdir().expect("tmp");
    let o = bench()
        .args([
            "report",
            "synthetic",
            "--duration",
            "4",
            "--pad",
            "1",
            "--json",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .expect("report");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "fig4_identification.png",
        "fig5_closed_loop_tf.png",
        "fig6_synthetic.png",
        "spectra_synthetic.png",
    ] {
        let (w, h, levels) = png_stats(&dir.path().join(f));
        assert!(w >= 700 && h >= 400, "{f}: {w}×{h}");
        assert!(levels > 20, "{f} looks blank ({levels} grey levels)");
    }
    let index = std::fs::read_to_string(dir.path().join("index.md")).expect("index");
    for s in [
        "J2 NRMSE [%]",
        "fig6_synthetic.png",
        "| metric | ATTC | DFCS |",
    ] {
        assert!(index.contains(s), "index lacks {s}");
    }
}
