//! `bench sweep`: records × controllers × specimens × seeds on all cores (rayon).
//!
//! Each specimen is identified once (seed 1, as a lab identifies a specimen once before a
//! test series) and every model-based controller of that specimen is designed from that
//! identification. Runs are independent (own twin, own noise streams from their seed), so
//! results do not depend on the thread count or on scheduling order: rows are collected in
//! job order and every run file is bit-identical whatever `--threads` is (tested).

use super::run::{RunConfig, execute_with, write_run};
use crate::cli::args::{ControllerArg, PlantArg, RecordArgs, RunArgs, SceneArgs, SweepArgs};
use crate::cli::exit::BadInput;
use crate::lab::{DesignInputs, prepare};
use crate::plant::Fidelity;
use clap::ValueEnum;
use rayon::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One line of the summary.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    pub record: String,
    pub controller: String,
    pub specimen: String,
    pub seed: u64,
    pub status: String,
    pub scale: f64,
    pub j1_delay_ms: f64,
    pub j2_nrmse_pct: f64,
    pub j3_peak_error_pct: f64,
    pub psd_error_db_10_50hz: f64,
    pub peak_stroke_m: f64,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub file: String,
    /// Error message of a run that did not run (e.g. refused by the envelope check).
    pub error: String,
}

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
        ident: None,
        out: Some(out),
        store: r.store,
        overwrite: true,
        json: true,
        rerun: Default::default(),
    }
}

/// A record or specimen name (or path) as a safe file-name stem: the path's file stem,
/// with anything but letters, digits, `-`, `_` and `.` replaced by `_`.
pub fn file_label(name: &str) -> String {
    let stem = std::path::Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string());
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if clean.is_empty() || clean.starts_with('.') {
        format!("r{clean}")
    } else {
        clean
    }
}

pub fn controller_arg(name: &str) -> Result<ControllerArg, BadInput> {
    ControllerArg::from_str(name, true)
        .map_err(|_| BadInput(format!("controller {name}: expected attc, dfcs or pid")))
}

pub fn fidelity(p: PlantArg) -> Fidelity {
    match p {
        PlantArg::Linear => Fidelity::Linear,
        PlantArg::Nonlinear => Fidelity::Nonlinear,
    }
}

/// Write `text` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    crate::io::write_atomic(path, text)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

fn csv(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "record,controller,specimen,seed,status,scale,j1_delay_ms,j2_nrmse_pct,j3_peak_error_pct,psd_error_db_10_50hz,peak_stroke_m,simulated_s,wall_s,file,error\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6e},{:.3},{:.3},{},\"{}\"\n",
            r.record,
            r.controller,
            r.specimen,
            r.seed,
            r.status,
            r.scale,
            r.j1_delay_ms,
            r.j2_nrmse_pct,
            r.j3_peak_error_pct,
            r.psd_error_db_10_50hz,
            r.peak_stroke_m,
            r.simulated_s,
            r.wall_s,
            r.file,
            r.error.replace('"', "'")
        ));
    }
    s
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

fn markdown(rows: &[SweepRow], wall_s: f64, threads: usize) -> String {
    let mut s = String::from(
        "| record | specimen | controller | runs | scale | J1 delay, ms | J2 NRMSE, % | J3 peak error, % | PSD error 10–50 Hz, dB |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut keys: Vec<(String, String, String)> = Vec::new();
    for r in rows {
        let k = (r.record.clone(), r.specimen.clone(), r.controller.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (rec, spec, ctrl) in keys {
        let g: Vec<&SweepRow> = rows
            .iter()
            .filter(|r| {
                r.record == rec && r.specimen == spec && r.controller == ctrl && r.error.is_empty()
            })
            .collect();
        let col = |f: fn(&SweepRow) -> f64| {
            let (m, sd) = mean_sd(&g.iter().map(|r| f(r)).collect::<Vec<_>>());
            format!("{m:.2} ± {sd:.2}")
        };
        let scale = g.first().map(|r| r.scale).unwrap_or(f64::NAN);
        s.push_str(&format!(
            "| {rec} | {spec} | {ctrl} | {} | {scale:.3} | {} | {} | {} | {} |\n",
            g.len(),
            col(|r| r.j1_delay_ms),
            col(|r| r.j2_nrmse_pct),
            col(|r| r.j3_peak_error_pct),
            col(|r| r.psd_error_db_10_50hz),
        ));
    }
    let failed: Vec<&SweepRow> = rows.iter().filter(|r| !r.error.is_empty()).collect();
    if !failed.is_empty() {
        s.push_str("\nRuns that did not run:\n\n");
        for r in failed {
            s.push_str(&format!(
                "- {} {} {} seed {}: {}\n",
                r.record,
                r.controller,
                r.specimen,
                r.seed,
                r.error.lines().last().unwrap_or("")
            ));
        }
    }
    let sim: f64 = rows.iter().map(|r| r.simulated_s).sum();
    let run_wall: f64 = rows.iter().map(|r| r.wall_s).sum();
    s.push_str(&format!(
        "\n{} runs, {:.0} s simulated, in {:.1} s wall on {threads} thread(s) (sum of run times {:.1} s; {:.0}× real time overall). Mean ± sample standard deviation over seeds.\n",
        rows.len(),
        sim,
        wall_s,
        run_wall,
        sim / wall_s.max(1e-9)
    ));
    s
}

/// `bench sweep`.
pub fn command(a: SweepArgs) -> anyhow::Result<()> {
    let records = super::split_list(&a.records);
    let controllers = super::split_list(&a.controllers);
    let specimens = super::split_list(&a.specimens);
    if records.is_empty() || controllers.is_empty() || specimens.is_empty() || a.seeds == 0 {
        return Err(BadInput(
            "--records, --controllers, --specimens and --seeds must each name at least one".into(),
        )
        .into());
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max_threads = (4 * cores).max(4);
    if let Some(t) = a.threads
        && !(1..=max_threads).contains(&t)
    {
        return Err(BadInput(format!(
            "--threads {t}: must be from 1 to {max_threads} (4 × the {cores} cores here)"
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
    struct Job {
        cfg: RunConfig,
        specimen: usize,
    }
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
                    let mut cfg = RunConfig::from_args(&ra)?;
                    cfg.show_progress = false;
                    jobs.push(Job { cfg, specimen: si });
                }
            }
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()?;
    let threads = pool.current_num_threads();
    std::fs::create_dir_all(&a.out)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", a.out.display()))?;
    let sig = crate::cli::signals::install();
    for j in jobs.iter_mut() {
        j.cfg.interrupt = sig.clone();
    }
    let t0 = std::time::Instant::now();
    let need_design = jobs.iter().any(|j| j.cfg.controller.needs_identification());
    // Identification: one per specimen, in parallel.
    let pb = crate::cli::progress::bar(specimens.len() as u64, "identifying", "specimens", a.json);
    let designs: Vec<Option<DesignInputs>> = pool.install(|| {
        specimens
            .par_iter()
            .enumerate()
            .map(|(si, _)| -> anyhow::Result<Option<DesignInputs>> {
                let Some(j) = jobs.iter().find(|j| j.specimen == si) else {
                    return Ok(None);
                };
                if !need_design {
                    return Ok(None);
                }
                let d = prepare(&j.cfg.scene, fidelity(a.run.plant), 1, None)?;
                pb.inc(1);
                Ok(Some(d))
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    pb.finish_and_clear();
    let pb = crate::cli::progress::bar(jobs.len() as u64, "sweep", "runs", a.json);
    let rows: Vec<SweepRow> = pool.install(|| {
        jobs.par_iter()
            .map(|j| {
                let cfg = &j.cfg;
                let design = if cfg.controller.needs_identification() {
                    designs[j.specimen].clone()
                } else {
                    None
                };
                let mut row = SweepRow {
                    record: cfg.record_name.clone(),
                    controller: cfg.controller.name().into(),
                    specimen: cfg.scene.specimen.clone(),
                    seed: cfg.seed,
                    status: "error".into(),
                    scale: f64::NAN,
                    j1_delay_ms: f64::NAN,
                    j2_nrmse_pct: f64::NAN,
                    j3_peak_error_pct: f64::NAN,
                    psd_error_db_10_50hz: f64::NAN,
                    peak_stroke_m: f64::NAN,
                    simulated_s: 0.0,
                    wall_s: 0.0,
                    file: String::new(),
                    error: String::new(),
                };
                if crate::cli::signals::raised(&sig) {
                    row.status = "not run (interrupted)".into();
                    return row;
                }
                let res =
                    execute_with(cfg, design).and_then(|o| write_run(&cfg.out, cfg, &o).map(|_| o));
                match res {
                    Ok(o) => {
                        let m = &o.metrics.tracking;
                        row.status = o.data.status.name().into();
                        row.scale = o.reference.scale;
                        row.j1_delay_ms = m.j1_delay_ms;
                        row.j2_nrmse_pct = m.j2_nrmse_pct;
                        row.j3_peak_error_pct = m.j3_peak_error_pct;
                        row.psd_error_db_10_50hz = m.psd_error_db_10_50hz;
                        row.peak_stroke_m = o.peaks.actuator_displacement_m;
                        row.simulated_s = o.data.len() as f64 / o.reference.fs_hz;
                        row.wall_s = o.wall_time_s;
                        row.file = cfg.out.display().to_string();
                    }
                    Err(e) => row.error = format!("{e:#}"),
                }
                pb.inc(1);
                row
            })
            .collect()
    });
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    write_atomic(&a.out.join("summary.csv"), &csv(&rows))?;
    let md = markdown(&rows, wall, threads);
    write_atomic(&a.out.join("summary.md"), &md)?;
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
