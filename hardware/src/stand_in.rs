//! The hardware stand-in's plant side: per control period `k`, in this order,
//! true state → [`Sensor`] → (the controller, elsewhere) → [`Actuator`] → drive faults → minus
//! the [`Friction`] at the period's true velocity → the arm's ±200 N·m clamp, disturbance and
//! RK4 (SPEC §4). plant-sim runs one of these per run; the offline engine runs the same one
//! (or one per SIMD lane) between the controller's steps, so an offline run and a lockstep run
//! over IPC are the same to the last bit. With every model off it is the ideal plant.

use arm::lanes::{LaneState, Real};
use arm::{ArmParams, Plant, PlantState, Scenario, TS};
use nalgebra::Vector3;

use crate::{Actuator, Faults, PlantDesc, Sensor};

/// The plant side of one run, or of one run per lane (`R`): the arm, its sensors and drives.
/// The lanes share one plant description (its models, faults and noise seed); each has its
/// own scenario (arm parameters, disturbance, start).
#[derive(Clone, Debug)]
pub struct HardwarePlant<R: Real = f64> {
    pub plant: Plant<R>,
    pub sensor: Sensor<R>,
    pub actuator: Actuator<R>,
    pub desc: PlantDesc,
    /// The file's faults, and any injected during the run.
    pub faults: Faults<R>,
    /// Each lane's scenario arm, and the payload now on it (kg).
    base: Vec<ArmParams>,
    payload: f64,
}

/// Every lane's arm, sensors, drives and held faults, and its scenario's arm; the description
/// and the payload now on (the faults' schedule) are shared.
impl<R: Real> LaneState for HardwarePlant<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        debug_assert_eq!(self.payload, src.payload, "lanes at one tick");
        self.plant.copy_lane(i, &src.plant, j);
        self.sensor.copy_lane(i, &src.sensor, j);
        self.actuator.copy_lane(i, &src.actuator, j);
        self.faults.copy_lane(i, &src.faults, j);
        self.base[i] = src.base[j];
    }
}

impl HardwarePlant<f64> {
    /// `scenario` is used as given (apply [`PlantDesc::apply`] first to put it on the file's arm).
    pub fn new(desc: &PlantDesc, scenario: &Scenario) -> Self {
        Self::lanes(desc, std::slice::from_ref(scenario))
    }
}

impl<R: Real> HardwarePlant<R> {
    /// Lane `i` runs `scenarios[i]`, used as given (apply [`PlantDesc::apply`] first).
    pub fn lanes(desc: &PlantDesc, scenarios: &[Scenario]) -> Self {
        HardwarePlant {
            plant: Plant::of_scenarios(scenarios),
            sensor: Sensor::new(desc.sensor, TS),
            actuator: Actuator::new(desc.actuator, TS),
            desc: *desc,
            faults: Faults::new(&desc.faults.iter().flatten().copied().collect::<Vec<_>>()),
            base: scenarios.iter().map(|s| s.plant).collect(),
            payload: 0.0,
        }
    }

    /// A payload fault starting or ending changes the arm from this period on.
    #[inline]
    fn update_payload(&mut self) {
        let p = self.faults.payload(self.t());
        if p != self.payload {
            self.payload = p;
            let base = &self.base;
            self.plant.set_lane_params(|i| {
                let mut arm = base[i];
                arm.m[2] += p;
                arm
            });
        }
    }

    /// Run time of the current period, s.
    #[inline]
    pub fn t(&self) -> f64 {
        self.plant.tick() as f64 * TS
    }

    /// The true state of the arm (what the sensors measure).
    #[inline]
    pub fn state(&self) -> PlantState<R> {
        self.plant.state()
    }

    /// The measurement of this period's state (call once per period, before the command).
    #[inline]
    pub fn measure(&mut self) -> (Vector3<R>, Vector3<R>) {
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
    pub fn step(&mut self, tau: &Vector3<R>) {
        self.step_by(tau, |p, applied| {
            p.step(applied);
        })
    }

    /// [`HardwarePlant::step`] with the arm's integration passed in (the offline engine's
    /// SIMD lanes give their per-ISA compiled [`Plant::step`]).
    #[inline]
    pub fn step_by(
        &mut self,
        tau: &Vector3<R>,
        integrate: impl FnOnce(&mut Plant<R>, &Vector3<R>),
    ) {
        self.update_payload();
        let mut applied = self.actuator.step(tau);
        self.faults.actuate(self.t(), &mut applied);
        self.integrate(applied, integrate);
    }

    /// One period with the drives off (a zero-torque safe action): friction still acts.
    pub fn step_unpowered(&mut self) {
        self.update_payload();
        self.integrate(Vector3::zeros(), |p, applied| {
            p.step(applied);
        });
    }

    /// Integrates one period with `applied` at the joints, less the friction at the period's
    /// true velocity.
    #[inline]
    fn integrate(
        &mut self,
        mut applied: Vector3<R>,
        integrate: impl FnOnce(&mut Plant<R>, &Vector3<R>),
    ) {
        if !self.desc.friction.is_none() {
            applied -= self.desc.friction.torque(&self.plant.state().dq);
        }
        integrate(&mut self.plant, &applied);
    }
}
