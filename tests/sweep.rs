//! `bench sweep`: parallel runs, summaries, and results independent of the thread count.

use crate::common::bench;

fn sweep(dir: &std::path::Path, threads: &str) -> std::process::Output {
    bench()
        .args([
            "sweep",
            "--records",
            "synthetic,synthetic:7",
            "--controllers",
            "pid,attc",
            "--specimens",
            "bare,1story",
            "--seeds",
            "2",
            "--duration",
            "3",
            "--pad",
            "1",
            "--threads",
            threads,
            "--out",
        ])
        .arg(dir)
        .output()
        .expect("sweep runs")
}

/// Why: a sweep's numbers must not depend on how many threads ran it (issue 5 §5): every
/// dataset of every run file is bit-identical between 1 and 2 threads, and the summary
/// lists every run.
#[test]
fn sweep_results_are_bit_identical_across_thread_counts() {
    let root = tempfile::tempdir().expect("tmp");
    let (d1, d2) = (root.path().join("t1"), root.path().join("t2"));
    let o1 = sweep(&d1, "1");
    assert!(
        o1.status.success(),
        "{}",
        String::from_utf8_lossy(&o1.stderr)
    );
    let o2 = sweep(&d2, "2");
    assert!(
        o2.status.success(),
        "{}",
        String::from_utf8_lossy(&o2.stderr)
    );
    let csv = std::fs::read_to_string(d2.join("summary.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 1 + 2 * 2 * 2 * 2, "{csv}");
    let md = std::fs::read_to_string(d2.join("summary.md")).expect("md");
    assert!(md.contains("| synthetic | 1story | attc | 2 |"), "{md}");
    let mut files = 0;
    for entry in std::fs::read_dir(&d1).expect("dir") {
        let p = entry.expect("entry").path();
        if p.extension().is_none_or(|e| e != "h5") {
            continue;
        }
        files += 1;
        let a = hdf5::File::open(&p).expect("h5 a");
        let b = hdf5::File::open(d2.join(p.file_name().expect("name"))).expect("h5 b");
        for (ds, _) in shakebench::sim::COLUMNS
            .iter()
            .chain(&shakebench::sim::MATRICES)
        {
            let x: Vec<f64> = a.dataset(ds).and_then(|d| d.read_raw()).expect(ds);
            let y: Vec<f64> = b.dataset(ds).and_then(|d| d.read_raw()).expect(ds);
            assert_eq!(x.len(), y.len(), "{ds}");
            assert!(
                x.iter().zip(&y).all(|(u, v)| u.to_bits() == v.to_bits()),
                "{} {ds} differs between 1 and 2 threads",
                p.display()
            );
        }
    }
    assert_eq!(files, 16);
}

/// Why: a sweep with an unknown name must fail before doing any work, with exit code 2.
#[test]
fn sweep_rejects_unknown_names_up_front() {
    let root = tempfile::tempdir().expect("tmp");
    let o = bench()
        .args(["sweep", "--controllers", "attc,fuzzy", "--out"])
        .arg(root.path())
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("fuzzy"));
    assert!(!root.path().join("summary.csv").exists());
}

/// Why: a lab sweeps its own folder of records without listing them: `--records all`
/// runs every record file of the given folder (and nothing from the folders after it),
/// and a mistyped or empty folder is refused (exit 2) instead of falling through to other
/// records; a file that cannot be read is a run that did not run, shown without figures.
#[test]
fn records_all_sweeps_every_file_of_the_given_folder() {
    let root = tempfile::tempdir().expect("tmp");
    let recs = root.path().join("recs");
    std::fs::create_dir(&recs).expect("dir");
    for (name, f) in [("north.txt", 1.3), ("east.dat", 2.1)] {
        let text: String = (0..300)
            .map(|i| {
                let t = i as f64 * 0.01;
                format!(
                    "{t} {}\n",
                    0.02 * (2.0 * std::f64::consts::PI * f * t).sin()
                )
            })
            .collect();
        std::fs::write(recs.join(name), text).expect("record");
    }
    std::fs::write(recs.join("notes.md"), "not a record").expect("notes");
    let out = root.path().join("sw");
    let run = |dir: &std::path::Path| {
        bench()
            .args(["sweep", "--records", "all", "--record-dir"])
            .arg(dir)
            .args([
                "--controllers",
                "pid",
                "--specimens",
                "bare",
                "--seeds",
                "1",
            ])
            .args(["--scale", "1", "--pad", "1", "--out"])
            .arg(&out)
            .output()
            .expect("runs")
    };
    let o = run(&recs);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("summary.csv")).expect("summary");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert!(rows.iter().any(|r| r.starts_with("east,")), "{csv}");
    assert!(rows.iter().any(|r| r.starts_with("north,")), "{csv}");
    let o = run(&root.path().join("recz"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("recz"));
    // A folder that exists but holds no record is refused too: the search path's other
    // folders (the shared records) are not swept in its place.
    let empty = root.path().join("empty");
    std::fs::create_dir(&empty).expect("dir");
    std::fs::write(empty.join("notes.md"), "not a record").expect("notes");
    let o = run(&empty);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("empty") && err.contains("no record file"),
        "{err}"
    );
    // A record that cannot be read is listed as not run, its row without figures.
    std::fs::write(recs.join("broken.txt"), "0.0 0.1\n0.01 oops\n").expect("broken");
    let o = run(&recs);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let md = std::fs::read_to_string(out.join("summary.md")).expect("summary");
    let row = md
        .lines()
        .find(|l| l.starts_with("| broken |"))
        .unwrap_or_else(|| panic!("{md}"));
    assert_eq!(
        row, "| broken | bare | pid | 0 | — | — | — | — | — | — |",
        "{md}"
    );
    assert!(md.contains("- broken pid bare seed 1: "), "{md}");
}
