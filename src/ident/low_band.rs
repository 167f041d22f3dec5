//! The fit's gain where a record moves the table most. A joint fit weighs each line of
//! its log-spaced grid by its coherence, so the 0.5–10 Hz lines, where an earthquake
//! record puts most of its acceleration, count for 1.3 of the grid's 2.5 decades; where
//! one realisation's FRF holds a distortion the structure cannot follow, the least-squares
//! fit can leave its gain a few per cent off the measured FRF across that whole low band,
//! and ATTC's feed-forward, the fit's inverse, then drives the table that much too hard or
//! too soft at every frequency a record has. The protocol reads that gain here and takes
//! such a fit for one that misses (`lab::adapted_ident`).

use super::fit::model_at;
use super::frf::Frf;
use super::model::RationalModel;
use crate::signal::median;
use num_complex::Complex64;

/// Where a record moves the table most, Hz: the band whose gain the fit must hold.
pub const LOW_BAND_HZ: (f64, f64) = (0.5, 10.0);

/// A fit whose median |model/H| over [`LOW_BAND_HZ`] is further than this from 1 misses.
/// Of 1253 identifications made in the project's checks (shared, random, sensor and
/// past-range tables; plain and compensated), 57 were beyond 1 % and 7 beyond 2 %; the
/// shipped table's are within 0.5 %. At 1 % a fit's gain is one error among others (a
/// refit with the low band weighed more moved three shared 1story designs by −0.05 to
/// +0.01 points of J2); past 2 % it is the error: a 12-bit table's one-realisation
/// flow,friction fit 3.1 % off, its table tracking 3.4 % high.
pub const LOW_BAND_BIAS: f64 = 0.02;

/// The median of |model/H| − 1 over the lines of the FRF `h` in `band` whose coherence
/// `coh` exceeds 0.9: a gain the fit holds off the measured FRF there as a whole, not line
/// by line (`None` without such lines).
pub fn gain_bias_in(
    f_hz: &[f64],
    h: &[Complex64],
    coh: &[f64],
    m: &RationalModel,
    band: (f64, f64),
) -> Option<f64> {
    let r: Vec<f64> = f_hz
        .iter()
        .zip(h.iter().zip(coh))
        .filter(|&(&f, (hk, &ck))| f >= band.0 && f <= band.1 && ck > 0.9 && hk.norm() > 0.0)
        .map(|(&f, (hk, _))| model_at(m, f).norm() / hk.norm())
        .filter(|v| v.is_finite())
        .collect();
    (!r.is_empty()).then(|| median(&r) - 1.0)
}

/// [`gain_bias_in`] of a u → a fit `m` against `frf`'s valve → acceleration channel over
/// [`LOW_BAND_HZ`]: what the protocol's averaging rule and plain ATTC's feed-forward
/// scale both read.
pub fn acceleration_gain_bias(frf: &Frf, m: &RationalModel) -> Option<f64> {
    gain_bias_in(
        &frf.frequency_hz,
        &frf.valve_to_acceleration,
        &frf.coherence_acceleration,
        m,
        LOW_BAND_HZ,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::model::poly_from_roots;

    /// Why: the gain a fit holds off the FRF over the low band is what the feed-forward
    /// gets wrong at every frequency a record has; a model 3 % high must read +0.03, and a
    /// line the coherence does not trust must not move it.
    #[test]
    fn a_gain_off_the_frf_is_read_as_its_bias() {
        // u → a of a table: valve pole at 30 Hz, oil column at 28 Hz (ζ 0.06), 5 ms delay,
        // on 0.0625 Hz lines to 100 Hz.
        let tau = std::f64::consts::TAU;
        let w = tau * 28.0;
        let poles = [
            Complex64::new(-tau * 30.0, 0.0),
            Complex64::new(-0.06 * w, w),
            Complex64::new(-0.06 * w, -w),
        ];
        let model = RationalModel {
            num: vec![4.0e6],
            den: poly_from_roots(&poles, 1.0),
            integrators: -1,
            delay_s: 0.005,
            fit_error: 0.0,
        };
        let f: Vec<f64> = (1..1600).map(|i| i as f64 * 0.0625).collect();
        let mut h: Vec<Complex64> = f.iter().map(|&v| model_at(&model, v)).collect();
        let mut coh = vec![0.99; f.len()];
        // Three lines in five of the low band wild and incoherent (more than the median
        // could stand).
        for k in (8..160).filter(|k| k % 5 < 3) {
            h[k] *= 3.0;
            coh[k] = 0.5;
        }
        let mut high = model.clone();
        high.num.iter_mut().for_each(|a| *a *= 1.03);
        let b = gain_bias_in(&f, &h, &coh, &high, LOW_BAND_HZ).expect("lines");
        assert!((b - 0.03).abs() < 1e-9, "bias {b}");
        let b0 = gain_bias_in(&f, &h, &coh, &model, LOW_BAND_HZ).expect("lines");
        assert!(b0.abs() < 1e-9, "exact model's bias {b0}");
    }
}
