//! What a user waits for: the whole run, phase by phase.

use super::config::RunConfig;
use super::design_inputs::prepare;
use super::execute::PhaseTimes;
use super::ident_file::write_design_inputs;
use super::observer::NoObserver;
use super::run_file::execute_and_write;
use super::{LabError, LabResult};
use crate::signal::median;
use serde::Serialize;

/// The all-in timing of one configuration.
#[derive(Clone, Debug, Serialize)]
pub struct AllInTiming {
    pub specimen: String,
    pub controller: String,
    pub record: String,
    /// Simulated seconds per run (the window with its padding).
    pub simulated_s: f64,
    /// Median per phase over the repetitions, s.
    pub phases_s: PhaseTimes,
    /// Median of the repetitions' totals, s.
    pub total_s: f64,
    /// Simulated seconds per wall second, all in (median total).
    pub real_time_factor: f64,
    /// A fresh identification and its fits (what a run without a file or cache adds), s.
    pub fresh_identification_s: f64,
    /// Every repetition's total, s.
    pub totals_s: Vec<f64>,
}

/// Time `cfg` all in, `repeat` times: identify once (timed, reported apart), store the
/// identification in `scratch`, then run with it as `--ident` does and write the run file
/// there each time. `cfg.out` and `cfg.ident` are replaced.
pub fn time_all_in(
    cfg: &RunConfig,
    repeat: usize,
    scratch: &std::path::Path,
) -> LabResult<AllInTiming> {
    if repeat == 0 {
        return Err(LabError::InvalidInput("--repeat 0: must be ≥ 1".into()));
    }
    std::fs::create_dir_all(scratch).map_err(|source| LabError::File {
        context: format!("creating {}", scratch.display()),
        source,
    })?;
    let mut cfg = cfg.clone();
    cfg.ident_cache = None;
    let t0 = std::time::Instant::now();
    let fresh = if cfg.controller.needs_identification() {
        let d = prepare(&cfg.scene, cfg.fidelity, cfg.seed, None)?;
        let fresh = t0.elapsed().as_secs_f64();
        let ident = scratch.join("ident.h5");
        let w = crate::io::H5Writer::create(&ident)?;
        write_design_inputs(&w, &d)?;
        w.commit()?;
        cfg.ident = Some(ident);
        fresh
    } else {
        0.0
    };
    cfg.out = scratch.join("run.h5");
    let mut runs = Vec::new();
    let mut simulated_s = 0.0;
    for _ in 0..repeat {
        let out = cfg.out.clone();
        let (o, _) = execute_and_write(&cfg, None, &mut NoObserver, |_| out.clone())?;
        simulated_s = o.data.len() as f64 / o.reference.fs_hz;
        runs.push(o.phases);
    }
    let _ = std::fs::remove_file(&cfg.out);
    let pick = |f: fn(&PhaseTimes) -> f64| median(&runs.iter().map(f).collect::<Vec<_>>());
    let phases_s = PhaseTimes {
        load_s: pick(|p| p.load_s),
        condition_s: pick(|p| p.condition_s),
        identify_s: pick(|p| p.identify_s),
        fit_s: pick(|p| p.fit_s),
        design_s: pick(|p| p.design_s),
        twin_s: pick(|p| p.twin_s),
        metrics_s: pick(|p| p.metrics_s),
        write_s: pick(|p| p.write_s),
    };
    let totals_s: Vec<f64> = runs.iter().map(PhaseTimes::total_s).collect();
    let total_s = median(&totals_s);
    Ok(AllInTiming {
        specimen: cfg.scene.specimen.clone(),
        controller: cfg.controller.name().to_string(),
        record: cfg.record_name.clone(),
        simulated_s,
        phases_s,
        total_s,
        real_time_factor: simulated_s / total_s.max(1e-12),
        fresh_identification_s: fresh,
        totals_s,
    })
}
