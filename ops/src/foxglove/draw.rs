//! The shipped Foxglove layout's panels drawn from a recording (`fofpidctl foxglove --replay
//! FILE --draw OUT.png`): the same arrangement and signals as `deploy/foxglove/fofpid.json`
//! for a reader without the Foxglove app, from the recorded telemetry itself.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use research::figures::{figure_error, init_font, write_png, DrawResult, PALETTE};
use serde_json::Value;

use crate::recording::{Recording, TELEMETRY_TOPIC};
use crate::{OpsError, Result};

/// One telemetry sample, as the panels need it.
struct Row {
    t: f64,
    theta_r: [f64; 3],
    q: [f64; 3],
    e: [f64; 3],
    tau: [f64; 3],
    wake_us: f64,
    round_trip_us: f64,
}

type Signal<'a> = (&'a str, Box<dyn Fn(&Row) -> f64>, ShapeStyle);

fn vec3(v: &Value) -> [f64; 3] {
    std::array::from_fn(|i| v[i].as_f64().unwrap_or(f64::NAN))
}

fn rows(rec: &Recording) -> Vec<Row> {
    rec.topic(TELEMETRY_TOPIC)
        .iter()
        .map(|(_, _, v)| Row {
            t: v["t"].as_f64().unwrap_or(f64::NAN),
            theta_r: vec3(&v["theta_r"]),
            q: vec3(&v["q"]),
            e: vec3(&v["e"]),
            tau: vec3(&v["tau"]),
            wake_us: v["wake_latency_ns"].as_f64().unwrap_or(f64::NAN) / 1e3,
            round_trip_us: v["round_trip_ns"].as_f64().unwrap_or(0.0) / 1e3,
        })
        .filter(|r| r.t.is_finite())
        .collect()
}

/// Draws the layout's panels from `rec` (read from `source`) into `png` (atomically).
pub fn draw(rec: &Recording, source: &Path, png: &Path) -> Result<()> {
    let rows = rows(rec);
    if rows.len() < 2 {
        return Err(OpsError::invalid(
            source.display().to_string(),
            "fewer than two telemetry samples: nothing to draw",
        ));
    }
    init_font()?;
    let name = source.file_name().map_or_else(
        || source.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let title = format!("The Foxglove layout's panels, drawn from {name}");
    write_png(png, (1600, 1000), |area| {
        panels(area, &title, &rows).map_err(|e| figure_error(png, e))
    })?;
    Ok(())
}

fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

fn lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    rows: &[Row],
    series: &[Signal<'_>],
) -> DrawResult<DB> {
    let t = (rows[0].t, rows[rows.len() - 1].t);
    let y = span(series.iter().flat_map(|(_, f, _)| rows.iter().map(f)));
    let mut c = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(8)
        .margin_right(20)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(t.0..t.1, y.0..y.1)?;
    c.configure_mesh()
        .x_desc("t, s")
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .draw()?;
    // About 2 000 points a line: finer than the panel's pixels.
    let stride = (rows.len() / 2000).max(1);
    for (label, f, style) in series {
        let pts = rows
            .iter()
            .step_by(stride)
            .map(|r| (r.t, f(r)))
            .filter(|p| p.1.is_finite());
        let style = *style;
        c.draw_series(LineSeries::new(pts, style))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

fn panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    rows: &[Row],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    let (left, right) = root.split_horizontally(620);
    arm_view(&left, rows)?;
    let cells = right.split_evenly((2, 2));
    let solid = |i: usize| PALETTE[i].stroke_width(2);
    let faint = |i: usize| PALETTE[i].mix(0.45).stroke_width(4);
    let mut angles: Vec<Signal<'_>> = Vec::new();
    for (i, (d, a)) in [("θr1", "q1"), ("θr2", "q2"), ("θr3", "q3")]
        .into_iter()
        .enumerate()
    {
        angles.push((d, Box::new(move |r: &Row| r.theta_r[i]), faint(i)));
        angles.push((a, Box::new(move |r: &Row| r.q[i]), solid(i)));
    }
    lines(
        &cells[0],
        "Joint angles: desired θr (wide) and actual q",
        "rad",
        rows,
        &angles,
    )?;
    let errors = per_joint(["log10|e1|", "log10|e2|", "log10|e3|"], |r, i| {
        r.e[i].abs().log10()
    });
    lines(
        &cells[1],
        "Tracking error, log10 |e|",
        "log10 rad",
        rows,
        &errors,
    )?;
    let torques = per_joint(["τ1", "τ2", "τ3"], |r, i| r.tau[i]);
    lines(&cells[2], "Torque commands τ", "N·m", rows, &torques)?;
    let mut timing: Vec<Signal<'_>> =
        vec![("wake-up latency", Box::new(|r: &Row| r.wake_us), solid(0))];
    if rows.iter().any(|r| r.round_trip_us > 0.0) {
        timing.push((
            "round trip",
            Box::new(|r: &Row| {
                if r.round_trip_us > 0.0 {
                    r.round_trip_us
                } else {
                    f64::NAN
                }
            }),
            solid(1),
        ));
    }
    lines(
        &cells[3],
        "Wake-up latency and round trip",
        "µs",
        rows,
        &timing,
    )?;
    Ok(())
}

/// One signal per joint, `f(row, joint)`, in the joint's colour.
fn per_joint(labels: [&str; 3], f: fn(&Row, usize) -> f64) -> Vec<Signal<'_>> {
    labels
        .into_iter()
        .enumerate()
        .map(|(i, label)| -> Signal<'_> {
            (
                label,
                Box::new(move |r: &Row| f(r, i)),
                PALETTE[i].stroke_width(2),
            )
        })
        .collect()
}

/// The 3D panel seen from above: the desired end-effector path, the actual one, and the arm
/// (with the desired arm wide and faint behind it) at six instants.
fn arm_view<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, rows: &[Row]) -> DrawResult<DB> {
    let l = arm::ArmParams::NOMINAL.l;
    // Eq. (5)-(6), joint by joint.
    let joints = |q: &[f64; 3]| {
        let mut pts = vec![(0.0, 0.0)];
        let (mut x, mut y, mut a) = (0.0, 0.0, 0.0f64);
        for i in 0..3 {
            a += q[i];
            x += l[i] * a.cos();
            y += l[i] * a.sin();
            pts.push((x, y));
        }
        pts
    };
    let ee = |q: &[f64; 3]| joints(q)[3];
    let reach = l.iter().sum::<f64>() + 0.05;
    let mut c = ChartBuilder::on(area)
        .caption("3D: the arm from above (world frame)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(-0.35..reach, -reach..reach)?;
    c.configure_mesh()
        .max_light_lines(1)
        .x_desc("x, m")
        .y_desc("y, m")
        .label_style(("sans-serif", 14))
        .draw()?;
    let grey = RGBColor(90, 90, 90);
    let orange = RGBColor(255, 128, 13);
    c.draw_series(LineSeries::new(
        rows.iter().map(|r| ee(&r.theta_r)),
        grey.stroke_width(1),
    ))?
    .label("desired end-effector path")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], grey));
    c.draw_series(LineSeries::new(
        rows.iter()
            .filter(|r| r.q.iter().all(|v| v.is_finite()))
            .map(|r| ee(&r.q)),
        orange.stroke_width(2),
    ))?
    .label("actual end-effector path")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], orange));
    let n = rows.len();
    for k in 0..6 {
        let r = &rows[(k * (n - 1)) / 5];
        if !r.q.iter().all(|v| v.is_finite()) {
            continue;
        }
        let fade = 0.35 + 0.65 * k as f64 / 5.0;
        c.draw_series(LineSeries::new(
            joints(&r.theta_r),
            RGBColor(150, 150, 150).mix(0.5).stroke_width(8),
        ))?;
        c.draw_series(LineSeries::new(
            joints(&r.q),
            PALETTE[0].mix(fade).stroke_width(4),
        ))?;
        c.draw_series(
            joints(&r.q)
                .into_iter()
                .map(|pt| Circle::new(pt, 4, BLACK.filled())),
        )?;
        let tip = ee(&r.q);
        c.draw_series(std::iter::once(Text::new(
            format!("t = {:.1} s", r.t),
            (tip.0 + 0.02, tip.1),
            ("sans-serif", 14),
        )))?;
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}
