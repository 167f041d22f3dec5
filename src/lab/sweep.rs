//! Records × controllers × specimens × seeds on all cores (rayon).
//!
//! Each specimen is identified once (seed 1, as a lab identifies a specimen once before a
//! test series) and every model-based controller of that specimen is designed from that
//! identification. Runs are independent (own twin, own noise streams from their seed), so
//! results do not depend on the thread count or on scheduling order: rows are collected in
//! job order and every run file is bit-identical whatever the thread count is (tested).

use super::cache::prepare_specimen;
use super::config::RunConfig;
use super::design_inputs::DesignInputs;
use super::execute::execute_with;
use super::run_file::write_run;
use super::{LabError, LabResult};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::Ordering;

/// One line of the summary.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    pub record: String,
    pub controller: String,
    pub specimen: String,
    pub seed: u64,
    pub status: String,
    pub scale: f64,
    pub j1_delay_ms: f64,
    pub j2_nrmse_pct: f64,
    /// J2 of the noise-free reading (see [`RunMetrics`](super::RunMetrics)), %.
    pub j2_nrmse_true_pct: f64,
    pub j3_peak_error_pct: f64,
    pub psd_error_db_10_50hz: f64,
    pub peak_stroke_m: f64,
    pub peak_force_n: f64,
    pub simulated_s: f64,
    pub wall_s: f64,
    pub file: String,
    /// Error message of a run that did not run (e.g. refused by the envelope check).
    pub error: String,
}

impl SweepRow {
    /// A row for a run that has not run (yet): labels, status `error`, no numbers.
    pub fn not_run(record: &str, controller: &str, specimen: &str, seed: u64) -> Self {
        Self {
            record: record.into(),
            controller: controller.into(),
            specimen: specimen.into(),
            seed,
            status: "error".into(),
            scale: f64::NAN,
            j1_delay_ms: f64::NAN,
            j2_nrmse_pct: f64::NAN,
            j2_nrmse_true_pct: f64::NAN,
            j3_peak_error_pct: f64::NAN,
            psd_error_db_10_50hz: f64::NAN,
            peak_stroke_m: f64::NAN,
            peak_force_n: f64::NAN,
            simulated_s: 0.0,
            wall_s: 0.0,
            file: String::new(),
            error: String::new(),
        }
    }
}

/// One run of a sweep: its configuration and which specimen's identification it uses.
#[derive(Clone, Debug)]
pub struct SweepJob {
    pub cfg: RunConfig,
    /// Index of the specimen (jobs with the same index share one identification).
    pub specimen: usize,
}

/// Follows a sweep from its worker threads.
pub trait SweepObserver: Sync {
    /// One specimen was identified.
    fn identified(&self) {}
    /// One run finished (or did not run).
    fn run_done(&self, _row: &SweepRow) {}
}

/// Observes nothing.
pub struct Quiet;
impl SweepObserver for Quiet {}

/// The largest thread count a sweep accepts on this machine: 4 × its cores (at least 4).
pub fn max_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (4 * cores).max(4)
}

/// ```no_run
/// use shakebench::lab::{ControllerChoice, Quiet, RunConfig, SweepJob, sweep, write_summaries};
/// let mut jobs = Vec::new();
/// for (i, spec) in ["bare", "3story"].iter().enumerate() {
///     for c in ["attc", "dfcs"] {
///         let choice = ControllerChoice::from_name(c, 1.0 / 4096.0)?;
///         let cfg = RunConfig::new("kobe", spec, choice, format!("out/{spec}_{c}.h5"))?;
///         jobs.push(SweepJob { cfg, specimen: i });
///     }
/// }
/// let (rows, threads) = sweep(&jobs, 0, &Quiet)?;
/// print!("{}", write_summaries("out".as_ref(), &rows)?);
/// # Ok::<(), shakebench::lab::LabError>(())
/// ```
///
/// Run `jobs` on `threads` threads (0: one per core), each run file written where its
/// config says; returns the rows in job order and the thread count used. A run that fails
/// is a row with its error, not a failed sweep.
pub fn sweep(
    jobs: &[SweepJob],
    threads: usize,
    observer: &dyn SweepObserver,
) -> LabResult<(Vec<SweepRow>, usize)> {
    if threads > max_threads() {
        return Err(LabError::InvalidInput(format!(
            "--threads {threads}: must be from 1 to {}",
            max_threads()
        )));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| LabError::InvalidInput(format!("--threads {threads}: {e}")))?;
    let used = pool.current_num_threads();
    let specimens = jobs.iter().map(|j| j.specimen + 1).max().unwrap_or(0);
    // Identification: one per specimen, in parallel.
    let designs: Vec<Option<DesignInputs>> = pool.install(|| {
        (0..specimens)
            .into_par_iter()
            .map(|si| -> LabResult<Option<DesignInputs>> {
                let Some(j) = jobs
                    .iter()
                    .find(|j| j.specimen == si && j.cfg.controller.needs_identification())
                else {
                    return Ok(None);
                };
                let d = prepare_specimen(&j.cfg)?;
                observer.identified();
                Ok(Some(d))
            })
            .collect::<LabResult<Vec<_>>>()
    })?;
    let rows = pool.install(|| {
        jobs.par_iter()
            .map(|j| {
                let row = run_job(&j.cfg, designs[j.specimen].clone());
                observer.run_done(&row);
                row
            })
            .collect()
    });
    Ok((rows, used))
}

/// Run one configuration (designed from `design`, or identifying when `None`) and write
/// its file; a run that fails is a row with its error.
pub(super) fn run_job(cfg: &RunConfig, design: Option<DesignInputs>) -> SweepRow {
    let mut row = SweepRow::not_run(
        &cfg.record_name,
        cfg.controller.name(),
        &cfg.scene.specimen,
        cfg.seed,
    );
    if cfg
        .interrupt
        .as_ref()
        .is_some_and(|f| f.load(Ordering::SeqCst))
    {
        row.status = "not run (interrupted)".into();
        return row;
    }
    let design = if cfg.controller.needs_identification() {
        design
    } else {
        None
    };
    let res = execute_with(cfg, design).and_then(|o| write_run(&cfg.out, cfg, &o).map(|_| o));
    match res {
        Ok(o) => {
            let m = &o.metrics.tracking;
            row.status = o.data.status.name().into();
            row.scale = o.reference.scale;
            row.j1_delay_ms = m.j1_delay_ms;
            row.j2_nrmse_pct = m.j2_nrmse_pct;
            row.j2_nrmse_true_pct = o.metrics.j2_nrmse_true_pct;
            row.j3_peak_error_pct = m.j3_peak_error_pct;
            row.psd_error_db_10_50hz = m.psd_error_db_10_50hz;
            row.peak_stroke_m = o.peaks.actuator_displacement_m;
            row.peak_force_n = o.peaks.actuator_force_n;
            row.simulated_s = o.data.len() as f64 / o.reference.fs_hz;
            row.wall_s = o.wall_time_s;
            row.file = cfg.out.display().to_string();
        }
        Err(e) => row.error = e.full_message(),
    }
    row
}

/// Write `summary.csv` and `summary.md` into `dir` (each through a temporary file and a
/// rename); returns the Markdown.
pub fn write_summaries(dir: &Path, rows: &[SweepRow]) -> LabResult<String> {
    let put = |name: &str, text: &str| {
        let path = dir.join(name);
        crate::io::write_atomic(&path, text).map_err(|source| LabError::File {
            context: format!("writing {}", path.display()),
            source,
        })
    };
    put("summary.csv", &csv(rows))?;
    let md = markdown(rows);
    put("summary.md", &md)?;
    Ok(md)
}

/// A record or specimen name (or path) as a safe file-name stem: the path's file stem,
/// with anything but letters, digits, `-`, `_` and `.` replaced by `_`.
pub fn file_label(name: &str) -> String {
    let stem = std::path::Path::new(name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| name.to_string());
    let clean: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if clean.is_empty() || clean.starts_with('.') {
        format!("r{clean}")
    } else {
        clean
    }
}

/// `summary.csv`: one line per run.
pub fn csv(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "record,controller,specimen,seed,status,scale,j1_delay_ms,j2_nrmse_pct,j2_nrmse_true_pct,j3_peak_error_pct,psd_error_db_10_50hz,peak_stroke_m,peak_force_n,simulated_s,file,error\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6e},{:.6e},{:.3},{},\"{}\"\n",
            r.record,
            r.controller,
            r.specimen,
            r.seed,
            r.status,
            r.scale,
            r.j1_delay_ms,
            r.j2_nrmse_pct,
            r.j2_nrmse_true_pct,
            r.j3_peak_error_pct,
            r.psd_error_db_10_50hz,
            r.peak_stroke_m,
            r.peak_force_n,
            r.simulated_s,
            run_file_name(&r.file),
            r.error.replace('"', "'")
        ));
    }
    s
}

/// The run file's name (the summary sits beside it): the same whether the run was made
/// here or collected from a cluster.
pub fn run_file_name(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Mean and sample standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = if v.len() > 1 {
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

/// `summary.md`: mean ± sample standard deviation over seeds per record, specimen and
/// controller, and the runs that did not run (no wall times: a sweep collected from a
/// cluster writes the same file, bit for bit).
pub fn markdown(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "| record | specimen | controller | runs | scale | J1 delay, ms | J2 NRMSE, % | J2 noise-free, % | J3 peak error, % | PSD error 10–50 Hz, dB |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut keys: Vec<(String, String, String)> = Vec::new();
    for r in rows {
        let k = (r.record.clone(), r.specimen.clone(), r.controller.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (rec, spec, ctrl) in keys {
        let g: Vec<&SweepRow> = rows
            .iter()
            .filter(|r| {
                r.record == rec && r.specimen == spec && r.controller == ctrl && r.error.is_empty()
            })
            .collect();
        // A case none of whose runs ran has no figures: a dash, not a mean of nothing.
        let col = |f: fn(&SweepRow) -> f64| {
            if g.is_empty() {
                return "—".to_string();
            }
            let (m, sd) = mean_sd(&g.iter().map(|r| f(r)).collect::<Vec<_>>());
            // One run has no spread to state: "± 0.00" would read as a measured one.
            if g.len() == 1 {
                format!("{m:.2}")
            } else {
                format!("{m:.2} ± {sd:.2}")
            }
        };
        let scale = g
            .first()
            .map_or_else(|| "—".to_string(), |r| format!("{:.3}", r.scale));
        s.push_str(&format!(
            "| {rec} | {spec} | {ctrl} | {} | {scale} | {} | {} | {} | {} | {} |\n",
            g.len(),
            col(|r| r.j1_delay_ms),
            col(|r| r.j2_nrmse_pct),
            col(|r| r.j2_nrmse_true_pct),
            col(|r| r.j3_peak_error_pct),
            col(|r| r.psd_error_db_10_50hz),
        ));
    }
    let failed: Vec<&SweepRow> = rows.iter().filter(|r| !r.error.is_empty()).collect();
    if !failed.is_empty() {
        s.push_str("\nRuns that did not run:\n\n");
        for r in failed {
            s.push_str(&format!(
                "- {} {} {} seed {}: {}\n",
                r.record,
                r.controller,
                r.specimen,
                r.seed,
                r.error.lines().last().unwrap_or("")
            ));
        }
    }
    let sim: f64 = rows.iter().map(|r| r.simulated_s).sum();
    s.push_str(&format!(
        "\n{} runs, {:.0} s simulated. Mean ± sample standard deviation over seeds (a case run once: its value).\n",
        rows.len(),
        sim,
    ));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ran(record: &str, seed: u64, j2: f64) -> SweepRow {
        SweepRow {
            status: "completed".into(),
            scale: 0.5,
            j1_delay_ms: 0.1,
            j2_nrmse_pct: j2,
            j2_nrmse_true_pct: j2,
            j3_peak_error_pct: 1.0,
            psd_error_db_10_50hz: 0.2,
            error: String::new(),
            ..SweepRow::not_run(record, "attc", "bare", seed)
        }
    }

    /// Why: a case run once has no spread; "± 0.00" read as a measured one (a lab's
    /// `--seeds 1` sweep). A case run on two seeds states its sample standard deviation.
    #[test]
    fn a_case_run_once_states_no_spread() {
        let md = markdown(&[ran("a", 1, 4.0), ran("b", 1, 3.0), ran("b", 2, 5.0)]);
        let row = |name: &str| {
            md.lines()
                .find(|l| l.starts_with(&format!("| {name} |")))
                .map(str::to_string)
                .unwrap_or_default()
        };
        assert!(
            row("a").contains("| 4.00 |") && !row("a").contains('±'),
            "{md}"
        );
        assert!(row("b").contains("| 4.00 ± 1.41 |"), "{md}");
    }
}
