//! `bench check`: the pre-test envelope check (see `lab::check_reference`).

use super::resolve_scene;
use crate::cli::args::CheckArgs;
use crate::cli::exit::{BadInput, EnvelopeExceeded};
use crate::lab::{check_reference, fit_reference, format_report};
use crate::records::{ConditionParams, load_record, resolve_record};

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
    let scale = parse_scale(&a.scale)?;
    let base = ConditionParams {
        scale: scale.unwrap_or(1.0),
        ..base
    };
    let (r, _) = fit_reference(&rec, &p, &base, scale.is_none())?;
    let rep = check_reference(&p, &r);
    if a.json {
        println!("{}", serde_json::to_string(&rep)?);
    } else {
        println!("{}", format_report(&rec.name, &rep));
        for n in crate::records::record_notes(&rec, &base) {
            println!("note: {n}");
        }
    }
    if rep.pass {
        Ok(())
    } else {
        Err(EnvelopeExceeded(format!(
            "{} × {:.3} exceeds the table's envelope",
            rec.name, rep.scale
        ))
        .into())
    }
}
