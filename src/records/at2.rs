//! PEER AT2 reader, tolerant of both header variants, extra spaces and CRLF:
//! NGA-West2 `NPTS=   7500, DT=   .0200 SEC,` (also `NPTS =   7500 , DT =   .020 SEC ,`)
//! and older PEER-NGA `4096    0.0100    NPTS, DT`, with the units line and the NPTS
//! line in either order.

use super::{G, Record, RecordError, parse_value};

fn number_after(line: &str, key: &str) -> Option<f64> {
    let up = line.to_ascii_uppercase();
    let i = up.find(key)? + key.len();
    let rest = up[i..].trim_start().strip_prefix('=')?.trim_start();
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'E')))
        .unwrap_or(rest.len());
    rest[..end].parse().ok()
}

/// Whether an AT2 units line says g: `... IN UNITS OF G`, `Acceleration in g` or `(g)`,
/// where the G stands alone (`UNITS OF GAL`, cm/s², is not g).
fn says_g(line: &str) -> bool {
    let up = line.to_ascii_uppercase();
    ["UNITS OF G", " IN G", "(G)"].iter().any(|key| {
        up.match_indices(key).any(|(i, _)| {
            !up[i + key.len()..]
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphanumeric() || c == '/' || c == '*')
        })
    })
}

/// Most samples accepted in one record (10⁸: 27 h at 1 kHz), far beyond any real one.
pub const MAX_NPTS: usize = 100_000_000;

fn parse_npts_dt(line: &str) -> Option<(usize, f64)> {
    let up = line.to_ascii_uppercase();
    if up.contains("NPTS") && up.contains('=') {
        let n = number_after(line, "NPTS")?;
        let dt = number_after(line, "DT")?;
        if n >= 0.0 && n.fract() == 0.0 {
            return Some((n as usize, dt));
        }
        return None;
    }
    if up.contains("NPTS") {
        // Older form: "4096    0.0100    NPTS, DT".
        let mut it = up.split_whitespace();
        let n: usize = it.next()?.trim_end_matches(',').parse().ok()?;
        let dt: f64 = it.next()?.trim_end_matches(',').parse().ok()?;
        return Some((n, dt));
    }
    None
}

/// The values (and their text) a fixed-width Fortran format ran together in one token that
/// does not read as a number (`E13.6` leaves no blank before a minus sign:
/// `-.1416764E-03-.1418977E-03`): split before each sign that follows a digit or a point (a
/// sign after an exponent letter stays); `None` unless that gives two or more numbers. A
/// wrong split cannot pass silently: the values are counted against NPTS.
fn run_together(tok: &str) -> Option<Vec<(f64, &str)>> {
    let b = tok.as_bytes();
    let mut fields = Vec::new();
    let mut start = 0;
    for i in 1..b.len() {
        if matches!(b[i], b'-' | b'+') && (b[i - 1].is_ascii_digit() || b[i - 1] == b'.') {
            fields.push(&tok[start..i]);
            start = i;
        }
    }
    fields.push(&tok[start..]);
    if fields.len() < 2 {
        return None;
    }
    fields
        .into_iter()
        .map(|f| parse_value(f).map(|v| (v, f)))
        .collect()
}

/// Parse AT2 text. `file` names the source in errors.
pub fn parse_at2(text: &str, file: &str, name: &str) -> Result<Record, RecordError> {
    let lines: Vec<&str> = text.lines().map(|l| l.trim_end_matches('\r')).collect();
    let fmt = |line: usize, message: String| RecordError::Format {
        file: file.to_string(),
        line,
        message,
    };
    if lines.len() < 4 {
        return Err(fmt(
            lines.len().max(1),
            format!(
                "truncated header: an AT2 file has 4 header lines, found {}",
                lines.len()
            ),
        ));
    }
    // Lines 3 and 4 hold the units and NPTS/DT; some writers put them the other way round
    // (`NPTS=  3000, DT= .0100 SEC` then `ACCELERATION IN UNITS OF G`): read either order.
    let (units_line, npts_line) =
        if parse_npts_dt(lines[2]).is_some() && parse_npts_dt(lines[3]).is_none() {
            (4, 3)
        } else {
            (3, 4)
        };
    if !says_g(lines[units_line - 1]) {
        let found = lines[units_line - 1].trim();
        let up = found.to_ascii_uppercase();
        // PEER ships each record as .AT2 (acceleration), .VT2 and .DT2 beside it.
        let hint = if up.contains("VELOCITY") {
            "; this is a velocity time series (PEER .VT2): pass the record's .AT2"
        } else if up.contains("DISPLACEMENT") {
            "; this is a displacement time series (PEER .DT2): pass the record's .AT2"
        } else if up.contains("ACCEL") {
            "; for a record in other units write it as two columns `t a` with `# units: m/s2` (or cm/s2, gal)"
        } else {
            ""
        };
        return Err(fmt(
            units_line,
            format!(
                "expected acceleration in units of g (`... IN UNITS OF G`), found `{found}`{hint}"
            ),
        ));
    }
    let (npts, dt) = parse_npts_dt(lines[npts_line - 1]).ok_or_else(|| {
        fmt(
            npts_line,
            format!(
                "cannot read NPTS and DT from `{}` (expected `NPTS= n, DT= d SEC` or `n d NPTS, DT`)",
                lines[npts_line - 1].trim()
            ),
        )
    })?;
    if !(dt.is_finite() && (1e-5..=1.0).contains(&dt)) {
        return Err(fmt(
            npts_line,
            format!(
                "DT = {} s is not a plausible sample interval (1e-5 … 1 s: a ground-motion record is sampled at 1 Hz to 100 kHz)",
                crate::signal::num(dt)
            ),
        ));
    }
    if npts == 0 {
        return Err(fmt(npts_line, "NPTS = 0: the record is empty".to_string()));
    }
    if npts > MAX_NPTS {
        return Err(fmt(
            npts_line,
            format!("NPTS = {npts} is beyond the {MAX_NPTS} samples a record can have"),
        ));
    }
    // Every value takes at least two characters: never reserve more than the text holds.
    let mut acc = Vec::with_capacity(npts.min(text.len() / 2 + 1));
    for (i, line) in lines.iter().enumerate().skip(4) {
        let mut push = |v: f64, text: &str| {
            if v.abs() > 20.0 {
                return Err(RecordError::Format {
                    file: file.to_string(),
                    line: i + 1,
                    message: format!(
                        "value {text} g is beyond ±20 g, more than any ground motion (is the file in g?)"
                    ),
                });
            }
            acc.push(v * G);
            Ok(())
        };
        for tok in line.split_whitespace() {
            if let Some(v) = parse_value(tok) {
                push(v, tok)?;
                continue;
            }
            let fields = run_together(tok).ok_or_else(|| RecordError::BadValue {
                file: file.to_string(),
                line: i + 1,
                value: tok.to_string(),
            })?;
            for (v, text) in fields {
                push(v, text)?;
            }
        }
    }
    if acc.len() != npts {
        return Err(RecordError::Count {
            file: file.to_string(),
            expected: npts,
            found: acc.len(),
        });
    }
    Ok(Record {
        name: name.to_string(),
        source: file.to_string(),
        description: lines[1].trim().to_string(),
        dt_s: dt,
        acceleration_m_per_s2: acc,
        note: None,
    })
}

#[cfg(test)]
mod tests {

    /// Why: found by `cargo fuzz run at2` — an absurd NPTS made the reader reserve
    /// usize::MAX samples and abort; it must be a clear error naming the line instead.
    #[test]
    fn absurd_npts_is_an_error_not_an_abort() {
        let text = WEST2.replace("NPTS=      6,", &format!("NPTS=   7{},", "8".repeat(120)));
        let e = parse_at2(&text, "x.AT2", "x").expect_err("absurd NPTS");
        let msg = e.to_string();
        assert!(msg.contains("x.AT2") && msg.contains("NPTS"), "{msg}");
        let text = WEST2.replace("NPTS=      6,", "NPTS=   4000000000,");
        assert!(parse_at2(&text, "x.AT2", "x").is_err());
    }

    use super::*;

    const WEST2: &str = "PEER NGA STRONG MOTION DATABASE RECORD\r\nKobe Japan, 1/16/1995, KJMA, 0\r\nACCELERATION TIME SERIES IN UNITS OF G\r\nNPTS=      6, DT=   .0200 SEC,\r\n  .1E-01  .2E-01 -.3E-01\r\n  .4E-01  .5E-01  .6E-01\r\n";

    /// Why: a fixed-width Fortran format leaves no blank before a minus sign; those values
    /// must read as the same numbers, and a token that is not numbers must still be named.
    #[test]
    fn values_run_together_by_a_fixed_width_format_read_as_the_same_values() {
        let spaced = parse_at2(WEST2, "e", "e").expect("spaced");
        let tight = WEST2.replace("  .4E-01  .5E-01  .6E-01", " .4E-01+.5E-01-.6E-01");
        let tight = tight.replace(" .2E-01 -.3E-01", " .2E-01-.3E-01");
        let t = parse_at2(&tight, "t", "t").expect("run together");
        let mut want = spaced.acceleration_m_per_s2.clone();
        want[5] = -want[5];
        assert_eq!(t.acceleration_m_per_s2, want);
        let bad = WEST2.replace(" .2E-01 -.3E-01", " .2E-01-.3E-01x");
        assert!(matches!(
            parse_at2(&bad, "b", "b"),
            Err(RecordError::BadValue { line: 5, .. })
        ));
    }

    /// Older processing codes write Fortran double exponents (`.1D-01`): the same numbers.
    #[test]
    fn fortran_double_exponents_read_as_the_same_values() {
        let e = parse_at2(WEST2, "e", "e").expect("E exponents");
        let d = parse_at2(&WEST2.replace("E-01", "D-01"), "d", "d").expect("D exponents");
        assert_eq!(e.acceleration_m_per_s2, d.acceleration_m_per_s2);
    }

    /// A value beyond ±20 g is named with its line and the limit (a file in cm/s² by mistake).
    #[test]
    fn a_value_beyond_twenty_g_names_its_line_and_the_limit() {
        let big = WEST2.replace(".5E-01", "981.0");
        match parse_at2(&big, "f", "f") {
            Err(RecordError::Format {
                line: 6, message, ..
            }) => {
                assert!(
                    message.contains("981.0 g") && message.contains("±20 g"),
                    "{message}"
                )
            }
            other => panic!("{other:?}"),
        }
    }

    /// Why: a DT of 1 ns made a "cannot resample" error far from the cause, and a DT of
    /// 1e300 s was printed as 301 digits; both are named on line 4 with the plausible range.
    #[test]
    fn an_implausible_dt_is_named_on_its_line_with_the_range() {
        for (dt, shown) in [("1e-9", "DT = 1e-9 s"), ("1e300", "DT = 1e300 s")] {
            let text = WEST2.replace(".0200 SEC", &format!("{dt} SEC"));
            match parse_at2(&text, "f", "f") {
                Err(RecordError::Format {
                    line: 4, message, ..
                }) => assert!(
                    message.contains(shown) && message.contains("1e-5 … 1 s"),
                    "{message}"
                ),
                other => panic!("{dt}: {other:?}"),
            }
        }
    }

    /// Both header variants and the KJMA edit parse to the same numbers.
    #[test]
    fn both_header_variants_and_the_kjma_edit_parse() {
        let r = parse_at2(WEST2, "t.at2", "t").expect("west2");
        assert_eq!(r.acceleration_m_per_s2.len(), 6);
        assert!((r.dt_s - 0.02).abs() < 1e-15);
        assert!((r.acceleration_m_per_s2[2] + 0.03 * G).abs() < 1e-12);
        let kjma = WEST2.replace(
            "NPTS=      6, DT=   .0200 SEC,",
            "NPTS =   6 , DT =   .020 SEC ,",
        );
        assert_eq!(
            parse_at2(&kjma, "k", "k").expect("kjma"),
            Record {
                source: "k".into(),
                name: "k".into(),
                ..r.clone()
            }
        );
        let old = WEST2.replace("NPTS=      6, DT=   .0200 SEC,", "6    0.0200    NPTS, DT");
        assert_eq!(
            parse_at2(&old, "o", "o")
                .expect("old")
                .acceleration_m_per_s2,
            r.acceleration_m_per_s2
        );
    }

    /// Why: some writers put the NPTS line before the units line; the numbers are the same,
    /// and a file in other units is still named on its units line (4 then).
    #[test]
    fn the_units_and_npts_lines_read_in_either_order() {
        let l: Vec<&str> = WEST2.split("\r\n").collect();
        let swapped = [l[0], l[1], l[3], l[2], l[4], l[5], ""].join("\n");
        let r = parse_at2(WEST2, "t", "t").expect("west2");
        let s = parse_at2(&swapped, "t", "t").expect("swapped");
        assert_eq!(s.acceleration_m_per_s2, r.acceleration_m_per_s2);
        assert_eq!(s.dt_s, r.dt_s);
        let cm = swapped.replace("UNITS OF G", "UNITS OF CM/S/S");
        assert!(matches!(
            parse_at2(&cm, "f", "f"),
            Err(RecordError::Format { line: 4, .. })
        ));
        let bad_dt = swapped.replace(".0200 SEC", "5.0 SEC");
        assert!(matches!(
            parse_at2(&bad_dt, "f", "f"),
            Err(RecordError::Format { line: 3, .. })
        ));
    }

    /// Why: `contains("UNITS OF G")` read a file in gal as g (a weak record under ±20 gal
    /// passed the ±20 g check and ran 981× too strong); only a lone G is g.
    #[test]
    fn only_a_lone_g_is_read_as_g() {
        for ok in [
            "UNITS OF G",
            "UNITS OF G.  FILTER POINTS: HP=0.1 Hz",
            "Acceleration in g",
            "ACCELERATION (G)",
        ] {
            let t = WEST2.replace("ACCELERATION TIME SERIES IN UNITS OF G", ok);
            assert!(parse_at2(&t, "f", "f").is_ok(), "{ok}");
        }
        for bad in [
            "UNITS OF GAL",
            "UNITS OF G/100",
            "IN GALS",
            "UNITS OF CM/S/S",
            "VELOCITY IN CM/S",
        ] {
            let t = WEST2.replace("ACCELERATION TIME SERIES IN UNITS OF G", bad);
            assert!(
                matches!(
                    parse_at2(&t, "f", "f"),
                    Err(RecordError::Format { line: 3, .. })
                ),
                "{bad}"
            );
        }
    }

    /// Wrong counts, bad values and other units name the file and line.
    #[test]
    fn malformed_files_are_rejected_with_line_numbers() {
        let short = WEST2.replace("  .4E-01  .5E-01  .6E-01\r\n", "");
        assert!(matches!(
            parse_at2(&short, "f", "f"),
            Err(RecordError::Count {
                expected: 6,
                found: 3,
                ..
            })
        ));
        let bad = WEST2.replace(".5E-01", "abc");
        match parse_at2(&bad, "f", "f") {
            Err(RecordError::BadValue { line, value, .. }) => {
                assert_eq!((line, value.as_str()), (6, "abc"))
            }
            other => panic!("{other:?}"),
        }
        let nan = WEST2.replace(".5E-01", "NaN");
        assert!(matches!(
            parse_at2(&nan, "f", "f"),
            Err(RecordError::BadValue { line: 6, .. })
        ));
        let cm = WEST2.replace("UNITS OF G", "UNITS OF CM/S/S");
        assert!(matches!(
            parse_at2(&cm, "f", "f"),
            Err(RecordError::Format { line: 3, .. })
        ));
        assert!(matches!(
            parse_at2("x\ny\n", "f", "f"),
            Err(RecordError::Format { .. })
        ));
    }
}
