//! `plant-sim`'s configuration: a TOML file (`--config`), overridden by flags, checked in one
//! place with errors that name the file, the key and what is allowed.
//!
//! ```toml
//! namespace = "fofpid"
//! priority = 0               # SCHED_FIFO 1-99 for the plant's loop, 0 = default scheduler
//! cpu = 0                    # pin the plant (optional)
//! lock_memory = false
//! safe_action = "brake"      # brake (joints held) | zero-torque
//!
//! [deadlines]
//! torque_ms = 3              # no torque for this long → safe action, 1-1000
//! client_ms = 1000           # the run's client must renew within this, 100-600000
//!
//! [log]
//! format = "text"            # text | json
//! level = "info"
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shm_schema::{SafeAction, DEFAULT_NAMESPACE};
use svc::config::{read_toml, Origin};
use svc::log::{LogFormat, LEVELS};
use svc::ConfigError;

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DeadlinesFile {
    pub torque_ms: Option<u64>,
    pub client_ms: Option<u64>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LogFile {
    pub format: Option<LogFormat>,
    pub level: Option<String>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    pub namespace: Option<String>,
    pub priority: Option<i64>,
    pub cpu: Option<i64>,
    pub lock_memory: Option<bool>,
    pub safe_action: Option<String>,
    /// A plant description file (arm, sensors, actuators, friction); none: the ideal plant.
    pub plant: Option<PathBuf>,
    #[serde(default)]
    pub deadlines: DeadlinesFile,
    #[serde(default)]
    pub log: LogFile,
}

impl ConfigFile {
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        read_toml(path)
    }
}

/// The checked configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Config {
    pub namespace: String,
    pub priority: i32,
    pub cpu: Option<u16>,
    pub lock_memory: bool,
    pub safe_action: String,
    /// The plant description file, if any (checked when read at start).
    pub plant: Option<PathBuf>,
    pub torque_ms: u64,
    pub client_ms: u64,
    pub log_format: LogFormat,
    pub log_level: String,
    pub file: Option<PathBuf>,
}

impl Config {
    pub fn safe_action(&self) -> SafeAction {
        self.safe_action.parse().unwrap_or(SafeAction::Brake)
    }
}

/// Command-line values that override the file.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub namespace: Option<String>,
    pub priority: Option<i32>,
    pub cpu: Option<u16>,
    pub lock_memory: bool,
    pub safe_action: Option<SafeAction>,
    pub plant: Option<PathBuf>,
    pub torque_ms: Option<u64>,
    pub log_format: Option<LogFormat>,
    pub log_level: Option<String>,
}

pub fn resolve(file: Option<(&Path, ConfigFile)>, o: &Overrides) -> Result<Config, ConfigError> {
    let (origin, f, path) = match file {
        Some((p, f)) => (Origin::file(p), f, Some(p.to_path_buf())),
        None => (Origin::flags(), ConfigFile::default(), None),
    };
    let namespace = o
        .namespace
        .clone()
        .or(f.namespace.clone())
        .unwrap_or_else(|| DEFAULT_NAMESPACE.into());
    shm_schema::Names::new(&namespace).map_err(|_| {
        origin.bad(
            "namespace",
            &namespace,
            "1-64 characters from A-Z a-z 0-9 - _",
        )
    })?;
    let safe = match (o.safe_action, &f.safe_action) {
        (Some(a), _) => a,
        (None, Some(a)) => a
            .parse::<SafeAction>()
            .map_err(|_| origin.bad("safe_action", a, "brake, zero-torque"))?,
        (None, None) => SafeAction::Brake,
    };
    let level = o
        .log_level
        .clone()
        .or(f.log.level.clone())
        .unwrap_or_else(|| "info".into());
    if !LEVELS.contains(&level.as_str()) {
        return Err(origin.bad("log.level", &level, LEVELS.join(", ")));
    }
    Ok(Config {
        namespace,
        priority: match o.priority {
            Some(p) => p,
            None => origin.range("priority", f.priority.unwrap_or(0), 0, 99)? as i32,
        },
        cpu: match (o.cpu, f.cpu) {
            (Some(c), _) => Some(c),
            (None, Some(c)) => Some(origin.range("cpu", c, 0, 1023)? as u16),
            (None, None) => None,
        },
        lock_memory: o.lock_memory || f.lock_memory.unwrap_or(false),
        safe_action: safe.as_str().into(),
        plant: o.plant.clone().or(f.plant.clone()),
        torque_ms: o.torque_ms.map_or_else(
            || {
                origin.range(
                    "deadlines.torque_ms",
                    f.deadlines.torque_ms.unwrap_or(3),
                    1,
                    1000,
                )
            },
            Ok,
        )?,
        client_ms: origin.range(
            "deadlines.client_ms",
            f.deadlines.client_ms.unwrap_or(1000),
            100,
            600_000,
        )?,
        log_format: o.log_format.or(f.log.format).unwrap_or_default(),
        log_level: level,
        file: path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Config, ConfigError> {
        let f: ConfigFile = toml::from_str(text).unwrap();
        resolve(Some((Path::new("p.toml"), f)), &Overrides::default())
    }

    #[test]
    fn defaults_file_and_errors() {
        let c = resolve(None, &Overrides::default()).unwrap();
        assert_eq!((c.torque_ms, c.safe_action()), (3, SafeAction::Brake));
        let c = parse("safe_action = \"zero-torque\"\n[deadlines]\ntorque_ms = 10").unwrap();
        assert_eq!((c.torque_ms, c.safe_action()), (10, SafeAction::ZeroTorque));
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
    }
}
