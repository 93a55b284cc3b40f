//! The offline closed loop on a [`PlantDesc`]: what plant-sim and fofpidd do in lockstep, in
//! one process and in the same order, per control period `k`:
//! true state → [`Sensor`] → controller (on the measured state) → [`Actuator`] → minus the
//! [`Friction`] at the period's true velocity → the plant's ±200 N·m clamp, disturbance and
//! RK4 (SPEC §4). The metrics are taken on the measured state, as a real system records them.
//! With every model off this is `control::closed_loop::simulate` to the last bit.

use arm::{reference, Scenario, TS};
use control::closed_loop::{RunOutcome, Sample};
use control::metrics::{MetricsAccumulator, Verdict};
use control::{ControlOptions, Controller, Gains};
use nalgebra::Vector3;

use crate::{Actuator, Faults, PlantDesc, Sensor};

/// The plant side of one run: the arm, its sensors and drives.
pub struct HardwarePlant {
    pub plant: arm::Plant,
    pub sensor: Sensor,
    pub actuator: Actuator,
    pub desc: PlantDesc,
    /// The file's faults, and any injected during the run.
    pub faults: Faults,
}

impl HardwarePlant {
    /// `scenario` is used as given (apply [`PlantDesc::apply`] first to put it on the file's arm).
    pub fn new(desc: &PlantDesc, scenario: &Scenario) -> Self {
        HardwarePlant {
            plant: scenario.plant(),
            sensor: Sensor::new(desc.sensor, TS),
            actuator: Actuator::new(desc.actuator, TS),
            desc: *desc,
            faults: Faults::new(&desc.faults.iter().flatten().copied().collect::<Vec<_>>()),
        }
    }

    /// Run time of the current period, s.
    pub fn t(&self) -> f64 {
        self.plant.tick() as f64 * TS
    }

    /// The measurement of this period's state (call once per period, before the command).
    pub fn measure(&mut self) -> (Vector3<f64>, Vector3<f64>) {
        let s = self.plant.state();
        let (mut q, mut dq) = self.sensor.step(&s.q, &s.dq);
        let t = self.t();
        self.faults.measure(t, &mut q, &mut dq);
        (q, dq)
    }

    /// Whether this period's state goes unpublished (a `dropout` fault).
    pub fn dropout(&self) -> bool {
        self.faults.dropout(self.t())
    }

    /// Applies command `tau` for one period.
    pub fn step(&mut self, tau: &Vector3<f64>) {
        let mut applied = self.actuator.step(tau);
        self.faults.actuate(self.t(), &mut applied);
        if !self.desc.friction.is_none() {
            applied -= self.desc.friction.torque(&self.plant.state().dq);
        }
        self.plant.step(&applied);
    }
}

impl HardwarePlant {
    /// One period with the drives off (a zero-torque safe action): friction still acts.
    pub fn step_unpowered(&mut self) {
        let mut applied = Vector3::zeros();
        if !self.desc.friction.is_none() {
            applied -= self.desc.friction.torque(&self.plant.state().dq);
        }
        self.plant.step(&applied);
    }
}

/// Runs `scenario` (already on the file's arm) with `gains` against `desc`'s hardware.
pub fn simulate(
    gains: &Gains,
    scenario: &Scenario,
    desc: &PlantDesc,
    options: ControlOptions,
    record: bool,
) -> RunOutcome {
    let mut hw = HardwarePlant::new(desc, scenario);
    let mut ctrl = Controller::<f64>::lanes(std::slice::from_ref(gains), TS, options);
    let mut metrics = MetricsAccumulator::new(TS);
    let mut trajectory = Vec::with_capacity(if record {
        scenario.ticks as usize + 1
    } else {
        0
    });
    for k in 0..=scenario.ticks {
        let (q, dq) = hw.measure();
        let t = k as f64 * TS;
        let theta_r = reference::theta(t);
        let e = q - theta_r;
        let last = k == scenario.ticks;
        let tau = if last {
            Vector3::repeat(f64::NAN)
        } else {
            ctrl.step(&e, &q, &dq, &reference::ddtheta(t))
        };
        let verdict = metrics.push(&e, &q, &dq, (!last).then_some(&tau));
        if record {
            trajectory.push(Sample {
                k,
                t,
                theta_r,
                q,
                dq,
                e,
                tau,
            });
        }
        if verdict == Verdict::Diverged || last {
            break;
        }
        hw.step(&tau);
    }
    RunOutcome {
        metrics: metrics.finish(),
        trajectory,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm::ScenarioId;
    use control::{ControllerId, GainSet};

    fn bits(o: &RunOutcome) -> Vec<u64> {
        o.trajectory
            .iter()
            .flat_map(|s| {
                s.q.iter()
                    .chain(s.dq.iter())
                    .chain(s.tau.iter())
                    .map(|x| x.to_bits())
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// Every model off: the specification's loop, bit for bit, for every controller.
    #[test]
    fn the_ideal_plant_is_the_specifications_loop_to_the_bit() {
        for (i, id) in ControllerId::ALL.iter().enumerate() {
            let g = GainSet::resolve("tuned", *id).unwrap();
            let sid = ScenarioId::ALL[i % ScenarioId::ALL.len()];
            let mut s = sid.scenario();
            s.ticks = 2000;
            let a = simulate(
                &g.gains,
                &PlantDesc::ideal().apply(&s),
                &PlantDesc::ideal(),
                ControlOptions::default(),
                true,
            );
            let b = control::closed_loop::simulate(&g.gains, &s, ControlOptions::default(), true);
            assert_eq!(bits(&a), bits(&b), "{id} on {sid}");
            assert_eq!(
                a.metrics.itse.map(f64::to_bits),
                b.metrics.itse.map(f64::to_bits)
            );
        }
    }

    #[test]
    fn a_realistic_plant_is_seeded_and_degrades_tracking() {
        let desc = PlantDesc::parse(
            "seed = 3\n[sensor]\ncounts_per_rev = 4096\nposition_noise_rad = 1e-4\nvelocity = \"differencing\"\ndelay_samples = 1\n[actuator]\nlag_ms = 2\n[friction]\nviscous_nm_s = [0.05, 0.05, 0.02]\ncoulomb_nm = [0.1, 0.1, 0.05]\n",
            "t",
        )
        .unwrap();
        let g = GainSet::resolve("tuned", ControllerId::FofpdFopid).unwrap();
        let s = desc.apply(&ScenarioId::Tracking.scenario());
        let a = simulate(&g.gains, &s, &desc, ControlOptions::default(), true);
        let b = simulate(&g.gains, &s, &desc, ControlOptions::default(), true);
        assert_eq!(bits(&a), bits(&b), "same seed, same bits");
        let ideal = control::closed_loop::simulate(
            &g.gains,
            &ScenarioId::Tracking.scenario(),
            ControlOptions::default(),
            false,
        );
        let (ra, ri) = (
            a.metrics.itse.unwrap_or(f64::INFINITY),
            ideal.metrics.itse.unwrap(),
        );
        assert!(ra > ri, "realistic {ra:e} vs ideal {ri:e}");
        // The controller saw quantised positions.
        let step = std::f64::consts::TAU / 4096.0;
        let q = a.trajectory[500].q[0] / step;
        assert!((q - q.round()).abs() < 1e-6, "{q}");
    }
}
