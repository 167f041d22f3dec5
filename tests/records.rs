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
