//! Valve flow linearisation, timed to when the valve acts.
//!
//! A critically lapped 4-way valve passes q = k_v·s·g with s the spool opening and
//! g = √(1 − sgn(s)·P_L/(P_s − P_r)), P_L = P₁ − P₂. Dividing the command by g (measured
//! P_L, P_s, P_r) makes the flow k_v·u again whatever the load, so the identified linear
//! model holds under load.
//!
//! The valve opens on a command after its dead time and lag, while the load pressure moves
//! on: at a specimen mode near the oil column (P_L swinging at 15 Hz, the valve ≈ 10 ms
//! behind) a root taken from the pressure now corrects a flow the valve passes 50° later.
//! The timed law takes the root where the valve will be. The spool the linear model wants,
//! s̄ = u_lin/(1 + τ_v s) (a model state, the opening this command leads to), must be
//! ŝ = s̄/g with g at the time the valve acts; inverting the lag,
//!
//! u = u_lin/g + τ_v·|s̄|·Ṗ_L/(2·ΔP·g³),
//!
//! with sgn(s̄) in g, and P_L and Ṗ_L a horizon ahead: the measured P_L plus the change a
//! preview of the load pressure along the reference predicts over the horizon (from the
//! identified pressure-per-acceleration FRF, `lab::design_flow`). τ_v and the horizon are
//! the identified valve lag and command-to-reading delay; with both zero and no preview
//! the law is the plain division by the root of the pressure now.
//!
//! A valve identified as second order, s̄ = u_lin/(1 + a₁s + a₂s²) with a₁ = 2ζ/ω_n and
//! a₂ = 1/ω_n² (a servo-valve whose spool answers near the band), is inverted the same way:
//! with h = 1/g, ŝ = s̄·h and u = ŝ + a₁·ŝ' + a₂·ŝ'',
//!
//! u = u_lin·h + (a₁·s̄ + 2a₂·s̄')·ḣ + a₂·s̄·ḧ,  ḣ = sgn(s̄)·Ṗ_L/(2·ΔP·g³),
//!
//! with ḧ from the preview's curvature. With a₂ = 0 it is the first-order law above.

use serde::Serialize;

/// Flow linearisation settings.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FlowParams {
    /// Lower bound of the root g: the command is amplified at most 1/min_root.
    pub min_root: f64,
    /// Valve lag τ_v the law inverts, s (0: none); with [`FlowParams::valve_natural_hz`]
    /// set, the second-order spool's 2ζ/ω_n.
    pub valve_lag_s: f64,
    /// Natural frequency of a second-order spool model, Hz (0: the first-order lag
    /// `valve_lag_s`).
    pub valve_natural_hz: f64,
    /// Damping ratio of the second-order spool model (used with `valve_natural_hz`).
    pub valve_damping_ratio: f64,
    /// How far ahead of a pressure reading the valve acts on the command sent with it, s
    /// (the identified command-to-reading delay; 0: the pressure now).
    pub horizon_s: f64,
    /// Control period, s (0: untimed).
    pub dt_s: f64,
    /// Half the actuator's oil column as a length, L = V_t/(2A), m (0: chambers taken as
    /// equal, the piston at mid stroke).
    pub oil_half_length_m: f64,
    /// Piston area over valve flow gain, A/k_v, V·s/m (the command that moves the piston
    /// at 1 m/s without compressing oil).
    pub area_v_s_per_m: f64,
    /// Cross-port leakage over valve flow gain, C_l/k_v, V/Pa (the leakage flow a load
    /// pressure drives, which the stiffer oil off mid stroke also weighs more).
    pub leakage_v_per_pa: f64,
}

/// What the chamber-aware law reads at a tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FlowInputs {
    /// The outer controller's command, V.
    pub command_v: f64,
    /// Chamber pressures, supply and return, Pa.
    pub p1_pa: f64,
    pub p2_pa: f64,
    pub supply_pa: f64,
    pub return_pa: f64,
    /// Piston position from mid stroke (LVDT), m.
    pub position_m: f64,
    /// Reference velocity (m/s) and acceleration (m/s²) when the valve acts on this
    /// command, a horizon ahead.
    pub velocity_m_per_s: f64,
    pub acceleration_m_per_s2: f64,
}

impl Default for FlowParams {
    fn default() -> Self {
        Self {
            min_root: 0.3,
            valve_lag_s: 0.0,
            valve_natural_hz: 0.0,
            valve_damping_ratio: 0.0,
            horizon_s: 0.0,
            dt_s: 0.0,
            oil_half_length_m: 0.0,
            area_v_s_per_m: 0.0,
            leakage_v_per_pa: 0.0,
        }
    }
}

/// The mutable part of the timed law: the model spool s̄, V, and (second-order spool) its
/// rate, V/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FlowState {
    pub spool_v: f64,
    pub spool_rate_v_per_s: f64,
}

/// Semi-implicit Euler sub-steps per radian of ω_n·dt: each sub-step has ω_n·h ≤ 0.05,
/// far inside the method's stability limit ω_n·h < 2.
const SPOOL_SUBSTEPS_PER_RAD: f64 = 20.0;

impl FlowParams {
    /// The second-order spool's (a₁, a₂) = (2ζ/ω_n, 1/ω_n²), s and s², when one is set.
    fn second_order(&self) -> Option<(f64, f64)> {
        (self.valve_natural_hz > 0.0 && self.valve_natural_hz.is_finite()).then(|| {
            let w = std::f64::consts::TAU * self.valve_natural_hz;
            (2.0 * self.valve_damping_ratio / w, 1.0 / (w * w))
        })
    }

    /// Advance the model spool one control period on command `u` (first-order lag, second
    /// order, or none), returning s̄.
    fn step_spool(&self, state: &mut FlowState, u: f64, lag: f64) -> f64 {
        let dt_s = self.dt_s;
        if let Some((a1, a2)) = self.second_order().filter(|_| dt_s > 0.0) {
            let w = a2.sqrt().recip();
            let n = ((w * dt_s * SPOOL_SUBSTEPS_PER_RAD).ceil() as usize).max(1);
            let h = dt_s / n as f64;
            for _ in 0..n {
                let acc = (u - state.spool_v - a1 * state.spool_rate_v_per_s) / a2;
                state.spool_rate_v_per_s += h * acc;
                state.spool_v += h * state.spool_rate_v_per_s;
            }
        } else {
            state.spool_v = if lag > 0.0 && dt_s > 0.0 {
                let a = (-dt_s / lag).exp();
                a * state.spool_v + (1.0 - a) * u
            } else {
                u
            };
        }
        state.spool_v
    }
}

impl FlowParams {
    /// The horizon in whole control ticks (0 untimed).
    pub fn horizon_ticks(&self) -> usize {
        if self.dt_s > 0.0 {
            (self.horizon_s / self.dt_s).round().max(0.0) as usize
        } else {
            0
        }
    }

    /// The linearised command for command `u` (V), load pressure `p_l` and valve pressure
    /// drop `dp_valve` = P_s − P_r (Pa), untimed. A non-positive pressure drop (a dead
    /// supply transducer) leaves the command as it is.
    pub fn linearise(&self, u: f64, p_l: f64, dp_valve: f64) -> f64 {
        if !(dp_valve > 0.0 && p_l.is_finite()) {
            return u;
        }
        let x = (1.0 - u.signum() * p_l / dp_valve).max(0.0);
        u / x.sqrt().max(self.min_root)
    }

    /// The timed law at control tick `k`: command `u`, measured load
    /// pressure `p_l`, valve drop `dp_valve`, and `preview` the load pressure expected
    /// along the reference (one value per tick; empty: none).
    pub fn linearise_timed(
        &self,
        state: &mut FlowState,
        u: f64,
        p_l: f64,
        dp_valve: f64,
        preview: &[f64],
        k: usize,
    ) -> f64 {
        let dt_s = self.dt_s;
        if !(dp_valve > 0.0 && p_l.is_finite() && u.is_finite()) {
            return u;
        }
        let s = self.step_spool(state, u, self.valve_lag_s);
        let (ahead, rate) = preview_ahead(preview, k, self.horizon_s, dt_s);
        let p = p_l + ahead;
        let sign = if s != 0.0 { s.signum() } else { u.signum() };
        let x = 1.0 - sign * p / dp_valve;
        let floor = self.min_root * self.min_root;
        if x <= floor {
            // Held at the bound the root does not move: no lag term.
            return u / self.min_root;
        }
        let g = x.sqrt();
        if let Some((a1, a2)) = self.second_order().filter(|_| dt_s > 0.0) {
            // h = x^(-1/2): ḣ = −ẋ/(2x^(3/2)), ḧ = 3ẋ²/(4x^(5/2)) − ẍ/(2x^(3/2)).
            let curvature = preview_curvature(preview, k, self.horizon_s, dt_s);
            let (xd, xdd) = (-sign * rate / dp_valve, -sign * curvature / dp_valve);
            let g3 = g * g * g;
            let h_rate = -xd / (2.0 * g3);
            let h_curv = 3.0 * xd * xd / (4.0 * g3 * g * g) - xdd / (2.0 * g3);
            u / g + (a1 * s + 2.0 * a2 * state.spool_rate_v_per_s) * h_rate + a2 * s * h_curv
        } else if self.valve_lag_s > 0.0 {
            u / g + self.valve_lag_s * s.abs() * rate / (2.0 * dp_valve * g * g * g)
        } else {
            u / g
        }
    }
}

impl FlowParams {
    /// The chamber-aware timed law: with the piston off mid stroke the chambers' volumes
    /// differ, V₁,₂ = A·(L ± x), so the oil is stiffer (the compressibility flow a pressure
    /// change takes falls to r = 1 − (x/L)² of mid stroke's) and each land's flow weighs on
    /// the load pressure by its chamber's 1/V. The spool the linear model's flow needs is
    /// then N/g with N = r·s̄ + (1 − r)·((A/k_v)·v + (C_l/k_v)·P_L) (the motion's flow and
    /// the cross-port leakage's are unchanged; v is the reference's when the valve acts,
    /// [`FlowInputs::velocity_m_per_s`]) and
    /// g = w₁·h₁ + w₂·h₂ (w = (1 ∓ x/L)/2, h the lands' roots from P₁, P₂ a horizon ahead);
    /// the valve lag is inverted as in [`FlowParams::linearise_timed`]. Without
    /// `oil_half_length_m` it is that law.
    pub fn linearise_chambers(
        &self,
        state: &mut FlowState,
        i: &FlowInputs,
        preview: &[f64],
        k: usize,
    ) -> f64 {
        let u = i.command_v;
        let dp_valve = i.supply_pa - i.return_pa;
        if self.oil_half_length_m <= 0.0 || self.oil_half_length_m.is_nan() {
            return self.linearise_timed(state, u, i.p1_pa - i.p2_pa, dp_valve, preview, k);
        }
        let finite = [u, i.p1_pa, i.p2_pa, i.position_m, i.velocity_m_per_s]
            .iter()
            .all(|v| v.is_finite());
        if !(dp_valve > 0.0 && finite) {
            return u;
        }
        let dt_s = self.dt_s;
        let lag = if dt_s > 0.0 { self.valve_lag_s } else { 0.0 };
        let s = self.step_spool(state, u, lag);
        let (ahead, rate) = preview_ahead(preview, k, self.horizon_s, dt_s);
        let xr = (i.position_m / self.oil_half_length_m).clamp(-0.95, 0.95);
        let (w1, w2) = (0.5 * (1.0 - xr), 0.5 * (1.0 + xr));
        let r = 1.0 - xr * xr;
        // Each chamber takes the load pressure's change in proportion to its 1/V.
        let p1 = i.p1_pa + w1 * ahead;
        let p2 = i.p2_pa - w2 * ahead;
        let half = 0.5 * dp_valve;
        let p_l = i.p1_pa - i.p2_pa + ahead;
        let motion = self.area_v_s_per_m * i.velocity_m_per_s + self.leakage_v_per_pa * p_l;
        let n = r * s + (1.0 - r) * motion;
        // The lands open the way the spool wanted goes.
        let sign = if n != 0.0 { n.signum() } else { u.signum() };
        let (d1, d2) = if sign > 0.0 {
            (i.supply_pa - p1, p2 - i.return_pa)
        } else {
            (p1 - i.return_pa, i.supply_pa - p2)
        };
        let (h1, h2) = ((d1 / half).max(0.0).sqrt(), (d2 / half).max(0.0).sqrt());
        let g = w1 * h1 + w2 * h2;
        // N + τ_v·Ṅ, the rate of x/L left out (slow beside the flow's).
        let motion_rate =
            self.area_v_s_per_m * i.acceleration_m_per_s2 + self.leakage_v_per_pa * rate;
        let lead = r * u + (1.0 - r) * (motion + lag * motion_rate);
        if g <= self.min_root || h1 <= 0.0 || h2 <= 0.0 {
            return lead / self.min_root;
        }
        let g_rate = -sign * rate * (w1 * w1 / h1 + w2 * w2 / h2) / dp_valve;
        if let Some((a1, a2)) = self.second_order().filter(|_| dt_s > 0.0) {
            // u = h·(N + a₁N' + a₂N'') + h'·(a₁N + 2a₂N') + a₂·N·h'', h = 1/g,
            // N' = r·s̄' + (1 − r)·(motion's rate); r·(s̄ + a₁s̄' + a₂s̄'') is r·u, the
            // motion's second derivative left out. Each land's root moves as
            // ḣᵢ = −sgn·wᵢ·Ṗ_L/(ΔP·hᵢ), so g'' = −sgn·P̈_L·K/ΔP − Ṗ_L²·Σwᵢ³/hᵢ³/ΔP²
            // with K = Σwᵢ²/hᵢ (g' = −sgn·Ṗ_L·K/ΔP above).
            let curvature = preview_curvature(preview, k, self.horizon_s, dt_s);
            let k_sum = w1 * w1 / h1 + w2 * w2 / h2;
            let cubes = (w1 / h1).powi(3) + (w2 / h2).powi(3);
            let g_curv =
                -sign * curvature * k_sum / dp_valve - rate * rate * cubes / (dp_valve * dp_valve);
            let h_curv = 2.0 * g_rate * g_rate / (g * g * g) - g_curv / (g * g);
            let lead = r * u + (1.0 - r) * (motion + a1 * motion_rate);
            let n_rate = r * state.spool_rate_v_per_s + (1.0 - r) * motion_rate;
            return lead / g - (a1 * n + 2.0 * a2 * n_rate) * g_rate / (g * g) + a2 * n * h_curv;
        }
        lead / g - lag * n * g_rate / (g * g)
    }
}

/// The preview's second derivative `horizon_s` ahead of tick `k`, Pa/s² (0 without one).
fn preview_curvature(preview: &[f64], k: usize, horizon_s: f64, dt_s: f64) -> f64 {
    let n = preview.len();
    if n < 3 || k >= n || dt_s <= 0.0 {
        return 0.0;
    }
    let h = (horizon_s / dt_s).round().max(0.0) as usize;
    let at = |i: usize| preview[i.min(n - 1)];
    let j = (k + h).max(1);
    (at(j + 1) - 2.0 * at(j) + at(j - 1)) / (dt_s * dt_s)
}

/// The change the preview predicts from tick `k` to `horizon_s` ahead, and its rate there
/// (Pa, Pa/s); zeros without a preview. Past the preview's end it holds its last value.
fn preview_ahead(preview: &[f64], k: usize, horizon_s: f64, dt_s: f64) -> (f64, f64) {
    let n = preview.len();
    if n < 3 || k >= n || dt_s <= 0.0 {
        return (0.0, 0.0);
    }
    let h = (horizon_s / dt_s).round().max(0.0) as usize;
    let at = |i: usize| preview[i.min(n - 1)];
    let j = k + h;
    let rate = (at(j + 1) - at(j.max(1) - 1)) / (2.0 * dt_s);
    (at(j) - at(k), rate)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: near saturation the division is bounded, and a dead supply reading leaves the
    /// command untouched rather than dividing by zero.
    #[test]
    fn flow_linearisation_is_bounded_and_safe() {
        let f = FlowParams::default();
        assert_eq!(f.linearise(1.0, 2e7, 2e7), 1.0 / f.min_root);
        assert_eq!(f.linearise(1.0, 5e6, 0.0), 1.0);
        assert_eq!(f.linearise(0.0, 5e6, 2e7), 0.0);
        assert_eq!(f.linearise(1.0, f64::NAN, 2e7), 1.0);
        let mut s = FlowState::default();
        assert_eq!(
            f.linearise_timed(&mut s, 1.0, 2e7, 2e7, &[], 0),
            1.0 / f.min_root
        );
        assert_eq!(f.linearise_timed(&mut s, 1.0, 5e6, 0.0, &[], 0), 1.0);
    }

    /// Why: without lag, horizon or preview the timed law must be the plain one (the
    /// identification runs it so), to the bit.
    #[test]
    fn untimed_law_is_the_plain_division() {
        let f = FlowParams::default();
        let mut s = FlowState::default();
        for (k, (u, p)) in [
            (2.0, 8e6),
            (-2.0, 8e6),
            (3.0, -5e6),
            (-1.0, -1.2e7),
            (0.0, 1e6),
        ]
        .into_iter()
        .enumerate()
        {
            let a = f.linearise(u, p, 2.036e7);
            let b = f.linearise_timed(&mut s, u, p, 2.036e7, &[], k);
            assert_eq!(a.to_bits(), b.to_bits(), "u {u} P_L {p}");
        }
    }

    /// A ±4 MPa load pressure and a 2 V linear command (0.7 rad ahead, 0.3 V offset), both
    /// at 15 Hz, `n` ticks of `dt`: the two timed-law tests' load.
    fn fifteen_hz_load(n: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
        let w = std::f64::consts::TAU * 15.0;
        let p_l = (0..n).map(|k| 4e6 * (w * k as f64 * dt).sin()).collect();
        let u_lin = (0..n)
            .map(|k| 2.0 * (w * k as f64 * dt + 0.7).sin() + 0.3)
            .collect();
        (p_l, u_lin)
    }

    /// Why: the law's point is that the flow through a lagging valve under a moving load
    /// is the linear model's flow k_v·s̄. A first-order spool driven by the timed command,
    /// times the root of a 15 Hz load pressure known ahead, must give s̄ to within a small
    /// part of what the untimed law leaves.
    #[test]
    fn timed_law_gives_the_linear_flow_through_a_lagging_valve() {
        let dt = 1.0 / 4096.0;
        let (lag, dead) = (0.005, 20usize); // 4.9 ms dead time
        let dp = 2.036e7;
        let n = 8192;
        let (p_l, u_lin) = fifteen_hz_load(n, dt);
        let run = |f: &FlowParams, preview: &[f64]| -> f64 {
            let mut st = FlowState::default();
            let mut spool = 0.0;
            let mut model = 0.0;
            let a = (-dt / lag).exp();
            let mut cmds = vec![0.0; n];
            let mut err2 = 0.0;
            let mut ref2 = 0.0;
            for k in 0..n {
                // The controller reads P_L now; the valve acts `dead` ticks later.
                cmds[k] = f.linearise_timed(&mut st, u_lin[k], p_l[k], dp, preview, k);
                let c = if k >= dead { cmds[k - dead] } else { 0.0 };
                spool = a * spool + (1.0 - a) * c;
                let g = (1.0 - spool.signum() * p_l[k] / dp).sqrt();
                let want = if k >= dead { u_lin[k - dead] } else { 0.0 };
                model = a * model + (1.0 - a) * want;
                if k > 2048 {
                    err2 += (spool * g - model).powi(2);
                    ref2 += model * model;
                }
            }
            (err2 / ref2).sqrt()
        };
        let plain = run(&FlowParams::default(), &[]);
        let timed = run(
            &FlowParams {
                valve_lag_s: lag,
                horizon_s: dead as f64 * dt,
                dt_s: dt,
                ..Default::default()
            },
            &p_l,
        );
        assert!(plain > 0.02, "the test load must matter: {plain}");
        assert!(timed < 0.2 * plain, "timed {timed} vs untimed {plain}");
    }

    /// Why: a servo-valve whose spool answers near the band is second order; the law
    /// inverting that spool must give the linear model's flow through it, and do better
    /// there than the first-order law with the lag 2ζ/ω_n that matches it at low
    /// frequency (what the flow path fitted before it knew a second-order spool).
    #[test]
    fn second_order_law_gives_the_linear_flow_through_a_second_order_valve() {
        let dt = 1.0 / 4096.0;
        let (fn_hz, zeta, dead) = (31.0, 0.5, 20usize);
        let w = std::f64::consts::TAU * fn_hz;
        let dp = 2.036e7;
        let n = 8192;
        let (p_l, u_lin) = fifteen_hz_load(n, dt);
        // The valve's spool, 50 sub-steps a tick (its own integration, not the law's).
        let spool_step = |x: &mut (f64, f64), c: f64| {
            let h = dt / 50.0;
            for _ in 0..50 {
                let acc = w * w * (c - x.0) - 2.0 * zeta * w * x.1;
                x.1 += h * acc;
                x.0 += h * x.1;
            }
        };
        let run = |f: &FlowParams, preview: &[f64]| -> f64 {
            let mut st = FlowState::default();
            let (mut spool, mut model) = ((0.0, 0.0), (0.0, 0.0));
            let mut cmds = vec![0.0; n];
            let (mut err2, mut ref2) = (0.0, 0.0);
            for k in 0..n {
                cmds[k] = f.linearise_timed(&mut st, u_lin[k], p_l[k], dp, preview, k);
                let c = if k >= dead { cmds[k - dead] } else { 0.0 };
                spool_step(&mut spool, c);
                let g = (1.0 - spool.0.signum() * p_l[k] / dp).sqrt();
                let want = if k >= dead { u_lin[k - dead] } else { 0.0 };
                spool_step(&mut model, want);
                if k > 2048 {
                    err2 += (spool.0 * g - model.0).powi(2);
                    ref2 += model.0 * model.0;
                }
            }
            (err2 / ref2).sqrt()
        };
        let timed = |natural_hz: f64| FlowParams {
            valve_lag_s: 2.0 * zeta / w,
            valve_natural_hz: natural_hz,
            valve_damping_ratio: zeta,
            horizon_s: dead as f64 * dt,
            dt_s: dt,
            ..Default::default()
        };
        let plain = run(&FlowParams::default(), &[]);
        let lag_law = run(&timed(0.0), &p_l);
        let second = run(&timed(fn_hz), &p_l);
        assert!(plain > 0.02, "the test load must matter: {plain}");
        assert!(
            second < 0.2 * plain,
            "second-order {second} vs untimed {plain}"
        );
        assert!(
            second < 0.7 * lag_law,
            "second-order {second} vs the first-order law {lag_law}"
        );
    }

    /// Why: off mid stroke the chambers' volumes and pressures differ; the law must still
    /// give the load-pressure rate the mid-stroke linear model predicts for the command
    /// (the paper's flow equation with C_h = V_t/(4β) and its cross-port leakage),
    /// exactly, whichever way the spool has to open.
    #[test]
    fn chamber_law_gives_the_mid_stroke_pressure_rate_off_mid_stroke() {
        let (ps, pr) = (2.07e7, 3.4e5);
        let half = 0.5 * (ps - pr);
        let (area, vt, beta, kv) = (1.31e-3, 3.0e-4, 6.9e8, 1.088e-4);
        // Cross-port leakage, m³/(s·Pa) (the scene's k_e·A).
        let cl = 2.0e-12;
        let f = FlowParams {
            oil_half_length_m: vt / (2.0 * area),
            area_v_s_per_m: area / kv,
            leakage_v_per_pa: cl / kv,
            ..Default::default()
        };
        // (x m, P1 Pa, P2 Pa, u_lin V, v m/s): loaded, reversed, and one whose spool must
        // open against the linear command (the motion's flow outweighs it).
        for (x, p1, p2, u_lin, v) in [
            (0.066, 1.0e7, 1.3e7, 0.25, 0.05),
            (-0.05, 1.2e7, 0.9e7, -1.5, -0.1),
            (0.04, 1.05e7, 1.1e7, 2.0, -0.02),
            (0.06, 1.0e7, 1.1e7, -0.3, 0.2),
            (0.0, 1.15e7, 0.95e7, 1.0, 0.1),
        ] {
            let i = FlowInputs {
                command_v: u_lin,
                p1_pa: p1,
                p2_pa: p2,
                supply_pa: ps,
                return_pa: pr,
                position_m: x,
                velocity_m_per_s: v,
                acceleration_m_per_s2: 0.0,
            };
            let u = f.linearise_chambers(&mut FlowState::default(), &i, &[], 0);
            let (q1, q2) = if u >= 0.0 {
                (((ps - p1) / half).sqrt(), ((p2 - pr) / half).sqrt())
            } else {
                (((p1 - pr) / half).sqrt(), ((ps - p2) / half).sqrt())
            };
            let (q1, q2) = (kv * u * q1, kv * u * q2);
            let (v1, v2) = (0.5 * vt + area * x, 0.5 * vt - area * x);
            let leak = cl * (p1 - p2);
            let rate = beta / v1 * (q1 - area * v - leak) + beta / v2 * (q2 - area * v - leak);
            let want = 4.0 * beta / vt * (kv * u_lin - area * v - leak);
            assert!(
                (rate - want).abs() < 1e-9 * want.abs(),
                "x {x}: Ṗ_L {rate} vs {want} (u {u} V for {u_lin} V)"
            );
        }
    }
}
