//! Stability of a designed displacement loop on the fitted model: gain and phase margins
//! of the loop transfer L(jω), and (for ATTC) the spectral radius of the whole discrete
//! closed loop — fitted plant, Kalman filter, filtered PD — so a design that the fit
//! itself says is unstable never reaches the twin.

use num_complex::Complex64;
use rayon::prelude::*;
use serde::Serialize;

/// Margins of one loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopMargins {
    /// Smallest 1/|L| at a phase crossover (−180°) where |L| < 1, dB; +∞ if none.
    pub gain_margin_db: f64,
    /// 180° + ∠L at the first gain crossover (|L| = 1), degrees; +∞ if none.
    pub phase_margin_deg: f64,
    /// Frequency of the first gain crossover, Hz.
    pub gain_crossover_hz: f64,
    /// Frequency of the phase crossover that sets the gain margin, Hz; NaN if none.
    pub phase_crossover_hz: f64,
    /// Largest |eigenvalue| of the discrete closed loop on the fitted model (< 1: stable);
    /// NaN where not computed.
    pub closed_loop_spectral_radius: f64,
}

/// The rms, through the transfer `t(f)` and the metrics' zero-phase 4th-order low-pass at
/// `lowpass_hz`, of a white noise of σ `sigma` per sample at the control rate 1/`dt_s`
/// (one-sided density 2σ²·dt), summed to Nyquist on a fine linear grid: an oil column's
/// peak is a few Hz wide. What a loop makes of its LVDT's noise (ATTC's and DFCS's
/// `lvdt_noise_acceleration`).
pub fn white_noise_rms(
    t: impl Fn(f64) -> Complex64,
    sigma: f64,
    dt_s: f64,
    lowpass_hz: f64,
) -> f64 {
    let nyquist = 0.5 / dt_s;
    let density = 2.0 * sigma * sigma * dt_s;
    let n = 20_000usize;
    let df = nyquist / n as f64;
    let var: f64 = (0..n)
        .map(|i| {
            let f = (i as f64 + 0.5) * df;
            let g = crate::signal::butterworth_lowpass_gain(f, lowpass_hz, 4).powi(2);
            t(f).norm_sqr() * g * g * density * df
        })
        .sum();
    var.sqrt()
}

/// Margins of `l(f)` scanned on a log grid from `f_lo` to `f_hi` Hz (`n` points). The
/// phase is unwrapped along the scan so crossings of −180° (mod 360°) are found.
pub fn loop_margins(
    l: impl Fn(f64) -> Complex64 + Sync,
    f_lo: f64,
    f_hi: f64,
    n: usize,
) -> LoopMargins {
    let n = n.max(3);
    let f: Vec<f64> = (0..n)
        .map(|i| f_lo * (f_hi / f_lo).powf(i as f64 / (n - 1) as f64))
        .collect();
    // Each frequency on its own: evaluated on every core, same numbers.
    let v: Vec<Complex64> = f.par_iter().map(|&x| l(x)).collect();
    // Unwrapped phase, degrees.
    let mut ph = Vec::with_capacity(n);
    let mut prev = v[0].arg();
    let mut acc = prev;
    for c in &v {
        let a = c.arg();
        let mut d = a - prev;
        while d > std::f64::consts::PI {
            d -= std::f64::consts::TAU;
        }
        while d < -std::f64::consts::PI {
            d += std::f64::consts::TAU;
        }
        acc += d;
        prev = a;
        ph.push(acc.to_degrees());
    }
    ph[0] = v[0].arg().to_degrees();
    let mut gm = f64::INFINITY;
    let mut pm = f64::INFINITY;
    let mut fc = f64::NAN;
    let mut f180 = f64::NAN;
    for i in 1..n {
        let (m0, m1) = (v[i - 1].norm(), v[i].norm());
        // Phase crossings of −180° + k·360°.
        let (p0, p1) = (ph[i - 1], ph[i]);
        let k0 = ((p0 + 180.0) / 360.0).floor();
        let k1 = ((p1 + 180.0) / 360.0).floor();
        if k0 != k1 {
            let target = -180.0 + 360.0 * k0.max(k1);
            let t = ((target - p0) / (p1 - p0)).clamp(0.0, 1.0);
            let m = m0 + t * (m1 - m0);
            // A crossing with |L| > 1 is a gain-reduction bound (a conditionally stable
            // loop's, or the near −180° of a double integrator at the lowest lines), not a
            // gain margin: stability itself is the closed loop's eigenvalues.
            if m > 0.0 && m < 1.0 && -20.0 * m.log10() < gm {
                gm = -20.0 * m.log10();
                f180 = f[i - 1] + t * (f[i] - f[i - 1]);
            }
        }
        if fc.is_nan() && (m0 - 1.0) * (m1 - 1.0) <= 0.0 && m0 != m1 {
            let t = ((1.0 - m0) / (m1 - m0)).clamp(0.0, 1.0);
            fc = f[i - 1] + t * (f[i] - f[i - 1]);
            let p = p0 + t * (p1 - p0);
            // Distance of the phase from the nearest −180° + k·360°.
            let r = (p + 180.0).rem_euclid(360.0);
            pm = r.min(360.0 - r);
        }
    }
    LoopMargins {
        gain_margin_db: gm,
        phase_margin_deg: pm,
        gain_crossover_hz: fc,
        phase_crossover_hz: f180,
        closed_loop_spectral_radius: f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An integrator with a pure delay, L = ω_c/s · e^{−sT}: phase margin 90° − ω_c·T,
    /// gain margin at the −180° crossing ω = π/(2T) equals 20·log10(π/(2 ω_c T)).
    #[test]
    fn margins_of_integrator_with_delay_are_analytic() {
        let wc = std::f64::consts::TAU * 2.0;
        let t = 0.01;
        let l = |f: f64| {
            let s = Complex64::new(0.0, std::f64::consts::TAU * f);
            wc / s * (-s * t).exp()
        };
        let m = loop_margins(l, 0.01, 200.0, 20_000);
        let pm = 90.0 - (wc * t).to_degrees();
        let gm = 20.0 * (std::f64::consts::PI / (2.0 * wc * t)).log10();
        assert!(
            (m.phase_margin_deg - pm).abs() < 0.05,
            "{} vs {pm}",
            m.phase_margin_deg
        );
        assert!(
            (m.gain_margin_db - gm).abs() < 0.05,
            "{} vs {gm}",
            m.gain_margin_db
        );
        assert!((m.gain_crossover_hz - 2.0).abs() < 1e-3);
        let f180 = 1.0 / (4.0 * t);
        assert!(
            (m.phase_crossover_hz - f180).abs() < 0.01,
            "{}",
            m.phase_crossover_hz
        );
    }
}
