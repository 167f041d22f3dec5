//! Past one machine: `--emit slurm DIR` writes a manifest of `bench run` invocations and a
//! Slurm job-array script; `bench task DIR` runs one array task's share (skipping runs
//! whose complete file exists, so a resubmitted array resumes); `bench collect DIR`
//! merges the run files into the summaries the local command writes, bit for bit.

use super::ensemble::{sample_args, title, write_outputs};
use crate::cli::args::{Cli, CollectArgs, Command, EnsembleArgs, RunArgs, TaskArgs};
use crate::cli::exit::BadInput;
use crate::lab::{
    DesignMode, EnsembleOptions, EnsembleRow, RunConfig, SweepRow, Vary, ensemble_configs, execute,
    nominal_design, prepare_specimen, write_design_file, write_run,
};
use crate::records::RecordSpec;
use clap::Parser;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One run of a manifest.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ManifestRun {
    /// 1-based position (the ensemble's sample number).
    pub sample: usize,
    /// The varied values (ensembles).
    pub values: Vec<f64>,
    /// Record, controller, specimen and seed (sweeps: the summary's labels).
    pub record: String,
    pub controller: String,
    pub specimen: String,
    pub seed: u64,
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
    pub vary: Vec<Vary>,
    pub tasks: usize,
    pub runs: Vec<ManifestRun>,
}

fn name<T: clap::ValueEnum>(v: T) -> String {
    v.to_possible_value()
        .map(|p| p.get_name().to_string())
        .unwrap_or_default()
}

/// The `bench run` command line (argv) of `a`: what a task parses back into the same run.
pub fn run_argv(a: &RunArgs) -> Vec<String> {
    let mut v: Vec<String> = vec!["bench".into(), "run".into(), a.record.clone()];
    let mut opt = |k: &str, x: String| {
        v.push(k.into());
        v.push(x);
    };
    opt("--controller", name(a.controller));
    opt("--scene", a.scene.scene.clone());
    opt("--specimen", a.scene.specimen.clone());
    for s in &a.scene.sets {
        opt("--set", s.clone());
    }
    opt("--scale", a.scale.clone());
    opt("--plant", name(a.plant));
    opt("--seed", a.seed.to_string());
    if let Some(d) = a.duration {
        opt("--duration", format!("{d}"));
    }
    opt("--start", format!("{}", a.start));
    opt("--highpass-hz", format!("{}", a.highpass_hz));
    opt("--pad", format!("{}", a.pad));
    if let Some(r) = &a.records {
        opt("--records", r.display().to_string());
    }
    for (k, x) in [
        ("--kp", a.kp),
        ("--ki", a.ki),
        ("--kd", a.kd),
        ("--crossover-hz", a.crossover_hz),
    ] {
        if let Some(x) = x {
            opt(k, format!("{x}"));
        }
    }
    if let Some(p) = &a.ident {
        opt("--ident", p.display().to_string());
    }
    opt("--compensation", a.compensation.clone());
    if let Some(p) = &a.drive {
        opt("--drive", p.display().to_string());
    }
    if let Some(p) = &a.out {
        opt("--out", p.display().to_string());
    }
    opt("--store", name(a.store));
    for (flag, on) in [
        ("--force", a.force),
        ("--no-cache", a.no_cache),
        ("--overwrite", a.overwrite),
        ("--json", a.json),
    ] {
        if on {
            v.push(flag.into());
        }
    }
    v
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
    super::make_out_dir("--emit slurm", &dir, "the manifest, scripts and logs")?;
    std::fs::create_dir_all(dir.join("logs"))
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let (cfgs, values) = ensemble_configs(base, opts, &dir)?;
    // The nominal design, identified once here and read by every task.
    let ident = match nominal_design(base, opts)? {
        Some(d) => {
            let p = dir.join("ident-nominal.h5");
            write_design_file(&p, &d)?;
            Some(p)
        }
        None => None,
    };
    let record = match &base.record {
        RecordSpec::File { path, .. } => abs(path)?.display().to_string(),
        embedded => embedded.embedded_arg().unwrap_or_default(),
    };
    let runs: Vec<ManifestRun> = cfgs
        .iter()
        .zip(&values)
        .enumerate()
        .map(|(i, (cfg, x))| ManifestRun {
            sample: i + 1,
            values: x.clone(),
            record: cfg.record_name.clone(),
            controller: cfg.controller.name().into(),
            specimen: cfg.scene.specimen.clone(),
            seed: cfg.seed,
            out: cfg.out.clone(),
            args: sample_args(&record, a, cfg, &opts.vary, x, ident.as_deref()),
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
        vary: opts.vary.clone(),
        tasks,
        runs,
    };
    write_manifest(&dir, &m, "ensemble")
}

/// Write `manifest.json` and `NAME.sbatch` (a job array over the manifest's tasks).
fn write_manifest(dir: &Path, m: &Manifest, name: &str) -> anyhow::Result<()> {
    let put = |file: &str, text: &str| {
        let p = dir.join(file);
        crate::io::write_atomic(&p, text)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))
    };
    put("manifest.json", &serde_json::to_string_pretty(m)?)?;
    let exe = std::env::current_exe()?;
    let tasks = m.tasks;
    let script = format!(
        "#!/bin/bash\n\
         # shakebench {name}: {n} runs in {tasks} array tasks. Submit: sbatch {d}/{name}.sbatch\n\
         # then merge: bench collect {d}. Without a scheduler (GNU parallel):\n\
         #   seq 0 {last} | parallel {exe} task {d} --task {{}} --tasks {tasks}\n\
         #SBATCH --job-name=shakebench-{name}\n\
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
    put(&format!("{name}.sbatch"), &script)?;
    println!(
        "wrote {} ({} runs in {tasks} tasks) and {}: submit with `sbatch {}`, then `bench collect {}`",
        dir.join("manifest.json").display(),
        m.runs.len(),
        dir.join(format!("{name}.sbatch")).display(),
        dir.join(format!("{name}.sbatch")).display(),
        dir.display()
    );
    Ok(())
}

/// `bench sweep … --emit slurm DIR`: every specimen identified once here (seed 1, as the
/// local sweep does), each run reading its specimen's identification file.
pub fn emit_sweep(dir: &Path, jobs: &[(crate::lab::SweepJob, RunArgs)]) -> anyhow::Result<()> {
    let dir = abs(dir)?;
    super::make_out_dir("--emit slurm", &dir, "the manifest, scripts and logs")?;
    std::fs::create_dir_all(dir.join("logs"))
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", dir.display()))?;
    let mut idents: std::collections::BTreeMap<usize, PathBuf> = Default::default();
    let mut runs = Vec::new();
    for (i, (j, ra)) in jobs.iter().enumerate() {
        let mut ra = ra.clone();
        if j.cfg.controller.needs_identification() {
            let p = match idents.entry(j.specimen) {
                std::collections::btree_map::Entry::Occupied(e) => e.get().clone(),
                std::collections::btree_map::Entry::Vacant(e) => {
                    let d = prepare_specimen(&j.cfg)?;
                    let p = dir.join(format!("ident-specimen{}.h5", j.specimen + 1));
                    write_design_file(&p, &d)?;
                    e.insert(p).clone()
                }
            };
            ra.ident = Some(p);
        }
        let name = j.cfg.out.file_name().map(PathBuf::from).unwrap_or_default();
        let out = dir.join(name);
        ra.out = Some(out.clone());
        if let RecordSpec::File { path, .. } = &j.cfg.record {
            ra.record = abs(path)?.display().to_string();
            ra.records = None;
        }
        runs.push(ManifestRun {
            sample: i + 1,
            values: Vec::new(),
            record: j.cfg.record_name.clone(),
            controller: j.cfg.controller.name().into(),
            specimen: j.cfg.scene.specimen.clone(),
            seed: j.cfg.seed,
            out,
            args: run_argv(&ra),
        });
    }
    let m = Manifest {
        kind: "sweep".into(),
        title: "sweep".into(),
        design: "per specimen".into(),
        vary: Vec::new(),
        tasks: runs.len().clamp(1, 16),
        runs,
    };
    write_manifest(&dir, &m, "sweep")
}

fn read_manifest(dir: &Path) -> anyhow::Result<Manifest> {
    let p = dir.join("manifest.json");
    let text =
        crate::textfile::read_text_bounded(&p, crate::textfile::MAX_CONFIG_BYTES).map_err(|e| {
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
    let mut row = SweepRow::not_run(&r.record, &r.controller, &r.specimen, r.seed);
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
    row.j2_nrmse_true_pct = m("j2_nrmse_true_pct")?;
    row.j3_peak_error_pct = m("j3_peak_error_pct")?;
    row.psd_error_db_10_50hz = m("psd_error_db_10_50hz")?;
    row.peak_stroke_m = read_attr_f64(p, "/peaks", "actuator_displacement_m")?;
    row.peak_force_n = read_attr_f64(p, "/peaks", "actuator_force_n")?;
    let fs = read_attr_f64(p, "/", "control_rate_hz")?;
    row.simulated_s = crate::io::read_vector(p, "/time_s")?.len() as f64 / fs;
    row.file = p.display().to_string();
    Ok(row)
}

/// `bench collect DIR`.
pub fn collect(a: CollectArgs) -> anyhow::Result<()> {
    let m = read_manifest(&a.dir)?;
    if m.kind == "sweep" {
        let rows = m
            .runs
            .iter()
            .map(row_from_file)
            .collect::<anyhow::Result<Vec<_>>>()?;
        let md = crate::lab::write_summaries(&a.dir, &rows)?;
        if a.json {
            println!(
                "{}",
                serde_json::json!({ "command": "collect", "dir": a.dir.display().to_string(), "runs": rows })
            );
        } else {
            print!("{md}");
            println!(
                "collected {} runs into {}/summary.{{csv,md}}",
                rows.len(),
                a.dir.display()
            );
        }
        return Ok(());
    }
    let vary = m.vary.clone();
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
