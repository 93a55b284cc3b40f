//! Gain sets (Table III): one typed struct of named parameters per controller structure, one
//! TOML table per joint (`[L1]`, `[L2]`, `[L3]`) with Table III's column names.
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
//! A missing, extra or out-of-range parameter is an error naming the file, the joint and the
//! field. Every [`GainSet`] is checked by [`Gains::validate`], the one place the ranges live,
//! whichever way it was made (file, built-in, tuner, wire). Built-in sets are compiled in and
//! named (`paper` is Table III).

use std::fmt::Write as _;
use std::path::Path;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::structures::ControllerId;
use crate::ControlError;

/// Joint table names, as Table III's "Link NO" column.
pub const JOINTS: [&str; 3] = ["L1", "L2", "L3"];
/// Largest magnitude accepted for a scaling gain.
pub const MAX_GAIN: f64 = 1e6;

/// The parameters of one joint of one structure, by name.
pub trait JointGains: Copy + PartialEq + Serialize + DeserializeOwned {
    /// Table III's column names, in its order.
    const NAMES: &'static [&'static str];
    /// The value of parameter `name`, if the structure has it.
    fn param(&self, name: &str) -> Option<f64>;
    /// Builds the struct by asking for each parameter by name (no filter).
    fn from_lookup<E>(f: impl FnMut(&'static str) -> Result<f64, E>) -> Result<Self, E>;
    /// The derivative filter's cut-off, rad/s, if it has one.
    fn filter(&self) -> Option<f64>;
    fn set_filter(&mut self, cutoff: Option<f64>);
    /// The friction compensation's `(viscous, Coulomb)` coefficients, each if it has one.
    fn friction(&self) -> FrictionTerms;
    fn set_friction(&mut self, terms: FrictionTerms);
}

/// The optional parameter of every structure, beyond Table III: a first-order low-pass on
/// its derivative paths (the fuzzy PD's `D^μ e` input and FOFPD-FOPID's `D^μ2 y`), cut-off
/// in rad/s. Absent, the derivative is unfiltered, as in the paper.
pub const FILTER_CUTOFF: &str = "derivative_cutoff_rad_s";
/// The cut-offs a filter may have, rad/s: above 1, below the Nyquist rate of 1 kHz (π·1000).
pub const FILTER_RANGE: (f64, f64) = (1.0, 3000.0);

/// The other optional parameters of every structure: a friction compensation, a nominal
/// friction model `b̂·θ̇r + f̂c·sign(θ̇r)` of the joint on the reference velocity, added to the
/// feedback linearisation's torque (inside its ±200 N·m clamp), as a hardware engineer adds
/// the friction they identified. Absent, nothing is added, as in the paper.
pub const FRICTION_VISCOUS: &str = "friction_viscous_nm_s";
/// The Coulomb coefficient `f̂c`, N·m (see [`FRICTION_VISCOUS`]).
pub const FRICTION_COULOMB: &str = "friction_coulomb_nm";
/// The largest viscous coefficient, N·m·s/rad, and Coulomb coefficient, N·m (the torque limit).
pub const FRICTION_RANGE: (f64, f64) = (100.0, 200.0);

/// Per joint, whether a set has a derivative filter and a friction compensation
/// ([`Gains::shape`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GainsShape {
    pub filter: [bool; 3],
    pub friction: [bool; 3],
}

/// One joint's friction compensation coefficients `(b̂, f̂c)`; `None`: that term is absent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrictionTerms {
    pub viscous: Option<f64>,
    pub coulomb: Option<f64>,
}

impl FrictionTerms {
    /// Whether the joint has any compensation.
    pub fn is_some(&self) -> bool {
        self.viscous.is_some() || self.coulomb.is_some()
    }

    /// The wire form `[b̂, f̂c]`, 0 for an absent term (a present one is never 0).
    pub fn to_wire(self) -> [f64; 2] {
        [self.viscous.unwrap_or(0.0), self.coulomb.unwrap_or(0.0)]
    }

    /// From [`FrictionTerms::to_wire`]'s form.
    pub fn from_wire(w: [f64; 2]) -> FrictionTerms {
        FrictionTerms {
            viscous: (w[0] != 0.0).then_some(w[0]),
            coulomb: (w[1] != 0.0).then_some(w[1]),
        }
    }
}

macro_rules! joint_gains {
    ($(#[$meta:meta])* $name:ident { $($key:literal => $field:ident),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            $(#[serde(rename = $key)] pub $field: f64,)+
            /// The derivative paths' low-pass cut-off, rad/s ([`FILTER_CUTOFF`]); `None`:
            /// no filter, as in the paper.
            #[serde(rename = "derivative_cutoff_rad_s", default, skip_serializing_if = "Option::is_none")]
            pub filter: Option<f64>,
            /// The friction compensation's viscous coefficient, N·m·s/rad
            /// ([`FRICTION_VISCOUS`]); `None`: none.
            #[serde(rename = "friction_viscous_nm_s", default, skip_serializing_if = "Option::is_none")]
            pub friction_viscous: Option<f64>,
            /// Its Coulomb coefficient, N·m ([`FRICTION_COULOMB`]); `None`: none.
            #[serde(rename = "friction_coulomb_nm", default, skip_serializing_if = "Option::is_none")]
            pub friction_coulomb: Option<f64>,
        }

        impl JointGains for $name {
            const NAMES: &'static [&'static str] = &[$($key),+];
            fn param(&self, name: &str) -> Option<f64> {
                match name {
                    $($key => Some(self.$field),)+
                    FILTER_CUTOFF => self.filter,
                    FRICTION_VISCOUS => self.friction_viscous,
                    FRICTION_COULOMB => self.friction_coulomb,
                    _ => None,
                }
            }
            fn from_lookup<E>(mut f: impl FnMut(&'static str) -> Result<f64, E>) -> Result<Self, E> {
                Ok($name {
                    $($field: f($key)?,)+
                    filter: None,
                    friction_viscous: None,
                    friction_coulomb: None,
                })
            }
            fn filter(&self) -> Option<f64> {
                self.filter
            }
            fn set_filter(&mut self, cutoff: Option<f64>) {
                self.filter = cutoff;
            }
            fn friction(&self) -> FrictionTerms {
                FrictionTerms { viscous: self.friction_viscous, coulomb: self.friction_coulomb }
            }
            fn set_friction(&mut self, terms: FrictionTerms) {
                self.friction_viscous = terms.viscous;
                self.friction_coulomb = terms.coulomb;
            }
        }
    };
}

joint_gains!(
    /// FOFPD+I and the one-block FOFPID (Figs. 4, 5): `Kp e`, `Kd D^μ e` into the fuzzy map,
    /// `Ko` on its output, `Ki` on the `I^λ` branch.
    PdiFo { "Kp" => kp, "Kd" => kd, "Ki" => ki, "Ko" => ko, "mu" => mu, "lambda" => lambda }
);
joint_gains!(
    /// IOFPD+I and the one-block IOFPID: [`PdiFo`] with integer orders.
    PdiIo { "Kp" => kp, "Kd" => kd, "Ki" => ki, "Ko" => ko }
);
joint_gains!(
    /// The two-block TBFOFPID (Fig. 6): fuzzy block 1 (`Kp1`, `Kd1`, output `Ko`) and block 2
    /// (`Kp2`, `Kd2`) into `Ki I^λ`.
    TwoBlockFo {
        "Kp1" => kp1, "Kp2" => kp2, "Kd1" => kd1, "Kd2" => kd2,
        "Ki" => ki, "Ko" => ko, "mu" => mu, "lambda" => lambda,
    }
);
joint_gains!(
    /// TBIOFPID: [`TwoBlockFo`] with integer orders.
    TwoBlockIo { "Kp1" => kp1, "Kp2" => kp2, "Kd1" => kd1, "Kd2" => kd2, "Ki" => ki, "Ko" => ko }
);
joint_gains!(
    /// FOFPD-FOPID (Fig. 7): fuzzy PD (`Kp1`, `Kd1 D^μ1`) followed by the FOPID
    /// `Kp2 + Ki I^λ + Kd2 D^μ2`.
    PdPidFo {
        "Kp1" => kp1, "Kp2" => kp2, "Kd1" => kd1, "Kd2" => kd2,
        "Ki" => ki, "mu1" => mu1, "mu2" => mu2, "lambda" => lambda,
    }
);
joint_gains!(
    /// IOFPD-IOPID: [`PdPidFo`] with integer orders.
    PdPidIo { "Kp1" => kp1, "Kp2" => kp2, "Kd1" => kd1, "Kd2" => kd2, "Ki" => ki }
);

/// The gains of one controller, per joint: the variant is the controller, so gains and
/// structure cannot disagree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gains {
    FofpdI([PdiFo; 3]),
    IofpdI([PdiIo; 3]),
    ObFofpid([PdiFo; 3]),
    ObIofpid([PdiIo; 3]),
    TbFofpid([TwoBlockFo; 3]),
    TbIofpid([TwoBlockIo; 3]),
    FofpdFopid([PdPidFo; 3]),
    IofpdIopid([PdPidIo; 3]),
}

/// Runs `$body` with `$joints` bound to the variant's `[T; 3]`, whatever the structure.
macro_rules! with_joints {
    ($gains:expr, $joints:ident => $body:expr) => {
        match $gains {
            Gains::FofpdI($joints) | Gains::ObFofpid($joints) => $body,
            Gains::IofpdI($joints) | Gains::ObIofpid($joints) => $body,
            Gains::TbFofpid($joints) => $body,
            Gains::TbIofpid($joints) => $body,
            Gains::FofpdFopid($joints) => $body,
            Gains::IofpdIopid($joints) => $body,
        }
    };
}

fn three<T: JointGains, E>(
    mut f: impl FnMut(usize, &'static str) -> Result<f64, E>,
) -> Result<[T; 3], E> {
    Ok([
        T::from_lookup(|n| f(0, n))?,
        T::from_lookup(|n| f(1, n))?,
        T::from_lookup(|n| f(2, n))?,
    ])
}

impl Gains {
    /// Builds the gains of `controller` by asking for each joint's parameters by name.
    pub fn from_lookup<E>(
        controller: ControllerId,
        f: impl FnMut(usize, &'static str) -> Result<f64, E>,
    ) -> Result<Gains, E> {
        Ok(match controller {
            ControllerId::FofpdI => Gains::FofpdI(three(f)?),
            ControllerId::IofpdI => Gains::IofpdI(three(f)?),
            ControllerId::ObFofpid => Gains::ObFofpid(three(f)?),
            ControllerId::ObIofpid => Gains::ObIofpid(three(f)?),
            ControllerId::TbFofpid => Gains::TbFofpid(three(f)?),
            ControllerId::TbIofpid => Gains::TbIofpid(three(f)?),
            ControllerId::FofpdFopid => Gains::FofpdFopid(three(f)?),
            ControllerId::IofpdIopid => Gains::IofpdIopid(three(f)?),
        })
    }

    pub fn controller(&self) -> ControllerId {
        match self {
            Gains::FofpdI(_) => ControllerId::FofpdI,
            Gains::IofpdI(_) => ControllerId::IofpdI,
            Gains::ObFofpid(_) => ControllerId::ObFofpid,
            Gains::ObIofpid(_) => ControllerId::ObIofpid,
            Gains::TbFofpid(_) => ControllerId::TbFofpid,
            Gains::TbIofpid(_) => ControllerId::TbIofpid,
            Gains::FofpdFopid(_) => ControllerId::FofpdFopid,
            Gains::IofpdIopid(_) => ControllerId::IofpdIopid,
        }
    }

    /// Table III's column names for this structure.
    pub fn names(&self) -> &'static [&'static str] {
        self.controller().param_names()
    }

    /// The value of parameter `name` of joint `joint` (0-based).
    pub fn value(&self, joint: usize, name: &str) -> Option<f64> {
        with_joints!(self, j => j.get(joint)?.param(name))
    }

    /// `(name, value)` of every parameter of joint `joint`, in Table III's order.
    pub fn joint(&self, joint: usize) -> Vec<(&'static str, f64)> {
        self.names()
            .iter()
            .filter_map(|n| Some((*n, self.value(joint, n)?)))
            .collect()
    }

    /// The table form of [`GainSet::from_table`]: per joint the parameters in Table III's
    /// order, unused slots 0. `N` must hold the structure's parameters (8 hold every one).
    pub fn table<const N: usize>(&self) -> [[f64; N]; 3] {
        let mut out = [[0.0; N]; 3];
        for (j, row) in out.iter_mut().enumerate() {
            for (slot, (_, v)) in row.iter_mut().zip(self.joint(j)) {
                *slot = v;
            }
        }
        out
    }

    /// The ranges every gain set must satisfy: fractional orders strictly inside (0, 1)
    /// (SPEC §9), scaling gains finite with |value| ≤ [`MAX_GAIN`].
    pub fn validate(&self) -> Result<(), RangeError> {
        (0..3).try_for_each(|j| {
            check_joint(j, self.joint(j))?;
            check_filter(j, self.filter_cutoff(j))?;
            check_friction(j, self.friction_terms(j))
        })
    }

    /// Joint `joint`'s derivative filter cut-off, rad/s, if it has one.
    pub fn filter_cutoff(&self, joint: usize) -> Option<f64> {
        with_joints!(self, j => j.get(joint)?.filter())
    }

    /// The cut-offs of the three joints (`None`: no filter).
    pub fn filters(&self) -> [Option<f64>; 3] {
        [0, 1, 2].map(|j| self.filter_cutoff(j))
    }

    /// Joint `joint`'s friction compensation coefficients.
    pub fn friction_terms(&self, joint: usize) -> FrictionTerms {
        with_joints!(self, j => j.get(joint).map(|g| g.friction()).unwrap_or_default())
    }

    /// The friction compensation of the three joints.
    pub fn friction(&self) -> [FrictionTerms; 3] {
        [0, 1, 2].map(|j| self.friction_terms(j))
    }

    /// [`Gains::friction`] in the wire's form (per joint `[b̂, f̂c]`, 0 for absent).
    pub fn friction_wire(&self) -> [[f64; 2]; 3] {
        self.friction().map(FrictionTerms::to_wire)
    }

    /// These gains with the friction compensation of wire form `w` (0: absent); the
    /// result still to be validated.
    pub fn with_friction_wire(self, w: [[f64; 2]; 3]) -> Gains {
        self.with_friction(w.map(FrictionTerms::from_wire))
    }

    /// Which joints filter their derivatives and which compensate friction: the lanes of one
    /// batch must agree on it (their operators are built per joint for every lane alike).
    pub fn shape(&self) -> GainsShape {
        GainsShape {
            filter: self.filters().map(|c| c.is_some()),
            friction: self.friction().map(|t| t.is_some()),
        }
    }

    /// Whether any joint compensates friction.
    pub fn compensates_friction(&self) -> bool {
        self.friction().iter().any(FrictionTerms::is_some)
    }

    /// These gains with the friction compensation `terms` (per joint).
    pub fn with_friction(mut self, terms: [FrictionTerms; 3]) -> Gains {
        with_joints!(&mut self, j => {
            for (g, t) in j.iter_mut().zip(terms) {
                g.set_friction(t);
            }
        });
        self
    }

    /// These gains with the derivative filters `cutoffs` (rad/s, per joint).
    pub fn with_filters(mut self, cutoffs: [Option<f64>; 3]) -> Gains {
        with_joints!(&mut self, j => {
            for (g, c) in j.iter_mut().zip(cutoffs) {
                g.set_filter(c);
            }
        });
        self
    }
}

fn check_filter(joint: usize, cutoff: Option<f64>) -> Result<(), RangeError> {
    match cutoff {
        Some(v) if !(v >= FILTER_RANGE.0 && v <= FILTER_RANGE.1) => Err(RangeError {
            joint: JOINTS[joint],
            field: FILTER_CUTOFF,
            value: v,
            allowed: "a cut-off from 1 to 3000 rad/s (below the Nyquist rate of the 1 kHz cycle)",
        }),
        _ => Ok(()),
    }
}

fn check_friction(joint: usize, t: FrictionTerms) -> Result<(), RangeError> {
    let terms = [
        (
            FRICTION_VISCOUS,
            t.viscous,
            FRICTION_RANGE.0,
            "a viscous coefficient above 0 and at most 100 N·m·s/rad (omit the field for none)",
        ),
        (
            FRICTION_COULOMB,
            t.coulomb,
            FRICTION_RANGE.1,
            "a Coulomb coefficient above 0 and at most 200 N·m (omit the field for none)",
        ),
    ];
    for (field, v, max, allowed) in terms {
        if let Some(v) = v {
            if !(v > 0.0 && v <= max) {
                return Err(RangeError {
                    joint: JOINTS[joint],
                    field,
                    value: v,
                    allowed,
                });
            }
        }
    }
    Ok(())
}

/// The range check of one joint's parameters (see [`Gains::validate`]).
fn check_joint(
    joint: usize,
    params: impl IntoIterator<Item = (&'static str, f64)>,
) -> Result<(), RangeError> {
    for (name, v) in params {
        let allowed = if ControllerId::is_order(name) {
            (!(v > 0.0 && v < 1.0)).then_some("a fractional order strictly inside (0, 1)")
        } else {
            (!(v.is_finite() && v.abs() <= MAX_GAIN)).then_some("a finite gain with |value| <= 1e6")
        };
        if let Some(allowed) = allowed {
            return Err(RangeError {
                joint: JOINTS[joint],
                field: name,
                value: v,
                allowed,
            });
        }
    }
    Ok(())
}

/// A parameter outside its range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RangeError {
    /// `L1`, `L2` or `L3`.
    pub joint: &'static str,
    pub field: &'static str,
    pub value: f64,
    pub allowed: &'static str,
}

/// A validated gain set and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct GainSet {
    pub gains: Gains,
    /// Where it came from (file path, `builtin:SET/ID`, `values`, `wire`).
    pub origin: String,
    pub source: Option<String>,
    pub description: Option<String>,
    /// The tuner's record (seed, settings, bounds, score), kept verbatim.
    pub tuning: Option<toml::Table>,
}

macro_rules! builtin {
    ($set:literal, $($id:literal),*) => {
        &[$(($set, $id, include_str!(concat!("../gains/", $set, "/", $id, ".toml")))),*]
    };
}

/// `MACRO!(SET, every controller id)`: the sets that hold all eight controllers.
macro_rules! all_eight {
    ($m:ident, $set:literal) => {
        $m!(
            $set,
            "fofpd-i",
            "iofpd-i",
            "ob-fofpid",
            "ob-iofpid",
            "tb-fofpid",
            "tb-iofpid",
            "fofpd-fopid",
            "iofpd-iopid"
        )
    };
}

/// `(set, controller, file contents)` of every compiled-in gain file.
const BUILTIN: &[&[(&str, &str, &str)]] = &[
    all_eight!(builtin, "paper"),
    all_eight!(builtin, "tuned"),
    builtin!("robust", "fofpd-i", "ob-fofpid", "tb-fofpid", "fofpd-fopid"),
    all_eight!(builtin, "hardware"),
];

fn builtin() -> impl Iterator<Item = &'static (&'static str, &'static str, &'static str)> {
    BUILTIN.iter().flat_map(|set| set.iter())
}

macro_rules! history {
    ($set:literal, $($id:literal),*) => {
        &[$((concat!($set, "/", $id), include_str!(concat!("../gains/", $set, "/", $id, ".history.csv")))),*]
    };
}

/// `(SET/controller, history CSV)` of the tuned built-in sets.
const BUILTIN_HISTORY: &[&[(&str, &str)]] = &[
    all_eight!(history, "tuned"),
    history!("robust", "fofpd-i", "ob-fofpid", "tb-fofpid", "fofpd-fopid"),
    all_eight!(history, "hardware"),
];

/// The convergence history CSV shipped with a built-in set (`SET/controller`), if any.
pub fn builtin_history(name: &str) -> Option<&'static str> {
    BUILTIN_HISTORY
        .iter()
        .flat_map(|s| s.iter())
        .find(|h| h.0 == name)
        .map(|h| h.1)
}

/// Names of the built-in gain sets.
pub fn builtin_sets() -> Vec<&'static str> {
    let mut v: Vec<&str> = builtin().map(|b| b.0).collect();
    v.dedup();
    v
}

/// The controllers a built-in set has.
pub fn builtin_controllers(set: &str) -> Vec<ControllerId> {
    ControllerId::ALL
        .into_iter()
        .filter(|c| builtin().any(|b| b.0 == set && b.1 == c.as_str()))
        .collect()
}

/// The top level of a gain file; each joint's table is read into its structure's type once
/// the controller is known.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GainFile {
    controller: String,
    source: Option<String>,
    description: Option<String>,
    tuning: Option<toml::Table>,
    #[serde(rename = "L1")]
    l1: Option<toml::Table>,
    #[serde(rename = "L2")]
    l2: Option<toml::Table>,
    #[serde(rename = "L3")]
    l3: Option<toml::Table>,
}

/// Reads the three joint tables into `T` in order, each read and range-checked before the
/// next, naming the joint in errors.
fn joints_of<T: JointGains>(
    file: &str,
    controller: ControllerId,
    tables: [&toml::Table; 3],
) -> Result<[T; 3], ControlError> {
    let one = |j: usize| -> Result<T, ControlError> {
        let g = T::deserialize(toml::Value::Table(tables[j].clone())).map_err(|e| {
            ControlError::Joint {
                file: file.into(),
                joint: JOINTS[j],
                controller,
                message: e.to_string(),
            }
        })?;
        check_joint(j, T::NAMES.iter().filter_map(|n| Some((*n, g.param(n)?))))
            .and_then(|()| check_filter(j, g.filter()))
            .and_then(|()| check_friction(j, g.friction()))
            .map_err(|e| ControlError::range(file, e))?;
        Ok(g)
    };
    Ok([one(0)?, one(1)?, one(2)?])
}

impl GainSet {
    /// A set from `gains`, checked once here whatever made it.
    pub fn new(gains: Gains, origin: &str) -> Result<GainSet, ControlError> {
        gains
            .validate()
            .map_err(|e| ControlError::range(origin, e))?;
        Ok(GainSet {
            gains,
            origin: origin.to_string(),
            source: None,
            description: None,
            tuning: None,
        })
    }

    pub fn controller(&self) -> ControllerId {
        self.gains.controller()
    }

    /// A set from the tuner's flat vector: joint 1's parameters in Table III's order, then
    /// joint 2's, then joint 3's (the inverse of [`GainSet::flat`]).
    pub fn from_flat(controller: ControllerId, x: &[f64]) -> Result<GainSet, ControlError> {
        let names = controller.param_names();
        if x.len() != 3 * names.len() {
            return Err(ControlError::ParamCount {
                controller,
                expected: 3 * names.len(),
                got: x.len(),
            });
        }
        let gains = Gains::from_lookup(controller, |j, name| {
            let p = names.iter().position(|n| *n == name).unwrap_or(0);
            Ok::<f64, ControlError>(x[j * names.len() + p])
        })?;
        GainSet::new(gains, "values")
    }

    /// The set of the controller with code `controller` ([`ControllerId::code`]) from its
    /// table: per joint, the parameters in Table III's order, the rest of the row unused (the
    /// fixed-size form a payload or a recording carries); range-checked, `origin` naming it
    /// in errors.
    pub fn from_table<const N: usize>(
        controller: u32,
        table: &[[f64; N]; 3],
        origin: &str,
    ) -> Result<GainSet, ControlError> {
        let id = ControllerId::from_code(controller)
            .ok_or(ControlError::UnknownCode { code: controller })?;
        let names = id.param_names();
        if names.len() > N {
            return Err(ControlError::ParamCount {
                controller: id,
                expected: 3 * names.len(),
                got: 3 * N,
            });
        }
        let gains = Gains::from_lookup(id, |j, name| {
            let p = names.iter().position(|n| *n == name).unwrap_or(0);
            Ok::<f64, ControlError>(table[j][p])
        })?;
        GainSet::new(gains, origin)
    }

    /// All parameters as one vector: joint 1's, then joint 2's, then joint 3's.
    pub fn flat(&self) -> Vec<f64> {
        (0..3)
            .flat_map(|j| self.gains.joint(j).into_iter().map(|(_, v)| v))
            .collect()
    }

    /// `paper`, another built-in name, or a path to a TOML file.
    pub fn resolve(spec: &str, controller: ControllerId) -> Result<GainSet, ControlError> {
        let sets = builtin_sets();
        if sets.contains(&spec) || !looks_like_path(spec) {
            return match builtin().find(|b| b.0 == spec && b.1 == controller.as_str()) {
                Some((set, _, text)) => GainSet::parse(
                    text,
                    &format!("builtin:{set}/{controller}"),
                    Some(controller),
                ),
                None => Err(ControlError::NoBuiltin {
                    set: spec.into(),
                    controller,
                    available: sets.join(", "),
                }),
            };
        }
        GainSet::load(Path::new(spec), Some(controller))
    }

    /// Reads a gain file; if `expected` is given, the file's controller must match it.
    pub fn load(path: &Path, expected: Option<ControllerId>) -> Result<GainSet, ControlError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ControlError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        GainSet::parse(&text, &file, expected)
    }

    pub fn parse(
        text: &str,
        file: &str,
        expected: Option<ControllerId>,
    ) -> Result<GainSet, ControlError> {
        let top: GainFile = toml::from_str(text).map_err(|e| ControlError::Syntax {
            file: file.into(),
            message: e.to_string(),
        })?;
        let controller: ControllerId =
            top.controller
                .parse()
                .map_err(|_| ControlError::UnknownControllerIn {
                    file: file.into(),
                    given: top.controller.clone(),
                })?;
        if let Some(exp) = expected {
            if exp != controller {
                return Err(ControlError::WrongController {
                    file: file.into(),
                    expected: exp,
                    found: controller,
                });
            }
        }
        let missing = |j: usize| ControlError::MissingJoint {
            file: file.into(),
            joint: JOINTS[j],
            controller,
        };
        let t = [
            top.l1.as_ref().ok_or_else(|| missing(0))?,
            top.l2.as_ref().ok_or_else(|| missing(1))?,
            top.l3.as_ref().ok_or_else(|| missing(2))?,
        ];
        let gains = match controller {
            ControllerId::FofpdI => Gains::FofpdI(joints_of(file, controller, t)?),
            ControllerId::IofpdI => Gains::IofpdI(joints_of(file, controller, t)?),
            ControllerId::ObFofpid => Gains::ObFofpid(joints_of(file, controller, t)?),
            ControllerId::ObIofpid => Gains::ObIofpid(joints_of(file, controller, t)?),
            ControllerId::TbFofpid => Gains::TbFofpid(joints_of(file, controller, t)?),
            ControllerId::TbIofpid => Gains::TbIofpid(joints_of(file, controller, t)?),
            ControllerId::FofpdFopid => Gains::FofpdFopid(joints_of(file, controller, t)?),
            ControllerId::IofpdIopid => Gains::IofpdIopid(joints_of(file, controller, t)?),
        };
        let mut set = GainSet::new(gains, file)?;
        set.source = top.source;
        set.description = top.description;
        set.tuning = top.tuning;
        Ok(set)
    }

    /// The TOML text of this set, in the format `parse` reads.
    pub fn to_toml(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "controller = \"{}\"", self.controller());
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
            for (name, v) in self.gains.joint(j) {
                // `{:?}` prints the shortest text that reads back to the same f64.
                let _ = writeln!(s, "{name} = {v:?}");
            }
            if let Some(c) = self.gains.filter_cutoff(j) {
                let _ = writeln!(s, "{FILTER_CUTOFF} = {c:?}");
            }
            let f = self.gains.friction_terms(j);
            if let Some(b) = f.viscous {
                let _ = writeln!(s, "{FRICTION_VISCOUS} = {b:?}");
            }
            if let Some(c) = f.coulomb {
                let _ = writeln!(s, "{FRICTION_COULOMB} = {c:?}");
            }
        }
        s
    }
}

fn looks_like_path(spec: &str) -> bool {
    spec.contains('/') || spec.contains('.') || Path::new(spec).exists()
}
