//! Transducers: LVDT (actuator displacement), table accelerometer, actuator load cell,
//! and the pressure transducers a lab's actuator manifold and power unit carry (both
//! chambers, supply and return). Each adds seeded Gaussian noise, quantises to its ADC and is read with a delay of
//! whole control samples.

use crate::signal::{NoiseRng, derive_seed};
use std::collections::VecDeque;

/// Transducer parameters; zero noise, zero LSB and zero delay make an ideal sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorParams {
    pub lvdt_noise_m: f64,
    pub lvdt_range_m: f64,
    pub accel_noise_m_per_s2: f64,
    pub accel_range_m_per_s2: f64,
    pub force_noise_n: f64,
    pub force_range_n: f64,
    /// Pressure transducers (chambers, supply, return): noise σ and ± range, Pa.
    pub pressure_noise_pa: f64,
    pub pressure_range_pa: f64,
    /// ADC resolution (0 = ideal, no quantisation or clipping).
    pub adc_bits: u32,
    pub delay_samples: usize,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            lvdt_noise_m: 0.0,
            lvdt_range_m: 0.1,
            accel_noise_m_per_s2: 0.0,
            accel_range_m_per_s2: 98.1,
            force_noise_n: 0.0,
            force_range_n: 3e4,
            pressure_noise_pa: 0.0,
            pressure_range_pa: 3.5e7,
            adc_bits: 0,
            delay_samples: 0,
        }
    }
}

/// One control sample of the transducers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measurement {
    /// Actuator displacement (table relative to base), m.
    pub actuator_displacement_m: f64,
    /// Absolute table acceleration, m/s².
    pub table_acceleration_m_per_s2: f64,
    /// Actuator force, N.
    pub actuator_force_n: f64,
    /// Chamber pressures, Pa.
    pub pressure_1_pa: f64,
    pub pressure_2_pa: f64,
    /// Supply and return pressures at the valve, Pa.
    pub supply_pressure_pa: f64,
    pub return_pressure_pa: f64,
}

/// Sensor state: noise streams and delay line.
#[derive(Clone, Debug)]
pub struct Sensors {
    params: SensorParams,
    lvdt: NoiseRng,
    accel: NoiseRng,
    force: NoiseRng,
    /// Chamber 1, chamber 2, supply, return.
    pressure: [NoiseRng; 4],
    line: VecDeque<Measurement>,
}

fn quantise(x: f64, range: f64, bits: u32) -> f64 {
    if bits == 0 {
        return x;
    }
    let lsb = 2.0 * range / (1u64 << bits.min(52)) as f64;
    ((x / lsb).round() * lsb).clamp(-range, range)
}

impl Sensors {
    pub fn new(params: SensorParams, seed: u64) -> Self {
        let line = std::iter::repeat_n(Measurement::default(), params.delay_samples).collect();
        Self {
            lvdt: NoiseRng::new(derive_seed(seed, "lvdt")),
            accel: NoiseRng::new(derive_seed(seed, "accelerometer")),
            force: NoiseRng::new(derive_seed(seed, "load-cell")),
            pressure: [
                "pressure-1",
                "pressure-2",
                "supply-pressure",
                "return-pressure",
            ]
            .map(|n| NoiseRng::new(derive_seed(seed, n))),
            params,
            line,
        }
    }

    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// Sample the true values of this tick; returns what the controller reads now.
    pub fn sample(&mut self, truth: Measurement) -> Measurement {
        let p = &self.params;
        let noisy = Measurement {
            actuator_displacement_m: quantise(
                truth.actuator_displacement_m + p.lvdt_noise_m * self.lvdt.normal(),
                p.lvdt_range_m,
                p.adc_bits,
            ),
            table_acceleration_m_per_s2: quantise(
                truth.table_acceleration_m_per_s2 + p.accel_noise_m_per_s2 * self.accel.normal(),
                p.accel_range_m_per_s2,
                p.adc_bits,
            ),
            actuator_force_n: quantise(
                truth.actuator_force_n + p.force_noise_n * self.force.normal(),
                p.force_range_n,
                p.adc_bits,
            ),
            pressure_1_pa: 0.0,
            pressure_2_pa: 0.0,
            supply_pressure_pa: 0.0,
            return_pressure_pa: 0.0,
        };
        let truth_p = [
            truth.pressure_1_pa,
            truth.pressure_2_pa,
            truth.supply_pressure_pa,
            truth.return_pressure_pa,
        ];
        let mut read = [0.0; 4];
        for ((r, t), rng) in read.iter_mut().zip(truth_p).zip(self.pressure.iter_mut()) {
            *r = quantise(
                t + p.pressure_noise_pa * rng.normal(),
                p.pressure_range_pa,
                p.adc_bits,
            );
        }
        let noisy = Measurement {
            pressure_1_pa: read[0],
            pressure_2_pa: read[1],
            supply_pressure_pa: read[2],
            return_pressure_pa: read[3],
            ..noisy
        };
        if p.delay_samples == 0 {
            return noisy;
        }
        self.line.push_back(noisy);
        self.line.pop_front().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// LVDT noise must have the stated σ, and the delay must be whole samples.
    #[test]
    fn lvdt_noise_sigma_and_delay() {
        let p = SensorParams {
            lvdt_noise_m: 1.6e-5,
            delay_samples: 1,
            ..Default::default()
        };
        let mut s = Sensors::new(p, 11);
        let n = 100_000;
        let mut sum2 = 0.0;
        let first = s.sample(Measurement {
            actuator_displacement_m: 1.0,
            ..Default::default()
        });
        assert_eq!(first.actuator_displacement_m, 0.0, "delayed by one sample");
        let second = s.sample(Measurement::default());
        assert!(
            (second.actuator_displacement_m - 1.0).abs() < 1e-3,
            "the 1.0 comes out next"
        );
        for _ in 0..n {
            let m = s.sample(Measurement::default());
            sum2 += m.actuator_displacement_m.powi(2);
        }
        let sigma = (sum2 / n as f64).sqrt();
        assert!((sigma - 1.6e-5).abs() / 1.6e-5 < 0.02, "{sigma}");
    }

    /// Quantisation rounds to the LSB and clips at the range.
    #[test]
    fn quantise_rounds_and_clips() {
        let lsb = 0.2 / 65536.0;
        assert!((quantise(1.3 * lsb, 0.1, 16) - lsb).abs() < 1e-15);
        assert_eq!(quantise(5.0, 0.1, 16), 0.1);
    }
}
