//! One validated run: what to run, on which table, with which controller, and where the
//! run file goes (with the output-safety rules every command shares).

use super::controller::ControllerChoice;
use super::drive::Drive;
use super::{LabError, LabResult};
use crate::control::Compensation;
use crate::plant::Fidelity;
use crate::records::{ConditionParams, RecordSpec, resolve_record};
use crate::scene::{SceneParams, SceneSource, load_scene};
use crate::sim::RunStatus;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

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
    /// Set to stop the run with the controlled stop (the CLI sets it on SIGINT/SIGTERM).
    pub interrupt: Option<Arc<AtomicBool>>,
    /// How the run file stores its series.
    pub store: StorePolicy,
    /// The identification cache folder (`None`: identify every time); see
    /// [`prepare_cached`](super::prepare_cached).
    pub ident_cache: Option<PathBuf>,
    /// Pressure-based compensations on the controller's command (`--compensation`).
    pub compensation: Compensation,
    /// A drive to give the controller instead of the record (`--drive FILE`), checked
    /// against the conditioned record before the run.
    pub drive: Option<(PathBuf, Arc<Drive>)>,
    /// Let a plain ATTC run try the displacement-loop crossover its own error predicts
    /// lower, and keep it where it measures lower ([`LoopTrial`](super::LoopTrial)); off where
    /// the crossover was chosen (`--crossover-hz`).
    pub loop_trial: bool,
}

/// How a run file stores its series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StorePolicy {
    /// Every series as float32 (6e-8 relative: below every transducer's 16-bit ADC step),
    /// chunked, shuffled and deflated; `/time_s` stays float64.
    #[default]
    Compact,
    /// Every series as plain float64, as computed.
    Full,
}

impl StorePolicy {
    pub fn name(self) -> &'static str {
        match self {
            StorePolicy::Compact => "compact",
            StorePolicy::Full => "full",
        }
    }
}

/// The name a record spec runs under (`synthetic`, `synthetic-SEED`, `white-noise`,
/// `white-noise-SEED`, or the file's name).
pub fn record_name(spec: &RecordSpec) -> String {
    spec.name()
}

impl RunConfig {
    /// A run of `record` (as `bench run` names it: an alias, a file on the search path, a
    /// path, or `synthetic`) on the default table with `specimen` and `controller`, with
    /// every other setting as `bench run` defaults it (`--scale fit`, nonlinear plant, seed
    /// 1, whole record, 5 s padding, compact run file at `out`).
    ///
    /// ```
    /// use shakebench::lab::{ControllerChoice, RunConfig};
    /// use shakebench::control::AttcSettings;
    /// let cfg = RunConfig::new("synthetic", "1story",
    ///     ControllerChoice::Attc(AttcSettings::default()), "run.h5")?;
    /// assert_eq!(cfg.scene.specimen, "1story");
    /// assert!(cfg.fit_scale);
    /// # Ok::<(), shakebench::lab::LabError>(())
    /// ```
    pub fn new(
        record: &str,
        specimen: &str,
        controller: ControllerChoice,
        out: impl Into<PathBuf>,
    ) -> LabResult<Self> {
        let (scene, source) = load_scene("jhu", specimen, &[])?;
        let record_spec = resolve_record(record, None)?;
        Ok(Self {
            record_name: record_name(&record_spec),
            record: record_spec,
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
            store: StorePolicy::Compact,
            ident_cache: None,
            compensation: Compensation::NONE,
            drive: None,
            loop_trial: true,
        })
    }

    /// The run file's default name: `runs/RECORD_CONTROLLER_SPECIMEN.h5`.
    pub fn default_out(&self) -> PathBuf {
        PathBuf::from(format!(
            "runs/{}_{}_{}.h5",
            self.record_name,
            self.controller.name(),
            self.scene.specimen
        ))
    }
}

/// Refuse an output that is a directory, that is the input record, or (unless
/// `overwrite`) that exists already; checked before anything runs.
pub fn check_output(out: &Path, record: &RecordSpec, overwrite: bool) -> LabResult<()> {
    if out.is_dir() {
        return Err(LabError::InvalidInput(format!(
            "--out {}: is a directory; name the run file (e.g. {}/run.h5)",
            out.display(),
            out.display()
        )));
    }
    if let RecordSpec::File { path, .. } = record
        && let (Ok(a), Ok(b)) = (std::fs::canonicalize(path), std::fs::canonicalize(out))
        && a == b
    {
        return Err(LabError::InvalidInput(format!(
            "--out {}: is the input record; name another file",
            out.display()
        )));
    }
    if out.exists() && !overwrite {
        return Err(LabError::InvalidInput(format!(
            "--out {}: exists already; pass --overwrite to replace it",
            out.display()
        )));
    }
    require_writable(out)
}

/// Refuse an output the run could not write, before the run: its folder (or the nearest
/// folder of it that exists, the rest being made at write time) must take a new file.
/// `--out /proc/run.h5` ran the whole record and then failed to write it, exit 1.
fn require_writable(out: &Path) -> LabResult<()> {
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let Some(existing) = parent
        .ancestors()
        .find(|a| a.as_os_str().is_empty() || a.exists())
    else {
        return Ok(());
    };
    let existing = if existing.as_os_str().is_empty() {
        Path::new(".")
    } else {
        existing
    };
    let probe = existing.join(format!(".bench-write-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(LabError::InvalidInput(format!(
            "--out {}: cannot write in {} ({e}); name a file in a folder you can write",
            out.display(),
            existing.display()
        ))),
    }
}

/// Where a finished run is written: `out`, unless the run did not complete and `out`
/// holds a completed run — then beside it, `NAME.STATUS.h5`, so nothing completed is lost.
pub fn partial_out(out: &Path, status: &RunStatus) -> PathBuf {
    if matches!(status, RunStatus::Completed) || !out.exists() {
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
