//! The report's time-domain figures: Fig 6 (wide and narrow windows and the PSD of the
//! table acceleration, reference vs each controller) and the response spectra.

use crate::io::plots::{Axes, Line, Panel, panels_png};
use crate::lab::{ANALYSIS_LOWPASS_HZ, RunOutcome};
use crate::signal::{log_space, lowpass_zero_phase, psd, response_spectrum};
use plotters::style::RGBColor;
use std::path::Path;

const REF: RGBColor = RGBColor(0, 0, 0);
const ATTC: RGBColor = RGBColor(214, 39, 40);
const DFCS: RGBColor = RGBColor(31, 119, 180);

fn color(name: &str) -> RGBColor {
    match name {
        "attc" => ATTC,
        "dfcs" => DFCS,
        _ => RGBColor(44, 160, 44),
    }
}

/// Measured table acceleration in the analysis band (as the metrics see it).
fn achieved(o: &RunOutcome) -> Vec<f64> {
    lowpass_zero_phase(
        &o.data.table_acceleration,
        o.reference.fs_hz,
        ANALYSIS_LOWPASS_HZ,
        4,
    )
}

/// Each run's achieved acceleration, then the reference on top, against time.
fn lines<'a>(t: &'a [f64], r: &'a [f64], ys: &'a [(String, Vec<f64>)]) -> Vec<Line<'a>> {
    let mut v: Vec<Line> = ys
        .iter()
        .rev()
        .map(|(n, y)| Line {
            label: n.to_uppercase(),
            x: t,
            y,
            color: color(n),
            width: 1,
        })
        .collect();
    v.push(Line {
        label: "reference".into(),
        x: t,
        y: r,
        color: REF,
        width: 1,
    });
    v
}

/// The 5–95 % Arias-intensity (significant duration) window of `a`, sample indices.
pub fn arias_window(a: &[f64]) -> (usize, usize) {
    let total: f64 = a.iter().map(|x| x * x).sum();
    if total <= 0.0 {
        return (0, a.len());
    }
    let mut acc = 0.0;
    let (mut i5, mut i95) = (0, a.len());
    let mut seen5 = false;
    for (i, x) in a.iter().enumerate() {
        acc += x * x;
        if !seen5 && acc >= 0.05 * total {
            i5 = i;
            seen5 = true;
        }
        if acc >= 0.95 * total {
            i95 = i;
            break;
        }
    }
    (i5, i95)
}

/// Fig 6 for one record: wide window, narrow window around the peak, PSD.
pub fn fig6(path: &Path, record: &str, runs: &[(String, RunOutcome)]) -> anyhow::Result<()> {
    let Some((_, first)) = runs.first() else {
        return Ok(());
    };
    let fs = first.reference.fs_hz;
    let pre = first.reference.pre_pad_s;
    let r = &first.data.reference_acceleration;
    let t: Vec<f64> = (0..r.len()).map(|k| k as f64 / fs - pre).collect();
    let ach: Vec<(String, Vec<f64>)> = runs.iter().map(|(n, o)| (n.clone(), achieved(o))).collect();
    let kpk = r
        .iter()
        .enumerate()
        .fold(
            (0, 0.0f64),
            |m, (k, v)| if v.abs() > m.1 { (k, v.abs()) } else { m },
        )
        .0;
    let tpk = t.get(kpk).copied().unwrap_or(0.0);
    let (i5, i95) = arias_window(r);
    let (w0, w1) = (
        t.get(i5).copied().unwrap_or(0.0) - 2.0,
        t.get(i95).copied().unwrap_or(1.0) + 2.0,
    );
    let seg = (4.0 * fs) as usize;
    let (f, pr) = psd(r, fs, seg);
    let psds: Vec<(String, Vec<f64>)> = ach
        .iter()
        .map(|(n, y)| (n.clone(), psd(y, fs, seg).1))
        .collect();
    let psd_lines = lines(&f, &pr, &psds);
    let panels = [
        Panel {
            title: format!(
                "{record}: strong motion (5–95 % Arias intensity ± 2 s: {:.1}–{:.1} s)",
                w0 + 2.0,
                w1 - 2.0
            ),
            x_label: "time (s)".into(),
            y_label: "table acceleration (m/s²)".into(),
            axes: Axes::Linear,
            x_range: Some((w0, w1)),
            lines: lines(&t, r, &ach),
        },
        Panel {
            title: format!("narrow window around the peak (t = {tpk:.2} s)"),
            x_label: "time (s)".into(),
            y_label: "table acceleration (m/s²)".into(),
            axes: Axes::Linear,
            x_range: Some((tpk - 0.5, tpk + 0.5)),
            lines: lines(&t, r, &ach),
        },
        Panel {
            title: format!(
                "acceleration PSD (Welch, 4 s Hann); measured through a {ANALYSIS_LOWPASS_HZ:.0} Hz zero-phase low-pass"
            ),
            x_label: "frequency (Hz)".into(),
            y_label: "PSD ((m/s²)²/Hz)".into(),
            axes: Axes::LogLog,
            x_range: Some((0.3, 100.0)),
            lines: psd_lines,
        },
    ];
    panels_png(
        path,
        &format!("Fig 6 — {record}: table acceleration, ATTC vs DFCS"),
        (3, 1),
        &panels,
    )
    .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

/// 5 %-damped pseudo-acceleration spectra, reference vs achieved.
pub fn spectra(path: &Path, record: &str, runs: &[(String, RunOutcome)]) -> anyhow::Result<()> {
    let Some((_, first)) = runs.first() else {
        return Ok(());
    };
    let fs = first.reference.fs_hz;
    let f = log_space(0.5, 50.0, 120);
    let g = crate::records::G;
    let to_g = |v: Vec<f64>| v.into_iter().map(|x| x / g).collect::<Vec<_>>();
    let rs_ref = to_g(response_spectrum(
        &first.data.reference_acceleration,
        fs,
        &f,
        0.05,
    ));
    let rs: Vec<(String, Vec<f64>)> = runs
        .iter()
        .map(|(n, o)| {
            (
                n.clone(),
                to_g(response_spectrum(&achieved(o), fs, &f, 0.05)),
            )
        })
        .collect();
    let lines = lines(&f, &rs_ref, &rs);
    panels_png(
        path,
        &format!("{record}: 5 %-damped response spectra of the table acceleration"),
        (1, 1),
        &[Panel {
            title: String::new(),
            x_label: "frequency (Hz)".into(),
            y_label: "pseudo-acceleration (g)".into(),
            axes: Axes::LogX,
            x_range: Some((0.5, 50.0)),
            lines,
        }],
    )
    .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: Fig 6's wide window is the 5–95 % Arias window; for a uniform burst inside
    /// silence it must be the burst's 5 %–95 % points.
    #[test]
    fn arias_window_of_a_uniform_burst() {
        let mut a = vec![0.0; 1000];
        for (i, v) in a.iter_mut().enumerate().take(600).skip(200) {
            *v = if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        let (i5, i95) = arias_window(&a);
        assert!((i5 as i64 - 220).abs() <= 1, "{i5}");
        assert!((i95 as i64 - 580).abs() <= 1, "{i95}");
    }
}
