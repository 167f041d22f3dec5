//! The run file (schema in README.md "Run files"), written through `io`'s HDF5 writer:
//! a temporary file, fsync'd, renamed into place.

use super::LabResult;
use super::config::{RunConfig, StorePolicy};
use super::design_inputs::DesignInputs;
use super::execute::{ANALYSIS_LOWPASS_HZ, RunOutcome, execute_observed_then, measure_with};
use super::ident_file::write_design_inputs;
use super::observer::Observer;
use crate::io::{CompactSeries, H5Writer, Precompressed};
use crate::sim::{RunData, RunStatus};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Write a run file.
pub fn write_run(path: &Path, cfg: &RunConfig, o: &RunOutcome) -> LabResult<()> {
    let w = H5Writer::create(path)?;
    let ahead = o
        .chunks_ahead
        .lock()
        .ok()
        .and_then(|mut g| g.take())
        .map(|b| b.finish());
    write_series(&w, cfg.store, &o.data, ahead)?;
    write_rest(&w, cfg, o)?;
    w.commit()?;
    Ok(())
}

/// Run, and write the run file while the metrics are computed (they need only the data;
/// the file's series need nothing else): what `bench run` does. `out` names the file
/// from the run's status. Returns the outcome and the file written; the outcome's
/// `write_s` is the time the file took beyond the metrics.
pub fn execute_and_write(
    cfg: &RunConfig,
    design: Option<DesignInputs>,
    observer: &mut dyn Observer,
    out: impl Fn(&RunStatus) -> PathBuf,
) -> LabResult<(RunOutcome, PathBuf)> {
    let store = cfg.store;
    let mut started = None;
    let (mut o, (w, path)) =
        execute_observed_then(cfg, design, observer, |d, fs, phases, ahead| {
            let path = out(&d.status);
            let t = Instant::now();
            let chunks = ahead.chunks.take();
            let pre = ahead.reference.as_ref();
            let (measured, written) = rayon::join(
                || {
                    let t = Instant::now();
                    measure_with(d, fs, pre).map(|m| (m, t.elapsed().as_secs_f64()))
                },
                || -> LabResult<H5Writer> {
                    let w = H5Writer::create(&path)?;
                    write_series(&w, store, d, chunks.map(|a| a.finish()))?;
                    Ok(w)
                },
            );
            let ((metrics, peaks), metrics_s) = measured?;
            let w = written?;
            phases.metrics_s = metrics_s;
            started = Some(t);
            Ok((metrics, peaks, (w, path)))
        })?;
    write_rest(&w, cfg, &o)?;
    w.commit()?;
    let both = started.map_or(0.0, |t| t.elapsed().as_secs_f64());
    o.phases.write_s = (both - o.phases.metrics_s).max(0.0);
    Ok((o, path))
}

/// The series: `/time_s` and every column and matrix, with the time axis attached.
fn write_series(
    w: &H5Writer,
    store: StorePolicy,
    d: &RunData,
    ahead: Option<Precompressed>,
) -> LabResult<()> {
    w.vector("/time_s", &d.time_s(), "s")?;
    match store {
        StorePolicy::Full => {
            for (path, units, col) in d.columns() {
                w.vector(path, col, units)?;
            }
            for (path, units, rows) in d.matrices() {
                w.matrix(path, rows, d.len(), units)?;
            }
        }
        // All series at once, so their chunks compress on every core together, with
        // those compressed while the twin ran.
        StorePolicy::Compact => w.compact_with(&compact_series(d), ahead)?,
    }
    // A block's series, when the specimen is one.
    for (path, units, col) in d.block_columns() {
        if col.is_empty() {
            continue;
        }
        match store {
            StorePolicy::Full => w.vector(path, col, units)?,
            StorePolicy::Compact => w.vector_compact(path, col, units)?,
        }
    }
    // /time_s is the time axis of every series (dimension 1 of the floors × samples ones).
    let mut axes: Vec<(&str, u32)> = d.columns().iter().map(|(p, _, _)| (*p, 0)).collect();
    if !d.is_empty() {
        axes.extend(d.matrices().iter().map(|(p, _, _)| (*p, 1)));
    }
    w.attach_scale("/time_s", "time", &axes)?;
    Ok(())
}

/// Everything but the series: identity, status, metrics, design, drive.
fn write_rest(w: &H5Writer, cfg: &RunConfig, o: &RunOutcome) -> LabResult<()> {
    let d = &o.data;
    let p = &cfg.scene;
    w.attr_str("/", "record", &cfg.record_name)?;
    w.attr_str("/", "record_source", &o.reference.source)?;
    w.attr_str("/", "record_description", &o.reference.description)?;
    w.attr_str("/", "controller", cfg.controller.name())?;
    w.attr_str("/", "specimen", &p.specimen)?;
    w.attr_str("/", "scene", &p.scene)?;
    w.attr_str("/", "plant", cfg.fidelity.name())?;
    w.attr_f64("/", "scale", o.reference.scale)?;
    w.attr_str("/", "scale_reason", &o.scale_reason)?;
    w.attr_u64("/", "seed", cfg.seed)?;
    w.attr_f64("/", "control_rate_hz", p.control_rate_hz)?;
    w.attr_str("/", "shakebench_version", crate::VERSION)?;
    w.attr_str("/", "status", d.status.name())?;
    match &d.status {
        RunStatus::Tripped { reason, tick } => {
            w.attr_str("/", "trip_reason", reason)?;
            w.attr_u64("/", "trip_tick", *tick)?;
            w.attr_f64("/", "trip_time_s", *tick as f64 / p.control_rate_hz)?;
        }
        RunStatus::Interrupted { tick } => {
            w.attr_u64("/", "trip_tick", *tick)?;
            w.attr_f64("/", "trip_time_s", *tick as f64 / p.control_rate_hz)?;
        }
        RunStatus::Completed => {}
    }
    w.attr_str("/", "scene_json", &serde_json::to_string(p)?)?;
    w.attr_f64("/", "highpass_hz", cfg.condition.highpass_hz)?;
    w.attr_f64("/", "pre_pad_s", o.reference.pre_pad_s)?;
    w.attr_str("/", "store", cfg.store.name())?;
    if !d.is_empty() && !d.story_force.is_empty() {
        w.attr_f64_array("/specimen", "hysteretic_energy_j", &d.hysteretic_energy_j)?;
    }
    w.attrs_json("/metrics", &serde_json::to_value(&o.metrics)?)?;
    w.attr_f64("/metrics", "analysis_lowpass_hz", ANALYSIS_LOWPASS_HZ)?;
    w.attrs_json("/peaks", &serde_json::to_value(&o.peaks)?)?;
    w.attr_str("/controller", "design", &o.design.to_string())?;
    w.attrs_json("/controller", &scalar_fields(&o.design))?;
    if let Some(d) = &o.design_inputs {
        write_design_inputs(w, d)?;
    }
    w.attr_str("/controller", "name", cfg.controller.name())?;
    w.attr_str("/", "compensation", cfg.compensation.name())?;
    if let Some(r) = &o.drive {
        let put = |p: &str, v: &[f64], u: &str| match cfg.store {
            StorePolicy::Full => w.vector(p, v, u),
            StorePolicy::Compact => w.vector_compact(p, v, u),
        };
        let n = d.len().min(r.len());
        put("/drive/acceleration", &r.acceleration[..n], "m/s^2")?;
        put("/drive/displacement", &r.displacement[..n], "m")?;
        if let Some((path, _)) = &cfg.drive {
            w.attr_str("/drive", "file", &path.display().to_string())?;
        }
    }
    Ok(())
}

/// The run's series as the compact run file stores them (also what the background
/// compressor is offered while the twin runs).
pub(crate) fn compact_series(d: &RunData) -> Vec<CompactSeries<'_>> {
    let columns = d
        .columns()
        .into_iter()
        .map(|(path, units, col)| CompactSeries {
            path,
            rows: vec![col],
            n: col.len(),
            units,
            matrix: false,
        });
    let matrices = d
        .matrices()
        .into_iter()
        .map(|(path, units, rows)| CompactSeries {
            path,
            rows: rows.iter().map(|r| r.as_slice()).collect(),
            n: d.len(),
            units,
            matrix: true,
        });
    columns.chain(matrices).collect()
}

/// The numeric top-level fields of a design (for `/controller` attributes).
fn scalar_fields(v: &serde_json::Value) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    if let Some(m) = v.as_object() {
        for (k, x) in m {
            if x.is_number() || x.is_string() {
                out.insert(k.clone(), x.clone());
            }
        }
        for sub in ["pid", "settings", "kalman"] {
            if let Some(sm) = m.get(sub).and_then(|x| x.as_object()) {
                for (k, x) in sm {
                    if x.is_number() {
                        out.insert(format!("{sub}_{k}"), x.clone());
                    }
                }
            }
        }
    }
    serde_json::Value::Object(out)
}
