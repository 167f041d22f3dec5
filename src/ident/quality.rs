//! Quality gates on an identification and its fits: does the data support a design?
//!
//! A design made from a poor identification is a poor controller that nobody warned
//! about. These gates judge the measured FRFs and the fitted models before any design:
//!
//! * **coherence** over the design band, per channel (mean γ² and the share of lines with
//!   γ² ≥ 0.8): low coherence means the excitation did not rise above the noise;
//! * **fit error**: the fitted model's weighted relative RMS misfit;
//! * **delay agreement**: both transducers are read by the same acquisition, so the two
//!   channels' fitted delays must agree;
//! * **resolution**: no fitted pole or zero in the band may be more lightly damped than
//!   the data can resolve. A mode's half-power bandwidth is 2ζf; where it is narrower than
//!   half the local spacing of the lines the fit sees (the FRF line spacing, or the
//!   log-spaced fitting grid's, whichever is coarser), its damping is not measured but
//!   invented — noise being fitted.
//!
//! Each gate has a value, a limit and advice on what to change. Pure: no IO.

use super::frf::Frf;
use super::model::RationalModel;
use super::sk::fit_grid_spacing_hz;
use num_complex::Complex64;
use serde::Serialize;

/// Limits of the gates (set from measurements on the default table; see README).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QualityLimits {
    /// Design band the acceleration coherence and the fits' poles are judged over, Hz.
    pub band_hz: (f64, f64),
    /// Band the displacement coherence is judged over, Hz: above it the LVDT's noise
    /// floor (16 µm) hides the ∝ f⁻³ displacement response, and the design leaves the
    /// displacement loop and Kalman filter nothing to do there.
    pub displacement_band_hz: (f64, f64),
    /// The displacement band also ends at this multiple of the table's dominant
    /// resonance (the frequency of the largest |H_au| in `band_hz`, the oil column):
    /// above the oil column the displacement falls as f⁻³, and a larger table, whose oil
    /// column sits lower (17 Hz for a 4 t table on a 0.01 m² piston against 27 Hz here),
    /// has its LVDT reach the noise floor sooner. Every loop the designs close crosses
    /// below the oil column.
    pub displacement_band_resonance_factor: f64,
    /// Lowest acceptable mean coherence γ² over the band, per channel.
    pub min_mean_coherence: f64,
    /// Lowest acceptable share of band lines with γ² ≥ 0.8.
    pub min_coherent_fraction: f64,
    /// Largest acceptable weighted relative RMS fit error.
    pub max_fit_error: f64,
    /// Largest acceptable difference of the two channels' fitted delays, s.
    pub max_delay_mismatch_s: f64,
    /// A pole or zero is unsupported when 2ζf < `resolution_factor` × local spacing.
    pub resolution_factor: f64,
    /// Smallest acceptable gain margin of a designed loop on the fitted model, dB.
    pub min_gain_margin_db: f64,
    /// Smallest acceptable phase margin, degrees.
    pub min_phase_margin_deg: f64,
}

impl Default for QualityLimits {
    fn default() -> Self {
        Self {
            band_hz: (0.3, 100.0),
            displacement_band_hz: (0.3, 50.0),
            displacement_band_resonance_factor: 2.0,
            min_gain_margin_db: 6.0,
            min_phase_margin_deg: 30.0,
            min_mean_coherence: 0.9,
            min_coherent_fraction: 0.9,
            max_fit_error: 0.15,
            max_delay_mismatch_s: 1.0e-3,
            resolution_factor: 0.5,
        }
    }
}

/// One gate's verdict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Gate {
    pub name: String,
    pub value: f64,
    pub limit: f64,
    /// `min` (value must be ≥ limit) or `max` (value must be ≤ limit).
    pub kind: &'static str,
    pub units: &'static str,
    pub pass: bool,
    /// What to change when it fails.
    pub advice: String,
}

impl Gate {
    /// A gate that passes when `value ≥ limit`.
    pub fn min(name: &str, value: f64, limit: f64, units: &'static str, advice: &str) -> Self {
        Self {
            name: name.into(),
            value,
            limit,
            kind: "min",
            units,
            pass: value.is_finite() && value >= limit,
            advice: advice.into(),
        }
    }

    /// A gate that passes when `value ≤ limit`.
    pub fn max(name: &str, value: f64, limit: f64, units: &'static str, advice: &str) -> Self {
        Self {
            name: name.into(),
            value,
            limit,
            kind: "max",
            units,
            pass: value.is_finite() && value <= limit,
            advice: advice.into(),
        }
    }

    /// One line: name, value against limit, verdict.
    pub fn line(&self) -> String {
        format!(
            "{:<34} {:>4}  {:>10.4} {} {:<10.4} {}",
            self.name,
            if self.pass { "PASS" } else { "FAIL" },
            self.value,
            if self.kind == "min" { "≥" } else { "≤" },
            self.limit,
            self.units
        )
    }
}

/// All gates of one identification.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct QualityReport {
    pub gates: Vec<Gate>,
}

impl QualityReport {
    pub fn pass(&self) -> bool {
        self.gates.iter().all(|g| g.pass)
    }

    pub fn failures(&self) -> impl Iterator<Item = &Gate> {
        self.gates.iter().filter(|g| !g.pass)
    }

    /// The failing gates, one per line with value, limit and advice.
    pub fn failure_message(&self) -> String {
        self.failures()
            .map(|g| {
                format!(
                    "  {}: {:.4} {} (limit {} {:.4}); {}",
                    g.name,
                    g.value,
                    g.units,
                    if g.kind == "min" { "≥" } else { "≤" },
                    g.limit,
                    g.advice
                )
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// Append gates (e.g. a design's stability margins).
    pub fn extend(&mut self, more: impl IntoIterator<Item = Gate>) {
        self.gates.extend(more);
    }
}

/// Coherence over the band: (mean γ², share of lines with γ² ≥ 0.8).
pub fn coherence_stats(f_hz: &[f64], coh: &[f64], band: (f64, f64)) -> (f64, f64) {
    let v: Vec<f64> = f_hz
        .iter()
        .zip(coh)
        .filter(|(f, _)| **f >= band.0 && **f <= band.1)
        .map(|(_, c)| *c)
        .collect();
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let good = v.iter().filter(|c| **c >= 0.8).count() as f64 / v.len() as f64;
    (mean, good)
}

/// The most lightly damped pole or zero (complex pairs only) inside `band`, as the ratio
/// of its half-power bandwidth 2ζf to the local spacing of the lines the fit saw
/// (smaller is worse), with its frequency and damping. `None` if there is none in band.
pub fn worst_resolution(
    m: &RationalModel,
    band: (f64, f64),
    line_spacing_hz: f64,
) -> Option<(f64, f64, f64)> {
    let mut worst: Option<(f64, f64, f64)> = None;
    let roots: Vec<Complex64> = m.poles().into_iter().chain(m.zeros()).collect();
    for r in roots {
        if r.im.abs() < 1e-9 * r.norm().max(1.0) {
            continue;
        }
        let f = r.norm() / std::f64::consts::TAU;
        if f < band.0 || f > band.1 {
            continue;
        }
        let zeta = r.re.abs() / r.norm();
        let spacing = line_spacing_hz.max(fit_grid_spacing_hz(f));
        let ratio = 2.0 * zeta * f / spacing;
        if worst.is_none_or(|w| ratio < w.0) {
            worst = Some((ratio, f, zeta));
        }
    }
    worst
}

/// The band the displacement coherence is judged over: `displacement_band_hz`, ending no
/// later than `displacement_band_resonance_factor` × the frequency of the largest |H_au|
/// in `band_hz`.
pub fn displacement_band(frf: &Frf, lim: &QualityLimits) -> (f64, f64) {
    let peak = frf
        .frequency_hz
        .iter()
        .zip(&frf.valve_to_acceleration)
        .filter(|(f, _)| **f >= lim.band_hz.0 && **f <= lim.band_hz.1)
        .max_by(|a, b| a.1.norm().total_cmp(&b.1.norm()))
        .map(|(f, _)| *f);
    let (lo, hi) = lim.displacement_band_hz;
    match peak {
        Some(p) => (
            lo,
            hi.min((lim.displacement_band_resonance_factor * p).max(lo)),
        ),
        None => (lo, hi),
    }
}

/// Gates of an identification and its two fits.
pub fn identification_gates(
    frf: &Frf,
    h_au: &RationalModel,
    h_xu: &RationalModel,
    line_spacing_hz: f64,
    lim: &QualityLimits,
) -> QualityReport {
    let more = "raise the excitation (--amplitude-v) or average more periods (--duration)";
    let xband = displacement_band(frf, lim);
    let (mx, gx) = coherence_stats(&frf.frequency_hz, &frf.coherence_displacement, xband);
    let more_x = format!(
        "{more} (the LVDT's coherence is judged over {:.1}–{:.1} Hz)",
        xband.0, xband.1
    );
    let (ma, ga) = coherence_stats(&frf.frequency_hz, &frf.coherence_acceleration, lim.band_hz);
    let mut gates = vec![
        Gate::min(
            "coherence u→x (mean γ²)",
            mx,
            lim.min_mean_coherence,
            "",
            &more_x,
        ),
        Gate::min(
            "coherence u→a (mean γ²)",
            ma,
            lim.min_mean_coherence,
            "",
            more,
        ),
        Gate::min(
            "coherence u→x (share γ² ≥ 0.8)",
            gx,
            lim.min_coherent_fraction,
            "",
            &more_x,
        ),
        Gate::min(
            "coherence u→a (share γ² ≥ 0.8)",
            ga,
            lim.min_coherent_fraction,
            "",
            more,
        ),
        Gate::max(
            "fit error u→a",
            h_au.fit_error,
            lim.max_fit_error,
            "",
            "the model structure does not fit these data: check the FRF (Fig 4 beside the file) and the coherence",
        ),
        Gate::max(
            "fit error u→x",
            h_xu.fit_error,
            lim.max_fit_error,
            "",
            "the model structure does not fit these data: check the FRF (Fig 4 beside the file) and the coherence",
        ),
        Gate::max(
            "delay mismatch |τ_a − τ_x|",
            1e3 * (h_au.delay_s - h_xu.delay_s).abs(),
            1e3 * lim.max_delay_mismatch_s,
            "ms",
            "the two fits disagree on the acquisition delay, so one of them locked onto noise: identify with longer periods (--period) or more excitation",
        ),
    ];
    for (name, m) in [("u→a", h_au), ("u→x", h_xu)] {
        let (ratio, advice) = match worst_resolution(m, lim.band_hz, line_spacing_hz) {
            Some((r, f, z)) => (
                r,
                format!(
                    "the fit has a mode at {f:.2} Hz with ζ = {:.4}, narrower than the lines resolve: identify with longer periods (--period) or more excitation",
                    z
                ),
            ),
            None => (f64::INFINITY, String::new()),
        };
        let mut g = Gate::min(
            &format!("resolved damping {name} (2ζf/Δf)"),
            ratio,
            lim.resolution_factor,
            "",
            &advice,
        );
        // No lightly damped root in the band at all: nothing unsupported.
        g.pass = ratio >= lim.resolution_factor;
        gates.push(g);
    }
    QualityReport { gates }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::poly_from_roots;

    fn model_with_mode(f: f64, zeta: f64) -> RationalModel {
        let w = std::f64::consts::TAU * f;
        let p = Complex64::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
        RationalModel {
            num: vec![w * w],
            den: poly_from_roots(&[p, p.conj()], 1.0),
            integrators: 0,
            delay_s: 0.005,
            fit_error: 0.01,
        }
    }

    /// A 2 %-damped 3 Hz mode is resolved by 0.0625 Hz lines; a 0.1 %-damped 45 Hz one
    /// is not (its half-power band, 0.09 Hz, is far below the 1 Hz fitting grid there).
    #[test]
    fn resolution_gate_separates_real_modes_from_fitted_noise() {
        let (r, _, _) =
            worst_resolution(&model_with_mode(3.0, 0.02), (0.3, 100.0), 0.0625).expect("in band");
        assert!(r > 0.5, "{r}");
        let (r, f, z) =
            worst_resolution(&model_with_mode(45.2, 0.001), (0.3, 100.0), 0.0625).expect("in band");
        assert!(r < 0.5, "{r}");
        assert!((f - 45.2).abs() < 0.01 && (z - 0.001).abs() < 1e-9);
    }

    /// Coherence statistics count only the band's lines.
    #[test]
    fn coherence_stats_use_the_band_only() {
        let f = [0.1, 1.0, 2.0, 3.0, 200.0];
        let c = [0.0, 1.0, 0.7, 0.9, 0.0];
        let (m, g) = coherence_stats(&f, &c, (0.3, 100.0));
        assert!((m - 2.6 / 3.0).abs() < 1e-12);
        assert!((g - 2.0 / 3.0).abs() < 1e-12);
    }

    /// A table whose oil column sits at 17 Hz (a 4 t table) has its displacement coherence
    /// judged to 34 Hz, where its LVDT still reads the table; at 27 Hz (the shipped table)
    /// the band keeps its 50 Hz end, so no shipped gate moves.
    #[test]
    fn displacement_band_ends_at_twice_the_dominant_resonance() {
        let frf_with_peak = |f0: f64| {
            let f: Vec<f64> = (1..=200).map(|k| 0.5 * k as f64).collect();
            let h = f
                .iter()
                .map(|&fk| {
                    let r = fk / f0;
                    Complex64::new(0.0, fk) / Complex64::new(1.0 - r * r, 0.1 * r)
                })
                .collect();
            Frf {
                frequency_hz: f,
                valve_to_acceleration: h,
                ..Default::default()
            }
        };
        let lim = QualityLimits::default();
        assert_eq!(displacement_band(&frf_with_peak(17.0), &lim), (0.3, 34.0));
        assert_eq!(displacement_band(&frf_with_peak(27.0), &lim), (0.3, 50.0));
        // No acceleration FRF: the fixed band.
        assert_eq!(displacement_band(&Frf::default(), &lim), (0.3, 50.0));
    }

    /// Failing gates name themselves with value, limit and advice; passing ones do not.
    #[test]
    fn failure_message_names_gate_value_and_limit() {
        let frf = Frf {
            frequency_hz: vec![1.0, 2.0],
            coherence_displacement: vec![0.2, 0.3],
            coherence_acceleration: vec![0.99, 0.99],
            ..Default::default()
        };
        let m = model_with_mode(3.0, 0.02);
        let rep = identification_gates(&frf, &m, &m, 0.0625, &QualityLimits::default());
        assert!(!rep.pass());
        let msg = rep.failure_message();
        assert!(msg.contains("coherence u→x (mean γ²): 0.2500"), "{msg}");
        assert!(msg.contains("--amplitude-v"), "{msg}");
        assert!(!msg.contains("u→a (mean"), "{msg}");
    }
}
