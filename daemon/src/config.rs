//! `fofpidd`'s configuration: a TOML file (`--config`), overridden by command-line flags, checked
//! in one place with errors that name the file, the key and what is allowed.
//!
//! ```toml
//! namespace = "fofpid"
//! trigger = "timer"          # timer | state
//! priority = 80              # SCHED_FIFO 1-99, 0 = default scheduler
//! cpu = 1                    # pin the cycle thread (optional)
//! lock_memory = true
//! cpu_dma_latency_us = 0     # hold /dev/cpu_dma_latency at this (0-10000 µs) while running
//! hold_cpu_dma_latency = true  # false: leave CPU idle states to the kernel (saves power)
//! phase_us = 500             # timer trigger: deadline after the plant's publish, 0-999
//! spin_us = 300              # busy-poll after a cycle, 0-1000
//! allow_inject = false       # accept `inject` (cycle stalls) for watchdog tests
//!
//! [deadlines]
//! state_periods = 3          # no fresh joint state for this many periods → fault, 1-1000
//! first_state_ms = 1000      # the first state of a run, 10-60000
//! client_ms = 1000           # the run's client must renew within this, 100-600000
//!
//! [limits]
//! max_gl_memory = 10000      # largest Grünwald–Letnikov memory a load may ask for, 1-10000
//!
//! [log]
//! format = "text"            # text | json
//! level = "info"             # error | warn | info | debug | trace
//!
//! [startup]                  # optional: a controller loaded at start
//! controller = "fofpd-fopid"
//! gains = "tuned"            # a built-in set or a gain file
//!
//! [fallback]                 # optional: takes over in the same cycle when the loaded
//! controller = "iofpd-i"     # controller's output is not finite (or stays saturated)
//! gains = "tuned"
//! reference = "hold"         # hold | trajectory: hold the joints where they are, or track
//! saturated_ms = 0           # also take over after this long at the torque limit, 0-60000 (0: never)
//! ```

use std::path::{Path, PathBuf};

use control::operators::MAX_GL_MEMORY;
use control::ControllerId;
use serde::{Deserialize, Serialize};
use shm_schema::{Trigger, DEFAULT_NAMESPACE};
use svc::config::{read_toml, Origin};
use svc::log::{LogFormat, LEVELS};
use svc::ConfigError;

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DeadlinesFile {
    pub state_periods: Option<u64>,
    pub first_state_ms: Option<u64>,
    pub client_ms: Option<u64>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LimitsFile {
    pub max_gl_memory: Option<u64>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LogFile {
    pub format: Option<LogFormat>,
    pub level: Option<String>,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StartupFile {
    pub controller: String,
    pub gains: String,
}

#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FallbackFile {
    pub controller: String,
    pub gains: Option<String>,
    pub reference: Option<String>,
    pub saturated_ms: Option<u64>,
}

/// The checked `[fallback]`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FallbackSetting {
    pub controller: String,
    pub gains: String,
    /// Hold the joints where they are (`reference = "hold"`), or track the trajectory.
    pub hold: bool,
    /// 0: saturation never hands over.
    pub saturated_ms: u64,
}

/// The file, every key optional (defaults below).
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    pub namespace: Option<String>,
    pub trigger: Option<String>,
    pub priority: Option<i64>,
    pub cpu: Option<i64>,
    pub lock_memory: Option<bool>,
    pub cpu_dma_latency_us: Option<u64>,
    pub hold_cpu_dma_latency: Option<bool>,
    pub phase_us: Option<u64>,
    pub spin_us: Option<u64>,
    pub allow_inject: Option<bool>,
    /// A plant file whose [arm] is the controllers' model (feedback linearisation).
    pub nominal: Option<PathBuf>,
    #[serde(default)]
    pub deadlines: DeadlinesFile,
    #[serde(default)]
    pub limits: LimitsFile,
    #[serde(default)]
    pub log: LogFile,
    pub startup: Option<StartupFile>,
    pub fallback: Option<FallbackFile>,
}

/// The checked configuration the daemon runs with.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Config {
    pub namespace: String,
    pub trigger: String,
    pub priority: i32,
    pub cpu: Option<u16>,
    pub lock_memory: bool,
    /// The `/dev/cpu_dma_latency` request held while running, µs (`None`: none).
    pub cpu_dma_latency_us: Option<u64>,
    pub phase_us: u64,
    pub spin_us: u64,
    pub allow_inject: bool,
    /// The controllers' model file (`--nominal`); `None`: Table I's arm.
    pub nominal: Option<PathBuf>,
    pub state_periods: u64,
    pub first_state_ms: u64,
    pub client_ms: u64,
    pub max_gl_memory: u64,
    pub log_format: LogFormat,
    pub log_level: String,
    /// `(controller, gain set)` loaded at start.
    pub startup: Option<(String, String)>,
    /// The fallback controller, if one is configured.
    pub fallback: Option<FallbackSetting>,
    /// Where the file values came from, if a file was read.
    pub file: Option<PathBuf>,
}

impl Config {
    pub fn trigger(&self) -> Trigger {
        self.trigger.parse().unwrap_or(Trigger::Timer)
    }
}

/// Command-line values that override the file.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    pub namespace: Option<String>,
    pub trigger: Option<Trigger>,
    pub priority: Option<i32>,
    pub cpu: Option<u16>,
    pub no_mlock: bool,
    pub cpu_dma_latency_us: Option<u64>,
    pub no_cpu_dma_latency: bool,
    pub phase_us: Option<u64>,
    pub spin_us: Option<u64>,
    pub allow_inject: bool,
    pub nominal: Option<PathBuf>,
    pub state_periods: Option<u64>,
    pub log_format: Option<LogFormat>,
    pub log_level: Option<String>,
}

impl ConfigFile {
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        read_toml(path)
    }
}

/// Merges defaults, the file and the flags, and checks every value.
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
    let trigger = match (o.trigger, &f.trigger) {
        (Some(t), _) => t,
        (None, Some(t)) => t
            .parse::<Trigger>()
            .map_err(|_| origin.bad("trigger", t, "timer, state"))?,
        (None, None) => Trigger::Timer,
    };
    let priority = match o.priority {
        Some(p) => p,
        None => origin.range("priority", f.priority.unwrap_or(80), 0, 99)? as i32,
    };
    let cpu = match (o.cpu, f.cpu) {
        (Some(c), _) => Some(c),
        (None, Some(c)) => Some(origin.range("cpu", c, 0, 1023)? as u16),
        (None, None) => None,
    };
    let d = &f.deadlines;
    let level = o
        .log_level
        .clone()
        .or(f.log.level.clone())
        .unwrap_or_else(|| "info".into());
    if !LEVELS.contains(&level.as_str()) {
        return Err(origin.bad("log.level", &level, LEVELS.join(", ")));
    }
    let startup = match &f.startup {
        None => None,
        Some(s) => {
            let id: ControllerId = s.controller.parse().map_err(|_| {
                origin.bad(
                    "startup.controller",
                    &s.controller,
                    control::structures::valid_controllers(),
                )
            })?;
            control::GainSet::resolve(&s.gains, id)
                .map_err(|e| origin.bad("startup.gains", &s.gains, e.to_string()))?;
            Some((s.controller.clone(), s.gains.clone()))
        }
    };
    let fallback = match &f.fallback {
        None => None,
        Some(fb) => {
            let id: ControllerId = fb.controller.parse().map_err(|_| {
                origin.bad(
                    "fallback.controller",
                    &fb.controller,
                    control::structures::valid_controllers(),
                )
            })?;
            let gains = fb.gains.clone().unwrap_or_else(|| "tuned".into());
            control::GainSet::resolve(&gains, id)
                .map_err(|e| origin.bad("fallback.gains", &gains, e.to_string()))?;
            let hold = match fb.reference.as_deref().unwrap_or("hold") {
                "hold" => true,
                "trajectory" => false,
                other => return Err(origin.bad("fallback.reference", other, "hold, trajectory")),
            };
            Some(FallbackSetting {
                controller: fb.controller.clone(),
                gains,
                hold,
                saturated_ms: origin.range(
                    "fallback.saturated_ms",
                    fb.saturated_ms.unwrap_or(0),
                    0,
                    60_000,
                )?,
            })
        }
    };
    Ok(Config {
        namespace,
        trigger: trigger.as_str().into(),
        priority,
        cpu,
        lock_memory: !o.no_mlock && f.lock_memory.unwrap_or(true),
        cpu_dma_latency_us: if o.no_cpu_dma_latency || f.hold_cpu_dma_latency == Some(false) {
            None
        } else {
            Some(o.cpu_dma_latency_us.map_or_else(
                || {
                    origin.range(
                        "cpu_dma_latency_us",
                        f.cpu_dma_latency_us.unwrap_or(0),
                        0,
                        10_000,
                    )
                },
                Ok,
            )?)
        },
        phase_us: o.phase_us.map_or_else(
            || origin.range("phase_us", f.phase_us.unwrap_or(500), 0, 999),
            Ok,
        )?,
        spin_us: o.spin_us.map_or_else(
            || origin.range("spin_us", f.spin_us.unwrap_or(300), 0, 1000),
            Ok,
        )?,
        allow_inject: o.allow_inject || f.allow_inject.unwrap_or(false),
        nominal: o.nominal.clone().or(f.nominal.clone()),
        state_periods: o.state_periods.map_or_else(
            || {
                origin.range(
                    "deadlines.state_periods",
                    d.state_periods.unwrap_or(3),
                    1,
                    1000,
                )
            },
            Ok,
        )?,
        first_state_ms: origin.range(
            "deadlines.first_state_ms",
            d.first_state_ms.unwrap_or(1000),
            10,
            60_000,
        )?,
        client_ms: origin.range(
            "deadlines.client_ms",
            d.client_ms.unwrap_or(1000),
            100,
            600_000,
        )?,
        max_gl_memory: origin.range(
            "limits.max_gl_memory",
            f.limits.max_gl_memory.unwrap_or(MAX_GL_MEMORY as u64),
            1,
            MAX_GL_MEMORY as u64,
        )?,
        log_format: o.log_format.or(f.log.format).unwrap_or_default(),
        log_level: level,
        startup,
        fallback,
        file: path,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Config, ConfigError> {
        let f: ConfigFile = toml::from_str(text).map_err(|e| ConfigError::Syntax {
            file: "t.toml".into(),
            message: e.to_string(),
        })?;
        resolve(Some((Path::new("t.toml"), f)), &Overrides::default())
    }

    #[test]
    fn defaults_and_overrides() {
        let c = resolve(None, &Overrides::default()).unwrap();
        assert_eq!((c.priority, c.state_periods, c.client_ms), (80, 3, 1000));
        assert_eq!(c.trigger(), Trigger::Timer);
        let c =
            parse("priority = 10\ntrigger = \"state\"\n[deadlines]\nstate_periods = 7\n").unwrap();
        assert_eq!(
            (c.priority, c.state_periods, c.trigger()),
            (10, 7, Trigger::State)
        );
        let f: ConfigFile = toml::from_str("priority = 10").unwrap();
        let o = Overrides {
            priority: Some(50),
            no_mlock: true,
            ..Default::default()
        };
        let c = resolve(Some((Path::new("t.toml"), f)), &o).unwrap();
        assert_eq!((c.priority, c.lock_memory), (50, false), "flags win");
        assert_eq!(c.cpu_dma_latency_us, Some(0), "held at 0 µs by default");
        let c = parse("hold_cpu_dma_latency = false").unwrap();
        assert_eq!(c.cpu_dma_latency_us, None);
        let e = parse("cpu_dma_latency_us = 20000").unwrap_err().to_string();
        assert!(
            e.contains("cpu_dma_latency_us") && e.contains("0 to 10000"),
            "{e}"
        );
    }

    #[test]
    fn bad_values_name_the_file_key_and_range() {
        let e = parse("priority = 120").unwrap_err().to_string();
        assert!(
            e.contains("t.toml") && e.contains("`priority` = 120") && e.contains("0 to 99"),
            "{e}"
        );
        let e = parse("[deadlines]\nstate_periods = 0")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("deadlines.state_periods") && e.contains("1 to 1000"),
            "{e}"
        );
        let e = parse("trigger = \"fast\"").unwrap_err().to_string();
        assert!(e.contains("trigger") && e.contains("timer, state"), "{e}");
        let e = parse("[limits]\nmax_gl_memory = 10000000")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("limits.max_gl_memory") && e.contains("1 to 10000"),
            "{e}"
        );
        let e = parse("[log]\nlevel = \"loud\"").unwrap_err().to_string();
        assert!(e.contains("log.level") && e.contains("debug"), "{e}");
        let e = parse("[startup]\ncontroller = \"pid\"\ngains = \"tuned\"")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("startup.controller") && e.contains("fofpd-fopid"),
            "{e}"
        );
        let e = parse("colour = true").unwrap_err().to_string();
        assert!(e.contains("unknown field `colour`"), "{e}");
    }

    #[test]
    fn fallback_is_checked() {
        let c = parse("[fallback]\ncontroller = \"ob-iofpid\"").unwrap();
        let f = c.fallback.unwrap();
        assert_eq!(
            (f.gains.as_str(), f.hold, f.saturated_ms),
            ("tuned", true, 0)
        );
        let e = parse("[fallback]\ncontroller = \"ob-iofpid\"\nreference = \"home\"")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fallback.reference") && e.contains("hold, trajectory"),
            "{e}"
        );
        let e = parse("[fallback]\ncontroller = \"ob-iofpid\"\nsaturated_ms = 70000")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fallback.saturated_ms") && e.contains("0 to 60000"),
            "{e}"
        );
        let e = parse("[fallback]\ncontroller = \"pd\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("fallback.controller"), "{e}");
    }

    /// `[startup]` takes every built-in set by name, `hardware` (with its filters) included.
    #[test]
    fn startup_takes_the_hardware_set() {
        let c = parse("[startup]\ncontroller = \"fofpd-fopid\"\ngains = \"hardware\"").unwrap();
        assert_eq!(
            c.startup,
            Some(("fofpd-fopid".to_string(), "hardware".to_string()))
        );
        let g = control::GainSet::resolve("hardware", ControllerId::FofpdFopid).unwrap();
        assert!(g.gains.filters().iter().all(Option::is_some));
    }
}
