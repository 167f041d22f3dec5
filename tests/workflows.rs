//! The identification → design chain as users run it: `bench identify` then `--ident`,
//! or the design made inside `run`; on every shared record, whole, for every shipped
//! specimen. Limits are measured values plus a stated margin (README, "Results").

use crate::common::{SHARED_RECORDS, bench, scene};
use shakebench::control::{AttcParams, AttcSettings, DfcsSettings};
use shakebench::lab::{ControllerChoice, RunConfig, RunMetrics, execute_with};
use shakebench::lab::{DesignInputs, prepare};
use shakebench::plant::Fidelity;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// The internal design (protocol for seed 1), once per specimen.
fn design(spec: &str) -> DesignInputs {
    static CACHE: OnceLock<Mutex<HashMap<String, DesignInputs>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(d) = cache.lock().expect("lock").get(spec) {
        return d.clone();
    }
    let d = prepare(&scene(spec, &[]), Fidelity::Nonlinear, 1, None).expect("identification");
    cache.lock().expect("lock").insert(spec.into(), d.clone());
    d
}

/// A whole record at `--scale fit`, seed 1.
fn whole(record: &str, spec: &str, controller: &str) -> RunMetrics {
    let choice = match controller {
        "attc" => ControllerChoice::Attc(AttcSettings::default()),
        _ => ControllerChoice::Dfcs(DfcsSettings::default()),
    };
    let cfg = RunConfig::new(record, spec, choice, "unused.h5").expect("config");
    execute_with(&cfg, Some(design(spec))).expect("run").metrics
}

/// Why: the README teaches `bench identify` then `--ident`; a design from that file must
/// be the design `bench run` makes internally, bit for bit (one protocol, one seed rule);
/// and the file handed to `view` or `--drive` by mistake is named for what it is.
#[test]
fn identify_file_gives_the_internal_design_bit_for_bit() {
    let dir = tempfile::tempdir().expect("tmp");
    for spec in ["bare", "1story", "3story"] {
        let path = dir.path().join(format!("id_{spec}.h5"));
        let o = bench()
            .args(["identify", "--specimen", spec, "--json", "--out"])
            .arg(&path)
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let from_file =
            prepare(&scene(spec, &[]), Fidelity::Nonlinear, 1, Some(&path)).expect("file design");
        let internal = design(spec);
        assert_eq!(from_file.h_au, internal.h_au, "{spec}: u→a fits differ");
        assert_eq!(from_file.h_xu, internal.h_xu, "{spec}: u→x fits differ");
        assert_eq!(from_file.lvdt_noise_m, internal.lvdt_noise_m);
        assert_eq!(
            from_file.load_pressure_noise_pa,
            internal.load_pressure_noise_pa
        );
        assert_eq!(from_file.frf, internal.frf);
        // The off-centre identifications a run's ATTC design weighs travel in the file too.
        assert!(
            internal.off_centre.is_some(),
            "{spec}: no off-centre identification"
        );
        assert_eq!(
            from_file.off_centre, internal.off_centre,
            "{spec}: off-centre FRFs differ"
        );
    }
    // Given where a run or a drive is asked for, the file is named for what it is.
    let id = dir.path().join("id_bare.h5");
    for (args, needle) in [
        (vec!["view".to_string()], "is an identification file"),
        (
            vec!["run".into(), "kobe".into(), "--drive".into()],
            "is an identification file (from `bench identify`) without a drive",
        ),
    ] {
        let o = bench().args(&args).arg(&id).output().expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// Why: the fits must share the acquisition delay and hold the specimen's modes the data
/// show (the 1story's 18 Hz coupled mode, the 3story's 3 Hz one), without inventing
/// lightly damped ones; a wrong delay or a missed mode was what made ATTC lose to DFCS.
#[test]
fn fits_share_the_delay_and_keep_the_specimen_modes() {
    for (spec, mode_hz) in [
        ("bare", None),
        ("1story", Some(18.0)),
        ("3story", Some(3.0)),
    ] {
        let d = design(spec);
        assert_eq!(d.h_au.delay_s, d.h_xu.delay_s);
        // 20-tick valve dead time + 1 sample sensor delay + half a sample of ZOH = 5.25 ms.
        assert!(
            (d.h_au.delay_s - 5.25e-3).abs() < 0.3e-3,
            "{spec}: delay {}",
            d.h_au.delay_s
        );
        assert!(d.quality.pass(), "{spec}: {}", d.quality.failure_message());
        if let Some(f0) = mode_hz {
            let near = d.h_au.zeros().iter().chain(d.h_au.poles().iter()).any(|z| {
                let f = z.norm() / std::f64::consts::TAU;
                z.im.abs() > 0.0 && (f / f0 - 1.0).abs() < 0.25
            });
            assert!(near, "{spec}: no fitted root near {f0} Hz");
        }
    }
}

/// Why: the displacement loop only prevents drift; its gain at the oil column must stay
/// far below 1 (the former PD left 8.4 dB there and rang the oil column). Measured:
/// 31 dB on every specimen; the gate refuses less than 6 dB.
#[test]
fn attc_loop_keeps_a_wide_margin_at_the_oil_column() {
    for spec in ["bare", "1story", "3story"] {
        let d = design(spec);
        let n = 4096;
        let zeros = vec![0.0; n];
        let p = AttcParams::design(
            &d.h_au,
            &d.h_xu,
            d.lvdt_noise_m,
            &zeros,
            &zeros,
            4096.0,
            &AttcSettings::default(),
        )
        .expect("design");
        let m = p.margins();
        println!("{spec}: {m:?}");
        assert!(m.gain_margin_db > 25.0, "{spec}: GM {}", m.gain_margin_db);
        assert!(
            m.phase_margin_deg > 60.0,
            "{spec}: PM {}",
            m.phase_margin_deg
        );
        assert!(m.closed_loop_spectral_radius < 1.0);
    }
}

/// Why: the paper's claim must hold where nobody tuned: every shared record, whole, at
/// `--scale fit`, every specimen: ATTC's J2 never above DFCS's, and below its measured
/// value + 10 % (README table).
#[test]
fn attc_never_worse_than_dfcs_on_whole_shared_records() {
    if !crate::common::records_available("attc_never_worse_than_dfcs_on_whole_shared_records") {
        return;
    }
    // (record, specimen) → measured ATTC J2 %, seed 1 (README, "Results").
    let measured: HashMap<(&str, &str), f64> = MEASURED_WHOLE
        .iter()
        .map(|(r, s, j)| ((*r, *s), *j))
        .collect();
    let mut failures = Vec::new();
    for r in SHARED_RECORDS {
        for spec in ["bare", "1story", "3story"] {
            let a = whole(r, spec, "attc");
            let d = whole(r, spec, "dfcs");
            let (ja, jd) = (a.tracking.j2_nrmse_pct, d.tracking.j2_nrmse_pct);
            println!(
                "{r} {spec}: ATTC {ja:.2} %, DFCS {jd:.2} %, bands {:?}",
                a.tracking.j2_band_pct
            );
            let limit = 1.1 * measured[&(r, spec)];
            if ja.is_nan() || ja > jd {
                failures.push(format!("{r} {spec}: ATTC {ja:.2} % above DFCS {jd:.2} %"));
            }
            if ja.is_nan() || ja > limit {
                failures.push(format!(
                    "{r} {spec}: ATTC {ja:.2} % above limit {limit:.2} %"
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Measured ATTC J2 (%) on whole records at `--scale fit`, seed 1 (identified with the plain
/// protocol's emphasised drive, session 37). (CLS090 bare measures 3.14 %, not π.)
#[allow(clippy::approx_constant)]
const MEASURED_WHOLE: [(&str, &str, f64); 18] = [
    ("RSN1106_KOBE_KJM000.AT2", "bare", 3.53),
    ("RSN1106_KOBE_KJM000.AT2", "1story", 4.68),
    ("RSN1106_KOBE_KJM000.AT2", "3story", 6.43),
    ("RSN1106_KOBE_KJM090.AT2", "bare", 3.93),
    ("RSN1106_KOBE_KJM090.AT2", "1story", 4.81),
    ("RSN1106_KOBE_KJM090.AT2", "3story", 5.98),
    ("KOBE_NIS090.AT2", "bare", 3.01),
    ("KOBE_NIS090.AT2", "1story", 4.85),
    ("KOBE_NIS090.AT2", "3story", 4.31),
    ("RSN753_LOMAP_CLS000.AT2", "bare", 4.56),
    ("RSN753_LOMAP_CLS000.AT2", "1story", 7.40),
    ("RSN753_LOMAP_CLS000.AT2", "3story", 9.67),
    ("RSN753_LOMAP_CLS090.AT2", "bare", 3.14),
    ("RSN753_LOMAP_CLS090.AT2", "1story", 4.87),
    ("RSN753_LOMAP_CLS090.AT2", "3story", 4.65),
    ("RSN787_LOMAP_SLC360.AT2", "bare", 3.49),
    ("RSN787_LOMAP_SLC360.AT2", "1story", 4.57),
    ("RSN787_LOMAP_SLC360.AT2", "3story", 6.15),
];

/// Why: a poor identification must never silently become a poor controller: 0.01 V of
/// excitation is refused at design time with exit 2, naming the gate and what to change.
#[test]
fn weak_identification_is_refused_with_the_gate_named() {
    let dir = tempfile::tempdir().expect("tmp");
    let id = dir.path().join("weak.h5");
    let o = bench()
        .args(["identify", "--amplitude-v", "0.01", "--out"])
        .arg(&id)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("FAIL") && out.contains("coherence u→x"),
        "{out}"
    );
    let run_out = dir.path().join("run.h5");
    let o = bench()
        .args(["run", "--controller", "attc", "--duration", "5", "--ident"])
        .arg(&id)
        .arg("--out")
        .arg(&run_out)
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("coherence u→x (mean γ²)") && err.contains("--amplitude-v"),
        "{err}"
    );
    assert!(!run_out.exists());
}

/// Why: a researcher's own controller must run through the same pipeline as the built-in
/// ones — identification handed to its design, pre-test check, metrics, run file under
/// its own name — and a design it builds from the identification is what runs.
#[test]
fn a_users_controller_runs_through_the_same_pipeline() {
    use shakebench::control::{ControlInput, ControlOutput, Controller};
    use shakebench::lab::{ControllerFactory, write_run};
    use shakebench::records::Reference;
    struct Hold(f64);
    impl Controller for Hold {
        fn name(&self) -> &str {
            "hold"
        }
        fn update(&mut self, i: &ControlInput) -> ControlOutput {
            let u = -self.0 * i.sensed.actuator_displacement_m;
            ControlOutput {
                command_v: u,
                feedback_v: u,
                ..Default::default()
            }
        }
        fn reset(&mut self) {}
        fn design(&self) -> serde_json::Value {
            serde_json::json!({ "type": "hold", "kp_v_per_m": self.0 })
        }
    }
    struct HoldDesign;
    impl ControllerFactory for HoldDesign {
        fn name(&self) -> &str {
            "hold"
        }
        fn build(
            &self,
            d: Option<&DesignInputs>,
            _r: &Reference,
        ) -> anyhow::Result<Box<dyn Controller>> {
            // 2 Hz crossover from the identified integrator gain.
            let d = d.ok_or_else(|| anyhow::anyhow!("needs identification"))?;
            let s = num_complex::Complex64::new(0.0, 1e-4);
            let g = (s * d.h_xu.eval(s)).norm();
            Ok(Box::new(Hold(std::f64::consts::TAU * 2.0 / g)))
        }
    }
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("hold.h5");
    let mut cfg = RunConfig::new(
        "synthetic",
        "bare",
        ControllerChoice::Custom(std::sync::Arc::new(HoldDesign)),
        &out,
    )
    .expect("config");
    cfg.condition.duration_s = Some(4.0);
    cfg.condition.pad_s = 1.0;
    let o = execute_with(&cfg, Some(design("bare"))).expect("run");
    write_run(&cfg.out, &cfg, &o).expect("write");
    assert!(o.metrics.tracking.j2_nrmse_pct.is_finite());
    assert_eq!(o.design["type"], "hold");
    let kp = o.design["kp_v_per_m"].as_f64().expect("gain");
    assert!(
        (kp / 150.0 - 1.0).abs() < 0.2,
        "designed from the fit: {kp} V/m"
    );
    let f = hdf5::File::open(&out).expect("h5");
    let name: hdf5::types::VarLenUnicode = f
        .attr("controller")
        .and_then(|a| a.read_scalar())
        .expect("controller");
    assert_eq!(name.as_str(), "hold");
}

/// Why: the chain must design on tables nobody tuned it for, not only on the shipped one:
/// a 10 ms valve (DFCS's plain gain-margin rule left its PI loop 5.7 dB and the baseline
/// refused to design) and a second-order valve (the fit's spare pole settled at 0.003 Hz
/// beside a zero, DFCS's gate read −59 dB), and a whole other table — 4 t on a 0.01 m²
/// piston, oil column at 17 Hz, 50 µm LVDT — whose identification the LVDT coherence gate
/// refused over a fixed 0.3–50 Hz (0.86). Both designs must pass their gates, DFCS's
/// loop must have its 6 dB, and ATTC must still beat DFCS on Kobe's first 20 s
/// (measured on the 4 t table: bare 8.3 against 9.5 %, 3story 9.8 against 11.1 %).
#[test]
fn both_designs_pass_their_gates_on_tables_nobody_tuned() {
    if !crate::common::records_available("both_designs_pass_their_gates_on_tables_nobody_tuned") {
        return;
    }
    let tables: [&[(&str, &str)]; 3] = [
        &[
            ("valve_time_constant_s", "0.01"),
            ("valve_dead_time_s", "0.008"),
        ],
        &[("valve_model", "second_order")],
        crate::common::FOUR_TONNE_TABLE,
    ];
    for sets in tables {
        for spec in ["bare", "3story"] {
            let p = scene(spec, sets);
            let d = prepare(&p, Fidelity::Nonlinear, 1, None).expect("identification passes");
            assert!(
                d.h_xu
                    .poles()
                    .iter()
                    .all(|z| z.norm() == 0.0 || z.norm() > 0.1),
                "{sets:?} {spec}: a pole below the band: {:?}",
                d.h_xu.poles()
            );
            let mut j2 = Vec::new();
            for choice in [
                ControllerChoice::Attc(AttcSettings::default()),
                ControllerChoice::Dfcs(DfcsSettings::default()),
            ] {
                let mut cfg = RunConfig::new("RSN1106_KOBE_KJM000.AT2", spec, choice, "unused.h5")
                    .expect("config");
                cfg.scene = p.clone();
                cfg.condition.duration_s = Some(20.0);
                let o = execute_with(&cfg, Some(d.clone()))
                    .unwrap_or_else(|e| panic!("{sets:?} {spec}: {e}"));
                j2.push(o.metrics.tracking.j2_nrmse_pct);
            }
            let r = vec![0.0; 64];
            let dfcs = shakebench::control::DfcsParams::design(
                &d.h_xu,
                &r,
                4096.0,
                &DfcsSettings::default(),
            )
            .expect("DFCS design");
            let m = dfcs.margins();
            println!(
                "{sets:?} {spec}: ATTC {:.2} %, DFCS {:.2} %, DFCS {m:?}",
                j2[0], j2[1]
            );
            assert!(m.gain_margin_db >= 5.99, "{sets:?} {spec}: {m:?}");
            assert!(
                j2[0] < j2[1],
                "{sets:?} {spec}: ATTC {:.2} % vs DFCS {:.2} %",
                j2[0],
                j2[1]
            );
        }
    }
}

/// Why: on a table nobody tuned for (session 25, drawn at random: a 2.9e-4 m³/(s·V) valve on
/// a 0.82e-3 m² piston with a 9.5 ms dead time) the protocol's 0.5 V of then drove the table
/// so far into its nonlinearity that both fits missed their gate (0.17 > 0.15) and no
/// design was made; a lab lowers the drive. From 0.5 V (a flow-linearised design's level) the
/// identification must step down to where the fits hold and say so; the plain protocol's
/// 0.25 V (session 36) is that level, designs there, and `bench identify` makes the same
/// identification as a run. There its drive loads the valve by 25 % of P_s − P_r rms, so
/// since session 45 the level is halved once more for that (to 0.125 V, 14.4 %), and both
/// steps are named. Measured (synthetic, bare, at fit): ATTC 5.2 %, DFCS 6.4 % at 0.25 V
/// (4.76 / 6.07 % with session 44's protocol); at 0.125 V 4.06 / 5.38 %. Limits: ATTC ≤
/// 6.5 % and below DFCS.
#[test]
fn an_identification_steps_its_level_down_where_the_fits_miss() {
    use shakebench::lab::{COMPENSATED_AMPLITUDE_V, IdentifyOptions, identify_at_a_linear_level};
    let sets = [
        ("table_mass_kg", "602.9"),
        ("piston_area_m2", "0.0008153"),
        ("valve_gain_m3_per_s_per_v", "0.0002934"),
        ("supply_pressure_pa", "2.106e7"),
        ("bulk_modulus_pa", "1.265e9"),
        ("chamber_volume_m3", "0.0004795"),
        ("base_stiffness_n_per_m", "2.114e8"),
        ("guide_friction_coefficient", "0.002236"),
        ("valve_time_constant_s", "0.002874"),
        ("valve_dead_time_s", "0.009537"),
        ("stroke_m", "0.07372"),
    ];
    let p = scene("bare", &sets);
    // A flat drive, as the level's steps were measured on (the plain protocol's emphasis
    // at 0.5 V moves this table by 24 % of its stroke and is lowered first).
    let o = IdentifyOptions {
        amplitude_v: COMPENSATED_AMPLITUDE_V,
        emphasis_below_hz: 0.0,
        emphasis_gain: 1.0,
        ..IdentifyOptions::for_seed(1)
    };
    let made = identify_at_a_linear_level(&p, Fidelity::Nonlinear, &o).expect("identification");
    assert_eq!(made.id.options.amplitude_v, 0.125, "{:?}", made.notes);
    for said in [
        "identified at 0.25 V rms, not the protocol's 0.5 V",
        "identified at 0.125 V rms, not 0.25 V: at 0.25 V the drive loaded the valve",
    ] {
        assert!(
            made.notes.iter().any(|n| n.contains(said)),
            "{said}: {:?}",
            made.notes
        );
    }
    adapted_table_designs_and_runs("bare", &sets, "identified over 4 realisations", 6.5);
}

/// Why: on a table drawn at random in session 26 (a 1.9e-3 m² piston on a 7.4e-5 m³/(s·V)
/// valve, 9.3 ms spool, 7 ms dead time: little displacement per volt) only the LVDT's
/// coherence failed at the protocol's 0.5 V (0.849 of the lines ≥ 0.8, limit 0.9) and no
/// design was made; a lab raises the drive. The identification must step up, say so, and
/// `bench identify` make the same. At the plain protocol's 0.25 V (session 36) the LVDT's
/// coherence fails further (0.744) and one realisation's fits miss with it (0.186): noise,
/// so the level still goes up, 0.25 → 0.5 → 1 V. Measured (synthetic, 1story): made at
/// 1 V; ATTC 9.37 %, DFCS 10.41 %. Limits: ATTC ≤ 10 % and below DFCS.
#[test]
fn an_identification_steps_its_level_up_where_only_the_coherence_fails() {
    let sets = [
        ("table_mass_kg", "701.5"),
        ("piston_area_m2", "0.0019"),
        ("valve_gain_m3_per_s_per_v", "7.351e-05"),
        ("supply_pressure_pa", "2.025e+07"),
        ("bulk_modulus_pa", "4.669e+08"),
        ("chamber_volume_m3", "0.0004124"),
        ("stroke_m", "0.03633"),
        ("rated_velocity_m_per_s", "0.3264"),
        ("valve_time_constant_s", "0.009349"),
        ("valve_dead_time_s", "0.007028"),
        ("base_stiffness_n_per_m", "2.062e+08"),
        ("guide_friction_coefficient", "0.006927"),
    ];
    adapted_table_designs_and_runs("1story", &sets, "identified at 1 V rms", 10.0);
}

/// A table whose valve is 2.6× the shipped one's on 0.53× its piston (9.9 ms dead time,
/// ±31 mm stroke, 1.2 t, 0.6 L of oil): the centring loop's crossover moves from 0.26 to
/// 1.2 Hz and its gain margin at the loaded oil column (6.3 Hz) from 32 to 4 dB.
const SHORT_MARGIN_TABLE: [(&str, &str); 6] = [
    ("stroke_m", "0.031"),
    ("valve_gain_m3_per_s_per_v", "2.83e-4"),
    ("valve_dead_time_s", "0.0099"),
    ("table_mass_kg", "1200"),
    ("piston_area_m2", "0.7e-3"),
    ("chamber_volume_m3", "6e-4"),
];

/// Why: the protocol's centring loop, fixed at 20 V/m, left 4 dB of gain margin on
/// [`SHORT_MARGIN_TABLE`] with the 3story: its sensitivity amplified what the table answers
/// nonlinearly, the fits missed at every level (0.15–0.19) and no controller was designed
/// (session 25's refused random table). The loop must be sized from what it measured, say
/// so, `bench identify` must make the same identification, and the design must run.
/// Measured (synthetic, 3story): K_p 3.3 V/m, fits 0.090 / 0.100 (averaged over four
/// realisations since: 0.047 / 0.056), ATTC 20.0 % (19.8 %), DFCS 35.5 % (32.6 %); at the
/// plain protocol's 0.25 V (session 36) the margin at 20 V/m measures 2.4 dB and the loop
/// is sized to K_p 2.64 V/m; there the drive loads the valve by 17 % of P_s − P_r rms, and
/// since session 45 the level is halved for it (0.125 V, 9.5 %): ATTC 13.15 → 11.90 %.
/// Limits: ATTC ≤ 22 % and below DFCS.
#[test]
fn the_centring_loop_is_sized_where_the_protocols_gain_leaves_no_margin() {
    adapted_table_designs_and_runs(
        "3story",
        &SHORT_MARGIN_TABLE,
        "the centring loop identified at K_p 2.6",
        22.0,
    );
}

/// The protocol's identification of `spec` on the table `sets` (which adapts to the
/// table) must pass its gates and say `note`; ATTC and DFCS designed from it run the
/// synthetic motion, ATTC within `attc_max` % and below DFCS; and `bench identify` with
/// the protocol's options makes the same identification (note and fit).
fn adapted_table_designs_and_runs(spec: &str, sets: &[(&str, &str)], note: &str, attc_max: f64) {
    let p = scene(spec, sets);
    let d = prepare(&p, Fidelity::Nonlinear, 1, None).expect("identification passes");
    assert!(
        d.notes.iter().any(|n| n.contains(note)),
        "the identification must say \"{note}\": {:?}",
        d.notes
    );
    let mut j2 = Vec::new();
    for choice in [
        ControllerChoice::Attc(AttcSettings::default()),
        ControllerChoice::Dfcs(DfcsSettings::default()),
    ] {
        let mut cfg = RunConfig::new("synthetic", spec, choice, "unused.h5").expect("config");
        cfg.scene = p.clone();
        let o = execute_with(&cfg, Some(d.clone())).expect("run");
        j2.push(o.metrics.tracking.j2_nrmse_pct);
    }
    assert!(
        j2[0] <= attc_max && j2[0] < j2[1],
        "ATTC {:.2} % vs DFCS {:.2} %",
        j2[0],
        j2[1]
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("id.h5");
    let mut args = vec!["identify".to_string(), "--specimen".into(), spec.into()];
    for (k, v) in sets {
        args.push("--set".into());
        args.push(format!("{k}={v}"));
    }
    args.push("--out".into());
    args.push(file.display().to_string());
    let out = bench().args(&args).output().expect("bench identify");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains(note),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let from_file = prepare(&p, Fidelity::Nonlinear, 1, Some(file.as_path())).expect("file design");
    assert_eq!(from_file.h_au, d.h_au, "the file's fit must be the run's");
}

/// A table nobody tuned for (session 26's draw 4, every key at once): 1.7 t on a
/// 1.3e-3 m² piston with 9 ms of valve dead time and 2.7 × the guides' friction.
pub(crate) const HEAVY_TABLE: [(&str, &str); 12] = [
    ("table_mass_kg", "1710"),
    ("piston_area_m2", "0.001307"),
    ("valve_gain_m3_per_s_per_v", "8.006e-05"),
    ("supply_pressure_pa", "2.062e+07"),
    ("bulk_modulus_pa", "1.341e+09"),
    ("chamber_volume_m3", "0.0007238"),
    ("stroke_m", "0.1212"),
    ("rated_velocity_m_per_s", "0.8416"),
    ("valve_time_constant_s", "0.00643"),
    ("valve_dead_time_s", "0.008997"),
    ("base_stiffness_n_per_m", "1.47e+08"),
    ("guide_friction_coefficient", "0.007967"),
];

/// Why: on [`HEAVY_TABLE`] with the 3story one realisation of the protocol's excitation
/// fits only the paper's 3/5 (error 0.127) and misses the specimen's modes: the table's
/// periodic nonlinear distortion, which every period of one realisation repeats. The
/// protocol must identify over four there (and say so, and `bench identify` alike), and
/// the designs must be the better for it. Measured (synthetic motion, 30 s at fit): fits
/// 0.052 / 0.049 (7/9); ATTC 13.1 % (one realisation 14.4 %), DFCS 18.9 % (21.0 %);
/// flow,friction 2.71 % against 5.38 % from `bench identify --realizations 1`. Limits:
/// ATTC ≤ 14 % and below DFCS; flow,friction ≤ 3.2 % and ≤ 0.7 × one realisation's.
#[test]
fn a_table_whose_one_realisation_misses_its_fits_is_identified_over_four() {
    use shakebench::lab::{Compensation, execute, prepare_compensated};
    adapted_table_designs_and_runs(
        "3story",
        &HEAVY_TABLE,
        "identified over 4 realisations",
        14.0,
    );
    let p = scene("3story", &HEAVY_TABLE);
    let comp = Compensation::parse("flow,friction").expect("compensation");
    let dir = tempfile::tempdir().expect("tempdir");
    let one = dir.path().join("one.h5");
    let mut args: Vec<String> = ["identify", "--specimen", "3story", "--realizations", "1"]
        .map(String::from)
        .into();
    for (k, v) in HEAVY_TABLE {
        args.push("--set".into());
        args.push(format!("{k}={v}"));
    }
    args.extend(["--compensation".into(), comp.name().into(), "--json".into()]);
    args.extend(["--out".into(), one.display().to_string()]);
    let out = bench().args(&args).output().expect("bench identify");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(
        v["identified"]["realizations"], 1,
        "an explicit --realizations 1 must be kept: {v}"
    );
    let mut cfg = RunConfig::new(
        "synthetic",
        "3story",
        ControllerChoice::Attc(AttcSettings::default()),
        "unused.h5",
    )
    .expect("config");
    cfg.scene = p.clone();
    cfg.compensation = comp;
    let d_one = prepare_compensated(&p, Fidelity::Nonlinear, 1, Some(one.as_path()), comp)
        .expect("one realisation's design");
    let j_one = execute_with(&cfg, Some(d_one))
        .expect("run")
        .metrics
        .tracking
        .j2_nrmse_pct;
    let j_avg = execute(&cfg).expect("run").metrics.tracking.j2_nrmse_pct;
    assert!(
        j_avg <= 3.2 && j_avg <= 0.7 * j_one,
        "flow,friction: protocol {j_avg:.2} %, one realisation {j_one:.2} %"
    );
}

/// Why: one realisation's FRF carries the periodic distortion its periods repeat, which
/// `--realizations` is for: on [`SHORT_MARGIN_TABLE`] with the protocol's 20 V/m kept
/// (no sizing), one realisation fits to 0.188 and four to 0.082 (u→a). Limits: four
/// realisations at most 0.6 × one's error, and the mean coherence no lower.
#[test]
fn averaging_realisations_takes_out_the_distortion_one_realisation_repeats() {
    use shakebench::lab::{IdentifyOptions, fit_models, identify};
    let p = scene("3story", &SHORT_MARGIN_TABLE);
    let fit = |realizations: usize| {
        let o = IdentifyOptions {
            realizations,
            ..IdentifyOptions::for_seed(1)
        };
        let id = identify(&p, Fidelity::Nonlinear, &o).expect("identification");
        let res = id.resolution_hz(p.control_rate_hz);
        let (a, _) = fit_models(&id.frf, res).expect("fits");
        let c = &id.frf.coherence_acceleration;
        (a.fit_error, c.iter().sum::<f64>() / c.len() as f64)
    };
    let ((e1, c1), (e4, c4)) = (fit(1), fit(4));
    assert!(
        e4 <= 0.6 * e1,
        "fit error u→a: 1 realisation {e1:.3}, 4: {e4:.3}"
    );
    assert!(c4 >= c1 - 1e-3, "coherence {c1:.4} → {c4:.4}");
}

/// Why: a design inverts the table the identification saw; a file identified on the bare
/// table used for a run with a specimen on it designed silently for the wrong plant. It is
/// refused with exit 2, naming both specimens and the command that identifies the right one.
#[test]
fn ident_file_of_another_specimen_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let id = dir.path().join("id.h5");
    let o = bench()
        .args(["identify", "--out"])
        .arg(&id)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bench()
        .args(["run", "--specimen", "1story", "--duration", "3", "--ident"])
        .arg(&id)
        .arg("--out")
        .arg(dir.path().join("r.h5"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bare specimen") && err.contains("bench identify --specimen 1story"),
        "{err}"
    );
    assert!(!dir.path().join("r.h5").exists(), "nothing written");
}

/// Why: an identification of another table (here one `--set` apart) still designs, as a
/// lab's old identification does, but the user must be told which keys differ; the same
/// table says nothing.
#[test]
fn ident_file_of_another_table_is_named_in_a_note() {
    let dir = tempfile::tempdir().expect("tmp");
    let id = dir.path().join("id.h5");
    let o = bench()
        .args([
            "identify",
            "--set",
            "guide_friction_coefficient=0.004",
            "--out",
        ])
        .arg(&id)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = |sets: &[&str]| {
        let mut c = bench();
        c.args(["run", "--duration", "2", "--overwrite", "--ident"])
            .arg(&id)
            .arg("--out")
            .arg(dir.path().join("r.h5"));
        for s in sets {
            c.args(["--set", s]);
        }
        let o = c.output().expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = run(&[]);
    assert!(
        err.contains("note: --ident")
            && err.contains("guide_friction_coefficient (file: 0.004, this run: 0.003)"),
        "{err}"
    );
    let err = run(&["guide_friction_coefficient=0.004"]);
    assert!(!err.contains("note: --ident"), "{err}");
}
