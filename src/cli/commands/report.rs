//! `bench report [RECORD...] --out DIR`: the paper's figures from the bench's own data,
//! with an index page.
//!
//! - `fig4_identification.png`: identified open-loop FRFs, measured (H1) and fitted.
//! - `fig5_closed_loop_tf.png`: closed-loop TFs, ATTC vs DFCS (periodic white reference).
//! - `fig6_<record>.png`: wide and narrow time windows and the acceleration PSD, reference
//!   vs ATTC vs DFCS.
//! - `spectra_<record>.png`: 5 %-damped pseudo-acceleration response spectra.
//! - `index.md`: what was run, the metrics side by side, and the figures.

use super::figures::{fig4, fig5};
use super::paper_figures::{fig6, spectra};
use super::run::fidelity;
use super::sweep::{controller_arg, run_args};
use crate::cli::args::ReportArgs;
use crate::cli::progress::spinner;
use crate::lab::{
    ANALYSIS_LOWPASS_HZ, CompareColumn, ControllerChoice, RunConfig, TfOptions, closed_loop_tf,
    execute_with, interrupted, table_rows, worst_deviation, write_run,
};
use std::path::Path;

/// `bench report`.
pub fn command(a: ReportArgs) -> anyhow::Result<()> {
    let sets = super::parse_sets(&a.sets)?;
    let (p, _) = crate::scene::load_scene(&a.scene, &a.specimen, &sets)?;
    let fid = fidelity(a.run.plant);
    let sig = crate::cli::signals::install();
    super::make_out_dir("--out", &a.out, "the report's figures and tables")?;
    // Resolve every run first, so a bad record name fails before the long work.
    let mut cfgs: Vec<(String, Vec<RunConfig>)> = Vec::new();
    let tf_opts = TfOptions {
        seed: a.seed,
        ..Default::default()
    };
    for rec in &a.records {
        let mut v = Vec::new();
        for c in ["attc", "dfcs"] {
            let file = a.out.join(format!(
                "{}_{c}_{}.h5",
                crate::lab::file_label(rec),
                crate::lab::file_label(&p.specimen)
            ));
            let ra = run_args(
                rec,
                controller_arg(c)?,
                &a.scene,
                &a.specimen,
                &a.sets,
                &a.run,
                a.seed,
                file,
            );
            v.push(super::run::config(&ra)?);
        }
        cfgs.push((rec.clone(), v));
    }
    let sp = spinner(
        &format!("identifying {} (64 s multisine) and fitting", p.specimen),
        a.json,
    );
    let compensation =
        crate::lab::Compensation::parse(&a.run.compensation).map_err(crate::cli::exit::BadInput)?;
    let design = crate::lab::prepare_with_cache(
        &p,
        fid,
        1,
        None,
        super::run::cache_dir(a.run.no_cache).as_deref(),
        compensation,
    );
    sp.finish_and_clear();
    let design = design?;
    let mut files = Vec::new();
    let f4 = a.out.join("fig4_identification.png");
    fig4(
        &f4,
        &format!(
            "Fig 4 — identified open-loop FRFs, {} specimen, {} plant",
            p.specimen,
            fid.name()
        ),
        &design.frf,
        &design.h_xu,
        &design.h_au,
    )?;
    files.push(f4.clone());
    let sp = spinner("measuring closed-loop TFs (ATTC, DFCS)", a.json);
    let mut tfs = Vec::new();
    for c in ["attc", "dfcs"] {
        let choice = ControllerChoice::from_name(c, p.dt())?;
        tfs.push(closed_loop_tf(
            &p,
            fid,
            &choice,
            &tf_opts,
            None,
            compensation,
        )?);
    }
    sp.finish_and_clear();
    let f5 = a.out.join("fig5_closed_loop_tf.png");
    fig5(
        &f5,
        &format!(
            "Fig 5 — closed-loop transfer functions, {} specimen",
            p.specimen
        ),
        &tfs.iter()
            .map(|r| {
                (
                    r.controller.clone(),
                    r.frequency_hz.clone(),
                    r.acceleration.clone(),
                    r.displacement.clone(),
                    r.coherence_displacement.clone(),
                )
            })
            .collect::<Vec<_>>(),
    )?;
    files.push(f5.clone());
    let mut md = format!(
        "# shakebench report\n\nScene `{}`, specimen `{}`, {} plant, seed {}. Controllers designed from one identification of the twin (64 s multisine, fits: u→a {}/{} delay {:.2} ms, u→x {}/{} delay {:.2} ms). Metrics use the measured table acceleration through a {ANALYSIS_LOWPASS_HZ:.0} Hz zero-phase low-pass.\n\n",
        p.scene,
        p.specimen,
        fid.name(),
        a.seed,
        design.h_au.orders().0,
        design.h_au.orders().1,
        1e3 * design.h_au.delay_s,
        design.h_xu.orders().0,
        design.h_xu.orders().1,
        1e3 * design.h_xu.delay_s,
    );
    md.push_str("## Fig 4: identified open-loop FRFs\n\n![Fig 4](fig4_identification.png)\n\n");
    md.push_str("## Fig 5: closed-loop transfer functions\n\n");
    for t in &tfs {
        let (db, deg) = worst_deviation(t, 0.5, 50.0);
        md.push_str(&format!(
            "- {}: acceleration TF within ±{db:.2} dB and ±{deg:.1}° from 0.5 to 50 Hz\n",
            t.controller.to_uppercase()
        ));
    }
    md.push_str("\n![Fig 5](fig5_closed_loop_tf.png)\n\n");
    let mut json_runs = Vec::new();
    for (rec, v) in &cfgs {
        let mut runs = Vec::new();
        let mut cols = Vec::new();
        for cfg in v {
            let mut cfg = cfg.clone();
            cfg.interrupt = sig.clone();
            let cfg = &cfg;
            interrupted(cfg, "between the report's runs")?;
            let o = execute_with(cfg, Some(design.clone()))?;
            interrupted(cfg, "during a report run")?;
            write_run(&cfg.out, cfg, &o)?;
            cols.push(CompareColumn::new(
                cfg.controller.name().to_string(),
                cfg,
                &o,
            ));
            runs.push((cfg.controller.name().to_string(), o));
        }
        let name = v
            .first()
            .map(|c| c.record_name.clone())
            .unwrap_or_else(|| rec.clone());
        let label = crate::lab::file_label(rec);
        let f6 = a.out.join(format!("fig6_{label}.png"));
        fig6(&f6, &name, &runs)?;
        let rs = a.out.join(format!("spectra_{label}.png"));
        spectra(&rs, &name, &runs)?;
        files.push(f6);
        files.push(rs);
        md.push_str(&format!(
            "## {name}\n\n| metric | ATTC | DFCS |\n|---|---|---|\n"
        ));
        for (label, vals) in table_rows(&cols) {
            md.push_str(&format!("| {label} | {} |\n", vals.join(" | ")));
        }
        md.push_str(&format!(
            "\nRun files: {}.\n\n![Fig 6 {rec}](fig6_{rec}.png)\n\n![Response spectra {rec}](spectra_{rec}.png)\n\n",
            cols.iter()
                .map(|c| format!("`{}`", Path::new(&c.file).file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        json_runs.extend(cols);
    }
    let index = a.out.join("index.md");
    crate::io::write_atomic(&index, &md)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", index.display()))?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "index": index.display().to_string(),
                "figures": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
                "runs": json_runs,
            })
        );
    } else {
        for f in &files {
            println!("wrote {}", f.display());
        }
        println!("wrote {}", index.display());
    }
    Ok(())
}
