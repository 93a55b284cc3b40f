//! The discrete derivative and integral operators the structures use (SPEC §6): Oustaloup
//! `D^μ` and `I^λ = (1/s)·s^(1−λ)`, the integer backward difference and trapezoid, and the
//! Grünwald–Letnikov operator of eq. (19) as a documented alternative to Oustaloup.
//! All start at rest: every input and output before `k = 0` is 0.

use arm::lanes::{LaneState, Real};

use crate::oustaloup::OustaloupFilter;

/// Largest Grünwald–Letnikov memory, samples (10 s at 1 kHz): every sample is kept and
/// summed by each fractional operator in every cycle, so the cycle's cost grows with it.
pub const MAX_GL_MEMORY: usize = 10_000;

/// How fractional orders are realised. Oustaloup is the default (SPEC §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FractionalMethod {
    #[default]
    Oustaloup,
    /// Grünwald–Letnikov, eq. (19), truncated to the last `memory` samples (short memory).
    GrunwaldLetnikov { memory: usize },
}

// Moving a run between lanes ([`LaneState`]): every operator's per-lane coefficients and
// state; a ring's head is shared (the lanes advance together).
use arm::lane_fields;
lane_fields!(BackwardDifference { inv_ts, x1 });
lane_fields!(Trapezoid { ts, x1, y });
lane_fields!(LowPass { a, b, x1, y1 });
lane_fields!(DerivativePath { d, filter });

impl<R: Real> LaneState for GrunwaldLetnikov<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        debug_assert_eq!(self.head, src.head, "lanes at one tick");
        self.scale.copy_lane(i, &src.scale, j);
        self.weights.copy_lane(i, &src.weights, j);
        self.history.copy_lane(i, &src.history, j);
    }
}

impl<R: Real> LaneState for Derivative<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        match (self, src) {
            (Derivative::Oustaloup(a), Derivative::Oustaloup(b)) => a.copy_lane(i, b, j),
            (Derivative::Gl(a), Derivative::Gl(b)) => a.copy_lane(i, b, j),
            (Derivative::Integer(a), Derivative::Integer(b)) => a.copy_lane(i, b, j),
            _ => panic!("lanes of one structure"),
        }
    }
}

impl<R: Real> LaneState for Integral<R> {
    fn copy_lane(&mut self, i: usize, src: &Self, j: usize) {
        match (self, src) {
            (Integral::Oustaloup(a, t), Integral::Oustaloup(b, u)) => {
                a.copy_lane(i, b, j);
                t.copy_lane(i, u, j);
            }
            (Integral::Gl(a), Integral::Gl(b)) => a.copy_lane(i, b, j),
            (Integral::Integer(a), Integral::Integer(b)) => a.copy_lane(i, b, j),
            _ => panic!("lanes of one structure"),
        }
    }
}

/// Backward difference `(x_k − x_{k−1})/Ts`.
#[derive(Clone, Copy, Debug)]
pub struct BackwardDifference<R: Real = f64> {
    inv_ts: R,
    x1: R,
}

impl<R: Real> BackwardDifference<R> {
    pub fn new(ts: f64) -> Self {
        BackwardDifference {
            inv_ts: R::splat(1.0 / ts),
            x1: R::splat(0.0),
        }
    }
    pub fn reset(&mut self) {
        self.x1 = R::splat(0.0);
    }
    /// As if the input had been `x` forever: the next step differences from `x`.
    pub fn settle(&mut self, x: R) -> R {
        self.x1 = x;
        R::splat(0.0)
    }
    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        let y = (x - self.x1) * self.inv_ts;
        self.x1 = x;
        y
    }
}

/// Trapezoid integral `y_k = y_{k−1} + Ts (x_k + x_{k−1})/2`.
#[derive(Clone, Copy, Debug)]
pub struct Trapezoid<R: Real = f64> {
    ts: R,
    x1: R,
    y: R,
}

impl<R: Real> Trapezoid<R> {
    pub fn new(ts: f64) -> Self {
        Trapezoid {
            ts: R::splat(ts),
            x1: R::splat(0.0),
            y: R::splat(0.0),
        }
    }
    pub fn reset(&mut self) {
        self.x1 = R::splat(0.0);
        self.y = R::splat(0.0);
    }
    /// The last input `x`, nothing accumulated.
    pub fn settle(&mut self, x: R) {
        self.x1 = x;
        self.y = R::splat(0.0);
    }
    /// Adds `c` to what has been accumulated: the output is `c` higher from now on.
    pub fn shift(&mut self, c: R) {
        self.y += c;
    }
    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        self.y += self.ts * (x + self.x1) / R::splat(2.0);
        self.x1 = x;
        self.y
    }
}

/// Grünwald–Letnikov `D^α x_k ≈ Ts^−α Σ_{j=0..L} w_j x_{k−j}`, `w_0 = 1`,
/// `w_j = w_{j−1} (1 − (α+1)/j)`; `α < 0` integrates. The history is allocated in `new`,
/// never in `step`.
#[derive(Clone, Debug)]
pub struct GrunwaldLetnikov<R: Real = f64> {
    scale: R,
    weights: Vec<R>,
    /// Ring buffer of the last `weights.len()` inputs; `head` is where the next one goes.
    history: Vec<R>,
    head: usize,
}

impl GrunwaldLetnikov<f64> {
    /// `memory` is the number of past samples kept besides the current one (at least 1).
    pub fn new(alpha: f64, ts: f64, memory: usize) -> Self {
        Self::lanes(alpha, ts, memory)
    }
}

impl<R: Real> GrunwaldLetnikov<R> {
    /// Lane `i` of order `alpha.lane(i)`.
    pub fn lanes(alpha: R, ts: f64, memory: usize) -> Self {
        let len = memory.max(1) + 1;
        let per_lane: Vec<Vec<f64>> = (0..R::LANES)
            .map(|l| {
                let a = alpha.lane(l);
                let mut weights = Vec::with_capacity(len);
                let mut w = 1.0;
                weights.push(w);
                for j in 1..len {
                    w *= 1.0 - (a + 1.0) / j as f64;
                    weights.push(w);
                }
                weights
            })
            .collect();
        GrunwaldLetnikov {
            // libm's pow: the same bits on every platform.
            scale: R::from_lanes(|l| libm::pow(ts, -alpha.lane(l))),
            weights: (0..len)
                .map(|j| R::from_lanes(|l| per_lane[l][j]))
                .collect(),
            history: vec![R::splat(0.0); len],
            head: 0,
        }
    }

    pub fn reset(&mut self) {
        self.history.iter_mut().for_each(|x| *x = R::splat(0.0));
        self.head = 0;
    }

    /// Every remembered input `x`; returns the output that gives.
    pub fn settle(&mut self, x: R) -> R {
        self.history.iter_mut().for_each(|h| *h = x);
        let mut acc = R::splat(0.0);
        for &w in &self.weights {
            acc += w * x;
        }
        self.scale * acc
    }

    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        let len = self.history.len();
        self.history[self.head] = x;
        let mut acc = R::splat(0.0);
        let mut idx = self.head;
        for &w in &self.weights {
            acc += w * self.history[idx];
            idx = if idx == 0 { len - 1 } else { idx - 1 };
        }
        self.head = (self.head + 1) % len;
        self.scale * acc
    }
}

/// `D^μ` for the FO structures, or `d/dt` for the IO twins.
// Kept inline, not boxed: the filter state is read every cycle, and a box is a pointer chase.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Derivative<R: Real = f64> {
    Oustaloup(OustaloupFilter<R>),
    Gl(GrunwaldLetnikov<R>),
    Integer(BackwardDifference<R>),
}

impl<R: Real> Derivative<R> {
    /// The fractional derivative of order `mu` (per lane), realised by `method`.
    pub fn fractional(mu: R, ts: f64, method: FractionalMethod) -> Self {
        match method {
            FractionalMethod::Oustaloup => Derivative::Oustaloup(OustaloupFilter::lanes(mu, ts)),
            FractionalMethod::GrunwaldLetnikov { memory } => {
                Derivative::Gl(GrunwaldLetnikov::lanes(mu, ts, memory))
            }
        }
    }

    pub fn integer(ts: f64) -> Self {
        Derivative::Integer(BackwardDifference::new(ts))
    }

    pub fn reset(&mut self) {
        match self {
            Derivative::Oustaloup(f) => f.reset(),
            Derivative::Gl(g) => g.reset(),
            Derivative::Integer(d) => d.reset(),
        }
    }

    /// As if the input had been `x` forever; returns the output that gives.
    pub fn settle(&mut self, x: R) -> R {
        match self {
            Derivative::Oustaloup(f) => f.settle(x),
            Derivative::Gl(g) => g.settle(x),
            Derivative::Integer(d) => d.settle(x),
        }
    }

    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        match self {
            Derivative::Oustaloup(f) => f.step(x),
            Derivative::Gl(g) => g.step(x),
            Derivative::Integer(d) => d.step(x),
        }
    }
}

/// First-order low-pass `ω/(s + ω)` by Tustin: `y_k = a y_{k−1} + b (x_k + x_{k−1})`,
/// `a = (2 − ω Ts)/(2 + ω Ts)`, `b = ω Ts/(2 + ω Ts)` (unit gain at DC). What a hardware
/// engineer puts after a derivative of quantised, noisy positions; not in the paper.
#[derive(Clone, Copy, Debug)]
pub struct LowPass<R: Real = f64> {
    a: R,
    b: R,
    x1: R,
    y1: R,
}

impl<R: Real> LowPass<R> {
    /// Cut-off `omega` rad/s per lane, at sample time `ts`.
    pub fn lanes(omega: R, ts: f64) -> Self {
        let wt = omega * R::splat(ts);
        let two = R::splat(2.0);
        LowPass {
            a: (two - wt) / (two + wt),
            b: wt / (two + wt),
            x1: R::splat(0.0),
            y1: R::splat(0.0),
        }
    }
    pub fn reset(&mut self) {
        self.x1 = R::splat(0.0);
        self.y1 = R::splat(0.0);
    }
    /// As if the input had been `x` forever (unit DC gain: the output is `x`).
    pub fn settle(&mut self, x: R) -> R {
        self.x1 = x;
        self.y1 = x;
        x
    }
    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        let y = self.a * self.y1 + self.b * (x + self.x1);
        self.x1 = x;
        self.y1 = y;
        y
    }
}

/// A derivative path: `D^μ` (or `d/dt`), then the optional low-pass of its output.
#[derive(Clone, Debug)]
pub struct DerivativePath<R: Real = f64> {
    pub d: Derivative<R>,
    pub filter: Option<LowPass<R>>,
}

impl<R: Real> DerivativePath<R> {
    pub fn reset(&mut self) {
        self.d.reset();
        if let Some(f) = &mut self.filter {
            f.reset();
        }
    }
    /// As if the input had been `x` forever; returns the output that gives.
    pub fn settle(&mut self, x: R) -> R {
        let y = self.d.settle(x);
        match &mut self.filter {
            Some(f) => f.settle(y),
            None => y,
        }
    }
    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        let y = self.d.step(x);
        match &mut self.filter {
            Some(f) => f.step(y),
            None => y,
        }
    }
}

/// `I^λ` for the FO structures, or `∫dt` for the IO twins.
// Inline for the same reason as `Derivative`.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Integral<R: Real = f64> {
    /// `s^−λ = (1/s)·s^(1−λ)`: the Oustaloup filter of order `1−λ`, then the trapezoid
    /// (as FOMCON's `oustapid` realises it).
    Oustaloup(OustaloupFilter<R>, Trapezoid<R>),
    Gl(GrunwaldLetnikov<R>),
    Integer(Trapezoid<R>),
}

impl<R: Real> Integral<R> {
    pub fn fractional(lambda: R, ts: f64, method: FractionalMethod) -> Self {
        match method {
            FractionalMethod::Oustaloup => Integral::Oustaloup(
                OustaloupFilter::lanes(R::splat(1.0) - lambda, ts),
                Trapezoid::new(ts),
            ),
            FractionalMethod::GrunwaldLetnikov { memory } => {
                Integral::Gl(GrunwaldLetnikov::lanes(-lambda, ts, memory))
            }
        }
    }

    pub fn integer(ts: f64) -> Self {
        Integral::Integer(Trapezoid::new(ts))
    }

    pub fn reset(&mut self) {
        match self {
            Integral::Oustaloup(f, t) => {
                f.reset();
                t.reset();
            }
            Integral::Gl(g) => g.reset(),
            Integral::Integer(t) => t.reset(),
        }
    }

    /// As if the input had been `x` forever with nothing accumulated (an integral has no
    /// steady state: its output starts from 0, or from what [`Integral::shift`] adds).
    pub fn settle(&mut self, x: R) {
        match self {
            Integral::Oustaloup(f, t) => {
                let y = f.settle(x);
                t.settle(y);
            }
            Integral::Gl(g) => {
                g.settle(x);
            }
            Integral::Integer(t) => t.settle(x),
        }
    }

    /// Adds `c` to the accumulated value, so the output is `c` higher from now on; false for
    /// Grünwald–Letnikov, whose output is a weighted sum of its inputs with no accumulator.
    pub fn shift(&mut self, c: R) -> bool {
        match self {
            Integral::Oustaloup(_, t) | Integral::Integer(t) => {
                t.shift(c);
                true
            }
            Integral::Gl(_) => false,
        }
    }

    #[inline(always)]
    pub fn step(&mut self, x: R) -> R {
        match self {
            Integral::Oustaloup(f, t) => t.step(f.step(x)),
            Integral::Gl(g) => g.step(x),
            Integral::Integer(t) => t.step(x),
        }
    }
}
