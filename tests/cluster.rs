//! Ensembles and the cluster path without a scheduler: the tasks of an emitted manifest run
//! as a Slurm array would run them (SLURM_ARRAY_TASK_ID set), and `bench collect` must give
//! the local ensemble's summaries bit for bit, whatever the thread count.

use crate::common::{assert_refused, bench};

fn ensemble_args() -> Vec<&'static str> {
    vec![
        "ensemble",
        "synthetic",
        "--specimen",
        "1story",
        "--duration",
        "4",
        "--vary",
        "bulk_modulus_pa=±30%",
        "--vary",
        "guide_friction_coefficient=0.001:0.005",
        "--samples",
        "5",
        "--seed",
        "9",
    ]
}

fn ok(o: std::process::Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Why: a sweep past one machine is only worth having if its merged results are the local
/// results; tasks must split the manifest without overlap and resume without redoing.
#[test]
fn slurm_tasks_collect_to_the_local_ensemble_bit_for_bit() {
    let dir = tempfile::tempdir().expect("tmp");
    let (local1, local2, cluster) = (
        dir.path().join("local1"),
        dir.path().join("local2"),
        dir.path().join("cluster"),
    );
    for (out, threads) in [(&local1, "1"), (&local2, "2")] {
        ok(bench()
            .args(ensemble_args())
            .args(["--threads", threads, "--out"])
            .arg(out)
            .output()
            .expect("runs"));
    }
    ok(bench()
        .args(ensemble_args())
        .args(["--emit", "slurm"])
        .arg(&cluster)
        .output()
        .expect("runs"));
    let script = std::fs::read_to_string(cluster.join("ensemble.sbatch")).expect("script");
    assert!(script.contains("#SBATCH --array=0-4"), "{script}");
    for task in 0..5 {
        let s = ok(bench()
            .args(["task"])
            .arg(&cluster)
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .output()
            .expect("runs"));
        assert!(s.contains("1 runs made, 0 already there"), "{s}");
    }
    // A resubmitted task finds its run done.
    let s = ok(bench()
        .args(["task"])
        .arg(&cluster)
        .env("SLURM_ARRAY_TASK_ID", "2")
        .output()
        .expect("runs"));
    assert!(s.contains("0 runs made, 1 already there"), "{s}");
    ok(bench().arg("collect").arg(&cluster).output().expect("runs"));
    for f in ["summary.csv", "summary.md", "summary.json"] {
        let a = std::fs::read(local1.join(f)).expect("local");
        assert_eq!(
            a,
            std::fs::read(local2.join(f)).expect("local2"),
            "{f}: threads"
        );
        assert_eq!(
            a,
            std::fs::read(cluster.join(f)).expect("cluster"),
            "{f}: collected"
        );
    }
    let csv = std::fs::read_to_string(local1.join("summary.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 6, "{csv}");
    assert!(local1.join("j2_vs_parameters.png").is_file());
}

/// Why: a sweep emitted for a cluster must collect into the local sweep's summaries, bit
/// for bit (one identification per specimen, shared through its file).
#[test]
fn emitted_sweep_collects_to_the_local_sweep_bit_for_bit() {
    let dir = tempfile::tempdir().expect("tmp");
    let args = [
        "sweep",
        "--records",
        "synthetic",
        "--controllers",
        "attc,pid",
        "--specimens",
        "bare,1story",
        "--seeds",
        "1",
        "--duration",
        "3",
    ];
    let (local, cluster) = (dir.path().join("local"), dir.path().join("cluster"));
    ok(bench()
        .args(args)
        .arg("--out")
        .arg(&local)
        .output()
        .expect("runs"));
    ok(bench()
        .args(args)
        .args(["--emit", "slurm"])
        .arg(&cluster)
        .output()
        .expect("runs"));
    for task in 0..2 {
        ok(bench()
            .args(["task"])
            .arg(&cluster)
            .args(["--task", &task.to_string(), "--tasks", "2"])
            .output()
            .expect("runs"));
    }
    ok(bench().arg("collect").arg(&cluster).output().expect("runs"));
    for f in ["summary.csv", "summary.md"] {
        assert_eq!(
            std::fs::read(local.join(f)).expect("local"),
            std::fs::read(cluster.join(f)).expect("cluster"),
            "{f}"
        );
    }
}

/// Why: an unknown or non-numeric key, an empty range or a percentage out of (0, 100) is
/// refused up front (exit 2) naming it, before anything runs.
#[test]
fn ensemble_refuses_bad_vary_specs() {
    for (vary, needle) in [
        ("no_such_key=±10%", "no_such_key"),
        ("specimen=±10%", "specimen"),
        ("bulk_modulus_pa=±150%", "percentage"),
        ("bulk_modulus_pa=5:1", "LO < HI"),
    ] {
        let dir = tempfile::tempdir().expect("tmp");
        let o = bench()
            .args([
                "ensemble",
                "synthetic",
                "--vary",
                vary,
                "--samples",
                "2",
                "--out",
            ])
            .arg(dir.path().join("e"))
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{vary}: {err}");
        assert!(err.contains(needle), "{vary}: {err}");
        assert!(!dir.path().join("e").exists(), "{vary}: output left behind");
    }
}

/// Why: the new commands' options are range-checked up front (exit 2, naming the option)
/// and a folder that is not an emitted manifest is refused, not half-processed.
#[test]
fn iterate_task_and_collect_refuse_bad_input() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("it");
    for (args, needle) in [
        (vec!["--gain", "2"], "--gain"),
        (vec!["--level", "0"], "--level"),
        // Below the accelerometer: was a NaN correlation reported as a diverged run.
        (
            vec!["--level", "1e-300"],
            "below what the accelerometer resolves",
        ),
        (vec!["--iterations", "0"], "--iterations"),
    ] {
        let all: Vec<&str> = ["iterate", "synthetic", "--duration", "2"]
            .into_iter()
            .chain(args)
            .collect();
        assert_refused(&all, &out, needle);
    }
    for cmd in [vec!["collect"], vec!["task", "--task", "0"]] {
        let o = bench().args(&cmd).arg(dir.path()).output().expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{cmd:?}: {err}");
        assert!(err.contains("manifest.json"), "{cmd:?}: {err}");
    }
}
