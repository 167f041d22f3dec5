//! Closed-loop transfer functions of a controller on the twin (paper Fig 5), from a
//! band-limited white-noise reference acceleration (periodic random, flat over the band):
//! reference → measured table acceleration and reference table displacement → measured
//! actuator displacement, H1 with the reference as input, and coherence.

use super::controller::{ControllerChoice, build_controller};
use super::design_inputs::{DesignInputs, prepare_compensated};
use super::{LabError, LabResult};
use crate::control::Compensation;
use crate::ident::{ExcitationParams, periodic_random};
use crate::io::H5Writer;
use crate::plant::{Fidelity, Twin, TwinInit};
use crate::records::Reference;
use crate::scene::SceneParams;
use crate::signal::{Window, cross_spectra, irfft, next_fast_len, rfft};
use crate::sim::{RunInputs, run};
use num_complex::Complex64;
use std::path::Path;

/// A measured closed-loop TF.
pub struct ClosedLoopTf {
    pub controller: String,
    pub frequency_hz: Vec<f64>,
    pub acceleration: Vec<Complex64>,
    pub displacement: Vec<Complex64>,
    pub coherence_acceleration: Vec<f64>,
    pub coherence_displacement: Vec<f64>,
    /// Realisations averaged into `acceleration` and `displacement`.
    pub realizations: usize,
    /// With more than one: per line, the standard error of the mean acceleration FRF
    /// relative to its magnitude, σ(H_r)/(√M·|H|) (the distortion and noise left in the
    /// average); empty with one.
    pub acceleration_spread: Vec<f64>,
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
        ..ExcitationParams::default()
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

/// How a closed-loop TF is measured.
#[derive(Clone, Debug, PartialEq)]
pub struct TfOptions {
    /// Band of the white reference acceleration, Hz.
    pub band_hz: (f64, f64),
    /// Its RMS, m/s².
    pub rms_m_per_s2: f64,
    /// Period of the periodic random reference, s (rounded to an FFT-friendly length).
    pub period_s: f64,
    /// Periods run (the first and last are discarded), ≥ 3.
    pub periods: usize,
    /// Sensor-noise seed (the reference's seed is derived from it).
    pub seed: u64,
    /// Random-phase realisations of the reference, each run on its own and their FRFs
    /// averaged (the best linear approximation of the robust method, Pintelon & Schoukens):
    /// at one realisation a line also carries the nonlinear distortion that realisation
    /// puts there, which is periodic and so coherent with the reference — the coherence
    /// cannot show it; averaging M realisations shrinks it as 1/√M. Realisation r uses
    /// the reference seed and noise seed of the first plus r.
    pub realizations: usize,
}

impl Default for TfOptions {
    fn default() -> Self {
        Self {
            band_hz: (0.3, 80.0),
            rms_m_per_s2: 1.0,
            period_s: 4.0,
            periods: 6,
            seed: 1,
            realizations: 1,
        }
    }
}

impl TfOptions {
    /// Check every option against its range at control rate `fs` (names the option).
    pub fn validate(&self, fs: f64) -> LabResult<()> {
        let bad = |m: String| Err(LabError::InvalidInput(m));
        let (lo, hi) = self.band_hz;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
            return bad(format!("--band-hz {lo}:{hi}: expected 0 ≤ LO < HI"));
        }
        if hi > 0.45 * fs {
            return bad(format!(
                "--band-hz {lo}:{hi}: the upper edge must be below 0.45 × the control rate ({} Hz)",
                0.45 * fs
            ));
        }
        let rms = self.rms_m_per_s2;
        if !(rms.is_finite() && rms > 0.0 && rms <= 100.0) {
            return bad(format!("--rms {rms}: must be > 0 and ≤ 100 m/s²"));
        }
        if !(self.period_s.is_finite() && (0.25..=120.0).contains(&self.period_s)) {
            return bad(format!(
                "--period {} s: must be from 0.25 to 120 s",
                self.period_s
            ));
        }
        if !(3..=200).contains(&self.periods) || self.period_s * self.periods as f64 > 1200.0 {
            return bad(format!(
                "--periods {}: must be from 3 to 200 and --period × --periods ≤ 1200 s",
                self.periods
            ));
        }
        if !(1..=64).contains(&self.realizations)
            || self.period_s * (self.periods * self.realizations) as f64 > 7200.0
        {
            return bad(format!(
                "--realizations {}: must be from 1 to 64 and --period × --periods × --realizations ≤ 7200 s",
                self.realizations
            ));
        }
        Ok(())
    }
}

/// Measure the closed-loop TFs of `choice` on the twin (identifying it first, or reading
/// `ident`, when the controller needs a design).
///
/// ```no_run
/// use shakebench::lab::{ControllerChoice, TfOptions, closed_loop_tf, worst_deviation};
/// use shakebench::plant::Fidelity;
/// let (p, _) = shakebench::scene::load_scene("jhu", "bare", &[])?;
/// let attc = ControllerChoice::from_name("attc", p.dt())?;
/// let tf = closed_loop_tf(&p, Fidelity::Nonlinear, &attc, &TfOptions::default(), None,
///     shakebench::lab::Compensation::NONE)?;
/// let (db, deg) = worst_deviation(&tf, 0.5, 50.0);
/// println!("within ±{db:.2} dB, ±{deg:.1}°");
/// # Ok::<(), shakebench::lab::LabError>(())
/// ```
pub fn closed_loop_tf(
    p: &SceneParams,
    fidelity: Fidelity,
    choice: &ControllerChoice,
    o: &TfOptions,
    ident: Option<&std::path::Path>,
    compensation: Compensation,
) -> LabResult<ClosedLoopTf> {
    o.validate(p.control_rate_hz)?;
    let d = if choice.needs_identification() {
        Some(prepare_compensated(
            p,
            fidelity,
            o.seed,
            ident,
            compensation,
        )?)
    } else {
        None
    };
    closed_loop_tf_designed(p, fidelity, choice, o, d.as_ref())
}

/// As [`closed_loop_tf`], with the design inputs at hand (`None` for a controller that
/// needs none): what drive-file iteration measures its system FRF with.
pub fn closed_loop_tf_designed(
    p: &SceneParams,
    fidelity: Fidelity,
    choice: &ControllerChoice,
    o: &TfOptions,
    d: Option<&DesignInputs>,
) -> LabResult<ClosedLoopTf> {
    o.validate(p.control_rate_hz)?;
    use rayon::prelude::*;
    let runs: Vec<LabResult<ClosedLoopTf>> = (0..o.realizations as u64)
        .into_par_iter()
        .map(|r| one_realization(p, fidelity, choice, o, d, o.seed.wrapping_add(r)))
        .collect();
    let mut runs = runs.into_iter().collect::<LabResult<Vec<_>>>()?;
    if runs.len() == 1 {
        return Ok(runs.remove(0));
    }
    // The mean FRF (the best linear approximation); coherence: the realisations' mean.
    let m = runs.len() as f64;
    let n = runs[0].frequency_hz.len();
    let mean_c = |f: &dyn Fn(&ClosedLoopTf) -> Complex64| -> Complex64 {
        runs.iter().map(f).sum::<Complex64>() / m
    };
    let mean_r = |f: &dyn Fn(&ClosedLoopTf) -> f64| -> f64 { runs.iter().map(f).sum::<f64>() / m };
    let acceleration: Vec<Complex64> = (0..n).map(|k| mean_c(&|r| r.acceleration[k])).collect();
    let displacement: Vec<Complex64> = (0..n).map(|k| mean_c(&|r| r.displacement[k])).collect();
    let acceleration_spread = (0..n)
        .map(|k| {
            let ss: f64 = runs
                .iter()
                .map(|r| (r.acceleration[k] - acceleration[k]).norm_sqr())
                .sum();
            (ss / (m - 1.0)).sqrt() / (m.sqrt() * acceleration[k].norm().max(1e-300))
        })
        .collect();
    Ok(ClosedLoopTf {
        controller: runs[0].controller.clone(),
        frequency_hz: runs[0].frequency_hz.clone(),
        coherence_acceleration: (0..n)
            .map(|k| mean_r(&|r| r.coherence_acceleration[k]))
            .collect(),
        coherence_displacement: (0..n)
            .map(|k| mean_r(&|r| r.coherence_displacement[k]))
            .collect(),
        acceleration,
        displacement,
        realizations: runs.len(),
        acceleration_spread,
    })
}

/// One realisation of the reference (phases and sensor noise from `seed`), run and
/// estimated.
fn one_realization(
    p: &SceneParams,
    fidelity: Fidelity,
    choice: &ControllerChoice,
    o: &TfOptions,
    d: Option<&DesignInputs>,
    seed: u64,
) -> LabResult<ClosedLoopTf> {
    let (band, rms, period_s, periods) = (o.band_hz, o.rms_m_per_s2, o.period_s, o.periods);
    let fs = p.control_rate_hz;
    let period = next_fast_len((period_s * fs).round() as usize);
    let periods = periods.max(3);
    let reference = white_reference(fs, period, periods, band, rms, seed.wrapping_add(77));
    let ctrl = build_controller(choice, d, &reference)?;
    let mut twin = Twin::new(
        p,
        &TwinInit {
            fidelity,
            seed,
            fixed_leading: 0,
        },
    )?;
    twin.draw_noise_ahead();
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
        realizations: 1,
        acceleration_spread: Vec::new(),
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

/// Write measured TFs (the first controller under `/tf`, the others under
/// `/tf/NAME`) to `path`.
pub fn write_tf(
    path: &Path,
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    results: &[ClosedLoopTf],
) -> LabResult<()> {
    let Some(first) = results.first() else {
        return Err(LabError::InvalidInput("--controller: none given".into()));
    };
    let w = H5Writer::create(path)?;
    w.attr_str("/", "command", "tf")?;
    w.attr_str("/", "scene", &p.scene)?;
    w.attr_str("/", "specimen", &p.specimen)?;
    w.attr_str("/", "plant", fidelity.name())?;
    w.attr_u64("/", "seed", seed)?;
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
    w.attr_u64("/tf", "realizations", first.realizations as u64)?;
    if !first.acceleration_spread.is_empty() {
        w.vector("/tf/acceleration_spread", &first.acceleration_spread, "1")?;
    }
    for r in &results[1..] {
        let g = format!("/tf/{}", r.controller);
        w.vector(&format!("{g}/frequency_hz"), &r.frequency_hz, "Hz")?;
        w.complex(&format!("{g}/acceleration"), &r.acceleration, "1")?;
        w.complex(&format!("{g}/displacement"), &r.displacement, "1")?;
    }
    w.commit()?;
    Ok(())
}
