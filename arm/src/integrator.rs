//! RK4 with a fixed step `h = Ts/10`, the commanded torque held over the control period
//! (zero-order hold), actuator clamp then disturbance (SPEC §1).

use nalgebra::Vector3;

use crate::dynamics::{ArmParams, Dynamics};
use crate::scenario::Disturbance;
use crate::{SUBSTEPS, TORQUE_LIMIT, TS};

/// Joint angles and rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState {
    pub q: Vector3<f64>,
    pub dq: Vector3<f64>,
}

impl PlantState {
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.dq.iter()).all(|x| x.is_finite())
    }
}

/// The simulated arm. `new` / `reset` / `step`, no allocation.
#[derive(Clone, Debug)]
pub struct Plant {
    dynamics: Dynamics,
    disturbance: Disturbance,
    torque_limit: f64,
    state: PlantState,
    /// Index of the control period the next `step` integrates.
    k: u64,
}

impl Plant {
    pub fn new(params: ArmParams, disturbance: Disturbance) -> Self {
        Plant {
            dynamics: Dynamics::new(params),
            disturbance,
            torque_limit: TORQUE_LIMIT,
            state: PlantState {
                q: Vector3::zeros(),
                dq: Vector3::zeros(),
            },
            k: 0,
        }
    }

    /// Puts the arm at `q0` with rates `dq0`, at tick 0.
    pub fn reset(&mut self, q0: Vector3<f64>, dq0: Vector3<f64>) {
        self.state = PlantState { q: q0, dq: dq0 };
        self.k = 0;
    }

    pub fn state(&self) -> PlantState {
        self.state
    }

    /// Tick index of the current state.
    pub fn tick(&self) -> u64 {
        self.k
    }

    pub fn params(&self) -> &ArmParams {
        &self.dynamics.params
    }

    /// Applied torque for a command at time `t`: clamp to the actuator limit, then add `d(t)`.
    #[inline]
    fn applied(&self, clamped: &Vector3<f64>, t: f64) -> Vector3<f64> {
        clamped.add_scalar(self.disturbance.at(t))
    }

    /// Integrates one control period `[t_k, t_{k+1}]` with `tau_cmd` held, and returns the
    /// state at `t_{k+1}`.
    pub fn step(&mut self, tau_cmd: &Vector3<f64>) -> PlantState {
        let lim = self.torque_limit;
        let clamped = tau_cmd.map(|x| x.clamp(-lim, lim));
        let h = TS / SUBSTEPS as f64;
        let t_k = self.k as f64 * TS;
        let (mut q, mut dq) = (self.state.q, self.state.dq);
        let f = |q: &Vector3<f64>, dq: &Vector3<f64>, t: f64| {
            self.dynamics
                .acceleration(q, dq, &self.applied(&clamped, t))
        };
        for j in 0..SUBSTEPS {
            let t = t_k + j as f64 * h;
            let k1v = f(&q, &dq, t);
            let k1x = dq;
            let k2x = dq + k1v * (h / 2.0);
            let k2v = f(&(q + k1x * (h / 2.0)), &k2x, t + h / 2.0);
            let k3x = dq + k2v * (h / 2.0);
            let k3v = f(&(q + k2x * (h / 2.0)), &k3x, t + h / 2.0);
            let k4x = dq + k3v * h;
            let k4v = f(&(q + k3x * h), &k4x, t + h);
            q += (k1x + k2x * 2.0 + k3x * 2.0 + k4x) * (h / 6.0);
            dq += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
        }
        self.state = PlantState { q, dq };
        self.k += 1;
        self.state
    }
}

impl Plant {
    /// One control period with the holding brakes engaged: every joint held where it is
    /// (rates zero), time moving on.
    pub fn hold(&mut self) -> PlantState {
        self.state.dq = Vector3::zeros();
        self.k += 1;
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With gravity and torque off the arm is conservative: RK4 at h = 0.1 ms keeps the
    /// kinetic energy of a fast tumbling motion constant to high accuracy.
    #[test]
    fn energy_conserved_without_gravity_and_torque() {
        let params = ArmParams {
            g: 0.0,
            ..ArmParams::NOMINAL
        };
        let mut plant = Plant::new(params, Disturbance::None);
        plant.reset(Vector3::new(0.1, -0.6, -0.9), Vector3::new(1.5, -2.0, 3.0));
        let dy = Dynamics::new(params);
        let e0 = dy.energy(&plant.state().q, &plant.state().dq);
        let mut worst = 0.0f64;
        for _ in 0..5000 {
            let s = plant.step(&Vector3::zeros());
            worst = worst.max(((dy.energy(&s.q, &s.dq) - e0) / e0).abs());
        }
        assert!(worst < 1e-9, "relative energy drift {worst}");
        // And the motion was not trivial.
        assert!((plant.state().q - Vector3::new(0.1, -0.6, -0.9)).norm() > 1.0);
    }

    /// With gravity on and no torque, total energy (kinetic + potential) is conserved too.
    #[test]
    fn energy_conserved_with_gravity_free_fall() {
        let params = ArmParams::NOMINAL;
        let mut plant = Plant::new(params, Disturbance::None);
        plant.reset(Vector3::new(0.1, -0.6, -0.9), Vector3::zeros());
        let dy = Dynamics::new(params);
        let e0 = dy.energy(&plant.state().q, &plant.state().dq);
        let scale = params.g * 0.3 * 1.4;
        for _ in 0..3000 {
            let s = plant.step(&Vector3::zeros());
            let e = dy.energy(&s.q, &s.dq);
            assert!(((e - e0) / scale).abs() < 1e-8, "energy {e} vs {e0}");
        }
    }

    #[test]
    fn brakes_hold_the_joints() {
        let mut p = Plant::new(ArmParams::NOMINAL, Disturbance::None);
        p.reset(Vector3::new(0.1, -0.6, -0.9), Vector3::new(1.0, 0.0, 0.0));
        let held = p.hold();
        assert_eq!(held.q, Vector3::new(0.1, -0.6, -0.9));
        assert_eq!(held.dq, Vector3::zeros());
        assert_eq!(p.tick(), 1);
        // Released, gravity acts again.
        assert_ne!(p.step(&Vector3::zeros()).q, held.q);
    }

    #[test]
    fn torque_is_clamped_before_disturbance() {
        let params = ArmParams {
            g: 0.0,
            ..ArmParams::NOMINAL
        };
        let q0 = Vector3::new(0.0, 0.5, 0.5);
        let mut a = Plant::new(params, Disturbance::None);
        let mut b = Plant::new(params, Disturbance::None);
        a.reset(q0, Vector3::zeros());
        b.reset(q0, Vector3::zeros());
        let sa = a.step(&Vector3::new(1e4, -1e4, 300.0));
        let sb = b.step(&Vector3::new(200.0, -200.0, 200.0));
        assert_eq!(sa, sb);
    }
}
