//! PNG figures with plotters; text uses the DejaVu Sans font shipped in assets/fonts (no
//! system font lookup, so plots render on a bare machine).
use crate::error::CliResult;
use std::ops::Range;
use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

mod latency;

pub use latency::{latency_boxplot, latency_boxplot_panels, latency_tail, LatencyGroup};

static FONT: Once = Once::new();

/// Writes the figure drawn into the temporary file `tmp` and renames it over `path`, so a
/// killed run never leaves a truncated PNG.
fn finish(root: DrawingArea<BitMapBackend, Shift>, tmp: &Path, path: &Path) -> CliResult<()> {
    root.present().map_err(|e| format!("plot {}: {e}", path.display()))?;
    drop(root);
    Ok(flashplan_scene::io::commit(tmp, path).map_err(|e| format!("cannot write {}: {e}", path.display()))?)
}

/// Registers the shipped font with plotters once.
fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");
        // Registering can only fail on a malformed font, which is embedded and tested.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// Several named series over a shared x axis, drawn as lines in one panel.
pub struct Panel<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<(String, Vec<(f64, f64)>)>,
    /// Markers (x, y) drawn as circles, e.g. goal values.
    pub markers: Vec<(f64, f64)>,
}

/// Panels stacked vertically in one PNG.
pub fn line_panels(path: &Path, panels: &[Panel]) -> CliResult<()> {
    register_font();
    let tmp = flashplan_scene::io::temporary_beside(path);
    let root = BitMapBackend::new(&tmp, (900, 380 * panels.len() as u32)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let pts = panel.series.iter().flat_map(|(_, s)| s.iter()).chain(panel.markers.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            continue;
        }
        let pad = 0.05 * (y1 - y0).max(1e-9);
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
            .map_err(err)?;
        chart.configure_mesh().x_desc(panel.x_label).y_desc(panel.y_label).draw().map_err(err)?;
        for (k, (name, s)) in panel.series.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            chart
                .draw_series(LineSeries::new(s.iter().copied(), color.stroke_width(2)))
                .map_err(err)?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        }
        chart.draw_series(panel.markers.iter().map(|&(x, y)| Circle::new((x, y), 5, BLACK.filled()))).map_err(err)?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
    }
    finish(root, &tmp, path)
}

/// A heat map of `values` on a regular grid (None = no value, drawn grey), with a colour bar
/// legend in the title range.
pub fn heat_map(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    x_range: (f64, f64),
    y_range: (f64, f64),
    grid: &[Vec<Option<f64>>],
) -> CliResult<()> {
    register_font();
    let values: Vec<f64> = grid.iter().flatten().flatten().copied().collect();
    if values.is_empty() {
        return Err("no values to plot".into());
    }
    let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let tmp = flashplan_scene::io::temporary_beside(path);
    let root = BitMapBackend::new(&tmp, (760, 700)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(err)?;
    let caption = format!("{title} (min {lo:.0}, max {hi:.0})");
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 17))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
        .map_err(err)?;
    chart.configure_mesh().x_desc(x_label).y_desc(y_label).disable_mesh().draw().map_err(err)?;
    let ny = grid.len();
    let nx = grid.first().map_or(0, |r| r.len());
    let dx = (x_range.1 - x_range.0) / nx as f64;
    let dy = (y_range.1 - y_range.0) / ny as f64;
    chart
        .draw_series(grid.iter().enumerate().flat_map(|(j, row)| {
            row.iter().enumerate().map(move |(i, v)| {
                let color = match v {
                    // Log colour scale: latency spans decades.
                    Some(v) => {
                        let t = if hi > lo {
                            (v.max(1e-9).ln() - lo.max(1e-9).ln()) / (hi.ln() - lo.max(1e-9).ln())
                        } else {
                            0.0
                        };
                        ViridisRGB::get_color(t.clamp(0.0, 1.0))
                    }
                    None => RGBColor(220, 220, 220),
                };
                let (x, y) = (x_range.0 + i as f64 * dx, y_range.0 + j as f64 * dy);
                Rectangle::new([(x, y), (x + dx, y + dy)], color.filled())
            })
        }))
        .map_err(err)?;
    finish(root, &tmp, path)
}

/// Paths drawn in two projections (top x-y, side x-z) with boxes as rectangles.
pub fn path_projections(
    path: &Path,
    title: &str,
    boxes: &[([f64; 3], [f64; 3])],
    paths: &[(String, Vec<[f64; 3]>)],
) -> CliResult<()> {
    register_font();
    let tmp = flashplan_scene::io::temporary_beside(path);
    let root = BitMapBackend::new(&tmp, (1100, 520)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(err)?;
    let halves = root.split_evenly((1, 2));
    for (half, (a, b, name)) in halves.iter().zip([(0usize, 1usize, "top view (x, y)"), (0, 2, "side view (x, z)")]) {
        // Everything drawn, at one scale on both axes (the plot area is ~478 x 400 px):
        // fixed ranges had cut paths that left them and drawn them along the frame.
        let corners = boxes.iter().flat_map(|(lo, hi)| [(lo[a], lo[b]), (hi[a], hi[b])]);
        let drawn = paths.iter().flat_map(|(_, pts)| pts.iter().map(|p| (p[a], p[b])));
        let base = std::iter::once((0.0, 0.0)); // the robot's base
        let (x_range, y_range) = fitted_ranges(corners.chain(drawn).chain(base), 478.0 / 400.0);
        let mut chart = ChartBuilder::on(half)
            .caption(name, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x_range, y_range)
            .map_err(err)?;
        chart.configure_mesh().x_desc("x (m)").y_desc(if b == 1 { "y (m)" } else { "z (m)" }).draw().map_err(err)?;
        chart
            .draw_series(boxes.iter().map(|(lo, hi)| {
                Rectangle::new([(lo[a], lo[b]), (hi[a], hi[b])], RGBColor(200, 80, 80).mix(0.35).filled())
            }))
            .map_err(err)?;
        for (k, (label, pts)) in paths.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            chart
                .draw_series(LineSeries::new(pts.iter().map(|p| (p[a], p[b])), color.stroke_width(2)))
                .map_err(err)?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            if let (Some(s), Some(e)) = (pts.first(), pts.last()) {
                chart
                    .draw_series([
                        Circle::new((s[a], s[b]), 5, color.filled()),
                        Circle::new((e[a], e[b]), 5, BLACK.filled()),
                    ])
                    .map_err(err)?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(err)?;
    }
    drop(halves);
    finish(root, &tmp, path)
}

/// Ranges holding every point with a 5 % margin (at least 0.1 m across), the shorter side
/// widened about its centre so that one metre is as long on both axes of a plot area of
/// width / height `aspect`.
fn fitted_ranges(points: impl Iterator<Item = (f64, f64)>, aspect: f64) -> (Range<f64>, Range<f64>) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        (lo[0], hi[0], lo[1], hi[1]) = (lo[0].min(x), hi[0].max(x), lo[1].min(y), hi[1].max(y));
    }
    if lo[0] > hi[0] {
        (lo, hi) = ([-1.0; 2], [1.0; 2]); // nothing to draw
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let mut span = [((hi[0] - lo[0]) * 1.1).max(0.1), ((hi[1] - lo[1]) * 1.1).max(0.1)];
    if span[0] < span[1] * aspect {
        span[0] = span[1] * aspect;
    } else {
        span[1] = span[0] / aspect;
    }
    let range = |i: usize| centre[i] - span[i] / 2.0..centre[i] + span[i] / 2.0;
    (range(0), range(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitted_ranges_hold_every_point_at_one_scale() {
        let pts = [(-0.7, 0.2), (0.9, -0.1), (0.1, 1.25), (f64::NAN, 9.0)];
        for aspect in [0.5, 1.0, 1.2, 3.0] {
            let (x, y) = fitted_ranges(pts.iter().copied(), aspect);
            for &(px, py) in &pts[..3] {
                assert!(x.contains(&px) && y.contains(&py), "({px}, {py}) outside {x:?} x {y:?}");
            }
            assert!(!y.contains(&9.0), "a point with a NaN coordinate is left out");
            let ratio = (x.end - x.start) / (y.end - y.start);
            assert!((ratio - aspect).abs() < 1e-9, "aspect {aspect}: {ratio}");
            assert!(x.end - x.start >= 1.6 * 1.1 - 1e-9 && y.end - y.start >= 1.15 * 1.1 - 1e-9, "5 % margins");
        }
        let (x, y) = fitted_ranges(std::iter::once((0.3, 0.4)), 1.0);
        assert!((x.end - x.start - 0.1).abs() < 1e-12 && x.contains(&0.3) && y.contains(&0.4), "one point");
    }
}
