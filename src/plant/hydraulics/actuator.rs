//! Actuator chambers and valve flow.
//!
//! * [`LinearActuator`]: the paper's eqs 2.1–2.2, states (q, F):
//!   `τ q̇ = k_v u − q`, `k_1 Ḟ = q − A ẋ_a − k_e F`.
//! * [`NonlinearActuator`]: spool (first- or second-order) driving a critically lapped
//!   4-way valve with square-root orifice flow between supply, return and two chambers
//!   with position-dependent volumes, bulk modulus and cross-port leakage; pressures
//!   clipped to [P_r, P_s]. Its linearisation at null spool and mid stroke is exactly the
//!   linear actuator (same k_v, k_1 = V/(4βA), k_e).

use crate::scene::ValveModel;

/// Actuator and valve constants in SI.
#[derive(Clone, Debug, PartialEq)]
pub struct ActuatorParams {
    pub area_m2: f64,
    /// Total oil volume of both chambers at mid stroke, m³.
    pub volume_m3: f64,
    pub bulk_modulus_pa: f64,
    /// k_e, m³/(s·N) (cross-port leakage divided by A).
    pub leakage_m3_per_s_per_n: f64,
    pub supply_pa: f64,
    pub return_pa: f64,
    /// No-load flow gain, m³/(s·V).
    pub valve_gain: f64,
    pub valve_tau_s: f64,
    pub valve_model: ValveModel,
    pub valve_wn_rad_s: f64,
    pub valve_zeta: f64,
    /// Command giving full spool opening, V.
    pub full_scale_v: f64,
}

impl Default for ActuatorParams {
    fn default() -> Self {
        Self {
            area_m2: 1.31e-3,
            volume_m3: 3.0e-4,
            bulk_modulus_pa: 6.9e8,
            leakage_m3_per_s_per_n: 1.527e-9,
            supply_pa: 2.07e7,
            return_pa: 3.4e5,
            valve_gain: 1.088e-4,
            valve_tau_s: 0.005,
            valve_model: ValveModel::FirstOrder,
            valve_wn_rad_s: std::f64::consts::TAU * 50.0,
            valve_zeta: 0.67,
            full_scale_v: 10.0,
        }
    }
}

impl ActuatorParams {
    /// k_1 = V/(4βA).
    pub fn k1(&self) -> f64 {
        self.volume_m3 / (4.0 * self.bulk_modulus_pa * self.area_m2)
    }
}

/// Hydraulic state exposed to the rest of the plant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HydraulicState {
    /// Actuator force on the table (reaction on the base), N.
    pub force_n: f64,
    pub p1_pa: f64,
    pub p2_pa: f64,
    /// Valve flow into chamber 1 (linear: q), m³/s.
    pub flow_m3_per_s: f64,
    /// Spool opening, −1..1 (linear: q/q_max).
    pub spool: f64,
}

fn rk4<const N: usize>(y: &mut [f64; N], h: f64, f: impl Fn(f64, &[f64; N]) -> [f64; N]) {
    let k1 = f(0.0, y);
    let mut t = *y;
    for i in 0..N {
        t[i] = y[i] + 0.5 * h * k1[i];
    }
    let k2 = f(0.5 * h, &t);
    for i in 0..N {
        t[i] = y[i] + 0.5 * h * k2[i];
    }
    let k3 = f(0.5 * h, &t);
    for i in 0..N {
        t[i] = y[i] + h * k3[i];
    }
    let k4 = f(h, &t);
    for i in 0..N {
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// The paper's linear actuator.
#[derive(Clone, Debug)]
pub struct LinearActuator {
    pub params: ActuatorParams,
    /// (q, F).
    y: [f64; 2],
}

impl LinearActuator {
    pub fn new(params: ActuatorParams) -> Self {
        Self {
            params,
            y: [0.0; 2],
        }
    }

    /// Set the force state (initial conditions for tests).
    pub fn set_force(&mut self, f: f64) {
        self.y[1] = f;
    }

    /// Integrate over `h` with command `u` (V) and piston velocity `v` (m/s) held.
    pub fn step(&mut self, h: f64, u: f64, v: f64) {
        let p = &self.params;
        let (kv, tau, a, ke, k1) = (
            p.valve_gain,
            p.valve_tau_s,
            p.area_m2,
            p.leakage_m3_per_s_per_n,
            p.k1(),
        );
        rk4(&mut self.y, h, |_, y| {
            [(kv * u - y[0]) / tau, (y[0] - a * v - ke * y[1]) / k1]
        });
    }

    pub fn state(&self) -> HydraulicState {
        let p = &self.params;
        let pm = 0.5 * (p.supply_pa + p.return_pa);
        let dp = self.y[1] / p.area_m2;
        HydraulicState {
            force_n: self.y[1],
            p1_pa: pm + 0.5 * dp,
            p2_pa: pm - 0.5 * dp,
            flow_m3_per_s: self.y[0],
            spool: self.y[0] / (p.valve_gain * p.full_scale_v),
        }
    }

    /// Energy stored in the oil spring F²/(2K), K = A/k_1, J.
    pub fn stored_energy(&self) -> f64 {
        let k = self.params.area_m2 / self.params.k1();
        self.y[1] * self.y[1] / (2.0 * k)
    }
}

/// Signed square root with a laminar region of width `delta` Pa around zero, so the flow
/// law stays smooth (and RK4 stable) as a pressure drop crosses zero.
fn ssqrt(dp: f64, delta: f64) -> f64 {
    dp / (dp * dp + delta * delta).sqrt().sqrt()
}

const LAMINAR_PA: f64 = 2.0e4;

/// Critically lapped 4-way valve: (flow into chamber 1, flow out of chamber 2), m³/s.
fn orifice_flows(cv: f64, ps: f64, pr: f64, spool: f64, p1: f64, p2: f64) -> (f64, f64) {
    if spool >= 0.0 {
        (
            cv * spool * ssqrt(ps - p1, LAMINAR_PA),
            cv * spool * ssqrt(p2 - pr, LAMINAR_PA),
        )
    } else {
        (
            cv * spool * ssqrt(p1 - pr, LAMINAR_PA),
            cv * spool * ssqrt(ps - p2, LAMINAR_PA),
        )
    }
}

/// The nonlinear servo-valve + actuator.
#[derive(Clone, Debug)]
pub struct NonlinearActuator {
    pub params: ActuatorParams,
    /// (spool, spool rate, P1, P2).
    y: [f64; 4],
    /// Orifice coefficient per unit spool, m³/(s·√Pa).
    cv: f64,
}

impl NonlinearActuator {
    pub fn new(params: ActuatorParams) -> Self {
        let pm = 0.5 * (params.supply_pa + params.return_pa);
        // No-load flow at full opening: each land drops (P_s − P_r)/2 → k_v·U_fs.
        let cv = params.valve_gain * params.full_scale_v
            / ((params.supply_pa - params.return_pa) / 2.0).sqrt();
        Self {
            params,
            y: [0.0, 0.0, pm, pm],
            cv,
        }
    }

    /// Set the chamber pressures (initial conditions for tests).
    pub fn set_pressures(&mut self, p1: f64, p2: f64) {
        self.y[2] = p1;
        self.y[3] = p2;
    }

    /// Set the spool opening, −1..1 (initial conditions for tests).
    pub fn set_spool(&mut self, spool: f64) {
        self.y[0] = spool.clamp(-1.0, 1.0);
        self.y[1] = 0.0;
    }

    fn flows(&self, spool: f64, p1: f64, p2: f64) -> (f64, f64) {
        orifice_flows(
            self.cv,
            self.params.supply_pa,
            self.params.return_pa,
            spool,
            p1,
            p2,
        )
    }

    /// Integrate over `h` with command `u` (V), piston at `x` (m, relative to mid stroke)
    /// moving at `v` (m/s) over the step.
    pub fn step(&mut self, h: f64, u: f64, x: f64, v: f64) {
        let p = self.params.clone();
        let v0 = 0.5 * p.volume_m3;
        let cl = p.leakage_m3_per_s_per_n * p.area_m2; // m³/(s·Pa)
        let target = (u / p.full_scale_v).clamp(-1.0, 1.0);
        let vmin = 1e-3 * p.volume_m3;
        let cv = self.cv;
        rk4(&mut self.y, h, |t, y| {
            let xa = x + v * t;
            let v1 = (v0 + p.area_m2 * xa).max(vmin);
            let v2 = (v0 - p.area_m2 * xa).max(vmin);
            let (ds, dds) = match p.valve_model {
                ValveModel::FirstOrder => ((target - y[0]) / p.valve_tau_s, 0.0),
                ValveModel::SecondOrder => (
                    y[1],
                    p.valve_wn_rad_s * p.valve_wn_rad_s * (target - y[0])
                        - 2.0 * p.valve_zeta * p.valve_wn_rad_s * y[1],
                ),
            };
            let spool = y[0].clamp(-1.0, 1.0);
            let (q1, q2) = orifice_flows(cv, p.supply_pa, p.return_pa, spool, y[2], y[3]);
            let leak = cl * (y[2] - y[3]);
            let dp1 = p.bulk_modulus_pa / v1 * (q1 - p.area_m2 * v - leak);
            let dp2 = p.bulk_modulus_pa / v2 * (-q2 + p.area_m2 * v + leak);
            [ds, dds, dp1, dp2]
        });
        self.y[0] = self.y[0].clamp(-1.0, 1.0);
        self.y[2] = self.y[2].clamp(p.return_pa, p.supply_pa);
        self.y[3] = self.y[3].clamp(p.return_pa, p.supply_pa);
    }

    pub fn state(&self) -> HydraulicState {
        let spool = self.y[0].clamp(-1.0, 1.0);
        let (q1, _) = self.flows(spool, self.y[2], self.y[3]);
        HydraulicState {
            force_n: self.params.area_m2 * (self.y[2] - self.y[3]),
            p1_pa: self.y[2],
            p2_pa: self.y[3],
            flow_m3_per_s: q1,
            spool,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eq 2.1: the flow settles to k_v·u with time constant τ.
    #[test]
    fn linear_valve_is_first_order_with_gain_kv() {
        let p = ActuatorParams::default();
        let mut a = LinearActuator::new(p.clone());
        // Blocked piston (v = 0), no leak influence on q.
        let h = 1e-5;
        let steps = (p.valve_tau_s / h).round() as usize;
        for _ in 0..steps {
            a.step(h, 1.0, 0.0);
        }
        let q = a.state().flow_m3_per_s;
        let expect = p.valve_gain * (1.0 - (-1.0f64).exp());
        assert!((q - expect).abs() / expect < 1e-6, "{q} vs {expect}");
    }

    /// At null spool and mid stroke the nonlinear valve's flow gain equals k_v and the
    /// chamber stiffness equals 4βA²/V, so the linear model is its linearisation.
    #[test]
    fn nonlinear_linearises_to_paper_model() {
        let p = ActuatorParams::default();
        let a = NonlinearActuator::new(p.clone());
        let pm = 0.5 * (p.supply_pa + p.return_pa);
        let du = 1e-4; // V
        let (q1, q2) = a.flows(du / p.full_scale_v, pm, pm);
        assert!((q1 / du - p.valve_gain).abs() / p.valve_gain < 1e-3);
        assert!((q2 / du - p.valve_gain).abs() / p.valve_gain < 1e-3);
        // Stiffness: move the piston by dx with the valve closed, no leakage.
        let mut b = NonlinearActuator::new(ActuatorParams {
            leakage_m3_per_s_per_n: 0.0,
            ..p.clone()
        });
        let dx = 1e-6;
        b.step(1e-3, 0.0, 0.0, dx / 1e-3);
        let k = -b.state().force_n / dx;
        let k_lin = 4.0 * p.bulk_modulus_pa * p.area_m2 * p.area_m2 / p.volume_m3;
        assert!((k - k_lin).abs() / k_lin < 1e-3, "{k} vs {k_lin}");
    }

    /// Pressures never leave [P_r, P_s], whatever the piston does.
    #[test]
    fn pressures_stay_within_supply_and_return() {
        let p = ActuatorParams::default();
        let mut a = NonlinearActuator::new(p.clone());
        for i in 0..2000 {
            let v = if i < 1000 { 2.0 } else { -2.0 };
            a.step(1e-4, 10.0, 0.0, v);
            let s = a.state();
            assert!(s.p1_pa >= p.return_pa && s.p1_pa <= p.supply_pa);
            assert!(s.p2_pa >= p.return_pa && s.p2_pa <= p.supply_pa);
        }
    }
}
