//! `bench perf --all-in`: the whole `bench run` timed phase by phase (see
//! `lab::time_all_in`), so a regression shows where it comes from.

use crate::cli::args::{PerfArgs, RecordArgs, StoreArg};
use crate::cli::exit::BadInput;
use crate::lab::time_all_in;

/// `bench perf --all-in`.
pub fn command(a: &PerfArgs) -> anyhow::Result<()> {
    if !(a.duration.is_finite() && a.duration >= 0.0) {
        return Err(BadInput(format!(
            "--duration {}: must be ≥ 0 s (0: whole record)",
            a.duration
        ))
        .into());
    }
    let controller = super::sweep::controller_arg(&a.controller)?;
    let scratch =
        std::env::temp_dir().join(format!("shakebench-perf-all-in-{}", std::process::id()));
    let rec = RecordArgs {
        scale: "fit".into(),
        plant: crate::cli::args::PlantArg::Nonlinear,
        store: StoreArg::Compact,
        duration: (a.duration > 0.0).then_some(a.duration),
        start: 0.0,
        pad: 5.0,
        record_dir: a.record_dir.clone(),
        no_cache: true,
        compensation: "none".into(),
    };
    let mut rows = Vec::new();
    for spec in super::split_list(&a.specimens) {
        let ra = super::sweep::run_args(
            &a.record,
            controller,
            &a.scene,
            &spec,
            &a.sets,
            &rec,
            1,
            scratch.join("run.h5"),
        );
        let cfg = super::run::config(&ra)?;
        if !a.json {
            eprintln!(
                "perf --all-in: {} {spec} {}…",
                cfg.record_name,
                cfg.controller.name()
            );
        }
        rows.push(time_all_in(&cfg, a.repeat, &scratch)?);
    }
    let _ = std::fs::remove_dir_all(&scratch);
    if a.json {
        println!("{}", serde_json::to_string(&rows)?);
        return Ok(());
    }
    for r in &rows {
        println!(
            "{} {} {}: {:.1} s simulated in {:.2} s all in ({:.0}× real time; median of {}), with an identification file; a fresh identification adds {:.2} s",
            r.record,
            r.specimen,
            r.controller,
            r.simulated_s,
            r.total_s,
            r.real_time_factor,
            r.totals_s.len(),
            r.fresh_identification_s
        );
        for (name, t) in r.phases_s.named() {
            println!(
                "  {name:<18} {:>7.3} s  {:>5.1} %",
                t,
                100.0 * t / r.total_s.max(1e-12)
            );
        }
    }
    Ok(())
}
