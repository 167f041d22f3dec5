//! From identification to design inputs: FRFs (measured now or read from an
//! identification file), LVDT noise measured on the twin at rest, the rational fits and
//! their quality gates. Nothing here reads the scene's parameters on the controller's
//! behalf: the scene only builds the twin that is excited, exactly as a lab's table is.

use super::LabError;
use super::centring::{CENTRING_RESIZINGS, centring_loop};
use super::dp_design::{DpDesign, DpDesignLimits, design_dp};
use super::flow_design::{
    FlowIdentification, FlowPath, LoadPressureFrf, OilColumn, design_flow, flow_params, flow_path,
    oil_column_from, path_gate,
};
use super::friction_design::{FrictionDesign, design_friction};
use super::ident_file::{
    read_compensation, read_design_inputs, read_load_pressure, read_notes, read_stored_fits,
    scene_differences, spacing,
};
use super::protocol::{Identification, IdentifyOptions, identify, measure_rest_noise};
use crate::control::{Compensation, DpParams, FlowParams, FrictionParams};
use crate::ident::{
    FitOptions, Frf, JointChannel, QualityLimits, QualityReport, RationalModel, combined_fit_error,
    fit_joint_auto, fit_rational, identification_gates,
};
use crate::io::read_attr_f64;
use crate::plant::Fidelity;
use crate::scene::SceneParams;
use std::path::Path;

/// What the controller designs are made from.
#[derive(Clone, Debug)]
pub struct DesignInputs {
    pub frf: Frf,
    pub lvdt_noise_m: f64,
    /// Noise σ of the load-pressure reading measured at rest, Pa (0 from a file made
    /// before it was stored: the pressure feedback's noise is then not predicted).
    pub load_pressure_noise_pa: f64,
    pub h_au: RationalModel,
    pub h_xu: RationalModel,
    /// FRF line spacing, Hz.
    pub resolution_hz: f64,
    /// The quality gates of identification and fits (all passed, or `prepare` refused).
    pub quality: QualityReport,
    pub source: String,
    /// Wall time of getting the FRFs (identifying, or reading the file), s.
    pub acquire_s: f64,
    /// Wall time of the fits and gates, s.
    pub fit_s: f64,
    /// Compensations the identification was made with (and the design must run with).
    pub compensation: Compensation,
    /// The pressure-feedback design (with `compensation.dp`).
    pub dp: Option<DpParams>,
    /// The friction feed-forward's design (with `compensation.friction`).
    pub friction: Option<FrictionParams>,
    /// The identified valve command → load pressure FRF (none from a file made before it
    /// was stored).
    pub load_pressure: Option<LoadPressureFrf>,
    /// The timed flow linearisation's design (with `compensation.flow`).
    pub flow: Option<FlowParams>,
    /// The oil-column test it was designed with (with `compensation.flow`).
    pub oil_column: Option<OilColumn>,
    /// What a user should know about these inputs: an identification file made on a table
    /// whose scene differs from the run's names the differing keys here.
    pub notes: Vec<String>,
    /// The notes of these on how the identification was made (a level stepped down), as
    /// an identification file or cache entry keeps them.
    pub identification_notes: Vec<String>,
}

/// Fit band, Hz.
pub const FIT_BAND_HZ: (f64, f64) = (0.3, 100.0);

/// Fit the paper's model structures with one common denominator and delay, as the
/// analytic model has them (eqs 2.8–2.10): valve → acceleration 3/5 with the zero at s = 0
/// imposed, valve → displacement 2/6 with the pole at s = 0 imposed; extended by a pole
/// pair in the shared denominator and a zero pair in each numerator while the data demand
/// it (specimen modes). The same with one pole more and no zero more (a valve with
/// second-order spool dynamics) is fitted beside it and kept when it cuts the combined
/// error by more than 10 %.
/// `resolution_hz` (the FRF line spacing) bounds how lightly damped a fitted pole or zero
/// may be: an extension that needs one the lines cannot resolve is not taken.
pub fn fit_models(
    frf: &Frf,
    resolution_hz: f64,
) -> Result<(RationalModel, RationalModel), LabError> {
    // Refused for want of lines: say whether the band has none or they hold nothing.
    let few = || {
        let in_band: Vec<usize> = (0..frf.frequency_hz.len())
            .filter(|&k| (FIT_BAND_HZ.0..=FIT_BAND_HZ.1).contains(&frf.frequency_hz[k]))
            .collect();
        let usable = in_band
            .iter()
            .filter(|&&k| {
                [frf.valve_to_acceleration[k], frf.valve_to_displacement[k]]
                    .iter()
                    .all(|h| h.is_finite() && h.norm() > 0.0)
            })
            .count();
        let in_band = in_band.len();
        LabError::InvalidInput(if usable * 2 < in_band {
            format!(
                "cannot fit the FRFs: of their {in_band} lines in {FIT_BAND_HZ:?} Hz only {usable} are finite and non-zero in both channels; the transducers gave no usable response (check the sensors' range and ADC resolution, and the excitation)"
            )
        } else {
            format!(
                "cannot fit the FRFs: too few lines in {FIT_BAND_HZ:?} Hz ({usable}; identify over a band that covers it)"
            )
        })
    };
    // The acceleration channel alone (coherence ≈ 1 up to the band's edge) pins the
    // acquisition delay best: its delay is the hint for the joint extensions.
    let hint = fit_rational(
        &frf.frequency_hz,
        &frf.valve_to_acceleration,
        &frf.coherence_acceleration,
        &FitOptions {
            num_order: 2,
            den_order: 5,
            integrators: -1,
            band_hz: FIT_BAND_HZ,
            ..Default::default()
        },
    )
    .map(|m| m.delay_s);
    let o = FitOptions {
        den_order: 5,
        band_hz: FIT_BAND_HZ,
        resolution_hz,
        delay_hint_s: hint,
        ..Default::default()
    };
    let chans = [
        JointChannel {
            h: &frf.valve_to_acceleration,
            coh: &frf.coherence_acceleration,
            err: &frf.error_acceleration,
            num_order: 2,
            integrators: -1,
        },
        JointChannel {
            h: &frf.valve_to_displacement,
            coh: &frf.coherence_displacement,
            err: &frf.error_displacement,
            num_order: 2,
            integrators: 1,
        },
    ];
    // The paper's structure, and beside it (on another core) the one of a valve with
    // second-order spool dynamics: one pole more, no zero more.
    let o2 = FitOptions {
        den_order: 6,
        ..o.clone()
    };
    let (ms, ms2) = rayon::join(
        || fit_joint_auto(&frf.frequency_hz, &chans, &o, 3),
        || fit_joint_auto(&frf.frequency_hz, &chans, &o2, 3),
    );
    let ms = ms.ok_or_else(few)?;
    let ms = match ms2 {
        Some(m2) if combined_fit_error(&m2) < 0.9 * combined_fit_error(&ms) => m2,
        _ => ms,
    };
    let (h_au, h_xu) = (ms[0].clone(), ms[1].clone());
    Ok((h_au, h_xu))
}

/// The quality gates of an identification and its fits.
pub fn identification_quality(
    frf: &Frf,
    h_au: &RationalModel,
    h_xu: &RationalModel,
    resolution_hz: f64,
) -> QualityReport {
    identification_gates(frf, h_au, h_xu, resolution_hz, &QualityLimits::default())
}

/// Identify the twin with the protocol for `seed` (the same identification `bench
/// identify --seed` makes) or read `ident`, fit, and pass the quality gates.
///
/// ```no_run
/// use shakebench::lab::{Fidelity, prepare};
/// let (p, _) = shakebench::scene::load_scene("jhu", "3story", &[])?;
/// let d = prepare(&p, Fidelity::Nonlinear, 1, None)?;
/// println!("u→a fit error {:.3}, delay {:.2} ms", d.h_au.fit_error, 1e3 * d.h_au.delay_s);
/// assert!(d.quality.pass());
/// # Ok::<(), shakebench::lab::LabError>(())
/// ```
pub fn prepare(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    ident: Option<&Path>,
) -> super::LabResult<DesignInputs> {
    prepare_from(p, fidelity, seed, ident, Compensation::NONE)
}

/// As [`prepare`], with compensations closed while identifying (and designed, for `dp`):
/// the design then inverts the plant as the compensations shape it.
pub fn prepare_compensated(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    ident: Option<&Path>,
    compensation: Compensation,
) -> super::LabResult<DesignInputs> {
    prepare_from(p, fidelity, seed, ident, compensation)
}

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
}

/// Relative error per line above which a flow path fitted on an identification made under
/// the flow law is taken as no linear response: on the tables measured, a path fits to
/// 0.04–0.07 where the law holds and to 0.37–0.73 where, at the protocol's level, the
/// plain-division law drove the oil column into the supply pressure.
pub const FLOW_PATH_MAX_ERROR: f64 = 0.2;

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
    let mut misses: Vec<String> = Vec::new();
    for halving in 0..=FLOW_LEVEL_HALVINGS {
        // The last level is taken as it is: the quality gates judge what it gives.
        let last = halving == FLOW_LEVEL_HALVINGS;
        let id0 = identify(p, fidelity, &o)?;
        let path = flow_path(&id0.frf, &id0.load_pressure());
        let miss = match (path_miss(path.as_ref()), path) {
            (Some(m), _) if !last => format!("plain-division law: {m}"),
            (_, None) => return Err(path_gate("flow linearisation")),
            (_, Some(path)) => {
                let oil = oil_column_from(p, fidelity, &o, path.compliance_v_s_per_pa)?;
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

/// How often the protocol's identification may be halved when its fits miss (the
/// protocol's 0.5 V → 0.125 V).
pub const IDENT_LEVEL_HALVINGS: u32 = 2;
/// How often it may be doubled when only its coherence fails (0.5 V → 2 V rms, peaks
/// ≈ 8 V within the valve's ±10 V). Why: a random table of session 26 (a 1.9e-3 m² piston
/// on a 7.4e-5 m³/(s·V) valve: little displacement per volt) had the LVDT's coherence at
/// 0.85 of its lines (limit 0.9) and no design; at 1 V it passed, ATTC 8.75 %, DFCS 9.91 %.
pub const IDENT_LEVEL_DOUBLINGS: u32 = 2;

/// [`identify_compensated`] at the protocol's level, or at half of it (and so on,
/// [`IDENT_LEVEL_HALVINGS`] times) while the fits fail only their fit-error gates: what a
/// table answers nonlinearly to the excitation, as a lab lowers the drive. Why: on a table
/// nobody tuned for (session 25: a 2.9e-4 m³/(s·V) valve on a 0.82e-3 m² piston) the
/// protocol's 0.5 V gave fit errors 0.17 (limit 0.15) and the design was refused; at
/// 0.25 V they fit to 0.085 and ATTC ran at 5.7 % (DFCS 6.5 %). A gate on coherence is
/// not a reason to lower the level (less drive, less coherence): where only coherence
/// gates fail the level is doubled instead ([`IDENT_LEVEL_DOUBLINGS`] times). Its
/// centring loop is sized to the table too (see [`identify_adapted`]).
pub fn identify_at_a_linear_level(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
) -> super::LabResult<CompensatedIdentification> {
    identify_adapted(p, fidelity, o, Adapt::PROTOCOL)
}

/// Fit error (relative, per line, of either channel) above which the protocol identifies
/// again over [`AVERAGED_REALIZATIONS`] realisations of the excitation. Why: on the shipped
/// table every fit is ≤ 0.059 (bare, 1story, 3story, plain and compensated); on random
/// tables of session 26 one realisation fitted a 1.7 t table with a 3story only to 0.127,
/// missing the specimen's 3 and 8 Hz modes (the table's periodic nonlinear distortion,
/// which every period of one realisation repeats), and four fitted it to 0.049.
pub const AVERAGE_ABOVE_FIT_ERROR: f64 = 0.08;
/// Realisations averaged where one realisation's fits miss [`AVERAGE_ABOVE_FIT_ERROR`]
/// (4 × the identification's cost on the tables it fires on).
pub const AVERAGED_REALIZATIONS: usize = 4;
/// The mean of the realisations is kept where its worst fit error is at most this
/// fraction of one realisation's. Why: were one realisation's miss all distortion that
/// changes from realisation to realisation, the mean of four would halve it; at 2/3 about
/// three quarters of its squared error was such distortion. Above it most of the miss is a
/// structure the fit does not take, and a richer fit to the mean did not design better: on
/// a random bare table of session 27 one realisation fitted 3/5 at 0.111, the mean 5/7 at
/// 0.080 (0.72 ×, a second pole pair at 16.1 Hz beside the 16.8 Hz one) and flow,friction
/// went 2.34 → 3.41 %; on the five tables where the mean fitted to 0.41–0.65 × one
/// realisation's, every design gained but plain ATTC on two (≤ 0.1 point).
pub const AVERAGE_KEEP_RATIO: f64 = 2.0 / 3.0;

/// How the note on a pressure feedback that cannot damp the table begins.
const DP_DOES_NOT_DAMP: &str = "the pressure feedback does not damp this table";

/// What the protocol adapts to the table from what it measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Adapt {
    /// Halve the level while only the fit-error gates fail, or double it while only the
    /// coherence gates do.
    pub level: bool,
    /// Lower the centring loop's gain where its measured gain margin is short of
    /// [`super::CENTRING_MIN_GAIN_MARGIN_DB`] or it did not hold the table (see
    /// [`super::centring_loop`]).
    pub loop_gain: bool,
    /// Average [`AVERAGED_REALIZATIONS`] realisations where one realisation (the
    /// protocol's) fits worse than [`AVERAGE_ABOVE_FIT_ERROR`].
    pub realizations: bool,
}

impl Adapt {
    /// All three, as every design inside run, tf, compare, report and sweep identifies.
    pub const PROTOCOL: Self = Self {
        level: true,
        loop_gain: true,
        realizations: true,
    };
}

/// [`identify_compensated`] with what `adapt` asks adapted to the table; each change is
/// named in a note the identification keeps. The level and the centring loop first (see
/// [`identify_at_a_linear_level`], [`super::centring_loop`]); then, where the fits of the
/// identification so made miss [`AVERAGE_ABOVE_FIT_ERROR`], the same identification over
/// [`AVERAGED_REALIZATIONS`] realisations, kept where it fits to at most
/// [`AVERAGE_KEEP_RATIO`] × one realisation's error.
pub fn identify_adapted(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    adapt: Adapt,
) -> super::LabResult<CompensatedIdentification> {
    let made = identify_stepped(p, fidelity, o, adapt)?;
    if !adapt.realizations || o.realizations != 1 {
        return Ok(made);
    }
    let res = made.id.resolution_hz(p.control_rate_hz);
    let worst = |f: &(RationalModel, RationalModel)| f.0.fit_error.max(f.1.fit_error);
    let Some(fits) = made
        .fits
        .clone()
        .or_else(|| fit_models(&made.id.frf, res).ok())
    else {
        return Ok(made);
    };
    let one = worst(&fits);
    if one <= AVERAGE_ABOVE_FIT_ERROR {
        return Ok(CompensatedIdentification {
            fits: Some(fits),
            ..made
        });
    }
    // The same identification (the level and loop gain it was made at) over more
    // realisations: the mean is the best linear approximation.
    let again = IdentifyOptions {
        amplitude_v: made.id.options.amplitude_v,
        loop_kp_v_per_m: made.id.options.loop_kp_v_per_m,
        realizations: AVERAGED_REALIZATIONS,
        ..o.clone()
    };
    let Ok(mut avg) = identify_compensated(p, fidelity, &again) else {
        return Ok(made);
    };
    let Ok(avg_fits) = fit_models(&avg.id.frf, avg.id.resolution_hz(p.control_rate_hz)) else {
        return Ok(made);
    };
    let many = worst(&avg_fits);
    if many > AVERAGE_KEEP_RATIO * one {
        let mut made = made;
        made.notes.push(format!(
            "identified over one realisation of the excitation: its fits miss by {one:.3} (above {AVERAGE_ABOVE_FIT_ERROR}), but the mean of {AVERAGED_REALIZATIONS} fits to {many:.3}, not below {AVERAGE_KEEP_RATIO:.2} × that: the miss is not distortion that averaging removes"
        ));
        return Ok(CompensatedIdentification {
            fits: Some(fits),
            ..made
        });
    }
    // The pressure feedback is designed again from the mean: its note is the new one.
    let mut notes: Vec<String> = made
        .notes
        .into_iter()
        .filter(|n| !n.starts_with(DP_DOES_NOT_DAMP))
        .collect();
    for n in avg.notes.drain(..) {
        if !notes.contains(&n) {
            notes.push(n);
        }
    }
    notes.push(format!(
        "identified over {AVERAGED_REALIZATIONS} realisations of the excitation, not the protocol's 1: one realisation's fits missed by {one:.3} (above {AVERAGE_ABOVE_FIT_ERROR}: the table's periodic nonlinear distortion, which every period of one realisation repeats), their mean fits to {many:.3}"
    ));
    Ok(CompensatedIdentification {
        notes,
        fits: Some(avg_fits),
        ..avg
    })
}

/// [`identify_adapted`]'s level and centring-loop steps.
fn identify_stepped(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    adapt: Adapt,
) -> super::LabResult<CompensatedIdentification> {
    let mut at = o.clone();
    let mut misses: Vec<String> = Vec::new();
    let mut resized: Vec<String> = Vec::new();
    let mut up = false;
    let loop_note = |resized: &[String], kp: f64| {
        format!(
            "the centring loop identified at K_p {kp:.3} V/m, not the protocol's {} V/m: {}",
            o.loop_kp_v_per_m,
            resized.join("; ")
        )
    };
    loop {
        let made = match identify_compensated(p, fidelity, &at) {
            Ok(m) => m,
            // A compensated chain that failed may have failed for its centring loop:
            // judge the loop on a plain identification before giving up.
            Err(e) if adapt.loop_gain && resized.len() < CENTRING_RESIZINGS => {
                let plain = identify(p, fidelity, &plain_options(&at))?;
                let c = centring_loop(&plain);
                match c.resized_kp() {
                    Some(kp) => {
                        resized.push(c.describe());
                        at.loop_kp_v_per_m = kp;
                        continue;
                    }
                    None => return Err(e),
                }
            }
            Err(e) => return Err(e),
        };
        if adapt.loop_gain && resized.len() < CENTRING_RESIZINGS {
            let c = centring_loop(&made.id);
            if let Some(kp) = c.resized_kp() {
                resized.push(c.describe());
                at.loop_kp_v_per_m = kp;
                continue;
            }
        }
        let mut made = made;
        if !resized.is_empty() {
            made.notes.push(loop_note(&resized, at.loop_kp_v_per_m));
        }
        let res = made.id.resolution_hz(p.control_rate_hz);
        let fits = fit_models(&made.id.frf, res).ok();
        let quality = fits
            .as_ref()
            .map(|(a, x)| identification_quality(&made.id.frf, a, x, res));
        let pass = quality.as_ref().is_some_and(|q| q.pass());
        let only = |prefix: &str| {
            quality
                .as_ref()
                .is_some_and(|q| !q.pass() && q.failures().all(|g| g.name.starts_with(prefix)))
        };
        // Fits that miss alone: the table answers the level nonlinearly, go down; coherence
        // that fails alone: the transducers' noise beside too small a response, go up. One
        // direction per identification.
        let down = only("fit error") && !up;
        let goes_up = only("coherence") && (up || misses.is_empty());
        if pass && !misses.is_empty() {
            made.notes.push(if up {
                format!(
                    "identified at {} V rms, not the protocol's {} V: below it the coherence gates failed ({}), the transducers' noise beside the table's response",
                    at.amplitude_v,
                    o.amplitude_v,
                    misses.join("; ")
                )
            } else {
                format!(
                    "identified at {} V rms, not the protocol's {} V: above it the fits missed ({}), the table answering the excitation nonlinearly",
                    at.amplitude_v,
                    o.amplitude_v,
                    misses.join("; ")
                )
            });
        }
        if pass || !adapt.level || misses.is_empty() && !down && !goes_up {
            made.fits = fits;
            return Ok(made);
        }
        let failing: Vec<String> = quality
            .iter()
            .flat_map(|q| q.failures())
            .map(|g| format!("{} {:.3} (limit {})", g.name, g.value, g.limit))
            .collect();
        misses.push(format!("at {} V, {}", at.amplitude_v, failing.join(", ")));
        let limit = if goes_up {
            IDENT_LEVEL_DOUBLINGS
        } else {
            IDENT_LEVEL_HALVINGS
        };
        if !(down || goes_up) || misses.len() as u32 > limit {
            // No other level fits: the protocol's identification (with its loop as sized),
            // refused by its own gates, with what the other levels gave.
            let back = IdentifyOptions {
                amplitude_v: o.amplitude_v,
                ..at.clone()
            };
            let mut made = identify_compensated(p, fidelity, &back)?;
            if !resized.is_empty() {
                made.notes.push(loop_note(&resized, at.loop_kp_v_per_m));
            }
            made.notes.push(format!(
                "{} excitation levels did not give a design either: {}",
                if up { "higher" } else { "lower" },
                misses[1..].join("; ")
            ));
            return Ok(made);
        }
        up = goes_up;
        at.amplitude_v *= if goes_up { 2.0 } else { 0.5 };
    }
}

/// `o` without its compensations: the plain identification its centring loop is judged on.
fn plain_options(o: &IdentifyOptions) -> IdentifyOptions {
    IdentifyOptions {
        compensation: Compensation::NONE,
        dp: None,
        friction: None,
        oil_column: None,
        flow: None,
        ..o.clone()
    }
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
    })
}

/// The flow linearisation undoes the nonlinear valve's square-root law and its chambers'
/// difference; the linear twin has neither, so the law would add what it removes.
fn check_flow_fidelity(c: Compensation, fidelity: Fidelity) -> super::LabResult<()> {
    if c.flow && matches!(fidelity, Fidelity::Linear) {
        return Err(LabError::InvalidInput(format!(
            "--compensation {}: flow linearises the nonlinear twin's square-root valve flow and unequal chambers; --plant linear has a linear valve and equal chambers, so the law would put in the nonlinearity it takes out. Drop flow, or use --plant nonlinear",
            c.name()
        )));
    }
    Ok(())
}

pub(super) fn prepare_from(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    ident: Option<&Path>,
    compensation: Compensation,
) -> super::LabResult<DesignInputs> {
    check_flow_fidelity(compensation, fidelity)?;
    let t0 = std::time::Instant::now();
    let (
        frf,
        (lvdt, load_pressure_noise_pa),
        resolution_hz,
        source,
        dp,
        friction,
        load_pressure,
        oil_column,
        made_notes,
        made_fits,
    ) = match ident {
        Some(path) => {
            // A design inverts the table the identification saw: with another specimen
            // on it (or none) the fitted modes are not the run's.
            if let Ok(theirs) = crate::io::read_attr_string(path, "/", "specimen")
                && theirs != p.specimen
            {
                return Err(LabError::InvalidInput(format!(
                    "--ident {}: identified with the {theirs} specimen, but this run has the {} specimen; the design would invert a table without this run's specimen modes. Identify with it on: `bench identify --specimen {} --out FILE`",
                    path.display(),
                    p.specimen,
                    p.specimen
                )));
            }
            let (made_with, file_dp, file_friction, file_oil) = read_compensation(path)?;
            if made_with != compensation {
                return Err(LabError::InvalidInput(format!(
                    "--ident {}: identified with --compensation {}, but this design asks for --compensation {}; identify again with `bench identify --compensation {}`",
                    path.display(),
                    made_with.name(),
                    compensation.name(),
                    compensation.name()
                )));
            }
            let (frf, lvdt) = read_design_inputs(path)?;
            // The resolution the identification stated (the line spacing it was made
            // with), else the smallest step between the lines.
            let res = read_attr_f64(path, "/identification", "resolution_hz")
                .ok()
                .filter(|r| r.is_finite() && *r > 0.0)
                .unwrap_or_else(|| spacing(&frf.frequency_hz));
            let p_noise = read_attr_f64(path, "/identification", "load_pressure_noise_pa")
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .unwrap_or(0.0);
            (
                frf,
                (lvdt, p_noise),
                res,
                path.display().to_string(),
                file_dp,
                file_friction,
                read_load_pressure(path),
                file_oil,
                read_notes(path),
                None,
            )
        }
        None => {
            let o = IdentifyOptions {
                compensation,
                ..IdentifyOptions::for_seed(seed)
            };
            let made = identify_at_a_linear_level(p, fidelity, &o)?;
            let rest = measure_rest_noise(p, fidelity, seed, made.id.options.loop_kp_v_per_m)?;
            let res = made.id.resolution_hz(p.control_rate_hz);
            let lp = made.id.load_pressure();
            let oil = made.id.options.oil_column.clone();
            (
                made.id.frf,
                (rest.lvdt_m, rest.load_pressure_pa),
                res,
                "identified before the run".to_string(),
                made.dp.map(|d| d.loop_params()),
                made.friction.map(|f| f.params),
                Some(lp),
                oil,
                made.notes,
                made.fits,
            )
        }
    };
    let acquire_s = t0.elapsed().as_secs_f64();
    let flow = if compensation.flow {
        let again = |what: &str| {
            LabError::InvalidInput(format!(
                "{source}: holds no {what}, which the flow linearisation is designed from (the file predates it); identify again with `bench identify --compensation {}`",
                compensation.name()
            ))
        };
        let lp = load_pressure.as_ref().ok_or_else(|| {
            again("valve → load pressure FRF (/identification/valve_to_load_pressure)")
        })?;
        let oil = oil_column
            .as_ref()
            .ok_or_else(|| again("oil-column test of this flow law (/identification/flow)"))?;
        Some(design_flow(
            &frf,
            lp,
            1.0 / p.control_rate_hz,
            oil.half_length_m,
        )?)
    } else {
        None
    };
    let stored = match ident {
        Some(path) => read_stored_fits(path, &frf, resolution_hz),
        None => made_fits,
    };
    let (h_au, h_xu) = match stored {
        Some(m) => m,
        None => fit_models(&frf, resolution_hz)?,
    };
    let quality = identification_quality(&frf, &h_au, &h_xu, resolution_hz);
    if !quality.pass() {
        // The options the advice names belong to `bench identify`: a design made inside
        // run/tf/compare/… uses the protocol, so say how to change it.
        let how = if ident.is_none() {
            "\nThe design used the protocol's identification: identify with other settings \
             (`bench identify --specimen S [--set …] --amplitude-v A --period P --out id.h5`) \
             and pass `--ident id.h5`."
        } else {
            ""
        };
        let notes: String = made_notes.iter().map(|n| format!("\nnote: {n}")).collect();
        return Err(LabError::QualityGate(format!(
            "the identification ({source}) does not support a design; failing gates:\n{}{how}{notes}",
            quality.failure_message()
        )));
    }
    Ok(DesignInputs {
        frf,
        lvdt_noise_m: lvdt,
        load_pressure_noise_pa,
        h_au,
        h_xu,
        resolution_hz,
        quality,
        source,
        acquire_s,
        fit_s: t0.elapsed().as_secs_f64() - acquire_s,
        compensation,
        dp,
        friction,
        load_pressure,
        flow,
        oil_column,
        notes: made_notes
            .iter()
            .cloned()
            .chain(
                ident
                    .map(|path| scene_differences(path, p))
                    .unwrap_or_default(),
            )
            .collect(),
        identification_notes: made_notes,
    })
}

/// Gates on a designed loop's stability on the fitted model: gain and phase margins and,
/// where computed, the discrete closed loop's spectral radius. Refuses the design
/// (naming gate, value and limit) when any fails.
pub fn check_design_margins(
    controller: &str,
    m: &crate::control::LoopMargins,
) -> Result<Vec<crate::ident::Gate>, LabError> {
    use crate::ident::Gate;
    let lim = QualityLimits::default();
    let advice = "the fitted model leaves this loop too little margin: check the identification (Fig 4) and its gates";
    let mut gates = vec![
        Gate::min(
            &format!("{controller} gain margin"),
            m.gain_margin_db,
            lim.min_gain_margin_db - 0.05,
            "dB",
            advice,
        ),
        Gate::min(
            &format!("{controller} phase margin"),
            m.phase_margin_deg,
            lim.min_phase_margin_deg,
            "°",
            advice,
        ),
    ];
    // No crossing at all is an infinite margin: pass.
    for g in gates.iter_mut() {
        if g.value == f64::INFINITY {
            g.pass = true;
        }
    }
    if m.closed_loop_spectral_radius.is_finite() {
        gates.push(Gate::max(
            &format!("{controller} closed-loop spectral radius"),
            m.closed_loop_spectral_radius,
            1.0 - 1e-9,
            "",
            "the designed loop is unstable on the fitted model",
        ));
    }
    let rep = QualityReport {
        gates: gates.clone(),
    };
    if !rep.pass() {
        return Err(LabError::QualityGate(format!(
            "the {controller} design fails its stability gates on the fitted model:\n{}",
            rep.failure_message()
        )));
    }
    Ok(gates)
}
