//! Drive files: the reference a controller is given in place of the record's, as
//! drive-file iteration (`bench iterate`) corrects it, and `bench run --drive` replays it.
//! A drive belongs to one conditioned record: its name, its scale and the control rate;
//! the run still measures tracking against the record, not against the drive.

use super::{LabError, LabResult};
use crate::io::{H5Writer, read_attr_f64, read_attr_string, read_attr_u64, read_vector};
use crate::records::Reference;
use std::path::Path;

/// A drive: acceleration, velocity and displacement handed to the controller.
#[derive(Clone, Debug, PartialEq)]
pub struct Drive {
    /// The record it belongs to (as the run names it).
    pub record_name: String,
    /// The conditioned record's amplitude scale.
    pub scale: f64,
    /// Control rate, Hz.
    pub fs_hz: f64,
    /// m/s².
    pub acceleration: Vec<f64>,
    /// m/s.
    pub velocity: Vec<f64>,
    /// m.
    pub displacement: Vec<f64>,
    /// Corrections made to reach it (0: the record itself).
    pub iterations: usize,
    /// Controller and compensation it was iterated with.
    pub controller: String,
    pub compensation: String,
}

impl Drive {
    /// The record's own reference as a drive (iteration 0).
    pub fn from_reference(r: &Reference, record_name: &str, controller: &str, comp: &str) -> Self {
        Self {
            record_name: record_name.to_string(),
            scale: r.scale,
            fs_hz: r.fs_hz,
            acceleration: r.acceleration.clone(),
            velocity: r.velocity.clone(),
            displacement: r.displacement.clone(),
            iterations: 0,
            controller: controller.to_string(),
            compensation: comp.to_string(),
        }
    }

    /// `target` with this drive's signals: what the controller is given.
    pub fn as_reference(&self, target: &Reference) -> Reference {
        Reference {
            acceleration: self.acceleration.clone(),
            velocity: self.velocity.clone(),
            displacement: self.displacement.clone(),
            ..target.clone()
        }
    }

    /// Every signal multiplied by `k` (a reduced-level drive, or back to full level).
    pub fn scaled(&self, k: f64) -> Self {
        let m = |v: &[f64]| v.iter().map(|x| k * x).collect();
        Self {
            acceleration: m(&self.acceleration),
            velocity: m(&self.velocity),
            displacement: m(&self.displacement),
            ..self.clone()
        }
    }

    /// What a run replaying this drive (read from `path`) should know: the table it was
    /// iterated on differs from `scene` (a drive from the bare table replayed with the
    /// 3story was taken silently), or another controller or compensation runs it. The drive
    /// corrects the response of the table and loop it was iterated on, not this one's.
    pub fn replay_notes(
        &self,
        path: &Path,
        scene: &crate::scene::SceneParams,
        controller: &str,
        compensation: &str,
    ) -> Vec<String> {
        let mut notes = Vec::new();
        let diffs = super::ident_file::scene_keys_differing(path, scene, true);
        if !diffs.is_empty() {
            // The first few keys, the specimen's name first where it differs.
            let (mut named, rest): (Vec<String>, Vec<String>) =
                diffs.into_iter().partition(|d| d.starts_with("specimen "));
            named.extend(rest);
            let more = named.len().saturating_sub(3);
            named.truncate(3);
            notes.push(format!(
                "--drive {} was iterated on a table that differs from this run's in {}{}: it corrects that table's response, not this one's",
                path.display(),
                named.join(", "),
                if more > 0 {
                    format!(" and {more} more key(s)")
                } else {
                    String::new()
                }
            ));
        }
        if self.controller != controller || self.compensation != compensation {
            notes.push(format!(
                "--drive {} was iterated with {} (compensation {}), this run uses {controller} (compensation {compensation}): it corrects that loop's response, not this one's",
                path.display(),
                self.controller,
                self.compensation
            ));
        }
        notes
    }

    /// Refuse a drive made for another record, rate, scale or length.
    pub fn check_matches(
        &self,
        target: &Reference,
        record_name: &str,
        path: &str,
    ) -> LabResult<()> {
        let bad = |what: String| {
            Err(LabError::InvalidInput(format!(
                "--drive {path}: {what}; iterate this record with `bench iterate` first"
            )))
        };
        if self.record_name != record_name {
            return bad(format!(
                "made for record {}, not {record_name}",
                self.record_name
            ));
        }
        if self.fs_hz != target.fs_hz {
            return bad(format!(
                "sampled at {} Hz, but the control rate is {} Hz",
                self.fs_hz, target.fs_hz
            ));
        }
        if (self.scale - target.scale).abs() > 1e-9 * target.scale.abs().max(1e-300) {
            return bad(format!(
                "made at scale {}, but this run's scale is {} (give the same --scale, --duration, --start and --pad)",
                self.scale, target.scale
            ));
        }
        if self.acceleration.len() != target.len() {
            return bad(format!(
                "{} samples, but the conditioned record has {} (give the same --duration, --start and --pad)",
                self.acceleration.len(),
                target.len()
            ));
        }
        Ok(())
    }

    /// Write the drive file (through a temporary file and a rename), with the scene of the
    /// table it was iterated on (`scene_json`, as a run or identification file has it).
    pub fn write(&self, path: &Path, scene: &crate::scene::SceneParams) -> LabResult<()> {
        let w = H5Writer::create(path)?;
        w.vector("/drive/acceleration", &self.acceleration, "m/s^2")?;
        w.vector("/drive/velocity", &self.velocity, "m/s")?;
        w.vector("/drive/displacement", &self.displacement, "m")?;
        let g = "/drive";
        w.attr_str(g, "record", &self.record_name)?;
        w.attr_f64(g, "scale", self.scale)?;
        w.attr_f64(g, "sample_rate_hz", self.fs_hz)?;
        w.attr_u64(g, "iterations", self.iterations as u64)?;
        w.attr_str(g, "controller", &self.controller)?;
        w.attr_str(g, "compensation", &self.compensation)?;
        w.attr_str(
            g,
            "meaning",
            "the reference handed to the controller in place of the record's (acceleration with its exact integrals); tracking is measured against the record",
        )?;
        w.attr_str("/", "command", "iterate")?;
        w.attr_str("/", "scene_json", &serde_json::to_string(scene)?)?;
        w.attr_str("/", "shakebench_version", crate::VERSION)?;
        w.commit()?;
        Ok(())
    }

    /// Read a drive file.
    pub fn read(path: &Path) -> LabResult<Self> {
        let g = "/drive";
        // A file without a drive is named for what it is, not as a missing item.
        let acceleration = read_vector(path, "/drive/acceleration").map_err(|e| {
            match crate::io::file_kind(path) {
                Some(kind) => LabError::InvalidInput(format!(
                    "--drive {}: is {} without a drive; a drive is the DIR/drive.h5 that `bench iterate RECORD --out DIR` writes",
                    path.display(),
                    kind.describe()
                )),
                None => e.into(),
            }
        })?;
        let d = Self {
            acceleration,
            velocity: read_vector(path, "/drive/velocity")?,
            displacement: read_vector(path, "/drive/displacement")?,
            record_name: read_attr_string(path, g, "record")?,
            scale: read_attr_f64(path, g, "scale")?,
            fs_hz: read_attr_f64(path, g, "sample_rate_hz")?,
            iterations: read_attr_u64(path, g, "iterations")? as usize,
            controller: read_attr_string(path, g, "controller")?,
            compensation: read_attr_string(path, g, "compensation")?,
        };
        let n = d.acceleration.len();
        if d.velocity.len() != n || d.displacement.len() != n {
            return Err(LabError::InvalidInput(format!(
                "--drive {}: /drive/acceleration, velocity and displacement differ in length",
                path.display()
            )));
        }
        if let Some(i) = [&d.acceleration, &d.velocity, &d.displacement]
            .iter()
            .flat_map(|v| v.iter())
            .position(|x| !x.is_finite())
        {
            return Err(LabError::InvalidInput(format!(
                "--drive {}: sample {} is not finite",
                path.display(),
                i % n.max(1)
            )));
        }
        Ok(d)
    }
}
