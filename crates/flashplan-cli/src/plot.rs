//! PNG figures with plotters; text uses the DejaVu Sans font shipped in assets/fonts (no
//! system font lookup, so plots render on a bare machine).
use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
        // Registering can only fail on a malformed font, which is embedded and tested.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// Quartiles of log10 of the data: box and whiskers (1.5 IQR) are drawn in log space, where
/// latency distributions are roughly symmetric.
fn log_quartiles(v: &[f64]) -> Quartiles {
    let logs: Vec<f64> = v.iter().map(|x| x.max(1e-3).log10()).collect();
    Quartiles::new(&logs)
}

/// A log-scale box plot of latencies (us) per named group, like the paper's Fig. 4.
pub fn latency_boxplot(path: &Path, title: &str, groups: &[(String, Vec<f64>)]) -> Result<(), String> {
    register_font();
    let groups: Vec<&(String, Vec<f64>)> = groups.iter().filter(|(_, v)| !v.is_empty()).collect();
    if groups.is_empty() {
        return Err("no latencies to plot".into());
    }
    let all = groups.iter().flat_map(|(_, v)| v.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    let (lo, hi) = ((lo * 0.5).max(1e-3).log10().floor() as f32, (hi * 2.0).log10().ceil() as f32);
    let names: Vec<String> = groups.iter().map(|(n, _)| n.clone()).collect();
    let root = BitMapBackend::new(path, ((220 + 110 * names.len() as u32).max(720), 620)).into_drawing_area();
    let err = |e: DrawingAreaErrorKind<_>| format!("plot {}: {e}", path.display());
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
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
    chart
        .draw_series(groups.iter().map(|(name, v)| {
            Boxplot::new_vertical(SegmentValue::CenterOf(name), &log_quartiles(v))
                .width(40)
                .whisker_width(0.6)
                .style(BLUE)
        }))
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}
