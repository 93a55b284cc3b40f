//! Figures as the paper's Figs. 8–13, drawn with plotters into PNG and SVG with an embedded
//! font (DejaVu Sans, `assets/`), so they render with no display and no system fonts.

use std::path::Path;

use engine::Sample;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::files::write_via;
use crate::{ResearchError, Result};

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font once.
pub fn init_font() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ResearchError::invalid(
            "figures",
            "the embedded font could not be loaded",
        ))
    }
}

/// Draws a `size` PNG at `path` (atomically): `draw` renders into an RGB buffer, which the
/// `png` crate encodes (no image library to build for it).
pub fn write_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    draw(BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area())?;
    let mut bytes = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut bytes, size.0, size.1);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut w = encoder.write_header().map_err(|e| figure_error(path, e))?;
        w.write_image_data(&rgb)
            .map_err(|e| figure_error(path, e))?;
    }
    crate::files::write_atomically(path, &bytes)
}

/// One controller's run, as the figures need it.
pub struct Series<'a> {
    pub label: String,
    pub fractional: bool,
    pub samples: &'a [Sample],
    /// End-effector path, metres.
    pub path: Vec<(f64, f64)>,
}

impl<'a> Series<'a> {
    /// Controller `c`'s run `samples` on an arm of `plant`'s links (for the path).
    pub fn of_run(c: control::ControllerId, samples: &'a [Sample], plant: &arm::ArmParams) -> Self {
        Series {
            label: c.paper_name().to_string(),
            fractional: c.is_fractional(),
            samples,
            path: samples
                .iter()
                .map(|s| arm::kinematics::end_effector(plant, &s.q))
                .collect(),
        }
    }
}

/// The colours of the series, in order.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Keeps every sample of the first half second (the transients) and every 10th after.
fn thin<T: Copy>(v: &[T], t: impl Fn(&T) -> f64) -> Vec<T> {
    v.iter()
        .enumerate()
        .filter(|(i, s)| t(s) < 0.5 || i % 10 == 0)
        .map(|(_, s)| *s)
        .collect()
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// What a drawing function returns.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A captioned panel with labelled axes, in the report's style.
#[allow(clippy::too_many_arguments)]
fn panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(8)
        // Room for the last x tick's label ("10") beyond the plotting area.
        .margin_right(24)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|v| number_label(*v))
        .y_label_formatter(&|v| number_label(*v))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    Ok(chart)
}

fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    series: &[Series],
    value: impl Fn(&Sample) -> f64,
    reference: Option<&dyn Fn(&Sample) -> f64>,
    y_clip: Option<(f64, f64)>,
) -> DrawResult<DB> {
    let mut all: Vec<f64> = series
        .iter()
        .flat_map(|s| s.samples.iter().map(&value))
        .collect();
    if let Some(r) = reference {
        all.extend(series.iter().flat_map(|s| s.samples.iter().map(r)));
    }
    let (mut lo, mut hi) = if reference.is_none() {
        robust_range(series, &value)
    } else {
        range(all.into_iter())
    };
    if let Some((a, b)) = y_clip {
        lo = lo.max(a);
        hi = hi.min(b);
    }
    let mut chart = panel(area, title, (0.0, 10.0), (lo, hi), "t (s)", y_desc)?;
    if let (Some(r), Some(first)) = (reference, series.first()) {
        let pts: Vec<(f64, f64)> = thin(first.samples, |s| s.t)
            .iter()
            .map(|s| (s.t, r(s)))
            .collect();
        chart.draw_series(LineSeries::new(pts, BLACK.stroke_width(3)))?;
    }
    for (i, s) in drawing_order(series) {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = thin(s.samples, |s| s.t)
            .iter()
            .map(|p| (p.t, value(p)))
            .filter(|(_, v)| v.is_finite())
            .map(|(t, v)| (t, v.clamp(lo, hi)))
            .collect();
        let style = if s.fractional {
            color.stroke_width(2)
        } else {
            color.stroke_width(1)
        };
        chart.draw_series(segments(pts, style))?;
    }
    Ok(())
}

/// A polyline as separate two-point segments when it is thicker than one pixel: plotters
/// joins thick segments with mitres, and at the sharp corners of a chattering signal those
/// run far outside the panel.
fn segments<C: Clone + 'static>(
    pts: Vec<C>,
    style: ShapeStyle,
) -> Box<dyn Iterator<Item = PathElement<C>>> {
    if style.stroke_width <= 1 {
        return Box::new(std::iter::once(PathElement::new(pts, style)));
    }
    let segs: Vec<Vec<C>> = pts.windows(2).map(|w| w.to_vec()).collect();
    Box::new(segs.into_iter().map(move |w| PathElement::new(w, style)))
}

fn path_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    series: &[Series],
    desired: &[(f64, f64)],
) -> DrawResult<DB> {
    let (xl, xh) = range(
        desired
            .iter()
            .map(|p| p.0)
            .chain(series.iter().flat_map(|s| s.path.iter().map(|p| p.0))),
    );
    let (yl, yh) = range(
        desired
            .iter()
            .map(|p| p.1)
            .chain(series.iter().flat_map(|s| s.path.iter().map(|p| p.1))),
    );
    let (xl, xh, yl, yh) = (xl.max(-1.5), xh.min(1.5), yl.max(-1.5), yh.min(1.5));
    let mut chart = panel(
        area,
        "(j) end-effector path",
        (xl, xh),
        (yl, yh),
        "x (m)",
        "y (m)",
    )?;
    chart.draw_series(LineSeries::new(desired.to_vec(), BLACK.stroke_width(3)))?;
    for (i, s) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = thin(&s.path, |_| 1.0)
            .into_iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .map(|(x, y)| (x.clamp(xl, xh), y.clamp(yl, yh)))
            .collect();
        chart.draw_series(segments(
            pts,
            color.stroke_width(if s.fractional { 2 } else { 1 }),
        ))?;
    }
    Ok(())
}

/// Integer-order (thin) lines first, the fractional-order (thick) ones on top, each with its
/// index in the legend's colours.
fn drawing_order<'s, 'a>(series: &'s [Series<'a>]) -> Vec<(usize, &'s Series<'a>)> {
    let mut v: Vec<(usize, &Series)> = series.iter().enumerate().collect();
    v.sort_by_key(|(_, s)| s.fractional);
    v
}

/// A symmetric range that holds three quarters of the series whole (each by its 99.5th
/// percentile of |v|): one or two chattering controllers run off the panel instead of
/// flattening the other six into a line at zero.
fn robust_range(series: &[Series], value: &dyn Fn(&Sample) -> f64) -> (f64, f64) {
    let mut bounds: Vec<f64> = series
        .iter()
        .filter_map(|s| {
            let mut v: Vec<f64> = s
                .samples
                .iter()
                .map(|p| value(p).abs())
                .filter(|v| v.is_finite())
                .collect();
            if v.is_empty() {
                return None;
            }
            v.sort_by(f64::total_cmp);
            Some(v[((v.len() - 1) as f64 * 0.995) as usize])
        })
        .collect();
    if bounds.is_empty() {
        return (-1.0, 1.0);
    }
    bounds.sort_by(f64::total_cmp);
    let b = bounds[((bounds.len() - 1) as f64 * 0.75) as usize].max(1e-6) * 1.1;
    (-b, b)
}

/// |e_j| of every series on a log axis: where the θ panels show every line on the desired one,
/// this shows which controller tracks better, by how many decades.
fn error_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    j: usize,
    series: &[Series],
) -> DrawResult<DB> {
    const FLOOR: f64 = 1e-9;
    let mut all: Vec<f64> = series
        .iter()
        .flat_map(|s| s.samples.iter().map(|p| p.e[j].abs()))
        .filter(|v| v.is_finite())
        .collect();
    all.sort_by(f64::total_cmp);
    let (lo, hi) = if all.is_empty() {
        (FLOOR, 1.0)
    } else {
        let lo = all[(all.len() - 1) / 200].max(FLOOR);
        let hi = all[all.len() - 1].max(lo * 10.0);
        (
            10f64.powf(lo.log10().floor()),
            10f64.powf(hi.log10().ceil()),
        )
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(8)
        .margin_right(24)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..10f64, (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(format!("|e{}| (rad)", j + 1))
        .x_label_formatter(&|v| number_label(*v))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for (i, s) in drawing_order(series) {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = thin(s.samples, |s| s.t)
            .iter()
            .map(|p| (p.t, p.e[j].abs()))
            .filter(|(_, v)| v.is_finite())
            .map(|(t, v)| (t, v.clamp(lo, hi)))
            .collect();
        chart.draw_series(segments(
            pts,
            color.stroke_width(if s.fractional { 2 } else { 1 }),
        ))?;
    }
    Ok(())
}

fn scenario_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    series: &[Series],
    desired: &[(f64, f64)],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(70);
    top.titled(title, ("sans-serif", 28))?;
    // One row per joint: angle, |error| (log), torque; then the path and the legend.
    let panels = body.split_evenly((4, 3));
    let joint = |j: usize| move |s: &Sample| s.q[j];
    let refj = |j: usize| move |s: &Sample| s.theta_r[j];
    let letters = ["a", "b", "c", "d", "e", "f", "g", "h", "i"];
    for j in 0..3 {
        let r = refj(j);
        time_panel(
            &panels[3 * j],
            &format!("({}) θ{} desired and actual", letters[3 * j], j + 1),
            &format!("θ{} (rad)", j + 1),
            series,
            joint(j),
            Some(&r),
            Some((-10.0, 10.0)),
        )?;
        error_panel(
            &panels[3 * j + 1],
            &format!("({}) tracking error |e{}|", letters[3 * j + 1], j + 1),
            j,
            series,
        )?;
        time_panel(
            &panels[3 * j + 2],
            &format!("({}) torque τ{}", letters[3 * j + 2], j + 1),
            &format!("τ{} (N·m)", j + 1),
            series,
            move |s: &Sample| s.tau[j],
            None,
            Some((-200.0, 200.0)),
        )?;
    }
    path_panel(&panels[9], series, desired)?;
    // The legend has panels of its own, off the data.
    let (names, notes) = (&panels[10], &panels[11]);
    names.draw(&Text::new(
        "controllers".to_string(),
        (30, 24),
        ("sans-serif", 20),
    ))?;
    names.draw(&PathElement::new(
        vec![(30, 58), (70, 58)],
        BLACK.stroke_width(3),
    ))?;
    names.draw(&Text::new(
        "desired".to_string(),
        (80, 50),
        ("sans-serif", 17),
    ))?;
    for (i, s) in series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let y = 88 + 30 * i as i32;
        names.draw(&PathElement::new(
            vec![(30, y), (70, y)],
            color.stroke_width(if s.fractional { 3 } else { 1 }),
        ))?;
        names.draw(&Text::new(s.label.clone(), (80, y - 8), ("sans-serif", 17)))?;
    }
    let lines = [
        "black: desired trajectory",
        "thick lines: fractional-order controllers",
        "thin lines: integer-order twins",
        "|e| on a log scale: decades apart",
        "torque axes hold 6 of 8 controllers whole:",
        "a chattering set runs off the panel",
        "divergent runs end where they diverged",
    ];
    for (i, l) in lines.iter().enumerate() {
        notes.draw(&Text::new(
            l.to_string(),
            (20, 30 + 30 * i as i32),
            ("sans-serif", 17),
        ))?;
    }
    root.present()?;
    Ok(())
}

/// Writes `stem.png` and `stem.svg` for one scenario.
pub fn write_scenario(
    dir: &Path,
    stem: &str,
    title: &str,
    series: &[Series],
    desired: &[(f64, f64)],
) -> Result<()> {
    init_font()?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    // The two drawings are independent: one per core when there is one.
    let (a, b) = rayon::join(
        || {
            write_png(&png, (2100, 2000), |area| {
                scenario_figure(area, title, series, desired).map_err(|e| figure_error(&png, e))
            })
        },
        || {
            write_via(&svg, |tmp| {
                scenario_figure(
                    SVGBackend::new(tmp, (2100, 2000)).into_drawing_area(),
                    title,
                    series,
                    desired,
                )
                .map_err(|e| figure_error(&svg, e))
            })
        },
    );
    a.and(b)
}

/// A drawing error of the figure at `path`.
pub fn figure_error(path: &Path, e: impl std::fmt::Debug) -> ResearchError {
    ResearchError::Figure {
        path: path.to_path_buf(),
        message: format!("{e:?}"),
    }
}

fn convergence_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    histories: &[(String, Vec<f64>)],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let n = histories
        .iter()
        .map(|h| h.1.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let (lo, hi) = range(
        histories
            .iter()
            .flat_map(|h| h.1.iter().map(|v| v.max(1e-12).log10())),
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "MVPA convergence: best score per fixture (log10)",
            ("sans-serif", 24),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(1f64..n as f64, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("fixture")
        .y_desc("log10(best score)")
        .x_label_formatter(&|v| number_label(*v))
        .y_label_formatter(&|v| number_label(*v))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    for (i, (label, h)) in histories.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts: Vec<(f64, f64)> = h
            .iter()
            .enumerate()
            .map(|(k, v)| ((k + 1) as f64, v.max(1e-12).log10()))
            .collect();
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
            .label(label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    root.present()?;
    Ok(())
}

/// Writes `convergence.png` and `convergence.svg` from the tuners' histories.
pub fn write_convergence(dir: &Path, histories: &[(String, Vec<f64>)]) -> Result<()> {
    init_font()?;
    let png = dir.join("convergence.png");
    let svg = dir.join("convergence.svg");
    write_png(&png, (1200, 700), |area| {
        convergence_figure(area, histories).map_err(|e| figure_error(&png, e))
    })?;
    write_via(&svg, |tmp| {
        convergence_figure(
            SVGBackend::new(tmp, (1200, 700)).into_drawing_area(),
            histories,
        )
        .map_err(|e| figure_error(&svg, e))
    })
}

/// Writes a sweep's PNG: for a grid, log10 ITSE against the parameter, one line per controller
/// (fractional-order solid and thick, integer-order thin; divergent points leave gaps); for
/// Monte Carlo, each controller's distribution of log10 ITSE (empirical CDF; divergent runs
/// keep the curve below 1).
pub fn write_sweep(png: &Path, result: &crate::sweep::SweepResult) -> Result<()> {
    init_font()?;
    write_png(png, (1200, 700), |area| {
        sweep_figure(area, result).map_err(|e| figure_error(png, e))
    })
}

fn sweep_figure<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    result: &crate::sweep::SweepResult,
) -> DrawResult<DB> {
    use crate::sweep::Design;
    root.fill(&WHITE)?;
    let spec = &result.spec;
    let log = |v: f64| v.max(1e-300).log10();
    let (ylo, yhi) = range(result.rows.iter().filter_map(|r| r.itse.map(log)));
    let series = |id: control::ControllerId| result.rows.iter().filter(move |r| r.controller == id);
    let style = |i: usize, id: control::ControllerId| {
        let color = PALETTE[i % PALETTE.len()];
        let fractional = id.is_fractional();
        color.stroke_width(if fractional { 3 } else { 1 })
    };
    match &spec.design {
        Design::Grid {
            param, from, to, ..
        } => {
            let (x0, x1) = if from < to {
                (*from, *to)
            } else if from > to {
                (*to, *from)
            } else {
                (from - 1.0, from + 1.0)
            };
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!(
                        "Sweep on {}: ITSE against {}",
                        spec.scenario,
                        param.as_str()
                    ),
                    ("sans-serif", 24),
                )
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, ylo..yhi)?;
            chart
                .configure_mesh()
                .x_desc(param.label())
                .y_desc("log10(ITSE)")
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .draw()?;
            for (i, e) in spec.controllers.iter().enumerate() {
                let st = style(i, e.controller);
                // Divergent points break the line.
                let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for r in series(e.controller) {
                    match r.itse {
                        Some(v) => segments
                            .last_mut()
                            .expect("one")
                            .push((r.values[0], log(v))),
                        None => segments.push(Vec::new()),
                    }
                }
                let label = format!(
                    "{} ({})",
                    e.controller,
                    e.gains.trim_start_matches("builtin:")
                );
                let mut first = true;
                for seg in segments.into_iter().filter(|s| !s.is_empty()) {
                    let drawn = if seg.len() == 1 {
                        chart.draw_series(seg.iter().map(|p| Circle::new(*p, 3, st.filled())))?
                    } else {
                        chart.draw_series(LineSeries::new(seg, st))?
                    };
                    if std::mem::take(&mut first) {
                        drawn
                            .label(label.clone())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], st));
                    }
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()?;
        }
        Design::MonteCarlo { samples, vary, .. } => {
            let what: Vec<String> = vary
                .iter()
                .map(|r| format!("{} {}..{}", r.param.as_str(), r.lo, r.hi))
                .collect();
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!(
                        "Monte Carlo on {} ({samples} samples: {})",
                        spec.scenario,
                        what.join(", ")
                    ),
                    ("sans-serif", 22),
                )
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d(ylo..yhi, 0f64..1f64)?;
            chart
                .configure_mesh()
                .x_desc("log10(ITSE)")
                .y_desc("fraction of samples with ITSE at most x")
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 16))
                .draw()?;
            for (i, e) in spec.controllers.iter().enumerate() {
                let st = style(i, e.controller);
                let mut v: Vec<f64> = series(e.controller)
                    .filter_map(|r| r.itse.map(log))
                    .collect();
                v.sort_by(f64::total_cmp);
                let n = series(e.controller).count().max(1) as f64;
                let pts: Vec<(f64, f64)> = v
                    .iter()
                    .enumerate()
                    .map(|(k, x)| (*x, (k + 1) as f64 / n))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, st))?
                    .label(format!(
                        "{} ({})",
                        e.controller,
                        e.gains.trim_start_matches("builtin:")
                    ))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], st));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::LowerRight)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

/// `1/(1−q)` as the percentile it stands for: 1 → "0%", 10 → "90%", 1000 → "99.9%".
pub fn percentile_label(x: f64) -> String {
    if x < 1.5 {
        return "0%".into();
    }
    let p = 100.0 * (1.0 - 1.0 / x);
    let digits = (x.log10().round() as usize).saturating_sub(2);
    format!("{p:.digits$}%")
}

/// A tick value without a trailing ".0" on whole numbers.
pub fn number_label(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 * v.abs().max(1.0) {
        format!("{}", v.round() as i64)
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}
