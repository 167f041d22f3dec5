//! What limits a finished run, as one sentence for `bench run` (and its `--json`): the
//! experiment layer reads the run's outcome through the pure readings of `diagnosis`, so
//! the CLI only prints.

use super::ControllerChoice;
use super::config::RunConfig;
use super::diagnosis::{
    block_motion_hint, high_frequency_content_hint, linear_design_hint, loop_noise_hint,
    share_above_35_hz_pct,
};
use super::dp_design::{DpDesignLimits, velocity_peak};
use super::execute::RunOutcome;

/// The run's diagnosis, first that applies: a free-standing block that moved (any
/// controller; that, not the table, is what it misses by), plain ATTC's miss that is the
/// table's (what limits it and what takes it out; DFCS's misses are its own loop's lag
/// and LVDT noise, which no compensation removes), a displacement loop's miss that is the
/// LVDT's noise it feeds back (DFCS), a miss above 35 Hz that is the record's
/// own content (any controller). `None` when nothing needs saying.
pub fn run_diagnosis(cfg: &RunConfig, o: &RunOutcome) -> Option<String> {
    let t = &o.metrics.tracking;
    let resonance = || {
        o.design_inputs
            .as_ref()
            .and_then(|d| velocity_peak(&d.frf, &DpDesignLimits::default()))
    };
    let plain_attc = cfg.compensation.is_none()
        && cfg.drive.is_none()
        && matches!(cfg.controller, ControllerChoice::Attc(_));
    block_motion_hint(
        &o.data.block_slip,
        &o.data.block_rotation,
        &o.data.block_uplift,
    )
    .or_else(|| {
        plain_attc
            .then(|| {
                linear_design_hint(
                    t.j2_nrmse_pct,
                    o.metrics.j2_nrmse_true_pct,
                    &t.j2_band_pct,
                    cfg.scene.stories() > 0 || cfg.scene.has_block(),
                    resonance(),
                )
            })
            .flatten()
    })
    .or_else(|| {
        let d = o.design_inputs.as_ref()?;
        let noise = o.design["lvdt_noise_table_acceleration_m_s2"].as_f64()?;
        let kp = o.design["pid"]["kp_v_per_m"].as_f64()?;
        let r = &o.reference.acceleration;
        let m = r.iter().sum::<f64>() / r.len().max(1) as f64;
        let sr = (r.iter().map(|v| (v - m).powi(2)).sum::<f64>() / r.len().max(1) as f64).sqrt();
        (sr > 0.0)
            .then(|| {
                loop_noise_hint(
                    t.j2_nrmse_pct,
                    100.0 * noise / sr,
                    noise,
                    d.lvdt_noise_m,
                    kp,
                )
            })
            .flatten()
    })
    .or_else(|| {
        high_frequency_content_hint(
            t.j2_nrmse_pct,
            &t.j2_band_pct,
            share_above_35_hz_pct(&o.reference.acceleration, o.reference.fs_hz),
            resonance().map(|(f, _)| f),
        )
    })
}
