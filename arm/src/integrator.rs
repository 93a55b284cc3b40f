//! RK4 with a fixed step `h = Ts/10`, the commanded torque held over the control period
//! (zero-order hold), actuator clamp then disturbance (SPEC §1). Written over [`Real`]: one arm
//! (`f64`) or four arms in SIMD lanes, with the same operations.

use nalgebra::Vector3;

use crate::dynamics::{ArmParams, Dynamics, Geometry};
use crate::lanes::{copy_mask_lane, LaneState, Mask, Real};
use crate::math;
use crate::scenario::{Disturbance, Scenario};
use crate::{SUBSTEPS, TORQUE_LIMIT, TS};

/// Joint angles and rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState<R: Real = f64> {
    pub q: Vector3<R>,
    pub dq: Vector3<R>,
}

impl PlantState<f64> {
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.dq.iter()).all(|x| x.is_finite())
    }
}

/// The disturbance of each lane: `amplitude · sin(omega t)` where `on`, else 0.
#[derive(Clone, Copy, Debug)]
struct DisturbanceLanes<R: Real> {
    on: R::Mask,
    amplitude: R,
    omega: R,
}

impl<R: Real> DisturbanceLanes<R> {
    fn of(d: impl Fn(usize) -> Disturbance) -> Self {
        let part = |i: usize| match d(i) {
            Disturbance::None => (0.0, 0.0, 0.0),
            Disturbance::Sine { amplitude, omega } => (1.0, amplitude, omega),
        };
        let on = R::from_lanes(|i| part(i).0);
        DisturbanceLanes {
            on: on.gt(R::splat(0.0)),
            amplitude: R::from_lanes(|i| part(i).1),
            omega: R::from_lanes(|i| part(i).2),
        }
    }

    #[inline(always)]
    fn at(&self, t: f64) -> R {
        let v = self.amplitude * math::sin(self.omega * R::splat(t));
        R::select(self.on, v, R::splat(0.0))
    }
}

/// The simulated arm (one per lane). `new` / `reset` / `step`, no allocation.
#[derive(Clone, Debug)]
pub struct Plant<R: Real = f64> {
    dynamics: Dynamics<R>,
    disturbance: DisturbanceLanes<R>,
    torque_limit: f64,
    state: PlantState<R>,
    /// The model's angle-only part at `state.q` ([`Dynamics::geometry`]), where a step left
    /// it: the last stage of a period computes it for the next period's first (the same
    /// operations on the same values), which then need not compute it again. `None` after
    /// anything that changes the angles or the model.
    geometry: Option<Geometry<R>>,
    /// Index of the control period the next `step` integrates.
    k: u64,
}

crate::lane_fields!(PlantState { q, dq });

impl<R: Real> LaneState for DisturbanceLanes<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        copy_mask_lane::<R>(&mut self.on, i, src.on, j);
        self.amplitude.copy_lane(i, &src.amplitude, j);
        self.omega.copy_lane(i, &src.omega, j);
    }
}

/// The tick and the torque limit are shared.
impl<R: Real> LaneState for Plant<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        debug_assert_eq!(self.k, src.k, "lanes at one tick");
        self.dynamics.copy_lane(i, &src.dynamics, j);
        self.disturbance.copy_lane(i, &src.disturbance, j);
        self.state.copy_lane(i, &src.state, j);
        self.geometry = None;
    }
}

impl Plant<f64> {
    pub fn new(params: ArmParams, disturbance: Disturbance) -> Self {
        Plant::lanes(|_| (params, disturbance))
    }

    /// New parameters from the next step on (a payload picked up or dropped), the state and
    /// time kept.
    pub fn set_params(&mut self, params: ArmParams) {
        self.dynamics = Dynamics::lanes(|_| params);
        self.geometry = None;
    }
}

impl<R: Real> Plant<R> {
    /// One arm per lane, lane `i` with the parameters and disturbance `arm(i)`.
    pub fn lanes(arm: impl Fn(usize) -> (ArmParams, Disturbance)) -> Self {
        Plant {
            dynamics: Dynamics::lanes(|i| arm(i).0),
            disturbance: DisturbanceLanes::of(|i| arm(i).1),
            torque_limit: TORQUE_LIMIT,
            state: PlantState {
                q: Vector3::zeros(),
                dq: Vector3::zeros(),
            },
            geometry: None,
            k: 0,
        }
    }

    /// Lane `i` set up for `scenarios[i]` (its arm, disturbance and start), at tick 0.
    pub fn of_scenarios(scenarios: &[Scenario]) -> Self {
        assert_eq!(scenarios.len(), R::LANES, "one scenario per lane");
        let mut p = Plant::lanes(|i| (scenarios[i].plant, scenarios[i].disturbance));
        let lanes3 = |f: &dyn Fn(&Scenario) -> [f64; 3]| {
            Vector3::from_fn(|r, _| R::from_lanes(|i| f(&scenarios[i])[r]))
        };
        p.reset(lanes3(&|s| s.q0), lanes3(&|s| s.dq0));
        p
    }

    /// Puts the arm at `q0` with rates `dq0`, at tick 0.
    pub fn reset(&mut self, q0: Vector3<R>, dq0: Vector3<R>) {
        self.state = PlantState { q: q0, dq: dq0 };
        self.geometry = None;
        self.k = 0;
    }

    #[inline]
    pub fn state(&self) -> PlantState<R> {
        self.state
    }

    /// Tick index of the current state.
    #[inline]
    pub fn tick(&self) -> u64 {
        self.k
    }

    /// New parameters from the next step on, lane `i`'s from `params(i)` (a payload picked up
    /// or dropped), the state and time kept.
    pub fn set_lane_params(&mut self, params: impl Fn(usize) -> ArmParams) {
        self.dynamics = Dynamics::lanes(params);
        self.geometry = None;
    }

    /// The parameters (of lane 0).
    pub fn params(&self) -> &ArmParams {
        &self.dynamics.params
    }

    /// Integrates one control period `[t_k, t_{k+1}]` with `tau_cmd` held, and returns the
    /// state at `t_{k+1}`.
    pub fn step(&mut self, tau_cmd: &Vector3<R>) -> PlantState<R> {
        self.step_inline(tau_cmd)
    }

    /// The body of [`Plant::step`], always inlined: a per-ISA stage (the offline engine's
    /// `#[target_feature]` kernels) compiles it with its own instructions. Everywhere else,
    /// call `step`.
    #[inline(always)]
    pub fn step_inline(&mut self, tau_cmd: &Vector3<R>) -> PlantState<R> {
        let lim = self.torque_limit;
        let clamped = tau_cmd.map(|x| x.clamp(-lim, lim));
        let h = TS / SUBSTEPS as f64;
        let t_k = self.k as f64 * TS;
        let (mut q, mut dq) = (self.state.q, self.state.dq);
        let (half, full, sixth, two) = (
            R::splat(h / 2.0),
            R::splat(h),
            R::splat(h / 6.0),
            R::splat(2.0),
        );
        // d(t) at the 21 stage times t_k + i·h/2 of the period (computed once each; none at
        // all when no lane has a disturbance, whose d is 0 anyway).
        let mut d = [R::zero(); 2 * SUBSTEPS + 1];
        if self.disturbance.on.any() {
            for (i, di) in d.iter_mut().enumerate() {
                *di = self.disturbance.at(t_k + i as f64 * (h / 2.0));
            }
        }
        let dynamics = &self.dynamics;
        // The four stages of classic RK4, with the model evaluated at one call site (one copy
        // of it in the code): stage s starts from the previous stage's slopes,
        // `x_s = q + kx_{s−1}·c_s`, `v_s = dq + kv_{s−1}·c_s` (c = h/2, h/2, h), and sees the
        // applied torque, the command clamped to the actuator limit plus d at its time.
        //
        // The model's angle-only part (`Dynamics::geometry`: the sines, D(q), the coefficients
        // of P + R + G) at the next stage's angles needs only this stage's rates, so it is
        // computed with this stage's solve rather than at the top of the next, the two
        // interleaved (`Dynamics::stage`): the out-of-order core then runs the next stage's
        // long `sin_cos` chains while this stage's factorisation waits on its divisions. The
        // same operations on the same values.
        let mut g = match self.geometry.take() {
            Some(g) => g,
            None => dynamics.geometry(&q),
        };
        for j in 0..SUBSTEPS {
            let mut kx = [Vector3::<R>::zeros(); 4];
            let mut kv = [Vector3::<R>::zeros(); 4];
            let mut q_next = q;
            for s in 0..4 {
                let v = if s == 0 {
                    dq
                } else {
                    let c = if s == 3 { full } else { half };
                    dq + kv[s - 1] * c
                };
                kx[s] = v;
                // The next stage's angles: this step's `x_{s+1}`, or the next step's `q`.
                let x_next = if s < 3 {
                    q + v * if s == 2 { full } else { half }
                } else {
                    q_next = q + (kx[0] + kx[1] * two + kx[2] * two + kx[3]) * sixth;
                    q_next
                };
                // The stage's time: t_k + (2j + ⌈s/2⌉)·h/2.
                let tau = clamped.add_scalar(d[2 * j + s.div_ceil(2)]);
                // (After the period's last stage, `g` is the next period's first.)
                (kv[s], g) = dynamics.stage(&g, &v, &tau, &x_next);
            }
            q = q_next;
            dq += (kv[0] + kv[1] * two + kv[2] * two + kv[3]) * sixth;
        }
        self.state = PlantState { q, dq };
        self.geometry = Some(g);
        self.k += 1;
        self.state
    }

    /// One control period with the holding brakes engaged: every joint held where it is
    /// (rates zero), time moving on.
    pub fn hold(&mut self) -> PlantState<R> {
        self.state.dq = Vector3::zeros();
        self.k += 1;
        self.state
    }
}
