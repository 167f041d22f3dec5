//! `bench compare`: one record through several controllers on one specimen
//! (`--controllers attc,dfcs --specimen S`, lanes named by controller), or one controller
//! across specimens (`--controller attc --specimens bare,1story,3story`, lanes named by
//! specimen), streamed live into one recording with the reference shared, one HDF5 file
//! per run, and a side-by-side metrics table.

use super::live::{LaneSpec, Live, Viewer, target};
use super::sweep::{controller_arg, run_args};
use crate::cli::args::{CompareArgs, ControllerArg};
use crate::cli::exit::BadInput;
use crate::cli::progress::RunProgress;
use crate::lab::{Both, compare, file_label, table_rows};

/// Print a Markdown table with one column per run.
pub fn print_table(lanes: &[String], rows: &[(String, Vec<String>)]) {
    println!("| metric | {} |", lanes.join(" | "));
    println!("|---|{}", "---|".repeat(lanes.len()));
    for (label, vals) in rows {
        println!("| {label} | {} |", vals.join(" | "));
    }
}

/// `bench compare`.
pub fn command(a: CompareArgs) -> anyhow::Result<()> {
    // (lane, controller, specimen, compensation)
    let comp = a.run.compensation.clone();
    let runs: Vec<(String, String, String, String)> = match (
        &a.controller,
        &a.specimens,
        &a.compensations,
    ) {
        (Some(c), Some(s), None) => super::split_list(s)
            .into_iter()
            .map(|sp| (sp.clone(), c.clone(), sp, comp.clone()))
            .collect(),
        (None, None, None) => super::split_list(&a.controllers)
            .into_iter()
            .map(|c| (c.clone(), c, a.scene.specimen.clone(), comp.clone()))
            .collect(),
        // One controller, one specimen, each compensation variant in its own lane.
        (Some(c), None, Some(list)) => super::split_list(list)
            .into_iter()
            .map(|v| {
                let cv = v.replace('+', ",");
                let lane = if v == "none" {
                    c.clone()
                } else {
                    format!("{c}-{v}")
                };
                (lane, c.clone(), a.scene.specimen.clone(), cv)
            })
            .collect(),
        _ => {
            return Err(BadInput(
                    "use --controllers A,B (one --specimen), --controller C with --specimens S1,S2, or --controller C with --compensations none,flow,flow+dp"
                        .into(),
                )
                .into());
        }
    };
    if runs.is_empty() {
        return Err(BadInput("nothing to compare".into()).into());
    }
    let mut seen = Vec::new();
    for (lane, _, _, _) in &runs {
        if seen.contains(lane) {
            return Err(BadInput(format!("{lane} is listed twice")).into());
        }
        seen.push(lane.clone());
    }
    if let Some(f) = a.crossover_hz
        && !runs.iter().any(|(_, c, _, _)| c == "attc")
    {
        return Err(BadInput(format!(
            "--crossover-hz {f}: sets ATTC's displacement-loop crossover, and no lane runs ATTC"
        ))
        .into());
    }
    let mut cfgs = Vec::new();
    for (lane, c, spec, cv) in &runs {
        // Compensation variants add theirs to the controller's name.
        let variant = if *cv == comp || cv == "none" {
            String::new()
        } else {
            format!("-{}", file_label(&cv.replace(',', "+")))
        };
        // Labels, not raw arguments: a record or specimen given as a path names its stem.
        let file = a.out.join(format!(
            "{}_{c}{variant}_{}.h5",
            file_label(&a.record),
            file_label(spec)
        ));
        let mut rec_args = a.run.clone();
        rec_args.compensation = cv.clone();
        let controller = controller_arg(c)?;
        let mut ra = run_args(
            &a.record,
            controller,
            &a.scene.scene,
            spec,
            &a.scene.sets,
            &rec_args,
            a.seed,
            file,
        );
        if controller == ControllerArg::Attc {
            ra.crossover_hz = a.crossover_hz;
        }
        let cfg = super::run::config(&ra)?;
        cfgs.push((lane.clone(), cfg));
    }
    let rec_name = cfgs
        .first()
        .map(|(_, c)| c.record_name.clone())
        .unwrap_or_default();
    let lanes: Vec<LaneSpec> = cfgs
        .iter()
        .map(|(l, c)| LaneSpec::from_scene(l, &c.scene))
        .collect();
    let target = target(&a.rerun)?;
    // Checked whether or not a viewer is asked for: a bad flag is refused, never ignored.
    let view = super::live::ViewOpts::new(
        a.rerun.exaggeration,
        a.rerun.rerun_rate_hz,
        cfgs.first()
            .map_or(4096.0, |(_, c)| c.scene.control_rate_hz),
    )?;
    let live = match target {
        Some(t) => Live::open(
            &t,
            &format!("compare {rec_name}: {}", seen.join(" vs ")),
            &lanes,
            &view,
        )?,
        None => None,
    };
    let sig = crate::cli::signals::install();
    for (_, cfg) in cfgs.iter_mut() {
        cfg.interrupt = sig.clone();
    }
    let mut viewer = Viewer::new(live);
    let mut progress = RunProgress::new("compare", a.json);
    let cols = compare(&mut cfgs, &mut Both(&mut progress, &mut viewer))?;
    let rrd = viewer.finish()?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "record": rec_name,
                "runs": cols,
                "recording": rrd.map(|p| p.display().to_string()),
            })
        );
        return Ok(());
    }
    println!("{rec_name}, seed {}:", a.seed);
    print_table(&seen, &table_rows(&cols));
    for c in &cols {
        for d in c
            .diagnosis
            .iter()
            .chain(&c.loop_trial_note)
            .chain(&c.crossover_note)
        {
            println!("note ({}): {d}", c.lane);
        }
    }
    for c in &cols {
        println!("wrote {}", c.file);
    }
    if let Some(p) = rrd {
        println!("wrote {}", p.display());
    }
    Ok(())
}
