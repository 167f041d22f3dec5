//! Regression tests on tracking error: the paper's claims on the nonlinear twin, with
//! thresholds set from measured figures plus an honest margin (see README).

use crate::common::scene;
use shakebench::control::{AttcSettings, DfcsSettings};
use shakebench::lab::{ControllerChoice, RunConfig, RunMetrics, execute_with};
use shakebench::lab::{DesignInputs, prepare};
use shakebench::plant::Fidelity;
use shakebench::records::{ConditionParams, resolve_record};
use shakebench::scene::SceneSource;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// One identification per (specimen, plant), shared by the tests.
fn design(spec: &str, fidelity: Fidelity) -> DesignInputs {
    static CACHE: OnceLock<Mutex<HashMap<String, DesignInputs>>> = OnceLock::new();
    let key = format!("{spec}-{fidelity:?}");
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(d) = cache.lock().expect("lock").get(&key) {
        return d.clone();
    }
    let d = prepare(&scene(spec, &[]), fidelity, 1, None).expect("identification");
    cache.lock().expect("lock").insert(key, d.clone());
    d
}

struct Case {
    record: &'static str,
    scale: f64,
    start: f64,
    duration: f64,
}

const KOBE: Case = Case {
    record: "kobe",
    scale: 0.3,
    start: 4.0,
    duration: 10.0,
};
const LOMA: Case = Case {
    record: "loma-prieta",
    scale: 0.5,
    start: 1.0,
    duration: 10.0,
};

fn run(c: &Case, spec: &str, controller: &str, seed: u64, fidelity: Fidelity) -> RunMetrics {
    let p = scene(spec, &[]);
    let choice = match controller {
        "attc" => ControllerChoice::Attc(AttcSettings::default()),
        _ => ControllerChoice::Dfcs(DfcsSettings::default()),
    };
    let cfg = RunConfig {
        record: resolve_record(c.record, None).expect("shared record"),
        record_name: c.record.into(),
        condition: ConditionParams {
            scale: c.scale,
            start_s: c.start,
            duration_s: Some(c.duration),
            pad_s: 2.0,
            ..Default::default()
        },
        scene: p,
        source: SceneSource::default(),
        fidelity,
        controller: choice,
        seed,
        out: std::path::PathBuf::from("unused.h5"),
        ident: None,
        profile: false,
        fit_scale: false,
        force: false,
        interrupt: None,
        store: Default::default(),
        ident_cache: None,
        compensation: Default::default(),
        drive: None,
        loop_trial: true,
    };
    let o = execute_with(&cfg, Some(design(spec, fidelity))).expect("run");
    let m = o.metrics;
    println!(
        "{} {spec} {controller} seed {seed}: J1 {:.2} ms, J2 {:.2} %, PSD10-50 {:.1} dB",
        c.record, m.tracking.j1_delay_ms, m.tracking.j2_nrmse_pct, m.tracking.psd_error_db_10_50hz
    );
    m
}

/// ATTC on Kobe and Loma Prieta, bare and 3-story, nonlinear twin: J1 ≤ 2 ms and J2
/// below its measured value plus margin; and it beats DFCS on J2 and on the 10–50 Hz PSD
/// error (the paper's "no pitching"). J1 measured 0.53 / 0.42 / 1.42 / 0.58 ms identified
/// at 0.5 V, 0.71 / 0.56 / 1.61 / 0.70 ms at the plain protocol's 0.25 V (session 36; J2
/// 2.87 → 2.52, 3.55 → 3.24, 5.89 → 5.92, 6.56 → 6.52 %).
#[test]
fn attc_tracks_records_and_beats_dfcs() {
    if !crate::common::records_available("attc_tracks_records_and_beats_dfcs") {
        return;
    }
    // (case, specimen, J2 limit %) — measured 10 s windows: see README's table.
    let limits = [
        (&KOBE, "bare", 6.0),
        (&LOMA, "bare", 6.0),
        (&KOBE, "3story", 9.0),
        (&LOMA, "3story", 9.0),
    ];
    for (c, spec, j2_limit) in limits {
        let a = run(c, spec, "attc", 1, Fidelity::Nonlinear);
        let d = run(c, spec, "dfcs", 1, Fidelity::Nonlinear);
        assert!(
            a.tracking.j1_delay_ms.abs() <= 2.0,
            "{} {spec}: J1 {}",
            c.record,
            a.tracking.j1_delay_ms
        );
        assert!(
            a.tracking.j2_nrmse_pct <= j2_limit,
            "{} {spec}: J2 {}",
            c.record,
            a.tracking.j2_nrmse_pct
        );
        assert!(
            a.tracking.j2_nrmse_pct < d.tracking.j2_nrmse_pct,
            "{} {spec}: ATTC J2 not below DFCS",
            c.record
        );
        assert!(
            a.tracking.psd_error_db_10_50hz < d.tracking.psd_error_db_10_50hz,
            "{} {spec}: ATTC 10–50 Hz PSD error not below DFCS",
            c.record
        );
    }
}

/// Repeatability over 5 sensor-noise seeds: the spread of ATTC's J2 stays within 10 % of
/// its mean.
#[test]
fn attc_is_repeatable_over_noise_seeds() {
    if !crate::common::records_available("attc_is_repeatable_over_noise_seeds") {
        return;
    }
    let j2: Vec<f64> = (1..=5)
        .map(|s| {
            run(&KOBE, "bare", "attc", s, Fidelity::Nonlinear)
                .tracking
                .j2_nrmse_pct
        })
        .collect();
    let mean = j2.iter().sum::<f64>() / 5.0;
    let spread =
        j2.iter().cloned().fold(f64::MIN, f64::max) - j2.iter().cloned().fold(f64::MAX, f64::min);
    println!("J2 over seeds {j2:?}: spread {spread:.3} % of mean {mean:.3} %");
    assert!(spread <= 0.1 * mean);
}

/// On the linear twin (the design model's class) ATTC designed from identification is
/// near exact, with the specimen: the remaining error on the nonlinear twin is the
/// nonlinearity, not the method.
#[test]
fn attc_is_near_exact_on_the_linear_plant() {
    if !crate::common::records_available("attc_is_near_exact_on_the_linear_plant") {
        return;
    }
    let m = run(&KOBE, "3story", "attc", 1, Fidelity::Linear);
    assert!(
        m.tracking.j2_nrmse_pct < 1.0,
        "J2 {}",
        m.tracking.j2_nrmse_pct
    );
    assert!(m.tracking.j1_delay_ms.abs() < 0.2);
}

/// Closed-loop acceleration TF (Fig 5): ATTC stays within ±1 dB and ±10° on at least 95 %
/// of the lines from 0.5 to 50 Hz, and DFCS deviates more above 10 Hz.
#[test]
fn closed_loop_tf_attc_flat_dfcs_worse_above_10hz() {
    use shakebench::lab::closed_loop_tf;
    let p = scene("bare", &[]);
    let d = design("bare", Fidelity::Nonlinear);
    let dir = tempfile::tempdir().expect("tmp");
    let ident = dir.path().join("id.h5");
    let w = shakebench::io::H5Writer::create(&ident).expect("h5");
    shakebench::lab::write_design_inputs(&w, &d).expect("write");
    w.commit().expect("commit");
    let tf = |c: ControllerChoice| {
        let o = shakebench::lab::TfOptions {
            periods: 5,
            ..Default::default()
        };
        closed_loop_tf(
            &p,
            Fidelity::Nonlinear,
            &c,
            &o,
            Some(&ident),
            Default::default(),
        )
        .expect("tf")
    };
    let a = tf(ControllerChoice::Attc(AttcSettings::default()));
    let b = tf(ControllerChoice::Dfcs(DfcsSettings::default()));
    let frac_within = |t: &shakebench::lab::ClosedLoopTf| {
        let lines: Vec<_> = t
            .frequency_hz
            .iter()
            .zip(&t.acceleration)
            .filter(|(f, _)| (0.5..=50.0).contains(*f))
            .collect();
        let ok = lines
            .iter()
            .filter(|(_, h)| {
                (20.0 * h.norm().log10()).abs() <= 1.0 && h.arg().to_degrees().abs() <= 10.0
            })
            .count();
        ok as f64 / lines.len() as f64
    };
    let worst_above_10 = |t: &shakebench::lab::ClosedLoopTf| {
        t.frequency_hz
            .iter()
            .zip(&t.acceleration)
            .filter(|(f, _)| (10.0..=50.0).contains(*f))
            .map(|(_, h)| (20.0 * h.norm().log10()).abs())
            .fold(0.0, f64::max)
    };
    println!(
        "ATTC within ±1 dB/±10°: {:.1} % of lines; worst 10–50 Hz: ATTC {:.2} dB, DFCS {:.2} dB",
        100.0 * frac_within(&a),
        worst_above_10(&a),
        worst_above_10(&b)
    );
    assert!(frac_within(&a) >= 0.95);
    assert!(worst_above_10(&b) > worst_above_10(&a));
}

/// Why: DFCS feeds the LVDT's noise straight into the valve (the paper's argument for
/// ATTC's Kalman filter), and the run says so where that noise is most of its miss, so the
/// design's prediction must be the table motion the noise makes. Shipped bare table,
/// DFCS, Loma Prieta SLC360 20 s at fit, with the scene's LVDT noise and with none (every
/// other noise drawn alike): the rms of the true table acceleration between the two
/// against the prediction (20 s: measured 29.2 mm/s², predicted 30.1; 40 s: J2 15.58 %
/// with the noise, 4.11 % without, predicted 15.4 % of σ(r) against √(15.58² − 4.11²) =
/// 15.0 %). Limit ±20 %, and the run's diagnosis names the LVDT.
#[test]
fn the_dfcs_loops_lvdt_noise_is_the_table_motion_it_predicts() {
    if !crate::common::records_available(
        "the_dfcs_loops_lvdt_noise_is_the_table_motion_it_predicts",
    ) {
        return;
    }
    let mut cfg = RunConfig::new(
        "RSN787_LOMAP_SLC360.AT2",
        "bare",
        ControllerChoice::Dfcs(DfcsSettings::default()),
        "unused.h5",
    )
    .expect("config");
    cfg.condition.duration_s = Some(20.0);
    let d = shakebench::lab::prepare_for(&cfg).expect("design");
    let noisy = execute_with(&cfg, Some(d.clone())).expect("run");
    let predicted = noisy.design["lvdt_noise_table_acceleration_m_s2"]
        .as_f64()
        .expect("the design predicts the LVDT's noise on the table");
    let hint = shakebench::lab::run_diagnosis(&cfg, &noisy).unwrap_or_default();
    cfg.scene.lvdt_noise_m = 0.0;
    let quiet = execute_with(&cfg, Some(d)).expect("run");
    crate::common::assert_noise_as_predicted(&noisy, &quiet, predicted);
    assert!(
        hint.contains("LVDT") && hint.contains("--controller attc"),
        "J2 {:.2} %: {hint}",
        noisy.metrics.tracking.j2_nrmse_pct
    );
}

/// Every crossover a run's outlook lists is one `--crossover-hz` designs: a loop that fails
/// the stability gates on the fits is no outlook. Measured on random table 101 (session
/// 29's draw; soft oil, 0.9e-3 m², bare, Kobe NIS090): the 5 Hz loop's discrete closed loop
/// has a spectral radius of 1.002, and was suggested at a predicted 11.4 % before it was
/// filtered out.
#[test]
fn every_crossover_the_outlook_lists_is_one_the_design_accepts() {
    if !crate::common::records_available(
        "every_crossover_the_outlook_lists_is_one_the_design_accepts",
    ) {
        return;
    }
    use shakebench::lab::{OUTLOOK_CROSSOVERS_HZ, crossover_outlook};
    let config = |fc: f64| {
        let mut cfg = RunConfig::new(
            "KOBE_NIS090.AT2",
            "bare",
            ControllerChoice::Attc(AttcSettings {
                feedback_crossover_hz: fc,
                ..AttcSettings::default()
            }),
            "unused.h5",
        )
        .expect("config");
        cfg.condition.duration_s = Some(20.0);
        // The outlook of the run as asked, not of a loop trial's.
        cfg.loop_trial = false;
        let p = &mut cfg.scene;
        p.table_mass_kg = 903.5;
        p.piston_area_m2 = 0.0008969;
        p.stroke_m = 0.1418;
        p.chamber_volume_m3 = 0.0007073;
        p.bulk_modulus_pa = 7.182e8;
        p.valve_gain_m3_per_s_per_v = 0.0001745;
        p.supply_pressure_pa = 1.624e7;
        p.valve_time_constant_s = 0.002858;
        p.valve_dead_time_s = 0.003182;
        p.rated_velocity_m_per_s = Some(0.6905);
        p.guide_friction_coefficient = 0.001555;
        p.base_stiffness_n_per_m = 3.767e8;
        cfg
    };
    let cfg = config(0.3);
    let d = shakebench::lab::prepare_for(&cfg).expect("design");
    let run = execute_with(&cfg, Some(d.clone())).expect("run");
    let rows = crossover_outlook(&cfg, &run).expect("a plain ATTC run has an outlook");
    for r in &rows {
        execute_with(&config(r.crossover_hz), Some(d.clone())).unwrap_or_else(|e| {
            panic!(
                "the outlook lists {} Hz, which the design refuses: {e}",
                r.crossover_hz
            )
        });
    }
    let left_out: Vec<f64> = OUTLOOK_CROSSOVERS_HZ
        .iter()
        .copied()
        .filter(|f| !rows.iter().any(|r| r.crossover_hz == *f))
        .collect();
    println!(
        "listed {:?} Hz; left out {left_out:?} Hz",
        rows.iter().map(|r| r.crossover_hz).collect::<Vec<_>>()
    );
    assert!(
        left_out.contains(&5.0),
        "this table's 5 Hz loop is unstable on its fits"
    );
    assert!(execute_with(&config(5.0), Some(d)).is_err());
}

/// A plain ATTC run predicts from its own error what other displacement-loop crossovers
/// would give (the residual its feed-forward leaves does not depend on the loop), and with
/// a quiet LVDT it suggests the stiffer loop that puts ATTC ahead of DFCS, where the
/// paper's 0.3 Hz loop trailed it. Measured (Loma Prieta SLC360 3story, 40 s at fit, the
/// sensor table of `docs/random_tables.py --sensors` seed 8: 1.2 µm LVDT, 2 kHz control, 4
/// samples of sensor delay): 5.96 % at 0.3 Hz, 5 Hz suggested at 5.47 % predicted, 5.55 %
/// measured, DFCS 5.74 % (session 37). Until session 36 Kobe KJM000 3story with a 1 µm
/// LVDT (6.35 %, 5 Hz 6.13, DFCS 6.41); since the emphasised identification ATTC is ahead
/// of DFCS there at 0.3 Hz (6.10 against 6.25 %) and nothing is suggested. With the
/// shipped sensors every stiffer loop costs, and nothing is suggested. Limits: the
/// prediction within 0.25 point, the suggestion below both. (Designed at mid stroke, as
/// measured: the outlook is the run's, whatever the design.)
#[test]
fn a_quiet_lvdts_run_suggests_the_crossover_that_puts_attc_ahead_of_dfcs() {
    if !crate::common::records_available(
        "a_quiet_lvdts_run_suggests_the_crossover_that_puts_attc_ahead_of_dfcs",
    ) {
        return;
    }
    use shakebench::lab::{crossover_outlook, suggested_crossover};
    let config = |c: ControllerChoice, quiet: Option<f64>| {
        let mut cfg =
            RunConfig::new("RSN787_LOMAP_SLC360.AT2", "3story", c, "unused.h5").expect("config");
        cfg.condition.duration_s = Some(40.0);
        // The outlook of the run as asked, not of a loop trial's.
        cfg.loop_trial = false;
        if let Some(s) = quiet {
            let p = &mut cfg.scene;
            p.lvdt_noise_m = s;
            p.control_rate_hz = 2000.0;
            p.sensor_delay_samples = 4.0;
            p.adc_bits = 24.0;
            p.accelerometer_noise_m_per_s2 = 0.0136;
            p.base_mass_kg = 647.0;
            p.guide_viscous_ns_per_m = 94.42;
        }
        cfg
    };
    let attc = |fc: f64| {
        ControllerChoice::Attc(AttcSettings {
            feedback_crossover_hz: fc,
            ..AttcSettings::default()
        })
    };
    let j2 = |o: &shakebench::lab::RunOutcome| o.metrics.tracking.j2_nrmse_pct;

    let cfg = config(attc(0.3), Some(1.17e-6));
    // The mid-stroke design (no off-centre identification), on which the figures above
    // were measured: along its trajectory (session 38) this run is 5.98 % and a 5 Hz loop
    // is predicted only 3.8 % lower, so nothing is suggested.
    let mut d = shakebench::lab::prepare_for(&cfg).expect("design");
    d.off_centre = None;
    let run = execute_with(&cfg, Some(d.clone())).expect("run");
    let rows = crossover_outlook(&cfg, &run).expect("a plain ATTC run has an outlook");
    let own = rows
        .iter()
        .find(|r| r.crossover_hz == 0.3)
        .expect("its own row");
    assert!(
        (own.predicted_j2_pct - j2(&run)).abs() < 1e-9,
        "its own row is the run"
    );
    let pick = suggested_crossover(&rows, 0.3, j2(&run)).expect("a quiet LVDT's suggestion");
    let stiffer = execute_with(
        &config(attc(pick.crossover_hz), Some(1.17e-6)),
        Some(d.clone()),
    )
    .expect("run");
    let dfcs = execute_with(
        &config(
            ControllerChoice::Dfcs(DfcsSettings::default()),
            Some(1.17e-6),
        ),
        Some(d),
    )
    .expect("run");
    println!(
        "0.3 Hz {:.2} %; {} Hz predicted {:.2}, measured {:.2} %; DFCS {:.2} %",
        j2(&run),
        pick.crossover_hz,
        pick.predicted_j2_pct,
        j2(&stiffer),
        j2(&dfcs)
    );
    assert!((j2(&stiffer) - pick.predicted_j2_pct).abs() < 0.25);
    assert!(j2(&stiffer) < j2(&run) && j2(&stiffer) < j2(&dfcs));

    let shipped = config(attc(0.3), None);
    let d = shakebench::lab::prepare_for(&shipped).expect("design");
    let run = execute_with(&shipped, Some(d)).expect("run");
    let rows = crossover_outlook(&shipped, &run).expect("outlook");
    assert!(
        suggested_crossover(&rows, 0.3, j2(&run)).is_none(),
        "the shipped LVDT's run suggests a stiffer loop: {rows:?}"
    );
}

/// A plain ATTC run whose own error predicts a stiffer displacement loop lower tries it on
/// the same reference and seed and keeps the lower run: with a quiet LVDT the paper's
/// 0.3 Hz loop trails DFCS, and the run a user gets by default must not. Measured (Loma
/// Prieta SLC360 3story, 40 s at fit, the sensor table of `docs/random_tables.py --sensors`
/// seed 691: a 1.13 µm LVDT, 2 kHz control, a 38.7 Hz second-order spool; session 46): the
/// 0.3 Hz loop 5.81 %, DFCS 5.50 %, a 5 Hz loop predicted 5.30 % and measured 5.35 %, kept.
/// Of 68 sensor tables (seeds 1–60, 688–695) and 24 random ones (101–124), these and table
/// 8 are the only ones where ATTC trailed DFCS, and the only trials but table 35's.
/// Limits: the first run behind DFCS (why the trial), the kept run ahead of it, and the
/// trial's first run the one `--crossover-hz 0.3` makes.
#[test]
fn a_quiet_lvdts_default_run_tries_the_stiffer_loop_and_is_ahead_of_dfcs() {
    if !crate::common::records_available(
        "a_quiet_lvdts_default_run_tries_the_stiffer_loop_and_is_ahead_of_dfcs",
    ) {
        return;
    }
    let config = |c: ControllerChoice| {
        let mut cfg =
            RunConfig::new("RSN787_LOMAP_SLC360.AT2", "3story", c, "unused.h5").expect("config");
        cfg.condition.duration_s = Some(40.0);
        // `docs/random_tables.py --sensors --print 691`.
        cfg.scene = scene(
            "3story",
            &[
                ("control_rate_hz", "2000"),
                ("valve_model", "second_order"),
                ("valve_natural_frequency_hz", "38.7"),
                ("valve_damping_ratio", "0.64"),
                ("sensor_delay_samples", "4"),
                ("adc_bits", "16"),
                ("lvdt_noise_m", "1.13e-06"),
                ("accelerometer_noise_m_per_s2", "0.00776"),
                ("base_mass_kg", "2220"),
                ("guide_viscous_ns_per_m", "11.02"),
            ],
        );
        cfg
    };
    let attc = config(ControllerChoice::Attc(AttcSettings::default()));
    let d = shakebench::lab::prepare_for(&attc).expect("design");
    let run = execute_with(&attc, Some(d.clone())).expect("run");
    let dfcs = execute_with(
        &config(ControllerChoice::Dfcs(DfcsSettings::default())),
        Some(d.clone()),
    )
    .expect("run");
    let j2 = |o: &shakebench::lab::RunOutcome| o.metrics.tracking.j2_nrmse_pct;
    let t = run
        .loop_trial
        .clone()
        .expect("a quiet LVDT's run makes a loop trial");
    println!(
        "0.3 Hz {:.3} %; {} Hz predicted {:.3}, measured {:.3} %, kept {} Hz; DFCS {:.3} %",
        t.asked_j2_pct,
        t.tried_hz,
        t.predicted_j2_pct,
        t.tried_j2_pct,
        t.kept_hz,
        j2(&dfcs)
    );
    assert!(dfcs.loop_trial.is_none(), "DFCS has no ATTC loop to try");
    assert!(
        t.asked_j2_pct > j2(&dfcs),
        "the paper's loop no longer trails DFCS here ({:.3} against {:.3} %): the test shows nothing",
        t.asked_j2_pct,
        j2(&dfcs)
    );
    assert!(t.kept_tried() && j2(&run) == t.tried_j2_pct);
    assert!(
        j2(&run) < j2(&dfcs),
        "{:.3} against DFCS {:.3} %",
        j2(&run),
        j2(&dfcs)
    );
    assert_eq!(run.design["kp_v_per_m"], {
        let mut s = config(ControllerChoice::Attc(AttcSettings {
            feedback_crossover_hz: t.tried_hz,
            ..AttcSettings::default()
        }));
        s.loop_trial = false;
        execute_with(&s, Some(d.clone())).expect("run").design["kp_v_per_m"].clone()
    });
    let mut paper = attc.clone();
    paper.loop_trial = false;
    let paper = execute_with(&paper, Some(d)).expect("run");
    assert_eq!(
        j2(&paper),
        t.asked_j2_pct,
        "the trial's first run is the paper's loop"
    );
    assert!(paper.loop_trial.is_none());
}

/// Plain ATTC's feed-forward is the fit's inverse: a fit whose gain sits below the FRF over
/// 0.5–10 Hz drives the table that much too hard at every frequency a record has, which
/// the 0.3 Hz loop does not see. Measured (Kobe NIS090 3story, 40 s at fit, sensor table
/// 640 of `docs/random_tables.py --sensors`: a 1.2 µm LVDT, 8192 Hz control, a 71 Hz
/// spool): the fit 0.87 % below the FRF, the table at 1.011–1.016 × the reference from
/// 0.3 to 6 Hz, ATTC 4.27 % against DFCS 4.19 %; with the feed-forward scaled by the fit's
/// gain there, 4.04 %. Limits: the scale 0.985–0.997, the scaled run ≥ 0.12 point lower
/// than the unscaled and below DFCS.
#[test]
fn a_fit_below_the_frf_over_the_low_band_scales_the_feedforward_down() {
    if !crate::common::records_available(
        "a_fit_below_the_frf_over_the_low_band_scales_the_feedforward_down",
    ) {
        return;
    }
    let config = |c: ControllerChoice| {
        let mut cfg = RunConfig::new("KOBE_NIS090.AT2", "3story", c, "unused.h5").expect("config");
        cfg.condition.duration_s = Some(40.0);
        // The feed-forward's scale alone, at the paper's loop (no loop trial).
        cfg.loop_trial = false;
        // `docs/random_tables.py --sensors --print 640`.
        cfg.scene = scene(
            "3story",
            &[
                ("control_rate_hz", "8192"),
                ("valve_model", "second_order"),
                ("valve_natural_frequency_hz", "71.3"),
                ("valve_damping_ratio", "0.63"),
                ("sensor_delay_samples", "2"),
                ("adc_bits", "16"),
                ("lvdt_noise_m", "1.18e-06"),
                ("accelerometer_noise_m_per_s2", "0.00445"),
                ("base_mass_kg", "7154"),
                ("guide_viscous_ns_per_m", "786.6"),
            ],
        );
        cfg
    };
    let attc = |scale: bool| {
        ControllerChoice::Attc(AttcSettings {
            scale_low_band: scale,
            ..AttcSettings::default()
        })
    };
    let d = shakebench::lab::prepare_for(&config(attc(true))).expect("design");
    let run = |c: ControllerChoice| execute_with(&config(c), Some(d.clone())).expect("run");
    let (scaled, plain, dfcs) = (
        run(attc(true)),
        run(attc(false)),
        run(ControllerChoice::Dfcs(DfcsSettings::default())),
    );
    let j2 = |o: &shakebench::lab::RunOutcome| o.metrics.tracking.j2_nrmse_pct;
    let gain = scaled.design["low_band_gain"].as_f64();
    println!(
        "scale {gain:?}; ATTC {:.3} % scaled, {:.3} % as fitted; DFCS {:.3} %",
        j2(&scaled),
        j2(&plain),
        j2(&dfcs)
    );
    assert!(
        gain.is_some_and(|g| (0.985..=0.997).contains(&g)),
        "the fit's low-band scale {gain:?}"
    );
    assert!(
        plain.design["low_band_gain"].is_null(),
        "switched off, unscaled"
    );
    assert!(
        j2(&scaled) <= j2(&plain) - 0.12 && j2(&scaled) < j2(&dfcs),
        "scaled {:.3} %, as fitted {:.3} %, DFCS {:.3} %",
        j2(&scaled),
        j2(&plain),
        j2(&dfcs)
    );
}

/// Why: a smooth feed-forward rounded into a coarse DAC's codes sample by sample leaves a
/// rounding error that follows the command, where the table answers (its oil column);
/// with a 10-bit DAC plain ATTC tracked Kobe at 28.6 % against DFCS's 15.4 % (DFCS's LVDT
/// noise dithers its own command). Written with error feedback the DAC's error is
/// first-order shaped toward Nyquist and ATTC tracks as with the shipped 18-bit DAC.
/// Limits (measured on the embedded motion, bare): with error feedback ATTC within 0.3
/// point of the 18-bit run and below DFCS; rounded, ≥ 4 × that.
#[test]
fn a_coarse_dac_written_with_error_feedback_tracks_as_a_fine_one() {
    let run = |bits: &str, coding: &str, c: ControllerChoice| {
        let mut cfg = RunConfig::new("synthetic", "bare", c, "unused.h5").expect("config");
        cfg.scene = scene("bare", &[("dac_bits", bits), ("dac_coding", coding)]);
        execute_with(&cfg, None)
            .expect("run")
            .metrics
            .tracking
            .j2_nrmse_pct
    };
    let attc = || ControllerChoice::Attc(AttcSettings::default());
    let fine = run("18", "error_feedback", attc());
    let shaped = run("10", "error_feedback", attc());
    let rounded = run("10", "rounded", attc());
    let dfcs = run(
        "10",
        "error_feedback",
        ControllerChoice::Dfcs(DfcsSettings::default()),
    );
    println!(
        "ATTC 18-bit {fine:.3} %; 10-bit: error feedback {shaped:.3} %, rounded {rounded:.3} %; DFCS {dfcs:.3} %"
    );
    assert!(
        shaped <= fine + 0.3 && shaped < dfcs,
        "10-bit with error feedback {shaped:.3} %, 18-bit {fine:.3} %, DFCS {dfcs:.3} %"
    );
    assert!(
        rounded >= 4.0 * shaped,
        "rounded {rounded:.3} %, shaped {shaped:.3} %"
    );
}
