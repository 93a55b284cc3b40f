//! `plant-sim`'s configuration: every setting defined once in [`PARAMS`] (key, type, default,
//! range, help), which makes the flags, reads and checks the TOML file (`--config`) by key, and
//! prints `--check-config`. Flags win over the file; the file over the defaults.
//!
//! `plant-sim --help` lists every setting with its range, default and file key; the shipped
//! `deploy/plant-sim.toml` is a commented file with each of them (a test holds it to [`PARAMS`]).

use std::path::{Path, PathBuf};

use shm_schema::SafeAction;
use svc::log::LogFormat;
use svc::params::{self, Flag, Param, Settings, Value};
use svc::ConfigError;

/// Every setting of plant-sim: the file's key, the flag, the type and range, the default, the help.
pub const PARAMS: &[Param] = &[
    params::NAMESPACE,
    Param::int("priority", Flag::Value("priority"), 0, 99, Some(0))
        .help("SCHED_FIFO priority of the plant's loop; 0 keeps the default scheduler"),
    Param::int("cpu", Flag::Value("cpu"), 0, 1023, None).help("Pin the plant to this CPU"),
    Param::bool("lock_memory", Flag::Switch("mlock"), false).help("Lock the process's memory (mlockall)"),
    Param::choice("safe_action", Flag::Value("safe-action"), &["brake", "zero-torque"], "brake")
        .help("What to do when torques stop coming: hold the joints (brakes) or apply no torque"),
    Param::path("plant", Flag::Value("plant")).help(
        "Plant description file (TOML: arm, encoders, noise, delay, torque and rate limits, motor lag, friction; see the README's \"Use it as a hardware stand-in\"); none: the ideal plant",
    ),
    params::TORQUE_MS,
    params::CLIENT_MS,
    params::LOG_FORMAT,
    params::LOG_LEVEL,
];

/// The checked configuration: [`PARAMS`]' values, typed, under the same names.
#[derive(Clone, Debug)]
pub struct Config {
    pub namespace: String,
    pub priority: i32,
    pub cpu: Option<u16>,
    pub lock_memory: bool,
    pub safe_action: SafeAction,
    /// The plant description file, if any (checked when read at start).
    pub plant: Option<PathBuf>,
    pub torque_ms: u64,
    pub client_ms: u64,
    pub log_format: LogFormat,
    pub log_level: String,
    /// Every value and where it came from (`--check-config` prints them).
    pub settings: Settings,
}

/// Reads `file` (if any), merges it with the defaults and `flags`, and checks everything.
pub fn load(file: Option<&Path>, flags: &[(&'static str, Value)]) -> Result<Config, ConfigError> {
    let table = file.map(params::read_table).transpose()?;
    Ok(from_settings(params::resolve(
        PARAMS,
        file.zip(table.as_ref()),
        flags,
    )?))
}

/// A configuration file's text, checked as `load` would (for tests and fuzzing).
pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
    let table = params::parse_table(text, path)?;
    Ok(from_settings(params::resolve(
        PARAMS,
        Some((path, &table)),
        &[],
    )?))
}

fn from_settings(s: Settings) -> Config {
    Config {
        namespace: s.text("namespace").unwrap_or_default().to_string(),
        priority: s.int("priority").unwrap_or(0) as i32,
        cpu: s.int("cpu").map(|c| c as u16),
        lock_memory: s.bool("lock_memory"),
        safe_action: s
            .text("safe_action")
            .and_then(|a| a.parse().ok())
            .unwrap_or(SafeAction::Brake),
        plant: s.text("plant").map(PathBuf::from),
        torque_ms: s.uint(params::TORQUE_MS.key),
        client_ms: s.uint(params::CLIENT_MS.key),
        log_format: match s.text("log.format") {
            Some("json") => LogFormat::Json,
            _ => LogFormat::Text,
        },
        log_level: s.text("log.level").unwrap_or("info").to_string(),
        settings: s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Config, ConfigError> {
        super::parse(text, Path::new("p.toml"))
    }

    #[test]
    fn defaults_file_and_errors() {
        let c = load(None, &[]).unwrap();
        assert_eq!((c.torque_ms, c.safe_action), (3, SafeAction::Brake));
        let c = parse("safe_action = \"zero-torque\"\n[deadlines]\ntorque_ms = 10").unwrap();
        assert_eq!((c.torque_ms, c.safe_action), (10, SafeAction::ZeroTorque));
        let c = load(None, &[("deadlines.torque_ms", Value::Int(50))]).unwrap();
        assert_eq!(c.torque_ms, 50, "a flag");
        let e = parse("safe_action = \"coast\"").unwrap_err().to_string();
        assert!(
            e.contains("p.toml") && e.contains("safe_action") && e.contains("brake, zero-torque"),
            "{e}"
        );
        let e = parse("[deadlines]\ntorque_ms = 0").unwrap_err().to_string();
        assert!(
            e.contains("deadlines.torque_ms") && e.contains("1 to 1000"),
            "{e}"
        );
        let e = parse("[deadlines]\nstate_periods = 3")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown key `deadlines.state_periods`"), "{e}");
    }
}
