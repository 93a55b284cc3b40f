//! Feedback linearisation with the nominal model (SPEC §8):
//! `τ_cmd = clamp(D̂(q) v + P̂ + R̂ + Ĝ(q), −200, 200)`, where `v` are the controllers' outputs
//! taken as joint accelerations. The model is Table I's, never the plant's varied one.
//!
//! With a friction compensation in the gains ([`crate::gains::FRICTION_VISCOUS`]), its nominal
//! friction on the reference velocity is added inside the clamp:
//! `τ_cmd = clamp(D̂ v + P̂ + R̂ + Ĝ + b̂·θ̇r + f̂c·sign(θ̇r), −200, 200)` (sign(0) = 0, as the
//! stand-in's friction). On the reference, not the measured velocity: a differenced 4096-count
//! encoder's velocity moves in steps of 1.5 rad/s at 1 kHz, and its sign flips with the noise.

use arm::lanes::{LaneState, Real};
use arm::{ArmParams, Dynamics, TORQUE_LIMIT};
use nalgebra::Vector3;

use crate::gains::Gains;

#[derive(Clone, Copy, Debug)]
pub struct FeedbackLinearisation<R: Real = f64> {
    model: Dynamics<R>,
    limit: f64,
    friction: Option<FrictionCompensation<R>>,
}

/// The friction compensation of every joint that has one: per lane `b̂` and `f̂c` (0 for an
/// absent term: every lane of a batch compensates the same joints, its values its own).
#[derive(Clone, Copy, Debug)]
struct FrictionCompensation<R: Real> {
    joints: [bool; 3],
    viscous: [R; 3],
    coulomb: [R; 3],
}

arm::lane_fields!(
    /// The model's coefficients and the compensation per lane; the limit and which joints
    /// are compensated are shared.
    FeedbackLinearisation { model, friction }
);

impl<R: Real> LaneState for FrictionCompensation<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        debug_assert_eq!(self.joints, src.joints, "lanes of one shape");
        self.viscous.copy_lane(i, &src.viscous, j);
        self.coulomb.copy_lane(i, &src.coulomb, j);
    }
}

impl<R: Real> FrictionCompensation<R> {
    /// Lane `i` is `gains[i]`'s compensation; `None` when no joint has one.
    fn of(gains: &[Gains]) -> Option<Self> {
        let joints = gains[0].shape().friction;
        assert!(
            gains.iter().all(|g| g.shape().friction == joints),
            "the lanes of a batch all compensate the friction of the same joints"
        );
        joints.iter().any(|b| *b).then(|| FrictionCompensation {
            joints,
            viscous: [0, 1, 2]
                .map(|j| R::from_lanes(|i| gains[i].friction_terms(j).viscous.unwrap_or(0.0))),
            coulomb: [0, 1, 2]
                .map(|j| R::from_lanes(|i| gains[i].friction_terms(j).coulomb.unwrap_or(0.0))),
        })
    }

    /// `tau` plus `b̂·θ̇r + f̂c·sign(θ̇r)` on each compensated joint, in that order.
    #[inline(always)]
    fn add(&self, tau: &mut Vector3<R>, dr: &Vector3<R>) {
        for j in 0..3 {
            if self.joints[j] {
                let v = dr[j];
                tau[j] += self.viscous[j] * v + self.coulomb[j] * v.sign();
            }
        }
    }
}

impl<R: Real> Default for FeedbackLinearisation<R> {
    fn default() -> Self {
        Self::new(ArmParams::NOMINAL)
    }
}

impl<R: Real> FeedbackLinearisation<R> {
    /// The same nominal model in every lane.
    pub fn new(model: ArmParams) -> Self {
        FeedbackLinearisation {
            model: Dynamics::lanes(|_| model),
            limit: TORQUE_LIMIT,
            friction: None,
        }
    }

    /// The nominal model replaced (in every lane), the friction compensation kept.
    pub fn set_model(&mut self, model: ArmParams) {
        self.model = Dynamics::lanes(|_| model);
    }

    /// This linearisation with lane `i` compensating `gains[i]`'s friction terms (none when
    /// no joint has them). Panics if the lanes compensate different joints.
    pub fn with_friction(mut self, gains: &[Gains]) -> Self {
        self.friction = FrictionCompensation::of(gains);
        self
    }

    /// The torque command for acceleration command `v` at state `(q, dq)` with reference
    /// velocity `dr` (used by the friction compensation only). This is the one place the
    /// command limit is enforced on the controller side.
    pub fn torque(
        &self,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        v: &Vector3<R>,
    ) -> Vector3<R> {
        self.torque_inline(q, dq, dr, v)
    }

    /// The body of [`FeedbackLinearisation::torque`], always inlined: for a per-ISA stage.
    #[inline(always)]
    pub fn torque_inline(
        &self,
        q: &Vector3<R>,
        dq: &Vector3<R>,
        dr: &Vector3<R>,
        v: &Vector3<R>,
    ) -> Vector3<R> {
        let lim = self.limit;
        let mut tau = self.model.inverse(q, dq, v);
        if let Some(f) = &self.friction {
            f.add(&mut tau, dr);
        }
        tau.map(|x| x.clamp(-lim, lim))
    }
}
