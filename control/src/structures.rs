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

use arm::lanes::{LaneState, Real};
use serde::{Deserialize, Serialize};

use crate::fuzzy::FuzzyPd;
use crate::gains::{Gains, JointGains, PdPidFo, PdPidIo, PdiFo, PdiIo, TwoBlockFo, TwoBlockIo};
use crate::operators::{Derivative, DerivativePath, FractionalMethod, Integral, LowPass};
use crate::ControlError;

/// The four block structures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Structure {
    PdPlusI,
    OneBlock,
    TwoBlock,
    PdPid,
}

/// The eight controllers, as the command line spells them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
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

    /// Its number in fixed-size forms (payloads, recordings): the index in [`Self::ALL`].
    pub fn code(self) -> u32 {
        ControllerId::ALL
            .iter()
            .position(|c| *c == self)
            .unwrap_or(0) as u32
    }

    /// The controller of number `code` ([`ControllerId::code`]).
    pub fn from_code(code: u32) -> Option<ControllerId> {
        ControllerId::ALL.get(code as usize).copied()
    }

    /// `0 fofpd-i, 1 iofpd-i, …`: every code, for messages.
    pub fn codes() -> String {
        ControllerId::ALL
            .iter()
            .map(|c| format!("{} {}", c.code(), c.as_str()))
            .collect::<Vec<_>>()
            .join(", ")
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
        use ControllerId::*;
        match self {
            FofpdI => IofpdI,
            IofpdI => FofpdI,
            ObFofpid => ObIofpid,
            ObIofpid => ObFofpid,
            TbFofpid => TbIofpid,
            TbIofpid => TbFofpid,
            FofpdFopid => IofpdIopid,
            IofpdIopid => FofpdFopid,
        }
    }

    /// Per-joint parameter names, in Table III's column order (those of its gain struct).
    pub fn param_names(self) -> &'static [&'static str] {
        use ControllerId::*;
        match self {
            FofpdI | ObFofpid => PdiFo::NAMES,
            IofpdI | ObIofpid => PdiIo::NAMES,
            TbFofpid => TwoBlockFo::NAMES,
            TbIofpid => TwoBlockIo::NAMES,
            FofpdFopid => PdPidFo::NAMES,
            IofpdIopid => PdPidIo::NAMES,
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

impl FromStr for ControllerId {
    type Err = ControlError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ControllerId::ALL
            .iter()
            .copied()
            .find(|c| c.as_str() == s)
            .ok_or_else(|| ControlError::UnknownController {
                given: s.to_string(),
            })
    }
}

/// `fofpd-i iofpd-i …`: the valid controller ids, for messages.
pub fn valid_controllers() -> String {
    ControllerId::ALL
        .iter()
        .map(|c| c.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// One joint's controller: structure, gains and operator states; one controller per lane,
/// all lanes of the same structure.
#[derive(Clone, Debug)]
pub struct JointController<R: Real = f64> {
    law: Law<R>,
}

// Inline operator states (see `operators::Derivative`).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
enum Law<R: Real> {
    PdPlusI {
        kp: R,
        kd: R,
        ki: R,
        ko: R,
        d: DerivativePath<R>,
        i: Integral<R>,
    },
    OneBlock {
        kp: R,
        kd: R,
        ki: R,
        ko: R,
        d: DerivativePath<R>,
        i: Integral<R>,
    },
    TwoBlock {
        kp1: R,
        kp2: R,
        kd1: R,
        kd2: R,
        ki: R,
        ko: R,
        d: DerivativePath<R>,
        i: Integral<R>,
    },
    PdPid {
        kp1: R,
        kp2: R,
        kd1: R,
        kd2: R,
        ki: R,
        d1: DerivativePath<R>,
        d2: DerivativePath<R>,
        i: Integral<R>,
    },
}

arm::lane_fields!(JointController { law });

impl<R: Real> LaneState for Law<R> {
    /// Field by field of the one structure both are (a batch's lanes share it).
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        macro_rules! fields {
            ($v:ident { $($f:ident),* }) => {{
                $(
                    let Law::$v { $f: dst, .. } = &mut *self else { unreachable!() };
                    let Law::$v { $f: from, .. } = src else {
                        panic!("lanes of one structure")
                    };
                    dst.copy_lane(i, from, j);
                )*
            }};
        }
        match self {
            Law::PdPlusI { .. } => fields!(PdPlusI {
                kp,
                kd,
                ki,
                ko,
                d,
                i
            }),
            Law::OneBlock { .. } => fields!(OneBlock {
                kp,
                kd,
                ki,
                ko,
                d,
                i
            }),
            Law::TwoBlock { .. } => fields!(TwoBlock {
                kp1,
                kp2,
                kd1,
                kd2,
                ki,
                ko,
                d,
                i
            }),
            Law::PdPid { .. } => fields!(PdPid {
                kp1,
                kp2,
                kd1,
                kd2,
                ki,
                d1,
                d2,
                i
            }),
        }
    }
}

impl JointController<f64> {
    /// The controller of joint `joint` (0-based) with its gains, every operator at rest.
    pub fn new(gains: &Gains, joint: usize, ts: f64, method: FractionalMethod) -> Self {
        Self::lanes(std::slice::from_ref(gains), joint, ts, method)
    }
}

impl JointController<f64> {
    /// Shifts the output by `delta` from now on, through the integral: its accumulated value
    /// grows by `delta / Ki`, so `Ki·I` grows by `delta` (every structure has one integral,
    /// times `Ki`, added to its output). False, and nothing changed, when that cannot be done:
    /// `Ki = 0`, or a Grünwald–Letnikov integral (no accumulator).
    pub fn shift(&mut self, delta: f64) -> bool {
        let (ki, i) = match &mut self.law {
            Law::PdPlusI { ki, i, .. }
            | Law::OneBlock { ki, i, .. }
            | Law::TwoBlock { ki, i, .. }
            | Law::PdPid { ki, i, .. } => (*ki, i),
        };
        let c = delta / ki;
        c.is_finite() && i.shift(c)
    }
}

impl<R: Real> JointController<R> {
    /// Joint `joint` of one controller per lane: lane `i` has `gains[i]`, which must all be
    /// of the same structure.
    pub fn lanes(gains: &[Gains], joint: usize, ts: f64, method: FractionalMethod) -> Self {
        assert_eq!(gains.len(), R::LANES, "one gain set per lane");
        let id = gains[0].controller();
        assert!(
            gains.iter().all(|g| g.controller() == id),
            "the lanes of a batch share one controller structure"
        );
        // A parameter by name, one value per lane.
        let p = |name: &str| {
            R::from_lanes(|l| {
                gains[l]
                    .value(joint, name)
                    .expect("the structure has this parameter")
            })
        };
        let fo = id.is_fractional();
        // The derivative filter: on in every lane or in none (a batch shares its structure).
        let cutoffs: Vec<Option<f64>> = gains.iter().map(|g| g.filter_cutoff(joint)).collect();
        assert!(
            cutoffs.iter().all(|c| c.is_some() == cutoffs[0].is_some()),
            "the lanes of a batch all filter their derivatives or none does"
        );
        let filter = cutoffs[0]
            .is_some()
            .then(|| LowPass::lanes(R::from_lanes(|l| cutoffs[l].unwrap_or(1.0)), ts));
        let der = |order: &str| DerivativePath {
            d: if fo {
                Derivative::fractional(p(order), ts, method)
            } else {
                Derivative::integer(ts)
            },
            filter,
        };
        let int = |order: &str| {
            if fo {
                Integral::fractional(p(order), ts, method)
            } else {
                Integral::integer(ts)
            }
        };
        let law = match id.structure() {
            Structure::PdPlusI => Law::PdPlusI {
                kp: p("Kp"),
                kd: p("Kd"),
                ki: p("Ki"),
                ko: p("Ko"),
                d: der("mu"),
                i: int("lambda"),
            },
            Structure::OneBlock => Law::OneBlock {
                kp: p("Kp"),
                kd: p("Kd"),
                ki: p("Ki"),
                ko: p("Ko"),
                d: der("mu"),
                i: int("lambda"),
            },
            Structure::TwoBlock => Law::TwoBlock {
                kp1: p("Kp1"),
                kp2: p("Kp2"),
                kd1: p("Kd1"),
                kd2: p("Kd2"),
                ki: p("Ki"),
                ko: p("Ko"),
                d: der("mu"),
                i: int("lambda"),
            },
            Structure::PdPid => Law::PdPid {
                kp1: p("Kp1"),
                kp2: p("Kp2"),
                kd1: p("Kd1"),
                kd2: p("Kd2"),
                ki: p("Ki"),
                d1: der("mu1"),
                d2: der("mu2"),
                i: int("lambda"),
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

    /// Settles every operator as if the error had been `e` forever, with nothing integrated:
    /// the state a bumpless take-over starts from ([`crate::switching`]). Each path is settled
    /// at what it would see: the derivative at `e`; an integral or second derivative fed by
    /// the fuzzy block at that block's output for `e` and its settled derivative.
    pub fn settle(&mut self, f: &FuzzyPd, e: R) {
        match &mut self.law {
            Law::PdPlusI { d, i, .. } => {
                d.settle(e);
                i.settle(e);
            }
            Law::OneBlock { kp, kd, d, i, .. } => {
                let de = d.settle(e);
                i.settle(f.eval(*kp * e, *kd * de));
            }
            Law::TwoBlock { kp2, kd2, d, i, .. } => {
                let de = d.settle(e);
                i.settle(f.eval(*kp2 * e, *kd2 * de));
            }
            Law::PdPid {
                kp1,
                kd1,
                d1,
                d2,
                i,
                ..
            } => {
                let de = d1.settle(e);
                let y = f.eval(*kp1 * e, *kd1 * de);
                i.settle(y);
                d2.settle(y);
            }
        }
    }

    /// Controller output `u` (a joint acceleration command) for error `e`.
    pub fn step(&mut self, f: &FuzzyPd, e: R) -> R {
        self.step_with(e, |a, b| f.eval(a, b))
    }

    /// [`JointController::step`] with the fuzzy map `fuzzy(a, b)` = `F(a, b)` passed in, always
    /// inlined: a per-ISA stage compiles the law with its own instructions and calls its own
    /// compiled fuzzy map. Everywhere else, call `step`.
    #[inline(always)]
    pub fn step_with(&mut self, e: R, mut fuzzy: impl FnMut(R, R) -> R) -> R {
        let f = &mut fuzzy;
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
                *ko * f(*kp * e, *kd * de) + *ki * i.step(e)
            }
            Law::OneBlock {
                kp,
                kd,
                ki,
                ko,
                d,
                i,
            } => {
                let y = f(*kp * e, *kd * d.step(e));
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
                let y1 = f(*kp1 * e, *kd1 * de);
                let y2 = f(*kp2 * e, *kd2 * de);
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
                let y = f(*kp1 * e, *kd1 * d1.step(e));
                *kp2 * y + *ki * i.step(y) + *kd2 * d2.step(y)
            }
        }
    }
}
