//! Arguments shared by several commands: scene selection, plant, store, controller,
//! Rerun streaming and the run options of the multi-run commands.

use clap::{Args, ValueEnum};
use std::path::PathBuf;

/// Scene selection shared by every command.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// Scene name (embedded: jhu) or path to a scene .toml (one that begins `extends = "jhu"`
    /// sets only the keys that differ).
    #[arg(long, default_value = "jhu")]
    pub scene: String,
    /// Specimen: bare, 1story, 3story, 3story-bw (yielding), block (free-standing), shear-N
    /// (generated, N = 1…100) or a path to a specimen .toml.
    #[arg(long, default_value = "bare")]
    pub specimen: String,
    /// Override a scene parameter by its JSON key (repeatable), e.g. --set table_mass_kg=700.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum PlantArg {
    Linear,
    Nonlinear,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum StoreArg {
    Compact,
    Full,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// Acceleration trajectory tracking control (the paper's method).
    Attc,
    /// Displacement feedback with command shaping (conventional baseline).
    Dfcs,
    /// Plain displacement PID on the doubly integrated reference.
    Pid,
}

/// Rerun streaming (live, during the run).
#[derive(Args, Debug, Clone)]
pub struct RerunArgs {
    /// Spawn a Rerun viewer (when `rerun` is on PATH) and stream the run to it live.
    #[arg(long)]
    pub rerun: bool,
    /// Stream to a running viewer [default: rerun+http://127.0.0.1:9876/proxy].
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    pub rerun_connect: Option<String>,
    /// Write the recording to FILE.rrd.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun_save: Option<PathBuf>,
    /// Displacement exaggeration of the 3D view.
    #[arg(long, default_value_t = 10.0)]
    pub exaggeration: f64,
    /// Sample rate of the viewer's time series, Hz (a divisor of the control rate; the run
    /// file keeps every tick) [default: the control rate's largest divisor ≤ 1024 Hz].
    #[arg(long)]
    pub rerun_rate_hz: Option<f64>,
}

impl Default for RerunArgs {
    /// No viewer, and the flags' defaults.
    fn default() -> Self {
        Self {
            rerun: false,
            rerun_connect: None,
            rerun_save: None,
            exaggeration: 10.0,
            rerun_rate_hz: None,
        }
    }
}

/// Run options shared by `sweep`, `compare` and `report`.
#[derive(Args, Debug, Clone)]
pub struct RecordArgs {
    /// Amplitude scale of the record, or `fit` (largest passing scale × 0.9).
    #[arg(long, default_value = "fit")]
    pub scale: String,
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub plant: PlantArg,
    /// Run file storage: compact (compressed; transducers at their ADC's precision) or
    /// full (plain float64 everything).
    #[arg(long, value_enum, default_value = "compact")]
    pub store: StoreArg,
    /// Window of the record to run, s (default: whole record).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Window start in the record, s.
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    /// Zero padding before and after the record, s.
    #[arg(long, default_value_t = 5.0)]
    pub pad: f64,
    /// Record search folder (before $SHAKEBENCH_RECORDS, records/, ../shared/records).
    #[arg(long = "record-dir")]
    pub record_dir: Option<PathBuf>,
    /// Identify afresh instead of reusing cached identifications (also:
    /// SHAKEBENCH_NO_CACHE=1).
    #[arg(long)]
    pub no_cache: bool,
    /// Compensations on the command, comma list: flow (valve flow linearisation from the
    /// measured load pressure), dp (high-passed ΔP feedback damping the oil column,
    /// designed from identification), friction (guide-friction feed-forward from a
    /// friction test and the identified flow path); `none` is the paper's method as it
    /// is. ATTC and DFCS.
    #[arg(long, default_value = "none", value_name = "LIST")]
    pub compensation: String,
}
