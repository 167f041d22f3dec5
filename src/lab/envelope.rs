//! The pre-test check as the experiment uses it: a conditioned reference against the
//! table's envelope (see `plant::envelope`), `--scale fit`, and the report in engineering
//! units.

use super::{LabError, LabResult};
use crate::plant::adc_lsb;
use crate::plant::envelope::envelope_check;
pub use crate::plant::envelope::{EnvelopeReport, LimitCheck};
use crate::records::{ConditionParams, Conditioner, MAX_SCALE, Record, Reference};
use crate::scene::SceneParams;

/// Safety factor applied to the largest passing scale by `--scale fit`.
pub const FIT_SAFETY_FACTOR: f64 = 0.9;

/// Check a conditioned (already scaled) reference.
pub fn check_reference(p: &SceneParams, r: &Reference) -> EnvelopeReport {
    let mut rep = envelope_check(
        p,
        &r.acceleration,
        &r.velocity,
        &r.displacement,
        r.fs_hz,
        1.0,
    );
    rep.scale = r.scale;
    rep.max_scale *= r.scale;
    rep
}

/// Condition `rec` for the table `p`: at `c.scale` as given, or with `fit`, at
/// [`FIT_SAFETY_FACTOR`] × the largest scale that passes (times `c.scale`). Returns the
/// reference and a sentence saying how its scale was chosen.
///
/// ```
/// use shakebench::lab::{FIT_SAFETY_FACTOR, check_reference, fit_reference};
/// use shakebench::records::{ConditionParams, RecordSpec, load_record};
/// use shakebench::scene::load_scene;
/// let (p, _) = load_scene("jhu", "bare", &[])?;
/// let rec = load_record(&RecordSpec::Synthetic(1))?;
/// let cond = ConditionParams { duration_s: Some(4.0), ..Default::default() };
/// let (r, why) = fit_reference(&rec, &p, &cond, true)?;
/// assert!(why.starts_with("--scale fit"));
/// assert!(check_reference(&p, &r).pass);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn fit_reference(
    rec: &Record,
    p: &SceneParams,
    c: &ConditionParams,
    fit: bool,
) -> LabResult<(Reference, String)> {
    let prepared = Conditioner::new(rec, p.control_rate_hz, c)?;
    let reference = prepared.at(c.scale)?;
    if !fit {
        require_readable(rec, p, c.scale, &reference)?;
        return Ok((reference, format!("--scale {} as given", c.scale)));
    }
    let first = check_reference(p, &reference);
    let s = FIT_SAFETY_FACTOR * first.max_scale;
    let why = format!(
        "--scale fit: {FIT_SAFETY_FACTOR} × the largest scale that passes the pre-test check ({:.3}, bound by {})",
        first.max_scale,
        binding_limit(&first).unwrap_or("no limit")
    );
    let wanted = s * c.scale;
    if !wanted.is_finite() || wanted > MAX_SCALE {
        let peak = reference
            .acceleration
            .iter()
            .fold(0.0f64, |m, a| m.max(a.abs()));
        return Err(LabError::InvalidInput(format!(
            "{}: --scale fit would scale this window × {:.0}, beyond the {MAX_SCALE} a record may be scaled: it holds almost no motion (its peak is {:.2e} m/s²); choose a longer --duration or another --start",
            rec.source,
            wanted,
            peak / c.scale,
        )));
    }
    // A table whose envelope admits only a vanishing share of the record (a mistyped
    // stroke, velocity, valve gain or command limit) cannot run it: refused with the limit
    // that binds, not run at × 1e-300 into a metric of nothing.
    if wanted < 1.0 / MAX_SCALE {
        return Err(LabError::EnvelopeExceeded(format!(
            "{}: --scale fit: the table's envelope admits this record only × {:.3e} (bound by {}), below the {:.0e} a record may be scaled down to; check the scene's figures for that limit (`bench check` lists them)",
            rec.source,
            wanted,
            binding_limit(&first).unwrap_or("no limit"),
            1.0 / MAX_SCALE,
        )));
    }
    Ok((prepared.at(wanted)?, why))
}

/// The least peak acceleration a test may ask for, m/s², whatever the transducer: below
/// it the metrics' variances underflow (a `--scale 1e-320` ran into a NaN correlation).
pub const MIN_REFERENCE_PEAK_M_PER_S2: f64 = 1e-6;

/// What the table's accelerometer resolves, m/s²: its noise (rms) or one step of its
/// ADC, whichever is larger, and never less than [`MIN_REFERENCE_PEAK_M_PER_S2`].
pub fn accelerometer_floor(p: &SceneParams) -> f64 {
    let lsb = adc_lsb(p.accelerometer_range_m_per_s2, p.adc_bits as u32);
    p.accelerometer_noise_m_per_s2
        .max(lsb)
        .max(MIN_REFERENCE_PEAK_M_PER_S2)
}

/// Refuse an explicit `--scale` whose reference peaks below what the accelerometer
/// resolves: the run would measure the transducer, not the table (at × 1e-12 its J2 came
/// out 1e14 %, at × 1e-320 NaN). Names the least scale the table's accelerometer reads.
fn require_readable(rec: &Record, p: &SceneParams, scale: f64, r: &Reference) -> LabResult<()> {
    let peak = r.acceleration.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    let floor = accelerometer_floor(p);
    if peak >= floor {
        return Ok(());
    }
    let least = if peak > 0.0 {
        format!(
            "; the least scale it reads is × {:.2e}",
            scale * floor / peak
        )
    } else {
        String::new()
    };
    Err(LabError::InvalidInput(format!(
        "{}: --scale {scale:e} puts the reference's peak at {peak:.2e} m/s², below what the accelerometer resolves ({floor:.2e} m/s²: its noise or one ADC step): the run would measure the transducer, not the table{least}, or use --scale fit",
        rec.source,
    )))
}

/// Refuse a reference beyond the envelope (unless `force`), with the whole report.
pub fn require_envelope(
    p: &SceneParams,
    name: &str,
    r: &Reference,
    force: bool,
) -> LabResult<EnvelopeReport> {
    let rep = check_reference(p, r);
    if !rep.pass && !force {
        return Err(LabError::EnvelopeExceeded(format!(
            "{}\nrefusing to run {name} (use --scale fit, a smaller --scale, or --force)",
            format_report(name, &rep),
        )));
    }
    Ok(rep)
}

/// A value in the unit an engineer reads (mm, mm/s, kN, MPa, %) from its SI `units`.
pub fn engineering(value: f64, units: &str) -> (f64, &'static str) {
    match units {
        "m" => (1e3 * value, "mm"),
        "m/s" => (1e3 * value, "mm/s"),
        "N" => (1e-3 * value, "kN"),
        "Pa" => (1e-6 * value, "MPa"),
        "m/s^2" | "m/s²" => (value / crate::records::G, "g"),
        u if u.starts_with("fraction") => (100.0 * value, "%"),
        _ => (value, ""),
    }
}

/// Human-readable report, in engineering units.
pub fn format_report(name: &str, rep: &EnvelopeReport) -> String {
    let mut s = format!("pre-test check of {name} × {:.3}:\n", rep.scale);
    for l in &rep.limits {
        let (n, u) = engineering(l.needed, &l.units);
        let (lim, _) = engineering(l.limit, &l.units);
        let what = if l.units.starts_with("fraction") {
            " of the flow available at load"
        } else {
            ""
        };
        if !l.needed.is_finite() {
            s.push_str(&format!(
                "  {:<19} {:>4}  needs flow where the load leaves none (force beyond the actuator's) (worst at t = {:.2} s)\n",
                l.name,
                if l.pass { "PASS" } else { "FAIL" },
                l.at_s
            ));
            continue;
        }
        s.push_str(&format!(
            "  {:<19} {:>4}  needs {:>8.1} {u} of {:.1} {u}{what}, margin {:+.1} % (worst at t = {:.2} s)\n",
            l.name,
            if l.pass { "PASS" } else { "FAIL" },
            n,
            lim,
            l.margin_pct,
            l.at_s
        ));
    }
    if let Some(line) = valve_law_note(rep) {
        s.push_str(&line);
    }
    for a in &rep.assumes {
        s.push_str(&format!("  assumes {a}\n"));
    }
    s.push_str(&format!(
        "  largest scale that passes: {:.3} (--scale fit uses {:.3} = × {FIT_SAFETY_FACTOR})",
        rep.max_scale,
        FIT_SAFETY_FACTOR * rep.max_scale
    ));
    s
}

/// What the peak load does to the valve's flow gain: at |P_L| = p·(P_s − P_r) the
/// square-root law passes √(1 ∓ p) of the no-load flow, a gain change a linear design
/// (plain ATTC, DFCS) cannot follow. `None` without a force check, below 1 % or from 100 %
/// (beyond the actuator's force, which the force limit reports).
///
/// Measured on the shipped table (18 shared cases and Kobe KJM000 from 20 s, 40 s at
/// `--scale fit`): plain ATTC's 2–10 Hz error grows with this load, 1.6–2.6 % of σ(r)
/// below 7 %, 5.0–5.9 % at 12–18 %, 8.2–10.2 % at 23–25 % (the two cases above J2 = 8 %).
pub fn valve_law_note(rep: &EnvelopeReport) -> Option<String> {
    let p = peak_load_fraction(rep).filter(|p| (0.01..1.0).contains(p))?;
    let gain = |x: f64| 100.0 * ((1.0 - x).sqrt() - 1.0);
    Some(format!(
        "  valve law: peak load {:.1} % of P_s − P_r, where the square-root flow moves the valve's gain by {:+.0} / {:+.0} % (pushing / yielding), which a linear design (plain ATTC, DFCS) does not model; --compensation flow linearises it\n",
        100.0 * p,
        gain(p),
        gain(-p)
    ))
}

/// The peak load as a fraction of P_s − P_r: the force check's need over its limit
/// (`None` without a finite force check).
pub fn peak_load_fraction(rep: &EnvelopeReport) -> Option<f64> {
    let force = rep.limits.iter().find(|l| l.name == "force")?;
    Some(force.needed / force.limit).filter(|p| p.is_finite())
}

/// The limit that binds first as the scale grows (the one failing just past the largest
/// passing scale).
pub fn binding_limit(rep: &EnvelopeReport) -> Option<&str> {
    rep.binding.as_deref()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report_with_force(needed_n: f64, limit_n: f64) -> EnvelopeReport {
        EnvelopeReport {
            scale: 1.0,
            limits: vec![LimitCheck {
                name: "force".into(),
                units: "N".into(),
                needed: needed_n,
                limit: limit_n,
                margin_pct: 100.0 * (limit_n / needed_n - 1.0),
                pass: needed_n <= limit_n,
                at_s: 0.0,
            }],
            pass: true,
            max_scale: 1.0,
            binding: None,
            assumes: vec![],
        }
    }

    /// Why: the note's gains are the square-root law's at the peak load, √(1 ∓ p) − 1
    /// (at 24 % load: √0.76 − 1 = −12.8 %, √1.24 − 1 = +11.4 %), and a load below 1 % says
    /// nothing.
    #[test]
    fn valve_law_note_gives_the_square_root_laws_gain_at_the_peak_load() {
        let note = valve_law_note(&report_with_force(6.4e3, 26.7e3)).expect("note");
        assert!(note.contains("peak load 24.0 %"), "{note}");
        assert!(note.contains("-13 / +11 %"), "{note}");
        assert!(valve_law_note(&report_with_force(0.2e3, 26.7e3)).is_none());
        assert!(valve_law_note(&report_with_force(46.9e3, 26.7e3)).is_none());
    }

    /// Why: the floor is what the accelerometer resolves: its noise where that is larger
    /// than an ADC step (the jhu scene: 0.02 m/s² against 2·98.1/2¹⁶ = 3.0e-3), the step
    /// where the noise is off, and the absolute floor for a perfect transducer.
    #[test]
    fn the_accelerometer_floor_is_its_noise_or_one_adc_step() {
        let (mut p, _) = crate::scene::load_scene("jhu", "bare", &[]).expect("jhu");
        p.accelerometer_noise_m_per_s2 = 0.02;
        p.accelerometer_range_m_per_s2 = 98.1;
        p.adc_bits = 16.0;
        assert_eq!(accelerometer_floor(&p), 0.02);
        p.accelerometer_noise_m_per_s2 = 0.0;
        assert!((accelerometer_floor(&p) - 2.0 * 98.1 / 65536.0).abs() < 1e-15);
        p.adc_bits = 0.0;
        assert_eq!(accelerometer_floor(&p), MIN_REFERENCE_PEAK_M_PER_S2);
    }
}
