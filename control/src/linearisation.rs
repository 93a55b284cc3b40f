//! Feedback linearisation with the nominal model (SPEC §8):
//! `τ_cmd = clamp(D̂(q) v + P̂ + R̂ + Ĝ(q), −200, 200)`, where `v` are the controllers' outputs
//! taken as joint accelerations. The model is Table I's, never the plant's varied one.

use arm::{ArmParams, Dynamics, TORQUE_LIMIT};
use nalgebra::Vector3;

#[derive(Clone, Copy, Debug)]
pub struct FeedbackLinearisation {
    model: Dynamics,
    limit: f64,
}

impl Default for FeedbackLinearisation {
    fn default() -> Self {
        Self::new(ArmParams::NOMINAL)
    }
}

impl FeedbackLinearisation {
    pub fn new(model: ArmParams) -> Self {
        FeedbackLinearisation {
            model: Dynamics::new(model),
            limit: TORQUE_LIMIT,
        }
    }

    /// The torque command for acceleration command `v` at state `(q, dq)`. This is the one
    /// place the command limit is enforced on the controller side.
    #[inline]
    pub fn torque(&self, q: &Vector3<f64>, dq: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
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
        let fl = FeedbackLinearisation::default();
        let q = Vector3::new(0.1, -0.6, -0.9);
        let dq = Vector3::new(0.2, 0.1, -0.3);
        let v = Vector3::new(1.0, -2.0, 0.5);
        let tau = fl.torque(&q, &dq, &v);
        let ddq = Dynamics::new(ArmParams::NOMINAL).acceleration(&q, &dq, &tau);
        assert!((ddq - v).norm() < 1e-12);
    }

    #[test]
    fn command_is_clamped() {
        let fl = FeedbackLinearisation::default();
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
