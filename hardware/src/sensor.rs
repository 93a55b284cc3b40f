//! The joint sensors between the arm and the controller: per control period `k` the true state
//! `(q_k, q̇_k)` goes in and the measured one comes out, in this order:
//! 1. noise: `q + σ_q·n`, with `n` from the seeded [`Gaussian`] (joint 1, 2, 3);
//! 2. quantisation by an encoder of `N` counts per revolution: `round(q / Δ)·Δ`, `Δ = 2π/N`;
//! 3. velocity: the true one, the backward difference of the measured positions
//!    `(q̂_k − q̂_{k−1})/T` (0 at the first sample), or a tachometer: `q̇ + σ_v·n`;
//! 4. delay: the controller at `k` sees the measurement of `k − d` (the first one until
//!    `d` samples exist).

use arm::lanes::{LaneState, Real};
use nalgebra::Vector3;

use crate::noise::{Gaussian, Tape};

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
    /// The noise samples one measurement draws: three for the positions' noise, three for a
    /// tachometer's, none for an ideal sensor.
    pub fn draws_per_step(&self) -> usize {
        if self.is_ideal() {
            return 0;
        }
        let position = if self.position_sigma > 0.0 { 3 } else { 0 };
        let tachometer = match self.velocity {
            Velocity::Tachometer { .. } => 3,
            _ => 0,
        };
        position + tachometer
    }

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

/// The last position and the delay line per lane; the noise, the configuration and the
/// ring's place are shared.
impl<R: Real> LaneState for Sensor<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        debug_assert_eq!(
            (self.len, self.head),
            (src.len, src.head),
            "lanes at one tick"
        );
        self.last_q.copy_lane(i, &src.last_q, j);
        self.ring.copy_lane(i, &src.ring, j);
    }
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

    /// Draws the noise from `tape` (recorded from this sensor's seed: the same samples)
    /// until it runs out, instead of drawing each sample again. For a sensor that has not
    /// measured yet: the replay starts at the seed's first draw.
    pub fn replay(&mut self, tape: &Tape) {
        assert_eq!(tape.seed(), self.cfg.seed, "a tape of this sensor's seed");
        self.noise = Gaussian::replaying(tape);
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
