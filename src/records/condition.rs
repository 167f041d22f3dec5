//! Conditioning a record into a table reference, as a lab does before a test:
//! window → remove mean → cosine taper → zero padding → band-limited (Fourier)
//! resampling to the control rate with a zero-phase Butterworth high-pass (the magnitude
//! of a forward-backward `filtfilt` of the given order) → scale; velocity and
//! displacement by exact frequency-domain integration of the same spectrum, so
//! a = v̇ = d̈ hold to rounding and the displacement has no drift.

use super::{Record, RecordError};
use crate::signal::{
    butterworth_highpass_gain, butterworth_lowpass_gain, cosine_taper, irfft, next_fast_len, rfft,
};
use num_complex::Complex64;

/// Conditioning parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct ConditionParams {
    /// High-pass corner, Hz (0 disables).
    pub highpass_hz: f64,
    /// Butterworth order of each pass; zero-phase means |H|² (two passes).
    pub highpass_order: u32,
    /// Optional low-pass corner, Hz (zero-phase, same order).
    pub lowpass_hz: Option<f64>,
    /// Cosine taper length at each end of the window, s.
    pub taper_s: f64,
    /// Zero padding before and after, s.
    pub pad_s: f64,
    /// Amplitude scale.
    pub scale: f64,
    /// Window start in the record, s.
    pub start_s: f64,
    /// Window length, s (None: to the end).
    pub duration_s: Option<f64>,
}

impl Default for ConditionParams {
    fn default() -> Self {
        Self {
            highpass_hz: 0.1,
            highpass_order: 4,
            lowpass_hz: None,
            taper_s: 1.0,
            pad_s: 5.0,
            scale: 1.0,
            start_s: 0.0,
            duration_s: None,
        }
    }
}

/// A conditioned reference at the control rate.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    pub name: String,
    pub source: String,
    pub description: String,
    pub fs_hz: f64,
    pub scale: f64,
    /// Reference table acceleration, m/s².
    pub acceleration: Vec<f64>,
    /// Its exact integral, m/s.
    pub velocity: Vec<f64>,
    /// Its exact double integral (reference table displacement), m.
    pub displacement: Vec<f64>,
    /// Leading zero padding, s.
    pub pre_pad_s: f64,
}

impl Reference {
    pub fn len(&self) -> usize {
        self.acceleration.len()
    }

    pub fn is_empty(&self) -> bool {
        self.acceleration.is_empty()
    }

    pub fn duration_s(&self) -> f64 {
        self.len() as f64 / self.fs_hz
    }
}

/// Best rational approximation p/q of `x` with q ≤ `qmax` (continued fractions).
fn rational(x: f64, qmax: u64) -> (u64, u64) {
    let (mut h0, mut h1, mut k0, mut k1) = (0u64, 1u64, 1u64, 0u64);
    let mut v = x;
    for _ in 0..64 {
        let a = v.floor() as u64;
        let h2 = a.saturating_mul(h1).saturating_add(h0);
        let k2 = a.saturating_mul(k1).saturating_add(k0);
        if k2 > qmax {
            break;
        }
        (h0, h1, k0, k1) = (h1, h2, k1, k2);
        let frac = v - a as f64;
        if frac < 1e-12 {
            break;
        }
        v = 1.0 / frac;
    }
    (h1, k1.max(1))
}

/// Longest conditioned reference (window + padding), s: 20 minutes at the control rate
/// (≈ 5 M ticks at 4096 Hz, ≈ 1 GB of run data with a 3-story specimen).
pub const MAX_REFERENCE_S: f64 = 1200.0;
/// Largest amplitude scale of a record (`--scale`, and what `--scale fit` may choose).
pub const MAX_SCALE: f64 = 1e3;
/// Range of the high-pass corner, Hz (0 disables it): below 0.01 Hz its 4/f_c tails
/// would ask for hours of padding; above 20 Hz it removes the earthquake itself.
pub const HIGHPASS_RANGE_HZ: (f64, f64) = (0.01, 20.0);

impl ConditionParams {
    /// Check every parameter's range before anything is allocated; the message names the
    /// option, its value and the limit.
    pub fn validate(&self) -> Result<(), String> {
        let (lo, hi) = HIGHPASS_RANGE_HZ;
        if !(self.highpass_hz == 0.0
            || (self.highpass_hz.is_finite() && self.highpass_hz >= lo && self.highpass_hz <= hi))
        {
            return Err(format!(
                "--highpass-hz {}: must be 0 (off) or from {lo} to {hi} Hz",
                self.highpass_hz
            ));
        }
        if !(self.scale.is_finite() && self.scale > 0.0 && self.scale <= MAX_SCALE) {
            return Err(format!(
                "--scale {}: must be a finite number > 0 and ≤ {MAX_SCALE}",
                self.scale
            ));
        }
        if !(self.pad_s.is_finite() && (0.0..=600.0).contains(&self.pad_s)) {
            return Err(format!("--pad {} s: must be from 0 to 600 s", self.pad_s));
        }
        if !(self.start_s.is_finite() && self.start_s >= 0.0) {
            return Err(format!("--start {} s: must be ≥ 0 s", self.start_s));
        }
        if let Some(d) = self.duration_s
            && !(d.is_finite() && d > 0.0 && d <= MAX_REFERENCE_S)
        {
            return Err(format!(
                "--duration {d} s: must be > 0 and ≤ {MAX_REFERENCE_S} s"
            ));
        }
        if !(self.taper_s.is_finite() && self.taper_s >= 0.0 && self.taper_s <= 60.0) {
            return Err(format!("taper {} s: must be from 0 to 60 s", self.taper_s));
        }
        if let Some(lp) = self.lowpass_hz
            && !(lp.is_finite() && lp > 0.0)
        {
            return Err(format!("low-pass {lp} Hz: must be a finite number > 0"));
        }
        Ok(())
    }
}

/// What a window asked past the record's end runs instead (`--duration` beyond it is
/// the record to its end, not an error): `None` where the window fits. Why: a user who
/// asks 60 s of a 40 s record should be told the run is 40 s, not find it in the file.
pub fn window_past_end(rec: &Record, p: &ConditionParams) -> Option<String> {
    let d = p.duration_s?;
    let record_s = rec.acceleration_m_per_s2.len() as f64 * rec.dt_s;
    let left = record_s - p.start_s;
    (p.start_s + d > record_s + 0.5 * rec.dt_s && left > 0.0).then(|| {
        format!(
            "--duration {d} s from {0} s runs past the record's end at {record_s:.2} s: the run is the record from {0} s to its end, {left:.2} s",
            p.start_s
        )
    })
}

/// What the user should know of `rec` as read and as `p` windows it: what its reader
/// assumed ([`Record::note`]) and a window past its end ([`window_past_end`]).
pub fn record_notes(rec: &Record, p: &ConditionParams) -> Vec<String> {
    rec.note
        .iter()
        .cloned()
        .chain(window_past_end(rec, p))
        .collect()
}

/// Condition `rec` into a reference sampled at `fs_out` Hz.
pub fn condition(rec: &Record, fs_out: f64, p: &ConditionParams) -> Result<Reference, RecordError> {
    Conditioner::new(rec, fs_out, p)?.at(p.scale)
}

/// A record prepared for conditioning at any scale: the window, tapered, padded and
/// transformed, with each line's gain (resampling, filters). [`Conditioner::at`] is
/// [`condition`] at that scale, bit for bit, without redoing the forward transform
/// (`--scale fit` conditions twice: once to find the scale, once at it).
pub struct Conditioner<'r> {
    rec: &'r Record,
    params: ConditionParams,
    fs_out: f64,
    fs_in: f64,
    ratio: f64,
    num: u64,
    den: u64,
    extra: usize,
    pad: usize,
    window_len: usize,
    n_out: usize,
    /// The padded window's spectrum, and each output line's gain (index ≤ kmax).
    xf: Vec<Complex64>,
    gains: Vec<f64>,
}

impl<'r> Conditioner<'r> {
    /// Check `p` (at its own scale) and prepare `rec`.
    pub fn new(rec: &'r Record, fs_out: f64, p: &ConditionParams) -> Result<Self, RecordError> {
        let err = |m: String| RecordError::Conditioning {
            file: rec.source.clone(),
            message: m,
        };
        p.validate().map_err(err)?;
        if !(fs_out.is_finite() && fs_out > 0.0) {
            return Err(err(format!("control rate {fs_out} Hz must be > 0")));
        }
        let fs_in = 1.0 / rec.dt_s;
        let ratio = fs_out / fs_in;
        let (num, den) = rational(ratio, 100_000);
        if ((num as f64 / den as f64) - ratio).abs() > 1e-9 * ratio {
            return Err(err(format!(
                "cannot resample {fs_in} Hz to {fs_out} Hz exactly (rate ratio is not a simple fraction)"
            )));
        }
        let n_all = rec.acceleration_m_per_s2.len();
        let i0 = (p.start_s * fs_in).round().max(0.0) as usize;
        if i0 >= n_all {
            return Err(err(format!(
                "window start {} s is beyond the record's {} s",
                p.start_s,
                n_all as f64 / fs_in
            )));
        }
        let i1 = match p.duration_s {
            Some(d) if d > 0.0 => (i0 + (d * fs_in).round() as usize).min(n_all),
            Some(d) => return Err(err(format!("duration {d} s must be > 0"))),
            None => n_all,
        };
        let window_s = (i1 - i0) as f64 / fs_in;
        if window_s + 2.0 * p.pad_s > MAX_REFERENCE_S {
            return Err(err(format!(
                "the window ({window_s:.1} s) plus 2 × --pad {} s is {:.1} s, above the {MAX_REFERENCE_S} s a run may last (use --duration)",
                p.pad_s,
                window_s + 2.0 * p.pad_s
            )));
        }
        let mut x: Vec<f64> = rec.acceleration_m_per_s2[i0..i1].to_vec();
        if x.len() < 4 {
            return Err(err("window holds fewer than 4 samples".into()));
        }
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        x.iter_mut().for_each(|v| *v -= mean);
        if x.iter().all(|v| v.abs() < 1e-12) {
            return Err(err(
                "the window holds no motion (every sample within 1e-12 m/s² of the mean): nothing to reproduce".into(),
            ));
        }
        cosine_taper(&mut x, (p.taper_s * fs_in).round() as usize);
        let pad = (p.pad_s * fs_in).round() as usize;
        // The zero-phase high-pass has tails of several 1/f_c: filter inside at least 4/f_c of
        // zeros on each side (a whole number of resampling blocks), then crop to `pad`, so a
        // short padding does not wrap the tails around.
        let tail = if p.highpass_hz > 0.0 {
            (4.0 / p.highpass_hz * fs_in).ceil() as usize
        } else {
            0
        };
        let extra = tail.saturating_sub(pad).div_ceil(den as usize) * den as usize;
        let lead = pad + extra;
        let want = x.len() + 2 * lead;
        let m = next_fast_len(want.div_ceil(den as usize));
        let n_in = m * den as usize;
        let n_out = m * num as usize;
        let mut xin = vec![0.0; n_in];
        xin[lead..lead + x.len()].copy_from_slice(&x);
        let xf = rfft(&xin);
        let kmax = (n_in / 2).min(n_out / 2);
        let gain = n_out as f64 / n_in as f64;
        let mut gains = vec![0.0; kmax + 1];
        for (k, gk) in gains.iter_mut().enumerate() {
            let f = k as f64 * fs_out / n_out as f64;
            let mut g = gain;
            if p.highpass_hz > 0.0 {
                g *= butterworth_highpass_gain(f, p.highpass_hz, p.highpass_order).powi(2);
            }
            if let Some(lp) = p.lowpass_hz {
                g *= butterworth_lowpass_gain(f, lp, p.highpass_order).powi(2);
            }
            // Split a Nyquist bin of the shorter spectrum evenly between ±f.
            if k == kmax && (kmax * 2 == n_in || kmax * 2 == n_out) && n_in != n_out {
                g *= 0.5;
            }
            *gk = g;
        }
        Ok(Self {
            rec,
            params: p.clone(),
            fs_out,
            fs_in,
            ratio,
            num,
            den,
            extra,
            pad,
            window_len: x.len(),
            n_out,
            xf,
            gains,
        })
    }

    /// The reference at amplitude `scale` (its range checked as `--scale`'s).
    pub fn at(&self, scale: f64) -> Result<Reference, RecordError> {
        let rec = self.rec;
        let err = |m: String| RecordError::Conditioning {
            file: rec.source.clone(),
            message: m,
        };
        let p = ConditionParams {
            scale,
            ..self.params.clone()
        };
        p.validate().map_err(err)?;
        let (fs_out, n_out) = (self.fs_out, self.n_out);
        let nb_out = n_out / 2 + 1;
        let mut a = vec![Complex64::new(0.0, 0.0); nb_out];
        for (k, g) in self.gains.iter().enumerate() {
            a[k] = self.xf[k] * *g * p.scale;
        }
        let mut v = vec![Complex64::new(0.0, 0.0); nb_out];
        let mut d = vec![Complex64::new(0.0, 0.0); nb_out];
        for k in 1..nb_out {
            let w = std::f64::consts::TAU * k as f64 * fs_out / n_out as f64;
            let jw = Complex64::new(0.0, w);
            v[k] = a[k] / jw;
            d[k] = a[k] / (jw * jw);
        }
        let (extra, den, num, pad) = (self.extra, self.den, self.num, self.pad);
        let o0 = extra / den as usize * num as usize;
        let olen =
            (((self.window_len + 2 * pad) as f64 * self.ratio).round() as usize).min(n_out - o0);
        let crop = |c: &[Complex64]| irfft(c, n_out)[o0..o0 + olen].to_vec();
        // Three independent inverse transforms, side by side.
        let (mut acc, (mut vel, mut dis)) =
            rayon::join(|| crop(&a), || rayon::join(|| crop(&v), || crop(&d)));
        baseline_correct(&mut acc, &mut vel, &mut dis, 1.0 / fs_out);
        if let Some(i) = acc
            .iter()
            .chain(&vel)
            .chain(&dis)
            .position(|v| !v.is_finite())
        {
            return Err(err(format!(
                "the conditioned reference is not finite (sample {i}): the record × --scale {} overflows",
                p.scale
            )));
        }
        Ok(Reference {
            name: rec.name.clone(),
            source: rec.source.clone(),
            description: rec.description.clone(),
            fs_hz: fs_out,
            scale: p.scale,
            acceleration: acc,
            velocity: vel,
            displacement: dis,
            pre_pad_s: pad as f64 / self.fs_in,
        })
    }
}

/// Spectral integration yields the zero-mean periodic solution, which in general starts
/// with a small velocity and displacement offset. Subtract the cubic p(t) that matches
/// d and v at both ends (and p'' from a, p' from v), so the table starts and ends at rest
/// at mid stroke while a = v̇ = d̈ still holds exactly.
pub fn baseline_correct(a: &mut [f64], v: &mut [f64], d: &mut [f64], dt: f64) {
    let n = d.len();
    if n < 2 {
        return;
    }
    let t_end = (n - 1) as f64 * dt;
    let (d0, v0, d1, v1) = (d[0], v[0], d[n - 1], v[n - 1]);
    // Hermite cubic p(t) = c0 + c1 t + c2 t² + c3 t³.
    let c0 = d0;
    let c1 = v0;
    let c2 = (3.0 * (d1 - d0) / t_end - 2.0 * v0 - v1) / t_end;
    let c3 = (2.0 * (d0 - d1) / t_end + v0 + v1) / (t_end * t_end);
    for i in 0..n {
        let t = i as f64 * dt;
        d[i] -= c0 + t * (c1 + t * (c2 + t * c3));
        v[i] -= c1 + t * (2.0 * c2 + 3.0 * c3 * t);
        a[i] -= 2.0 * c2 + 6.0 * c3 * t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: a window asked past the record's end runs the record to its end; the run must
    /// say so, and say nothing where the window fits.
    #[test]
    fn a_window_past_the_records_end_is_named() {
        let rec = Record {
            name: "r".into(),
            source: "r.at2".into(),
            description: String::new(),
            dt_s: 0.01,
            acceleration_m_per_s2: vec![0.0; 4000], // 40 s
            note: None,
        };
        let at = |start_s: f64, duration_s: Option<f64>| {
            window_past_end(
                &rec,
                &ConditionParams {
                    start_s,
                    duration_s,
                    ..ConditionParams::default()
                },
            )
        };
        assert_eq!(at(0.0, None), None);
        assert_eq!(at(0.0, Some(40.0)), None);
        assert_eq!(at(10.0, Some(30.0)), None);
        let note = at(10.0, Some(60.0)).expect("a note");
        assert!(
            note.contains("40.00 s") && note.contains("30.00 s"),
            "{note}"
        );
    }

    fn sine_record(f: f64, fs: f64, secs: f64) -> Record {
        let n = (secs * fs) as usize;
        Record {
            name: "s".into(),
            source: "s".into(),
            description: String::new(),
            dt_s: 1.0 / fs,
            acceleration_m_per_s2: (0..n)
                .map(|i| (std::f64::consts::TAU * f * i as f64 / fs).sin())
                .collect(),
            note: None,
        }
    }

    /// Band-limited resampling reproduces a sine at the new rate (away from the tapers).
    #[test]
    fn resampling_preserves_an_in_band_sine() {
        let rec = sine_record(2.0, 50.0, 20.0);
        let p = ConditionParams {
            highpass_hz: 0.0,
            taper_s: 2.0,
            pad_s: 2.0,
            ..Default::default()
        };
        let r = condition(&rec, 4096.0, &p).expect("ok");
        assert_eq!(r.fs_hz, 4096.0);
        let i0 = ((2.0 + 5.0) * 4096.0) as usize; // pre-pad 2 s, then 5 s into the record
        for i in (i0..i0 + 4096).step_by(97) {
            let t = i as f64 / 4096.0 - 2.0;
            let exact = (std::f64::consts::TAU * 2.0 * t).sin();
            // Band-limited interpolation is exact to rounding; what remains is the baseline
            // correction's linear term (≈ 1e-4 of the amplitude for an un-high-passed sine).
            assert!(
                (r.acceleration[i] - exact).abs() < 3e-4,
                "{} vs {exact}",
                r.acceleration[i]
            );
        }
    }

    /// Displacement is the exact double integral: d = −a/ω² for an in-band sine.
    #[test]
    fn displacement_is_the_double_integral() {
        let rec = sine_record(1.0, 100.0, 30.0);
        let r = condition(&rec, 4096.0, &ConditionParams::default()).expect("ok");
        let i = ((5.0 + 15.0) * 4096.0) as usize;
        let w = std::f64::consts::TAU;
        let hp = butterworth_highpass_gain(1.0, 0.1, 4).powi(2);
        // Exact up to the baseline correction's cubic: within 1 % of the amplitude 1/ω².
        let err = (r.displacement[i] + r.acceleration[i] / (w * w)).abs();
        assert!(err < 0.01 * hp / (w * w), "err {err}");
        // The table starts and ends at rest at mid stroke.
        let n = r.len();
        assert!(r.displacement[0].abs() < 1e-12 && r.displacement[n - 1].abs() < 1e-12);
        assert!(r.velocity[0].abs() < 1e-12 && r.velocity[n - 1].abs() < 1e-12);
    }

    /// Scale ≤ 0 is refused with the file named.
    #[test]
    fn non_positive_scale_is_refused() {
        let rec = sine_record(1.0, 100.0, 5.0);
        let p = ConditionParams {
            scale: 0.0,
            ..Default::default()
        };
        assert!(condition(&rec, 4096.0, &p).is_err());
    }

    /// Rational rate ratios of PEER records are found exactly.
    #[test]
    fn rate_ratios_are_exact_fractions() {
        assert_eq!(rational(4096.0 / 50.0, 100_000), (2048, 25));
        assert_eq!(rational(4096.0 / 200.0, 100_000), (512, 25));
    }
}
