//! Bring your own controller: a small control law of your own, run on the twin through
//! the same identification, pre-test check, interlocks, metrics and run file as ATTC, and
//! printed next to it.
//!
//! The law here: acceleration feed-forward through the inverse of the identified
//! valve → acceleration model (u_ff = Ĥ_au⁻¹ ã, computed offline by FFT, low-passed at
//! 60 Hz), plus a displacement PD on the LVDT against the reference displacement.
//!
//! `cargo run --release --example own_controller [RECORD]` (default: the embedded motion).

use num_complex::Complex64;
use shakebench::control::{AttcSettings, ControlInput, ControlOutput, Controller, filter_offline};
use shakebench::lab::{ControllerChoice, ControllerFactory, RunConfig, execute_with, write_run};
use shakebench::lab::{DesignInputs, prepare};
use shakebench::records::Reference;
use std::sync::Arc;

/// The designed controller: parameters (the offline feed-forward and the gains) + state.
struct FfPd {
    u_ff: Vec<f64>,
    x_ref: Vec<f64>,
    kp: f64,
    kd: f64,
    dt: f64,
    e_prev: f64,
}

impl Controller for FfPd {
    fn name(&self) -> &str {
        "ffpd"
    }
    fn update(&mut self, i: &ControlInput) -> ControlOutput {
        let k = i.tick as usize;
        let (uff, xr) = (
            self.u_ff.get(k).copied().unwrap_or(0.0),
            self.x_ref.get(k).copied().unwrap_or(0.0),
        );
        let e = xr - i.sensed.actuator_displacement_m;
        let ufb = self.kp * e + self.kd * (e - self.e_prev) / self.dt;
        self.e_prev = e;
        ControlOutput {
            command_v: uff + ufb,
            feedforward_v: uff,
            feedback_v: ufb,
            displacement_reference_m: xr,
            displacement_estimate_m: i.sensed.actuator_displacement_m,
        }
    }
    fn reset(&mut self) {
        self.e_prev = 0.0;
    }
    fn design(&self) -> serde_json::Value {
        serde_json::json!({ "type": "ffpd", "kp_v_per_m": self.kp, "kd_v_s_per_m": self.kd })
    }
}

/// How it is designed from the identification and the reference.
struct FfPdDesign;

impl ControllerFactory for FfPdDesign {
    fn name(&self) -> &str {
        "ffpd"
    }
    fn build(
        &self,
        d: Option<&DesignInputs>,
        r: &Reference,
    ) -> anyhow::Result<Box<dyn Controller>> {
        let d = d.ok_or_else(|| anyhow::anyhow!("ffpd needs an identification"))?;
        let jw = |f: f64| Complex64::new(0.0, std::f64::consts::TAU * f.max(1e-6));
        // Velocity in, so the inverse's integrator (Ĥ_au has a zero at s = 0) is exact.
        let lp = |f: f64| 1.0 / (1.0 + (f / 60.0).powi(8));
        let u_ff = filter_offline(&r.velocity, r.fs_hz, (4.0 * r.fs_hz) as usize, |f| {
            lp(f) * jw(f) / d.h_au.eval(jw(f))
        });
        // Low-frequency gain of Ĥ_xu (m/s per V) sets a 1 Hz displacement loop.
        let g = (jw(1e-4) * d.h_xu.eval(jw(1e-4))).norm();
        let kp = std::f64::consts::TAU * 1.0 / g;
        Ok(Box::new(FfPd {
            u_ff,
            x_ref: r.displacement.clone(),
            kp,
            kd: kp / (std::f64::consts::TAU * 20.0),
            dt: 1.0 / r.fs_hz,
            e_prev: 0.0,
        }))
    }
}

fn main() -> anyhow::Result<()> {
    let record = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "synthetic".into());
    let own = ControllerChoice::Custom(Arc::new(FfPdDesign));
    let attc = ControllerChoice::Attc(AttcSettings::default());
    let out = std::path::PathBuf::from("runs/own_controller.h5");
    let cfg = RunConfig::new(&record, "3story", own, &out)?;
    // One identification, shared by both designs (as a lab would).
    let design = prepare(&cfg.scene, cfg.fidelity, cfg.seed, None)?;
    let mine = execute_with(&cfg, Some(design.clone()))?;
    write_run(&cfg.out, &cfg, &mine)?;
    let theirs = execute_with(
        &RunConfig {
            controller: attc,
            ..cfg.clone()
        },
        Some(design),
    )?;
    println!(
        "{record} × {:.3}, 3story, nonlinear twin:",
        mine.reference.scale
    );
    for (name, o) in [("ffpd (yours)", &mine), ("attc", &theirs)] {
        let m = &o.metrics.tracking;
        println!(
            "  {name:<13} J1 {:6.2} ms  J2 {:5.2} %  J3 {:5.2} %  peak stroke {:5.1} mm",
            m.j1_delay_ms,
            m.j2_nrmse_pct,
            m.j3_peak_error_pct,
            1e3 * o.peaks.actuator_displacement_m
        );
    }
    println!(
        "wrote {} (bench view {} to look at it)",
        out.display(),
        out.display()
    );
    Ok(())
}
