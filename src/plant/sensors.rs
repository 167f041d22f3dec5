//! Transducers: LVDT (actuator displacement), table accelerometer, actuator load cell,
//! and the pressure transducers a lab's actuator manifold and power unit carry (both
//! chambers, supply and return). Each adds seeded Gaussian noise, quantises to its ADC and is read with a delay of
//! whole control samples.

use crate::signal::{NoiseRng, derive_seed};
use std::collections::VecDeque;
use std::sync::Mutex;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// The control rate at which a scene's noise figures are each transducer's σ per sample,
/// Hz. At another rate the twin keeps the noise's spectral density, σ/√(f/2), which is the
/// transducer's (and the RTHS benchmark's "noise power"): see [`noise_sigma_at_rate`].
pub const NOISE_REFERENCE_RATE_HZ: f64 = 4096.0;

/// σ per sample at `rate_hz` of a white noise whose σ is `sigma_at_reference` at
/// [`NOISE_REFERENCE_RATE_HZ`]: the same density, so a controller sampling faster does not
/// see a quieter transducer, nor a slower one a noisier one. Exactly `sigma_at_reference`
/// at the reference rate.
///
/// ```
/// use shakebench::plant::noise_sigma_at_rate;
/// assert_eq!(noise_sigma_at_rate(1.6e-5, 4096.0), 1.6e-5);
/// assert!((noise_sigma_at_rate(1.6e-5, 1024.0) - 0.8e-5).abs() < 1e-18);
/// ```
pub fn noise_sigma_at_rate(sigma_at_reference: f64, rate_hz: f64) -> f64 {
    sigma_at_reference * (rate_hz / NOISE_REFERENCE_RATE_HZ).sqrt()
}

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

/// The transducers' noise streams: LVDT, accelerometer, load cell, then the pressure
/// transducers (chamber 1, chamber 2, supply, return), one seeded stream each.
#[derive(Clone, Debug)]
struct NoiseStreams([NoiseRng; 7]);

impl NoiseStreams {
    fn new(seed: u64) -> Self {
        Self(
            [
                "lvdt",
                "accelerometer",
                "load-cell",
                "pressure-1",
                "pressure-2",
                "supply-pressure",
                "return-pressure",
            ]
            .map(|n| NoiseRng::new(derive_seed(seed, n))),
        )
    }

    /// The next standard normal of every stream.
    fn draw(&mut self) -> [f64; 7] {
        let s = &mut self.0;
        [
            s[0].normal(),
            s[1].normal(),
            s[2].normal(),
            s[3].normal(),
            s[4].normal(),
            s[5].normal(),
            s[6].normal(),
        ]
    }
}

/// Ticks of noise a block drawn ahead holds.
const AHEAD_BLOCK: usize = 4096;
/// Blocks drawn ahead at most (≈ 2 s of noise at 4096 Hz).
const AHEAD_BLOCKS: usize = 2;

/// Noise drawn ahead on a thread of its own: the same streams, drawn in the same order,
/// so the numbers are those drawn in place, tick for tick.
#[derive(Debug)]
struct NoiseAhead {
    /// In a mutex only so the sensors are `Sync` (the twin is an ECS resource); locked
    /// once a block.
    rx: Mutex<Receiver<Vec<[f64; 7]>>>,
    block: Vec<[f64; 7]>,
    pos: usize,
}

impl NoiseAhead {
    /// Start drawing `streams` on a thread of its own; `None` if the system gives no
    /// thread (the caller then goes on drawing in place).
    fn start(streams: &NoiseStreams) -> Option<Self> {
        let (tx, rx): (SyncSender<Vec<[f64; 7]>>, _) = sync_channel(AHEAD_BLOCKS);
        let mut streams = streams.clone();
        // Ends when the sensors are dropped (the send fails).
        std::thread::Builder::new()
            .name("sensor-noise".into())
            .spawn(move || {
                loop {
                    let block: Vec<[f64; 7]> = (0..AHEAD_BLOCK).map(|_| streams.draw()).collect();
                    if tx.send(block).is_err() {
                        break;
                    }
                }
            })
            .ok()?;
        Some(Self {
            rx: Mutex::new(rx),
            block: Vec::new(),
            pos: 0,
        })
    }

    /// The next tick's normals; NaN if the drawing thread is gone (only a panic ends it
    /// early): the readings then come out NaN and the run's metrics refuse to be written.
    fn draw(&mut self) -> [f64; 7] {
        if self.pos == self.block.len() {
            let next = match self.rx.get_mut() {
                Ok(rx) => rx.recv().ok(),
                Err(_) => None,
            };
            self.block = next.unwrap_or_else(|| vec![[f64::NAN; 7]]);
            self.pos = 0;
        }
        self.pos += 1;
        self.block[self.pos - 1]
    }
}

/// Where the noise comes from: drawn in place, or ahead on another thread.
#[derive(Debug)]
enum Noise {
    InPlace(Box<NoiseStreams>),
    Ahead(NoiseAhead),
}

/// Sensor state: noise streams and delay line.
#[derive(Debug)]
pub struct Sensors {
    params: SensorParams,
    noise: Noise,
    line: VecDeque<Measurement>,
}

/// One step of a `bits`-bit ADC over ± `range` (in the range's unit); 0 for an ideal
/// (`bits` = 0) converter.
///
/// ```
/// use shakebench::plant::adc_lsb;
/// assert_eq!(adc_lsb(0.1, 16), 0.2 / 65536.0);
/// assert_eq!(adc_lsb(0.1, 0), 0.0);
/// ```
pub fn adc_lsb(range: f64, bits: u32) -> f64 {
    if bits == 0 {
        return 0.0;
    }
    2.0 * range / (1u64 << bits.min(52)) as f64
}

fn quantise(x: f64, range: f64, bits: u32) -> f64 {
    if bits == 0 {
        return x;
    }
    let lsb = adc_lsb(range, bits);
    ((x / lsb).round() * lsb).clamp(-range, range)
}

impl Sensors {
    pub fn new(params: SensorParams, seed: u64) -> Self {
        let line = std::iter::repeat_n(Measurement::default(), params.delay_samples).collect();
        Self {
            noise: Noise::InPlace(Box::new(NoiseStreams::new(seed))),
            params,
            line,
        }
    }

    /// From now on, draw the noise ahead on a thread of its own (a spare core while the
    /// tick loop runs): the same numbers, tick for tick, for a long run's sake.
    pub fn draw_noise_ahead(&mut self) {
        if let Noise::InPlace(streams) = &self.noise
            && let Some(ahead) = NoiseAhead::start(streams)
        {
            self.noise = Noise::Ahead(ahead);
        }
    }

    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// Sample the true values of this tick; returns what the controller reads now.
    pub fn sample(&mut self, truth: Measurement) -> Measurement {
        let z = match &mut self.noise {
            Noise::InPlace(s) => s.draw(),
            Noise::Ahead(a) => a.draw(),
        };
        let p = &self.params;
        let noisy = Measurement {
            actuator_displacement_m: quantise(
                truth.actuator_displacement_m + p.lvdt_noise_m * z[0],
                p.lvdt_range_m,
                p.adc_bits,
            ),
            table_acceleration_m_per_s2: quantise(
                truth.table_acceleration_m_per_s2 + p.accel_noise_m_per_s2 * z[1],
                p.accel_range_m_per_s2,
                p.adc_bits,
            ),
            actuator_force_n: quantise(
                truth.actuator_force_n + p.force_noise_n * z[2],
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
        for ((r, t), zi) in read.iter_mut().zip(truth_p).zip(&z[3..]) {
            *r = quantise(
                t + p.pressure_noise_pa * zi,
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

    /// Why: noise drawn ahead on another thread must be the noise drawn in place, tick for
    /// tick across block boundaries, or a run's numbers would depend on how it was run.
    #[test]
    fn noise_drawn_ahead_is_the_noise_drawn_in_place() {
        let p = SensorParams {
            lvdt_noise_m: 1.6e-5,
            accel_noise_m_per_s2: 0.02,
            force_noise_n: 20.0,
            pressure_noise_pa: 1.75e4,
            adc_bits: 16,
            delay_samples: 1,
            ..Default::default()
        };
        let (mut here, mut ahead) = (Sensors::new(p.clone(), 7), Sensors::new(p, 7));
        let truth = |k: usize| Measurement {
            actuator_displacement_m: 1e-3 * (k as f64 * 0.01).sin(),
            table_acceleration_m_per_s2: (k as f64 * 0.02).cos(),
            actuator_force_n: 100.0,
            pressure_1_pa: 1.1e7,
            pressure_2_pa: 0.9e7,
            supply_pressure_pa: 2.07e7,
            return_pressure_pa: 3.4e5,
        };
        for k in 0..1000 {
            assert_eq!(here.sample(truth(k)), ahead.sample(truth(k)), "tick {k}");
        }
        ahead.draw_noise_ahead();
        ahead.draw_noise_ahead(); // a second call changes nothing
        for k in 1000..1000 + 3 * AHEAD_BLOCK + 17 {
            assert_eq!(here.sample(truth(k)), ahead.sample(truth(k)), "tick {k}");
        }
    }

    /// Quantisation rounds to the LSB and clips at the range.
    #[test]
    fn quantise_rounds_and_clips() {
        let lsb = 0.2 / 65536.0;
        assert!((quantise(1.3 * lsb, 0.1, 16) - lsb).abs() < 1e-15);
        assert_eq!(quantise(5.0, 0.1, 16), 0.1);
    }

    /// A moving reading's quantisation error is uniform over one step, σ = LSB/√12: the
    /// least noise a moving LVDT shows, which a still one may hide (lab::measure_rest_noise).
    #[test]
    fn a_moving_readings_quantisation_noise_is_a_step_over_root_twelve() {
        let (range, bits) = (0.1, 12);
        let lsb = adc_lsb(range, bits);
        let err: Vec<f64> = (0..20_000)
            .map(|k| {
                let x = 0.05 * (k as f64 * 1.234e-3).sin();
                quantise(x, range, bits) - x
            })
            .collect();
        let sigma = (err.iter().map(|e| e * e).sum::<f64>() / err.len() as f64).sqrt();
        let want = lsb / 12f64.sqrt();
        assert!(
            (sigma / want - 1.0).abs() < 0.03,
            "σ {sigma:.3e} against {want:.3e}"
        );
    }
}
