//! Arguments of the commands over several runs: sweep, compare, view, report, iterate.

use super::common::{ControllerArg, RecordArgs, RerunArgs, SceneArgs};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// Records, comma separated, or `all`: every record file in the first search folder
    /// that holds any (--record-dir, $SHAKEBENCH_RECORDS, records/, ../shared/records).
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
    /// Instead of running: write a manifest and a Slurm job-array script into DIR
    /// (`sbatch DIR/sweep.sbatch`, then `bench collect DIR`).
    #[arg(long, value_names = ["slurm", "DIR"], num_args = 2)]
    pub emit: Option<Vec<String>>,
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
    /// Compensation variants, comma separated, each in its own lane (with --controller,
    /// one --specimen): none, flow, dp, friction, flow+dp, flow+friction, …
    #[arg(long)]
    pub compensations: Option<String>,
    /// ATTC's displacement-loop crossover, Hz, for the ATTC lanes (default 0.3, with the
    /// loop trial `bench run` makes): that loop alone, no trial.
    #[arg(long, value_name = "HZ")]
    pub crossover_hz: Option<f64>,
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
    /// Sample rate of the viewer's time series, Hz (a divisor of the control rate)
    /// [default: the control rate's largest divisor ≤ 1024 Hz].
    #[arg(long)]
    pub rerun_rate_hz: Option<f64>,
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
pub struct IterateArgs {
    /// Record (as for `bench run`).
    pub record: String,
    /// Controller whose drive is iterated.
    #[arg(long, value_enum, default_value = "attc")]
    pub controller: ControllerArg,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub run: RecordArgs,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Corrections of the drive.
    #[arg(long, default_value_t = 3)]
    pub iterations: usize,
    /// Level the corrections are made at (e.g. 0.2), then the drive runs at full level.
    #[arg(long, default_value_t = 1.0)]
    pub level: f64,
    /// Correction gain 0 < G ≤ 1 [default: measured, see README].
    #[arg(long)]
    pub gain: Option<f64>,
    /// Where the closed-loop FRF T the corrections invert comes from.
    #[arg(long, value_enum, default_value = "runs")]
    pub tf_source: TfSourceArg,
    /// Reuse an identification file (made with the same --compensation).
    #[arg(long)]
    pub ident: Option<std::path::PathBuf>,
    /// Output folder: one run file per iteration and drive.h5.
    #[arg(long, default_value = "runs/iterate")]
    pub out: PathBuf,
    /// Also write a Rerun recording with each accepted iteration in its own lane.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun_save: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct EnsembleArgs {
    /// Record (as for `bench run`).
    pub record: String,
    #[arg(long, value_enum, default_value = "attc")]
    pub controller: ControllerArg,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub run: RecordArgs,
    /// A scene key and its range, `KEY=±P%` (about the nominal value) or `KEY=LO:HI`
    /// (repeatable; any numeric key of `scene show --json`).
    #[arg(long = "vary", value_name = "KEY=±P%|KEY=LO:HI", required = true)]
    pub vary: Vec<String>,
    /// Latin-hypercube samples.
    #[arg(long, default_value_t = 20)]
    pub samples: usize,
    /// Seed of the sampling (the runs' sensor noise uses --noise-seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Sensor-noise seed of every run (the same for every sample: only the table differs).
    #[arg(long, default_value_t = 1)]
    pub noise_seed: u64,
    /// nominal: design once on the nominal table's identification; each: re-identify
    /// every sampled table.
    #[arg(long, value_enum, default_value = "nominal")]
    pub design: DesignArg,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Instead of running: write a manifest and a Slurm job-array script into DIR
    /// (`sbatch DIR/ensemble.sbatch`, then `bench collect DIR`).
    #[arg(long, value_names = ["slurm", "DIR"], num_args = 2)]
    pub emit: Option<Vec<String>>,
    /// Output folder: one run file per sample, summary.csv, summary.md, summary.json and
    /// j2_vs_parameters.png.
    #[arg(long, default_value = "runs/ensemble")]
    pub out: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TfSourceArg {
    /// The white-noise test's, replaced on each line by what the iterations' own changes
    /// measure where those are coherent (the plant along the record's trajectory).
    Runs,
    /// The white-noise test's alone.
    Test,
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DesignArg {
    Nominal,
    Each,
}

#[derive(Args, Debug)]
pub struct TaskArgs {
    /// Folder written by `--emit slurm`.
    pub dir: PathBuf,
    /// This task's index (default: $SLURM_ARRAY_TASK_ID).
    #[arg(long)]
    pub task: Option<usize>,
    /// Number of tasks the manifest is split into (default: the manifest's).
    #[arg(long)]
    pub tasks: Option<usize>,
}

#[derive(Args, Debug)]
pub struct CollectArgs {
    /// Folder written by `--emit slurm`, after its tasks ran.
    pub dir: PathBuf,
    #[arg(long)]
    pub json: bool,
}
