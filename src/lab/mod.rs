//! The experiment as a library: identification protocol → fits and their quality gates →
//! design → run → metrics → closed-loop TF → compare → sweep, as functions over typed
//! configs and results. Pure of argument parsing and printing: the CLI turns arguments
//! into these configs, calls them and prints; progress bars and live viewers follow
//! through an [`Observer`].
//!
//! ```no_run
//! use shakebench::lab::{ControllerChoice, RunConfig, execute, write_run};
//! use shakebench::control::{AttcSettings, DfcsSettings};
//! for c in [ControllerChoice::Attc(AttcSettings::default()),
//!           ControllerChoice::Dfcs(DfcsSettings::default())] {
//!     let cfg = RunConfig::new("kobe", "3story", c, "run.h5")?;
//!     let o = execute(&cfg)?;
//!     println!("{}: J2 {:.2} %", cfg.controller.name(), o.metrics.tracking.j2_nrmse_pct);
//! }
//! # Ok::<(), shakebench::lab::LabError>(())
//! ```

mod adapted_ident;
mod cache;
mod centring;
mod compare;
mod compensated_ident;
mod config;
mod controller;
mod correction;
mod design_inputs;
mod diagnosis;
mod dp_design;
mod drive;
mod ensemble;
mod envelope;
mod error;
mod execute;
mod flow_design;
mod friction_design;
mod ident_file;
mod iterate;
mod loop_outlook;
mod loop_trial;
mod low_band_gain;
mod observer;
mod perf;
mod protocol;
mod run_diagnosis;
mod run_file;
mod schedule;
mod sweep;
mod tf;
mod trajectory;

pub use crate::signal::median;
pub use adapted_ident::{
    AVERAGE_ABOVE_FIT_ERROR, AVERAGE_KEEP_RATIO, AVERAGED_REALIZATIONS, Adapt, IDENT_LOAD_HALVINGS,
    IDENT_MAX_LOAD_SHARE, identify_adapted, identify_at_a_linear_level, load_share,
};
pub use cache::{
    cache_entry, cache_key, clear_cache, default_cache_dir, prepare_cached, prepare_for,
    prepare_specimen, prepare_with_cache,
};
pub use centring::{
    CENTRING_MIN_GAIN_MARGIN_DB, CENTRING_RESIZINGS, CENTRING_TARGET_GAIN_MARGIN_DB, CentringLoop,
    centring_loop,
};
pub use compare::{CompareColumn, Designs, common_scale, compare, interrupted, table_rows};
pub use compensated_ident::{CompensatedIdentification, identify_compensated};
pub use config::{RunConfig, StorePolicy, check_output, partial_out, record_name};
pub use controller::{
    ControllerChoice, ControllerFactory, DP_NOISE_MAX_SHARE_PCT, build_controller, dp_left_open,
    dp_noise_on,
};
pub use design_inputs::{
    DesignInputs, FIT_BAND_HZ, check_design_margins, fit_models, identification_quality, prepare,
    prepare_compensated,
};
pub use diagnosis::{
    HIGH_CONTENT_PCT, LINEAR_DESIGN_TARGET_PCT, RESONANCE_PEAK_RATIO, block_motion_hint,
    high_frequency_content_hint, linear_design_hint, loop_noise_hint, share_above_35_hz_pct,
};
pub use dp_design::{
    DP_DAMPS_BELOW_RATIO, DpDesign, DpDesignLimits, design_dp, dp_noise_acceleration, velocity_peak,
};
pub use drive::Drive;
pub use ensemble::{
    DesignMode, EnsembleOptions, EnsembleRow, EnsembleSummary, Stats, Vary, ensemble,
    ensemble_configs, ensemble_csv, ensemble_markdown, latin_hypercube, nominal_design, parse_vary,
    sample_scene, summarise,
};
pub use envelope::{
    EnvelopeReport, FIT_SAFETY_FACTOR, LimitCheck, binding_limit, check_reference, engineering,
    fit_reference, format_report, peak_load_fraction, require_envelope, valve_law_note,
};
pub use error::{LabError, LabResult};
pub use execute::{
    ANALYSIS_LOWPASS_HZ, PhaseTimes, RunMetrics, RunOutcome, RunPeaks, execute, execute_observed,
    execute_reference, execute_with, measure,
};
pub use flow_design::{
    FlowIdentification, FlowPath, LoadPressureFrf, OIL_COLUMN_OFFSET_STROKE,
    OIL_COLUMN_SEED_OFFSET, OilColumn, design_flow, flow_path, load_pressure_preview,
    oil_column_test,
};
pub use friction_design::{FrictionDesign, FrictionTestParams, design_friction};
pub use ident_file::{
    FIT_VERSION, fit_fingerprint, read_design_inputs, write_compensation, write_design_file,
    write_design_inputs, write_identification, write_model,
};
pub use iterate::{DEFAULT_GAIN, IterateOptions, IterateOutcome, IterationRow, iterate};
pub use loop_outlook::{
    CrossoverAdvice, CrossoverOutlook, OUTLOOK_CROSSOVERS_HZ, SUGGEST_BELOW_RATIO,
    crossover_advice, crossover_hint, crossover_outlook, suggested_crossover,
};
pub use loop_trial::{LoopTrial, TRIAL_BELOW_RATIO, TRIAL_KEEP_BELOW_RATIO};
pub use low_band_gain::{
    design_low_band_bias, low_band_bias_to_scale, low_band_note, low_band_scale, scale_low_band,
};
pub use observer::{Both, NoObserver, Observer, Phase};
pub use perf::{AllInTiming, time_all_in};
pub use protocol::{
    ALIGNMENT, COMPENSATED_AMPLITUDE_V, IDENT_SEED_OFFSET, Identification, IdentifyOptions,
    LVDT_SEED_OFFSET, PLAIN_AMPLITUDE_V, PLAIN_EMPHASIS_BELOW_HZ, PLAIN_EMPHASIS_GAIN, RestNoise,
    SETTLE_S, compensated, identify, measure_rest_noise,
};
pub use run_diagnosis::run_diagnosis;
pub use run_file::{execute_and_write, write_run};
pub use schedule::{
    AlongStroke, SCHEDULE_CLIP_SHARE, SCHEDULE_PASSES, ScheduledFeedforward, schedule_feedforward,
};
pub use sweep::{
    Quiet, SweepJob, SweepObserver, SweepRow, csv, file_label, markdown, max_threads,
    run_file_name, sweep, write_summaries,
};
pub use tf::{
    ClosedLoopTf, TfOptions, closed_loop_tf, closed_loop_tf_designed, white_reference,
    worst_deviation, write_tf,
};
pub use trajectory::{
    OFF_CENTRE_STROKE_SHARE, OffCentreFrf, TRAJECTORY_REFIT_ABOVE, TRAJECTORY_WEIGHT_ABOVE_HZ,
    TrajectoryDesign, TrajectoryMoments, design_along, frf_along, identify_off_centre,
    trajectory_moments,
};

/// What a command's results are made of, re-exported so the CLI and users need only this
/// layer: the controllers' settings and the `Controller` trait, measured FRFs and fitted
/// models, the plant's fidelity, the run's data and
/// status, the schedule's stages.
pub use crate::control::{
    AttcSettings, Compensation, ControlInput, ControlOutput, Controller, DfcsSettings, DpParams,
    PidParams, ReferenceSample, Sensed,
};
pub use crate::ident::{Frf, RationalModel, excitation_rms, model_at};
pub use crate::plant::{Fidelity, derived_figures};
pub use crate::sim::{RunData, RunStatus, STAGES, StageTimes};
