//! Designing the differential-pressure feedback from identification, as a lab tunes its
//! ΔP-stabilisation: from the measured FRFs u → a and u → P_L (taken with the flow
//! linearisation on when it is asked for), predict the loop with the pressure feedback
//! closed, H_au' = H_au / (1 + K·C·HP·H_pu), and take the smallest gain K whose velocity
//! response u → v = H_au'/(jω) has its oil-column peak no higher than
//! [`DpDesignLimits::max_peak_ratio`] times its level at low frequency (≈ ζ ≥ 0.45 for a
//! second-order mode), keeping the pressure loop's modulus margin min |1 + L| above
//! [`DpDesignLimits::min_modulus_margin`] on every measured line and above
//! [`DpDesignLimits::min_modulus_margin_above`] above the column (below). The
//! high-pass corner is a quarter of the measured oil-column frequency: the static
//! stiffness and the specimen's low modes are left to the outer controller.
//!
//! Where the valve's lag and dead time put the feedback behind the column's velocity (the
//! shipped table's u → P_L is at −82° at its 26.7 Hz column), a first-order lead C at the
//! column (unit gain there) gives the phase back. The gain alone is tried first; where it
//! does not meet the peak target, leads of 15, 30, 45, 60° are tried, each, like the gain
//! alone, holding the loop's modulus margin ≥ [`DpDesignLimits::min_modulus_margin_above`]
//! on the lines above 1.3 × the column and 35 Hz; the first that meets the target is taken,
//! else the least peak (a lead only where it lowers the peak by 1 %); one that takes less
//! than a fifth off the peak leaves the loop open ([`DP_DAMPS_BELOW_RATIO`]). Measured on the
//! 3story twin: 6.73× → 5.02× without, → 2.92× with 45°; the run's J2 (Kobe KJM000, 40 s,
//! flow,dp) 2.96 → 2.62 %, lower on all 18 shared cases (mean 2.71 → 2.49 %). Without the
//! bound above the column the lead's loop reached a sensitivity 1/|1 + L| of 1.95 at
//! 50–80 Hz, where it amplified what disturbs the table, and the J2 rose on 16 of the 18
//! (the 20–35 Hz band down, > 35 Hz up); 0.7, 0.8, 0.85, 0.9 gave 3.09, 3.01, 3.02, 3.08 %
//! mean J2 on three of them (3.32 % without a lead). Held above 1.3 × the column alone
//! (not 35 Hz) and on the gain alone too, the bound cost a 1.7 t table with its column at
//! 13 Hz 0.1–0.7 points and a table with it at 6.6 Hz 0.5–1.6 (the gain alone damped that
//! column, and the bound held it back); held above 35 Hz too, the first gains 0.05–0.38
//! points (one of its six runs loses 0.12) and the second keeps its design (flow,dp, 20 s,
//! Loma Prieta SLC360 and Kobe KJM000, bare, 1story, 3story).
//!
//! Until session 29 the gain alone was left unbound above the column. On random tables
//! whose best gain alone reached the 0.5 margin (a 384 kg table on a 2e-3 m² piston with
//! the 3story: K_dp 3.8e-7 V/Pa, 8 × the shipped table's) the loop fed that much more of
//! the pressure transducers' noise into the valve, amplified above the column, and flow,dp
//! lost to flow alone (Loma Prieta CLS000 40 s: 3.46 against 1.74 %). Bound, that table
//! takes a 30° lead at less than half the gain (2.14 %, noise-free 1.45 %); over 16 random
//! tables flow,dp is lower on 8, equal on 7 and higher on one (0.35 points), and every
//! design on the shipped table, the heavy table and session 25's ringing table is
//! unchanged.

use super::protocol::Identification;
use super::{LabError, LabResult};
use crate::control::DpParams;
use crate::ident::Frf;
use num_complex::Complex64;

/// Targets of the pressure-feedback design.
#[derive(Clone, Debug, PartialEq)]
pub struct DpDesignLimits {
    /// Peak of |u → v| over [`Self::oil_band_hz`] relative to its low-frequency level.
    pub max_peak_ratio: f64,
    /// Lower bound of min |1 + L(jω)| over the measured lines.
    pub min_modulus_margin: f64,
    /// Where the oil-column peak is looked for, Hz: from twice the level band's top, since
    /// a table's column can sit low (session 25: 7 Hz on a 0.8e-3 m² piston with 0.5 L of
    /// oil and a 1story; from 10 Hz the design took the specimen's coupled mode for it).
    pub oil_band_hz: (f64, f64),
    /// Where the low-frequency level is taken (median), Hz.
    pub level_band_hz: (f64, f64),
    /// Lines with a coherence below this are not trusted.
    pub min_coherence: f64,
    /// Lower bound of min |1 + L(jω)| on the lines above 1.3 × the oil column and above
    /// 35 Hz: there the loop's sensitivity 1/|1 + L| multiplies what disturbs the table
    /// (the guides' friction, the transducers' noise), and a gain or a lead that damps
    /// the column moves it there.
    pub min_modulus_margin_above: f64,
    /// Most phase lead, degrees, the design may put at the oil column (tried in
    /// [`LEAD_STEP_DEG`] steps from none).
    pub max_lead_deg: f64,
}

/// Step of the leads the design tries, degrees.
pub const LEAD_STEP_DEG: f64 = 15.0;

impl Default for DpDesignLimits {
    fn default() -> Self {
        Self {
            max_peak_ratio: 1.25,
            min_modulus_margin: 0.5,
            oil_band_hz: (3.0, 150.0),
            level_band_hz: (0.5, 1.5),
            min_coherence: 0.8,
            min_modulus_margin_above: 0.8,
            max_lead_deg: 60.0,
        }
    }
}

/// What the design found (stored with the identification, printed by `identify`).
#[derive(Clone, Debug, PartialEq)]
pub struct DpDesign {
    pub params: DpParams,
    /// Oil-column peak frequency measured without the pressure feedback, Hz.
    pub oil_column_hz: f64,
    /// Peak ratio of u → v before and (predicted) after.
    pub peak_ratio_before: f64,
    pub peak_ratio_after: f64,
    /// Predicted min |1 + L|.
    pub modulus_margin: f64,
}

/// Predicted peak ratio after/before above which a design is taken as not damping the
/// column, and the loop is left open ([`DpDesign::loop_params`]). Why: a loop that takes
/// less than a fifth off the column's peak feeds the pressure transducers' noise into the
/// valve, and spends the margin its lead buys, for damping that does not pay. On a random
/// table of session 27 (9 ms of valve lag and 8 ms of dead time against a 27.5 Hz column)
/// the best gain predicted 5.90 → 5.93× and flow,dp ran at 5.31 % against plain ATTC's
/// 5.41 % (flow,friction 1.53 %). On a random table of session 31 (300 kg bare on a
/// 1.7e-3 m² piston over stiff oil, its column at 50 Hz) the best, a 60° lead, predicted
/// 3.42 → 2.97× (0.87) and moved the table by 7.8 mm/s² of the transducers' noise: flow,dp
/// 2.80 % against flow's 2.18 and plain ATTC's 2.51 (Loma Prieta CLS090, 40 s). Every
/// other design on the shipped table and the 40 random tables takes 0.21–0.91 of the peak
/// off (the shipped 3story 6.73 → 2.92×; the session-27 table's lead 5.38 → 3.96×); the
/// two others this leaves open predicted 0.97 and 0.99 of the peak and ran within 0.01
/// points of flow alone.
pub const DP_DAMPS_BELOW_RATIO: f64 = 0.8;

impl DpDesign {
    /// Whether the design lowers the predicted oil-column peak below
    /// [`DP_DAMPS_BELOW_RATIO`] × the table's.
    pub fn damps(&self) -> bool {
        self.peak_ratio_after < DP_DAMPS_BELOW_RATIO * self.peak_ratio_before
    }

    /// The feedback the run closes: the design's, or its gain at 0 (the loop open, the
    /// run as without `dp`) where it does not [`damp`](Self::damps) the column.
    pub fn loop_params(&self) -> DpParams {
        DpParams {
            gain_v_per_pa: if self.damps() {
                self.params.gain_v_per_pa
            } else {
                0.0
            },
            ..self.params.clone()
        }
    }
}

/// Upper median (the element at len/2 when sorted; NaN when empty).
pub(super) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// The highest peak of the identified velocity response u → v = H_au/(jω) over
/// `lim.oil_band_hz`, as (Hz, ratio to its median over `lim.level_band_hz`), on the lines
/// whose acceleration coherence reaches `lim.min_coherence`: where the pressure feedback's
/// design looks for the oil column (`None` without coherent lines in either band).
pub fn velocity_peak(frf: &Frf, lim: &DpDesignLimits) -> Option<(f64, f64)> {
    let mut level = Vec::new();
    let (mut peak, mut at) = (0.0f64, f64::NAN);
    for (i, &f) in frf.frequency_hz.iter().enumerate() {
        if frf
            .coherence_acceleration
            .get(i)
            .is_none_or(|c| *c < lim.min_coherence)
            || f <= 0.0
        {
            continue;
        }
        let v = frf.valve_to_acceleration[i].norm() / (std::f64::consts::TAU * f);
        if f >= lim.level_band_hz.0 && f <= lim.level_band_hz.1 {
            level.push(v);
        }
        if f >= lim.oil_band_hz.0 && f <= lim.oil_band_hz.1 && v > peak {
            peak = v;
            at = f;
        }
    }
    let ratio = peak / median(level);
    (ratio.is_finite() && at.is_finite()).then_some((at, ratio))
}

/// Lines above this multiple of the oil column, and above [`ABOVE_HZ`], are where the
/// loop's sensitivity is held.
const ABOVE_COLUMN: f64 = 1.3;
/// Above this the records hold little (a record sampled at 0.02 s stops at 25 Hz; J2's
/// top band): there the loop's sensitivity only multiplies what disturbs the table.
const ABOVE_HZ: f64 = 35.0;

/// Peak ratio, modulus margin and peak frequency of the velocity response with the
/// feedback `p` closed (its gain 0: the table as identified), and the modulus margin on
/// the lines above [`ABOVE_COLUMN`] × the column (`p.lead_center_hz`) and [`ABOVE_HZ`].
fn assess(
    id: &Identification,
    lines: &[usize],
    p: &DpParams,
    lim: &DpDesignLimits,
) -> (f64, f64, f64, f64) {
    let f = &id.frf.frequency_hz;
    let mut level = Vec::new();
    let (mut peak, mut at) = (0.0f64, f64::NAN);
    let mut margin = f64::INFINITY;
    let mut margin_above = f64::INFINITY;
    for &i in lines {
        let l = p.gain_v_per_pa * p.filter_response(f[i]) * id.valve_to_load_pressure[i];
        let s = Complex64::new(1.0, 0.0) + l;
        margin = margin.min(s.norm());
        if p.lead_center_hz > 0.0 && f[i] > (ABOVE_COLUMN * p.lead_center_hz).max(ABOVE_HZ) {
            margin_above = margin_above.min(s.norm());
        }
        let v = (id.frf.valve_to_acceleration[i] / s).norm() / (std::f64::consts::TAU * f[i]);
        if f[i] >= lim.level_band_hz.0 && f[i] <= lim.level_band_hz.1 {
            level.push(v);
        }
        if f[i] >= lim.oil_band_hz.0 && f[i] <= lim.oil_band_hz.1 && v > peak {
            peak = v;
            at = f[i];
        }
    }
    (peak / median(level), margin, at, margin_above)
}

/// Design the pressure feedback from an identification made without it.
pub fn design_dp(id: &Identification, fs_hz: f64, lim: &DpDesignLimits) -> LabResult<DpDesign> {
    let dt = 1.0 / fs_hz;
    let frf = &id.frf;
    let lines: Vec<usize> = (0..frf.frequency_hz.len())
        .filter(|&i| {
            frf.coherence_acceleration[i] >= lim.min_coherence
                && id
                    .coherence_load_pressure
                    .get(i)
                    .is_some_and(|c| *c >= lim.min_coherence)
        })
        .collect();
    let table = DpParams {
        gain_v_per_pa: 0.0,
        highpass_hz: 1.0,
        lead_deg: 0.0,
        lead_center_hz: 0.0,
        dt_s: dt,
    };
    let (ratio0, _, f_oil, _) = assess(id, &lines, &table, lim);
    if !(ratio0.is_finite() && f_oil.is_finite()) {
        return Err(LabError::QualityGate(format!(
            "dp design: the identification has no coherent lines in {:?} Hz and {:?} Hz (coherence ≥ {}): raise the excitation amplitude or lengthen the period",
            lim.level_band_hz, lim.oil_band_hz, lim.min_coherence
        )));
    }
    // The gain scale: 1/|H_pu| at the oil column (a loop gain of one there).
    let i_oil = lines
        .iter()
        .copied()
        .find(|&i| frf.frequency_hz[i] == f_oil)
        .unwrap_or(0);
    let unit = 1.0
        / id.valve_to_load_pressure[i_oil]
            .norm()
            .max(f64::MIN_POSITIVE);
    // The gain alone first: the least that meets the peak target, else the one with the
    // least peak (a table whose column it damps so keeps its design). Then each lead, its
    // gain chosen the same way; every one holds the loop's modulus margin at
    // `min_modulus_margin_above` above the column and 35 Hz. A lead is taken where it
    // lowers the peak by 1 %, and the first that meets the target ends the search.
    let mut best: Option<(DpParams, f64, f64)> = None;
    let leads = (lim.max_lead_deg.max(0.0) / LEAD_STEP_DEG + 1e-9).floor() as usize;
    for step in 0..=leads {
        let lead = LEAD_STEP_DEG * step as f64;
        let mut at_lead: Option<(DpParams, f64, f64)> = None;
        for j in 0..=80 {
            // Loop gains 0.01 … 100 at the oil column, in 0.05-decade steps.
            let p = DpParams {
                gain_v_per_pa: unit * 10f64.powf(-2.0 + 0.05 * j as f64),
                highpass_hz: 0.25 * f_oil,
                lead_deg: lead,
                lead_center_hz: f_oil,
                dt_s: dt,
            };
            let (ratio, margin, _, above) = assess(id, &lines, &p, lim);
            if margin < lim.min_modulus_margin || above < lim.min_modulus_margin_above {
                break;
            }
            let met = ratio <= lim.max_peak_ratio;
            if met || at_lead.as_ref().is_none_or(|b| ratio < b.1) {
                at_lead = Some((p, ratio, margin));
            }
            if met {
                break;
            }
        }
        if let Some((p, ratio, margin)) = at_lead {
            // A lead must lower the peak by 1 % to be taken: where none damps, none.
            if best.as_ref().is_none_or(|b| ratio < 0.99 * b.1) {
                best = Some((p, ratio, margin));
            }
            if ratio <= lim.max_peak_ratio {
                break;
            }
        }
    }
    let (params, ratio, margin) = best.ok_or_else(|| {
        LabError::QualityGate(format!(
            "dp design: no pressure-feedback gain keeps the modulus margin ≥ {} on the measured FRF",
            lim.min_modulus_margin
        ))
    })?;
    Ok(DpDesign {
        params,
        oil_column_hz: f_oil,
        peak_ratio_before: ratio0,
        peak_ratio_after: ratio,
        modulus_margin: margin,
    })
}

/// The table acceleration, rms (m/s²), that the pressure feedback `p` makes of its
/// reading's noise: a white noise of σ `noise_pa` per sample at `fs_hz` (one-sided density
/// 2σ²/fs) fed back as u = −K·F(f)·n, through the table as identified with the loop closed,
/// a = H_au/(1 + K·F·H_pu)·u, summed over the FRF's lines where both coherences reach
/// `min_coherence` (each line its spacing's share of the density). Why: the loop moves the
/// table by its transducers' noise whatever the record; on a weak record that is a share
/// of σ(r) the loop's damping does not buy back (`execute`'s dp noise check).
pub fn dp_noise_acceleration(
    frf: &Frf,
    lp: &super::LoadPressureFrf,
    p: &DpParams,
    noise_pa: f64,
    fs_hz: f64,
    min_coherence: f64,
) -> f64 {
    let f = &frf.frequency_hz;
    let n = f.len();
    if n < 2 || !(noise_pa > 0.0 && fs_hz > 0.0) {
        return 0.0;
    }
    let df = (f[n - 1] - f[0]) / (n - 1) as f64;
    let density = 2.0 * noise_pa * noise_pa / fs_hz;
    let mut power = 0.0;
    for (i, &fi) in f.iter().enumerate() {
        let (Some(h_pu), Some(c_pu), Some(h_au), Some(c_au)) = (
            lp.valve_to_load_pressure.get(i),
            lp.coherence.get(i),
            frf.valve_to_acceleration.get(i),
            frf.coherence_acceleration.get(i),
        ) else {
            continue;
        };
        if *c_au < min_coherence || *c_pu < min_coherence {
            continue;
        }
        let c = p.gain_v_per_pa * p.filter_response(fi);
        let a = h_au * c / (Complex64::new(1.0, 0.0) + c * h_pu);
        power += a.norm_sqr() * density * df;
    }
    power.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: a loop that takes less than a fifth off the column's peak is left open (its
    /// noise costs more than that damping gives back); one that takes more keeps the
    /// designed gain, and either way the filter is the design's.
    #[test]
    fn a_design_that_does_not_damp_leaves_the_loop_open() {
        let design = |after: f64| DpDesign {
            params: DpParams {
                gain_v_per_pa: 4.0e-8,
                highpass_hz: 6.7,
                lead_deg: 45.0,
                lead_center_hz: 26.7,
                dt_s: 1.0 / 4096.0,
            },
            oil_column_hz: 26.7,
            peak_ratio_before: 5.0,
            peak_ratio_after: after,
            modulus_margin: 0.8,
        };
        let damps = design(3.9);
        assert!(damps.damps());
        assert_eq!(damps.loop_params(), damps.params);
        let open = design(4.1);
        assert!(!open.damps());
        assert_eq!(open.loop_params().gain_v_per_pa, 0.0);
        assert_eq!(open.loop_params().lead_deg, 45.0);
    }

    /// Why: the run's check on the pressure feedback's noise rests on this figure; through a
    /// flat table response G with no loop back (H_pu = 0) and a flat filter (no lead, a
    /// high-pass far below the lines), a white noise of σ per sample at f_s is σ·√(2B/f_s)
    /// in a band B, so the table moves by K·G·σ·√(2B/f_s).
    #[test]
    fn dp_noise_is_the_white_noise_of_its_band_through_the_loop() {
        let fs = 4096.0;
        let n = 1601; // 0.125 Hz lines, 0 … 200 Hz
        let f: Vec<f64> = (0..n).map(|i| 0.125 * i as f64).collect();
        let g = Complex64::new(0.0, 3.0); // m/s² per V
        let frf = Frf {
            frequency_hz: f.clone(),
            valve_to_displacement: vec![Complex64::new(0.0, 0.0); n],
            valve_to_acceleration: vec![g; n],
            coherence_displacement: vec![1.0; n],
            coherence_acceleration: vec![1.0; n],
            error_displacement: Vec::new(),
            error_acceleration: Vec::new(),
        };
        let lp = super::super::LoadPressureFrf {
            valve_to_load_pressure: vec![Complex64::new(0.0, 0.0); n],
            coherence: vec![1.0; n],
        };
        let p = DpParams {
            gain_v_per_pa: 2e-7,
            highpass_hz: 1e-6,
            lead_deg: 0.0,
            lead_center_hz: 0.0,
            dt_s: 1.0 / fs,
        };
        let sigma = 2.0e4;
        let got = dp_noise_acceleration(&frf, &lp, &p, sigma, fs, 0.8);
        // n lines of spacing 0.125 Hz: a band of n × 0.125 Hz.
        let want = 2e-7 * 3.0 * sigma * (2.0 * n as f64 * 0.125 / fs).sqrt();
        assert!((got / want - 1.0).abs() < 0.01, "{got} against {want}");
        // Lines below the coherence limit do not count; no noise, no motion.
        let half = Frf {
            coherence_acceleration: (0..n).map(|i| if i < n / 2 { 1.0 } else { 0.1 }).collect(),
            ..frf.clone()
        };
        let got_half = dp_noise_acceleration(&half, &lp, &p, sigma, fs, 0.8);
        assert!((got_half / got - 0.5f64.sqrt()).abs() < 0.01, "{got_half}");
        assert_eq!(dp_noise_acceleration(&frf, &lp, &p, 0.0, fs, 0.8), 0.0);
    }
}
