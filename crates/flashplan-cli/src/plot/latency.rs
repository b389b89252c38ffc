//! Latency plots: log-scale box plots (one panel or a grid of them) and tail curves.
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{finish, register_font};
use crate::error::CliResult;

/// Tukey's box of log10 of the data (latency distributions are roughly symmetric there): the
/// quartiles, whiskers at the most extreme data within 1.5 IQR of the box, and the p99 and the
/// maximum, which are what a latency's tail is judged by.
struct LogBox {
    whisker_low: f64,
    q1: f64,
    median: f64,
    q3: f64,
    whisker_high: f64,
    p99: f64,
    max: f64,
}

impl LogBox {
    fn of(v: &[f64]) -> LogBox {
        let mut logs: Vec<f64> = v.iter().map(|x| x.max(1e-3).log10()).collect();
        logs.sort_by(f64::total_cmp);
        let at = |p: f64| {
            let rank = p * (logs.len() - 1) as f64;
            let (i, f) = (rank.floor() as usize, rank.fract());
            logs[i] + (logs[(i + 1).min(logs.len() - 1)] - logs[i]) * f
        };
        let (q1, median, q3) = (at(0.25), at(0.5), at(0.75));
        let (low_fence, high_fence) = (q1 - 1.5 * (q3 - q1), q3 + 1.5 * (q3 - q1));
        let whisker_low = logs.iter().copied().find(|&x| x >= low_fence).unwrap_or(q1);
        let whisker_high = logs.iter().rev().copied().find(|&x| x <= high_fence).unwrap_or(q3);
        LogBox { whisker_low, q1, median, q3, whisker_high, p99: at(0.99), max: logs[logs.len() - 1] }
    }
}

/// A named set of latencies (us).
pub type LatencyGroup = (String, Vec<f64>);

/// The groups with latencies to plot, and the smallest and largest latency over them.
fn latency_groups(groups: &[LatencyGroup]) -> CliResult<(Vec<&LatencyGroup>, f64, f64)> {
    let groups: Vec<&LatencyGroup> = groups.iter().filter(|(_, v)| !v.is_empty()).collect();
    if groups.is_empty() {
        return Err("no latencies to plot".into());
    }
    let all = groups.iter().flat_map(|(_, v)| v.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    Ok((groups, lo, hi))
}

/// A log-scale box plot of latencies (us) per named group, like the paper's Fig. 4: box =
/// quartiles, whiskers = the most extreme answers within 1.5 IQR, red tick = p99, cross = max.
pub fn latency_boxplot(path: &Path, title: &str, groups: &[(String, Vec<f64>)]) -> CliResult<()> {
    let width = (220 + 110 * groups.len() as u32).max(720);
    latency_boxplot_panels(path, &[(title.to_string(), groups.to_vec())], (width, 620), 1)
}

/// [`latency_boxplot`] for several named sets of groups, one panel each, `columns` panels to a
/// row, each `panel` pixels (e.g. one panel per MotionBenchMaker family).
pub fn latency_boxplot_panels(
    path: &Path,
    panels: &[(String, Vec<LatencyGroup>)],
    panel: (u32, u32),
    columns: usize,
) -> CliResult<()> {
    register_font();
    let rows = panels.len().div_ceil(columns.max(1));
    let size = (panel.0 * columns.min(panels.len()).max(1) as u32, panel.1 * rows.max(1) as u32);
    let tmp = flashplan_scene::io::temporary_beside(path);
    let root = BitMapBackend::new(&tmp, size).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((rows.max(1), columns.min(panels.len()).max(1)));
    for ((title, groups), area) in panels.iter().zip(&areas) {
        boxplot_panel(&root, area, title, groups).map_err(|e| format!("plot {}: {e}", path.display()))?;
    }
    finish(root, &tmp, path)
}

/// One box-plot panel drawn in `area` (the marks in `root`'s pixels, where the chart puts them).
fn boxplot_panel(
    root: &DrawingArea<BitMapBackend, Shift>,
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    groups: &[(String, Vec<f64>)],
) -> CliResult<()> {
    let (groups, lo, hi) = latency_groups(groups)?;
    let (lo, hi) = ((lo * 0.5).max(1e-3).log10().floor() as f32, (hi * 2.0).log10().ceil() as f32);
    let names: Vec<String> = groups.iter().map(|(n, _)| n.clone()).collect();
    let err = |e: DrawingAreaErrorKind<_>| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(names.as_slice().into_segmented(), lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .y_desc("planning time (us, log scale)")
        .y_labels((hi - lo) as usize + 1)
        .y_label_formatter(&|y| format!("{}", 10f64.powf(*y as f64).round()))
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(s) | SegmentValue::Exact(s) => s.to_string(),
            SegmentValue::Last => String::new(),
        })
        .x_label_style(("sans-serif", 15))
        .y_label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    // Drawn in pixels at the chart's own positions: plotters' box plot puts its whiskers at
    // the 1.5 IQR fences even where no answer lies (past the deadline, below 1 us).
    for (name, v) in &groups {
        let b = LogBox::of(v);
        let at = |y: f64| chart.backend_coord(&(SegmentValue::CenterOf(name), y as f32));
        let (x, _) = at(b.median);
        let y = |v: f64| at(v).1;
        let (half, cap) = (20, 12);
        let line = |points: Vec<(i32, i32)>, color: RGBColor, width: u32| {
            root.draw(&PathElement::new(points, color.stroke_width(width)))
        };
        root.draw(&Rectangle::new([(x - half, y(b.q3)), (x + half, y(b.q1))], BLUE.stroke_width(1))).map_err(err)?;
        line(vec![(x - half, y(b.median)), (x + half, y(b.median))], BLUE, 2).map_err(err)?;
        for (from, to) in [(b.q3, b.whisker_high), (b.q1, b.whisker_low)] {
            line(vec![(x, y(from)), (x, y(to))], BLUE, 1).map_err(err)?;
            line(vec![(x - cap, y(to)), (x + cap, y(to))], BLUE, 1).map_err(err)?;
        }
        line(vec![(x - half - 6, y(b.p99)), (x + half + 6, y(b.p99))], RED, 2).map_err(err)?;
        root.draw(&Cross::new((x, y(b.max)), 5, BLACK.stroke_width(2))).map_err(err)?;
    }
    area.draw(&Text::new(
        "box: quartiles; whiskers: 1.5 IQR; red: p99; x: max",
        (110, 46),
        ("sans-serif", 13).into_font().color(&BLACK),
    ))
    .map_err(err)?;
    Ok(())
}

/// The share of answers slower than t against t (both log scale), one line per named group:
/// where two latency distributions differ in their tails (the p99 is where a line crosses the
/// dashed 1 % line).
pub fn latency_tail(path: &Path, title: &str, groups: &[(String, Vec<f64>)]) -> CliResult<()> {
    register_font();
    let (groups, lo, hi) = latency_groups(groups)?;
    let (lo, hi) = (10f64.powf((lo.max(1e-3)).log10().floor()), 10f64.powf((hi * 1.5).log10().ceil()));
    let n_max = groups.iter().map(|(_, v)| v.len()).max().unwrap_or(1);
    let share_lo = 10f64.powf((1.0 / n_max as f64).log10().floor());
    let tmp = flashplan_scene::io::temporary_beside(path);
    let root = BitMapBackend::new(&tmp, (900, 620)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((lo..hi).log_scale(), (share_lo..1.0).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("answer time t (us, log scale)")
        .y_desc("share of answers slower than t (log scale)")
        .x_label_formatter(&|x| format!("{}", x.round()))
        .y_label_formatter(&|y| format!("{y:e}"))
        .draw()
        .map_err(err)?;
    let p99_style = BLACK.stroke_width(2);
    chart
        .draw_series(DashedLineSeries::new([(lo, 0.01), (hi, 0.01)], 8, 6, p99_style))
        .map_err(err)?
        .label("1 % (a line crosses it at its p99)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], p99_style));
    for (k, (name, v)) in groups.iter().enumerate() {
        let mut sorted = v.clone();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len() as f64;
        // A step down at every answer: the share slower than t just below and at it.
        let steps = sorted.iter().enumerate().flat_map(|(i, &t)| {
            let t = t.max(lo);
            [(t, (n - i as f64) / n), (t, ((n - i as f64 - 1.0) / n).max(share_lo))]
        });
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(steps, color.stroke_width(2)))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    finish(root, &tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_whiskers_end_at_answers_and_the_tail_markers_are_the_p99_and_the_max() {
        // 1..=100 us and one 2 ms answer. In log space the fences (1.5 IQR) lie at ~5.2 us
        // and ~380 us, so the whiskers end at the answers nearest inside them: 6 and 100 us.
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        v.push(2000.0);
        let b = LogBox::of(&v);
        let within = |x: f64| v.iter().any(|&t| (t.log10() - x).abs() < 1e-12);
        assert!(within(b.whisker_low) && within(b.whisker_high), "whiskers at answers");
        assert!((b.whisker_low - 6f64.log10()).abs() < 1e-12, "1-5 us lie past the lower fence");
        assert!((b.whisker_high - 100f64.log10()).abs() < 1e-12, "2 ms lies past the upper fence");
        assert!((b.max - 2000f64.log10()).abs() < 1e-12);
        assert!(b.q1 < b.median && b.median < b.q3 && b.q3 < b.p99 && b.p99 < b.max);
        // The p99 of 101 answers is the 100th (rank 0.99 x 100), not the 2 ms one.
        assert!((b.p99 - 100f64.log10()).abs() < 1e-12, "{}", b.p99);
    }
}
