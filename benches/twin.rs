//! Criterion benchmarks of the twin's hot paths (`cargo bench`).
//!
//! - `tick/3story_attc`: one control tick of the full twin (3story, nonlinear plant, ATTC,
//!   recording), measured over 1 s runs (4096 ticks) through the bevy_ecs schedule.
//! - `chain_step/{reduced,rapier}/{2,5,12}`: one mechanics step alone.
//! - `hydraulics_step/nonlinear`: one RK4 step of the nonlinear actuator.
//! - `welch_frf/64s`: H1 FRF estimation of two channels over 64 s at 4096 Hz.
//! - `kobe_40s/3story_attc`: a full 40 s Kobe run (50 s with padding) with the HDF5 file.
//! - `conditioning/{condition_40s,envelope_check_40s}`: a 40 s window conditioned to
//!   4096 Hz, and the pre-test check with its scale bisection.
//! - `fitting/{joint_fits_3story,attc_design_40s}`: the 3story joint rational fits (skipped
//!   by a design from an identification file) and the ATTC design for a 40 s window.
//!
//! Real records are read from ../shared/records (or $SHAKEBENCH_RECORDS); without them the
//! Kobe benchmark is skipped with a message.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use shakebench::lab::{ControllerChoice, RunConfig, build_controller, execute_with, write_run};
use shakebench::lab::{DesignInputs, prepare};
use shakebench::plant::hydraulics::NonlinearActuator;
use shakebench::plant::mechanics::{Chain, ChainParams, MechanicsStepper};
use shakebench::plant::{Fidelity, Twin, TwinInit};
use shakebench::records::{ConditionParams, RecordSpec, SyntheticParams, condition, load_record};
use shakebench::scene::{SceneParams, load_scene};
use shakebench::signal::{Window, cross_spectra};
use shakebench::sim::{RunInputs, run};
use std::hint::black_box;
use std::sync::OnceLock;

fn scene(specimen: &str) -> SceneParams {
    load_scene("jhu", specimen, &[]).expect("scene").0
}

fn design_3story() -> &'static DesignInputs {
    static D: OnceLock<DesignInputs> = OnceLock::new();
    D.get_or_init(|| prepare(&scene("3story"), Fidelity::Nonlinear, 1, None).expect("design"))
}

fn tick(c: &mut Criterion) {
    let p = scene("3story");
    let d = design_3story();
    let rec = load_record(&RecordSpec::Synthetic(SyntheticParams::default().seed)).expect("rec");
    let r = condition(
        &rec,
        p.control_rate_hz,
        &ConditionParams {
            duration_s: Some(1.0),
            pad_s: 0.0,
            taper_s: 0.1,
            ..Default::default()
        },
    )
    .expect("cond");
    let ticks = 4096u64.min(r.len() as u64);
    let mut g = c.benchmark_group("tick");
    g.throughput(Throughput::Elements(ticks));
    g.sample_size(20);
    g.bench_function("3story_attc", |b| {
        b.iter_batched(
            || {
                let twin = Twin::new(
                    &p,
                    &TwinInit {
                        fidelity: Fidelity::Nonlinear,
                        seed: 1,
                        fixed_leading: 0,
                    },
                )
                .expect("twin");
                let ctrl =
                    build_controller(&ControllerChoice::Attc(Default::default()), Some(d), &r)
                        .expect("attc");
                (twin, ctrl)
            },
            |(twin, controller)| {
                run(
                    RunInputs {
                        twin,
                        controller,
                        fs_hz: r.fs_hz,
                        reference_acceleration: r.acceleration.clone(),
                        reference_velocity: r.velocity.clone(),
                        reference_displacement: r.displacement.clone(),
                        ticks,
                        profile: false,
                        interlocks: Some(shakebench::sim::InterlockParams::from_scene(&p)),
                        interrupt: None,
                    },
                    |_, _, _| {},
                )
                .expect("run")
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn chain_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("chain_step");
    for stepper in [MechanicsStepper::Reduced, MechanicsStepper::Rapier] {
        for n in [2usize, 5, 12] {
            let mut masses = vec![2000.0, 500.0];
            let mut heights = vec![0.0, 0.3];
            for i in 2..n {
                masses.push(100.0);
                heights.push(0.3 + 0.6 * (i - 1) as f64);
            }
            let mut chain = Chain::new(&ChainParams {
                masses_kg: masses,
                heights_m: heights,
                table_stroke_m: Some(0.08),
                stepper,
                ..Default::default()
            })
            .expect("chain");
            let f: Vec<f64> = (0..n).map(|i| if i == 1 { 100.0 } else { -10.0 }).collect();
            let name = match stepper {
                MechanicsStepper::Reduced => "reduced",
                MechanicsStepper::Rapier => "rapier",
            };
            g.bench_function(format!("{name}/{n}"), |b| {
                b.iter(|| chain.step(black_box(&f)))
            });
        }
    }
    g.finish();
}

fn hydraulics_step(c: &mut Criterion) {
    let p = scene("bare");
    let mut a = NonlinearActuator::new(shakebench::plant::actuator_params(&p));
    let h = p.dt() / p.substeps() as f64;
    c.bench_function("hydraulics_step/nonlinear", |b| {
        b.iter(|| a.step(h, black_box(0.3), black_box(0.001), black_box(0.01)))
    });
}

fn welch_frf(c: &mut Criterion) {
    let fs = 4096.0;
    let n = 64 * 4096;
    let x: Vec<f64> = (0..n)
        .map(|k| ((k * 7919) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    let y: Vec<f64> = x
        .windows(3)
        .map(|w| w[0] + 0.5 * w[2])
        .chain([0.0, 0.0])
        .collect();
    let mut g = c.benchmark_group("welch_frf");
    g.sample_size(20);
    g.bench_function("64s", |b| {
        b.iter(|| {
            let s = cross_spectra(black_box(&x), &[&y, &x], fs, 16384, 8192, Window::Hann);
            black_box(s.h1(0))
        })
    });
    g.finish();
}

fn kobe_run(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tmp");
    let mut cfg = match RunConfig::new(
        "kobe",
        "3story",
        ControllerChoice::Attc(Default::default()),
        dir.path().join("kobe.h5"),
    ) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("kobe_40s skipped: {e}");
            return;
        }
    };
    cfg.condition.duration_s = Some(40.0);
    let d = design_3story();
    let mut g = c.benchmark_group("kobe_40s");
    g.sample_size(10);
    g.bench_function("3story_attc", |b| {
        b.iter(|| {
            let o = execute_with(&cfg, Some(d.clone())).expect("run");
            write_run(&cfg.out, &cfg, &o).expect("write");
        })
    });
    g.finish();
}

/// Conditioning a 40 s window of the embedded motion to 4096 Hz (resampling, zero-phase
/// high-pass, spectral integration), and the pre-test check with its scale bisection.
fn conditioning(c: &mut Criterion) {
    let p = scene("3story");
    let rec = load_record(&RecordSpec::Synthetic(SyntheticParams::default().seed)).expect("rec");
    let cond = ConditionParams {
        duration_s: Some(40.0),
        ..Default::default()
    };
    let mut g = c.benchmark_group("conditioning");
    g.sample_size(10);
    g.bench_function("condition_40s", |b| {
        b.iter(|| black_box(condition(&rec, p.control_rate_hz, &cond).expect("cond")))
    });
    let r = condition(&rec, p.control_rate_hz, &cond).expect("cond");
    g.bench_function("envelope_check_40s", |b| {
        b.iter(|| black_box(shakebench::lab::check_reference(&p, &r)))
    });
    g.finish();
}

/// The joint rational fits of the 3story identification (what an identification file now
/// stores, so a design from it skips this), and the ATTC design from them.
fn fitting(c: &mut Criterion) {
    let d = design_3story();
    let mut g = c.benchmark_group("fitting");
    g.sample_size(10);
    g.bench_function("joint_fits_3story", |b| {
        b.iter(|| black_box(shakebench::lab::fit_models(&d.frf, d.resolution_hz).expect("fit")))
    });
    let p = scene("3story");
    let rec = load_record(&RecordSpec::Synthetic(SyntheticParams::default().seed)).expect("rec");
    let r = condition(
        &rec,
        p.control_rate_hz,
        &ConditionParams {
            duration_s: Some(40.0),
            ..Default::default()
        },
    )
    .expect("cond");
    let attc = ControllerChoice::Attc(shakebench::control::AttcSettings::default());
    g.bench_function("attc_design_40s", |b| {
        b.iter(|| black_box(build_controller(&attc, Some(d), &r).expect("design")))
    });
    g.finish();
}

criterion_group!(
    benches,
    conditioning,
    fitting,
    chain_step,
    hydraulics_step,
    welch_frf,
    tick,
    kobe_run
);
criterion_main!(benches);
