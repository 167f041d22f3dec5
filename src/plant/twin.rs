//! The coupled twin: valve electronics, hydraulics and rapier mechanics.
//!
//! # One control tick (period T, `physics_substeps` = N, h = T/N)
//! 1. *Sense* reads [`Twin::truth`] at t_k = kT: positions, actuator force and chamber
//!    pressures at t_k, and accelerations a(t_k) = f(t_k)/m — exactly the accelerations
//!    the integrator applies in the next substep.
//! 2. *Hydraulics* ([`Twin::apply_command`]): the controller's command u[k] is saturated,
//!    DAC-quantised and delayed (nonlinear plant), then held over [t_k, t_k + T) (ZOH).
//! 3. *Physics* ([`Twin::advance`]), N times: force elements are evaluated at t_n
//!    (springs from x_n, dampers and friction from the second-order extrapolated velocity
//!    v_n ≈ 1.5 v_{n−½} − 0.5 v_{n−3/2}, actuator force F_n); rapier steps the chain
//!    (v_{n+½}, x_{n+1}); the hydraulic ODE is integrated over [t_n, t_{n+1}] by RK4 with
//!    the piston velocity v_{n+½} of that step. So hydraulics sees the piston velocity of
//!    the last physics step and returns a force held over the next one (leapfrog).
//!
//! Hence x[k] and a[k] are states at t_k, before u[k] acts: the FRF from u to x_a is the
//! ZOH discretisation of the continuous model with no extra delay (nonlinear plant: plus
//! the sensor delay).

use super::hydraulics::{
    ActuatorParams, DeadTime, HydraulicState, LinearActuator, NonlinearActuator, ValveParams,
};
use super::hysteresis::{BoucWen, BoucWenParams};
use super::mechanics::{Block, BlockParams, BlockState, Chain, ChainParams};
use super::sensors::{Measurement, SensorParams, Sensors, noise_sigma_at_rate};
use crate::scene::SceneParams;
use thiserror::Error;

/// Time constant of the lag through which a free-standing block's contact force reaches
/// the table, s.
pub const BLOCK_CONTACT_LAG_S: f64 = 2e-3;

/// Plant fidelity (`--plant`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fidelity {
    /// The paper's linear model: no friction, noise, delay or saturation.
    Linear,
    /// The real twin: orifice flow, spool + dead time, saturation, friction, end stops,
    /// sensor noise, quantisation and delay.
    Nonlinear,
}

impl Fidelity {
    pub fn name(self) -> &'static str {
        match self {
            Fidelity::Linear => "linear",
            Fidelity::Nonlinear => "nonlinear",
        }
    }
}

/// Errors building a twin.
#[derive(Debug, Error)]
pub enum PlantError {
    #[error("rapier refused to build the multibody chain")]
    Chain,
}

/// Options for building a twin.
#[derive(Clone, Debug)]
pub struct TwinInit {
    pub fidelity: Fidelity,
    /// Master seed of the sensor noise.
    pub seed: u64,
    /// Leading bodies held fixed: 0 none, 1 rigid base, 2 locked table (tests).
    pub fixed_leading: usize,
}

/// True (noise-free) state at the start of a tick.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrueState {
    pub actuator_displacement_m: f64,
    pub actuator_velocity_m_per_s: f64,
    pub table_displacement_m: f64,
    pub table_acceleration_m_per_s2: f64,
    pub base_displacement_m: f64,
    pub hydraulics: HydraulicState,
    /// Absolute floor displacements, bottom to top, m.
    pub floor_displacement_m: Vec<f64>,
    /// Absolute floor accelerations, m/s².
    pub floor_acceleration_m_per_s2: Vec<f64>,
    /// Story drifts (floor i minus floor below), m.
    pub story_drift_m: Vec<f64>,
    /// Story restoring forces (spring or hysteretic element, viscous part excluded), N.
    pub story_force_n: Vec<f64>,
    /// Energy dissipated by each story's hysteresis so far, J (0 for linear stories).
    pub hysteretic_energy_j: Vec<f64>,
    /// A free-standing block's state, if the specimen is one.
    pub block: Option<BlockState>,
}

enum Hydraulics {
    Linear(LinearActuator),
    Nonlinear(NonlinearActuator),
}

/// The actuator and valve of a scene.
pub fn actuator_params(p: &SceneParams) -> ActuatorParams {
    ActuatorParams {
        area_m2: p.piston_area_m2,
        volume_m3: p.chamber_volume_m3,
        bulk_modulus_pa: p.bulk_modulus_pa,
        leakage_m3_per_s_per_n: p.leakage_m3_per_s_per_n,
        supply_pa: p.supply_pressure_pa,
        return_pa: p.return_pressure_pa,
        valve_gain: p.valve_gain_m3_per_s_per_v,
        valve_tau_s: p.valve_time_constant_s,
        valve_model: p.valve_model,
        valve_wn_rad_s: std::f64::consts::TAU * p.valve_natural_frequency_hz,
        valve_zeta: p.valve_damping_ratio,
        full_scale_v: p.command_limit_v,
    }
}

/// The digital twin of table + specimen.
pub struct Twin {
    fidelity: Fidelity,
    substeps: usize,
    h: f64,
    masses: Vec<f64>,
    kb: f64,
    cb: f64,
    story_k: Vec<f64>,
    story_c: Vec<f64>,
    /// Bouc–Wen stories (empty: linear springs k·δ).
    story_bw: Vec<(BoucWenParams, BoucWen)>,
    /// A free-standing block in rapier's contact pipeline, stepped once per tick (its mass
    /// rides on the table's), and its force on the table beyond the rigid one (held over
    /// the next tick), N.
    block: Option<Block>,
    block_force_n: f64,
    /// Drifts at the start of a substep (Bouc–Wen stories only).
    bw_drift: Vec<f64>,
    coulomb_n: f64,
    viscous: f64,
    v_slip: f64,
    chain: Chain,
    hyd: Hydraulics,
    valve: ValveParams,
    dead: DeadTime,
    sensors: Sensors,
    u_held: f64,
    /// The DAC's last rounding error, carried into the next code (error feedback), V.
    dac_error_v: f64,
    supply_pa: f64,
    return_pa: f64,
    x: Vec<f64>,
    v: Vec<f64>,
    v_prev: Vec<f64>,
    f: Vec<f64>,
    /// Extra body forces (a "hammer"), N, applied while non-zero.
    external: Vec<f64>,
}

impl Twin {
    /// Build the twin from a scene.
    pub fn new(p: &SceneParams, init: &TwinInit) -> Result<Self, PlantError> {
        let nl = init.fidelity == Fidelity::Nonlinear;
        let n = 2 + p.stories();
        // A block's mass rides on the table's: the contact world passes only the force
        // beyond a rigid block's.
        let mut masses = vec![p.base_mass_kg, p.table_mass_kg + p.block_mass_kg];
        masses.extend_from_slice(&p.story_mass_kg);
        let mut heights = vec![0.0, 0.3];
        for i in 0..p.stories() {
            heights.push(0.3 + p.story_height_m * (i + 1) as f64);
        }
        let substeps = p.substeps();
        let h = p.dt() / substeps as f64;
        let chain = Chain::new(&ChainParams {
            masses_kg: masses.clone(),
            heights_m: heights,
            // End stops a little beyond the rated stroke (the piston's cushions).
            table_stroke_m: nl.then_some(p.stroke_m + 0.004),
            dt_s: h,
            fixed_leading: init.fixed_leading,
            stepper: p.physics_stepper,
        })
        .ok_or(PlantError::Chain)?;
        let ap = actuator_params(p);
        let hyd = if nl {
            Hydraulics::Nonlinear(NonlinearActuator::new(ap))
        } else {
            Hydraulics::Linear(LinearActuator::new(ap))
        };
        let dead_ticks = if nl {
            (p.valve_dead_time_s * p.control_rate_hz).round() as usize
        } else {
            0
        };
        let valve = ValveParams {
            limit_v: if nl { p.command_limit_v } else { f64::INFINITY },
            dac_lsb_v: if nl && p.dac_bits > 0.0 {
                2.0 * p.command_limit_v / 2f64.powf(p.dac_bits)
            } else {
                0.0
            },
            dead_ticks,
            error_feedback: p.dac_coding == crate::scene::DacCoding::ErrorFeedback,
        };
        // The scene's noise figures are σ at the reference rate; the transducers keep
        // their noise density at the scene's control rate.
        let sigma = |s: f64| noise_sigma_at_rate(s, p.control_rate_hz);
        let sensors = Sensors::new(
            if nl {
                SensorParams {
                    lvdt_noise_m: sigma(p.lvdt_noise_m),
                    lvdt_range_m: p.lvdt_range_m,
                    accel_noise_m_per_s2: sigma(p.accelerometer_noise_m_per_s2),
                    accel_range_m_per_s2: p.accelerometer_range_m_per_s2,
                    force_noise_n: sigma(p.force_noise_n),
                    force_range_n: p.force_range_n,
                    pressure_noise_pa: sigma(p.pressure_noise_pa),
                    pressure_range_pa: p.pressure_range_pa,
                    adc_bits: p.adc_bits as u32,
                    delay_samples: p.sensor_delay_samples as usize,
                }
            } else {
                SensorParams::default()
            },
            init.seed,
        );
        let weight = (p.table_mass_kg + p.specimen_mass_kg()) * 9.81;
        Ok(Self {
            fidelity: init.fidelity,
            substeps,
            h,
            masses,
            kb: p.base_stiffness_n_per_m,
            cb: p.base_damping_ns_per_m,
            story_k: p.story_stiffness_n_per_m.clone(),
            story_c: p.story_damping_ns_per_m.clone(),
            story_bw: p
                .story_yield_drift_m
                .iter()
                .zip(&p.story_stiffness_n_per_m)
                .map(|(&dy, &k)| {
                    (
                        BoucWenParams {
                            stiffness_n_per_m: k,
                            alpha: p.story_post_yield_ratio,
                            yield_drift_m: dy,
                            n: p.bouc_wen_n,
                            beta: p.bouc_wen_beta,
                            gamma: p.bouc_wen_gamma,
                        },
                        BoucWen::default(),
                    )
                })
                .collect(),
            bw_drift: vec![0.0; p.story_yield_drift_m.len()],
            block: p.has_block().then(|| {
                Block::new(
                    &BlockParams {
                        mass_kg: p.block_mass_kg,
                        half_width_m: p.block_half_width_m,
                        half_height_m: p.block_half_height_m,
                        friction: p.block_friction,
                        restitution: p.block_restitution,
                    },
                    0.0,
                    p.dt(),
                )
            }),
            block_force_n: 0.0,
            coulomb_n: if nl {
                p.guide_friction_coefficient * weight
            } else {
                0.0
            },
            viscous: if nl { p.guide_viscous_ns_per_m } else { 0.0 },
            v_slip: p.guide_friction_transition_m_per_s.max(1e-9),
            chain,
            hyd,
            valve,
            dead: DeadTime::new(dead_ticks),
            sensors,
            u_held: 0.0,
            dac_error_v: 0.0,
            supply_pa: p.supply_pressure_pa,
            return_pa: p.return_pressure_pa,
            x: vec![0.0; n],
            v: vec![0.0; n],
            v_prev: vec![0.0; n],
            f: vec![0.0; n],
            external: vec![0.0; n],
        })
    }

    pub fn fidelity(&self) -> Fidelity {
        self.fidelity
    }

    pub fn stories(&self) -> usize {
        self.masses.len() - 2
    }

    /// Substep length h, s.
    pub fn substep_s(&self) -> f64 {
        self.h
    }

    pub fn substeps(&self) -> usize {
        self.substeps
    }

    /// Valve command actually held over this tick (after saturation, DAC, dead time), V.
    pub fn held_command(&self) -> f64 {
        self.u_held
    }

    /// Body masses [base, table, floors…], kg.
    pub fn masses(&self) -> &[f64] {
        &self.masses
    }

    /// Set an external force on body `i` (0 base, 1 table, 2.. floors), N.
    pub fn set_external_force(&mut self, i: usize, f: f64) {
        if let Some(e) = self.external.get_mut(i) {
            *e = f;
        }
    }

    /// Preload the actuator: linear plant force state, or nonlinear ΔP = F/A about mid
    /// pressure (valve closed). For free-vibration tests.
    pub fn preload_actuator(&mut self, force_n: f64) {
        match &mut self.hyd {
            Hydraulics::Linear(a) => a.set_force(force_n),
            Hydraulics::Nonlinear(a) => {
                let p = &a.params;
                let pm = 0.5 * (p.supply_pa + p.return_pa);
                let dp = force_n / p.area_m2;
                a.set_pressures(pm + 0.5 * dp, pm - 0.5 * dp);
            }
        }
    }

    fn hyd_state(&self) -> HydraulicState {
        match &self.hyd {
            Hydraulics::Linear(a) => a.state(),
            Hydraulics::Nonlinear(a) => a.state(),
        }
    }

    /// Force elements at the current t_n into `self.f`.
    fn compute_forces(&mut self) {
        let n = self.masses.len();
        let ve = |i: usize, v: &[f64], vp: &[f64]| 1.5 * v[i] - 0.5 * vp[i];
        let fa = self.hyd_state().force_n;
        for i in 0..n {
            self.f[i] = self.external[i];
        }
        // Base support spring-damper to ground.
        let vb = ve(0, &self.v, &self.v_prev);
        self.f[0] += -self.kb * self.x[0] - self.cb * vb;
        // Actuator between base and table; guide friction on their relative velocity.
        let vrel = ve(1, &self.v, &self.v_prev) - vb;
        let fric = if self.coulomb_n > 0.0 || self.viscous > 0.0 {
            -(self.coulomb_n * crate::signal::smooth_sign(vrel / self.v_slip) + self.viscous * vrel)
        } else {
            0.0
        };
        self.f[1] += fa + fric + self.block_force_n;
        self.f[0] -= fa + fric;
        // Stories: spring-damper between floor i (body i+2) and the floor below.
        for s in 0..self.story_k.len() {
            let (lo, hi) = (s + 1, s + 2);
            let d = self.x[hi] - self.x[lo];
            let dv = ve(hi, &self.v, &self.v_prev) - ve(lo, &self.v, &self.v_prev);
            let spring = match self.story_bw.get(s) {
                Some((p, st)) => p.force(st, d),
                None => self.story_k[s] * d,
            };
            let fs = spring + self.story_c[s] * dv;
            self.f[hi] -= fs;
            self.f[lo] += fs;
        }
    }

    /// The true state at the current tick start.
    pub fn truth(&mut self, out: &mut TrueState) {
        self.compute_forces();
        let ns = self.stories();
        let acc = |i: usize, s: &Self| s.f[i] / s.masses[i];
        out.base_displacement_m = self.x[0];
        out.table_displacement_m = self.x[1];
        out.actuator_displacement_m = self.x[1] - self.x[0];
        out.actuator_velocity_m_per_s = self.v[1] - self.v[0];
        out.table_acceleration_m_per_s2 = acc(1, self);
        out.hydraulics = self.hyd_state();
        out.floor_displacement_m.resize(ns, 0.0);
        out.floor_acceleration_m_per_s2.resize(ns, 0.0);
        out.story_drift_m.resize(ns, 0.0);
        out.story_force_n.resize(ns, 0.0);
        out.hysteretic_energy_j.resize(ns, 0.0);
        for s in 0..ns {
            out.floor_displacement_m[s] = self.x[s + 2];
            out.floor_acceleration_m_per_s2[s] = acc(s + 2, self);
            let d = self.x[s + 2] - self.x[s + 1];
            out.story_drift_m[s] = d;
            let (f, e) = match self.story_bw.get(s) {
                Some((p, st)) => (p.force(st, d), st.dissipated_j),
                None => (self.story_k[s] * d, 0.0),
            };
            out.story_force_n[s] = f;
            out.hysteretic_energy_j[s] = e;
        }
        out.block = self.block.as_ref().map(Block::state);
    }

    /// Draw the transducers' noise ahead on a thread of its own from now on (a spare core
    /// while a long run's tick loop takes one): the same numbers, tick for tick.
    pub fn draw_noise_ahead(&mut self) {
        self.sensors.draw_noise_ahead();
    }

    /// Ticks by which every transducer's reading lags the true state (0 on the linear
    /// plant, whose sensors are ideal).
    pub fn sensor_delay_samples(&self) -> usize {
        self.sensors.params().delay_samples
    }

    /// Read the transducers for the true state of this tick.
    pub fn sense(&mut self, truth: &TrueState) -> Measurement {
        self.sensors.sample(Measurement {
            actuator_displacement_m: truth.actuator_displacement_m,
            table_acceleration_m_per_s2: truth.table_acceleration_m_per_s2,
            actuator_force_n: truth.hydraulics.force_n,
            pressure_1_pa: truth.hydraulics.p1_pa,
            pressure_2_pa: truth.hydraulics.p2_pa,
            supply_pressure_pa: self.supply_pa,
            return_pressure_pa: self.return_pa,
        })
    }

    /// Valve electronics: saturate command `u[k]` (V), write it into the DAC's codes
    /// ([`ValveParams::code`]) and queue it through the dead time.
    pub fn apply_command(&mut self, u: f64) {
        let c = self.valve.code(u, &mut self.dac_error_v);
        self.u_held = self.dead.push(c);
    }

    /// Advance mechanics + hydraulics over one control tick.
    pub fn advance(&mut self) {
        for _ in 0..self.substeps {
            self.compute_forces();
            self.chain.step(&self.f);
            std::mem::swap(&mut self.v, &mut self.v_prev);
            self.chain.velocities(&mut self.v);
            let x_start = self.x[1] - self.x[0];
            // Bouc–Wen stories follow this step's drift increment.
            for (s, old) in self.bw_drift.iter_mut().enumerate() {
                *old = self.x[s + 2] - self.x[s + 1];
            }
            self.chain.positions(&mut self.x);
            for (s, (p, st)) in self.story_bw.iter_mut().enumerate() {
                let d = self.x[s + 2] - self.x[s + 1];
                st.step(p, d - self.bw_drift[s]);
            }
            let v_pis = self.v[1] - self.v[0];
            match &mut self.hyd {
                Hydraulics::Linear(a) => a.step(self.h, self.u_held, v_pis),
                Hydraulics::Nonlinear(a) => a.step(self.h, self.u_held, x_start, v_pis),
            }
        }
        // The block follows the table over the tick; its reaction loads the next one.
        if let Some(b) = &mut self.block {
            // Through the compliance of the block's base and the table top (a first-order
            // lag of BLOCK_CONTACT_LAG_S): rapier's contact is rigid, so an impact (a
            // block falling flat) is one step's impulse that no real contact delivers.
            let f = b.step(self.x[1]).excess_force_n;
            let tick = self.h * self.substeps as f64;
            let k = tick / (BLOCK_CONTACT_LAG_S + tick);
            self.block_force_n += k * (f - self.block_force_n);
        }
    }

    /// Total stored energy at the current t_n (kinetic with the synchronised velocity
    /// v_n = v_{n−½} + (h/2)·a_n, base and story springs, oil spring of the linear
    /// actuator), J. For the energy-balance check.
    pub fn energy(&mut self) -> f64 {
        self.compute_forces();
        let mut e = 0.0;
        for i in 0..self.masses.len() {
            let vn = self.v[i] + 0.5 * self.h * self.f[i] / self.masses[i];
            e += 0.5 * self.masses[i] * vn * vn;
        }
        e += 0.5 * self.kb * self.x[0] * self.x[0];
        for s in 0..self.story_k.len() {
            let d = self.x[s + 2] - self.x[s + 1];
            e += match self.story_bw.get(s) {
                // ½αkδ² + ½(1−α)kz²: what the hysteretic story stores.
                Some((p, st)) => {
                    let k = p.stiffness_n_per_m;
                    0.5 * p.alpha * k * d * d + 0.5 * (1.0 - p.alpha) * k * st.z * st.z
                }
                None => 0.5 * self.story_k[s] * d * d,
            };
        }
        if let Hydraulics::Linear(a) = &self.hyd {
            e += a.stored_energy();
        }
        e
    }
}
