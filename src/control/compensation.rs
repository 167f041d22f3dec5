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
//! * **dp**: differential-pressure (force) stabilisation, u ← u − K_dp·C·HP(P_L − P_e), a
//!   high-passed feedback of the load pressure's deviation from the pressure P_e the
//!   reference needs (previewed from the identified u → P_L and u → a; without a preview
//!   P_e = 0). In the paper's linear model it adds K_dp·k_v to
//!   the leakage coefficient k_e, so the oil-column mode's damping ratio grows by
//!   K_dp·k_v/(2k₁ω_h), while the high-pass keeps the static stiffness. Its gain is
//!   designed from the identified u → P_L and u → a FRFs (`lab::design_dp`), with a
//!   first-order phase lead at the oil column where the valve's lag and dead time put the
//!   feedback behind the column's velocity.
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
use num_complex::Complex64;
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
    /// Phase lead, degrees, of a first-order lead after the high-pass (0: none): it
    /// gives back at the oil column part of what the valve's lag and dead time take, so
    /// the feedback acts on the column's velocity, not behind it.
    pub lead_deg: f64,
    /// Where the lead's phase peaks (its gain is 1 there), Hz.
    pub lead_center_hz: f64,
    /// Control period, s.
    pub dt_s: f64,
}

impl DpParams {
    /// The high-pass's difference equation y = a·y₋₁ + b·(x − x₋₁) (bilinear).
    pub fn highpass_coefficients(&self) -> (f64, f64) {
        let w = std::f64::consts::TAU * self.highpass_hz * self.dt_s;
        ((2.0 - w) / (2.0 + w), 2.0 / (2.0 + w))
    }

    /// The lead's difference equation y = b0·x + b1·x₋₁ − a1·y₋₁ (bilinear, from
    /// (1/√α)·(s/ω_z + 1)/(s/ω_p + 1), α = (1 + sin φ)/(1 − sin φ), ω_z = ω_c/√α,
    /// ω_p = ω_c·√α: unit gain and phase φ at ω_c), or `None` without a lead.
    pub fn lead_coefficients(&self) -> Option<(f64, f64, f64)> {
        let phi = self.lead_deg.to_radians();
        if !(phi > 0.0 && phi < 1.5 && self.lead_center_hz > 0.0 && self.dt_s > 0.0) {
            return None;
        }
        let alpha = (1.0 + phi.sin()) / (1.0 - phi.sin());
        let wc = std::f64::consts::TAU * self.lead_center_hz;
        let (wz, wp) = (wc / alpha.sqrt(), wc * alpha.sqrt());
        let k = 2.0 / self.dt_s;
        let g = 1.0 / alpha.sqrt();
        let d0 = k / wp + 1.0;
        Some((
            g * (k / wz + 1.0) / d0,
            g * (1.0 - k / wz) / d0,
            (1.0 - k / wp) / d0,
        ))
    }

    /// The feedback's filter (high-pass, then lead) at `f_hz`, as the controller
    /// realises it: what the design assesses.
    pub fn filter_response(&self, f_hz: f64) -> Complex64 {
        let zi = Complex64::from_polar(1.0, -std::f64::consts::TAU * f_hz * self.dt_s);
        let (a, b) = self.highpass_coefficients();
        let hp = b * (1.0 - zi) / (1.0 - a * zi);
        match self.lead_coefficients() {
            Some((b0, b1, a1)) => hp * (b0 + b1 * zi) / (1.0 + a1 * zi),
            None => hp,
        }
    }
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
    /// The lead's coefficients, from `dp` once ([`DpParams::lead_coefficients`]).
    lead_coefficients: Option<(f64, f64, f64)>,
    /// Lead state: previous input (the high-pass's output) and output.
    lead_in: f64,
    lead_out: f64,
    primed: bool,
}

impl Compensated {
    pub fn new(inner: Box<dyn Controller>, flow: Option<FlowParams>, dp: Option<DpParams>) -> Self {
        let lead_coefficients = dp.as_ref().and_then(DpParams::lead_coefficients);
        Self {
            inner,
            flow,
            dp,
            friction: FrictionFeedforward::default(),
            preview: CompensationPreview::default(),
            flow_state: FlowState::default(),
            hp_in: 0.0,
            hp_out: 0.0,
            lead_coefficients,
            lead_in: 0.0,
            lead_out: 0.0,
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
        let (a, b) = p.highpass_coefficients();
        let y = a * self.hp_out + b * (p_l - self.hp_in);
        self.hp_in = p_l;
        self.hp_out = y;
        y
    }

    /// The lead on the high-passed pressure (the input itself without one), Pa.
    fn lead(&mut self, x: f64) -> f64 {
        let Some((b0, b1, a1)) = self.lead_coefficients else {
            return x;
        };
        let y = b0 * x + b1 * self.lead_in - a1 * self.lead_out;
        self.lead_in = x;
        self.lead_out = y;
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
            let hp = self.lead(hp);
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
        self.lead_in = 0.0;
        self.lead_out = 0.0;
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
            lead_deg: 0.0,
            lead_center_hz: 0.0,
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

    /// Why: the lead must give the oil column the phase the design assessed, at unit gain
    /// there (analytic: φ and 1 at ω_c, 1/√α at DC), and the realised filter must be the
    /// one `filter_response` reports, or the design predicts another loop.
    #[test]
    fn dp_lead_gives_its_phase_at_unit_gain_where_the_design_put_it() {
        let dp = DpParams {
            gain_v_per_pa: 1.0,
            highpass_hz: 6.7,
            lead_deg: 45.0,
            lead_center_hz: 26.7,
            dt_s: 1.0 / 4096.0,
        };
        let mut c = Compensated::new(Box::new(Zero), None, Some(dp.clone()));
        let w = std::f64::consts::TAU * dp.lead_center_hz;
        // In-phase and quadrature parts of the steady-state output over whole periods.
        let n0 = 4096;
        let period = (4096.0 / dp.lead_center_hz).round() as usize;
        let n = 20 * period;
        let f = 4096.0 / period as f64;
        let (mut i_sum, mut q_sum) = (0.0, 0.0);
        for k in 0..n0 + n {
            let t = k as f64 * dp.dt_s;
            let y = c.lead((std::f64::consts::TAU * f * t).sin());
            if k >= n0 {
                i_sum += y * (std::f64::consts::TAU * f * t).sin();
                q_sum += y * (std::f64::consts::TAU * f * t).cos();
            }
        }
        let (gain, phase) = (
            2.0 * (i_sum * i_sum + q_sum * q_sum).sqrt() / n as f64,
            q_sum.atan2(i_sum).to_degrees(),
        );
        assert!((f - dp.lead_center_hz).abs() < 0.1, "{f}");
        assert!((gain - 1.0).abs() < 0.01, "gain at the centre {gain}");
        assert!((phase - 45.0).abs() < 0.5, "phase at the centre {phase}°");
        let no_lead = DpParams {
            lead_deg: 0.0,
            ..dp.clone()
        };
        let ratio = dp.filter_response(f) / no_lead.filter_response(f);
        assert!(
            (ratio.norm() - gain).abs() < 1e-3 && (ratio.arg().to_degrees() - phase).abs() < 0.1,
            "filter_response {ratio} vs realised {gain} ∠{phase}°"
        );
        let alpha: f64 = (1.0 + 45f64.to_radians().sin()) / (1.0 - 45f64.to_radians().sin());
        let dc = dp.filter_response(0.01 * w / std::f64::consts::TAU)
            / no_lead.filter_response(0.01 * w / std::f64::consts::TAU);
        assert!((dc.norm() * alpha.sqrt() - 1.0).abs() < 0.01, "DC {dc}");
        assert!(no_lead.lead_coefficients().is_none());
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
