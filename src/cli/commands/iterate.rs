//! `bench iterate`: offline drive-file iteration through the experiment layer
//! (`lab::iterate`), a progress bar over the iterations, a table of how the error shrinks.

use super::sweep::run_args;
use crate::cli::args::{IterateArgs, TfSourceArg};
use crate::cli::exit::BadInput;
use crate::lab::{DEFAULT_GAIN, IterateOptions, iterate};

/// `bench iterate`.
pub fn command(a: IterateArgs) -> anyhow::Result<()> {
    if a.out.is_file() {
        return Err(BadInput(format!(
            "--out {}: is a file; name a folder for the iteration's run files and drive.h5",
            a.out.display()
        ))
        .into());
    }
    let mut ra = run_args(
        &a.record,
        a.controller,
        &a.scene.scene,
        &a.scene.specimen,
        &a.scene.sets,
        &a.run,
        a.seed,
        a.out.join("unused.h5"),
    );
    ra.ident = a.ident.clone();
    let mut cfg = super::run::config(&ra)?;
    let sig = crate::cli::signals::install();
    cfg.interrupt = sig.clone();
    let opts = IterateOptions {
        iterations: a.iterations,
        level: a.level,
        gain: a.gain.unwrap_or(DEFAULT_GAIN),
        runs_frf: a.tf_source == TfSourceArg::Runs,
        ..Default::default()
    };
    opts.validate(cfg.scene.control_rate_hz)?;
    let total = (opts.iterations + 1 + usize::from(opts.level < 1.0)) as u64;
    let pb = crate::cli::progress::bar(total, "iterating", "runs", a.json);
    pb.set_position(0);
    let out = iterate(&cfg, &opts, &a.out, &mut |r, _| {
        pb.inc(1);
        pb.set_message(format!("J2 {:.2} %", r.j2_nrmse_pct));
    });
    pb.finish_and_clear();
    let out = out?;
    let mut rrd_written = None;
    if let Some(rrd) = &a.rerun_save {
        // Each accepted iteration (and the full-level run) in its own lane, named by file.
        rrd_written = super::view::replay(&crate::cli::args::ViewArgs {
            files: out
                .rows
                .iter()
                .filter(|r| r.accepted)
                .map(|r| r.out.clone())
                .collect(),
            save: Some(rrd.clone()),
            connect: None,
            exaggeration: 10.0,
            rerun_rate_hz: None,
        })?;
    }
    if a.json {
        let v = serde_json::json!({
            "command": "iterate",
            "record": cfg.record_name,
            "controller": cfg.controller.name(),
            "compensation": cfg.compensation.name(),
            "specimen": cfg.scene.specimen,
            "level": opts.level,
            "gain": opts.gain,
            "corrected_lines": out.corrected_lines,
            "corrected_band_hz": [opts.tf.band_hz.0, opts.tf.band_hz.1],
            "drive": out.drive_path.display().to_string(),
            "iterations": out.rows,
            "rerun": rrd_written.as_ref().map(|p| p.display().to_string()),
        });
        println!("{v}");
        return Ok(());
    }
    println!(
        "drive-file iteration of {} with {} (compensation {}), {} specimen: gain {}, level {}; T measured on {} coherent lines in {:?} Hz",
        cfg.record_name,
        cfg.controller.name().to_uppercase(),
        cfg.compensation.name(),
        cfg.scene.specimen,
        opts.gain,
        opts.level,
        out.corrected_lines,
        opts.tf.band_hz
    );
    println!(
        "| iteration | level | gain | T from the runs % | J2 % | J2 noise-free % | J3 % | J1 ms | accepted | run file |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in &out.rows {
        if r.out.as_os_str().is_empty() {
            // A drive the table could not take: not run.
            println!(
                "| {} | {} | {} | {:.0} | — | — | — | — | no, not run: {} | |",
                r.iteration, r.level, r.gain, r.t_from_runs_pct, r.status
            );
            continue;
        }
        println!(
            "| {} | {} | {} | {:.0} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} |",
            r.iteration,
            r.level,
            r.gain,
            r.t_from_runs_pct,
            r.j2_nrmse_pct,
            r.j2_nrmse_true_pct,
            r.j3_peak_error_pct,
            r.j1_delay_ms,
            if r.accepted {
                "yes"
            } else {
                "no (retried at half gain)"
            },
            r.out.display()
        );
    }
    if let Some(p) = &rrd_written {
        println!("wrote {} (one lane per iteration)", p.display());
    }
    println!(
        "wrote {} (replay: {} run {} --drive {})",
        out.drive_path.display(),
        crate::cli::program(),
        a.record,
        out.drive_path.display()
    );
    Ok(())
}
