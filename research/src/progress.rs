//! Progress for long work (tuning, sweeps, reports, soaks): a bar on a terminal, a log line
//! now and then anywhere else, nothing when asked to be quiet.
//!
//! indicatif draws nothing when stderr is not a terminal, so a tune or a sweep in a log, a CI
//! job, a Slurm array task or a systemd unit said nothing until it ended. There the same bar
//! is drawn as plain lines through `tracing` (so in the chosen log format, text, JSON or the
//! journal): the first update at once, then at most one line every [`LOG_EVERY`].

use std::borrow::Cow;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle, TermLike};

/// The least time between two progress lines when stderr is not a terminal.
pub const LOG_EVERY: Duration = Duration::from_secs(10);

/// A progress bar (indicatif's, which it derefs to) that can move and change its message in
/// one drawing.
pub struct Progress {
    bar: ProgressBar,
    /// Set while a drawing is not to be logged (log lines only).
    hold: Option<Arc<AtomicBool>>,
}

impl std::ops::Deref for Progress {
    type Target = ProgressBar;
    fn deref(&self) -> &ProgressBar {
        &self.bar
    }
}

impl Progress {
    /// Moves to `pos` with `msg`: a log line shows both, never the new one with the old other
    /// (indicatif draws after each of `set_message` and `set_position`).
    pub fn set(&self, pos: u64, msg: impl Into<Cow<'static, str>>) {
        if let Some(h) = &self.hold {
            h.store(true, Ordering::Relaxed);
        }
        self.bar.set_message(msg);
        if let Some(h) = &self.hold {
            h.store(false, Ordering::Relaxed);
        }
        // `update` draws whenever no steady tick runs; `set_position` may skip the drawing.
        self.bar.update(|s| s.set_pos(pos));
    }
}

/// A progress bar over `total` steps. `template` is indicatif's (`{pos}`, `{len}`, `{msg}`,
/// `{elapsed_precise}`, `{eta}`, …) without the bar: a terminal gets a bar in front of it, a
/// log gets it as a line at most every [`LOG_EVERY`]; `quiet` hides it everywhere.
pub fn bar(total: u64, quiet: bool, template: &str) -> Progress {
    if quiet {
        return Progress {
            bar: ProgressBar::hidden(),
            hold: None,
        };
    }
    let (bar, hold, template) = if std::io::stderr().is_terminal() {
        (
            ProgressBar::new(total),
            None,
            format!("{{bar:30}} {template}"),
        )
    } else {
        let lines = LogLines::default();
        let hold = lines.hold.clone();
        let target = ProgressDrawTarget::term_like(Box::new(lines));
        (
            ProgressBar::with_draw_target(Some(total), target),
            Some(hold),
            template.to_string(),
        )
    };
    bar.set_style(
        ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    Progress { bar, hold }
}

/// A progress bar over `total` runs (hidden when `quiet`).
pub fn runs_bar(total: u64, quiet: bool) -> Progress {
    bar(
        total,
        quiet,
        "{pos}/{len} runs  {msg}  [{elapsed_precise}, ETA {eta}]",
    )
}

/// A "terminal" that turns each drawing of the bar into one log line, throttled: indicatif
/// writes a drawing as pieces (`write_str`, padding) and ends it with `flush`.
#[derive(Debug, Default)]
struct LogLines {
    state: Mutex<LogState>,
    hold: Arc<AtomicBool>,
}

#[derive(Debug, Default)]
struct LogState {
    line: String,
    last: Option<Instant>,
}

impl TermLike for LogLines {
    fn width(&self) -> u16 {
        // Wide enough that indicatif never cuts a line short.
        400
    }
    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }
    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.write_str(s)
    }
    fn write_str(&self, s: &str) -> std::io::Result<()> {
        if let Ok(mut st) = self.state.lock() {
            st.line.push_str(s);
        }
        Ok(())
    }
    fn clear_line(&self) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&self) -> std::io::Result<()> {
        let Ok(mut st) = self.state.lock() else {
            return Ok(());
        };
        let line = std::mem::take(&mut st.line);
        let line = line.trim_matches(|c: char| c.is_whitespace() || c == '\r');
        let due =
            !self.hold.load(Ordering::Relaxed) && st.last.is_none_or(|t| t.elapsed() >= LOG_EVERY);
        if !line.is_empty() && due {
            st.last = Some(Instant::now());
            // An empty field leaves a wide gap in the template's spacing.
            let mut line = line.to_string();
            while line.contains("    ") {
                line = line.replace("    ", "  ");
            }
            tracing::info!("{line}");
        }
        Ok(())
    }
}
