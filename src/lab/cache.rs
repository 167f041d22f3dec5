//! The identification cache: a table identified once is not identified again while
//! nothing that shapes the identification has changed. Entries are identification files
//! (FRFs, LVDT noise, fits with their fingerprint) named by a hash of the resolved scene,
//! the plant fidelity, the seed, the protocol, the fitting version and the bench's
//! version; a design from an entry equals the design from a fresh identification to the
//! bit (the fits are stored as held, see `ident_file`).

use super::config::RunConfig;
use super::design_inputs::{DesignInputs, prepare_from};
use super::ident_file::{FIT_VERSION, write_design_inputs};
use super::protocol::IdentifyOptions;
use super::{LabError, LabResult};
use crate::control::Compensation;
use crate::io::H5Writer;
use crate::plant::Fidelity;
use crate::scene::SceneParams;
use std::path::{Path, PathBuf};

/// The default cache folder: `$SHAKEBENCH_CACHE_DIR`, else `$XDG_CACHE_HOME/shakebench`,
/// else `$HOME/.cache/shakebench`; `None` when none is set.
pub fn default_cache_dir() -> Option<PathBuf> {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("SHAKEBENCH_CACHE_DIR")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("shakebench")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("shakebench")))
}

fn fnv(bytes: &[u8], mut h: u64) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// What a cache entry holds, versioned: 2 added the load-pressure FRF; 3: identified with
/// the flow law that weighs the cross-port leakage off mid stroke, and without the pressure
/// feedback closed (it acts on the deviation from the expected load pressure); 4: the
/// transducers keep their noise density at control rates other than 4096 Hz (an entry
/// identified at another rate before holds other noise); 5: where one realisation's fits
/// miss, identified over several (an entry from before holds the one); 6: the pressure
/// feedback's design may put a lead at the oil column (an entry from before has none); 7:
/// its gain alone holds the margin above the column too (an entry from before may not),
/// and the load pressure's noise at rest is kept (an entry from before has none); 8: a
/// pressure feedback that takes less than a fifth off the column's peak is left open (an
/// entry from before may close one); 9: the LVDT's and load pressure's noise at rest is
/// never below their ADC step's own (an entry from before under a coarse ADC may hold less);
/// 10: a plain design's drive is emphasised below 5 Hz (an entry from before is flat; the
/// options' fields are in the key too); 11: a plain identification is repeated off mid
/// stroke (an entry from before holds only the mid-stroke one); 12: the flow chain fits a
/// second-order spool where the lag misses, and identifies its law at ≤ 0.25 V; 13: above that
/// where the coherence gates fail at 0.25 V, and the fit with a spool's pole is kept where it
/// holds a mode the paper's structure misses (an entry from before may hold other fits);
/// 14: one realisation whose u → a fit holds its gain over 0.5–10 Hz more than 2 % off the
/// FRF is averaged as one whose fits miss; 15: an identification without the flow
/// linearisation that loads the valve by more than 15 % of the supply-minus-return pressure
/// rms is made again at a lower level (an entry from before holds the louder one).
const CACHE_FORMAT: u64 = 15;

/// The cache key of an identification: FNV-1a of everything that shapes it.
pub fn cache_key(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    compensation: Compensation,
) -> LabResult<u64> {
    let mut h = 0xcbf2_9ce4_8422_2325;
    h = fnv(serde_json::to_string(p)?.as_bytes(), h);
    h = fnv(fidelity.name().as_bytes(), h);
    h = fnv(
        format!("{:?}", IdentifyOptions::for_run(seed, compensation)).as_bytes(),
        h,
    );
    if !compensation.is_none() {
        h = fnv(compensation.name().as_bytes(), h);
    }
    h = fnv(&FIT_VERSION.to_le_bytes(), h);
    h = fnv(&CACHE_FORMAT.to_le_bytes(), h);
    h = fnv(crate::VERSION.as_bytes(), h);
    Ok(h)
}

/// Where the entry for this identification lives in `dir`.
pub fn cache_entry(
    dir: &Path,
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    compensation: Compensation,
) -> LabResult<PathBuf> {
    Ok(dir.join(format!(
        "ident-{:016x}.h5",
        cache_key(p, fidelity, seed, compensation)?
    )))
}

/// [`prepare`](super::prepare) through the cache in `dir`: an entry is read when there is
/// one (its `source` says so), else the twin is identified and the entry written (through
/// a temporary file and a rename, so concurrent runs never see half an entry). A cache
/// that cannot be written is not an error: the run goes on with its identification.
pub fn prepare_cached(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    dir: &Path,
    compensation: Compensation,
) -> LabResult<DesignInputs> {
    let entry = cache_entry(dir, p, fidelity, seed, compensation)?;
    if entry.is_file()
        && let Ok(mut d) = prepare_from(p, fidelity, seed, Some(&entry), compensation)
    {
        d.source = format!("the identification cache ({})", entry.display());
        return Ok(d);
    }
    let d = prepare_from(p, fidelity, seed, None, compensation)?;
    if std::fs::create_dir_all(dir).is_ok()
        && let Ok(w) = H5Writer::create(&entry)
        && write_design_inputs(&w, &d).is_ok()
    {
        let _ = w.commit();
    }
    Ok(d)
}

/// As [`prepare`](super::prepare), with the identification cache in `cache` (when given
/// and no file is named): see [`prepare_cached`].
pub fn prepare_with_cache(
    p: &SceneParams,
    fidelity: Fidelity,
    seed: u64,
    ident: Option<&Path>,
    cache: Option<&Path>,
    compensation: Compensation,
) -> LabResult<DesignInputs> {
    match (ident, cache) {
        (None, Some(dir)) => prepare_cached(p, fidelity, seed, dir, compensation),
        _ => prepare_from(p, fidelity, seed, ident, compensation),
    }
}

/// The identification a run asks for: its own seed, its `--ident` file or the cache, its
/// compensation.
pub fn prepare_for(cfg: &RunConfig) -> LabResult<DesignInputs> {
    prepare_with_cache(
        &cfg.scene,
        cfg.fidelity,
        cfg.seed,
        cfg.ident.as_deref(),
        cfg.ident_cache.as_deref(),
        cfg.compensation,
    )
}

/// The identification a series of runs on `cfg`'s specimen shares (seed 1, as a lab
/// identifies a specimen once before a test series; the cache, never a file).
pub fn prepare_specimen(cfg: &RunConfig) -> LabResult<DesignInputs> {
    prepare_with_cache(
        &cfg.scene,
        cfg.fidelity,
        1,
        None,
        cfg.ident_cache.as_deref(),
        cfg.compensation,
    )
}

/// Remove every entry from `dir`; returns how many were removed.
pub fn clear_cache(dir: &Path) -> LabResult<usize> {
    let read = match std::fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(source) => {
            return Err(LabError::File {
                context: format!("reading {}", dir.display()),
                source,
            });
        }
    };
    let mut n = 0;
    for e in read.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("ident-") && name.ends_with(".h5") {
            std::fs::remove_file(e.path()).map_err(|source| LabError::File {
                context: format!("removing {}", e.path().display()),
                source,
            })?;
            n += 1;
        }
    }
    Ok(n)
}
