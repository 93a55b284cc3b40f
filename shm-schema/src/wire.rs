//! The one place where the domain's types become payload fields and back: controller and
//! scenario codes, gain vectors, control options, scenarios and timing summaries. Decoding
//! checks every field, so a peer's bad command is refused with the field named.

use arm::{ArmParams, Disturbance, Scenario, ScenarioId};
use control::{ControlOptions, ControllerId, FractionalMethod, GainSet, Gains};

use crate::*;

impl WireEnum for ControllerId {
    const WHAT: &'static str = "controller";
    fn all() -> &'static [Self] {
        &ControllerId::ALL
    }
    fn to_wire(self) -> u32 {
        ControllerId::ALL
            .iter()
            .position(|c| *c == self)
            .unwrap_or(0) as u32
    }
    fn label(self) -> &'static str {
        self.as_str()
    }
}

impl WireEnum for ScenarioId {
    const WHAT: &'static str = "scenario";
    fn all() -> &'static [Self] {
        &ScenarioId::ALL
    }
    fn to_wire(self) -> u32 {
        ScenarioId::ALL.iter().position(|s| *s == self).unwrap_or(0) as u32
    }
    fn label(self) -> &'static str {
        self.as_str()
    }
}

/// Per joint, the parameters in Table III's order, unused slots 0.
pub fn encode_gains(gains: &Gains) -> [[f64; MAX_PARAMS]; 3] {
    let mut out = [[0.0; MAX_PARAMS]; 3];
    for (j, row) in out.iter_mut().enumerate() {
        for (slot, (_, v)) in row.iter_mut().zip(gains.joint(j)) {
            *slot = v;
        }
    }
    out
}

/// The gain set of controller code `controller` from its wire vector, range-checked.
pub fn decode_gains(
    controller: u32,
    values: &[[f64; MAX_PARAMS]; 3],
) -> Result<GainSet, WireError> {
    let id = ControllerId::decode(controller)?;
    let names = id.param_names();
    let gains = Gains::from_lookup(id, |j, name| {
        let p = names.iter().position(|n| *n == name).unwrap_or(0);
        Ok::<f64, WireError>(values[j][p])
    })?;
    Ok(GainSet::new(gains, "wire")?)
}

/// `(method, gl_memory)` of the options.
pub fn encode_method(m: FractionalMethod) -> (u32, u32) {
    match m {
        FractionalMethod::Oustaloup => (Method::Oustaloup.to_wire(), 0),
        FractionalMethod::GrunwaldLetnikov { memory } => (
            Method::GrunwaldLetnikov.to_wire(),
            u32::try_from(memory).unwrap_or(u32::MAX),
        ),
    }
}

impl DaemonRequest {
    /// `load` of a controller with its gains and options.
    pub fn load(gains: &Gains, options: ControlOptions) -> Self {
        let (method, gl_memory) = encode_method(options.method);
        DaemonRequest {
            kind: DaemonCommand::Load.to_wire(),
            controller: gains.controller().to_wire(),
            method,
            gl_memory,
            feedforward: options.feedforward as u32,
            gains: encode_gains(gains),
            ..Default::default()
        }
    }

    /// The gains and options of a `load`, every field checked; a Grünwald–Letnikov memory
    /// must lie in `1..=max_gl_memory` (each sample of memory is kept and summed every cycle).
    pub fn decode_load(&self, max_gl_memory: u32) -> Result<(GainSet, ControlOptions), WireError> {
        let gains = decode_gains(self.controller, &self.gains)?;
        let method = match Method::decode(self.method)? {
            Method::Oustaloup => FractionalMethod::Oustaloup,
            Method::GrunwaldLetnikov => {
                if !(1..=max_gl_memory).contains(&self.gl_memory) {
                    return Err(WireError::Field {
                        field: "gl_memory",
                        value: self.gl_memory.to_string(),
                        allowed: format!("1..={max_gl_memory} samples"),
                    });
                }
                FractionalMethod::GrunwaldLetnikov {
                    memory: self.gl_memory as usize,
                }
            }
        };
        let feedforward = match self.feedforward {
            0 => false,
            1 => true,
            v => {
                return Err(WireError::Field {
                    field: "feedforward",
                    value: v.to_string(),
                    allowed: "0 (off) or 1 (on)".into(),
                })
            }
        };
        Ok((
            gains,
            ControlOptions {
                method,
                feedforward,
            },
        ))
    }
}

/// A plant run as `setup` delivers it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSetup {
    pub run_id: u64,
    pub sync: SyncMode,
    pub pace: Pace,
    pub scenario: Scenario,
}

/// Largest number of ticks a run may have (a day at 1 kHz).
pub const MAX_TICKS: u64 = 86_400_000;

impl PlantRequest {
    /// `setup` of `scenario` for run `run_id`.
    pub fn setup(scenario: &Scenario, run_id: u64, sync: SyncMode, pace: Pace) -> Self {
        let (amp, omega) = match scenario.disturbance {
            Disturbance::None => (0.0, 0.0),
            Disturbance::Sine { amplitude, omega } => (amplitude, omega),
        };
        PlantRequest {
            kind: PlantCommand::Setup.to_wire(),
            run_id,
            scenario: scenario.id.to_wire(),
            sync: sync.to_wire(),
            pace: pace.to_wire(),
            q0: scenario.q0,
            dq0: scenario.dq0,
            m3: scenario.plant.m[2],
            disturbance_amplitude: amp,
            disturbance_omega: omega,
            ticks: scenario.ticks,
            ..Default::default()
        }
    }

    /// The run a `setup` asks for, every field checked.
    pub fn decode_setup(&self) -> Result<RunSetup, WireError> {
        let sync = SyncMode::decode(self.sync)?;
        let pace = Pace::decode(self.pace)?;
        if sync == SyncMode::Free && pace == Pace::Asap {
            return Err(WireError::Field {
                field: "pace",
                value: "asap".into(),
                allowed: "realtime with free coupling (the plant keeps its own 1 kHz clock)".into(),
            });
        }
        let id = ScenarioId::decode(self.scenario)?;
        let finite = |field: &'static str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(WireError::Field {
                    field,
                    value: format!("{v:?}"),
                    allowed: "finite numbers".into(),
                })
            }
        };
        finite("q0", &self.q0)?;
        finite("dq0", &self.dq0)?;
        if !(self.m3 > 0.0 && self.m3.is_finite()) {
            return Err(WireError::Field {
                field: "m3",
                value: self.m3.to_string(),
                allowed: "a positive finite mass in kg".into(),
            });
        }
        finite(
            "disturbance",
            &[self.disturbance_amplitude, self.disturbance_omega],
        )?;
        if !(1..=MAX_TICKS).contains(&self.ticks) {
            return Err(WireError::Field {
                field: "ticks",
                value: self.ticks.to_string(),
                allowed: format!("1..={MAX_TICKS}"),
            });
        }
        let disturbance = if self.disturbance_amplitude == 0.0 {
            Disturbance::None
        } else {
            Disturbance::Sine {
                amplitude: self.disturbance_amplitude,
                omega: self.disturbance_omega,
            }
        };
        Ok(RunSetup {
            run_id: self.run_id,
            sync,
            pace,
            scenario: Scenario {
                id,
                q0: self.q0,
                dq0: self.dq0,
                disturbance,
                plant: ArmParams::with_m3(self.m3),
                ticks: self.ticks,
            },
        })
    }
}

impl From<timing::Summary> for TimingSummary {
    fn from(s: timing::Summary) -> Self {
        TimingSummary {
            p50_ns: s.p50_ns,
            p99_ns: s.p99_ns,
            p999_ns: s.p999_ns,
            max_ns: s.max_ns,
            count: s.count,
        }
    }
}

impl From<TimingSummary> for timing::Summary {
    fn from(s: TimingSummary) -> Self {
        timing::Summary {
            p50_ns: s.p50_ns,
            p99_ns: s.p99_ns,
            p999_ns: s.p999_ns,
            max_ns: s.max_ns,
            count: s.count,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_and_options_round_trip_for_every_controller() {
        for id in ControllerId::ALL {
            let g = GainSet::resolve("paper", id).unwrap();
            let opts = ControlOptions {
                method: FractionalMethod::GrunwaldLetnikov { memory: 300 },
                feedforward: true,
            };
            let req = DaemonRequest::load(&g.gains, opts);
            let (back, o) = req.decode_load(1000).unwrap();
            assert_eq!(back.gains, g.gains, "{id}");
            assert_eq!(o, opts);
            assert_eq!(ControllerId::decode(id.to_wire()), Ok(id));
        }
    }

    #[test]
    fn bad_loads_name_the_field() {
        let g = GainSet::resolve("paper", ControllerId::FofpdI).unwrap();
        let mut req = DaemonRequest::load(&g.gains, ControlOptions::default());
        req.gains[1][4] = 1.5; // L2 mu
        let e = req.decode_load(10).unwrap_err().to_string();
        assert!(e.contains("[L2]") && e.contains("`mu`"), "{e}");
        let mut req = DaemonRequest::load(&g.gains, ControlOptions::default());
        req.controller = 9;
        assert!(req
            .decode_load(10)
            .unwrap_err()
            .to_string()
            .contains("controller code 9"));
        req.controller = 0;
        req.method = Method::GrunwaldLetnikov.to_wire();
        req.gl_memory = 11;
        let e = req.decode_load(10).unwrap_err().to_string();
        assert!(e.contains("gl_memory") && e.contains("1..=10"), "{e}");
        req.method = 0;
        req.feedforward = 2;
        assert!(req
            .decode_load(10)
            .unwrap_err()
            .to_string()
            .contains("feedforward"));
    }

    #[test]
    fn setup_round_trips_and_checks() {
        for id in ScenarioId::ALL {
            let s = id.scenario();
            let req = PlantRequest::setup(&s, 7, SyncMode::Lockstep, Pace::Asap);
            let back = req.decode_setup().unwrap();
            assert_eq!(back.scenario, s);
            assert_eq!(
                (back.run_id, back.sync, back.pace),
                (7, SyncMode::Lockstep, Pace::Asap)
            );
        }
        let s = ScenarioId::Tracking.scenario();
        let mut req = PlantRequest::setup(&s, 1, SyncMode::Free, Pace::Realtime);
        req.q0[1] = f64::NAN;
        assert!(req.decode_setup().unwrap_err().to_string().contains("q0"));
        let mut req = PlantRequest::setup(&s, 1, SyncMode::Free, Pace::Asap);
        assert!(req.decode_setup().unwrap_err().to_string().contains("pace"));
        req.pace = 0;
        req.ticks = 0;
        assert!(req
            .decode_setup()
            .unwrap_err()
            .to_string()
            .contains("ticks"));
    }
}
