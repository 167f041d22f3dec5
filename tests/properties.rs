//! Property tests: parsers never panic on hostile input; parsed values round-trip;
//! conditioning is linear in the scale and leaves the table at rest at both ends.

use proptest::prelude::*;
use shakebench::control::{Pid, PidParams};
use shakebench::plant::{Fidelity, Twin, TwinInit};
use shakebench::records::{ConditionParams, Record, condition, parse_at2, parse_two_column};
use shakebench::scene::load_scene;
use shakebench::sim::{InterlockParams, RunInputs, run};

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Any text given to the AT2 and two-column readers yields Ok or an error, never a panic.
    #[test]
    fn record_parsers_never_panic(text in "\\PC{0,400}", header in prop::sample::select(vec![
        "NPTS=   5, DT=   .0200 SEC,", "5  0.02  NPTS, DT", "NPTS = x , DT = .02", "", "NPTS=-3, DT=0"])) {
        let doc = format!("PEER\nev\nACCELERATION IN UNITS OF G\n{header}\n{text}");
        let _ = parse_at2(&doc, "p.at2", "p");
        let _ = parse_at2(&text, "p.at2", "p");
        let _ = parse_two_column(&text, "p.txt", "p");
    }

    /// Values written in AT2 format read back to the same numbers (in m/s²).
    #[test]
    fn at2_round_trips(vals in prop::collection::vec(-2.0f64..2.0, 1..60), dt in 0.001f64..0.1) {
        let mut doc = format!("PEER NGA STRONG MOTION DATABASE RECORD\nprop\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS=  {}, DT=  {dt:.6} SEC,\n", vals.len());
        for chunk in vals.chunks(5) {
            doc.push_str(&chunk.iter().map(|v| format!("{v:15.7E}")).collect::<Vec<_>>().join(""));
            doc.push('\n');
        }
        let r = parse_at2(&doc, "p", "p").expect("valid AT2");
        prop_assert_eq!(r.acceleration_m_per_s2.len(), vals.len());
        for (a, v) in r.acceleration_m_per_s2.iter().zip(&vals) {
            prop_assert!((a / shakebench::records::G - v).abs() < 1e-6 * v.abs().max(1e-3));
        }
    }

    /// Conditioning is linear in the scale and always starts and ends at rest.
    #[test]
    fn conditioning_is_linear_and_ends_at_rest(seed in 0u64..1000, scale in 0.05f64..3.0) {
        let mut rng = shakebench::signal::NoiseRng::new(seed);
        let rec = Record {
            name: "p".into(), source: "p".into(), description: String::new(), dt_s: 0.01,
            acceleration_m_per_s2: (0..600).map(|_| rng.normal()).collect(),
            note: None,
        };
        let p1 = ConditionParams { pad_s: 2.0, ..Default::default() };
        let one = condition(&rec, 1000.0, &p1).expect("condition");
        let s = condition(&rec, 1000.0, &ConditionParams { scale, ..p1 }).expect("condition");
        let n = one.len();
        prop_assert_eq!(s.len(), n);
        for i in (0..n).step_by(97) {
            prop_assert!((s.acceleration[i] - scale * one.acceleration[i]).abs() < 1e-9 * (1.0 + scale));
        }
        prop_assert!(s.displacement[0].abs() < 1e-12 && s.displacement[n - 1].abs() < 1e-12);
        prop_assert!(s.velocity[0].abs() < 1e-12 && s.velocity[n - 1].abs() < 1e-12);
    }

    /// Any scene override value is accepted or rejected with an error, never a panic.
    #[test]
    fn scene_overrides_never_panic(key in prop::sample::select(shakebench::scene::SceneParams::keys().to_vec()), value in "\\PC{0,20}") {
        let _ = load_scene("jhu", "3story", &[(key.to_string(), value)]);
    }
}

/// Scene values a fuzzer would try: extremes, signs, tiny and huge magnitudes, and
/// ordinary ones around the defaults.
fn hostile_value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(vec![
            "0", "-0", "-1", "1e-300", "1e-9", "1e9", "1e38", "1e308", "-1e308", "5e-324", "NaN",
            "inf", "-inf", "3", "0.5", "64", "65", "1,2", "", "1,1,1,1",
        ])
        .prop_map(String::from),
        (-12i32..13, 1.0f64..10.0).prop_map(|(e, m)| format!("{}", m * 10f64.powi(e))),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Why: validation must stand between any value and the physics: whatever two
    /// overrides a user gives, the scene is refused with an error, or the twin builds and
    /// steps 0.1 s under a PID loop without a panic, an abort or a hang (the interlocks
    /// may trip, the state stays checked).
    #[test]
    fn any_accepted_scene_builds_and_steps_the_twin(
        k1 in prop::sample::select(shakebench::scene::SceneParams::keys().to_vec()),
        v1 in hostile_value(),
        k2 in prop::sample::select(shakebench::scene::SceneParams::keys().to_vec()),
        v2 in hostile_value(),
        spec in prop::sample::select(vec!["bare", "1story", "3story"]),
    ) {
        let sets = vec![(k1.to_string(), v1), (k2.to_string(), v2)];
        let Ok((p, _)) = load_scene("jhu", spec, &sets) else { return Ok(()) };
        for fidelity in [Fidelity::Linear, Fidelity::Nonlinear] {
            let twin = Twin::new(&p, &TwinInit { fidelity, seed: 1, fixed_leading: 0 })
                .expect("a validated scene builds its twin");
            let n = (0.1 * p.control_rate_hz) as usize;
            let r: Vec<f64> = (0..n).map(|i| 0.5 * (i as f64 * 0.05).sin()).collect();
            let _ = run(
                RunInputs {
                    twin,
                    controller: Box::new(Pid::new(PidParams { dt_s: p.dt(), ..Default::default() })),
                    fs_hz: p.control_rate_hz,
                    reference_acceleration: r.clone(),
                    reference_velocity: vec![0.0; n],
                    reference_displacement: r.iter().map(|v| 1e-3 * v).collect(),
                    ticks: n as u64,
                    profile: false,
                    interlocks: Some(InterlockParams::from_scene(&p)),
                    interrupt: None,
                },
                |_, _, _| {},
            );
        }
    }

    /// Why: any record that parses must go through conditioning and the pre-test check
    /// without a panic: an error, or a finite reference and a finite report.
    #[test]
    fn any_parsed_record_conditions_and_checks(
        vals in prop::collection::vec(prop_oneof![-20.0f64..20.0, Just(0.0), Just(1e-300)], 4..300),
        dt in prop::sample::select(vec![0.005, 0.01, 0.02, 0.0125, 1e-3]),
        hp in prop::sample::select(vec![0.0, 0.01, 0.1, 1.0, 20.0]),
        scale in prop::sample::select(vec![1e-6, 0.1, 1.0, 10.0, 1000.0]),
        pad in prop::sample::select(vec![0.0, 0.5, 5.0]),
    ) {
        let rec = Record {
            name: "p".into(), source: "p".into(), description: String::new(), dt_s: dt,
            acceleration_m_per_s2: vals.iter().map(|v| v * shakebench::records::G).collect(),
            note: None,
        };
        let c = ConditionParams { highpass_hz: hp, scale, pad_s: pad, ..Default::default() };
        let (p, _) = load_scene("jhu", "3story", &[]).expect("scene");
        if let Ok(r) = condition(&rec, p.control_rate_hz, &c) {
            prop_assert!(r.acceleration.iter().chain(&r.displacement).all(|v| v.is_finite()));
            let rep = shakebench::plant::envelope::envelope_check(
                &p, &r.acceleration, &r.velocity, &r.displacement, r.fs_hz, 1.0);
            // Finite, or +∞ and failing (flow needed where the load leaves none).
            prop_assert!(rep.limits.iter().all(|l| l.needed.is_finite()
                || (l.needed == f64::INFINITY && !l.pass)), "{:?}", rep.limits);
            prop_assert!(rep.pass == rep.limits.iter().all(|l| l.pass));
        }
    }
}
