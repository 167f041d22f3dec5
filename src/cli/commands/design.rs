//! From identification to design inputs: FRFs (measured now or read from `--ident FILE`),
//! LVDT noise measured on the twin at rest, and the rational fits. Nothing here reads the
//! scene's parameters on the controller's behalf: the scene only builds the twin that is
//! excited, exactly as a lab's table is.

use super::identify::{IdentifyOptions, identify};
use crate::ident::{
    ExcitationLoop, ExcitationLoopParams, FitOptions, Frf, RationalModel, fit_rational_auto,
};
use crate::io::{H5Writer, read_attr_f64, read_complex, read_vector};
use crate::plant::{Fidelity, Twin, TwinInit};
use crate::scene::SceneParams;
use crate::sim::{RunInputs, run};
use std::path::Path;

/// What the controller designs are made from.
#[derive(Clone, Debug)]
pub struct DesignInputs {
    pub frf: Frf,
    pub lvdt_noise_m: f64,
    pub h_au: RationalModel,
    pub h_xu: RationalModel,
    pub source: String,
}

/// Fit band, Hz.
pub const FIT_BAND_HZ: (f64, f64) = (0.3, 100.0);

/// Fit the paper's model structures: valve → acceleration 3/5 with the zero at s = 0
/// imposed, valve → displacement 2/6 with the pole at s = 0 imposed; each extended by
/// pole/zero pairs while the data demand it (specimen modes), each with a fitted delay.
pub fn fit_models(frf: &Frf) -> anyhow::Result<(RationalModel, RationalModel)> {
    let oa = FitOptions {
        num_order: 2,
        den_order: 5,
        integrators: -1,
        band_hz: FIT_BAND_HZ,
        ..Default::default()
    };
    let ox = FitOptions {
        num_order: 2,
        den_order: 5,
        integrators: 1,
        band_hz: FIT_BAND_HZ,
        ..Default::default()
    };
    let h_au = fit_rational_auto(
        &frf.frequency_hz,
        &frf.valve_to_acceleration,
        &frf.coherence_acceleration,
        &oa,
        3,
    )
    .ok_or_else(|| {
        anyhow::anyhow!("cannot fit valve→acceleration: too few FRF lines in {FIT_BAND_HZ:?} Hz")
    })?;
    let h_xu = fit_rational_auto(
        &frf.frequency_hz,
        &frf.valve_to_displacement,
        &frf.coherence_displacement,
        &ox,
        3,
    )
    .ok_or_else(|| {
        anyhow::anyhow!("cannot fit valve→displacement: too few FRF lines in {FIT_BAND_HZ:?} Hz")
    })?;
    Ok((h_au, h_xu))
}

/// LVDT noise σ measured on the twin at rest (centring loop only, no excitation), from
/// first differences so slow drift does not count: σ = std(Δy)/√2.
pub fn measure_lvdt_noise(p: &SceneParams, fidelity: Fidelity, seed: u64) -> anyhow::Result<f64> {
    let n = (p.control_rate_hz as usize).max(1024);
    let twin = Twin::new(
        p,
        &TwinInit {
            fidelity,
            seed,
            fixed_leading: 0,
        },
    )?;
    let zeros = vec![0.0; n];
    let ctrl = ExcitationLoop::new(ExcitationLoopParams::default(), zeros.clone());
    let (d, _) = run(
        RunInputs {
            twin,
            controller: Box::new(ctrl),
            fs_hz: p.control_rate_hz,
            reference_acceleration: zeros.clone(),
            reference_velocity: zeros.clone(),
            reference_displacement: zeros,
            ticks: n as u64,
            profile: false,
            interlocks: None,
            interrupt: None,
        },
        |_, _, _| {},
    )?;
    let y = &d.actuator_displacement;
    let dy: Vec<f64> = y.windows(2).map(|w| w[1] - w[0]).collect();
    let m = dy.iter().sum::<f64>() / dy.len().max(1) as f64;
    let var = dy.iter().map(|v| (v - m).powi(2)).sum::<f64>() / dy.len().max(1) as f64;
    // A noise-free (linear) plant still gets a floor so the Kalman filter is well posed.
    Ok((var / 2.0).sqrt().max(1e-7))
}

/// Identify the twin now (seeded independently of the run) or read `--ident FILE`.
pub fn prepare(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    ident: Option<&Path>,
) -> anyhow::Result<DesignInputs> {
    let (frf, lvdt, source) = match ident {
        Some(path) => {
            let frf = Frf {
                frequency_hz: read_vector(path, "/identification/frequency_hz")?,
                valve_to_displacement: read_complex(path, "/identification/valve_to_displacement")?,
                valve_to_acceleration: read_complex(path, "/identification/valve_to_acceleration")?,
                coherence_displacement: read_vector(
                    path,
                    "/identification/coherence_displacement",
                )?,
                coherence_acceleration: read_vector(
                    path,
                    "/identification/coherence_acceleration",
                )?,
            };
            let lvdt = read_attr_f64(path, "/identification", "lvdt_noise_m")?;
            (frf, lvdt, path.display().to_string())
        }
        None => {
            let o = IdentifyOptions {
                duration_s: 64.0,
                period_s: 16.0,
                seed: seed.wrapping_add(1000),
                ..Default::default()
            };
            let id = identify(p, fidelity, &o)?;
            let lvdt = measure_lvdt_noise(p, fidelity, seed.wrapping_add(2000))?;
            (id.frf, lvdt, "identified before the run".to_string())
        }
    };
    let (h_au, h_xu) = fit_models(&frf)?;
    Ok(DesignInputs {
        frf,
        lvdt_noise_m: lvdt,
        h_au,
        h_xu,
        source,
    })
}

/// Store a fitted model under `group`.
pub fn write_model(w: &H5Writer, group: &str, m: &RationalModel) -> anyhow::Result<()> {
    w.vector(
        &format!("{group}/numerator"),
        &m.full_num(),
        "SI, highest power of s first (command in V)",
    )?;
    w.vector(
        &format!("{group}/denominator"),
        &m.full_den(),
        "SI, highest power of s first",
    )?;
    w.complex(&format!("{group}/poles"), &m.poles(), "rad/s")?;
    w.complex(&format!("{group}/zeros"), &m.zeros(), "rad/s")?;
    w.attr_f64(group, "gain", m.gain())?;
    w.attr_f64(group, "fit_error", m.fit_error)?;
    w.attr_f64(group, "delay_s", m.delay_s)?;
    let (nb, na) = m.orders();
    w.attr_u64(group, "numerator_order", nb as u64)?;
    w.attr_u64(group, "denominator_order", na as u64)?;
    w.attr_str(
        group,
        "form",
        "H(s) = numerator(s)/denominator(s) · exp(−s·delay_s)",
    )?;
    Ok(())
}

/// Store design inputs (FRFs, noise, fits) in a run file.
pub fn write_design_inputs(w: &H5Writer, d: &DesignInputs) -> anyhow::Result<()> {
    w.attr_str("/identification", "source", &d.source)?;
    w.attr_f64("/identification", "lvdt_noise_m", d.lvdt_noise_m)?;
    w.vector("/identification/frequency_hz", &d.frf.frequency_hz, "Hz")?;
    w.complex(
        "/identification/valve_to_displacement",
        &d.frf.valve_to_displacement,
        "m/V",
    )?;
    w.complex(
        "/identification/valve_to_acceleration",
        &d.frf.valve_to_acceleration,
        "m/s^2/V",
    )?;
    w.vector(
        "/identification/coherence_displacement",
        &d.frf.coherence_displacement,
        "1",
    )?;
    w.vector(
        "/identification/coherence_acceleration",
        &d.frf.coherence_acceleration,
        "1",
    )?;
    write_model(w, "/identification/model/acceleration", &d.h_au)?;
    write_model(w, "/identification/model/displacement", &d.h_xu)?;
    Ok(())
}
