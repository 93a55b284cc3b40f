//! The five test scenarios of section V (SPEC §3): 10 s each, `dq(0) = 0`.

use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::dynamics::ArmParams;

/// External disturbance torque `d(t)`, added to every joint after the actuator clamp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Disturbance {
    None,
    /// `amplitude · sin(omega · t)` N·m (the paper: `sin(100t)`).
    Sine {
        amplitude: f64,
        omega: f64,
    },
}

impl Disturbance {
    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        match *self {
            Disturbance::None => 0.0,
            Disturbance::Sine { amplitude, omega } => amplitude * crate::math::sin(omega * t),
        }
    }
}

/// Scenario identifiers, as the command line spells them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ScenarioId {
    Tracking,
    InitialCondition,
    Disturbance,
    MassVariation,
    Combined,
}

impl ScenarioId {
    pub const ALL: [ScenarioId; 5] = [
        ScenarioId::Tracking,
        ScenarioId::InitialCondition,
        ScenarioId::Disturbance,
        ScenarioId::MassVariation,
        ScenarioId::Combined,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            ScenarioId::Tracking => "tracking",
            ScenarioId::InitialCondition => "initial-condition",
            ScenarioId::Disturbance => "disturbance",
            ScenarioId::MassVariation => "mass-variation",
            ScenarioId::Combined => "combined",
        }
    }

    /// Which table of the paper reports this scenario.
    pub fn paper_table(self) -> &'static str {
        match self {
            ScenarioId::Tracking => "IV",
            ScenarioId::InitialCondition => "V",
            ScenarioId::Disturbance => "VI",
            ScenarioId::MassVariation => "VII",
            ScenarioId::Combined => "VIII",
        }
    }

    pub fn scenario(self) -> Scenario {
        Scenario::of(self)
    }
}

impl fmt::Display for ScenarioId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[derive(Debug, thiserror::Error)]
#[error("unknown scenario `{given}`; valid scenarios: {}", valid_list())]
pub struct UnknownScenario {
    pub given: String,
}

fn valid_list() -> String {
    ScenarioId::ALL
        .iter()
        .map(|s| s.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

impl FromStr for ScenarioId {
    type Err = UnknownScenario;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        ScenarioId::ALL
            .iter()
            .copied()
            .find(|id| id.as_str() == s)
            .ok_or_else(|| UnknownScenario {
                given: s.to_string(),
            })
    }
}

/// Everything the plant side needs to run one scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    pub id: ScenarioId,
    pub q0: [f64; 3],
    pub dq0: [f64; 3],
    pub disturbance: Disturbance,
    /// The plant's parameters (the controller keeps the nominal model).
    pub plant: ArmParams,
    /// Number of torque-applying ticks; the state after the last one is measured too.
    pub ticks: u64,
}

impl Scenario {
    pub fn of(id: ScenarioId) -> Scenario {
        let sine = Disturbance::Sine {
            amplitude: 1.0,
            omega: 100.0,
        };
        let (q0, disturbance, m3) = match id {
            ScenarioId::Tracking => ([0.1, -0.6, -0.9], Disturbance::None, 0.1),
            ScenarioId::InitialCondition => ([0.2, -0.5, -0.8], Disturbance::None, 0.1),
            ScenarioId::Disturbance => ([0.0, -0.7, -1.0], sine, 0.1),
            ScenarioId::MassVariation => ([0.0, -0.7, -1.0], Disturbance::None, 0.11),
            ScenarioId::Combined => ([0.2, -0.5, -0.8], sine, 0.11),
        };
        Scenario {
            id,
            q0,
            dq0: [0.0; 3],
            disturbance,
            plant: ArmParams::with_m3(m3),
            ticks: crate::TICKS as u64,
        }
    }

    pub fn q0(&self) -> Vector3<f64> {
        Vector3::from(self.q0)
    }

    pub fn dq0(&self) -> Vector3<f64> {
        Vector3::from(self.dq0)
    }

    /// A plant set up for this scenario, at tick 0.
    pub fn plant(&self) -> crate::Plant {
        crate::Plant::of_scenarios(std::slice::from_ref(self))
    }
}
