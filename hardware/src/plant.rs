//! The plant description file (`--plant FILE`, TOML): the arm and the hardware models, each
//! off unless its section says otherwise, so an empty file is the paper's ideal plant.
//!
//! ```toml
//! seed = 1                          # of every noise source (0 to 2^64-1)
//!
//! [arm]                             # SPEC §2's point-mass arm; defaults: Table I
//! masses = [0.1, 0.1, 0.1]          # kg, each 0.001-100
//! lengths = [0.8, 0.4, 0.2]         # m, each 0.01-10
//! gravity = 9.81                    # m/s², 0-100
//!
//! [sensor]
//! counts_per_rev = 4096             # encoder quantisation, 2-2^40
//! position_noise_rad = 1e-4         # Gaussian σ, 0-0.1
//! velocity = "differencing"         # exact | differencing | tachometer
//! # tachometer_noise_rad_s = 0.01   # only with velocity = "tachometer", 0-10
//! delay_samples = 1                 # 0-100
//!
//! [actuator]
//! torque_limit_nm = [150, 80, 20]   # per joint, 0.001-200 (the plant clamps at ±200 anyway)
//! rate_limit_nm_s = [1e5, 1e5, 1e5] # per joint, 1-1e9
//! lag_ms = 2                        # first-order motor time constant, 0.01-1000
//!
//! [friction]
//! viscous_nm_s = [0.05, 0.05, 0.02] # N·m·s/rad per joint, 0-100
//! coulomb_nm = [0.1, 0.1, 0.05]     # N·m per joint, 0-100
//!
//! [[fault]]                         # up to 16; see `fault` for each kind's effect
//! kind = "sensor-freeze"            # sensor-freeze | spike | nan | dropout | torque-loss
//! joint = 2                         # 1-3 (default 1; dropout: all)
//! at_s = 4.0                        # run time, 0-86400
//! for_s = 0.5                       # 0.001-86400 (default: to the end)
//! # value = 20                      # spike: rad (default 20), -1000 to 1000
//! ```
//!
//! The SPEC's arm has point masses at the link ends, so there are no centres of mass or
//! inertias to give: a file that names one is refused (unknown key).

use std::path::Path;

use arm::{ArmParams, Scenario};
use serde::Deserialize;

use crate::fault::MAX_FAULTS;
use crate::{ActuatorConfig, Fault, FaultKind, Friction, SensorConfig, Velocity};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantFileError {
    #[error("cannot read plant file {file}: {message}")]
    Read { file: String, message: String },
    #[error("plant file {file}: {message}")]
    Syntax { file: String, message: String },
    #[error("plant file {file}: `{key}` = {value} is not allowed: {allowed}")]
    Bad {
        file: String,
        key: &'static str,
        value: String,
        allowed: String,
    },
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmFile {
    masses: Option<[f64; 3]>,
    lengths: Option<[f64; 3]>,
    gravity: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct SensorFile {
    counts_per_rev: Option<u64>,
    position_noise_rad: Option<f64>,
    velocity: Option<String>,
    tachometer_noise_rad_s: Option<f64>,
    delay_samples: Option<u64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActuatorFile {
    torque_limit_nm: Option<[f64; 3]>,
    rate_limit_nm_s: Option<[f64; 3]>,
    lag_ms: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FrictionFile {
    viscous_nm_s: Option<[f64; 3]>,
    coulomb_nm: Option<[f64; 3]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FaultFile {
    kind: String,
    joint: Option<u64>,
    at_s: f64,
    for_s: Option<f64>,
    value: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlantFile {
    seed: Option<u64>,
    #[serde(default)]
    fault: Vec<FaultFile>,
    arm: Option<ArmFile>,
    sensor: Option<SensorFile>,
    actuator: Option<ActuatorFile>,
    friction: Option<FrictionFile>,
}

/// A checked plant description.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PlantDesc {
    /// Faults scheduled for every run.
    pub faults: [Option<Fault>; MAX_FAULTS],
    /// The arm, if the file gives one (else each scenario's own, Table I).
    pub arm: Option<ArmParams>,
    pub sensor: SensorConfig,
    pub actuator: ActuatorConfig,
    pub friction: Friction,
}

impl PlantDesc {
    /// The ideal plant of the specification.
    pub fn ideal() -> Self {
        PlantDesc::default()
    }

    /// The seed of the file's noise (`seed`).
    pub fn seed(&self) -> u64 {
        self.sensor.seed
    }

    /// The same plant with another noise realisation.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.sensor.seed = seed;
        self
    }

    /// The same plant with `samples` more samples of sensor delay (at most the sensor's
    /// longest, [`crate::sensor::MAX_DELAY`]).
    pub fn with_extra_delay(mut self, samples: usize) -> Self {
        self.sensor.delay = (self.sensor.delay + samples).min(crate::sensor::MAX_DELAY);
        self
    }

    pub fn is_ideal(&self) -> bool {
        self.arm.is_none()
            && self.faults.iter().all(Option::is_none)
            && self.sensor.is_ideal()
            && self.actuator.is_ideal()
            && self.friction.is_none()
    }

    pub fn read(path: &Path) -> Result<PlantDesc, PlantFileError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| PlantFileError::Read {
            file: file.clone(),
            message: e.to_string(),
        })?;
        PlantDesc::parse(&text, &file)
    }

    /// Parses and checks `text`; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<PlantDesc, PlantFileError> {
        let f: PlantFile = toml::from_str(text).map_err(|e| PlantFileError::Syntax {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let bad = |key: &'static str, value: String, allowed: &str| PlantFileError::Bad {
            file: file.to_string(),
            key,
            value,
            allowed: allowed.to_string(),
        };
        let in_range = |key: &'static str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(v)
            } else {
                Err(bad(
                    key,
                    v.to_string(),
                    &format!("a number from {lo} to {hi}"),
                ))
            }
        };
        let each = |key: &'static str,
                    v: [f64; 3],
                    lo: f64,
                    hi: f64|
         -> Result<[f64; 3], PlantFileError> {
            for x in v {
                if !(x.is_finite() && (lo..=hi).contains(&x)) {
                    return Err(bad(
                        key,
                        format!("{v:?}"),
                        &format!("three numbers, each from {lo} to {hi}"),
                    ));
                }
            }
            Ok(v)
        };
        let arm = match f.arm {
            None => None,
            Some(a) => Some(ArmParams {
                m: each(
                    "arm.masses",
                    a.masses.unwrap_or(ArmParams::NOMINAL.m),
                    1e-3,
                    100.0,
                )?,
                l: each(
                    "arm.lengths",
                    a.lengths.unwrap_or(ArmParams::NOMINAL.l),
                    1e-2,
                    10.0,
                )?,
                g: in_range(
                    "arm.gravity",
                    a.gravity.unwrap_or(ArmParams::NOMINAL.g),
                    0.0,
                    100.0,
                )?,
            }),
        };
        let s = f.sensor.unwrap_or_default();
        let counts_per_rev = match s.counts_per_rev {
            Some(n) if !(2..=1 << 40).contains(&n) => {
                return Err(bad(
                    "sensor.counts_per_rev",
                    n.to_string(),
                    "an integer from 2 to 2^40",
                ))
            }
            n => n,
        };
        let tacho = s.tachometer_noise_rad_s;
        let velocity = match s.velocity.as_deref() {
            None | Some("exact") => Velocity::Exact,
            Some("differencing") => Velocity::Differencing,
            Some("tachometer") => Velocity::Tachometer {
                sigma: in_range(
                    "sensor.tachometer_noise_rad_s",
                    tacho.unwrap_or(0.0),
                    0.0,
                    10.0,
                )?,
            },
            Some(other) => {
                return Err(bad(
                    "sensor.velocity",
                    format!("\"{other}\""),
                    "\"exact\", \"differencing\" or \"tachometer\"",
                ))
            }
        };
        if tacho.is_some() && !matches!(velocity, Velocity::Tachometer { .. }) {
            return Err(bad(
                "sensor.tachometer_noise_rad_s",
                tacho.unwrap_or(0.0).to_string(),
                "only with velocity = \"tachometer\"",
            ));
        }
        let delay = s.delay_samples.unwrap_or(0);
        if delay > crate::sensor::MAX_DELAY as u64 {
            return Err(bad(
                "sensor.delay_samples",
                delay.to_string(),
                "an integer from 0 to 100",
            ));
        }
        let sensor = SensorConfig {
            counts_per_rev,
            position_sigma: in_range(
                "sensor.position_noise_rad",
                s.position_noise_rad.unwrap_or(0.0),
                0.0,
                0.1,
            )?,
            velocity,
            delay: delay as usize,
            seed: f.seed.unwrap_or(0),
        };
        let a = f.actuator.unwrap_or_default();
        let actuator = ActuatorConfig {
            torque_limit: a
                .torque_limit_nm
                .map(|v| each("actuator.torque_limit_nm", v, 1e-3, 200.0))
                .transpose()?,
            rate_limit: a
                .rate_limit_nm_s
                .map(|v| each("actuator.rate_limit_nm_s", v, 1.0, 1e9))
                .transpose()?,
            lag_s: a
                .lag_ms
                .map(|v| in_range("actuator.lag_ms", v, 0.01, 1000.0).map(|ms| ms * 1e-3))
                .transpose()?,
        };
        let fr = f.friction.unwrap_or_default();
        let friction = Friction {
            viscous: each(
                "friction.viscous_nm_s",
                fr.viscous_nm_s.unwrap_or([0.0; 3]),
                0.0,
                100.0,
            )?,
            coulomb: each(
                "friction.coulomb_nm",
                fr.coulomb_nm.unwrap_or([0.0; 3]),
                0.0,
                100.0,
            )?,
        };
        if f.fault.len() > MAX_FAULTS {
            return Err(bad(
                "fault",
                format!("{} entries", f.fault.len()),
                "at most 16 [[fault]] entries",
            ));
        }
        let mut faults = [None; MAX_FAULTS];
        for (slot, x) in faults.iter_mut().zip(&f.fault) {
            let kind = FaultKind::parse(&x.kind).ok_or_else(|| {
                bad(
                    "fault.kind",
                    format!("\"{}\"", x.kind),
                    &FaultKind::ALL.map(|k| k.as_str()).join(", "),
                )
            })?;
            let joint = x.joint.unwrap_or(1);
            if !(1..=3).contains(&joint) {
                return Err(bad("fault.joint", joint.to_string(), "1, 2 or 3"));
            }
            *slot = Some(Fault {
                kind,
                joint: joint as usize - 1,
                at_s: in_range("fault.at_s", x.at_s, 0.0, 86_400.0)?,
                for_s: match x.for_s {
                    Some(d) => in_range("fault.for_s", d, 1e-3, 86_400.0)?,
                    None => f64::INFINITY,
                },
                value: in_range(
                    "fault.value",
                    x.value.unwrap_or(kind.default_value()),
                    -1e3,
                    1e3,
                )?,
            });
        }
        Ok(PlantDesc {
            faults,
            arm,
            sensor,
            actuator,
            friction,
        })
    }

    /// A plant file for an offline run (simulate, report, tune, sweep): as [`PlantDesc::read`],
    /// refusing a scheduled dropout, which needs the real processes (offline there is no one
    /// to miss a state).
    pub fn read_offline(path: &Path) -> Result<PlantDesc, PlantFileError> {
        PlantDesc::read(path)?.offline(&path.display().to_string())
    }

    /// As [`PlantDesc::read_offline`], from the file's text (`file` names it in errors).
    pub fn parse_offline(text: &str, file: &str) -> Result<PlantDesc, PlantFileError> {
        PlantDesc::parse(text, file)?.offline(file)
    }

    /// This description if the offline loop can run it: no `dropout` fault.
    fn offline(self, file: &str) -> Result<PlantDesc, PlantFileError> {
        if self
            .faults
            .iter()
            .flatten()
            .any(|f| f.kind == FaultKind::Dropout)
        {
            return Err(PlantFileError::Bad {
                file: file.to_string(),
                key: "fault.kind",
                value: "\"dropout\"".into(),
                allowed: "only with the real processes (plant-sim --plant FILE and fofpidd): offline there is no one to miss a state".into(),
            });
        }
        Ok(self)
    }

    /// The controller's model from a nominal file (`--nominal FILE`): its `[arm]`, which it
    /// must have; the file's other sections describe a plant and are refused here.
    pub fn read_nominal(path: &Path) -> Result<ArmParams, PlantFileError> {
        let file = path.display().to_string();
        let d = PlantDesc::read(path)?;
        let arm = d.arm.ok_or_else(|| PlantFileError::Bad {
            file: file.clone(),
            key: "arm",
            value: "missing".into(),
            allowed: "a nominal file gives the controller's model: an [arm] section".into(),
        })?;
        let other = PlantDesc { arm: None, ..d };
        if !other.is_ideal() {
            return Err(PlantFileError::Bad {
                file,
                key: "sensor/actuator/friction/fault",
                value: "given".into(),
                allowed: "only [arm] in a nominal file (the controller has no sensors or drives of its own)".into(),
            });
        }
        Ok(arm)
    }

    /// The scenario on this plant: the file's arm replaces Table I's, with the scenario's own
    /// changes (mass variation's ×1.1 end mass, a sweep's payload or link masses) applied on
    /// top, parameter by parameter. A file value equal to Table I's takes the scenario's value
    /// as it is (0.11 kg, not 0.1 × 1.1, which differs in the last bit).
    pub fn apply(&self, scenario: &Scenario) -> Scenario {
        let mut s = *scenario;
        if let Some(arm) = self.arm {
            let n = ArmParams::NOMINAL;
            let on = |file: f64, nominal: f64, scen: f64| {
                if file == nominal {
                    scen
                } else {
                    file * (scen / nominal)
                }
            };
            s.plant = ArmParams {
                m: std::array::from_fn(|j| on(arm.m[j], n.m[j], scenario.plant.m[j])),
                l: std::array::from_fn(|j| on(arm.l[j], n.l[j], scenario.plant.l[j])),
                g: on(arm.g, n.g, scenario.plant.g),
            };
        }
        s
    }

    /// One line naming what is on, for telemetry, logs and reports.
    pub fn describe(&self) -> String {
        if self.is_ideal() {
            return "ideal (every model off)".into();
        }
        let mut on = Vec::new();
        if let Some(a) = self.arm {
            on.push(format!("arm m {:?} l {:?} g {}", a.m, a.l, a.g));
        }
        let s = &self.sensor;
        if let Some(n) = s.counts_per_rev {
            on.push(format!("encoder {n} counts/rev"));
        }
        if s.position_sigma > 0.0 {
            on.push(format!("position noise σ {} rad", s.position_sigma));
        }
        match s.velocity {
            Velocity::Exact => {}
            Velocity::Differencing => on.push("velocity by differencing".into()),
            Velocity::Tachometer { sigma } => on.push(format!("tachometer σ {sigma} rad/s")),
        }
        if s.delay > 0 {
            on.push(format!("delay {} samples", s.delay));
        }
        let a = &self.actuator;
        if let Some(l) = a.torque_limit {
            on.push(format!("torque limit {l:?} N·m"));
        }
        if let Some(r) = a.rate_limit {
            on.push(format!("rate limit {r:?} N·m/s"));
        }
        if let Some(t) = a.lag_s {
            on.push(format!("motor lag {} ms", t * 1e3));
        }
        if !self.friction.is_none() {
            on.push(format!(
                "friction viscous {:?} coulomb {:?}",
                self.friction.viscous, self.friction.coulomb
            ));
        }
        for f in self.faults.iter().flatten() {
            on.push(format!("fault {}", f.describe()));
        }
        if !s.is_ideal() {
            on.push(format!("seed {}", s.seed));
        }
        on.join(", ")
    }
}
