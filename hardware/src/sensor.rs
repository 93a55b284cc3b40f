//! The joint sensors between the arm and the controller: per control period `k` the true state
//! `(q_k, q̇_k)` goes in and the measured one comes out, in this order:
//! 1. noise: `q + σ_q·n`, with `n` from the seeded [`Gaussian`] (joint 1, 2, 3);
//! 2. quantisation by an encoder of `N` counts per revolution: `round(q / Δ)·Δ`, `Δ = 2π/N`;
//! 3. velocity: the true one, the backward difference of the measured positions
//!    `(q̂_k − q̂_{k−1})/T` (0 at the first sample), or a tachometer: `q̇ + σ_v·n`;
//! 4. delay: the controller at `k` sees the measurement of `k − d` (the first one until
//!    `d` samples exist).

use arm::lanes::Real;
use nalgebra::Vector3;

use crate::Gaussian;

/// Where the measured velocity comes from.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Velocity {
    /// The plant's own q̇ (the ideal plant).
    #[default]
    Exact,
    /// Backward difference of the measured (noisy, quantised) positions.
    Differencing,
    /// A tachometer: the true q̇ plus Gaussian noise of this σ, rad/s.
    Tachometer { sigma: f64 },
}

/// Everything off by default: the measurement is the true state.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SensorConfig {
    /// Encoder counts per revolution; `None`: no quantisation.
    pub counts_per_rev: Option<u64>,
    /// Position noise σ, rad (0: none).
    pub position_sigma: f64,
    pub velocity: Velocity,
    /// Measurement delay in samples.
    pub delay: usize,
    pub seed: u64,
}

impl SensorConfig {
    pub fn is_ideal(&self) -> bool {
        self.counts_per_rev.is_none()
            && self.position_sigma == 0.0
            && self.velocity == Velocity::Exact
            && self.delay == 0
    }
}

/// The longest delay, samples.
pub const MAX_DELAY: usize = 100;

/// The sensors of one arm, or of one arm per lane (`R`): every lane has the same
/// configuration and so the same noise draws (the noise does not depend on the state), which
/// are drawn once and given to every lane.
#[derive(Clone, Debug)]
pub struct Sensor<R: Real = f64> {
    cfg: SensorConfig,
    noise: Gaussian,
    period: f64,
    last_q: Option<Vector3<R>>,
    /// Ring of the last `delay + 1` measurements (allocated in `new`, never in `step`).
    ring: Vec<(Vector3<R>, Vector3<R>)>,
    len: usize,
    head: usize,
}

impl<R: Real> Sensor<R> {
    /// `period`: the control period, s. `cfg.delay` is capped at [`MAX_DELAY`].
    pub fn new(cfg: SensorConfig, period: f64) -> Self {
        let cfg = SensorConfig {
            delay: cfg.delay.min(MAX_DELAY),
            ..cfg
        };
        Sensor {
            noise: Gaussian::new(cfg.seed),
            cfg,
            period,
            last_q: None,
            ring: vec![(Vector3::zeros(), Vector3::zeros()); cfg.delay + 1],
            len: 0,
            head: 0,
        }
    }

    pub fn reset(&mut self) {
        *self = Sensor::new(self.cfg, self.period);
    }

    pub fn config(&self) -> &SensorConfig {
        &self.cfg
    }

    /// The measurement the controller gets for true state `(q, dq)` of this period.
    #[inline]
    pub fn step(&mut self, q: &Vector3<R>, dq: &Vector3<R>) -> (Vector3<R>, Vector3<R>) {
        if self.cfg.is_ideal() {
            return (*q, *dq);
        }
        let mut qm = *q;
        if self.cfg.position_sigma > 0.0 {
            for j in 0..3 {
                qm[j] += R::splat(self.cfg.position_sigma * self.noise.sample());
            }
        }
        if let Some(n) = self.cfg.counts_per_rev {
            let step = R::splat(std::f64::consts::TAU / n as f64);
            qm = qm.map(|x| (x / step).round_half_away() * step);
        }
        let dqm = match self.cfg.velocity {
            Velocity::Exact => *dq,
            Velocity::Differencing => match self.last_q {
                Some(prev) => (qm - prev).map(|x| x / R::splat(self.period)),
                None => Vector3::zeros(),
            },
            Velocity::Tachometer { sigma } => {
                let mut v = *dq;
                for j in 0..3 {
                    v[j] += R::splat(sigma * self.noise.sample());
                }
                v
            }
        };
        self.last_q = Some(qm);
        // Delay line.
        let cap = self.cfg.delay + 1;
        self.ring[self.head] = (qm, dqm);
        self.head = (self.head + 1) % cap;
        self.len = (self.len + 1).min(cap);
        if self.len < cap {
            // Not yet d samples old: the first measurement.
            return self.ring[0];
        }
        // The oldest entry is the one `head` now points at.
        self.ring[self.head]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const T: f64 = 1e-3;

    fn v(a: f64, b: f64, c: f64) -> Vector3<f64> {
        Vector3::new(a, b, c)
    }

    #[test]
    fn quantisation_steps_are_visible() {
        let mut s = Sensor::<f64>::new(
            SensorConfig {
                counts_per_rev: Some(4096),
                ..Default::default()
            },
            T,
        );
        let step = std::f64::consts::TAU / 4096.0;
        // A slow ramp: the measurement moves in whole counts only.
        let mut seen = Vec::new();
        for k in 0..1000 {
            let q = 1e-5 * k as f64;
            let (qm, _) = s.step(&v(q, -q, 0.3), &v(0.0, 0.0, 0.0));
            let counts = qm[0] / step;
            assert!((counts - counts.round()).abs() < 1e-9, "{counts}");
            assert!((qm[0] - q).abs() <= step / 2.0 + 1e-15);
            seen.push(qm[0]);
        }
        seen.dedup();
        // 0.01 rad of ramp is 6.5 counts, rounded to the nearest: levels 0 to 7, not 1000.
        assert_eq!(seen.len(), 8, "{seen:?}");
    }

    #[test]
    fn delay_is_exactly_k_samples() {
        for d in [1usize, 3, 7] {
            let mut s = Sensor::<f64>::new(
                SensorConfig {
                    delay: d,
                    ..Default::default()
                },
                T,
            );
            for k in 0..50usize {
                let (qm, dqm) = s.step(&v(k as f64, 0.0, 0.0), &v(2.0 * k as f64, 0.0, 0.0));
                let want = k.saturating_sub(d) as f64;
                assert_eq!((qm[0], dqm[0]), (want, 2.0 * want), "d {d} k {k}");
            }
        }
    }

    #[test]
    fn differencing_gives_the_slope_of_the_measured_positions() {
        let mut s = Sensor::<f64>::new(
            SensorConfig {
                velocity: Velocity::Differencing,
                ..Default::default()
            },
            T,
        );
        let (_, dq0) = s.step(&v(0.0, 0.0, 0.0), &v(9.0, 9.0, 9.0));
        assert_eq!(dq0, v(0.0, 0.0, 0.0), "no previous sample");
        let (_, dq1) = s.step(&v(0.002, -0.001, 0.0), &v(9.0, 9.0, 9.0));
        assert!((dq1 - v(2.0, -1.0, 0.0)).norm() < 1e-12, "{dq1}");
    }

    #[test]
    fn noise_is_seeded_and_of_the_given_sigma() {
        let cfg = SensorConfig {
            position_sigma: 1e-3,
            velocity: Velocity::Tachometer { sigma: 0.01 },
            seed: 42,
            ..Default::default()
        };
        let (mut a, mut b) = (Sensor::<f64>::new(cfg, T), Sensor::<f64>::new(cfg, T));
        let mut sq = 0.0;
        for _ in 0..20_000 {
            let x = a.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0));
            let y = b.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0));
            assert_eq!(x, y, "same seed, same bits");
            sq += (x.0[0] - 0.5).powi(2);
        }
        let sigma = (sq / 20_000.0).sqrt();
        assert!((sigma - 1e-3).abs() < 3e-5, "{sigma}");
        a.reset();
        let mut c = Sensor::<f64>::new(cfg, T);
        assert_eq!(
            a.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0)),
            c.step(&v(0.5, 0.5, 0.5), &v(0.0, 0.0, 0.0))
        );
    }

    proptest! {
        /// Off means the true state, to the bit.
        #[test]
        fn an_ideal_sensor_changes_nothing(q in prop::array::uniform3(-10.0f64..10.0), dq in prop::array::uniform3(-50.0f64..50.0)) {
            let mut s = Sensor::<f64>::new(SensorConfig::default(), T);
            let (qm, dqm) = s.step(&Vector3::from(q), &Vector3::from(dq));
            prop_assert_eq!(qm.map(f64::to_bits), Vector3::from(q).map(f64::to_bits));
            prop_assert_eq!(dqm.map(f64::to_bits), Vector3::from(dq).map(f64::to_bits));
        }
    }
}
