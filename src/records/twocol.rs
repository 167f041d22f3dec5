//! Two-column text records: `time_s acceleration` per line (spaces, tabs, commas or
//! semicolons), `#`
//! comments. Acceleration is in g unless a comment line says `# units: m/s2` (or `cm/s2`,
//! `gal`, `mm/s2`), or a header line before the first sample names the unit in its second column
//! (`time_s,accel_m/s2`; a header without a unit keeps g).

/// Metres per second² per unit of a unit name, for the names records use.
fn unit_scale(u: &str) -> Option<f64> {
    match u {
        "g" => Some(G),
        "m/s2" | "m/s^2" | "m/s/s" | "m/s²" | "m/s**2" | "mps2" | "m.s-2" | "m.s^-2" | "ms-2" => {
            Some(1.0)
        }
        "cm/s2" | "cm/s^2" | "cm/s/s" | "cm/s²" | "cm/s**2" | "cm.s-2" | "cms-2" | "gal" => {
            Some(0.01)
        }
        "mm/s2" | "mm/s^2" | "mm/s/s" | "mm/s²" | "mm/s**2" | "mm.s-2" => Some(0.001),
        _ => None,
    }
}

/// The unit a header line names as a word of its own or as a word's `_`-joined tail, if
/// any (`accel_m/s2`, `acc (gal)`, `a [cm/s^2]`, `accel_g`, and the identifier-safe
/// `accel_m_s2`, `acc_cm_s2` a spreadsheet or pandas writes, `_` standing for `/`: until
/// session 33 those were read as g); `signal` or `gauge` name none. A word that reads as
/// an acceleration unit (`…/s2`, `…/s^2`, `…/s/s`, `…/s²`) but is not one this reader
/// knows (`ft/s2`, `in/s/s`, `accel_ft_s2`) is `Err(word)`: reading it as g would be
/// silently wrong.
fn unit_in_header(line: &str) -> Option<Result<f64, String>> {
    const UNIT_LIKE: [&str; 7] = ["/s2", "/s^2", "/s/s", "/s²", "/sec2", "/sec/sec", "/sec^2"];
    let lower = line.to_ascii_lowercase();
    lower
        .split(|c: char| c.is_whitespace() || ",;:()[]{}".contains(c))
        .filter(|w| !w.is_empty())
        .find_map(|w| {
            // The word, then each tail after one of its `_`, the other `_` read as `/`.
            let candidates: Vec<String> = std::iter::once(w.to_string())
                .chain(
                    w.char_indices()
                        .filter(|(_, c)| *c == '_')
                        .map(|(i, _)| w[i + 1..].replace('_', "/")),
                )
                .collect();
            if let Some(k) = candidates.iter().find_map(|c| unit_scale(c)) {
                return Some(Ok(k));
            }
            candidates
                .iter()
                .any(|c| UNIT_LIKE.iter().any(|e| c.ends_with(e)))
                .then(|| Err(w.to_string()))
        })
}

use super::{G, Record, RecordError};
use crate::signal::{num, num_sig};

/// Parse a two-column (t, a) record.
pub fn parse_two_column(text: &str, file: &str, name: &str) -> Result<Record, RecordError> {
    let mut scale = G;
    let mut units_given = false;
    let mut seen_line = false;
    let mut t = Vec::new();
    let mut a = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(c) = line.strip_prefix('#') {
            let c = c.trim().to_ascii_lowercase().replace(' ', "");
            if let Some(u) = c.strip_prefix("units:") {
                scale = unit_scale(u).ok_or_else(|| RecordError::Format {
                    file: file.into(),
                    line: i + 1,
                    message: format!("unknown units `{u}` (use g, m/s2, cm/s2 or gal, mm/s2)"),
                })?;
                units_given = true;
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        let cols: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || c == ',' || c == ';')
            .filter(|s| !s.is_empty())
            .collect();
        // A header: the first line that is not a comment, with no field a number.
        let first = !seen_line;
        seen_line = true;
        if first && cols.iter().all(|c| super::parse_value(c).is_none()) {
            if !units_given && let Some(k) = unit_in_header(line) {
                units_given = true;
                scale = k.map_err(|w| RecordError::Format {
                    file: file.into(),
                    line: i + 1,
                    message: format!(
                        "the header names the unit `{w}`, which this reader does not know (g, m/s2, cm/s2 or gal, mm/s2; or state it: `# units: m/s2`)"
                    ),
                })?;
            }
            continue;
        }
        if cols.len() != 2 {
            return Err(RecordError::Format {
                file: file.into(),
                line: i + 1,
                message: format!(
                    "expected two columns (time, acceleration), found {}{}",
                    cols.len(),
                    if line.contains(';') && line.contains(',') {
                        " (decimal commas? write the numbers with decimal points)"
                    } else {
                        ""
                    }
                ),
            });
        }
        let mut vals = [0.0; 2];
        for (k, c) in cols.iter().enumerate() {
            vals[k] = super::parse_value(c).ok_or_else(|| RecordError::BadValue {
                file: file.into(),
                line: i + 1,
                value: c.to_string(),
            })?;
        }
        t.push((vals[0], i + 1));
        a.push(vals[1] * scale);
    }
    if t.len() < 2 {
        return Err(RecordError::Format {
            file: file.into(),
            line: 1,
            message: "fewer than two samples".into(),
        });
    }
    let dt = t[1].0 - t[0].0;
    if dt <= 0.0 {
        return Err(RecordError::Format {
            file: file.into(),
            line: t[1].1,
            message: "time must increase".into(),
        });
    }
    if !(1e-5..=1.0).contains(&dt) {
        return Err(RecordError::Format {
            file: file.into(),
            line: t[1].1,
            message: format!(
                "time step {} s is outside 1e-5 … 1 s (a ground-motion record is sampled at 1 Hz to 100 kHz)",
                num(dt)
            ),
        });
    }
    if let Some((i, v)) = a
        .iter()
        .enumerate()
        .find(|(_, v)| v.abs() > 20.0 * crate::records::G)
    {
        return Err(RecordError::BadValue {
            file: file.into(),
            line: t[i].1,
            value: format!("{} m/s² (beyond ±20 g)", num(*v)),
        });
    }
    for w in t.windows(2) {
        if ((w[1].0 - w[0].0) - dt).abs() > 1e-6 * dt.max(1e-3) + 1e-9 {
            return Err(RecordError::Format {
                file: file.into(),
                line: w[1].1,
                message: format!(
                    "non-uniform sampling: step {} s, expected {} s",
                    num_sig(w[1].0 - w[0].0, 6),
                    num_sig(dt, 6)
                ),
            });
        }
    }
    Ok(Record {
        name: name.into(),
        source: file.into(),
        description: format!("two-column record {file}"),
        dt_s: dt,
        acceleration_m_per_s2: a,
        note: (!units_given).then(|| {
            format!(
                "{file} names no unit: its accelerations were read as g (state it with a `# units: m/s2` line, or `cm/s2`, `mm/s2`, `g`)"
            )
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A spreadsheet's export starts with a header line: it is skipped, and the unit its
    /// acceleration column names is used (a stated `# units:` wins).
    #[test]
    fn a_header_line_is_skipped_and_its_unit_read() {
        let r = parse_two_column("time_s,accel_g\n0,0.1\n0.01,0.2\n", "f", "f").expect("g");
        assert_eq!(r.acceleration_m_per_s2, vec![0.1 * G, 0.2 * G]);
        let r = parse_two_column("t (s), a (m/s2)\n0,1\n0.01,2\n", "f", "f").expect("m/s2");
        assert_eq!(r.acceleration_m_per_s2, vec![1.0, 2.0]);
        let r = parse_two_column("time acc_gal\n0 100\n0.01 200\n", "f", "f").expect("gal");
        assert_eq!(r.acceleration_m_per_s2, vec![1.0, 2.0]);
        let r = parse_two_column("t [s]  a [mm/s^2]\n0 1000\n0.01 2000\n", "f", "f").expect("mm");
        assert_eq!(r.acceleration_m_per_s2, vec![1.0, 2.0]);
        // Why: the identifier-safe headers spreadsheets and pandas write (`_` for `/`) were
        // read as g, 9.81 × too strong.
        for (header, k) in [
            ("time_s,accel_m_s2", 1.0),
            ("t,acc_cm_s2", 0.01),
            ("t a_x_mm_s2", 0.001),
            ("t a (m.s-2)", 1.0),
        ] {
            let r = parse_two_column(&format!("{header}\n0 1\n0.01 2\n"), "f", "f").expect(header);
            assert_eq!(r.acceleration_m_per_s2, vec![k, 2.0 * k], "{header}");
            assert!(r.note.is_none(), "{header}");
        }
        // Why: an acceleration unit it does not know was read as g, silently.
        for unknown in [
            "time,acc_ft/s2",
            "t a(in/s/s)",
            "time accel_km/sec2",
            "time,accel_ft_s2",
        ] {
            match parse_two_column(&format!("{unknown}\n0 1\n0.01 2\n"), "f", "f") {
                Err(RecordError::Format {
                    line: 1, message, ..
                }) => {
                    assert!(message.contains("does not know"), "{message}")
                }
                other => panic!("{unknown}: {other:?}"),
            }
        }
        let r = parse_two_column("time,signal\n0,0.1\n0.01,0.2\n", "f", "f").expect("word");
        assert_eq!(r.acceleration_m_per_s2, vec![0.1 * G, 0.2 * G]);
        // A stated unit wins over the header's.
        let r = parse_two_column("# units: g\nt a_m/s2\n0 1\n0.01 2\n", "f", "f").expect("g");
        assert_eq!(r.acceleration_m_per_s2, vec![G, 2.0 * G]);
        // A word after the first sample is bad data, not a header; so is a second header.
        assert!(matches!(
            parse_two_column("0 1\ntime acc\n0.01 2\n", "f", "f"),
            Err(RecordError::BadValue { line: 2, .. })
        ));
        assert!(matches!(
            parse_two_column("time acc\nmore words\n0 1\n0.01 2\n", "f", "f"),
            Err(RecordError::BadValue { line: 2, .. })
        ));
    }

    /// Why: a spreadsheet saved where the comma is the decimal mark separates by semicolons;
    /// those files read as the same record, and decimal commas get a hint, not a misreading.
    #[test]
    fn semicolon_separated_columns_read_and_decimal_commas_are_named() {
        let a = parse_two_column("# units: m/s2\n0 1\n0.01 2\n", "f", "f").expect("spaces");
        let b = parse_two_column("# units: m/s2\n0;1\n0.01;2\n", "f", "f").expect("semicolons");
        assert_eq!(a.acceleration_m_per_s2, b.acceleration_m_per_s2);
        let e = parse_two_column("# units: m/s2\n0;1,5\n0,01;2,5\n", "f", "f")
            .expect_err("decimal commas")
            .to_string();
        assert!(e.contains("decimal commas") && e.contains("f:2"), "{e}");
    }

    /// Units default to g, and the record says it assumed them (a file in m/s² read as g
    /// is ten times too strong); `# units: m/s2` or a header's unit switches and assumes
    /// nothing; uneven time steps are rejected.
    #[test]
    fn two_column_units_and_uniform_sampling() {
        let r = parse_two_column("0 0.1\n0.01 0.2\n0.02 -0.1\n", "f", "f").expect("ok");
        assert!((r.acceleration_m_per_s2[1] - 0.2 * G).abs() < 1e-12);
        assert!(r.note.as_deref().is_some_and(|n| n.contains("read as g")));
        let r = parse_two_column("# units: m/s2\n0,1\n0.01,2\n", "f", "f").expect("ok");
        assert_eq!(r.acceleration_m_per_s2, vec![1.0, 2.0]);
        assert_eq!(r.note, None);
        let r = parse_two_column("time_s,accel_g\n0,0.1\n0.01,0.2\n", "f", "f").expect("ok");
        assert_eq!(r.note, None);
        assert!(parse_two_column("0 1\n0.01 2\n0.03 3\n", "f", "f").is_err());
        // Why: a jittered time column printed its steps to 17 digits
        // (0.012314827936528197 s); the message names them to six.
        let e = parse_two_column("0 1\n0.0102606146 2\n0.0225754425 3\n", "f", "f")
            .expect_err("uneven")
            .to_string();
        assert!(
            e.contains(":3:") && e.contains("step 0.0123148 s, expected 0.0102606 s"),
            "{e}"
        );
        assert!(matches!(
            parse_two_column("0 1\n0.01 x\n", "f", "f"),
            Err(RecordError::BadValue { line: 2, .. })
        ));
    }
}
