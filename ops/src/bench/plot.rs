//! The benchmark's figure: every distribution on a log-percentile axis beside its floor,
//! drawn with the research tools' plotting helpers (the same font and palette as the paper's
//! figures).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use research::figures::{
    figure_error, init_font, number_label, percentile_label, write_png, DrawResult, PALETTE,
};

use super::{Figure, FREE_STATE_AGE};

/// The benchmark's distributions on a log-percentile axis (x: 1/(1−q), labelled as the
/// percentile; y: latency in µs, log): tails show as they are, and each figure sits beside its
/// floor (floors dashed, in the colour of the figure judged against them).
pub fn write_latency(png: &Path, figures: &[Figure]) -> research::Result<()> {
    init_font()?;
    write_png(png, (1200, 750), |area| {
        latency_figure(area, figures).map_err(|e| figure_error(png, e))
    })
}

fn latency_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    figures: &[Figure],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    // State age is set by the trigger's phase (~500 µs by design), not a latency: table only.
    let figures: Vec<&Figure> = figures.iter().filter(|f| f.key != FREE_STATE_AGE).collect();
    let curves: Vec<Vec<(f64, f64)>> = figures
        .iter()
        .map(|f| {
            timing::export::quantile_points(&f.histogram)
                .into_iter()
                // From the 10th percentile: the minimum would stretch the axis for nothing.
                .filter(|(q, _)| (0.1..1.0).contains(q))
                .map(|(q, v)| (1.0 / (1.0 - q), (v as f64 / 1000.0).max(0.05)))
                .collect()
        })
        .collect();
    let xmax = curves
        .iter()
        .flat_map(|c| c.iter().map(|p| p.0))
        .fold(10.0f64, f64::max);
    // Whole decades, so the last tick is drawn and labelled.
    let xmax = 10f64.powf(xmax.log10().ceil());
    let ys = curves.iter().flat_map(|c| c.iter().map(|p| p.1));
    let (ylo, yhi) = ys.fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    let (ylo, yhi) = if ylo.is_finite() {
        (
            10f64.powf(ylo.log10().floor()),
            10f64.powf(yhi.log10().ceil()),
        )
    } else {
        (0.1, 1000.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Latency distributions beside their floors",
            ("sans-serif", 24),
        )
        .margin(14)
        .margin_right(50)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((1.0..xmax).log_scale(), (ylo..yhi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency (µs)")
        .x_label_formatter(&|x| percentile_label(*x))
        .y_label_formatter(&|y| number_label(*y))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    let colour_of = |i: usize| -> RGBColor {
        let f = &figures[i];
        // A floor takes the colour of the first figure judged against it.
        let owner = figures
            .iter()
            .position(|g| g.floor == Some(f.key))
            .unwrap_or(i);
        PALETTE[owner % PALETTE.len()]
    };
    for (i, (f, pts)) in figures.iter().copied().zip(&curves).enumerate() {
        let color = colour_of(i);
        let floor = figures.iter().any(|g| g.floor == Some(f.key));
        let label = format!(
            "{} (p99 {:.1} µs)",
            f.title,
            f.histogram.value_at_quantile(0.99) as f64 / 1000.0
        );
        if floor {
            chart
                .draw_series(DashedLineSeries::new(
                    pts.clone(),
                    8,
                    5,
                    color.stroke_width(2),
                ))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(1))
                });
        } else {
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(3)))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                });
        }
    }
    // The curves rise to the right: the upper left is clear of them.
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}
