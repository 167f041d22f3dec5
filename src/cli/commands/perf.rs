//! `bench perf`: real-time factor (simulated seconds per wall second) of the full twin per
//! specimen, with the controller and HDF5 recording, and the wall time per schedule stage.

use crate::cli::args::PerfArgs;
use crate::cli::exit::BadInput;
use crate::lab::{
    ControllerChoice, Fidelity, RunConfig, STAGES, check_reference, execute_with, fit_reference,
    median, prepare, write_run,
};
use crate::records::{ConditionParams, RecordSpec, SyntheticParams, load_record};
use crate::scene::load_scene;
use serde::Serialize;

/// One specimen's figures.
#[derive(Clone, Debug, Serialize)]
pub struct PerfRow {
    pub specimen: String,
    pub stories: usize,
    pub controller: String,
    pub simulated_s: f64,
    pub run_wall_s: f64,
    pub hdf5_write_s: f64,
    /// Median over `--repeat` unprofiled runs, HDF5 write included.
    pub real_time_factor: f64,
    pub us_per_tick: f64,
    /// Every repetition's real-time factor.
    pub real_time_factors: Vec<f64>,
    /// Extra wall time of streaming the run live into a .rrd (`--rerun`), % of the run.
    pub rerun_extra_pct: Option<f64>,
    /// µs per tick per stage (reference, sense, control, hydraulics, physics, record).
    pub stage_us_per_tick: Vec<(String, f64)>,
}

/// `bench perf`.
pub fn command(a: PerfArgs) -> anyhow::Result<()> {
    if a.all_in {
        if !(1..=1000).contains(&a.repeat) {
            return Err(BadInput(format!("--repeat {}: must be from 1 to 1000", a.repeat)).into());
        }
        return super::perf_all_in::command(&a);
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 1000.0) {
        return Err(BadInput(format!("--seconds {}: must be > 0 and ≤ 1000 s", a.seconds)).into());
    }
    if !(1..=1000).contains(&a.repeat) {
        return Err(BadInput(format!("--repeat {}: must be from 1 to 1000", a.repeat)).into());
    }
    let sets = super::parse_sets(&a.sets)?;
    let dir = std::env::temp_dir().join(format!("shakebench-perf-{}", std::process::id()));
    let mut rows = Vec::new();
    for spec in super::split_list(&a.specimens) {
        let spec = spec.as_str();
        let (p, source) = load_scene(&a.scene, spec, &sets)?;
        let controller = ControllerChoice::from_name(a.controller.as_str(), p.dt())?;
        let design = if controller.needs_identification() {
            if !a.json {
                eprintln!(
                    "perf: identifying {spec} for the {} design…",
                    controller.name()
                );
            }
            Some(prepare(&p, Fidelity::Nonlinear, 1, None)?)
        } else {
            None
        };
        let record = RecordSpec::Synthetic(SyntheticParams::default().seed);
        let condition = ConditionParams {
            duration_s: Some(a.seconds),
            pad_s: 1.0,
            ..Default::default()
        };
        // The synthetic motion as it is, unless the window asks more than the table has
        // (a short window's baseline correction can): then scaled to fit, and said so.
        let (as_is, _) = fit_reference(&load_record(&record)?, &p, &condition, false)?;
        let fit_scale = !check_reference(&p, &as_is).pass;
        if fit_scale && !a.json {
            eprintln!(
                "perf: the synthetic motion's first {} s exceed the {spec} table's envelope: scaled to fit",
                a.seconds
            );
        }
        let cfg = RunConfig {
            record,
            record_name: "synthetic".into(),
            condition,
            scene: p.clone(),
            source,
            fidelity: Fidelity::Nonlinear,
            controller,
            seed: 1,
            out: dir.join(format!("perf-{}.h5", crate::lab::file_label(spec))),
            ident: None,
            profile: true,
            fit_scale,
            force: false,
            interrupt: None,
            store: Default::default(),
            ident_cache: None,
            compensation: crate::lab::Compensation::NONE,
            drive: None,
            // One tick loop per run is what is timed.
            loop_trial: false,
        };
        // The stage breakdown from one profiled run (timers cost ≈ 0.1 µs per tick) …
        let o = execute_with(&cfg, design.clone())?;
        // … the real-time factor from unprofiled runs, median of `--repeat`.
        let plain = RunConfig {
            profile: false,
            ..cfg.clone()
        };
        let mut rts = Vec::new();
        let mut walls = Vec::new();
        let mut run_walls = Vec::new();
        let mut h5 = 0.0;
        for _ in 0..a.repeat {
            let o = execute_with(&plain, design.clone())?;
            let t0 = std::time::Instant::now();
            write_run(&plain.out, &plain, &o)?;
            h5 = t0.elapsed().as_secs_f64();
            let _ = std::fs::remove_file(&plain.out);
            let wall = o.wall_time_s + h5;
            walls.push(wall);
            run_walls.push(o.wall_time_s);
            rts.push(o.data.len() as f64 / p.control_rate_hz / wall);
        }
        let rerun_extra_pct = if a.rerun {
            Some(rerun_extra(
                &plain,
                design.clone(),
                median(&run_walls),
                &dir,
            )?)
        } else {
            None
        };
        let ticks = o.stage_times.ticks.max(1) as f64;
        let sim_s = ticks / p.control_rate_hz;
        let stage: Vec<(String, f64)> = STAGES
            .iter()
            .zip(o.stage_times.total_ns)
            .map(|(n, t)| (n.to_string(), t as f64 / 1e3 / ticks))
            .collect();
        let wall = median(&walls);
        rows.push(PerfRow {
            specimen: spec.to_string(),
            stories: p.stories(),
            controller: cfg.controller.name().into(),
            simulated_s: sim_s,
            run_wall_s: o.wall_time_s,
            hdf5_write_s: h5,
            real_time_factor: median(&rts),
            us_per_tick: 1e6 * wall / ticks,
            real_time_factors: rts,
            rerun_extra_pct,
            stage_us_per_tick: stage,
        });
    }
    let _ = std::fs::remove_dir(&dir);
    if a.json {
        println!("{}", serde_json::to_string(&rows)?);
        return Ok(());
    }
    println!(
        "{:<9} {:>4} {:>6} {:>9} {:>8}   {}",
        "specimen",
        "dof",
        "ctrl",
        "RT factor",
        "µs/tick",
        STAGES.join(" / ")
    );
    for r in &rows {
        println!(
            "{:<9} {:>4} {:>6} {:>8.1}× {:>8.2}   {}  (HDF5 write {:.2} µs){}",
            r.specimen,
            r.stories + 2,
            r.controller,
            r.real_time_factor,
            r.us_per_tick,
            r.stage_us_per_tick
                .iter()
                .map(|(_, v)| format!("{v:.2}"))
                .collect::<Vec<_>>()
                .join(" / "),
            1e6 * r.hdf5_write_s / (r.simulated_s * 4096.0_f64.max(1.0)),
            r.rerun_extra_pct
                .map(|x| format!("; Rerun streaming +{x:.1} %"))
                .unwrap_or_default()
        );
    }
    Ok(())
}

/// Extra wall time, % of `base_run_s`, of a run streamed live into a .rrd.
#[cfg(feature = "rerun")]
fn rerun_extra(
    cfg: &RunConfig,
    design: Option<crate::lab::DesignInputs>,
    base_run_s: f64,
    dir: &std::path::Path,
) -> anyhow::Result<f64> {
    use super::live::{LaneSpec, Live, Target};
    let rrd = dir.join("perf.rrd");
    let live = Live::open(
        &Target::Save(rrd.clone()),
        "perf",
        &[LaneSpec::from_scene(cfg.controller.name(), &cfg.scene)],
        &super::live::ViewOpts::new(10.0, None, cfg.scene.control_rate_hz)?,
    )?;
    let mut viewer = super::live::Viewer::new(live);
    let o = crate::lab::execute_observed(cfg, design, &mut viewer)?;
    let t0 = std::time::Instant::now();
    let busy = viewer.live.as_ref().map_or(0.0, |l| l.busy_s());
    viewer.finish()?;
    let flush = t0.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&rrd);
    // What streaming adds to the run's thread: the sends during the run and the final
    // flush (differencing two whole runs would drown it in run-to-run noise).
    let _ = o;
    Ok(100.0 * (busy + flush) / base_run_s)
}

#[cfg(not(feature = "rerun"))]
fn rerun_extra(
    _cfg: &RunConfig,
    _design: Option<crate::lab::DesignInputs>,
    _base_run_s: f64,
    _dir: &std::path::Path,
) -> anyhow::Result<f64> {
    Err(BadInput("--rerun: built without the `rerun` feature".into()).into())
}
