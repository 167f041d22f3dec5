//! `bench tf`: closed-loop transfer functions of a controller on the twin (paper Fig 5),
//! from a band-limited white-noise reference acceleration (periodic random, flat over the
//! band): reference → measured table acceleration and reference table displacement →
//! measured actuator displacement, H1 with the reference as input, and coherence.

use super::figures::{fig5, png_beside};
use super::resolve_scene;
use super::run::{ControllerChoice, build_controller};
use crate::cli::args::{PlantArg, TfArgs};
use crate::cli::exit::BadInput;
use crate::ident::{ExcitationParams, periodic_random};
use crate::io::H5Writer;
use crate::lab::prepare;
use crate::plant::{Fidelity, Twin, TwinInit};
use crate::records::Reference;
use crate::scene::SceneParams;
use crate::signal::{Window, cross_spectra, irfft, next_fast_len, rfft};
use crate::sim::{RunInputs, run};
use num_complex::Complex64;

/// A measured closed-loop TF.
pub struct ClosedLoopTf {
    pub controller: String,
    pub frequency_hz: Vec<f64>,
    pub acceleration: Vec<Complex64>,
    pub displacement: Vec<Complex64>,
    pub coherence_acceleration: Vec<f64>,
    pub coherence_displacement: Vec<f64>,
}

/// The periodic random reference: `periods` periods, the first faded in.
pub fn white_reference(
    fs: f64,
    period: usize,
    periods: usize,
    band: (f64, f64),
    rms: f64,
    seed: u64,
) -> Reference {
    let mut a = periodic_random(&ExcitationParams {
        fs_hz: fs,
        period,
        periods,
        band_lo_hz: band.0,
        band_hi_hz: band.1,
        rms_v: rms,
        seed,
    });
    // Velocity and displacement of the periodic signal (exact per period).
    let one = &a[..period];
    let spec = rfft(one);
    let nb = spec.len();
    let mut v = vec![Complex64::new(0.0, 0.0); nb];
    let mut d = vec![Complex64::new(0.0, 0.0); nb];
    for k in 1..nb {
        let jw = Complex64::new(0.0, std::f64::consts::TAU * k as f64 * fs / period as f64);
        v[k] = spec[k] / jw;
        d[k] = spec[k] / (jw * jw);
    }
    let v1 = irfft(&v, period);
    let d1 = irfft(&d, period);
    let mut vel: Vec<f64> = (0..a.len()).map(|i| v1[i % period]).collect();
    let mut dis: Vec<f64> = (0..a.len()).map(|i| d1[i % period]).collect();
    // Fade the first period in (a ramp in displacement, consistently differentiated is not
    // needed: the first period is discarded by the estimator).
    for i in 0..period {
        let w = 0.5 * (1.0 - (std::f64::consts::PI * i as f64 / period as f64).cos());
        a[i] *= w;
        vel[i] *= w;
        dis[i] *= w;
    }
    Reference {
        name: "white".into(),
        source: "generated".into(),
        description: format!(
            "periodic random acceleration {}–{} Hz, {rms} m/s² rms",
            band.0, band.1
        ),
        fs_hz: fs,
        scale: 1.0,
        acceleration: a,
        velocity: vel,
        displacement: dis,
        pre_pad_s: 0.0,
    }
}

/// Measure the closed-loop TFs of `choice` on the twin.
#[allow(clippy::too_many_arguments)]
pub fn closed_loop_tf(
    p: &SceneParams,
    fidelity: Fidelity,
    choice: &ControllerChoice,
    seed: u64,
    band: (f64, f64),
    rms: f64,
    period_s: f64,
    periods: usize,
    ident: Option<&std::path::Path>,
) -> anyhow::Result<ClosedLoopTf> {
    let fs = p.control_rate_hz;
    let period = next_fast_len((period_s * fs).round() as usize);
    let periods = periods.max(3);
    let reference = white_reference(fs, period, periods, band, rms, seed.wrapping_add(77));
    let d = if choice.needs_identification() {
        Some(prepare(p, fidelity, seed, ident)?)
    } else {
        None
    };
    let ctrl = build_controller(choice, d.as_ref(), &reference)?;
    let twin = Twin::new(
        p,
        &TwinInit {
            fidelity,
            seed,
            fixed_leading: 0,
        },
    )?;
    let (data, _) = run(
        RunInputs {
            twin,
            controller: ctrl,
            fs_hz: fs,
            reference_acceleration: reference.acceleration.clone(),
            reference_velocity: reference.velocity.clone(),
            reference_displacement: reference.displacement.clone(),
            ticks: reference.len() as u64,
            profile: false,
            interlocks: None,
            interrupt: None,
        },
        |_, _, _| {},
    )?;
    let s = period;
    let n = period * (periods - 1);
    let sp = cross_spectra(
        &reference.acceleration[s..s + n - period],
        &[&data.table_acceleration[s..s + n - period]],
        fs,
        period,
        0,
        Window::Rectangular,
    );
    let sd = cross_spectra(
        &reference.displacement[s..s + n - period],
        &[&data.actuator_displacement[s..s + n - period]],
        fs,
        period,
        0,
        Window::Rectangular,
    );
    let (ha, ca, hd, cd) = (sp.h1(0), sp.coherence(0), sd.h1(0), sd.coherence(0));
    let mut out = ClosedLoopTf {
        controller: choice.name().to_string(),
        frequency_hz: Vec::new(),
        acceleration: Vec::new(),
        displacement: Vec::new(),
        coherence_acceleration: Vec::new(),
        coherence_displacement: Vec::new(),
    };
    for (k, &f) in sp.frequency_hz.iter().enumerate() {
        if f >= band.0 && f <= band.1 {
            out.frequency_hz.push(f);
            out.acceleration.push(ha[k]);
            out.displacement.push(hd[k]);
            out.coherence_acceleration.push(ca[k]);
            out.coherence_displacement.push(cd[k]);
        }
    }
    Ok(out)
}

/// Worst |dB| and |deg| of a TF from unity between lo and hi Hz.
pub fn worst_deviation(t: &ClosedLoopTf, lo: f64, hi: f64) -> (f64, f64) {
    let (mut db, mut deg) = (0.0f64, 0.0f64);
    for (f, h) in t.frequency_hz.iter().zip(&t.acceleration) {
        if *f >= lo && *f <= hi {
            db = db.max((20.0 * h.norm().log10()).abs());
            deg = deg.max(h.arg().to_degrees().abs());
        }
    }
    (db, deg)
}

/// `bench tf`.
pub fn command(a: TfArgs) -> anyhow::Result<()> {
    let (p, _) = resolve_scene(&a.scene)?;
    let sig = crate::cli::signals::install();
    let fidelity = match a.plant {
        PlantArg::Linear => Fidelity::Linear,
        PlantArg::Nonlinear => Fidelity::Nonlinear,
    };
    let band = super::identify::parse_band(&a.band_hz)?;
    if band.1 > 0.45 * p.control_rate_hz {
        return Err(BadInput(format!(
            "--band-hz {}: the upper edge must be below 0.45 × the control rate ({} Hz)",
            a.band_hz,
            0.45 * p.control_rate_hz
        ))
        .into());
    }
    if !(a.rms.is_finite() && a.rms > 0.0 && a.rms <= 100.0) {
        return Err(BadInput(format!("--rms {}: must be > 0 and ≤ 100 m/s²", a.rms)).into());
    }
    if !(a.period.is_finite() && (0.25..=120.0).contains(&a.period)) {
        return Err(BadInput(format!(
            "--period {} s: must be from 0.25 to 120 s",
            a.period
        ))
        .into());
    }
    if !(3..=200).contains(&a.periods) || a.period * a.periods as f64 > 1200.0 {
        return Err(BadInput(format!(
            "--periods {}: must be from 3 to 200 and --period × --periods ≤ 1200 s",
            a.periods
        ))
        .into());
    }
    let mut results = Vec::new();
    for name in super::split_list(&a.controller) {
        let name = name.as_str();
        let choice = ControllerChoice::from_name(name, p.dt())?;
        crate::cli::signals::check(&sig, "between the controllers' measurements")?;
        results.push(closed_loop_tf(
            &p,
            fidelity,
            &choice,
            a.seed,
            band,
            a.rms,
            a.period,
            a.periods,
            a.ident.as_deref(),
        )?);
    }
    crate::cli::signals::check(&sig, "during the measurement")?;
    let first = results
        .first()
        .ok_or_else(|| BadInput("--controller: none given".into()))?;
    let w = H5Writer::create(&a.out)?;
    w.attr_str("/", "command", "tf")?;
    w.attr_str("/", "scene", &p.scene)?;
    w.attr_str("/", "specimen", &p.specimen)?;
    w.attr_str("/", "plant", fidelity.name())?;
    w.attr_u64("/", "seed", a.seed)?;
    w.attr_f64("/", "control_rate_hz", p.control_rate_hz)?;
    w.attr_str("/", "shakebench_version", crate::VERSION)?;
    w.attr_str("/tf", "estimator", "H1 with the reference as input, rectangular window over whole periods, first and last period discarded")?;
    w.attr_str("/tf", "controller", &first.controller)?;
    w.vector("/tf/frequency_hz", &first.frequency_hz, "Hz")?;
    w.complex("/tf/acceleration", &first.acceleration, "1")?;
    w.complex("/tf/displacement", &first.displacement, "1")?;
    w.vector(
        "/tf/coherence_acceleration",
        &first.coherence_acceleration,
        "1",
    )?;
    w.vector(
        "/tf/coherence_displacement",
        &first.coherence_displacement,
        "1",
    )?;
    for r in &results[1..] {
        let g = format!("/tf/{}", r.controller);
        w.vector(&format!("{g}/frequency_hz"), &r.frequency_hz, "Hz")?;
        w.complex(&format!("{g}/acceleration"), &r.acceleration, "1")?;
        w.complex(&format!("{g}/displacement"), &r.displacement, "1")?;
    }
    w.commit()?;
    let png = png_beside(&a.out, "");
    let series: Vec<_> = results
        .iter()
        .map(|r| {
            (
                r.controller.clone(),
                r.frequency_hz.clone(),
                r.acceleration.clone(),
                r.displacement.clone(),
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
        summary.push(serde_json::json!({ "controller": r.controller, "worst_db_0p5_50hz": db, "worst_deg_0p5_50hz": deg }));
        if !a.json {
            println!(
                "{}: acceleration TF within ±{db:.2} dB and ±{deg:.1}° from 0.5 to 50 Hz",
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
