//! `bench identify`: excite the twin under a weak centring loop and estimate the
//! open-loop FRFs valve → actuator displacement and valve → table acceleration.

use super::resolve_scene;
use crate::cli::args::{IdentifyArgs, PlantArg};
use crate::cli::exit::BadInput;
use crate::ident::{
    ExcitationLoop, ExcitationLoopParams, ExcitationParams, Frf, estimate_frf, periodic_random,
};
use crate::io::H5Writer;
use crate::plant::{Fidelity, Twin, TwinInit};
use crate::scene::SceneParams;
use crate::signal::next_fast_len;
use crate::sim::{RunData, RunInputs, run};
use serde::Serialize;
use std::path::Path;

/// Identification settings.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IdentifyOptions {
    pub band_hz: (f64, f64),
    pub duration_s: f64,
    pub period_s: f64,
    pub amplitude_v: f64,
    pub loop_kp_v_per_m: f64,
    pub seed: u64,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self {
            band_hz: (0.1, 200.0),
            duration_s: 48.0,
            period_s: 8.0,
            amplitude_v: 0.5,
            loop_kp_v_per_m: 20.0,
            seed: 1,
        }
    }
}

/// Result of an identification run.
pub struct Identification {
    pub frf: Frf,
    pub data: RunData,
    pub excitation: Vec<f64>,
    pub period: usize,
    pub periods: usize,
    pub skip_periods: usize,
    pub options: IdentifyOptions,
    pub fidelity: Fidelity,
}

/// Start-up transient discarded before averaging, s.
pub const SETTLE_S: f64 = 10.0;

/// How samples are aligned in the FRFs (stored in the file).
pub const ALIGNMENT: &str = "u[k] is the valve command computed at tick k and held (ZOH) over \
[kT,(k+1)T); outputs[k] are the transducer readings at tick k, i.e. the plant state at t=kT \
before u[k] acts (linear plant: no sensor delay; nonlinear plant: sensor_delay_samples more). \
The FRFs are therefore the ZOH-discretised open loop from command to reading.";

/// Parse `LO:HI`.
pub fn parse_band(s: &str) -> Result<(f64, f64), BadInput> {
    let bad = || {
        BadInput(format!(
            "--band-hz {s}: expected LO:HI in Hz with 0 ≤ LO < HI"
        ))
    };
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let lo: f64 = a.trim().parse().map_err(|_| bad())?;
    let hi: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
        return Err(bad());
    }
    Ok((lo, hi))
}

/// Run the identification on a scene.
pub fn identify(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
) -> anyhow::Result<Identification> {
    let fs = p.control_rate_hz;
    if o.band_hz.1 > 0.5 * fs {
        return Err(BadInput(format!(
            "band upper edge {} Hz is above the Nyquist frequency {} Hz",
            o.band_hz.1,
            0.5 * fs
        ))
        .into());
    }
    if !(o.period_s > 0.0 && o.duration_s >= 2.0 * o.period_s) {
        return Err(BadInput(format!(
            "--duration {} s must hold at least two periods of {} s (leading periods are discarded)",
            o.duration_s, o.period_s
        ))
        .into());
    }
    if !(o.amplitude_v.is_finite() && o.amplitude_v > 0.0) {
        return Err(BadInput(format!("--amplitude-v {} must be > 0", o.amplitude_v)).into());
    }
    let period = next_fast_len((o.period_s * fs).round() as usize);
    // Discard whole periods covering at least SETTLE_S of start-up transient (a 2 %-damped
    // 3 Hz specimen mode decays with τ ≈ 2.7 s), then average at least two more.
    let skip_periods = ((SETTLE_S * fs) / period as f64).ceil().max(1.0) as usize;
    let periods = ((o.duration_s * fs) as usize / period).max(skip_periods + 2);
    let exc = ExcitationParams {
        fs_hz: fs,
        period,
        periods,
        band_lo_hz: o.band_hz.0,
        band_hi_hz: o.band_hz.1,
        rms_v: o.amplitude_v,
        seed: o.seed.wrapping_add(0x5eed),
    };
    let r = periodic_random(&exc);
    let ticks = r.len() as u64;
    let twin = Twin::new(
        p,
        &TwinInit {
            fidelity,
            seed: o.seed,
            fixed_leading: 0,
        },
    )?;
    let ctrl = ExcitationLoop::new(
        ExcitationLoopParams {
            kp_v_per_m: o.loop_kp_v_per_m,
        },
        r.clone(),
    );
    let zeros = vec![0.0; r.len()];
    let (data, _) = run(
        RunInputs {
            twin,
            controller: Box::new(ctrl),
            fs_hz: fs,
            reference_acceleration: zeros.clone(),
            reference_velocity: zeros.clone(),
            reference_displacement: zeros,
            ticks,
            profile: false,
            interlocks: None,
            interrupt: None,
        },
        |_, _, _| {},
    )?;
    let frf = estimate_frf(
        &r,
        &data.valve_command,
        &data.actuator_displacement,
        &data.table_acceleration,
        fs,
        period,
        skip_periods * period,
        o.band_hz,
    );
    Ok(Identification {
        frf,
        data,
        excitation: r,
        period,
        periods,
        skip_periods,
        options: o.clone(),
        fidelity,
    })
}

/// Write an identification to HDF5.
pub fn write_identification(
    path: &Path,
    p: &SceneParams,
    id: &Identification,
    lvdt_noise_m: f64,
    models: &(crate::ident::RationalModel, crate::ident::RationalModel),
) -> anyhow::Result<()> {
    let w = H5Writer::create(path)?;
    super::design::write_model(&w, "/identification/model/acceleration", &models.0)?;
    super::design::write_model(&w, "/identification/model/displacement", &models.1)?;
    w.attr_f64("/identification", "lvdt_noise_m", lvdt_noise_m)?;
    w.attr_str("/", "command", "identify")?;
    w.attr_str("/", "scene", &p.scene)?;
    w.attr_str("/", "specimen", &p.specimen)?;
    w.attr_str("/", "plant", id.fidelity.name())?;
    w.attr_u64("/", "seed", id.options.seed)?;
    w.attr_f64("/", "control_rate_hz", p.control_rate_hz)?;
    w.attr_str("/", "shakebench_version", crate::VERSION)?;
    w.attr_str("/", "scene_json", &serde_json::to_string(p)?)?;
    let g = "/identification";
    w.attr_str(g, "alignment", ALIGNMENT)?;
    w.attr_str(g, "estimator", "H1 with the excitation r as instrument: H = S_ry/S_ru; rectangular window, segments = excitation period, leading periods (≥ 10 s) discarded")?;
    w.attr_f64(g, "band_lo_hz", id.options.band_hz.0)?;
    w.attr_f64(g, "band_hi_hz", id.options.band_hz.1)?;
    w.attr_u64(g, "period_samples", id.period as u64)?;
    w.attr_u64(g, "periods", id.periods as u64)?;
    w.attr_u64(g, "discarded_periods", id.skip_periods as u64)?;
    w.attr_f64(g, "excitation_rms_v", id.options.amplitude_v)?;
    w.attr_f64(g, "loop_kp_v_per_m", id.options.loop_kp_v_per_m)?;
    w.vector("/identification/frequency_hz", &id.frf.frequency_hz, "Hz")?;
    w.complex(
        "/identification/valve_to_displacement",
        &id.frf.valve_to_displacement,
        "m/V",
    )?;
    w.complex(
        "/identification/valve_to_acceleration",
        &id.frf.valve_to_acceleration,
        "m/s^2/V",
    )?;
    w.vector(
        "/identification/coherence_displacement",
        &id.frf.coherence_displacement,
        "1",
    )?;
    w.vector(
        "/identification/coherence_acceleration",
        &id.frf.coherence_acceleration,
        "1",
    )?;
    w.vector("/identification/excitation", &id.excitation, "V")?;
    w.vector("/time_s", &id.data.time_s(), "s")?;
    w.vector("/valve/command", &id.data.valve_command, "V")?;
    w.vector(
        "/actuator/displacement",
        &id.data.actuator_displacement,
        "m",
    )?;
    w.vector("/table/acceleration", &id.data.table_acceleration, "m/s^2")?;
    w.commit()?;
    Ok(())
}

/// `bench identify`.
pub fn command(a: IdentifyArgs) -> anyhow::Result<()> {
    let (p, _) = resolve_scene(&a.scene)?;
    let fidelity = match a.plant {
        PlantArg::Linear => Fidelity::Linear,
        PlantArg::Nonlinear => Fidelity::Nonlinear,
    };
    let o = IdentifyOptions {
        band_hz: parse_band(&a.band_hz)?,
        duration_s: a.duration,
        period_s: a.period,
        amplitude_v: a.amplitude_v,
        loop_kp_v_per_m: a.loop_kp,
        seed: a.seed,
    };
    let t0 = std::time::Instant::now();
    let id = identify(&p, fidelity, &o)?;
    let lvdt = super::design::measure_lvdt_noise(&p, fidelity, a.seed.wrapping_add(2000))?;
    let models = super::design::fit_models(&id.frf)?;
    write_identification(&a.out, &p, &id, lvdt, &models)?;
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
            "model": { "acceleration": models.0, "displacement": models.1 },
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
        println!(
            "mean coherence: displacement {:.3}, acceleration {:.3}",
            mean(&f.coherence_displacement),
            mean(&f.coherence_acceleration)
        );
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
        println!("LVDT noise at rest: {:.1} µm", 1e6 * lvdt);
        println!(
            "wrote {} and {} ({wall:.1} s)",
            a.out.display(),
            png.display()
        );
    }
    Ok(())
}
