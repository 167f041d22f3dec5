//! Raw command-line arguments (clap derive).

use clap::{Args, Parser, Subcommand, ValueEnum};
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

/// Scene selection shared by every command.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    /// Scene name (embedded: jhu) or path to a scene .toml.
    #[arg(long, default_value = "jhu")]
    pub scene: String,
    /// Specimen: bare, 1story, 3story or a path to a specimen .toml.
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

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a ground-motion record through a controller on the twin.
    Run(RunArgs),
    /// Identify the open-loop FRFs (valve → displacement, valve → acceleration).
    Identify(IdentifyArgs),
    /// Closed-loop transfer functions of controllers (the paper's Fig 5).
    Tf(TfArgs),
    /// Real-time factor per specimen with a breakdown by schedule stage.
    Perf(PerfArgs),
    /// Pre-test envelope check: stroke, velocity, flow, force, pressure vs the table.
    Check(CheckArgs),
    /// Records × controllers × specimens × seeds in parallel, with a summary table.
    Sweep(SweepArgs),
    /// Several controllers (or specimens) on one record, side by side, in one recording.
    Compare(CompareArgs),
    /// Open a stored run file in the Rerun viewer (or save it as .rrd).
    View(ViewArgs),
    /// The paper's figures (Figs 4, 5, 6 and response spectra) with an index page.
    Report(ReportArgs),
    /// Scene inspection.
    Scene {
        #[command(subcommand)]
        action: SceneCommand,
    },
}

#[derive(Subcommand, Debug)]
pub enum SceneCommand {
    /// Print the resolved parameters and derived figures.
    Show {
        /// Scene name or path (default jhu).
        scene: Option<String>,
        #[arg(long, default_value = "bare")]
        specimen: String,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// One JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Record: synthetic[:SEED] (embedded, default), kobe, loma-prieta, a file name on the
    /// record search path, or a path to an AT2 / two-column file.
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
    #[arg(long)]
    pub records: Option<PathBuf>,
    /// PID proportional gain, V/m.
    #[arg(long)]
    pub kp: Option<f64>,
    /// PID integral gain, V/(m·s).
    #[arg(long)]
    pub ki: Option<f64>,
    /// PID derivative gain, V·s/m.
    #[arg(long)]
    pub kd: Option<f64>,
    /// Reuse an identification file (`bench identify --out FILE`) instead of identifying first.
    #[arg(long)]
    pub ident: Option<PathBuf>,
    /// Output HDF5 run file (default runs/RECORD_CONTROLLER_SPECIMEN.h5).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run file storage: compact (compressed; transducers at their ADC's precision) or
    /// full (plain float64 everything).
    #[arg(long, value_enum, default_value = "compact")]
    pub store: StoreArg,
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
    /// file keeps every tick).
    #[arg(long, default_value_t = 1024.0)]
    pub rerun_rate_hz: f64,
}

impl Default for RerunArgs {
    /// No viewer, and the flags' defaults.
    fn default() -> Self {
        Self {
            rerun: false,
            rerun_connect: None,
            rerun_save: None,
            exaggeration: 10.0,
            rerun_rate_hz: 1024.0,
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
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Records, comma separated.
    #[arg(long, default_value = "kobe,loma-prieta")]
    pub records: String,
    /// Controllers, comma separated.
    #[arg(long, default_value = "attc,dfcs")]
    pub controllers: String,
    /// Specimens, comma separated.
    #[arg(long, default_value = "bare,1story,3story")]
    pub specimens: String,
    /// Noise seeds per combination (1..=N).
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    #[arg(long, default_value = "jhu")]
    pub scene: String,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    #[command(flatten)]
    pub run: RecordArgs,
    /// Output folder: one HDF5 file per run, summary.csv and summary.md.
    #[arg(long, default_value = "runs/sweep")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Record (as for `bench run`).
    #[arg(default_value = "kobe")]
    pub record: String,
    /// Controllers, comma separated (one specimen).
    #[arg(long, default_value = "attc,dfcs")]
    pub controllers: String,
    /// One controller across several specimens (with --specimens).
    #[arg(long)]
    pub controller: Option<String>,
    /// Specimens, comma separated (with --controller).
    #[arg(long)]
    pub specimens: Option<String>,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub run: RecordArgs,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder for the per-run HDF5 files.
    #[arg(long, default_value = "runs/compare")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub rerun: RerunArgs,
}

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Run file(s) written by `bench run`, `compare` or `sweep`.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Save as .rrd instead of spawning a viewer.
    #[arg(long, value_name = "FILE.rrd")]
    pub save: Option<PathBuf>,
    /// Stream to a running viewer at ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    pub connect: Option<String>,
    #[arg(long, default_value_t = 10.0)]
    pub exaggeration: f64,
    /// Sample rate of the viewer's time series, Hz (a divisor of the control rate).
    #[arg(long, default_value_t = 1024.0)]
    pub rerun_rate_hz: f64,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// Records (default: kobe and loma-prieta).
    #[arg(default_values_t = ["kobe".to_string(), "loma-prieta".to_string()])]
    pub records: Vec<String>,
    /// Specimen.
    #[arg(long, default_value = "bare")]
    pub specimen: String,
    #[arg(long, default_value = "jhu")]
    pub scene: String,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    #[command(flatten)]
    pub run: RecordArgs,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "runs/report")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct IdentifyArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub plant: PlantArg,
    /// Excitation band LO:HI in Hz [default: the protocol's 0.1:200].
    #[arg(long)]
    pub band_hz: Option<String>,
    /// Excitation length, s, whole periods; the first ≥ 10 s are discarded [default: the
    /// protocol's 64 s, as every design inside run/tf/compare/report/sweep uses].
    #[arg(long)]
    pub duration: Option<f64>,
    /// Period of the excitation, s; sets the FRF resolution 1/period [default: the
    /// protocol's 16 s].
    #[arg(long)]
    pub period: Option<f64>,
    /// RMS of the valve excitation, V [default: the protocol's 0.5 V].
    #[arg(long)]
    pub amplitude_v: Option<f64>,
    /// Gain of the centring displacement loop, V/m [default: the protocol's 20 V/m].
    #[arg(long)]
    pub loop_kp: Option<f64>,
    /// The run seed this identification is for: `bench run --seed N` identifies exactly
    /// as `bench identify --seed N` does.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output HDF5 file.
    #[arg(long, default_value = "runs/identify.h5")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct TfArgs {
    /// Controller(s), comma separated: attc, dfcs, pid.
    #[arg(long, default_value = "attc")]
    pub controller: String,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub plant: PlantArg,
    /// Band of the white-noise reference acceleration, LO:HI Hz.
    #[arg(long, default_value = "0.3:80")]
    pub band_hz: String,
    /// RMS of the reference acceleration, m/s².
    #[arg(long, default_value_t = 1.0)]
    pub rms: f64,
    /// Period of the reference, s.
    #[arg(long, default_value_t = 4.0)]
    pub period: f64,
    /// Number of periods (first and last discarded).
    #[arg(long, default_value_t = 6)]
    pub periods: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Reuse an identification file.
    #[arg(long)]
    pub ident: Option<PathBuf>,
    #[arg(long, default_value = "runs/tf.h5")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct PerfArgs {
    /// Specimens, comma separated.
    #[arg(long, default_value = "bare,1story,3story")]
    pub specimens: String,
    /// Controller: attc, dfcs or pid.
    #[arg(long, default_value = "attc")]
    pub controller: String,
    #[arg(long, default_value = "jhu")]
    pub scene: String,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Simulated seconds per specimen (synthetic motion).
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Timed repetitions per specimen; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub repeat: usize,
    /// Also time each run while streaming it to a .rrd (Rerun's extra cost).
    #[arg(long)]
    pub rerun: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Record (as for `bench run`).
    #[arg(default_value = "synthetic")]
    pub record: String,
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Amplitude scale, or `fit`.
    #[arg(long, default_value = "1")]
    pub scale: String,
    #[arg(long)]
    pub duration: Option<f64>,
    #[arg(long, default_value_t = 0.0)]
    pub start: f64,
    /// High-pass corner of the conditioning, Hz (as for `bench run`).
    #[arg(long, default_value_t = 0.1)]
    pub highpass_hz: f64,
    /// Zero padding before and after, s (as for `bench run`).
    #[arg(long, default_value_t = 5.0)]
    pub pad: f64,
    #[arg(long)]
    pub records: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}
