//! A trial of another displacement-loop crossover, as a lab tunes its loop on a rehearsal:
//! where a plain ATTC run's own error predicts ([`super::crossover_outlook`]) that another
//! crossover would do better, that loop is run on the same reference and seed, and its run
//! is kept where it measured a J2 at least 0.5 % lower.
//!
//! Why: ATTC's displacement loop at the paper's 0.3 Hz holds the table's drift; with a
//! quiet LVDT (≈ 1 µm against the shipped 16 µm) DFCS's 5 Hz loop takes out more of the
//! low-frequency residual than ATTC's feed-forward leaves, and the paper's loop trails it
//! (sensor tables 8, 35 and 691 of `docs/random_tables.py --sensors`). The outlook says so
//! from the run, but it has missed by up to 0.2 × (table 138: 5 Hz predicted 0.960 ×,
//! measured 1.167 ×), so the trial is measured, not taken on trust. With the shipped LVDT
//! every stiffer loop is predicted to cost, and no run makes a trial.

use super::ControllerChoice;
use super::config::RunConfig;
use super::design_inputs::DesignInputs;
use super::loop_outlook::{CrossoverOutlook, outlook_of};
use crate::control::AttcSettings;
use crate::sim::{RunData, RunStatus};
use serde::Serialize;

/// How much lower, relative, another crossover's predicted J2 must be for a run to try it.
/// Lower than [`super::SUGGEST_BELOW_RATIO`]'s 0.95: a trial is measured before it is kept
/// ([`TRIAL_KEEP_BELOW_RATIO`]), so it needs only to be likely enough to be worth a second
/// run.
pub const TRIAL_BELOW_RATIO: f64 = 0.99;

/// How much lower, relative, the tried loop's J2 must measure for its run to be kept: the
/// paper's loop stays unless the other is measurably better (sensor table 640: 5 Hz
/// measured 4.04454 % against 4.04462 at 0.3 Hz, a difference of nothing).
pub const TRIAL_KEEP_BELOW_RATIO: f64 = 0.995;

/// What a run's loop trial did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopTrial {
    /// The crossover the run was asked for, Hz, and its run's J2, %.
    pub asked_hz: f64,
    pub asked_j2_pct: f64,
    /// The crossover tried, Hz, the J2 its outlook predicted and the J2 it measured, %.
    pub tried_hz: f64,
    pub predicted_j2_pct: f64,
    pub tried_j2_pct: f64,
    /// How the tried run ended (`completed`, `tripped`, `interrupted`).
    pub tried_status: String,
    /// The crossover of the run kept, Hz.
    pub kept_hz: f64,
}

impl LoopTrial {
    /// Whether the tried loop's run is the one kept.
    pub fn kept_tried(&self) -> bool {
        self.kept_hz == self.tried_hz
    }

    /// The sentence a run prints of its trial.
    ///
    /// ```
    /// use shakebench::lab::LoopTrial;
    /// let t = LoopTrial { asked_hz: 0.3, asked_j2_pct: 5.81, tried_hz: 5.0,
    ///     predicted_j2_pct: 5.30, tried_j2_pct: 5.35, tried_status: "completed".into(),
    ///     kept_hz: 5.0 };
    /// assert!(t.note().contains("kept the 5 Hz loop's run"), "{}", t.note());
    /// ```
    pub fn note(&self) -> String {
        let tried = if self.tried_status == "completed" {
            format!("measured J2 {:.2} %", self.tried_j2_pct)
        } else {
            format!(
                "{} (J2 {:.2} % so far)",
                self.tried_status, self.tried_j2_pct
            )
        };
        let verdict = if self.kept_tried() {
            format!(
                "kept the {} Hz loop's run; `--crossover-hz {}` runs the paper's loop alone",
                self.tried_hz, self.asked_hz
            )
        } else {
            format!(
                "kept the {} Hz loop's run; `--crossover-hz` sets a loop and makes no trial",
                self.asked_hz
            )
        };
        let why = super::loop_outlook::why_another_loop(self.tried_hz, self.asked_hz);
        format!(
            "loop trial: the {} Hz displacement loop ran J2 {:.2} %, and its error predicted {:.2} % through a {} Hz loop ({why}), which {tried} on the same reference and seed: {verdict}",
            self.asked_hz, self.asked_j2_pct, self.predicted_j2_pct, self.tried_hz
        )
    }
}

/// The outlook a loop trial is chosen from: that of a run of `cfg` designed from `d` that
/// recorded `data` at J2 `j2` %, where `cfg` asks for trials (no `--crossover-hz`) and the
/// run is plain ATTC (no compensation, no drive) and completed. It is the run's
/// [`super::crossover_outlook`], made once.
pub(crate) fn trial_outlook(
    cfg: &RunConfig,
    d: Option<&DesignInputs>,
    data: &RunData,
    j2: f64,
) -> Option<Vec<CrossoverOutlook>> {
    let ControllerChoice::Attc(settings) = &cfg.controller else {
        return None;
    };
    if !cfg.loop_trial
        || !cfg.compensation.is_none()
        || cfg.drive.is_some()
        || data.status != RunStatus::Completed
    {
        return None;
    }
    outlook_of(settings, d?, data, j2)
}

/// The loop to try, from the outlook `rows` of a run of `cfg` at J2 `j2` %: the settings and
/// the row of least predicted J2, where that is below [`TRIAL_BELOW_RATIO`] × `j2`.
pub(crate) fn trial_settings(
    cfg: &RunConfig,
    rows: &[CrossoverOutlook],
    j2: f64,
) -> Option<(AttcSettings, CrossoverOutlook)> {
    let ControllerChoice::Attc(settings) = &cfg.controller else {
        return None;
    };
    let best = rows
        .iter()
        .filter(|r| r.crossover_hz != settings.feedback_crossover_hz)
        .min_by(|a, b| a.predicted_j2_pct.total_cmp(&b.predicted_j2_pct))
        .filter(|r| r.predicted_j2_pct < TRIAL_BELOW_RATIO * j2)?;
    Some((
        AttcSettings {
            feedback_crossover_hz: best.crossover_hz,
            ..settings.clone()
        },
        best.clone(),
    ))
}

/// Which of a run and its trial is kept: the trial where it completed at a J2 below
/// [`TRIAL_KEEP_BELOW_RATIO`] × the run's.
pub(crate) fn keeps_trial(asked_j2_pct: f64, tried: &RunStatus, tried_j2_pct: f64) -> bool {
    *tried == RunStatus::Completed && tried_j2_pct < TRIAL_KEEP_BELOW_RATIO * asked_j2_pct
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A trial is kept only where it measured better and ran to the end: a tripped or
    /// interrupted stiffer loop, or one that measured no lower (or lower by nothing, as on
    /// sensor table 640), never replaces the run.
    #[test]
    fn a_trial_is_kept_only_where_it_completed_lower() {
        assert!(keeps_trial(5.81, &RunStatus::Completed, 5.35));
        assert!(keeps_trial(7.88, &RunStatus::Completed, 7.81));
        assert!(!keeps_trial(5.81, &RunStatus::Completed, 5.81));
        assert!(!keeps_trial(
            4.04461531430886,
            &RunStatus::Completed,
            4.04454484537136
        ));
        assert!(!keeps_trial(15.4, &RunStatus::Completed, 18.0));
        let tripped = RunStatus::Tripped {
            reason: "stroke".into(),
            tick: 10,
        };
        assert!(!keeps_trial(5.81, &tripped, 1.0));
        assert!(!keeps_trial(5.81, &RunStatus::Interrupted { tick: 3 }, 1.0));
    }

    /// The note names what was kept and how to run either loop alone.
    #[test]
    fn a_trials_note_says_which_loop_was_kept() {
        let mut t = LoopTrial {
            asked_hz: 0.3,
            asked_j2_pct: 15.4,
            tried_hz: 5.0,
            predicted_j2_pct: 14.8,
            tried_j2_pct: 18.0,
            tried_status: "completed".into(),
            kept_hz: 0.3,
        };
        assert!(
            t.note().contains("kept the 0.3 Hz loop's run"),
            "{}",
            t.note()
        );
        assert!(t.note().contains("measured J2 18.00 %"), "{}", t.note());
        t.kept_hz = 5.0;
        assert!(t.note().contains("`--crossover-hz 0.3`"), "{}", t.note());
    }
}
