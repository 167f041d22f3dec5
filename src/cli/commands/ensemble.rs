//! `bench ensemble`: a controller on Latin-hypercube samples of the table (lab::ensemble),
//! run here on all cores, or emitted as a manifest and a Slurm job-array script.

use super::sweep::run_args;
use crate::cli::args::{DesignArg, EnsembleArgs};
use crate::cli::exit::BadInput;
use crate::io::plots::{Scatter, scatter_png};
use crate::lab::{
    DesignMode, EnsembleOptions, EnsembleRow, EnsembleSummary, RunConfig, SweepObserver, SweepRow,
    Vary, ensemble, ensemble_csv, ensemble_markdown, parse_vary, summarise,
};
use indicatif::ProgressBar;
use std::path::Path;

struct Bars {
    runs: ProgressBar,
}

impl SweepObserver for Bars {
    fn run_done(&self, _: &SweepRow) {
        self.runs.inc(1);
    }
}

/// The title of an ensemble's summary.
pub fn title(record: &str, controller: &str, specimen: &str) -> String {
    format!(
        "Ensemble: {} on {record}, {specimen} specimen",
        controller.to_uppercase()
    )
}

/// Write summary.csv, summary.md, summary.json and j2_vs_parameters.png (each through a
/// temporary file and a rename): what the local run and `bench collect` both write.
pub fn write_outputs(
    dir: &Path,
    title: &str,
    vary: &[Vary],
    design: DesignMode,
    rows: &[EnsembleRow],
) -> anyhow::Result<(EnsembleSummary, String)> {
    let s = summarise(rows);
    let put = |name: &str, text: &str| {
        let p = dir.join(name);
        crate::io::write_atomic(&p, text)
            .map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display()))
    };
    put("summary.csv", &ensemble_csv(vary, rows))?;
    let md = ensemble_markdown(title, vary, design, &s);
    put("summary.md", &md)?;
    let json = serde_json::json!({
        "title": title, "design": design, "vary": vary, "summary": s,
    });
    put("summary.json", &format!("{json}\n"))?;
    let done: Vec<&EnsembleRow> = rows
        .iter()
        .filter(|r| r.run.status == "completed")
        .collect();
    let j2: Vec<f64> = done.iter().map(|r| r.run.j2_nrmse_pct).collect();
    // x relative to the nominal value (readable ticks whatever the key's units).
    let xs: Vec<Vec<f64>> = vary
        .iter()
        .enumerate()
        .map(|(j, v)| {
            let k = if v.nominal != 0.0 {
                1.0 / v.nominal
            } else {
                1.0
            };
            done.iter().map(|r| k * r.values[j]).collect()
        })
        .collect();
    let panels: Vec<Scatter> = vary
        .iter()
        .zip(&xs)
        .map(|(v, x)| Scatter {
            title: format!("J2 against {}", v.key),
            x_label: if v.nominal != 0.0 {
                format!("{} / nominal ({:.4e})", v.key, v.nominal)
            } else {
                v.key.clone()
            },
            y_label: "J2 NRMSE (%)".into(),
            x,
            y: &j2,
        })
        .collect();
    let png = dir.join("j2_vs_parameters.png");
    scatter_png(&png, title, 3, &panels)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", png.display()))?;
    Ok((s, md))
}

/// The base configuration and the options of `bench ensemble`.
pub fn resolve(a: &EnsembleArgs) -> anyhow::Result<(RunConfig, EnsembleOptions)> {
    let ra = run_args(
        &a.record,
        a.controller,
        &a.scene.scene,
        &a.scene.specimen,
        &a.scene.sets,
        &a.run,
        a.noise_seed,
        a.out.join("unused.h5"),
    );
    let base = super::run::config(&ra)?;
    let vary = a
        .vary
        .iter()
        .map(|v| parse_vary(v, &base.scene))
        .collect::<Result<Vec<_>, _>>()?;
    let mut keys = std::collections::BTreeSet::new();
    if let Some(v) = vary.iter().find(|v| !keys.insert(v.key.clone())) {
        return Err(BadInput(format!("--vary {}: listed twice", v.key)).into());
    }
    if let Some(t) = a.threads
        && !(1..=crate::lab::max_threads()).contains(&t)
    {
        return Err(BadInput(format!(
            "--threads {t}: must be from 1 to {}",
            crate::lab::max_threads()
        ))
        .into());
    }
    let opts = EnsembleOptions {
        vary,
        samples: a.samples,
        seed: a.seed,
        design: match a.design {
            DesignArg::Nominal => DesignMode::Nominal,
            DesignArg::Each => DesignMode::Each,
        },
        threads: a.threads.unwrap_or(0),
    };
    Ok((base, opts))
}

/// What an ensemble's `--out` folder holds.
const ENSEMBLE_OUT: &str = "the ensemble's run files and summary";

/// `bench ensemble`.
pub fn command(a: EnsembleArgs) -> anyhow::Result<()> {
    super::require_out_dir("--out", &a.out, ENSEMBLE_OUT)?;
    let (mut base, opts) = resolve(&a)?;
    if let Some(e) = &a.emit {
        return super::cluster::emit_ensemble(&a, &base, &opts, e);
    }
    super::make_out_dir("--out", &a.out, ENSEMBLE_OUT)?;
    let sig = crate::cli::signals::install();
    base.interrupt = sig.clone();
    let t0 = std::time::Instant::now();
    let bars = Bars {
        runs: crate::cli::progress::bar(opts.samples as u64, "ensemble", "runs", a.json),
    };
    let (rows, threads) = ensemble(&base, &opts, &a.out, &bars)?;
    bars.runs.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    crate::cli::signals::check(&sig, "during the ensemble")?;
    let t = title(
        &base.record_name,
        base.controller.name(),
        &base.scene.specimen,
    );
    let (s, md) = write_outputs(&a.out, &t, &opts.vary, opts.design, &rows)?;
    let sim: f64 = rows.iter().map(|r| r.run.simulated_s).sum();
    if a.json {
        let v = serde_json::json!({
            "command": "ensemble", "out": a.out.display().to_string(), "threads": threads,
            "wall_time_s": wall, "simulated_s": sim, "design": opts.design, "vary": opts.vary,
            "summary": s, "samples": rows,
        });
        println!("{v}");
    } else {
        print!("{md}");
        println!(
            "{} runs, {sim:.0} s simulated in {wall:.1} s on {threads} thread(s) ({:.2} s per run); wrote {}/summary.{{csv,md,json}} and j2_vs_parameters.png",
            rows.len(),
            wall / rows.len().max(1) as f64,
            a.out.display()
        );
    }
    Ok(())
}

/// `bench run` arguments that reproduce one sample of an ensemble exactly: the base run's
/// arguments with the sample's values set, the nominal scale given, the noise seed.
pub fn sample_args(
    record: &str,
    a: &EnsembleArgs,
    cfg: &RunConfig,
    vary: &[Vary],
    values: &[f64],
    ident: Option<&Path>,
) -> Vec<String> {
    let mut sets = a.scene.sets.clone();
    for (k, x) in vary.iter().zip(values) {
        sets.push(format!("{}={x}", k.key));
    }
    let mut ra = run_args(
        record,
        a.controller,
        &a.scene.scene,
        &a.scene.specimen,
        &sets,
        &a.run,
        cfg.seed,
        cfg.out.clone(),
    );
    ra.scale = format!("{}", cfg.condition.scale);
    ra.ident = ident.map(Path::to_path_buf);
    super::cluster::run_argv(&ra)
}
