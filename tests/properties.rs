//! Property tests: parsers never panic on hostile input; parsed values round-trip;
//! conditioning is linear in the scale and leaves the table at rest at both ends.

use proptest::prelude::*;
use shakebench::records::{ConditionParams, Record, condition, parse_at2, parse_two_column};
use shakebench::scene::load_scene;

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
