//! Logging: tracing to stderr with timestamps; colour codes only when stderr is a terminal;
//! `json` for log shippers (one object per line). When stderr is the systemd journal
//! (`JOURNAL_STREAM` names it), events go through the journal's native protocol instead:
//! each level at its syslog priority (`journalctl -p warning` sees the warnings), the events'
//! fields (`run_id`, `cause`, `state`, `controller`) as journal fields, and no timestamp of
//! our own beside journald's.

use std::io::IsTerminal;

use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::Layer;

/// Line format of the log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum LogFormat {
    /// Human-readable lines.
    #[default]
    Text,
    /// One JSON object per line.
    Json,
}

/// Levels a configuration may name.
pub const LEVELS: [&str; 5] = ["error", "warn", "info", "debug", "trace"];

/// Where the log went (for the start-up line).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sink {
    /// stderr, in the configured format.
    Stderr(LogFormat),
    /// The journal's native protocol (stderr is the journal).
    Journal,
}

/// Whether stderr is the journal's stream: `JOURNAL_STREAM` is `DEV:INODE` of the socket
/// systemd connected to stderr (`systemd.exec(5)`), compared with what fd 2 is, so that a
/// child whose stderr was redirected elsewhere does not log to the journal by inheritance.
pub fn stderr_is_journal() -> bool {
    let Some(v) = std::env::var_os("JOURNAL_STREAM") else {
        return false;
    };
    let Some((dev, ino)) = v.to_str().and_then(|s| s.split_once(':')) else {
        return false;
    };
    let (Ok(dev), Ok(ino)) = (dev.parse::<u64>(), ino.parse::<u64>()) else {
        return false;
    };
    // SAFETY: fstat on fd 2 into a zeroed stat buffer.
    let mut st: libc::stat = unsafe { std::mem::zeroed() };
    if unsafe { libc::fstat(2, &mut st) } != 0 {
        return false;
    }
    st.st_dev == dev && st.st_ino == ino
}

/// Installs the global subscriber; `level` is a tracing filter (`info`, `fofpidd=debug`, …),
/// overridden by `RUST_LOG` when that is set. `identifier` is the journal's
/// `SYSLOG_IDENTIFIER` (the program's name).
pub fn init(format: LogFormat, level: &str, identifier: &str) -> Sink {
    let filter = || {
        tracing_subscriber::EnvFilter::try_from_default_env()
            .or_else(|_| tracing_subscriber::EnvFilter::try_new(level))
            .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"))
    };
    if stderr_is_journal() {
        match tracing_journald::layer() {
            Ok(layer) => {
                // Our field names as they are (RUN_ID, CAUSE, …): none collides with the
                // journal's own (which start with `_` or are PRIORITY, MESSAGE, CODE_*).
                let layer = layer
                    .with_field_prefix(None)
                    .with_syslog_identifier(identifier.to_string());
                // A second init (tests) keeps the first subscriber.
                let _ = tracing_subscriber::registry()
                    .with(layer.with_filter(filter()))
                    .try_init();
                return Sink::Journal;
            }
            Err(e) => {
                // The stream is there but the socket is not (a container without journald's
                // socket): fall back to stderr and say why, once.
                eprintln!("journal socket unavailable ({e}); logging to stderr");
            }
        }
    }
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false);
    let layer = match format {
        LogFormat::Text => fmt
            .with_ansi(std::io::stderr().is_terminal())
            .with_filter(filter())
            .boxed(),
        LogFormat::Json => fmt.json().with_ansi(false).with_filter(filter()).boxed(),
    };
    let _ = tracing_subscriber::registry().with(layer).try_init();
    Sink::Stderr(format)
}

impl std::fmt::Display for Sink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Sink::Stderr(LogFormat::Text) => f.write_str("stderr (text)"),
            Sink::Stderr(LogFormat::Json) => f.write_str("stderr (json)"),
            Sink::Journal => f.write_str("the journal (native protocol)"),
        }
    }
}

#[cfg(test)]
mod tests {
    /// `JOURNAL_STREAM` counts only when it names what fd 2 is: a child whose stderr was
    /// redirected (a file, a pipe) keeps its own format though it inherited the variable.
    #[test]
    fn the_journal_is_stderr_only_when_the_stream_matches() {
        // SAFETY: fstat on fd 2 into a zeroed buffer.
        let mut st: libc::stat = unsafe { std::mem::zeroed() };
        assert_eq!(unsafe { libc::fstat(2, &mut st) }, 0);
        // No other test of this crate reads or writes JOURNAL_STREAM.
        let set = |v: &str| std::env::set_var("JOURNAL_STREAM", v);
        set(&format!("{}:{}", st.st_dev, st.st_ino));
        assert!(super::stderr_is_journal());
        set(&format!("{}:{}", st.st_dev, st.st_ino + 1));
        assert!(!super::stderr_is_journal());
        set("not-a-stream");
        assert!(!super::stderr_is_journal());
        std::env::remove_var("JOURNAL_STREAM");
        assert!(!super::stderr_is_journal());
    }
}
