//! Specimens beyond the linear shear building: Bouc–Wen yielding stories, and rigid blocks
//! standing free on the table (rapier contact).

use crate::common::{bench, records_available, scene};
use shakebench::plant::{Fidelity, TrueState, Twin, TwinInit};

/// The top floor's displacement after a push of `force_n` for 0.1 s, table locked.
fn pushed(specimen: &str, force_n: f64) -> Vec<f64> {
    let p = scene(specimen, &[]);
    let mut t = Twin::new(
        &p,
        &TwinInit {
            fidelity: Fidelity::Linear,
            seed: 1,
            fixed_leading: 2,
        },
    )
    .expect("twin");
    let mut s = TrueState::default();
    let top = 1 + p.stories();
    let mut out = Vec::new();
    for k in 0..(3.0 * p.control_rate_hz) as usize {
        t.set_external_force(top, if k < 410 { force_n } else { 0.0 });
        t.truth(&mut s);
        out.push(s.floor_displacement_m[p.stories() - 1]);
        t.apply_command(0.0);
        t.advance();
    }
    out
}

/// Why: at small drift the yielding specimen must be the linear 3story (a lab identifies
/// it at small amplitude): a push drifting the stories ≈ 2 % of the yield drift gives the
/// same motion to 0.5 %, and a push well past yield does not (guards that the hysteresis
/// is really in the stories).
#[test]
fn bouc_wen_specimen_is_linear_at_small_drift() {
    let rel = |a: &[f64], b: &[f64]| {
        let peak = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
            / peak
    };
    let small = rel(&pushed("3story-bw", 5.0), &pushed("3story", 5.0));
    assert!(small < 5e-3, "small push differs by {small}");
    let large = rel(&pushed("3story-bw", 800.0), &pushed("3story", 800.0));
    assert!(large > 0.1, "a push past yield must differ: {large}");
}

/// Why: the run's hysteresis bookkeeping must close: the work of the recorded restoring
/// forces ∫F dδ over a yielding Kobe run equals the dissipated energy stored in the run
/// file plus what the stories still store at the end (½αkδ² + ½(1−α)kz², z from F), to
/// 2 % (the record is sampled at the control rate, the element integrated per substep).
#[test]
fn yielding_run_dissipates_what_its_loops_enclose() {
    if !records_available("yielding_run_dissipates_what_its_loops_enclose") {
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("bw.h5");
    let o = bench()
        .args([
            "run",
            "kobe",
            "--specimen",
            "3story-bw",
            "--duration",
            "40",
            "--store",
            "full",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let f = hdf5::File::open(&out).expect("h5");
    let force = f
        .dataset("specimen/story_force")
        .expect("ds")
        .read_2d::<f64>()
        .expect("read");
    let drift = f
        .dataset("specimen/drift")
        .expect("ds")
        .read_2d::<f64>()
        .expect("read");
    let eh: Vec<f64> = f
        .group("specimen")
        .and_then(|g| g.attr("hysteretic_energy_j"))
        .and_then(|a| a.read_raw::<f64>())
        .expect("hysteretic_energy_j");
    let p = scene("3story-bw", &[]);
    assert!(eh[0] > 10.0, "story 1 yields on a fitting Kobe run: {eh:?}");
    for (s, &e) in eh.iter().enumerate().take(3) {
        let (fr, dr) = (force.row(s), drift.row(s));
        let n = fr.len();
        let work: f64 = (1..n)
            .map(|i| 0.5 * (fr[i] + fr[i - 1]) * (dr[i] - dr[i - 1]))
            .sum();
        let (k, a) = (p.story_stiffness_n_per_m[s], p.story_post_yield_ratio);
        let (fe, de) = (fr[n - 1], dr[n - 1]);
        let z = (fe - a * k * de) / ((1.0 - a) * k);
        let stored = 0.5 * a * k * de * de + 0.5 * (1.0 - a) * k * z * z;
        let total = e + stored;
        assert!(
            (work - total).abs() <= 0.02 * total.max(1e-3) + 1e-3,
            "story {}: ∫F dδ = {work:.3} J vs dissipated {:.3} + stored {stored:.3} J",
            s + 1,
            e
        );
    }
}

/// The table's acceleration under a 3 Hz, ±1.5 V valve sine (nonlinear twin, no controller
/// beyond the command) on `p`, and the block's largest slip and rotation.
fn shaken(p: &shakebench::scene::SceneParams) -> (Vec<f64>, f64, f64) {
    let mut t = Twin::new(
        p,
        &TwinInit {
            fidelity: Fidelity::Nonlinear,
            seed: 1,
            fixed_leading: 0,
        },
    )
    .expect("twin");
    let mut s = TrueState::default();
    let (mut acc, mut slip, mut rot) = (Vec::new(), 0.0f64, 0.0f64);
    let fs = p.control_rate_hz;
    for k in 0..(2.0 * fs) as usize {
        t.truth(&mut s);
        acc.push(s.table_acceleration_m_per_s2);
        if let Some(b) = s.block {
            slip = slip.max(b.slip_m.abs());
            rot = rot.max(b.rotation_rad.abs());
        }
        let u = 1.5 * (std::f64::consts::TAU * 3.0 * k as f64 / fs).sin();
        t.apply_command(u);
        t.advance();
    }
    (acc, slip, rot)
}

/// Why: a block that can neither slide nor rock must load the table as the same mass fixed
/// to it (what identification assumes of it): the table acceleration under the same
/// command agrees with the held block's to 1 % of its peak; a block on a slippery table
/// slides and then does not.
#[test]
fn a_block_that_sticks_loads_the_table_as_a_rigid_mass() {
    let wide = [
        ("block_half_width_m", "2.0"),
        ("block_half_height_m", "0.1"),
        ("block_friction", "3.0"),
    ];
    let p = scene("block", &wide);
    let (free, slip, rot) = shaken(&p);
    let (held, _, _) = shaken(&p.with_block_held());
    let peak = held.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let diff = free
        .iter()
        .zip(&held)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(peak > 1.0, "the table moves ({peak} m/s²)");
    assert!(
        diff < 0.01 * peak,
        "sticking block vs held: {diff} of {peak} m/s²"
    );
    assert!(
        slip < 1e-4 && rot < 1e-3,
        "it sticks: slip {slip} m, rotation {rot} rad"
    );
    let slippery = [
        ("block_half_width_m", "2.0"),
        ("block_half_height_m", "0.1"),
        ("block_friction", "0.02"),
    ];
    let (sliding, slip, _) = shaken(&scene("block", &slippery));
    let diff = sliding
        .iter()
        .zip(&held)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(slip > 1e-3, "a block at μ = 0.02 slides ({slip} m)");
    assert!(
        diff > 0.02 * peak,
        "and loads the table differently ({diff} of {peak})"
    );
}
