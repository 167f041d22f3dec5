//! Arbitrary `--set` overrides (up to four, keys chosen from the scene's own, values raw
//! f64 bit patterns or small decimal texts) on each shipped specimen; whatever validation
//! accepts must build the twin and step it 0.05 s under a PID loop with the interlocks on,
//! without a panic, an abort or a hang; a completed run's signals are finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use shakebench::control::{Pid, PidParams};
use shakebench::plant::{Fidelity, Twin, TwinInit};
use shakebench::scene::{SceneParams, load_scene};
use shakebench::sim::{InterlockParams, RunInputs, RunStatus, run};

fuzz_target!(|data: &[u8]| {
    let keys = SceneParams::keys();
    if data.len() < 2 || keys.is_empty() {
        return;
    }
    let spec = ["bare", "1story", "3story"][data[0] as usize % 3];
    let fidelity = if data[1] & 1 == 0 {
        Fidelity::Nonlinear
    } else {
        Fidelity::Linear
    };
    let mut sets = Vec::new();
    for chunk in data[2..].chunks_exact(9).take(4) {
        let key = keys[chunk[0] as usize % keys.len()];
        let mut b = [0u8; 8];
        b.copy_from_slice(&chunk[1..9]);
        let bits = f64::from_le_bytes(b);
        // Half raw bit patterns (NaN, ±∞, subnormals, 1e308), half moderate decimals.
        let value = if chunk[0] & 0x80 == 0 {
            format!("{bits:e}")
        } else {
            format!("{}", (bits.to_bits() % 2_000_001) as f64 / 1000.0 - 1000.0)
        };
        sets.push((key.to_string(), value));
    }
    let Ok((p, _)) = load_scene("jhu", spec, &sets) else {
        return;
    };
    let twin = Twin::new(
        &p,
        &TwinInit {
            fidelity,
            seed: 1,
            fixed_leading: 0,
        },
    )
    .expect("a validated scene builds its twin");
    let n = (0.05 * p.control_rate_hz) as usize;
    let r: Vec<f64> = (0..n).map(|i| (i as f64 * 0.05).sin()).collect();
    let result = run(
        RunInputs {
            twin,
            controller: Box::new(Pid::new(PidParams {
                dt_s: p.dt(),
                ..Default::default()
            })),
            fs_hz: p.control_rate_hz,
            reference_acceleration: r.clone(),
            reference_velocity: vec![0.0; n],
            reference_displacement: r.iter().map(|v| 1e-3 * v).collect(),
            ticks: n as u64,
            profile: false,
            interlocks: Some(InterlockParams::from_scene(&p)),
            interrupt: None,
        },
        |_, _, _| {},
    );
    if let Ok((d, _)) = result
        && matches!(d.status, RunStatus::Completed)
    {
        assert!(d.table_acceleration_true.iter().all(|v| v.is_finite()));
        assert!(d.actuator_displacement_true.iter().all(|v| v.is_finite()));
    }
});
