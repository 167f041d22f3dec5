//! The drive correction's spectra (`bench iterate`): 1/T of the white-noise test on a
//! record's FFT bins, the accelerometer's noise floor the corrections must not chase, the
//! closed-loop FRF the runs themselves measure, and the corrected drive.

use super::execute::RunOutcome;
use super::tf::ClosedLoopTf;
use crate::records::{Reference, baseline_correct};
use crate::signal::{irfft, next_fast_len, rfft};
use num_complex::Complex64;

/// 1/T interpolated on the FFT bins of a record (zero where it gets no correction: outside
/// T's band and where its coherence is low).
pub fn inverse_on_bins(tf: &ClosedLoopTf, min_coh: f64, bins: usize, df: f64) -> Vec<Complex64> {
    let f = &tf.frequency_hz;
    let mut out = vec![Complex64::new(0.0, 0.0); bins];
    if f.len() < 2 {
        return out;
    }
    let mut j = 0;
    for (k, o) in out.iter_mut().enumerate() {
        let fk = k as f64 * df;
        if fk < f[0] || fk > f[f.len() - 1] {
            continue;
        }
        while j + 2 < f.len() && f[j + 1] < fk {
            j += 1;
        }
        if tf.coherence_acceleration[j] < min_coh || tf.coherence_acceleration[j + 1] < min_coh {
            continue;
        }
        let w = ((fk - f[j]) / (f[j + 1] - f[j])).clamp(0.0, 1.0);
        let t = tf.acceleration[j] * (1.0 - w) + tf.acceleration[j + 1] * w;
        if t.norm() > 1e-6 {
            *o = t.inv();
        }
    }
    out
}

/// The accelerometer's noise density at rest on the correction's bins, |Q(f)|²/L smoothed
/// over 2 Hz, from the quiet start of a run (the table held before the record begins, its
/// first 80 % of the leading padding): what the corrections must not chase.
pub fn noise_floor(run: &RunOutcome, fs: f64, pre_pad_s: f64, nfft: usize) -> Option<Vec<f64>> {
    let l = ((0.8 * pre_pad_s * fs) as usize).min(run.data.len());
    if l < (fs * 0.5) as usize {
        return None;
    }
    let q = &run.data.table_acceleration[..l];
    let m = q.iter().sum::<f64>() / l as f64;
    let lq = next_fast_len(l);
    let mut buf: Vec<f64> = q.iter().map(|x| x - m).collect();
    buf.resize(lq, 0.0);
    let p: Vec<f64> = rfft(&buf).iter().map(|z| z.norm_sqr() / l as f64).collect();
    let smooth = smoothed(&p, ((2.0 * lq as f64 / fs) as usize).max(1));
    let dfq = fs / lq as f64;
    let bins = nfft / 2 + 1;
    Some(
        (0..bins)
            .map(|k| {
                let f = k as f64 * fs / nfft as f64;
                smooth[((f / dfq).round() as usize).min(smooth.len() - 1)]
            })
            .collect(),
    )
}

/// Centred moving average over `w` bins.
pub fn smoothed(p: &[f64], w: usize) -> Vec<f64> {
    let mut c = vec![0.0; p.len() + 1];
    for (i, x) in p.iter().enumerate() {
        c[i + 1] = c[i] + x;
    }
    (0..p.len())
        .map(|k| {
            let lo = k.saturating_sub(w / 2);
            let hi = (k + w / 2 + 1).min(p.len());
            (c[hi] - c[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// The drive corrected by `gain · E/T`, with exact integrals of the correction. The error
/// is tapered to zero over the first and last second (within the padding), and the
/// correction's velocity and displacement are brought to rest at both ends by the same
/// cubic baseline the conditioning uses, so the drive starts and ends at rest at mid stroke.
pub fn corrected(
    drive: &Reference,
    error: &[f64],
    inv_t: &[Complex64],
    gain: f64,
    nfft: usize,
    noise: Option<&[f64]>,
) -> Reference {
    let n = drive.len();
    let mut e = error.to_vec();
    let taper = ((drive.fs_hz * drive.pre_pad_s.min(1.0)) as usize)
        .min(n / 4)
        .max(1);
    for i in 0..taper {
        let w = 0.5 - 0.5 * (std::f64::consts::PI * i as f64 / taper as f64).cos();
        e[i] *= w;
        e[n - 1 - i] *= w;
    }
    e.resize(nfft, 0.0);
    let spec = rfft(&e);
    let df = drive.fs_hz / nfft as f64;
    // Wiener weight per bin, 1 − N/|E|² (|E|² smoothed over 0.5 Hz): bins where the error
    // is the accelerometer's noise are left alone, so the drive does not learn noise.
    let weight: Vec<f64> = match noise {
        Some(nf) => {
            let pe: Vec<f64> = spec.iter().map(|z| z.norm_sqr() / n as f64).collect();
            let pe = smoothed(&pe, ((0.5 / df) as usize).max(1));
            pe.iter()
                .zip(nf)
                .map(|(e, q)| {
                    if *e > 0.0 {
                        (1.0 - q / e).max(0.0)
                    } else {
                        0.0
                    }
                })
                .collect()
        }
        None => vec![1.0; spec.len()],
    };
    let mut da = vec![Complex64::new(0.0, 0.0); spec.len()];
    let mut dv = da.clone();
    let mut dx = da.clone();
    for k in 1..spec.len() {
        let c = gain * weight[k] * spec[k] * inv_t[k];
        if c.norm() == 0.0 {
            continue;
        }
        let jw = Complex64::new(0.0, std::f64::consts::TAU * k as f64 * df);
        da[k] = c;
        dv[k] = c / jw;
        dx[k] = c / (jw * jw);
    }
    let crop = |d: &[Complex64]| irfft(d, nfft)[..n].to_vec();
    let (mut ca, mut cv, mut cx) = (crop(&da), crop(&dv), crop(&dx));
    baseline_correct(&mut ca, &mut cv, &mut cx, 1.0 / drive.fs_hz);
    let add = |base: &[f64], c: &[f64]| base.iter().zip(c).map(|(b, c)| b + c).collect();
    Reference {
        acceleration: add(&drive.acceleration, &ca),
        velocity: add(&drive.velocity, &cv),
        displacement: add(&drive.displacement, &cx),
        ..drive.clone()
    }
}

/// Coherence of ΔA with ΔD (over ±½ [`RUNS_T_SMOOTHING_HZ`]) above which the runs' own T
/// replaces the test's on a bin: with ≈ 50 independent bins averaged, γ² = 0.5 leaves its
/// magnitude ≈ 10 % uncertain.
pub const RUNS_T_MIN_COHERENCE: f64 = 0.5;

/// Width of the band the runs' cross-spectra are averaged over, Hz.
pub const RUNS_T_SMOOTHING_HZ: f64 = 1.0;

/// How much smaller a bin's correction may come out with the runs' T than with the test's
/// before the runs' is distrusted (measured: the 3story's 27–35 Hz answer 1.0–1.7× what the
/// test says).
const RUNS_T_MAX_SHRINK: f64 = 4.0;

/// How much larger: where the table answers a correction less than the test says, the
/// cause is mostly the valve's flow under load, and a larger correction runs into the
/// envelope (measured on a 4 t table with two 2 t stories, Kobe 20 s: with no bound the
/// second iteration's drive needs 102 % of the valve's flow at load even at a quarter of
/// the gain and the iteration ends at 15.2 %; bound at 1.5×, it runs at that gain,
/// 15.2 → 13.5 %, against 13.8 % with the test's T alone).
const RUNS_T_MAX_GROWTH: f64 = 1.5;

/// The closed-loop FRF the runs themselves measure: the cross-spectra of every run's change
/// from the last accepted run, ΔD = D − D_best (drive acceleration) and ΔA = A − A_best
/// (measured table acceleration), summed over the runs (a secant estimate of T along the
/// record's own trajectory). Along that trajectory T is not the white-noise test's: at
/// 27–35 Hz the small corrections meet a table whose guides stick at each reversal, while
/// the test (1 m/s² of broadband motion, the table never at rest) measures a plant 1.5×
/// and ≈ 50° away from it there, so those lines' corrections turned instead of shrinking
/// (Loma Prieta SLC360 3story, noise-free sensors: the 20–35 Hz band 3.8 → 1.9 → 1.7 →
/// 1.6 → 1.6 %; with the runs' T 3.8 → 1.9 → 1.2 → 0.7 → 0.4 %).
pub struct RunsFrf {
    s_ad: Vec<Complex64>,
    s_dd: Vec<f64>,
    s_aa: Vec<f64>,
    runs: usize,
}

impl RunsFrf {
    pub fn new(bins: usize) -> Self {
        Self {
            s_ad: vec![Complex64::new(0.0, 0.0); bins],
            s_dd: vec![0.0; bins],
            s_aa: vec![0.0; bins],
            runs: 0,
        }
    }

    /// Add one run's change: its drive acceleration `d` and measured table acceleration
    /// `a` against the last accepted run's `d0`, `a0` (each zero-padded to `nfft`).
    pub fn add(&mut self, d: &[f64], a: &[f64], d0: &[f64], a0: &[f64], nfft: usize) {
        let diff = |x: &[f64], y: &[f64]| -> Vec<f64> {
            let mut v: Vec<f64> = x.iter().zip(y).map(|(x, y)| x - y).collect();
            v.resize(nfft, 0.0);
            v
        };
        let (fd, fa) = (rfft(&diff(d, d0)), rfft(&diff(a, a0)));
        for (k, (zd, za)) in fd.iter().zip(&fa).enumerate().take(self.s_dd.len()) {
            self.s_ad[k] += za * zd.conj();
            self.s_dd[k] += zd.norm_sqr();
            self.s_aa[k] += za.norm_sqr();
        }
        self.runs += 1;
    }

    /// `base` (the test's 1/T, zero where no correction is made) with the runs' 1/T on the
    /// bins where their changes are coherent and its correction stands within
    /// [`RUNS_T_MAX_SHRINK`] and [`RUNS_T_MAX_GROWTH`] of the test's, the cross-spectra averaged over `w` bins; and how many bins took it.
    pub fn inverse(&self, base: &[Complex64], w: usize) -> (Vec<Complex64>, usize) {
        if self.runs == 0 {
            return (base.to_vec(), 0);
        }
        let re = smoothed(&self.s_ad.iter().map(|z| z.re).collect::<Vec<_>>(), w);
        let im = smoothed(&self.s_ad.iter().map(|z| z.im).collect::<Vec<_>>(), w);
        let (dd, aa) = (smoothed(&self.s_dd, w), smoothed(&self.s_aa, w));
        let mut taken = 0;
        let inv = base
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let ad = Complex64::new(re[k], im[k]);
                if b.norm() == 0.0 || ad.norm() == 0.0 {
                    return *b;
                }
                let coh = ad.norm_sqr() / (dd[k] * aa[k]);
                // T = S_ad / S_dd, so 1/T = S_dd / S_ad.
                let runs = dd[k] / ad;
                let ratio = runs.norm() / b.norm();
                if coh >= RUNS_T_MIN_COHERENCE
                    && (1.0 / RUNS_T_MAX_SHRINK..=RUNS_T_MAX_GROWTH).contains(&ratio)
                {
                    taken += 1;
                    runs
                } else {
                    *b
                }
            })
            .collect();
        (inv, taken)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run's drive change and the table's answer through T(f) = g·e^{−jωτ}, noise `q`.
    fn pair(n: usize, g: f64, delay: usize, q: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut s = seed;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let d: Vec<f64> = (0..n).map(|_| rnd()).collect();
        let a = (0..n)
            .map(|i| g * if i >= delay { d[i - delay] } else { 0.0 } + q * rnd())
            .collect();
        (d, a)
    }

    /// Why: the corrections must invert the plant the runs meet where the runs measure it
    /// (coherent changes), and keep the test's T where they do not (noise, or no change).
    #[test]
    fn the_runs_frf_replaces_the_tests_where_the_changes_are_coherent() {
        let (n, nfft) = (4096, 8192);
        let bins = nfft / 2 + 1;
        let zero = vec![0.0; n];
        // The test's T is 1 everywhere; the runs' is 1.5 with a 3-sample delay.
        let base = vec![Complex64::new(1.0, 0.0); bins];
        let mut runs = RunsFrf::new(bins);
        assert_eq!(runs.inverse(&base, 16).1, 0, "no run, no change");
        let (d, a) = pair(n, 1.5, 3, 0.0, 1);
        runs.add(&d, &a, &zero, &zero, nfft);
        let (inv, taken) = runs.inverse(&base, 16);
        assert!(taken > bins * 9 / 10, "{taken} of {bins}");
        for k in (100..bins - 100).step_by(97) {
            let w = std::f64::consts::TAU * k as f64 / nfft as f64;
            let want = Complex64::from_polar(1.0 / 1.5, 3.0 * w);
            assert!(
                (inv[k] - want).norm() < 0.05 * want.norm(),
                "bin {k}: {} vs {want}",
                inv[k]
            );
        }
        // Changes buried in noise (ΔA incoherent with ΔD) leave the test's T.
        let mut noisy = RunsFrf::new(bins);
        let (d, a) = pair(n, 0.01, 0, 1.0, 2);
        noisy.add(&d, &a, &zero, &zero, nfft);
        let (inv, taken) = noisy.inverse(&base, 16);
        assert!(taken < bins / 50, "{taken} of {bins}");
        assert_eq!(inv[bins / 2], base[bins / 2]);
        // A runs' T whose correction is more than 4× smaller or 1.5× larger than the
        // test's is distrusted; bins without correction stay without.
        for g in [5.0, 0.5] {
            let mut far = RunsFrf::new(bins);
            let (d, a) = pair(n, g, 0, 0.0, 3);
            far.add(&d, &a, &zero, &zero, nfft);
            let mut holes = base.clone();
            holes[7] = Complex64::new(0.0, 0.0);
            let (inv, taken) = far.inverse(&holes, 16);
            assert_eq!(taken, 0, "T × {g}");
            assert_eq!(inv[7], Complex64::new(0.0, 0.0));
        }
    }
}
