//! `fofpidctl top`: a live terminal view of a [`Monitor`] (ratatui), or one plain line a second
//! for logs and pipes.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Borders, Paragraph, Row, Sparkline, Table};
use ratatui::Frame;

use crate::monitor::Monitor;
use crate::Result;

/// How often the peers' status is asked for.
const REFRESH: Duration = Duration::from_millis(500);

/// `top --plain`: one line a second until `stop` (or `count` lines).
pub fn plain(namespace: &str, count: Option<u64>, stop: &AtomicBool) -> Result<()> {
    let mut m = Monitor::open(namespace)?;
    m.refresh();
    let mut printed = 0;
    let mut next = Instant::now() + Duration::from_secs(1);
    let mut out = std::io::stdout();
    while !stop.load(Ordering::Relaxed) && count.is_none_or(|c| printed < c) {
        m.poll();
        if Instant::now() >= next {
            m.refresh();
            m.poll();
            if writeln!(out, "{}", m.plain_line())
                .and_then(|_| out.flush())
                .is_err()
            {
                return Ok(()); // the reader went away
            }
            printed += 1;
            next += Duration::from_secs(1);
        }
        std::thread::sleep(crate::monitor::WATCH_POLL);
    }
    Ok(())
}

/// The terminal UI until `q`, Esc, Ctrl-C or `stop`.
pub fn interactive(namespace: &str, stop: &AtomicBool) -> Result<()> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
    let mut m = Monitor::open(namespace)?;
    m.refresh();
    let mut terminal = ratatui::init();
    let mut last_refresh = Instant::now();
    let result = loop {
        if stop.load(Ordering::Relaxed) {
            break Ok(());
        }
        m.poll();
        if last_refresh.elapsed() >= REFRESH {
            m.refresh();
            last_refresh = Instant::now();
        }
        if let Err(e) = terminal.draw(|f| draw(f, &m)) {
            break Err(crate::OpsError::invalid("top", format!("terminal: {e}")));
        }
        match event::poll(Duration::from_millis(100)) {
            Ok(true) => {
                if let Ok(Event::Key(k)) = event::read() {
                    let ctrl_c =
                        k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c {
                        break Ok(());
                    }
                }
            }
            Ok(false) => {}
            Err(e) => break Err(crate::OpsError::invalid("top", format!("terminal: {e}"))),
        }
    };
    ratatui::restore();
    result
}

/// Draws one frame of `m` (also used by the tests on a test backend).
pub fn draw(f: &mut Frame, m: &Monitor) {
    let [head, table, spark, errors] = Layout::vertical([
        Constraint::Length(5),
        Constraint::Length(7),
        Constraint::Min(5),
        Constraint::Length(3),
    ])
    .areas(f.area());

    let state = m
        .daemon_state()
        .map_or_else(|| "down".to_string(), |s| s.as_str().to_string());
    let state_style = match state.as_str() {
        "running" => Style::default().fg(Color::Green),
        "fault" | "down" => Style::default().fg(Color::Red).add_modifier(Modifier::BOLD),
        _ => Style::default().fg(Color::Yellow),
    };
    let plant = m
        .plant
        .and_then(|p| p.state().ok())
        .map_or("down", |s| s.as_str());
    let d = m.daemon;
    let mut lines = vec![
        Line::from(vec![
            "fofpidd ".into(),
            ratatui::text::Span::styled(state, state_style),
            format!(
                " for {:.0} s · controller {} · run {} · {:.0} cycles/s",
                m.state_age_s().unwrap_or(0.0),
                m.controller(),
                d.map_or(0, |d| d.run_id),
                m.cycles_per_s
            )
            .into(),
        ]),
        Line::from(format!(
            "plant-sim {plant} · state {} · late {} · missing {}",
            m.plant.map_or(0, |p| p.tick),
            m.plant.map_or(0, |p| p.late),
            m.plant.map_or(0, |p| p.missing)
        )),
        Line::from(format!(
            "cycles {} · overruns {} run / {} total · stale {} · faults {} · runs {} · telemetry gaps {}",
            d.map_or(0, |d| d.cycles),
            d.map_or(0, |d| d.overruns),
            d.map_or(0, |d| d.overruns_total),
            m.stale_total,
            m.faults_total,
            m.runs_total,
            m.gaps_total
        )),
    ];
    if let Some(e) = m.daemon_error.as_ref().or(m.plant_error.as_ref()) {
        lines[2] = Line::styled(e.clone(), Style::default().fg(Color::Red));
    }
    f.render_widget(
        Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(format!(
            " fofpidctl top · namespace {} · q quits ",
            m.namespace
        ))),
        head,
    );

    let us = |ns: u64| format!("{:.1}", ns as f64 / 1000.0);
    let rows = (0..4).map(|i| {
        let w = m.last_second[i];
        let a = m.since_start[i].summary();
        Row::new(vec![
            Monitor::names()[i].to_string(),
            us(w.p50_ns),
            us(w.p99_ns),
            us(w.max_ns),
            us(a.p50_ns),
            us(a.p99_ns),
            us(a.max_ns),
            a.count.to_string(),
        ])
    });
    let widths = [
        Constraint::Length(16),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(9),
        Constraint::Length(10),
    ];
    f.render_widget(
        Table::new(rows, widths)
            .header(
                Row::new(vec![
                    "µs", "1s p50", "1s p99", "1s max", "all p50", "all p99", "all max", "samples",
                ])
                .style(Style::default().add_modifier(Modifier::BOLD)),
            )
            .block(Block::default().borders(Borders::ALL).title(" timing ")),
        table,
    );

    let data: Vec<u64> = m.spark.iter().copied().collect();
    let peak = data.iter().copied().max().unwrap_or(0);
    f.render_widget(
        Sparkline::default()
            .data(&data)
            .style(Style::default().fg(Color::Cyan))
            .block(Block::default().borders(Borders::ALL).title(format!(
                " wake-up latency, max of every 25 cycles (peak {peak} µs) "
            ))),
        spark,
    );
    f.render_widget(
        Paragraph::new(format!(
            "e1 {:+.3e}  e2 {:+.3e}  e3 {:+.3e} rad",
            m.last_e[0], m.last_e[1], m.last_e[2]
        ))
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" joint errors "),
        ),
        errors,
    );
}
