//! Arbitrary text as a scene file, then as a specimen file with the default scene, then as
//! a `--set` override: load and validate must return Ok or an error, never panic; a scene
//! that loads must satisfy validation's own invariants (positive masses, finite rate).
#![no_main]

use libfuzzer_sys::fuzz_target;
use shakebench::scene::{EMBEDDED_SCENES, EMBEDDED_SPECIMENS, load_scene_text};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let scene = EMBEDDED_SCENES[0].2;
    let spec = EMBEDDED_SPECIMENS[0].2;
    let check = |r: Result<(shakebench::scene::SceneParams, _), _>| {
        if let Ok((p, _)) = r {
            assert!(p.control_rate_hz.is_finite() && p.control_rate_hz > 0.0);
            assert!(p.table_mass_kg > 0.0 && p.story_mass_kg.iter().all(|m| *m > 0.0));
        }
    };
    check(load_scene_text(("fuzz.toml", &text), ("bare.toml", spec), &[]));
    check(load_scene_text(("jhu.toml", scene), ("fuzz.toml", &text), &[]));
    if let Some((k, v)) = text.split_once('=') {
        check(load_scene_text(
            ("jhu.toml", scene),
            ("bare.toml", spec),
            &[(k.trim().to_string(), v.trim().to_string())],
        ));
    }
});
