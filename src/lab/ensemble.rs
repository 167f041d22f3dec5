//! Parameter ensembles: how robust is a controller to the tables it may meet? Seeded
//! Latin-hypercube samples of scene keys; `--design nominal` designs once on the nominal
//! table's identification and runs that controller on every sampled table (a robustness
//! study), `--design each` re-identifies each sample (a lab re-identifying after a
//! change). Every sample runs the same conditioned record (the scale fitted on the nominal
//! table) with the same sensor-noise seed, so only the table differs; results do not
//! depend on the thread count.

use super::cache::prepare_for;
use super::config::RunConfig;
use super::design_inputs::DesignInputs;
use super::envelope::fit_reference;
use super::sweep::{SweepObserver, SweepRow, run_file_name, run_job};
use super::{LabError, LabResult};
use crate::records::load_record;
use crate::scene::{SceneParams, SceneSource, apply_set, validate};
use crate::signal::{NoiseRng, derive_seed};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// One varied scene key and its range.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Vary {
    pub key: String,
    pub lo: f64,
    pub hi: f64,
    /// The nominal table's value.
    pub nominal: f64,
}

/// Parse `KEY=±P%` (relative to the nominal value) or `KEY=LO:HI` against `nominal`.
///
/// ```
/// use shakebench::lab::parse_vary;
/// let (p, _) = shakebench::scene::load_scene("jhu", "bare", &[])?;
/// let v = parse_vary("bulk_modulus_pa=±30%", &p)?;
/// assert!((v.lo / v.nominal - 0.7).abs() < 1e-12 && (v.hi / v.nominal - 1.3).abs() < 1e-12);
/// assert!(parse_vary("no_such_key=1:2", &p).is_err());
/// # Ok::<(), shakebench::lab::LabError>(())
/// ```
pub fn parse_vary(s: &str, nominal: &SceneParams) -> LabResult<Vary> {
    let bad = |why: String| LabError::InvalidInput(format!("--vary {s}: {why}"));
    let (key, range) = s
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=±P% or KEY=LO:HI".into()))?;
    let key = key.trim();
    let json = serde_json::to_value(nominal)?;
    let value = json
        .get(key)
        .ok_or_else(|| {
            bad(format!(
                "unknown scene key (known: {})",
                SceneParams::keys().join(", ")
            ))
        })?
        .as_f64()
        .ok_or_else(|| bad("not a numeric scalar key (lists and names cannot be varied)".into()))?;
    let range = range.trim();
    let (lo, hi) = if let Some(p) = range
        .strip_prefix('±')
        .or_else(|| range.strip_prefix("+-"))
        .and_then(|r| r.strip_suffix('%'))
    {
        let p: f64 = p
            .trim()
            .parse()
            .map_err(|_| bad("expected a percentage, e.g. ±30%".into()))?;
        if !(p.is_finite() && p > 0.0 && p < 100.0) {
            return Err(bad("the percentage must be in (0, 100)".into()));
        }
        let (a, b) = (value * (1.0 - p / 100.0), value * (1.0 + p / 100.0));
        (a.min(b), a.max(b))
    } else if let Some((a, b)) = range.split_once(':') {
        let a: f64 = a
            .trim()
            .parse()
            .map_err(|_| bad("LO is not a number".into()))?;
        let b: f64 = b
            .trim()
            .parse()
            .map_err(|_| bad("HI is not a number".into()))?;
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(bad("expected finite LO < HI".into()));
        }
        (a, b)
    } else {
        return Err(bad("expected KEY=±P% or KEY=LO:HI".into()));
    };
    if !(lo.is_finite() && hi.is_finite()) || lo == hi {
        return Err(bad(format!(
            "the range {lo}…{hi} is empty (nominal value {value})"
        )));
    }
    Ok(Vary {
        key: key.to_string(),
        lo,
        hi,
        nominal: value,
    })
}

/// `n` Latin-hypercube samples in [0, 1)^d from `seed`: each dimension's n strata are
/// each hit once, in a seeded random order, at a seeded point within the stratum.
pub fn latin_hypercube(d: usize, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut out = vec![vec![0.0; d]; n];
    for j in 0..d {
        let mut rng = NoiseRng::new(derive_seed(seed, &format!("lhs-{j}")));
        let mut perm: Vec<usize> = (0..n).collect();
        // Fisher–Yates.
        for i in (1..n).rev() {
            let k = (rng.uniform() * (i + 1) as f64) as usize;
            perm.swap(i, k.min(i));
        }
        for (i, row) in out.iter_mut().enumerate() {
            row[j] = (perm[i] as f64 + rng.uniform()) / n as f64;
        }
    }
    out
}

/// How the controllers of an ensemble are designed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DesignMode {
    /// Once, on the nominal table's identification.
    Nominal,
    /// From each sampled table's own identification.
    Each,
}

/// Ensemble settings.
#[derive(Clone, Debug)]
pub struct EnsembleOptions {
    pub vary: Vec<Vary>,
    pub samples: usize,
    pub seed: u64,
    pub design: DesignMode,
    /// Worker threads (0: one per core).
    pub threads: usize,
}

/// One sample: its parameter values and its run.
#[derive(Clone, Debug, Serialize)]
pub struct EnsembleRow {
    pub sample: usize,
    pub values: Vec<f64>,
    #[serde(flatten)]
    pub run: SweepRow,
}

/// Mean, sample standard deviation and 5/50/95 % percentiles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    pub mean: f64,
    pub sd: f64,
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    pub n: usize,
}

/// Linear-interpolation percentile (the `numpy` default) of sorted values.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + f * (sorted[j] - sorted[i])
}

impl Stats {
    /// The statistics of the finite values of `v`.
    pub fn of(v: &[f64]) -> Self {
        let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        if n == 0 {
            return Self {
                mean: f64::NAN,
                sd: f64::NAN,
                p5: f64::NAN,
                p50: f64::NAN,
                p95: f64::NAN,
                n,
            };
        }
        let mean = s.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (s.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Self {
            mean,
            sd,
            p5: percentile(&s, 0.05),
            p50: percentile(&s, 0.5),
            p95: percentile(&s, 0.95),
            n,
        }
    }
}

/// The ensemble's statistics (over the samples that ran to completion).
#[derive(Clone, Debug, Serialize)]
pub struct EnsembleSummary {
    pub samples: usize,
    pub completed: usize,
    pub trips: usize,
    pub not_run: usize,
    pub j1_delay_ms: Stats,
    pub j2_nrmse_pct: Stats,
    /// J2 of the noise-free reading (the table's share of J2), %.
    pub j2_nrmse_true_pct: Stats,
    pub j3_peak_error_pct: Stats,
    pub peak_stroke_m: Stats,
    pub peak_force_n: Stats,
}

/// Summarise rows.
pub fn summarise(rows: &[EnsembleRow]) -> EnsembleSummary {
    let done: Vec<&SweepRow> = rows
        .iter()
        .map(|r| &r.run)
        .filter(|r| r.status == "completed")
        .collect();
    let col = |f: fn(&SweepRow) -> f64| Stats::of(&done.iter().map(|r| f(r)).collect::<Vec<_>>());
    EnsembleSummary {
        samples: rows.len(),
        completed: done.len(),
        trips: rows.iter().filter(|r| r.run.status == "tripped").count(),
        not_run: rows.iter().filter(|r| !r.run.error.is_empty()).count(),
        j1_delay_ms: col(|r| r.j1_delay_ms),
        j2_nrmse_pct: col(|r| r.j2_nrmse_pct),
        j2_nrmse_true_pct: col(|r| r.j2_nrmse_true_pct),
        j3_peak_error_pct: col(|r| r.j3_peak_error_pct),
        peak_stroke_m: col(|r| r.peak_stroke_m),
        peak_force_n: col(|r| r.peak_force_n),
    }
}

/// The scene of sample `values` (each key set to its value, then validated).
pub fn sample_scene(
    nominal: &SceneParams,
    source: &SceneSource,
    vary: &[Vary],
    values: &[f64],
) -> LabResult<SceneParams> {
    let mut p = nominal.clone();
    for (v, x) in vary.iter().zip(values) {
        apply_set(&mut p, &v.key, &format!("{x}"))?;
    }
    validate(&p, source)?;
    Ok(p)
}

/// The sample configurations of an ensemble around `base` (its scene is the nominal
/// table): the scale is fitted once on the nominal table and given to every sample.
pub fn ensemble_configs(
    base: &RunConfig,
    o: &EnsembleOptions,
    dir: &Path,
) -> LabResult<(Vec<RunConfig>, Vec<Vec<f64>>)> {
    if !(1..=100_000).contains(&o.samples) {
        return Err(LabError::InvalidInput(format!(
            "--samples {}: must be from 1 to 100000",
            o.samples
        )));
    }
    if o.vary.is_empty() {
        return Err(LabError::InvalidInput(
            "give at least one --vary KEY=±P% or KEY=LO:HI".into(),
        ));
    }
    let rec = load_record(&base.record)?;
    let (nominal_ref, _) = fit_reference(&rec, &base.scene, &base.condition, base.fit_scale)?;
    let unit = latin_hypercube(o.vary.len(), o.samples, o.seed);
    let mut cfgs = Vec::with_capacity(o.samples);
    let mut values = Vec::with_capacity(o.samples);
    for (i, u) in unit.iter().enumerate() {
        let x: Vec<f64> = o
            .vary
            .iter()
            .zip(u)
            .map(|(v, t)| v.lo + t * (v.hi - v.lo))
            .collect();
        // A sample the scene refuses stops the ensemble before any run, naming the sample
        // and its values, not only the key a validation rule happened to name.
        let scene = sample_scene(&base.scene, &base.source, &o.vary, &x).map_err(|e| {
            let at: Vec<String> = o
                .vary
                .iter()
                .zip(&x)
                .map(|(v, x)| format!("{} = {}", v.key, crate::signal::num_sig(*x, 4)))
                .collect();
            LabError::InvalidInput(format!(
                "--vary: sample {} of {} ({}) is a table the scene refuses, so nothing was run; narrow the range: {e}",
                i + 1,
                o.samples,
                at.join(", ")
            ))
        })?;
        let mut cfg = RunConfig {
            scene,
            fit_scale: false,
            out: dir.join(format!("sample-{:05}.h5", i + 1)),
            ..base.clone()
        };
        cfg.condition.scale = nominal_ref.scale;
        cfgs.push(cfg);
        values.push(x);
    }
    Ok((cfgs, values))
}

/// The nominal table's design inputs (`--design nominal` with a controller that needs
/// one), else `None`: each sample then identifies its own table.
pub fn nominal_design(base: &RunConfig, o: &EnsembleOptions) -> LabResult<Option<DesignInputs>> {
    if o.design != DesignMode::Nominal || !base.controller.needs_identification() {
        return Ok(None);
    }
    prepare_for(base).map(Some)
}

/// Run an ensemble: sample run files under `dir`, rows in sample order.
pub fn ensemble(
    base: &RunConfig,
    o: &EnsembleOptions,
    dir: &Path,
    observer: &dyn SweepObserver,
) -> LabResult<(Vec<EnsembleRow>, usize)> {
    std::fs::create_dir_all(dir).map_err(|source| LabError::File {
        context: format!("creating {}", dir.display()),
        source,
    })?;
    let (cfgs, values) = ensemble_configs(base, o, dir)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.threads)
        .build()
        .map_err(|e| LabError::InvalidInput(format!("--threads {}: {e}", o.threads)))?;
    let used = pool.current_num_threads();
    let nominal = nominal_design(base, o)?;
    if nominal.is_some() {
        observer.identified();
    }
    let rows = pool.install(|| {
        cfgs.par_iter()
            .zip(values.par_iter())
            .enumerate()
            .map(|(i, (cfg, x))| {
                let run = run_job(cfg, nominal.clone());
                observer.run_done(&run);
                EnsembleRow {
                    sample: i + 1,
                    values: x.clone(),
                    run,
                }
            })
            .collect()
    });
    Ok((rows, used))
}

/// `summary.csv` of an ensemble: sample, the varied values, metrics, status (no wall
/// times: a collected cluster run writes the same file, bit for bit).
pub fn ensemble_csv(vary: &[Vary], rows: &[EnsembleRow]) -> String {
    let mut s = String::from("sample,");
    for v in vary {
        s.push_str(&v.key);
        s.push(',');
    }
    s.push_str(
        "status,scale,j1_delay_ms,j2_nrmse_pct,j2_nrmse_true_pct,j3_peak_error_pct,peak_stroke_m,peak_force_n,file,error\n",
    );
    for r in rows {
        s.push_str(&format!("{},", r.sample));
        for x in &r.values {
            s.push_str(&format!("{x:e},"));
        }
        let m = &r.run;
        s.push_str(&format!(
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},\"{}\"\n",
            m.status,
            m.scale,
            m.j1_delay_ms,
            m.j2_nrmse_pct,
            m.j2_nrmse_true_pct,
            m.j3_peak_error_pct,
            m.peak_stroke_m,
            m.peak_force_n,
            run_file_name(&m.file),
            m.error.lines().last().unwrap_or("").replace('"', "'")
        ));
    }
    s
}

/// `summary.md` of an ensemble.
pub fn ensemble_markdown(
    title: &str,
    vary: &[Vary],
    design: DesignMode,
    s: &EnsembleSummary,
) -> String {
    let mut out = format!("# {title}\n\nVaried (Latin hypercube): ");
    out.push_str(
        &vary
            .iter()
            .map(|v| {
                format!(
                    "{} {:.4e} … {:.4e} (nominal {:.4e})",
                    v.key, v.lo, v.hi, v.nominal
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
    );
    out.push_str(&format!(
        ". Design: {}. {} samples: {} completed, {} tripped, {} not run.\n\n",
        match design {
            DesignMode::Nominal => "once, on the nominal table",
            DesignMode::Each => "re-identified on each sample",
        },
        s.samples,
        s.completed,
        s.trips,
        s.not_run
    ));
    out.push_str("| metric | mean | sd | 5 % | 50 % | 95 % |\n|---|---|---|---|---|---|\n");
    for (name, st) in [
        ("J1 delay, ms", s.j1_delay_ms),
        ("J2 NRMSE, %", s.j2_nrmse_pct),
        ("J2 noise-free, %", s.j2_nrmse_true_pct),
        ("J3 peak error, %", s.j3_peak_error_pct),
        ("peak stroke, mm", scaled(s.peak_stroke_m, 1e3)),
        ("peak force, kN", scaled(s.peak_force_n, 1e-3)),
    ] {
        out.push_str(&format!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
            st.mean, st.sd, st.p5, st.p50, st.p95
        ));
    }
    out
}

fn scaled(s: Stats, k: f64) -> Stats {
    Stats {
        mean: s.mean * k,
        sd: s.sd * k,
        p5: s.p5 * k,
        p50: s.p50 * k,
        p95: s.p95 * k,
        n: s.n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Why: a Latin hypercube must put exactly one sample in each of the n strata of every
    /// dimension (what makes it better than plain random sampling), and be seeded.
    #[test]
    fn latin_hypercube_hits_every_stratum_once() {
        let n = 50;
        let s = latin_hypercube(3, n, 7);
        for j in 0..3 {
            let mut hit = vec![0; n];
            for row in &s {
                assert!((0.0..1.0).contains(&row[j]));
                hit[(row[j] * n as f64) as usize] += 1;
            }
            assert!(hit.iter().all(|h| *h == 1), "dimension {j}: {hit:?}");
        }
        assert_eq!(s, latin_hypercube(3, n, 7));
        assert_ne!(s, latin_hypercube(3, n, 8));
    }

    /// Why: the percentiles must be numpy's (linear interpolation) so the summary agrees
    /// with what a user computes from summary.csv.
    #[test]
    fn stats_match_numpy_percentiles() {
        let v: Vec<f64> = (1..=11).map(f64::from).collect();
        let s = Stats::of(&v);
        assert_eq!(s.p50, 6.0);
        assert!((s.p5 - 1.5).abs() < 1e-12);
        assert!((s.p95 - 10.5).abs() < 1e-12);
        assert!((s.mean - 6.0).abs() < 1e-12);
        assert!((s.sd - (11.0f64).sqrt()).abs() < 1e-12);
    }
}
