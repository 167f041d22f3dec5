//! FRF estimation with the excitation r as instrument: H_yu = S_ry / S_ru.
//!
//! Alignment: sample k of u is the command computed at tick k and held over
//! [kT, (k+1)T); sample k of an output is the transducer reading at tick k (the state at
//! kT, before u[k] acts, seen through the sensor delay of the plant). H therefore is the
//! ZOH-discretised open loop from command to reading, including any sensor delay.

use crate::signal::{Window, cross_spectra};
use num_complex::Complex64;

/// Estimated FRFs on the band's lines.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frf {
    pub frequency_hz: Vec<f64>,
    /// Valve command (V) → actuator displacement (m).
    pub valve_to_displacement: Vec<Complex64>,
    /// Valve command (V) → table acceleration (m/s²).
    pub valve_to_acceleration: Vec<Complex64>,
    /// Ordinary coherence u → displacement.
    pub coherence_displacement: Vec<f64>,
    /// Ordinary coherence u → acceleration.
    pub coherence_acceleration: Vec<f64>,
}

/// Estimate from excitation `r`, command `u`, displacement `x`, acceleration `a`, using
/// segments of `period` samples after skipping `skip` leading samples (transient).
#[allow(clippy::too_many_arguments)]
pub fn estimate_frf(
    r: &[f64],
    u: &[f64],
    x: &[f64],
    a: &[f64],
    fs: f64,
    period: usize,
    skip: usize,
    band: (f64, f64),
) -> Frf {
    let s = skip.min(r.len());
    let (r, u, x, a) = (&r[s..], &u[s..], &x[s..], &a[s..]);
    let inst = cross_spectra(r, &[u, x, a], fs, period, 0, Window::Rectangular);
    let coh = cross_spectra(u, &[x, a], fs, period, 0, Window::Rectangular);
    let mut out = Frf::default();
    for k in 1..inst.frequency_hz.len() {
        let f = inst.frequency_hz[k];
        if f < band.0 || f > band.1 || inst.sxx[k] <= 0.0 {
            continue;
        }
        let sru = inst.sxy[0][k];
        if sru.norm() == 0.0 {
            continue;
        }
        out.frequency_hz.push(f);
        out.valve_to_displacement.push(inst.sxy[1][k] / sru);
        out.valve_to_acceleration.push(inst.sxy[2][k] / sru);
        let c = |j: usize| {
            let (sxy, sxx, syy) = (coh.sxy[j][k], coh.sxx[k], coh.syy[j][k]);
            if sxx > 0.0 && syy > 0.0 {
                (sxy.norm_sqr() / (sxx * syy)).min(1.0)
            } else {
                0.0
            }
        };
        out.coherence_displacement.push(c(0));
        out.coherence_acceleration.push(c(1));
    }
    out
}
