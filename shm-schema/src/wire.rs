//! The one place where the domain's types become payload fields and back: scenario codes,
//! scenarios, a load's options and timing summaries. Decoding checks every field, so a peer's
//! bad command is refused with the field named. The controller and its gains travel in the
//! controller's own fixed-size form (`control`'s `ControllerId::code` and `Gains::table`,
//! checked by `GainSet::from_table`), so this crate, and plant-sim with it, links no
//! controller code.

use arm::{ArmParams, Disturbance, Scenario, ScenarioId};

use crate::*;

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

/// A `load`'s options: how the fractional operators are realised, and feed-forward.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadOptions {
    pub method: Method,
    /// Grünwald–Letnikov memory, samples (with `Method::GrunwaldLetnikov`).
    pub gl_memory: u32,
    pub feedforward: bool,
}

impl DaemonRequest {
    /// `load` of the controller of code `controller` with its gain `table` (control's
    /// `ControllerId::code` and `Gains::table`), derivative filter cut-offs `filters` (rad/s,
    /// 0 for none), friction compensation `friction` (`Gains::friction`'s wire form) and
    /// `options`.
    pub fn load(
        controller: u32,
        table: [[f64; MAX_PARAMS]; 3],
        filters: [f64; 3],
        friction: [[f64; 2]; 3],
        options: LoadOptions,
    ) -> Self {
        DaemonRequest {
            kind: DaemonCommand::Load.to_wire(),
            controller,
            method: options.method.to_wire(),
            gl_memory: options.gl_memory,
            feedforward: options.feedforward as u32,
            gains: table,
            filters,
            friction,
            ..Default::default()
        }
    }

    /// The options of a `load`, every field checked; a Grünwald–Letnikov memory must lie in
    /// `1..=max_gl_memory` (each sample of memory is kept and summed every cycle). The
    /// controller and gains are the controller's to check (`GainSet::from_table`).
    pub fn decode_load_options(&self, max_gl_memory: u32) -> Result<LoadOptions, WireError> {
        let method = Method::decode(self.method)?;
        if method == Method::GrunwaldLetnikov && !(1..=max_gl_memory).contains(&self.gl_memory) {
            return Err(WireError::Field {
                field: "gl_memory",
                value: self.gl_memory.to_string(),
                allowed: format!("1..={max_gl_memory} samples"),
            });
        }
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
        Ok(LoadOptions {
            method,
            gl_memory: self.gl_memory,
            feedforward,
        })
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
    fn load_options_round_trip_and_bad_ones_name_the_field() {
        let opts = LoadOptions {
            method: Method::GrunwaldLetnikov,
            gl_memory: 300,
            feedforward: true,
        };
        let req = DaemonRequest::load(3, [[1.5; MAX_PARAMS]; 3], [0.0; 3], [[0.0; 2]; 3], opts);
        assert_eq!(req.decode_load_options(1000), Ok(opts));
        assert_eq!((req.controller, req.gains[2][7]), (3, 1.5));
        let e = req.decode_load_options(10).unwrap_err().to_string();
        assert!(e.contains("gl_memory") && e.contains("1..=10"), "{e}");
        let mut bad = req;
        bad.method = 7;
        assert!(bad
            .decode_load_options(1000)
            .unwrap_err()
            .to_string()
            .contains("method code 7"));
        let mut bad = req;
        bad.feedforward = 2;
        assert!(bad
            .decode_load_options(1000)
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
