//! Offline drive-file iteration, what a lab does before the real test (commercial
//! controllers' "online iteration"). The controller is designed once; each iteration runs
//! the twin with the current drive D_i, measures the acceleration error E_i = R − A_i
//! against the record R, and corrects the drive through the inverse of the measured
//! closed-loop acceleration FRF T (drive → table acceleration, a white-noise test of the
//! same controller on the same table):
//!
//!   D_{i+1}(f) = D_i(f) + G · W_i(f) · E_i(f) / T(f)   where T's coherence ≥ `min_coherence`,
//!
//! W_i = max(0, 1 − N/|E_i|²) a Wiener weight against the accelerometer's noise density N,
//! measured on the quiet start of the first run (the table held before the record);
//! with its velocity and displacement corrected by exact integration (÷ jω, ÷ −ω²).
//! From the second iteration on, T on each line where the runs' own changes are coherent
//! is the one they measure (ΔA/ΔD against the last accepted run, cross-spectra summed over
//! the runs): along the record's trajectory the table is not the test's (`correction.rs`).
//! Iterating at a reduced level L (`--level`) corrects against L·R and then runs the drive
//! scaled back by 1/L at full level, as a lab protects its specimen. An iteration whose J2
//! comes out above the last accepted one is rejected and retried from the last accepted
//! drive with half the gain, so the accepted drives never track worse; the next iteration
//! starts from the gain last accepted (a rejected run is a table test spent). A corrected
//! drive beyond the table's envelope is not run and counts as a rejected try. Each run has its own
//! sensor noise (the run seed plus the run's number), as a lab's repeated runs do.

use super::cache::prepare_for;
use super::config::RunConfig;
use super::correction::{RUNS_T_SMOOTHING_HZ, RunsFrf, corrected, inverse_on_bins, noise_floor};
use super::design_inputs::DesignInputs;
use super::drive::Drive;
use super::envelope::{accelerometer_floor, check_reference, fit_reference, require_envelope};
use super::execute::{PhaseTimes, RunOutcome, execute_reference};
use super::observer::NoObserver;
use super::run_file::write_run;
use super::tf::{ClosedLoopTf, TfOptions, closed_loop_tf_designed};
use super::{LabError, LabResult};
use crate::records::{Reference, load_record};
use crate::scene::SceneParams;
use crate::signal::next_fast_len;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Iteration settings.
#[derive(Clone, Debug, PartialEq)]
pub struct IterateOptions {
    /// Corrections to make.
    pub iterations: usize,
    /// Level the corrections are made at (1: full level).
    pub level: f64,
    /// Correction gain 0 < G ≤ 1.
    pub gain: f64,
    /// Lines of T below this coherence get no correction.
    pub min_coherence: f64,
    /// The white-noise test that measures T.
    pub tf: TfOptions,
    /// Retries with half the gain when an iteration tracks worse.
    pub max_retries: usize,
    /// Invert, on each line where the runs' changes are coherent, the T they measure
    /// (the plant along the record's own trajectory) instead of the white-noise test's.
    pub runs_frf: bool,
}

impl Default for IterateOptions {
    fn default() -> Self {
        Self {
            iterations: 3,
            level: 1.0,
            gain: DEFAULT_GAIN,
            min_coherence: 0.9,
            tf: TfOptions::default(),
            max_retries: 2,
            runs_frf: true,
        }
    }
}

/// Default correction gain (README, "Drive-file iteration": measured on the shared records).
pub const DEFAULT_GAIN: f64 = 0.8;

impl IterateOptions {
    pub fn validate(&self, fs: f64) -> LabResult<()> {
        let bad = |s: String| Err(LabError::InvalidInput(s));
        if !(1..=50).contains(&self.iterations) {
            return bad(format!(
                "--iterations {}: must be from 1 to 50",
                self.iterations
            ));
        }
        if !(self.level.is_finite() && self.level > 0.0 && self.level <= 1.0) {
            return bad(format!("--level {}: must be > 0 and ≤ 1", self.level));
        }
        if !(self.gain.is_finite() && self.gain > 0.0 && self.gain <= 1.0) {
            return bad(format!("--gain {}: must be > 0 and ≤ 1", self.gain));
        }
        if !(0.0..1.0).contains(&self.min_coherence) {
            return bad(format!(
                "coherence threshold {}: must be in [0, 1)",
                self.min_coherence
            ));
        }
        self.tf.validate(fs)
    }
}

/// One run of the iteration.
#[derive(Clone, Debug, Serialize)]
pub struct IterationRow {
    /// 0 is the record itself.
    pub iteration: usize,
    pub level: f64,
    /// Gain of the correction that made this drive (0 for iteration 0).
    pub gain: f64,
    pub accepted: bool,
    pub j2_nrmse_pct: f64,
    /// J2 of the noise-free table acceleration (what the table did; the measured J2 also
    /// holds the accelerometer's noise), %.
    pub j2_nrmse_true_pct: f64,
    pub j3_peak_error_pct: f64,
    pub j1_delay_ms: f64,
    /// Share of the corrected bins whose correction inverted the closed-loop FRF the runs
    /// measured (where their changes were coherent) instead of the white-noise test's, %.
    pub t_from_runs_pct: f64,
    pub status: String,
    pub out: PathBuf,
}

/// What an iteration produced.
pub struct IterateOutcome {
    pub rows: Vec<IterationRow>,
    /// The final drive at full level.
    pub drive: Drive,
    pub drive_path: PathBuf,
    /// The closed-loop FRF the corrections inverted.
    pub tf: ClosedLoopTf,
    /// Lines of T that took part (coherence above the threshold).
    pub corrected_lines: usize,
}

fn scaled(r: &Reference, k: f64) -> Reference {
    let m = |v: &[f64]| v.iter().map(|x| k * x).collect();
    Reference {
        acceleration: m(&r.acceleration),
        velocity: m(&r.velocity),
        displacement: m(&r.displacement),
        scale: r.scale * k,
        ..r.clone()
    }
}

/// Refuse a `--level` that puts the reference below what the accelerometer resolves: the
/// reduced-level runs would measure the transducer, not the table (`--level 1e-300` ran
/// into a NaN correlation and was reported as a diverged run).
fn require_readable_level(p: &SceneParams, full: &Reference, level: f64) -> LabResult<()> {
    let peak = full.acceleration.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    let floor = accelerometer_floor(p);
    if level * peak >= floor {
        return Ok(());
    }
    Err(LabError::InvalidInput(format!(
        "--level {level:e} puts the reference's peak at {:.2e} m/s², below what the accelerometer resolves ({floor:.2e} m/s²: its noise or one ADC step): the reduced-level runs would measure the transducer, not the table; the least level it reads is {:.2e}",
        level * peak,
        floor / peak.max(f64::MIN_POSITIVE)
    )))
}

/// Iterate the drive of `cfg`'s record; run files, the drive file and nothing else go to
/// `dir`. `each` hears every finished run (progress bars).
pub fn iterate(
    cfg: &RunConfig,
    o: &IterateOptions,
    dir: &Path,
    each: &mut dyn FnMut(&IterationRow, usize),
) -> LabResult<IterateOutcome> {
    o.validate(cfg.scene.control_rate_hz)?;
    if !cfg.controller.needs_identification() {
        return Err(LabError::InvalidInput(format!(
            "bench iterate: --controller {} has no identification to design from; iterate attc or dfcs",
            cfg.controller.name()
        )));
    }
    let rec = load_record(&cfg.record)?;
    let (full, scale_reason) = fit_reference(&rec, &cfg.scene, &cfg.condition, cfg.fit_scale)?;
    require_envelope(&cfg.scene, &cfg.record_name, &full, cfg.force)?;
    require_readable_level(&cfg.scene, &full, o.level)?;
    let target = scaled(&full, o.level);
    // Along the target's trajectory once, so the test of the closed loop and every run
    // use the one design.
    let mut design: DesignInputs = prepare_for(cfg)?;
    if cfg.controller.designs_along_trajectory() {
        super::design_along(&mut design, &target);
    }
    let tf = closed_loop_tf_designed(
        &cfg.scene,
        cfg.fidelity,
        &cfg.controller,
        &o.tf,
        Some(&design),
    )?;
    // Made once the inputs are known good: a refused iteration leaves no folder behind.
    std::fs::create_dir_all(dir).map_err(|source| LabError::File {
        context: format!("creating {}", dir.display()),
        source,
    })?;
    let interrupted = || {
        cfg.interrupt
            .as_ref()
            .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
    };
    let n = target.len();
    let nfft = next_fast_len(2 * n);
    let inv_t = inverse_on_bins(
        &tf,
        o.min_coherence,
        nfft / 2 + 1,
        target.fs_hz / nfft as f64,
    );
    let corrected_lines = tf
        .coherence_acceleration
        .iter()
        .filter(|c| **c >= o.min_coherence)
        .count();
    let total = o.iterations + 1 + usize::from(o.level < 1.0);
    let mut rows: Vec<IterationRow> = Vec::new();
    let run_one = |drive: &Reference,
                   target: &Reference,
                   label: String,
                   cfg: &RunConfig|
     -> LabResult<(RunOutcome, PathBuf)> {
        let name = format!("{} at level {}", cfg.record_name, drive.scale / full.scale);
        require_envelope(&cfg.scene, &name, drive, cfg.force)?;
        let out = execute_reference(
            cfg,
            target.clone(),
            scale_reason.clone(),
            Some(drive.clone()),
            Some(design.clone()),
            &mut NoObserver,
            PhaseTimes::default(),
        )?;
        let path = dir.join(format!("{label}.h5"));
        let run_cfg = RunConfig {
            out: path.clone(),
            ..cfg.clone()
        };
        write_run(&path, &run_cfg, &out)?;
        Ok((out, path))
    };
    let row = |i: usize, level: f64, gain: f64, o: &RunOutcome, path: PathBuf| IterationRow {
        iteration: i,
        level,
        gain,
        accepted: true,
        j2_nrmse_pct: o.metrics.tracking.j2_nrmse_pct,
        j2_nrmse_true_pct: o.metrics.j2_nrmse_true_pct,
        j3_peak_error_pct: o.metrics.tracking.j3_peak_error_pct,
        j1_delay_ms: o.metrics.tracking.j1_delay_ms,
        t_from_runs_pct: 0.0,
        status: o.data.status.name().to_string(),
        out: path,
    };
    // Iteration 0: the record itself.
    let mut drive = target.clone();
    // Every run has its own sensor noise (seed + run number), as a lab's runs do: the
    // corrections learn what repeats, not one noise record.
    let mut runs = 0u64;
    let mut next_cfg = || {
        runs += 1;
        RunConfig {
            seed: cfg.seed.wrapping_add(runs - 1),
            ..cfg.clone()
        }
    };
    let (first, path) = run_one(&drive, &target, "iteration-00".into(), &next_cfg())?;
    let mut best = row(0, o.level, 0.0, &first, path);
    let mut error = error_of(&target, &first);
    let noise = noise_floor(&first, target.fs_hz, target.pre_pad_s, nfft);
    rows.push(best.clone());
    each(&best, total);
    // The gain the last accepted correction used: an iteration starts from it, so a
    // table that needed half the gain once is not driven again with the full gain (on a
    // real table every rejected run is a test spent).
    let mut start_gain = o.gain;
    // T along the record's own trajectory, from every run's change (see `RunsFrf`).
    let mut runs_t = RunsFrf::new(nfft / 2 + 1);
    let runs_t_bins = ((RUNS_T_SMOOTHING_HZ * nfft as f64 / target.fs_hz) as usize).max(1);
    let bins_corrected = inv_t.iter().filter(|z| z.norm() > 0.0).count().max(1);
    let mut best_accel = first.data.table_acceleration.clone();
    for i in 1..=o.iterations {
        if interrupted() {
            return Err(LabError::Interrupted(format!(
                "bench iterate: interrupted before iteration {i}"
            )));
        }
        let mut gain = start_gain;
        let mut tries = 0;
        let mut improved = false;
        loop {
            let (inv, from_runs) = runs_t.inverse(&inv_t, runs_t_bins);
            let t_from_runs_pct = 100.0 * from_runs as f64 / bins_corrected as f64;
            let next = corrected(&drive, &error, &inv, gain, nfft, noise.as_deref());
            let label = if tries == 0 {
                format!("iteration-{i:02}")
            } else {
                format!("iteration-{i:02}-retry{tries}")
            };
            // A correction can ask for more than the table has (a record at --scale fit
            // sits at 90 % of a limit; the correction adds to it): that drive is not run,
            // and counts as a rejected try, so the smaller correction is tried next.
            let envelope = check_reference(&cfg.scene, &next);
            if !envelope.pass && !cfg.force {
                let r = IterationRow {
                    iteration: i,
                    level: o.level,
                    gain,
                    accepted: false,
                    j2_nrmse_pct: f64::NAN,
                    j2_nrmse_true_pct: f64::NAN,
                    j3_peak_error_pct: f64::NAN,
                    j1_delay_ms: f64::NAN,
                    t_from_runs_pct,
                    status: format!("beyond envelope: {}", binding_limits(&envelope)),
                    out: PathBuf::new(),
                };
                rows.push(r.clone());
                each(&r, total);
                if tries >= o.max_retries {
                    break;
                }
                gain *= 0.5;
                tries += 1;
                continue;
            }
            let (out, path) = run_one(&next, &target, label, &next_cfg())?;
            if o.runs_frf {
                runs_t.add(
                    &next.acceleration,
                    &out.data.table_acceleration,
                    &drive.acceleration,
                    &best_accel,
                    nfft,
                );
            }
            let mut r = IterationRow {
                t_from_runs_pct,
                ..row(i, o.level, gain, &out, path)
            };
            let worse = r.j2_nrmse_pct > best.j2_nrmse_pct || r.status != "completed";
            if !worse || tries >= o.max_retries {
                r.accepted = !worse;
                rows.push(r.clone());
                each(&r, total);
                if !worse {
                    start_gain = gain;
                    drive = next;
                    error = error_of(&target, &out);
                    best_accel = out.data.table_acceleration.clone();
                    best = r;
                    improved = true;
                }
                break;
            }
            r.accepted = false;
            rows.push(r.clone());
            each(&r, total);
            gain *= 0.5;
            tries += 1;
        }
        if !improved {
            // Every retry tracked worse: the drive has converged as far as this loop can
            // take it (further iterations would repeat the same runs).
            break;
        }
    }
    let full_drive = if o.level < 1.0 {
        let up = scaled(&drive, 1.0 / o.level);
        let up = Reference {
            scale: full.scale,
            ..up
        };
        let (out, path) = run_one(&up, &full, "full-level".into(), &next_cfg())?;
        let r = row(best.iteration + 1, 1.0, 0.0, &out, path);
        rows.push(r.clone());
        each(&r, total);
        up
    } else {
        drive
    };
    let accepted = rows
        .iter()
        .filter(|r| r.accepted && r.iteration > 0)
        .count();
    let d = Drive {
        iterations: accepted,
        ..Drive::from_reference(
            &Reference {
                scale: full.scale,
                ..full_drive
            },
            &cfg.record_name,
            cfg.controller.name(),
            cfg.compensation.name(),
        )
    };
    let drive_path = dir.join("drive.h5");
    d.write(&drive_path, &cfg.scene)?;
    Ok(IterateOutcome {
        rows,
        drive: d,
        drive_path,
        tf,
        corrected_lines,
    })
}

/// The limits a drive exceeds, each with its margin ("oil flow at load −19.1 %").
fn binding_limits(rep: &super::envelope::EnvelopeReport) -> String {
    rep.limits
        .iter()
        .filter(|l| !l.pass)
        .map(|l| format!("{} {:+.1} %", l.name, l.margin_pct))
        .collect::<Vec<_>>()
        .join(", ")
}

/// R − A with the measured (transducer) acceleration: what a lab has.
fn error_of(target: &Reference, o: &RunOutcome) -> Vec<f64> {
    let a = &o.data.table_acceleration;
    target
        .acceleration
        .iter()
        .zip(a.iter().chain(std::iter::repeat(&0.0)))
        .map(|(r, a)| r - a)
        .collect()
}
