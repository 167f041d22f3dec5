//! Designing the guide-friction feed-forward from measurements, as a lab does it:
//!
//! 1. **Friction test.** A slow sinusoidal valve command (0.25 Hz, ≈ 20 mm/s peak) under
//!    the centring loop; after one period of start-up, sixteen periods are averaged sample
//!    by sample. The load-pressure reading is regressed on the table acceleration, the
//!    velocity (central difference of the averaged LVDT over ±10 ms) and a smoothed sign,
//!    P_L = m·a + c·v + P_c·tanh(v/v_t) + P₀, with v_t searched on a log grid: P_c = F_c/A
//!    and v_t are the friction the feed-forward builds.
//! 2. **Flow-to-pressure path.** On the identified FRFs (valve command → LVDT and → load
//!    pressure), the flow equation normalised by the valve gain, G_v = (A/k_v)·sH_xu +
//!    (C_h/k_v)·sH_pu with the valve G_v = e^{−sτ}/(1 + sτ_v), is fitted by least squares
//!    over the coherent lines 1–60 Hz, τ and τ_v searched on a grid. Its A/k_v is checked
//!    against the FRF's velocity gain (`area_check` ≈ 1).

use super::flow_design::{fitted_path, lstsq};
use super::protocol::Identification;
use super::{LabError, LabResult};
use crate::control::FrictionParams;
use crate::ident::{ExcitationLoop, ExcitationLoopParams};
use crate::plant::{Fidelity, Twin, TwinInit};
use crate::scene::SceneParams;
use crate::sim::{RunInputs, run};
use nalgebra::{DMatrix, DVector};

/// The friction test of a run with seed `s` uses the twin seeded `s + FRICTION_SEED_OFFSET`.
pub const FRICTION_SEED_OFFSET: u64 = 3000;

/// The friction test's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct FrictionTestParams {
    /// Frequency of the slow sine, Hz.
    pub frequency_hz: f64,
    /// Wanted peak velocity (the command amplitude is set from the FRF's gain; at most what
    /// keeps the motion within a quarter of the stroke), m/s.
    pub peak_velocity_m_per_s: f64,
    /// Periods averaged after one discarded.
    pub periods: usize,
    /// Half-width of the velocity difference and of the matching moving average, s.
    pub half_window_s: f64,
}

impl Default for FrictionTestParams {
    fn default() -> Self {
        Self {
            frequency_hz: 0.25,
            peak_velocity_m_per_s: 0.02,
            periods: 16,
            half_window_s: 0.01,
        }
    }
}

/// What the design measured.
#[derive(Clone, Debug, PartialEq)]
pub struct FrictionDesign {
    pub params: FrictionParams,
    /// Viscous friction as pressure per velocity (in the identified linear model already), Pa·s/m.
    pub viscous_pa_s_per_m: f64,
    /// RMS residual of the friction test's regression with the friction term, and without, Pa.
    pub residual_pa: f64,
    pub residual_without_pa: f64,
    /// Peak velocity the test reached, m/s.
    pub test_peak_velocity_m_per_s: f64,
    /// (A/k_v from the flow-path fit) × (k_v/A, the FRF's velocity gain at 0.5–2 Hz): ≈ 1
    /// when the flow path is consistent with the FRFs.
    pub area_check: f64,
    /// Relative RMS residual of the flow-path fit.
    pub flow_fit_error: f64,
}

/// Low-frequency gain k_v/A ≈ |s·H_xu| over 0.5–2 Hz (median), m/s per V.
fn velocity_gain(id: &Identification) -> f64 {
    let f = &id.frf.frequency_hz;
    super::dp_design::median(
        f.iter()
            .zip(&id.frf.valve_to_displacement)
            .filter(|(f, _)| (0.5..=2.0).contains(*f))
            .map(|(f, h)| std::f64::consts::TAU * f * h.norm())
            .collect(),
    )
}

/// Run the friction test and regress the load pressure (step 1).
fn friction_test(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    gain_m_per_s_per_v: f64,
    loop_kp_v_per_m: f64,
    t: &FrictionTestParams,
) -> LabResult<(f64, f64, f64, f64, f64, f64)> {
    let fs = p.control_rate_hz;
    let n = (fs / t.frequency_hz).round() as usize;
    let w = ((t.half_window_s * fs).round() as usize).max(1);
    // At most a quarter of the stroke each way (a short-stroke table still has room).
    let v_peak = t
        .peak_velocity_m_per_s
        .min(0.25 * p.measured_stroke_m() * std::f64::consts::TAU * t.frequency_hz);
    let u0 = v_peak / gain_m_per_s_per_v;
    if !(u0.is_finite() && u0 > 0.0 && n > 4 * w) {
        return Err(LabError::QualityGate(format!(
            "friction test: no usable command amplitude from the identified gain {gain_m_per_s_per_v:.3e} m/s per V"
        )));
    }
    let total = n * (t.periods + 1);
    let r: Vec<f64> = (0..total)
        .map(|k| u0 * (std::f64::consts::TAU * k as f64 / n as f64).sin())
        .collect();
    let held = p.with_block_held();
    let mut twin = Twin::new(
        &held,
        &TwinInit {
            fidelity,
            seed: seed.wrapping_add(FRICTION_SEED_OFFSET),
            fixed_leading: 0,
        },
    )?;
    twin.draw_noise_ahead();
    let zeros = vec![0.0; total];
    let (d, _) = run(
        RunInputs {
            twin,
            controller: Box::new(ExcitationLoop::new(
                ExcitationLoopParams {
                    kp_v_per_m: loop_kp_v_per_m,
                    ..ExcitationLoopParams::default()
                },
                r,
            )),
            fs_hz: fs,
            reference_acceleration: zeros.clone(),
            reference_velocity: zeros.clone(),
            reference_displacement: zeros,
            ticks: total as u64,
            profile: false,
            interlocks: None,
            interrupt: None,
        },
        |_, _, _| {},
    )?;
    // Sample-by-sample average over the periods after the first.
    let avg = |s: &dyn Fn(usize) -> f64| -> Vec<f64> {
        (0..n)
            .map(|i| (1..=t.periods).map(|j| s(j * n + i)).sum::<f64>() / t.periods as f64)
            .collect()
    };
    let x = avg(&|k| d.actuator_displacement[k]);
    let a = avg(&|k| d.table_acceleration[k]);
    let pl = avg(&|k| d.pressure_1_measured[k] - d.pressure_2_measured[k]);
    let dt = 1.0 / fs;
    let at = |v: &[f64], i: isize| v[i.rem_euclid(n as isize) as usize];
    let wi = w as isize;
    let mut v = Vec::with_capacity(n);
    let mut a_s = Vec::with_capacity(n);
    let mut p_s = Vec::with_capacity(n);
    for i in 0..n as isize {
        v.push((at(&x, i + wi) - at(&x, i - wi)) / (2.0 * w as f64 * dt));
        let mean = |s: &[f64]| (-wi..wi).map(|j| at(s, i + j)).sum::<f64>() / (2 * w) as f64;
        a_s.push(mean(&a));
        p_s.push(mean(&pl));
    }
    let y = DVector::from_vec(p_s);
    let columns = |vt: Option<f64>| {
        let k = if vt.is_some() { 4 } else { 3 };
        DMatrix::from_fn(n, k, |i, j| match j {
            0 => a_s[i],
            1 => v[i],
            2 => 1.0,
            _ => crate::signal::smooth_sign(v[i] / vt.unwrap_or(1.0)),
        })
    };
    let (_, without) = lstsq(&columns(None), &y)
        .ok_or_else(|| LabError::QualityGate("friction test: the regression is singular".into()))?;
    let mut best: Option<(f64, f64, f64, f64)> = None;
    for j in 0..=60 {
        // 0.05 mm/s … 50 mm/s, 0.05 decade steps.
        let vt = 5e-5 * 10f64.powf(0.05 * j as f64);
        if let Some((c, rms)) = lstsq(&columns(Some(vt)), &y)
            && best.is_none_or(|b| rms < b.3)
        {
            best = Some((vt, c[3], c[1], rms));
        }
    }
    let (vt, pc, visc, rms) = best
        .ok_or_else(|| LabError::QualityGate("friction test: the regression is singular".into()))?;
    let vpeak = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    Ok((pc, vt, visc, rms, without, vpeak))
}

/// Design the friction feed-forward: the friction test on the twin (seed `seed`, held by
/// `id`'s centring loop) and the flow-path fit on `id`.
pub fn design_friction(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    id: &Identification,
) -> LabResult<FrictionDesign> {
    let g = velocity_gain(id);
    let t = FrictionTestParams::default();
    let (pc, vt, visc, rms, without, vpeak) =
        friction_test(p, fidelity, seed, g, id.options.loop_kp_v_per_m, &t)?;
    let path = fitted_path(id, "friction design")?;
    let c1 = path.compliance_v_s_per_pa;
    if !(c1.is_finite() && c1 > 0.0 && pc.is_finite()) {
        return Err(LabError::QualityGate(format!(
            "friction design: the flow-path fit gave an oil compliance C_h/k_v = {c1:.3e} V·s/Pa (must be > 0): the identification's load-pressure FRF does not support it"
        )));
    }
    Ok(FrictionDesign {
        params: FrictionParams {
            pressure_pa: pc,
            transition_m_per_s: vt,
            compliance_v_s_per_pa: c1,
            valve_lag_s: path.valve_lag_s,
            lead_s: path.delay_s,
        },
        viscous_pa_s_per_m: visc,
        residual_pa: rms,
        residual_without_pa: without,
        test_peak_velocity_m_per_s: vpeak,
        area_check: path.area_v_s_per_m * g,
        flow_fit_error: path.fit_error,
    })
}
