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
    /// The scenario's arm, and the payload now on it (kg).
    base: arm::ArmParams,
    payload: f64,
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
            base: scenario.plant,
            payload: 0.0,
        }
    }

    /// A payload fault starting or ending changes the arm from this period on.
    fn update_payload(&mut self) {
        let p = self.faults.payload(self.t());
        if p != self.payload {
            self.payload = p;
            let mut arm = self.base;
            arm.m[2] += p;
            self.plant.set_params(arm);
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

    /// Whether a fault acts this period.
    pub fn fault_active(&self) -> bool {
        self.faults.any_active(self.t())
    }

    /// Whether the sensors change what is measured (any sensor model or fault on).
    pub fn measured(&self) -> bool {
        !self.desc.sensor.is_ideal() || self.faults.iter().next().is_some()
    }

    /// Whether this period's state goes unpublished (a `dropout` fault).
    pub fn dropout(&self) -> bool {
        self.faults.dropout(self.t())
    }

    /// Applies command `tau` for one period.
    pub fn step(&mut self, tau: &Vector3<f64>) {
        self.update_payload();
        let mut applied = self.actuator.step(tau);
        self.faults.actuate(self.t(), &mut applied);
        self.step_with(applied);
    }

    /// Integrates one period with `applied` at the joints, less the friction at the period's
    /// true velocity.
    fn step_with(&mut self, mut applied: Vector3<f64>) {
        if !self.desc.friction.is_none() {
            applied -= self.desc.friction.torque(&self.plant.state().dq);
        }
        self.plant.step(&applied);
    }
}

impl HardwarePlant {
    /// One period with the drives off (a zero-torque safe action): friction still acts.
    pub fn step_unpowered(&mut self) {
        self.update_payload();
        self.step_with(Vector3::zeros());
    }
}

/// Runs `scenario` (already on the file's arm) with `gains` against `desc`'s hardware; the
/// controller's feedback linearisation uses `nominal` (default Table I's arm).
pub fn simulate(
    gains: &Gains,
    scenario: &Scenario,
    desc: &PlantDesc,
    nominal: Option<arm::ArmParams>,
    options: ControlOptions,
    record: bool,
) -> RunOutcome {
    let mut hw = HardwarePlant::new(desc, scenario);
    let mut ctrl = Controller::<f64>::lanes(std::slice::from_ref(gains), TS, options);
    if let Some(m) = nominal {
        ctrl.set_model(m);
    }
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
                None,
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
        let a = simulate(&g.gains, &s, &desc, None, ControlOptions::default(), true);
        let b = simulate(&g.gains, &s, &desc, None, ControlOptions::default(), true);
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

#[cfg(test)]
mod mismatch_tests {
    use super::*;
    use arm::{ArmParams, ScenarioId};
    use control::{ControllerId, GainSet};

    fn run(desc: &PlantDesc, nominal: Option<ArmParams>) -> RunOutcome {
        let g = GainSet::resolve("tuned", ControllerId::FofpdI).unwrap();
        let s = desc.apply(&ScenarioId::Tracking.scenario());
        simulate(&g.gains, &s, desc, nominal, ControlOptions::default(), true)
    }

    #[test]
    fn table_one_as_the_nominal_file_changes_nothing_and_another_model_does() {
        let ideal = PlantDesc::ideal();
        let a = run(&ideal, None);
        let b = run(&ideal, Some(ArmParams::NOMINAL));
        assert_eq!(
            a.metrics.itse.map(f64::to_bits),
            b.metrics.itse.map(f64::to_bits)
        );
        let mut heavy = ArmParams::NOMINAL;
        heavy.m = [0.12, 0.12, 0.12];
        let c = run(&ideal, Some(heavy));
        assert_ne!(a.metrics.itse, c.metrics.itse);
    }

    #[test]
    fn a_payload_changes_the_arm_from_its_start_only() {
        let with = PlantDesc::parse(
            "[[fault]]\nkind = \"payload\"\nat_s = 2.0\nvalue = 0.05\n",
            "p",
        )
        .unwrap();
        let a = run(&PlantDesc::ideal(), None);
        let b = run(&with, None);
        // Identical up to and including the state at 2 s (the payload acts from that period on).
        for k in 0..=2000 {
            assert_eq!(a.trajectory[k].q, b.trajectory[k].q, "k {k}");
        }
        assert_ne!(a.trajectory[2001].q, b.trajectory[2001].q);
        assert!(b.metrics.itse > a.metrics.itse);
    }
}

#[cfg(test)]
mod ideal_property {
    use super::*;
    use arm::ScenarioId;
    use control::{ControllerId, GainSet};
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        /// Any controller, scenario and start: with every model off the stand-in's loop is the
        /// specification's, sample for sample, to the bit.
        #[test]
        fn every_model_off_is_the_ideal_plant(c in 0usize..8, s in 0usize..5, dq0 in prop::array::uniform3(-0.5f64..0.5)) {
            let id = ControllerId::ALL[c];
            let g = GainSet::resolve("tuned", id).unwrap();
            let mut scen = ScenarioId::ALL[s].scenario();
            scen.ticks = 300;
            scen.dq0 = dq0;
            let a = simulate(&g.gains, &scen, &PlantDesc::ideal(), None, ControlOptions::default(), true);
            let b = control::closed_loop::simulate(&g.gains, &scen, ControlOptions::default(), true);
            prop_assert_eq!(a.trajectory.len(), b.trajectory.len());
            for (x, y) in a.trajectory.iter().zip(&b.trajectory) {
                prop_assert_eq!(x.q.map(f64::to_bits), y.q.map(f64::to_bits));
                prop_assert_eq!(x.dq.map(f64::to_bits), y.dq.map(f64::to_bits));
                prop_assert_eq!(x.tau.map(f64::to_bits), y.tau.map(f64::to_bits));
            }
        }
    }
}
