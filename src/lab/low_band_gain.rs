//! Plain ATTC's feed-forward where the fit's gain sits below the FRF over the band a
//! record moves the table most (`ident::LOW_BAND_HZ`, 0.5–10 Hz).
//!
//! The feed-forward is the fit's inverse, so a fit whose gain holds 1 % below the measured
//! FRF over that band drives the table 1 % too hard at every frequency a record has, and
//! the 0.3 Hz displacement loop does not see it (sensor table 640 of session 43: the fit
//! 0.9 % below, the table tracking 1.011–1.016 × the reference from 0.3 to 6 Hz, the run's
//! own u → a within 0.2 % of the FRF there). Where the fit sits below the FRF, the
//! feed-forward is scaled by the fit's own gain against it, 1 + bias (the median of
//! |Ĥ/H| − 1 over the coherent lines, `ident::gain_bias_in`), tapered back to 1 over the
//! octave above the band, zero phase, offline.
//!
//! Why below only: where the fit sits *above* the FRF, the run need not track low. The
//! valve's square-root flow under the specimen's load lowers the plant a run meets below
//! the identification's, toward such a fit. Measured with both signs scaled (40 s at fit,
//! seed 1): 14 of the 20 designs above the FRF went up, random table 628 (+1.6 %) by
//! 0.50 points, Loma Prieta CLS000 1story by 0.08; the 19 below it (9 of the 18 shared
//! cases, 10 of session 43's 24 fresh tables) moved by −0.222 to +0.004 points.

use super::trajectory::frf_along;
use super::{ControllerChoice, DesignInputs};
use crate::control::{AttcParams, AttcSettings, filter_offline};
use crate::ident::{LOW_BAND_HZ, acceleration_gain_bias};
use num_complex::Complex64;

/// Offline padding of the scaling, s (its taper is an octave wide at 10–20 Hz).
const PAD_S: f64 = 2.0;

/// The feed-forward's zero-phase gain at `f_hz` for a fit `bias` off the FRF: 1 + bias
/// up to the band's top, back to 1 an octave above it, linear in log-frequency between.
pub fn low_band_scale(f_hz: f64, bias: f64) -> f64 {
    let top = LOW_BAND_HZ.1;
    let g = 1.0 + bias;
    if f_hz <= top {
        g
    } else if f_hz >= 2.0 * top {
        1.0
    } else {
        g + (1.0 - g) * (f_hz / top).log2()
    }
}

/// The fit's gain bias over [`LOW_BAND_HZ`] against the FRF it inverts: the FRF along the
/// reference's trajectory where the design was made along it, the identification's own
/// otherwise.
pub fn design_low_band_bias(d: &DesignInputs) -> Option<f64> {
    let along = match (d.trajectory.as_ref(), d.off_centre.as_ref()) {
        (Some(t), Some(oc)) => Some(frf_along(&d.frf, oc, &t.moments)),
        _ => None,
    };
    let frf = along.as_ref().unwrap_or(&d.frf);
    acceleration_gain_bias(frf, &d.h_au)
}

/// The bias a plain ATTC design with `settings` on `d` is scaled by: any below 0, or
/// `None`. Compensated designs are left as they are (their
/// identification, with the compensation on, is another plant).
pub fn low_band_bias_to_scale(settings: &AttcSettings, d: &DesignInputs) -> Option<f64> {
    if !settings.scale_low_band || !d.compensation.is_none() {
        return None;
    }
    design_low_band_bias(d).filter(|b| *b < 0.0)
}

/// What the run's notes say where [`scale_low_band`] scales a design made by `c` on `d`.
pub fn low_band_note(c: &ControllerChoice, d: &DesignInputs) -> Option<String> {
    let ControllerChoice::Attc(s) = c else {
        return None;
    };
    let b = low_band_bias_to_scale(s, d)?;
    Some(format!(
        "feed-forward × {:.4} over {}–{} Hz (back to 1 at {} Hz): the fit's gain sits {:.2} % below the FRF there, and its inverse would drive the table that much too hard",
        1.0 + b,
        LOW_BAND_HZ.0,
        LOW_BAND_HZ.1,
        2.0 * LOW_BAND_HZ.1,
        -100.0 * b
    ))
}

/// Scale a plain ATTC design's feed-forward by [`low_band_bias_to_scale`]'s bias, 1 + bias
/// kept in `p.low_band_gain`.
pub fn scale_low_band(p: &mut AttcParams, d: &DesignInputs, fs_hz: f64) {
    let Some(bias) = low_band_bias_to_scale(&p.settings, d) else {
        return;
    };
    let pad = (PAD_S * fs_hz).round() as usize;
    p.u_ff = filter_offline(&p.u_ff, fs_hz, pad, |f| {
        Complex64::new(low_band_scale(f, bias), 0.0)
    });
    p.low_band_gain = Some(1.0 + bias);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: the scaling must be the fit's bias over the whole band a record moves the
    /// table, and nothing an octave above it, where the fit is judged by other gates.
    #[test]
    fn the_low_band_scale_is_the_bias_below_ten_hz_and_one_above_twenty() {
        let b = -0.012;
        for f in [0.0, 0.1, 0.5, 3.0, 10.0] {
            assert!((low_band_scale(f, b) - 0.988).abs() < 1e-12, "{f} Hz");
        }
        for f in [20.0, 35.0, 200.0] {
            assert_eq!(low_band_scale(f, b), 1.0, "{f} Hz");
        }
        let mid = low_band_scale(10.0 * 2f64.sqrt(), b);
        assert!((mid - 0.994).abs() < 1e-9, "{mid}");
    }
}
