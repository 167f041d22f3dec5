//! Several runs side by side: one record through several controllers on one specimen,
//! or one controller across specimens, with one reference for all (the smallest fitting
//! scale), each specimen identified once, one run file per run.

use super::cache::prepare_specimen;
use super::config::RunConfig;
use super::design_inputs::DesignInputs;
use super::envelope::{FIT_SAFETY_FACTOR, check_reference};
use super::execute::{RunMetrics, RunOutcome, execute_observed};
use super::observer::{Observer, Phase};
use super::run_file::write_run;
use super::{LabError, LabResult};
use crate::control::Compensation;
use crate::records::{condition, load_record};
use serde::Serialize;

/// One column of the comparison.
#[derive(Clone, Debug, Serialize)]
pub struct CompareColumn {
    pub lane: String,
    pub controller: String,
    pub specimen: String,
    pub file: String,
    pub status: String,
    pub scale: f64,
    pub metrics: RunMetrics,
    pub peak_stroke_m: f64,
    pub peak_force_n: f64,
    pub peak_command_v: f64,
    /// What limits this run, as `bench run` says it ([`super::run_diagnosis`]).
    pub diagnosis: Option<String>,
    /// A plain ATTC run's outlook on other loop crossovers ([`super::crossover_outlook`]).
    pub crossover_outlook: Option<Vec<super::CrossoverOutlook>>,
    /// The crossover it suggests, Hz, and what it says of it, as `bench run` does.
    pub suggested_crossover_hz: Option<f64>,
    pub crossover_note: Option<String>,
    /// The trial of another loop crossover this plain ATTC run made, and its sentence
    /// ([`super::LoopTrial`]).
    pub loop_trial: Option<super::LoopTrial>,
    pub loop_trial_note: Option<String>,
}

impl CompareColumn {
    /// The column of a finished run `o` of `cfg`, under the lane name `lane`.
    pub fn new(lane: String, cfg: &RunConfig, o: &RunOutcome) -> Self {
        let advice = super::crossover_advice(cfg, o);
        Self {
            lane,
            controller: cfg.controller.name().into(),
            specimen: cfg.scene.specimen.clone(),
            file: cfg.out.display().to_string(),
            status: o.data.status.name().into(),
            scale: o.reference.scale,
            metrics: o.metrics.clone(),
            peak_stroke_m: o.peaks.actuator_displacement_m,
            peak_force_n: o.peaks.actuator_force_n,
            peak_command_v: o.peaks.valve_command_v,
            diagnosis: super::run_diagnosis(cfg, o),
            suggested_crossover_hz: advice.suggested.map(|r| r.crossover_hz),
            crossover_note: advice.note,
            crossover_outlook: advice.outlook,
            loop_trial_note: o.loop_trial.as_ref().map(|t| t.note()),
            loop_trial: o.loop_trial.clone(),
        }
    }
}

/// The rows of the side-by-side table: label and one value per column.
pub fn table_rows(cols: &[CompareColumn]) -> Vec<(String, Vec<String>)> {
    let f = |label: &str, g: &dyn Fn(&CompareColumn) -> String| {
        (label.to_string(), cols.iter().map(g).collect::<Vec<_>>())
    };
    vec![
        f("specimen", &|c| c.specimen.clone()),
        f("controller", &|c| c.controller.clone()),
        f("status", &|c| c.status.clone()),
        f("scale", &|c| format!("{:.3}", c.scale)),
        f("J1 delay [ms]", &|c| {
            format!("{:.2}", c.metrics.tracking.j1_delay_ms)
        }),
        f("J2 NRMSE [%]", &|c| {
            format!("{:.2}", c.metrics.tracking.j2_nrmse_pct)
        }),
        f("J2 noise-free [%]", &|c| {
            format!("{:.2}", c.metrics.j2_nrmse_true_pct)
        }),
        f(
            "J2 by band <2 / 2–10 / 10–20 / 20–35 / >35 Hz [%]",
            &|c| {
                c.metrics
                    .tracking
                    .j2_band_pct
                    .iter()
                    .map(|b| format!("{b:.1}"))
                    .collect::<Vec<_>>()
                    .join(" / ")
            },
        ),
        f("J3 peak error [%]", &|c| {
            format!("{:.2}", c.metrics.tracking.j3_peak_error_pct)
        }),
        f("PGA error [%]", &|c| {
            format!("{:+.2}", c.metrics.tracking.pga_error_pct)
        }),
        f("PSD error 1–10 Hz [dB]", &|c| {
            format!("{:.2}", c.metrics.tracking.psd_error_db_1_10hz)
        }),
        f("PSD error 10–50 Hz [dB]", &|c| {
            format!("{:.2}", c.metrics.tracking.psd_error_db_10_50hz)
        }),
        f("RS ratio 1.3–33 Hz", &|c| {
            format!(
                "{:.2}–{:.2}",
                c.metrics.tracking.rs_ratio_min, c.metrics.tracking.rs_ratio_max
            )
        }),
        f("peak stroke [mm]", &|c| {
            format!("{:.2}", 1e3 * c.peak_stroke_m)
        }),
        f("peak force [kN]", &|c| {
            format!("{:.2}", c.peak_force_n / 1e3)
        }),
        f("peak command [V]", &|c| format!("{:.2}", c.peak_command_v)),
    ]
}

/// One reference for all runs: with `--scale fit` on any of them, the smallest passing
/// scale over their tables (× the safety factor), so every run gets the same motion.
pub fn common_scale(cfgs: &mut [(String, RunConfig)]) -> LabResult<()> {
    if !cfgs.iter().any(|(_, c)| c.fit_scale) {
        return Ok(());
    }
    let mut common = f64::INFINITY;
    for (_, c) in cfgs.iter() {
        let rec = load_record(&c.record)?;
        let r = condition(&rec, c.scene.control_rate_hz, &c.condition)?;
        common = common.min(check_reference(&c.scene, &r).max_scale);
    }
    for (_, c) in cfgs.iter_mut() {
        c.fit_scale = false;
        c.condition.scale *= FIT_SAFETY_FACTOR * common;
    }
    Ok(())
}

/// Identifications made once per specimen (and compensation) and shared by every run on
/// it (as a lab identifies a specimen once before a test series).
#[derive(Default)]
pub struct Designs {
    by_specimen: Vec<((String, Compensation), DesignInputs)>,
}

impl Designs {
    /// The design inputs for `cfg`'s specimen (identified with seed 1 the first time),
    /// or `None` when its controller needs none.
    pub fn for_run(
        &mut self,
        cfg: &RunConfig,
        observer: &mut dyn Observer,
    ) -> LabResult<Option<DesignInputs>> {
        if !cfg.controller.needs_identification() {
            return Ok(None);
        }
        if let Some((_, d)) = self
            .by_specimen
            .iter()
            .find(|((s, c), _)| *s == cfg.scene.specimen && *c == cfg.compensation)
        {
            return Ok(Some(d.clone()));
        }
        observer.phase(&Phase::Identifying { from_file: false });
        let d = prepare_specimen(cfg)?;
        self.by_specimen
            .push(((cfg.scene.specimen.clone(), cfg.compensation), d.clone()));
        Ok(Some(d))
    }
}

/// ```no_run
/// use shakebench::lab::{ControllerChoice, NoObserver, RunConfig, compare, table_rows};
/// let mut runs = Vec::new();
/// for c in ["attc", "dfcs"] {
///     let choice = ControllerChoice::from_name(c, 1.0 / 4096.0)?;
///     runs.push((c.to_string(), RunConfig::new("kobe", "3story", choice, format!("{c}.h5"))?));
/// }
/// for (label, values) in table_rows(&compare(&mut runs, &mut NoObserver)?) {
///     println!("{label}: {}", values.join(" | "));
/// }
/// # Ok::<(), shakebench::lab::LabError>(())
/// ```
///
/// Run every `(lane, config)` in turn, writing each run file, and return the columns of
/// the comparison. `observer` hears [`Phase::Lane`] before each run's phases.
pub fn compare(
    cfgs: &mut [(String, RunConfig)],
    observer: &mut dyn Observer,
) -> LabResult<Vec<CompareColumn>> {
    common_scale(cfgs)?;
    let mut designs = Designs::default();
    let mut cols = Vec::new();
    for (i, (lane, cfg)) in cfgs.iter().enumerate() {
        interrupted(cfg, "between the compared runs")?;
        observer.phase(&Phase::Lane {
            index: i,
            name: lane.clone(),
        });
        let design = designs.for_run(cfg, observer)?;
        let o: RunOutcome = execute_observed(cfg, design, observer)?;
        interrupted(cfg, "during a compared run")?;
        write_run(&cfg.out, cfg, &o)?;
        cols.push(CompareColumn::new(lane.clone(), cfg, &o));
    }
    Ok(cols)
}

/// An error if `cfg`'s interrupt flag is raised (`when` says where the work stopped).
pub fn interrupted(cfg: &RunConfig, when: &str) -> LabResult<()> {
    match &cfg.interrupt {
        Some(f) if f.load(std::sync::atomic::Ordering::SeqCst) => Err(LabError::Interrupted(
            format!("interrupted by a signal {when}; nothing was written under the requested name"),
        )),
        _ => Ok(()),
    }
}
