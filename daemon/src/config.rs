//! `fofpidd`'s configuration: every setting defined once in [`PARAMS`] (key, type, default,
//! range, help), which makes the flags, reads and checks the TOML file (`--config`) with errors
//! that name the file, the key and what is allowed, and prints `--check-config`. Flags win over
//! the file; the file over the defaults.
//!
//! `fofpidd --help` lists every setting with its range, default and file key; the shipped
//! `deploy/fofpidd.toml` is a commented file with each of them (a test holds it to [`PARAMS`]).

use std::path::{Path, PathBuf};

use control::operators::MAX_GL_MEMORY;
use control::ControllerId;
use serde::Serialize;
use shm_schema::Trigger;
use svc::log::LogFormat;
use svc::params::{self, Flag, Param, Settings, Value};
use svc::ConfigError;

fn controller_ok(s: &str) -> Result<(), String> {
    s.parse::<ControllerId>()
        .map(|_| ())
        .map_err(|_| control::structures::valid_controllers())
}

/// Every setting of fofpidd: the file's key, the flag, the type and range, the default, the help.
pub const PARAMS: &[Param] = &[
    params::NAMESPACE,
    Param::choice("trigger", Flag::Value("trigger"), &["timer", "state"], "timer").help(
        "What starts a cycle in free coupling: a timer a phase after the plant's publish, or each fresh state",
    ),
    Param::int("priority", Flag::Value("priority"), 0, 99, Some(80))
        .help("SCHED_FIFO priority of the cycle thread; 0 keeps the default scheduler"),
    Param::int("cpu", Flag::Value("cpu"), 0, 1023, None).help("Pin the cycle thread to this CPU"),
    Param::bool("lock_memory", Flag::Switch("no-mlock"), true)
        .help("Lock the process's memory (mlockall), so no page fault stalls the cycle"),
    Param::int("cpu_dma_latency_us", Flag::Value("cpu-dma-latency-us"), 0, 10_000, Some(0)).help(
        "Hold /dev/cpu_dma_latency at this many µs while running, as cyclictest does: keeps CPUs out of deep idle states, which halves the timer's wake-up median on a VM, at the cost of power",
    ),
    Param::bool("hold_cpu_dma_latency", Flag::Switch("no-cpu-dma-latency"), true)
        .help("Hold the cpu_dma_latency request while running (false leaves CPU idle states to the kernel and saves power)"),
    Param::int("phase_us", Flag::Value("phase-us"), 0, 999, Some(500))
        .help("Timer trigger: how long after the plant publishes a state the cycle wakes, µs"),
    Param::int("spin_us", Flag::Value("spin-us"), 0, 1000, Some(timing::poll::SPIN_AFTER_CYCLE_US as i64))
        .help("Waiting for a state: busy-poll this long after a cycle before sleeping, µs"),
    Param::bool("allow_inject", Flag::Switch("allow-inject"), false)
        .help("Accept `inject` commands (cycle stalls, a NaN output) for fault tests; never in production"),
    Param::path("nominal", Flag::Value("nominal")).help(
        "The controllers' model for feedback linearisation from this plant file's [arm], instead of Table I's (model mismatch on purpose)",
    ),
    params::STATE_PERIODS,
    Param::int("deadlines.first_state_ms", Flag::Value("first-state-ms"), 10, 60_000, Some(1000))
        .help("The first joint state of a run must come within this many ms"),
    params::CLIENT_MS,
    Param::int(
        "limits.max_gl_memory",
        Flag::Value("max-gl-memory"),
        1,
        MAX_GL_MEMORY as i64,
        Some(MAX_GL_MEMORY as i64),
    )
    .help("Largest Grünwald–Letnikov memory a load may ask for"),
    params::LOG_FORMAT,
    params::LOG_LEVEL,
    Param::text("startup.controller", Flag::None, None)
        .help("A controller loaded at start (with startup.gains)")
        .checked(controller_ok)
        .in_optional_section(),
    Param::text("startup.gains", Flag::None, None)
        .help("Its gains: a built-in set or a gain file")
        .in_optional_section(),
    Param::text("fallback.controller", Flag::None, None)
        .help("Takes over in the same cycle when the loaded controller's output is not finite (or stays saturated)")
        .checked(controller_ok)
        .in_optional_section(),
    Param::text("fallback.gains", Flag::None, Some("tuned"))
        .help("The fallback's gains: a built-in set or a gain file")
        .in_optional_section(),
    Param::choice("fallback.reference", Flag::None, &["hold", "trajectory"], "hold")
        .help("Hold the joints where they are at the take-over, or track the trajectory")
        .in_optional_section(),
    Param::int("fallback.saturated_ms", Flag::None, 0, 60_000, Some(0))
        .help("Also take over after this long at the torque limit (0: never)")
        .in_optional_section(),
];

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

/// The checked configuration the daemon runs with: [`PARAMS`]' values, typed, under the
/// same names.
#[derive(Clone, Debug)]
pub struct Config {
    pub namespace: String,
    pub trigger: Trigger,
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
    /// Every value and where it came from (`--check-config` prints them).
    pub settings: Settings,
}

/// Reads `file` (if any), merges it with the defaults and `flags`, and checks everything.
pub fn load(file: Option<&Path>, flags: &[(&'static str, Value)]) -> Result<Config, ConfigError> {
    let table = file.map(params::read_table).transpose()?;
    let settings = params::resolve(PARAMS, file.zip(table.as_ref()), flags)?;
    from_settings(settings)
}

/// A configuration file's text, checked as `load` would (for tests and fuzzing).
pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
    let table = params::parse_table(text, path)?;
    from_settings(params::resolve(PARAMS, Some((path, &table)), &[])?)
}

/// The typed configuration, with the checks that involve more than one key.
pub fn from_settings(s: Settings) -> Result<Config, ConfigError> {
    let origin = s
        .file
        .as_deref()
        .map_or_else(svc::config::Origin::flags, svc::config::Origin::file);
    // A controller and its gains: the gains must exist for that controller.
    let pair = |section: &str| -> Result<Option<(String, String)>, ConfigError> {
        let (ck, gk) = (format!("{section}.controller"), format!("{section}.gains"));
        match (s.text(&ck), s.text(&gk)) {
            (None, None) => Ok(None),
            (Some(c), Some(g)) => {
                let id: ControllerId = c
                    .parse()
                    .map_err(|_| origin.bad(&ck, c, control::structures::valid_controllers()))?;
                control::GainSet::resolve(g, id).map_err(|e| origin.bad(&gk, g, e.to_string()))?;
                Ok(Some((c.to_string(), g.to_string())))
            }
            (None, Some(_)) => {
                Err(origin.bad(&ck, "(missing)", format!("[{section}] needs a controller")))
            }
            (Some(_), None) => {
                Err(origin.bad(&gk, "(missing)", format!("[{section}] needs gains")))
            }
        }
    };
    let startup = pair("startup")?;
    let fallback = pair("fallback")?.map(|(controller, gains)| FallbackSetting {
        controller,
        gains,
        hold: s.text("fallback.reference") != Some("trajectory"),
        saturated_ms: s.uint("fallback.saturated_ms"),
    });
    Ok(Config {
        namespace: s.text("namespace").unwrap_or_default().to_string(),
        trigger: s
            .text("trigger")
            .and_then(|t| t.parse().ok())
            .unwrap_or(Trigger::Timer),
        priority: s.int("priority").unwrap_or(0) as i32,
        cpu: s.int("cpu").map(|c| c as u16),
        lock_memory: s.bool("lock_memory"),
        cpu_dma_latency_us: s
            .bool("hold_cpu_dma_latency")
            .then(|| s.uint("cpu_dma_latency_us")),
        phase_us: s.uint("phase_us"),
        spin_us: s.uint("spin_us"),
        allow_inject: s.bool("allow_inject"),
        nominal: s.text("nominal").map(PathBuf::from),
        state_periods: s.uint(params::STATE_PERIODS.key),
        first_state_ms: s.uint("deadlines.first_state_ms"),
        client_ms: s.uint(params::CLIENT_MS.key),
        max_gl_memory: s.uint("limits.max_gl_memory"),
        log_format: match s.text("log.format") {
            Some("json") => LogFormat::Json,
            _ => LogFormat::Text,
        },
        log_level: s.text("log.level").unwrap_or("info").to_string(),
        startup,
        fallback,
        settings: s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Config, ConfigError> {
        super::parse(text, Path::new("t.toml"))
    }

    #[test]
    fn defaults_and_overrides() {
        let c = load(None, &[]).unwrap();
        assert_eq!((c.priority, c.state_periods, c.client_ms), (80, 3, 1000));
        assert_eq!(c.trigger, Trigger::Timer);
        assert_eq!(c.max_gl_memory, MAX_GL_MEMORY as u64);
        let c =
            parse("priority = 10\ntrigger = \"state\"\n[deadlines]\nstate_periods = 7\n").unwrap();
        assert_eq!(
            (c.priority, c.state_periods, c.trigger),
            (10, 7, Trigger::State)
        );
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("t.toml");
        std::fs::write(&f, "priority = 10").unwrap();
        let c = load(
            Some(&f),
            &[
                ("priority", Value::Int(50)),
                ("lock_memory", Value::Bool(false)),
            ],
        )
        .unwrap();
        assert_eq!((c.priority, c.lock_memory), (50, false), "flags win");
        assert_eq!(c.cpu_dma_latency_us, Some(0), "held at 0 µs by default");
        drop(dir);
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
        let e = parse("[startup]\ncontroller = \"fofpd-i\"")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("startup.gains") && e.contains("needs gains"),
            "{e}"
        );
        let e = parse("colour = true").unwrap_err().to_string();
        assert!(e.contains("unknown key `colour`"), "{e}");
    }

    #[test]
    fn fallback_is_checked() {
        let c = parse("[fallback]\ncontroller = \"ob-iofpid\"").unwrap();
        let f = c.fallback.unwrap();
        assert_eq!(
            (f.gains.as_str(), f.hold, f.saturated_ms),
            ("tuned", true, 0)
        );
        assert!(parse("").unwrap().fallback.is_none(), "no [fallback]: none");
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

    /// `--check-config` prints a file that reads back to the same configuration.
    #[test]
    fn the_printed_configuration_reads_back() {
        let c = parse("priority = 7\n[fallback]\ncontroller = \"ob-iofpid\"\n").unwrap();
        let text = c.settings.to_toml();
        let again = parse(&text).unwrap();
        assert_eq!(again.settings.to_toml(), text);
        assert_eq!((again.priority, again.fallback), (7, c.fallback));
    }
}
