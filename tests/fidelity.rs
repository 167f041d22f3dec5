//! Fidelity of the twin against analytic results.

use crate::common::{log_decrement_damping, scene, zero_crossing_frequency};
use shakebench::plant::{Fidelity, TrueState, Twin, TwinInit, shear_building_modes};

fn twin(p: &shakebench::scene::SceneParams, fidelity: Fidelity, fixed: usize) -> Twin {
    Twin::new(
        p,
        &TwinInit {
            fidelity,
            seed: 1,
            fixed_leading: fixed,
        },
    )
    .expect("twin")
}

/// Free vibration of each specimen on a locked table, one mode at a time (force pattern
/// M·φ_j for one tick): frequency within 0.5 % of the shear-building eigenvalue, and the
/// integration adds ≤ 0.1 % of critical damping. Guards the mechanics integration.
#[test]
fn specimen_free_vibration_matches_shear_building_eigenvalues() {
    for spec in ["1story", "3story"] {
        let nominal = scene(spec, &[]);
        let n = nominal.stories();
        let zeros = vec!["0"; n].join(",");
        let p = scene(spec, &[("story_damping_ns_per_m", zeros.as_str())]);
        let (w, shapes) = shear_building_modes(&p.story_mass_kg, &p.story_stiffness_n_per_m);
        let fs = p.control_rate_hz;
        for (j, phi) in shapes.iter().enumerate() {
            let mut t = twin(&p, Fidelity::Linear, 2);
            for (i, v) in phi.iter().enumerate() {
                t.set_external_force(i + 2, 1000.0 * p.story_mass_kg[i] * v);
            }
            let mut st = TrueState::default();
            let fj = w[j] / std::f64::consts::TAU;
            let ticks = ((30.0 / fj) * fs) as usize; // 30 cycles
            let mut q = Vec::with_capacity(ticks);
            for k in 0..ticks {
                if k == 1 {
                    for i in 0..n {
                        t.set_external_force(i + 2, 0.0);
                    }
                }
                t.truth(&mut st);
                // Modal coordinate φᵀM x.
                let qj: f64 = (0..n)
                    .map(|i| phi[i] * p.story_mass_kg[i] * st.floor_displacement_m[i])
                    .sum();
                q.push(qj);
                t.advance();
            }
            let f = zero_crossing_frequency(&q[1..], fs);
            let zeta = log_decrement_damping(&q[1..]);
            println!(
                "{spec} mode {}: {f:.4} Hz (exact {fj:.4}), numerical ζ = {:.5} %",
                j + 1,
                100.0 * zeta
            );
            assert!(
                (f - fj).abs() / fj < 0.005,
                "{spec} mode {}: {f} vs {fj}",
                j + 1
            );
            assert!(
                zeta.abs() <= 0.001,
                "{spec} mode {}: numerical damping {zeta}",
                j + 1
            );
        }
    }
}

/// With nominal story dampers, the measured modal damping matches the analytic modal
/// damping φᵀCφ/(2ω) within 0.1 % of critical. Guards the damper implementation.
#[test]
fn specimen_damping_matches_modal_damping() {
    let p = scene("3story", &[]);
    let n = p.stories();
    let (w, shapes) = shear_building_modes(&p.story_mass_kg, &p.story_stiffness_n_per_m);
    let phi = &shapes[0];
    // φᵀCφ for story dampers.
    let mut ctc = 0.0;
    for s in 0..n {
        let d = phi[s] - if s > 0 { phi[s - 1] } else { 0.0 };
        ctc += p.story_damping_ns_per_m[s] * d * d;
    }
    let zeta_exact = ctc / (2.0 * w[0]);
    let mut t = twin(&p, Fidelity::Linear, 2);
    for (i, v) in phi.iter().enumerate() {
        t.set_external_force(i + 2, 1000.0 * p.story_mass_kg[i] * v);
    }
    let mut st = TrueState::default();
    let mut q = Vec::new();
    for k in 0..(8.0 * p.control_rate_hz) as usize {
        if k == 1 {
            for i in 0..n {
                t.set_external_force(i + 2, 0.0);
            }
        }
        t.truth(&mut st);
        q.push(
            (0..n)
                .map(|i| phi[i] * p.story_mass_kg[i] * st.floor_displacement_m[i])
                .sum::<f64>(),
        );
        t.advance();
    }
    let zeta = log_decrement_damping(&q[1..]);
    println!(
        "3story mode 1 damping {:.4} % (analytic {:.4} %)",
        100.0 * zeta,
        100.0 * zeta_exact
    );
    assert!((zeta - zeta_exact).abs() < 2e-4, "ζ {zeta} vs {zeta_exact}");
}

/// Undamped, leak-free linear plant with a preloaded oil column: total mechanical +
/// hydraulic energy stays within 0.1 % over 10 s. Guards the coupling scheme.
#[test]
fn undamped_linear_plant_conserves_energy() {
    for spec in ["bare", "3story"] {
        let n = scene(spec, &[]).stories();
        let zeros = vec!["0"; n].join(",");
        let mut sets = vec![
            ("base_damping_ns_per_m", "0"),
            ("leakage_m3_per_s_per_n", "0"),
        ];
        if n > 0 {
            sets.push(("story_damping_ns_per_m", zeros.as_str()));
        }
        let p = scene(spec, &sets);
        let mut t = twin(&p, Fidelity::Linear, 0);
        t.preload_actuator(5000.0);
        let e0 = t.energy();
        let mut worst: f64 = 0.0;
        for _ in 0..(10.0 * p.control_rate_hz) as usize {
            t.apply_command(0.0);
            t.advance();
            worst = worst.max((t.energy() - e0).abs() / e0);
        }
        println!("{spec}: max |ΔE|/E0 over 10 s = {:.3e}", worst);
        assert!(worst < 1e-3, "{spec}: energy drift {worst}");
    }
}

/// The nonlinear plant's small-amplitude oil-column resonance (bare table, rigid base,
/// valve at null) lies within 2 % of sqrt(4βA²/(V m))/(2π).
#[test]
fn nonlinear_oil_column_frequency_matches_formula() {
    let p = scene("bare", &[]);
    let mut t = twin(&p, Fidelity::Nonlinear, 1);
    t.preload_actuator(1500.0);
    let mut st = TrueState::default();
    let mut x = Vec::new();
    for _ in 0..(1.0 * p.control_rate_hz) as usize {
        t.truth(&mut st);
        x.push(st.actuator_displacement_m);
        t.apply_command(0.0);
        t.advance();
    }
    let f = zero_crossing_frequency(&x, p.control_rate_hz);
    let expect = (p.oil_stiffness_n_per_m() / p.table_mass_kg).sqrt() / std::f64::consts::TAU;
    println!("oil column {f:.3} Hz, formula {expect:.3} Hz");
    assert!((f - expect).abs() / expect < 0.02);
}

/// Worst |dB| and |deg| error of measured FRF lines against the ZOH-discretised
/// continuous model between `lo` and `hi` Hz.
fn worst_error(
    f: &[f64],
    measured: &[num_complex::Complex64],
    model: impl Fn(num_complex::Complex64) -> num_complex::Complex64,
    dt: f64,
    lo: f64,
    hi: f64,
) -> (f64, f64) {
    use shakebench::plant::linear_model::zoh_response;
    let (mut db, mut deg) = (0.0f64, 0.0f64);
    for (i, &fi) in f.iter().enumerate() {
        if fi < lo || fi > hi {
            continue;
        }
        let e = measured[i] / zoh_response(&model, fi, dt, 400);
        db = db.max((20.0 * e.norm().log10()).abs());
        deg = deg.max(e.arg().to_degrees().abs());
    }
    (db, deg)
}

/// The linear plant's identified FRFs (band 0.1–200 Hz) match the paper's eqs 3.1/3.2
/// (with eq 2.7's H_F,a from the stories for 3story), ZOH-discretised at the control
/// rate, within 0.2 dB and 2° from 1 to 100 Hz, with no sample shift. Guards the whole
/// twin: mechanics, hydraulics, coupling, sampling alignment and the FRF estimator.
#[test]
fn linear_plant_frfs_match_paper_transfer_functions() {
    use shakebench::lab::{IdentifyOptions, identify};
    use shakebench::plant::linear_model::LinearModel;
    for spec in ["bare", "3story"] {
        let p = scene(spec, &[]);
        let o = IdentifyOptions {
            duration_s: 24.0,
            period_s: 4.0,
            ..Default::default()
        };
        let id = identify(&p, Fidelity::Linear, &o).expect("identify");
        let m = LinearModel::from_scene(&p);
        let f = &id.frf.frequency_hz;
        let (xd, xp) = worst_error(
            f,
            &id.frf.valve_to_displacement,
            |s| m.h_xa_u(s),
            p.dt(),
            1.0,
            100.0,
        );
        let (ad, ap) = worst_error(
            f,
            &id.frf.valve_to_acceleration,
            |s| m.h_a_u(s),
            p.dt(),
            1.0,
            100.0,
        );
        println!("{spec}: u→x_a {xd:.4} dB {xp:.3}°, u→a_t {ad:.4} dB {ap:.3}°");
        assert!(
            xd < 0.2 && xp < 2.0,
            "{spec} displacement FRF off by {xd} dB / {xp}°"
        );
        assert!(
            ad < 0.2 && ap < 2.0,
            "{spec} acceleration FRF off by {ad} dB / {ap}°"
        );
    }
}

/// Halving the physics substep changes the identified FRFs by far less than the
/// fidelity tolerance: the coupled integration has converged.
#[test]
fn refining_substeps_converges() {
    use shakebench::lab::{IdentifyOptions, identify};
    let o = IdentifyOptions {
        duration_s: 8.0,
        period_s: 2.0,
        ..Default::default()
    };
    let a = identify(
        &scene("3story", &[("physics_substeps", "2")]),
        Fidelity::Linear,
        &o,
    )
    .expect("2");
    let b = identify(
        &scene("3story", &[("physics_substeps", "8")]),
        Fidelity::Linear,
        &o,
    )
    .expect("8");
    let mut worst: f64 = 0.0;
    for (i, &f) in a.frf.frequency_hz.iter().enumerate() {
        if (1.0..=100.0).contains(&f) {
            let e = a.frf.valve_to_acceleration[i] / b.frf.valve_to_acceleration[i];
            worst = worst.max((20.0 * e.norm().log10()).abs());
        }
    }
    println!("substeps 2 vs 8: worst {worst:.4} dB");
    assert!(worst < 0.05, "not converged: {worst} dB");
}

/// Why: the fast reduced-coordinate stepper is only allowed because it is rapier's own
/// multibody model: on the nonlinear 3-story twin under a multisine (friction, orifice flow,
/// noise) the identified FRFs agree with rapier's full pipeline to round-off.
#[test]
fn reduced_stepper_matches_rapier_pipeline_on_the_full_twin() {
    use shakebench::lab::{IdentifyOptions, identify};
    let o = IdentifyOptions {
        duration_s: 4.0,
        period_s: 1.0,
        ..Default::default()
    };
    let a = identify(
        &scene("3story", &[("physics_stepper", "rapier")]),
        Fidelity::Nonlinear,
        &o,
    )
    .expect("rapier");
    let b = identify(
        &scene("3story", &[("physics_stepper", "reduced")]),
        Fidelity::Nonlinear,
        &o,
    )
    .expect("reduced");
    let mut worst: f64 = 0.0;
    for (i, &f) in a.frf.frequency_hz.iter().enumerate() {
        if (1.0..=100.0).contains(&f) {
            for (x, y) in [
                (
                    a.frf.valve_to_acceleration[i],
                    b.frf.valve_to_acceleration[i],
                ),
                (
                    a.frf.valve_to_displacement[i],
                    b.frf.valve_to_displacement[i],
                ),
            ] {
                worst = worst.max(((x - y) / y).norm());
            }
        }
    }
    println!("reduced vs rapier pipeline: worst relative FRF difference {worst:.2e}");
    assert!(worst < 1e-6, "steppers differ: {worst:e}");
}

/// Why: a transducer's noise is a density (the RTHS benchmark's "noise power"), not a σ
/// per sample of whatever rate the controller runs at; the scene's σ holds at 4096 Hz and
/// the twin must keep the density elsewhere, or a controller run at 1024 Hz would read an
/// LVDT twice as noisy in its band (DFCS's J2 on SLC360 3story went 12 → 30 % from 8192
/// to 1024 Hz on that alone).
#[test]
fn transducer_noise_density_does_not_depend_on_the_control_rate() {
    let mut density = Vec::new();
    for rate in [1024.0, 4096.0, 8192.0] {
        let r = format!("{rate}");
        let p = scene("bare", &[("control_rate_hz", r.as_str())]);
        let mut t = twin(&p, Fidelity::Nonlinear, 0);
        let mut st = TrueState::default();
        let n = 40_000;
        let (mut x, mut a) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            t.truth(&mut st);
            let m = t.sense(&st);
            // Noise about the true value: the table creeps on its leakage.
            x.push(m.actuator_displacement_m - st.actuator_displacement_m);
            a.push(m.table_acceleration_m_per_s2 - st.table_acceleration_m_per_s2);
            t.apply_command(0.0);
            t.advance();
        }
        // Skip the sensor delay's first samples; one-sided density σ²/(f/2).
        let var = |v: &[f64]| {
            let v = &v[100..];
            let m = v.iter().sum::<f64>() / v.len() as f64;
            v.iter().map(|y| (y - m).powi(2)).sum::<f64>() / v.len() as f64
        };
        density.push((var(&x) / (rate / 2.0), var(&a) / (rate / 2.0), rate));
    }
    let (x0, a0, _) = density[1];
    // At the reference rate the scene's σ is the σ per sample.
    let p = scene("bare", &[]);
    assert!(((x0 * 2048.0).sqrt() / p.lvdt_noise_m - 1.0).abs() < 0.05);
    for (x, a, rate) in density {
        println!(
            "{rate} Hz: LVDT {:.3e} m²/Hz, accelerometer {:.3e} (m/s²)²/Hz",
            x, a
        );
        assert!(
            (x / x0 - 1.0).abs() < 0.1,
            "LVDT density at {rate} Hz: {x:e} vs {x0:e}"
        );
        assert!(
            (a / a0 - 1.0).abs() < 0.1,
            "accelerometer density at {rate} Hz: {a:e} vs {a0:e}"
        );
    }
}
