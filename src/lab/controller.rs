//! Which controller a run uses, and how it is made from the identification: the built-in
//! ATTC and DFCS (designed from the fits, their margins gated), a plain PID, or a user's
//! own through [`ControllerFactory`].

use super::design_inputs::{DesignInputs, check_design_margins};
use super::flow_design::load_pressure_preview;
use super::protocol::compensated;
use super::{LabError, LabResult};
use crate::control::{
    Attc, AttcParams, AttcSettings, CompensationPreview, Controller, Dfcs, DfcsParams,
    DfcsSettings, Pid, PidParams,
};
use crate::records::Reference;
use std::sync::Arc;

/// A controller a user writes, run with the same identification, envelope check,
/// interlocks, metrics and run file as the built-in ones (see `examples/own_controller.rs`).
///
/// ```
/// use shakebench::control::{Controller, Pid, PidParams};
/// use shakebench::lab::{ControllerFactory, DesignInputs};
/// use shakebench::records::Reference;
///
/// /// A displacement PID that needs no identification.
/// struct MyPid;
/// impl ControllerFactory for MyPid {
///     fn name(&self) -> &str { "my-pid" }
///     fn needs_identification(&self) -> bool { false }
///     fn build(&self, _: Option<&DesignInputs>, r: &Reference)
///         -> anyhow::Result<Box<dyn Controller>> {
///         Ok(Box::new(Pid::new(PidParams { dt_s: 1.0 / r.fs_hz, ..Default::default() })))
///     }
/// }
/// assert_eq!(MyPid.name(), "my-pid");
/// ```
pub trait ControllerFactory: Send + Sync {
    /// Short name: the run file's `controller`, the viewer's lane.
    fn name(&self) -> &str;
    /// Whether `build` wants the identification (FRFs, fits, LVDT noise).
    fn needs_identification(&self) -> bool {
        true
    }
    /// Design the controller for this conditioned reference.
    fn build(
        &self,
        design: Option<&DesignInputs>,
        reference: &Reference,
    ) -> anyhow::Result<Box<dyn Controller>>;
}

/// Controller choice with its settings.
#[derive(Clone)]
pub enum ControllerChoice {
    Attc(AttcSettings),
    Dfcs(DfcsSettings),
    Pid(PidParams),
    /// A user's controller.
    Custom(Arc<dyn ControllerFactory>),
}

impl std::fmt::Debug for ControllerChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ControllerChoice::Attc(s) => f.debug_tuple("Attc").field(s).finish(),
            ControllerChoice::Dfcs(s) => f.debug_tuple("Dfcs").field(s).finish(),
            ControllerChoice::Pid(s) => f.debug_tuple("Pid").field(s).finish(),
            ControllerChoice::Custom(c) => f.debug_tuple("Custom").field(&c.name()).finish(),
        }
    }
}

impl PartialEq for ControllerChoice {
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (ControllerChoice::Attc(a), ControllerChoice::Attc(b)) => a == b,
            (ControllerChoice::Dfcs(a), ControllerChoice::Dfcs(b)) => a == b,
            (ControllerChoice::Pid(a), ControllerChoice::Pid(b)) => a == b,
            (ControllerChoice::Custom(a), ControllerChoice::Custom(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

impl ControllerChoice {
    pub fn name(&self) -> &str {
        match self {
            ControllerChoice::Attc(_) => "attc",
            ControllerChoice::Dfcs(_) => "dfcs",
            ControllerChoice::Pid(_) => "pid",
            ControllerChoice::Custom(c) => c.name(),
        }
    }

    /// A controller by name (`attc`, `dfcs`, `pid`) with its default settings.
    ///
    /// ```
    /// use shakebench::lab::ControllerChoice;
    /// let c = ControllerChoice::from_name("attc", 1.0 / 4096.0)?;
    /// assert!(c.needs_identification());
    /// assert!(ControllerChoice::from_name("lqr", 1.0 / 4096.0).is_err());
    /// # Ok::<(), shakebench::lab::LabError>(())
    /// ```
    pub fn from_name(name: &str, dt_s: f64) -> LabResult<Self> {
        match name {
            "attc" => Ok(ControllerChoice::Attc(AttcSettings::default())),
            "dfcs" => Ok(ControllerChoice::Dfcs(DfcsSettings::default())),
            "pid" => Ok(ControllerChoice::Pid(PidParams {
                dt_s,
                ..Default::default()
            })),
            other => Err(LabError::InvalidInput(format!(
                "--controller {other}: expected attc, dfcs or pid"
            ))),
        }
    }

    /// Whether the controller is designed from an identification.
    pub fn needs_identification(&self) -> bool {
        match self {
            ControllerChoice::Pid(_) => false,
            ControllerChoice::Custom(c) => c.needs_identification(),
            _ => true,
        }
    }

    /// Whether the design inverts the plant along its reference's trajectory
    /// ([`super::design_along`]): ATTC, whose feed-forward is the inverse of the fitted
    /// model. DFCS keeps the mid-stroke fits its loop and command shaping were tuned on:
    /// measured with the trajectory's fits (session 38) it was lower on none of the 36
    /// shared cases (median +0.6 points on 40 s) and higher on 53 of the 63 unseen whole
    /// records (up to +8 points).
    pub fn designs_along_trajectory(&self) -> bool {
        matches!(self, ControllerChoice::Attc(_))
    }
}

/// Build the controller for a reference (designed from `d` where it needs a design; the
/// built-in designs pass their stability gates on the fitted model or are refused). The
/// compensations `d` was identified with wrap the designed controller.
pub fn build_controller(
    c: &ControllerChoice,
    d: Option<&DesignInputs>,
    reference: &Reference,
) -> LabResult<Box<dyn Controller>> {
    let need = || {
        d.ok_or_else(|| {
            LabError::InvalidInput(format!("controller {} needs an identification", c.name()))
        })
    };
    let built: Box<dyn Controller> = match c {
        ControllerChoice::Pid(p) => return Ok(Box::new(Pid::new(p.clone()))),
        ControllerChoice::Custom(f) => f.build(d, reference).map_err(|e| LabError::Controller {
            name: f.name().to_string(),
            message: format!("{e:#}"),
        })?,
        ControllerChoice::Attc(s) => {
            let d = need()?;
            let mut p = AttcParams::design(
                &d.h_au,
                &d.h_xu,
                d.lvdt_noise_m,
                &reference.velocity,
                &reference.displacement,
                reference.fs_hz,
                s,
            )?;
            check_design_margins("ATTC", &p.margins())?;
            schedule_attc(&mut p, d, reference);
            super::scale_low_band(&mut p, d, reference.fs_hz);
            Box::new(Attc::new(p))
        }
        ControllerChoice::Dfcs(s) => {
            let d = need()?;
            let mut p = DfcsParams::design(&d.h_xu, &reference.displacement, reference.fs_hz, s)
                .ok_or_else(|| {
                    LabError::Design(
                        "DFCS design failed: the fitted open loop has no phase crossover".into(),
                    )
                })?;
            check_design_margins("DFCS", &p.margins())?;
            p.lvdt_noise_table_acceleration_m_s2 = Some(p.lvdt_noise_acceleration(
                &d.h_au,
                d.lvdt_noise_m,
                super::ANALYSIS_LOWPASS_HZ,
            ));
            Box::new(Dfcs::new(p))
        }
    };
    // The compensations the identification was made with close around the design (the
    // pressure feedback left open where its noise alone would miss the target).
    Ok(match d {
        Some(d) => compensated(
            built,
            d.compensation,
            d.dp.clone()
                .filter(|_| dp_left_open(d, reference).is_none()),
            d.friction
                .as_ref()
                .map(|f| f.feedforward(&reference.velocity, reference.fs_hz)),
            d.flow.clone(),
            preview(d, reference),
        ),
        None => built,
    })
}

/// Schedule a plain ATTC design's feed-forward along `reference`'s position
/// ([`super::schedule_feedforward`]) where its settings ask for it and `d` was designed along
/// the trajectory from off-centre identifications; any other design is left as it is.
fn schedule_attc(p: &mut AttcParams, d: &DesignInputs, reference: &Reference) {
    if !p.settings.schedule_along_trajectory || !d.compensation.is_none() {
        return;
    }
    let (Some(oc), Some(t)) = (d.off_centre.as_ref(), d.trajectory.as_ref()) else {
        return;
    };
    if let Some(s) = super::schedule_feedforward(
        &p.u_ff,
        &reference.displacement,
        reference.fs_hz,
        &p.h_au,
        &p.settings,
        super::AlongStroke {
            h0: &d.frf,
            off_centre: oc,
            moments: &t.moments,
        },
    ) {
        p.u_ff = s.u_ff;
        p.scheduled_correction_rms_v = Some(s.correction_rms_v);
    }
}

/// The pressure feedback's noise on the table along `reference`, as predicted from the
/// identification: (the table acceleration its transducers' noise makes, rms m/s²; that as
/// a share of the reference acceleration's rms, %). `None` without a pressure feedback, its
/// u → P_L FRF, or its reading's measured noise (a file made before it was stored).
pub fn dp_noise_on(d: &DesignInputs, reference: &Reference) -> Option<(f64, f64)> {
    let dp = d.dp.as_ref().filter(|_| d.compensation.dp)?;
    let lp = d.load_pressure.as_ref()?;
    if d.load_pressure_noise_pa.is_nan() || d.load_pressure_noise_pa <= 0.0 {
        return None;
    }
    let a = super::dp_noise_acceleration(
        &d.frf,
        lp,
        dp,
        d.load_pressure_noise_pa,
        reference.fs_hz,
        super::DpDesignLimits::default().min_coherence,
    );
    let r = &reference.acceleration;
    let rms = (r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64).sqrt();
    (rms > 0.0).then_some((a, 100.0 * a / rms))
}

/// Share of the reference acceleration's rms (%) that the pressure feedback's predicted
/// noise on the table ([`dp_noise_on`]) may reach; above it the feedback is left open.
/// Why 3 %: that noise alone is then the whole J2 that flow,dp is held to (issue #15), and
/// where it was, flow,dp lost to flow alone. Measured (40 s at fit, seed 1): the
/// prediction is within 10 % of the true table acceleration that the transducers' noise
/// makes (the run with and without it); on 16 random tables one reached it, a 397 kg bare
/// table with ±39 mm of stroke on Loma Prieta SLC360 (5.0 %: flow,dp 6.39 % against flow's
/// 4.91 %; at half and a quarter of the gain 5.30 and 4.98 %); the others and the shipped
/// table's 18 cases predict 0.02–1.7 % (1.6 % on SLC360 3story, where flow,dp gains 0.7
/// points on flow; 1.7 % on a random table where it loses 0.4: the share alone does not
/// tell those two apart).
pub const DP_NOISE_MAX_SHARE_PCT: f64 = 3.0;

/// Where the pressure feedback is left open for `reference` (its predicted noise on the
/// table above [`DP_NOISE_MAX_SHARE_PCT`] of the reference's rms): the note that says so.
pub fn dp_left_open(d: &DesignInputs, reference: &Reference) -> Option<String> {
    let (a, pct) = dp_noise_on(d, reference)?;
    (pct > DP_NOISE_MAX_SHARE_PCT).then(|| {
        format!(
            "the pressure feedback is left open on this reference: its transducers' noise ({:.1} kPa at rest) would move the table by {:.1} mm/s² rms, {pct:.1} % of the reference's {:.1} mm/s² (limit {DP_NOISE_MAX_SHARE_PCT} %), more than its damping of the oil column gives back on a motion this weak; the run compensates as `--compensation {}` does; `--compensation flow,friction` takes out what rings the column without feeding the pressure's noise back",
            1e-3 * d.load_pressure_noise_pa,
            1e3 * a,
            1e3 * a / (pct / 100.0),
            crate::control::Compensation {
                dp: false,
                ..d.compensation
            }
            .name(),
        )
    })
}

/// The run ahead as the compensations read it: the load pressure the reference needs (the
/// identified u → P_L over u → a applied to its acceleration) when the flow law or the
/// pressure feedback is on, and the reference's motion for the flow law.
fn preview(d: &DesignInputs, reference: &Reference) -> CompensationPreview {
    let c = d.compensation;
    let load_pressure_pa = d
        .load_pressure
        .as_ref()
        .filter(|_| c.flow || c.dp)
        .map(|lp| load_pressure_preview(&d.frf, lp, &reference.acceleration, reference.fs_hz))
        .unwrap_or_default();
    let motion = |x: &Vec<f64>| if c.flow { x.clone() } else { Vec::new() };
    CompensationPreview {
        load_pressure_pa,
        velocity_m_per_s: motion(&reference.velocity),
        acceleration_m_per_s2: motion(&reference.acceleration),
    }
}
