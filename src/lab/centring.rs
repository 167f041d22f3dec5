//! The identification's centring loop, judged on what it measured: the loop
//! L = K_p·Ĥ_xu closed while identifying must leave the table well inside its stability,
//! or the loop's sensitivity amplifies what the table answers nonlinearly (the FRF then
//! scatters from line to line although the coherence is 1) and, past it, the run grows
//! without bound. The protocol's K_p = 20 V/m gives a 0.26 Hz crossover and 32 dB of gain
//! margin on the shipped table; a table with 2.6× the valve on half the piston
//! (session 26) had 4 dB at its 6.3 Hz oil column, and every fit missed.

use super::protocol::Identification;
use crate::ident::Frf;

/// Least gain margin of the centring loop on the measured u → x, dB. Measured on that
/// 3story table (fit error u→a at 0.5 V): 4 dB → 0.188, 10 dB → 0.110, 16 dB → 0.094.
pub const CENTRING_MIN_GAIN_MARGIN_DB: f64 = 14.0;
/// The gain margin a resized loop aims at, dB (above the least, so the re-measured
/// margin does not fall back below it by the lines' scatter).
pub const CENTRING_TARGET_GAIN_MARGIN_DB: f64 = 20.0;
/// How often the loop may be resized within one identification.
pub const CENTRING_RESIZINGS: usize = 2;
/// Lines below this coherence u → x do not count in the margins (the LVDT's noise).
const COHERENT: f64 = 0.5;
/// The loop held when the command's rms over the averaged periods is at most this many
/// times the excitation's (a loop with margin adds little: 1.01 on the shipped table).
const HELD_COMMAND_RATIO: f64 = 3.0;

/// The centring loop as the identification measured it.
#[derive(Clone, Debug, PartialEq)]
pub struct CentringLoop {
    /// K_p, V/m.
    pub kp_v_per_m: f64,
    /// First gain crossover of L on the coherent lines, Hz (the first line if |L| < 1
    /// on every line).
    pub crossover_hz: f64,
    /// Smallest 1/|L| where ∠L crosses −180° with |L| < 1, dB (+∞: no crossing).
    pub gain_margin_db: f64,
    /// Where that crossing is, Hz (NaN: none).
    pub phase_crossover_hz: f64,
    /// Whether the loop held the table: a finite run whose command stayed within
    /// [`HELD_COMMAND_RATIO`] × the excitation's rms.
    pub held: bool,
}

impl CentringLoop {
    /// The K_p to identify with instead, or `None` when this one is fine: a quarter where
    /// the loop did not hold, else lowered so the margin becomes
    /// [`CENTRING_TARGET_GAIN_MARGIN_DB`] where it is below [`CENTRING_MIN_GAIN_MARGIN_DB`].
    pub fn resized_kp(&self) -> Option<f64> {
        if !self.held {
            return Some(0.25 * self.kp_v_per_m);
        }
        (self.gain_margin_db < CENTRING_MIN_GAIN_MARGIN_DB).then(|| {
            self.kp_v_per_m
                * 10f64.powf((self.gain_margin_db - CENTRING_TARGET_GAIN_MARGIN_DB) / 20.0)
        })
    }

    /// One line for notes: K_p, and the margin or that the loop did not hold.
    pub fn describe(&self) -> String {
        if !self.held {
            return format!(
                "at {:.3} V/m the loop did not hold the table (the command grew past {HELD_COMMAND_RATIO} × the excitation)",
                self.kp_v_per_m
            );
        }
        format!(
            "at {:.3} V/m its gain margin on the measured u→x was {:.1} dB at {:.2} Hz (crossover {:.2} Hz; least {CENTRING_MIN_GAIN_MARGIN_DB} dB)",
            self.kp_v_per_m, self.gain_margin_db, self.phase_crossover_hz, self.crossover_hz
        )
    }
}

/// The margins of K_p·Ĥ_xu on the FRF's coherent lines (phase unwrapped line to line).
pub fn loop_on_lines(frf: &Frf, kp_v_per_m: f64) -> (f64, f64, f64) {
    let lines: Vec<(f64, num_complex::Complex64)> = frf
        .frequency_hz
        .iter()
        .zip(&frf.valve_to_displacement)
        .zip(&frf.coherence_displacement)
        .filter(|&(_, &c)| c >= COHERENT)
        .map(|((&f, &h), _)| (f, h * kp_v_per_m))
        .filter(|(_, l)| l.norm().is_finite() && l.norm() > 0.0)
        .collect();
    let Some(&(f0, _)) = lines.first() else {
        return (f64::NAN, f64::NAN, f64::NAN);
    };
    let mut crossover = f0;
    let mut found = false;
    let (mut gm, mut f180) = (f64::INFINITY, f64::NAN);
    let mut phase = lines[0].1.arg();
    for w in lines.windows(2) {
        let ((fa, la), (fb, lb)) = (w[0], w[1]);
        let mut d = lb.arg() - la.arg();
        d -= std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
        let (pa, pb) = (phase, phase + d);
        phase = pb;
        if !found && la.norm() >= 1.0 && lb.norm() < 1.0 {
            let t = la.norm().ln() / (la.norm().ln() - lb.norm().ln());
            crossover = fa + t * (fb - fa);
            found = true;
        }
        // Crossings of −180° + k·360°.
        let pi = std::f64::consts::PI;
        let (ka, kb) = (
            ((pa + pi) / std::f64::consts::TAU).floor(),
            ((pb + pi) / std::f64::consts::TAU).floor(),
        );
        if ka != kb {
            let target = -pi + std::f64::consts::TAU * ka.max(kb);
            let t = ((target - pa) / (pb - pa)).clamp(0.0, 1.0);
            let m = la.norm() * (lb.norm() / la.norm()).powf(t);
            if m < 1.0 && -20.0 * m.log10() < gm {
                gm = -20.0 * m.log10();
                f180 = fa + t * (fb - fa);
            }
        }
    }
    (crossover, gm, f180)
}

/// The centring loop of `id` (its K_p, its FRF, its command against its excitation).
pub fn centring_loop(id: &Identification) -> CentringLoop {
    let kp = id.options.loop_kp_v_per_m;
    let (crossover_hz, gain_margin_db, phase_crossover_hz) = loop_on_lines(&id.frf, kp);
    let skip = id.skip_periods * id.period;
    let rms =
        |v: &[f64]| crate::ident::excitation_rms(v.get(skip.min(v.len())..).unwrap_or_default());
    let (ru, rr) = (rms(&id.data.valve_command), rms(&id.excitation));
    let held = ru.is_finite() && rr > 0.0 && ru <= HELD_COMMAND_RATIO * rr;
    CentringLoop {
        kp_v_per_m: kp,
        crossover_hz,
        gain_margin_db: if held { gain_margin_db } else { f64::NAN },
        phase_crossover_hz,
        held,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    /// An integrator g/s behind a first-order lag 1/(1+sτ) and a dead time T: with K_p
    /// the loop's crossover is ≈ K_p·g/2π and its −180° crossing where
    /// ω·T + atan(ωτ) = π/2, whose gain margin the lines must give to a line's accuracy.
    fn frf(g: f64, tau: f64, dead: f64) -> Frf {
        let f: Vec<f64> = (2..3200).map(|k| k as f64 * 0.0625).collect();
        let h: Vec<Complex64> = f
            .iter()
            .map(|&f| {
                let s = Complex64::new(0.0, std::f64::consts::TAU * f);
                g / s / (1.0 + s * tau) * (-s * dead).exp()
            })
            .collect();
        Frf {
            coherence_displacement: vec![1.0; f.len()],
            coherence_acceleration: vec![1.0; f.len()],
            valve_to_acceleration: h.clone(),
            valve_to_displacement: h,
            frequency_hz: f,
            ..Frf::default()
        }
    }

    /// Why: the loop's size is judged from these two numbers; they must be the analytic
    /// loop's (crossover within a line, margin within 0.3 dB).
    #[test]
    fn the_centring_loops_margins_are_the_analytic_loops() {
        let (g, tau, dead, kp) = (0.4, 0.005, 0.01, 20.0);
        let (fc, gm, f180) = loop_on_lines(&frf(g, tau, dead), kp);
        assert!(
            (fc - kp * g / std::f64::consts::TAU).abs() < 0.0625,
            "crossover {fc}"
        );
        // Solve ω·T + atan(ωτ) = π/2 by bisection.
        let (mut lo, mut hi) = (1.0, 1000.0);
        for _ in 0..100 {
            let w: f64 = 0.5 * (lo + hi);
            if w * dead + (w * tau).atan() < std::f64::consts::FRAC_PI_2 {
                lo = w
            } else {
                hi = w
            }
        }
        let w = lo;
        let gm_exact = -20.0 * (kp * g / w / (1.0 + (w * tau).powi(2)).sqrt()).log10();
        assert!(
            (f180 - w / std::f64::consts::TAU).abs() < 0.0625,
            "−180° at {f180}"
        );
        assert!((gm - gm_exact).abs() < 0.3, "margin {gm} vs {gm_exact}");
    }

    /// Why: a loop below the least margin must be lowered to the target margin, one
    /// above it left as it is, and one that did not hold cut hard.
    #[test]
    fn a_loop_short_of_margin_is_lowered_to_the_target() {
        let mut c = CentringLoop {
            kp_v_per_m: 20.0,
            crossover_hz: 1.3,
            gain_margin_db: 4.0,
            phase_crossover_hz: 6.3,
            held: true,
        };
        let kp = c.resized_kp().expect("4 dB is short");
        assert!((kp - 20.0 * 10f64.powf(-16.0 / 20.0)).abs() < 1e-12);
        c.gain_margin_db = 32.0;
        assert_eq!(c.resized_kp(), None);
        c.held = false;
        assert_eq!(c.resized_kp(), Some(5.0));
    }
}
