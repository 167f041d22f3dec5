//! `bench run`: resolve the arguments into one run configuration, run it through the
//! experiment layer, write the run file and print what a table engineer reads.

use super::resolve_scene;
use crate::cli::args::{ControllerArg, PlantArg, RunArgs, StoreArg};
use crate::cli::exit::BadInput;
use crate::cli::progress::RunProgress;
use crate::lab::{
    AttcSettings, Both, Compensation, ControllerChoice, DfcsSettings, Drive, Fidelity, PidParams,
    RunConfig, RunOutcome, RunStatus, StorePolicy, check_output, execute_and_write, partial_out,
    record_name,
};
use crate::records::{ConditionParams, resolve_record};

/// The plant fidelity `--plant` asks for.
pub fn fidelity(p: PlantArg) -> Fidelity {
    match p {
        PlantArg::Linear => Fidelity::Linear,
        PlantArg::Nonlinear => Fidelity::Nonlinear,
    }
}

/// The identification cache folder, unless `--no-cache` or SHAKEBENCH_NO_CACHE=1.
pub fn cache_dir(no_cache: bool) -> Option<std::path::PathBuf> {
    let off = std::env::var("SHAKEBENCH_NO_CACHE").is_ok_and(|v| !v.is_empty() && v != "0");
    if no_cache || off {
        None
    } else {
        crate::lab::default_cache_dir()
    }
}

/// Most `--crossover-hz` takes, Hz: a quarter of the lowest oil column of the tables
/// checked (session 25's 7 Hz column on 0.8e-3 m²), beyond which the loop is not the
/// drift-holding loop the paper closes.
pub const MAX_CROSSOVER_HZ: f64 = 20.0;

/// Resolve and validate `bench run`'s arguments into one run configuration.
pub fn config(a: &RunArgs) -> anyhow::Result<RunConfig> {
    let (scene, source) = resolve_scene(&a.scene)?;
    let scale_arg = super::check::parse_scale(&a.scale)?;
    if let Some(d) = a.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(BadInput(format!("--duration {d}: must be > 0 s")).into());
    }
    for (flag, v) in [("--pad", a.pad), ("--start", a.start)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(BadInput(format!("{flag} {v}: must be ≥ 0 s")).into());
        }
    }
    let record = resolve_record(&a.record, a.records.as_deref())?;
    if a.controller != ControllerArg::Pid
        && let Some((flag, v)) = [("--kp", a.kp), ("--ki", a.ki), ("--kd", a.kd)]
            .into_iter()
            .find_map(|(n, v)| v.map(|v| (n, v)))
    {
        return Err(BadInput(format!(
            "{flag} {v}: sets a gain of --controller pid only; ATTC's and DFCS's gains are designed from the identification (see `bench run --help`)"
        ))
        .into());
    }
    if let Some(f) = a.crossover_hz {
        if a.controller != ControllerArg::Attc {
            return Err(BadInput(format!(
                "--crossover-hz {f}: sets ATTC's displacement-loop crossover, not --controller {}'s",
                if a.controller == ControllerArg::Dfcs { "dfcs" } else { "pid" }
            ))
            .into());
        }
        if !(f.is_finite() && f > 0.0 && f <= MAX_CROSSOVER_HZ) {
            return Err(BadInput(format!(
                "--crossover-hz {f}: must be > 0 and ≤ {MAX_CROSSOVER_HZ} Hz (the loop only holds the table's drift and what the feed-forward misses low in the band; the design lowers its gain to 6 dB of margin)"
            ))
            .into());
        }
    }
    let controller = match a.controller {
        ControllerArg::Attc => ControllerChoice::Attc(AttcSettings {
            feedback_crossover_hz: a
                .crossover_hz
                .unwrap_or(AttcSettings::default().feedback_crossover_hz),
            ..AttcSettings::default()
        }),
        ControllerArg::Dfcs => ControllerChoice::Dfcs(DfcsSettings::default()),
        ControllerArg::Pid => {
            let d = PidParams::default();
            let pid = PidParams {
                kp_v_per_m: a.kp.unwrap_or(d.kp_v_per_m),
                ki_v_per_m_s: a.ki.unwrap_or(d.ki_v_per_m_s),
                kd_v_s_per_m: a.kd.unwrap_or(d.kd_v_s_per_m),
                dt_s: scene.dt(),
                ..d
            };
            for (n, v) in [
                ("--kp", pid.kp_v_per_m),
                ("--ki", pid.ki_v_per_m_s),
                ("--kd", pid.kd_v_s_per_m),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(BadInput(format!(
                        "{n} {v}: must be finite and ≥ 0 (a negative gain feeds the tracking error back with the wrong sign)"
                    ))
                    .into());
                }
            }
            ControllerChoice::Pid(pid)
        }
    };
    let compensation = Compensation::parse(&a.compensation).map_err(BadInput)?;
    if !compensation.is_none() && !controller.needs_identification() {
        return Err(BadInput(format!(
            "--compensation {}: applies to ATTC and DFCS (designed from an identification made with it), not to --controller {}",
            a.compensation,
            controller.name()
        ))
        .into());
    }
    if let Some(out) = &a.out {
        check_output(out, &record, a.overwrite)?;
    }
    let condition = ConditionParams {
        highpass_hz: a.highpass_hz,
        pad_s: a.pad,
        scale: scale_arg.unwrap_or(1.0),
        start_s: a.start,
        duration_s: a.duration,
        ..Default::default()
    };
    condition.validate().map_err(BadInput)?;
    let mut cfg = RunConfig {
        record_name: record_name(&record),
        record,
        condition,
        scene,
        source,
        fidelity: fidelity(a.plant),
        controller,
        seed: a.seed,
        out: Default::default(),
        ident: a.ident.clone(),
        profile: false,
        fit_scale: scale_arg.is_none(),
        force: a.force,
        interrupt: None,
        store: match a.store {
            StoreArg::Compact => StorePolicy::Compact,
            StoreArg::Full => StorePolicy::Full,
        },
        ident_cache: cache_dir(a.no_cache),
        compensation,
        drive: match &a.drive {
            Some(path) => Some((path.clone(), std::sync::Arc::new(Drive::read(path)?))),
            None => None,
        },
        loop_trial: a.crossover_hz.is_none(),
    };
    cfg.out = a.out.clone().unwrap_or_else(|| cfg.default_out());
    Ok(cfg)
}

/// One-paragraph design summary for the terminal.
fn print_design(o: &RunOutcome) {
    let Some(d) = &o.design_inputs else { return };
    let show = |name: &str, m: &crate::lab::RationalModel| {
        let (nb, na) = m.orders();
        println!(
            "  fit {name}: {nb}/{na}, delay {:.2} ms, error {:.3}; poles {}",
            1e3 * m.delay_s,
            m.fit_error,
            m.poles()
                .iter()
                .filter(|p| p.im >= 0.0)
                .map(|p| if p.im.abs() > 1e-9 {
                    format!(
                        "{:.1}Hz/ζ{:.3}",
                        p.norm() / std::f64::consts::TAU,
                        -p.re / p.norm()
                    )
                } else {
                    format!("{:.1}Hz", p.norm() / std::f64::consts::TAU)
                })
                .collect::<Vec<_>>()
                .join(" ")
        );
    };
    println!(
        "  design from {} ({:.1} s): LVDT noise {:.1} µm, {} quality gates passed",
        d.source,
        o.design_time_s,
        1e6 * d.lvdt_noise_m,
        d.quality.gates.len()
    );
    for n in &d.notes {
        eprintln!("note: {n}");
    }
    if let Some((a, pct)) = crate::lab::dp_noise_on(d, &o.reference) {
        println!(
            "  pressure feedback: its transducers' noise moves the table by {:.1} mm/s² rms, {pct:.1} % of the reference's rms (predicted; left open above {} %)",
            1e3 * a,
            crate::lab::DP_NOISE_MAX_SHARE_PCT
        );
    }
    show("u→a", &d.h_au);
    show("u→x", &d.h_xu);
    let g = &o.design;
    match g["type"].as_str() {
        Some("attc") => {
            let (kp, rule) = (
                g["kp_v_per_m"].as_f64().unwrap_or(0.0),
                g["rule_kp_v_per_m"].as_f64().unwrap_or(0.0),
            );
            let lowered = if kp < rule {
                format!(
                    " (lowered from the crossover rule's {rule:.2} V/m to {} dB gain margin)",
                    g["settings"]["min_gain_margin_db"]
                )
            } else {
                String::new()
            };
            println!(
                "  ATTC: G_ff {} Hz order {}, τ_t {:.2} ms, K_p {kp:.2} V/m{lowered}, K_d {:.3} V·s/m, Kalman {} states",
                g["settings"]["gff_corner_hz"],
                g["settings"]["gff_order"],
                1e3 * g["intentional_delay_tau_s"].as_f64().unwrap_or(0.0),
                g["kd_v_s_per_m"].as_f64().unwrap_or(0.0),
                g["kalman"]["states"]
            )
        }
        Some("dfcs") => {
            let (kp, rule) = (
                g["pid"]["kp_v_per_m"].as_f64().unwrap_or(0.0),
                g["rule_kp_v_per_m"].as_f64().unwrap_or(0.0),
            );
            let lowered = if kp < rule {
                format!(
                    " (lowered from the gain-margin rule's {rule:.1} V/m to the loop's margins)"
                )
            } else {
                String::new()
            };
            println!(
                "  DFCS: PI K_p {kp:.1} V/m{lowered}, K_i {:.1} V/(m·s) ({:.2} dB gain margin at {:.1} Hz, {:.1}° phase margin), shaping by 1/T(s), G_ff {} Hz",
                g["pid"]["ki_v_per_m_s"].as_f64().unwrap_or(0.0),
                g["gain_margin_db"].as_f64().unwrap_or(f64::NAN),
                g["phase_crossover_hz"].as_f64().unwrap_or(0.0),
                g["phase_margin_deg"].as_f64().unwrap_or(f64::NAN),
                g["settings"]["gff_corner_hz"]
            )
        }
        _ => {}
    }
}

/// `bench run`.
pub fn command(a: RunArgs) -> anyhow::Result<()> {
    let mut cfg = config(&a)?;
    cfg.interrupt = crate::cli::signals::install();
    let target = super::live::target(&a.rerun)?;
    // Checked whether or not a viewer is asked for: a bad flag is refused, never ignored.
    let view = super::live::ViewOpts::new(
        a.rerun.exaggeration,
        a.rerun.rerun_rate_hz,
        cfg.scene.control_rate_hz,
    )?;
    let live = match &target {
        Some(t) => super::live::Live::open(
            t,
            &format!(
                "{} {} {}",
                cfg.record_name,
                cfg.controller.name(),
                cfg.scene.specimen
            ),
            &[super::live::LaneSpec::from_scene(
                cfg.controller.name(),
                &cfg.scene,
            )],
            &view,
        )?,
        None => None,
    };
    let mut viewer = super::live::Viewer::new(live);
    let mut progress = RunProgress::new(cfg.controller.name(), a.json);
    let out = cfg.out.clone();
    let (o, written) = execute_and_write(
        &cfg,
        None,
        &mut Both(&mut progress, &mut viewer),
        |status| partial_out(&out, status),
    )?;
    cfg.out = written;
    if matches!(o.data.status, RunStatus::Completed) && crate::cli::signals::raised(&cfg.interrupt)
    {
        return Err(crate::cli::exit::Interrupted(format!(
            "interrupted while writing; the run had completed and {} is complete",
            cfg.out.display()
        ))
        .into());
    }
    if let Some(rrd) = viewer.finish()?
        && !a.json
    {
        println!("  wrote {}", rrd.display());
        // The viewer was given the first tick loop as it ran, not a loop trial's.
        if let Some(t) = o.loop_trial.as_ref().filter(|t| t.kept_tried()) {
            println!(
                "  note: {} holds the {} Hz loop's run, streamed as it ran; {} holds the {} Hz loop trial's, kept (`{} view {}` shows it)",
                rrd.display(),
                t.asked_hz,
                cfg.out.display(),
                t.kept_hz,
                crate::cli::program(),
                cfg.out.display()
            );
        }
    }
    let sim_s = o.data.len() as f64 / o.reference.fs_hz;
    let diagnosis = crate::lab::run_diagnosis(&cfg, &o);
    let advice = crate::lab::crossover_advice(&cfg, &o);
    if a.json {
        let v = serde_json::json!({
            "record": cfg.record_name,
            "controller": cfg.controller.name(),
            "specimen": cfg.scene.specimen,
            "scene": cfg.scene.scene,
            "plant": cfg.fidelity.name(),
            "scale": o.reference.scale,
            "scale_reason": o.scale_reason,
            "record_notes": o.record_notes,
            "seed": cfg.seed,
            "out": cfg.out.display().to_string(),
            "duration_s": sim_s,
            "wall_time_s": o.wall_time_s,
            "real_time_factor": sim_s / o.wall_time_s.max(1e-9),
            "metrics": o.metrics,
            "peaks": o.peaks,
            "status": o.data.status.name(),
            "phases_s": o.phases,
            "design_source": o.design_inputs.as_ref().map(|d| d.source.clone()),
            "design_notes": o.design_inputs.as_ref().map(|d| d.notes.clone()).unwrap_or_default(),
            "diagnosis": diagnosis,
            "crossover_outlook": advice.outlook,
            "suggested_crossover_hz": advice.suggested.as_ref().map(|r| r.crossover_hz),
            "loop_trial": o.loop_trial,
            "dp_noise": o.design_inputs.as_ref().and_then(|d| crate::lab::dp_noise_on(d, &o.reference)).map(|(a, pct)| serde_json::json!({"acceleration_m_per_s2": a, "share_pct": pct})),
        });
        println!("{v}");
        return tripped(&o, &cfg);
    }
    let m = &o.metrics.tracking;
    let j2_true = o.metrics.j2_nrmse_true_pct;
    let g = crate::records::G;
    print_design(&o);
    println!(
        "{} × {:.3} on {} ({} specimen, {} plant), controller {}, seed {}",
        cfg.record_name,
        o.reference.scale,
        cfg.scene.scene,
        cfg.scene.specimen,
        cfg.fidelity.name(),
        cfg.controller.name(),
        cfg.seed
    );
    for f in [&cfg.source.scene_file, &cfg.source.specimen_file] {
        if !f.ends_with("(embedded)") && !f.ends_with("(generated)") {
            println!("  from file {f}");
        }
    }
    println!("  scale {:.3}: {}", o.reference.scale, o.scale_reason);
    for n in &o.record_notes {
        println!("  note: {n}");
    }
    // Where the load is high enough for the valve law to show in a linear design's error
    // (plain ATTC's 2–10 Hz band is ≥ 5 % of σ(r) from about 12 % load on this table).
    if !cfg.compensation.flow
        && cfg.controller.needs_identification()
        && let Some(rep) = &o.envelope
        && crate::lab::peak_load_fraction(rep).is_some_and(|p| p >= 0.12)
        && let Some(note) = crate::lab::valve_law_note(rep)
    {
        print!("{note}");
    }
    println!(
        "  {:.1} s simulated in {:.2} s ({:.1}× real time)",
        sim_s,
        o.wall_time_s,
        sim_s / o.wall_time_s.max(1e-9)
    );
    println!(
        "  peak table acceleration {:.3} g (reference {:.3} g); actuator stroke {:.2} mm, force {:.2} kN, command {:.2} V",
        o.peaks.table_acceleration_m_per_s2 / g,
        o.peaks.reference_acceleration_m_per_s2 / g,
        1e3 * o.peaks.actuator_displacement_m,
        o.peaks.actuator_force_n / 1e3,
        o.peaks.valve_command_v
    );
    println!(
        "  tracking: J1 delay {:.2} ms, J2 NRMSE {:.1} % (noise-free {:.1} %), J3 peak error {:.1} %, PGA error {:+.1} %, correlation {:.3}",
        m.j1_delay_ms, m.j2_nrmse_pct, j2_true, m.j3_peak_error_pct, m.pga_error_pct, m.correlation
    );
    // Where the accelerometer's noise, not the table, makes most of the measured error
    // (a weak record scaled to the stroke), say so: a user would otherwise tune the
    // controller against the sensor.
    if m.j2_nrmse_pct > 1.5 * j2_true && m.j2_nrmse_pct > 2.0 {
        let noise = (m.j2_nrmse_pct.powi(2) - j2_true.powi(2)).max(0.0).sqrt();
        println!(
            "  note: the accelerometer's noise is {noise:.1} % of the reference's σ here (peak {:.3} g): it, not the table, makes most of the measured J2",
            o.peaks.reference_acceleration_m_per_s2 / g
        );
    }
    println!(
        "  J2 by error band (<2 | 2–10 | 10–20 | 20–35 | >35 Hz): {} %; out-of-band energy {:.1} %",
        m.j2_band_pct
            .iter()
            .map(|b| format!("{b:.1}"))
            .collect::<Vec<_>>()
            .join(" | "),
        m.out_of_band_pct
    );
    if let Some(h) = &diagnosis {
        println!("  note: {h}");
    }
    if let Some(n) = &advice.note {
        println!("  note: {n}");
    }
    println!("  wrote {}", cfg.out.display());
    let bench = crate::cli::program();
    println!(
        "  look at it: {bench} view {} (Rerun viewer), or add --rerun to stream live; {bench} report {} --specimen {} for the paper's figures; {bench} compare {} --controllers attc,dfcs --specimen {} for ATTC against the conventional DFCS",
        cfg.out.display(),
        cfg.record_name,
        cfg.scene.specimen,
        cfg.record_name,
        cfg.scene.specimen
    );
    tripped(&o, &cfg)
}

/// A tripped run ends with an error (exit code 4) after its file is written.
fn tripped(o: &RunOutcome, cfg: &RunConfig) -> anyhow::Result<()> {
    match &o.data.status {
        RunStatus::Completed => Ok(()),
        RunStatus::Interrupted { tick } => Err(crate::cli::exit::Interrupted(format!(
            "interrupted at t = {:.4} s (tick {tick}); controlled stop done, run file {} has status \"interrupted\"",
            *tick as f64 / cfg.scene.control_rate_hz,
            cfg.out.display()
        ))
        .into()),
        RunStatus::Tripped { reason, tick } => Err(crate::cli::exit::Tripped(format!(
            "interlock tripped at t = {:.4} s (tick {tick}): {reason}; controlled stop done, run file {} has status \"tripped\"",
            *tick as f64 / cfg.scene.control_rate_hz,
            cfg.out.display()
        ))
        .into()),
    }
}
