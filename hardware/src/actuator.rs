//! The drives between the controller's command and the arm, per control period `k`:
//! 1. torque limit: `clamp(τ_cmd, −τ_max, τ_max)` per joint;
//! 2. rate limit: the change from the previous applied command is at most `ρ·T` per joint;
//! 3. first-order motor lag with time constant `T_m`, discretised exactly for a held input:
//!    `τ_k = τ_{k−1} + (1 − e^{−T/T_m})·(u_k − τ_{k−1})`, starting from 0.
//!
//! [`Friction`] (viscous `b·q̇` and Coulomb `f_c·sign(q̇)`) depends on the velocity within the
//! period, so it belongs inside the integrator's stages: [`Friction::torque`] is what they
//! subtract.

use arm::lanes::Real;
use nalgebra::Vector3;

/// Everything off by default: the applied torque is the command.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ActuatorConfig {
    /// Per-joint torque limit, N·m; `None`: none beyond the plant's own ±200.
    pub torque_limit: Option<[f64; 3]>,
    /// Per-joint rate limit, N·m/s; `None`: none.
    pub rate_limit: Option<[f64; 3]>,
    /// Motor time constant, s; `None`: no lag.
    pub lag_s: Option<f64>,
}

impl ActuatorConfig {
    pub fn is_ideal(&self) -> bool {
        self.torque_limit.is_none() && self.rate_limit.is_none() && self.lag_s.is_none()
    }
}

/// The drives of one arm, or of one arm per lane (`R`), all with one configuration.
#[derive(Clone, Debug)]
pub struct Actuator<R: Real = f64> {
    cfg: ActuatorConfig,
    period: f64,
    /// `1 − e^{−T/T_m}` of the lag (computed once: the same value every period).
    lag_gain: Option<f64>,
    /// Previous output of the rate limiter, and of the lag.
    last_cmd: Option<Vector3<R>>,
    lagged: Vector3<R>,
}

impl<R: Real> Actuator<R> {
    pub fn new(cfg: ActuatorConfig, period: f64) -> Self {
        Actuator {
            cfg,
            period,
            lag_gain: cfg.lag_s.map(|tm| 1.0 - (-period / tm).exp()),
            last_cmd: None,
            lagged: Vector3::zeros(),
        }
    }

    pub fn reset(&mut self) {
        *self = Actuator::new(self.cfg, self.period);
    }

    pub fn config(&self) -> &ActuatorConfig {
        &self.cfg
    }

    /// The torque the joints get this period for command `cmd`.
    #[inline]
    pub fn step(&mut self, cmd: &Vector3<R>) -> Vector3<R> {
        if self.cfg.is_ideal() {
            return *cmd;
        }
        let mut u = *cmd;
        if let Some(lim) = self.cfg.torque_limit {
            for j in 0..3 {
                u[j] = u[j].clamp(-lim[j], lim[j]);
            }
        }
        if let Some(rate) = self.cfg.rate_limit {
            let prev = self.last_cmd.unwrap_or_else(Vector3::zeros);
            for j in 0..3 {
                let d = R::splat(rate[j] * self.period);
                u[j] = u[j].clamp_to(prev[j] - d, prev[j] + d);
            }
        }
        self.last_cmd = Some(u);
        if let Some(a) = self.lag_gain {
            let a = R::splat(a);
            self.lagged += (u - self.lagged).map(|x| x * a);
            return self.lagged;
        }
        u
    }
}

/// Joint friction: `τ_f = b·q̇ + f_c·sign(q̇)` per joint (sign(0) = 0), opposing motion.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Friction {
    pub viscous: [f64; 3],
    pub coulomb: [f64; 3],
}

impl Friction {
    pub fn is_none(&self) -> bool {
        self.viscous == [0.0; 3] && self.coulomb == [0.0; 3]
    }

    /// The friction torque at velocity `dq` (to subtract from the applied torque).
    #[inline]
    pub fn torque<R: Real>(&self, dq: &Vector3<R>) -> Vector3<R> {
        Vector3::from_fn(|j, _| {
            let v = dq[j];
            R::splat(self.viscous[j]) * v + R::splat(self.coulomb[j]) * v.sign()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const T: f64 = 1e-3;

    #[test]
    fn lag_step_response_is_first_order() {
        let tm = 0.002;
        let mut a = Actuator::<f64>::new(
            ActuatorConfig {
                lag_s: Some(tm),
                ..Default::default()
            },
            T,
        );
        let cmd = Vector3::new(10.0, -5.0, 1.0);
        for k in 1..=20 {
            let out = a.step(&cmd);
            let want = 1.0 - (-(k as f64) * T / tm).exp();
            assert!((out[0] / 10.0 - want).abs() < 1e-12, "k {k}: {out}");
            assert!((out[1] / -5.0 - want).abs() < 1e-12);
        }
        // One time constant (two periods): 63.2 % of the step.
        a.reset();
        a.step(&cmd);
        let two = a.step(&cmd);
        assert!((two[0] - 10.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-12);
    }

    #[test]
    fn limits_clamp_the_level_and_the_slope() {
        let mut a = Actuator::<f64>::new(
            ActuatorConfig {
                torque_limit: Some([50.0, 50.0, 5.0]),
                rate_limit: Some([10_000.0, 10_000.0, 10_000.0]),
                ..Default::default()
            },
            T,
        );
        // 10 000 N·m/s is 10 N·m per period.
        let out: Vec<f64> = (0..8)
            .map(|_| a.step(&Vector3::new(200.0, -200.0, 200.0))[0])
            .collect();
        assert_eq!(out, vec![10.0, 20.0, 30.0, 40.0, 50.0, 50.0, 50.0, 50.0]);
        assert_eq!(a.step(&Vector3::new(0.0, 0.0, 0.0))[0], 40.0);
    }

    #[test]
    fn friction_opposes_motion() {
        let f = Friction {
            viscous: [0.5, 0.5, 0.5],
            coulomb: [0.2, 0.2, 0.2],
        };
        let dq = Vector3::new(2.0, -3.0, 0.0);
        let t = f.torque(&dq);
        assert_eq!(t, Vector3::new(1.2, -1.7, 0.0));
        // Against the motion: the friction power −τ_f·q̇ is never positive.
        for j in 0..3 {
            assert!(-t[j] * dq[j] <= 0.0);
        }
    }

    proptest! {
        #[test]
        fn an_ideal_actuator_changes_nothing(tau in prop::array::uniform3(-500.0f64..500.0)) {
            let mut a = Actuator::<f64>::new(ActuatorConfig::default(), T);
            let out = a.step(&Vector3::from(tau));
            prop_assert_eq!(out.map(f64::to_bits), Vector3::from(tau).map(f64::to_bits));
        }
    }
}
