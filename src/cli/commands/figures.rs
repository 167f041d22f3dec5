//! The paper's figures from the bench's own data.

use crate::io::plots::{BodeColumn, Curve, bode_png};
use crate::lab::{Frf, RationalModel, model_at};
use num_complex::Complex64;
use plotters::style::{BLACK, RGBColor};
use std::path::{Path, PathBuf};

/// `FILE.h5` → `FILE.png` (or with a suffix).
pub fn png_beside(h5: &Path, suffix: &str) -> PathBuf {
    let stem = h5
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "figure".into());
    h5.with_file_name(format!("{stem}{suffix}.png"))
}

const MEASURED: RGBColor = RGBColor(31, 119, 180);
const FITTED: RGBColor = RGBColor(214, 39, 40);

/// Fig 4: identified open-loop FRFs, measured (points) and fitted (lines).
pub fn fig4(
    path: &Path,
    title: &str,
    frf: &Frf,
    h_xu: &RationalModel,
    h_au: &RationalModel,
) -> anyhow::Result<()> {
    let f = &frf.frequency_hz;
    let fx: Vec<Complex64> = f.iter().map(|&x| model_at(h_xu, x)).collect();
    let fa: Vec<Complex64> = f.iter().map(|&x| model_at(h_au, x)).collect();
    let (nx, dx) = h_xu.orders();
    let (na, da) = h_au.orders();
    let cols = [
        BodeColumn {
            title: "valve command → actuator displacement".into(),
            units: "m/V".into(),
            curves: vec![
                Curve {
                    label: "measured (H1)".into(),
                    f_hz: f,
                    h: &frf.valve_to_displacement,
                    color: MEASURED,
                    points: true,
                },
                Curve {
                    label: format!("fit {nx}/{dx}, delay {:.2} ms", 1e3 * h_xu.delay_s),
                    f_hz: f,
                    h: &fx,
                    color: FITTED,
                    points: false,
                },
            ],
        },
        BodeColumn {
            title: "valve command → table acceleration".into(),
            units: "m/s²/V".into(),
            curves: vec![
                Curve {
                    label: "measured (H1)".into(),
                    f_hz: f,
                    h: &frf.valve_to_acceleration,
                    color: MEASURED,
                    points: true,
                },
                Curve {
                    label: format!("fit {na}/{da}, delay {:.2} ms", 1e3 * h_au.delay_s),
                    f_hz: f,
                    h: &fa,
                    color: FITTED,
                    points: false,
                },
            ],
        },
    ];
    let lo = f.first().copied().unwrap_or(0.1).max(0.1);
    let hi = f.last().copied().unwrap_or(100.0).min(200.0);
    bode_png(path, title, (lo, hi), &cols)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}

/// One controller's closed-loop TFs for Fig 5: (name, f, acceleration TF, displacement
/// TF, displacement coherence).
pub type TfSeries = (String, Vec<f64>, Vec<Complex64>, Vec<Complex64>, Vec<f64>);

/// Lowest displacement coherence Fig 5 draws: above the oil column the LVDT reads noise,
/// and its phase, unwrapped through noise, runs off by hundreds of degrees.
const FIG5_MIN_DISPLACEMENT_COHERENCE: f64 = 0.5;

/// Fig 5: closed-loop TFs of one or more controllers.
pub fn fig5(path: &Path, title: &str, tfs: &[TfSeries]) -> anyhow::Result<()> {
    let kept: Vec<(Vec<f64>, Vec<Complex64>)> = tfs
        .iter()
        .map(|(_, f, _, d, coh)| {
            f.iter()
                .zip(d)
                .zip(coh.iter().chain(std::iter::repeat(&1.0)))
                .filter(|(_, c)| **c >= FIG5_MIN_DISPLACEMENT_COHERENCE)
                .map(|((f, d), _)| (*f, *d))
                .unzip()
        })
        .collect();
    let colors = [
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        BLACK,
    ];
    let mut acc = Vec::new();
    let mut disp = Vec::new();
    for (i, ((name, f, a, _, _), (fd, d))) in tfs.iter().zip(&kept).enumerate() {
        let c = colors[i % colors.len()];
        acc.push(Curve {
            label: name.to_uppercase(),
            f_hz: f,
            h: a,
            color: c,
            points: false,
        });
        disp.push(Curve {
            label: name.to_uppercase(),
            f_hz: fd,
            h: d,
            color: c,
            points: false,
        });
    }
    let cols = [
        BodeColumn {
            title: "reference → measured table acceleration".into(),
            units: "".into(),
            curves: acc,
        },
        BodeColumn {
            title: "reference → measured actuator displacement (lines with γ² ≥ 0.5)".into(),
            units: "".into(),
            curves: disp,
        },
    ];
    bode_png(path, title, (0.3, 100.0), &cols)
        .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))
}
