//! Pressure-based compensations of the valve command, the inner loops commercial table
//! controllers (the MTS 469D / FlexTest class) close around any outer controller:
//!
//! * **flow**: valve flow linearisation. A critically lapped 4-way valve passes
//!   q = k_v·u·√(1 − sgn(u)·P_L/(P_s − P_r)) with P_L = P₁ − P₂, so dividing the command
//!   by that root (measured P_L, P_s, P_r) makes the flow k_v·u again whatever the load:
//!   the identified linear model holds under load. The root is held at or above
//!   [`FlowParams::min_root`] near saturation (P_L → ±(P_s − P_r)), where the division
//!   would ask for more opening than the valve has. In a run the roots are taken where
//!   the valve will act on the command, its lag inverted and each chamber's volume
//!   weighed ([`FlowParams::linearise_chambers`]).
//! * **dp**: differential-pressure (force) stabilisation, u ← u − K_dp·HP(P_L − P_e), a
//!   high-passed feedback of the load pressure's deviation from the pressure P_e the
//!   reference needs (previewed from the identified u → P_L and u → a; without a preview
//!   P_e = 0). In the paper's linear model it adds K_dp·k_v to
//!   the leakage coefficient k_e, so the oil-column mode's damping ratio grows by
//!   K_dp·k_v/(2k₁ω_h), while the high-pass keeps the static stiffness. Its gain is
//!   designed from the identified u → P_L and u → a FRFs (`lab::design_dp`).
//!
//! * **friction**: guide-friction feed-forward (`friction`): the flow that builds the
//!   friction's load pressure ahead of each reversal, from the reference velocity.
//!
//! flow and dp read only transducers (`Sensed`); friction only the reference. The outer
//! controller's command is the input; the wrapped controller keeps its name, with the
//! compensation in its design.

use super::flow::{FlowInputs, FlowParams, FlowState};
use super::friction::FrictionFeedforward;
use super::traits::{ControlInput, ControlOutput, Controller};
use serde::Serialize;

/// Which compensations are on (`--compensation flow,dp`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize)]
pub struct Compensation {
    pub flow: bool,
    pub dp: bool,
    pub friction: bool,
}

impl Compensation {
    /// None on: the paper's controllers as they are.
    pub const NONE: Compensation = Compensation {
        flow: false,
        dp: false,
        friction: false,
    };

    /// Parse a comma list of `flow`, `dp`, `friction` (or `none`, or an empty list).
    ///
    /// ```
    /// use shakebench::control::Compensation;
    /// let c = Compensation::parse("dp,flow")?;
    /// assert!(c.flow && c.dp);
    /// assert_eq!(c.name(), "flow,dp");
    /// assert_eq!(Compensation::parse("friction,flow")?.name(), "flow,friction");
    /// assert!(Compensation::parse("lqr").is_err());
    /// # Ok::<(), String>(())
    /// ```
    pub fn parse(list: &str) -> Result<Self, String> {
        let mut c = Compensation::NONE;
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match item {
                "flow" => c.flow = true,
                "dp" => c.dp = true,
                "friction" => c.friction = true,
                "none" => {}
                other => {
                    return Err(format!(
                        "--compensation {list}: unknown compensation '{other}' (expected a comma list of flow, dp, friction, or none)"
                    ));
                }
            }
        }
        Ok(c)
    }

    pub fn is_none(self) -> bool {
        !self.flow && !self.dp && !self.friction
    }

    /// `none`, or the ones on in the order flow, dp, friction (`flow,dp`, …).
    pub fn name(self) -> &'static str {
        match (self.flow, self.dp, self.friction) {
            (false, false, false) => "none",
            (true, false, false) => "flow",
            (false, true, false) => "dp",
            (true, true, false) => "flow,dp",
            (false, false, true) => "friction",
            (true, false, true) => "flow,friction",
            (false, true, true) => "dp,friction",
            (true, true, true) => "flow,dp,friction",
        }
    }
}

/// Differential-pressure feedback settings (designed from identification).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DpParams {
    /// K_dp, V/Pa.
    pub gain_v_per_pa: f64,
    /// First-order high-pass corner on P_L, Hz.
    pub highpass_hz: f64,
    /// Control period, s.
    pub dt_s: f64,
}

/// What the compensations know of the run ahead, one value per tick: the load pressure
/// expected along the reference (Pa; the flow linearisation takes its change over its
/// horizon, the pressure feedback acts on the measured pressure's deviation from it) and the
/// reference's velocity (m/s) and acceleration (m/s²). Empty vectors: none (the flow law
/// then takes the reference's sample at the tick, extrapolated over its horizon, and the
/// pressure feedback the whole measured pressure).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CompensationPreview {
    pub load_pressure_pa: Vec<f64>,
    pub velocity_m_per_s: Vec<f64>,
    pub acceleration_m_per_s2: Vec<f64>,
}

/// A controller with compensations on its command.
pub struct Compensated {
    inner: Box<dyn Controller>,
    flow: Option<FlowParams>,
    dp: Option<DpParams>,
    /// Friction feed-forward (empty: none).
    friction: FrictionFeedforward,
    /// The run ahead, as the compensations preview it.
    preview: CompensationPreview,
    flow_state: FlowState,
    /// High-pass state: previous P_L and output.
    hp_in: f64,
    hp_out: f64,
    primed: bool,
}

impl Compensated {
    pub fn new(inner: Box<dyn Controller>, flow: Option<FlowParams>, dp: Option<DpParams>) -> Self {
        Self {
            inner,
            flow,
            dp,
            friction: FrictionFeedforward::default(),
            preview: CompensationPreview::default(),
            flow_state: FlowState::default(),
            hp_in: 0.0,
            hp_out: 0.0,
            primed: false,
        }
    }

    /// With the friction feed-forward (from [`super::FrictionParams::feedforward`]): its
    /// command is added after the pressure feedback, which ignores the pressure it builds.
    pub fn with_friction(mut self, ff: FrictionFeedforward) -> Self {
        self.friction = ff;
        self
    }

    /// With the run ahead: the timed flow linearisation takes the load pressure's change
    /// the preview predicts over its horizon and the reference's motion at the horizon;
    /// the pressure feedback acts on the deviation from the expected load pressure.
    pub fn with_preview(mut self, preview: CompensationPreview) -> Self {
        self.preview = preview;
        self
    }

    /// Which compensations this wrapper applies.
    pub fn compensation(&self) -> Compensation {
        Compensation {
            flow: self.flow.is_some(),
            dp: self.dp.is_some(),
            friction: !self.friction.command_v.is_empty(),
        }
    }

    /// High-passed load pressure (bilinear first-order high-pass), Pa.
    fn highpass(&mut self, p: &DpParams, p_l: f64) -> f64 {
        if !self.primed {
            // Start from the pressure the table holds at rest: no step into the loop.
            self.hp_in = p_l;
            self.hp_out = 0.0;
            self.primed = true;
            return 0.0;
        }
        let w = std::f64::consts::TAU * p.highpass_hz * p.dt_s;
        let a = (2.0 - w) / (2.0 + w);
        let b = 2.0 / (2.0 + w);
        let y = a * self.hp_out + b * (p_l - self.hp_in);
        self.hp_in = p_l;
        self.hp_out = y;
        y
    }
}

impl Controller for Compensated {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn update(&mut self, input: &ControlInput) -> ControlOutput {
        let mut out = self.inner.update(input);
        let s = &input.sensed;
        let p_l = s.load_pressure_pa();
        let mut u = out.command_v;
        let k = input.tick as usize;
        if let Some(dp) = self.dp.clone() {
            // The friction's pressure is wanted: the feedback damps what is left.
            let p_f = self.friction.pressure_pa.get(k).copied().unwrap_or(0.0);
            // Nor the pressure the reference needs: the feed-forward builds it, and the
            // feedback damps only the deviation from it (the oil column's ringing), which
            // leaves the plant the feed-forward inverts as identified.
            let p_e = self.preview.load_pressure_pa.get(k).copied().unwrap_or(0.0);
            let hp = self.highpass(&dp, p_l - p_f - p_e);
            u -= dp.gain_v_per_pa * hp;
        }
        // The friction's flow goes through the flow linearisation like any demand.
        u += self.friction.command_v.get(k).copied().unwrap_or(0.0);
        if let Some(f) = &self.flow {
            // The reference's motion when the valve acts on this command: from the
            // preview, or extrapolated from the tick's sample.
            let fp = &self.preview;
            let h = f.horizon_ticks();
            let (velocity, acceleration) =
                match (fp.velocity_m_per_s.get(k), fp.acceleration_m_per_s2.get(k)) {
                    (Some(_), Some(_)) => {
                        let at = |x: &[f64]| x[(k + h).min(x.len() - 1)];
                        (at(&fp.velocity_m_per_s), at(&fp.acceleration_m_per_s2))
                    }
                    _ => (
                        input.reference.velocity + input.reference.acceleration * f.horizon_s,
                        input.reference.acceleration,
                    ),
                };
            let inputs = FlowInputs {
                command_v: u,
                p1_pa: s.pressure_1_pa,
                p2_pa: s.pressure_2_pa,
                supply_pa: s.supply_pressure_pa,
                return_pa: s.return_pressure_pa,
                position_m: s.actuator_displacement_m,
                velocity_m_per_s: velocity,
                acceleration_m_per_s2: acceleration,
            };
            u = f.linearise_chambers(&mut self.flow_state, &inputs, &fp.load_pressure_pa, k);
        }
        out.command_v = u;
        out
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.hp_in = 0.0;
        self.hp_out = 0.0;
        self.primed = false;
        self.flow_state = FlowState::default();
    }

    fn design(&self) -> serde_json::Value {
        let mut d = self.inner.design();
        if let serde_json::Value::Object(m) = &mut d {
            m.insert(
                "compensation".into(),
                serde_json::json!({
                    "name": self.compensation().name(),
                    "flow": self.flow,
                    "dp": self.dp,
                    "friction": self.compensation().friction.then_some(&self.friction.params),
                }),
            );
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: the high-pass must pass the oil-column band and block a constant load (the
    /// static stiffness is kept): DC gain 0, gain ≈ 1 a decade above the corner.
    #[test]
    fn dp_highpass_blocks_dc_and_passes_the_oil_column() {
        let dp = DpParams {
            gain_v_per_pa: 1.0,
            highpass_hz: 2.0,
            dt_s: 1.0 / 4096.0,
        };
        let mut c = Compensated::new(Box::new(Zero), None, Some(dp.clone()));
        let mut last = 0.0;
        for k in 0..40_000 {
            last = c.highpass(&dp, 1e6 + if k > 10 { 1e5 } else { 0.0 });
        }
        assert!(last.abs() < 1.0, "constant load leaks through: {last}");
        let f = 30.0;
        let mut peak: f64 = 0.0;
        for k in 0..8192 {
            let x = 1.1e6 + 1e5 * (std::f64::consts::TAU * f * k as f64 * dp.dt_s).sin();
            let y = c.highpass(&dp, x);
            if k > 4096 {
                peak = peak.max(y.abs() / 1e5);
            }
        }
        assert!((peak - 1.0).abs() < 0.01, "30 Hz gain {peak}");
    }

    struct Zero;
    impl Controller for Zero {
        fn name(&self) -> &str {
            "zero"
        }
        fn update(&mut self, _: &ControlInput) -> ControlOutput {
            ControlOutput::default()
        }
        fn reset(&mut self) {}
        fn design(&self) -> serde_json::Value {
            serde_json::json!({})
        }
    }
}
