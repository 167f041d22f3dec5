//! `bench run`: condition a record, build the twin and controller, run, store, report.

use super::resolve_scene;
use crate::cli::args::{ControllerArg, PlantArg, RunArgs};
use crate::cli::exit::BadInput;
use crate::control::{Controller, Pid, PidParams};
use crate::io::H5Writer;
use crate::plant::{Fidelity, Twin, TwinInit};
use crate::records::{
    ConditionParams, RecordSpec, Reference, condition, load_record, resolve_record,
};
use crate::scene::{SceneParams, SceneSource};
use crate::signal::{TrackingMetrics, tracking_metrics};
use crate::sim::{RunData, RunInputs, run};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Controller choice with its settings.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerChoice {
    Pid(PidParams),
}

impl ControllerChoice {
    pub fn name(&self) -> &'static str {
        match self {
            ControllerChoice::Pid(_) => "pid",
        }
    }
}

/// One validated run configuration.
#[derive(Clone, Debug)]
pub struct RunConfig {
    pub record: RecordSpec,
    pub record_name: String,
    pub condition: ConditionParams,
    pub scene: SceneParams,
    pub source: SceneSource,
    pub fidelity: Fidelity,
    pub controller: ControllerChoice,
    pub seed: u64,
    pub out: PathBuf,
}

impl RunConfig {
    /// Resolve and validate raw arguments.
    pub fn from_args(a: &RunArgs) -> anyhow::Result<Self> {
        let (scene, source) = resolve_scene(&a.scene)?;
        if !(a.scale.is_finite() && a.scale > 0.0) {
            return Err(
                BadInput(format!("--scale {}: must be a finite number > 0", a.scale)).into(),
            );
        }
        if let Some(d) = a.duration
            && !(d.is_finite() && d > 0.0)
        {
            return Err(BadInput(format!("--duration {d}: must be > 0 s")).into());
        }
        if !(a.pad.is_finite() && a.pad >= 0.0 && a.start.is_finite() && a.start >= 0.0) {
            return Err(BadInput("--pad and --start must be ≥ 0 s".into()).into());
        }
        let record = resolve_record(&a.record, a.records.as_deref())?;
        let record_name = match &record {
            RecordSpec::Synthetic(s) if *s == crate::records::SyntheticParams::default().seed => {
                "synthetic".to_string()
            }
            RecordSpec::Synthetic(s) => format!("synthetic-{s}"),
            RecordSpec::File { name, .. } => name.clone(),
        };
        let fidelity = match a.plant {
            PlantArg::Linear => Fidelity::Linear,
            PlantArg::Nonlinear => Fidelity::Nonlinear,
        };
        let controller = match a.controller {
            ControllerArg::Pid => {
                let d = PidParams::default();
                let pid = PidParams {
                    kp_v_per_m: a.kp.unwrap_or(d.kp_v_per_m),
                    ki_v_per_m_s: a.ki.unwrap_or(d.ki_v_per_m_s),
                    kd_v_s_per_m: a.kd.unwrap_or(d.kd_v_s_per_m),
                    dt_s: scene.dt(),
                    ..d
                };
                for (n, v) in [
                    ("--kp", pid.kp_v_per_m),
                    ("--ki", pid.ki_v_per_m_s),
                    ("--kd", pid.kd_v_s_per_m),
                ] {
                    if !v.is_finite() {
                        return Err(BadInput(format!("{n} {v}: must be finite")).into());
                    }
                }
                ControllerChoice::Pid(pid)
            }
        };
        let out = a.out.clone().unwrap_or_else(|| {
            PathBuf::from(format!(
                "runs/{}_{}_{}.h5",
                record_name,
                controller.name(),
                scene.specimen
            ))
        });
        Ok(Self {
            record,
            record_name,
            condition: ConditionParams {
                highpass_hz: a.highpass_hz,
                pad_s: a.pad,
                scale: a.scale,
                start_s: a.start,
                duration_s: a.duration,
                ..Default::default()
            },
            scene,
            source,
            fidelity,
            controller,
            seed: a.seed,
            out,
        })
    }
}

/// Peaks of a run, as a table engineer checks them.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RunPeaks {
    pub actuator_displacement_m: f64,
    pub actuator_force_n: f64,
    pub valve_command_v: f64,
    pub table_acceleration_m_per_s2: f64,
    pub reference_acceleration_m_per_s2: f64,
    pub chamber_pressure_max_pa: f64,
    pub chamber_pressure_min_pa: f64,
}

/// Metrics stored in `/metrics` and printed by `--json`.
#[derive(Clone, Debug, Serialize)]
pub struct RunMetrics {
    #[serde(flatten)]
    pub tracking: TrackingMetrics,
    /// J2 on the noise-free table acceleration, %.
    pub j2_nrmse_true_pct: f64,
    /// RMS error of actuator displacement vs the controller's displacement reference, m.
    pub displacement_rms_error_m: f64,
}

/// A finished run.
pub struct RunOutcome {
    pub reference: Reference,
    pub data: RunData,
    pub metrics: RunMetrics,
    pub peaks: RunPeaks,
    pub design: serde_json::Value,
    pub wall_time_s: f64,
}

fn peak(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Build the controller for a reference.
pub fn build_controller(c: &ControllerChoice) -> Box<dyn Controller> {
    match c {
        ControllerChoice::Pid(p) => Box::new(Pid::new(p.clone())),
    }
}

/// Condition, run and measure (no file written).
pub fn execute(cfg: &RunConfig) -> anyhow::Result<RunOutcome> {
    let rec = load_record(&cfg.record)?;
    let reference = condition(&rec, cfg.scene.control_rate_hz, &cfg.condition)?;
    let twin = Twin::new(
        &cfg.scene,
        &TwinInit {
            fidelity: cfg.fidelity,
            seed: cfg.seed,
            fixed_leading: 0,
        },
    )?;
    let controller = build_controller(&cfg.controller);
    let t0 = std::time::Instant::now();
    let (data, ctrl) = run(
        RunInputs {
            twin,
            controller,
            fs_hz: reference.fs_hz,
            reference_acceleration: reference.acceleration.clone(),
            reference_velocity: reference.velocity.clone(),
            reference_displacement: reference.displacement.clone(),
            ticks: reference.len() as u64,
        },
        |_, _| {},
    )?;
    let wall_time_s = t0.elapsed().as_secs_f64();
    let tracking = tracking_metrics(
        &data.reference_acceleration,
        &data.table_acceleration,
        reference.fs_hz,
    );
    let truth = tracking_metrics(
        &data.reference_acceleration,
        &data.table_acceleration_true,
        reference.fs_hz,
    );
    let n = data.len().max(1) as f64;
    let disp_err = (data
        .actuator_displacement_true
        .iter()
        .zip(&data.actuator_displacement_reference)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let pmax = data
        .chamber_pressure_1
        .iter()
        .chain(&data.chamber_pressure_2)
        .fold(f64::MIN, |m, v| m.max(*v));
    let pmin = data
        .chamber_pressure_1
        .iter()
        .chain(&data.chamber_pressure_2)
        .fold(f64::MAX, |m, v| m.min(*v));
    let peaks = RunPeaks {
        actuator_displacement_m: peak(&data.actuator_displacement_true),
        actuator_force_n: peak(&data.actuator_force_true),
        valve_command_v: peak(&data.valve_command),
        table_acceleration_m_per_s2: peak(&data.table_acceleration_true),
        reference_acceleration_m_per_s2: peak(&data.reference_acceleration),
        chamber_pressure_max_pa: pmax,
        chamber_pressure_min_pa: pmin,
    };
    Ok(RunOutcome {
        reference,
        metrics: RunMetrics {
            tracking,
            j2_nrmse_true_pct: truth.j2_nrmse_pct,
            displacement_rms_error_m: disp_err,
        },
        peaks,
        design: ctrl.design(),
        data,
        wall_time_s,
    })
}

/// Write a run file (schema in README.md).
pub fn write_run(path: &Path, cfg: &RunConfig, o: &RunOutcome) -> anyhow::Result<()> {
    let w = H5Writer::create(path)?;
    let d = &o.data;
    let p = &cfg.scene;
    w.attr_str("/", "record", &cfg.record_name)?;
    w.attr_str("/", "record_source", &o.reference.source)?;
    w.attr_str("/", "record_description", &o.reference.description)?;
    w.attr_str("/", "controller", cfg.controller.name())?;
    w.attr_str("/", "specimen", &p.specimen)?;
    w.attr_str("/", "scene", &p.scene)?;
    w.attr_str("/", "plant", cfg.fidelity.name())?;
    w.attr_f64("/", "scale", cfg.condition.scale)?;
    w.attr_u64("/", "seed", cfg.seed)?;
    w.attr_f64("/", "control_rate_hz", p.control_rate_hz)?;
    w.attr_str("/", "shakebench_version", crate::VERSION)?;
    w.attr_str("/", "status", "completed")?;
    w.attr_str("/", "scene_json", &serde_json::to_string(p)?)?;
    w.attr_f64("/", "highpass_hz", cfg.condition.highpass_hz)?;
    w.attr_f64("/", "pre_pad_s", o.reference.pre_pad_s)?;
    w.vector("/time_s", &d.time_s(), "s")?;
    w.vector(
        "/reference/acceleration",
        &d.reference_acceleration,
        "m/s^2",
    )?;
    w.vector("/reference/displacement", &d.reference_displacement, "m")?;
    w.vector("/table/acceleration", &d.table_acceleration, "m/s^2")?;
    w.vector(
        "/table/acceleration_true",
        &d.table_acceleration_true,
        "m/s^2",
    )?;
    w.vector("/table/displacement_true", &d.table_displacement_true, "m")?;
    w.vector("/actuator/displacement", &d.actuator_displacement, "m")?;
    w.vector(
        "/actuator/displacement_true",
        &d.actuator_displacement_true,
        "m",
    )?;
    w.vector(
        "/actuator/displacement_estimate",
        &d.actuator_displacement_estimate,
        "m",
    )?;
    w.vector(
        "/actuator/displacement_reference",
        &d.actuator_displacement_reference,
        "m",
    )?;
    w.vector("/actuator/force", &d.actuator_force, "N")?;
    w.vector("/actuator/force_true", &d.actuator_force_true, "N")?;
    w.vector("/actuator/pressure_1", &d.chamber_pressure_1, "Pa")?;
    w.vector("/actuator/pressure_2", &d.chamber_pressure_2, "Pa")?;
    w.vector("/valve/command", &d.valve_command, "V")?;
    w.vector("/valve/held", &d.valve_held, "V")?;
    w.vector("/command/feedforward", &d.command_feedforward, "V")?;
    w.vector("/command/feedback", &d.command_feedback, "V")?;
    w.vector("/base/displacement", &d.base_displacement, "m")?;
    w.matrix(
        "/specimen/floor_acceleration",
        &d.floor_acceleration,
        d.len(),
        "m/s^2",
    )?;
    w.matrix("/specimen/drift", &d.story_drift, d.len(), "m")?;
    w.matrix(
        "/specimen/floor_displacement",
        &d.floor_displacement,
        d.len(),
        "m",
    )?;
    w.attrs_json("/metrics", &serde_json::to_value(&o.metrics)?)?;
    w.attrs_json("/peaks", &serde_json::to_value(&o.peaks)?)?;
    w.attr_str("/controller", "design", &o.design.to_string())?;
    w.attr_str("/controller", "name", cfg.controller.name())?;
    w.commit()?;
    Ok(())
}

/// `bench run`.
pub fn command(a: RunArgs) -> anyhow::Result<()> {
    let cfg = RunConfig::from_args(&a)?;
    let o = execute(&cfg)?;
    write_run(&cfg.out, &cfg, &o)?;
    let sim_s = o.data.len() as f64 / o.reference.fs_hz;
    if a.json {
        let v = serde_json::json!({
            "record": cfg.record_name,
            "controller": cfg.controller.name(),
            "specimen": cfg.scene.specimen,
            "scene": cfg.scene.scene,
            "plant": cfg.fidelity.name(),
            "scale": cfg.condition.scale,
            "seed": cfg.seed,
            "out": cfg.out.display().to_string(),
            "duration_s": sim_s,
            "wall_time_s": o.wall_time_s,
            "real_time_factor": sim_s / o.wall_time_s.max(1e-9),
            "metrics": o.metrics,
            "peaks": o.peaks,
            "status": "completed",
        });
        println!("{v}");
        return Ok(());
    }
    let m = &o.metrics.tracking;
    let g = crate::records::G;
    println!(
        "{} × {:.3} on {} ({} specimen, {} plant), controller {}, seed {}",
        cfg.record_name,
        cfg.condition.scale,
        cfg.scene.scene,
        cfg.scene.specimen,
        cfg.fidelity.name(),
        cfg.controller.name(),
        cfg.seed
    );
    println!(
        "  {:.1} s simulated in {:.2} s ({:.1}× real time)",
        sim_s,
        o.wall_time_s,
        sim_s / o.wall_time_s.max(1e-9)
    );
    println!(
        "  peak table acceleration {:.3} g (reference {:.3} g); actuator stroke {:.2} mm, force {:.2} kN, command {:.2} V",
        o.peaks.table_acceleration_m_per_s2 / g,
        o.peaks.reference_acceleration_m_per_s2 / g,
        1e3 * o.peaks.actuator_displacement_m,
        o.peaks.actuator_force_n / 1e3,
        o.peaks.valve_command_v
    );
    println!(
        "  tracking: J1 delay {:.2} ms, J2 NRMSE {:.1} %, J3 peak error {:.1} %, PGA error {:+.1} %, correlation {:.3}",
        m.j1_delay_ms, m.j2_nrmse_pct, m.j3_peak_error_pct, m.pga_error_pct, m.correlation
    );
    println!("  wrote {}", cfg.out.display());
    Ok(())
}
