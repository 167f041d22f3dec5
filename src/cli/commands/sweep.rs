//! `bench sweep`: records × controllers × specimens × seeds, resolved here into run
//! configurations and run by the experiment layer (`lab::sweep`) on all cores.

use crate::cli::args::{ControllerArg, RecordArgs, RunArgs, SceneArgs, SweepArgs};
use crate::cli::exit::BadInput;
use crate::lab::{SweepJob, SweepObserver, SweepRow, file_label, max_threads, sweep};
use clap::ValueEnum;
use indicatif::ProgressBar;
use std::path::PathBuf;

/// A `RunArgs` for one job, so a sweep's runs are validated exactly as `bench run`'s.
#[allow(clippy::too_many_arguments)]
pub fn run_args(
    record: &str,
    controller: ControllerArg,
    scene: &str,
    specimen: &str,
    sets: &[String],
    r: &RecordArgs,
    seed: u64,
    out: PathBuf,
) -> RunArgs {
    RunArgs {
        record: record.to_string(),
        controller,
        scene: SceneArgs {
            scene: scene.to_string(),
            specimen: specimen.to_string(),
            sets: sets.to_vec(),
        },
        scale: r.scale.clone(),
        force: false,
        plant: r.plant,
        seed,
        duration: r.duration,
        start: r.start,
        highpass_hz: 0.1,
        pad: r.pad,
        records: r.record_dir.clone(),
        kp: None,
        ki: None,
        kd: None,
        crossover_hz: None,
        ident: None,
        compensation: r.compensation.clone(),
        drive: None,
        out: Some(out),
        store: r.store,
        no_cache: r.no_cache,
        overwrite: true,
        json: true,
        rerun: Default::default(),
    }
}

/// A controller name as `--controller` takes it.
pub fn controller_arg(name: &str) -> Result<ControllerArg, BadInput> {
    ControllerArg::from_str(name, true)
        .map_err(|_| BadInput(format!("controller {name}: expected attc, dfcs or pid")))
}

/// The sweep's two progress bars.
struct Bars {
    identify: ProgressBar,
    runs: ProgressBar,
}

impl SweepObserver for Bars {
    fn identified(&self) {
        self.identify.inc(1);
    }
    fn run_done(&self, _: &SweepRow) {
        self.runs.inc(1);
    }
}

/// What a sweep's `--out` folder holds.
const SWEEP_OUT: &str = "the sweep's run files and summary";

/// Most runs one sweep may hold (as an ensemble's `--samples`): `--seeds 100000000` built
/// its run list until memory ran out.
pub const MAX_SWEEP_RUNS: u128 = 100_000;

/// `bench sweep`.
pub fn command(a: SweepArgs) -> anyhow::Result<()> {
    super::require_out_dir("--out", &a.out, SWEEP_OUT)?;
    let mut records = super::split_list(&a.records);
    if records.len() == 1 && records[0].eq_ignore_ascii_case("all") {
        let files = crate::records::all_records(a.run.record_dir.as_deref())
            .map_err(|e| BadInput(e.to_string()))?;
        if files.is_empty() {
            let looked = crate::records::search_path(a.run.record_dir.as_deref())
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(", ");
            return Err(BadInput(format!(
                "--records all: no record file (.AT2, .txt, .dat, .csv) in any of {looked}"
            ))
            .into());
        }
        records = files.iter().map(|p| p.display().to_string()).collect();
    }
    let controllers = super::split_list(&a.controllers);
    let specimens = super::split_list(&a.specimens);
    let runs = (records.len() * controllers.len() * specimens.len()) as u128 * u128::from(a.seeds);
    if runs > MAX_SWEEP_RUNS {
        return Err(BadInput(format!(
            "--seeds {}: {runs} runs ({} records × {} controllers × {} specimens × {} seeds), more than the {MAX_SWEEP_RUNS} a sweep may hold",
            a.seeds,
            records.len(),
            controllers.len(),
            specimens.len(),
            a.seeds
        ))
        .into());
    }
    if records.is_empty() || controllers.is_empty() || specimens.is_empty() || a.seeds == 0 {
        return Err(BadInput(
            "--records, --controllers, --specimens and --seeds must each name at least one".into(),
        )
        .into());
    }
    let max = max_threads();
    if let Some(t) = a.threads
        && !(1..=max).contains(&t)
    {
        return Err(BadInput(format!(
            "--threads {t}: must be from 1 to {max} (4 × the cores here)"
        ))
        .into());
    }
    for (what, list) in [
        ("--records", &records),
        ("--controllers", &controllers),
        ("--specimens", &specimens),
    ] {
        let mut seen = std::collections::BTreeSet::new();
        if let Some(d) = list.iter().find(|x| !seen.insert(x.as_str())) {
            return Err(BadInput(format!("{what}: {d} is listed twice")).into());
        }
    }
    let mut names = std::collections::BTreeSet::new();
    for r in &records {
        if !names.insert(file_label(r)) {
            return Err(BadInput(format!(
                "--records: two records give the run-file name {}",
                file_label(r)
            ))
            .into());
        }
    }
    let run = a.run.clone();
    // Resolve every job up front: a typo fails before any work is done.
    let mut jobs = Vec::new();
    for rec in &records {
        for (si, spec) in specimens.iter().enumerate() {
            for ctrl in &controllers {
                let c = controller_arg(ctrl)?;
                for seed in 1..=a.seeds {
                    // Names from paths are reduced to a safe file stem: every run file
                    // stays under --out.
                    let file = a.out.join(format!(
                        "{}_{ctrl}_{}_s{seed}.h5",
                        file_label(rec),
                        file_label(spec)
                    ));
                    let ra = run_args(rec, c, &a.scene, spec, &a.sets, &run, seed, file);
                    let cfg = super::run::config(&ra)?;
                    jobs.push((SweepJob { cfg, specimen: si }, ra));
                }
            }
        }
    }
    if let Some(e) = &a.emit {
        let [engine, dir] = e.as_slice() else {
            return Err(BadInput("--emit expects: slurm DIR".into()).into());
        };
        if engine != "slurm" {
            return Err(BadInput(format!("--emit {engine}: the engine is slurm")).into());
        }
        return super::cluster::emit_sweep(std::path::Path::new(dir), &jobs);
    }
    let mut jobs: Vec<SweepJob> = jobs.into_iter().map(|(j, _)| j).collect();
    super::make_out_dir("--out", &a.out, SWEEP_OUT)?;
    let sig = crate::cli::signals::install();
    for j in jobs.iter_mut() {
        j.cfg.interrupt = sig.clone();
    }
    let t0 = std::time::Instant::now();
    let bars = Bars {
        identify: crate::cli::progress::bar(
            specimens.len() as u64,
            "identifying",
            "specimens",
            a.json,
        ),
        runs: crate::cli::progress::bar(jobs.len() as u64, "sweep", "runs", a.json),
    };
    let (rows, threads) = sweep(&jobs, a.threads.unwrap_or(0), &bars)?;
    bars.identify.finish_and_clear();
    bars.runs.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    let md = crate::lab::write_summaries(&a.out, &rows)?;
    if a.json {
        let v = serde_json::json!({
            "threads": threads,
            "wall_time_s": wall,
            "runs": rows,
            "out": a.out.display().to_string(),
        });
        println!("{v}");
    } else {
        print!("{md}");
        let sim: f64 = rows.iter().map(|r| r.simulated_s).sum();
        let run_wall: f64 = rows.iter().map(|r| r.wall_s).sum();
        println!(
            "{} runs in {wall:.1} s wall on {threads} thread(s) (sum of run times {run_wall:.1} s; {:.0}× real time overall)",
            rows.len(),
            sim / wall.max(1e-9)
        );
        println!(
            "wrote {} run files, {} and {}",
            rows.iter().filter(|r| r.error.is_empty()).count(),
            a.out.join("summary.csv").display(),
            a.out.join("summary.md").display()
        );
    }
    crate::cli::signals::check(&sig, "during the sweep (summary.md lists what ran)")?;
    let failed = rows.iter().filter(|r| !r.error.is_empty()).count();
    if failed > 0 {
        anyhow::bail!(
            "{failed} of {} runs did not run (see summary.md)",
            rows.len()
        );
    }
    Ok(())
}
