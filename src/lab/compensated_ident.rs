//! Identification with the compensations closed: the flow linearisation's chain (its
//! plain-division identification, oil-column test and identification under the timed
//! law, stepped down in level where the law rings the oil column), the pressure feedback
//! and the friction feed-forward designed from it.

use super::LabError;
use super::dp_design::{DpDesign, DpDesignLimits, design_dp};
use super::flow_design::{
    FlowIdentification, FlowPath, OilColumn, flow_params, flow_path, oil_column_from, path_gate,
};
use super::friction_design::{FrictionDesign, design_friction};
use super::protocol::{Identification, IdentifyOptions, identify};
use super::trajectory::OffCentreFrf;
use crate::control::Compensation;
use crate::ident::RationalModel;
use crate::plant::Fidelity;
use crate::scene::SceneParams;

/// How the note on a pressure feedback that cannot damp the table begins.
pub(super) const DP_DOES_NOT_DAMP: &str = "the pressure feedback does not damp this table";

/// An identification with the compensations' designs made from it.
pub struct CompensatedIdentification {
    /// The identification the controller design inverts (made without the pressure
    /// feedback, which acts only on the load pressure's deviation from what the reference
    /// needs; its options hold the designs).
    pub id: Identification,
    pub dp: Option<DpDesign>,
    pub friction: Option<FrictionDesign>,
    /// What a user should know about how it was made (the flow chain identified at a
    /// lower level than the protocol's, and why).
    pub notes: Vec<String>,
    /// The fits of its FRFs (u → a, u → x) where they were made to judge the level, so a
    /// design does not make them again.
    pub fits: Option<(RationalModel, RationalModel)>,
    /// The same identification with the piston held off mid stroke (a plain protocol's;
    /// see [`super::trajectory`]).
    pub off_centre: Option<OffCentreFrf>,
}

/// Relative error per line above which a flow path fitted on an identification made under
/// the flow law is taken as no linear response: on the tables measured, a path fits to
/// 0.04–0.07 where the law holds and to 0.37–0.73 where, at the protocol's level, the
/// plain-division law drove the oil column into the supply pressure.
pub const FLOW_PATH_MAX_ERROR: f64 = 0.2;

/// The highest level the flow chain identifies a second-order spool's law at, V rms. Its
/// inversion leaves more of the valve's nonlinearity than the lag's, and a design from
/// the protocol's 0.5 V inverted that: measured on the shipped table with a 31.1 Hz,
/// ζ 0.51 valve (Kobe NIS090 1story, 20 s, flow,friction) 4.13 % at 0.5 V, 1.93 % at
/// 0.25 V, 1.98 % at 0.125 V; on sensor table 426 of session 40 3.36 % at 0.5 V and 3.35 %
/// at 0.25 V (at 0.125 V its 12-bit transducers fail the gates). Where the coherence gates
/// fail at it, the level adaptation lifts it ([`IdentifyOptions::spool_level_cap_v`]): a
/// 20 Hz spool's LVDT response at 40–50 Hz is in its noise at 0.25 V, and every flow design
/// was refused.
pub const SECOND_ORDER_SPOOL_MAX_LEVEL_V: f64 = 0.25;

/// How often the flow chain's excitation may be halved before its identification is taken
/// as it is (the protocol's 0.5 V → 62.5 mV).
pub const FLOW_LEVEL_HALVINGS: u32 = 3;

/// The flow linearisation's chain of identifications, made at one level.
struct FlowChain {
    /// The excitation level the chain was made at, V rms.
    amplitude_v: f64,
    /// The first (plain-division) identification.
    id0: Identification,
    oil: OilColumn,
    flow: FlowIdentification,
    /// The identification with the timed law on.
    timed: Identification,
    notes: Vec<String>,
}

/// Why a flow path does not serve (`None` when it does).
fn path_miss(path: Option<&FlowPath>) -> Option<String> {
    match path {
        None => Some("too few coherent lines to fit the flow path".to_string()),
        Some(f) if f.fit_error.is_nan() || f.fit_error > FLOW_PATH_MAX_ERROR => Some(format!(
            "flow-path fit error {:.2} > {FLOW_PATH_MAX_ERROR}",
            f.fit_error
        )),
        Some(_) => None,
    }
}

/// The flow chain: a first identification with the plain-division law at mid stroke, the
/// oil-column test and the timed law's identification, at the protocol's level, or at half
/// of it (and so on, [`FLOW_LEVEL_HALVINGS`] times) while an identification under the law
/// is not a linear response. Why: under the plain-division law a table whose oil column is
/// lightly damped and loaded by the excitation (measured: a 0.88e-3 m² piston on 0.72 L of
/// oil, its column at 7 Hz, the protocol's excitation at 50 % of P_s − P_r) rings up to
/// the supply pressure, and a law designed from that identification is not the valve's.
fn flow_chain(
    p: &SceneParams,
    fidelity: Fidelity,
    first: &IdentifyOptions,
) -> super::LabResult<FlowChain> {
    let mut o = first.clone();
    let spool_cap_v = first
        .spool_level_cap_v
        .unwrap_or(SECOND_ORDER_SPOOL_MAX_LEVEL_V);
    let mut misses: Vec<String> = Vec::new();
    for halving in 0..=FLOW_LEVEL_HALVINGS {
        // The last level is taken as it is: the quality gates judge what it gives.
        let last = halving == FLOW_LEVEL_HALVINGS;
        let id0 = identify(p, fidelity, &o)?;
        let path = flow_path(&id0.frf, &id0.load_pressure());
        let miss = match (path_miss(path.as_ref()), path) {
            (Some(m), _) if !last => format!("plain-division law: {m}"),
            (None, Some(f)) if !last && f.valve_natural_hz > 0.0 && o.amplitude_v > spool_cap_v => {
                format!(
                    "a second-order spool ({:.1} Hz, ζ {:.1}), whose law is identified at ≤ {spool_cap_v} V",
                    f.valve_natural_hz, f.valve_damping_ratio
                )
            }
            (_, None) => return Err(path_gate("flow linearisation")),
            (_, Some(path)) => {
                let oil = oil_column_from(p, fidelity, &o, &path)?;
                let params = flow_params(&path, p.dt(), oil.half_length_m);
                let flow = FlowIdentification::new(params, &id0.frf, &id0.load_pressure());
                let timed_o = IdentifyOptions {
                    flow: Some(flow.clone()),
                    ..o.clone()
                };
                let timed = identify(p, fidelity, &timed_o)?;
                match path_miss(flow_path(&timed.frf, &timed.load_pressure()).as_ref()) {
                    Some(m) if !last => format!("timed law: {m}"),
                    _ => {
                        let notes = (!misses.is_empty()).then(|| format!(
                            "the flow law's identifications were made at {} V rms, not the {} V the chain began at: above it the identification under the law was no linear response ({}); a table whose oil column the excitation loads rings under the plain-division law",
                            o.amplitude_v,
                            first.amplitude_v,
                            misses.join("; ")
                        ));
                        return Ok(FlowChain {
                            amplitude_v: o.amplitude_v,
                            id0,
                            oil,
                            flow,
                            timed,
                            notes: notes.into_iter().collect(),
                        });
                    }
                }
            }
        };
        misses.push(format!("at {} V, {miss}", o.amplitude_v));
        o.amplitude_v /= 2.0;
    }
    Err(path_gate("flow linearisation"))
}

/// Identify with the compensations of `o`: with `dp` and no pressure feedback given, a
/// first identification (flow linearisation only, if asked) designs it. The design's
/// identification is made without the pressure feedback: in a run it acts on the load
/// pressure's deviation from the pressure the reference needs, so it leaves the plant the
/// feed-forward inverts as it is (closed around the valve's dead time, it would make that
/// plant one no rational model with a delay fits: measured, 3 % fit error at 1–10 Hz
/// against 1–1.5 % without). With `friction`, its friction test runs and its flow path is
/// fitted on the identification made without the pressure feedback.
pub fn identify_compensated(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
) -> super::LabResult<CompensatedIdentification> {
    check_flow_fidelity(o.compensation, fidelity)?;
    let friction = |id: &Identification| -> super::LabResult<Option<FrictionDesign>> {
        o.compensation
            .friction
            .then(|| design_friction(p, fidelity, o.seed, id))
            .transpose()
    };
    let design_flow_first = o.compensation.flow && o.flow.is_none();
    let design_dp_first = o.compensation.dp && o.dp.is_none();
    if !(design_flow_first || design_dp_first) {
        // A given pressure feedback is recorded, not closed (see above).
        let mut id = identify(
            p,
            fidelity,
            &IdentifyOptions {
                dp: None,
                ..o.clone()
            },
        )?;
        id.options.dp = o.dp.clone();
        let friction = friction(&id)?;
        id.options.friction = friction.as_ref().map(|f| f.params.clone());
        return Ok(CompensatedIdentification {
            id,
            dp: None,
            friction,
            notes: Vec::new(),
            fits: None,
            off_centre: None,
        });
    }
    let first = IdentifyOptions {
        compensation: Compensation {
            dp: false,
            ..o.compensation
        },
        dp: None,
        flow: None,
        ..o.clone()
    };
    // The flow linearisation's oil-column test and timed law, designed from a first
    // (plain-division) identification at mid stroke; the design's identification then runs
    // the timed law, as the run will. The identification with the timed law on (and no
    // pressure feedback) is the design's when the law was designed here; the pressure
    // feedback, which damps the oil column the timed law leaves, is designed from it too.
    let (id0, oil_column, flow, timed, mut notes, level) = if design_flow_first {
        let c = flow_chain(p, fidelity, &first)?;
        (
            c.id0,
            Some(c.oil),
            Some(c.flow),
            Some(c.timed),
            c.notes,
            c.amplitude_v,
        )
    } else {
        (
            identify(p, fidelity, &first)?,
            o.oil_column.clone(),
            o.flow.clone(),
            None,
            Vec::new(),
            first.amplitude_v,
        )
    };
    let friction = friction(&id0)?;
    let dp = if design_dp_first {
        Some(design_dp(
            timed.as_ref().unwrap_or(&id0),
            p.control_rate_hz,
            &DpDesignLimits::default(),
        )?)
    } else {
        None
    };
    if let Some(d) = dp.as_ref().filter(|d| !d.damps()) {
        notes.push(format!(
            "{DP_DOES_NOT_DAMP}: no gain with a modulus margin ≥ {1} (≥ {4} above the column) lowers the velocity response's peak at {0:.1} Hz by a fifth ({2:.2}× → {3:.2}× its low-frequency level at best: through the valve's lag and dead time the feedback reaches the oil column too late, or raises one peak as it lowers another), and the transducers' noise it would feed into the valve is not worth that; the loop is left open (K_dp 0: the run is the one without dp), `--compensation flow,friction` removes what rings the column",
            d.oil_column_hz,
            DpDesignLimits::default().min_modulus_margin,
            d.peak_ratio_before,
            d.peak_ratio_after,
            DpDesignLimits::default().min_modulus_margin_above,
        ));
    }
    let o = IdentifyOptions {
        dp: dp
            .as_ref()
            .map(DpDesign::loop_params)
            .or_else(|| o.dp.clone()),
        friction: friction.as_ref().map(|f| f.params.clone()),
        oil_column,
        flow,
        amplitude_v: level,
        ..o.clone()
    };
    let mut id = match timed {
        // The same excitation through the same timed law: that identification, as is.
        Some(t) => t,
        None if o.flow.is_none() => id0,
        None => identify(
            p,
            fidelity,
            &IdentifyOptions {
                dp: None,
                ..o.clone()
            },
        )?,
    };
    id.options = o;
    Ok(CompensatedIdentification {
        id,
        dp,
        friction,
        notes,
        fits: None,
        off_centre: None,
    })
}

/// The flow linearisation undoes the nonlinear valve's square-root law and its chambers'
/// difference; the linear twin has neither, so the law would add what it removes.
pub(super) fn check_flow_fidelity(c: Compensation, fidelity: Fidelity) -> super::LabResult<()> {
    if c.flow && matches!(fidelity, Fidelity::Linear) {
        return Err(LabError::InvalidInput(format!(
            "--compensation {}: flow linearises the nonlinear twin's square-root valve flow and unequal chambers; --plant linear has a linear valve and equal chambers, so the law would put in the nonlinearity it takes out. Drop flow, or use --plant nonlinear",
            c.name()
        )));
    }
    Ok(())
}
