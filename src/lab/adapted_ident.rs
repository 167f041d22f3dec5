//! The protocol's identification adapted to a table nobody tuned for: its level lowered
//! while the fits miss (a table answering nonlinearly) or raised while only coherence
//! fails, its centring loop sized to the table, and realisations averaged where one
//! realisation's periodic distortion misses the fits.

use super::centring::{CENTRING_RESIZINGS, centring_loop};
use super::compensated_ident::{
    CompensatedIdentification, DP_DOES_NOT_DAMP, SECOND_ORDER_SPOOL_MAX_LEVEL_V,
    identify_compensated,
};
use super::design_inputs::{fit_models, identification_quality};
use super::protocol::{IdentifyOptions, VALVE_FULL_SCALE_V, identify};
use super::trajectory::identify_off_centre;
use crate::control::Compensation;
use crate::ident::{LOW_BAND_BIAS, LOW_BAND_HZ, RationalModel, acceleration_gain_bias};
use crate::plant::Fidelity;
use crate::scene::SceneParams;

/// How often the protocol's identification may be halved when its fits miss (the
/// plain protocol's 0.25 V → 62.5 mV, a flow-linearised one's 0.5 V → 0.125 V).
pub const IDENT_LEVEL_HALVINGS: u32 = 2;
/// The most the level may be doubled to while its coherence fails, V rms (the plain
/// protocol's 0.25 V three times, a flow-linearised one's 0.5 V twice; peaks ≈ 8 V within the
/// valve's ±10 V). Why: a random table of session 26 (a 1.9e-3 m² piston on a
/// 7.4e-5 m³/(s·V) valve: little displacement per volt) had the LVDT's coherence at 0.85
/// of its lines at 0.5 V (limit 0.9) and no design; at 1 V it passed, ATTC 8.75 %, DFCS
/// 9.91 %.
pub const IDENT_MAX_AMPLITUDE_V: f64 = 2.0;

/// [`identify_compensated`] at the protocol's level, or at half of it (and so on,
/// [`IDENT_LEVEL_HALVINGS`] times) while the fits fail only their fit-error gates: what a
/// table answers nonlinearly to the excitation, as a lab lowers the drive. Why: on a table
/// nobody tuned for (session 25: a 2.9e-4 m³/(s·V) valve on a 0.82e-3 m² piston) the
/// protocol's 0.5 V gave fit errors 0.17 (limit 0.15) and the design was refused; at
/// 0.25 V they fit to 0.085 and ATTC ran at 5.7 % (DFCS 6.5 %). A gate on coherence is
/// not a reason to lower the level (less drive, less coherence): where only coherence
/// gates fail the level is doubled instead (up to [`IDENT_MAX_AMPLITUDE_V`]). Its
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

/// Most rms displacement, as a share of the measured stroke, an emphasised drive may move
/// the piston by: above it the emphasis gain is lowered in proportion (not below 1, a
/// flat drive) and the table identified again. Why: on the shipped table the plain
/// protocol's emphasis moves it by 5.2 % of its ±76 mm (bare, 1story, 3story); on a random
/// table of session 37 with 1.6 × the displacement per volt on ±34.5 mm (seed 131, a 3story)
/// it moved by 15 % and plain ATTC lost 4.68 → 6.01 % against the flat drive (Loma Prieta
/// CLS000, 40 s), where gain 4 (7.5 %) gave 4.41 %; seed 143 (±32 mm): 13 % → 7.07 against
/// 6.10 %, gain 4 (6.5 %) 5.91 %.
pub const EMPHASIS_MAX_STROKE_SHARE: f64 = 0.06;
/// An emphasis is lowered where the displacement is above this many times the bound.
const EMPHASIS_RESIZE_ABOVE: f64 = 1.05;
/// How the note on a lowered emphasis begins.
const EMPHASIS_NOTE: &str = "the excitation's lines up to";

/// Most rms load pressure, as a share of the measured supply-minus-return span, an
/// identification without the flow linearisation may put on the valve: above it the level
/// is halved (at most [`IDENT_LOAD_HALVINGS`] times, with the protocol's emphasis sized to
/// the stroke again) and the lower identification kept where it passes every gate; a level
/// raised for coherence is not. Why: the fits are the valve
/// linearised under the identification's own load, and a drive that rings a light table's
/// modes loads it more than a test does. On the shipped table the plain protocol loads the
/// valve by 5.9–6.1 % (bare, 3story) and a record at `--scale fit` by 1–4 %; on a random
/// 1.1 t table with a 4-story random building of session 45 (draw 682: 0.9e-3 m² over
/// 0.13 L of stiff oil) it loaded it by 31 %, mostly at 20–35 Hz, against the run's 1.5 %,
/// and the table answered Loma Prieta CLS090 1.06–1.07 × the fit at every band from 0.2 to
/// 10 Hz: plain ATTC 9.12 %; identified at 0.125 V (18 %) 6.1 %, at 62.5 mV (9.9 %) 5.67 %.
/// Of the 64 random tables and specimens of sessions 42–45 six load the valve above it.
pub const IDENT_MAX_LOAD_SHARE: f64 = 0.15;
/// How often the level may be halved for [`IDENT_MAX_LOAD_SHARE`] (0.25 V → 62.5 mV).
pub const IDENT_LOAD_HALVINGS: u32 = 2;

/// The averaged periods of an identification's first realisation, as a sample range.
fn averaged_range(id: &super::protocol::Identification, len: usize) -> std::ops::Range<usize> {
    let a = (id.skip_periods * id.period).min(len);
    let b = (id.periods * id.period).clamp(a, len);
    a..b
}

/// The rms of the measured piston displacement over an identification's first
/// realisation's averaged periods, m (its mean removed).
fn displacement_rms(id: &super::protocol::Identification) -> f64 {
    let x = &id.data.actuator_displacement;
    crate::signal::std_dev(&x[averaged_range(id, x.len())])
}

/// The rms of the measured load pressure over the same periods (its mean removed), as a
/// share of the measured supply-minus-return span (NaN without a span).
pub fn load_share(id: &super::protocol::Identification) -> f64 {
    let p = id.data.load_pressure_measured();
    let span = id.data.pressure_span_measured_pa;
    if span > 0.0 {
        crate::signal::std_dev(&p[averaged_range(id, p.len())]) / span
    } else {
        f64::NAN
    }
}

/// Whether an identification's fits (or fresh ones) pass every gate.
fn designs(p: &SceneParams, made: &CompensatedIdentification) -> bool {
    let res = made.id.resolution_hz(p.control_rate_hz);
    let fits = made
        .fits
        .clone()
        .or_else(|| fit_models(&made.id.frf, res).ok());
    fits.is_some_and(|(a, x)| identification_quality(&made.id.frf, &a, &x, res).pass())
}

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
    /// protocol's) fits worse than [`AVERAGE_ABOVE_FIT_ERROR`], or holds its gain over
    /// 0.5–10 Hz more than 2 % off the FRF.
    pub realizations: bool,
    /// Lower an emphasis that moves the piston by more than [`EMPHASIS_MAX_STROKE_SHARE`]
    /// of the stroke, and identify with a flat drive where the emphasised one gives no
    /// design.
    pub emphasis: bool,
}

impl Adapt {
    /// All four, as every design inside run, tf, compare, report and sweep identifies.
    pub const PROTOCOL: Self = Self {
        level: true,
        loop_gain: true,
        realizations: true,
        emphasis: true,
    };
}

/// [`identify_compensated`] with what `adapt` asks adapted to the table; each change is
/// named in a note the identification keeps. The level and the centring loop first (see
/// [`identify_at_a_linear_level`], [`super::centring_loop`]); then, where the fits of the
/// identification so made miss [`AVERAGE_ABOVE_FIT_ERROR`], the same identification over
/// [`AVERAGED_REALIZATIONS`] realisations, kept where it fits to at most
/// [`AVERAGE_KEEP_RATIO`] × one realisation's error; and likewise where the u → a fit
/// holds its gain over `ident::LOW_BAND_HZ` more than `ident::LOW_BAND_BIAS` off the FRF
/// (kept where the mean halves that without fitting worse). Why the gain: on a 12-bit table
/// of session 42 (random sensor table 606: a 98 Hz base mode at the fit band's top, a
/// 143 Hz spool) one realisation's flow fits, 0.070 and 0.076, passed the error rule while
/// their gain sat 3.1 % low, and the table tracked 3.4 % high at every frequency of Loma
/// Prieta SLC360 (flow,friction 5.89 %, behind plain ATTC's 5.50); the mean of four fits to
/// 0.028 / 0.046 within 0.5 %: 5.02 % (noise-free 4.16 → 2.94 %), flow,dp 6.14 → 5.18 %.
/// Where an emphasised drive's identification so made gives no design, the same steps with
/// a flat drive (as every plain design was identified before session 37), kept where it
/// designs, with a note.
pub fn identify_adapted(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    adapt: Adapt,
) -> super::LabResult<CompensatedIdentification> {
    let made = with_off_centre(p, fidelity, identify_emphasised(p, fidelity, o, adapt)?);
    Ok(made)
}

/// `made` with its identification repeated off mid stroke, for a plain protocol (none
/// with compensations: the flow law weighs the chambers itself, and a pressure feedback or
/// friction feed-forward is designed from the mid-stroke plant). An off-centre
/// identification that fails is a note: the design then inverts the mid-stroke plant.
fn with_off_centre(
    p: &SceneParams,
    fidelity: Fidelity,
    mut made: CompensatedIdentification,
) -> CompensatedIdentification {
    if !made.id.options.compensation.is_none() || made.id.options.off_centre_share <= 0.0 {
        return made;
    }
    match identify_off_centre(p, fidelity, &made.id) {
        Ok(oc) => made.off_centre = Some(oc),
        Err(e) => made.notes.push(format!(
            "identified at mid stroke only: the identification off it failed ({e}); designs invert the mid-stroke plant along any record"
        )),
    }
    made
}

/// [`identify_adapted`] before the off-centre identifications.
fn identify_emphasised(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    adapt: Adapt,
) -> super::LabResult<CompensatedIdentification> {
    let made = identify_averaged(p, fidelity, o, adapt)?;
    if !(adapt.emphasis && o.is_emphasised()) || designs(p, &made) {
        return Ok(made);
    }
    let flat_o = IdentifyOptions {
        emphasis_below_hz: 0.0,
        emphasis_gain: 1.0,
        ..o.clone()
    };
    match identify_averaged(p, fidelity, &flat_o, adapt) {
        Ok(mut flat) if designs(p, &flat) => {
            flat.notes.push(format!(
                "identified with a flat drive, not the protocol's lines up to {} Hz {}× stronger: the emphasised drive's identification gave no design (a table the slow, large drive moves nonlinearly or its noise beside a small response)",
                o.emphasis_below_hz, made.id.options.emphasis_gain
            ));
            Ok(flat)
        }
        _ => Ok(made),
    }
}

/// [`identify_adapted`] but for the flat-drive fallback.
fn identify_averaged(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    adapt: Adapt,
) -> super::LabResult<CompensatedIdentification> {
    let made = identify_unloaded(p, fidelity, o, adapt)?;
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
    let off = low_band_bias(&made.id.frf, &fits.0);
    let off_band = off.abs() > LOW_BAND_BIAS;
    if one <= AVERAGE_ABOVE_FIT_ERROR && !off_band {
        return Ok(CompensatedIdentification {
            fits: Some(fits),
            ..made
        });
    }
    // What one realisation's fits miss by, as the notes say it.
    let miss = if one > AVERAGE_ABOVE_FIT_ERROR {
        format!("its fits miss by {one:.3} (above {AVERAGE_ABOVE_FIT_ERROR})")
    } else {
        format!(
            "its u → a fit holds its gain {:+.1} % off the FRF over {}–{} Hz, where a record moves the table most (beyond {:.0} %)",
            100.0 * off,
            LOW_BAND_HZ.0,
            LOW_BAND_HZ.1,
            100.0 * LOW_BAND_BIAS
        )
    };
    // The same identification (the level and loop gain it was made at) over more
    // realisations: the mean is the best linear approximation.
    let again = IdentifyOptions {
        amplitude_v: made.id.options.amplitude_v,
        emphasis_gain: made.id.options.emphasis_gain,
        loop_kp_v_per_m: made.id.options.loop_kp_v_per_m,
        realizations: AVERAGED_REALIZATIONS,
        spool_level_cap_v: made.id.options.spool_level_cap_v,
        ..o.clone()
    };
    let Ok(mut avg) = identify_compensated(p, fidelity, &again) else {
        return Ok(made);
    };
    let Ok(avg_fits) = fit_models(&avg.id.frf, avg.id.resolution_hz(p.control_rate_hz)) else {
        return Ok(made);
    };
    let many = worst(&avg_fits);
    let off_many = low_band_bias(&avg.id.frf, &avg_fits.0);
    // The mean's coherence counts the distortion that differs between realisations as
    // noise: where that fails a gate the one realisation passed, the one is kept (session
    // 38: a random table and specimen, one realisation's fits 0.097 and every gate passed,
    // the mean's LVDT coherence share 0.88 below 0.9, so no design at all; from the one,
    // plain ATTC 13.1 % against DFCS 16.8 %).
    let gates = |id: &super::protocol::Identification, f: &(RationalModel, RationalModel)| {
        identification_quality(&id.frf, &f.0, &f.1, id.resolution_hz(p.control_rate_hz))
    };
    let mean_fails = gates(&avg.id, &avg_fits);
    if !mean_fails.pass() && gates(&made.id, &fits).pass() {
        let failing: Vec<String> = mean_fails
            .failures()
            .map(|g| format!("{} {:.3} (limit {})", g.name, g.value, g.limit))
            .collect();
        let mut made = made;
        made.notes.push(format!(
            "identified over one realisation of the excitation: {miss}, and it passes every gate, while the mean of {AVERAGED_REALIZATIONS} fails {} (the distortion that differs between realisations counts as noise in its coherence)",
            failing.join(", ")
        ));
        return Ok(CompensatedIdentification {
            fits: Some(fits),
            ..made
        });
    }
    // The mean mends an error above the limit by a third, or a gain off the FRF by half
    // without fitting worse.
    let mended = (one > AVERAGE_ABOVE_FIT_ERROR && many <= AVERAGE_KEEP_RATIO * one)
        || (off_band && off_many.abs() <= 0.5 * off.abs() && many <= one);
    if !mended {
        let mut made = made;
        made.notes.push(format!(
            "identified over one realisation of the excitation: {miss}, but the mean of {AVERAGED_REALIZATIONS} fits to {many:.3}, its u → a gain {:+.1} % off the FRF over {}–{} Hz, no better: the miss is not distortion that averaging removes",
            100.0 * off_many,
            LOW_BAND_HZ.0,
            LOW_BAND_HZ.1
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
        "identified over {AVERAGED_REALIZATIONS} realisations of the excitation, not the protocol's 1: one realisation's {}, the table's periodic nonlinear distortion, which every period of one realisation repeats; their mean fits to {many:.3}, its u → a gain {:+.1} % off the FRF over {}–{} Hz",
        miss.replacen("its ", "", 1),
        100.0 * off_many,
        LOW_BAND_HZ.0,
        LOW_BAND_HZ.1
    ));
    Ok(CompensatedIdentification {
        notes,
        fits: Some(avg_fits),
        ..avg
    })
}

/// The u → a fit's gain over [`LOW_BAND_HZ`] against the FRF it was fitted to (median
/// |ĥ/H| − 1; 0 without coherent lines there). Why: see `ident::low_band`.
fn low_band_bias(frf: &crate::ident::Frf, h_au: &RationalModel) -> f64 {
    acceleration_gain_bias(frf, h_au).unwrap_or(0.0)
}

/// [`identify_stepped`], then, for a design without the flow linearisation whose
/// identification passes every gate, its level halved while it loads the valve by more
/// than [`IDENT_MAX_LOAD_SHARE`] (see there), each lower identification kept where it
/// passes every gate too, with a note.
fn identify_unloaded(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
    adapt: Adapt,
) -> super::LabResult<CompensatedIdentification> {
    let mut made = identify_stepped(p, fidelity, o, adapt)?;
    if !adapt.level || o.compensation.flow || !designs(p, &made) {
        return Ok(made);
    }
    let first = (made.id.options.amplitude_v, load_share(&made.id));
    let mut steps: Vec<String> = Vec::new();
    // A level the ladder raised for coherence: the levels below it failed already.
    let raised = first.0 > o.amplitude_v;
    if raised && first.1 > IDENT_MAX_LOAD_SHARE {
        steps.push("the levels below it failed the coherence gates".to_string());
    }
    for _ in 0..if raised { 0 } else { IDENT_LOAD_HALVINGS } {
        // A share not measured (NaN) is no reason to go lower.
        let share = load_share(&made.id);
        if share.is_nan() || share <= IDENT_MAX_LOAD_SHARE {
            break;
        }
        let lower = IdentifyOptions {
            amplitude_v: 0.5 * made.id.options.amplitude_v,
            loop_kp_v_per_m: made.id.options.loop_kp_v_per_m,
            ..o.clone()
        };
        let level = lower.amplitude_v;
        let fixed = Adapt {
            level: false,
            ..adapt
        };
        match identify_stepped(p, fidelity, &lower, fixed) {
            Ok(m) if designs(p, &m) => {
                steps.push(format!("{level} V {:.1} %", 100.0 * load_share(&m.id)));
                // What the louder identification's steps said (the level's ladder, the
                // centring loop's size) still holds; its emphasis is the lower one's.
                let mut notes: Vec<String> = made
                    .notes
                    .into_iter()
                    .filter(|n| !n.starts_with(EMPHASIS_NOTE))
                    .collect();
                for n in &m.notes {
                    if !notes.contains(n) {
                        notes.push(n.clone());
                    }
                }
                made = CompensatedIdentification { notes, ..m };
            }
            Ok(_) | Err(_) => {
                steps.push(format!("{level} V gave no design"));
                break;
            }
        }
    }
    if !steps.is_empty() {
        let load = format!(
            "at {} V the drive loaded the valve by {:.1} % of the supply-minus-return pressure rms (most {:.0} %), and the fits are the valve linearised under a load heavier than a test's",
            first.0,
            100.0 * first.1,
            100.0 * IDENT_MAX_LOAD_SHARE
        );
        made.notes.push(if made.id.options.amplitude_v < first.0 {
            format!(
                "identified at {} V rms, not {} V: {load}; lower: {}",
                made.id.options.amplitude_v,
                first.0,
                steps.join(", ")
            )
        } else {
            format!(
                "identified at {} V rms although {load}: {}",
                first.0,
                steps.join(", ")
            )
        });
    }
    Ok(made)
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
    let mut emphasis_note: Option<String> = None;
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
        // A loop that did not hold says nothing of the displacement: size it first; then
        // the emphasis (the loop's margin is then measured on the drive that stays).
        let c = centring_loop(&made.id);
        let sizes_loop = adapt.loop_gain && resized.len() < CENTRING_RESIZINGS;
        if sizes_loop
            && !c.held
            && let Some(kp) = c.resized_kp()
        {
            resized.push(c.describe());
            at.loop_kp_v_per_m = kp;
            continue;
        }
        if adapt.emphasis && at.emphasis_gain > 1.0 {
            let (x, stroke) = (displacement_rms(&made.id), p.measured_stroke_m());
            // 5 % above the bound: a gain just lowered in proportion is not lowered again
            // for the table's own nonlinearity.
            if x > EMPHASIS_RESIZE_ABOVE * EMPHASIS_MAX_STROKE_SHARE * stroke {
                let g = (at.emphasis_gain * EMPHASIS_MAX_STROKE_SHARE * stroke / x).max(1.0);
                let now = if g > 1.0 {
                    format!("identified {g:.2}× stronger than the rest")
                } else {
                    "identified no stronger than the rest (a flat drive)".to_string()
                };
                emphasis_note = Some(format!(
                    "{EMPHASIS_NOTE} {} Hz {now}, not the protocol's {}×: at {:.2}× and {} V they moved the piston by {:.1} mm rms, {:.1} % of the ±{:.1} mm stroke (most {:.0} %)",
                    at.emphasis_below_hz,
                    o.emphasis_gain,
                    at.emphasis_gain,
                    at.amplitude_v,
                    1e3 * x,
                    100.0 * x / stroke,
                    1e3 * stroke,
                    100.0 * EMPHASIS_MAX_STROKE_SHARE
                ));
                at.emphasis_gain = g;
                continue;
            }
        }
        if sizes_loop && let Some(kp) = c.resized_kp() {
            resized.push(c.describe());
            at.loop_kp_v_per_m = kp;
            continue;
        }
        let mut made = made;
        if !resized.is_empty() {
            made.notes.push(loop_note(&resized, at.loop_kp_v_per_m));
        }
        if let Some(n) = &emphasis_note {
            made.notes.push(n.clone());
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
        // that fails: the transducers' noise beside too small a response, go up, also where
        // the fits miss with it, the noise they took in (session 36: a table with little
        // displacement per volt at 0.25 V, the LVDT's coherence 0.74, one realisation's
        // fits 0.19). One direction per identification.
        let coherence_fails = quality
            .as_ref()
            .is_some_and(|q| q.failures().any(|g| g.name.starts_with("coherence")));
        let down = only("fit error") && !up;
        let goes_up = coherence_fails && (up || misses.is_empty());
        // The level the identification was made at: a flow chain steps below `at` where
        // its law rings the column or the valve is a second-order spool.
        let made_v = made.id.options.amplitude_v;
        let spool_cap_lifted = at
            .spool_level_cap_v
            .is_some_and(|c| c > SECOND_ORDER_SPOOL_MAX_LEVEL_V);
        if pass && up && spool_cap_lifted && made_v <= o.amplitude_v {
            made.notes.push(format!(
                "the flow law identified at {made_v} V rms, not the {SECOND_ORDER_SPOOL_MAX_LEVEL_V} V a second-order spool's law is identified at: there the coherence gates failed ({}), the transducers' noise beside the table's response",
                misses.join("; ")
            ));
        } else if pass && !misses.is_empty() {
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
        misses.push(format!("at {made_v} V, {}", failing.join(", ")));
        // Up from the level the identification was made at (a flow chain's second-order
        // spool then identified there, its cap lifted: the coherence failed below it), to
        // at most IDENT_MAX_AMPLITUDE_V; down from `at`, IDENT_LEVEL_HALVINGS times.
        let next_v = if goes_up {
            2.0 * made_v
        } else {
            0.5 * at.amplitude_v
        };
        // Going up stops where the emphasised lines would pass the valve's full scale:
        // a 2e-5 m³/(s·V) valve under a 100 µm LVDT failed its coherence up to 1 V, and
        // the 2 V step (16 V on the lines up to 5 Hz) ended the run with an error about
        // options nobody had given.
        let exhausted = if goes_up {
            next_v > IDENT_MAX_AMPLITUDE_V * (1.0 + 1e-9)
                || next_v * at.emphasis_gain.max(1.0) > VALVE_FULL_SCALE_V
        } else {
            misses.len() as u32 > IDENT_LEVEL_HALVINGS
        };
        if !(down || goes_up) || exhausted {
            // No other level fits: the protocol's identification (with its loop as sized),
            // refused by its own gates, with what the other levels gave.
            let back = IdentifyOptions {
                amplitude_v: o.amplitude_v,
                spool_level_cap_v: o.spool_level_cap_v,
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
        at.amplitude_v = next_v;
        if goes_up {
            at.spool_level_cap_v = Some(next_v.max(SECOND_ORDER_SPOOL_MAX_LEVEL_V));
        }
    }
}

/// `o` without its compensations: the plain identification its centring loop is judged on.
pub(super) fn plain_options(o: &IdentifyOptions) -> IdentifyOptions {
    IdentifyOptions {
        compensation: Compensation::NONE,
        dp: None,
        friction: None,
        oil_column: None,
        flow: None,
        ..o.clone()
    }
}
