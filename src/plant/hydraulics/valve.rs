//! Servo-valve electronics: command saturation, DAC quantisation (its codes rounded, or
//! written with first-order error feedback), dead time.

use std::collections::VecDeque;

/// Valve electronics parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct ValveParams {
    /// ± command limit, V.
    pub limit_v: f64,
    /// DAC step, V (0 = ideal).
    pub dac_lsb_v: f64,
    /// Transport delay in control ticks.
    pub dead_ticks: usize,
    /// Write each code with the last code's rounding error fed back (first-order noise
    /// shaping, see [`ValveParams::code`]); else round each command on its own.
    pub error_feedback: bool,
}

impl Default for ValveParams {
    fn default() -> Self {
        Self {
            limit_v: 10.0,
            dac_lsb_v: 0.0,
            dead_ticks: 0,
            error_feedback: true,
        }
    }
}

impl ValveParams {
    /// Saturate and quantise a command (V). NaN becomes 0 V (a safe valve null).
    pub fn condition(&self, u: f64) -> f64 {
        if !u.is_finite() {
            return 0.0;
        }
        let u = u.clamp(-self.limit_v, self.limit_v);
        if self.dac_lsb_v > 0.0 {
            (u / self.dac_lsb_v).round() * self.dac_lsb_v
        } else {
            u
        }
    }

    /// The command the DAC puts out for `u` (V) this tick. With error feedback the last
    /// code's rounding error `carried` (V) is taken off first, v = u − ε_{k−1}, and the
    /// new one kept, ε_k = Q(v) − v, so the output is u + ε_k − ε_{k−1}: the rounding
    /// error passes through 1 − z⁻¹, which at f ≪ fs scales it by 2·sin(πf/fs) (0.04 at
    /// the 27 Hz oil column of a 4096 Hz loop) and the sum of the output's error stays
    /// within half a step. Why: a smooth feed-forward rounded sample by sample leaves an
    /// error that follows the command, concentrated where the table answers: with a
    /// 12-bit DAC (4.9 mV) plain ATTC tracked Kobe at 6.8 % instead of 2.5 %, with 10 bits
    /// at 28.6 % (DFCS, whose LVDT noise dithers its command, 15.4 %), with 8 bits at
    /// 146 %. A saturated code carries no error (the valve's stop is no rounding).
    pub fn code(&self, u: f64, carried: &mut f64) -> f64 {
        if !(self.error_feedback && self.dac_lsb_v > 0.0 && u.is_finite()) {
            *carried = 0.0;
            return self.condition(u);
        }
        let v = u - *carried;
        let y = self.condition(v);
        let e = y - v;
        *carried = if e.abs() <= self.dac_lsb_v { e } else { 0.0 };
        y
    }
}

/// A delay line of whole control ticks.
#[derive(Clone, Debug)]
pub struct DeadTime {
    buf: VecDeque<f64>,
}

impl DeadTime {
    pub fn new(ticks: usize) -> Self {
        Self {
            buf: std::iter::repeat_n(0.0, ticks).collect(),
        }
    }

    /// Push this tick's value, get the one from `ticks` ago.
    pub fn push(&mut self, u: f64) -> f64 {
        if self.buf.is_empty() {
            return u;
        }
        self.buf.push_back(u);
        self.buf.pop_front().unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dead time must delay by exactly its tick count.
    #[test]
    fn dead_time_delays_by_whole_ticks() {
        let mut d = DeadTime::new(3);
        let out: Vec<f64> = (1..=6).map(|i| d.push(i as f64)).collect();
        assert_eq!(out, vec![0.0, 0.0, 0.0, 1.0, 2.0, 3.0]);
    }

    /// Saturation and quantisation bound the command; NaN is nulled.
    #[test]
    fn condition_saturates_quantises_and_nulls_nan() {
        let p = ValveParams {
            limit_v: 10.0,
            dac_lsb_v: 0.5,
            dead_ticks: 0,
            error_feedback: false,
        };
        assert_eq!(p.condition(12.0), 10.0);
        assert_eq!(p.condition(0.26), 0.5);
        assert_eq!(p.condition(f64::NAN), 0.0);
    }

    /// First-order noise shaping, analytically: the output's error is ε_k − ε_{k−1}, so
    /// its running sum never leaves ±½ step (a constant 0.3-step command averages to 0.3
    /// steps, where rounding writes 0 for ever); on a slow sine the error's share at
    /// 27 Hz of a 4096 Hz loop falls by at least 10× against rounding; saturation carries
    /// no error into the next code.
    #[test]
    fn error_feedback_keeps_the_dacs_error_summing_to_within_half_a_step() {
        let lsb = 20.0 / 4096.0;
        let shaped = ValveParams {
            limit_v: 10.0,
            dac_lsb_v: lsb,
            dead_ticks: 0,
            error_feedback: true,
        };
        let rounded = ValveParams {
            error_feedback: false,
            ..shaped.clone()
        };
        let mut e = 0.0;
        let mut sum = 0.0;
        for _ in 0..10_000 {
            let y = shaped.code(0.3 * lsb, &mut e);
            assert!((y / lsb - (y / lsb).round()).abs() < 1e-9, "a DAC code");
            sum += y - 0.3 * lsb;
            assert!(sum.abs() <= 0.5 * lsb + 1e-15, "{sum}");
        }
        let mut e = 0.0;
        assert_eq!(rounded.code(0.3 * lsb, &mut e), 0.0);
        // The error's content at 27 Hz: a 1.3 Hz, 2.8 V sine over 8 s at 4096 Hz.
        let fs = 4096.0;
        let n = 8 * 4096;
        let at_27 = |p: &ValveParams| {
            let mut e = 0.0;
            let (mut re, mut im) = (0.0, 0.0);
            for k in 0..n {
                let t = k as f64 / fs;
                let u = 2.8 * (std::f64::consts::TAU * 1.3 * t).sin();
                let err = p.code(u, &mut e) - u;
                let w = std::f64::consts::TAU * 27.0 * t;
                re += err * w.cos();
                im += err * w.sin();
            }
            (re * re + im * im).sqrt()
        };
        let (s, r) = (at_27(&shaped), at_27(&rounded));
        assert!(s < 0.1 * r, "shaped {s:e}, rounded {r:e}");
        let mut e = 0.0;
        assert_eq!(shaped.code(25.0, &mut e), 10.0);
        assert_eq!(e, 0.0);
        assert_eq!(shaped.code(f64::NAN, &mut e), 0.0);
    }
}
