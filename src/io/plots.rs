//! PNG figures (plotters, bitmap backend, DejaVu Sans embedded: no system fonts needed).
//! Files are written under a temporary name and renamed into place.

use num_complex::Complex64;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

fn ensure_font() {
    FONT.call_once(|| {
        // Registration can only fail if the embedded font bytes are invalid.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// One frequency-response curve.
pub struct Curve<'a> {
    pub label: String,
    pub f_hz: &'a [f64],
    pub h: &'a [Complex64],
    pub color: RGBColor,
    /// Draw as points (measured data) instead of a line (model).
    pub points: bool,
}

/// A column of a Bode grid: magnitude on top, phase below.
pub struct BodeColumn<'a> {
    pub title: String,
    /// Magnitude units, e.g. "m/V".
    pub units: String,
    pub curves: Vec<Curve<'a>>,
}

fn unwrap_deg(h: &[Complex64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(h.len());
    let mut off = 0.0;
    let mut prev: Option<f64> = None;
    for c in h {
        let p = c.arg().to_degrees();
        if let Some(q) = prev {
            let d = p + off - q;
            if d > 180.0 {
                off -= 360.0;
            } else if d < -180.0 {
                off += 360.0;
            }
        }
        let v = p + off;
        out.push(v);
        prev = Some(v);
    }
    out
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Write a Bode grid PNG (magnitude dB / phase deg vs log frequency).
pub fn bode_png(
    path: &Path,
    title: &str,
    f_range: (f64, f64),
    columns: &[BodeColumn],
) -> Result<(), String> {
    ensure_font();
    let tmp = super::temp_path(path, ".png");
    {
        let w = 700 * columns.len().max(1) as u32;
        let root = BitMapBackend::new(&tmp, (w, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 26)).map_err(err)?;
        let cols = root.split_evenly((2, columns.len().max(1)));
        for (ci, col) in columns.iter().enumerate() {
            for row in 0..2 {
                let area = &cols[row * columns.len() + ci];
                let ys: Vec<Vec<f64>> = col
                    .curves
                    .iter()
                    .map(|c| {
                        if row == 0 {
                            c.h.iter()
                                .map(|v| 20.0 * v.norm().max(1e-300).log10())
                                .collect()
                        } else {
                            unwrap_deg(c.h)
                        }
                    })
                    .collect();
                let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
                for (c, y) in col.curves.iter().zip(&ys) {
                    for (f, v) in c.f_hz.iter().zip(y) {
                        if *f >= f_range.0 && *f <= f_range.1 && v.is_finite() {
                            lo = lo.min(*v);
                            hi = hi.max(*v);
                        }
                    }
                }
                if !lo.is_finite() {
                    (lo, hi) = (-1.0, 1.0);
                }
                let pad = 0.05 * (hi - lo).max(1.0);
                let ylabel = if row == 0 {
                    format!("|H| (dB re 1 {})", col.units)
                } else {
                    "phase (deg)".to_string()
                };
                let caption = if row == 0 {
                    col.title.clone()
                } else {
                    String::new()
                };
                let mut chart = ChartBuilder::on(area)
                    .caption(caption, ("sans-serif", 20))
                    .margin(12)
                    .x_label_area_size(40)
                    .y_label_area_size(70)
                    .build_cartesian_2d((f_range.0..f_range.1).log_scale(), (lo - pad)..(hi + pad))
                    .map_err(err)?;
                chart
                    .configure_mesh()
                    .x_desc("frequency (Hz)")
                    .y_desc(ylabel)
                    .label_style(("sans-serif", 14))
                    .draw()
                    .map_err(err)?;
                for (c, y) in col.curves.iter().zip(&ys) {
                    let pts: Vec<(f64, f64)> = c
                        .f_hz
                        .iter()
                        .zip(y)
                        .filter(|(f, v)| **f >= f_range.0 && **f <= f_range.1 && v.is_finite())
                        .map(|(f, v)| (*f, v.clamp(lo - pad, hi + pad)))
                        .collect();
                    let color = c.color;
                    let series = if c.points {
                        chart
                            .draw_series(pts.iter().map(|p| Circle::new(*p, 2, color.filled())))
                            .map_err(err)?
                    } else {
                        // 1 px: plotters joins thicker polylines with miters, and a noisy
                        // FRF's sharp zigzags then throw spikes far past the axes.
                        chart
                            .draw_series(LineSeries::new(pts, color.stroke_width(1)))
                            .map_err(err)?
                    };
                    if row == 0 {
                        series.label(c.label.clone()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3))
                        });
                    }
                }
                if row == 0 {
                    chart
                        .configure_series_labels()
                        .background_style(WHITE.mix(0.85))
                        .border_style(BLACK)
                        .label_font(("sans-serif", 14))
                        .draw()
                        .map_err(err)?;
                }
            }
        }
        root.present().map_err(err)?;
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// One line of an x–y panel.
pub struct Line<'a> {
    pub label: String,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub color: RGBColor,
    pub width: u32,
}

/// Axis scaling of a panel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axes {
    Linear,
    /// Log x, log y (spectra).
    LogLog,
    /// Log x, linear y (response spectra).
    LogX,
}

/// One panel of a figure.
pub struct Panel<'a> {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub axes: Axes,
    /// x range; `None` for the data's.
    pub x_range: Option<(f64, f64)>,
    pub lines: Vec<Line<'a>>,
}

fn data_range(lines: &[Line], xr: (f64, f64), positive: bool, of_x: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for l in lines {
        for (x, v) in l.x.iter().zip(if of_x { l.x } else { l.y }) {
            if *x >= xr.0 && *x <= xr.1 && v.is_finite() && (!positive || *v > 0.0) {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
        }
    }
    if !lo.is_finite() {
        return if positive { (1e-3, 1.0) } else { (-1.0, 1.0) };
    }
    if hi <= lo {
        hi = lo + lo.abs().max(1e-12);
    }
    (lo, hi)
}

macro_rules! draw_panel {
    ($area:expr, $p:expr, $xr:expr, $yr:expr, $x0:expr, $x1:expr, $ylim:expr) => {{
        // plotters does not clip series to the plotting area: clamp to the y axis.
        let ylim: (f64, f64) = $ylim;
        let mut chart = ChartBuilder::on($area)
            .caption($p.title.clone(), ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d($xr, $yr)
            .map_err(err)?;
        let sci = |v: &f64| format!("{v:.0e}");
        let plain = |v: &f64| {
            let t = format!("{v:.3}");
            let t = t.trim_end_matches('0').trim_end_matches('.').to_string();
            if t == "-0" { "0".to_string() } else { t }
        };
        let log_y = $p.axes == Axes::LogLog;
        let xfmt = |v: &f64| {
            if $p.axes == Axes::Linear {
                plain(v)
            } else {
                format!("{v}")
            }
        };
        chart
            .configure_mesh()
            .x_desc($p.x_label.clone())
            .y_desc($p.y_label.clone())
            .x_label_formatter(&xfmt)
            .y_label_formatter(if log_y { &sci } else { &plain })
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        let positive = log_y;
        for l in &$p.lines {
            let pts: Vec<(f64, f64)> =
                l.x.iter()
                    .zip(l.y)
                    .filter(|(x, y)| {
                        **x >= $x0 && **x <= $x1 && y.is_finite() && (!positive || **y > 0.0)
                    })
                    .map(|(x, y)| (*x, y.clamp(ylim.0, ylim.1)))
                    .collect();
            let color = l.color;
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(l.width)))
                .map_err(err)?
                .label(l.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
    }};
}

/// Write a figure of panels stacked in `rows` × `cols` (x–y lines, shared style).
pub fn panels_png(
    path: &Path,
    title: &str,
    (rows, cols): (usize, usize),
    panels: &[Panel],
) -> Result<(), String> {
    ensure_font();
    let tmp = super::temp_path(path, ".png");
    {
        let (rows, cols) = (rows.max(1), cols.max(1));
        let root = BitMapBackend::new(&tmp, (800 * cols as u32, 380 * rows as u32 + 50))
            .into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 26)).map_err(err)?;
        let areas = root.split_evenly((rows, cols));
        for (area, p) in areas.iter().zip(panels) {
            let xr = p.x_range.unwrap_or_else(|| {
                data_range(
                    &p.lines,
                    (f64::NEG_INFINITY, f64::INFINITY),
                    p.axes != Axes::Linear,
                    true,
                )
            });
            let (x0, x1) = xr;
            match p.axes {
                Axes::Linear => {
                    let (lo, hi) = data_range(&p.lines, xr, false, false);
                    let pad = 0.05 * (hi - lo);
                    let yl = (lo - pad, hi + pad);
                    draw_panel!(area, p, x0..x1, yl.0..yl.1, x0, x1, yl);
                }
                Axes::LogX => {
                    let (lo, hi) = data_range(&p.lines, xr, false, false);
                    let pad = 0.05 * (hi - lo);
                    let yl = ((lo - pad).min(0.0), hi + pad);
                    draw_panel!(area, p, (x0..x1).log_scale(), yl.0..yl.1, x0, x1, yl);
                }
                Axes::LogLog => {
                    let (lo, hi) = data_range(&p.lines, xr, true, false);
                    // Nine decades at most: a record's empty band above its Nyquist
                    // frequency must not squash the rest.
                    let lo = lo.max(hi * 1e-9);
                    let yl = (lo * 0.8, hi * 1.25);
                    draw_panel!(
                        area,
                        p,
                        (x0..x1).log_scale(),
                        (yl.0..yl.1).log_scale(),
                        x0,
                        x1,
                        yl
                    );
                }
            }
        }
        root.present().map_err(err)?;
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// One scatter panel: points (x, y).
pub struct Scatter<'a> {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x: &'a [f64],
    pub y: &'a [f64],
}

/// Write scatter panels side by side in `cols` columns (ensembles: a metric against each
/// varied parameter).
pub fn scatter_png(
    path: &Path,
    title: &str,
    cols: usize,
    panels: &[Scatter],
) -> Result<(), String> {
    ensure_font();
    let tmp = super::temp_path(path, ".png");
    {
        let cols = cols.clamp(1, panels.len().max(1));
        let rows = panels.len().div_ceil(cols).max(1);
        let root = BitMapBackend::new(&tmp, (560 * cols as u32, 420 * rows as u32 + 50))
            .into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 24)).map_err(err)?;
        for (area, p) in root.split_evenly((rows, cols)).iter().zip(panels) {
            let fin = |v: &[f64]| {
                let (lo, hi) = v
                    .iter()
                    .filter(|x| x.is_finite())
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                        (a.min(*x), b.max(*x))
                    });
                if lo.is_finite() && hi > lo {
                    let pad = 0.05 * (hi - lo);
                    (lo - pad, hi + pad)
                } else if lo.is_finite() {
                    (lo - 0.5 * lo.abs().max(1e-9), lo + 0.5 * lo.abs().max(1e-9))
                } else {
                    (0.0, 1.0)
                }
            };
            let (x0, x1) = fin(p.x);
            let (y0, y1) = fin(p.y);
            let (y0, y1) = (y0.min(0.0), y1);
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(p.x_label.as_str())
                .y_desc(p.y_label.as_str())
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            let pts: Vec<(f64, f64)> =
                p.x.iter()
                    .zip(p.y)
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .map(|(x, y)| (*x, *y))
                    .collect();
            chart
                .draw_series(pts.iter().map(|q| Circle::new(*q, 3, BLUE.filled())))
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Bode plot renders to a non-blank PNG without system fonts.
    #[test]
    fn bode_png_is_written_and_not_blank() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("b.png");
        let f: Vec<f64> = (1..200).map(|i| i as f64 * 0.5).collect();
        let h: Vec<Complex64> = f
            .iter()
            .map(|&x| 1.0 / Complex64::new(1.0, x / 10.0))
            .collect();
        let col = BodeColumn {
            title: "test".into(),
            units: "1".into(),
            curves: vec![Curve {
                label: "lag".into(),
                f_hz: &f,
                h: &h,
                color: BLUE,
                points: false,
            }],
        };
        bode_png(&p, "t", (0.5, 100.0), &[col]).expect("png");
        let bytes = std::fs::read(&p).expect("read");
        assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    }
}
