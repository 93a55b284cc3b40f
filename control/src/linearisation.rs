//! Feedback linearisation with the nominal model (SPEC §8):
//! `τ_cmd = clamp(D̂(q) v + P̂ + R̂ + Ĝ(q), −200, 200)`, where `v` are the controllers' outputs
//! taken as joint accelerations. The model is Table I's, never the plant's varied one.

use arm::lanes::Real;
use arm::{ArmParams, Dynamics, TORQUE_LIMIT};
use nalgebra::Vector3;

#[derive(Clone, Copy, Debug)]
pub struct FeedbackLinearisation<R: Real = f64> {
    model: Dynamics<R>,
    limit: f64,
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
        }
    }

    /// The torque command for acceleration command `v` at state `(q, dq)`. This is the one
    /// place the command limit is enforced on the controller side.
    pub fn torque(&self, q: &Vector3<R>, dq: &Vector3<R>, v: &Vector3<R>) -> Vector3<R> {
        self.torque_inline(q, dq, v)
    }

    /// The body of [`FeedbackLinearisation::torque`], always inlined: for a per-ISA stage.
    #[inline(always)]
    pub fn torque_inline(&self, q: &Vector3<R>, dq: &Vector3<R>, v: &Vector3<R>) -> Vector3<R> {
        let lim = self.limit;
        self.model.inverse(q, dq, v).map(|x| x.clamp(-lim, lim))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the nominal plant, the linearised arm follows the commanded acceleration.
    #[test]
    fn nominal_plant_realises_commanded_acceleration() {
        let fl = FeedbackLinearisation::<f64>::default();
        let q = Vector3::new(0.1, -0.6, -0.9);
        let dq = Vector3::new(0.2, 0.1, -0.3);
        let v = Vector3::new(1.0, -2.0, 0.5);
        let tau = fl.torque(&q, &dq, &v);
        let ddq = Dynamics::new(ArmParams::NOMINAL).acceleration(&q, &dq, &tau);
        assert!((ddq - v).norm() < 1e-12);
    }

    #[test]
    fn command_is_clamped() {
        let fl = FeedbackLinearisation::<f64>::default();
        let big = Vector3::repeat(1e6);
        assert_eq!(
            fl.torque(&Vector3::zeros(), &Vector3::zeros(), &big),
            Vector3::repeat(200.0)
        );
        assert_eq!(
            fl.torque(&Vector3::zeros(), &Vector3::zeros(), &-big),
            Vector3::repeat(-200.0)
        );
    }
}
