//! Progress bars (indicatif) for anything that takes more than a second: drawn on stderr
//! only when it is a terminal and the command is not in `--json` mode.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// Whether progress should be drawn at all.
pub fn visible(json: bool) -> bool {
    !json && std::io::stderr().is_terminal()
}

/// A bar over `len` units with a label; hidden when not [`visible`].
pub fn bar(len: u64, label: &str, unit: &str, json: bool) -> ProgressBar {
    let pb = ProgressBar::with_draw_target(
        Some(len),
        if visible(json) {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    let template = format!(
        "{{msg:>14}} [{{bar:36.cyan/blue}}] {{pos}}/{{len}} {unit} ({{elapsed}}, eta {{eta}})"
    );
    if let Ok(style) = ProgressStyle::with_template(&template) {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_message(label.to_string());
    pb
}

/// A run's progress in simulated seconds, driven by the schedule's observer.
pub struct SimProgress {
    pb: ProgressBar,
    fs_hz: f64,
}

impl SimProgress {
    pub fn new(label: &str, ticks: u64, fs_hz: f64, json: bool) -> Self {
        let secs = (ticks as f64 / fs_hz).ceil() as u64;
        Self {
            pb: bar(secs, label, "s simulated", json),
            fs_hz,
        }
    }

    pub fn update(&self, done_ticks: u64) {
        self.pb
            .set_position((done_ticks as f64 / self.fs_hz) as u64);
    }

    pub fn finish(&self) {
        self.pb.finish_and_clear();
    }
}

/// A spinner with a message for work of unknown length (identification, fits).
pub fn spinner(label: &str, json: bool) -> ProgressBar {
    let pb = if visible(json) {
        ProgressBar::new_spinner()
    } else {
        ProgressBar::hidden()
    };
    pb.set_message(label.to_string());
    pb.enable_steady_tick(std::time::Duration::from_millis(120));
    pb
}

/// Progress of runs as the experiment reports it: a spinner while identifying, a bar over
/// simulated seconds while the twin runs; nothing when not [`visible`].
pub struct RunProgress {
    json: bool,
    label: String,
    spin: Option<ProgressBar>,
    bar: Option<SimProgress>,
}

impl RunProgress {
    /// `label` names the run (e.g. its controller); `json` hides everything.
    pub fn new(label: &str, json: bool) -> Self {
        Self {
            json,
            label: label.to_string(),
            spin: None,
            bar: None,
        }
    }
}

impl crate::lab::Observer for RunProgress {
    fn phase(&mut self, p: &crate::lab::Phase) {
        use crate::lab::Phase;
        if let Some(s) = self.spin.take() {
            s.finish_and_clear();
        }
        match p {
            Phase::Lane { name, .. } => self.label = name.clone(),
            Phase::Identifying { from_file } => {
                self.spin = Some(spinner(
                    if *from_file {
                        "fitting the identified FRFs"
                    } else {
                        "identifying the open loop (64 s multisine) and fitting"
                    },
                    self.json,
                ))
            }
            Phase::Running { ticks, fs_hz } => {
                self.bar = Some(SimProgress::new(&self.label, *ticks, *fs_hz, self.json))
            }
            Phase::RunDone => {
                if let Some(b) = self.bar.take() {
                    b.finish();
                }
            }
            Phase::LoopTrial { crossover_hz } => {
                self.label = format!("{} ({crossover_hz} Hz loop trial)", self.label)
            }
        }
    }

    fn progress(&mut self, _: &crate::lab::RunData, done: u64, _: u64) {
        if let Some(b) = &self.bar {
            b.update(done);
        }
    }
}
