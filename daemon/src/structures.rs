//! The eight controllers of section III-B (SPEC §7), one instance per joint.
//!
//! | id | structure |
//! |---|---|
//! | `fofpd-i` / `iofpd-i` | `u = Ko·F(Kp e, Kd D^μ e) + Ki·I^λ e` (Fig. 4) |
//! | `ob-fofpid` / `ob-iofpid` | `y = F(Kp e, Kd D^μ e)`; `u = Ko·y + Ki·I^λ y` (Fig. 5) |
//! | `tb-fofpid` / `tb-iofpid` | `u = Ko·F(Kp1 e, Kd1 D^μ e) + Ki·I^λ F(Kp2 e, Kd2 D^μ e)` (Fig. 6) |
//! | `fofpd-fopid` / `iofpd-iopid` | `y = F(Kp1 e, Kd1 D^μ1 e)`; `u = Kp2 y + Ki I^λ y + Kd2 D^μ2 y` (Fig. 7) |
//!
//! The integer-order twin of each uses the backward difference and the trapezoid (orders 1).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::fuzzy::FuzzyPd;
use crate::operators::{Derivative, FractionalMethod, Integral};

/// The four block structures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Structure {
    PdPlusI,
    OneBlock,
    TwoBlock,
    PdPid,
}

/// The eight controllers, as the command line spells them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ControllerId {
    #[serde(rename = "fofpd-i")]
    FofpdI,
    #[serde(rename = "iofpd-i")]
    IofpdI,
    #[serde(rename = "ob-fofpid")]
    ObFofpid,
    #[serde(rename = "ob-iofpid")]
    ObIofpid,
    #[serde(rename = "tb-fofpid")]
    TbFofpid,
    #[serde(rename = "tb-iofpid")]
    TbIofpid,
    #[serde(rename = "fofpd-fopid")]
    FofpdFopid,
    #[serde(rename = "iofpd-iopid")]
    IofpdIopid,
}

/// Maximum number of parameters per joint (the two-block and PD-PID structures have 8).
pub const MAX_PARAMS: usize = 8;

impl ControllerId {
    pub const ALL: [ControllerId; 8] = [
        ControllerId::FofpdI,
        ControllerId::IofpdI,
        ControllerId::ObFofpid,
        ControllerId::ObIofpid,
        ControllerId::TbFofpid,
        ControllerId::TbIofpid,
        ControllerId::FofpdFopid,
        ControllerId::IofpdIopid,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            ControllerId::FofpdI => "fofpd-i",
            ControllerId::IofpdI => "iofpd-i",
            ControllerId::ObFofpid => "ob-fofpid",
            ControllerId::ObIofpid => "ob-iofpid",
            ControllerId::TbFofpid => "tb-fofpid",
            ControllerId::TbIofpid => "tb-iofpid",
            ControllerId::FofpdFopid => "fofpd-fopid",
            ControllerId::IofpdIopid => "iofpd-iopid",
        }
    }

    /// The name the paper's tables use.
    pub fn paper_name(self) -> &'static str {
        match self {
            ControllerId::FofpdI => "FOFPD+I",
            ControllerId::IofpdI => "IOFPD+I",
            ControllerId::ObFofpid => "OBFOFPID",
            ControllerId::ObIofpid => "OBIOFPID",
            ControllerId::TbFofpid => "TBFOFPID",
            ControllerId::TbIofpid => "TBIOFPID",
            ControllerId::FofpdFopid => "FOFPD-FOPID",
            ControllerId::IofpdIopid => "IOFPD-IOPID",
        }
    }

    pub fn structure(self) -> Structure {
        match self {
            ControllerId::FofpdI | ControllerId::IofpdI => Structure::PdPlusI,
            ControllerId::ObFofpid | ControllerId::ObIofpid => Structure::OneBlock,
            ControllerId::TbFofpid | ControllerId::TbIofpid => Structure::TwoBlock,
            ControllerId::FofpdFopid | ControllerId::IofpdIopid => Structure::PdPid,
        }
    }

    pub fn is_fractional(self) -> bool {
        matches!(
            self,
            ControllerId::FofpdI
                | ControllerId::ObFofpid
                | ControllerId::TbFofpid
                | ControllerId::FofpdFopid
        )
    }

    /// The integer-order twin of a fractional controller, and vice versa.
    pub fn twin(self) -> ControllerId {
        let i = ControllerId::ALL
            .iter()
            .position(|c| *c == self)
            .unwrap_or(0);
        ControllerId::ALL[i ^ 1]
    }

    /// Stable small integer for the wire format.
    pub fn code(self) -> u32 {
        ControllerId::ALL
            .iter()
            .position(|c| *c == self)
            .unwrap_or(0) as u32
    }

    pub fn from_code(code: u32) -> Option<ControllerId> {
        ControllerId::ALL.get(code as usize).copied()
    }

    /// Per-joint parameter names, in Table III's column order. IO twins have no orders.
    pub fn param_names(self) -> &'static [&'static str] {
        const PDI_FO: &[&str] = &["Kp", "Kd", "Ki", "Ko", "mu", "lambda"];
        const TB_FO: &[&str] = &["Kp1", "Kp2", "Kd1", "Kd2", "Ki", "Ko", "mu", "lambda"];
        const PID_FO: &[&str] = &["Kp1", "Kp2", "Kd1", "Kd2", "Ki", "mu1", "mu2", "lambda"];
        let all = match self.structure() {
            Structure::PdPlusI | Structure::OneBlock => PDI_FO,
            Structure::TwoBlock => TB_FO,
            Structure::PdPid => PID_FO,
        };
        if self.is_fractional() {
            all
        } else {
            &all[..all.len() - self.order_count()]
        }
    }

    /// How many fractional orders each joint of the FO structure has (they come last).
    fn order_count(self) -> usize {
        match self.structure() {
            Structure::PdPid => 3,
            _ => 2,
        }
    }

    /// Whether parameter `name` is a fractional order (bounded to (0, 1)).
    pub fn is_order(name: &str) -> bool {
        matches!(name, "mu" | "mu1" | "mu2" | "lambda")
    }
}

impl fmt::Display for ControllerId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, thiserror::Error)]
#[error("unknown controller `{given}`; valid controllers: {}", ControllerId::ALL.iter().map(|c| c.as_str()).collect::<Vec<_>>().join(", "))]
pub struct UnknownController {
    pub given: String,
}

impl FromStr for ControllerId {
    type Err = UnknownController;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControllerId::ALL
            .iter()
            .copied()
            .find(|c| c.as_str() == s)
            .ok_or_else(|| UnknownController {
                given: s.to_string(),
            })
    }
}

/// One joint's controller: structure, gains and operator states.
#[derive(Clone, Debug)]
pub struct JointController {
    law: Law,
}

#[derive(Clone, Debug)]
enum Law {
    PdPlusI {
        kp: f64,
        kd: f64,
        ki: f64,
        ko: f64,
        d: Derivative,
        i: Integral,
    },
    OneBlock {
        kp: f64,
        kd: f64,
        ki: f64,
        ko: f64,
        d: Derivative,
        i: Integral,
    },
    TwoBlock {
        kp1: f64,
        kp2: f64,
        kd1: f64,
        kd2: f64,
        ki: f64,
        ko: f64,
        d: Derivative,
        i: Integral,
    },
    PdPid {
        kp1: f64,
        kp2: f64,
        kd1: f64,
        kd2: f64,
        ki: f64,
        d1: Derivative,
        d2: Derivative,
        i: Integral,
    },
}

impl JointController {
    /// `p` holds the joint's parameters in `id.param_names()` order (already validated).
    pub fn new(id: ControllerId, p: &[f64], ts: f64, method: FractionalMethod) -> Self {
        let fo = id.is_fractional();
        let der = |order: f64| {
            if fo {
                Derivative::fractional(order, ts, method)
            } else {
                Derivative::integer(ts)
            }
        };
        let int = |order: f64| {
            if fo {
                Integral::fractional(order, ts, method)
            } else {
                Integral::integer(ts)
            }
        };
        let at = |i: usize| p.get(i).copied().unwrap_or(1.0);
        let law = match id.structure() {
            Structure::PdPlusI => Law::PdPlusI {
                kp: at(0),
                kd: at(1),
                ki: at(2),
                ko: at(3),
                d: der(at(4)),
                i: int(at(5)),
            },
            Structure::OneBlock => Law::OneBlock {
                kp: at(0),
                kd: at(1),
                ki: at(2),
                ko: at(3),
                d: der(at(4)),
                i: int(at(5)),
            },
            Structure::TwoBlock => Law::TwoBlock {
                kp1: at(0),
                kp2: at(1),
                kd1: at(2),
                kd2: at(3),
                ki: at(4),
                ko: at(5),
                d: der(at(6)),
                i: int(at(7)),
            },
            Structure::PdPid => Law::PdPid {
                kp1: at(0),
                kp2: at(1),
                kd1: at(2),
                kd2: at(3),
                ki: at(4),
                d1: der(at(5)),
                d2: der(at(6)),
                i: int(at(7)),
            },
        };
        JointController { law }
    }

    pub fn reset(&mut self) {
        match &mut self.law {
            Law::PdPlusI { d, i, .. } | Law::OneBlock { d, i, .. } | Law::TwoBlock { d, i, .. } => {
                d.reset();
                i.reset();
            }
            Law::PdPid { d1, d2, i, .. } => {
                d1.reset();
                d2.reset();
                i.reset();
            }
        }
    }

    /// Controller output `u` (a joint acceleration command) for error `e`.
    #[inline]
    pub fn step(&mut self, f: &FuzzyPd, e: f64) -> f64 {
        match &mut self.law {
            Law::PdPlusI {
                kp,
                kd,
                ki,
                ko,
                d,
                i,
            } => {
                let de = d.step(e);
                *ko * f.eval(*kp * e, *kd * de) + *ki * i.step(e)
            }
            Law::OneBlock {
                kp,
                kd,
                ki,
                ko,
                d,
                i,
            } => {
                let y = f.eval(*kp * e, *kd * d.step(e));
                *ko * y + *ki * i.step(y)
            }
            Law::TwoBlock {
                kp1,
                kp2,
                kd1,
                kd2,
                ki,
                ko,
                d,
                i,
            } => {
                let de = d.step(e);
                let y1 = f.eval(*kp1 * e, *kd1 * de);
                let y2 = f.eval(*kp2 * e, *kd2 * de);
                *ko * y1 + *ki * i.step(y2)
            }
            Law::PdPid {
                kp1,
                kp2,
                kd1,
                kd2,
                ki,
                d1,
                d2,
                i,
            } => {
                let y = f.eval(*kp1 * e, *kd1 * d1.step(e));
                *kp2 * y + *ki * i.step(y) + *kd2 * d2.step(y)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_parse_and_twins_pair_up() {
        for id in ControllerId::ALL {
            assert_eq!(id.as_str().parse::<ControllerId>().unwrap(), id);
            assert_eq!(id.twin().twin(), id);
            assert_ne!(id.is_fractional(), id.twin().is_fractional());
            assert_eq!(id.structure(), id.twin().structure());
            assert_eq!(ControllerId::from_code(id.code()), Some(id));
        }
        let err = "pid".parse::<ControllerId>().unwrap_err().to_string();
        assert!(
            err.contains("fofpd-fopid") && err.contains("iofpd-i"),
            "{err}"
        );
        assert_eq!(
            ControllerId::IofpdIopid.param_names(),
            &["Kp1", "Kp2", "Kd1", "Kd2", "Ki"]
        );
        assert_eq!(ControllerId::FofpdFopid.param_names().len(), 8);
        assert_eq!(
            ControllerId::ObIofpid.param_names(),
            &["Kp", "Kd", "Ki", "Ko"]
        );
    }

    /// Every structure is odd in `e`: negating the error sequence negates the output exactly.
    #[test]
    fn structures_are_odd() {
        let f = FuzzyPd::new();
        for id in ControllerId::ALL {
            let p: Vec<f64> = id
                .param_names()
                .iter()
                .enumerate()
                .map(|(k, n)| {
                    if ControllerId::is_order(n) {
                        0.3 + 0.1 * k as f64
                    } else {
                        1.5 - k as f64
                    }
                })
                .collect();
            let mut a = JointController::new(id, &p, 1e-3, FractionalMethod::Oustaloup);
            let mut b = a.clone();
            for k in 0..500 {
                let e = (k as f64 * 0.01).sin() * 0.3 + 0.05;
                assert_eq!(a.step(&f, e), -b.step(&f, -e), "{id} at k={k}");
            }
        }
    }

    /// The IO one-block with Ki = 0 and Ko = 1 is the bare fuzzy PD with a backward difference.
    #[test]
    fn io_one_block_reduces_to_fuzzy_pd() {
        let f = FuzzyPd::new();
        let mut c = JointController::new(
            ControllerId::ObIofpid,
            &[2.0, 0.01, 0.0, 1.0],
            1e-3,
            FractionalMethod::Oustaloup,
        );
        let u0 = c.step(&f, 0.5);
        assert_eq!(u0, f.eval(1.0, 0.01 * 500.0));
        let u1 = c.step(&f, 0.4);
        assert!((u1 - f.eval(0.8, 0.01 * (-100.0))).abs() < 1e-12);
    }
}
