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
//! Iterating at a reduced level L (`--level`) corrects against L·R and then runs the drive
//! scaled back by 1/L at full level, as a lab protects its specimen. An iteration whose J2
//! comes out above the last accepted one is rejected and retried from the last accepted
//! drive with half the gain, so the accepted drives never track worse; the next iteration
//! starts from the gain last accepted (a rejected run is a table test spent). A corrected
//! drive beyond the table's envelope is not run and counts as a rejected try. Each run has its own
//! sensor noise (the run seed plus the run's number), as a lab's repeated runs do.

use super::cache::prepare_for;
use super::config::RunConfig;
use super::design_inputs::DesignInputs;
use super::drive::Drive;
use super::envelope::{check_reference, fit_reference, require_envelope};
use super::execute::{PhaseTimes, RunOutcome, execute_reference};
use super::observer::NoObserver;
use super::run_file::write_run;
use super::tf::{ClosedLoopTf, TfOptions, closed_loop_tf_designed};
use super::{LabError, LabResult};
use crate::records::{Reference, baseline_correct, load_record};
use crate::signal::{irfft, next_fast_len, rfft};
use num_complex::Complex64;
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

/// 1/T interpolated on the FFT bins of a record (zero where it gets no correction: outside
/// T's band and where its coherence is low).
fn inverse_on_bins(tf: &ClosedLoopTf, min_coh: f64, bins: usize, df: f64) -> Vec<Complex64> {
    let f = &tf.frequency_hz;
    let mut out = vec![Complex64::new(0.0, 0.0); bins];
    if f.len() < 2 {
        return out;
    }
    let mut j = 0;
    for (k, o) in out.iter_mut().enumerate() {
        let fk = k as f64 * df;
        if fk < f[0] || fk > f[f.len() - 1] {
            continue;
        }
        while j + 2 < f.len() && f[j + 1] < fk {
            j += 1;
        }
        if tf.coherence_acceleration[j] < min_coh || tf.coherence_acceleration[j + 1] < min_coh {
            continue;
        }
        let w = ((fk - f[j]) / (f[j + 1] - f[j])).clamp(0.0, 1.0);
        let t = tf.acceleration[j] * (1.0 - w) + tf.acceleration[j + 1] * w;
        if t.norm() > 1e-6 {
            *o = t.inv();
        }
    }
    out
}

/// The accelerometer's noise density at rest on the correction's bins, |Q(f)|²/L smoothed
/// over 2 Hz, from the quiet start of a run (the table held before the record begins, its
/// first 80 % of the leading padding): what the corrections must not chase.
fn noise_floor(run: &RunOutcome, fs: f64, pre_pad_s: f64, nfft: usize) -> Option<Vec<f64>> {
    let l = ((0.8 * pre_pad_s * fs) as usize).min(run.data.len());
    if l < (fs * 0.5) as usize {
        return None;
    }
    let q = &run.data.table_acceleration[..l];
    let m = q.iter().sum::<f64>() / l as f64;
    let lq = next_fast_len(l);
    let mut buf: Vec<f64> = q.iter().map(|x| x - m).collect();
    buf.resize(lq, 0.0);
    let p: Vec<f64> = rfft(&buf).iter().map(|z| z.norm_sqr() / l as f64).collect();
    let smooth = smoothed(&p, ((2.0 * lq as f64 / fs) as usize).max(1));
    let dfq = fs / lq as f64;
    let bins = nfft / 2 + 1;
    Some(
        (0..bins)
            .map(|k| {
                let f = k as f64 * fs / nfft as f64;
                smooth[((f / dfq).round() as usize).min(smooth.len() - 1)]
            })
            .collect(),
    )
}

/// Centred moving average over `w` bins.
fn smoothed(p: &[f64], w: usize) -> Vec<f64> {
    let mut c = vec![0.0; p.len() + 1];
    for (i, x) in p.iter().enumerate() {
        c[i + 1] = c[i] + x;
    }
    (0..p.len())
        .map(|k| {
            let lo = k.saturating_sub(w / 2);
            let hi = (k + w / 2 + 1).min(p.len());
            (c[hi] - c[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// The drive corrected by `gain · E/T`, with exact integrals of the correction. The error
/// is tapered to zero over the first and last second (within the padding), and the
/// correction's velocity and displacement are brought to rest at both ends by the same
/// cubic baseline the conditioning uses, so the drive starts and ends at rest at mid stroke.
fn corrected(
    drive: &Reference,
    error: &[f64],
    inv_t: &[Complex64],
    gain: f64,
    nfft: usize,
    noise: Option<&[f64]>,
) -> Reference {
    let n = drive.len();
    let mut e = error.to_vec();
    let taper = ((drive.fs_hz * drive.pre_pad_s.min(1.0)) as usize)
        .min(n / 4)
        .max(1);
    for i in 0..taper {
        let w = 0.5 - 0.5 * (std::f64::consts::PI * i as f64 / taper as f64).cos();
        e[i] *= w;
        e[n - 1 - i] *= w;
    }
    e.resize(nfft, 0.0);
    let spec = rfft(&e);
    let df = drive.fs_hz / nfft as f64;
    // Wiener weight per bin, 1 − N/|E|² (|E|² smoothed over 0.5 Hz): bins where the error
    // is the accelerometer's noise are left alone, so the drive does not learn noise.
    let weight: Vec<f64> = match noise {
        Some(nf) => {
            let pe: Vec<f64> = spec.iter().map(|z| z.norm_sqr() / n as f64).collect();
            let pe = smoothed(&pe, ((0.5 / df) as usize).max(1));
            pe.iter()
                .zip(nf)
                .map(|(e, q)| {
                    if *e > 0.0 {
                        (1.0 - q / e).max(0.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        }
        None => vec![1.0; spec.len()],
    };
    let mut da = vec![Complex64::new(0.0, 0.0); spec.len()];
    let mut dv = da.clone();
    let mut dx = da.clone();
    for k in 1..spec.len() {
        let c = gain * weight[k] * spec[k] * inv_t[k];
        if c.norm() == 0.0 {
            continue;
        }
        let jw = Complex64::new(0.0, std::f64::consts::TAU * k as f64 * df);
        da[k] = c;
        dv[k] = c / jw;
        dx[k] = c / (jw * jw);
    }
    let crop = |d: &[Complex64]| irfft(d, nfft)[..n].to_vec();
    let (mut ca, mut cv, mut cx) = (crop(&da), crop(&dv), crop(&dx));
    baseline_correct(&mut ca, &mut cv, &mut cx, 1.0 / drive.fs_hz);
    let add = |base: &[f64], c: &[f64]| base.iter().zip(c).map(|(b, c)| b + c).collect();
    Reference {
        acceleration: add(&drive.acceleration, &ca),
        velocity: add(&drive.velocity, &cv),
        displacement: add(&drive.displacement, &cx),
        ..drive.clone()
    }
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
    std::fs::create_dir_all(dir).map_err(|source| LabError::File {
        context: format!("creating {}", dir.display()),
        source,
    })?;
    let rec = load_record(&cfg.record)?;
    let (full, scale_reason) = fit_reference(&rec, &cfg.scene, &cfg.condition, cfg.fit_scale)?;
    require_envelope(&cfg.scene, &cfg.record_name, &full, cfg.force)?;
    let design: DesignInputs = prepare_for(cfg)?;
    let tf = closed_loop_tf_designed(
        &cfg.scene,
        cfg.fidelity,
        &cfg.controller,
        &o.tf,
        Some(&design),
    )?;
    let interrupted = || {
        cfg.interrupt
            .as_ref()
            .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed))
    };
    let target = scaled(&full, o.level);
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
            let next = corrected(&drive, &error, &inv_t, gain, nfft, noise.as_deref());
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
            let mut r = row(i, o.level, gain, &out, path);
            let worse = r.j2_nrmse_pct > best.j2_nrmse_pct || r.status != "completed";
            if !worse || tries >= o.max_retries {
                r.accepted = !worse;
                rows.push(r.clone());
                each(&r, total);
                if !worse {
                    start_gain = gain;
                    drive = next;
                    error = error_of(&target, &out);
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
    d.write(&drive_path)?;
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
