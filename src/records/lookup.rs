//! Finding records: aliases, the search path, and reading by file type.

use super::{
    Record, RecordError, SyntheticParams, WhiteNoiseParams, parse_at2, parse_two_column,
    synthetic_motion, white_noise_motion,
};
use std::path::{Path, PathBuf};

/// A named PEER record the bench knows by alias.
#[derive(Clone, Copy, Debug)]
pub struct Alias {
    pub alias: &'static str,
    pub file: &'static str,
    pub what: &'static str,
}

/// Known aliases.
pub const ALIASES: &[Alias] = &[
    Alias {
        alias: "kobe",
        file: "RSN1106_KOBE_KJM000.AT2",
        what: "PEER NGA-West2 RSN 1106, 1995 Kobe, station KJMA (JMA Kobe), component 000",
    },
    Alias {
        alias: "kobe-090",
        file: "RSN1106_KOBE_KJM090.AT2",
        what: "PEER NGA-West2 RSN 1106, 1995 Kobe, station KJMA (JMA Kobe), component 090",
    },
    Alias {
        alias: "loma-prieta",
        file: "RSN753_LOMAP_CLS000.AT2",
        what: "PEER NGA-West2 RSN 753, 1989 Loma Prieta, station Corralitos, component 000",
    },
    Alias {
        alias: "loma-prieta-090",
        file: "RSN753_LOMAP_CLS090.AT2",
        what: "PEER NGA-West2 RSN 753, 1989 Loma Prieta, station Corralitos, component 090",
    },
];

/// What a record argument refers to.
#[derive(Clone, Debug, PartialEq)]
pub enum RecordSpec {
    /// The embedded synthetic motion with a seed.
    Synthetic(u64),
    /// The embedded broadband test (band-limited white noise) with a seed.
    WhiteNoise(u64),
    /// A file on disk.
    File { path: PathBuf, name: String },
}

impl RecordSpec {
    /// An embedded motion's name, seed and default seed; `None` for a file.
    fn embedded(&self) -> Option<(&'static str, u64, u64)> {
        match self {
            RecordSpec::Synthetic(s) => Some(("synthetic", *s, SyntheticParams::default().seed)),
            RecordSpec::WhiteNoise(s) => {
                Some(("white-noise", *s, WhiteNoiseParams::default().seed))
            }
            RecordSpec::File { .. } => None,
        }
    }

    /// The argument that resolves back to this embedded motion (`synthetic:7`, what a
    /// Slurm manifest writes); `None` for a file.
    pub fn embedded_arg(&self) -> Option<String> {
        self.embedded()
            .map(|(name, seed, _)| format!("{name}:{seed}"))
    }

    /// The name a run of it goes by: `synthetic` (default seed), `white-noise-7`, or the
    /// file's name.
    pub fn name(&self) -> String {
        match (self, self.embedded()) {
            (RecordSpec::File { name, .. }, _) => name.clone(),
            (_, Some((name, seed, default))) if seed == default => name.to_string(),
            (_, Some((name, seed, _))) => format!("{name}-{seed}"),
            (_, None) => String::new(),
        }
    }
}

/// The record search path: `--records DIR`, `$SHAKEBENCH_RECORDS`, `records/`, `../shared/records`.
pub fn search_path(records_dir: Option<&Path>) -> Vec<PathBuf> {
    let mut v = Vec::new();
    if let Some(d) = records_dir {
        v.push(d.to_path_buf());
    }
    if let Some(env) = std::env::var_os("SHAKEBENCH_RECORDS") {
        v.push(PathBuf::from(env));
    }
    v.push(PathBuf::from("records"));
    v.push(PathBuf::from("../shared/records"));
    v
}

/// Resolve a record argument (`synthetic[:SEED]`, `white-noise[:SEED]`, an alias, a file
/// name on the search path, or a path).
pub fn resolve_record(arg: &str, records_dir: Option<&Path>) -> Result<RecordSpec, RecordError> {
    given_folder_exists(records_dir)?;
    let seeded = |name: &str, default: u64| -> Option<Result<u64, RecordError>> {
        if arg == name {
            return Some(Ok(default));
        }
        let s = arg.strip_prefix(name)?.strip_prefix(':')?;
        Some(s.parse().map_err(|_| {
            RecordError::NotFound(format!("`{arg}`: {name} seed must be a whole number"))
        }))
    };
    if let Some(seed) = seeded("synthetic", SyntheticParams::default().seed) {
        return seed.map(RecordSpec::Synthetic);
    }
    if let Some(seed) = seeded("white-noise", WhiteNoiseParams::default().seed) {
        return seed.map(RecordSpec::WhiteNoise);
    }
    let alias = ALIASES.iter().find(|a| a.alias.eq_ignore_ascii_case(arg));
    let file_name = alias.map_or(arg, |a| a.file);
    let direct = Path::new(arg);
    if alias.is_none() && direct.is_file() {
        return Ok(RecordSpec::File {
            path: direct.to_path_buf(),
            name: direct
                .file_stem()
                .map_or(arg.to_string(), |s| s.to_string_lossy().into_owned()),
        });
    }
    let dirs = search_path(records_dir);
    for d in &dirs {
        let found = match find_in(d, file_name) {
            Found::One(p) => Some(p),
            Found::None => None,
            Found::Several(names) => {
                return Err(RecordError::NotFound(format!(
                    "record `{arg}` is ambiguous in {}: {}. Give the whole file name.",
                    d.display(),
                    names.join(", ")
                )));
            }
        };
        if let Some(p) = found {
            let name = match alias {
                Some(a) => a.alias.to_string(),
                None => p
                    .file_stem()
                    .map_or(arg.to_string(), |s| s.to_string_lossy().into_owned()),
            };
            return Ok(RecordSpec::File { path: p, name });
        }
    }
    if alias.is_none() && direct.is_dir() {
        let inside = record_files(&[direct.to_path_buf()]);
        let inside = if inside.is_empty() {
            " It holds no record file (.AT2, .txt, .dat, .csv).".to_string()
        } else {
            format!(" Records in it: {}.", inside.join(", "))
        };
        return Err(RecordError::NotFound(format!(
            "record `{arg}` is a folder, not a record file: pass one file in it (or `--records {arg}` \
             and a record's name; `bench sweep --records all --record-dir {arg}` runs them all).{inside}"
        )));
    }
    if alias.is_none() && direct.exists() {
        return Err(RecordError::NotFound(format!(
            "record `{arg}` is not a regular file (a device, FIFO or socket is not read): pass a record file"
        )));
    }
    let looked = dirs
        .iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    let there = record_files(&dirs);
    let there = if there.is_empty() {
        String::new()
    } else {
        format!(" Records there: {}.", there.join(", "))
    };
    Err(RecordError::NotFound(match alias {
        Some(a) => format!(
            "record `{}` not found: it is {} ({}). Looked in: {looked}. Download it from the PEER \
             NGA-West2 ground-motion database and put {} in one of those folders, or pass --records DIR.",
            a.alias, a.file, a.what, a.file
        ),
        None => format!(
            "record `{arg}` not found (not a file, not an alias; aliases: {}, synthetic, white-noise). Looked in: {looked}.{there}",
            ALIASES
                .iter()
                .map(|a| a.alias)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }))
}

/// File extensions a record name may leave out (`RSN1106_KOBE_KJM000` for
/// `RSN1106_KOBE_KJM000.AT2`).
const RECORD_EXTENSIONS: &[&str] = &["at2", "txt", "dat", "csv"];

enum Found {
    None,
    One(PathBuf),
    Several(Vec<String>),
}

/// `name` in folder `dir`: the file itself, else (ignoring case) the one file whose name
/// or whose stem with a record extension is `name`.
fn find_in(dir: &Path, name: &str) -> Found {
    let exact = dir.join(name);
    if exact.is_file() {
        return Found::One(exact);
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Found::None;
    };
    let mut hits: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .filter(|p| {
            let whole = p
                .file_name()
                .is_some_and(|f| f.to_string_lossy().eq_ignore_ascii_case(name));
            let stem = p
                .file_stem()
                .is_some_and(|f| f.to_string_lossy().eq_ignore_ascii_case(name))
                && is_record_file(p);
            whole || stem
        })
        .collect();
    hits.sort();
    match hits.len() {
        0 => Found::None,
        1 => Found::One(hits.remove(0)),
        _ => Found::Several(
            hits.iter()
                .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
                .collect(),
        ),
    }
}

fn is_record_file(p: &Path) -> bool {
    p.extension().is_some_and(|e| {
        RECORD_EXTENSIONS
            .iter()
            .any(|x| e.to_string_lossy().eq_ignore_ascii_case(x))
    })
}

/// Record files (by extension) in the search folders, sorted, each once, at most 12.
fn record_files(dirs: &[PathBuf]) -> Vec<String> {
    let mut names: Vec<String> = dirs
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flat_map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())))
        .filter(|p| p.is_file() && is_record_file(p))
        .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names.dedup();
    if names.len() > 12 {
        let more = names.len() - 12;
        names.truncate(12);
        names.push(format!("… {more} more"));
    }
    names
}

/// Every record file (by extension) in the first search folder that holds any, sorted by
/// name, as paths: what `bench sweep --records all` runs. Empty when no folder holds one.
/// A folder given on the command line is the only one looked in: an error when it does
/// not exist or holds no record file (falling through would sweep other records).
pub fn all_records(records_dir: Option<&Path>) -> Result<Vec<PathBuf>, RecordError> {
    given_folder_exists(records_dir)?;
    let folders = match records_dir {
        Some(d) => vec![d.to_path_buf()],
        None => search_path(None),
    };
    for d in folders {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && is_record_file(p))
            .collect();
        if !files.is_empty() {
            files.sort();
            return Ok(files);
        }
    }
    match records_dir {
        Some(d) => Err(RecordError::NotFound(format!(
            "record folder {} (--records / --record-dir) holds no record file (.AT2, .txt, .dat, .csv)",
            d.display()
        ))),
        None => Ok(Vec::new()),
    }
}

/// A record folder given on the command line must exist: a mistyped one would otherwise
/// fall through to the next folder on the search path and run another record silently.
fn given_folder_exists(records_dir: Option<&Path>) -> Result<(), RecordError> {
    match records_dir {
        Some(d) if !d.is_dir() => Err(RecordError::NotFound(format!(
            "record folder {} (--records / --record-dir) is not a folder",
            d.display()
        ))),
        _ => Ok(()),
    }
}

/// Read a resolved record.
///
/// ```
/// use shakebench::records::{ConditionParams, condition, load_record, resolve_record};
/// let rec = load_record(&resolve_record("synthetic", None)?)?;
/// let r = condition(&rec, 4096.0, &ConditionParams::default())?;
/// assert_eq!(r.fs_hz, 4096.0);
/// assert_eq!(r.acceleration.len(), r.displacement.len());
/// # Ok::<(), shakebench::records::RecordError>(())
/// ```
pub fn load_record(spec: &RecordSpec) -> Result<Record, RecordError> {
    match spec {
        RecordSpec::Synthetic(seed) => Ok(synthetic_motion(&SyntheticParams {
            seed: *seed,
            ..Default::default()
        })),
        RecordSpec::WhiteNoise(seed) => Ok(white_noise_motion(&WhiteNoiseParams {
            seed: *seed,
            ..Default::default()
        })),
        RecordSpec::File { path, name } => {
            let file = path.display().to_string();
            let bytes = crate::textfile::read_bounded(path, crate::textfile::MAX_RECORD_BYTES)
                .map_err(|source| RecordError::Io {
                    file: file.clone(),
                    source,
                })?;
            let text = String::from_utf8(bytes).map_err(|e| RecordError::Format {
                file: file.clone(),
                line: 1,
                message: format!("not UTF-8 text ({e})"),
            })?;
            let is_at2 = path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("at2"))
                || text.lines().next().is_some_and(|l| l.contains("PEER"));
            if is_at2 {
                parse_at2(&text, &file, name)
            } else {
                parse_two_column(&text, &file, name)
            }
        }
    }
}
