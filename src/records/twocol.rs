//! Two-column text records: `time_s acceleration` per line, `#` comments. Acceleration is
//! in g unless a comment line says `# units: m/s2`.

use super::{G, Record, RecordError};

/// Parse a two-column (t, a) record.
pub fn parse_two_column(text: &str, file: &str, name: &str) -> Result<Record, RecordError> {
    let mut scale = G;
    let mut t = Vec::new();
    let mut a = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if let Some(c) = line.strip_prefix('#') {
            let c = c.trim().to_ascii_lowercase().replace(' ', "");
            if let Some(u) = c.strip_prefix("units:") {
                scale = match u {
                    "g" => G,
                    "m/s2" | "m/s^2" | "m/s/s" => 1.0,
                    other => {
                        return Err(RecordError::Format {
                            file: file.into(),
                            line: i + 1,
                            message: format!("unknown units `{other}` (use g or m/s2)"),
                        });
                    }
                };
            }
            continue;
        }
        if line.is_empty() {
            continue;
        }
        let cols: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .collect();
        if cols.len() != 2 {
            return Err(RecordError::Format {
                file: file.into(),
                line: i + 1,
                message: format!(
                    "expected two columns (time, acceleration), found {}",
                    cols.len()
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
                "time step {dt} s is outside 1e-5 … 1 s (a ground-motion record is sampled at 1 Hz to 100 kHz)"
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
            value: format!("{v} m/s² (beyond ±20 g)"),
        });
    }
    for w in t.windows(2) {
        if ((w[1].0 - w[0].0) - dt).abs() > 1e-6 * dt.max(1e-3) + 1e-9 {
            return Err(RecordError::Format {
                file: file.into(),
                line: w[1].1,
                message: format!(
                    "non-uniform sampling: step {} s, expected {dt} s",
                    w[1].0 - w[0].0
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
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units default to g; `# units: m/s2` switches; uneven time steps are rejected.
    #[test]
    fn two_column_units_and_uniform_sampling() {
        let r = parse_two_column("0 0.1\n0.01 0.2\n0.02 -0.1\n", "f", "f").expect("ok");
        assert!((r.acceleration_m_per_s2[1] - 0.2 * G).abs() < 1e-12);
        let r = parse_two_column("# units: m/s2\n0,1\n0.01,2\n", "f", "f").expect("ok");
        assert_eq!(r.acceleration_m_per_s2, vec![1.0, 2.0]);
        assert!(parse_two_column("0 1\n0.01 2\n0.03 3\n", "f", "f").is_err());
        assert!(matches!(
            parse_two_column("0 1\n0.01 x\n", "f", "f"),
            Err(RecordError::BadValue { line: 2, .. })
        ));
    }
}
