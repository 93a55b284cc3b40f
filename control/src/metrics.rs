//! Performance figures (SPEC §9), computed sample by sample so that the offline simulator,
//! an IPC run's telemetry and the tuner all go through this one implementation.
//!
//! - ITSE, eq. (30), trapezoid over the 1 kHz samples:
//!   `Σ_{k=1..K} Ts·(t_{k−1}|e_{k−1}|² + t_k|e_k|²)/2`.
//! - Per joint (n/a when `|e0| < 0.01` rad): rise time `(k10 − k90)·Ts`, settling time into the
//!   2 % band, maximum overshoot `max(0, max_k(−sign(e0)·e_k))`.
//! - Divergence: at sample `k`, non-finite `q`, `dq` or torque, or any `|q_i| > 10` rad.

use nalgebra::Vector3;
use serde::Serialize;

/// Below this initial error (rad) a joint's rise, settling and overshoot are n/a.
pub const MIN_E0: f64 = 0.01;
pub use arm::MAX_ANGLE;

/// Per-joint figures; `None` where SPEC §9 says n/a.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JointMetrics {
    pub rise_s: Option<f64>,
    pub settling_s: Option<f64>,
    pub overshoot_rad: Option<f64>,
    pub overshoot_pct: Option<f64>,
}

impl JointMetrics {
    /// Every figure n/a (a joint that starts within [`MIN_E0`] of its reference, or a run
    /// that diverged).
    pub const NA: JointMetrics = JointMetrics {
        rise_s: None,
        settling_s: None,
        overshoot_rad: None,
        overshoot_pct: None,
    };
}

/// The result of one run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunMetrics {
    pub itse: Option<f64>,
    pub divergent: bool,
    pub stop_s: Option<f64>,
    pub joints: [JointMetrics; 3],
    /// Samples taken (`K + 1` for a complete run of `K` ticks).
    #[serde(skip)]
    pub samples: u64,
}

#[derive(Clone, Copy, Debug)]
struct JointAcc {
    e0: f64,
    /// `−sign(e0)`, the overshoot's direction (taken once, not at every sample).
    against: f64,
    k90: Option<u64>,
    k10: Option<u64>,
    /// First sample of the current run inside the 2 % band.
    band_start: Option<u64>,
    worst: f64,
}

/// Whether a run goes on after a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Continue,
    Diverged,
}

/// The ITSE `∫ t |e|² dt` by the trapezoid over samples `k = 0, 1, …` (SPEC §9): the one
/// place its formula lives (the metrics, the true-state figure and the sensor floor use it).
#[derive(Clone, Copy, Debug)]
pub struct Itse {
    ts: f64,
    k: u64,
    sum: f64,
    prev_term: f64,
}

impl Itse {
    pub fn new(ts: f64) -> Self {
        Itse {
            ts,
            k: 0,
            sum: 0.0,
            prev_term: 0.0,
        }
    }

    /// Adds the next sample's error.
    #[inline]
    pub fn push(&mut self, e: &Vector3<f64>) {
        let t = self.k as f64 * self.ts;
        let term = t * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        if self.k > 0 {
            self.sum += self.ts * (self.prev_term + term) / 2.0;
        }
        self.prev_term = term;
        self.k += 1;
    }

    pub fn value(&self) -> f64 {
        self.sum
    }
}

/// Streaming metrics: feed samples `k = 0, 1, …` with `push`, then `finish`.
#[derive(Clone, Debug)]
pub struct MetricsAccumulator {
    ts: f64,
    itse: Itse,
    joints: [JointAcc; 3],
    next_k: u64,
    stop: Option<f64>,
}

impl MetricsAccumulator {
    pub fn new(ts: f64) -> Self {
        let j = JointAcc {
            e0: 0.0,
            against: -1.0,
            k90: None,
            k10: None,
            band_start: None,
            worst: 0.0,
        };
        MetricsAccumulator {
            ts,
            itse: Itse::new(ts),
            joints: [j; 3],
            next_k: 0,
            stop: None,
        }
    }

    /// Whether a sample diverges (SPEC §9). `tau` is `None` where no torque is computed
    /// (the final measurement).
    pub fn diverges(q: &Vector3<f64>, dq: &Vector3<f64>, tau: Option<&Vector3<f64>>) -> bool {
        q.iter().any(|x| !x.is_finite() || x.abs() > MAX_ANGLE)
            || dq.iter().any(|x| !x.is_finite())
            || tau.is_some_and(|t| t.iter().any(|x| !x.is_finite()))
    }

    /// Adds sample `k` (must be the next one). Returns `Diverged` once the run has diverged.
    pub fn push(
        &mut self,
        e: &Vector3<f64>,
        q: &Vector3<f64>,
        dq: &Vector3<f64>,
        tau: Option<&Vector3<f64>>,
    ) -> Verdict {
        if self.stop.is_some() {
            return Verdict::Diverged;
        }
        let k = self.next_k;
        self.next_k += 1;
        let t = k as f64 * self.ts;
        if Self::diverges(q, dq, tau) || e.iter().any(|x| !x.is_finite()) {
            self.stop = Some(t);
            return Verdict::Diverged;
        }
        self.itse.push(e);
        for (i, acc) in self.joints.iter_mut().enumerate() {
            let ei = e[i];
            if k == 0 {
                acc.e0 = ei;
                acc.against = -ei.signum();
            }
            let a = ei.abs();
            let a0 = acc.e0.abs();
            if acc.k90.is_none() && a <= 0.9 * a0 {
                acc.k90 = Some(k);
            }
            if acc.k10.is_none() && a <= 0.1 * a0 {
                acc.k10 = Some(k);
            }
            if a <= 0.02 * a0 {
                acc.band_start.get_or_insert(k);
            } else {
                acc.band_start = None;
            }
            let over = acc.against * ei;
            if over > acc.worst {
                acc.worst = over;
            }
        }
        Verdict::Continue
    }

    /// ITSE accumulated so far (it only grows, so it bounds the final value from below).
    pub fn partial_itse(&self) -> f64 {
        self.itse.value()
    }

    pub fn finish(&self) -> RunMetrics {
        if let Some(stop) = self.stop {
            return RunMetrics {
                itse: None,
                divergent: true,
                stop_s: Some(stop),
                joints: [JointMetrics::NA; 3],
                samples: self.next_k,
            };
        }
        let ts = self.ts;
        let joints = self.joints.map(|acc| {
            let a0 = acc.e0.abs();
            if a0 < MIN_E0 || self.next_k == 0 {
                return JointMetrics::NA;
            }
            let rise = match (acc.k90, acc.k10) {
                (Some(k90), Some(k10)) => Some((k10 - k90) as f64 * ts),
                _ => None,
            };
            JointMetrics {
                rise_s: rise,
                settling_s: acc.band_start.map(|k| k as f64 * ts),
                overshoot_rad: Some(acc.worst),
                overshoot_pct: Some(100.0 * acc.worst / a0),
            }
        });
        RunMetrics {
            itse: Some(self.itse.value()),
            divergent: false,
            stop_s: None,
            joints,
            samples: self.next_k,
        }
    }
}
