//! `bench run`: condition a record, build the twin and controller, run, store, report.

use super::resolve_scene;
use crate::cli::args::{ControllerArg, PlantArg, RunArgs};
use crate::cli::exit::BadInput;
use crate::control::{
    Attc, AttcParams, AttcSettings, Controller, Dfcs, DfcsParams, DfcsSettings, Pid, PidParams,
};
use crate::io::H5Writer;
use crate::lab::{DesignInputs, prepare, write_design_inputs};
use crate::plant::{Fidelity, Twin, TwinInit};
use crate::records::{
    ConditionParams, RecordSpec, Reference, condition, load_record, resolve_record,
};
use crate::scene::{SceneParams, SceneSource};
use crate::signal::{TrackingMetrics, lowpass_zero_phase, tracking_metrics};

/// Analysis bandwidth of the tracking metrics, Hz (zero-phase 4th-order Butterworth,
/// applied forward and backward to the measured table acceleration).
pub const ANALYSIS_LOWPASS_HZ: f64 = 100.0;
use crate::sim::{RunData, RunInputs, run_profiled};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// A controller a user writes, run with the same identification, envelope check,
/// interlocks, metrics and run file as the built-in ones (see `examples/own_controller.rs`).
pub trait ControllerFactory: Send + Sync {
    /// Short name: the run file's `controller`, the viewer's lane.
    fn name(&self) -> &str;
    /// Whether `build` wants the identification (FRFs, fits, LVDT noise).
    fn needs_identification(&self) -> bool {
        true
    }
    /// Design the controller for this conditioned reference.
    fn build(
        &self,
        design: Option<&DesignInputs>,
        reference: &Reference,
    ) -> anyhow::Result<Box<dyn Controller>>;
}

/// Controller choice with its settings.
#[derive(Clone)]
pub enum ControllerChoice {
    Attc(AttcSettings),
    Dfcs(DfcsSettings),
    Pid(PidParams),
    /// A user's controller.
    Custom(std::sync::Arc<dyn ControllerFactory>),
}

impl std::fmt::Debug for ControllerChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ControllerChoice::Attc(s) => f.debug_tuple("Attc").field(s).finish(),
            ControllerChoice::Dfcs(s) => f.debug_tuple("Dfcs").field(s).finish(),
            ControllerChoice::Pid(s) => f.debug_tuple("Pid").field(s).finish(),
            ControllerChoice::Custom(c) => f.debug_tuple("Custom").field(&c.name()).finish(),
        }
    }
}

impl PartialEq for ControllerChoice {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (ControllerChoice::Attc(a), ControllerChoice::Attc(b)) => a == b,
            (ControllerChoice::Dfcs(a), ControllerChoice::Dfcs(b)) => a == b,
            (ControllerChoice::Pid(a), ControllerChoice::Pid(b)) => a == b,
            (ControllerChoice::Custom(a), ControllerChoice::Custom(b)) => {
                std::sync::Arc::ptr_eq(a, b)
            }
            _ => false,
        }
    }
}

impl ControllerChoice {
    pub fn name(&self) -> &str {
        match self {
            ControllerChoice::Attc(_) => "attc",
            ControllerChoice::Dfcs(_) => "dfcs",
            ControllerChoice::Pid(_) => "pid",
            ControllerChoice::Custom(c) => c.name(),
        }
    }

    /// A controller by name (`attc`, `dfcs`, `pid`) with its default settings.
    pub fn from_name(name: &str, dt_s: f64) -> Result<Self, BadInput> {
        match name {
            "attc" => Ok(ControllerChoice::Attc(AttcSettings::default())),
            "dfcs" => Ok(ControllerChoice::Dfcs(DfcsSettings::default())),
            "pid" => Ok(ControllerChoice::Pid(PidParams {
                dt_s,
                ..Default::default()
            })),
            other => Err(BadInput(format!(
                "--controller {other}: expected attc, dfcs or pid"
            ))),
        }
    }

    /// Whether the controller is designed from an identification.
    pub fn needs_identification(&self) -> bool {
        match self {
            ControllerChoice::Pid(_) => false,
            ControllerChoice::Custom(c) => c.needs_identification(),
            _ => true,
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
    pub ident: Option<PathBuf>,
    /// Measure wall time per schedule stage.
    pub profile: bool,
    /// `--scale fit`: use the largest scale passing the pre-test check × the safety factor.
    pub fit_scale: bool,
    /// Run even if the pre-test check fails.
    pub force: bool,
    /// Set by SIGINT/SIGTERM (the CLI registers the handlers).
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Draw progress on stderr (off with `--json` or when stderr is not a terminal).
    pub show_progress: bool,
    /// How the run file stores its series.
    pub store: StorePolicy,
}

/// How a run file stores its series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StorePolicy {
    /// Chunked, shuffled, deflated; transducer channels rounded to a decimal place below
    /// their 16-bit ADC's step, model channels far below anything measurable (see
    /// [`compact_decimals`]). Read back as float64 by any HDF5 reader.
    #[default]
    Compact,
    /// Every series as plain float64, as computed.
    Full,
}

/// Decimal places kept in a compact run file, by dataset: the transducers (16-bit ADCs:
/// accelerometer step 3.0e-3 m/s², LVDT 3.1e-6 m, load cell 0.92 N) keep one decimal
/// more than their step's; references, true states and estimates keep 1e-6 m/s², 1 nm,
/// 1e-3 N, 1 Pa and 1 µV.
pub fn compact_decimals(path: &str, units: &str) -> u8 {
    match (path, units) {
        ("/table/acceleration", _) => 4,
        ("/actuator/displacement", _) => 7,
        ("/actuator/force", _) => 2,
        (_, "m/s^2") => 6,
        (_, "m") => 9,
        (_, "N") => 3,
        (_, "Pa") => 0,
        _ => 6,
    }
}

impl RunConfig {
    /// A run of `record` (as `bench run` names it: an alias, a file on the search path, a
    /// path, or `synthetic`) on the default table with `specimen` and `controller`, with
    /// every other setting as `bench run` defaults it (`--scale fit`, nonlinear plant, seed
    /// 1, whole record, 5 s padding, compact run file at `out`).
    pub fn new(
        record: &str,
        specimen: &str,
        controller: ControllerChoice,
        out: impl Into<PathBuf>,
    ) -> anyhow::Result<Self> {
        let (scene, source) = crate::scene::load_scene("jhu", specimen, &[])?;
        let record_spec = resolve_record(record, None)?;
        let record_name = match &record_spec {
            RecordSpec::Synthetic(_) => "synthetic".to_string(),
            RecordSpec::File { name, .. } => name.clone(),
        };
        Ok(Self {
            record: record_spec,
            record_name,
            condition: ConditionParams::default(),
            scene,
            source,
            fidelity: Fidelity::Nonlinear,
            controller,
            seed: 1,
            out: out.into(),
            ident: None,
            profile: false,
            fit_scale: true,
            force: false,
            interrupt: None,
            show_progress: false,
            store: StorePolicy::Compact,
        })
    }

    /// Resolve and validate raw arguments.
    pub fn from_args(a: &RunArgs) -> anyhow::Result<Self> {
        let (scene, source) = resolve_scene(&a.scene)?;
        let scale_arg = super::check::parse_scale(&a.scale)?;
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
            ControllerArg::Attc => ControllerChoice::Attc(AttcSettings::default()),
            ControllerArg::Dfcs => ControllerChoice::Dfcs(DfcsSettings::default()),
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
        check_out(a.out.as_deref(), &record, a.overwrite)?;
        let condition = ConditionParams {
            highpass_hz: a.highpass_hz,
            pad_s: a.pad,
            scale: scale_arg.unwrap_or(1.0),
            start_s: a.start,
            duration_s: a.duration,
            ..Default::default()
        };
        condition.validate().map_err(BadInput)?;
        Ok(Self {
            record,
            record_name,
            condition,
            scene,
            source,
            fidelity,
            controller,
            seed: a.seed,
            out,
            ident: a.ident.clone(),
            profile: false,
            fit_scale: scale_arg.is_none(),
            force: a.force,
            interrupt: None,
            show_progress: crate::cli::progress::visible(a.json),
            store: match a.store {
                crate::cli::args::StoreArg::Compact => StorePolicy::Compact,
                crate::cli::args::StoreArg::Full => StorePolicy::Full,
            },
        })
    }
}

/// Refuse an `--out` that is a directory, that is the input record, or (unless
/// `overwrite`) that exists already; checked before anything runs.
fn check_out(out: Option<&Path>, record: &RecordSpec, overwrite: bool) -> Result<(), BadInput> {
    let Some(out) = out else { return Ok(()) };
    if out.is_dir() {
        return Err(BadInput(format!(
            "--out {}: is a directory; name the run file (e.g. {}/run.h5)",
            out.display(),
            out.display()
        )));
    }
    if let RecordSpec::File { path, .. } = record
        && let (Ok(a), Ok(b)) = (std::fs::canonicalize(path), std::fs::canonicalize(out))
        && a == b
    {
        return Err(BadInput(format!(
            "--out {}: is the input record; name another file",
            out.display()
        )));
    }
    if out.exists() && !overwrite {
        return Err(BadInput(format!(
            "--out {}: exists already; pass --overwrite to replace it",
            out.display()
        )));
    }
    Ok(())
}

/// Where a finished run is written: `out`, unless the run did not complete and `out`
/// holds a completed run — then beside it, `NAME.STATUS.h5`, so nothing completed is lost.
fn partial_out(out: &Path, status: &crate::sim::RunStatus) -> PathBuf {
    if matches!(status, crate::sim::RunStatus::Completed) || !out.exists() {
        return out.to_path_buf();
    }
    let completed = crate::io::run_status(out).as_deref() == Some("completed");
    if !completed {
        return out.to_path_buf();
    }
    let stem = out
        .file_stem()
        .map_or("run".to_string(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}.{}.h5", status.name()))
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
    /// How the scale was chosen (`--scale fit` and the binding limit, or as given).
    pub scale_reason: String,
    pub data: RunData,
    pub metrics: RunMetrics,
    pub peaks: RunPeaks,
    pub design: serde_json::Value,
    pub design_inputs: Option<DesignInputs>,
    pub wall_time_s: f64,
    pub design_time_s: f64,
    pub stage_times: crate::sim::StageTimes,
}

fn peak(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Build the controller for a reference (designed from `d` where it needs a design).
pub fn build_controller(
    c: &ControllerChoice,
    d: Option<&DesignInputs>,
    reference: &Reference,
) -> anyhow::Result<Box<dyn Controller>> {
    let need =
        || d.ok_or_else(|| anyhow::anyhow!("controller {} needs an identification", c.name()));
    Ok(match c {
        ControllerChoice::Pid(p) => Box::new(Pid::new(p.clone())),
        ControllerChoice::Custom(f) => f.build(d, reference)?,
        ControllerChoice::Attc(s) => {
            let d = need()?;
            let p = AttcParams::design(
                &d.h_au,
                &d.h_xu,
                d.lvdt_noise_m,
                &reference.velocity,
                &reference.displacement,
                reference.fs_hz,
                s,
            )?;
            crate::lab::check_design_margins("ATTC", &p.margins())?;
            Box::new(Attc::new(p))
        }
        ControllerChoice::Dfcs(s) => {
            let d = need()?;
            let p = DfcsParams::design(&d.h_xu, &reference.displacement, reference.fs_hz, s)
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "DFCS design failed: the fitted open loop has no phase crossover"
                    )
                })?;
            crate::lab::check_design_margins("DFCS", &p.margins())?;
            Box::new(Dfcs::new(p))
        }
    })
}

/// Condition, run and measure (no file written).
pub fn execute(cfg: &RunConfig) -> anyhow::Result<RunOutcome> {
    execute_with(cfg, None)
}

/// As [`execute`], with design inputs already at hand (e.g. one identification shared by
/// several runs); `None` identifies (or reads `cfg.ident`) when the controller needs it.
pub fn execute_with(cfg: &RunConfig, design: Option<DesignInputs>) -> anyhow::Result<RunOutcome> {
    execute_observed(cfg, design, &mut |_, _, _| {})
}

/// As [`execute_with`], calling `observe(data so far, done ticks, total ticks)` during the
/// run (live viewers); a progress bar is drawn when `cfg.show_progress`.
pub fn execute_observed(
    cfg: &RunConfig,
    design: Option<DesignInputs>,
    observe: &mut dyn FnMut(&RunData, u64, u64),
) -> anyhow::Result<RunOutcome> {
    let rec = load_record(&cfg.record)?;
    let mut reference = condition(&rec, cfg.scene.control_rate_hz, &cfg.condition)?;
    let mut scale_reason = format!("--scale {} as given", cfg.condition.scale);
    if cfg.fit_scale {
        let first = super::check::check_reference(&cfg.scene, &reference);
        let s = super::check::FIT_SAFETY_FACTOR * first.max_scale;
        scale_reason = format!(
            "--scale fit: {} × the largest scale that passes the pre-test check ({:.3}, bound by {})",
            super::check::FIT_SAFETY_FACTOR,
            first.max_scale,
            super::check::binding_limit(&first).unwrap_or("no limit")
        );
        let cond = ConditionParams {
            scale: s * cfg.condition.scale,
            ..cfg.condition.clone()
        };
        reference = condition(&rec, cfg.scene.control_rate_hz, &cond)?;
    }
    let envelope = super::check::check_reference(&cfg.scene, &reference);
    if !envelope.pass && !cfg.force {
        return Err(crate::cli::EnvelopeExceeded(format!(
            "{}\nrefusing to run {} (use --scale fit, a smaller --scale, or --force)",
            super::check::format_report(&cfg.record_name, &envelope),
            cfg.record_name
        ))
        .into());
    }
    let td = std::time::Instant::now();
    let design_inputs = match design {
        Some(d) => Some(d),
        None if cfg.controller.needs_identification() => {
            let spin = crate::cli::progress::spinner(
                if cfg.ident.is_some() {
                    "fitting the identified FRFs"
                } else {
                    "identifying the open loop (64 s multisine) and fitting"
                },
                !cfg.show_progress,
            );
            let d = prepare(&cfg.scene, cfg.fidelity, cfg.seed, cfg.ident.as_deref());
            spin.finish_and_clear();
            Some(d?)
        }
        None => None,
    };
    let controller = build_controller(&cfg.controller, design_inputs.as_ref(), &reference)?;
    let design_time_s = td.elapsed().as_secs_f64();
    let twin = Twin::new(
        &cfg.scene,
        &TwinInit {
            fidelity: cfg.fidelity,
            seed: cfg.seed,
            fixed_leading: 0,
        },
    )?;
    let t0 = std::time::Instant::now();
    let bar = crate::cli::progress::SimProgress::new(
        cfg.controller.name(),
        reference.len() as u64,
        reference.fs_hz,
        !cfg.show_progress,
    );
    let (data, ctrl, stage_times) = run_profiled(
        RunInputs {
            twin,
            controller,
            fs_hz: reference.fs_hz,
            reference_acceleration: reference.acceleration.clone(),
            reference_velocity: reference.velocity.clone(),
            reference_displacement: reference.displacement.clone(),
            ticks: reference.len() as u64,
            profile: cfg.profile,
            interlocks: Some(crate::sim::InterlockParams::from_scene(&cfg.scene)),
            interrupt: cfg.interrupt.clone(),
        },
        |d, done, total| {
            bar.update(done);
            observe(d, done, total);
        },
    )?;
    bar.finish();
    let wall_time_s = t0.elapsed().as_secs_f64();
    // Metrics in the analysis bandwidth: the measured acceleration through a zero-phase
    // low-pass, as labs filter accelerometer data before comparing.
    let measured = lowpass_zero_phase(
        &data.table_acceleration,
        reference.fs_hz,
        ANALYSIS_LOWPASS_HZ,
        4,
    );
    let tracking = tracking_metrics(&data.reference_acceleration, &measured, reference.fs_hz);
    let truth = tracking_metrics(
        &data.reference_acceleration,
        &data.table_acceleration_true,
        reference.fs_hz,
    );
    if matches!(data.status, crate::sim::RunStatus::Completed)
        && let Some((name, v)) = non_finite_metric(&tracking)
    {
        return Err(anyhow::anyhow!(
            "metric {name} came out {v} (the table did not move, or the run diverged without tripping); no run file written"
        ));
    }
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
        scale_reason,
        metrics: RunMetrics {
            tracking,
            j2_nrmse_true_pct: truth.j2_nrmse_pct,
            displacement_rms_error_m: disp_err,
        },
        peaks,
        design: ctrl.design(),
        design_inputs,
        data,
        wall_time_s,
        design_time_s,
        stage_times,
    })
}

/// The first tracking metric that is not a finite number, if any: a metric is a number
/// or an error, never NaN in a file.
fn non_finite_metric(m: &TrackingMetrics) -> Option<(String, f64)> {
    let v = serde_json::to_value(m).ok()?;
    let obj = v.as_object()?;
    for (k, x) in obj {
        match x {
            serde_json::Value::Number(n) if n.as_f64().is_some_and(|f| !f.is_finite()) => {
                return Some((k.clone(), n.as_f64().unwrap_or(f64::NAN)));
            }
            // serde_json writes NaN and ±∞ as null.
            serde_json::Value::Null => return Some((k.clone(), f64::NAN)),
            serde_json::Value::Array(a) if a.iter().any(|y| y.is_null()) => {
                return Some((k.clone(), f64::NAN));
            }
            _ => {}
        }
    }
    None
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
    w.attr_f64("/", "scale", o.reference.scale)?;
    w.attr_str("/", "scale_reason", &o.scale_reason)?;
    w.attr_u64("/", "seed", cfg.seed)?;
    w.attr_f64("/", "control_rate_hz", p.control_rate_hz)?;
    w.attr_str("/", "shakebench_version", crate::VERSION)?;
    w.attr_str("/", "status", d.status.name())?;
    match &d.status {
        crate::sim::RunStatus::Tripped { reason, tick } => {
            w.attr_str("/", "trip_reason", reason)?;
            w.attr_u64("/", "trip_tick", *tick)?;
            w.attr_f64("/", "trip_time_s", *tick as f64 / p.control_rate_hz)?;
        }
        crate::sim::RunStatus::Interrupted { tick } => {
            w.attr_u64("/", "trip_tick", *tick)?;
            w.attr_f64("/", "trip_time_s", *tick as f64 / p.control_rate_hz)?;
        }
        crate::sim::RunStatus::Completed => {}
    }
    w.attr_str("/", "scene_json", &serde_json::to_string(p)?)?;
    w.attr_f64("/", "highpass_hz", cfg.condition.highpass_hz)?;
    w.attr_f64("/", "pre_pad_s", o.reference.pre_pad_s)?;
    w.vector("/time_s", &d.time_s(), "s")?;
    w.attr_str(
        "/",
        "store",
        match cfg.store {
            StorePolicy::Compact => "compact",
            StorePolicy::Full => "full",
        },
    )?;
    for (path, units, col) in d.columns() {
        match cfg.store {
            StorePolicy::Full => w.vector(path, col, units)?,
            StorePolicy::Compact => {
                w.vector_compact(path, col, units, Some(compact_decimals(path, units)))?
            }
        }
    }
    for (path, units, rows) in d.matrices() {
        match cfg.store {
            StorePolicy::Full => w.matrix(path, rows, d.len(), units)?,
            StorePolicy::Compact => {
                w.matrix_compact(path, rows, d.len(), units, compact_decimals(path, units))?
            }
        }
    }
    // /time_s is the time axis of every series (dimension 1 of the floors × samples ones).
    let mut axes: Vec<(&str, u32)> = d.columns().iter().map(|(p, _, _)| (*p, 0)).collect();
    if !d.is_empty() {
        axes.extend(d.matrices().iter().map(|(p, _, _)| (*p, 1)));
    }
    w.attach_scale("/time_s", "time", &axes)?;
    w.attrs_json("/metrics", &serde_json::to_value(&o.metrics)?)?;
    w.attr_f64("/metrics", "analysis_lowpass_hz", ANALYSIS_LOWPASS_HZ)?;
    w.attrs_json("/peaks", &serde_json::to_value(&o.peaks)?)?;
    w.attr_str("/controller", "design", &o.design.to_string())?;
    w.attrs_json("/controller", &scalar_fields(&o.design))?;
    if let Some(d) = &o.design_inputs {
        write_design_inputs(&w, d)?;
    }
    w.attr_str("/controller", "name", cfg.controller.name())?;
    w.commit()?;
    Ok(())
}

/// The numeric top-level fields of a design (for `/controller` attributes).
fn scalar_fields(v: &serde_json::Value) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    if let Some(m) = v.as_object() {
        for (k, x) in m {
            if x.is_number() || x.is_string() {
                out.insert(k.clone(), x.clone());
            }
        }
        for sub in ["pid", "settings", "kalman"] {
            if let Some(sm) = m.get(sub).and_then(|x| x.as_object()) {
                for (k, x) in sm {
                    if x.is_number() {
                        out.insert(format!("{sub}_{k}"), x.clone());
                    }
                }
            }
        }
    }
    serde_json::Value::Object(out)
}

/// One-paragraph design summary for the terminal.
fn print_design(o: &RunOutcome) {
    let Some(d) = &o.design_inputs else { return };
    let show = |name: &str, m: &crate::ident::RationalModel| {
        let (nb, na) = m.orders();
        println!(
            "  fit {name}: {nb}/{na}, delay {:.2} ms, error {:.3}; poles {}",
            1e3 * m.delay_s,
            m.fit_error,
            m.poles()
                .iter()
                .filter(|p| p.im >= 0.0)
                .map(|p| if p.im.abs() > 1e-9 {
                    format!(
                        "{:.1}Hz/ζ{:.3}",
                        p.norm() / std::f64::consts::TAU,
                        -p.re / p.norm()
                    )
                } else {
                    format!("{:.1}Hz", p.norm() / std::f64::consts::TAU)
                })
                .collect::<Vec<_>>()
                .join(" ")
        );
    };
    println!(
        "  design from {} ({:.1} s): LVDT noise {:.1} µm, {} quality gates passed",
        d.source,
        o.design_time_s,
        1e6 * d.lvdt_noise_m,
        d.quality.gates.len()
    );
    show("u→a", &d.h_au);
    show("u→x", &d.h_xu);
    let g = &o.design;
    match g["type"].as_str() {
        Some("attc") => println!(
            "  ATTC: G_ff {} Hz order {}, τ_t {:.2} ms, K_p {:.2} V/m, K_d {:.3} V·s/m, Kalman {} states",
            g["settings"]["gff_corner_hz"],
            g["settings"]["gff_order"],
            1e3 * g["intentional_delay_tau_s"].as_f64().unwrap_or(0.0),
            g["kp_v_per_m"].as_f64().unwrap_or(0.0),
            g["kd_v_s_per_m"].as_f64().unwrap_or(0.0),
            g["kalman"]["states"]
        ),
        Some("dfcs") => println!(
            "  DFCS: PI K_p {:.1} V/m, K_i {:.1} V/(m·s) (6 dB gain margin at {:.1} Hz), shaping by 1/T(s), G_ff {} Hz",
            g["pid"]["kp_v_per_m"].as_f64().unwrap_or(0.0),
            g["pid"]["ki_v_per_m_s"].as_f64().unwrap_or(0.0),
            g["phase_crossover_hz"].as_f64().unwrap_or(0.0),
            g["settings"]["gff_corner_hz"]
        ),
        _ => {}
    }
}

/// `bench run`.
pub fn command(a: RunArgs) -> anyhow::Result<()> {
    let mut cfg = RunConfig::from_args(&a)?;
    cfg.interrupt = crate::cli::signals::install();
    let target = super::live::target(&a.rerun)?;
    let mut live = match &target {
        Some(t) => super::live::Live::open(
            t,
            &format!(
                "{} {} {}",
                cfg.record_name,
                cfg.controller.name(),
                cfg.scene.specimen
            ),
            &[super::live::LaneSpec::from_scene(
                cfg.controller.name(),
                &cfg.scene,
            )],
            &super::live::ViewOpts::new(
                a.rerun.exaggeration,
                a.rerun.rerun_rate_hz,
                cfg.scene.control_rate_hz,
            )?,
        )?,
        None => None,
    };
    let o = execute_observed(&cfg, None, &mut |d, done, total| {
        if let Some(l) = live.as_mut() {
            l.push(0, d, done == total);
        }
    })?;
    cfg.out = partial_out(&cfg.out, &o.data.status);
    write_run(&cfg.out, &cfg, &o)?;
    if matches!(o.data.status, crate::sim::RunStatus::Completed)
        && crate::cli::signals::raised(&cfg.interrupt)
    {
        return Err(crate::cli::exit::Interrupted(format!(
            "interrupted while writing; the run had completed and {} is complete",
            cfg.out.display()
        ))
        .into());
    }
    if let Some(l) = live
        && let Some(rrd) = l.finish()?
        && !a.json
    {
        println!("  wrote {}", rrd.display());
    }
    let sim_s = o.data.len() as f64 / o.reference.fs_hz;
    if a.json {
        let v = serde_json::json!({
            "record": cfg.record_name,
            "controller": cfg.controller.name(),
            "specimen": cfg.scene.specimen,
            "scene": cfg.scene.scene,
            "plant": cfg.fidelity.name(),
            "scale": o.reference.scale,
            "scale_reason": o.scale_reason,
            "seed": cfg.seed,
            "out": cfg.out.display().to_string(),
            "duration_s": sim_s,
            "wall_time_s": o.wall_time_s,
            "real_time_factor": sim_s / o.wall_time_s.max(1e-9),
            "metrics": o.metrics,
            "peaks": o.peaks,
            "status": o.data.status.name(),
        });
        println!("{v}");
        return tripped(&o, &cfg);
    }
    let m = &o.metrics.tracking;
    let g = crate::records::G;
    print_design(&o);
    println!(
        "{} × {:.3} on {} ({} specimen, {} plant), controller {}, seed {}",
        cfg.record_name,
        o.reference.scale,
        cfg.scene.scene,
        cfg.scene.specimen,
        cfg.fidelity.name(),
        cfg.controller.name(),
        cfg.seed
    );
    for f in [&cfg.source.scene_file, &cfg.source.specimen_file] {
        if !f.ends_with("(embedded)") && !f.ends_with("(generated)") {
            println!("  from file {f}");
        }
    }
    println!("  scale {:.3}: {}", o.reference.scale, o.scale_reason);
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
    println!(
        "  J2 by error band (<2 | 2–10 | 10–20 | 20–35 | >35 Hz): {} %; out-of-band energy {:.1} %",
        m.j2_band_pct
            .iter()
            .map(|b| format!("{b:.1}"))
            .collect::<Vec<_>>()
            .join(" | "),
        m.out_of_band_pct
    );
    println!("  wrote {}", cfg.out.display());
    println!(
        "  look at it: bench view {} (Rerun viewer), or add --rerun to stream live; bench report {} --specimen {} for the paper's figures",
        cfg.out.display(),
        cfg.record_name,
        cfg.scene.specimen
    );
    tripped(&o, &cfg)
}

/// A tripped run ends with an error (exit code 4) after its file is written.
fn tripped(o: &RunOutcome, cfg: &RunConfig) -> anyhow::Result<()> {
    match &o.data.status {
        crate::sim::RunStatus::Completed => Ok(()),
        crate::sim::RunStatus::Interrupted { tick } => Err(crate::cli::exit::Interrupted(format!(
            "interrupted at t = {:.4} s (tick {tick}); controlled stop done, run file {} has status \"interrupted\"",
            *tick as f64 / cfg.scene.control_rate_hz,
            cfg.out.display()
        ))
        .into()),
        crate::sim::RunStatus::Tripped { reason, tick } => Err(crate::cli::exit::Tripped(format!(
            "interlock tripped at t = {:.4} s (tick {tick}): {reason}; controlled stop done, run file {} has status \"tripped\"",
            *tick as f64 / cfg.scene.control_rate_hz,
            cfg.out.display()
        ))
        .into()),
    }
}
