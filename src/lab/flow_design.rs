//! Designing the timed flow linearisation from the identification, as a lab would:
//!
//! * **When the valve acts.** The flow equation normalised by the valve gain,
//!   G_v = (A/k_v)·sH_xu + (C_h/k_v)·sH_pu + (k_e/k_v)·H_pu with the valve
//!   G_v = e^{−sτ}/(1 + sτ_v), fitted by least squares on the coherent lines 1–60 Hz of the
//!   identified FRFs (valve command → LVDT and → load pressure), τ and τ_v on a grid: τ_v is
//!   the lag the law inverts, τ (command to reading) its horizon.
//! * **Where the load pressure goes.** The identified pressure per acceleration,
//!   H_pa = H_pu/H_au on the lines coherent in both, interpolated and applied to the
//!   reference acceleration offline: the load pressure the table needs along the reference
//!   (the table's and the specimen's inertia, the specimen's modes), whose change over the
//!   horizon the law adds to the measured pressure.
//!
//! * **How the oil column stiffens off mid stroke.** The chambers hold V₁,₂ = A·(L ± x)
//!   of oil, so the column's compliance falls as C_h(x) = C_h(0)·(1 − (x/L)²). The
//!   oil-column test identifies again with the piston held at ±half the stroke and fits
//!   the flow path there: L = d/√(1 − C_h(±d)/C_h(0)).
//!
//! Nothing here reads the scene's hydraulics (the stroke, the envelope a lab knows, only
//! places the test).

use super::compensated_ident::FLOW_PATH_MAX_ERROR;
use super::protocol::{Identification, IdentifyOptions, identify};
use super::{LabError, LabResult};
use crate::control::{FlowParams, filter_offline};
use crate::ident::Frf;
use crate::plant::Fidelity;
use crate::scene::SceneParams;
use crate::signal::butterworth_lowpass_gain;
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::Serialize;

/// The identified valve command → measured load pressure FRF, on an [`Frf`]'s lines.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadPressureFrf {
    /// Valve command (V) → load pressure P₁ − P₂ (Pa).
    pub valve_to_load_pressure: Vec<Complex64>,
    /// Ordinary coherence u → P_L.
    pub coherence: Vec<f64>,
}

/// The flow-path fit: the valve's lag and delay and the oil's compliance, in valve units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlowPath {
    /// Oil compliance over valve flow gain, C_h/k_v, V·s/Pa.
    pub compliance_v_s_per_pa: f64,
    /// Valve lag τ_v, s; for a second-order spool its 2ζ/ω_n.
    pub valve_lag_s: f64,
    /// The second-order spool's natural frequency, Hz (0: the first-order lag fitted).
    pub valve_natural_hz: f64,
    /// The second-order spool's damping ratio (0 with a first-order lag).
    pub valve_damping_ratio: f64,
    /// Command-to-reading delay τ, s.
    pub delay_s: f64,
    /// Piston area over valve flow gain, A/k_v, V·s/m.
    pub area_v_s_per_m: f64,
    /// Cross-port leakage over valve flow gain, C_l/k_v, V/Pa.
    pub leakage_v_per_pa: f64,
    /// Relative RMS residual per line.
    pub fit_error: f64,
}

/// Coherence a line needs in each FRF it is used from.
const MIN_COHERENCE: f64 = 0.9;

/// Least squares of `y` on the columns of `x`: coefficients and RMS residual.
pub(super) fn lstsq(x: &DMatrix<f64>, y: &DVector<f64>) -> Option<(DVector<f64>, f64)> {
    let xt = x.transpose();
    let c = (&xt * x).lu().solve(&(&xt * y))?;
    let r = y - x * &c;
    let rms = (r.norm_squared() / y.len().max(1) as f64).sqrt();
    rms.is_finite().then_some((c, rms))
}

/// Fit the valve's flow-to-pressure path on the identified FRFs (none when fewer than 8
/// lines in 1–60 Hz are coherent in both).
pub fn flow_path(frf: &Frf, lp: &LoadPressureFrf) -> Option<FlowPath> {
    let (per_line, y) = path_lines(frf, lp)?;
    let first = first_order_path(&per_line, &y)?;
    if first.fit_error <= FLOW_PATH_MAX_ERROR {
        return Some(first);
    }
    // A spool that answers near the band (a servo-valve of 30 Hz) is no first-order lag:
    // where that misses, a second-order spool, kept only where it fits clearly better.
    match second_order_path(&per_line, &y) {
        Some(second) if second.fit_error < SECOND_ORDER_KEEP_RATIO * first.fit_error => {
            Some(second)
        }
        _ => Some(first),
    }
}

/// Per coherent line in 1–60 Hz: s, s·H_xu, s·H_pu (the products the grid's terms start
/// from), and the unit targets; none with fewer than 8 lines.
type PathLines = (Vec<(Complex64, Complex64, Complex64)>, DVector<f64>);

fn path_lines(frf: &Frf, lp: &LoadPressureFrf) -> Option<PathLines> {
    let f = &frf.frequency_hz;
    let lines: Vec<usize> = (0..f.len())
        .filter(|&i| {
            (1.0..=60.0).contains(&f[i])
                && frf.coherence_displacement[i] >= MIN_COHERENCE
                && lp.coherence.get(i).is_some_and(|c| *c >= MIN_COHERENCE)
        })
        .collect();
    if lines.len() < 8 {
        return None;
    }
    let per_line = lines
        .iter()
        .map(|&i| {
            let s = Complex64::new(0.0, std::f64::consts::TAU * f[i]);
            (
                s,
                s * frf.valve_to_displacement[i],
                s * lp.valve_to_load_pressure[i],
            )
        })
        .collect();
    let y = DVector::from_fn(2 * lines.len(), |r, _| if r % 2 == 0 { 1.0 } else { 0.0 });
    Some((per_line, y))
}

/// The delay grid's step, s (and the first-order lag's); both span 0–15 ms.
const GRID_STEP_S: f64 = 0.25e-3;

/// A valve model of the grid: (lag τ_v or 2ζ/ω_n, s; natural frequency, Hz, 0 for a
/// first-order lag; damping ratio).
type Spool = (f64, f64, f64);

/// The path with the valve a first-order lag, G_v = e^{−sτ}/(1 + sτ_v).
fn first_order_path(
    per_line: &[(Complex64, Complex64, Complex64)],
    y: &DVector<f64>,
) -> Option<FlowPath> {
    let spools: Vec<Spool> = (0..=60)
        .map(|iv| (GRID_STEP_S * iv as f64, 0.0, 0.0))
        .collect();
    grid_path(per_line, y, &spools, |s, (lag, _, _)| 1.0 + s * lag)
}

/// A second-order spool's path is kept where its fit error is below this share of the
/// first-order lag's (measured: a 31.1 Hz, ζ 0.51 valve fits to 0.10 against the lag's
/// 0.23; the shipped first-order valve to 0.076 against 0.073).
pub const SECOND_ORDER_KEEP_RATIO: f64 = 0.6;

/// Natural frequencies (Hz, log-spaced: from, to, how many) and damping ratios the
/// second-order spool's fit searches.
const SPOOL_HZ: (f64, f64, usize) = (10.0, 300.0, 40);
const SPOOL_DAMPING: [f64; 9] = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2];

/// The path with the valve G_v = e^{−sτ}/(1 + 2ζs/ω_n + s²/ω_n²).
fn second_order_path(
    per_line: &[(Complex64, Complex64, Complex64)],
    y: &DVector<f64>,
) -> Option<FlowPath> {
    let (lo, hi, n) = SPOOL_HZ;
    let spools: Vec<Spool> = (0..n)
        .flat_map(|i| {
            let fn_hz = lo * (hi / lo).powf(i as f64 / (n - 1) as f64);
            let w = std::f64::consts::TAU * fn_hz;
            SPOOL_DAMPING.iter().map(move |&z| (2.0 * z / w, fn_hz, z))
        })
        .collect();
    grid_path(per_line, y, &spools, second_order_term)
}

/// The flow path with `like`'s second-order spool held (the delay, area, compliance and
/// leakage fitted).
fn path_with_spool(frf: &Frf, lp: &LoadPressureFrf, like: &FlowPath) -> Option<FlowPath> {
    let (per_line, y) = path_lines(frf, lp)?;
    let spool = (
        like.valve_lag_s,
        like.valve_natural_hz,
        like.valve_damping_ratio,
    );
    grid_path(&per_line, &y, &[spool], second_order_term)
}

/// A second-order spool's 1/G_v without its delay.
fn second_order_term(s: Complex64, (a1, fn_hz, _): Spool) -> Complex64 {
    let w = std::f64::consts::TAU * fn_hz;
    1.0 + s * a1 + s * s / (w * w)
}

/// Least squares of the flow path over the delay grid × `spools`, `lag_term(s, spool)` the
/// valve's 1/G_v without its delay; the best fit with positive area and compliance.
fn grid_path(
    per_line: &[(Complex64, Complex64, Complex64)],
    y: &DVector<f64>,
    spools: &[Spool],
    lag_term: impl Fn(Complex64, Spool) -> Complex64,
) -> Option<FlowPath> {
    let mut best: Option<FlowPath> = None;
    let mut x = DMatrix::zeros(2 * per_line.len(), 3);
    for it in 0..=60 {
        let tau = GRID_STEP_S * it as f64;
        let lead: Vec<Complex64> = per_line.iter().map(|(s, _, _)| (s * tau).exp()).collect();
        for &spool in spools {
            for (r, ((s, sx, sp), e)) in per_line.iter().zip(&lead).enumerate() {
                let g_inv = lag_term(*s, spool) * e;
                let cx = sx * g_inv;
                let cp = sp * g_inv;
                x[(2 * r, 0)] = cx.re;
                x[(2 * r + 1, 0)] = cx.im;
                x[(2 * r, 1)] = cp.re;
                x[(2 * r + 1, 1)] = cp.im;
                // Leakage: k_e/k_v · H_pu.
                let cl = cp / s;
                x[(2 * r, 2)] = cl.re;
                x[(2 * r + 1, 2)] = cl.im;
            }
            if let Some((c, rms)) = lstsq(&x, y)
                && c[0] > 0.0
                && c[1] > 0.0
                && best.is_none_or(|b| rms < b.fit_error)
            {
                let (lag, natural_hz, damping) = spool;
                best = Some(FlowPath {
                    compliance_v_s_per_pa: c[1],
                    valve_lag_s: lag,
                    valve_natural_hz: natural_hz,
                    valve_damping_ratio: damping,
                    delay_s: tau,
                    area_v_s_per_m: c[0],
                    leakage_v_per_pa: c[2],
                    fit_error: rms,
                });
            }
        }
    }
    // y has unit modulus per line: rms·√2 is the relative error per line.
    best.map(|b| FlowPath {
        fit_error: b.fit_error * std::f64::consts::SQRT_2,
        ..b
    })
}

/// The oil-column test of a run with seed `s` identifies with seeds `s + OIL_COLUMN_SEED_OFFSET`
/// (and + 1).
pub const OIL_COLUMN_SEED_OFFSET: u64 = 4000;

/// Where the oil-column test holds the piston, as a fraction of the stroke the LVDT reads (±).
pub const OIL_COLUMN_OFFSET_STROKE: f64 = 0.5;

/// The oil-column test's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OilColumn {
    /// L = V_t/(2A), m; 0 when the test saw no stiffening (the chambers are then taken as
    /// equal).
    pub half_length_m: f64,
    /// The offset tested (±), m.
    pub offset_m: f64,
    /// C_h/k_v fitted at mid stroke, at +offset and at −offset, V·s/Pa.
    pub compliance_v_s_per_pa: [f64; 3],
}

/// The oil-column test: identify as `o` does (flow linearised, no pressure feedback) with
/// the piston held at ±[`OIL_COLUMN_OFFSET_STROKE`] of the stroke, and compare the flow
/// path's compliance there with `centre`'s (an identification made the same way at mid
/// stroke).
pub fn oil_column_test(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    centre: &Identification,
) -> LabResult<OilColumn> {
    let c0 = fitted_path(centre, "the oil-column test, at mid stroke")?;
    oil_column_from(p, fidelity, o, &c0)
}

/// The flow path fitted on `id`, or the gate naming `what` failed for want of lines.
pub(super) fn fitted_path(id: &Identification, what: &str) -> LabResult<FlowPath> {
    flow_path(&id.frf, &id.load_pressure()).ok_or_else(|| path_gate(what))
}

pub(super) fn path_gate(what: &str) -> LabError {
    LabError::QualityGate(format!(
        "{what}: too few coherent lines (γ² ≥ 0.9 on the LVDT and the load pressure) in 1–60 Hz to fit the valve's flow path; identify at a higher amplitude"
    ))
}

/// [`oil_column_test`] with mid stroke's flow path already fitted. Off mid stroke the
/// valve is the one mid stroke's path found: a second-order spool is kept there and only
/// the delay, area, compliance and leakage are fitted again (each fit choosing its own
/// spool on the grid traded the spool's damping for compliance: measured, 0.893× and
/// 0.812× of mid stroke's at ±38 mm where the geometry gives 0.89× both sides).
pub(super) fn oil_column_from(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    centre: &FlowPath,
) -> LabResult<OilColumn> {
    let c0 = centre.compliance_v_s_per_pa;
    let d = OIL_COLUMN_OFFSET_STROKE * p.measured_stroke_m();
    let mut at = [0.0; 2];
    for (i, sign) in [1.0, -1.0].into_iter().enumerate() {
        let oi = IdentifyOptions {
            offset_m: sign * d,
            seed: o.seed.wrapping_add(OIL_COLUMN_SEED_OFFSET + i as u64),
            compensation: crate::control::Compensation {
                dp: false,
                ..o.compensation
            },
            dp: None,
            oil_column: None,
            flow: None,
            ..o.clone()
        };
        let id = identify(p, fidelity, &oi)?;
        let at_d = format!("the oil-column test, at {:+.1} mm", 1e3 * sign * d);
        at[i] = if centre.valve_natural_hz > 0.0 {
            path_with_spool(&id.frf, &id.load_pressure(), centre).ok_or_else(|| path_gate(&at_d))?
        } else {
            fitted_path(&id, &at_d)?
        }
        .compliance_v_s_per_pa;
    }
    let rho = 0.5 * (at[0] + at[1]) / c0;
    // No measurable stiffening (a long column, or a table without one): equal chambers.
    let half_length_m = if rho.is_finite() && rho > 0.0 && rho < 0.995 {
        d / (1.0 - rho).sqrt()
    } else {
        0.0
    };
    Ok(OilColumn {
        half_length_m,
        offset_m: d,
        compliance_v_s_per_pa: [c0, at[0], at[1]],
    })
}

/// Design the timed flow linearisation for control period `dt_s` from the identification
/// (and the oil-column test's half length, 0 for equal chambers).
pub fn design_flow(
    frf: &Frf,
    lp: &LoadPressureFrf,
    dt_s: f64,
    oil_half_length_m: f64,
) -> LabResult<FlowParams> {
    let path = flow_path(frf, lp).ok_or_else(|| path_gate("flow linearisation"))?;
    Ok(flow_params(&path, dt_s, oil_half_length_m))
}

/// The timed law from a fitted flow path.
pub(super) fn flow_params(path: &FlowPath, dt_s: f64, oil_half_length_m: f64) -> FlowParams {
    FlowParams {
        valve_lag_s: path.valve_lag_s,
        valve_natural_hz: path.valve_natural_hz,
        valve_damping_ratio: path.valve_damping_ratio,
        horizon_s: path.delay_s,
        dt_s,
        area_v_s_per_m: path.area_v_s_per_m,
        // A negative fitted leakage is not physical (noise on a small term): none.
        leakage_v_per_pa: path.leakage_v_per_pa.max(0.0),
        oil_half_length_m,
        ..FlowParams::default()
    }
}

/// The timed law an identification runs with: the design from a first identification, and
/// that identification's valve command → load pressure lines, which preview the load
/// pressure the excitation will build (the excitation is known ahead, as a reference is).
/// Identified so, the plant a design inverts is the one the timed law makes in a run.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowIdentification {
    pub params: FlowParams,
    /// (frequency Hz, H_pu Pa/V) on the lines coherent in the first identification.
    pub pressure_per_command: Vec<(f64, Complex64)>,
}

impl FlowIdentification {
    /// From a first identification (`frf`, `lp`) and its design.
    pub fn new(params: FlowParams, frf: &Frf, lp: &LoadPressureFrf) -> Self {
        let pressure_per_command = (0..frf.frequency_hz.len())
            .filter(|&i| {
                let f = frf.frequency_hz[i];
                (super::FIT_BAND_HZ.0..=super::FIT_BAND_HZ.1).contains(&f)
                    && lp.coherence.get(i).is_some_and(|c| *c >= MIN_COHERENCE)
            })
            .map(|i| (frf.frequency_hz[i], lp.valve_to_load_pressure[i]))
            .collect();
        Self {
            params,
            pressure_per_command,
        }
    }

    /// The load pressure the excitation `command` (V, sampled at `fs`) builds, Pa.
    pub fn preview(&self, command: &[f64], fs: f64) -> Vec<f64> {
        preview_through(&self.pressure_per_command, command, fs)
    }
}

/// `x` through the interpolated `lines`, low-passed, offline (empty without lines).
fn preview_through(lines: &[(f64, Complex64)], x: &[f64], fs: f64) -> Vec<f64> {
    if lines.is_empty() {
        return Vec::new();
    }
    let pad = (2.0 * fs) as usize;
    filter_offline(x, fs, pad, |f| {
        interpolate(lines, f) * butterworth_lowpass_gain(f, PREVIEW_LOWPASS_HZ, 4)
    })
}

/// Where the guides' friction, as the identification linearised it, is read (Hz): two
/// bands below the specimens' first modes (the shipped 3story's is at 3 Hz), whose
/// medians must agree (see [`identified_friction_term`]).
const FRICTION_TERM_BANDS_HZ: [(f64, f64); 2] = [(0.3, 0.75), (0.75, 1.5)];

/// Least lines a band needs for its median to be read.
const FRICTION_TERM_MIN_LINES: usize = 4;

/// Most the two bands' medians may differ (ratio) for the term to be the friction's.
const FRICTION_TERM_MAX_SPREAD: f64 = 2.0;

/// The guides' friction as the identification's excitation linearised it, as pressure per
/// velocity q = c_eq/A, Pa·s/m (0 where the lines show none).
///
/// Coulomb friction F_c·sgn(v) under a random excitation acts on the FRF as a viscous term
/// c_eq = F_c·√(2/π)/σ_v (statistical linearisation), the same on every line: H_pu/H_au =
/// M(ω)/A + q/(jω), so −Im(H_pu/H_au)·ω = q below the specimen's modes. c_eq belongs to
/// the identification's velocity σ_v, not to a run's: on a 1.9 t table with 0.6 %
/// friction on a small valve (random table 103) the term was a third of the inertia's
/// pressure at 2 Hz (−17.7°): c_eq 6.8 kN·s/m, so σ_v ≈ 0.014 m/s with the scene's
/// 116 N, while Kobe KJM090 at fit moves it at 0.041 m/s, where the same linearisation is a
/// third of it. Left out whole, not scaled to the run, since the friction a run meets does
/// best in the deviation the pressure feedback reads (halving the term: flow,dp 5.6 %,
/// leaving it out: 5.25 %). Read as the smaller of two low bands' medians, and only where they agree within
/// [`FRICTION_TERM_MAX_SPREAD`], so that a specimen mode in one band is not taken for it.
pub fn identified_friction_term(lines: &[(f64, Complex64)]) -> f64 {
    let mut medians = Vec::with_capacity(FRICTION_TERM_BANDS_HZ.len());
    for (lo, hi) in FRICTION_TERM_BANDS_HZ {
        let q: Vec<f64> = lines
            .iter()
            .filter(|(f, _)| (lo..=hi).contains(f))
            .map(|(f, r)| -r.im * std::f64::consts::TAU * f)
            .collect();
        if q.len() < FRICTION_TERM_MIN_LINES {
            return 0.0;
        }
        medians.push(super::dp_design::median(q));
    }
    let (lo, hi) = medians
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &m| {
            (a.min(m), b.max(m))
        });
    if lo > 0.0 && hi <= FRICTION_TERM_MAX_SPREAD * lo {
        lo
    } else {
        0.0
    }
}

/// Pressure-per-acceleration lines (frequency, H_pu/H_au) the preview uses: the identified
/// ones without the friction's linearised term ([`identified_friction_term`]), so the
/// expected load pressure is what the reference's motion needs (the inertia, the specimen)
/// and the friction a run meets stays in the deviation the pressure feedback reads, or in
/// the friction feed-forward's pressure where that is on. With the term left in, the
/// pressure feedback acted on its excess below its high-pass corner: random table 103
/// (bare, Kobe KJM090, 40 s) flow,dp 6.46 %, < 2 Hz band 0.8 → 2.6 % against flow alone;
/// without it 5.25 % (< 2 Hz 1.0 %); flow,dp,friction 5.3 → 2.58 %. Over the 32 random
/// tables of the README flow,dp is lower on 11 (by up to 1.21 points), within 0.005 on 15
/// and higher on 6 (by 0.02–0.12; the most on Loma Prieta SLC360, bare). The shipped table's term is a tenth of the inertia's pressure at 1 Hz;
/// its 18 flow,dp figures move by ≤ 0.01 points (KJM000 3story 2.6247 → 2.6239 %).
fn pressure_per_acceleration(frf: &Frf, lp: &LoadPressureFrf) -> Vec<(f64, Complex64)> {
    let lines = pressure_per_acceleration_identified(frf, lp);
    let q = identified_friction_term(&lines);
    lines
        .into_iter()
        .map(|(f, r)| (f, r + Complex64::new(0.0, q / (std::f64::consts::TAU * f))))
        .collect()
}

/// Pressure-per-acceleration lines (frequency, H_pu/H_au) coherent in both FRFs, within
/// 0.3–100 Hz, as identified.
fn pressure_per_acceleration_identified(frf: &Frf, lp: &LoadPressureFrf) -> Vec<(f64, Complex64)> {
    (0..frf.frequency_hz.len())
        .filter(|&i| {
            let f = frf.frequency_hz[i];
            (super::FIT_BAND_HZ.0..=super::FIT_BAND_HZ.1).contains(&f)
                && frf.coherence_acceleration[i] >= MIN_COHERENCE
                && lp.coherence.get(i).is_some_and(|c| *c >= MIN_COHERENCE)
                && frf.valve_to_acceleration[i].norm() > 0.0
        })
        .map(|i| {
            (
                frf.frequency_hz[i],
                lp.valve_to_load_pressure[i] / frf.valve_to_acceleration[i],
            )
        })
        .collect()
}

/// Interpolate `lines` (ascending frequency) at `f`: linear between lines, held beyond.
fn interpolate(lines: &[(f64, Complex64)], f: f64) -> Complex64 {
    let Some(first) = lines.first() else {
        return Complex64::new(0.0, 0.0);
    };
    if f <= first.0 {
        return first.1;
    }
    let j = lines.partition_point(|(fl, _)| *fl < f);
    if j >= lines.len() {
        return lines[lines.len() - 1].1;
    }
    let (f0, h0) = lines[j - 1];
    let (f1, h1) = lines[j];
    let w = (f - f0) / (f1 - f0);
    h0 * (1.0 - w) + h1 * w
}

/// Low-pass on the preview (|H| of a Butterworth of this order, zero phase), Hz.
const PREVIEW_LOWPASS_HZ: f64 = 100.0;

/// The load pressure the table needs along `reference_acceleration` (sampled at `fs`), Pa
/// per sample: the identified pressure per acceleration applied offline. Empty when no
/// line is coherent in both FRFs.
pub fn load_pressure_preview(
    frf: &Frf,
    lp: &LoadPressureFrf,
    reference_acceleration: &[f64],
    fs: f64,
) -> Vec<f64> {
    preview_through(
        &pressure_per_acceleration(frf, lp),
        reference_acceleration,
        fs,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table of mass m on an ideal valve with lag and delay: H_xu = k_v·G/(A·s),
    /// H_pu = m·s·k_v·G/A², H_au = k_v·G·s/A.
    /// The synthetic column's cross-port leakage, m³/(s·Pa).
    const LEAK: f64 = 2.0e-12;

    fn mass_on_valve(m: f64, lag: f64, tau: f64) -> (Frf, LoadPressureFrf) {
        mass_on(m, &|s: Complex64| (-s * tau).exp() / (1.0 + s * lag))
    }

    /// [`mass_on_valve`] with any valve G(s).
    fn mass_on(m: f64, g: &dyn Fn(Complex64) -> Complex64) -> (Frf, LoadPressureFrf) {
        let (kv, a) = (1.0e-4, 1.3e-3);
        let f: Vec<f64> = (1..=1600).map(|i| 0.0625 * i as f64).collect();
        let s_of = |f: f64| Complex64::new(0.0, std::f64::consts::TAU * f);
        let frf = Frf {
            frequency_hz: f.clone(),
            valve_to_displacement: f.iter().map(|&f| kv * g(s_of(f)) / (a * s_of(f))).collect(),
            valve_to_acceleration: f.iter().map(|&f| kv * g(s_of(f)) * s_of(f) / a).collect(),
            coherence_displacement: vec![1.0; f.len()],
            coherence_acceleration: vec![1.0; f.len()],
            ..Default::default()
        };
        // With a compliant oil column the fit has a pressure to explain; C_h from
        // q = A·v + C_h·Ṗ: H_pu = m·s·H_xu·s/A·… for a rigid mass, the pressure the
        // inertia needs, plus the oil's share in the valve path.
        let ch = 1.0e-13;
        // Cross-port leakage C_l·P joins the valve's flow: q = A·v + C_h·Ṗ + C_l·P.
        let col = |s: Complex64| a * s + ch * m * s * s * s / a + LEAK * m * s * s / a;
        let lp = LoadPressureFrf {
            valve_to_load_pressure: f
                .iter()
                .map(|&f| {
                    let s = s_of(f);
                    // q = A·s·x + C_h·s·P + C_l·P, P = m·s²·x/A.
                    let x = kv * g(s) / col(s);
                    m * s * s * x / a
                })
                .collect(),
            coherence: vec![1.0; f.len()],
        };
        // Keep the displacement FRF consistent with the compliant column.
        let frf = Frf {
            valve_to_displacement: f
                .iter()
                .map(|&f| {
                    let s = s_of(f);
                    kv * g(s) / col(s)
                })
                .collect(),
            valve_to_acceleration: f
                .iter()
                .map(|&f| {
                    let s = s_of(f);
                    s * s * kv * g(s) / col(s)
                })
                .collect(),
            ..frf
        };
        (frf, lp)
    }

    /// Why: the law's horizon, lag, area and leakage must be the valve's and the
    /// column's, measured from the FRFs alone (the leakage sets how much more flow the
    /// stiffer oil off mid stroke leaks).
    #[test]
    fn design_finds_the_valve_lag_delay_and_leakage() {
        let (frf, lp) = mass_on_valve(3000.0, 0.005, 0.00525);
        let p = design_flow(&frf, &lp, 1.0 / 4096.0, 0.0).expect("design");
        assert!((p.valve_lag_s - 0.005).abs() < 0.26e-3, "{p:?}");
        assert!((p.horizon_s - 0.00525).abs() < 0.26e-3, "{p:?}");
        let kv = 1.0e-4;
        assert!(
            (p.area_v_s_per_m / (1.3e-3 / kv) - 1.0).abs() < 0.01,
            "{p:?}"
        );
        assert!(
            (p.leakage_v_per_pa / (LEAK / kv) - 1.0).abs() < 0.02,
            "{p:?}"
        );
    }

    /// Why: a servo-valve whose spool answers near the band (31 Hz, ζ 0.5: sensor table 426
    /// of session 40) is no first-order lag, and a law timed by the lag that fits it
    /// best misses the path by more than the chain's gate; the second-order spool must be
    /// found instead, with its delay, and a first-order valve must keep its lag.
    #[test]
    fn a_valve_that_is_no_first_order_lag_is_fitted_as_a_second_order_spool() {
        let (fn_hz, zeta, tau) = (31.0, 0.5, 0.00525);
        let w = std::f64::consts::TAU * fn_hz;
        let (frf, lp) = mass_on(3000.0, &|s: Complex64| {
            (-s * tau).exp() / (1.0 + s * (2.0 * zeta / w) + s * s / (w * w))
        });
        let path = flow_path(&frf, &lp).expect("path");
        assert!(
            (path.valve_natural_hz / fn_hz - 1.0).abs() < 0.05,
            "{path:?}"
        );
        assert!((path.valve_damping_ratio - zeta).abs() < 0.11, "{path:?}");
        assert!((path.delay_s - tau).abs() < 0.26e-3, "{path:?}");
        assert!(path.fit_error < 0.05, "{path:?}");
        let kv = 1.0e-4;
        assert!(
            (path.area_v_s_per_m / (1.3e-3 / kv) - 1.0).abs() < 0.05,
            "{path:?}"
        );
        let p = flow_params(&path, 1.0 / 4096.0, 0.0);
        assert_eq!(p.valve_natural_hz, path.valve_natural_hz);
        // The lag alone would not do: the first-order family misses by more than the gate.
        let (per_line, y) = path_lines(&frf, &lp).expect("lines");
        let lag_only = first_order_path(&per_line, &y).expect("path");
        assert!(lag_only.fit_error > FLOW_PATH_MAX_ERROR, "{lag_only:?}");
        // A first-order valve keeps its lag.
        let (frf1, lp1) = mass_on_valve(3000.0, 0.005, 0.00525);
        let first = flow_path(&frf1, &lp1).expect("path");
        assert_eq!(first.valve_natural_hz, 0.0, "{first:?}");
        assert!((first.valve_lag_s - 0.005).abs() < 0.26e-3, "{first:?}");
    }

    /// Why: the guides' friction, linearised at the identification's level (a viscous
    /// term q/(jω) in H_pu/H_au), belongs to that excitation, not to a run: the preview
    /// must leave it out and give the inertia's pressure (with it, 17 % too much at 2 Hz).
    #[test]
    fn the_identifications_friction_term_is_left_out_of_the_expected_pressure() {
        let m = 3000.0;
        let q = 5.0e6;
        let (frf, mut lp) = mass_on_valve(m, 0.005, 0.00525);
        for (p, (a, f)) in lp
            .valve_to_load_pressure
            .iter_mut()
            .zip(frf.valve_to_acceleration.iter().zip(&frf.frequency_hz))
        {
            *p += q * a / Complex64::new(0.0, std::f64::consts::TAU * f);
        }
        let found = identified_friction_term(&pressure_per_acceleration_identified(&frf, &lp));
        assert!((found / q - 1.0).abs() < 0.01, "q {found:e} against {q:e}");
        let (err, want) = preview_error_on_a_sine(&frf, &lp, m, 2.0);
        assert!(err < 0.01 * 3.0 * want, "preview error {err} Pa");
    }

    /// Why: a term the two low bands disagree on (a specimen's mode in one of them) or
    /// one that feeds energy in is not the friction's, and the lines are left as measured.
    #[test]
    fn a_term_the_low_bands_disagree_on_is_not_taken_for_friction() {
        let lines = |q_of: &dyn Fn(f64) -> f64| -> Vec<(f64, Complex64)> {
            (5..=40)
                .map(|i| {
                    let f = 0.0625 * i as f64;
                    (
                        f,
                        Complex64::new(2.0e6, -q_of(f) / (std::f64::consts::TAU * f)),
                    )
                })
                .collect()
        };
        let flat = identified_friction_term(&lines(&|_| 3.0e5));
        assert!((flat / 3.0e5 - 1.0).abs() < 1e-9, "{flat}");
        assert_eq!(
            identified_friction_term(&lines(&|f| if f < 0.75 { 3.0e5 } else { 9.0e5 })),
            0.0
        );
        assert_eq!(identified_friction_term(&lines(&|_| -3.0e5)), 0.0);
        assert_eq!(identified_friction_term(&lines(&|_| 3.0e5)[..6]), 0.0);
    }

    /// Why: for a rigid mass the preview must be the inertia's pressure m·a/A.
    #[test]
    fn preview_of_a_rigid_mass_is_its_inertia_pressure() {
        let m = 3000.0;
        let (frf, lp) = mass_on_valve(m, 0.005, 0.00525);
        let (err, want) = preview_error_on_a_sine(&frf, &lp, m, 7.0);
        assert!(err < 0.01 * 3.0 * want, "preview error {err} Pa");
    }

    /// The preview's largest error (Pa) from the inertia's pressure m·a/A on a 3 m/s² sine
    /// at `f_hz` (away from its ends), and m/A.
    fn preview_error_on_a_sine(frf: &Frf, lp: &LoadPressureFrf, m: f64, f_hz: f64) -> (f64, f64) {
        let fs = 4096.0;
        let a: Vec<f64> = (0..16384)
            .map(|k| 3.0 * (std::f64::consts::TAU * f_hz * k as f64 / fs).sin())
            .collect();
        let p = load_pressure_preview(frf, lp, &a, fs);
        let want = m / 1.3e-3;
        let err = p
            .iter()
            .zip(&a)
            .skip(4096)
            .take(8192)
            .fold(0.0f64, |e, (p, a)| e.max((p - want * a).abs()));
        (err, want)
    }
}
