//! Servo-valve electronics: command saturation, DAC quantisation, dead time.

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
}

impl Default for ValveParams {
    fn default() -> Self {
        Self {
            limit_v: 10.0,
            dac_lsb_v: 0.0,
            dead_ticks: 0,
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
        };
        assert_eq!(p.condition(12.0), 10.0);
        assert_eq!(p.condition(0.26), 0.5);
        assert_eq!(p.condition(f64::NAN), 0.0);
    }
}
