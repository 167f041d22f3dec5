//! `bench identify`: excite the twin under a weak centring loop and estimate the
//! open-loop FRFs valve → actuator displacement and valve → table acceleration.

use super::resolve_scene;
use crate::cli::args::{IdentifyArgs, PlantArg};
use crate::cli::exit::BadInput;
use crate::lab::Fidelity;
use crate::lab::{
    Adapt, IdentifyOptions, fit_models, identification_quality, identify_adapted,
    measure_rest_noise, write_identification,
};

/// Two finite numbers written `A:B`, or `None`.
fn finite_pair(s: &str) -> Option<(f64, f64)> {
    let (a, b) = s.split_once(':')?;
    let (a, b): (f64, f64) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
    (a.is_finite() && b.is_finite()).then_some((a, b))
}

/// Parse `LO:HI`.
pub fn parse_band(s: &str) -> Result<(f64, f64), BadInput> {
    finite_pair(s)
        .filter(|(lo, hi)| *lo >= 0.0 && hi > lo)
        .ok_or_else(|| {
            BadInput(format!(
                "--band-hz {s}: expected LO:HI in Hz with 0 ≤ LO < HI"
            ))
        })
}

/// Parse `HZ:GAIN`.
pub fn parse_emphasis(s: &str) -> Result<(f64, f64), BadInput> {
    finite_pair(s)
        .filter(|(hz, gain)| *hz >= 0.0 && *gain > 0.0)
        .ok_or_else(|| {
            BadInput(format!(
                "--emphasis {s}: expected HZ:GAIN, the corner in Hz (≥ 0) and the amplitude factor of the lines up to it (> 0; 0:1 is a flat drive)"
            ))
        })
}

/// `bench identify`.
pub fn command(a: IdentifyArgs) -> anyhow::Result<()> {
    super::require_out_file("--out", &a.out, "ident.h5")?;
    let (p, _) = resolve_scene(&a.scene)?;
    let fidelity = match a.plant {
        PlantArg::Linear => Fidelity::Linear,
        PlantArg::Nonlinear => Fidelity::Nonlinear,
    };
    let compensation = crate::lab::Compensation::parse(&a.compensation).map_err(BadInput)?;
    let d = IdentifyOptions::for_run(a.seed, compensation).within_nyquist(p.control_rate_hz);
    let (emphasis_below_hz, emphasis_gain) = match &a.emphasis {
        Some(e) => parse_emphasis(e)?,
        None => (d.emphasis_below_hz, d.emphasis_gain),
    };
    let o = IdentifyOptions {
        emphasis_below_hz,
        emphasis_gain,
        band_hz: match &a.band_hz {
            Some(b) => parse_band(b)?,
            None => d.band_hz,
        },
        duration_s: a.duration.unwrap_or(d.duration_s),
        period_s: a.period.unwrap_or(d.period_s),
        amplitude_v: a.amplitude_v.unwrap_or(d.amplitude_v),
        realizations: a.realizations.unwrap_or(d.realizations),
        loop_kp_v_per_m: a.loop_kp.unwrap_or(d.loop_kp_v_per_m),
        off_centre_share: a.off_centre.unwrap_or(d.off_centre_share),
        seed: a.seed,
        ..d
    };
    let t0 = std::time::Instant::now();
    o.validate(p.control_rate_hz)?;
    let sig = crate::cli::signals::install();
    let spin = crate::cli::progress::spinner(
        &format!(
            "identifying the open loop ({} s periodic random, {} s periods) and fitting",
            o.duration_s, o.period_s
        ),
        !crate::cli::progress::visible(a.json),
    );
    // What was not given adapts as a run's identification does (the level steps down,
    // the centring loop is sized), so the file equals the design a run makes inside.
    let adapt = Adapt {
        level: a.amplitude_v.is_none(),
        loop_gain: a.loop_kp.is_none(),
        realizations: a.realizations.is_none(),
        emphasis: a.emphasis.is_none(),
    };
    let id = identify_adapted(&p, fidelity, &o, adapt);
    spin.finish_and_clear();
    let crate::lab::CompensatedIdentification {
        id,
        dp,
        friction,
        notes,
        fits,
        off_centre,
    } = id?;
    crate::cli::signals::check(&sig, "during the identification")?;
    let rest = measure_rest_noise(&p, fidelity, a.seed, id.options.loop_kp_v_per_m)?;
    let lvdt = rest.lvdt_m;
    let res = id.resolution_hz(p.control_rate_hz);
    let models = match fits {
        Some(m) => m,
        None => fit_models(&id.frf, res)?,
    };
    let quality = identification_quality(&id.frf, &models.0, &models.1, res);
    crate::cli::signals::check(&sig, "before writing the identification")?;
    write_identification(
        &a.out,
        &p,
        &id,
        &rest,
        &models,
        &quality,
        &notes,
        off_centre.as_ref(),
    )?;
    let png = super::figures::png_beside(&a.out, "");
    super::figures::fig4(
        &png,
        &format!(
            "Open-loop FRFs — {} specimen, {} plant",
            p.specimen,
            fidelity.name()
        ),
        &id.frf,
        &models.1,
        &models.0,
    )?;
    let wall = t0.elapsed().as_secs_f64();
    // What the pressure feedback's transducers' noise moves the table by, whatever the
    // record (a run says what share of its reference that is).
    let dp_noise = dp.as_ref().map(|d| {
        crate::lab::dp_noise_acceleration(
            &id.frf,
            &id.load_pressure(),
            &d.loop_params(),
            rest.load_pressure_pa,
            p.control_rate_hz,
            crate::lab::DpDesignLimits::default().min_coherence,
        )
    });
    let f = &id.frf;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    if a.json {
        let v = serde_json::json!({
            "command": "identify",
            "scene": p.scene, "specimen": p.specimen, "plant": fidelity.name(), "seed": a.seed,
            "out": a.out.display().to_string(),
            "lines": f.frequency_hz.len(),
            "resolution_hz": p.control_rate_hz / id.period as f64,
            "band_hz": [o.band_hz.0, o.band_hz.1],
            "mean_coherence_displacement": mean(&f.coherence_displacement),
            "mean_coherence_acceleration": mean(&f.coherence_acceleration),
            "wall_time_s": wall,
            "lvdt_noise_m": lvdt,
            "load_pressure_noise_pa": rest.load_pressure_pa,
            "model": { "acceleration": models.0, "displacement": models.1 },
            "protocol": o,
            // What the protocol adapted to the table (level, loop gain, realisations).
            "identified": {
                "amplitude_v": id.options.amplitude_v,
                "emphasis_below_hz": id.options.emphasis_below_hz,
                "emphasis_gain": id.options.emphasis_gain,
                "excitation_signal_rms_v": crate::lab::excitation_rms(&id.excitation),
                "loop_kp_v_per_m": id.options.loop_kp_v_per_m,
                "realizations": id.options.realizations,
                // Its load pressure rms over the supply-minus-return span, as measured.
                "valve_load_share": crate::lab::load_share(&id),
            },
            // The same identification with the piston held off mid stroke (plain designs).
            "off_centre": off_centre.as_ref().map(|c| serde_json::json!({
                "offset_m": c.offset_m,
                "mean_coherence_displacement": [mean(&c.plus.coherence_displacement), mean(&c.minus.coherence_displacement)],
                "mean_coherence_acceleration": [mean(&c.plus.coherence_acceleration), mean(&c.minus.coherence_acceleration)],
            })),
            "quality": { "pass": quality.pass(), "gates": quality.gates },
            "compensation": id.options.compensation.name(),
            "notes": notes,
            "dp": dp.as_ref().map(|d| serde_json::json!({
                "gain_v_per_pa": d.loop_params().gain_v_per_pa, "highpass_hz": d.params.highpass_hz,
                "damps": d.damps(), "best_gain_v_per_pa": d.params.gain_v_per_pa,
                "lead_deg": d.params.lead_deg, "lead_center_hz": d.params.lead_center_hz,
                "oil_column_hz": d.oil_column_hz, "peak_ratio_before": d.peak_ratio_before,
                "peak_ratio_after": d.peak_ratio_after, "modulus_margin": d.modulus_margin,
                "noise_acceleration_m_per_s2": dp_noise,
            })),
            "friction": friction.as_ref().map(|f| serde_json::json!({
                "params": f.params, "viscous_pa_s_per_m": f.viscous_pa_s_per_m,
                "residual_pa": f.residual_pa, "residual_without_pa": f.residual_without_pa,
                "test_peak_velocity_m_per_s": f.test_peak_velocity_m_per_s,
                "area_check": f.area_check, "flow_fit_error": f.flow_fit_error,
            })),
            "flow": id.options.oil_column.as_ref().map(|c| serde_json::json!({
                "oil_column": c,
                "law": id.options.flow.as_ref().map(|f| &f.params),
            })),
        });
        println!("{v}");
    } else {
        println!(
            "identified {} ({} specimen, {} plant): {} lines from {:.2} to {:.1} Hz at {:.3} Hz resolution, {} periods",
            p.scene,
            p.specimen,
            fidelity.name(),
            f.frequency_hz.len(),
            f.frequency_hz.first().copied().unwrap_or(0.0),
            f.frequency_hz.last().copied().unwrap_or(0.0),
            p.control_rate_hz / id.period as f64,
            id.periods
        );
        let drive = if id.options.is_emphasised() {
            format!(
                "{} V rms level, the lines up to {} Hz {}× stronger: {:.3} V rms",
                id.options.amplitude_v,
                id.options.emphasis_below_hz,
                crate::signal::num_sig(id.options.emphasis_gain, 3),
                crate::lab::excitation_rms(&id.excitation)
            )
        } else {
            format!("{} V rms, flat", id.options.amplitude_v)
        };
        println!("excitation: {drive}");
        let load = crate::lab::load_share(&id);
        if load.is_finite() {
            println!(
                "valve load: P_L {:.1} % of the supply-minus-return pressure rms (a design without the flow law is identified at ≤ {:.0} % where its gates allow)",
                100.0 * load,
                100.0 * crate::lab::IDENT_MAX_LOAD_SHARE
            );
        }
        println!(
            "mean coherence: displacement {:.3}, acceleration {:.3}",
            mean(&f.coherence_displacement),
            mean(&f.coherence_acceleration)
        );
        if let Some(c) = &off_centre {
            println!(
                "off mid stroke: identified again at +{0:.1} and −{0:.1} mm (mean coherence displacement {1:.3} / {2:.3}, acceleration {3:.3} / {4:.3}); a run's design weighs the three by where its record's strong motion takes the table",
                1e3 * c.offset_m,
                mean(&c.plus.coherence_displacement),
                mean(&c.minus.coherence_displacement),
                mean(&c.plus.coherence_acceleration),
                mean(&c.minus.coherence_acceleration)
            );
        }
        for (name, m) in [
            ("valve→acceleration", &models.0),
            ("valve→displacement", &models.1),
        ] {
            let (nb, na) = m.orders();
            println!(
                "fit {name}: orders {nb}/{na}, delay {:.2} ms, relative error {:.3}",
                1e3 * m.delay_s,
                m.fit_error
            );
        }
        println!(
            "noise at rest: LVDT {:.1} µm, load pressure {:.1} kPa",
            1e6 * lvdt,
            1e-3 * rest.load_pressure_pa
        );
        if !id.options.compensation.is_none() {
            println!(
                "identified with --compensation {}",
                id.options.compensation.name()
            );
        }
        if let Some(d) = dp.as_ref().filter(|d| !d.damps()) {
            println!(
                "dp design: left open (K_dp 0): the best gain, {:.3e} V/Pa with a {:.0}° lead, takes the oil column's velocity-response peak at {:.1} Hz only {:.2}× → {:.2}× its 1 Hz level (less than a fifth off)",
                d.params.gain_v_per_pa,
                d.params.lead_deg,
                d.oil_column_hz,
                d.peak_ratio_before,
                d.peak_ratio_after,
            );
        } else if let Some(d) = &dp {
            println!(
                "dp design: K_dp {:.3e} V/Pa, high-pass {:.1} Hz, lead {:.0}° at {:.1} Hz; oil column at {:.1} Hz, velocity-response peak {:.2}× → {:.2}× its 1 Hz level, modulus margin {:.2}; the transducers' noise through it moves the table by {:.1} mm/s² rms",
                d.params.gain_v_per_pa,
                d.params.highpass_hz,
                d.params.lead_deg,
                d.params.lead_center_hz,
                d.oil_column_hz,
                d.peak_ratio_before,
                d.peak_ratio_after,
                d.modulus_margin,
                1e3 * dp_noise.unwrap_or(0.0)
            );
        }
        if let (Some(c), Some(f)) = (&id.options.oil_column, &id.options.flow) {
            let [c0, cp, cm] = c.compliance_v_s_per_pa;
            println!(
                "flow design: valve lag {:.2} ms, horizon {:.2} ms, A/k_v {:.2} V·s/m, leakage C_l/k_v {:.2e} V/Pa; oil-column test: {} (compliance at ±{:.0} mm {:.3}× / {:.3}× mid stroke's)",
                1e3 * f.params.valve_lag_s,
                1e3 * f.params.horizon_s,
                f.params.area_v_s_per_m,
                f.params.leakage_v_per_pa,
                // 0: the compliance moved less than 0.5 % off mid stroke (a long column).
                if c.half_length_m > 0.0 {
                    format!("L = V_t/(2A) = {:.1} mm", 1e3 * c.half_length_m)
                } else {
                    "no stiffening seen, chambers taken as equal".to_string()
                },
                1e3 * c.offset_m,
                cp / c0,
                cm / c0
            );
        }
        if let Some(f) = &friction {
            println!(
                "friction design: {:.1} kPa Coulomb (as load pressure) with a {:.2} mm/s transition (test at {:.1} mm/s peak; residual {:.2} kPa, {:.2} kPa without it); flow path C_h/k_v {:.3e} V·s/Pa, valve lag {:.2} ms, lead {:.2} ms (fit error {:.3}, area check {:.3})",
                1e-3 * f.params.pressure_pa,
                1e3 * f.params.transition_m_per_s,
                1e3 * f.test_peak_velocity_m_per_s,
                1e-3 * f.residual_pa,
                1e-3 * f.residual_without_pa,
                f.params.compliance_v_s_per_pa,
                1e3 * f.params.valve_lag_s,
                1e3 * f.params.lead_s,
                f.flow_fit_error,
                f.area_check
            );
        }
        for n in &notes {
            println!("note: {n}");
        }
        println!("quality gates:");
        for g in &quality.gates {
            println!("  {}", g.line());
        }
        if !quality.pass() {
            println!(
                "warning: this identification fails its quality gates; a design from it is refused:\n{}",
                quality.failure_message()
            );
        }
        println!(
            "wrote {} and {} ({wall:.1} s)",
            a.out.display(),
            png.display()
        );
    }
    Ok(())
}
