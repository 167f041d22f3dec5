//! Pre-test envelope check, as a lab does before every test: from the conditioned
//! reference and the specimen's masses and modes, predict what the record asks of the
//! actuator — stroke, velocity, oil flow, force, chamber pressure — and compare each with
//! the table's envelope.
//!
//! Predictions: actuator displacement ≈ reference table displacement (the base moves
//! microns); force = m_t·ã + specimen base shear (the shear building driven by ã, exact
//! discrete response) + guide friction; chamber pressures P₁,₂ = P_m ± F/(2A); the flow
//! needed A·|ṽ| against what the valve can pass at that load,
//! q_max·sqrt(1 − |F|/(A(P_s − P_r))) (square-root law, no-load flow q_max = U_fs·k_v).

use crate::scene::SceneParams;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// One limit.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct LimitCheck {
    pub name: String,
    pub units: String,
    pub needed: f64,
    pub limit: f64,
    /// 100·(limit/needed − 1): how much headroom is left (negative: exceeded).
    pub margin_pct: f64,
    pub pass: bool,
    /// When the worst demand occurs, s.
    pub at_s: f64,
}

/// The whole report.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct EnvelopeReport {
    pub scale: f64,
    pub limits: Vec<LimitCheck>,
    pub pass: bool,
    /// Largest scale (relative to this reference's) that passes every limit.
    pub max_scale: f64,
    /// The limit that binds there: the one failing first as the scale grows past
    /// `max_scale` (not the smallest margin at `scale`: the chamber pressure's offset of
    /// (P_s + P_r)/2 makes its margin small at any scale). `None` when nothing binds.
    pub binding: Option<String>,
    /// What the check assumes of the specimen where it is not linear (yielding stories,
    /// a free-standing block), one sentence each.
    pub assumes: Vec<String>,
}

/// What the check assumes of `p`'s specimen, given the reference's peak acceleration
/// `a_peak` (m/s², at the checked scale).
fn assumptions(p: &SceneParams, a_peak: f64) -> Vec<String> {
    let g = 9.81;
    let mut out = Vec::new();
    if !p.story_yield_drift_m.is_empty() {
        out.push(
            "yielding stories bounded by their elastic base shear (a story past yield carries less force at a given drift)"
                .to_string(),
        );
    }
    if p.has_block() {
        let rock = g * p.block_half_width_m / p.block_half_height_m;
        let slide = p.block_friction * g;
        let mut s = format!(
            "the block bounded as a rigid mass (m·a; it would slide at μg = {slide:.2} m/s², rock at g·b/h = {rock:.2} m/s²)"
        );
        if a_peak > rock.min(slide) {
            s.push_str(&format!(
                "; the reference peaks at {a_peak:.2} m/s², so the block will {}: the impacts of rocking are not bounded by this check",
                if rock < slide { "rock" } else { "slide" }
            ));
        }
        out.push(s);
    }
    out
}

/// Specimen base shear on the table for table acceleration `a` (exact ZOH response of the
/// linear shear building in coordinates relative to the table).
fn base_shear(p: &SceneParams, a: &[f64], fs: f64) -> Vec<f64> {
    let n = p.stories();
    if n == 0 {
        return vec![0.0; a.len()];
    }
    let (k, c) = (&p.story_stiffness_n_per_m, &p.story_damping_ns_per_m);
    let (phi, gam) = shear_system(p, fs);
    let mut x = DVector::<f64>::zeros(2 * n);
    let mut next = DVector::<f64>::zeros(2 * n);
    a.iter()
        .map(|&ai| {
            // Base shear the specimen exerts on the table: first story spring + damper.
            let f = k[0] * x[0] + c[0] * x[n];
            // x ← Φx + Γa in place, as `&phi * &x + &gam * ai` forms each entry.
            next.gemv(1.0, &phi, &x, 0.0);
            next.axpy(ai, &gam, 1.0);
            std::mem::swap(&mut x, &mut next);
            f
        })
        .collect()
}

/// The stories on a rigid table, discretised (ZOH) at `fs`: x⁺ = Φx + Γa with x = [z; ż],
/// z_i = floor i relative to the table, a = the table's acceleration.
fn shear_system(p: &SceneParams, fs: f64) -> (DMatrix<f64>, DVector<f64>) {
    let n = p.stories();
    let m = &p.story_mass_kg;
    let k = &p.story_stiffness_n_per_m;
    let c = &p.story_damping_ns_per_m;
    // State [z; ż], z_i = floor i relative to the table. M z̈ + C ż + K z = −M·1·a.
    let mut kk = DMatrix::<f64>::zeros(n, n);
    let mut cc = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        kk[(i, i)] += k[i];
        cc[(i, i)] += c[i];
        if i + 1 < n {
            kk[(i, i)] += k[i + 1];
            cc[(i, i)] += c[i + 1];
            kk[(i, i + 1)] -= k[i + 1];
            kk[(i + 1, i)] -= k[i + 1];
            cc[(i, i + 1)] -= c[i + 1];
            cc[(i + 1, i)] -= c[i + 1];
        }
    }
    let dt = 1.0 / fs;
    let mut aug = DMatrix::<f64>::zeros(2 * n + 1, 2 * n + 1);
    for i in 0..n {
        aug[(i, n + i)] = dt;
        for j in 0..n {
            aug[(n + i, j)] = -kk[(i, j)] / m[i] * dt;
            aug[(n + i, n + j)] = -cc[(i, j)] / m[i] * dt;
        }
        aug[(n + i, 2 * n)] = -dt;
    }
    let e = aug.exp();
    let phi = e.view((0, 0), (2 * n, 2 * n)).into_owned();
    let gam = e.view((0, 2 * n), (2 * n, 1)).column(0).into_owned();
    (phi, gam)
}

fn check(name: &str, units: &str, needed: f64, limit: f64, at_s: f64) -> LimitCheck {
    let margin = if needed > 0.0 {
        100.0 * (limit / needed - 1.0)
    } else {
        f64::INFINITY
    };
    LimitCheck {
        name: name.into(),
        units: units.into(),
        needed,
        limit,
        margin_pct: margin,
        pass: needed <= limit,
        at_s,
    }
}

fn argmax_abs(v: &[f64]) -> (usize, f64) {
    v.iter().enumerate().fold(
        (0, 0.0),
        |b, (i, x)| if x.abs() > b.1 { (i, x.abs()) } else { b },
    )
}

/// Check a reference (acceleration, velocity, displacement at `fs`) scaled by `scale`.
pub fn envelope_check(
    p: &SceneParams,
    acc: &[f64],
    vel: &[f64],
    disp: &[f64],
    fs: f64,
    scale: f64,
) -> EnvelopeReport {
    let fs_shear = base_shear(p, acc, fs);
    let weight = (p.table_mass_kg + p.specimen_mass_kg()) * 9.81;
    let friction = p.guide_friction_coefficient * weight;
    let area = p.piston_area_m2;
    let dp = p.supply_pressure_pa - p.return_pressure_pa;
    let pm = 0.5 * (p.supply_pressure_pa + p.return_pressure_pa);
    let q_max = p.command_limit_v * p.valve_gain_m3_per_s_per_v;
    // Flow `need`ed (m³/s) over what the valve passes at load |F| (square-root law).
    let flow_ratio = |f_abs: f64, need: f64| {
        let load = (f_abs / (area * dp)).min(1.0);
        let avail = q_max * (1.0 - load).sqrt();
        if avail > 0.0 {
            need / avail
        } else if need > 0.0 {
            f64::INFINITY
        } else {
            0.0
        }
    };
    let eval = |s: f64| {
        let force: Vec<f64> = acc
            .iter()
            .zip(&fs_shear)
            .zip(vel)
            .map(|((a, fsh), v)| {
                s * ((p.table_mass_kg + p.block_mass_kg) * a + fsh)
                    + friction * crate::signal::smooth_sign(v * s / 1e-3)
            })
            .collect();
        let (id, d) = argmax_abs(disp);
        let (iv, v) = argmax_abs(vel);
        let (if_, f) = argmax_abs(&force);
        // Flow needed vs available at the simultaneous load, per sample.
        let mut worst_ratio = 0.0;
        let mut iq = 0;
        for (i, (vi, fi)) in vel.iter().zip(&force).enumerate() {
            let r = flow_ratio(fi.abs(), area * (vi * s).abs());
            if r > worst_ratio {
                worst_ratio = r;
                iq = i;
            }
        }
        let pmax = pm + f * s.signum() / (2.0 * area);
        let t = |i: usize| i as f64 / fs;
        let mut out = vec![
            check(
                if p.lvdt_range_m < p.stroke_m {
                    "stroke (soft limit, the LVDT's range)"
                } else {
                    "stroke (soft limit)"
                },
                "m",
                s * d,
                p.soft_stroke_m(),
                t(id),
            ),
            check("velocity (valve)", "m/s", s * v, q_max / area, t(iv)),
            check(
                "oil flow at load",
                "fraction of available flow",
                worst_ratio,
                1.0,
                t(iq),
            ),
            check("force", "N", f, area * dp, t(if_)),
            check("chamber pressure", "Pa", pmax, p.pressure_max_pa(), t(if_)),
        ];
        if let Some(rated) = p.rated_velocity_m_per_s {
            out.insert(2, check("velocity (rated)", "m/s", s * v, rated, t(iv)));
        }
        out
    };
    let limits = eval(scale);
    let pass = limits.iter().all(|l| l.pass);
    // Largest passing scale by bisection (demands grow monotonically with scale), in a
    // bracket around the linear estimate (demands are nearly proportional to the scale),
    // to 1e-6 relative. `ok(s)` is exactly `eval(s)`'s verdict, computed without the
    // report: the limits linear in the scale (stroke, velocities) in closed form from
    // their peaks, the load-dependent ones (force, pressure, flow at load) in one pass
    // that stops at the first sample beyond a limit.
    let inertial: Vec<f64> = acc
        .iter()
        .zip(&fs_shear)
        .map(|(a, fsh)| (p.table_mass_kg + p.block_mass_kg) * a + fsh)
        .collect();
    let d_peak = argmax_abs(disp).1;
    let v_peak = argmax_abs(vel).1;
    // The samples whose load-dependent limits could fail at some 0 < s ≤ `cap`: a sample
    // is left out only if a bound on its demand at `cap` passes with room — |s·g + F·σ| ≤
    // cap·|g| + F for |σ| ≤ 1, the pressure grows with the force, the flow ratio with the
    // force and the velocity — so below `cap` the verdict over these samples is exactly
    // the verdict over all of them, at a fraction of the passes' cost.
    let candidates = |cap: f64| -> Option<Vec<usize>> {
        if !(cap.is_finite() && cap > 0.0) {
            return None;
        }
        let room = 1.0 - 1e-9;
        let kept = inertial
            .iter()
            .zip(vel)
            .enumerate()
            .filter(|(_, (g, vi))| {
                let f = cap * g.abs() + friction;
                let safe = f <= room * area * dp
                    && pm + f / (2.0 * area) <= room * p.pressure_max_pa()
                    && flow_ratio(f, area * (*vi * cap).abs()) <= room;
                !safe
            })
            .map(|(i, _)| i)
            .collect();
        Some(kept)
    };
    let demands_pass = |s: f64, i: usize| {
        let (g, vi) = (inertial[i], vel[i]);
        let fi = s * g + friction * crate::signal::smooth_sign(vi * s / 1e-3);
        let f = fi.abs();
        if f > area * dp || pm + f * s.signum() / (2.0 * area) > p.pressure_max_pa() {
            return false;
        }
        if flow_ratio(f, area * (vi * s).abs()) > 1.0 {
            return false;
        }
        true
    };
    let linear_pass = |s: f64| {
        // As `check`'s verdict: pass iff needed ≤ limit (a NaN fails).
        let within = |needed: f64, limit: f64| needed <= limit;
        within(s * d_peak, p.soft_stroke_m())
            && within(s * v_peak, q_max / area)
            && p.rated_velocity_m_per_s
                .is_none_or(|r| within(s * v_peak, r))
    };
    let linear = limits
        .iter()
        .filter(|l| l.needed > 0.0)
        .map(|l| scale * l.limit / l.needed)
        .fold(f64::INFINITY, f64::min);
    let guess = if linear.is_finite() && linear > 0.0 {
        linear
    } else {
        scale.max(1e-6)
    };
    let (mut lo, mut hi) = (0.8 * guess, 1.25 * guess);
    let cap = hi;
    let kept = candidates(cap);
    // `eval(s)`'s verdict, computed without the report.
    let ok = |s: f64| {
        if !linear_pass(s) {
            return false;
        }
        match &kept {
            Some(k) if s > 0.0 && s <= cap => k.iter().all(|&i| demands_pass(s, i)),
            _ => (0..inertial.len()).all(|i| demands_pass(s, i)),
        }
    };
    while !ok(lo) && lo > 1e-12 {
        hi = lo;
        lo *= 0.5;
    }
    while ok(hi) && hi < 1e6 {
        lo = hi;
        hi *= 2.0;
    }
    while hi - lo > 1e-6 * hi {
        let mid = 0.5 * (lo + hi);
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let a_peak = scale * argmax_abs(acc).1;
    // Just past the largest passing scale the binding limit is the one that fails (the
    // most over its limit if several fail at once).
    let binding = if hi.is_finite() && hi < 1e6 {
        eval(hi)
            .into_iter()
            .filter(|l| !l.pass)
            .min_by(|a, b| a.margin_pct.total_cmp(&b.margin_pct))
            .map(|l| l.name)
    } else {
        None
    };
    EnvelopeReport {
        scale,
        limits,
        pass,
        max_scale: lo,
        binding,
        assumes: assumptions(p, a_peak),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::load_scene;

    fn sine(f: f64, amp_m: f64, fs: f64, secs: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let w = std::f64::consts::TAU * f;
        let n = (secs * fs) as usize;
        let t = |i: usize| i as f64 / fs;
        (
            (0..n).map(|i| -amp_m * w * w * (w * t(i)).sin()).collect(),
            (0..n).map(|i| amp_m * w * (w * t(i)).cos()).collect(),
            (0..n).map(|i| amp_m * (w * t(i)).sin()).collect(),
        )
    }

    /// A 1 Hz, 5 cm sine passes on the bare table; 10 cm exceeds the ±7.6 cm stroke, and
    /// the largest passing scale is the soft stroke limit / amplitude.
    /// Why: the base shear is stepped in place; it must be the allocating
    /// `x = &phi * &x + &gam * a` recursion to the bit, or `--scale fit` would move.
    #[test]
    fn base_shear_in_place_is_the_allocating_recursion_to_the_bit() {
        let (p, _) = load_scene("jhu", "3story", &[]).expect("scene");
        let fs = p.control_rate_hz;
        let mut rng = crate::signal::NoiseRng::new(9);
        let a: Vec<f64> = (0..20_000).map(|_| 3.0 * rng.normal()).collect();
        let fast = base_shear(&p, &a, fs);
        let (phi, gam) = shear_system(&p, fs);
        let n = p.stories();
        let mut x = DVector::<f64>::zeros(2 * n);
        for (i, &ai) in a.iter().enumerate() {
            let f = p.story_stiffness_n_per_m[0] * x[0] + p.story_damping_ns_per_m[0] * x[n];
            assert_eq!(f.to_bits(), fast[i].to_bits(), "sample {i}");
            x = &phi * &x + &gam * ai;
        }
    }

    #[test]
    fn stroke_limit_and_max_scale() {
        let (p, _) = load_scene("jhu", "bare", &[]).expect("scene");
        let (a, v, d) = sine(1.0, 0.05, 1000.0, 3.0);
        let r = envelope_check(&p, &a, &v, &d, 1000.0, 1.0);
        assert!(r.pass, "{r:?}");
        // Held to the interlock's soft limit (97 % of the 76 mm stroke), not the full stroke:
        // a record that passes cannot trip the stroke interlock by its own displacement.
        assert!((p.soft_stroke_m() - 0.97 * 0.076).abs() < 1e-15);
        assert!(
            (r.max_scale - 0.97 * 0.076 / 0.05).abs() < 1e-3,
            "{}",
            r.max_scale
        );
        let r3 = envelope_check(&p, &a, &v, &d, 1000.0, 0.98 * 0.076 / 0.05);
        assert!(
            !r3.limits[0].pass,
            "98 % of the stroke passed: {:?}",
            r3.limits[0]
        );
        let r2 = envelope_check(&p, &a, &v, &d, 1000.0, 2.0);
        assert!(!r2.pass && !r2.limits[0].pass);
    }

    /// Why: a table set to a longer stroke than its LVDT reads (a random draw in session 26:
    /// ±200 mm on the ±100 mm LVDT) was scaled to the actuator's stroke and its oil-column
    /// test held the piston at +100 mm, where the reading clips: no fit. What the controllers
    /// can use is the LVDT's range; the check must hold records to it and name it.
    #[test]
    fn a_stroke_beyond_the_lvdts_range_is_held_to_that_range() {
        let (p, _) = load_scene(
            "jhu",
            "bare",
            &[
                ("stroke_m".to_string(), "0.2".to_string()),
                ("chamber_volume_m3".to_string(), "8e-4".to_string()),
            ],
        )
        .expect("scene");
        assert_eq!(p.measured_stroke_m(), p.lvdt_range_m);
        // 0.5 Hz: the velocity (0.16 m/s at scale 1) binds only past scale 3.
        let (a, v, d) = sine(0.5, 0.05, 1000.0, 6.0);
        let r = envelope_check(&p, &a, &v, &d, 1000.0, 1.0);
        assert!(
            (r.max_scale - 0.97 * p.lvdt_range_m / 0.05).abs() < 1e-3,
            "{}",
            r.max_scale
        );
        assert_eq!(r.limits[0].name, "stroke (soft limit, the LVDT's range)");
    }

    /// Why: `--scale fit` said "bound by chamber pressure" for a Kobe window bound by the
    /// rated velocity: the smallest margin at the checked scale is not the limit that binds
    /// when scaling (the pressure's (P_s + P_r)/2 offset keeps its margin small at any scale).
    #[test]
    fn the_binding_limit_is_the_one_failing_past_the_largest_scale() {
        let (p, _) = load_scene("jhu", "bare", &[]).expect("scene");
        // 3 Hz at 5 mm: 94 mm/s (rated 510 mm/s: × 5.4), stroke × 14.7.
        let (a, v, d) = sine(3.0, 0.005, 1000.0, 3.0);
        let r = envelope_check(&p, &a, &v, &d, 1000.0, 1.0);
        let smallest = r
            .limits
            .iter()
            .min_by(|a, b| a.margin_pct.total_cmp(&b.margin_pct))
            .expect("limits");
        assert_eq!(smallest.name, "chamber pressure", "{r:?}");
        assert_eq!(r.binding.as_deref(), Some("velocity (rated)"), "{r:?}");
        let rated = p.rated_velocity_m_per_s.expect("rated");
        let w = std::f64::consts::TAU * 3.0;
        assert!((r.max_scale - rated / (0.005 * w)).abs() < 1e-4 * r.max_scale);
        let past = envelope_check(&p, &a, &v, &d, 1000.0, 1.001 * r.max_scale);
        let failing: Vec<_> = past
            .limits
            .iter()
            .filter(|l| !l.pass)
            .map(|l| l.name.as_str())
            .collect();
        assert_eq!(failing, ["velocity (rated)"]);
    }

    /// Why: the table's rated velocity is a limit of its own: a record within the valve's
    /// no-load velocity but above the rating fails on "velocity (rated)".
    #[test]
    fn rated_velocity_is_checked() {
        let (p, _) = load_scene("jhu", "bare", &[]).expect("scene");
        // 2 Hz at 5 cm amplitude: 0.63 m/s, above the 0.51 m/s rating, below the valve's 0.83.
        let (a, v, d) = sine(2.0, 0.05, 1000.0, 3.0);
        let r = envelope_check(&p, &a, &v, &d, 1000.0, 1.0);
        let rated = r
            .limits
            .iter()
            .find(|l| l.name == "velocity (rated)")
            .expect("rated limit");
        assert!(
            !rated.pass && (rated.limit - 0.51).abs() < 1e-12,
            "{rated:?}"
        );
        let valve = r
            .limits
            .iter()
            .find(|l| l.name == "velocity (valve)")
            .expect("valve limit");
        assert!(valve.pass, "{valve:?}");
    }

    /// The 3-story specimen at resonance adds base shear: the force demand exceeds m_t·a.
    #[test]
    fn specimen_base_shear_raises_the_force_demand() {
        let (bare, _) = load_scene("jhu", "bare", &[]).expect("scene");
        let (s3, _) = load_scene("jhu", "3story", &[]).expect("scene");
        let (a, v, d) = sine(3.0, 0.005, 1000.0, 20.0);
        let force = |r: EnvelopeReport| {
            r.limits
                .iter()
                .find(|l| l.name == "force")
                .map(|l| l.needed)
                .expect("force limit")
        };
        let fb = force(envelope_check(&bare, &a, &v, &d, 1000.0, 1.0));
        let f3 = force(envelope_check(&s3, &a, &v, &d, 1000.0, 1.0));
        assert!(f3 > 3.0 * fb, "bare {fb} N, 3story {f3} N");
    }
}
