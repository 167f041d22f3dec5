//! `bench report [RECORD...] --out DIR`: the paper's figures from the bench's own data,
//! with an index page.
//!
//! - `fig4_identification.png`: identified open-loop FRFs, measured (H1) and fitted.
//! - `fig5_closed_loop_tf.png`: closed-loop TFs, ATTC vs DFCS (periodic white reference).
//! - `fig6_<record>.png`: wide and narrow time windows and the acceleration PSD, reference
//!   vs ATTC vs DFCS.
//! - `spectra_<record>.png`: 5 %-damped pseudo-acceleration response spectra.
//! - `index.md`: what was run, the metrics side by side, and the figures.

use super::compare::{CompareColumn, table_rows};
use super::figures::{fig4, fig5};
use super::run::{ANALYSIS_LOWPASS_HZ, RunConfig, RunOutcome, execute_with, write_run};
use super::sweep::{controller_arg, fidelity, run_args, write_atomic};
use super::tf::{closed_loop_tf, worst_deviation};
use crate::cli::args::ReportArgs;
use crate::cli::progress::spinner;
use crate::io::plots::{Axes, Line, Panel, panels_png};
use crate::lab::prepare;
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

/// `bench report`.
pub fn command(a: ReportArgs) -> anyhow::Result<()> {
    let sets = super::parse_sets(&a.sets)?;
    let (p, _) = crate::scene::load_scene(&a.scene, &a.specimen, &sets)?;
    let fid = fidelity(a.run.plant);
    let sig = crate::cli::signals::install();
    std::fs::create_dir_all(&a.out)
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", a.out.display()))?;
    // Resolve every run first, so a bad record name fails before the long work.
    let mut cfgs: Vec<(String, Vec<RunConfig>)> = Vec::new();
    for rec in &a.records {
        let mut v = Vec::new();
        for c in ["attc", "dfcs"] {
            let file = a.out.join(format!("{rec}_{c}_{}.h5", p.specimen));
            let ra = run_args(
                rec,
                controller_arg(c)?,
                &a.scene,
                &a.specimen,
                &a.sets,
                &a.run,
                a.seed,
                file,
            );
            let mut cfg = RunConfig::from_args(&ra)?;
            cfg.show_progress = crate::cli::progress::visible(a.json);
            v.push(cfg);
        }
        cfgs.push((rec.clone(), v));
    }
    let sp = spinner(
        &format!("identifying {} (64 s multisine) and fitting", p.specimen),
        a.json,
    );
    let design = prepare(&p, fid, 1, None);
    sp.finish_and_clear();
    let design = design?;
    let mut files = Vec::new();
    let f4 = a.out.join("fig4_identification.png");
    fig4(
        &f4,
        &format!(
            "Fig 4 — identified open-loop FRFs, {} specimen, {} plant",
            p.specimen,
            fid.name()
        ),
        &design.frf,
        &design.h_xu,
        &design.h_au,
    )?;
    files.push(f4.clone());
    let sp = spinner("measuring closed-loop TFs (ATTC, DFCS)", a.json);
    let mut tfs = Vec::new();
    for c in ["attc", "dfcs"] {
        let choice = super::run::ControllerChoice::from_name(c, p.dt())?;
        tfs.push(closed_loop_tf(
            &p,
            fid,
            &choice,
            a.seed,
            (0.3, 80.0),
            1.0,
            4.0,
            6,
            None,
        )?);
    }
    sp.finish_and_clear();
    let f5 = a.out.join("fig5_closed_loop_tf.png");
    fig5(
        &f5,
        &format!(
            "Fig 5 — closed-loop transfer functions, {} specimen",
            p.specimen
        ),
        &tfs.iter()
            .map(|r| {
                (
                    r.controller.clone(),
                    r.frequency_hz.clone(),
                    r.acceleration.clone(),
                    r.displacement.clone(),
                )
            })
            .collect::<Vec<_>>(),
    )?;
    files.push(f5.clone());
    let mut md = format!(
        "# shakebench report\n\nScene `{}`, specimen `{}`, {} plant, seed {}. Controllers designed from one identification of the twin (64 s multisine, fits: u→a {}/{} delay {:.2} ms, u→x {}/{} delay {:.2} ms). Metrics use the measured table acceleration through a {ANALYSIS_LOWPASS_HZ:.0} Hz zero-phase low-pass.\n\n",
        p.scene,
        p.specimen,
        fid.name(),
        a.seed,
        design.h_au.orders().0,
        design.h_au.orders().1,
        1e3 * design.h_au.delay_s,
        design.h_xu.orders().0,
        design.h_xu.orders().1,
        1e3 * design.h_xu.delay_s,
    );
    md.push_str("## Fig 4: identified open-loop FRFs\n\n![Fig 4](fig4_identification.png)\n\n");
    md.push_str("## Fig 5: closed-loop transfer functions\n\n");
    for t in &tfs {
        let (db, deg) = worst_deviation(t, 0.5, 50.0);
        md.push_str(&format!(
            "- {}: acceleration TF within ±{db:.2} dB and ±{deg:.1}° from 0.5 to 50 Hz\n",
            t.controller.to_uppercase()
        ));
    }
    md.push_str("\n![Fig 5](fig5_closed_loop_tf.png)\n\n");
    let mut json_runs = Vec::new();
    for (rec, v) in &cfgs {
        let mut runs = Vec::new();
        let mut cols = Vec::new();
        for cfg in v {
            crate::cli::signals::check(&sig, "between the report's runs")?;
            let mut cfg = cfg.clone();
            cfg.interrupt = sig.clone();
            let cfg = &cfg;
            let o = execute_with(cfg, Some(design.clone()))?;
            crate::cli::signals::check(&sig, "during a report run")?;
            write_run(&cfg.out, cfg, &o)?;
            cols.push(CompareColumn::new(
                cfg.controller.name().to_string(),
                cfg,
                &o,
            ));
            runs.push((cfg.controller.name().to_string(), o));
        }
        let name = v
            .first()
            .map(|c| c.record_name.clone())
            .unwrap_or_else(|| rec.clone());
        let f6 = a.out.join(format!("fig6_{rec}.png"));
        fig6(&f6, &name, &runs)?;
        let rs = a.out.join(format!("spectra_{rec}.png"));
        spectra(&rs, &name, &runs)?;
        files.push(f6);
        files.push(rs);
        md.push_str(&format!(
            "## {name}\n\n| metric | ATTC | DFCS |\n|---|---|---|\n"
        ));
        for (label, vals) in table_rows(&cols) {
            md.push_str(&format!("| {label} | {} |\n", vals.join(" | ")));
        }
        md.push_str(&format!(
            "\nRun files: {}.\n\n![Fig 6 {rec}](fig6_{rec}.png)\n\n![Response spectra {rec}](spectra_{rec}.png)\n\n",
            cols.iter()
                .map(|c| format!("`{}`", Path::new(&c.file).file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        json_runs.extend(cols);
    }
    let index = a.out.join("index.md");
    write_atomic(&index, &md)?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "index": index.display().to_string(),
                "figures": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
                "runs": json_runs,
            })
        );
    } else {
        for f in &files {
            println!("wrote {}", f.display());
        }
        println!("wrote {}", index.display());
    }
    Ok(())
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
