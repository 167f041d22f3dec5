//! The run itself: condition the record, check it against the envelope, identify and
//! design (or take a design at hand), step the twin under the controller, and measure.

use super::cache::prepare_for;
use super::config::{RunConfig, StorePolicy};
use super::controller::{ControllerChoice, build_controller};
use super::design_inputs::DesignInputs;
use super::envelope::{EnvelopeReport, fit_reference, require_envelope};
use super::loop_trial::LoopTrial;
use super::observer::{NoObserver, Observer, Phase};
use super::run_file::compact_series;
use super::{LabError, LabResult};
use crate::io::BackgroundCompressor;
use crate::plant::{Twin, TwinInit};
use crate::records::{Reference, load_record};

use crate::signal::{
    ReferenceAnalysis, TrackingMetrics, j2_nrmse_pct, lowpass_zero_phase, tracking_metrics_with,
};
use crate::sim::{InterlockParams, RunData, RunInputs, RunStatus, StageTimes, run_profiled};
use serde::Serialize;

/// Analysis bandwidth of the tracking metrics, Hz (zero-phase 4th-order Butterworth,
/// applied forward and backward to the measured table acceleration).
pub const ANALYSIS_LOWPASS_HZ: f64 = 100.0;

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
    /// J2 on the noise-free table acceleration (the truth as the accelerometer reads it,
    /// without its noise: through its delay and the analysis low-pass), %.
    pub j2_nrmse_true_pct: f64,
    /// RMS error of actuator displacement vs the controller's displacement reference, m.
    pub displacement_rms_error_m: f64,
}

/// Wall time of each phase of a run, s (what `bench perf --all-in` prints).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct PhaseTimes {
    /// Reading and parsing the record.
    pub load_s: f64,
    /// Conditioning (with `--scale fit`: twice, around the first check) and the envelope
    /// check.
    pub condition_s: f64,
    /// Identifying the twin, or reading the identification file (0 with a design at hand).
    pub identify_s: f64,
    /// The rational fits and their gates.
    pub fit_s: f64,
    /// Designing the controller from the fits (inverse filters, Kalman, margins).
    pub design_s: f64,
    /// Building the twin and the tick loop.
    pub twin_s: f64,
    /// Tracking metrics and peaks.
    pub metrics_s: f64,
    /// Writing the run file (set by whoever writes it).
    pub write_s: f64,
}

impl PhaseTimes {
    /// The phases as (name, seconds), in order.
    pub fn named(&self) -> [(&'static str, f64); 8] {
        [
            ("load", self.load_s),
            ("condition + check", self.condition_s),
            ("identify", self.identify_s),
            ("fit", self.fit_s),
            ("design", self.design_s),
            ("twin", self.twin_s),
            ("metrics", self.metrics_s),
            ("write", self.write_s),
        ]
    }

    /// Their sum, s.
    pub fn total_s(&self) -> f64 {
        self.named().iter().map(|(_, t)| t).sum()
    }
}

/// A finished run.
pub struct RunOutcome {
    /// The conditioned record: what tracking is measured against.
    pub reference: Reference,
    /// The drive the controller was given instead (`--drive`, `bench iterate`).
    pub drive: Option<Reference>,
    /// How the scale was chosen (`--scale fit` and the binding limit, or as given).
    pub scale_reason: String,
    /// The pre-test check of the reference as run (`None` where the caller checked it,
    /// [`execute_reference`]).
    pub envelope: Option<EnvelopeReport>,
    /// What the user should know of the record as read and windowed: what its reader
    /// assumed (a two-column file's unit), a window asked past its end, and a `--drive`
    /// iterated on another table or loop (empty where nothing, or where the caller
    /// conditioned the reference, [`execute_reference`]).
    pub record_notes: Vec<String>,
    pub data: RunData,
    pub metrics: RunMetrics,
    pub peaks: RunPeaks,
    pub design: serde_json::Value,
    pub design_inputs: Option<DesignInputs>,
    pub wall_time_s: f64,
    pub design_time_s: f64,
    pub stage_times: StageTimes,
    pub phases: PhaseTimes,
    /// The trial of another displacement-loop crossover this plain ATTC run made, if any
    /// ([`LoopTrial`]); its note is among the design's.
    pub loop_trial: Option<LoopTrial>,
    /// The run's crossover outlook where the loop trial's choice made it (the run as kept),
    /// so [`crossover_outlook`](super::crossover_outlook) does not make it twice.
    pub outlook: Option<Vec<super::CrossoverOutlook>>,
    /// The compact run file's chunks, compressed while the twin ran (taken by
    /// [`write_run`](super::write_run); the file is the same without them).
    pub chunks_ahead: std::sync::Mutex<Option<BackgroundCompressor>>,
}

fn peak(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Condition, run and measure (no file written).
///
/// ```no_run
/// use shakebench::control::AttcSettings;
/// use shakebench::lab::{ControllerChoice, RunConfig, execute, write_run};
/// let cfg = RunConfig::new("kobe", "3story",
///     ControllerChoice::Attc(AttcSettings::default()), "kobe.h5")?;
/// let o = execute(&cfg)?;
/// println!("J2 {:.2} %", o.metrics.tracking.j2_nrmse_pct);
/// write_run(&cfg.out, &cfg, &o)?;
/// # Ok::<(), shakebench::lab::LabError>(())
/// ```
pub fn execute(cfg: &RunConfig) -> LabResult<RunOutcome> {
    execute_observed(cfg, None, &mut NoObserver)
}

/// As [`execute`], with design inputs already at hand (e.g. one identification shared by
/// several runs); `None` identifies (or reads `cfg.ident`) when the controller needs it.
pub fn execute_with(cfg: &RunConfig, design: Option<DesignInputs>) -> LabResult<RunOutcome> {
    execute_observed(cfg, design, &mut NoObserver)
}

/// As [`execute_with`], telling `observer` each phase and the samples as they are recorded
/// (progress bars, live viewers).
pub fn execute_observed(
    cfg: &RunConfig,
    design: Option<DesignInputs>,
    observer: &mut dyn Observer,
) -> LabResult<RunOutcome> {
    execute_observed_then(cfg, design, observer, measure_only).map(|(o, ())| o)
}

/// What ends a run once the twin has stopped: its metrics and peaks, and whatever else is
/// made from the data meanwhile (e.g. the run file's series, written while the metrics are
/// computed); it records the metrics' time in the phases.
pub(crate) type Finish<'a, T> = &'a mut dyn FnMut(
    &RunData,
    f64,
    &mut PhaseTimes,
    &mut Ahead,
) -> LabResult<(RunMetrics, RunPeaks, T)>;

/// What was made beside the twin while it ran, for the run's end: the compact run file's
/// chunks, and the reference's part of the metrics.
#[derive(Default)]
pub(crate) struct Ahead {
    pub chunks: Option<BackgroundCompressor>,
    pub reference: Option<ReferenceAnalysis>,
}

/// The plain ending: the metrics alone.
fn measure_only(
    data: &RunData,
    fs_hz: f64,
    phases: &mut PhaseTimes,
    ahead: &mut Ahead,
) -> LabResult<(RunMetrics, RunPeaks, ())> {
    let t = std::time::Instant::now();
    let (m, p) = measure_with(data, fs_hz, ahead.reference.as_ref())?;
    phases.metrics_s = t.elapsed().as_secs_f64();
    Ok((m, p, ()))
}

/// As [`execute_observed`], ending the run with `finish`.
pub(crate) fn execute_observed_then<T>(
    cfg: &RunConfig,
    design: Option<DesignInputs>,
    observer: &mut dyn Observer,
    mut finish: impl FnMut(
        &RunData,
        f64,
        &mut PhaseTimes,
        &mut Ahead,
    ) -> LabResult<(RunMetrics, RunPeaks, T)>,
) -> LabResult<(RunOutcome, T)> {
    let clock = std::time::Instant::now();
    let mut phases = PhaseTimes::default();
    let rec = load_record(&cfg.record)?;
    phases.load_s = clock.elapsed().as_secs_f64();
    let (reference, scale_reason) = fit_reference(&rec, &cfg.scene, &cfg.condition, cfg.fit_scale)?;
    let envelope = require_envelope(&cfg.scene, &cfg.record_name, &reference, cfg.force)?;
    let mut drive_notes = Vec::new();
    let drive = match &cfg.drive {
        Some((path, d)) => {
            d.check_matches(&reference, &cfg.record_name, &path.display().to_string())?;
            drive_notes = d.replay_notes(
                path,
                &cfg.scene,
                cfg.controller.name(),
                cfg.compensation.name(),
            );
            let r = d.as_reference(&reference);
            require_envelope(
                &cfg.scene,
                &format!("the drive {}", path.display()),
                &r,
                cfg.force,
            )?;
            Some(r)
        }
        None => None,
    };
    phases.condition_s = clock.elapsed().as_secs_f64() - phases.load_s;
    execute_reference_then(
        cfg,
        reference,
        scale_reason,
        drive,
        design,
        observer,
        phases,
        &mut finish,
    )
    .map(|(mut o, made)| {
        o.envelope = Some(envelope);
        o.record_notes = crate::records::record_notes(&rec, &cfg.condition);
        o.record_notes.extend(drive_notes);
        (o, made)
    })
}

/// The run of a conditioned, checked `target` (with `drive`, the controller is given the
/// drive instead, and tracking is still measured against `target`): design, twin, metrics.
/// `phases` carries the times of what came before.
pub fn execute_reference(
    cfg: &RunConfig,
    reference: Reference,
    scale_reason: String,
    drive: Option<Reference>,
    design: Option<DesignInputs>,
    observer: &mut dyn Observer,
    phases: PhaseTimes,
) -> LabResult<RunOutcome> {
    let mut finish = measure_only;
    execute_reference_then(
        cfg,
        reference,
        scale_reason,
        drive,
        design,
        observer,
        phases,
        &mut finish,
    )
    .map(|(o, ())| o)
}

/// As [`execute_reference`], ending the run with `finish`.
#[allow(clippy::too_many_arguments)]
fn execute_reference_then<T>(
    cfg: &RunConfig,
    reference: Reference,
    scale_reason: String,
    drive: Option<Reference>,
    design: Option<DesignInputs>,
    observer: &mut dyn Observer,
    mut phases: PhaseTimes,
    finish: Finish<'_, T>,
) -> LabResult<(RunOutcome, T)> {
    let clock = std::time::Instant::now();
    let mut last = clock.elapsed();
    let mut lap = || {
        let now = clock.elapsed();
        let d = (now - last).as_secs_f64();
        last = now;
        d
    };
    let td = std::time::Instant::now();
    let mut design_inputs = match design {
        Some(d) => Some(d),
        None if cfg.controller.needs_identification() => {
            observer.phase(&Phase::Identifying {
                from_file: cfg.ident.is_some(),
            });
            Some(prepare_for(cfg)?)
        }
        None => None,
    };
    let prepared = lap();
    if let Some(d) = design_inputs.as_ref().filter(|_| prepared > 1e-4) {
        phases.identify_s = d.acquire_s.min(prepared);
        phases.fit_s = (prepared - phases.identify_s).max(0.0);
    }
    let given = drive.as_ref().unwrap_or(&reference);
    if let Some(d) = design_inputs.as_mut() {
        if cfg.controller.designs_along_trajectory() {
            super::design_along(d, &reference);
        }
        if let Some(note) = super::low_band_note(&cfg.controller, d) {
            d.notes.push(note);
        }
        if let Some(note) = super::dp_left_open(d, given) {
            d.notes.push(note);
        }
    }
    let controller = build_controller(&cfg.controller, design_inputs.as_ref(), given)?;
    phases.design_s = lap();
    let design_time_s = td.elapsed().as_secs_f64();
    let first = twin_run(cfg, controller, &reference, given, observer, true)?;
    let fs_hz = reference.fs_hz;
    let mut ahead = Ahead {
        chunks: first.chunks,
        reference: first.analysis,
    };
    let mut wall_time_s = first.wall_time_s;
    let mut data = first.data;
    if drive.is_some() {
        restore_reference(&mut data, &reference);
    }
    phases.twin_s = lap();
    let (mut metrics, mut peaks, mut made) = finish(&data, fs_hz, &mut phases, &mut ahead)?;
    let (mut ctrl, mut stage_times) = (first.controller, first.stage_times);
    let mut loop_trial = None;
    let asked_j2 = metrics.tracking.j2_nrmse_pct;
    // A run given a drive (`bench iterate`'s) tracks what the drive was made for: no trial.
    let mut outlook = drive
        .is_none()
        .then(|| super::loop_trial::trial_outlook(cfg, design_inputs.as_ref(), &data, asked_j2))
        .flatten();
    if let Some((settings, row)) = outlook
        .as_deref()
        .and_then(|rows| super::loop_trial::trial_settings(cfg, rows, asked_j2))
    {
        lap();
        let tried = ControllerChoice::Attc(settings);
        let controller = build_controller(&tried, design_inputs.as_ref(), given)?;
        observer.phase(&Phase::LoopTrial {
            crossover_hz: row.crossover_hz,
        });
        let second = twin_run(cfg, controller, &reference, given, observer, false)?;
        wall_time_s += second.wall_time_s;
        phases.twin_s += lap();
        let mut trial_phases = phases;
        let mut trial_ahead = Ahead {
            chunks: None,
            reference: ahead.reference.take(),
        };
        let (m, p, t) = finish(&second.data, fs_hz, &mut trial_phases, &mut trial_ahead)?;
        phases.metrics_s += trial_phases.metrics_s;
        ahead.reference = trial_ahead.reference;
        let tried_j2 = m.tracking.j2_nrmse_pct;
        let keep = super::loop_trial::keeps_trial(asked_j2, &second.data.status, tried_j2);
        let asked_hz = match &cfg.controller {
            ControllerChoice::Attc(s) => s.feedback_crossover_hz,
            _ => f64::NAN,
        };
        loop_trial = Some(LoopTrial {
            asked_hz,
            asked_j2_pct: asked_j2,
            tried_hz: row.crossover_hz,
            predicted_j2_pct: row.predicted_j2_pct,
            tried_j2_pct: tried_j2,
            tried_status: second.data.status.name().to_string(),
            kept_hz: if keep { row.crossover_hz } else { asked_hz },
        });
        if keep {
            // The first run's chunks were compressed for its file, and its outlook is of
            // its loop, not this one's.
            ahead.chunks = None;
            outlook = None;
            (data, ctrl, stage_times) = (second.data, second.controller, second.stage_times);
            (metrics, peaks, made) = (m, p, t);
        }
    }
    if let (Some(t), Some(d)) = (&loop_trial, design_inputs.as_mut()) {
        d.notes.push(t.note());
    }
    let outcome = RunOutcome {
        reference,
        drive,
        scale_reason,
        envelope: None,
        record_notes: Vec::new(),
        metrics,
        peaks,
        design: ctrl.design(),
        design_inputs,
        data,
        wall_time_s,
        design_time_s,
        stage_times,
        phases,
        loop_trial,
        outlook,
        chunks_ahead: std::sync::Mutex::new(ahead.chunks),
    };
    Ok((outcome, made))
}

/// One tick loop of the twin under `controller`, given `given` (what tracking is measured
/// against is `reference`); `first`: the run's first, which analyses the reference for the
/// metrics and compresses the run file's chunks as they fill.
struct TwinRun {
    data: RunData,
    controller: Box<dyn crate::control::Controller>,
    stage_times: StageTimes,
    wall_time_s: f64,
    chunks: Option<BackgroundCompressor>,
    analysis: Option<ReferenceAnalysis>,
}

fn twin_run(
    cfg: &RunConfig,
    controller: Box<dyn crate::control::Controller>,
    reference: &Reference,
    given: &Reference,
    observer: &mut dyn Observer,
    first: bool,
) -> LabResult<TwinRun> {
    let mut twin = Twin::new(
        &cfg.scene,
        &TwinInit {
            fidelity: cfg.fidelity,
            seed: cfg.seed,
            fixed_leading: 0,
        },
    )?;
    twin.draw_noise_ahead();
    let t0 = std::time::Instant::now();
    observer.phase(&Phase::Running {
        ticks: reference.len() as u64,
        fs_hz: reference.fs_hz,
    });
    // The tick loop takes one core: the other compresses the run file's chunks as they
    // fill, and analyses the reference for the metrics.
    let mut chunks =
        (first && matches!(cfg.store, StorePolicy::Compact)).then(BackgroundCompressor::start);
    let inputs = RunInputs {
        twin,
        controller,
        fs_hz: reference.fs_hz,
        reference_acceleration: given.acceleration.clone(),
        reference_velocity: given.velocity.clone(),
        reference_displacement: given.displacement.clone(),
        ticks: reference.len() as u64,
        profile: cfg.profile,
        interlocks: Some(InterlockParams::from_scene(&cfg.scene)),
        interrupt: cfg.interrupt.clone(),
    };
    let (run, analysis) = std::thread::scope(|s| {
        // Without a thread (the system gives none) the metrics analyse the reference at
        // the end, as they would anyway.
        let analysis = first
            .then(|| {
                std::thread::Builder::new()
                    .name("reference-analysis".into())
                    .spawn_scoped(s, || {
                        ReferenceAnalysis::new(&reference.acceleration, reference.fs_hz)
                    })
                    .ok()
            })
            .flatten();
        let run = run_profiled(inputs, |d, done, total| {
            if let Some(b) = chunks.as_mut() {
                b.offer(&compact_series(d));
            }
            observer.progress(d, done, total)
        });
        (run, analysis.and_then(|a| a.join().ok()))
    });
    let (data, controller, stage_times) = run?;
    observer.phase(&Phase::RunDone);
    Ok(TwinRun {
        data,
        controller,
        stage_times,
        wall_time_s: t0.elapsed().as_secs_f64(),
        chunks,
        analysis,
    })
}

/// A run given a drive records the drive as its reference; the run file's reference is
/// the record's, what tracking is measured against.
fn restore_reference(data: &mut RunData, reference: &Reference) {
    let n = data.len();
    data.reference_acceleration = reference.acceleration[..n].to_vec();
    data.reference_displacement = reference.displacement[..n].to_vec();
}

/// The metrics and peaks of a run's data. Metrics are taken in the analysis bandwidth:
/// the measured acceleration through a zero-phase low-pass, as labs filter accelerometer
/// data before comparing. A completed run whose metrics are not finite is an error.
pub fn measure(data: &RunData, fs_hz: f64) -> LabResult<(RunMetrics, RunPeaks)> {
    measure_with(data, fs_hz, None)
}

/// [`measure`], with the reference's part of the metrics made ahead when `pre` is for the
/// run's reference (the numbers are the same either way).
pub(crate) fn measure_with(
    data: &RunData,
    fs_hz: f64,
    pre: Option<&ReferenceAnalysis>,
) -> LabResult<(RunMetrics, RunPeaks)> {
    let measured = lowpass_zero_phase(&data.table_acceleration, fs_hz, ANALYSIS_LOWPASS_HZ, 4);
    let tracking = tracking_metrics_with(&data.reference_acceleration, &measured, fs_hz, pre);
    let truth_j2 = j2_nrmse_pct(
        &data.reference_acceleration,
        &noise_free_reading(data, fs_hz),
    );
    if matches!(data.status, RunStatus::Completed)
        && let Some((name, v)) = non_finite_metric(&tracking)
    {
        // Say which: an accelerometer that read one value throughout (a table moving less
        // than one ADC step: a PID loop on a valve 230 × too small), or a diverged run.
        let first = data.table_acceleration.first().copied().unwrap_or(0.0);
        let constant = data.table_acceleration.iter().all(|a| *a == first);
        let why = if constant {
            let peak = data
                .table_acceleration_true
                .iter()
                .fold(0.0f64, |m, a| m.max(a.abs()));
            format!(
                "the accelerometer read {first} m/s² throughout: the table moved less than the transducer resolves (its true peak {peak:.2e} m/s²); check the controller and the valve's figures"
            )
        } else {
            "the run diverged without tripping".to_string()
        };
        return Err(LabError::NonFinite(format!(
            "metric {name} came out {v}: {why}; no run file written"
        )));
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
    let pressures = || {
        data.chamber_pressure_1
            .iter()
            .chain(&data.chamber_pressure_2)
    };
    let peaks = RunPeaks {
        actuator_displacement_m: peak(&data.actuator_displacement_true),
        actuator_force_n: peak(&data.actuator_force_true),
        valve_command_v: peak(&data.valve_command),
        table_acceleration_m_per_s2: peak(&data.table_acceleration_true),
        reference_acceleration_m_per_s2: peak(&data.reference_acceleration),
        chamber_pressure_max_pa: pressures().fold(f64::MIN, |m, v| m.max(*v)),
        chamber_pressure_min_pa: pressures().fold(f64::MAX, |m, v| m.min(*v)),
    };
    let metrics = RunMetrics {
        tracking,
        j2_nrmse_true_pct: truth_j2,
        displacement_rms_error_m: disp_err,
    };
    Ok((metrics, peaks))
}

/// The table acceleration as a noise-free accelerometer would report it: the truth
/// through the transducers' delay (their line starts at zero) and the analysis low-pass,
/// so that it differs from the measured series by the accelerometer's noise and ADC alone
/// and √(J2² − J2_noise-free²) is the sensor's share. (The undelayed truth leads what the
/// controller tracks by the delay: on the `white-noise` test with flow,dp it made the
/// figure 3.50 % beside a measured 1.65 %, the sensor's timing, not the table's tracking.)
fn noise_free_reading(data: &RunData, fs_hz: f64) -> Vec<f64> {
    let truth = &data.table_acceleration_true;
    let d = data.sensor_delay_samples.min(truth.len());
    let delayed: Vec<f64> = std::iter::repeat_n(0.0, d)
        .chain(truth[..truth.len() - d].iter().copied())
        .collect();
    lowpass_zero_phase(&delayed, fs_hz, ANALYSIS_LOWPASS_HZ, 4)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: "noise-free" must mean the accelerometer's reading without its noise, so that
    /// √(J2² − J2_noise-free²) is the sensor's share: a reading that is the truth one tick
    /// late, tracked exactly, is a perfect run both ways; the truth's lead over its reading
    /// (the sensor's timing) is not the table's error.
    #[test]
    fn noise_free_j2_is_the_reading_without_its_noise() {
        let fs = 4096.0;
        let n = 8 * 4096;
        let truth: Vec<f64> = (0..n)
            .map(|k| {
                let t = k as f64 / fs;
                let w = (std::f64::consts::PI * k as f64 / n as f64).sin().powi(2);
                w * ((std::f64::consts::TAU * 3.0 * t).sin()
                    + 0.5 * (std::f64::consts::TAU * 17.0 * t).sin())
            })
            .collect();
        let mut d = RunData::with_capacity(n, 0, fs);
        d.sensor_delay_samples = 1;
        d.table_acceleration = std::iter::once(0.0)
            .chain(truth[..n - 1].iter().copied())
            .collect();
        d.reference_acceleration = d.table_acceleration.clone();
        d.table_acceleration_true = truth;
        let (m, _) = measure(&d, fs).expect("finite metrics");
        assert!(
            m.tracking.j2_nrmse_pct < 0.05 && m.j2_nrmse_true_pct < 0.05,
            "J2 {} %, noise-free {} %",
            m.tracking.j2_nrmse_pct,
            m.j2_nrmse_true_pct
        );
        // Read as if the truth were on time, its one-tick lead (0.24 ms: 2π·17 Hz·τ = 2.6 %
        // of the 17 Hz part) would be counted: ≈ 1.2 % of σ(r).
        d.sensor_delay_samples = 0;
        let (lead, _) = measure(&d, fs).expect("finite metrics");
        assert!(
            (0.9..1.6).contains(&lead.j2_nrmse_true_pct),
            "{}",
            lead.j2_nrmse_true_pct
        );
    }
}
