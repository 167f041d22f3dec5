//! `bench tf`: closed-loop transfer functions of controllers on the twin (paper Fig 5),
//! measured by the experiment layer (`lab::closed_loop_tf`), written with their Bode plot.

use super::figures::{fig5, png_beside};
use super::resolve_scene;
use super::run::fidelity;
use crate::cli::args::TfArgs;
use crate::lab::{ControllerChoice, TfOptions, closed_loop_tf, worst_deviation, write_tf};

/// `bench tf`.
pub fn command(a: TfArgs) -> anyhow::Result<()> {
    super::require_out_file("--out", &a.out, "tf.h5")?;
    let (p, _) = resolve_scene(&a.scene)?;
    let sig = crate::cli::signals::install();
    let fidelity = fidelity(a.plant);
    let opts = TfOptions {
        band_hz: super::identify::parse_band(&a.band_hz)?,
        rms_m_per_s2: a.rms,
        period_s: a.period,
        periods: a.periods,
        seed: a.seed,
        realizations: a.realizations,
    };
    opts.validate(p.control_rate_hz)?;
    let compensation =
        crate::lab::Compensation::parse(&a.compensation).map_err(crate::cli::exit::BadInput)?;
    // Every name resolved before the first measurement: `attc,bogus` is refused at once,
    // not after measuring ATTC.
    let choices = super::split_unique("--controller", &a.controller)?
        .iter()
        .map(|name| ControllerChoice::from_name(name, p.dt()))
        .collect::<Result<Vec<_>, _>>()?;
    let mut results = Vec::new();
    for choice in choices {
        crate::cli::signals::check(&sig, "between the controllers' measurements")?;
        results.push(closed_loop_tf(
            &p,
            fidelity,
            &choice,
            &opts,
            a.ident.as_deref(),
            compensation,
        )?);
    }
    crate::cli::signals::check(&sig, "during the measurement")?;
    write_tf(&a.out, &p, fidelity, a.seed, &results)?;
    let png = png_beside(&a.out, "");
    let series: Vec<_> = results
        .iter()
        .map(|r| {
            (
                r.controller.clone(),
                r.frequency_hz.clone(),
                r.acceleration.clone(),
                r.displacement.clone(),
                r.coherence_displacement.clone(),
            )
        })
        .collect();
    fig5(
        &png,
        &format!(
            "Closed-loop transfer functions — {} specimen, {} plant",
            p.specimen,
            fidelity.name()
        ),
        &series,
    )?;
    let mut summary = Vec::new();
    for r in &results {
        let (db, deg) = worst_deviation(r, 0.5, 50.0);
        // The largest standard error of the averaged FRF over 0.5–50 Hz, % of |H|.
        let spread = r
            .frequency_hz
            .iter()
            .zip(&r.acceleration_spread)
            .filter(|(f, _)| (0.5..=50.0).contains(*f))
            .map(|(_, s)| 100.0 * s)
            .fold(f64::NAN, f64::max);
        summary.push(serde_json::json!({
            "controller": r.controller,
            "worst_db_0p5_50hz": db,
            "worst_deg_0p5_50hz": deg,
            "realizations": r.realizations,
            "max_standard_error_pct_0p5_50hz": if spread.is_finite() { Some(spread) } else { None },
        }));
        if !a.json {
            let of = if r.realizations > 1 {
                format!(
                    " (mean of {} realisations; its standard error ≤ {spread:.1} % per line)",
                    r.realizations
                )
            } else {
                String::new()
            };
            println!(
                "{}: acceleration TF within ±{db:.2} dB and ±{deg:.1}° from 0.5 to 50 Hz{of}",
                r.controller.to_uppercase()
            );
        }
    }
    if a.json {
        println!(
            "{}",
            serde_json::json!({ "out": a.out.display().to_string(), "png": png.display().to_string(), "tf": summary })
        );
    } else {
        println!("wrote {} and {}", a.out.display(), png.display());
    }
    Ok(())
}
