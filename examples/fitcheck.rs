use shakebench::cli::commands::identify::{IdentifyOptions, identify};
use shakebench::ident::*;
use shakebench::plant::Fidelity;
use shakebench::scene::load_scene;
fn main() {
    for spec in ["bare", "1story", "3story"] {
        let (p, _) = load_scene("jhu", spec, &[]).unwrap();
        let t0 = std::time::Instant::now();
        let id = identify(&p, Fidelity::Nonlinear, &IdentifyOptions::default()).unwrap();
        let f = &id.frf;
        let oa = FitOptions {
            num_order: 3,
            den_order: 5,
            band_hz: (0.3, 100.0),
            ..Default::default()
        };
        let ox = FitOptions {
            num_order: 2,
            den_order: 5,
            integrators: 1,
            band_hz: (0.3, 100.0),
            ..Default::default()
        };
        for (name, o, h, c) in [
            (
                "acc",
                &oa,
                &f.valve_to_acceleration,
                &f.coherence_acceleration,
            ),
            (
                "disp",
                &ox,
                &f.valve_to_displacement,
                &f.coherence_displacement,
            ),
        ] {
            let m0 = fit_rational(&f.frequency_hz, h, c, o).unwrap();
            let m = fit_rational_auto(&f.frequency_hz, h, c, o, 3).unwrap();
            let mut worst = 0.0f64;
            let mut wph = 0.0f64;
            for (i, &fr) in f.frequency_hz.iter().enumerate() {
                if fr < 0.5 || fr > 50.0 {
                    continue;
                }
                let e = model_at(&m, fr) / h[i];
                worst = worst.max((20.0 * e.norm().log10()).abs());
                wph = wph.max(e.arg().to_degrees().abs());
            }
            println!(
                "{spec} {name}: paper-order err {:.4}, auto {:?} err {:.4} delay {:.2} ms; worst 0.5-50 Hz {:.2} dB {:.1}°",
                m0.fit_error,
                m.orders(),
                m.fit_error,
                1e3 * m.delay_s,
                worst,
                wph
            );
        }
        let mc = f
            .coherence_acceleration
            .iter()
            .zip(&f.frequency_hz)
            .filter(|(_, f)| **f > 0.5 && **f < 50.0)
            .map(|(c, _)| *c)
            .fold(1.0, f64::min);
        println!(
            "   min coherence acc 0.5-50: {mc:.3}  ({:.1}s)",
            t0.elapsed().as_secs_f64()
        );
    }
}
