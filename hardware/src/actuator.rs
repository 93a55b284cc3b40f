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

arm::lane_fields!(Actuator { last_cmd, lagged });

impl<R: Real> Actuator<R> {
    pub fn new(cfg: ActuatorConfig, period: f64) -> Self {
        Actuator {
            cfg,
            period,
            // `libm`, not the platform's `exp`: the same gain, to the bit, on every platform
            // (glibc's differs from it for 0.4 % of the lags 0.01-1000 ms; for every shipped
            // plant file's, 1.5, 2 and 3 ms, both give the same bits).
            lag_gain: cfg.lag_s.map(|tm| 1.0 - libm::exp(-period / tm)),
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
    #[inline]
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
