//! `extends = "jhu"`: a scene (or specimen) file that states only what differs from another
//! one, as a lab describes its table against a known one. The file's keys are merged over
//! its base's, key by key, and checked against them: a key the base does not have is an
//! error naming the file and line (as for a full file), and so is a value of another type.

use super::error::SceneError;
use std::collections::BTreeMap;

/// How deep `extends` may chain (a file extending a file extending …): a loop is refused.
pub const MAX_EXTENDS_DEPTH: usize = 4;

/// Reads the file an `extends` names, given that name and the extending file: returns the
/// base's file name (for messages) and its text.
pub type ReadBase = dyn Fn(&str, &str) -> Result<(String, String), SceneError>;

/// A file's text resolved against its bases: the merged TOML table, and each key's origin
/// (file and line of the value that wins), bases first.
pub struct Resolved {
    pub table: toml::Table,
    pub origin: BTreeMap<String, (String, usize)>,
    /// The chain of files, this one first (for messages).
    pub chain: Vec<String>,
    /// The text itself when it extends nothing: it is deserialized from the text, so serde's
    /// messages (a missing or unknown key, a wrong type) keep their line and column.
    own_text: Option<String>,
}

/// The line (1-based) that sets `key` or opens the section `[key]`; 0 when none does.
fn line_of(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            let l = l.trim_start();
            l.split_once('=').is_some_and(|(k, _)| k.trim() == key)
                || l.strip_prefix('[')
                    .and_then(|r| r.split_once(']'))
                    .is_some_and(|(k, _)| k.trim() == key)
        })
        .map_or(0, |i| i + 1)
}

fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) | toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "true/false",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "a list",
        toml::Value::Table(_) => "a table",
    }
}

/// Merge `over` (from `file`, whose text is `text`) onto `base`: every key of `over` must
/// exist in `base` with a value of the same kind (numbers are one kind).
fn merge(
    base: &mut toml::Table,
    over: toml::Table,
    file: &str,
    text: &str,
    section: &str,
) -> Result<(), SceneError> {
    for (k, v) in over {
        let at = |what: String| SceneError::Parse {
            file: format!("{file}:{}", line_of(text, &k)),
            message: what,
        };
        let Some(slot) = base.get_mut(&k) else {
            // A key written outside its section is the likeliest slip: say where it goes.
            let home = base.iter().find_map(|(sec, v)| {
                v.as_table()
                    .is_some_and(|t| t.contains_key(&k))
                    .then(|| format!(" (it belongs under [{section}{sec}])"))
            });
            let known: Vec<&str> = base.keys().map(String::as_str).collect();
            return Err(at(format!(
                "unknown key `{section}{k}`{}",
                home.unwrap_or_else(|| format!(" (the file it extends has {})", known.join(", ")))
            )));
        };
        match (slot, v) {
            (toml::Value::Table(b), toml::Value::Table(o)) => {
                merge(b, o, file, text, &format!("{section}{k}."))?
            }
            (slot, v) if kind(slot) == kind(&v) => *slot = v,
            (slot, v) => {
                return Err(at(format!(
                    "`{section}{k}` is {}; the file it extends gives {}",
                    kind(&v),
                    kind(slot)
                )));
            }
        }
    }
    Ok(())
}

/// Resolve `text` (from `file`): without `extends` it is its own table; with
/// `extends = NAME|PATH` its keys are merged over that file's (read by `read`, which
/// is given the name and the extending file, and returns the base's file name and text).
pub fn resolve(file: &str, text: &str, read: &ReadBase) -> Result<Resolved, SceneError> {
    resolve_depth(file, text, read, 0)
}

fn resolve_depth(
    file: &str,
    text: &str,
    read: &ReadBase,
    depth: usize,
) -> Result<Resolved, SceneError> {
    let mut table: toml::Table = toml::from_str(text).map_err(|e| SceneError::Parse {
        file: file.to_string(),
        message: e.to_string().trim_end().to_string(),
    })?;
    let here = |table: toml::Table| {
        let mut origin = BTreeMap::new();
        super::load::key_lines(text, file, &mut origin);
        Resolved {
            table,
            origin,
            chain: vec![file.to_string()],
            own_text: Some(text.to_string()),
        }
    };
    let Some(ext) = table.remove("extends") else {
        return Ok(here(table));
    };
    let line = line_of(text, "extends");
    let toml::Value::String(name) = ext else {
        return Err(SceneError::Parse {
            file: format!("{file}:{line}"),
            message: "`extends` names a scene or specimen: a string such as \"jhu\"".into(),
        });
    };
    if depth >= MAX_EXTENDS_DEPTH {
        return Err(SceneError::Parse {
            file: format!("{file}:{line}"),
            message: format!(
                "`extends` chains more than {MAX_EXTENDS_DEPTH} files deep (a file that extends itself?)"
            ),
        });
    }
    let (base_file, base_text) = read(&name, file).map_err(|e| SceneError::Parse {
        file: format!("{file}:{line}"),
        message: format!("`extends = \"{name}\"`: {e}"),
    })?;
    let mut base = resolve_depth(&base_file, &base_text, read, depth + 1)?;
    // The base's own name and description are not this file's.
    let own_name = table.contains_key("name");
    if !table.contains_key("description") {
        base.table.remove("description");
    }
    merge(&mut base.table, table, file, text, "")?;
    if !own_name {
        let stem = std::path::Path::new(file)
            .file_stem()
            .map_or_else(|| file.to_string(), |s| s.to_string_lossy().into_owned());
        base.table.insert("name".into(), toml::Value::String(stem));
    }
    super::load::key_lines(text, file, &mut base.origin);
    base.chain.insert(0, file.to_string());
    base.own_text = None;
    Ok(base)
}

/// Deserialize a resolved table; an error names the chain of files.
pub fn into<T: serde::de::DeserializeOwned>(r: &Resolved) -> Result<T, SceneError> {
    let parsed = match &r.own_text {
        Some(text) => toml::from_str(text),
        None => toml::Value::Table(r.table.clone()).try_into(),
    };
    parsed.map_err(|e: toml::de::Error| {
        let mut message = e.to_string().trim_end().to_string();
        if r.own_text.is_some() && message.contains("missing field") {
            message.push_str(
                "\n(a scene or specimen file sets every key; or it begins with `extends = \"jhu\"` \
                 (or \"3story\", a path …) and sets only the keys that differ)",
            );
        }
        SceneError::Parse {
            file: r.chain.join(" extending "),
            message,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "name = \"base\"\n[table]\nmass_kg = 500.0\nstroke_m = 0.076\n[valve]\nmodel = \"first_order\"\n";

    fn read(name: &str, _from: &str) -> Result<(String, String), SceneError> {
        match name {
            "base" => Ok(("base.toml".into(), BASE.into())),
            "loop" => Ok(("loop.toml".into(), "extends = \"loop\"\n".into())),
            _ => Err(SceneError::Parse {
                file: name.into(),
                message: "not found".into(),
            }),
        }
    }

    /// Why: a lab states only what differs from a known table; every other key, and each
    /// key's origin for messages, comes from the base.
    #[test]
    fn an_extending_file_overrides_only_its_own_keys() {
        let text = "extends = \"base\"\n[table]\nmass_kg = 800\n";
        let r = resolve("lab.toml", text, &read).expect("resolves");
        let t = r.table["table"].as_table().expect("table");
        assert_eq!(t["mass_kg"].as_integer(), Some(800));
        assert_eq!(t["stroke_m"].as_float(), Some(0.076));
        assert_eq!(r.table["name"].as_str(), Some("lab"));
        assert_eq!(r.origin["mass_kg"], ("lab.toml".to_string(), 3));
        assert_eq!(r.origin["stroke_m"], ("base.toml".to_string(), 4));
    }

    /// Why: a misspelt key or a wrong type in a short file must fail as loudly, with its
    /// line, as in a full one; and a loop of `extends` must end.
    #[test]
    fn unknown_keys_wrong_types_and_loops_are_named() {
        let err = |text: &str| {
            resolve("lab.toml", text, &read)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        let e = err("extends = \"base\"\n[table]\nmas_kg = 1.0\n");
        assert!(
            e.contains("lab.toml:3") && e.contains("table.mas_kg"),
            "{e}"
        );
        let e = err("extends = \"base\"\n[valve]\nmodel = 2.0\n");
        assert!(e.contains("lab.toml:3") && e.contains("a string"), "{e}");
        let e = err("extends = \"loop\"\n");
        assert!(e.contains("deep"), "{e}");
        let e = err("extends = \"base\"\n[tabel]\nmass_kg = 1.0\n");
        assert!(e.contains("lab.toml:2") && e.contains("`tabel`"), "{e}");
        let e = err("extends = \"base\"\nstroke_m = 0.1\n");
        assert!(e.contains("lab.toml:2") && e.contains("[table]"), "{e}");
        let e = err("\nextends = \"nope\"\n");
        assert!(e.contains("lab.toml:2") && e.contains("nope"), "{e}");
    }
}
