//! What limits a run, read from its measured error: a pure reading of J2, the noise-free
//! J2 and the band split, so that `bench run` can say what to change when the paper's
//! ATTC (a linear design) misses the 8 % it is held to.

use crate::signal::{J2_BANDS_HZ, band_rms};

/// J2 (%) above which plain ATTC's run is said to miss (issue target: ≤ 8 % on any
/// real record).
pub const LINEAR_DESIGN_TARGET_PCT: f64 = 8.0;

/// Share of the measured J2 the noise-free J2 must reach for the error to be the table's,
/// not partly the accelerometer's: on Düzce 362-V (0.03 g at the scale the stroke allows)
/// the noise-free J2 is 0.80–0.88 of the measured (as counted before session 24, with the
/// sensor's delay in it: today's figure is lower still) and `flow,friction` leaves 7.4 %.
const TABLE_SHARE: f64 = 0.9;

/// Velocity-response peak (× its 1 Hz level) from which a resonance in the band of a miss
/// is named (the shipped table's oil column: 6.7× bare).
pub const RESONANCE_PEAK_RATIO: f64 = 3.0;

/// A sentence saying what limits plain ATTC's run and what takes it out, or `None`
/// when the run meets [`LINEAR_DESIGN_TARGET_PCT`], when the accelerometer makes the
/// error, or when the largest band is one no compensation addresses (< 2 Hz, > 35 Hz).
///
/// `bands_pct` are the shares of σ(r) per band of [`J2_BANDS_HZ`]; `specimen` says whether
/// anything stands on the table (a bare table's load is its own inertia, and it has no
/// coupled mode). The causes are the measured ones: the square-root valve flow under the
/// specimen's load at 2–10 Hz (Loma Prieta CLS000 3story 9.9 %, `flow` 2.1 %), and under
/// the inertial load at 10–35 Hz, where the lightly damped oil column (and a specimen's
/// coupled mode) that the feed-forward inverts moves with the valve's gain and the
/// chambers' stiffening off mid stroke (San Fernando L01 vertical, 1story, 40 s: 15.1 %,
/// `flow` 3.4 %, `flow,friction` 1.6 %; the embedded `white-noise` test on the bare table
/// at fit, 67 mm stroke: 22.6 %, with either removed 14.2 / 20.5 %, `flow` 2.1 %).
///
/// `resonance` is the identification's highest velocity-response peak (Hz, and its ratio
/// to the 1 Hz level; [`super::velocity_peak`]): where one of at least
/// [`RESONANCE_PEAK_RATIO`] sits in 2–10 Hz and that band holds the miss, the hint names
/// it and the pressure feedback that damps it (session 27: a 1.8 t table on a 0.87e-3 m²
/// piston has its oil column at 5.2 Hz, 5.0×; plain ATTC 24.3 %, all of it at 2–10 Hz;
/// flow,friction 4.8 %, flow,dp 1.8 %, flow,dp,friction 1.4 %). At 10–35 Hz the column is
/// named as before and flow,friction stays the advice: there the valve's lag limits what
/// the pressure feedback damps, and on the shipped table flow,friction is the better.
///
/// ```
/// use shakebench::lab::linear_design_hint;
/// let h = linear_design_hint(15.2, 15.5, &[1.0, 3.6, 11.7, 7.7, 4.2], true, None).unwrap_or_default();
/// assert!(h.contains("10–20 Hz") && h.contains("--compensation flow"));
/// assert!(linear_design_hint(6.4, 6.3, &[1.6, 4.2, 1.4, 3.9, 2.0], true, None).is_none());
/// ```
pub fn linear_design_hint(
    j2_pct: f64,
    j2_true_pct: f64,
    bands_pct: &[f64],
    specimen: bool,
    resonance: Option<(f64, f64)>,
) -> Option<String> {
    if !(j2_pct > LINEAR_DESIGN_TARGET_PCT && j2_true_pct >= TABLE_SHARE * j2_pct) {
        return None;
    }
    let (i, share) = bands_pct
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, b)| b.is_finite())
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    let (lo, hi) = *J2_BANDS_HZ.get(i)?;
    let (load, column) = if specimen {
        (
            "the specimen's load",
            "the specimen's coupled mode and the oil column, lightly damped resonances",
        )
    } else {
        (
            "the table's own inertia",
            "the oil column (the table's mass on the oil), a lightly damped resonance",
        )
    };
    if let Some((f, ratio)) = resonance.filter(|(f, r)| {
        (lo..hi).contains(f) && *r >= RESONANCE_PEAK_RATIO && lo >= 2.0 && hi <= 10.0
    }) {
        let what = if specimen {
            "the oil column, or a specimen's mode coupled to it"
        } else {
            "the oil column, the table's mass on the oil"
        };
        return Some(format!(
            "J2 {j2_pct:.1} % is the table's (noise-free {j2_true_pct:.1} %), most of it at {lo:.0}–{hi:.0} Hz ({share:.1} % of σ(r)), where the identification has a lightly damped resonance at {f:.1} Hz (its velocity response {ratio:.1}× the 1 Hz level: {what}), which the feed-forward inverts and the valve's square-root flow moves; `--compensation flow,dp,friction` (differential-pressure stabilisation damps it, with the flow linearisation and the guide-friction feed-forward) or `bench iterate` takes most of it out"
        ));
    }
    let cause = if lo >= 2.0 && hi <= 10.0 {
        format!("the valve's square-root flow under {load} (its gain moves with the load pressure)")
    } else if lo >= 10.0 && hi <= 35.0 {
        format!(
            "{column} the feed-forward inverts, moved by the valve's square-root flow under the inertial load and by the chambers' stiffening off mid stroke"
        )
    } else {
        return None;
    };
    Some(format!(
        "J2 {j2_pct:.1} % is the table's (noise-free {j2_true_pct:.1} %), most of it at {lo:.0}–{hi:.0} Hz ({share:.1} % of σ(r)): {cause}, which the paper's linear design does not model; `--compensation flow,friction` (load-pressure flow linearisation, guide-friction feed-forward) or `bench iterate` takes most of it out"
    ))
}

/// Share of the reference's rms above the last band's corner (35 Hz), %, from which a
/// run's error held there is put down to the record's own content.
pub const HIGH_CONTENT_PCT: f64 = 20.0;

/// The rms of `x` (sampled at `fs` Hz) above 35 Hz (the last band of [`J2_BANDS_HZ`]), %
/// of its whole rms (mean removed; 0 for a constant).
pub fn share_above_35_hz_pct(x: &[f64], fs: f64) -> f64 {
    let b = band_rms(x, fs);
    let total = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    if total > 0.0 {
        100.0 * b[b.len() - 1] / total
    } else {
        0.0
    }
}

/// A sentence for a run (any controller) whose J2 misses [`LINEAR_DESIGN_TARGET_PCT`] with
/// most of its error above 35 Hz, where the reference itself holds at least
/// [`HIGH_CONTENT_PCT`] of its rms; `None` otherwise.
///
/// Earthquake records hold little there (the shared ones 0.0–1 %), and the band's error is
/// then the table's ringing or the accelerometer's noise. A record sampled fast with
/// content past the oil column (a 45 Hz sine at fit: plain ATTC 22.4 %, all of it above
/// 35 Hz; a Kobe record with its time axis compressed 200 ×: 99.5 %) asks the table for
/// motion where its response falls off through the oil column and the valve, and where the
/// feed-forward inverts the least certain part of the fits; nothing said so.
/// `reference_above_pct` is the reference's rms above 35 Hz, % of its whole rms;
/// `oil_column_hz` the identification's velocity-response peak, where known.
///
/// ```
/// use shakebench::lab::high_frequency_content_hint;
/// let h = high_frequency_content_hint(22.4, &[0.0, 0.0, 0.0, 0.1, 22.4], 99.0, Some(26.7));
/// assert!(h.unwrap_or_default().contains("above 35 Hz"));
/// assert!(high_frequency_content_hint(9.9, &[1.5, 8.2, 3.2, 4.1, 1.1], 0.4, None).is_none());
/// ```
pub fn high_frequency_content_hint(
    j2_pct: f64,
    bands_pct: &[f64],
    reference_above_pct: f64,
    oil_column_hz: Option<f64>,
) -> Option<String> {
    let last = bands_pct.len().checked_sub(1)?;
    let top = bands_pct
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, b)| b.is_finite())
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if !(j2_pct > LINEAR_DESIGN_TARGET_PCT
        && top.0 == last
        && reference_above_pct >= HIGH_CONTENT_PCT)
    {
        return None;
    }
    let (lo, _) = *J2_BANDS_HZ.get(last)?;
    let column = oil_column_hz
        .map(|f| format!(" (at {f:.1} Hz as identified)"))
        .unwrap_or_default();
    Some(format!(
        "J2 {j2_pct:.1} % is mostly above {lo:.0} Hz ({:.1} % of σ(r)), where the reference itself holds {reference_above_pct:.0} % of its rms: past the table's oil column{column} its response falls off through the oil and the valve, and the feed-forward inverts the least certain part of the fits; if that content is not wanted, low-pass the record (e.g. at 30 Hz) before running it",
        top.1
    ))
}

/// Share of J2 (the predicted noise's rms over σ(r), as a fraction of J2) from which a
/// displacement loop's miss is put down to the LVDT's noise it feeds back: at half of J2
/// the noise is a quarter of the error's variance, the largest single part of most.
pub const LOOP_NOISE_SHARE: f64 = 0.5;

/// A sentence for a displacement-feedback run (DFCS) whose J2 misses
/// [`LINEAR_DESIGN_TARGET_PCT`] and whose loop, as designed, puts the LVDT's noise on the
/// table at [`LOOP_NOISE_SHARE`] of J2 or more; `None` otherwise.
///
/// `noise_pct` is the predicted table acceleration the LVDT's noise makes through the
/// loop, % of σ(r) ([`crate::control::DfcsParams::lvdt_noise_acceleration`]). Session 34's
/// random table 183 (a 368 kg table on a large valve, 0.063 g of Loma Prieta SLC360, its
/// stroke binding the scale): DFCS 141 % with K_p 585 V/m, 15.9 % with the LVDT's noise
/// off; predicted 128 %, measured √(141² − 15.9²) = 140 %; ATTC 7.5 %.
///
/// ```
/// use shakebench::lab::loop_noise_hint;
/// let h = loop_noise_hint(141.0, 140.0, 0.106, 15.8e-6, 585.0).unwrap_or_default();
/// assert!(h.contains("LVDT") && h.contains("--controller attc"));
/// assert!(loop_noise_hint(12.0, 2.0, 0.01, 15.8e-6, 413.0).is_none());
/// ```
pub fn loop_noise_hint(
    j2_pct: f64,
    noise_pct: f64,
    noise_m_s2: f64,
    lvdt_sigma_m: f64,
    kp_v_per_m: f64,
) -> Option<String> {
    if !(j2_pct > LINEAR_DESIGN_TARGET_PCT && noise_pct >= LOOP_NOISE_SHARE * j2_pct) {
        return None;
    }
    Some(format!(
        "J2 {j2_pct:.1} % is largely the displacement loop's own noise: the LVDT's {:.1} µm rms, fed back through K_p {kp_v_per_m:.0} V/m, moves the table by {:.1} mm/s² rms ({noise_pct:.1} % of σ(r), predicted from the fits), at the loop's high frequencies, where the record has nothing; DFCS has no filter between the LVDT and the valve, and on a weak record or a light table on a large valve that noise is its limit; the paper's ATTC filters the LVDT through its Kalman filter and closes its loop at {} Hz (`--controller attc`)",
        1e6 * lvdt_sigma_m,
        1e3 * noise_m_s2,
        crate::control::AttcSettings::default().feedback_crossover_hz
    ))
}

/// Peak slip of a block relative to the table, m, from which it is said to have slid (a
/// block that sticks creeps ≈ 3 µm in rapier's contact over a run).
pub const BLOCK_SLIP_M: f64 = 1e-3;

/// Rotation, rad, from which a block is said to have overturned (its centre past the
/// corner it pivots on is at atan(b/h) ≤ 45°; a block past 45° does not come back).
pub const BLOCK_OVERTURN_RAD: f64 = std::f64::consts::FRAC_PI_4;

/// A sentence for a run (any controller) whose free-standing block slid, rocked or
/// overturned, or `None` when it stood (or there is none). The design holds the block to
/// the table (identification restrains it, as a lab does): while it moves the table carries
/// less than that rigid mass, and each rocking impact is a jolt no feed-forward
/// anticipates. This, not the oil column, is what a moving block's run misses by: the
/// shipped block on Kobe KJM000 (whole record, fit) rocks (5.2 mrad, lifted 0.16 % of the
/// ticks) for J2 11.7 %, and at μ = 0 it slides 67 mm on the synthetic motion for J2 63.6 %,
/// where the other notes named the oil column and advised `flow,friction`.
///
/// `slip_m`, `rotation_rad` and `uplift` are the run's block series (empty without a block).
///
/// ```
/// use shakebench::lab::block_motion_hint;
/// let slid = block_motion_hint(&[0.0, 0.02, 0.067], &[0.0; 3], &[0.0; 3]).unwrap_or_default();
/// assert!(slid.contains("slid up to 67.0 mm"), "{slid}");
/// assert!(block_motion_hint(&[0.0, 2e-6], &[0.0, 1e-4], &[0.0, 0.0]).is_none());
/// ```
pub fn block_motion_hint(slip_m: &[f64], rotation_rad: &[f64], uplift: &[f64]) -> Option<String> {
    let first = *slip_m.first()?;
    let slip = slip_m.iter().fold(0.0f64, |m, s| m.max((s - first).abs()));
    let rot = rotation_rad.iter().fold(0.0f64, |m, r| m.max(r.abs()));
    let lifted = uplift.iter().filter(|u| **u > 0.5).count();
    let lifted_pct = 100.0 * lifted as f64 / uplift.len().max(1) as f64;
    let slid = slip >= BLOCK_SLIP_M;
    let what = if rot >= BLOCK_OVERTURN_RAD {
        format!(
            "the block overturned (rotation up to {:.0}°) and fell on the table: its impact swamps every metric",
            rot.to_degrees()
        )
    } else if lifted > 0 {
        format!(
            "the block rocked (up to {:.1} mrad, lifted in {lifted_pct:.2} % of the ticks){}: each impact is a jolt on the table that no feed-forward anticipates, and while it moves the table carries less than the rigid mass the design holds it as",
            1e3 * rot,
            if slid {
                format!(" and slid up to {:.1} mm", 1e3 * slip)
            } else {
                String::new()
            }
        )
    } else if slid {
        format!(
            "the block slid up to {:.1} mm: while it slides the table carries only its friction, not the rigid mass the design holds it as",
            1e3 * slip
        )
    } else {
        return None;
    };
    Some(format!(
        "{what}; no compensation takes that out (the identification restrains the block, as a lab does: see the README's block section)"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: a block's motion decides the note: a 3 µm creep and a 0.1 mrad tilt are a block
    /// that stands (none), a lifted tick is rocking, past 45° is overturning.
    #[test]
    fn a_blocks_note_says_whether_it_slid_rocked_or_overturned() {
        assert!(block_motion_hint(&[], &[], &[]).is_none());
        assert!(block_motion_hint(&[1e-3, 1e-3 + 3e-6], &[0.0, 1e-4], &[0.0, 0.0]).is_none());
        let rocked =
            block_motion_hint(&[0.0, 2.6e-3], &[0.0, 5.2e-3], &[0.0, 1.0]).unwrap_or_default();
        assert!(
            rocked.contains("rocked (up to 5.2 mrad, lifted in 50.00 %")
                && rocked.contains("slid up to 2.6 mm"),
            "{rocked}"
        );
        let over = block_motion_hint(&[0.0, 0.6], &[0.0, 1.57], &[0.0, 1.0]).unwrap_or_default();
        assert!(over.contains("overturned (rotation up to 90°)"), "{over}");
    }

    /// Why: the record's share above 35 Hz decides the hint: a 45 Hz sine is all there,
    /// a 5 Hz one none of it.
    #[test]
    fn a_sines_share_above_35_hz_is_all_or_none_of_it() {
        let fs = 4096.0;
        let sine = |f: f64| -> Vec<f64> {
            (0..8192)
                .map(|k| (std::f64::consts::TAU * f * k as f64 / fs).sin())
                .collect()
        };
        assert!(share_above_35_hz_pct(&sine(45.0), fs) > 99.0);
        assert!(share_above_35_hz_pct(&sine(5.0), fs) < 1.0);
        assert_eq!(share_above_35_hz_pct(&[1.0; 64], fs), 0.0);
    }

    /// Why: a miss above 35 Hz is put down to the record only where the record holds
    /// content there; an earthquake record's miss there (ringing, sensor noise) is not.
    #[test]
    fn a_miss_above_35_hz_is_put_down_to_the_record_only_where_it_holds_content_there() {
        let b = [0.0, 0.1, 0.1, 0.3, 99.5];
        let m = high_frequency_content_hint(99.5, &b, 99.0, Some(26.7)).expect("content");
        assert!(m.contains("above 35 Hz") && m.contains("at 26.7 Hz"), "{m}");
        assert!(high_frequency_content_hint(99.5, &b, 5.0, None).is_none());
        assert!(high_frequency_content_hint(7.5, &b, 99.0, None).is_none());
        let low = [1.0, 9.0, 1.0, 1.0, 5.0];
        assert!(high_frequency_content_hint(10.8, &low, 99.0, None).is_none());
        assert!(high_frequency_content_hint(10.0, &[], 99.0, None).is_none());
    }

    /// Why: the hint must name the band that holds the error, and only for a miss that is
    /// the table's — a run within target, or one the accelerometer makes, gets none.
    #[test]
    fn a_hint_names_the_band_of_a_miss_that_is_the_tables() {
        let h = |j2, t, b: &[f64; 5]| linear_design_hint(j2, t, b, true, None);
        let m = h(9.9, 9.8, &[1.0, 8.2, 2.0, 4.0, 1.5]).expect("2–10 Hz miss");
        assert!(
            m.contains("2–10 Hz") && m.contains("specimen's load"),
            "{m}"
        );
        let m = h(10.7, 10.8, &[1.2, 2.2, 3.0, 9.6, 2.7]).expect("column");
        assert!(m.contains("20–35 Hz") && m.contains("oil column"), "{m}");
        // Within target; partly the accelerometer's (5.3 of 10.2 %, Düzce's 7.7 of 9.6 %);
        // drift or noise bands.
        assert!(h(7.9, 7.9, &[0.5, 7.0, 2.0, 2.0, 1.0]).is_none());
        assert!(h(10.2, 5.3, &[1.5, 2.5, 3.1, 7.2, 5.9]).is_none());
        assert!(h(9.6, 7.7, &[1.2, 2.1, 2.9, 7.4, 4.8]).is_none());
        assert!(h(9.0, 9.0, &[8.5, 1.0, 1.0, 1.0, 1.0]).is_none());
        assert!(h(9.0, 9.0, &[1.0, 1.0, 1.0, 1.0, 8.5]).is_none());
        assert!(h(f64::NAN, 9.0, &[1.0, 9.0, 1.0, 1.0, 1.0]).is_none());
    }

    /// Why: a bare table has no specimen: its miss must not be put down to a specimen's
    /// load or coupled mode.
    #[test]
    fn a_bare_tables_hint_names_no_specimen() {
        for bands in [[0.4, 9.0, 2.0, 2.0, 1.0], [0.4, 1.9, 6.8, 24.5, 1.2]] {
            let m = linear_design_hint(25.5, 25.9, &bands, false, None).expect("a miss");
            assert!(!m.contains("specimen") && m.contains("table"), "{m}");
        }
    }

    /// Why: where the band that holds the miss holds a lightly damped resonance (an oil
    /// column at 5 Hz), the pressure feedback is what takes it out (flow,dp,friction 1.4 %
    /// against flow,friction's 4.8 % on the table measured); one outside the band, or too
    /// weak to matter, changes nothing.
    #[test]
    fn a_resonance_in_the_band_of_the_miss_is_named_with_the_pressure_feedback() {
        let b = [1.5, 24.2, 0.9, 0.5, 0.7];
        let m = linear_design_hint(24.3, 24.3, &b, true, Some((5.2, 5.0))).expect("a miss");
        assert!(
            m.contains("5.2 Hz") && m.contains("flow,dp,friction") && m.contains("2–10 Hz"),
            "{m}"
        );
        let plain = linear_design_hint(24.3, 24.3, &b, true, None);
        for other in [(26.7, 6.7), (5.2, 2.0)] {
            assert_eq!(linear_design_hint(24.3, 24.3, &b, true, Some(other)), plain);
        }
        // A column in the 20–35 Hz band of a miss keeps the advice of flow,friction.
        let b = [1.2, 2.2, 3.0, 9.6, 2.7];
        assert_eq!(
            linear_design_hint(10.7, 10.8, &b, true, Some((26.7, 6.7))),
            linear_design_hint(10.7, 10.8, &b, true, None)
        );
    }
}
