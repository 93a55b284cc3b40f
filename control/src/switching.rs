//! Switching controllers while the loop runs (not in the paper): how an incoming controller
//! takes over from the outgoing one at a period boundary. The same [`Handover`] runs in
//! fofpidd's cycle and in the offline loop, so a switched run replays offline to the bit.
//!
//! A fresh controller starts at rest: its derivatives see the whole error as a step at once
//! (a kick) and its integral holds nothing, so its first torque can differ wildly from the
//! one the arm was getting. [`Transfer::Bumpless`] avoids both, for every structure:
//!
//! 1. **settle**: every operator of the incoming controller is set as if the error had stayed
//!    at the previous period's `e_{k−1}` forever ([`crate::Controller::settle`]): Oustaloup
//!    cascades at their DC gain, backward differences and filters at the input, the fuzzy
//!    blocks' downstream integral (one-block, two-block, FOFPD-FOPID) and second derivative
//!    (FOFPD-FOPID) at the fuzzy output for `e_{k−1}`; nothing integrated. Its first
//!    derivative then sees only the last period's change of `e`, as a running one does.
//! 2. **match**: both controllers compute this period's output `v` (the joint laws' joint
//!    accelerations, before the feedback linearisation); the incoming integral's accumulated
//!    value grows by `(v_out − v_in)/Ki` per joint, so `Ki·I^λ` makes up the difference: the
//!    period's output is exactly the outgoing one's, and from the next the incoming
//!    controller's own law runs from that state. A joint with `Ki = 0` (or a
//!    Grünwald–Letnikov integral, which has no accumulator) cannot be matched; it is reported.
//!
//! [`Transfer::Plain`] swaps in the controller at rest (what a naive switch does: shown for
//! comparison); [`Transfer::Ramp`] settles it too and blends `v` linearly from the outgoing to
//! the incoming output over N periods, both running meanwhile.

use std::fmt;

use nalgebra::Vector3;

use crate::Controller;

/// Longest ramp, periods (10 s at 1 kHz).
pub const MAX_RAMP_PERIODS: u32 = 10_000;

/// How the incoming controller takes over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Transfer {
    /// Settled, its integral set so its first output is the outgoing one's.
    #[default]
    Bumpless,
    /// At rest, as a run starts it.
    Plain,
    /// Settled, its output blended in over this many periods (1..=[`MAX_RAMP_PERIODS`]).
    Ramp(u32),
}

impl Transfer {
    pub fn name(self) -> &'static str {
        match self {
            Transfer::Bumpless => "bumpless",
            Transfer::Plain => "plain",
            Transfer::Ramp(_) => "ramp",
        }
    }
}

impl fmt::Display for Transfer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Transfer::Ramp(n) => write!(f, "ramp over {n} periods"),
            t => f.write_str(t.name()),
        }
    }
}

/// A take-over in progress: one call of [`Handover::step`] per period, from the period of the
/// switch on, until it says it is done; then the incoming controller runs alone.
#[derive(Clone, Copy, Debug)]
pub struct Handover {
    transfer: Transfer,
    periods: u32,
    /// Joints whose output could not be matched (bumpless only).
    unmatched: [bool; 3],
}

impl Handover {
    pub fn new(transfer: Transfer) -> Self {
        Handover {
            transfer,
            periods: 0,
            unmatched: [false; 3],
        }
    }

    pub fn transfer(&self) -> Transfer {
        self.transfer
    }

    /// Joints (0-based) the bumpless match could not be made for.
    pub fn unmatched(&self) -> [bool; 3] {
        self.unmatched
    }

    /// This period's output `v` with `old` going out and `new` coming in, for error `e` (and
    /// `e_prev`, the error of the period before) and reference acceleration `ddr`; and
    /// whether the take-over is complete (`old` is then no longer needed). The torque is
    /// `new.torque(q, dq, v)`.
    pub fn step(
        &mut self,
        old: &mut Controller,
        new: &mut Controller,
        e_prev: &Vector3<f64>,
        e: &Vector3<f64>,
        ddr: &Vector3<f64>,
    ) -> (Vector3<f64>, bool) {
        let first = self.periods == 0;
        self.periods += 1;
        if first {
            match self.transfer {
                Transfer::Plain => new.reset(),
                _ => new.settle(e_prev),
            }
        }
        let v_new = new.output(e, ddr);
        match self.transfer {
            Transfer::Plain => (v_new, true),
            Transfer::Bumpless => {
                let v_old = old.output(e, ddr);
                let matched = new.shift(&(v_old - v_new));
                self.unmatched = matched.map(|m| !m);
                // A joint that could not be matched gets its own output now rather than a
                // jump one period later.
                let v = Vector3::from_fn(|j, _| if matched[j] { v_old[j] } else { v_new[j] });
                (v, true)
            }
            Transfer::Ramp(n) => {
                let v_old = old.output(e, ddr);
                let n = n.max(1);
                let w = f64::from(self.periods.min(n)) / f64::from(n);
                (v_old + (v_new - v_old) * w, self.periods >= n)
            }
        }
    }
}
