//! `bench compare`: one record through several controllers on one specimen
//! (`--controllers attc,dfcs --specimen S`, lanes named by controller), or one controller
//! across specimens (`--controller attc --specimens bare,1story,3story`, lanes named by
//! specimen), streamed live into one recording with the reference shared, one HDF5 file
//! per run, and a side-by-side metrics table.

use super::live::{LaneSpec, Live, target};
use super::run::{RunConfig, RunOutcome, execute_observed, write_run};
use super::sweep::{controller_arg, fidelity, run_args};
use crate::cli::args::CompareArgs;
use crate::cli::exit::BadInput;
use crate::lab::prepare;
use serde::Serialize;

/// One column of the comparison.
#[derive(Clone, Debug, Serialize)]
pub struct CompareColumn {
    pub lane: String,
    pub controller: String,
    pub specimen: String,
    pub file: String,
    pub status: String,
    pub scale: f64,
    pub metrics: super::run::RunMetrics,
    pub peak_stroke_m: f64,
    pub peak_force_n: f64,
    pub peak_command_v: f64,
}

impl CompareColumn {
    /// The column of a finished run `o` of `cfg`, under the lane name `lane`.
    pub fn new(lane: String, cfg: &RunConfig, o: &RunOutcome) -> Self {
        Self {
            lane,
            controller: cfg.controller.name().into(),
            specimen: cfg.scene.specimen.clone(),
            file: cfg.out.display().to_string(),
            status: o.data.status.name().into(),
            scale: o.reference.scale,
            metrics: o.metrics.clone(),
            peak_stroke_m: o.peaks.actuator_displacement_m,
            peak_force_n: o.peaks.actuator_force_n,
            peak_command_v: o.peaks.valve_command_v,
        }
    }
}

/// The rows of the side-by-side table: label and one value per column.
pub fn table_rows(cols: &[CompareColumn]) -> Vec<(String, Vec<String>)> {
    let f = |label: &str, g: &dyn Fn(&CompareColumn) -> String| {
        (label.to_string(), cols.iter().map(g).collect::<Vec<_>>())
    };
    vec![
        f("specimen", &|c| c.specimen.clone()),
        f("controller", &|c| c.controller.clone()),
        f("status", &|c| c.status.clone()),
        f("scale", &|c| format!("{:.3}", c.scale)),
        f("J1 delay [ms]", &|c| {
            format!("{:.2}", c.metrics.tracking.j1_delay_ms)
        }),
        f("J2 NRMSE [%]", &|c| {
            format!("{:.2}", c.metrics.tracking.j2_nrmse_pct)
        }),
        f("J3 peak error [%]", &|c| {
            format!("{:.2}", c.metrics.tracking.j3_peak_error_pct)
        }),
        f("PGA error [%]", &|c| {
            format!("{:+.2}", c.metrics.tracking.pga_error_pct)
        }),
        f("PSD error 1–10 Hz [dB]", &|c| {
            format!("{:.2}", c.metrics.tracking.psd_error_db_1_10hz)
        }),
        f("PSD error 10–50 Hz [dB]", &|c| {
            format!("{:.2}", c.metrics.tracking.psd_error_db_10_50hz)
        }),
        f("RS ratio 1.3–33 Hz", &|c| {
            format!(
                "{:.2}–{:.2}",
                c.metrics.tracking.rs_ratio_min, c.metrics.tracking.rs_ratio_max
            )
        }),
        f("peak stroke [mm]", &|c| {
            format!("{:.2}", 1e3 * c.peak_stroke_m)
        }),
        f("peak force [kN]", &|c| {
            format!("{:.2}", c.peak_force_n / 1e3)
        }),
        f("peak command [V]", &|c| format!("{:.2}", c.peak_command_v)),
    ]
}

/// Print a Markdown table with one column per run.
pub fn print_table(lanes: &[String], rows: &[(String, Vec<String>)]) {
    println!("| metric | {} |", lanes.join(" | "));
    println!("|---|{}", "---|".repeat(lanes.len()));
    for (label, vals) in rows {
        println!("| {label} | {} |", vals.join(" | "));
    }
}

/// `bench compare`.
pub fn command(a: CompareArgs) -> anyhow::Result<()> {
    // (lane, controller, specimen)
    let runs: Vec<(String, String, String)> = match (&a.controller, &a.specimens) {
        (Some(c), Some(s)) => super::split_list(s)
            .into_iter()
            .map(|sp| (sp.clone(), c.clone(), sp))
            .collect(),
        (None, None) => super::split_list(&a.controllers)
            .into_iter()
            .map(|c| (c.clone(), c, a.scene.specimen.clone()))
            .collect(),
        _ => {
            return Err(BadInput(
                "use --controllers A,B (one --specimen) or --controller C with --specimens S1,S2"
                    .into(),
            )
            .into());
        }
    };
    if runs.is_empty() {
        return Err(BadInput("nothing to compare".into()).into());
    }
    let mut seen = Vec::new();
    for (lane, _, _) in &runs {
        if seen.contains(lane) {
            return Err(BadInput(format!("{lane} is listed twice")).into());
        }
        seen.push(lane.clone());
    }
    let mut cfgs = Vec::new();
    for (lane, c, spec) in &runs {
        let file = a.out.join(format!("{}_{c}_{spec}.h5", a.record));
        let ra = run_args(
            &a.record,
            controller_arg(c)?,
            &a.scene.scene,
            spec,
            &a.scene.sets,
            &a.run,
            a.seed,
            file,
        );
        let mut cfg = RunConfig::from_args(&ra)?;
        cfg.show_progress = crate::cli::progress::visible(a.json);
        cfgs.push((lane.clone(), cfg));
    }
    // One reference for all lanes: with `--scale fit`, the smallest passing scale of the
    // specimens (× the safety factor), so every run gets the same motion.
    if cfgs.iter().any(|(_, c)| c.fit_scale) {
        let mut common = f64::INFINITY;
        for (_, c) in &cfgs {
            let rec = crate::records::load_record(&c.record)?;
            let r = crate::records::condition(&rec, c.scene.control_rate_hz, &c.condition)?;
            common = common.min(super::check::check_reference(&c.scene, &r).max_scale);
        }
        for (_, c) in cfgs.iter_mut() {
            c.fit_scale = false;
            c.condition.scale *= super::check::FIT_SAFETY_FACTOR * common;
        }
    }
    let rec_name = cfgs
        .first()
        .map(|(_, c)| c.record_name.clone())
        .unwrap_or_default();
    let lanes: Vec<LaneSpec> = cfgs
        .iter()
        .map(|(l, c)| LaneSpec::from_scene(l, &c.scene))
        .collect();
    let mut live = match target(&a.rerun)? {
        Some(t) => Live::open(
            &t,
            &format!("compare {rec_name}: {}", seen.join(" vs ")),
            &lanes,
            &super::live::ViewOpts::new(
                a.rerun.exaggeration,
                a.rerun.rerun_rate_hz,
                cfgs.first()
                    .map_or(4096.0, |(_, c)| c.scene.control_rate_hz),
            )?,
        )?,
        None => None,
    };
    let mut cols = Vec::new();
    // Identify each specimen once; controllers on it share the design.
    let mut designs: Vec<(String, crate::lab::DesignInputs)> = Vec::new();
    let sig = crate::cli::signals::install();
    for (i, (lane, cfg)) in cfgs.iter_mut().enumerate() {
        cfg.interrupt = sig.clone();
        crate::cli::signals::check(&sig, "between the compared runs")?;
        let design = if cfg.controller.needs_identification() {
            match designs.iter().find(|(s, _)| *s == cfg.scene.specimen) {
                Some((_, d)) => Some(d.clone()),
                None => {
                    let spin = crate::cli::progress::spinner(
                        &format!(
                            "identifying {} (64 s multisine) and fitting",
                            cfg.scene.specimen
                        ),
                        a.json,
                    );
                    let d = prepare(&cfg.scene, fidelity(a.run.plant), 1, None);
                    spin.finish_and_clear();
                    let d = d?;
                    designs.push((cfg.scene.specimen.clone(), d.clone()));
                    Some(d)
                }
            }
        } else {
            None
        };
        let o: RunOutcome = execute_observed(cfg, design, &mut |d, done, total| {
            if let Some(l) = live.as_mut() {
                l.push(i, d, done == total);
            }
        })?;
        crate::cli::signals::check(&sig, "during a compared run")?;
        write_run(&cfg.out, cfg, &o)?;
        cols.push(CompareColumn::new(lane.clone(), cfg, &o));
    }
    let rrd = match live {
        Some(l) => l.finish()?,
        None => None,
    };
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "record": rec_name,
                "runs": cols,
                "recording": rrd.map(|p| p.display().to_string()),
            })
        );
        return Ok(());
    }
    println!("{rec_name}, seed {}:", a.seed);
    print_table(&seen, &table_rows(&cols));
    for c in &cols {
        println!("wrote {}", c.file);
    }
    if let Some(p) = rrd {
        println!("wrote {}", p.display());
    }
    Ok(())
}
