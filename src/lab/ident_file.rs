//! The identification file (`bench identify --out`, and the identification a run file
//! carries): reading its FRFs, noise and compensation back, storing fits under the
//! fingerprint of the FRFs they were made from, and writing it (through a temporary file
//! and a rename). Its layout is in the README ("Identification file").

use super::LabError;
use super::design_inputs::DesignInputs;
use super::flow_design::{LoadPressureFrf, OilColumn};
use super::protocol::{ALIGNMENT, Identification};
use super::trajectory::OffCentreFrf;
use crate::control::{Compensation, DpParams, FrictionParams};
use crate::ident::{Frf, QualityReport, RationalModel};
use crate::io::{H5Writer, read_attr_f64, read_attr_u64, read_complex, read_vector};
use crate::scene::SceneParams;
use std::path::Path;

/// Line spacing of an FRF read back from a file (the smallest step between lines).
pub(super) fn spacing(f: &[f64]) -> f64 {
    f.windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min)
}

/// Read the load-pressure FRF of an identification (or run) file, if it holds one.
pub(super) fn read_load_pressure(path: &Path) -> Option<LoadPressureFrf> {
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

/// The compensation an identification file was made with, its pressure feedback and its
/// friction feed-forward.
pub(super) type FileCompensation = (
    Compensation,
    Option<DpParams>,
    Option<FrictionParams>,
    Option<OilColumn>,
);

/// The flow linearisation's oil-column test and law as a file states them
/// (`/identification/flow` `law`; a file stating another was identified with another law).
const FLOW_LAW: &str = "oil-column test: flow-path compliance C_h/k_v at mid stroke and at ±offset_m; oil_half_length_m = offset_m/sqrt(1 − mean(plus, minus)/mid) (0: no stiffening seen, chambers equal); the flow linearisation weighs the chambers by 1/V, V = A·(L ± x), with the reference's velocity a horizon ahead and the fitted cross-port leakage";

/// The pressure feedback's law as a file states it (`/identification/dp` `law`).
const DP_LAW: &str = "u ← u − gain_v_per_pa · HP(P₁ − P₂ − P_e), P_e the load pressure the reference needs (the identified u → P_L over u → a applied to its acceleration), HP a bilinear first-order high-pass at highpass_hz followed by a first-order lead of lead_deg degrees (unit gain) at lead_center_hz (0: none); identified open";

pub(super) fn read_compensation(path: &Path) -> super::LabResult<FileCompensation> {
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
            lead_deg: read_attr_f64(path, g, "lead_deg")?,
            lead_center_hz: read_attr_f64(path, g, "lead_center_hz")?,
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

/// The scene keys on which the table the file at `path` was made on (its `scene_json`)
/// differs from `p`, each as `key (file: x, this run: y)`, the specimen's name among them
/// only if `with_specimen`; none if the file holds no scene.
pub(super) fn scene_keys_differing(
    path: &Path,
    p: &SceneParams,
    with_specimen: bool,
) -> Vec<String> {
    let Ok(theirs) = crate::io::read_attr_string(path, "/", "scene_json") else {
        return Vec::new();
    };
    let (Ok(serde_json::Value::Object(theirs)), Ok(serde_json::Value::Object(ours))) = (
        serde_json::from_str::<serde_json::Value>(&theirs),
        serde_json::to_value(p),
    ) else {
        return Vec::new();
    };
    ours.iter()
        .filter(|(k, _)| with_specimen || k.as_str() != "specimen")
        .filter_map(|(k, v)| match theirs.get(k) {
            Some(t) if t == v => None,
            Some(t) => Some(format!("{k} (file: {t}, this run: {v})")),
            None => Some(format!("{k} (not in the file, this run: {v})")),
        })
        .collect()
}

/// The scene keys (other than the specimen's name) on which the table an identification
/// file was made on differs from `p`, as one note; none if the file holds no scene.
pub(super) fn scene_differences(path: &Path, p: &SceneParams) -> Vec<String> {
    let diffs = scene_keys_differing(path, p, false);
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
pub(super) fn read_stored_fits(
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
    w.attr_f64(
        "/identification",
        "load_pressure_noise_pa",
        d.load_pressure_noise_pa,
    )?;
    w.attr_f64("/identification", "resolution_hz", d.resolution_hz)?;
    write_frf(w, &d.frf)?;
    if let Some(lp) = &d.load_pressure {
        write_load_pressure(w, lp)?;
    }
    if let Some(oc) = &d.off_centre {
        write_off_centre(w, oc)?;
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
    write_notes(w, &d.identification_notes)
}

/// The attribute of `/identification` that holds what a user should know about how the
/// identification was made, one note a line.
const NOTES_ATTR: &str = "notes";

/// Store the identification's notes (none: nothing written).
pub fn write_notes(w: &H5Writer, notes: &[String]) -> super::LabResult<()> {
    if !notes.is_empty() {
        w.attr_str("/identification", NOTES_ATTR, &notes.join("\n"))?;
    }
    Ok(())
}

/// The notes an identification file holds (none when it holds none).
pub(super) fn read_notes(path: &Path) -> Vec<String> {
    crate::io::read_attr_string(path, "/identification", NOTES_ATTR)
        .map(|s| s.lines().map(str::to_string).collect())
        .unwrap_or_default()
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
                ("lead_deg", dp.lead_deg),
                ("lead_center_hz", dp.lead_center_hz),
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

/// Where an identification file keeps its off-centre FRFs.
const OFF_CENTRE_GROUP: &str = "/identification/off_centre";

/// Store the off-centre identification (valve → displacement and → acceleration at
/// ±`offset_m`, on the mid-stroke FRF's lines).
pub(super) fn write_off_centre(w: &H5Writer, oc: &OffCentreFrf) -> super::LabResult<()> {
    for (side, f) in [("plus", &oc.plus), ("minus", &oc.minus)] {
        let g = format!("{OFF_CENTRE_GROUP}/{side}");
        w.complex(
            &format!("{g}/valve_to_displacement"),
            &f.valve_to_displacement,
            "m/V",
        )?;
        w.complex(
            &format!("{g}/valve_to_acceleration"),
            &f.valve_to_acceleration,
            "m/s^2/V",
        )?;
        w.vector(
            &format!("{g}/coherence_displacement"),
            &f.coherence_displacement,
            "1",
        )?;
        w.vector(
            &format!("{g}/coherence_acceleration"),
            &f.coherence_acceleration,
            "1",
        )?;
    }
    w.attr_f64(OFF_CENTRE_GROUP, "offset_m", oc.offset_m)?;
    w.attr_str(
        OFF_CENTRE_GROUP,
        "law",
        "the open loop identified with the piston held at +offset_m and -offset_m from mid stroke; a design inverts H0 + c1 E[x/d] + c2 E[(x/d)^2], c1 = (H+ - H-)/2, c2 = (H+ + H- - 2 H0)/2, the moments of the reference's displacement weighted by its acceleration's power above 5 Hz",
    )?;
    Ok(())
}

/// The off-centre FRFs of an identification file, on `mid`'s lines (none from a file made
/// before they were, or whose lines differ).
pub(super) fn read_off_centre(path: &Path, mid: &Frf) -> Option<OffCentreFrf> {
    let offset_m = read_attr_f64(path, OFF_CENTRE_GROUP, "offset_m")
        .ok()
        .filter(|d| d.is_finite() && *d > 0.0)?;
    let side = |name: &str| -> Option<Frf> {
        let g = format!("{OFF_CENTRE_GROUP}/{name}");
        let f = Frf {
            valve_to_displacement: read_complex(path, &format!("{g}/valve_to_displacement"))
                .ok()?,
            valve_to_acceleration: read_complex(path, &format!("{g}/valve_to_acceleration"))
                .ok()?,
            coherence_displacement: read_vector(path, &format!("{g}/coherence_displacement"))
                .ok()?,
            coherence_acceleration: read_vector(path, &format!("{g}/coherence_acceleration"))
                .ok()?,
            frequency_hz: mid.frequency_hz.clone(),
            error_displacement: Vec::new(),
            error_acceleration: Vec::new(),
        };
        let n = mid.frequency_hz.len();
        let finite = f
            .valve_to_displacement
            .iter()
            .chain(&f.valve_to_acceleration)
            .all(|h| h.is_finite());
        (finite && f.valve_to_displacement.len() == n && f.valve_to_acceleration.len() == n)
            .then_some(f)
    };
    Some(OffCentreFrf {
        offset_m,
        plus: side("plus")?,
        minus: side("minus")?,
    })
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
// Each argument is one part of the file, as `bench identify` holds them apart.
#[allow(clippy::too_many_arguments)]
pub fn write_identification(
    path: &Path,
    p: &SceneParams,
    id: &Identification,
    rest: &super::RestNoise,
    models: &(RationalModel, RationalModel),
    quality: &QualityReport,
    notes: &[String],
    off_centre: Option<&OffCentreFrf>,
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
    w.attr_f64("/identification", "lvdt_noise_m", rest.lvdt_m)?;
    w.attr_f64(
        "/identification",
        "load_pressure_noise_pa",
        rest.load_pressure_pa,
    )?;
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
    // Each realisation is `periods` long, its first `discarded_periods` discarded; the
    // FRFs are the realisations' mean.
    w.attr_u64(g, "realizations", id.options.realizations as u64)?;
    w.attr_f64(g, "resolution_hz", id.resolution_hz(p.control_rate_hz))?;
    // The level (a flat drive's rms at the lines' base amplitude), the emphasis on the
    // lines up to its corner, and the drive's own rms with it.
    w.attr_f64(g, "excitation_rms_v", id.options.amplitude_v)?;
    w.attr_f64(g, "emphasis_below_hz", id.options.emphasis_below_hz)?;
    w.attr_f64(g, "emphasis_gain", id.options.emphasis_gain)?;
    w.attr_f64(
        g,
        "excitation_signal_rms_v",
        crate::ident::excitation_rms(&id.excitation),
    )?;
    w.attr_f64(g, "loop_kp_v_per_m", id.options.loop_kp_v_per_m)?;
    w.attr_f64(g, "off_centre_share", id.options.off_centre_share)?;
    // The load it put on the valve: P_L rms over the measured supply-minus-return span.
    let load = super::adapted_ident::load_share(id);
    if load.is_finite() {
        w.attr_f64(g, "valve_load_share", load)?;
    }
    write_frf(&w, &id.frf)?;
    write_load_pressure(&w, &id.load_pressure())?;
    if let Some(oc) = off_centre {
        write_off_centre(&w, oc)?;
    }
    w.vector("/identification/excitation", &id.excitation, "V")?;
    w.vector("/time_s", &id.data.time_s(), "s")?;
    w.vector("/valve/command", &id.data.valve_command, "V")?;
    w.vector(
        "/actuator/displacement",
        &id.data.actuator_displacement,
        "m",
    )?;
    w.vector("/table/acceleration", &id.data.table_acceleration, "m/s^2")?;
    write_notes(&w, notes)?;
    w.commit()?;
    Ok(())
}
