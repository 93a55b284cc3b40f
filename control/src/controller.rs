//! The full controller for the arm: three joint controllers, one per link, and feedback
//! linearisation. `new` / `reset` / `step(e, q, dq, θ̇r, θ̈r) -> τ`; `step` does not allocate.

use arm::lanes::{LaneState, Real};
use arm::ArmParams;
use nalgebra::Vector3;

use crate::fuzzy::FuzzyPd;
use crate::gains::Gains;
use crate::linearisation::FeedbackLinearisation;
use crate::operators::FractionalMethod;
use crate::structures::{ControllerId, JointController};

/// Options beyond SPEC's defaults; the defaults reproduce SPEC exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct ControlOptions {
    pub method: FractionalMethod,
    /// Add the reference acceleration `ddθr` to `v` (SPEC §8's option; off by default).
    pub feedforward: bool,
}

/// One controller per lane (one for `f64`), all of the same structure.
#[derive(Clone, Debug)]
pub struct Controller<R: Real = f64> {
    id: ControllerId,
    /// The one fuzzy map of the process ([`FuzzyPd::shared`]): its tables are the same for
    /// every controller, so the batches of a group read one copy, which stays in cache.
    fuzzy: &'static FuzzyPd,
    joints: [JointController<R>; 3],
    fl: FeedbackLinearisation<R>,
    options: ControlOptions,
}

/// The joints' laws and the linearisation per lane; the structure, the fuzzy map and the
/// options are shared (one structure per batch).
impl<R: Real> LaneState for Controller<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        debug_assert_eq!(self.id, src.id, "lanes of one structure");
        self.joints.copy_lane(i, &src.joints, j);
        self.fl.copy_lane(i, &src.fl, j);
    }
}

impl Controller<f64> {
    pub fn new(gains: &Gains, ts: f64, options: ControlOptions) -> Self {
        Controller::lanes(std::slice::from_ref(gains), ts, options)
    }

    /// Shifts each joint's output by `delta` from now on ([`JointController::shift`]);
    /// per joint, whether it could.
    pub fn shift(&mut self, delta: &Vector3<f64>) -> [bool; 3] {
        let [a, b, c] = &mut self.joints;
        [a.shift(delta[0]), b.shift(delta[1]), c.shift(delta[2])]
    }
}

impl<R: Real> Controller<R> {
    /// Lane `i` is the controller with `gains[i]` (all of one structure).
    pub fn lanes(gains: &[Gains], ts: f64, options: ControlOptions) -> Self {
        let joint = |j: usize| JointController::lanes(gains, j, ts, options.method);
        Controller {
            id: gains[0].controller(),
            fuzzy: FuzzyPd::shared(),
            joints: [joint(0), joint(1), joint(2)],
            fl: FeedbackLinearisation::default().with_friction(gains),
            options,
        }
    }

    pub fn id(&self) -> ControllerId {
        self.id
    }

    /// The arm model of the feedback linearisation (default Table I's, SPEC §8): a model that
    /// deliberately differs from the plant's studies model mismatch.
    pub fn set_model(&mut self, model: ArmParams) {
        self.fl.set_model(model);
    }

    pub fn options(&self) -> ControlOptions {
        self.options
    }

    /// Back to rest: every operator's past inputs and outputs are 0 again.
    pub fn reset(&mut self) {
        self.joints.iter_mut().for_each(JointController::reset);
    }

    /// Torque command for this tick. `dr` is the reference velocity, used only by a friction
    /// compensation in the gains; `ddr` the reference acceleration, used only when
    /// feed-forward is on. This is the daemon's cycle and the offline engine's scalar path.
    pub fn step(
        &mut self,
        e: &Vector3<R>,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        ddr: &Vector3<R>,
    ) -> Vector3<R> {
        self.step_with(
            e,
            q,
            dq,
            dr,
            ddr,
            |j, f, e| j.step(f, e),
            |fl, q, dq, dr, v| fl.torque(q, dq, dr, v),
        )
    }

    /// The joint laws' output `v` for this tick (with `ddr` added when feed-forward is on):
    /// [`Controller::step`] is `torque(q, dq, dr, output(e, ddr))`, to the bit. A switch
    /// ([`crate::switching`]) needs the two apart.
    pub fn output(&mut self, e: &Vector3<R>, ddr: &Vector3<R>) -> Vector3<R> {
        let f = self.fuzzy;
        let [a, b, c] = &mut self.joints;
        let mut v = Vector3::new(a.step(f, e[0]), b.step(f, e[1]), c.step(f, e[2]));
        if self.options.feedforward {
            v += ddr;
        }
        v
    }

    /// The feedback linearisation's torque for output `v` (with this controller's friction
    /// compensation on reference velocity `dr`).
    pub fn torque(
        &self,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        v: &Vector3<R>,
    ) -> Vector3<R> {
        self.fl.torque(q, dq, dr, v)
    }

    /// Every joint's operators settled as if the error had been `e` forever
    /// ([`JointController::settle`]).
    pub fn settle(&mut self, e: &Vector3<R>) {
        let f = self.fuzzy;
        for (j, x) in self.joints.iter_mut().zip(e.iter()) {
            j.settle(f, *x);
        }
    }

    /// [`Controller::step`] with its two stages passed in: `joint` (one joint's law, called for
    /// joints 1, 2, 3 in order) and `torque` (the feedback linearisation), so the offline
    /// engine's SIMD lanes run the same sequence with stages compiled for their vector unit.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn step_with(
        &mut self,
        e: &Vector3<R>,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        ddr: &Vector3<R>,
        mut joint: impl FnMut(&mut JointController<R>, &FuzzyPd, R) -> R,
        torque: impl FnOnce(
            &FeedbackLinearisation<R>,
            &Vector3<R>,
            &Vector3<R>,
            &Vector3<R>,
            &Vector3<R>,
        ) -> Vector3<R>,
    ) -> Vector3<R> {
        let f = self.fuzzy;
        let [a, b, c] = &mut self.joints;
        let mut v = Vector3::new(joint(a, f, e[0]), joint(b, f, e[1]), joint(c, f, e[2]));
        if self.options.feedforward {
            v += ddr;
        }
        torque(&self.fl, q, dq, dr, &v)
    }
}
