//! The identification protocol: one set of parameters, named once, used by `bench
//! identify` (its defaults) and by every design made inside `run`, `tf`, `compare`,
//! `report` and `sweep`, so that a design from an identification file equals the design
//! made internally.
//!
//! Why the numbers are what they are (README, "Identification protocol"):
//! * period 16 s → 0.0625 Hz lines: a 2 %-damped 3 Hz specimen mode has a half-power
//!   bandwidth of 2ζf = 0.12 Hz, so about two lines fall inside it; 8 s periods
//!   (0.125 Hz) leave one and the fit invents the damping;
//! * 64 s: one period discarded (≥ 10 s of start-up transient: the 3 Hz, 2 % mode decays
//!   with τ = 1/(ζω) ≈ 2.7 s), three averaged;
//! * 0.25 V rms over 0.1–200 Hz ([`PLAIN_AMPLITUDE_V`]): coherence ≥ 0.9 over the design
//!   band on the default table with the LVDT's 16 µm noise, and a load on the valve no
//!   heavier than a test's: white valve drive rings the oil column, and at 0.5 V the table
//!   moved at ≈ 0.5 g rms, so the square-root flow linearised the valve under a load
//!   pressure no record puts on it (against the linear twin, the bare table's fitted gain
//!   1.1–2.5 % low outside the column and 10 % low across 20–30 Hz, against 0.6–1.4 % off
//!   and 6 % low at 0.25 V); a design with the flow
//!   linearisation, which takes the square root out, keeps 0.5 V
//!   ([`COMPENSATED_AMPLITUDE_V`]);
//! * the lines up to 5 Hz driven 8 × harder ([`PLAIN_EMPHASIS_BELOW_HZ`],
//!   [`PLAIN_EMPHASIS_GAIN`]; a plain design only): a record drives the valve hard and
//!   slowly, and the valve's opening sets how much the oil column and the specimen's
//!   coupled modes are damped; the lines above 5 Hz keep the flat drive's level;
//! * centring loop K_p = 20 V/m: crossover ≈ 0.26 Hz, below the fit band (0.3–100 Hz),
//!   holds the open loop's integrator without shaping the measured lines.

use crate::control::{
    Compensated, Compensation, CompensationPreview, Controller, DpParams, FlowParams,
    FrictionFeedforward, FrictionParams,
};
use crate::ident::{
    ExcitationLoop, ExcitationLoopParams, ExcitationParams, Frf, estimate_frf, periodic_random,
};
use crate::plant::{Fidelity, Twin, TwinInit, adc_lsb};
use crate::scene::SceneParams;
use crate::signal::{derive_seed, next_fast_len};
use crate::sim::{RunData, RunInputs, run};
use serde::Serialize;

use super::LabError;
use super::flow_design::{FlowIdentification, LoadPressureFrf, OilColumn};

/// The identification of a run with seed `s` uses the twin seeded `s + IDENT_SEED_OFFSET`
/// (sensor noise independent of the run's own).
pub const IDENT_SEED_OFFSET: u64 = 1000;
/// The LVDT noise measurement at rest uses the twin seeded `s + LVDT_SEED_OFFSET`.
pub const LVDT_SEED_OFFSET: u64 = 2000;

/// The protocol's excitation for a plain design (no compensation), V rms. Why (session
/// 36): the fits are the valve linearised at the identification's own load, and 0.5 V of
/// white drive put ≈ 0.5 g rms on the shipped table, most of it the ringing oil column,
/// more than the records do; at 0.25 V plain ATTC gained on 15 of the 18 shared 40 s
/// cases (Kobe KJM000 bare 3.35 → 3.04 %; level on one, ≤ 0.03 up on two), DFCS on 17,
/// and with a 1 µm LVDT ATTC came out ahead of DFCS on all 18 at its default loop (5 level
/// or behind at 0.5 V).
/// On the shipped table the LVDT's coherence still passes (below 0.25 V it fails: 0.877 of
/// the lines ≥ 0.8 at 0.125 V, limit 0.9), and where it fails the level steps up.
pub const PLAIN_AMPLITUDE_V: f64 = 0.25;
/// The protocol's excitation for a design with the flow linearisation (`--compensation
/// flow…`), V rms: its law takes out the square root the level biased (at 0.25 V flow,dp
/// and flow,friction moved by ≤ 0.03 points on the 18 shared 40 s cases), and its chain
/// (oil-column test, the law's timing, the pressure feedback with it) was built and
/// measured at 0.5 V. Without flow (dp or friction alone) the square root is there and the
/// plain level serves (dp alone lower on 15 of the 18 at 0.25 V, friction alone on 15).
pub const COMPENSATED_AMPLITUDE_V: f64 = 0.5;
/// The valve command's full scale, V: no excitation line may be driven past it.
pub const VALVE_FULL_SCALE_V: f64 = 10.0;

/// The plain protocol's emphasis corner, Hz: the lines up to it are driven
/// [`PLAIN_EMPHASIS_GAIN`] × harder than the rest. Why (session 37): the fits are the
/// valve linearised under the identification's own drive, and a flat 0.25 V drive is
/// nothing like a record's. A record scaled to fit drives the valve with 0.1–0.5
/// V/√Hz below 2 Hz and 0.03–0.2 V/√Hz at 2–5 Hz (the table's velocity: 66 of the 76 mm of
/// stroke), and with 0.0004–0.006 V/√Hz at 10–20 Hz; the flat drive is 0.018 V/√Hz
/// everywhere, 0.22 V of its 0.25 V rms above 50 Hz. The valve's flow-pressure
/// coefficient grows with its opening, and with it the damping of the oil column and of
/// the specimen's coupled modes, so the flat drive's fits invert a table that answers
/// 1–2 % more at 0.5–2 Hz and a coupled mode less damped than under a record. The
/// emphasised drive (0.14 V/√Hz below 5 Hz, the same 0.018 above) opens the valve as a
/// record does and keeps the lines above 5 Hz, the LVDT's coherence there and the oil
/// column's load as they were. Measured: plain ATTC lower on all 18 shared 40 s cases
/// (Kobe KJM000 bare 3.04 → 2.87 %, 3story 6.36 → 6.15 %) and on all 63 whole-record cases
/// of the 21 unseen records (1story mean −0.45 points, Manjil T 1story 11.57 → 10.51 %);
/// corner 2, 5, 10 Hz and gains 4, 8, 16 measured (README).
pub const PLAIN_EMPHASIS_BELOW_HZ: f64 = 5.0;
/// The plain protocol's emphasis gain (amplitude factor, ×8 = +18 dB) on the lines up to
/// [`PLAIN_EMPHASIS_BELOW_HZ`]. A design with the flow linearisation keeps the flat drive:
/// its law takes out the square root whose linearisation the drive sets, and its chain was
/// built and measured on the flat drive.
pub const PLAIN_EMPHASIS_GAIN: f64 = 8.0;

/// Identification settings; `Default` is the protocol a plain design uses
/// ([`IdentifyOptions::for_run`] every design's).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IdentifyOptions {
    /// Excited band, Hz.
    pub band_hz: (f64, f64),
    /// Length of the excitation, s (whole periods).
    pub duration_s: f64,
    /// Period of the periodic random excitation, s (line spacing = 1/period).
    pub period_s: f64,
    /// Excitation level, V rms: the rms of a flat drive over the band with the lines'
    /// base amplitude (the lines up to [`Self::emphasis_below_hz`] have
    /// [`Self::emphasis_gain`] × it, so the drive's own rms is higher).
    pub amplitude_v: f64,
    /// The excitation's emphasis corner, Hz (0: a flat drive).
    pub emphasis_below_hz: f64,
    /// Amplitude factor of the lines up to the corner (1: a flat drive).
    pub emphasis_gain: f64,
    /// Realisations of the excitation (independent random phases), each run for
    /// `duration_s` with its own start-up discarded; the FRFs are their mean. One
    /// realisation's FRF carries the table's periodic nonlinear distortion, which every
    /// period repeats (the coherence cannot show it, averaging periods cannot remove it);
    /// across realisations it scatters like noise and the mean is the best linear
    /// approximation (Pintelon & Schoukens, *System Identification*, ch. 3).
    pub realizations: usize,
    /// Centring loop gain, V/m.
    pub loop_kp_v_per_m: f64,
    /// The run seed this identification belongs to (see [`IDENT_SEED_OFFSET`]).
    pub seed: u64,
    /// Compensations closed around the centring loop while identifying: a design with
    /// `--compensation` inverts the plant as the compensation shapes it.
    pub compensation: Compensation,
    /// The pressure-feedback design (with `compensation.dp`). [`identify`] closes it
    /// around the centring loop when given (on the load pressure's deviation from the flow
    /// law's preview of it, the whole load pressure without flow);
    /// [`crate::lab::identify_compensated`] records it but
    /// identifies open, as the design inverts the plant the run's deviation feedback
    /// leaves as it is.
    pub dp: Option<DpParams>,
    /// The friction feed-forward's design (with `compensation.friction`; identification
    /// itself runs without it: it needs a reference).
    pub friction: Option<FrictionParams>,
    /// Where the centring loop holds the piston while identifying, m from mid stroke (the
    /// oil-column test identifies off mid stroke).
    pub offset_m: f64,
    /// Where a plain identification is repeated off mid stroke, share of the measured
    /// stroke (0: mid stroke only; see [`super::trajectory`]).
    pub off_centre_share: f64,
    /// The oil-column test's result (with `compensation.flow`; made after this
    /// identification, stored with it).
    pub oil_column: Option<OilColumn>,
    /// The timed flow law to identify with (with `compensation.flow`; none: the plain
    /// division, as a first identification runs).
    #[serde(skip)]
    pub flow: Option<FlowIdentification>,
    /// The most the flow chain identifies a second-order spool's law at, V rms (`None`:
    /// [`super::compensated_ident::SECOND_ORDER_SPOOL_MAX_LEVEL_V`]). The level adaptation raises it where
    /// the coherence gates fail at the chain's level (see [`super::identify_adapted`]).
    #[serde(skip)]
    pub spool_level_cap_v: Option<f64>,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self {
            band_hz: (0.1, 200.0),
            duration_s: 64.0,
            period_s: 16.0,
            amplitude_v: PLAIN_AMPLITUDE_V,
            emphasis_below_hz: PLAIN_EMPHASIS_BELOW_HZ,
            emphasis_gain: PLAIN_EMPHASIS_GAIN,
            realizations: 1,
            loop_kp_v_per_m: 20.0,
            seed: 1,
            compensation: Compensation::NONE,
            dp: None,
            friction: None,
            offset_m: 0.0,
            off_centre_share: super::OFF_CENTRE_STROKE_SHARE,
            oil_column: None,
            flow: None,
            spool_level_cap_v: None,
        }
    }
}

impl IdentifyOptions {
    /// The plain protocol for a run with `seed`.
    pub fn for_seed(seed: u64) -> Self {
        Self {
            seed,
            ..Self::default()
        }
    }

    /// The protocol for a run with `seed` designed with `compensation`: with the flow
    /// linearisation a flat drive at [`COMPENSATED_AMPLITUDE_V`], without it
    /// [`PLAIN_AMPLITUDE_V`] with the plain emphasis ([`PLAIN_EMPHASIS_GAIN`] up to
    /// [`PLAIN_EMPHASIS_BELOW_HZ`]).
    pub fn for_run(seed: u64, compensation: Compensation) -> Self {
        let plain = Self::for_seed(seed);
        if compensation.flow {
            Self {
                compensation,
                amplitude_v: COMPENSATED_AMPLITUDE_V,
                emphasis_below_hz: 0.0,
                emphasis_gain: 1.0,
                ..plain
            }
        } else {
            Self {
                compensation,
                ..plain
            }
        }
    }

    /// The protocol on a table whose control loop runs at `fs` Hz: its band ends at the
    /// Nyquist frequency where that is below the protocol's 200 Hz. Why: at
    /// `control_rate_hz` below 400 Hz every design was refused with "--band-hz: upper edge
    /// 200 Hz is above the Nyquist frequency", an option nobody had given (at 400 Hz,
    /// where the band just fits, plain ATTC tracks Kobe at 2.4 %).
    pub fn within_nyquist(mut self, fs: f64) -> Self {
        self.band_hz.1 = self.band_hz.1.min(0.5 * fs);
        self
    }

    /// Whether the drive is emphasised below a corner (not flat).
    pub fn is_emphasised(&self) -> bool {
        self.emphasis_gain != 1.0 && self.emphasis_below_hz > 0.0
    }

    /// The rms-equivalent level the emphasised lines are driven at, V (the level itself
    /// where no line is emphasised harder than the rest).
    pub fn emphasised_v(&self) -> f64 {
        self.amplitude_v * self.emphasis_gain.max(1.0)
    }

    /// Check every option's range before anything is allocated.
    pub fn validate(&self, fs: f64) -> Result<(), LabError> {
        let bad = |s: String| Err(LabError::InvalidInput(s));
        let (lo, hi) = self.band_hz;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
            return bad(format!("--band-hz {lo}:{hi}: expected 0 ≤ LO < HI in Hz"));
        }
        if hi > 0.5 * fs {
            return bad(format!(
                "--band-hz: upper edge {hi} Hz is above the Nyquist frequency {} Hz",
                0.5 * fs
            ));
        }
        if !(self.period_s.is_finite() && (0.5..=600.0).contains(&self.period_s)) {
            return bad(format!(
                "--period {} s: must be within 0.5 … 600 s (the line spacing is 1/period)",
                self.period_s
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s <= 3600.0) {
            return bad(format!(
                "--duration {} s: must be ≤ 3600 s",
                self.duration_s
            ));
        }
        // Shorter runs are extended to the discarded start-up plus two averaged periods.
        if self.duration_s < 2.0 * self.period_s {
            return bad(format!(
                "--duration {} s must hold at least two periods of {} s",
                self.duration_s, self.period_s
            ));
        }
        if !(self.amplitude_v.is_finite()
            && self.amplitude_v > 0.0
            && self.amplitude_v <= VALVE_FULL_SCALE_V)
        {
            return bad(format!(
                "--amplitude-v {}: must be > 0 and ≤ 10 V (the valve's full scale)",
                self.amplitude_v
            ));
        }
        let (ef, eg) = (self.emphasis_below_hz, self.emphasis_gain);
        if !(ef.is_finite() && ef >= 0.0 && eg.is_finite() && eg > 0.0 && eg <= MAX_EMPHASIS_GAIN) {
            return bad(format!(
                "--emphasis {ef}:{eg}: expected HZ ≥ 0 and 0 < GAIN ≤ {MAX_EMPHASIS_GAIN} (an amplitude factor on the lines up to HZ; 0:1 is a flat drive)"
            ));
        }
        if self.emphasised_v() > VALVE_FULL_SCALE_V {
            return bad(format!(
                "--amplitude-v {} with --emphasis {ef}:{eg}: the emphasised lines would be driven at {} V rms-equivalent, beyond the valve's 10 V full scale",
                self.amplitude_v,
                self.emphasised_v()
            ));
        }
        if !(1..=MAX_REALIZATIONS).contains(&self.realizations)
            || self.duration_s * self.realizations as f64 > 3600.0
        {
            return bad(format!(
                "--realizations {}: must be from 1 to {MAX_REALIZATIONS}, with --duration × --realizations ≤ 3600 s",
                self.realizations
            ));
        }
        if !(self.off_centre_share.is_finite()
            && (0.0..=MAX_OFF_CENTRE_SHARE).contains(&self.off_centre_share))
        {
            return bad(format!(
                "--off-centre {}: must be from 0 (mid stroke only) to {MAX_OFF_CENTRE_SHARE} of the stroke (beyond it the drive would take the piston into the end stops)",
                self.off_centre_share
            ));
        }
        if !(self.loop_kp_v_per_m.is_finite() && self.loop_kp_v_per_m > 0.0) {
            return bad(format!(
                "--loop-kp {}: must be a finite gain > 0 V/m",
                self.loop_kp_v_per_m
            ));
        }
        Ok(())
    }
}

/// Result of an identification run.
pub struct Identification {
    pub frf: Frf,
    /// Valve command (V) → measured load pressure P_L (Pa), on the FRF's lines.
    pub valve_to_load_pressure: Vec<num_complex::Complex64>,
    pub coherence_load_pressure: Vec<f64>,
    pub data: RunData,
    pub excitation: Vec<f64>,
    pub period: usize,
    /// Periods per realisation (the excitation holds `options.realizations` of them
    /// one after the other), of which the first `skip_periods` are discarded.
    pub periods: usize,
    pub skip_periods: usize,
    pub options: IdentifyOptions,
    pub fidelity: Fidelity,
}

impl Identification {
    /// The valve command → load pressure FRF, on the FRF's lines.
    pub fn load_pressure(&self) -> LoadPressureFrf {
        LoadPressureFrf {
            valve_to_load_pressure: self.valve_to_load_pressure.clone(),
            coherence: self.coherence_load_pressure.clone(),
        }
    }

    /// FRF line spacing, Hz.
    pub fn resolution_hz(&self, fs: f64) -> f64 {
        fs / self.period as f64
    }
}

/// Most realisations one identification averages.
pub const MAX_REALIZATIONS: usize = 16;
/// Largest `--off-centre` share of the stroke: the emphasised drive moves the piston by
/// up to about a fifth of the stroke either side of where it is held.
pub const MAX_OFF_CENTRE_SHARE: f64 = 0.6;
/// Largest `--emphasis` gain: ×64 (+36 dB) on the lines below the corner.
pub const MAX_EMPHASIS_GAIN: f64 = 64.0;

/// Start-up transient discarded before averaging, s.
pub const SETTLE_S: f64 = 10.0;

/// How samples are aligned in the FRFs (stored in the file).
pub const ALIGNMENT: &str = "u[k] is the valve command computed at tick k and held (ZOH) over \
[kT,(k+1)T); outputs[k] are the transducer readings at tick k, i.e. the plant state at t=kT \
before u[k] acts (linear plant: no sensor delay; nonlinear plant: sensor_delay_samples more). \
The FRFs are therefore the ZOH-discretised open loop from command to reading.";

/// Excite the twin under the centring loop and estimate the open-loop FRFs.
///
/// ```no_run
/// use shakebench::lab::{Fidelity, IdentifyOptions, identify};
/// let (p, _) = shakebench::scene::load_scene("jhu", "1story", &[])?;
/// let id = identify(&p, Fidelity::Nonlinear, &IdentifyOptions::for_seed(1))?;
/// println!("{} lines from {} periods", id.frf.frequency_hz.len(), id.periods);
/// # Ok::<(), shakebench::lab::LabError>(())
/// ```
pub fn identify(
    p: &SceneParams,
    fidelity: Fidelity,
    o: &IdentifyOptions,
) -> super::LabResult<Identification> {
    let fs = p.control_rate_hz;
    o.validate(fs)?;
    let seed = o.seed.wrapping_add(IDENT_SEED_OFFSET);
    let period = next_fast_len((o.period_s * fs).round() as usize);
    // Discard whole periods covering at least SETTLE_S of start-up transient (a 2 %-damped
    // 3 Hz specimen mode decays with τ ≈ 2.7 s), then average at least two more.
    let skip_periods = ((SETTLE_S * fs) / period as f64).ceil().max(1.0) as usize;
    let periods = ((o.duration_s * fs) as usize / period).max(skip_periods + 2);
    let exc = ExcitationParams {
        fs_hz: fs,
        period,
        periods,
        band_lo_hz: o.band_hz.0,
        band_hi_hz: o.band_hz.1,
        rms_v: o.amplitude_v,
        emphasis_below_hz: o.emphasis_below_hz,
        emphasis_gain: o.emphasis_gain,
        seed: seed.wrapping_add(0x5eed),
    };
    // Realisation 0 is the protocol's excitation; each further one has its own phases.
    let r: Vec<f64> = (0..o.realizations.max(1))
        .flat_map(|j| {
            periodic_random(&ExcitationParams {
                seed: if j == 0 {
                    exc.seed
                } else {
                    derive_seed(exc.seed, &format!("realization-{j}"))
                },
                ..exc.clone()
            })
        })
        .collect();
    let ticks = r.len() as u64;
    // A free-standing block is identified held to the table (a rigid added mass), as
    // identification at an amplitude below its sliding and rocking thresholds sees it: the
    // protocol's excitation would rock it (≈ 0.5 g RMS at the table).
    let held = p.with_block_held();
    let mut twin = Twin::new(
        &held,
        &TwinInit {
            fidelity,
            seed,
            fixed_leading: 0,
        },
    )?;
    twin.draw_noise_ahead();
    let ctrl = compensated(
        Box::new(ExcitationLoop::new(
            ExcitationLoopParams {
                kp_v_per_m: o.loop_kp_v_per_m,
                offset_m: o.offset_m,
                // Reached well inside the discarded start-up.
                offset_ramp_ticks: (0.4 * SETTLE_S * fs) as u64,
            },
            r.clone(),
        )),
        o.compensation,
        o.dp.clone(),
        None,
        o.flow.as_ref().map(|f| f.params.clone()),
        CompensationPreview {
            load_pressure_pa: o
                .flow
                .as_ref()
                .map(|f| f.preview(&r, fs))
                .unwrap_or_default(),
            ..CompensationPreview::default()
        },
    );
    let zeros = vec![0.0; r.len()];
    let (data, _) = run(
        RunInputs {
            twin,
            controller: ctrl,
            fs_hz: fs,
            reference_acceleration: zeros.clone(),
            reference_velocity: zeros.clone(),
            reference_displacement: zeros,
            ticks,
            profile: false,
            interlocks: None,
            interrupt: None,
        },
        |_, _, _| {},
    )?;
    // The FRFs are from the command the outer loop computes (what a design inverts); with
    // a compensation on, the valve gets that command compensated.
    let outer: Vec<f64> = if o.compensation.is_none() {
        data.valve_command.clone()
    } else {
        data.command_feedforward
            .iter()
            .zip(&data.command_feedback)
            .map(|(a, b)| a + b)
            .collect()
    };
    // The same estimator on the load-pressure reading (the displacement slot carries it).
    let p_l = data.load_pressure_measured();
    let len = period * periods;
    let n = o.realizations.max(1);
    if [
        &outer,
        &p_l,
        &data.table_acceleration,
        &data.actuator_displacement,
    ]
    .iter()
    .any(|v| v.len() < n * len)
    {
        return Err(LabError::Design(format!(
            "the identification run recorded fewer than its {} samples",
            n * len
        )));
    }
    let (mut frfs, mut pfs) = (Vec::new(), Vec::new());
    let skip = skip_periods * period;
    fn segment(v: &[f64], j: usize, len: usize) -> &[f64] {
        &v[j * len..(j + 1) * len]
    }
    for j in 0..n {
        let seg = |v| segment(v, j, len);
        let (rj, uj, aj) = (seg(&r), seg(&outer), seg(&data.table_acceleration));
        let x = seg(&data.actuator_displacement);
        frfs.push(estimate_frf(rj, uj, x, aj, fs, period, skip, o.band_hz));
        pfs.push(estimate_frf(
            rj,
            uj,
            seg(&p_l),
            aj,
            fs,
            period,
            skip,
            o.band_hz,
        ));
    }
    let mean = |v: Vec<Frf>| {
        Frf::mean_of(&v).ok_or_else(|| {
            LabError::Design("the identification realisations' FRFs are on different lines".into())
        })
    };
    let (frf, pf) = (mean(frfs)?, mean(pfs)?);
    Ok(Identification {
        frf,
        valve_to_load_pressure: pf.valve_to_displacement,
        coherence_load_pressure: pf.coherence_displacement,
        data,
        excitation: r,
        period,
        periods,
        skip_periods,
        options: o.clone(),
        fidelity,
    })
}

/// The transducers' noise, measured at rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestNoise {
    /// LVDT noise σ, m.
    pub lvdt_m: f64,
    /// Noise σ of the load-pressure reading P₁ − P₂, Pa (what the pressure feedback feeds
    /// into the valve).
    pub load_pressure_pa: f64,
}

/// σ of a white noise on `y` from its first differences, so slow drift does not count:
/// std(Δy)/√2.
fn difference_noise(y: &[f64]) -> f64 {
    let dy: Vec<f64> = y.windows(2).map(|w| w[1] - w[0]).collect();
    let m = dy.iter().sum::<f64>() / dy.len().max(1) as f64;
    let var = dy.iter().map(|v| (v - m).powi(2)).sum::<f64>() / dy.len().max(1) as f64;
    (var / 2.0).sqrt()
}

/// The LVDT's and the load-pressure reading's noise σ measured on the twin at rest
/// (centring loop only, no excitation), each from first differences (σ = std(Δy)/√2).
/// `seed` is the run's (see [`LVDT_SEED_OFFSET`]); `loop_kp_v_per_m` the identification's
/// centring gain.
pub fn measure_rest_noise(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    loop_kp_v_per_m: f64,
) -> super::LabResult<RestNoise> {
    let n = (p.control_rate_hz as usize).max(1024);
    let twin = Twin::new(
        p,
        &TwinInit {
            fidelity,
            seed: seed.wrapping_add(LVDT_SEED_OFFSET),
            fixed_leading: 0,
        },
    )?;
    let zeros = vec![0.0; n];
    let ctrl = ExcitationLoop::new(
        ExcitationLoopParams {
            kp_v_per_m: loop_kp_v_per_m,
            ..ExcitationLoopParams::default()
        },
        zeros.clone(),
    );
    let (d, _) = run(
        RunInputs {
            twin,
            controller: Box::new(ctrl),
            fs_hz: p.control_rate_hz,
            reference_acceleration: zeros.clone(),
            reference_velocity: zeros.clone(),
            reference_displacement: zeros,
            ticks: n as u64,
            profile: false,
            interlocks: None,
            interrupt: None,
        },
        |_, _, _| {},
    )?;
    // A still table under a coarse ADC reads a constant: the quantiser hides a noise
    // below about half a step, and shows it again as soon as the table moves. The step's
    // own noise, LSB/√12, is the least a moving transducer reads (a data-acquisition
    // setting a lab knows, not the plant's). The linear twin's transducers are ideal.
    let quantiser = |range: f64| match fidelity {
        Fidelity::Nonlinear => adc_lsb(range, p.adc_bits as u32) / 12f64.sqrt(),
        Fidelity::Linear => 0.0,
    };
    Ok(RestNoise {
        // A noise-free (linear) plant still gets a floor so the Kalman filter is well
        // posed.
        lvdt_m: difference_noise(&d.actuator_displacement)
            .max(quantiser(p.lvdt_range_m))
            .max(1e-7),
        // P₁ − P₂: two readings, each quantised.
        load_pressure_pa: difference_noise(&d.load_pressure_measured())
            .max(2f64.sqrt() * quantiser(p.pressure_range_pa)),
    })
}

/// `inner` with the compensations of `c` on its command (`dp` is the designed pressure
/// feedback, used when `c.dp`; `friction` the feed-forward made for the run's reference,
/// used when `c.friction`; `flow` the timed flow linearisation's design, used when
/// `c.flow`, untimed without; `preview` the run ahead, as the flow law and the pressure
/// feedback read it);
/// `inner` itself when none is on.
pub fn compensated(
    inner: Box<dyn Controller>,
    c: Compensation,
    dp: Option<DpParams>,
    friction: Option<FrictionFeedforward>,
    flow: Option<FlowParams>,
    preview: CompensationPreview,
) -> Box<dyn Controller> {
    if c.is_none() {
        return inner;
    }
    let flow = match flow {
        Some(f) if c.flow => Some(f),
        _ => c.flow.then(FlowParams::default),
    };
    let dp = if c.dp { dp } else { None };
    let mut w = Compensated::new(inner, flow, dp).with_preview(preview);
    if let Some(ff) = friction.filter(|_| c.friction) {
        w = w.with_friction(ff);
    }
    Box::new(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{adc_lsb, noise_sigma_at_rate};

    /// Why: below a 400 Hz loop the protocol's 200 Hz band passed the Nyquist frequency and
    /// every design was refused naming `--band-hz`, which nobody had given. On such a
    /// table the protocol ends at Nyquist; elsewhere it is the protocol, bit for bit.
    #[test]
    fn the_protocols_band_ends_at_the_loops_nyquist_frequency() {
        let o = IdentifyOptions::for_run(1, Compensation::NONE);
        assert!(o.validate(300.0).is_err());
        let at = o.clone().within_nyquist(300.0);
        assert_eq!(at.band_hz, (0.1, 150.0));
        assert!(at.validate(300.0).is_ok());
        for fs in [400.0, 1000.0, 4096.0, 8192.0] {
            assert_eq!(o.clone().within_nyquist(fs), o, "{fs}");
        }
    }

    /// Under a coarse ADC a still LVDT reads a constant, yet a moving one reads at least the
    /// step's own noise: the design must not take the still reading's near-zero for the
    /// LVDT's (a 14-bit table's 5 Hz loop came out at 4.6 % J2 against 2.8 % predicted).
    #[test]
    fn a_coarse_adcs_lvdt_noise_is_never_read_below_its_step() {
        let (mut p, _) = crate::scene::load_scene("jhu", "bare", &[]).expect("jhu");
        p.adc_bits = 12.0;
        p.lvdt_noise_m = 1e-6;
        let step = adc_lsb(p.lvdt_range_m, 12) / 12f64.sqrt();
        let rest = measure_rest_noise(&p, Fidelity::Nonlinear, 1, 300.0).expect("rest");
        assert_eq!(rest.lvdt_m, step, "a 1 µm noise under a {step:.2e} m step");
        // The shipped table's 16 µm noise dithers its 16-bit ADC: the reading is the noise.
        let (p, _) = crate::scene::load_scene("jhu", "bare", &[]).expect("jhu");
        let rest = measure_rest_noise(&p, Fidelity::Nonlinear, 1, 300.0).expect("rest");
        let sigma = noise_sigma_at_rate(p.lvdt_noise_m, p.control_rate_hz);
        assert!(
            (rest.lvdt_m / sigma - 1.0).abs() < 0.1,
            "{:.3e} m at rest against σ {sigma:.3e} m",
            rest.lvdt_m
        );
    }
}
