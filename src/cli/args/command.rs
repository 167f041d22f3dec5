//! The command line: the commands and `bench run`'s arguments.

use super::common::{ControllerArg, PlantArg, RerunArgs, SceneArgs, StoreArg};
use super::measure::{CheckArgs, IdentifyArgs, PerfArgs, TfArgs};
use super::series::{
    CollectArgs, CompareArgs, EnsembleArgs, IterateArgs, ReportArgs, SweepArgs, TaskArgs, ViewArgs,
};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "bench",
    version,
    about = "shakebench: a digital twin of a servo-hydraulic shake table with its specimen"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
/// Numeric options take a negative value as a value (`--scale -1`), so that it is refused
/// with its limit instead of read as an unknown flag.
pub enum Command {
    /// Run a ground-motion record through a controller on the twin.
    #[command(allow_negative_numbers = true)]
    Run(RunArgs),
    /// Identify the open-loop FRFs (valve → displacement, valve → acceleration).
    #[command(allow_negative_numbers = true)]
    Identify(IdentifyArgs),
    /// Closed-loop transfer functions of controllers (the paper's Fig 5).
    #[command(allow_negative_numbers = true)]
    Tf(TfArgs),
    /// Real-time factor per specimen with a breakdown by schedule stage.
    #[command(allow_negative_numbers = true)]
    Perf(PerfArgs),
    /// Pre-test envelope check: stroke, velocity, flow, force, pressure vs the table.
    #[command(allow_negative_numbers = true)]
    Check(CheckArgs),
    /// Records × controllers × specimens × seeds in parallel, with a summary table.
    #[command(allow_negative_numbers = true)]
    Sweep(SweepArgs),
    /// Several controllers (or specimens) on one record, side by side, in one recording.
    #[command(allow_negative_numbers = true)]
    Compare(CompareArgs),
    /// Open a stored run file in the Rerun viewer (or save it as .rrd).
    View(ViewArgs),
    /// The paper's figures (Figs 4, 5, 6 and response spectra) with an index page.
    #[command(allow_negative_numbers = true)]
    Report(ReportArgs),
    /// Offline drive-file iteration: correct the drive through the inverse closed-loop FRF
    /// until the table tracks the record (replay with `bench run --drive`).
    #[command(allow_negative_numbers = true)]
    Iterate(IterateArgs),
    /// Robustness: a controller on Latin-hypercube samples of the table's parameters.
    #[command(allow_negative_numbers = true)]
    Ensemble(EnsembleArgs),
    /// Run one task's share of an emitted manifest (what each Slurm array task calls).
    Task(TaskArgs),
    /// Merge the runs of an emitted manifest into the summary a local run writes.
    Collect(CollectArgs),
    /// Scene inspection.
    Scene {
        #[command(subcommand)]
        action: SceneCommand,
    },
    /// The identification cache (runs without --ident reuse an identification of the same
    /// table, plant, seed and protocol).
    Cache {
        #[command(subcommand)]
        action: CacheCommand,
    },
}

#[derive(Subcommand, Debug)]
pub enum CacheCommand {
    /// Print the cache folder and its entries.
    Show,
    /// Remove every cached identification.
    Clear,
}

#[derive(Subcommand, Debug)]
pub enum SceneCommand {
    /// Print the resolved parameters and derived figures.
    Show {
        /// Scene name or path (default jhu).
        scene: Option<String>,
        /// The same as the positional SCENE, as every other command takes it.
        #[arg(long = "scene", value_name = "NAME|FILE", conflicts_with = "scene")]
        scene_flag: Option<String>,
        #[arg(long, default_value = "bare")]
        specimen: String,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// One JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    /// Record: synthetic[:SEED] (embedded earthquake-like motion, default), white-noise[:SEED]
    /// (embedded 0.5–30 Hz broadband test), kobe, loma-prieta, a file name on the record
    /// search path (extension optional), or a path to an AT2 / two-column file.
    #[arg(default_value = "synthetic")]
    pub record: String,
    /// Controller: the paper's ATTC (designed from identification), DFCS, or a plain PID.
    #[arg(long, value_enum, default_value = "attc")]
    pub controller: ControllerArg,
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Amplitude scale of the record, or `fit` (largest scale passing the pre-test check ×
    /// 0.9). An explicit scale beyond the envelope is refused (exit 3) unless --force.
    #[arg(long, default_value = "fit")]
    pub scale: String,
    /// Run even if the pre-test envelope check fails.
    #[arg(long)]
    pub force: bool,
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub plant: PlantArg,
    /// Sensor-noise seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Window of the record to run, s (default: whole record).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Window start in the record, s.
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    /// High-pass corner of the conditioning, Hz.
    #[arg(long, default_value_t = 0.1)]
    pub highpass_hz: f64,
    /// Zero padding before and after the record, s.
    #[arg(long, default_value_t = 5.0)]
    pub pad: f64,
    /// Record search folder (before $SHAKEBENCH_RECORDS, records/, ../shared/records).
    #[arg(long, visible_alias = "record-dir")]
    pub records: Option<PathBuf>,
    /// PID proportional gain, V/m (`--controller pid` only).
    #[arg(long)]
    pub kp: Option<f64>,
    /// PID integral gain, V/(m·s) (`--controller pid` only).
    #[arg(long)]
    pub ki: Option<f64>,
    /// PID derivative gain, V·s/m (`--controller pid` only).
    #[arg(long)]
    pub kd: Option<f64>,
    /// ATTC's displacement-loop crossover, Hz (default 0.3, the paper's drift-holding
    /// loop); a run of plain ATTC predicts, from its own error, what other crossovers
    /// would give (`crossover_outlook` in --json). Without this flag, where one is predicted
    /// ≥ 1 % lower (a quiet LVDT), the run tries it on the same reference and seed and keeps
    /// the lower run (`loop_trial` in --json); with it, that loop alone.
    #[arg(long, value_name = "HZ")]
    pub crossover_hz: Option<f64>,
    /// Reuse an identification file (`bench identify --out FILE`) instead of identifying first.
    #[arg(long)]
    pub ident: Option<PathBuf>,
    /// Compensations on the command, comma list: flow (valve flow linearisation from the
    /// measured load pressure), dp (high-passed ΔP feedback damping the oil column,
    /// designed from identification), friction (guide-friction feed-forward from a
    /// friction test and the identified flow path); `none` is the paper's method as it
    /// is. ATTC and DFCS.
    #[arg(long, default_value = "none", value_name = "LIST")]
    pub compensation: String,
    /// Give the controller an iterated drive (`bench iterate … --out DIR` → DIR/drive.h5)
    /// instead of the record; refused if it was made for another record, scale or rate.
    #[arg(long, value_name = "FILE")]
    pub drive: Option<PathBuf>,
    /// Output HDF5 run file (default runs/RECORD_CONTROLLER_SPECIMEN.h5).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run file storage: compact (compressed; transducers at their ADC's precision) or
    /// full (plain float64 everything).
    #[arg(long, value_enum, default_value = "compact")]
    pub store: StoreArg,
    /// Identify afresh instead of reusing a cached identification of the same table
    /// (also: SHAKEBENCH_NO_CACHE=1).
    #[arg(long)]
    pub no_cache: bool,
    /// Replace an existing file named by --out (an interrupted or tripped run never
    /// replaces a completed one: it is written beside it instead).
    #[arg(long)]
    pub overwrite: bool,
    /// One JSON object on stdout instead of the human summary.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub rerun: RerunArgs,
}
