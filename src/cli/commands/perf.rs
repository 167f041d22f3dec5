//! `bench perf`: real-time factor (simulated seconds per wall second) of the full twin per
//! specimen, with the controller and HDF5 recording, and the wall time per schedule stage.

use super::design::prepare;
use super::run::{ControllerChoice, RunConfig, execute_with, write_run};
use crate::cli::args::PerfArgs;
use crate::cli::exit::BadInput;
use crate::plant::Fidelity;
use crate::records::{ConditionParams, RecordSpec, SyntheticParams};
use crate::scene::load_scene;
use crate::sim::STAGES;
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
    pub real_time_factor: f64,
    pub us_per_tick: f64,
    /// µs per tick per stage (reference, sense, control, hydraulics, physics, record).
    pub stage_us_per_tick: Vec<(String, f64)>,
}

/// `bench perf`.
pub fn command(a: PerfArgs) -> anyhow::Result<()> {
    if !(a.seconds.is_finite() && a.seconds > 0.0) {
        return Err(BadInput(format!("--seconds {}: must be > 0", a.seconds)).into());
    }
    let sets = super::parse_sets(&a.sets)?;
    let dir = std::env::temp_dir().join(format!("shakebench-perf-{}", std::process::id()));
    let mut rows = Vec::new();
    for spec in a
        .specimens
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
    {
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
        let cfg = RunConfig {
            record: RecordSpec::Synthetic(SyntheticParams::default().seed),
            record_name: "synthetic".into(),
            condition: ConditionParams {
                duration_s: Some(a.seconds),
                pad_s: 1.0,
                ..Default::default()
            },
            scene: p.clone(),
            source,
            fidelity: Fidelity::Nonlinear,
            controller,
            seed: 1,
            out: dir.join(format!("perf-{spec}.h5")),
            ident: None,
            profile: true,
            fit_scale: false,
            force: false,
            interrupt: None,
        };
        let o = execute_with(&cfg, design)?;
        let t0 = std::time::Instant::now();
        write_run(&cfg.out, &cfg, &o)?;
        let h5 = t0.elapsed().as_secs_f64();
        let _ = std::fs::remove_file(&cfg.out);
        let ticks = o.stage_times.ticks.max(1) as f64;
        let sim_s = ticks / p.control_rate_hz;
        let stage: Vec<(String, f64)> = STAGES
            .iter()
            .zip(o.stage_times.total_ns)
            .map(|(n, t)| (n.to_string(), t as f64 / 1e3 / ticks))
            .collect();
        let wall = o.wall_time_s + h5;
        rows.push(PerfRow {
            specimen: spec.to_string(),
            stories: p.stories(),
            controller: cfg.controller.name().into(),
            simulated_s: sim_s,
            run_wall_s: o.wall_time_s,
            hdf5_write_s: h5,
            real_time_factor: sim_s / wall,
            us_per_tick: 1e6 * wall / ticks,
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
            "{:<9} {:>4} {:>6} {:>8.1}× {:>8.2}   {}  (+HDF5 {:.2} µs)",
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
            1e6 * r.hdf5_write_s / (r.simulated_s * 4096.0_f64.max(1.0))
        );
    }
    Ok(())
}
