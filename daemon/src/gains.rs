//! Gain sets: one TOML table per joint (`[L1]`, `[L2]`, `[L3]`) with Table III's column names.
//!
//! ```toml
//! controller = "fofpd-fopid"
//! source = "paper, Table III"        # optional, free text
//! description = "..."                # optional, free text
//! [tuning]                           # optional: how the set was produced (free-form)
//! seed = 1
//! [L1]
//! Kp1 = 15.7339
//! # ... every parameter of the structure, nothing else
//! ```
//!
//! Built-in sets are compiled in and named (`paper` is Table III). A missing, extra or
//! out-of-range parameter is an error naming the file, the joint and the field.

use std::fmt::Write as _;
use std::path::Path;

use crate::structures::{ControllerId, MAX_PARAMS};

/// Joint table names, as Table III's "Link NO" column.
pub const JOINTS: [&str; 3] = ["L1", "L2", "L3"];
/// Largest magnitude accepted for a scaling gain.
pub const MAX_GAIN: f64 = 1e6;

const TOP_LEVEL: [&str; 4] = ["controller", "source", "description", "tuning"];

macro_rules! builtin {
    ($set:literal, $($id:literal),*) => {
        &[$(($set, $id, include_str!(concat!("../gains/", $set, "/", $id, ".toml")))),*]
    };
}

/// `(set, controller, file contents)` of every compiled-in gain file.
const BUILTIN: &[&[(&str, &str, &str)]] = &[
    builtin!(
        "paper",
        "fofpd-i",
        "iofpd-i",
        "ob-fofpid",
        "ob-iofpid",
        "tb-fofpid",
        "tb-iofpid",
        "fofpd-fopid",
        "iofpd-iopid"
    ),
    builtin!(
        "tuned",
        "fofpd-i",
        "iofpd-i",
        "ob-fofpid",
        "ob-iofpid",
        "tb-fofpid",
        "tb-iofpid",
        "fofpd-fopid",
        "iofpd-iopid"
    ),
    builtin!("robust", "fofpd-i", "ob-fofpid", "tb-fofpid", "fofpd-fopid"),
];

fn builtin() -> impl Iterator<Item = &'static (&'static str, &'static str, &'static str)> {
    BUILTIN.iter().flat_map(|set| set.iter())
}

/// The convergence history CSV shipped with a built-in set (`SET/controller`), if any.
pub fn builtin_history(name: &str) -> Option<&'static str> {
    BUILTIN_HISTORY
        .iter()
        .flat_map(|s| s.iter())
        .find(|h| h.0 == name)
        .map(|h| h.1)
}

macro_rules! history {
    ($set:literal, $($id:literal),*) => {
        &[$((concat!($set, "/", $id), include_str!(concat!("../gains/", $set, "/", $id, ".history.csv")))),*]
    };
}

/// `(SET/controller, history CSV)` of the tuned built-in sets.
const BUILTIN_HISTORY: &[&[(&str, &str)]] = &[
    history!(
        "tuned",
        "fofpd-i",
        "iofpd-i",
        "ob-fofpid",
        "ob-iofpid",
        "tb-fofpid",
        "tb-iofpid",
        "fofpd-fopid",
        "iofpd-iopid"
    ),
    history!("robust", "fofpd-i", "ob-fofpid", "tb-fofpid", "fofpd-fopid"),
];

/// Names of the built-in gain sets.
pub fn builtin_sets() -> Vec<&'static str> {
    let mut v: Vec<&str> = builtin().map(|b| b.0).collect();
    v.dedup();
    v
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GainError {
    #[error("{file}: cannot read: {message}")]
    Io { file: String, message: String },
    #[error("{file}: not valid TOML: {message}")]
    Syntax { file: String, message: String },
    #[error("{file}: missing `controller = \"...\"`; valid controllers: {valid}")]
    MissingController { file: String, valid: String },
    #[error("{file}: `controller` is `{found}`, but `{expected}` was asked for")]
    WrongController {
        file: String,
        expected: String,
        found: String,
    },
    #[error("{file}: unknown top-level key `{key}`; allowed: controller, source, description, tuning, L1, L2, L3")]
    UnknownKey { file: String, key: String },
    #[error("{file}: missing table [{joint}]")]
    MissingJoint { file: String, joint: String },
    #[error("{file}: [{joint}] is missing `{field}`; {controller} needs {allowed}")]
    Missing {
        file: String,
        joint: String,
        field: String,
        controller: String,
        allowed: String,
    },
    #[error("{file}: [{joint}] has unknown field `{field}`; {controller} takes exactly {allowed}")]
    Extra {
        file: String,
        joint: String,
        field: String,
        controller: String,
        allowed: String,
    },
    #[error("{file}: [{joint}] `{field}` must be a number, got {found}")]
    NotANumber {
        file: String,
        joint: String,
        field: String,
        found: String,
    },
    #[error("{file}: [{joint}] `{field}` = {value} is out of range; allowed: {allowed}")]
    OutOfRange {
        file: String,
        joint: String,
        field: String,
        value: f64,
        allowed: String,
    },
    #[error("no built-in gain set `{set}` for {controller}; built-in sets: {available}; or give a path to a TOML file")]
    NoBuiltin {
        set: String,
        controller: String,
        available: String,
    },
}

/// A validated gain set for one controller: per joint, the parameters in
/// `controller.param_names()` order.
#[derive(Clone, Debug, PartialEq)]
pub struct GainSet {
    pub controller: ControllerId,
    pub joints: [[f64; MAX_PARAMS]; 3],
    /// Where it came from (file path or `builtin:NAME`).
    pub origin: String,
    pub source: Option<String>,
    pub description: Option<String>,
    /// The tuner's record (seed, settings, bounds, score), kept verbatim.
    pub tuning: Option<toml::Table>,
}

impl GainSet {
    /// A set from explicit values (e.g. the tuner's), validated like a file.
    pub fn from_values(
        controller: ControllerId,
        joints: [&[f64]; 3],
    ) -> Result<GainSet, GainError> {
        let names = controller.param_names();
        let mut out = [[0.0; MAX_PARAMS]; 3];
        for (j, vals) in joints.iter().enumerate() {
            for (p, name) in names.iter().enumerate() {
                let v = vals.get(p).copied().unwrap_or(f64::NAN);
                check_range("values", JOINTS[j], name, v)?;
                out[j][p] = v;
            }
        }
        Ok(GainSet {
            controller,
            joints: out,
            origin: "values".into(),
            source: None,
            description: None,
            tuning: None,
        })
    }

    /// Parameters of joint `j` (0-based), in `param_names()` order.
    pub fn joint(&self, j: usize) -> &[f64] {
        &self.joints[j][..self.controller.param_names().len()]
    }

    /// Value of parameter `name` of joint `j`.
    pub fn get(&self, j: usize, name: &str) -> Option<f64> {
        let i = self
            .controller
            .param_names()
            .iter()
            .position(|n| *n == name)?;
        Some(self.joints[j][i])
    }

    /// All parameters as one vector: joint 1's, then joint 2's, then joint 3's.
    pub fn flat(&self) -> Vec<f64> {
        (0..3).flat_map(|j| self.joint(j).to_vec()).collect()
    }

    /// `paper`, another built-in name, or a path to a TOML file.
    pub fn resolve(spec: &str, controller: ControllerId) -> Result<GainSet, GainError> {
        let sets = builtin_sets();
        if sets.contains(&spec) || !looks_like_path(spec) {
            return match builtin().find(|b| b.0 == spec && b.1 == controller.as_str()) {
                Some((set, _, text)) => GainSet::parse(
                    text,
                    &format!("builtin:{set}/{controller}"),
                    Some(controller),
                ),
                None => Err(GainError::NoBuiltin {
                    set: spec.into(),
                    controller: controller.to_string(),
                    available: sets.join(", "),
                }),
            };
        }
        GainSet::load(Path::new(spec), Some(controller))
    }

    /// Reads a gain file; if `expected` is given, the file's controller must match it.
    pub fn load(path: &Path, expected: Option<ControllerId>) -> Result<GainSet, GainError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| GainError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        GainSet::parse(&text, &file, expected)
    }

    pub fn parse(
        text: &str,
        file: &str,
        expected: Option<ControllerId>,
    ) -> Result<GainSet, GainError> {
        let f = || file.to_string();
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| GainError::Syntax {
                file: f(),
                message: e.to_string(),
            })?;
        let valid = ControllerId::ALL
            .iter()
            .map(|c| c.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let controller = match table.get("controller") {
            Some(toml::Value::String(s)) => {
                s.parse::<ControllerId>()
                    .map_err(|_| GainError::MissingController {
                        file: f(),
                        valid: valid.clone(),
                    })?
            }
            _ => return Err(GainError::MissingController { file: f(), valid }),
        };
        if let Some(exp) = expected {
            if exp != controller {
                return Err(GainError::WrongController {
                    file: f(),
                    expected: exp.to_string(),
                    found: controller.to_string(),
                });
            }
        }
        for key in table.keys() {
            if !TOP_LEVEL.contains(&key.as_str()) && !JOINTS.contains(&key.as_str()) {
                return Err(GainError::UnknownKey {
                    file: f(),
                    key: key.clone(),
                });
            }
        }
        let names = controller.param_names();
        let allowed = names.join(", ");
        let mut joints = [[0.0; MAX_PARAMS]; 3];
        for (j, joint) in JOINTS.iter().enumerate() {
            let jt = match table.get(*joint) {
                Some(toml::Value::Table(t)) => t,
                _ => {
                    return Err(GainError::MissingJoint {
                        file: f(),
                        joint: joint.to_string(),
                    })
                }
            };
            for key in jt.keys() {
                if !names.contains(&key.as_str()) {
                    return Err(GainError::Extra {
                        file: f(),
                        joint: joint.to_string(),
                        field: key.clone(),
                        controller: controller.to_string(),
                        allowed: allowed.clone(),
                    });
                }
            }
            for (p, name) in names.iter().enumerate() {
                let v = match jt.get(*name) {
                    Some(toml::Value::Float(x)) => *x,
                    Some(toml::Value::Integer(i)) => *i as f64,
                    Some(other) => {
                        return Err(GainError::NotANumber {
                            file: f(),
                            joint: joint.to_string(),
                            field: name.to_string(),
                            found: other.to_string(),
                        })
                    }
                    None => {
                        return Err(GainError::Missing {
                            file: f(),
                            joint: joint.to_string(),
                            field: name.to_string(),
                            controller: controller.to_string(),
                            allowed: allowed.clone(),
                        })
                    }
                };
                check_range(file, joint, name, v)?;
                joints[j][p] = v;
            }
        }
        let text_of = |k: &str| table.get(k).and_then(|v| v.as_str()).map(str::to_string);
        Ok(GainSet {
            controller,
            joints,
            origin: file.to_string(),
            source: text_of("source"),
            description: text_of("description"),
            tuning: table.get("tuning").and_then(|v| v.as_table()).cloned(),
        })
    }

    /// The TOML text of this set, in the format `parse` reads.
    pub fn to_toml(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "controller = \"{}\"", self.controller);
        if let Some(src) = &self.source {
            let _ = writeln!(s, "source = {}", toml::Value::String(src.clone()));
        }
        if let Some(d) = &self.description {
            let _ = writeln!(s, "description = {}", toml::Value::String(d.clone()));
        }
        if let Some(t) = &self.tuning {
            let mut wrapper = toml::Table::new();
            wrapper.insert("tuning".into(), toml::Value::Table(t.clone()));
            let _ = write!(s, "\n{}", toml::to_string(&wrapper).unwrap_or_default());
        }
        for (j, joint) in JOINTS.iter().enumerate() {
            let _ = writeln!(s, "\n[{joint}]");
            for (p, name) in self.controller.param_names().iter().enumerate() {
                // `{:?}` prints the shortest text that reads back to the same f64.
                let _ = writeln!(s, "{name} = {:?}", self.joints[j][p]);
            }
        }
        s
    }
}

fn looks_like_path(spec: &str) -> bool {
    spec.contains('/') || spec.contains('.') || Path::new(spec).exists()
}

fn check_range(file: &str, joint: &str, name: &str, v: f64) -> Result<(), GainError> {
    let err = |allowed: &str| GainError::OutOfRange {
        file: file.into(),
        joint: joint.into(),
        field: name.into(),
        value: v,
        allowed: allowed.into(),
    };
    if ControllerId::is_order(name) {
        if !(v > 0.0 && v < 1.0) {
            return Err(err("a fractional order strictly inside (0, 1)"));
        }
    } else if !(v.is_finite() && v.abs() <= MAX_GAIN) {
        return Err(err("a finite gain with |value| <= 1e6"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_sets_load_for_all_eight() {
        for id in ControllerId::ALL {
            let g = GainSet::resolve("paper", id).unwrap();
            assert_eq!(g.controller, id);
            assert_eq!(g.flat().len(), 3 * id.param_names().len());
        }
        let g = GainSet::resolve("paper", ControllerId::FofpdFopid).unwrap();
        assert_eq!(g.get(0, "Kp1"), Some(15.7339));
        assert_eq!(g.get(2, "mu2"), Some(0.9375));
        assert_eq!(
            GainSet::resolve("paper", ControllerId::IofpdI)
                .unwrap()
                .get(2, "Ki"),
            Some(-48.9998)
        );
    }

    #[test]
    fn round_trips_through_toml() {
        for id in ControllerId::ALL {
            let g = GainSet::resolve("paper", id).unwrap();
            let back = GainSet::parse(&g.to_toml(), "x", Some(id)).unwrap();
            assert_eq!(back.joints, g.joints);
            assert_eq!(back.source, g.source);
        }
    }

    fn paper_text(id: ControllerId) -> String {
        GainSet::resolve("paper", id).unwrap().to_toml()
    }

    #[test]
    fn missing_extra_and_out_of_range_name_file_joint_field() {
        let base = paper_text(ControllerId::ObFofpid);
        let missing = base.replace("Kd = -10.0103\n", "");
        let e = GainSet::parse(&missing, "g.toml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("g.toml") && e.contains("[L2]") && e.contains("`Kd`"),
            "{e}"
        );

        let extra = base.replacen("[L3]\n", "[L3]\nKp2 = 1.0\n", 1);
        let e = GainSet::parse(&extra, "g.toml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("[L3]") && e.contains("`Kp2`") && e.contains("Kp, Kd, Ki, Ko, mu, lambda"),
            "{e}"
        );

        let bad_order = base.replace("mu = 0.367\n", "mu = 1.0\n");
        let e = GainSet::parse(&bad_order, "g.toml", None).unwrap_err();
        assert!(
            matches!(&e, GainError::OutOfRange { joint, field, .. } if joint == "L2" && field == "mu"),
            "{e}"
        );

        let nan = base.replace("Ko = 63.997\n", "Ko = nan\n");
        let e = GainSet::parse(&nan, "g.toml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("[L3]") && e.contains("`Ko`") && e.contains("out of range"),
            "{e}"
        );

        let e = GainSet::parse(&base, "g.toml", Some(ControllerId::FofpdI))
            .unwrap_err()
            .to_string();
        assert!(e.contains("ob-fofpid") && e.contains("fofpd-i"), "{e}");

        let e = GainSet::parse(&format!("gain = 1\n{base}"), "g.toml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`gain`"), "{e}");

        let io_with_order =
            paper_text(ControllerId::ObIofpid).replacen("[L1]\n", "[L1]\nmu = 0.5\n", 1);
        let e = GainSet::parse(&io_with_order, "g.toml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`mu`") && e.contains("Kp, Kd, Ki, Ko"), "{e}");
    }

    #[test]
    fn unknown_builtin_lists_sets() {
        let e = GainSet::resolve("best", ControllerId::FofpdI)
            .unwrap_err()
            .to_string();
        assert!(e.contains("best") && e.contains("paper"), "{e}");
    }
}
