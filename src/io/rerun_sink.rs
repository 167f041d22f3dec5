//! Rerun sink: streams runs to a viewer (spawned or connected) or into a `.rrd`, live,
//! in column batches (`send_columns`) as the schedule's observer hands them over.
//!
//! # Entity paths (one *lane* per run: a controller or a specimen name)
//! Each time-series entity holds one or more series (one scalar each per row):
//! - `/reference/acceleration`: the reference table acceleration, m/s², shared by lanes.
//! - `/{lane}/table/acceleration`: measured table acceleration, m/s².
//! - `/{lane}/actuator/displacement`: reference, measured (LVDT), Kalman estimate, m.
//! - `/{lane}/valve/command`: command, its feed-forward part, its feedback part, V.
//! - `/{lane}/actuator/force` (N); `/{lane}/actuator/pressure`: chambers 1 and 2, Pa.
//! - `/{lane}/specimen/floor_acceleration` (floors 1…n, m/s²) and
//!   `/{lane}/specimen/story_drift` (stories 1…n, m).
//! - `/{lane}/scene/{base,table,floor_i}`: boxes moving along x in the 3D view, with the
//!   displacement multiplied by [`RerunOptions::exaggeration`] (stated in the labels).
//!
//! Time series are on the `sim_time` timeline in seconds, from the integer tick (k/fs).

use crate::sim::RunData;
use rerun::{RecordingStream, TimeColumn};
use std::f64::consts::FRAC_PI_2;
use std::path::PathBuf;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RerunError {
    #[error("rerun: {0}")]
    Stream(String),
    #[error("cannot write {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
}

fn stream_err(e: impl std::fmt::Display) -> RerunError {
    RerunError::Stream(e.to_string())
}

/// Where the recording goes.
#[derive(Clone, Debug, PartialEq)]
pub enum RerunTarget {
    /// Spawn a native viewer (`rerun` on PATH) and stream to it.
    Spawn,
    /// Stream to a running viewer, e.g. `rerun+http://127.0.0.1:9876/proxy`.
    Connect(String),
    /// Write an `.rrd` file (temporary name, renamed when complete).
    Save(PathBuf),
}

/// The default gRPC address of a local viewer.
pub const DEFAULT_CONNECT: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Rendering options.
#[derive(Clone, Debug)]
pub struct RerunOptions {
    /// Displacements in the 3D view are multiplied by this.
    pub exaggeration: f64,
    /// 3D poses are sent every this many ticks.
    pub pose_stride: usize,
    /// Time series are sent every this many ticks (1: every tick). The run file always
    /// holds every tick; the viewer gets a display rate.
    pub series_stride: usize,
}

impl Default for RerunOptions {
    fn default() -> Self {
        Self {
            exaggeration: 10.0,
            pose_stride: 32,
            series_stride: 4,
        }
    }
}

/// One run in the recording.
#[derive(Clone, Debug)]
pub struct Lane {
    /// Entity-path prefix and legend name (`attc`, `3story`, …).
    pub name: String,
    /// Floors of the specimen.
    pub floors: usize,
    /// Heights of the floors above the table, m (drawing).
    pub floor_heights_m: Vec<f64>,
    /// Table side, m (drawing).
    pub table_size_m: f64,
    /// A free-standing block's half-width and half-height, m (drawn to scale).
    pub block_half_m: Option<(f64, f64)>,
    /// Hysteretic stories: their force–drift loops get a 2D plot at the end of the run.
    pub hysteretic: bool,
    /// Colour of the lane's series, RGB.
    pub color: [u8; 3],
}

struct LaneState {
    lane: Lane,
    sent: usize,
    /// Offset of the lane's 3D model along x (beside the others), m.
    x_m: f64,
}

/// An open recording.
pub struct RerunSink {
    rec: RecordingStream,
    lanes: Vec<LaneState>,
    reference_sent: usize,
    opts: RerunOptions,
    /// `Save` target: (temporary file, final name).
    save: Option<(PathBuf, PathBuf)>,
}

/// Lane colours that read well on the viewer's dark background.
pub const PALETTE: [[u8; 3]; 5] = [
    [66, 160, 255],
    [255, 140, 40],
    [90, 200, 90],
    [230, 80, 200],
    [240, 220, 60],
];
const REFERENCE: [u8; 3] = [200, 200, 200];

fn shade(c: [u8; 3], f: f32) -> rerun::Color {
    let s = |v: u8| ((v as f32 * f).round().clamp(0.0, 255.0)) as u8;
    rerun::Color::from_rgb(s(c[0]), s(c[1]), s(c[2]))
}

/// Which recorded column a series shows.
#[derive(Clone, Copy, Debug)]
enum Col {
    TableAcceleration,
    /// Measured table acceleration minus the reference: the tracking error itself.
    AccelerationError,
    DisplacementReference,
    Displacement,
    DisplacementEstimate,
    Command,
    Feedforward,
    Feedback,
    Force,
    Pressure1,
    Pressure2,
    Floor(usize),
    Drift(usize),
}

impl Col {
    /// Samples of the column recorded so far.
    fn len(self, d: &RunData) -> usize {
        match self {
            Col::AccelerationError => d
                .table_acceleration
                .len()
                .min(d.reference_acceleration.len()),
            c => c.get(d).len(),
        }
    }

    /// The column's value at tick `k` (< [`len`](Self::len)).
    fn at(self, d: &RunData, k: usize) -> f64 {
        match self {
            Col::AccelerationError => d.table_acceleration[k] - d.reference_acceleration[k],
            c => c.get(d)[k],
        }
    }

    fn get(self, d: &RunData) -> &[f64] {
        let empty: &[f64] = &[];
        match self {
            Col::AccelerationError => empty,
            Col::TableAcceleration => &d.table_acceleration,
            Col::DisplacementReference => &d.actuator_displacement_reference,
            Col::Displacement => &d.actuator_displacement,
            Col::DisplacementEstimate => &d.actuator_displacement_estimate,
            Col::Command => &d.valve_command,
            Col::Feedforward => &d.command_feedforward,
            Col::Feedback => &d.command_feedback,
            Col::Force => &d.actuator_force,
            Col::Pressure1 => &d.chamber_pressure_1,
            Col::Pressure2 => &d.chamber_pressure_2,
            Col::Floor(i) => d.floor_acceleration.get(i).map_or(empty, |v| v),
            Col::Drift(i) => d.story_drift.get(i).map_or(empty, |v| v),
        }
    }
}

/// A time-series entity of a lane and its series.
struct Group {
    path: &'static str,
    units: &'static str,
    series: Vec<(String, Col)>,
}

fn groups(floors: usize) -> Vec<Group> {
    let s = |n: &str, c: Col| (n.to_string(), c);
    let mut g = vec![
        Group {
            path: "table/acceleration",
            units: "m/s²",
            series: vec![s("table acceleration (measured)", Col::TableAcceleration)],
        },
        Group {
            path: "table/acceleration_error",
            units: "m/s²",
            series: vec![s(
                "acceleration error (measured − reference)",
                Col::AccelerationError,
            )],
        },
        Group {
            path: "actuator/displacement",
            units: "m",
            series: vec![
                s("displacement reference", Col::DisplacementReference),
                s("displacement measured (LVDT)", Col::Displacement),
                s("displacement Kalman estimate", Col::DisplacementEstimate),
            ],
        },
        Group {
            path: "valve/command",
            units: "V",
            series: vec![
                s("valve command", Col::Command),
                s("feed-forward part", Col::Feedforward),
                s("feedback part", Col::Feedback),
            ],
        },
        Group {
            path: "actuator/force",
            units: "N",
            series: vec![s("actuator force", Col::Force)],
        },
        Group {
            path: "actuator/pressure",
            units: "Pa",
            series: vec![
                s("chamber 1 pressure", Col::Pressure1),
                s("chamber 2 pressure", Col::Pressure2),
            ],
        },
    ];
    if floors > 0 {
        g.push(Group {
            path: "specimen/floor_acceleration",
            units: "m/s²",
            series: (0..floors)
                .map(|i| (format!("floor {} acceleration", i + 1), Col::Floor(i)))
                .collect(),
        });
        g.push(Group {
            path: "specimen/story_drift",
            units: "m",
            series: (0..floors)
                .map(|i| (format!("story {} drift", i + 1), Col::Drift(i)))
                .collect(),
        });
    }
    g
}

impl RerunSink {
    /// Open a recording named `recording` with the given lanes, log the static scene
    /// (3D boxes, series styles) and send the blueprint.
    pub fn open(
        target: &RerunTarget,
        recording: &str,
        lanes: Vec<Lane>,
        opts: RerunOptions,
    ) -> Result<Self, RerunError> {
        let builder = rerun::RecordingStreamBuilder::new("shakebench").recording_name(recording);
        let mut save = None;
        let rec = match target {
            RerunTarget::Spawn => builder.spawn().map_err(stream_err)?,
            RerunTarget::Connect(url) => {
                builder.connect_grpc_opts(url.clone()).map_err(stream_err)?
            }
            RerunTarget::Save(path) => {
                if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                    std::fs::create_dir_all(parent).map_err(|source| RerunError::Io {
                        file: path.display().to_string(),
                        source,
                    })?;
                }
                let tmp = super::temp_path(path, "");
                let rec = builder.save(&tmp).map_err(stream_err)?;
                save = Some((tmp, path.clone()));
                rec
            }
        };
        let lanes = lanes
            .into_iter()
            .enumerate()
            .map(|(i, lane)| LaneState {
                x_m: 3.5 * i as f64,
                lane,
                sent: 0,
            })
            .collect();
        let mut sink = Self {
            rec,
            lanes,
            reference_sent: 0,
            opts,
            save,
        };
        sink.log_static()?;
        sink.send_blueprint()?;
        Ok(sink)
    }

    fn series_style(&self, path: &str, name: &str, color: rerun::Color) -> Result<(), RerunError> {
        self.rec
            .log_static(
                path,
                &rerun::SeriesLines::new()
                    .with_names([name])
                    .with_colors([color])
                    .with_widths([1.5]),
            )
            .map_err(stream_err)
    }

    fn log_static(&mut self) -> Result<(), RerunError> {
        self.rec
            .log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(stream_err)?;
        self.series_style(
            "/reference/acceleration",
            "reference [m/s²]",
            shade(REFERENCE, 1.0),
        )?;
        let x = self.opts.exaggeration;
        for ls in &self.lanes {
            let l = &ls.lane;
            let p = format!("/{}", l.name);
            let c = l.color;
            for g in groups(l.floors) {
                let k = g.series.len();
                let names: Vec<String> = g
                    .series
                    .iter()
                    .map(|(n, _)| format!("{} {n} [{}]", l.name, g.units))
                    .collect();
                let colors: Vec<rerun::Color> = (0..k)
                    .map(|i| shade(c, 0.55 + 0.9 * (i as f32 + 0.5) / k as f32))
                    .collect();
                self.rec
                    .log_static(
                        format!("{p}/{}", g.path),
                        &rerun::SeriesLines::new()
                            .with_names(names)
                            .with_colors(colors)
                            .with_widths(vec![1.5; k]),
                    )
                    .map_err(stream_err)?;
            }
            // The 3D model: boxes along z at their heights, offset in y per lane.
            let s = l.table_size_m as f32;
            let mut bodies = vec![
                ("base", [0.5 * s + 0.2, 0.5 * s + 0.2, 0.15], 0.4),
                ("table", [0.5 * s, 0.5 * s, 0.05], 1.0),
            ];
            let floor_names: Vec<String> = (1..=l.floors).map(|i| format!("floor_{i}")).collect();
            for n in &floor_names {
                bodies.push((n.as_str(), [0.35 * s, 0.35 * s, 0.04], 1.2));
            }
            if let Some((b, h)) = l.block_half_m {
                bodies.push(("block", [b as f32, 0.25, h as f32], 1.4));
            }
            for (i, (name, half, f)) in bodies.iter().enumerate() {
                let label = if i == 0 {
                    format!("{} (x ×{x})", l.name)
                } else {
                    String::new()
                };
                self.rec
                    .log_static(
                        format!("{p}/scene/{name}"),
                        &rerun::Boxes3D::from_half_sizes([(half[0], half[1], half[2])])
                            .with_colors([shade(c, *f)])
                            .with_fill_mode(rerun::FillMode::Solid)
                            .with_labels([label]),
                    )
                    .map_err(stream_err)?;
            }
        }
        Ok(())
    }

    fn send_blueprint(&self) -> Result<(), RerunError> {
        use rerun::blueprint::components::PanelState;
        use rerun::blueprint::{
            Blueprint, BlueprintActivation, BlueprintPanel, Horizontal, SelectionPanel,
            Spatial2DView, Spatial3DView, TimePanel, TimeSeriesView, Vertical,
        };
        let per_lane = |sub: &str| -> Vec<String> {
            self.lanes
                .iter()
                .map(|l| format!("+ /{}/{sub}/**", l.lane.name))
                .collect()
        };
        let mut acc = vec!["+ /reference/**".to_string()];
        acc.extend(per_lane("table/acceleration"));
        let scene3d = Spatial3DView::new(format!(
            "table and specimen (displacement ×{})",
            self.opts.exaggeration
        ))
        .with_contents(per_lane("scene"));
        let acceleration = TimeSeriesView::new("table acceleration: reference vs measured [m/s²]")
            .with_contents(acc);
        let error = TimeSeriesView::new("tracking error: measured − reference [m/s²]")
            .with_contents(per_lane("table/acceleration_error"));
        let disp = TimeSeriesView::new("actuator displacement [m]")
            .with_contents(per_lane("actuator/displacement"));
        let valve =
            TimeSeriesView::new("valve command and its parts [V]").with_contents(per_lane("valve"));
        let force =
            TimeSeriesView::new("actuator force [N]").with_contents(per_lane("actuator/force"));
        let pressure = TimeSeriesView::new("chamber pressures [Pa]")
            .with_contents(per_lane("actuator/pressure"));
        let floors = per_lane("specimen/floor_acceleration");
        let drifts = per_lane("specimen/story_drift");
        let any_floors = self.lanes.iter().any(|l| l.lane.floors > 0);
        let mut right = vec![disp.into(), valve.into(), force.into(), pressure.into()];
        if any_floors {
            right.push(
                TimeSeriesView::new("floor accelerations [m/s²]")
                    .with_contents(floors)
                    .into(),
            );
            right.push(
                TimeSeriesView::new("story drifts [m]")
                    .with_contents(drifts)
                    .into(),
            );
        }
        if self.lanes.iter().any(|l| l.lane.hysteretic) {
            right.push(
                Spatial2DView::new("story hysteresis: force [×100 N, up] vs drift [mm]")
                    .with_contents(per_lane("hysteresis"))
                    .into(),
            );
        }
        let left = Vertical::new([scene3d.into(), acceleration.into(), error.into()])
            .with_row_shares([0.38, 0.42, 0.2]);
        let bp = Blueprint::new(
            Horizontal::new([left.into(), Vertical::new(right).into()])
                .with_column_shares([0.5, 0.5]),
        )
        .with_auto_views(false)
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(
            TimePanel::new()
                .with_timeline("sim_time")
                .with_state(PanelState::Collapsed),
        );
        bp.send(&self.rec, BlueprintActivation::default())
            .map_err(stream_err)
    }

    /// `v` holds rows of `width` scalars each, row-major.
    fn scalars(
        &self,
        path: &str,
        t: &TimeColumn,
        v: &[f64],
        width: usize,
    ) -> Result<(), RerunError> {
        if v.is_empty() || width == 0 {
            return Ok(());
        }
        let rows = v.len() / width;
        let cols = rerun::Scalars::new(v.iter().copied())
            .columns(std::iter::repeat_n(width, rows))
            .map_err(stream_err)?;
        self.rec
            .send_columns(path, [t.clone()], cols)
            .map_err(stream_err)
    }

    /// Rows of `data` not yet sent for lane `lane`.
    pub fn pending(&self, lane: usize, data: &RunData) -> usize {
        self.lanes
            .get(lane)
            .map_or(0, |l| data.len().saturating_sub(l.sent))
    }

    /// Send the rows of `data` not yet sent for lane `lane` (and the shared reference).
    pub fn push(&mut self, lane: usize, data: &RunData) -> Result<(), RerunError> {
        let Some(ls) = self.lanes.get(lane) else {
            return Err(RerunError::Stream(format!("no lane {lane}")));
        };
        let (from, to) = (ls.sent, data.len());
        if to <= from {
            return Ok(());
        }
        let fs = data.fs_hz;
        // Ticks on the series grid (every `series_stride`-th tick) in [a, b).
        let stride = self.opts.series_stride.max(1);
        let grid = |a: usize, b: usize| (a.div_ceil(stride) * stride..b).step_by(stride);
        let time = |a: usize, b: usize| {
            TimeColumn::new_duration_secs("sim_time", grid(a, b).map(|k| k as f64 / fs))
        };
        let t = time(from, to);
        let p = format!("/{}", ls.lane.name);

        if self.reference_sent < to {
            let a = self.reference_sent;
            let v: Vec<f64> = grid(a, to)
                .map(|k| data.reference_acceleration[k])
                .collect();
            self.scalars("/reference/acceleration", &time(a, to), &v, 1)?;
            self.reference_sent = to;
        }
        for g in groups(ls.lane.floors) {
            let k = g.series.len();
            let cols: Vec<Col> = g.series.iter().map(|(_, c)| *c).collect();
            if cols.iter().any(|c| c.len(data) < to) {
                continue;
            }
            let mut flat = Vec::with_capacity(k * (to - from) / stride + k);
            for row in grid(from, to) {
                flat.extend(cols.iter().map(|c| c.at(data, row)));
            }
            self.scalars(&format!("{p}/{}", g.path), &t, &flat, k)?;
        }
        self.poses(lane, data, from, to)?;
        if let Some(ls) = self.lanes.get_mut(lane) {
            ls.sent = to;
        }
        Ok(())
    }

    /// 3D poses every `pose_stride` ticks in [from, to).
    fn poses(&self, lane: usize, data: &RunData, from: usize, to: usize) -> Result<(), RerunError> {
        let Some(ls) = self.lanes.get(lane) else {
            return Ok(());
        };
        let stride = self.opts.pose_stride.max(1);
        let first = from.div_ceil(stride) * stride;
        let ks: Vec<usize> = (first..to).step_by(stride).collect();
        if ks.is_empty() {
            return Ok(());
        }
        let fs = data.fs_hz;
        let x = self.opts.exaggeration;
        let x0 = ls.x_m as f32;
        let p = format!("/{}", ls.lane.name);
        let t = || TimeColumn::new_duration_secs("sim_time", ks.iter().map(|&k| k as f64 / fs));
        let send = |name: String, z: f32, xs: Vec<f32>| -> Result<(), RerunError> {
            let cols = rerun::Transform3D::default()
                .with_many_translation(xs.into_iter().map(|xv| [x0 + xv, 0.0, z]))
                .columns_of_unit_batches()
                .map_err(stream_err)?;
            self.rec
                .send_columns(format!("{p}/scene/{name}"), [t()], cols)
                .map_err(stream_err)
        };
        let table: Vec<f32> = ks
            .iter()
            .map(|&k| (x * data.table_displacement_true[k]) as f32)
            .collect();
        let base: Vec<f32> = ks
            .iter()
            .map(|&k| (x * data.base_displacement[k]) as f32)
            .collect();
        send("base".into(), 0.0, base)?;
        send("table".into(), 0.25, table)?;
        for (i, row) in data.floor_displacement.iter().enumerate() {
            let z = 0.3
                + ls.lane
                    .floor_heights_m
                    .get(i)
                    .copied()
                    .unwrap_or(0.6 * (i + 1) as f64) as f32;
            let xs = ks.iter().map(|&k| (x * row[k]) as f32).collect();
            send(format!("floor_{}", i + 1), z, xs)?;
        }
        if let (Some((b, h)), false) = (ls.lane.block_half_m, data.block_slip.len() < to) {
            // On the table top (z = 0.3), at the table's exaggerated position plus its
            // exaggerated slip, rotated by its exaggerated angle (clamped to ±90°) about the
            // out-of-plane axis, standing on its lower corner.
            let poses: Vec<([f32; 3], [f32; 4])> = ks
                .iter()
                .map(|&k| {
                    let th = (x * data.block_rotation[k]).clamp(-FRAC_PI_2, FRAC_PI_2);
                    let xc = x * (data.table_displacement_true[k] + data.block_slip[k]);
                    let zc = 0.3 + b * th.sin().abs() + h * th.cos();
                    // Twin +θ turns x towards up: about the scene's y axis that is −θ.
                    let half = -0.5 * th;
                    (
                        [x0 + xc as f32, 0.0, zc as f32],
                        [0.0, half.sin() as f32, 0.0, half.cos() as f32],
                    )
                })
                .collect();
            let cols = rerun::Transform3D::default()
                .with_many_translation(poses.iter().map(|(t, _)| *t))
                .with_many_quaternion(poses.iter().map(|(_, q)| rerun::Quaternion::from_xyzw(*q)))
                .columns_of_unit_batches()
                .map_err(stream_err)?;
            self.rec
                .send_columns(format!("{p}/scene/block"), [t()], cols)
                .map_err(stream_err)?;
        }
        Ok(())
    }

    /// Each hysteretic story's loop over the whole run — restoring force (viscous part
    /// excluded) against drift, at 1024 Hz — as a 2D line strip (drift in mm to the right,
    /// force in units of 100 N up; the view's y axis points down, so it is negated), logged
    /// once the run is complete.
    pub fn loops(&self, lane: usize, data: &RunData) -> Result<(), RerunError> {
        let Some(ls) = self.lanes.get(lane) else {
            return Ok(());
        };
        if !ls.lane.hysteretic {
            return Ok(());
        }
        let p = format!("/{}", ls.lane.name);
        let stride = (data.fs_hz / 1024.0).round().max(1.0) as usize;
        let n = data.story_force.len().max(1);
        for (i, (f, d)) in data.story_force.iter().zip(&data.story_drift).enumerate() {
            let pts: Vec<[f32; 2]> = f
                .iter()
                .zip(d)
                .step_by(stride)
                .map(|(f, d)| [(1e3 * d) as f32, (-1e-2 * f) as f32])
                .collect();
            let c = shade(ls.lane.color, 0.55 + 0.9 * (i as f32 + 0.5) / n as f32);
            self.rec
                .log_static(
                    format!("{p}/hysteresis/story_{}", i + 1),
                    &rerun::LineStrips2D::new([pts])
                        .with_colors([c])
                        .with_radii([rerun::Radius::new_ui_points(1.0)])
                        .with_labels([format!("{} story {}", ls.lane.name, i + 1)]),
                )
                .map_err(stream_err)?;
        }
        Ok(())
    }

    /// Flush; a saved recording is renamed into place only now.
    pub fn finish(mut self) -> Result<Option<PathBuf>, RerunError> {
        self.rec.flush_blocking().map_err(stream_err)?;
        let save = self.save.take();
        // Closing the stream writes the file's end; only then is it complete.
        let rec = std::mem::replace(&mut self.rec, RecordingStream::disabled());
        drop(rec);
        if let Some((tmp, dest)) = save {
            std::fs::rename(&tmp, &dest).map_err(|source| RerunError::Io {
                file: dest.display().to_string(),
                source,
            })?;
            return Ok(Some(dest));
        }
        Ok(None)
    }
}

impl Drop for RerunSink {
    /// A recording abandoned before [`RerunSink::finish`] leaves no file behind.
    fn drop(&mut self) {
        if let Some((tmp, _)) = self.save.take() {
            let _ = self.rec.flush_blocking();
            let _ = std::fs::remove_file(tmp);
        }
    }
}
