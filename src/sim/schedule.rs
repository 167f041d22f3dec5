//! World, resources, systems and the per-tick schedule.

use super::data::{RunData, RunStatus};
use crate::control::{ControlInput, ControlOutput, Controller, ReferenceSample, Sensed};
use crate::plant::{Measurement, TrueState, Twin};
use crate::scene::SceneParams;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings, SingleThreadedExecutor};
use thiserror::Error;

/// Errors of a simulation run.
#[derive(Debug, Error)]
pub enum SimError {
    #[error("schedule build failed: {0}")]
    Schedule(String),
    #[error("the simulation diverged at tick {tick} (t = {time_s:.4} s): {what} is not finite")]
    Diverged {
        tick: u64,
        time_s: f64,
        what: &'static str,
    },
    #[error("reference has {reference} samples but the run asks for {ticks} ticks")]
    ShortReference { reference: usize, ticks: u64 },
}

/// The ordered stages of one control tick.
#[derive(SystemSet, Debug, Clone, PartialEq, Eq, Hash)]
enum Stage {
    Reference,
    Sense,
    Control,
    Hydraulics,
    Physics,
    Record,
}

/// The reference to play and the clock: the reference stage issues tick `next_tick`'s
/// sample and advances the clock (integer ticks; time is tick / fs).
#[derive(Resource)]
struct ReferenceStream {
    next_tick: u64,
    acceleration: Vec<f64>,
    velocity: Vec<f64>,
    displacement: Vec<f64>,
}

/// This tick's number and reference sample.
#[derive(Resource, Default)]
struct CurrentReference {
    tick: u64,
    sample: ReferenceSample,
}

#[derive(Resource)]
struct Plant(Twin);

/// What the sense stage publishes: the twin's true state, what the transducers read, and
/// the first non-finite quantity of the state, if any.
#[derive(Resource, Default)]
struct Sample {
    truth: TrueState,
    reading: Measurement,
    fault: Option<&'static str>,
}

#[derive(Resource)]
struct Ctrl(Box<dyn Controller>);

#[derive(Resource, Default)]
struct Command(ControlOutput);

#[derive(Resource)]
struct Recorder(RunData);

/// Interlock limits: the safety layer of a table controller. Trips on the LVDT reading
/// beyond the soft stroke limit, actuator velocity beyond the valve's no-load velocity,
/// a chamber pressure at supply or near return (cavitation), a displacement tracking
/// error beyond its limit, or a non-finite state.
#[derive(Clone, Debug, PartialEq)]
pub struct InterlockParams {
    pub stroke_m: f64,
    pub velocity_m_per_s: f64,
    pub pressure_max_pa: f64,
    pub pressure_min_pa: f64,
    pub tracking_error_m: f64,
    /// Controlled stop: the command ramps linearly to 0 V over this time, s.
    pub ramp_s: f64,
    /// Then the run goes on this long with the valve nulled, s.
    pub settle_s: f64,
}

impl InterlockParams {
    /// Limits a lab sets from the table's ratings.
    pub fn from_scene(p: &SceneParams) -> Self {
        Self {
            stroke_m: p.soft_stroke_m(),
            velocity_m_per_s: p.command_limit_v * p.valve_gain_m3_per_s_per_v / p.piston_area_m2,
            pressure_max_pa: p.pressure_max_pa(),
            pressure_min_pa: p.pressure_min_pa(),
            tracking_error_m: 0.5 * p.stroke_m,
            ramp_s: 0.1,
            settle_s: 0.25,
        }
    }
}

#[derive(Resource)]
struct Safety {
    /// Set by a signal handler: stop like a trip, status "interrupted".
    interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    interrupted: bool,
    limits: Option<InterlockParams>,
    trip: Option<(String, u64)>,
    ramp_from: f64,
    stop_tick: Option<u64>,
    fs_hz: f64,
}

/// Per-stage wall time, accumulated when profiling is on.
#[derive(Resource, Default)]
struct Profile {
    enabled: bool,
    last: Option<std::time::Instant>,
    acc_ns: [u64; 6],
}

impl Profile {
    fn lap(&mut self, stage: usize) {
        if !self.enabled {
            return;
        }
        let now = std::time::Instant::now();
        if let Some(t) = self.last {
            self.acc_ns[stage] += (now - t).as_nanos() as u64;
        }
        self.last = Some(now);
    }
}

/// Names of the stages, in schedule order.
pub const STAGES: [&str; 6] = [
    "reference",
    "sense",
    "control",
    "hydraulics",
    "physics",
    "record",
];

/// Wall time per stage over a run, ns (all zero unless profiling was requested).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StageTimes {
    pub total_ns: [u64; 6],
    pub ticks: u64,
}

fn reference_system(mut stream: ResMut<ReferenceStream>, mut cur: ResMut<CurrentReference>) {
    let k = stream.next_tick;
    let at = |v: &Vec<f64>| v.get(k as usize).copied().unwrap_or(0.0);
    cur.tick = k;
    cur.sample = ReferenceSample {
        acceleration: at(&stream.acceleration),
        velocity: at(&stream.velocity),
        displacement: at(&stream.displacement),
    };
    stream.next_tick = k + 1;
}

fn sense_system(mut plant: ResMut<Plant>, mut sample: ResMut<Sample>) {
    let sample = &mut *sample;
    plant.0.truth(&mut sample.truth);
    let t = &sample.truth;
    if !t.actuator_displacement_m.is_finite() {
        sample.fault = Some("actuator displacement");
    } else if !t.table_acceleration_m_per_s2.is_finite() {
        sample.fault = Some("table acceleration");
    } else if !t.hydraulics.force_n.is_finite() {
        sample.fault = Some("actuator force");
    }
    sample.reading = plant.0.sense(&sample.truth);
}

fn control_system(
    cur: Res<CurrentReference>,
    sample: Res<Sample>,
    mut ctrl: ResMut<Ctrl>,
    mut cmd: ResMut<Command>,
) {
    let m = sample.reading;
    let input = ControlInput {
        tick: cur.tick,
        reference: cur.sample,
        sensed: Sensed {
            actuator_displacement_m: m.actuator_displacement_m,
            table_acceleration_m_per_s2: m.table_acceleration_m_per_s2,
            actuator_force_n: m.actuator_force_n,
            pressure_1_pa: m.pressure_1_pa,
            pressure_2_pa: m.pressure_2_pa,
            supply_pressure_pa: m.supply_pressure_pa,
            return_pressure_pa: m.return_pressure_pa,
        },
    };
    cmd.0 = ctrl.0.update(&input);
}

fn interlock_system(
    cur: Res<CurrentReference>,
    sample: Res<Sample>,
    mut cmd: ResMut<Command>,
    mut safety: ResMut<Safety>,
) {
    let k = cur.tick;
    let fault = sample.fault;
    if safety.trip.is_none() {
        let t = &sample.truth;
        let signalled = safety
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(std::sync::atomic::Ordering::Relaxed));
        if signalled {
            safety.interrupted = true;
        }
        let reason = if signalled {
            Some("interrupted by a signal".to_string())
        } else if let Some(what) = fault {
            Some(format!("divergence: {what} is not finite"))
        } else if let Some(l) = &safety.limits {
            let x = sample.reading.actuator_displacement_m;
            let e = x - cmd.0.displacement_reference_m;
            let (p1, p2) = (t.hydraulics.p1_pa, t.hydraulics.p2_pa);
            if x.abs() > l.stroke_m {
                Some(format!(
                    "stroke: actuator at {:.1} mm, limit ±{:.1} mm",
                    1e3 * x,
                    1e3 * l.stroke_m
                ))
            } else if t.actuator_velocity_m_per_s.abs() > l.velocity_m_per_s {
                Some(format!(
                    "velocity: {:.3} m/s, limit ±{:.3} m/s",
                    t.actuator_velocity_m_per_s, l.velocity_m_per_s
                ))
            } else if p1.max(p2) > l.pressure_max_pa || p1.min(p2) < l.pressure_min_pa {
                Some(format!(
                    "pressure: chambers at {:.2} / {:.2} MPa, limits {:.2}–{:.2} MPa",
                    p1 / 1e6,
                    p2 / 1e6,
                    l.pressure_min_pa / 1e6,
                    l.pressure_max_pa / 1e6
                ))
            } else if e.abs() > l.tracking_error_m {
                Some(format!(
                    "tracking error: {:.1} mm, limit {:.1} mm",
                    1e3 * e,
                    1e3 * l.tracking_error_m
                ))
            } else {
                None
            }
        } else {
            None
        };
        if let Some(r) = reason {
            let ramp_from = if cmd.0.command_v.is_finite() {
                cmd.0.command_v
            } else {
                0.0
            };
            let (ramp, settle) = safety
                .limits
                .as_ref()
                .map_or((0.0, 0.0), |l| (l.ramp_s, l.settle_s));
            let fs = safety.fs_hz;
            let stop = if fault.is_some() {
                k
            } else {
                k + ((ramp + settle) * fs).ceil() as u64
            };
            safety.trip = Some((r, k));
            safety.ramp_from = ramp_from;
            safety.stop_tick = Some(stop);
        }
    }
    if let Some((_, k0)) = &safety.trip {
        let ramp_ticks = safety
            .limits
            .as_ref()
            .map_or(1.0, |l| (l.ramp_s * safety.fs_hz).max(1.0));
        let frac = (1.0 - (k - k0) as f64 / ramp_ticks).max(0.0);
        let u = safety.ramp_from * frac;
        cmd.0.command_v = u;
        cmd.0.feedforward_v = 0.0;
        cmd.0.feedback_v = u;
    }
}

fn hydraulics_system(cmd: Res<Command>, mut plant: ResMut<Plant>) {
    plant.0.apply_command(cmd.0.command_v);
}

fn physics_system(mut plant: ResMut<Plant>) {
    plant.0.advance();
}

fn record_system(
    cur: Res<CurrentReference>,
    sample: Res<Sample>,
    cmd: Res<Command>,
    plant: Res<Plant>,
    mut rec: ResMut<Recorder>,
) {
    let r = &mut rec.0;
    let t = &sample.truth;
    let m = &sample.reading;
    let c = &cmd.0;
    r.reference_acceleration.push(cur.sample.acceleration);
    r.reference_displacement.push(cur.sample.displacement);
    r.table_acceleration.push(m.table_acceleration_m_per_s2);
    r.table_acceleration_true
        .push(t.table_acceleration_m_per_s2);
    r.table_displacement_true.push(t.table_displacement_m);
    r.actuator_displacement.push(m.actuator_displacement_m);
    r.actuator_displacement_true.push(t.actuator_displacement_m);
    r.actuator_displacement_estimate
        .push(c.displacement_estimate_m);
    r.actuator_displacement_reference
        .push(c.displacement_reference_m);
    r.actuator_force.push(m.actuator_force_n);
    r.actuator_force_true.push(t.hydraulics.force_n);
    r.chamber_pressure_1.push(t.hydraulics.p1_pa);
    r.chamber_pressure_2.push(t.hydraulics.p2_pa);
    r.pressure_1_measured.push(m.pressure_1_pa);
    r.pressure_2_measured.push(m.pressure_2_pa);
    // Running mean over the samples recorded so far (this one included).
    let n = r.pressure_2_measured.len() as f64;
    r.pressure_span_measured_pa +=
        (m.supply_pressure_pa - m.return_pressure_pa - r.pressure_span_measured_pa) / n;
    r.valve_command.push(c.command_v);
    r.valve_held.push(plant.0.held_command());
    r.command_feedforward.push(c.feedforward_v);
    r.command_feedback.push(c.feedback_v);
    r.base_displacement.push(t.base_displacement_m);
    for (i, v) in t.floor_acceleration_m_per_s2.iter().enumerate() {
        r.floor_acceleration[i].push(*v);
        r.story_drift[i].push(t.story_drift_m[i]);
        r.floor_displacement[i].push(t.floor_displacement_m[i]);
        r.story_force[i].push(t.story_force_n[i]);
    }
    r.hysteretic_energy_j.clone_from(&t.hysteretic_energy_j);
    if let Some(b) = &t.block {
        r.block_slip.push(b.slip_m);
        r.block_rotation.push(b.rotation_rad);
        r.block_uplift.push(b.uplift);
    }
}

/// Inputs of a run.
pub struct RunInputs {
    pub twin: Twin,
    pub controller: Box<dyn Controller>,
    pub fs_hz: f64,
    pub reference_acceleration: Vec<f64>,
    pub reference_velocity: Vec<f64>,
    pub reference_displacement: Vec<f64>,
    pub ticks: u64,
    /// Measure wall time per stage (small overhead).
    pub profile: bool,
    /// Interlocks (None: only divergence stops the run).
    pub interlocks: Option<InterlockParams>,
    /// A flag set on SIGINT/SIGTERM: the run stops like a trip (status "interrupted").
    pub interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// The end of stage `S` when profiling: the wall time since the previous lap.
fn lap<const S: usize>(mut prof: ResMut<Profile>) {
    prof.lap(S);
}

/// The tick's schedule; with `profile`, a lap system closes each stage (only then, so an
/// ordinary run pays nothing for the profiler).
fn build_schedule(profile: bool) -> Schedule {
    let mut s = Schedule::default();
    s.set_executor(SingleThreadedExecutor::new());
    // No system defers commands: nothing to apply after each tick.
    s.set_apply_final_deferred(false);
    s.set_build_settings(ScheduleBuildSettings {
        ambiguity_detection: LogLevel::Error,
        ..Default::default()
    });
    s.configure_sets(
        (
            Stage::Reference,
            Stage::Sense,
            Stage::Control,
            Stage::Hydraulics,
            Stage::Physics,
            Stage::Record,
        )
            .chain(),
    );
    s.add_systems((
        reference_system.in_set(Stage::Reference),
        sense_system.in_set(Stage::Sense),
        (control_system, interlock_system)
            .chain()
            .in_set(Stage::Control),
        hydraulics_system.in_set(Stage::Hydraulics),
        physics_system.in_set(Stage::Physics),
        record_system.in_set(Stage::Record),
    ));
    if profile {
        s.add_systems((
            lap::<0>.in_set(Stage::Reference).after(reference_system),
            lap::<1>.in_set(Stage::Sense).after(sense_system),
            lap::<2>.in_set(Stage::Control).after(interlock_system),
            lap::<3>.in_set(Stage::Hydraulics).after(hydraulics_system),
            lap::<4>.in_set(Stage::Physics).after(physics_system),
            lap::<5>.in_set(Stage::Record).after(record_system),
        ));
    }
    s
}

/// Run the twin under the controller for `ticks` control ticks; returns the recorded data
/// and the controller (for its design/state).
///
/// `observe(data, done, total)` is called every 1/8 s of simulated time (and once at the
/// end) with the columns recorded so far: progress bars and live viewers read it.
pub fn run(
    inputs: RunInputs,
    observe: impl FnMut(&RunData, u64, u64),
) -> Result<(RunData, Box<dyn Controller>), SimError> {
    run_profiled(inputs, observe).map(|(d, c, _)| (d, c))
}

/// As [`run`], also returning the per-stage wall time (when `inputs.profile`).
pub fn run_profiled(
    inputs: RunInputs,
    mut observe: impl FnMut(&RunData, u64, u64),
) -> Result<(RunData, Box<dyn Controller>, StageTimes), SimError> {
    if (inputs.reference_acceleration.len() as u64) < inputs.ticks {
        return Err(SimError::ShortReference {
            reference: inputs.reference_acceleration.len(),
            ticks: inputs.ticks,
        });
    }
    let floors = inputs.twin.stories();
    let mut recorded = RunData::with_capacity(inputs.ticks as usize, floors, inputs.fs_hz);
    recorded.sensor_delay_samples = inputs.twin.sensor_delay_samples();
    let mut world = World::new();
    world.insert_resource(ReferenceStream {
        next_tick: 0,
        acceleration: inputs.reference_acceleration,
        velocity: inputs.reference_velocity,
        displacement: inputs.reference_displacement,
    });
    world.insert_resource(CurrentReference::default());
    world.insert_resource(Plant(inputs.twin));
    world.insert_resource(Sample::default());
    world.insert_resource(Ctrl(inputs.controller));
    world.insert_resource(Command::default());
    world.insert_resource(Recorder(recorded));
    world.insert_resource(Profile {
        enabled: inputs.profile,
        ..Default::default()
    });
    world.insert_resource(Safety {
        interrupt: inputs.interrupt.clone(),
        interrupted: false,
        limits: inputs.interlocks.clone(),
        trip: None,
        ramp_from: 0.0,
        stop_tick: None,
        fs_hz: inputs.fs_hz,
    });
    let mut schedule = build_schedule(inputs.profile);
    schedule
        .initialize(&mut world)
        .map_err(|e| SimError::Schedule(format!("{e:?}")))?;
    let report_every = ((inputs.fs_hz / 8.0) as u64).max(1);
    for k in 0..inputs.ticks {
        if inputs.profile
            && let Some(mut p) = world.get_resource_mut::<Profile>()
        {
            p.last = Some(std::time::Instant::now());
        }
        schedule.run(&mut world);
        if let Some(what) = world.resource::<Sample>().fault {
            if inputs.interlocks.is_none() {
                return Err(SimError::Diverged {
                    tick: k,
                    time_s: k as f64 / inputs.fs_hz,
                    what,
                });
            }
            // Interlocked run: keep what was recorded before the non-finite tick.
            if let Some(mut r) = world.get_resource_mut::<Recorder>() {
                r.0.truncate(k as usize);
            }
            break;
        }
        if world.resource::<Safety>().stop_tick.is_some_and(|s| k >= s) {
            break;
        }
        if (k + 1) % report_every == 0
            && let Some(r) = world.get_resource::<Recorder>()
        {
            observe(&r.0, k + 1, inputs.ticks);
        }
    }
    let mut data = world
        .remove_resource::<Recorder>()
        .map(|r| r.0)
        .unwrap_or_default();
    if let Some(sf) = world.get_resource::<Safety>()
        && let Some((reason, tick)) = sf.trip.clone()
    {
        data.status = if sf.interrupted {
            RunStatus::Interrupted { tick }
        } else {
            RunStatus::Tripped { reason, tick }
        };
    }
    observe(&data, inputs.ticks, inputs.ticks);
    let ctrl = world
        .remove_resource::<Ctrl>()
        .map(|c| c.0)
        .ok_or_else(|| SimError::Schedule("controller resource vanished".into()))?;
    let times = StageTimes {
        total_ns: world
            .get_resource::<Profile>()
            .map(|p| p.acc_ns)
            .unwrap_or_default(),
        ticks: inputs.ticks,
    };
    Ok((data, ctrl, times))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: the interlocks and the pre-test check read the same limits from the scene, so
    /// what the check passes the interlocks do not trip on by design.
    #[test]
    fn interlock_limits_are_the_pre_test_checks() {
        let (p, _) = crate::scene::load_scene("jhu", "3story", &[]).expect("scene");
        let l = InterlockParams::from_scene(&p);
        assert_eq!(l.stroke_m.to_bits(), p.soft_stroke_m().to_bits());
        assert_eq!(l.pressure_max_pa.to_bits(), p.pressure_max_pa().to_bits());
        assert_eq!(l.pressure_min_pa.to_bits(), p.pressure_min_pa().to_bits());
    }

    /// Ambiguity detection really fails on two unordered systems writing one resource, so
    /// the check above can fail.
    #[test]
    fn ambiguity_detection_catches_unordered_writers() {
        fn a(mut p: ResMut<Profile>) {
            p.lap(0);
        }
        fn b(mut p: ResMut<Profile>) {
            p.lap(1);
        }
        let mut world = World::new();
        let mut s = Schedule::default();
        s.set_build_settings(ScheduleBuildSettings {
            ambiguity_detection: LogLevel::Error,
            ..Default::default()
        });
        s.add_systems((a, b));
        assert!(s.initialize(&mut world).is_err());
    }

    /// The schedule builds with ambiguity detection on: every stage is ordered.
    #[test]
    fn schedule_has_no_ambiguities() {
        let mut world = World::new();
        for profile in [false, true] {
            let mut s = build_schedule(profile);
            assert!(s.initialize(&mut world).is_ok());
        }
    }
}
