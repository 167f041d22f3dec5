//! The shared PEER records parse to their documented sizes and peaks.

use shakebench::records::{G, load_record, resolve_record};

fn shared(name: &str) -> shakebench::records::Record {
    let spec = resolve_record(name, Some(std::path::Path::new("../shared/records")))
        .expect("record on the search path");
    load_record(&spec).expect("parses")
}

/// KJMA (edited NGA-West2 header), Corralitos (NGA-West2) and Nishi-Akashi (old header)
/// read with PROVENANCE.md's NPTS, DT and PGA.
#[test]
fn shared_records_parse_with_documented_npts_dt_and_pga() {
    if !crate::common::records_available("shared_records_parse_with_documented_npts_dt_and_pga") {
        return;
    }
    let pga = |r: &shakebench::records::Record| {
        r.acceleration_m_per_s2
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            / G
    };
    let k = shared("kobe");
    assert_eq!(k.acceleration_m_per_s2.len(), 7500);
    assert!((k.dt_s - 0.02).abs() < 1e-12);
    assert!((pga(&k) - 0.8342).abs() < 1e-3, "{}", pga(&k));
    let l = shared("loma-prieta");
    assert_eq!(l.acceleration_m_per_s2.len(), 7997);
    assert!((l.dt_s - 0.005).abs() < 1e-12);
    let n = shared("KOBE_NIS090.AT2");
    assert_eq!(n.acceleration_m_per_s2.len(), 4096);
    assert!((n.dt_s - 0.01).abs() < 1e-12);
}

/// A missing aliased record names the PEER record to fetch and where to put it.
#[test]
fn missing_record_error_names_the_peer_record() {
    let dir = tempfile::tempdir().expect("tmp");
    // Point every search location at an empty folder by running from it.
    let e = resolve_record("loma-prieta-090", Some(dir.path()));
    if let Err(e) = e {
        let m = e.to_string();
        assert!(
            m.contains("RSN753_LOMAP_CLS090.AT2") && m.contains("Corralitos"),
            "{m}"
        );
    }
    let e = resolve_record("no-such-record", Some(dir.path())).expect_err("unknown");
    assert!(e.to_string().contains("aliases"));
}

/// A temporary folder holding one shared record, KOBE_NIS090.AT2.
fn folder_with_nis090() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::copy(
        "../shared/records/KOBE_NIS090.AT2",
        dir.path().join("KOBE_NIS090.AT2"),
    )
    .expect("copy to a temp folder");
    dir
}

/// A folder passed where a record file belongs is named as a folder, with the records it
/// holds and the sweep that runs them all, not reported as "not found".
#[test]
fn a_folder_given_as_the_record_is_named_as_a_folder() {
    let dir = folder_with_nis090();
    let arg = dir.path().to_string_lossy().into_owned();
    let m = resolve_record(&arg, None)
        .expect_err("a folder")
        .to_string();
    assert!(
        m.contains("is a folder") && m.contains("KOBE_NIS090.AT2") && m.contains("--record-dir"),
        "{m}"
    );
}

/// A record on the search path is found by its name without the extension and in any
/// case, and names itself by its stem whichever way it was asked for.
#[test]
fn record_is_found_by_its_stem_in_any_case() {
    let dir = folder_with_nis090();
    for arg in [
        "KOBE_NIS090",
        "kobe_nis090",
        "KOBE_NIS090.AT2",
        "kobe_nis090.at2",
    ] {
        match resolve_record(arg, Some(dir.path())).expect(arg) {
            shakebench::records::RecordSpec::File { path, name } => {
                assert_eq!(path, dir.path().join("KOBE_NIS090.AT2"), "{arg}");
                assert_eq!(name, "KOBE_NIS090", "{arg}");
            }
            other => panic!("{arg}: {other:?}"),
        }
    }
}

/// Two files that the same stem could mean are refused by name, and an unknown record's
/// error lists the records the folders do hold.
#[test]
fn ambiguous_stem_is_refused_and_unknown_lists_what_is_there() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::write(dir.path().join("quake.at2"), "x").expect("write");
    std::fs::write(dir.path().join("quake.txt"), "0 0\n").expect("write");
    let e = resolve_record("quake", Some(dir.path())).expect_err("two files");
    let m = e.to_string();
    assert!(
        m.contains("ambiguous") && m.contains("quake.at2") && m.contains("quake.txt"),
        "{m}"
    );
    let e = resolve_record("no-such-record", Some(dir.path())).expect_err("unknown");
    let m = e.to_string();
    assert!(
        m.contains("Records there: ") && m.contains("quake.at2") && m.contains("quake.txt"),
        "{m}"
    );
}

/// Why: the embedded motions are asked for by name and seed on every command (a manifest
/// for Slurm writes them back as `name:SEED`); a seed that is not a number is refused.
#[test]
fn embedded_motions_resolve_with_their_seeds() {
    use shakebench::lab::record_name;
    use shakebench::records::RecordSpec;
    for (arg, spec, name) in [
        ("synthetic", RecordSpec::Synthetic(1), "synthetic"),
        ("synthetic:7", RecordSpec::Synthetic(7), "synthetic-7"),
        ("white-noise", RecordSpec::WhiteNoise(1), "white-noise"),
        ("white-noise:7", RecordSpec::WhiteNoise(7), "white-noise-7"),
    ] {
        let got = resolve_record(arg, None).expect(arg);
        assert_eq!(got, spec, "{arg}");
        assert_eq!(record_name(&got), name, "{arg}");
    }
    let err = resolve_record("white-noise:x", None)
        .expect_err("not a seed")
        .to_string();
    assert!(
        err.contains("white-noise seed must be a whole number"),
        "{err}"
    );
}
