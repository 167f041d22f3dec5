//! Reading a stored run file back (`bench view`, `bench report`): the per-tick columns of
//! [`RunData`] by the same dataset table the writer uses, plus the run's identity.

use super::h5::H5Error;
use crate::sim::RunData;
use std::path::Path;

/// Identity and headline metrics of a stored run.
#[derive(Clone, Debug, Default)]
pub struct RunFileInfo {
    pub record: String,
    pub controller: String,
    pub specimen: String,
    pub status: String,
    pub scale: f64,
    pub control_rate_hz: f64,
    /// The resolved scene as JSON (`scene show --json` form).
    pub scene_json: String,
    /// `/metrics` attributes that are numbers.
    pub metrics: Vec<(String, f64)>,
}

fn hdf(file: &str, source: hdf5::Error) -> H5Error {
    H5Error::Read {
        file: file.to_string(),
        source,
    }
}

fn attr_string(g: &hdf5::Group, key: &str, file: &str) -> Result<String, H5Error> {
    let a = g.attr(key).map_err(|e| hdf(&format!("{file}@{key}"), e))?;
    let v: hdf5::types::VarLenUnicode = a
        .read_scalar()
        .map_err(|e| hdf(&format!("{file}@{key}"), e))?;
    Ok(v.as_str().to_string())
}

/// Read a run file written by `bench run` / `compare` / `sweep`.
pub fn read_run(path: &Path) -> Result<(RunData, RunFileInfo), H5Error> {
    let name = path.display().to_string();
    let f = super::h5::open_input(path)?;
    // Another of bench's files is named for what it is, not as a missing item.
    let kind = super::h5::kind_of(&f);
    if kind != super::h5::FileKind::Run {
        return Err(H5Error::Other {
            file: name,
            message: format!(
                "is {}, not a run: `bench view` reads the run files that `bench run --out`, `compare`, `sweep` and `iterate` write",
                kind.describe()
            ),
        });
    }
    let root = f.group("/").map_err(|e| hdf(&name, e))?;
    let fs: f64 = root
        .attr("control_rate_hz")
        .and_then(|a| a.read_scalar())
        .map_err(|e| hdf(&format!("{name}@control_rate_hz"), e))?;
    let scale: f64 = root
        .attr("scale")
        .and_then(|a| a.read_scalar())
        .map_err(|e| hdf(&format!("{name}@scale"), e))?;
    let mut info = RunFileInfo {
        record: attr_string(&root, "record", &name)?,
        controller: attr_string(&root, "controller", &name)?,
        specimen: attr_string(&root, "specimen", &name)?,
        status: attr_string(&root, "status", &name)?,
        scale,
        control_rate_hz: fs,
        scene_json: attr_string(&root, "scene_json", &name)?,
        metrics: Vec::new(),
    };
    if let Ok(m) = f.group("/metrics") {
        for key in m.attr_names().map_err(|e| hdf(&name, e))? {
            if let Ok(v) = m.attr(&key).and_then(|a| a.read_scalar::<f64>()) {
                info.metrics.push((key, v));
            }
        }
    }
    let mut data = RunData {
        fs_hz: fs,
        ..Default::default()
    };
    // Series added in later versions (measured pressures, story forces) may be absent
    // from an older file: they read as zeros.
    let later = [
        "/actuator/pressure_1_measured",
        "/actuator/pressure_2_measured",
        "/specimen/story_force",
    ];
    let absent = |ds: &str| later.contains(&ds) && !f.link_exists(ds);
    let mut missing = Vec::new();
    for (ds, _, col) in data.columns_mut() {
        if absent(ds) {
            missing.push(ds);
            continue;
        }
        *col = f
            .dataset(ds)
            .and_then(|d| d.read_raw())
            .map_err(|e| hdf(&format!("{name}:{ds}"), e))?;
    }
    let mut floors = 0;
    for (ds, _, rows) in data.matrices_mut() {
        if absent(ds) {
            continue;
        }
        let a: ndarray::Array2<f64> = f
            .dataset(ds)
            .and_then(|d| d.read_2d())
            .map_err(|e| hdf(&format!("{name}:{ds}"), e))?;
        *rows = a.outer_iter().map(|r| r.to_vec()).collect();
        floors = rows.len();
    }
    let n = data.len();
    for (ds, _, col) in data.columns_mut() {
        if missing.contains(&ds) {
            col.resize(n, 0.0);
        }
    }
    let has_block = f.link_exists("/specimen") && f.link_exists("/specimen/block");
    for (ds, _, col) in data.block_columns_mut() {
        if has_block && f.link_exists(ds) {
            *col = f
                .dataset(ds)
                .and_then(|d| d.read_raw())
                .map_err(|e| hdf(&format!("{name}:{ds}"), e))?;
        }
    }
    if data.story_force.is_empty() {
        data.story_force = vec![vec![0.0; n]; floors];
    }
    if let Some((ds, _, _)) = data.columns().into_iter().find(|(_, _, c)| c.len() != n) {
        return Err(H5Error::Other {
            file: name,
            message: format!("{ds} has a different length from /valve/command ({n})"),
        });
    }
    Ok((data, info))
}
