//! Past one machine: `--emit slurm DIR` writes a manifest of `bench run` invocations and a
//! Slurm job-array script; `bench task DIR` runs one array task's share (skipping runs
//! whose complete file exists, so a resubmitted array resumes); `bench collect DIR`
//! merges the run files into the summaries the local command writes, bit for bit.

use super::ensemble::{sample_args, title, write_outputs};
use crate::cli::args::{Cli, CollectArgs, Command, EnsembleArgs, TaskArgs};
use crate::cli::exit::BadInput;
use crate::lab::{
    DesignMode, EnsembleOptions, EnsembleRow, RunConfig, SweepRow, Vary, ensemble_configs, execute,
    prepare_with_cache, write_design_file, write_run,
};
use crate::records::RecordSpec;
use clap::Parser;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One run of a manifest.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ManifestRun {
    pub sample: usize,
    pub values: Vec<f64>,
    pub out: PathBuf,
    /// The `bench run` command line (argv) that makes it.
    pub args: Vec<String>,
}

/// What `--emit slurm` writes as `manifest.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    pub kind: String,
    pub title: String,
    pub design: String,
    pub vary: Vec<VaryOut>,
    pub tasks: usize,
    pub runs: Vec<ManifestRun>,
}

/// A varied key as the manifest stores it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct VaryOut {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
    pub nominal: f64,
}

fn abs(p: &Path) -> anyhow::Result<PathBuf> {
    if p.is_absolute() {
        Ok(p.to_path_buf())
    } else {
        Ok(std::env::current_dir()?.join(p))
    }
}

/// The error file of a run that did not run.
fn error_file(out: &Path) -> PathBuf {
    out.with_extension("error.txt")
}

/// `bench ensemble … --emit slurm DIR`.
pub fn emit_ensemble(
    a: &EnsembleArgs,
    base: &RunConfig,
    opts: &EnsembleOptions,
    emit: &[String],
) -> anyhow::Result<()> {
    let [engine, dir] = emit else {
        return Err(BadInput("--emit expects: slurm DIR".into()).into());
    };
    if engine != "slurm" {
        return Err(BadInput(format!("--emit {engine}: the engine is slurm")).into());
    }
    let dir = abs(Path::new(dir))?;
    std::fs::create_dir_all(dir.join("logs"))
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let (cfgs, values) = ensemble_configs(base, opts, &dir)?;
    // The nominal design, identified once here and read by every task.
    let ident = if opts.design == DesignMode::Nominal && base.controller.needs_identification() {
        let d = prepare_with_cache(
            &base.scene,
            base.fidelity,
            base.seed,
            base.ident.as_deref(),
            base.ident_cache.as_deref(),
            base.compensation,
        )?;
        let p = dir.join("ident-nominal.h5");
        write_design_file(&p, &d)?;
        Some(p)
    } else {
        None
    };
    let record = match &base.record {
        RecordSpec::Synthetic(s) => format!("synthetic:{s}"),
        RecordSpec::File { path, .. } => abs(path)?.display().to_string(),
    };
    let runs: Vec<ManifestRun> = cfgs
        .iter()
        .zip(&values)
        .enumerate()
        .map(|(i, (cfg, x))| ManifestRun {
            sample: i + 1,
            values: x.clone(),
            out: cfg.out.clone(),
            args: sample_args(&record, a, &a.run, cfg, &opts.vary, x, ident.as_deref()),
        })
        .collect();
    let tasks = runs.len().clamp(1, 16);
    let m = Manifest {
        kind: "ensemble".into(),
        title: title(
            &base.record_name,
            base.controller.name(),
            &base.scene.specimen,
        ),
        design: match opts.design {
            DesignMode::Nominal => "nominal".into(),
            DesignMode::Each => "each".into(),
        },
        vary: opts
            .vary
            .iter()
            .map(|v| VaryOut {
                key: v.key.clone(),
                lo: v.lo,
                hi: v.hi,
                nominal: v.nominal,
            })
            .collect(),
        tasks,
        runs,
    };
    let put = |name: &str, text: &str| {
        let p = dir.join(name);
        crate::io::write_atomic(&p, text)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))
    };
    put("manifest.json", &serde_json::to_string_pretty(&m)?)?;
    let exe = std::env::current_exe()?;
    let script = format!(
        "#!/bin/bash\n\
         # shakebench ensemble: {n} runs in {tasks} array tasks. Submit: sbatch {d}/ensemble.sbatch\n\
         # then merge: bench collect {d}. Without a scheduler (GNU parallel):\n\
         #   seq 0 {last} | parallel {exe} task {d} --task {{}} --tasks {tasks}\n\
         #SBATCH --job-name=shakebench-ensemble\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={d}/logs/task-%a.out\n\
         set -euo pipefail\n\
         exec {exe} task {d} --task \"$SLURM_ARRAY_TASK_ID\" --tasks {tasks}\n",
        n = m.runs.len(),
        last = tasks - 1,
        d = dir.display(),
        exe = exe.display(),
    );
    put("ensemble.sbatch", &script)?;
    println!(
        "wrote {} ({} runs in {tasks} tasks) and {}: submit with `sbatch {}`, then `bench collect {}`",
        dir.join("manifest.json").display(),
        m.runs.len(),
        dir.join("ensemble.sbatch").display(),
        dir.join("ensemble.sbatch").display(),
        dir.display()
    );
    Ok(())
}

fn read_manifest(dir: &Path) -> anyhow::Result<Manifest> {
    let p = dir.join("manifest.json");
    let text = std::fs::read_to_string(&p).map_err(|e| {
        BadInput(format!(
            "{}: {e} (write it with --emit slurm DIR)",
            p.display()
        ))
    })?;
    Ok(serde_json::from_str(&text)
        .map_err(|e| BadInput(format!("{}: not a shakebench manifest: {e}", p.display())))?)
}

/// `bench task DIR [--task I --tasks N]`: the runs i with i mod N = I.
pub fn task(a: TaskArgs) -> anyhow::Result<()> {
    let m = read_manifest(&a.dir)?;
    let tasks = a.tasks.unwrap_or(m.tasks).max(1);
    let id = match a.task {
        Some(t) => t,
        None => std::env::var("SLURM_ARRAY_TASK_ID")
            .ok()
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| {
                BadInput("give --task I, or run under a Slurm array (SLURM_ARRAY_TASK_ID)".into())
            })?,
    };
    if id >= tasks {
        return Err(BadInput(format!("--task {id}: must be below --tasks {tasks}")).into());
    }
    let (mut ran, mut skipped) = (0, 0);
    for (i, r) in m.runs.iter().enumerate() {
        if i % tasks != id {
            continue;
        }
        if r.out.is_file() || error_file(&r.out).is_file() {
            skipped += 1;
            continue;
        }
        let cli = Cli::try_parse_from(&r.args)
            .map_err(|e| anyhow::anyhow!("manifest run {}: {e}", r.sample))?;
        let Command::Run(ra) = cli.command else {
            anyhow::bail!("manifest run {}: not a `bench run`", r.sample);
        };
        let res = super::run::config(&ra).and_then(|cfg| {
            let o = execute(&cfg)?;
            write_run(&cfg.out, &cfg, &o)?;
            Ok(())
        });
        if let Err(e) = res {
            let msg = match e.downcast_ref::<crate::lab::LabError>() {
                Some(l) => l.full_message(),
                None => format!("{e:#}"),
            };
            crate::io::write_atomic(&error_file(&r.out), &msg)
                .map_err(|e| anyhow::anyhow!("writing the error of run {}: {e}", r.sample))?;
        }
        ran += 1;
        println!("task {id}/{tasks}: run {} done", r.sample);
    }
    println!("task {id}/{tasks}: {ran} runs made, {skipped} already there");
    Ok(())
}

/// A sample's row from its run file (or its error file).
fn row_from_file(r: &ManifestRun) -> anyhow::Result<SweepRow> {
    use crate::io::{read_attr_f64, read_attr_string};
    let mut row = SweepRow {
        record: String::new(),
        controller: String::new(),
        specimen: String::new(),
        seed: 0,
        status: "error".into(),
        scale: f64::NAN,
        j1_delay_ms: f64::NAN,
        j2_nrmse_pct: f64::NAN,
        j3_peak_error_pct: f64::NAN,
        psd_error_db_10_50hz: f64::NAN,
        peak_stroke_m: f64::NAN,
        peak_force_n: f64::NAN,
        simulated_s: 0.0,
        wall_s: 0.0,
        file: String::new(),
        error: String::new(),
    };
    if !r.out.is_file() {
        match std::fs::read_to_string(error_file(&r.out)) {
            Ok(e) => row.error = e,
            Err(_) => anyhow::bail!(
                "run {} has neither {} nor an error file: its task has not run (resubmit; finished runs are skipped)",
                r.sample,
                r.out.display()
            ),
        }
        return Ok(row);
    }
    let p = &r.out;
    let m = |k: &str| read_attr_f64(p, "/metrics", k);
    row.status = read_attr_string(p, "/", "status")?;
    row.scale = read_attr_f64(p, "/", "scale")?;
    row.j1_delay_ms = m("j1_delay_ms")?;
    row.j2_nrmse_pct = m("j2_nrmse_pct")?;
    row.j3_peak_error_pct = m("j3_peak_error_pct")?;
    row.psd_error_db_10_50hz = m("psd_error_db_10_50hz")?;
    row.peak_stroke_m = read_attr_f64(p, "/peaks", "actuator_displacement_m")?;
    row.peak_force_n = read_attr_f64(p, "/peaks", "actuator_force_n")?;
    row.file = p.display().to_string();
    Ok(row)
}

/// `bench collect DIR`.
pub fn collect(a: CollectArgs) -> anyhow::Result<()> {
    let m = read_manifest(&a.dir)?;
    let vary: Vec<Vary> = m
        .vary
        .iter()
        .map(|v| Vary {
            key: v.key.clone(),
            lo: v.lo,
            hi: v.hi,
            nominal: v.nominal,
        })
        .collect();
    let design = if m.design == "each" {
        DesignMode::Each
    } else {
        DesignMode::Nominal
    };
    let rows = m
        .runs
        .iter()
        .map(|r| {
            Ok(EnsembleRow {
                sample: r.sample,
                values: r.values.clone(),
                run: row_from_file(r)?,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (s, md) = write_outputs(&a.dir, &m.title, &vary, design, &rows)?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({ "command": "collect", "dir": a.dir.display().to_string(), "summary": s })
        );
    } else {
        print!("{md}");
        println!(
            "collected {} runs into {}/summary.{{csv,md,json}}",
            rows.len(),
            a.dir.display()
        );
    }
    Ok(())
}
