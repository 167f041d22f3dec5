//! The plant along a record's trajectory: the open loop identified with the piston held off
//! mid stroke as well, and a design's FRF weighed by where the record's strong motion
//! takes the table.
//!
//! Off mid stroke one chamber is short and the oil column stiffer (k_h = βA²(1/V₁ + 1/V₂)):
//! the table's coupled modes and its oil column move up. A record at `--scale fit` spends
//! its strong motion tens of millimetres from mid stroke, where a mid-stroke identification
//! never looked. Measured on the 1story (valve → acceleration, the piston held 30 mm off):
//! 0.90–0.93 × the mid-stroke FRF at 13–15 Hz, 1.05–1.12 × at 16–18 Hz; the run of Manjil
//! Abbar T at fit answers 0.80 × at 14–15 Hz, +16°, the same pattern. Identified at 0 and
//! ±d, the FRF at any x is taken quadratic in x,
//!
//!   H(x) = H₀ + c₁·(x/d) + c₂·(x/d)²,  c₁ = (H₊ − H₋)/2,  c₂ = (H₊ + H₋ − 2H₀)/2,
//!
//! (it predicts the FRF identified at 15 and 50 mm to 0.4 % and 5 % at 14–16 Hz), and an
//! ATTC design inverts its mean over the record's trajectory, line by line weighted by the
//! reference acceleration's power in the line's third octave (the least-squares linear
//! model of a table whose FRF changes along the record):
//! H̄(f) = H₀ + (c₁·E_w[x/d] + c₂·E_w[(x/d)²])·g(f), g a high-pass at
//! [`TRAJECTORY_WEIGHT_ABOVE_HZ`] (below it the off-centre FRFs differ from mid stroke's by
//! no more than one identification's scatter).
//!
//! Measured (session 38, plain ATTC at fit, against the mid-stroke design): on the 63
//! whole-record cases of 21 unseen PEER records lower on 59, mean −0.30 points, at worst
//! +0.006 (records whose strong motion sits far off mid stroke gain most: San Fernando L01DWN 1story
//! 14.61 → 10.95 %, Manjil Abbar L 12.68 → 11.30 %); above 8 % on 13 (16 before). On the 18
//! shared 40 s cases it is a wash: lower on 9, mean +0.006, at worst +0.07 (Loma Prieta
//! SLC360 1story 4.57 → 4.64 %): the refit moves the fits' 0–2 Hz error a little.
//!
//! The design inverts the mean; [`super::schedule_feedforward`] then takes out what the
//! position adds at each instant beyond it (session 39).

use super::LabResult;
use super::design_inputs::{DesignInputs, fit_models, identification_quality};
use super::protocol::{Identification, IdentifyOptions, identify};
use crate::ident::{Frf, RationalModel};
use crate::plant::Fidelity;
use crate::records::Reference;
use crate::scene::SceneParams;
use crate::signal::{butterworth_highpass_gain, irfft, rfft, rfft_freqs};
use num_complex::Complex64;

/// Where the off-centre identifications hold the piston, share of the measured stroke:
/// 30 mm of the shipped ±76 mm. Why: records at fit spend their strong motion within about
/// that of mid stroke (above 5 Hz, 21–41 mm rms on the shared records), where the quadratic
/// model interpolates (it predicts the FRF identified at 50 mm to 5 %); farther out the
/// emphasised drive (±5 % of the stroke rms) would come within a third of the end stops.
pub const OFF_CENTRE_STROKE_SHARE: f64 = 0.4;

/// Corner, Hz, above which the off-centre change is taken (see [`off_centre_share_at`]),
/// and above which the reference's power weighs the bands it leaves empty and the note's
/// figures: the FRF moves off mid stroke above it (the coupled modes, the oil column) and
/// hardly below (within 0.5 % at 1–5 Hz). Measured offline against other weights on 81
/// cases (the 18 shared 40 s, 63 unseen whole records; identified at ±30 mm): one weight
/// for every line, the power above 5 Hz: lower than the mid-stroke design on 67, mean
/// −0.22 points, at worst +0.09; by time alone: 77, −0.17, +0.01; by the unfiltered
/// power: 51, −0.18, +0.33; each third octave its own: 66, −0.23, +0.06.
pub const TRAJECTORY_WEIGHT_ABOVE_HZ: f64 = 5.0;

/// Below this rms relative change of the FRF over the fit band, a design keeps the
/// mid-stroke fits (a record that stays near mid stroke): refitting would change nothing
/// the fits resolve.
pub const TRAJECTORY_REFIT_ABOVE: f64 = 0.01;

/// The open-loop FRFs identified with the piston held ± `offset_m` from mid stroke (on
/// the mid-stroke FRF's lines).
#[derive(Clone, Debug, PartialEq)]
pub struct OffCentreFrf {
    /// How far off mid stroke, m.
    pub offset_m: f64,
    /// Valve → displacement and → acceleration at +offset and −offset.
    pub plus: Frf,
    pub minus: Frf,
}

/// Where a reference's motion takes the table, in units of the off-centre offset d, band
/// by band: E_w[x/d] and E_w[(x/d)²] with the weight w(t) the reference acceleration's
/// power in each band (the least-squares linear model of a slowly changing table weighs
/// each line by where the reference moves at that frequency), and the same above
/// [`TRAJECTORY_WEIGHT_ABOVE_HZ`] for the bands the reference leaves empty.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryMoments {
    /// Lower band edges, Hz, ascending (the first 0; each band reaches to the next edge,
    /// the last to infinity).
    pub band_lo_hz: Vec<f64>,
    /// E_w[x/d] per band.
    pub mean: Vec<f64>,
    /// E_w[(x/d)²] per band.
    pub mean_square: Vec<f64>,
    /// E_w[x/d], E_w[(x/d)²] of the motion above [`TRAJECTORY_WEIGHT_ABOVE_HZ`].
    pub strong: (f64, f64),
}

impl TrajectoryMoments {
    /// The same moments on every line.
    pub fn uniform(mean: f64, mean_square: f64) -> Self {
        Self {
            band_lo_hz: vec![0.0],
            mean: vec![mean],
            mean_square: vec![mean_square],
            strong: (mean, mean_square),
        }
    }

    /// (E_w[x/d], E_w[(x/d)²]) on a line at `f_hz`.
    pub fn at(&self, f_hz: f64) -> (f64, f64) {
        let k = self.band_lo_hz.partition_point(|lo| *lo <= f_hz).max(1) - 1;
        (self.mean[k], self.mean_square[k])
    }
}

/// Bands of [`TrajectoryMoments`]: below 1 Hz, then third octaves from 1 Hz past the fit
/// band's top.
fn band_edges() -> Vec<f64> {
    let mut e = vec![0.0, 1.0];
    while e[e.len() - 1] < super::FIT_BAND_HZ.1 {
        let next = e[e.len() - 1] * 2f64.powf(1.0 / 3.0);
        e.push(next);
    }
    e
}

/// A band's share of the reference acceleration's power below which its moments are the
/// strong motion's: the lines there carry nothing the design must follow.
const EMPTY_BAND_SHARE: f64 = 1e-4;

/// Identify at ± `off_centre_share` of the stroke (the protocol's
/// [`OFF_CENTRE_STROKE_SHARE`]) with `id`'s options as made (its level, emphasis,
/// centring loop and realisations).
pub fn identify_off_centre(
    p: &SceneParams,
    fidelity: Fidelity,
    id: &Identification,
) -> LabResult<OffCentreFrf> {
    let d = id.options.off_centre_share * p.measured_stroke_m();
    let at = |x: f64| -> LabResult<Frf> {
        let o = IdentifyOptions {
            offset_m: x,
            ..id.options.clone()
        };
        // The fits weigh the lines by the mid-stroke FRF's errors: these keep none.
        Ok(Frf {
            error_displacement: Vec::new(),
            error_acceleration: Vec::new(),
            ..identify(p, fidelity, &o)?.frf
        })
    };
    Ok(OffCentreFrf {
        offset_m: d,
        plus: at(d)?,
        minus: at(-d)?,
    })
}

/// [`TrajectoryMoments`] of a reference (displacement, m; acceleration, m/s², at `fs`).
pub fn trajectory_moments(
    displacement: &[f64],
    acceleration: &[f64],
    fs: f64,
    offset_m: f64,
) -> Option<TrajectoryMoments> {
    let n = displacement.len().min(acceleration.len());
    if n < 4 || offset_m.is_nan() || offset_m <= 0.0 || fs.is_nan() || fs <= 0.0 {
        return None;
    }
    let (x, spec) = (&displacement[..n], rfft(&acceleration[..n]));
    let freqs = rfft_freqs(n, fs);
    // (Σw, E_w[x/d], E_w[(x/d)²]) of the acceleration through `gain`.
    let weighed = |gain: &dyn Fn(f64) -> f64| -> (f64, f64, f64) {
        let filtered: Vec<Complex64> = spec.iter().zip(&freqs).map(|(s, &f)| s * gain(f)).collect();
        let a = irfft(&filtered, n);
        let (mut w, mut m1, mut m2) = (0.0, 0.0, 0.0);
        for (a, x) in a.iter().zip(x) {
            let (wi, xi) = (a * a, x / offset_m);
            w += wi;
            m1 += wi * xi;
            m2 += wi * xi * xi;
        }
        if w > 0.0 {
            (w, m1 / w, m2 / w)
        } else {
            (0.0, 0.0, 0.0)
        }
    };
    let (w_strong, s1, s2) =
        weighed(&|f| butterworth_highpass_gain(f, TRAJECTORY_WEIGHT_ABOVE_HZ, 4).powi(2));
    let total: f64 = acceleration[..n].iter().map(|a| a * a).sum();
    if !(w_strong > 0.0 && s1.is_finite() && s2.is_finite() && total > 0.0) {
        return None;
    }
    let lo = band_edges();
    let (mut mean, mut mean_square) = (Vec::new(), Vec::new());
    for (k, &a) in lo.iter().enumerate() {
        let b = lo.get(k + 1).copied().unwrap_or(f64::INFINITY);
        let (w, m1, m2) = weighed(&|f| if (a..b).contains(&f) { 1.0 } else { 0.0 });
        let empty = !(w > EMPTY_BAND_SHARE * total && m1.is_finite() && m2.is_finite());
        mean.push(if empty { s1 } else { m1 });
        mean_square.push(if empty { s2 } else { m2 });
    }
    Some(TrajectoryMoments {
        band_lo_hz: lo,
        mean,
        mean_square,
        strong: (s1, s2),
    })
}

/// How much of the off-centre change a line takes: none well below
/// [`TRAJECTORY_WEIGHT_ABOVE_HZ`], all above it (|H|² of a fourth-order Butterworth
/// high-pass). Below it the valve's flow alone sets the FRF wherever the piston is, and the
/// off-centre FRFs differ from mid stroke's by 0.1–0.4 %, as much as one identification's
/// scatter; taken as a change, that moved the records' 0–2 Hz error (Loma Prieta CLS090
/// 1story 40 s: 0.74 → 1.00 % of σ(r)) more than the coupled modes gained.
pub(super) fn off_centre_share_at(f_hz: f64) -> f64 {
    butterworth_highpass_gain(f_hz, TRAJECTORY_WEIGHT_ABOVE_HZ, 4).powi(2)
}

/// H₀ + (c₁·m₁ + c₂·m₂)·g(f) on each line, g its [`off_centre_share_at`] (see the module's
/// docs).
fn along(
    f_hz: &[f64],
    h0: &[Complex64],
    plus: &[Complex64],
    minus: &[Complex64],
    m: &TrajectoryMoments,
) -> Vec<Complex64> {
    h0.iter()
        .zip(plus.iter().zip(minus))
        .zip(f_hz)
        .map(|((&h, (&hp, &hm)), &f)| {
            let (m1, m2) = m.at(f);
            let c1 = 0.5 * (hp - hm);
            let c2 = 0.5 * (hp + hm) - h;
            h + (c1 * m1 + c2 * m2) * off_centre_share_at(f)
        })
        .collect()
}

/// The FRF along a trajectory with `m`'s moments: both channels from the quadratic model;
/// the mid-stroke coherences and line errors (the fits' weights) kept.
pub fn frf_along(h0: &Frf, oc: &OffCentreFrf, m: &TrajectoryMoments) -> Frf {
    Frf {
        valve_to_displacement: along(
            &h0.frequency_hz,
            &h0.valve_to_displacement,
            &oc.plus.valve_to_displacement,
            &oc.minus.valve_to_displacement,
            m,
        ),
        valve_to_acceleration: along(
            &h0.frequency_hz,
            &h0.valve_to_acceleration,
            &oc.plus.valve_to_acceleration,
            &oc.minus.valve_to_acceleration,
            m,
        ),
        ..h0.clone()
    }
}

/// Rms over the fit band's lines of the relative change from `h0` to `h`, both channels
/// (an rms, not a largest: near an antiresonance a tiny change is a large relative one).
fn rms_change(h0: &Frf, h: &Frf) -> f64 {
    let band = super::FIT_BAND_HZ;
    let (mut ss, mut n) = (0.0, 0usize);
    for (k, f) in h0.frequency_hz.iter().enumerate() {
        if !(band.0..=band.1).contains(f) {
            continue;
        }
        for (a, b) in [
            (h0.valve_to_acceleration[k], h.valve_to_acceleration[k]),
            (h0.valve_to_displacement[k], h.valve_to_displacement[k]),
        ] {
            let r = (b - a).norm() / a.norm();
            if r.is_finite() {
                ss += r * r;
                n += 1;
            }
        }
    }
    if n == 0 { 0.0 } else { (ss / n as f64).sqrt() }
}

/// Fit `d`'s design models to its FRF along `reference`'s trajectory, where `d` holds
/// off-centre identifications, its design is plain (no compensation) and the trajectory
/// moves the FRF by more than [`TRAJECTORY_REFIT_ABOVE`]; a note says what was done. The
/// mid-stroke fits stay where the trajectory's fits fail their gates (with a note), so
/// a design never stands on worse fits than the identification's own.
pub fn design_along(d: &mut DesignInputs, reference: &Reference) {
    let Some(oc) = d.off_centre.as_ref().filter(|_| d.compensation.is_none()) else {
        return;
    };
    let Some(m) = trajectory_moments(
        &reference.displacement,
        &reference.acceleration,
        reference.fs_hz,
        oc.offset_m,
    ) else {
        return;
    };
    if d.trajectory.as_ref().is_some_and(|t| t.moments == m) {
        return;
    }
    let frf = frf_along(&d.frf, oc, &m);
    let change = rms_change(&d.frf, &frf);
    // Inputs designed along another trajectory go back to the mid-stroke fits first.
    if let Some(t) = d.trajectory.take() {
        (d.h_au, d.h_xu) = t.mid_fits;
        d.notes
            .retain(|n| !n.starts_with(NOTE_ALONG) && !n.starts_with(NOTE_MID));
    }
    if change <= TRAJECTORY_REFIT_ABOVE {
        return;
    }
    let where_ = format!(
        "the reference's motion above {TRAJECTORY_WEIGHT_ABOVE_HZ} Hz sits at {:+.1} mm, {:.1} mm rms from mid stroke",
        1e3 * oc.offset_m * m.strong.0,
        1e3 * oc.offset_m * m.strong.1.max(0.0).sqrt()
    );
    let refit = fit_models(&frf, d.resolution_hz).map(|(a, x)| {
        let q = identification_quality(&frf, &a, &x, d.resolution_hz);
        (a, x, q)
    });
    match refit {
        Ok((a, x, q)) if q.pass() => {
            d.notes.push(format!(
                "{NOTE_ALONG} ({where_}; the FRF moves by {:.1} % rms from mid stroke's over the fit band): the table identified at 0 and ±{:.1} mm",
                100.0 * change,
                1e3 * oc.offset_m
            ));
            let mid_fits = (
                std::mem::replace(&mut d.h_au, a),
                std::mem::replace(&mut d.h_xu, x),
            );
            d.trajectory = Some(TrajectoryDesign {
                moments: m,
                change,
                mid_fits,
            });
        }
        Ok((_, _, q)) => {
            let failing: Vec<String> = q
                .failures()
                .map(|g| format!("{} {:.3}, limit {}", g.name, g.value, g.limit))
                .collect();
            d.notes.push(format!(
                "{NOTE_MID} ({where_}) fits outside its gates ({})",
                failing.join("; ")
            ));
        }
        Err(e) => d
            .notes
            .push(format!("{NOTE_MID} ({where_}) did not fit ({e})")),
    }
}

/// How [`design_along`]'s notes begin.
const NOTE_ALONG: &str = "designed from the FRF along this reference's trajectory";
const NOTE_MID: &str =
    "designed from the mid-stroke fits: the FRF along this reference's trajectory";

/// What [`design_along`] made of a design's inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryDesign {
    pub moments: TrajectoryMoments,
    /// Rms relative change of the FRF from mid stroke's over the fit band.
    pub change: f64,
    /// The identification's own (mid-stroke) fits, u → a and u → x, which the design's
    /// replaced: inputs designed along one trajectory and then another start from them.
    pub mid_fits: (RationalModel, RationalModel),
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frf(h: impl Fn(f64) -> Complex64) -> Frf {
        let f: Vec<f64> = (1..50).map(|k| k as f64).collect();
        Frf {
            valve_to_displacement: f.iter().map(|&x| h(x) / (x * x)).collect(),
            valve_to_acceleration: f.iter().map(|&x| h(x)).collect(),
            coherence_displacement: vec![1.0; f.len()],
            coherence_acceleration: vec![1.0; f.len()],
            error_displacement: Vec::new(),
            error_acceleration: Vec::new(),
            frequency_hz: f,
        }
    }

    /// Why: the quadratic model must give back a table whose FRF is quadratic in x exactly
    /// (in the share of the change each line takes), at any mean and mean square of the
    /// trajectory.
    #[test]
    fn the_frf_along_a_trajectory_is_exact_for_a_quadratic_table() {
        let (a, b, c) = (
            Complex64::new(1.0, 0.5),
            Complex64::new(0.2, -0.1),
            Complex64::new(-0.3, 0.05),
        );
        let at = |x: f64| frf(move |f| (a + b * x + c * x * x) * f);
        let oc = OffCentreFrf {
            offset_m: 0.03,
            plus: at(1.0),
            minus: at(-1.0),
        };
        let m = TrajectoryMoments::uniform(-0.4, 1.3);
        let got = frf_along(&at(0.0), &oc, &m);
        let want = frf(move |f| (a + (b * -0.4 + c * 1.3) * off_centre_share_at(f)) * f);
        for (g, w) in got
            .valve_to_acceleration
            .iter()
            .zip(&want.valve_to_acceleration)
        {
            assert!((g - w).norm() < 1e-12 * w.norm(), "{g} vs {w}");
        }
        for (g, w) in got
            .valve_to_displacement
            .iter()
            .zip(&want.valve_to_displacement)
        {
            assert!((g - w).norm() < 1e-12 * w.norm(), "{g} vs {w}");
        }
    }

    /// Why: each band weighs the trajectory by the reference's power in it, so a fast
    /// shake at x₀ must give E[x/d] = x₀/d, E[(x/d)²] = (x₀/d)² in its band and above the
    /// corner, and a slow sway of ±X (weight ∝ sin², x ∝ sin) its own moments (about
    /// (3/4)(X/d)²) in its band, whatever the other does.
    #[test]
    fn each_band_weighs_the_trajectory_by_its_own_motion() {
        let fs = 1000.0;
        let n = 20_000;
        let d = 0.03;
        let tau = std::f64::consts::TAU;
        // 1 s of a 22.5 Hz shake (mid third octave) at x = +15 mm, the rest a 0.5 Hz sway of ±40 mm.
        let (mut x, mut a) = (vec![0.0; n], vec![0.0; n]);
        for k in 0..n {
            let t = k as f64 / fs;
            if (8000..9000).contains(&k) {
                x[k] = 0.015;
                a[k] = 5.0 * (tau * 22.5 * t).sin();
            } else {
                x[k] = 0.04 * (tau * 0.5 * t).sin();
                a[k] = -0.04 * (tau * 0.5).powi(2) * (tau * 0.5 * t).sin();
            }
        }
        let m = trajectory_moments(&x, &a, fs, d).expect("moments");
        for (what, (m1, m2)) in [("22.5 Hz band", m.at(22.5)), ("above 5 Hz", m.strong)] {
            assert!((m1 - 0.5).abs() < 0.03, "{what}: mean {m1}");
            assert!((m2 - 0.25).abs() < 0.03, "{what}: mean square {m2}");
        }
        // The sway's own weighted moments, summed where it runs (it is its own band-pass).
        let sway = |p: i32| -> f64 {
            let k = (0..n).filter(|k| !(8000..9000).contains(k));
            let w: f64 = k.clone().map(|k| a[k] * a[k]).sum();
            k.map(|k| a[k] * a[k] * (x[k] / d).powi(p)).sum::<f64>() / w
        };
        let (m1, m2) = m.at(0.5);
        assert!(
            (m1 - sway(1)).abs() < 0.02,
            "sway band: mean {m1}, want {}",
            sway(1)
        );
        assert!(
            (m2 - sway(2)).abs() < 0.03 * sway(2),
            "sway band: mean square {m2}, want {}",
            sway(2)
        );
        assert!(
            (sway(2) - 0.75 * (0.04f64 / d).powi(2)).abs() < 0.1,
            "the sway's E[(x/d)²]"
        );
    }
}
