//! From identification to design inputs: FRFs (measured now or read from an
//! identification file), LVDT noise measured on the twin at rest, the rational fits and
//! their quality gates. Nothing here reads the scene's parameters on the controller's
//! behalf: the scene only builds the twin that is excited, exactly as a lab's table is.

use super::LabError;
use super::dp_design::{DpDesign, DpDesignLimits, design_dp};
use super::flow_design::{
    FlowIdentification, LoadPressureFrf, OilColumn, design_flow, fitted_path, flow_params,
    oil_column_from,
};
use super::friction_design::{FrictionDesign, design_friction};
use super::protocol::{ALIGNMENT, Identification, IdentifyOptions, identify, measure_lvdt_noise};
use crate::control::{Compensation, DpParams, FlowParams, FrictionParams};
use crate::ident::{
    FitOptions, Frf, JointChannel, QualityLimits, QualityReport, RationalModel, combined_fit_error,
    fit_joint_auto, fit_rational, identification_gates,
};
use crate::io::{H5Writer, read_attr_f64, read_attr_u64, read_complex, read_vector};
use crate::plant::Fidelity;
use crate::scene::SceneParams;
use std::path::Path;

/// What the controller designs are made from.
#[derive(Clone, Debug)]
pub struct DesignInputs {
    pub frf: Frf,
    pub lvdt_noise_m: f64,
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

/// Line spacing of an FRF read back from a file (the smallest step between lines).
fn spacing(f: &[f64]) -> f64 {
    f.windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min)
}

/// Read the load-pressure FRF of an identification (or run) file, if it holds one.
fn read_load_pressure(path: &Path) -> Option<LoadPressureFrf> {
    Some(LoadPressureFrf {
        valve_to_load_pressure: read_complex(path, "/identification/valve_to_load_pressure")
            .ok()?,
        coherence: read_vector(path, "/identification/coherence_load_pressure").ok()?,
    })
}

/// Read the FRFs and LVDT noise of an identification (or run) file.
pub fn read_design_inputs(path: &Path) -> super::LabResult<(Frf, f64)> {
    let frf = Frf {
        frequency_hz: read_vector(path, "/identification/frequency_hz")?,
        valve_to_displacement: read_complex(path, "/identification/valve_to_displacement")?,
        valve_to_acceleration: read_complex(path, "/identification/valve_to_acceleration")?,
        coherence_displacement: read_vector(path, "/identification/coherence_displacement")?,
        coherence_acceleration: read_vector(path, "/identification/coherence_acceleration")?,
        // Files made before the lines' random errors were measured hold none: their
        // fits then seed extensions at any miss, as they were made.
        error_displacement: read_vector(path, "/identification/error_displacement")
            .unwrap_or_default(),
        error_acceleration: read_vector(path, "/identification/error_acceleration")
            .unwrap_or_default(),
    };
    let lvdt = read_attr_f64(path, "/identification", "lvdt_noise_m")?;
    Ok((frf, lvdt))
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
    // The flow linearisation's oil-column test and timed law, designed from a first
    // (plain-division) identification at mid stroke; the design's identification then runs
    // the timed law, as the run will.
    let flow = |first: &Identification| -> super::LabResult<(OilColumn, FlowIdentification)> {
        // One fit of mid stroke's flow path serves the oil-column test and the law.
        let path = fitted_path(first, "flow linearisation")?;
        let oil = oil_column_from(p, fidelity, o, path.compliance_v_s_per_pa)?;
        let params = flow_params(&path, p.dt(), oil.half_length_m);
        Ok((
            oil,
            FlowIdentification::new(params, &first.frf, &first.load_pressure()),
        ))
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
    let id0 = identify(p, fidelity, &first)?;
    let friction = friction(&id0)?;
    let (oil_column, flow) = if design_flow_first {
        let (oil, f) = flow(&id0)?;
        (Some(oil), Some(f))
    } else {
        (o.oil_column.clone(), o.flow.clone())
    };
    // The identification with the timed law on (and no pressure feedback) is the design's
    // when the law was designed here; the pressure feedback, which damps the oil column
    // the timed law leaves, is designed from it too.
    let timed = if design_flow_first {
        let timed = IdentifyOptions {
            flow: flow.clone(),
            ..first.clone()
        };
        Some(identify(p, fidelity, &timed)?)
    } else {
        None
    };
    let dp = if design_dp_first {
        Some(design_dp(
            timed.as_ref().unwrap_or(&id0),
            p.control_rate_hz,
            &DpDesignLimits::default(),
        )?)
    } else {
        None
    };
    let o = IdentifyOptions {
        dp: dp
            .as_ref()
            .map(|d| d.params.clone())
            .or_else(|| o.dp.clone()),
        friction: friction.as_ref().map(|f| f.params.clone()),
        oil_column,
        flow,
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
    Ok(CompensatedIdentification { id, dp, friction })
}

/// The compensation an identification file was made with, its pressure feedback and its
/// friction feed-forward.
type FileCompensation = (
    Compensation,
    Option<DpParams>,
    Option<FrictionParams>,
    Option<OilColumn>,
);

/// The flow linearisation's oil-column test and law as a file states them
/// (`/identification/flow` `law`; a file stating another was identified with another law).
const FLOW_LAW: &str = "oil-column test: flow-path compliance C_h/k_v at mid stroke and at ±offset_m; oil_half_length_m = offset_m/sqrt(1 − mean(plus, minus)/mid) (0: no stiffening seen, chambers equal); the flow linearisation weighs the chambers by 1/V, V = A·(L ± x), with the reference's velocity a horizon ahead and the fitted cross-port leakage";

/// The pressure feedback's law as a file states it (`/identification/dp` `law`).
const DP_LAW: &str = "u ← u − gain_v_per_pa · HP(P₁ − P₂ − P_e), P_e the load pressure the reference needs (the identified u → P_L over u → a applied to its acceleration), HP a bilinear first-order high-pass at highpass_hz; identified open";

fn read_compensation(path: &Path) -> super::LabResult<FileCompensation> {
    let name = crate::io::read_attr_string(path, "/identification", "compensation")
        .unwrap_or_else(|_| "none".to_string());
    let c = Compensation::parse(&name).map_err(LabError::InvalidInput)?;
    let dp = if c.dp {
        let g = "/identification/dp";
        // Before the feedback acted on the deviation, the file's identification was made
        // with it closed: the plant it holds is not the one a design from it must invert.
        let law = crate::io::read_attr_string(path, g, "law").unwrap_or_default();
        if law != DP_LAW {
            return Err(LabError::InvalidInput(format!(
                "{}: its pressure feedback is the older law (\"{law}\", identified with it closed); identify again with `bench identify --compensation {}`",
                path.display(),
                c.name()
            )));
        }
        Some(DpParams {
            gain_v_per_pa: read_attr_f64(path, g, "gain_v_per_pa")?,
            highpass_hz: read_attr_f64(path, g, "highpass_hz")?,
            dt_s: read_attr_f64(path, g, "dt_s")?,
        })
    } else {
        None
    };
    let friction = if c.friction {
        let g = "/identification/friction";
        Some(FrictionParams {
            pressure_pa: read_attr_f64(path, g, "pressure_pa")?,
            transition_m_per_s: read_attr_f64(path, g, "transition_m_per_s")?,
            compliance_v_s_per_pa: read_attr_f64(path, g, "compliance_v_s_per_pa")?,
            valve_lag_s: read_attr_f64(path, g, "valve_lag_s")?,
            lead_s: read_attr_f64(path, g, "lead_s")?,
        })
    } else {
        None
    };
    // Files made before the oil-column test hold none: the flow design then refuses them.
    let oil = if c.flow {
        let g = "/identification/flow";
        let r = |k: &str| read_attr_f64(path, g, k);
        // A file identified with an older flow law holds a plant this law does not make.
        let law = crate::io::read_attr_string(path, g, "law").unwrap_or_default();
        match (
            law == FLOW_LAW,
            r("oil_half_length_m"),
            r("offset_m"),
            r("compliance_mid_v_s_per_pa"),
            r("compliance_plus_v_s_per_pa"),
            r("compliance_minus_v_s_per_pa"),
        ) {
            (true, Ok(l), Ok(d), Ok(c0), Ok(c1), Ok(c2)) => Some(OilColumn {
                half_length_m: l,
                offset_m: d,
                compliance_v_s_per_pa: [c0, c1, c2],
            }),
            _ => None,
        }
    } else {
        None
    };
    Ok((c, dp, friction, oil))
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
    let (frf, lvdt, resolution_hz, source, dp, friction, load_pressure, oil_column) = match ident {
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
            (
                frf,
                lvdt,
                res,
                path.display().to_string(),
                file_dp,
                file_friction,
                read_load_pressure(path),
                file_oil,
            )
        }
        None => {
            let o = IdentifyOptions {
                compensation,
                ..IdentifyOptions::for_seed(seed)
            };
            let made = identify_compensated(p, fidelity, &o)?;
            let lvdt = measure_lvdt_noise(p, fidelity, seed)?;
            let res = made.id.resolution_hz(p.control_rate_hz);
            let lp = made.id.load_pressure();
            let oil = made.id.options.oil_column.clone();
            (
                made.id.frf,
                lvdt,
                res,
                "identified before the run".to_string(),
                made.dp.map(|d| d.params),
                made.friction.map(|f| f.params),
                Some(lp),
                oil,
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
    let stored = ident.and_then(|path| read_stored_fits(path, &frf, resolution_hz));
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
        return Err(LabError::QualityGate(format!(
            "the identification ({source}) does not support a design; failing gates:\n{}{how}",
            quality.failure_message()
        )));
    }
    Ok(DesignInputs {
        frf,
        lvdt_noise_m: lvdt,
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
        notes: ident
            .map(|path| scene_differences(path, p))
            .unwrap_or_default(),
    })
}

/// The scene keys (other than the specimen's name) on which the table an identification
/// file was made on differs from `p`, as one note; none if the file holds no scene.
fn scene_differences(path: &Path, p: &SceneParams) -> Vec<String> {
    let Ok(theirs) = crate::io::read_attr_string(path, "/", "scene_json") else {
        return Vec::new();
    };
    let (Ok(serde_json::Value::Object(theirs)), Ok(serde_json::Value::Object(ours))) = (
        serde_json::from_str::<serde_json::Value>(&theirs),
        serde_json::to_value(p),
    ) else {
        return Vec::new();
    };
    let diffs: Vec<String> = ours
        .iter()
        .filter(|(k, _)| k.as_str() != "specimen")
        .filter_map(|(k, v)| match theirs.get(k) {
            Some(t) if t == v => None,
            Some(t) => Some(format!("{k} (file: {t}, this run: {v})")),
            None => Some(format!("{k} (not in the file, this run: {v})")),
        })
        .collect();
    if diffs.is_empty() {
        Vec::new()
    } else {
        vec![format!(
            "--ident {} was identified on a table that differs from this run's in {}: the design inverts the file's table, not this one",
            path.display(),
            diffs.join(", ")
        )]
    }
}

/// Version of the fitting procedure: stored fits are reused only when they were made by
/// this version from the same FRFs (bump it whenever `fit_models` changes). 5: extensions
/// are seeded only at misses beyond the lines' random error.
pub const FIT_VERSION: u64 = 5;

/// FNV-1a over the bits of the FRFs, their coherences and the resolution the fits were
/// made with, and [`FIT_VERSION`]: the key under which stored fits are reused.
pub fn fit_fingerprint(frf: &Frf, resolution_hz: f64) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |x: u64| {
        for b in x.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    eat(FIT_VERSION);
    eat(resolution_hz.to_bits());
    for v in [
        &frf.frequency_hz,
        &frf.coherence_acceleration,
        &frf.coherence_displacement,
        &frf.error_acceleration,
        &frf.error_displacement,
    ] {
        eat(v.len() as u64);
        v.iter().for_each(|x| eat(x.to_bits()));
    }
    for c in [&frf.valve_to_acceleration, &frf.valve_to_displacement] {
        eat(c.len() as u64);
        c.iter().for_each(|z| {
            eat(z.re.to_bits());
            eat(z.im.to_bits());
        });
    }
    h
}

/// Store both fits with the fingerprint of the FRFs they were made from.
fn write_fits(
    w: &H5Writer,
    frf: &Frf,
    resolution_hz: f64,
    h_au: &RationalModel,
    h_xu: &RationalModel,
) -> super::LabResult<()> {
    write_model(w, "/identification/model/acceleration", h_au)?;
    write_model(w, "/identification/model/displacement", h_xu)?;
    w.attr_u64(
        "/identification/model",
        "frf_fingerprint",
        fit_fingerprint(frf, resolution_hz),
    )?;
    w.attr_u64("/identification/model", "fit_version", FIT_VERSION)?;
    Ok(())
}

/// The fits stored in `path`, if they were made by this [`FIT_VERSION`] from exactly
/// these FRFs at this resolution (anything else, or a file without them: `None`, refit).
fn read_stored_fits(
    path: &Path,
    frf: &Frf,
    resolution_hz: f64,
) -> Option<(RationalModel, RationalModel)> {
    let key = read_attr_u64(path, "/identification/model", "frf_fingerprint").ok()?;
    if key != fit_fingerprint(frf, resolution_hz) {
        return None;
    }
    let read = |g: &str| -> Option<RationalModel> {
        let group = format!("/identification/model/{g}");
        let integrators = read_attr_f64(path, &group, "integrators").ok()?;
        Some(RationalModel {
            num: read_vector(path, &format!("{group}/fit_numerator")).ok()?,
            den: read_vector(path, &format!("{group}/fit_denominator")).ok()?,
            integrators: integrators as i32,
            delay_s: read_attr_f64(path, &group, "delay_s").ok()?,
            fit_error: read_attr_f64(path, &group, "fit_error").ok()?,
        })
    };
    Some((read("acceleration")?, read("displacement")?))
}

/// Store a fitted model under `group`.
pub fn write_model(w: &H5Writer, group: &str, m: &RationalModel) -> super::LabResult<()> {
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
    // The fit as it is held (so a design from the file uses it bit for bit).
    w.vector(
        &format!("{group}/fit_numerator"),
        &m.num,
        "SI, highest power of s first, without the integrators or zeros at s = 0",
    )?;
    w.vector(
        &format!("{group}/fit_denominator"),
        &m.den,
        "SI, highest power of s first, without the integrators",
    )?;
    w.attr_f64(group, "integrators", f64::from(m.integrators))?;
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

/// Store the quality gates under `/identification/quality`.
fn write_quality(w: &H5Writer, q: &QualityReport) -> super::LabResult<()> {
    let g = "/identification/quality";
    w.attr_str(g, "pass", if q.pass() { "true" } else { "false" })?;
    w.attr_str(g, "gates", &serde_json::to_string(&q.gates)?)?;
    Ok(())
}

/// Store design inputs (FRFs, noise, fits, gates) in a run file.
pub fn write_design_inputs(w: &H5Writer, d: &DesignInputs) -> super::LabResult<()> {
    w.attr_str("/identification", "source", &d.source)?;
    w.attr_f64("/identification", "lvdt_noise_m", d.lvdt_noise_m)?;
    w.attr_f64("/identification", "resolution_hz", d.resolution_hz)?;
    write_frf(w, &d.frf)?;
    if let Some(lp) = &d.load_pressure {
        write_load_pressure(w, lp)?;
    }
    write_fits(w, &d.frf, d.resolution_hz, &d.h_au, &d.h_xu)?;
    write_quality(w, &d.quality)?;
    write_compensation(
        w,
        d.compensation,
        d.dp.as_ref(),
        d.friction.as_ref(),
        d.oil_column.as_ref(),
    )?;
    Ok(())
}

/// Write design inputs as an identification file a design (`--ident`) reads back bit for
/// bit (through a temporary file and a rename).
pub fn write_design_file(path: &Path, d: &DesignInputs) -> super::LabResult<()> {
    let w = H5Writer::create(path)?;
    write_design_inputs(&w, d)?;
    w.commit()?;
    Ok(())
}

/// Store the compensation an identification was made with (and its pressure feedback and
/// friction feed-forward, each as the numbers of its law).
pub fn write_compensation(
    w: &H5Writer,
    c: Compensation,
    dp: Option<&DpParams>,
    friction: Option<&FrictionParams>,
    oil: Option<&OilColumn>,
) -> super::LabResult<()> {
    w.attr_str("/identification", "compensation", c.name())?;
    let group = |g: &str, values: &[(&str, f64)], law: &str| -> super::LabResult<()> {
        for (k, v) in values {
            w.attr_f64(g, k, *v)?;
        }
        Ok(w.attr_str(g, "law", law)?)
    };
    if let Some(dp) = dp.filter(|_| c.dp) {
        group(
            "/identification/dp",
            &[
                ("gain_v_per_pa", dp.gain_v_per_pa),
                ("highpass_hz", dp.highpass_hz),
                ("dt_s", dp.dt_s),
            ],
            DP_LAW,
        )?;
    }
    if let Some(o) = oil.filter(|_| c.flow) {
        group(
            "/identification/flow",
            &[
                ("oil_half_length_m", o.half_length_m),
                ("offset_m", o.offset_m),
                ("compliance_mid_v_s_per_pa", o.compliance_v_s_per_pa[0]),
                ("compliance_plus_v_s_per_pa", o.compliance_v_s_per_pa[1]),
                ("compliance_minus_v_s_per_pa", o.compliance_v_s_per_pa[2]),
            ],
            FLOW_LAW,
        )?;
    }
    if let Some(f) = friction.filter(|_| c.friction) {
        group(
            "/identification/friction",
            &[
                ("pressure_pa", f.pressure_pa),
                ("transition_m_per_s", f.transition_m_per_s),
                ("compliance_v_s_per_pa", f.compliance_v_s_per_pa),
                ("valve_lag_s", f.valve_lag_s),
                ("lead_s", f.lead_s),
            ],
            "u ← u + (1 + valve_lag_s·s)·exp(lead_s·s)·compliance_v_s_per_pa·s·[pressure_pa·tanh(v_ref/transition_m_per_s)], low-passed; the pressure feedback reads P_L − pressure_pa·tanh(v_ref/transition_m_per_s)",
        )?;
    }
    Ok(())
}

fn write_frf(w: &H5Writer, f: &Frf) -> super::LabResult<()> {
    w.vector("/identification/frequency_hz", &f.frequency_hz, "Hz")?;
    w.complex(
        "/identification/valve_to_displacement",
        &f.valve_to_displacement,
        "m/V",
    )?;
    w.complex(
        "/identification/valve_to_acceleration",
        &f.valve_to_acceleration,
        "m/s^2/V",
    )?;
    w.vector(
        "/identification/coherence_displacement",
        &f.coherence_displacement,
        "1",
    )?;
    w.vector(
        "/identification/coherence_acceleration",
        &f.coherence_acceleration,
        "1",
    )?;
    for (name, e) in [
        ("error_displacement", &f.error_displacement),
        ("error_acceleration", &f.error_acceleration),
    ] {
        if !e.is_empty() {
            w.vector(&format!("/identification/{name}"), e, "1")?;
        }
    }
    Ok(())
}

fn write_load_pressure(w: &H5Writer, lp: &LoadPressureFrf) -> super::LabResult<()> {
    w.complex(
        "/identification/valve_to_load_pressure",
        &lp.valve_to_load_pressure,
        "Pa/V",
    )?;
    w.vector(
        "/identification/coherence_load_pressure",
        &lp.coherence,
        "1",
    )?;
    Ok(())
}

/// Write an identification file (`bench identify`): FRFs, raw signals, fits and gates.
pub fn write_identification(
    path: &Path,
    p: &SceneParams,
    id: &Identification,
    lvdt_noise_m: f64,
    models: &(RationalModel, RationalModel),
    quality: &QualityReport,
) -> super::LabResult<()> {
    let w = H5Writer::create(path)?;
    write_fits(
        &w,
        &id.frf,
        id.resolution_hz(p.control_rate_hz),
        &models.0,
        &models.1,
    )?;
    write_quality(&w, quality)?;
    write_compensation(
        &w,
        id.options.compensation,
        id.options.dp.as_ref(),
        id.options.friction.as_ref(),
        id.options.oil_column.as_ref(),
    )?;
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
    w.attr_f64(g, "resolution_hz", id.resolution_hz(p.control_rate_hz))?;
    w.attr_f64(g, "excitation_rms_v", id.options.amplitude_v)?;
    w.attr_f64(g, "loop_kp_v_per_m", id.options.loop_kp_v_per_m)?;
    write_frf(&w, &id.frf)?;
    write_load_pressure(&w, &id.load_pressure())?;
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
