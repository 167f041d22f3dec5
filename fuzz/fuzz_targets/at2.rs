//! Arbitrary bytes through both record readers: they must return Ok or an error, never
//! panic, and anything they accept must be finite and uniformly sampled.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for parsed in [
        shakebench::records::parse_at2(&text, "fuzz.AT2", "fuzz"),
        shakebench::records::parse_two_column(&text, "fuzz.txt", "fuzz"),
    ] {
        if let Ok(r) = parsed {
            assert!(r.dt_s.is_finite() && r.dt_s > 0.0, "accepted dt {}", r.dt_s);
            assert!(r.acceleration_m_per_s2.iter().all(|a| a.is_finite()), "accepted a non-finite sample");
        }
    }
});
