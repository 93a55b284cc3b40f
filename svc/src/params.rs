//! Each setting of a service defined once — key, type, default, range and help — as a
//! [`Param`] in the service's table, as ros2_control declares its parameters. The same table
//! makes the command-line flags (with their ranges and help), reads and checks the TOML file
//! (unknown keys, types and ranges refused by key), merges defaults → file → flags, and
//! prints the result for `--check-config` as a file that reads back the same.
//!
//! Settings two programs share (the log's, the client lease) and the two deadlines that
//! `fofpidctl calibrate` advises on are defined here, once.

use std::path::Path;

use crate::config::{ConfigError, Origin};

/// What a setting holds, and what is allowed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// An integer in `min..=max`.
    Int {
        min: i64,
        max: i64,
    },
    Bool,
    /// One of these words.
    Choice(&'static [&'static str]),
    /// A string (checked by the param's `check`, if it has one).
    Text,
    /// A file's path.
    Path,
}

/// A setting's default.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Default {
    /// Unset unless given.
    None,
    Int(i64),
    Bool(bool),
    Str(&'static str),
}

/// How a setting is given on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flag {
    /// In the file only.
    None,
    /// `--NAME VALUE`.
    Value(&'static str),
    /// `--NAME`, which sets a `Bool` setting to the opposite of its default.
    Switch(&'static str),
}

/// A further check of a text value: `Err(what is allowed)`.
pub type Check = fn(&str) -> Result<(), String>;

/// One setting of a service.
#[derive(Clone, Copy, Debug)]
pub struct Param {
    /// The file's key, `section.name` for one in a `[section]`.
    pub key: &'static str,
    pub flag: Flag,
    pub kind: Kind,
    pub default: Default,
    /// One sentence or two for `--help` and the docs.
    pub help: &'static str,
    /// A further check of a `Text` value: `Err(what is allowed)`.
    pub check: Option<Check>,
    /// Its `[section]` is optional as a whole: without any of its keys in the file, this
    /// setting is unset, default and all.
    pub optional_section: bool,
}

impl Param {
    const fn new(key: &'static str, flag: Flag, kind: Kind, default: Default) -> Param {
        Param {
            key,
            flag,
            kind,
            default,
            help: "",
            check: None,
            optional_section: false,
        }
    }
    pub const fn int(
        key: &'static str,
        flag: Flag,
        min: i64,
        max: i64,
        default: Option<i64>,
    ) -> Param {
        let d = match default {
            Some(v) => Default::Int(v),
            None => Default::None,
        };
        Param::new(key, flag, Kind::Int { min, max }, d)
    }
    pub const fn bool(key: &'static str, flag: Flag, default: bool) -> Param {
        Param::new(key, flag, Kind::Bool, Default::Bool(default))
    }
    pub const fn choice(
        key: &'static str,
        flag: Flag,
        choices: &'static [&'static str],
        default: &'static str,
    ) -> Param {
        Param::new(key, flag, Kind::Choice(choices), Default::Str(default))
    }
    pub const fn text(key: &'static str, flag: Flag, default: Option<&'static str>) -> Param {
        let d = match default {
            Some(v) => Default::Str(v),
            None => Default::None,
        };
        Param::new(key, flag, Kind::Text, d)
    }
    pub const fn path(key: &'static str, flag: Flag) -> Param {
        Param::new(key, flag, Kind::Path, Default::None)
    }
    pub const fn help(mut self, help: &'static str) -> Param {
        self.help = help;
        self
    }
    pub const fn checked(mut self, check: Check) -> Param {
        self.check = Some(check);
        self
    }
    pub const fn in_optional_section(mut self) -> Param {
        self.optional_section = true;
        self
    }

    /// The flag's name with its dashes (`--priority`), if it has one.
    pub fn flag_name(&self) -> Option<String> {
        match self.flag {
            Flag::None => None,
            Flag::Value(n) | Flag::Switch(n) => Some(format!("--{n}")),
        }
    }

    /// What is allowed, for messages and help.
    pub fn allowed(&self) -> String {
        match self.kind {
            Kind::Int { min, max } => format!("{min} to {max}"),
            Kind::Bool => "true, false".into(),
            Kind::Choice(c) => c.join(", "),
            Kind::Text => "a string".into(),
            Kind::Path => "a file's path".into(),
        }
    }

    fn section(&self) -> Option<&'static str> {
        self.key.split_once('.').map(|(s, _)| s)
    }

    fn default_value(&self) -> Option<Value> {
        match self.default {
            Default::None => None,
            Default::Int(v) => Some(Value::Int(v)),
            Default::Bool(b) => Some(Value::Bool(b)),
            Default::Str(s) => Some(Value::Str(s.into())),
        }
    }

    /// `--help` text: the help, what is allowed, the default and the file's key.
    pub fn flag_help(&self) -> String {
        let mut h = self.help.to_string();
        match (self.flag, self.kind) {
            (Flag::Switch(_), _) => {
                let set = !matches!(self.default, Default::Bool(true));
                h.push_str(&format!(
                    " [file: {}, default {}; this flag sets {set}]",
                    self.key, !set
                ));
                return h;
            }
            // (clap lists a choice's words itself)
            (_, Kind::Int { .. }) => h.push_str(&format!(" ({})", self.allowed())),
            _ => {}
        }
        match self.default {
            Default::Int(v) if !matches!(self.flag, Flag::Switch(_)) => {
                h.push_str(&format!(" [default: {v}]"))
            }
            Default::Str(s) => h.push_str(&format!(" [default: {s}]")),
            _ => {}
        }
        h.push_str(&format!(" [file: {}]", self.key));
        h
    }

    /// Checks `value` for this setting; `origin` and `name` (key or flag) for the message.
    fn check_value(&self, origin: &Origin, name: &str, value: &Value) -> Result<(), ConfigError> {
        let ok = match (self.kind, value) {
            (Kind::Int { min, max }, Value::Int(v)) => (min..=max).contains(v),
            (Kind::Bool, Value::Bool(_)) => true,
            (Kind::Choice(c), Value::Str(s)) => c.contains(&s.as_str()),
            (Kind::Text | Kind::Path, Value::Str(s)) => {
                if let (Some(check), Kind::Text) = (self.check, self.kind) {
                    if let Err(allowed) = check(s) {
                        return Err(origin.bad(name, value, allowed));
                    }
                }
                true
            }
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            Err(origin.bad(name, value, self.allowed()))
        }
    }
}

/// A setting's value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Value {
    Int(i64),
    Bool(bool),
    Str(String),
}

impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Int(v) => write!(f, "{v}"),
            Value::Bool(b) => write!(f, "{b}"),
            Value::Str(s) => write!(f, "{s:?}"),
        }
    }
}

impl Value {
    fn of_toml(v: &toml::Value) -> Option<Value> {
        match v {
            toml::Value::Integer(i) => Some(Value::Int(*i)),
            toml::Value::Boolean(b) => Some(Value::Bool(*b)),
            toml::Value::String(s) => Some(Value::Str(s.clone())),
            _ => None,
        }
    }
    fn to_toml(&self) -> toml::Value {
        match self {
            Value::Int(v) => toml::Value::Integer(*v),
            Value::Bool(b) => toml::Value::Boolean(*b),
            Value::Str(s) => toml::Value::String(s.clone()),
        }
    }
}

/// Where a setting's value came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    Default,
    File,
    Flag,
}

/// The settings of a service, resolved and checked.
#[derive(Clone, Debug)]
pub struct Settings {
    params: &'static [Param],
    values: Vec<(Option<Value>, Source)>,
    /// The file read, if one was.
    pub file: Option<std::path::PathBuf>,
}

impl Settings {
    fn index(&self, key: &str) -> usize {
        self.params
            .iter()
            .position(|p| p.key == key)
            // A key the service's own code names: a programming error, not input.
            .unwrap_or_else(|| panic!("no setting `{key}` in this service's table"))
    }
    fn get(&self, key: &str) -> Option<&Value> {
        self.values[self.index(key)].0.as_ref()
    }
    /// An `Int` setting (`None`: unset).
    pub fn int(&self, key: &str) -> Option<i64> {
        match self.get(key) {
            Some(Value::Int(v)) => Some(*v),
            _ => None,
        }
    }
    /// An `Int` setting with a default, as `u64` (its range is checked to be non-negative).
    pub fn uint(&self, key: &str) -> u64 {
        self.int(key).map_or(0, |v| v.max(0) as u64)
    }
    pub fn bool(&self, key: &str) -> bool {
        matches!(self.get(key), Some(Value::Bool(true)))
    }
    /// A `Text`, `Choice` or `Path` setting (`None`: unset).
    pub fn text(&self, key: &str) -> Option<&str> {
        match self.get(key) {
            Some(Value::Str(s)) => Some(s),
            _ => None,
        }
    }
    pub fn source(&self, key: &str) -> Source {
        self.values[self.index(key)].1
    }

    /// Every setting that has a value, as a TOML file that reads back to the same settings,
    /// in the table's order.
    pub fn to_toml(&self) -> String {
        let mut out = String::new();
        let set = || {
            self.params
                .iter()
                .zip(&self.values)
                .filter_map(|(p, (v, _))| Some((p, v.as_ref()?)))
        };
        for (p, v) in set().filter(|(p, _)| p.section().is_none()) {
            out.push_str(&format!("{} = {}\n", p.key, v.to_toml()));
        }
        let mut done: Vec<&str> = Vec::new();
        for (p, _) in set() {
            let Some(section) = p.section() else { continue };
            if done.contains(&section) {
                continue;
            }
            done.push(section);
            out.push_str(&format!("\n[{section}]\n"));
            for (q, v) in set().filter(|(q, _)| q.section() == Some(section)) {
                let name = &q.key[section.len() + 1..];
                out.push_str(&format!("{name} = {}\n", v.to_toml()));
            }
        }
        out
    }
}

/// Reads a TOML file as a table, with errors that name the file.
pub fn read_table(path: &Path) -> Result<toml::Table, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    parse_table(&text, path)
}

/// Parses TOML text as a table; `path` names it in errors.
pub fn parse_table(text: &str, path: &Path) -> Result<toml::Table, ConfigError> {
    text.parse::<toml::Table>()
        .map_err(|e| ConfigError::Syntax {
            file: path.to_path_buf(),
            message: e.to_string(),
        })
}

/// Merges the defaults of `params`, the file's values and the flags' (in that order, later
/// wins), checking each: a key the table does not have, a value of the wrong type or out of
/// range is refused with the file (or "command line"), the key (or flag) and what is allowed.
pub fn resolve(
    params: &'static [Param],
    file: Option<(&Path, &toml::Table)>,
    flags: &[(&'static str, Value)],
) -> Result<Settings, ConfigError> {
    let mut values: Vec<(Option<Value>, Source)> = params
        .iter()
        .map(|p| (p.default_value(), Source::Default))
        .collect();
    if let Some((path, table)) = file {
        let origin = Origin::file(path);
        let mut given = Vec::new();
        walk(params, &origin, path, table, "", &mut given)?;
        for (i, v) in given {
            values[i] = (Some(v), Source::File);
        }
    }
    // An optional section that is absent leaves its settings unset, defaults and all.
    for (i, p) in params.iter().enumerate() {
        if p.optional_section {
            let section = p.section();
            let present = params
                .iter()
                .zip(&values)
                .any(|(q, (_, src))| q.section() == section && *src == Source::File);
            if !present {
                values[i] = (None, Source::Default);
            }
        }
    }
    let origin = Origin::flags();
    for (key, v) in flags {
        let Some(i) = params.iter().position(|p| p.key == *key) else {
            continue;
        };
        let p = &params[i];
        let name = p.flag_name().unwrap_or_else(|| p.key.to_string());
        p.check_value(&origin, &name, v)?;
        values[i] = (Some(v.clone()), Source::Flag);
    }
    Ok(Settings {
        params,
        values,
        file: file.map(|(p, _)| p.to_path_buf()),
    })
}

fn walk(
    params: &'static [Param],
    origin: &Origin,
    path: &Path,
    table: &toml::Table,
    prefix: &str,
    given: &mut Vec<(usize, Value)>,
) -> Result<(), ConfigError> {
    for (k, v) in table {
        let key = format!("{prefix}{k}");
        if let toml::Value::Table(inner) = v {
            let section = format!("{key}.");
            if prefix.is_empty() && params.iter().any(|p| p.key.starts_with(&section)) {
                walk(params, origin, path, inner, &section, given)?;
                continue;
            }
        }
        let Some(i) = params.iter().position(|p| p.key == key) else {
            let keys: Vec<&str> = params.iter().map(|p| p.key).collect();
            return Err(ConfigError::Syntax {
                file: path.to_path_buf(),
                message: format!("unknown key `{key}`; the keys are: {}", keys.join(", ")),
            });
        };
        let p = &params[i];
        let value = Value::of_toml(v).ok_or_else(|| origin.bad(&key, v, p.allowed()))?;
        p.check_value(origin, &key, &value)?;
        given.push((i, value));
    }
    Ok(())
}

#[cfg(feature = "clap")]
mod cli {
    use super::*;
    use clap::{Arg, ArgAction, ArgMatches, Command};

    /// Adds a flag for every setting of `params` that has one.
    pub fn augment(mut cmd: Command, params: &'static [Param]) -> Command {
        for p in params {
            let arg = match p.flag {
                Flag::None => continue,
                Flag::Switch(name) => Arg::new(p.key).long(name).action(ArgAction::SetTrue),
                Flag::Value(name) => {
                    let a = Arg::new(p.key).long(name).action(ArgAction::Set);
                    match p.kind {
                        Kind::Int { min, max } => a
                            .value_parser(clap::value_parser!(i64).range(min..=max))
                            .value_name("N"),
                        Kind::Choice(c) => a
                            .value_parser(clap::builder::PossibleValuesParser::new(c))
                            .value_name(value_name(p.key)),
                        Kind::Bool => a.value_parser(clap::value_parser!(bool)),
                        Kind::Path => a.value_name("FILE"),
                        Kind::Text => a.value_name(value_name(p.key)),
                    }
                }
            };
            cmd = cmd.arg(arg.help(p.flag_help()));
        }
        negative_values(cmd)
    }

    /// Lets every option and argument that takes a value, in `cmd` and its subcommands, take
    /// one that starts with a minus and a digit. Without it clap reads `--state-periods -3` as a
    /// second flag `-3` and says "unexpected argument", where the value's own check names
    /// the option and the values it allows.
    pub fn negative_values(cmd: Command) -> Command {
        cmd.mut_args(|a| {
            if a.get_action().takes_values() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
        .mut_subcommands(negative_values)
    }

    /// `T::parse()`, with [`negative_values`]: the process's arguments, or clap's message
    /// and exit status.
    pub fn parse<T: clap::Parser>() -> T {
        T::from_arg_matches(&negative_values(T::command()).get_matches())
            .unwrap_or_else(|e| e.exit())
    }

    /// `FORMAT` for `log.format`: made once per flag at start-up, kept for the process.
    fn value_name(key: &str) -> &'static str {
        let name = key.rsplit('.').next().unwrap_or(key).to_uppercase();
        Box::leak(name.into_boxed_str())
    }

    /// The settings the command line gave.
    pub fn given(params: &'static [Param], m: &ArgMatches) -> Vec<(&'static str, Value)> {
        let mut out = Vec::new();
        for p in params {
            match p.flag {
                Flag::None => {}
                Flag::Switch(_) => {
                    if m.get_flag(p.key) {
                        let default = matches!(p.default, Default::Bool(true));
                        out.push((p.key, Value::Bool(!default)));
                    }
                }
                Flag::Value(_) => {
                    let v = match p.kind {
                        Kind::Int { .. } => m.get_one::<i64>(p.key).map(|v| Value::Int(*v)),
                        Kind::Bool => m.get_one::<bool>(p.key).map(|v| Value::Bool(*v)),
                        _ => m.get_one::<String>(p.key).map(|v| Value::Str(v.clone())),
                    };
                    if let Some(v) = v {
                        out.push((p.key, v));
                    }
                }
            }
        }
        out
    }
}

#[cfg(feature = "clap")]
pub use cli::{augment, given, negative_values, parse};

// ---- Settings more than one program has, defined once. ----

/// `namespace`: the prefix of every service name.
pub const NAMESPACE: Param = Param::text(
    "namespace",
    Flag::Value("namespace"),
    Some(shm_schema::DEFAULT_NAMESPACE),
)
.help("Prefix of every service name, so several systems share one machine")
.checked(namespace_ok);

fn namespace_ok(s: &str) -> Result<(), String> {
    shm_schema::Names::new(s)
        .map(|_| ())
        .map_err(|_| "1-64 characters from A-Z a-z 0-9 - _".into())
}

/// fofpidd's state deadline: no fresh joint state for this many periods → fault.
pub const STATE_PERIODS: Param = Param::int(
    "deadlines.state_periods",
    Flag::Value("state-periods"),
    1,
    1000,
    Some(3),
)
.help("No fresh joint state for this many 1 ms periods during a run → fault, safe torque");

/// plant-sim's torque deadline: no torque for this long → safe action.
pub const TORQUE_MS: Param = Param::int(
    "deadlines.torque_ms",
    Flag::Value("torque-ms"),
    1,
    1000,
    Some(3),
)
.help("No torque for this many ms engages the safe action");

/// The client lease, in both services.
pub const CLIENT_MS: Param = Param::int(
    "deadlines.client_ms",
    Flag::Value("client-ms"),
    100,
    600_000,
    Some(1000),
)
.help("A run's client must renew it within this many ms, or the run ends");

pub const LOG_FORMAT: Param = Param::choice("log.format", Flag::Value("log-format"), &["text", "json"], "text")
    .help("Log lines on stderr as text (timestamps; colour only on a terminal) or JSON; when stderr is the systemd journal, its native protocol instead");

pub const LOG_LEVEL: Param = Param::choice(
    "log.level",
    Flag::Value("log-level"),
    &crate::log::LEVELS,
    "info",
)
.help("Log level; RUST_LOG overrides it");

#[cfg(test)]
mod tests {
    use super::*;

    static PARAMS: &[Param] = &[
        NAMESPACE,
        Param::int("priority", Flag::Value("priority"), 0, 99, Some(80)).help("p"),
        Param::bool("lock_memory", Flag::Switch("no-mlock"), true),
        STATE_PERIODS,
        LOG_LEVEL,
        Param::text("startup.controller", Flag::None, None).in_optional_section(),
        Param::text("startup.gains", Flag::None, Some("tuned")).in_optional_section(),
    ];

    fn file(text: &str) -> Result<Settings, ConfigError> {
        let t = parse_table(text, Path::new("t.toml"))?;
        resolve(PARAMS, Some((Path::new("t.toml"), &t)), &[])
    }

    #[test]
    fn defaults_then_file_then_flags() {
        let s = resolve(PARAMS, None, &[]).unwrap();
        assert_eq!((s.int("priority"), s.bool("lock_memory")), (Some(80), true));
        assert_eq!(
            s.text("startup.gains"),
            None,
            "an absent optional section is unset"
        );
        let t = parse_table(
            "priority = 10\n[startup]\ncontroller = \"x\"\n",
            Path::new("t.toml"),
        )
        .unwrap();
        let s = resolve(
            PARAMS,
            Some((Path::new("t.toml"), &t)),
            &[("priority", Value::Int(20))],
        )
        .unwrap();
        assert_eq!(s.int("priority"), Some(20));
        assert_eq!(s.source("priority"), Source::Flag);
        assert_eq!(
            s.text("startup.gains"),
            Some("tuned"),
            "a given section has its defaults"
        );
        // --check-config's output reads back to the same settings.
        let again = file(&s.to_toml()).unwrap();
        assert_eq!(again.to_toml(), s.to_toml());
    }

    #[test]
    fn bad_input_names_origin_key_and_what_is_allowed() {
        let e = file("priority = 120").unwrap_err().to_string();
        assert_eq!(
            e,
            "t.toml: `priority` = 120 is not allowed; allowed: 0 to 99"
        );
        let e = file("priority = \"high\"").unwrap_err().to_string();
        assert!(
            e.contains("`priority` = \"high\"") && e.contains("0 to 99"),
            "{e}"
        );
        let e = file("[deadlines]\nstate_periods = 0")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("deadlines.state_periods") && e.contains("1 to 1000"),
            "{e}"
        );
        let e = file("colour = true").unwrap_err().to_string();
        assert!(
            e.contains("unknown key `colour`") && e.contains("priority"),
            "{e}"
        );
        let e = file("[deadlines]\nstate_ms = 4").unwrap_err().to_string();
        assert!(e.contains("unknown key `deadlines.state_ms`"), "{e}");
        let e = file("[log]\nlevel = \"loud\"").unwrap_err().to_string();
        assert!(e.contains("log.level") && e.contains("debug"), "{e}");
        let e = file("namespace = \"a b\"").unwrap_err().to_string();
        assert!(e.contains("namespace") && e.contains("A-Z"), "{e}");
        let e = resolve(PARAMS, None, &[("priority", Value::Int(-1))])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("command line") && e.contains("--priority"),
            "{e}"
        );
    }

    /// A negative value reaches the option's own check (which names it and its range), in
    /// the flags `augment` adds and in a subcommand's; a switch stays a switch.
    #[cfg(feature = "clap")]
    #[test]
    fn negative_values_reach_their_range_check() {
        use clap::{error::ErrorKind, Arg, ArgAction, Command};
        let sub = Command::new("sub").arg(
            Arg::new("gain")
                .long("gain")
                .value_parser(clap::value_parser!(u32).range(1..=9)),
        );
        let cmd = || augment(Command::new("t").subcommand(sub.clone()), PARAMS);
        let e = cmd()
            .try_get_matches_from(["t", "--priority", "-1"])
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::ValueValidation, "{e}");
        let text = e.to_string();
        assert!(
            text.contains("--priority") && text.contains("0..=99"),
            "{text}"
        );
        let e = cmd()
            .try_get_matches_from(["t", "sub", "--gain", "-3"])
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::ValueValidation, "{e}");
        assert!(e.to_string().contains("--gain"), "{e}");
        let m = cmd()
            .try_get_matches_from(["t", "--priority", "7", "--no-mlock"])
            .unwrap();
        assert_eq!(m.get_one::<i64>("priority"), Some(&7));
        assert!(m.get_flag("lock_memory"));
        let e = negative_values(cmd().arg(Arg::new("x").long("x").action(ArgAction::SetTrue)))
            .try_get_matches_from(["t", "--x", "-1"])
            .unwrap_err();
        assert_eq!(e.kind(), ErrorKind::UnknownArgument, "{e}");
    }
}
