//! What this machine was measured to need: `fofpidctl calibrate` records how long each side
//! of a lockstep exchange, run the way the services wait, waited for the other, and the
//! deadlines that would have held;
//! both services read the record at start and say once, plainly, when their configured
//! deadline is below it (or that no record exists and what their default assumes). They never
//! change a deadline themselves: the 3-period / 3 ms defaults are right for a machine that
//! keeps a 1 kHz loop on time, and the choice stays the operator's.

use std::path::{Path, PathBuf};

/// Environment variable naming the calibration file (both services and `fofpidctl calibrate`).
pub const ENV: &str = "FOFPID_CALIBRATION";

/// Deadlines offered, ms: the recommendation is the smallest that covers the tail seen.
pub const STEPS_MS: [u64; 9] = [3, 5, 10, 20, 50, 100, 200, 500, 1000];

/// The margin on the longest wake-up seen: a run longer than the measurement sees a longer
/// tail (on the shared VMs measured, 10 minutes saw about 4× what one minute saw).
pub const MARGIN: f64 = 4.0;

/// One side's waits in `fofpidctl calibrate`'s lockstep exchange, as the services count them.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lateness {
    /// SCHED_FIFO priority of the side waited for; 0: SCHED_OTHER.
    pub priority: i32,
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Lateness {
    /// The scheduling class of the side: `SCHED_FIFO 80` or `SCHED_OTHER`.
    pub fn class(&self) -> String {
        if self.priority > 0 {
            format!("SCHED_FIFO {}", self.priority)
        } else {
            "SCHED_OTHER".to_string()
        }
    }
}

/// One calibration of a machine.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// When, UTC (`2026-12-17T12:05:00Z`).
    pub measured_utc: String,
    /// The CPU model and count.
    pub machine: String,
    /// How long it measured, s.
    pub seconds: u64,
    /// The plant's waits for the daemon's side (SCHED_FIFO at the daemon's priority) to
    /// answer a state: what the plant's torque deadline counts.
    pub fifo: Lateness,
    /// The daemon's waits for the plant's side (plant-sim's class) to publish the next
    /// state, less the period it normally takes: what the daemon's state deadline counts
    /// beyond one period.
    pub other: Lateness,
    /// The daemon's fresh-state deadline that covers `other`'s tail, periods (ms).
    pub state_periods: u64,
    /// The plant's torque deadline that covers `fifo`'s tail, ms.
    pub torque_ms: u64,
}

/// A calibration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    // The cause in the message only, not also as `source()` (see `ResearchError::Io`).
    #[error("{}: cannot read: {cause}", path.display())]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{}: not a calibration (`fofpidctl calibrate` writes one): {message}", path.display())]
    Syntax { path: PathBuf, message: String },
}

impl Calibration {
    /// The deadline, ms, that covers a longest wake-up of `max_us` with [`MARGIN`]: one
    /// period of normal waiting plus the margin on the tail, rounded up to [`STEPS_MS`].
    pub fn needed_ms(max_us: f64) -> u64 {
        let need = 1.0 + MARGIN * max_us / 1000.0;
        STEPS_MS
            .into_iter()
            .find(|&s| s as f64 >= need)
            .unwrap_or(STEPS_MS[STEPS_MS.len() - 1])
    }

    pub fn from_toml(text: &str, path: &Path) -> Result<Self, CalibrationError> {
        toml::from_str(text).map_err(|e| CalibrationError::Syntax {
            path: path.to_path_buf(),
            message: e.message().to_string(),
        })
    }

    pub fn to_toml(&self) -> String {
        format!(
            "# What `fofpidctl calibrate` measured on this machine; fofpidd and plant-sim read it at\n\
             # start and warn when their deadlines are below `state_periods` / `torque_ms`.\n{}",
            toml::to_string(self).unwrap_or_default()
        )
    }

    /// Reads `path`; `Ok(None)` when there is no file there.
    pub fn read(path: &Path) -> Result<Option<Self>, CalibrationError> {
        match std::fs::read_to_string(path) {
            Ok(text) => Self::from_toml(&text, path).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(cause) => Err(CalibrationError::Read {
                path: path.to_path_buf(),
                cause,
            }),
        }
    }

    fn origin(&self) -> String {
        format!(
            "`fofpidctl calibrate` ({}, {} s on {}) saw",
            self.measured_utc, self.seconds, self.machine
        )
    }
}

/// Where the calibration is: `$FOFPID_CALIBRATION`, else `$XDG_STATE_HOME/fofpid/
/// calibration.toml`, else `~/.local/state/fofpid/calibration.toml`; `None` without a home.
pub fn default_path() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(ENV).filter(|p| !p.is_empty()) {
        return Some(PathBuf::from(p));
    }
    let state = std::env::var_os("XDG_STATE_HOME")
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/state")))?;
    Some(state.join("fofpid").join("calibration.toml"))
}

/// Which deadline a service checks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Deadline {
    /// fofpidd's [`crate::params::STATE_PERIODS`], in periods of 1 ms.
    State(u64),
    /// plant-sim's [`crate::params::TORQUE_MS`].
    Torque(u64),
}

/// What a service says at start about `deadline` on this machine: a warning when it is below
/// what the calibration says this machine needs, otherwise a line for the log. `Err` is a
/// calibration file that exists but cannot be read (said as a warning; the service starts).
pub fn check(deadline: Deadline) -> Result<String, String> {
    match default_path() {
        Some(path) => check_at(&path, deadline),
        None => Ok("no calibration of this machine (no home directory to look in)".into()),
    }
}

/// [`check`] against the calibration at `path`.
pub fn check_at(path: &Path, deadline: Deadline) -> Result<String, String> {
    let (ms, param) = match deadline {
        Deadline::State(p) => (p, crate::params::STATE_PERIODS),
        Deadline::Torque(ms) => (ms, crate::params::TORQUE_MS),
    };
    let (key, flag) = (param.key, param.flag_name().unwrap_or_default());
    let cal = match Calibration::read(path) {
        Ok(Some(c)) => c,
        Ok(None) => {
            return Ok(format!(
                "no calibration of this machine at {} (`fofpidctl calibrate` makes one): the \
                 {ms} ms deadline ({key}) assumes a machine that keeps a 1 kHz loop on time",
                path.display()
            ))
        }
        Err(e) => return Err(format!("{e}; deadlines not checked")),
    };
    // Who was waited for, and how their lateness is said.
    let (need, side, did, late, l) = match deadline {
        Deadline::State(_) => (
            cal.state_periods,
            "plant-sim's",
            "publish a state",
            "past its period",
            cal.other,
        ),
        Deadline::Torque(_) => (
            cal.torque_ms,
            "fofpidd's",
            "answer a state",
            "late",
            cal.fifo,
        ),
    };
    let seen = format!(
        "{side} side ({}) {did} up to {:.1} ms {late}",
        l.class(),
        l.max_us / 1000.0
    );
    if ms < need {
        Err(format!(
            "the deadline {key} = {ms} ({ms} ms) is below what this machine needs: {} {seen}; \
             set {key} = {need} (or {flag} {need}) in this service, or expect runs to end in \
             faults (the peer late, not dead)",
            cal.origin(),
        ))
    } else {
        Ok(format!(
            "the deadline {key} = {ms} ms covers what this machine needs ({need} ms: {} {seen})",
            cal.origin(),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cal() -> Calibration {
        Calibration {
            measured_utc: "2026-12-17T12:00:00Z".into(),
            machine: "test".into(),
            seconds: 60,
            fifo: Lateness {
                priority: 80,
                max_us: 1_200.0,
                ..Default::default()
            },
            other: Lateness {
                max_us: 5_300.0,
                ..Default::default()
            },
            state_periods: Calibration::needed_ms(5_300.0),
            torque_ms: Calibration::needed_ms(1_200.0),
        }
    }

    #[test]
    fn the_recommendation_covers_the_tail_with_the_margin() {
        assert_eq!(Calibration::needed_ms(0.0), 3);
        // 1 + 4 × 0.5 = 3 ms.
        assert_eq!(Calibration::needed_ms(500.0), 3);
        assert_eq!(Calibration::needed_ms(600.0), 5);
        // 1 + 4 × 5.3 = 22.2 → 50.
        assert_eq!(Calibration::needed_ms(5_300.0), 50);
        assert_eq!(Calibration::needed_ms(1e9), 1000);
    }

    #[test]
    fn a_calibration_round_trips_and_unknown_keys_are_refused() {
        let c = cal();
        let p = Path::new("cal.toml");
        assert_eq!(Calibration::from_toml(&c.to_toml(), p).unwrap(), c);
        let bad = format!("{}\nextra = 1\n", c.to_toml());
        let e = Calibration::from_toml(&bad, p).unwrap_err().to_string();
        assert!(e.contains("cal.toml") && e.contains("extra"), "{e}");
    }

    #[test]
    fn a_deadline_below_the_calibration_is_warned_about_with_the_value_to_set() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calibration.toml");
        // No file: said, not warned.
        let none = check_at(&path, Deadline::State(3)).unwrap();
        assert!(none.contains("no calibration") && none.contains("fofpidctl calibrate"));
        std::fs::write(&path, cal().to_toml()).unwrap();
        let w = check_at(&path, Deadline::State(3)).unwrap_err();
        assert!(
            w.contains("deadlines.state_periods = 50") && w.contains("--state-periods 50"),
            "{w}"
        );
        assert!(check_at(&path, Deadline::State(50)).is_ok());
        let w = check_at(&path, Deadline::Torque(3)).unwrap_err();
        assert!(w.contains("--torque-ms 10"), "{w}");
        assert!(check_at(&path, Deadline::Torque(10)).is_ok());
        std::fs::write(&path, "state_periods = \"x\"").unwrap();
        let e = check_at(&path, Deadline::Torque(5)).unwrap_err();
        assert!(e.contains("not a calibration"), "{e}");
    }
}
