//! Arguments of the measuring commands: identify, tf, perf, check.

use super::common::{PlantArg, SceneArgs};
use clap::Args;
use std::path::PathBuf;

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
    /// Level of the valve excitation, V rms of a flat drive at the lines' base amplitude
    /// (the lines up to --emphasis's corner are driven harder) [default: the protocol's
    /// 0.25 V, 0.5 V with --compensation flow…].
    #[arg(long)]
    pub amplitude_v: Option<f64>,
    /// HZ:GAIN: the lines up to HZ are driven GAIN × (amplitude) harder than the rest, as a
    /// record drives the valve; 0:1 is a flat drive [default: the protocol's 5:8, a flat
    /// drive with --compensation flow…].
    #[arg(long, value_name = "HZ:GAIN")]
    pub emphasis: Option<String>,
    /// Realisations of the excitation (independent random phases), each --duration long;
    /// the FRFs are their mean, which averages out the table's periodic nonlinear
    /// distortion that one realisation's periods repeat [default: the protocol's 1, or 4
    /// where one realisation's fits miss by more than 0.08, as a run's identification does].
    #[arg(long)]
    pub realizations: Option<usize>,
    /// Gain of the centring displacement loop, V/m [default: the protocol's 20 V/m].
    #[arg(long)]
    pub loop_kp: Option<f64>,
    /// Where the identification is repeated off mid stroke, as a share of the measured
    /// stroke (the piston held at + and − it; a plain design weighs the three by its
    /// record's trajectory); 0: mid stroke only [default: the protocol's 0.4; none with
    /// --compensation].
    #[arg(long, value_name = "SHARE")]
    pub off_centre: Option<f64>,
    /// The run seed this identification is for: `bench run --seed N` identifies exactly
    /// as `bench identify --seed N` does.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Compensations designed while identifying, comma list of flow, dp, friction (flow
    /// runs an oil-column test and identifies again with its law closed; dp is designed
    /// from that identification and left open, since in a run it acts only on the load
    /// pressure's deviation from what the reference needs; friction runs its friction test);
    /// a run with the same --compensation designs from this file.
    #[arg(long, default_value = "none", value_name = "LIST")]
    pub compensation: String,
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
    /// Random-phase realisations of the reference, each run and their FRFs averaged (the
    /// best linear approximation: one realisation's TF also holds the nonlinear distortion
    /// it puts on each line, which the coherence cannot show).
    #[arg(long, default_value_t = 1)]
    pub realizations: usize,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Reuse an identification file.
    #[arg(long)]
    pub ident: Option<PathBuf>,
    /// Compensations on the command, comma list: flow (valve flow linearisation from the
    /// measured load pressure), dp (high-passed ΔP feedback damping the oil column,
    /// designed from identification), friction (guide-friction feed-forward from a
    /// friction test and the identified flow path); `none` is the paper's method as it
    /// is. ATTC and DFCS.
    #[arg(long, default_value = "none", value_name = "LIST")]
    pub compensation: String,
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
    /// Time the whole `bench run` instead of the tick: a record through load, condition
    /// and check, identification (from a file, as with --ident or a cache hit), design,
    /// twin, metrics and the run file, split by phase.
    #[arg(long)]
    pub all_in: bool,
    /// Record of `--all-in` (as `bench run` names it).
    #[arg(long, default_value = "kobe", requires = "all_in")]
    pub record: String,
    /// Window of `--all-in`'s record, s (0: the whole record).
    #[arg(long, default_value_t = 40.0, requires = "all_in")]
    pub duration: f64,
    /// Record search folder of `--all-in` (before $SHAKEBENCH_RECORDS, records/,
    /// ../shared/records).
    #[arg(long = "record-dir", visible_alias = "records", requires = "all_in")]
    pub record_dir: Option<PathBuf>,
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
    #[arg(long, visible_alias = "record-dir")]
    pub records: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}
