//! Beyond the paper: pressure-based compensations and drive-file iteration, each judged
//! against plain ATTC on the same reference, seed and protocol. Limits are measured values
//! with a stated margin (README, "Compensation and drive-file iteration").

use crate::common::{assert_refused, bench, records_available, scene};
use shakebench::control::AttcSettings;
use shakebench::control::FlowParams;
use shakebench::lab::{
    Adapt, Compensation, ControllerChoice, DpDesignLimits, Fidelity, IdentifyOptions, RunConfig,
    execute, execute_with, identify, identify_adapted, identify_compensated,
};
use shakebench::plant::hydraulics::{ActuatorParams, NonlinearActuator};

/// Why: the linearisation must undo the valve's square-root law, so that the flow
/// under load equals the no-load flow k_v·u (the model the design inverts).
#[test]
fn flow_linearisation_restores_no_load_flow_under_load() {
    let p = ActuatorParams::default();
    let dp_valve = p.supply_pa - p.return_pa;
    let pm = 0.5 * (p.supply_pa + p.return_pa);
    let f = FlowParams::default();
    for (u, p_l) in [(2.0, 8e6), (-2.0, 8e6), (3.0, -5e6), (-1.0, -1.2e7)] {
        let uc = f.linearise(u, p_l, dp_valve);
        // The spool at rest on the command (first-order valve), pressures held.
        let spool = uc / p.full_scale_v;
        let q = flow_at(&p, spool, pm + 0.5 * p_l, pm - 0.5 * p_l);
        let want = p.valve_gain * u;
        assert!(
            (q - want).abs() < 2e-3 * want.abs(),
            "u {u} V, P_L {p_l} Pa: flow {q} vs k_v·u {want}"
        );
    }
}

/// Flow into chamber 1 of the nonlinear valve at a held spool and pressures.
fn flow_at(p: &ActuatorParams, spool: f64, p1: f64, p2: f64) -> f64 {
    let mut a = NonlinearActuator::new(p.clone());
    a.set_pressures(p1, p2);
    a.set_spool(spool);
    a.state().flow_m3_per_s
}

/// ATTC on a 40 s window of a shared record at `--scale fit`, seed 1, with `comp`.
fn attc_run(record: &str, spec: &str, comp: &str) -> shakebench::lab::RunOutcome {
    attc_on(None, record, spec, Some(40.0), comp)
}

/// Its J2, %.
fn attc_j2(record: &str, spec: &str, comp: &str) -> f64 {
    attc_run(record, spec, comp).metrics.tracking.j2_nrmse_pct
}

/// ATTC on the table `p` (the shipped one with `spec`: `None`), `duration_s` of `record`
/// (all of it: `None`) at `--scale fit`, seed 1, with `comp`.
fn attc_on(
    p: Option<&shakebench::scene::SceneParams>,
    record: &str,
    spec: &str,
    duration_s: Option<f64>,
    comp: &str,
) -> shakebench::lab::RunOutcome {
    let mut cfg = RunConfig::new(
        record,
        spec,
        ControllerChoice::Attc(AttcSettings::default()),
        "unused.h5",
    )
    .expect("config");
    if let Some(p) = p {
        cfg.scene = p.clone();
    }
    cfg.condition.duration_s = duration_s;
    cfg.compensation = Compensation::parse(comp).expect("compensation");
    execute(&cfg).expect("run")
}

/// [`attc_on`] over the first 20 s of `record`.
fn run_20s(
    p: &shakebench::scene::SceneParams,
    record: &str,
    spec: &str,
    comp: &str,
) -> shakebench::lab::RunOutcome {
    attc_on(Some(p), record, spec, Some(20.0), comp)
}

/// The tracking metrics of [`run_20s`].
fn tracking_20s(
    p: &shakebench::scene::SceneParams,
    record: &str,
    spec: &str,
    comp: &str,
) -> shakebench::signal::TrackingMetrics {
    run_20s(p, record, spec, comp).metrics.tracking
}

/// The notes of the design a run was made with.
fn design_notes(o: &shakebench::lab::RunOutcome) -> Vec<String> {
    o.design_inputs
        .as_ref()
        .map(|d| d.notes.clone())
        .unwrap_or_default()
}

/// J2 (%) of [`attc_on`] over the first 20 s of `record`.
fn j2_20s(p: &shakebench::scene::SceneParams, record: &str, spec: &str, comp: &str) -> f64 {
    tracking_20s(p, record, spec, comp).j2_nrmse_pct
}

/// Why: each compensation must keep earning its place. Measured J2 (40 s of KJM000 at
/// --scale fit; plain ATTC since session 37 identified with its emphasised drive, bare
/// 2.87 %, 3story 6.15 %, so flow's ratios are 0.80× and 0.51×, dp alone 5.89 %):
/// bare 3.35 % plain → 2.31 % with flow (0.69×); 3story 6.34 % → 3.16 % with
/// flow (0.50×), 6.09 % with dp (0.96×: on the deviation from the expected pressure it
/// damps the oil column's ringing, not the valve law's error; 6.27 % before its lead) and
/// 2.62 % with flow,dp (0.41×, 0.83× flow alone; 2.96 % before the lead); the friction
/// feed-forward: 6.01 % alone (0.95× plain) and
/// 1.46 % with flow (0.46× flow alone). Limits: 0.85×, 0.60×, dp never worse, 0.55× and
/// 0.98× flow, 0.98×, 0.60×, and flow,friction ≤ 2 % (issue #15 asks ≤ 3 %).
#[test]
fn each_compensation_beats_plain_attc_on_the_same_run() {
    if !records_available("each_compensation_beats_plain_attc_on_the_same_run") {
        return;
    }
    let rec = "RSN1106_KOBE_KJM000.AT2";
    let bare = attc_j2(rec, "bare", "none");
    let bare_flow = attc_j2(rec, "bare", "flow");
    assert!(
        bare_flow < 0.85 * bare,
        "flow: {bare_flow:.2} % vs plain {bare:.2} % (bare)"
    );
    let s3 = attc_j2(rec, "3story", "none");
    let s3_flow = attc_j2(rec, "3story", "flow");
    assert!(
        s3_flow < 0.60 * s3,
        "flow: {s3_flow:.2} % vs plain {s3:.2} % (3story)"
    );
    let s3_dp = attc_j2(rec, "3story", "dp");
    let s3_both = attc_j2(rec, "3story", "flow,dp");
    assert!(s3_dp < s3, "dp: {s3_dp:.2} % vs plain {s3:.2} % (3story)");
    assert!(
        s3_both < 0.55 * s3 && s3_both < 0.98 * s3_flow,
        "flow,dp: {s3_both:.2} % vs plain {s3:.2} %, flow {s3_flow:.2} % (3story)"
    );
    let s3_fr = attc_j2(rec, "3story", "friction");
    assert!(
        s3_fr < 0.98 * s3,
        "friction: {s3_fr:.2} % vs plain {s3:.2} % (3story)"
    );
    let s3_flow_fr = attc_j2(rec, "3story", "flow,friction");
    assert!(
        s3_flow_fr < 0.60 * s3_flow && s3_flow_fr <= 2.0,
        "flow,friction: {s3_flow_fr:.2} % vs flow {s3_flow:.2} % (3story)"
    );
}

/// Why: the embedded broadband test (flat to 30 Hz, where the oil column sits) is the
/// input furthest from a linear design's reach; the flow linearisation with the ΔP loop
/// must still take its error out. Measured (`white-noise`, bare, --scale fit): plain ATTC
/// 22.6 % (20–35 Hz 21.5 %), flow,dp 1.43 % (1.65 % before the ΔP loop's lead).
/// Limits: plain above 15 % (so the test keeps
/// meaning what it says), flow,dp ≤ 2.2 % and below 0.1 × plain.
#[test]
fn flow_dp_takes_the_broadband_tests_oil_column_error_out() {
    let plain = attc_j2("white-noise", "bare", "none");
    let comp = attc_j2("white-noise", "bare", "flow,dp");
    assert!(
        plain > 15.0 && comp <= 2.2 && comp < 0.1 * plain,
        "white-noise: plain {plain:.2} %, flow,dp {comp:.2} %"
    );
}

/// Why: at --scale fit a record takes the piston to 66 of its 76 mm, where the small
/// chamber's oil is 1.5× stiffer and leaks more of the flow: the law must take the
/// reference's motion at the time the valve acts (from the whole reference, not a
/// first-order extrapolation) and the fitted cross-port leakage, weighed by the chambers.
/// Measured on 40 s of Loma Prieta CLS090 with the 1story, flow,friction: J2 1.29 %,
/// noise-free 0.54 % (0.81 % as counted before session 24, with the sensor's delay; the law
/// before both: 1.61 / 1.06 %; on unseen Manjil 1story they took 3.77 → 1.66 %).
/// Limits: 1.45 % and 0.65 %.
#[test]
fn flow_law_holds_off_mid_stroke() {
    if !records_available("flow_law_holds_off_mid_stroke") {
        return;
    }
    let out = attc_run("RSN753_LOMAP_CLS090.AT2", "1story", "flow,friction");
    let stroke = out.peaks.actuator_displacement_m;
    let (j2, true_j2) = (
        out.metrics.tracking.j2_nrmse_pct,
        out.metrics.j2_nrmse_true_pct,
    );
    assert!(
        stroke > 0.06,
        "the test must reach the stroke's end: {stroke} m"
    );
    assert!(
        j2 <= 1.45 && true_j2 <= 0.65,
        "flow,friction off mid stroke: J2 {j2:.2} %, noise-free {true_j2:.2} %"
    );
}

/// A table nobody tuned for, drawn at random in session 25 (every key at once): a
/// 0.88e-3 m² piston on 0.72 L of oil, so its oil column sits at 7 Hz with the 1story.
const RINGING_TABLE: [(&str, &str); 10] = [
    ("table_mass_kg", "651.7"),
    ("piston_area_m2", "0.0008803"),
    ("valve_gain_m3_per_s_per_v", "0.0001492"),
    ("supply_pressure_pa", "2.145e7"),
    ("bulk_modulus_pa", "4.115e8"),
    ("chamber_volume_m3", "0.0007196"),
    ("base_stiffness_n_per_m", "6.587e7"),
    ("guide_friction_coefficient", "0.001338"),
    ("valve_time_constant_s", "0.007761"),
    ("valve_dead_time_s", "0.003395"),
];

/// Why: the flow law is designed from an identification made under the plain-division law;
/// where the excitation loads a lightly damped oil column (50 % of P_s − P_r on this table)
/// through a centring loop left with little margin, that law rings it up to the supply
/// pressure, and a law designed from it was refused by the gates (fit error 0.94). With
/// the protocol's 20 V/m kept, the chain must step its level down until the identification
/// under the law is a linear response, and say so (made at 0.125 V). With the loop sized
/// to the table, as every run's identification is (1.2 dB of gain margin at 20 V/m under
/// the law: K_p 2.3 V/m), the chain needs no step and the law must help. Measured
/// (synthetic motion, 30 s at fit): plain ATTC 13.2 %, flow,friction 1.15 % (2.3 % from the
/// stepped-down chain before the loop was sized), the ATTC loop lowered to its 6 dB.
/// Limits: 2 % and 0.15 × plain.
#[test]
fn flow_chain_steps_its_level_down_where_the_law_rings_the_oil_column() {
    let p = scene("1story", &RINGING_TABLE);
    let kept = identify_adapted(
        &p,
        Fidelity::Nonlinear,
        &IdentifyOptions::for_run(1, Compensation::parse("flow").expect("compensation")),
        Adapt {
            level: true,
            loop_gain: false,
            realizations: true,
            emphasis: true,
        },
    )
    .expect("identification at the protocol's loop");
    assert!(
        kept.notes.iter().any(|n| n.contains("0.125 V rms")),
        "the chain must say it stepped down to 0.125 V: {:?}",
        kept.notes
    );
    let run = |comp: &str| attc_on(Some(&p), "synthetic", "1story", None, comp);
    let plain = run("none").metrics.tracking.j2_nrmse_pct;
    let comp = run("flow,friction");
    let notes = design_notes(&comp);
    assert!(
        notes
            .iter()
            .any(|n| n.contains("the centring loop identified at K_p")),
        "the run's identification must say it sized its loop: {notes:?}"
    );
    // The loop under the law has its oil column at 6.5 Hz: the crossover rule alone left
    // ATTC 4.8 dB of gain margin and was refused; it is lowered to 6 dB (11.1 → 9.7 V/m).
    let (kp, rule) = (
        comp.design["kp_v_per_m"].as_f64().unwrap_or(f64::NAN),
        comp.design["rule_kp_v_per_m"].as_f64().unwrap_or(f64::NAN),
    );
    assert!(
        kp < 0.95 * rule,
        "ATTC K_p {kp} V/m against the rule's {rule}"
    );
    let j2 = comp.metrics.tracking.j2_nrmse_pct;
    assert!(
        j2 <= 2.0 && j2 <= 0.15 * plain,
        "flow,friction {j2:.2} % against plain {plain:.2} %"
    );
}

/// The shipped table with `spec` and a second-order spool at `hz`, damping `zeta`: plain
/// ATTC's J2 on the first 20 s of `record`, and the flow,friction run there.
fn on_a_spool(
    spec: &str,
    hz: &str,
    zeta: &str,
    record: &str,
) -> (f64, shakebench::lab::RunOutcome) {
    let p = scene(
        spec,
        &[
            ("valve_model", "second_order"),
            ("valve_natural_frequency_hz", hz),
            ("valve_damping_ratio", zeta),
        ],
    );
    (
        j2_20s(&p, record, spec, "none"),
        run_20s(&p, record, spec, "flow,friction"),
    )
}

/// The first channel's gain over `ident::LOW_BAND_HZ` against the FRF the design was made
/// from (median |ĥ_au/H_au| − 1).
fn low_band_bias(o: &shakebench::lab::RunOutcome) -> f64 {
    let d = o.design_inputs.as_ref().expect("a designed run");
    shakebench::ident::acceleration_gain_bias(&d.frf, &d.h_au)
        .expect("coherent lines in the low band")
}

/// Why: one realisation's FRF can hold a periodic distortion its fit cannot follow and
/// leave the fit's gain a few per cent off the FRF over 0.5–10 Hz, where a record has most
/// of its acceleration, while the fit's error passes the averaging rule; ATTC's
/// feed-forward then drives the table that much too hard at every frequency the record has.
/// On a coarse 12-bit ADC table (random sensor table 606: a base of 520 kg, its mode at
/// 98 Hz at the fit band's top; a 143 Hz spool; 2 kHz loop) the flow,friction fit (0.070 /
/// 0.076) sat 3.1 % low and flow,friction lost to plain ATTC (Loma Prieta SLC360 bare, 20 s
/// at fit: 4.8 % against 4.4, noise-free 3.7 against 3.2). Averaged over four realisations
/// as a fit that misses, its fit is 0.028 / 0.046 and within 0.5 %: 3.7 % (noise-free 2.1,
/// the accelerometer being 4 % of σ(r) here). Limits: the design's fit within 1 %, and
/// flow,friction's noise-free J2 ≤ 0.85 × plain ATTC's (0.66× measured, 1.16× before).
#[test]
fn a_realisation_whose_fit_gain_sits_off_the_frf_is_averaged_as_a_miss() {
    if !records_available("a_realisation_whose_fit_gain_sits_off_the_frf_is_averaged_as_a_miss") {
        return;
    }
    let p = scene(
        "bare",
        &[
            ("control_rate_hz", "2000"),
            ("valve_model", "second_order"),
            ("valve_natural_frequency_hz", "143.4"),
            ("valve_damping_ratio", "0.63"),
            ("sensor_delay_samples", "0"),
            ("adc_bits", "12"),
            ("lvdt_noise_m", "3.72e-06"),
            ("accelerometer_noise_m_per_s2", "0.0334"),
            ("base_mass_kg", "520.3"),
            ("guide_viscous_ns_per_m", "45.97"),
        ],
    );
    let rec = "RSN787_LOMAP_SLC360";
    let comp = run_20s(&p, rec, "bare", "flow,friction");
    let plain = run_20s(&p, rec, "bare", "none");
    let bias = low_band_bias(&comp);
    assert!(
        bias.abs() <= 0.01,
        "flow,friction fit's low-band gain off by {bias:+.4}"
    );
    let (c, n) = (
        comp.metrics.j2_nrmse_true_pct,
        plain.metrics.j2_nrmse_true_pct,
    );
    assert!(
        c <= 0.85 * n,
        "flow,friction noise-free J2 {c:.2} % against plain ATTC {n:.2} %"
    );
}

/// Why: a servo-valve whose spool is second order near the oil column (31.1 Hz, ζ 0.51) is
/// no first-order lag: the flow law must fit and invert that spool, at the level its law
/// holds, and keep taking the valve law out. Measured (Kobe NIS090 1story, 20 s at fit):
/// plain ATTC 5.23 %, flow,friction 1.93 % (2.35 % when the law took the spool for a lag
/// and stepped its level down to 0.125 V; 4.13 % with the spool at 0.5 V). Limits: 2.6 %
/// and 0.5 × plain.
#[test]
fn a_second_order_valve_gets_a_flow_law_that_inverts_its_spool() {
    if !records_available("a_second_order_valve_gets_a_flow_law_that_inverts_its_spool") {
        return;
    }
    let (plain, comp) = on_a_spool("1story", "31.1", "0.51", "KOBE_NIS090");
    let notes = design_notes(&comp);
    assert!(
        notes.iter().any(|n| n.contains("a second-order spool")),
        "the chain must say it fitted a second-order spool: {notes:?}"
    );
    let j2 = comp.metrics.tracking.j2_nrmse_pct;
    assert!(
        j2 <= 2.6 && j2 <= 0.5 * plain,
        "flow,friction {j2:.2} % against plain {plain:.2} %"
    );
}

/// Why: the flow chain identifies a second-order spool's law at ≤ 0.25 V, and on a slow
/// spool the LVDT's response at 40–50 Hz is then too small beside its noise (coherence
/// share 0.84 against the 0.9 gate); stepping the level up went back down through the same
/// cap, so every flow design was refused (exit 2) on a table plain ATTC runs. The level
/// now goes up from where the chain identified, the cap lifted with it; and the fit with
/// the spool's pole, which holds the 3story's 3.0 Hz mode the paper's structure then
/// misses, is kept (`fits_a_miss_of`). Measured (shipped table, a 20 Hz ζ 0.7 spool,
/// 3story, Loma Prieta CLS000 20 s at fit): refused before; flow,friction 5.8 % from
/// 0.5 V with the paper's fit, 3.10 % with the spool's, against plain ATTC 9.5 % (DFCS
/// 13.0 %). Limits 4 % and 0.45 × plain.
#[test]
fn a_slow_spool_whose_law_is_too_quiet_at_its_cap_is_identified_higher_not_refused() {
    if !records_available(
        "a_slow_spool_whose_law_is_too_quiet_at_its_cap_is_identified_higher_not_refused",
    ) {
        return;
    }
    let (plain, comp) = on_a_spool("3story", "20", "0.7", "RSN753_LOMAP_CLS000");
    let notes = design_notes(&comp);
    assert!(
        notes
            .iter()
            .any(|n| n.contains("flow law identified at 0.5 V rms, not the 0.25 V")),
        "the design must say its spool's law was identified above the cap: {notes:?}"
    );
    let j2 = comp.metrics.tracking.j2_nrmse_pct;
    assert!(
        j2 <= 4.0 && j2 <= 0.45 * plain,
        "flow,friction {j2:.2} % against plain {plain:.2} %"
    );
}

/// The identification of `p` with `--compensation dp` (seed 1) at the flow chain's level
/// (0.5 V), where `flow,dp` designs its ΔP loop and these tests measured it, and its ΔP
/// design made from it (`dp` alone identifies at the plain 0.25 V since session 36).
fn identified_with_dp(
    p: &shakebench::scene::SceneParams,
) -> shakebench::lab::CompensatedIdentification {
    let o = IdentifyOptions {
        amplitude_v: shakebench::lab::COMPENSATED_AMPLITUDE_V,
        ..IdentifyOptions::for_run(1, Compensation::parse("dp").expect("compensation"))
    };
    identify_compensated(p, Fidelity::Nonlinear, &o).expect("identify")
}

/// Why: the ΔP design looked for the oil column above 10 Hz only; on a table whose column
/// sits lower (the random tables of session 25: 7 Hz with the 1story) it took the
/// specimen's coupled mode for it, put the high-pass above the column and a gain that did
/// nothing (peak 0.80 → 0.81×); flow,dp was worse than plain ATTC there (10.5 against
/// 10.0 %; with the column found 6.4 %). Measured here: column 6.9 Hz, peak 8.6× → 1.25×.
#[test]
fn dp_design_finds_an_oil_column_below_10_hz() {
    let p = scene("1story", &RINGING_TABLE);
    let made = identified_with_dp(&p);
    let dp = made.dp.expect("a dp design");
    assert!(
        (5.0..9.0).contains(&dp.oil_column_hz) && dp.peak_ratio_after <= 1.3,
        "{dp:?}"
    );
}

/// Why: the chamber-aware flow linearisation is designed from identifications only; the
/// oil-column test must find the actuator's oil column, L = V_t/(2A), and the flow path
/// the valve's lag and command-to-reading delay (the test may read the scene, the design
/// may not). Measured on the 1story: L 0.1168 m against 0.1145 m (compliance at ±38 mm
/// 0.894× mid stroke's, 0.890× by the geometry), lag 5.25 ms against 5 ms, horizon 5.0 ms
/// against the 4.88 ms dead time + 1 sample of sensor delay.
#[test]
fn oil_column_test_finds_the_actuators_oil_column() {
    use shakebench::lab::{design_flow, oil_column_test};
    let p = scene("1story", &[]);
    let o = IdentifyOptions::for_run(1, Compensation::parse("flow").expect("compensation"));
    let made = identify_compensated(&p, Fidelity::Nonlinear, &o).expect("identify");
    // The shipped table's law holds at the protocol's level: its numbers stay as measured.
    assert!(
        made.id.options.amplitude_v == o.amplitude_v && made.notes.is_empty(),
        "the flow chain left the protocol's level: {:?}",
        made.notes
    );
    let oil = made
        .id
        .options
        .oil_column
        .clone()
        .expect("an oil-column test");
    let want = p.chamber_volume_m3 / (2.0 * p.piston_area_m2);
    assert!(
        (oil.half_length_m / want - 1.0).abs() < 0.05,
        "L {:.4} m vs {want:.4} m ({oil:?})",
        oil.half_length_m
    );
    let geometry = 1.0 - (oil.offset_m / want).powi(2);
    let [c0, cp, cm] = oil.compliance_v_s_per_pa;
    for c in [cp, cm] {
        assert!(
            (c / c0 / geometry - 1.0).abs() < 0.02,
            "compliance {:.3}× mid stroke vs {geometry:.3}×",
            c / c0
        );
    }
    // The same test against the same first (plain-division) identification gives the same
    // number.
    let first = shakebench::lab::identify(&p, Fidelity::Nonlinear, &o).expect("identify");
    let again = oil_column_test(&p, Fidelity::Nonlinear, &o, &first).expect("again");
    assert_eq!(again.half_length_m.to_bits(), oil.half_length_m.to_bits());
    let f = design_flow(
        &made.id.frf,
        &made.id.load_pressure(),
        p.dt(),
        oil.half_length_m,
    )
    .expect("flow design");
    assert!(
        (f.valve_lag_s / p.valve_time_constant_s - 1.0).abs() < 0.10,
        "lag {} s",
        f.valve_lag_s
    );
    let dead = (p.valve_dead_time_s * p.control_rate_hz).round() / p.control_rate_hz
        + p.sensor_delay_samples / p.control_rate_hz;
    assert!(
        (f.horizon_s - dead).abs() < 0.6e-3,
        "horizon {} s vs {dead} s",
        f.horizon_s
    );
}

/// Why: the friction feed-forward is designed from a friction test and the identified
/// FRFs only; what it measures must be the twin's guides and oil (the test may read the
/// scene, the design may not). Measured on the 3story: 18.2 kPa against 17.97 kPa, a
/// 1.12 mm/s transition against 1 mm/s, C_h/k_v 1.048e-9 against 0.999e-9 V·s/Pa, lead
/// 5.25 ms against the 4.88 ms dead time + 1.5 samples, area check 0.991.
#[test]
fn friction_design_measures_the_guides_and_the_oil() {
    let p = scene("3story", &[]);
    let o = IdentifyOptions::for_run(
        1,
        Compensation::parse("flow,friction").expect("compensation"),
    );
    let made = identify_compensated(&p, Fidelity::Nonlinear, &o).expect("identify");
    let f = made.friction.expect("a friction design");
    assert_eq!(made.id.options.friction.as_ref(), Some(&f.params));
    let weight = (p.table_mass_kg + p.specimen_mass_kg()) * 9.81;
    let want_pa = p.guide_friction_coefficient * weight / p.piston_area_m2;
    let fp = &f.params;
    assert!(
        (fp.pressure_pa / want_pa - 1.0).abs() < 0.05,
        "Coulomb {:.0} Pa vs {want_pa:.0} Pa",
        fp.pressure_pa
    );
    let vt = fp.transition_m_per_s / p.guide_friction_transition_m_per_s;
    assert!((0.7..1.5).contains(&vt), "transition {vt:.2}× the scene's");
    let ch = p.chamber_volume_m3 / (4.0 * p.bulk_modulus_pa) / p.valve_gain_m3_per_s_per_v;
    assert!(
        (fp.compliance_v_s_per_pa / ch - 1.0).abs() < 0.10,
        "C_h/k_v {:.3e} vs {ch:.3e}",
        fp.compliance_v_s_per_pa
    );
    let dead = (p.valve_dead_time_s * p.control_rate_hz).round() / p.control_rate_hz
        + 1.5 / p.control_rate_hz;
    assert!(
        (fp.lead_s - dead).abs() < 0.6e-3,
        "lead {} s vs {dead} s",
        fp.lead_s
    );
    assert!(
        (fp.valve_lag_s / p.valve_time_constant_s - 1.0).abs() < 0.10,
        "lag {} s",
        fp.valve_lag_s
    );
    assert!(
        (f.area_check - 1.0).abs() < 0.03,
        "area check {}",
        f.area_check
    );
}

/// Velocity-response (u → v = H_au/jω) peak over the oil-column band relative to its
/// median level at 0.5–1.5 Hz, from a measured FRF.
fn peak_ratio(f: &[f64], h: &[num_complex::Complex64], lim: &DpDesignLimits) -> f64 {
    let v = |i: usize| h[i].norm() / (std::f64::consts::TAU * f[i]);
    let mut level: Vec<f64> = (0..f.len())
        .filter(|&i| f[i] >= lim.level_band_hz.0 && f[i] <= lim.level_band_hz.1)
        .map(v)
        .collect();
    level.sort_by(f64::total_cmp);
    let peak = (0..f.len())
        .filter(|&i| f[i] >= lim.oil_band_hz.0 && f[i] <= lim.oil_band_hz.1)
        .map(v)
        .fold(0.0, f64::max);
    peak / level[level.len() / 2]
}

/// Why: the ΔP feedback is designed from the loop algebra H_au' = H_au/(1 + K·HP·H_pu) on
/// the measured FRFs; the identification made with it closed must show the damping the
/// design predicted (oil-column peak of the velocity response, measured vs predicted within
/// 10 %), and lower than without it; the design's own identification is the open one.
/// Measured on the 3story twin: 5.52× → 4.44× predicted.
#[test]
fn dp_feedback_damps_the_oil_column_as_designed() {
    let p = scene("3story", &[]);
    let o = IdentifyOptions::for_run(
        1,
        Compensation {
            flow: false,
            dp: true,
            friction: false,
        },
    );
    let made = identify_compensated(&p, Fidelity::Nonlinear, &o).expect("identify");
    let dp = made.dp.expect("a dp design");
    // The design's identification is made open (the run's feedback acts on the deviation
    // from the expected pressure): close the loop to see what it does to the plant.
    let closed = IdentifyOptions {
        dp: Some(dp.params.clone()),
        ..o
    };
    let id = identify(&p, Fidelity::Nonlinear, &closed).expect("identify closed");
    let open = peak_ratio(
        &made.id.frf.frequency_hz,
        &made.id.frf.valve_to_acceleration,
        &DpDesignLimits::default(),
    );
    assert!(
        (open / dp.peak_ratio_before - 1.0).abs() < 0.05,
        "the design's identification is the open plant: {open:.2}× vs {:.2}×",
        dp.peak_ratio_before
    );
    let lim = DpDesignLimits::default();
    let measured = peak_ratio(&id.frf.frequency_hz, &id.frf.valve_to_acceleration, &lim);
    assert!(
        dp.peak_ratio_after < 0.85 * dp.peak_ratio_before,
        "the design barely damps: {:.2}× → {:.2}×",
        dp.peak_ratio_before,
        dp.peak_ratio_after
    );
    assert!(
        (measured / dp.peak_ratio_after - 1.0).abs() < 0.10,
        "closed-loop peak {measured:.2}× measured vs {:.2}× predicted",
        dp.peak_ratio_after
    );
    assert!(dp.modulus_margin >= lim.min_modulus_margin);
    assert!(
        dp.damps() && !made.notes.iter().any(|n| n.contains("does not damp")),
        "{:?}",
        made.notes
    );
}

/// A table nobody tuned for (session 27's draw 6, every key at once): 9.2 ms of valve lag
/// and 8.4 ms of dead time against an oil column at 27.5 Hz (a 3.3e-3 m² piston).
const SLOW_VALVE_TABLE: [(&str, &str); 12] = [
    ("table_mass_kg", "822.6"),
    ("piston_area_m2", "0.003268"),
    ("valve_gain_m3_per_s_per_v", "9.304e-05"),
    ("supply_pressure_pa", "1.502e+07"),
    ("bulk_modulus_pa", "5.954e+08"),
    ("chamber_volume_m3", "0.0008723"),
    ("stroke_m", "0.0832"),
    ("rated_velocity_m_per_s", "0.7426"),
    ("valve_time_constant_s", "0.009193"),
    ("valve_dead_time_s", "0.008422"),
    ("base_stiffness_n_per_m", "2.343e+08"),
    ("guide_friction_coefficient", "0.007321"),
];

/// The slow-valve table with a valve slower still (15 ms of lag, 12 ms of dead time).
fn slower_valve_table() -> Vec<(&'static str, &'static str)> {
    SLOW_VALVE_TABLE
        .iter()
        .map(|&(k, v)| match k {
            "valve_time_constant_s" => (k, "0.015"),
            "valve_dead_time_s" => (k, "0.012"),
            _ => (k, v),
        })
        .collect()
}

/// Why: where the valve answers the load pressure too late for any gain or lead to damp
/// the oil column, the design must say so, with the figures, and name flow,friction (it
/// once made a design anyway and said nothing: session 27's slow-valve table, flow,dp
/// 5.31 % against plain ATTC's 5.41 %). Measured on that table with 15 ms of valve lag and
/// 12 ms of dead time: peak 3.61× → 3.61× at 27.4 Hz, the lead none.
#[test]
fn a_pressure_feedback_that_cannot_damp_the_oil_column_says_so() {
    let p = scene("bare", &slower_valve_table());
    let made = identified_with_dp(&p);
    let dp = made.dp.expect("a dp design");
    assert!(!dp.damps() && dp.params.lead_deg == 0.0, "{dp:?}");
    assert_eq!(dp.loop_params().gain_v_per_pa, 0.0, "the loop left open");
    assert!(
        made.notes
            .iter()
            .any(|n| n.contains("does not damp") && n.contains("flow,friction")),
        "{:?}",
        made.notes
    );
}

/// Why: a phase lead at the oil column gives back what a late valve takes, so the ΔP loop
/// damps a column no gain alone could; the run must gain by it. Measured on session 27's
/// slow-valve table (9.2 ms of lag, 8.4 ms of dead time, column 27.5 Hz): without the lead
/// the best gain predicted 5.38× → 5.41×; with it 5.38× → 3.96× (60°), and Loma Prieta
/// SLC360 bare 20 s flow,dp 5.31 → 4.65 % (flow alone 5.31 %). Limits: a lead, the peak
/// below 0.8 × before, flow,dp below 0.93 × flow.
#[test]
fn a_lead_lets_the_pressure_feedback_damp_a_late_valve() {
    if !records_available("a_lead_lets_the_pressure_feedback_damp_a_late_valve") {
        return;
    }
    let p = scene("bare", &SLOW_VALVE_TABLE);
    let made = identified_with_dp(&p);
    let dp = made.dp.expect("a dp design");
    assert!(
        dp.params.lead_deg > 0.0 && dp.peak_ratio_after < 0.8 * dp.peak_ratio_before,
        "{dp:?}"
    );
    let j2 = |comp: &str| j2_20s(&p, "RSN787_LOMAP_SLC360.AT2", "bare", comp);
    let (flow, flow_dp) = (j2("flow"), j2("flow,dp"));
    assert!(
        flow_dp < 0.93 * flow,
        "flow,dp {flow_dp:.2} % vs flow {flow:.2} %"
    );
}

/// Why: the lead's bound on the loop's sensitivity is held where the records hold little
/// (above 35 Hz and 1.3 × the column); held from 1.3 × a low column on, it also held back
/// the gain that damps the column, and flow,dp lost to the design without a lead. Measured
/// on a 1.7 t table with its column at 12.8 Hz (Loma Prieta SLC360 bare 20 s): without a
/// lead 5.03 %, with the bound from 1.3 × the column 5.71 %, as it is 4.84 % (30°).
/// Limit 4.95 %.
#[test]
fn a_lead_on_a_low_oil_column_keeps_the_gain_that_damps_it() {
    if !records_available("a_lead_on_a_low_oil_column_keeps_the_gain_that_damps_it") {
        return;
    }
    let p = scene("bare", &crate::workflows::HEAVY_TABLE);
    let j2 = j2_20s(&p, "RSN787_LOMAP_SLC360.AT2", "bare", "flow,dp");
    assert!(j2 <= 4.95, "flow,dp {j2:.2} % on the heavy table");
}

/// `bench iterate RECORD --specimen SPEC --duration 20 --json --out DIR EXTRA…`, its JSON.
fn iterate_json(
    dir: &std::path::Path,
    record: &str,
    spec: &std::ffi::OsStr,
    extra: &[&str],
) -> serde_json::Value {
    let o = bench()
        .args([
            "iterate",
            record,
            "--duration",
            "20",
            "--json",
            "--specimen",
        ])
        .arg(spec)
        .arg("--out")
        .arg(dir)
        .args(extra)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("json")
}

/// The measured J2 of the accepted iterations, in order.
fn accepted_j2(rows: &[serde_json::Value]) -> Vec<f64> {
    rows.iter()
        .filter(|r| r["accepted"].as_bool() == Some(true))
        .map(|r| r["j2_nrmse_pct"].as_f64().expect("j2"))
        .collect()
}

/// Why: drive-file iteration must converge and never hand back a drive that tracks worse;
/// the drive file must replay through `bench run --drive` and be refused for another
/// record or scale. Measured (Kobe KJM000, 20 s, 3story, ATTC): J2 6.83 → 2.15 → 1.33 →
/// 1.20 %; limit 1.5 % after three iterations.
#[test]
fn drive_iteration_converges_and_replays() {
    if !records_available("drive_iteration_converges_and_replays") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let v = iterate_json(
        dir.path(),
        "kobe",
        "3story".as_ref(),
        &["--iterations", "3"],
    );
    let rows = v["iterations"].as_array().expect("iterations");
    let accepted = accepted_j2(rows);
    assert!(accepted.len() >= 3, "{rows:?}");
    assert!(
        accepted.windows(2).all(|w| w[1] <= w[0]),
        "J2 rose between accepted iterations: {accepted:?}"
    );
    let last = *accepted.last().expect("a run");
    assert!(
        last <= 1.5,
        "J2 after iterating: {last:.2} % ({accepted:?})"
    );
    assert!(last < 0.4 * accepted[0], "{accepted:?}");
    let drive = dir.path().join("drive.h5");
    assert!(drive.is_file());
    // Replay: the drive tracks as it did in its last iteration (other noise: within 25 %).
    let out = dir.path().join("replay.h5");
    let o = bench()
        .args([
            "run",
            "kobe",
            "--specimen",
            "3story",
            "--duration",
            "20",
            "--json",
            "--drive",
        ])
        .arg(&drive)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let j2 = r["metrics"]["j2_nrmse_pct"].as_f64().expect("j2");
    assert!(
        (j2 / last - 1.0).abs() < 0.25,
        "replay J2 {j2:.2} % vs last iteration {last:.2} %"
    );
    // Another window (so another scale) and another record are refused, exit 2.
    for args in [
        vec!["kobe", "--duration", "30"],
        vec!["loma-prieta", "--duration", "20"],
    ] {
        let o = bench()
            .arg("run")
            .args(&args)
            .args(["--specimen", "3story", "--drive"])
            .arg(&drive)
            .arg("--out")
            .arg(dir.path().join("refused.h5"))
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("--drive") && err.contains("made"), "{err}");
        assert!(!dir.path().join("refused.h5").exists());
    }
}

/// Why: along the record's trajectory the table is not the white-noise test's (at 27–35 Hz
/// the guides stick at each reversal), so corrections through the test's T alone turn
/// instead of shrinking there; the T the runs' own changes measure must take that band
/// out. Measured (Loma Prieta SLC360, 20 s, 3story, sensors noise-free so the band is not
/// hidden under the accelerometer's floor, 3 iterations): the test's T 6.14 → 2.51 → 2.56
/// (rejected) / 1.92 → 1.69 %, the runs' 6.14 → 2.51 → 1.37 → 0.98 %.
#[test]
fn the_runs_own_frf_takes_out_what_the_tests_cannot() {
    if !records_available("the_runs_own_frf_takes_out_what_the_tests_cannot") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let quiet = [
        "--set",
        "accelerometer_noise_m_per_s2=0",
        "--set",
        "lvdt_noise_m=0",
        "--set",
        "pressure_noise_pa=0",
        "--set",
        "force_noise_n=0",
        "--iterations",
        "3",
    ];
    let last = |source: &str| -> (f64, Vec<f64>) {
        let mut extra = quiet.to_vec();
        extra.extend(["--tf-source", source]);
        let v = iterate_json(
            &dir.path().join(source),
            "RSN787_LOMAP_SLC360",
            "3story".as_ref(),
            &extra,
        );
        let acc = accepted_j2(v["iterations"].as_array().expect("iterations"));
        (*acc.last().expect("a run"), acc)
    };
    let (test, test_rows) = last("test");
    let (runs, runs_rows) = last("runs");
    assert!(
        runs <= 1.2 && runs < 0.75 * test,
        "after 3 iterations: runs' T {runs:.2} % ({runs_rows:?}), test's {test:.2} % ({test_rows:?})"
    );
}

/// Why: a rejected iteration is a table test spent, so once a correction needed half the
/// gain, the next iteration starts from that half instead of overshooting again; and the
/// accepted J2 still never rises. Measured (Loma Prieta SLC360, 20 s, bare, --gain 1, at
/// the accelerometer's floor; session 39's scheduled feed-forward): 2.98 → 2.02 → 1.95 →
/// 1.91 → 1.90 → 1.82, the full-gain 6th iteration 1.86 (rejected), at 0.5 1.80, then
/// 1.79 at 0.5. (Four iterations, as this test had, now take the full gain each time;
/// the 3story case it had before, whose full-gain 2nd iteration was rejected, takes it
/// too: the runs' own T.)
#[test]
fn an_iteration_starts_from_the_gain_last_accepted() {
    if !records_available("an_iteration_starts_from_the_gain_last_accepted") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let v = iterate_json(
        dir.path(),
        "RSN787_LOMAP_SLC360",
        "bare".as_ref(),
        &["--iterations", "7", "--gain", "1"],
    );
    let rows = v["iterations"].as_array().expect("iterations");
    let field = |r: &serde_json::Value, k: &str| r[k].as_f64().expect(k);
    assert!(
        rows.iter().any(|r| r["accepted"].as_bool() == Some(false)),
        "this case is chosen for a rejected full-gain iteration: {rows:?}"
    );
    let mut last_gain = 1.0;
    let mut last_j2 = f64::INFINITY;
    let mut first_of_iteration = 0;
    for r in rows.iter().filter(|r| field(r, "iteration") >= 1.0) {
        let i = field(r, "iteration") as usize;
        if i != first_of_iteration {
            first_of_iteration = i;
            assert!(
                field(r, "gain") <= last_gain + 1e-12,
                "iteration {i} started at gain {} after {last_gain} was accepted: {rows:?}",
                field(r, "gain")
            );
        }
        if r["accepted"].as_bool() == Some(true) {
            assert!(field(r, "j2_nrmse_pct") <= last_j2, "{rows:?}");
            last_gain = field(r, "gain");
            last_j2 = field(r, "j2_nrmse_pct");
        }
    }
    assert!(last_gain < 1.0, "a reduced gain was accepted: {rows:?}");
}

/// Why: a correction can ask for more than the table has (the record at --scale fit sits
/// at 90 % of a limit and the correction adds to it). That drive must not be run, nor end
/// the iteration with nothing written: it counts as a rejected try, the smaller correction
/// is tried, and the drive file is written. Measured (the 4 t table of
/// `both_designs_pass_their_gates_on_tables_nobody_tuned` with two 2 t stories, Kobe
/// 20 s): iteration 2 at gains 0.8 and 0.4 needed 123 % and 107 % of the valve's flow at
/// load, and at 0.2 it ran, 15.2 → 13.5 %; with plain ATTC identified at 0.25 V (session
/// 36) iteration 1 runs 26.8 → 15.4 % and iteration 2 needs 126, 110 and 101.5 % at 0.8,
/// 0.4 and 0.2: none runs, and the drive file is iteration 1's.
#[test]
fn a_correction_beyond_the_envelope_is_not_run_and_the_iteration_goes_on() {
    if !records_available("a_correction_beyond_the_envelope_is_not_run_and_the_iteration_goes_on") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let spec = dir.path().join("heavy2.toml");
    std::fs::write(
        &spec,
        "name = \"heavy2\"\nstory_mass_kg = [2000.0, 2000.0]\n\
         story_stiffness_n_per_m = [1.85e6, 1.85e6]\nstory_damping_ns_per_m = [3000.0, 3000.0]\n\
         story_height_m = 1.0\n",
    )
    .expect("specimen");
    let sets: Vec<String> = crate::common::FOUR_TONNE_TABLE
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let mut extra = vec!["--iterations", "2"];
    for kv in &sets {
        extra.extend(["--set", kv.as_str()]);
    }
    let v = iterate_json(&dir.path().join("it"), "kobe", spec.as_os_str(), &extra);
    let rows = v["iterations"].as_array().expect("iterations");
    let refused: Vec<&serde_json::Value> = rows
        .iter()
        .filter(|r| {
            r["status"]
                .as_str()
                .is_some_and(|s| s.starts_with("beyond envelope"))
        })
        .collect();
    assert!(
        !refused.is_empty(),
        "this case is chosen for a refused drive: {rows:?}"
    );
    for r in &refused {
        assert_eq!(r["accepted"].as_bool(), Some(false));
        assert!(
            r["j2_nrmse_pct"].is_null() && r["out"].as_str() == Some(""),
            "{r:?}"
        );
    }
    let accepted = accepted_j2(rows);
    assert!(accepted.len() >= 2, "{rows:?}");
    let gains: Vec<f64> = refused.iter().filter_map(|r| r["gain"].as_f64()).collect();
    assert!(
        gains.windows(2).all(|w| w[1] < w[0]),
        "each refused try asks for less: {gains:?}"
    );
    assert!(accepted.windows(2).all(|w| w[1] <= w[0]), "{accepted:?}");
    assert!(dir.path().join("it").join("drive.h5").is_file());
}

/// `bench identify --compensation COMP` into `dir/id.h5` (the default scene, bare).
fn identify_file(dir: &std::path::Path, comp: &str) -> std::path::PathBuf {
    let id = dir.join("id.h5");
    let o = bench()
        .args(["identify", "--compensation", comp, "--out"])
        .arg(&id)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    id
}

/// Why: an identification file states the laws it was identified with; one identified
/// with an older flow law or with the ΔP loop closed (before it acted on the deviation)
/// holds a plant a design from it must not invert, so a run refuses it (exit 2, "identify
/// again") and writes nothing.
#[test]
fn ident_file_with_an_older_law_is_refused() {
    use hdf5::types::VarLenUnicode;
    if !records_available("ident_file_with_an_older_law_is_refused") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let id = identify_file(dir.path(), "flow,dp");
    for (group, older) in [
        (
            "identification/dp",
            "u ← u − gain_v_per_pa · HP(P₁ − P₂), HP a bilinear first-order high-pass at highpass_hz",
        ),
        (
            "identification/flow",
            "oil-column test: flow-path compliance C_h/k_v at mid stroke and at ±offset_m",
        ),
    ] {
        let old = dir.path().join("old.h5");
        std::fs::copy(&id, &old).expect("copy");
        {
            let f = hdf5::File::open_rw(&old).expect("open");
            let g = f.group(group).expect("group");
            g.delete_attr("law").expect("delete");
            let v: VarLenUnicode = older.parse().expect("string");
            g.new_attr::<VarLenUnicode>()
                .create("law")
                .and_then(|a| a.write_scalar(&v))
                .expect("write");
        }
        let out = dir.path().join("r.h5");
        let o = bench()
            .args([
                "run",
                "kobe",
                "--duration",
                "5",
                "--compensation",
                "flow,dp",
                "--ident",
            ])
            .arg(&old)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{group}: {err}");
        assert!(err.contains("identify again"), "{group}: {err}");
        assert!(!out.exists(), "{group}: a run file was written");
    }
}

/// Why: an identification made with one compensation must not silently design a
/// controller for another (the feed-forward would invert the wrong plant).
#[test]
fn ident_file_with_another_compensation_is_refused() {
    if !records_available("ident_file_with_another_compensation_is_refused") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let id = identify_file(dir.path(), "flow");
    let o = bench()
        .args(["run", "kobe", "--duration", "5", "--ident"])
        .arg(&id)
        .arg("--out")
        .arg(dir.path().join("r.h5"))
        .output()
        .expect("runs");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--compensation flow"), "{err}");
    let o = bench()
        .args([
            "run",
            "kobe",
            "--duration",
            "5",
            "--compensation",
            "flow",
            "--json",
            "--ident",
        ])
        .arg(&id)
        .arg("--out")
        .arg(dir.path().join("r.h5"))
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Why: the linear twin has no square-root valve law and equal chambers: a flow
/// linearisation there would put in the nonlinearity it takes out (measured: Kobe KJM000
/// 3story J2 0.01 % plain, 20.9 % with flow,friction), so it is refused before anything
/// runs (exit 2, no file), by every command that designs.
#[test]
fn flow_linearisation_on_the_linear_plant_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    for args in [
        vec![
            "run",
            "synthetic",
            "--plant",
            "linear",
            "--compensation",
            "flow",
        ],
        vec!["identify", "--plant", "linear", "--compensation", "flow,dp"],
        vec!["tf", "--plant", "linear", "--compensation", "flow"],
    ] {
        assert_refused(&args, &dir.path().join("refused.h5"), "--plant linear");
    }
}

/// Why: the friction feed-forward's design (friction test, flow path) travels in the
/// identification file, so `bench identify --compensation friction` then `--ident` runs
/// exactly what the internal design runs: every metric bit for bit.
#[test]
fn friction_ident_file_gives_the_internal_design_bit_for_bit() {
    if !records_available("friction_ident_file_gives_the_internal_design_bit_for_bit") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let id = dir.path().join("id.h5");
    let o = bench()
        .args([
            "identify",
            "--specimen",
            "1story",
            "--compensation",
            "flow,friction",
        ])
        .args(["--json", "--out"])
        .arg(&id)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let pc = v["friction"]["params"]["pressure_pa"]
        .as_f64()
        .expect("pressure");
    // 0.003 × (500 + 300) kg × g / 13.1 cm².
    assert!((pc / 17_970.0 - 1.0).abs() < 0.05, "Coulomb {pc} Pa");
    let run = |ident: bool| {
        let mut c = bench();
        c.args(["run", "kobe", "--specimen", "1story", "--duration", "15"])
            .args(["--compensation", "flow,friction", "--no-cache", "--json"]);
        if ident {
            c.arg("--ident").arg(&id);
        }
        let o = c
            .arg("--out")
            .arg(dir.path().join(format!("r{ident}.h5")))
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
        v["metrics"].clone()
    };
    let (file, inside) = (run(true), run(false));
    assert!(file["j2_nrmse_pct"].as_f64().is_some(), "{file}");
    assert_eq!(file, inside);
}

/// Why: `compare --compensations` puts each variant in its own lane and run file, each
/// designed from an identification made with that compensation (not one shared design).
#[test]
fn compare_puts_each_compensation_in_its_own_lane() {
    let dir = tempfile::tempdir().expect("tmp");
    let o = bench()
        .args([
            "compare",
            "synthetic",
            "--controller",
            "attc",
            "--compensations",
            "none,flow+dp",
            "--duration",
            "3",
            "--json",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let runs = v["runs"].as_array().expect("runs");
    let lanes: Vec<&str> = runs
        .iter()
        .map(|r| r["lane"].as_str().unwrap_or(""))
        .collect();
    assert_eq!(lanes, ["attc", "attc-flow+dp"]);
    let files: Vec<std::path::PathBuf> = runs
        .iter()
        .map(|r| r["file"].as_str().unwrap_or("").into())
        .collect();
    assert!(files.iter().all(|f| f.is_file()), "{files:?}");
    let comp = |f: &std::path::Path| {
        let h = hdf5::File::open(f).expect("h5");
        let a = h.attr("compensation").expect("attr");
        a.read_scalar::<hdf5::types::VarLenUnicode>()
            .expect("str")
            .as_str()
            .to_string()
    };
    assert_eq!(comp(&files[0]), "none");
    assert_eq!(comp(&files[1]), "flow,dp");
    let src = |f: &std::path::Path| {
        let h = hdf5::File::open(f).expect("h5");
        h.group("identification")
            .and_then(|g| g.attr("compensation"))
            .and_then(|a| a.read_scalar::<hdf5::types::VarLenUnicode>())
            .map(|s| s.as_str().to_string())
            .expect("identification compensation")
    };
    assert_eq!(
        src(&files[1]),
        "flow,dp",
        "designed from a flow,dp identification"
    );
}

/// Why: one random-phase realisation's closed-loop TF also holds the nonlinear distortion
/// that realisation puts on each line (periodic, so fully coherent: the coherence cannot
/// show it); the best linear approximation averages realisations, and compensated ATTC's
/// must be inside issue #15's ±1 dB / ±10° from 0.5 to 50 Hz. Measured on the 3story with
/// flow,dp (the combination the issue names): one realisation ±0.83 dB / ±5.1°, the mean of
/// 16 ±0.27 dB / ±2.5° (flow,friction ±0.43 dB / ±3.0°; flow,dp with the feedback closed on
/// the whole load pressure was ±1.32 dB / ±9.8°). Limits: ±0.5 dB / ±4°, a standard error
/// < 3 % per line, and the single realisation must stay outside them (the average is what
/// shrank it, not the measurement).
#[test]
fn averaged_realisations_give_the_best_linear_tf() {
    use shakebench::lab::{TfOptions, closed_loop_tf, worst_deviation};
    let p = shakebench::scene::load_scene("jhu", "3story", &[])
        .expect("scene")
        .0;
    let attc = ControllerChoice::from_name("attc", p.dt()).expect("attc");
    let comp = Compensation::parse("flow,dp").expect("list");
    let tf = |m: usize| {
        let o = TfOptions {
            realizations: m,
            ..Default::default()
        };
        closed_loop_tf(&p, Fidelity::Nonlinear, &attc, &o, None, comp).expect("tf")
    };
    let (one, many) = (tf(1), tf(16));
    let (db1, deg1) = worst_deviation(&one, 0.5, 50.0);
    let (db, deg) = worst_deviation(&many, 0.5, 50.0);
    println!("one ±{db1:.2} dB ±{deg1:.1}°, 16: ±{db:.2} dB ±{deg:.1}°");
    assert_eq!(many.realizations, 16);
    assert!(db <= 0.5 && deg <= 4.0, "±{db:.2} dB ±{deg:.1}°");
    assert!(db1 > 0.5, "one realisation ±{db1:.2} dB");
    let se = many
        .frequency_hz
        .iter()
        .zip(&many.acceleration_spread)
        .filter(|(f, _)| (0.5..=50.0).contains(*f))
        .map(|(_, s)| *s)
        .fold(0.0, f64::max);
    assert!(se > 0.0 && se < 0.03, "standard error {se}");
    assert!(one.acceleration_spread.is_empty());
}

/// The twelve keys `docs/random_tables.py` draws at once, in its order.
const DRAWN_KEYS: [&str; 12] = [
    "table_mass_kg",
    "piston_area_m2",
    "stroke_m",
    "chamber_volume_m3",
    "bulk_modulus_pa",
    "valve_gain_m3_per_s_per_v",
    "supply_pressure_pa",
    "valve_time_constant_s",
    "valve_dead_time_s",
    "rated_velocity_m_per_s",
    "guide_friction_coefficient",
    "base_stiffness_n_per_m",
];

/// A drawn table's scene: `values` in the order of [`DRAWN_KEYS`] (kg, m², m, m³, Pa,
/// m³/(s·V); Pa, s, s, m/s, 1, N/m).
fn drawn_scene(specimen: &str, values: &[&str; 12]) -> shakebench::scene::SceneParams {
    let sets: Vec<(&str, &str)> = DRAWN_KEYS
        .iter()
        .copied()
        .zip(values.iter().copied())
        .collect();
    scene(specimen, &sets)
}

/// A table nobody tuned for (session 29's draw 108, every key at once): 384 kg on a
/// 1.98e-3 m² piston with 2.8 ms of valve lag and dead time, its column at 23.4 Hz with
/// the 3story.
#[rustfmt::skip]
const LIGHT_TABLE: [&str; 12] = [
    "384.3", "0.001977", "0.1237", "0.0007921", "5.656e+08", "8.224e-05",
    "1.481e+07", "0.002826", "0.002768", "0.8386", "0.001487", "7.424e+07",
];

/// Why: a pressure gain the modulus margin of 0.5 alone bounds feeds the transducers'
/// noise into the valve, amplified above the oil column, and flow,dp lost to flow alone
/// on this table (the gain alone, unbound above the column until session 29: K_dp
/// 3.8e-7 V/Pa, 8 × the shipped table's; Loma Prieta CLS000 3story 20 s: 2.79 % against
/// flow's 1.56 %). Held at 0.8 above the column and 35 Hz, as a lead is, the design takes a
/// 30° lead at less than half the gain: 1.78 %. Limits: 2.1 % and 1.3 × flow.
#[test]
fn a_pressure_gain_holds_its_margin_above_the_oil_column() {
    if !records_available("a_pressure_gain_holds_its_margin_above_the_oil_column") {
        return;
    }
    let p = drawn_scene("3story", &LIGHT_TABLE);
    let j2 = |comp: &str| j2_20s(&p, "RSN753_LOMAP_CLS000.AT2", "3story", comp);
    let (flow, flow_dp) = (j2("flow"), j2("flow,dp"));
    assert!(
        flow_dp <= 2.1 && flow_dp <= 1.3 * flow,
        "flow,dp {flow_dp:.2} % vs flow {flow:.2} %"
    );
}

/// Why: the run leaves the pressure feedback open where the noise it feeds into the valve
/// would be a share of the reference that its damping cannot buy back, so that prediction
/// must be the table motion the transducers' noise makes. The same design (shipped bare
/// table, flow,dp), Loma Prieta SLC360 20 s, run with the scene's pressure noise and with
/// none (every other noise drawn alike): measured 2.83 mm/s² rms of true table
/// acceleration between the two, predicted 3.02 (7–10 % apart on 40 s runs of the shipped
/// 3story and two random tables, each identified with and without the noise). Limit ±20 %.
#[test]
fn the_pressure_feedbacks_noise_is_the_table_motion_it_predicts() {
    if !records_available("the_pressure_feedbacks_noise_is_the_table_motion_it_predicts") {
        return;
    }
    let mut cfg = RunConfig::new(
        "RSN787_LOMAP_SLC360.AT2",
        "bare",
        ControllerChoice::Attc(AttcSettings::default()),
        "unused.h5",
    )
    .expect("config");
    cfg.condition.duration_s = Some(20.0);
    cfg.compensation = Compensation::parse("flow,dp").expect("compensation");
    let d = shakebench::lab::prepare_for(&cfg).expect("design");
    let noisy = execute_with(&cfg, Some(d.clone())).expect("run");
    let (predicted, _) = shakebench::lab::dp_noise_on(&d, &noisy.reference).expect("predicted");
    cfg.scene.pressure_noise_pa = 0.0;
    let quiet = execute_with(&cfg, Some(d)).expect("run");
    crate::common::assert_noise_as_predicted(&noisy, &quiet, predicted);
}

/// A table nobody tuned for (session 29's draw 102, every key at once): 397 kg on a
/// 1.53e-3 m² piston with ±39 mm of stroke, so a record at fit is weak (Loma Prieta
/// SLC360: 0.08 g).
#[rustfmt::skip]
const SHORT_STROKE_TABLE: [&str; 12] = [
    "397.4", "0.001533", "0.03942", "0.0002718", "8.566e+08", "0.0001114",
    "2.148e+07", "0.004975", "0.002144", "0.5679", "0.003627", "1.473e+08",
];

/// Why: on a record this weak the pressure feedback's own noise costs more than its
/// damping gives back (flow,dp 4.82 % against flow's 3.87 %, 20 s; with the transducers'
/// noise set to 0 flow,dp wins, 4.65 against 4.88 % over 40 s), so the run must leave it
/// open and say so (predicted 5.1 mm/s², 3.7 % of the reference's rms; limit 3 %).
/// Limits: the note, and flow,dp within 0.01 points of flow.
#[test]
fn a_pressure_feedback_is_left_open_where_its_noise_would_cost_more() {
    if !records_available("a_pressure_feedback_is_left_open_where_its_noise_would_cost_more") {
        return;
    }
    let p = drawn_scene("bare", &SHORT_STROKE_TABLE);
    let run = |comp: &str| run_20s(&p, "RSN787_LOMAP_SLC360.AT2", "bare", comp);
    let (flow, flow_dp) = (run("flow"), run("flow,dp"));
    let notes = design_notes(&flow_dp);
    assert!(
        notes
            .iter()
            .any(|n| n.contains("left open") && n.contains("flow,friction")),
        "{notes:?}"
    );
    let (a, b) = (
        flow.metrics.tracking.j2_nrmse_pct,
        flow_dp.metrics.tracking.j2_nrmse_pct,
    );
    assert!(b <= a + 0.01, "flow,dp {b:.2} % vs flow {a:.2} %");
}

/// A table nobody tuned for (session 29's draw 103, every key at once): 1.9 t on a
/// 1.25e-3 m² piston over soft oil (0.52 GPa), its column at 8.5 Hz, with a small valve
/// and 0.6 % guide friction, so the identification's excitation moves it slowly and the
/// friction, linearised at that velocity, is a third of the inertia's pressure at 2 Hz.
#[rustfmt::skip]
const SLOW_HEAVY_TABLE: [&str; 12] = [
    "1922", "0.001251", "0.09541", "0.000549", "5.236e+08", "6.803e-05",
    "2.126e+07", "0.002434", "0.0037", "0.8756", "0.006132", "6.4e+07",
];

/// Why: the pressure feedback acts on the load pressure's deviation from what the
/// reference needs; the guides' friction as the identification linearised it is not
/// that (it belongs to the excitation's velocity, not the record's), and with it in the
/// expected pressure the loop pushed the table below its high-pass corner. Kobe KJM090,
/// bare, 40 s: flow,dp's < 2 Hz band was 2.6 % against flow's 0.8 (J2 6.46 %); without the
/// term 1.0 % (J2 5.25 %). On these 20 s: with the term 2.56 against 0.82 % (3.1 ×), J2
/// 5.80 %; without it 0.92 against 0.76 % (1.2 ×), J2 4.24 %. Limits: the < 2 Hz band
/// within 1.5 × flow's, and J2 ≤ 4.8 %.
#[test]
fn the_pressure_feedback_leaves_the_identifications_friction_out_of_its_reference() {
    if !records_available(
        "the_pressure_feedback_leaves_the_identifications_friction_out_of_its_reference",
    ) {
        return;
    }
    let p = drawn_scene("bare", &SLOW_HEAVY_TABLE);
    let run = |comp: &str| tracking_20s(&p, "RSN1106_KOBE_KJM090.AT2", "bare", comp);
    let (flow, flow_dp) = (run("flow"), run("flow,dp"));
    let low = |t: &shakebench::signal::TrackingMetrics| t.j2_band_pct[0];
    assert!(
        low(&flow_dp) <= 1.5 * low(&flow),
        "< 2 Hz: flow,dp {:.2} % vs flow {:.2} %",
        low(&flow_dp),
        low(&flow)
    );
    assert!(
        flow_dp.j2_nrmse_pct <= 4.8,
        "flow,dp {:.2} %",
        flow_dp.j2_nrmse_pct
    );
}

/// A table nobody tuned for (session 31's draw 139, every key at once): 301 kg bare on a
/// 1.7e-3 m² piston over stiff oil (1.3 GPa), its oil column at 50 Hz.
#[rustfmt::skip]
const HIGH_COLUMN_TABLE: [&str; 12] = [
    "300.9", "0.001696", "0.07141", "0.0006513", "1.299e+09", "0.0001727",
    "2.353e+07", "0.004825", "0.004662", "0.8748", "0.004847", "1.035e+08",
];

/// Why: where the best ΔP loop takes less than a fifth off the oil column's peak, it feeds
/// the transducers' noise into the valve for damping that does not pay, and must be left
/// open. Here the best, a 60° lead at 50 Hz, predicts 3.42 → 2.97×; closed, it ran Loma
/// Prieta CLS090 (20 s) at 2.34 % against flow's 2.00 and plain ATTC's 2.36 (40 s: 2.80
/// against 2.18 and 2.51); open, flow,dp is flow's run bit for bit. Plain ATTC identified
/// at the plain protocol's 0.25 V (session 36) runs it at 2.17 %, with its emphasised drive
/// (session 37) at 2.10 % (flow 2.00: 0.95 ×). Limits: the note, flow,dp equal to flow, and
/// below 0.98 × plain ATTC.
#[test]
fn a_pressure_feedback_that_takes_little_off_the_column_is_left_open() {
    if !records_available("a_pressure_feedback_that_takes_little_off_the_column_is_left_open") {
        return;
    }
    let p = drawn_scene("bare", &HIGH_COLUMN_TABLE);
    let run = |comp: &str| run_20s(&p, "RSN753_LOMAP_CLS090.AT2", "bare", comp);
    let (plain, flow, flow_dp) = (run("none"), run("flow"), run("flow,dp"));
    let notes = design_notes(&flow_dp);
    assert!(
        notes
            .iter()
            .any(|n| n.contains("does not damp") && n.contains("left open")),
        "{notes:?}"
    );
    let j2 = |r: &shakebench::lab::RunOutcome| r.metrics.tracking.j2_nrmse_pct;
    assert_eq!(j2(&flow_dp), j2(&flow), "flow,dp against flow");
    assert!(
        j2(&flow_dp) < 0.98 * j2(&plain),
        "flow,dp {:.2} % vs plain {:.2} %",
        j2(&flow_dp),
        j2(&plain)
    );
}
