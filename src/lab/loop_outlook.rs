//! What other displacement-loop crossovers would have made of a plain ATTC run, read from
//! the run itself, as a lab tunes its loop from a trial run.
//!
//! ATTC's feed-forward leaves a residual e₀ (the valve's square-root flow, the guides'
//! friction, what the fits miss), which its displacement loop passes through its
//! sensitivity S = 1/(1 + L): the run's error spectrum is E = S·D. D is the plant's, not
//! the loop's. So one run predicts the others: J2(f)² = J2²·Σ|S_f/S|²|E|²/Σ|E|²,
//! with the LVDT's noise through each loop ([`AttcParams::lvdt_noise_acceleration`])
//! exchanged in quadrature for the run's own. Measured on the 18 shared cases (40 s at fit,
//! the shipped and a 1 µm LVDT, runs at 1, 2, 3 and 5 Hz against the 0.3 Hz run's
//! prediction): within 0.1 point on 95 of 144, 0.25 on 126, 0.69 at worst (Loma Prieta
//! CLS000 3story at 3 Hz, shipped LVDT: 11.37 % measured, 10.68 predicted).
//!
//! What it says: the shipped 16 µm LVDT makes every crossover above 0.3 Hz cost (its
//! noise through a 1 Hz loop is 0.9–1.8 % of σ(r), through 3 Hz 2.9–5.6 %); a quiet one
//! lets a 3–5 Hz loop take out the low-frequency residual of bare and 3story runs (there
//! the paper's 0.3 Hz loop trails DFCS), while on the 1story its coupled mode sits where
//! such a loop's |S| peaks (2.1 at 3 Hz) and every crossover above 0.3 Hz costs.

use super::ControllerChoice;
use super::config::RunConfig;
use super::design_inputs::DesignInputs;
use super::execute::{ANALYSIS_LOWPASS_HZ, RunOutcome};
use crate::control::{AttcParams, AttcSettings};
use crate::signal::{butterworth_lowpass_gain, rfft, rfft_freqs, std_dev};
use crate::sim::RunData;
use serde::Serialize;

/// The crossovers, Hz, a run's outlook predicts (with the run's own, when it is not one).
pub const OUTLOOK_CROSSOVERS_HZ: [f64; 6] = [0.3, 0.5, 1.0, 2.0, 3.0, 5.0];

/// How much lower, relative, another crossover's predicted J2 must be for the run to
/// suggest it: the prediction's own scatter on the shared cases is mostly within 0.25
/// point of 3–10 %; below that the suggestion would be noise. Measured: the six
/// suggestions on the quiet-LVDT cases (3 or 5 Hz) each lower the run by 0.20–0.31 point, within 0.09 of
/// the prediction. Not raised (session 39, 40 s at fit, every table of
/// `docs/random_tables.py --sensors` 1–40 and seeds 101–150): three outlooks predict a
/// stiffer loop lower by 3–5 %. On sensor tables 8 and 35 (quiet LVDTs, 3story), 5 Hz at
/// 0.960 and 0.949 × measures 0.935 and 0.942 ×, ahead of DFCS. On table 138, 5 Hz at
/// 0.960 × measures 1.167 × (15.4 → 18.0 %).
pub const SUGGEST_BELOW_RATIO: f64 = 0.95;

/// Log-spaced bins the run's error power is gathered into, 0.01 Hz to Nyquist.
const OUTLOOK_BINS: usize = 2000;

/// One crossover's predicted run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CrossoverOutlook {
    /// The crossover asked for, Hz (the loop's K_p may be lower, for gain margin).
    pub crossover_hz: f64,
    /// The K_p it designs, V/m.
    pub kp_v_per_m: f64,
    /// The J2 the run would have had, %.
    pub predicted_j2_pct: f64,
    /// The LVDT's noise on the table through that loop, % of σ(r).
    pub lvdt_noise_share_pct: f64,
    /// Largest |S| over 0.1–50 Hz.
    pub sensitivity_peak: f64,
}

/// The outlook of a completed plain ATTC run (no compensation, no drive, designed from an
/// identification), one row per crossover, ascending; `None` for any other run. The run's
/// own crossover is the one it ran with (after a [`LoopTrial`](super::LoopTrial) kept
/// another, that one).
pub fn crossover_outlook(cfg: &RunConfig, o: &RunOutcome) -> Option<Vec<CrossoverOutlook>> {
    let ControllerChoice::Attc(settings) = &cfg.controller else {
        return None;
    };
    if !cfg.compensation.is_none()
        || cfg.drive.is_some()
        || o.data.status != crate::sim::RunStatus::Completed
    {
        return None;
    }
    if let Some(rows) = &o.outlook {
        return Some(rows.clone());
    }
    let ran = AttcSettings {
        feedback_crossover_hz: ran_crossover_hz(settings, o),
        ..settings.clone()
    };
    outlook_of(
        &ran,
        o.design_inputs.as_ref()?,
        &o.data,
        o.metrics.tracking.j2_nrmse_pct,
    )
}

/// The crossover a plain ATTC run ran with, Hz: its settings', or the one its loop trial
/// kept.
pub(crate) fn ran_crossover_hz(settings: &AttcSettings, o: &RunOutcome) -> f64 {
    o.loop_trial
        .as_ref()
        .map_or(settings.feedback_crossover_hz, |t| t.kept_hz)
}

/// The outlook of a run of ATTC at `settings`, designed from `d`, that recorded `data` and
/// measured `j2` %.
pub(crate) fn outlook_of(
    settings: &AttcSettings,
    d: &DesignInputs,
    data: &RunData,
    j2: f64,
) -> Option<Vec<CrossoverOutlook>> {
    let fs = data.fs_hz;
    let (r, a) = (&data.reference_acceleration, &data.table_acceleration);
    let n = r.len().min(a.len());
    if !(j2.is_finite() && j2 > 0.0) || n < 16 {
        return None;
    }
    let sr = std_dev(&r[..n]);
    if sr.is_nan() || sr <= 0.0 {
        return None;
    }
    let e: Vec<f64> = a[..n].iter().zip(&r[..n]).map(|(a, r)| a - r).collect();
    let freqs = rfft_freqs(n, fs);
    // The error's power per line as the metrics see it (their zero-phase low-pass),
    // gathered into log-spaced bins from 0.01 Hz (below, every loop here has |S| → 0
    // alike), each bin's S taken at its centre: a bin is 0.6 % wide, finer than the
    // narrowest mode a fit resolves, and the run's 300 000 lines would cost seconds.
    let top = freqs.last().copied().unwrap_or(1.0).max(0.02);
    let step = (top / 0.01).ln() / OUTLOOK_BINS as f64;
    let mut power = vec![0.0; OUTLOOK_BINS];
    let mut total = 0.0;
    for (c, &f) in rfft(&e).iter().zip(&freqs) {
        let w = c.norm_sqr() * butterworth_lowpass_gain(f, ANALYSIS_LOWPASS_HZ, 4).powi(4);
        let i = ((f.max(0.01) / 0.01).ln() / step).floor() as usize;
        power[i.min(OUTLOOK_BINS - 1)] += w;
        total += w;
    }
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    let lines: Vec<f64> = (0..OUTLOOK_BINS)
        .map(|i| 0.01 * ((i as f64 + 0.5) * step).exp())
        .collect();
    let design = |f_c: f64| {
        let s = AttcSettings {
            feedback_crossover_hz: f_c,
            ..settings.clone()
        };
        AttcParams::design_loop(&d.h_au, &d.h_xu, d.lvdt_noise_m, fs, &s).ok()
    };
    // Another crossover is only an outlook where `bench run --crossover-hz` would design it:
    // its loop passes the stability gates on the fits (a 5 Hz loop on a soft-oil table
    // was suggested at J2 11.4 % and then refused, spectral radius 1.002).
    let designable = |f_c: f64| {
        design(f_c)
            .filter(|p| super::design_inputs::check_design_margins("ATTC", &p.margins()).is_ok())
    };
    let own = design(settings.feedback_crossover_hz)?;
    let s_own = own.sensitivity(&lines);
    let noise_share = |p: &AttcParams| {
        100.0 * p.lvdt_noise_acceleration(d.lvdt_noise_m, ANALYSIS_LOWPASS_HZ) / sr
    };
    let own_noise = noise_share(&own);
    // The run's J2 without its own loop's LVDT noise (floored: the prediction is of the
    // noise, and a run can be below it by chance).
    let residual2 = (j2 * j2 - own_noise * own_noise).max(0.25 * j2 * j2);
    let peak_band: Vec<f64> = (0..=400)
        .map(|i| 0.1 * 500f64.powf(i as f64 / 400.0))
        .collect();
    let mut crossovers: Vec<f64> = OUTLOOK_CROSSOVERS_HZ.to_vec();
    if !crossovers.contains(&settings.feedback_crossover_hz) {
        crossovers.push(settings.feedback_crossover_hz);
        crossovers.sort_by(f64::total_cmp);
    }
    let rows = crossovers
        .into_iter()
        .filter_map(|f_c| {
            // The run's own loop is the one made above.
            let (made, made_s);
            let (p, s, noise) = if f_c == settings.feedback_crossover_hz {
                (&own, &s_own, own_noise)
            } else {
                made = designable(f_c)?;
                made_s = made.sensitivity(&lines);
                (&made, &made_s, noise_share(&made))
            };
            let ratio2 = s
                .iter()
                .zip(&s_own)
                .zip(&power)
                .map(|((s, s0), w)| (s / s0).norm_sqr() * w)
                .sum::<f64>()
                / total;
            let peak = p
                .sensitivity(&peak_band)
                .iter()
                .fold(0.0f64, |m, s| m.max(s.norm()));
            Some(CrossoverOutlook {
                crossover_hz: f_c,
                kp_v_per_m: p.kp_v_per_m,
                predicted_j2_pct: (residual2 * ratio2 + noise * noise).sqrt(),
                lvdt_noise_share_pct: noise,
                sensitivity_peak: peak,
            })
        })
        .collect::<Vec<_>>();
    (!rows.is_empty()).then_some(rows)
}

/// The crossover the outlook suggests instead of the run's own, with its row: the one of
/// least predicted J2, where that is below [`SUGGEST_BELOW_RATIO`] × the run's J2.
pub fn suggested_crossover(
    rows: &[CrossoverOutlook],
    own_hz: f64,
    j2_pct: f64,
) -> Option<&CrossoverOutlook> {
    rows.iter()
        .filter(|r| r.crossover_hz != own_hz)
        .min_by(|a, b| a.predicted_j2_pct.total_cmp(&b.predicted_j2_pct))
        .filter(|r| r.predicted_j2_pct < SUGGEST_BELOW_RATIO * j2_pct)
}

/// What a run says of its loop: the outlook, the crossover it suggests and the sentence
/// for it (`bench run` and `bench compare` alike).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CrossoverAdvice {
    pub outlook: Option<Vec<CrossoverOutlook>>,
    pub suggested: Option<CrossoverOutlook>,
    pub note: Option<String>,
}

/// The [`CrossoverAdvice`] of run `o` of `cfg` (all `None` but for a plain ATTC run). A
/// crossover the run's loop trial measured is not suggested again.
pub fn crossover_advice(cfg: &RunConfig, o: &RunOutcome) -> CrossoverAdvice {
    let outlook = crossover_outlook(cfg, o);
    let own = match &cfg.controller {
        ControllerChoice::Attc(s) => ran_crossover_hz(s, o),
        _ => f64::NAN,
    };
    let j2 = o.metrics.tracking.j2_nrmse_pct;
    let measured = |r: &CrossoverOutlook| {
        o.loop_trial
            .as_ref()
            .is_some_and(|t| r.crossover_hz == t.asked_hz || r.crossover_hz == t.tried_hz)
    };
    let suggested = outlook
        .as_deref()
        .map(|rows| {
            rows.iter()
                .filter(|r| !measured(r))
                .cloned()
                .collect::<Vec<_>>()
        })
        .and_then(|rows| suggested_crossover(&rows, own, j2).cloned());
    CrossoverAdvice {
        note: suggested.as_ref().map(|r| crossover_hint(r, own, j2)),
        suggested,
        outlook,
    }
}

/// The sentence `bench run` prints for a suggestion.
///
/// ```
/// use shakebench::lab::{CrossoverOutlook, crossover_hint};
/// let r = CrossoverOutlook { crossover_hz: 5.0, kp_v_per_m: 385.0, predicted_j2_pct: 5.9,
///     lvdt_noise_share_pct: 0.4, sensitivity_peak: 1.6 };
/// let h = crossover_hint(&r, 0.3, 6.35);
/// assert!(h.contains("--crossover-hz 5"), "{h}");
/// ```
pub fn crossover_hint(row: &CrossoverOutlook, own_hz: f64, j2_pct: f64) -> String {
    let why = why_another_loop(row.crossover_hz, own_hz);
    format!(
        "this run's own error, put through ATTC's displacement loop closed at {} Hz instead of {own_hz} Hz, predicts J2 {:.2} % (this run {j2_pct:.2} %; the LVDT's noise through that loop {:.2} % of σ(r)): {why}; try `--crossover-hz {}`",
        row.crossover_hz, row.predicted_j2_pct, row.lvdt_noise_share_pct, row.crossover_hz
    )
}

/// Why a loop closed at `to_hz` can do better than one at `from_hz`: the LVDT's noise it
/// lets through against the feed-forward's residual it leaves (after a loop trial kept a
/// stiff loop, the one suggested can be softer).
pub(crate) fn why_another_loop(to_hz: f64, from_hz: f64) -> &'static str {
    if to_hz > from_hz {
        "the LVDT is quiet enough for a stiffer loop to take out more of the feed-forward's residual than it adds"
    } else {
        "a softer loop lets through less of the LVDT's noise than it leaves of the feed-forward's residual"
    }
}
