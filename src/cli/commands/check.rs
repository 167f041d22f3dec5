//! `bench check`: the pre-test envelope check (see `plant::envelope`).

use super::resolve_scene;
use crate::cli::args::CheckArgs;
use crate::cli::exit::{BadInput, EnvelopeExceeded};
use crate::plant::envelope::{EnvelopeReport, envelope_check};
use crate::records::{ConditionParams, Reference, condition, load_record, resolve_record};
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
                "  {:<18} {:>4}  needs flow where the load leaves none (force beyond the actuator's) (worst at t = {:.2} s)\n",
                l.name,
                if l.pass { "PASS" } else { "FAIL" },
                l.at_s
            ));
            continue;
        }
        s.push_str(&format!(
            "  {:<18} {:>4}  needs {:>8.1} {u} of {:.1} {u}{what}, margin {:+.1} % (worst at t = {:.2} s)\n",
            l.name,
            if l.pass { "PASS" } else { "FAIL" },
            n,
            lim,
            l.margin_pct,
            l.at_s
        ));
    }
    s.push_str(&format!(
        "  largest scale that passes: {:.3} (--scale fit uses {:.3} = × {FIT_SAFETY_FACTOR})",
        rep.max_scale,
        FIT_SAFETY_FACTOR * rep.max_scale
    ));
    s
}

/// The limit that binds first as the scale grows (smallest margin).
pub fn binding_limit(rep: &EnvelopeReport) -> Option<&str> {
    rep.limits
        .iter()
        .min_by(|a, b| a.margin_pct.total_cmp(&b.margin_pct))
        .map(|l| l.name.as_str())
}

/// Parse `--scale`: a number > 0 or `fit`.
pub fn parse_scale(s: &str) -> Result<Option<f64>, BadInput> {
    if s.eq_ignore_ascii_case("fit") {
        return Ok(None);
    }
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| BadInput(format!("--scale {s}: expected a number > 0 or `fit`")))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(BadInput(format!(
            "--scale {s}: must be a finite number > 0"
        )));
    }
    Ok(Some(v))
}

/// `bench check`.
pub fn command(a: CheckArgs) -> anyhow::Result<()> {
    let (p, _) = resolve_scene(&a.scene)?;
    let spec = resolve_record(&a.record, a.records.as_deref())?;
    let rec = load_record(&spec)?;
    let base = ConditionParams {
        start_s: a.start,
        duration_s: a.duration,
        highpass_hz: a.highpass_hz,
        pad_s: a.pad,
        ..Default::default()
    };
    let scale = match parse_scale(&a.scale)? {
        Some(s) => s,
        None => {
            let r1 = condition(&rec, p.control_rate_hz, &base)?;
            FIT_SAFETY_FACTOR * check_reference(&p, &r1).max_scale
        }
    };
    let r = condition(&rec, p.control_rate_hz, &ConditionParams { scale, ..base })?;
    let rep = check_reference(&p, &r);
    if a.json {
        println!("{}", serde_json::to_string(&rep)?);
    } else {
        println!("{}", format_report(&rec.name, &rep));
    }
    if rep.pass {
        Ok(())
    } else {
        Err(EnvelopeExceeded(format!(
            "{} × {scale:.3} exceeds the table's envelope",
            rec.name
        ))
        .into())
    }
}
