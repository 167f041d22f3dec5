//! The Rerun side of the commands: which sink the flags ask for, lanes from scenes, and a
//! live observer that sends each new batch of samples as the run records it. Compiles to a
//! clear refusal when the binary was built without the `rerun` feature.

use crate::cli::args::RerunArgs;
use crate::cli::exit::BadInput;
use crate::lab::{Observer, Phase, RunData};
use crate::scene::SceneParams;
use std::path::PathBuf;

/// One run in a recording, without any Rerun type.
#[derive(Clone, Debug)]
pub struct LaneSpec {
    pub name: String,
    pub floors: usize,
    pub floor_heights_m: Vec<f64>,
    pub table_size_m: f64,
    /// A free-standing block's half-width and half-height, m.
    pub block_half_m: Option<(f64, f64)>,
    /// Whether its stories are hysteretic (their loops get a plot).
    pub hysteretic: bool,
}

impl LaneSpec {
    pub fn from_scene(name: &str, p: &SceneParams) -> Self {
        Self {
            name: name.to_string(),
            floors: p.stories(),
            floor_heights_m: (1..=p.stories())
                .map(|i| p.story_height_m * i as f64)
                .collect(),
            table_size_m: p.table_size_m,
            block_half_m: p
                .has_block()
                .then_some((p.block_half_width_m, p.block_half_height_m)),
            hysteretic: !p.story_yield_drift_m.is_empty(),
        }
    }
}

/// The viewer's series rate when `--rerun-rate-hz` is not given (at most), Hz.
pub const DEFAULT_SERIES_RATE_HZ: f64 = 1024.0;

/// How the recording looks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewOpts {
    /// 3D displacement exaggeration.
    pub exaggeration: f64,
    /// Time series every this many ticks.
    pub series_stride: usize,
}

impl ViewOpts {
    /// From `--exaggeration` and `--rerun-rate-hz` at control rate `fs_hz`; without a
    /// rate, the largest divisor of the control rate up to [`DEFAULT_SERIES_RATE_HZ`]
    /// (1024 Hz at 4096 Hz, 1000 Hz at 20 kHz, 300 Hz at 300 Hz).
    pub fn new(exaggeration: f64, rate_hz: Option<f64>, fs_hz: f64) -> Result<Self, BadInput> {
        if !(exaggeration.is_finite() && exaggeration > 0.0) {
            return Err(BadInput(format!(
                "--exaggeration {exaggeration}: must be > 0"
            )));
        }
        let rate_hz =
            rate_hz.unwrap_or_else(|| fs_hz / (fs_hz / DEFAULT_SERIES_RATE_HZ).ceil().max(1.0));
        let stride = (fs_hz / rate_hz).round();
        if !(rate_hz.is_finite() && rate_hz > 0.0)
            || stride < 1.0
            || (stride * rate_hz - fs_hz).abs() > 1e-9 * fs_hz
        {
            return Err(BadInput(format!(
                "--rerun-rate-hz {rate_hz}: must divide the control rate {fs_hz} Hz (e.g. {}, {} or {})",
                fs_hz,
                fs_hz / 2.0,
                fs_hz / 4.0
            )));
        }
        Ok(Self {
            exaggeration,
            series_stride: stride as usize,
        })
    }
}

/// What the flags ask for.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    Spawn,
    Connect(String),
    Save(PathBuf),
}

/// The target of `--rerun`, `--rerun-connect`, `--rerun-save` (at most one).
pub fn target(a: &RerunArgs) -> Result<Option<Target>, BadInput> {
    let mut t = Vec::new();
    if a.rerun {
        t.push(Target::Spawn);
    }
    if let Some(u) = &a.rerun_connect {
        // Checked here, as bad input: Rerun itself refused it only as the run began, exit 1.
        if !["rerun://", "rerun+http://", "rerun+https://"]
            .iter()
            .any(|s| u.starts_with(s))
        {
            return Err(BadInput(format!(
                "--rerun-connect {u}: expected a viewer address such as rerun+http://127.0.0.1:9876/proxy"
            )));
        }
        t.push(Target::Connect(u.clone()));
    }
    if let Some(p) = &a.rerun_save {
        if p.extension().is_none_or(|e| e != "rrd") {
            return Err(BadInput(format!(
                "--rerun-save {}: expected a .rrd file name",
                p.display()
            )));
        }
        t.push(Target::Save(p.clone()));
    }
    match t.len() {
        0 => Ok(None),
        1 => Ok(t.pop()),
        _ => Err(BadInput(
            "use one of --rerun, --rerun-connect, --rerun-save".into(),
        )),
    }
}

/// Whether a `rerun` viewer executable is on PATH.
pub fn viewer_on_path() -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join("rerun").is_file()))
}

/// What to do instead when a spawned viewer has nowhere to open, with the command's own
/// flags: `view`'s error, `run`/`compare --rerun`'s warning.
pub fn no_display(save_flag: &str, connect_flag: &str) -> String {
    format!(
        "no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are unset, as over ssh): {save_flag} FILE.rrd writes a recording to open where there is one (`rerun FILE.rrd`), {connect_flag} ADDR streams to a viewer that runs elsewhere"
    )
}

/// Whether a native viewer spawned here would have no display: on Linux, neither an X
/// nor a Wayland display is named (the viewer then fails after the bench has waited 5 s
/// for it). Elsewhere the platform has its own.
pub fn display_missing() -> bool {
    cfg!(target_os = "linux") && names_no_display(|k| std::env::var_os(k))
}

fn names_no_display(var: impl Fn(&str) -> Option<std::ffi::OsString>) -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"]
        .iter()
        .all(|k| var(k).is_none_or(|v| v.is_empty()))
}

#[cfg(test)]
mod display_tests {
    /// Why: on a headless machine the spawned viewer fails after a 5 s wait with a winit
    /// error; the bench must see that coming from the environment, and only then.
    #[test]
    fn a_display_is_missing_only_when_none_is_named() {
        let env = |set: &'static [(&'static str, &'static str)]| {
            move |k: &str| {
                set.iter()
                    .find(|(n, _)| *n == k)
                    .map(|(_, v)| std::ffi::OsString::from(v))
            }
        };
        assert!(super::names_no_display(env(&[])));
        assert!(super::names_no_display(env(&[("DISPLAY", "")])));
        assert!(!super::names_no_display(env(&[("DISPLAY", ":0")])));
        assert!(!super::names_no_display(env(&[(
            "WAYLAND_DISPLAY",
            "wayland-0"
        )])));
    }

    /// Why: a fixed 1024 Hz default refused every control rate it does not divide (a
    /// 20 kHz or 300 Hz table could not be viewed without naming a rate); the default is
    /// the control rate's largest divisor up to 1024 Hz, and a rate given is still checked.
    #[test]
    fn the_default_series_rate_divides_any_control_rate() {
        let stride = |fs: f64| super::ViewOpts::new(10.0, None, fs).map(|v| v.series_stride);
        assert_eq!(stride(4096.0).ok(), Some(4));
        assert_eq!(stride(20_000.0).ok(), Some(20));
        assert_eq!(stride(300.0).ok(), Some(1));
        assert_eq!(stride(1024.0).ok(), Some(1));
        assert!(super::ViewOpts::new(10.0, Some(1024.0), 20_000.0).is_err());
        assert!(super::ViewOpts::new(10.0, Some(2048.0), 4096.0).is_ok());
    }
}

#[cfg(feature = "rerun")]
mod imp {
    use super::*;
    use crate::io::rerun_sink::{Lane, PALETTE, RerunOptions, RerunSink, RerunTarget};

    /// An open recording fed during runs.
    pub struct Live {
        sink: RerunSink,
        error: Option<String>,
        /// Wall time spent sending, on the run's thread.
        busy: std::time::Duration,
    }

    impl Live {
        pub fn open(
            target: &Target,
            recording: &str,
            lanes: &[LaneSpec],
            view: &ViewOpts,
        ) -> anyhow::Result<Option<Self>> {
            let t = match target {
                Target::Spawn => {
                    if !viewer_on_path() {
                        eprintln!(
                            "warning: --rerun: no `rerun` viewer on PATH (pip install \"rerun-sdk==0.36.3\"); running without a viewer (use --rerun-save FILE.rrd to keep a recording)"
                        );
                        return Ok(None);
                    }
                    if display_missing() {
                        eprintln!(
                            "warning: --rerun: {}; running without a viewer",
                            no_display("--rerun-save", "--rerun-connect")
                        );
                        return Ok(None);
                    }
                    RerunTarget::Spawn
                }
                Target::Connect(u) => RerunTarget::Connect(u.clone()),
                Target::Save(p) => RerunTarget::Save(p.clone()),
            };
            let lanes = lanes
                .iter()
                .enumerate()
                .map(|(i, l)| Lane {
                    name: l.name.clone(),
                    floors: l.floors,
                    floor_heights_m: l.floor_heights_m.clone(),
                    table_size_m: l.table_size_m,
                    block_half_m: l.block_half_m,
                    hysteretic: l.hysteretic,
                    color: PALETTE[i % PALETTE.len()],
                })
                .collect();
            let sink = RerunSink::open(
                &t,
                recording,
                lanes,
                RerunOptions {
                    exaggeration: view.exaggeration,
                    series_stride: view.series_stride,
                    ..Default::default()
                },
            )?;
            Ok(Some(Self {
                sink,
                error: None,
                busy: std::time::Duration::ZERO,
            }))
        }

        /// Send what `data` holds beyond what was sent, once a second of simulated time has
        /// gathered or when `last`: fewer, larger column batches keep streaming cheap. The
        /// first error is kept and reported by [`Live::finish`] (a viewer going away must
        /// not stop a table run).
        pub fn push(&mut self, lane: usize, data: &RunData, last: bool) {
            let batch = data.fs_hz.max(1.0) as usize;
            if self.error.is_none() && (last || self.sink.pending(lane, data) >= batch) {
                let t0 = std::time::Instant::now();
                if let Err(e) = self.sink.push(lane, data) {
                    self.error = Some(e.to_string());
                }
                if last && let Err(e) = self.sink.loops(lane, data) {
                    self.error = Some(e.to_string());
                }
                self.busy += t0.elapsed();
            }
        }

        /// Wall time spent sending so far, s.
        pub fn busy_s(&self) -> f64 {
            self.busy.as_secs_f64()
        }

        pub fn finish(self) -> anyhow::Result<Option<PathBuf>> {
            if let Some(e) = self.error {
                anyhow::bail!("streaming to Rerun failed: {e}");
            }
            Ok(self.sink.finish()?)
        }
    }
}

#[cfg(not(feature = "rerun"))]
mod imp {
    use super::*;

    /// Built without Rerun: asking for it is an error.
    pub struct Live;

    impl Live {
        pub fn open(
            _target: &Target,
            _recording: &str,
            _lanes: &[LaneSpec],
            _view: &ViewOpts,
        ) -> anyhow::Result<Option<Self>> {
            Err(BadInput(
                "this bench was built without the `rerun` feature (cargo build --features rerun)"
                    .into(),
            )
            .into())
        }

        pub fn push(&mut self, _lane: usize, _data: &RunData, _last: bool) {}

        pub fn busy_s(&self) -> f64 {
            0.0
        }

        pub fn finish(self) -> anyhow::Result<Option<PathBuf>> {
            Ok(None)
        }
    }
}

pub use imp::Live;

/// A live recording (or none) following the experiment: each run's samples go to the
/// lane the last [`Phase::Lane`] named (the first lane before any).
pub struct Viewer {
    pub live: Option<Live>,
    lane: usize,
    trial: bool,
}

impl Viewer {
    pub fn new(live: Option<Live>) -> Self {
        Self {
            live,
            lane: 0,
            trial: false,
        }
    }

    /// Close the recording; the `.rrd` written, if any.
    pub fn finish(self) -> anyhow::Result<Option<PathBuf>> {
        match self.live {
            Some(l) => l.finish(),
            None => Ok(None),
        }
    }
}

impl Observer for Viewer {
    fn phase(&mut self, p: &Phase) {
        match p {
            Phase::Lane { index, .. } => {
                self.lane = *index;
                self.trial = false;
            }
            Phase::LoopTrial { .. } => self.trial = true,
            _ => {}
        }
    }

    fn progress(&mut self, d: &RunData, done: u64, total: u64) {
        // A loop trial's second tick loop is not streamed over the lane's first: the run
        // file holds whichever was kept (`bench view` shows it).
        if self.trial {
            return;
        }
        if let Some(l) = self.live.as_mut() {
            l.push(self.lane, d, done == total);
        }
    }
}
