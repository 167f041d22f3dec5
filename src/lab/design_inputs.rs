//! From identification to design inputs: FRFs (measured now or read from an
//! identification file), LVDT noise measured on the twin at rest, the rational fits and
//! their quality gates. Nothing here reads the scene's parameters on the controller's
//! behalf: the scene only builds the twin that is excited, exactly as a lab's table is.

use super::LabError;
use super::adapted_ident::identify_at_a_linear_level;
use super::compensated_ident::check_flow_fidelity;
use super::flow_design::{LoadPressureFrf, OilColumn, design_flow};
use super::ident_file::{
    read_compensation, read_design_inputs, read_load_pressure, read_notes, read_off_centre,
    read_stored_fits, scene_differences, spacing,
};
use super::protocol::{IdentifyOptions, measure_rest_noise};
use super::trajectory::{OffCentreFrf, TrajectoryDesign};
use crate::control::{Compensation, DpParams, FlowParams, FrictionParams};
use crate::ident::{
    FitOptions, Frf, JointChannel, QualityLimits, QualityReport, RationalModel, combined_fit_error,
    fit_joint_auto, fit_rational, fits_a_miss_of, identification_gates,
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
    /// The identification repeated off mid stroke (a plain protocol's; none from a file
    /// made before it was, or with compensations).
    pub off_centre: Option<OffCentreFrf>,
    /// The fits along a reference's trajectory, where [`super::design_along`] made them
    /// (`h_au`, `h_xu` are then those; `frf` stays the mid-stroke one).
    pub trajectory: Option<TrajectoryDesign>,
}

/// Fit band, Hz.
pub const FIT_BAND_HZ: (f64, f64) = (0.3, 100.0);

/// Fit the paper's model structures with one common denominator and delay, as the
/// analytic model has them (eqs 2.8–2.10): valve → acceleration 3/5 with the zero at s = 0
/// imposed, valve → displacement 2/6 with the pole at s = 0 imposed; extended by a pole
/// pair in the shared denominator and a zero pair in each numerator while the data demand
/// it (specimen modes). The same with one pole more and no zero more (a valve with
/// second-order spool dynamics) is fitted beside it and kept when it cuts the combined
/// error by more than 10 %, or when it raises it not at all and fits a miss of the paper's
/// structure (`fits_a_miss_of`). Why: on a table with a 20 Hz spool the paper's
/// structure spent its extension on the spool and left out the 3story's 3.0 Hz mode (error
/// around it 0.112), which the spool's structure held (0.024) at 0.0665 against 0.0734
/// combined, 9.4 % lower: flow,friction 5.8 → 3.2 % (Loma Prieta CLS000, 40 s). On the
/// shipped table's first-order valve the spool's structure fits worse on every one of the
/// 72 shared designs (bare, 1story, 3story; plain, flow,dp, flow,friction), so none moves.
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
        // Also where it fits no worse and holds a mode the paper's misses (see above).
        Some(m2)
            if combined_fit_error(&m2) <= combined_fit_error(&ms)
                && fits_a_miss_of(&frf.frequency_hz, &chans, &ms, &m2, FIT_BAND_HZ).is_some() =>
        {
            m2
        }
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
        off_centre,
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
            let oc = read_off_centre(path, &frf);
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
                oc,
            )
        }
        None => {
            let o = IdentifyOptions::for_run(seed, compensation).within_nyquist(p.control_rate_hz);
            let made = identify_at_a_linear_level(p, fidelity, &o)?;
            let rest = measure_rest_noise(p, fidelity, seed, made.id.options.loop_kp_v_per_m)?;
            let res = made.id.resolution_hz(p.control_rate_hz);
            let lp = made.id.load_pressure();
            let oil = made.id.options.oil_column.clone();
            (
                made.id.frf,
                (rest.lvdt_m, rest.load_pressure_pa),
                res,
                "the twin, identified before the run".to_string(),
                made.dp.map(|d| d.loop_params()),
                made.friction.map(|f| f.params),
                Some(lp),
                oil,
                made.notes,
                made.fits,
                made.off_centre,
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
        off_centre,
        trajectory: None,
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
