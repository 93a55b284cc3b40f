//! What starts a cycle, as policy apart from the loop: pure types that take the time as an
//! argument and answer with a decision, so their behaviour is unit-tested on made-up times.
//!
//! - [`TimerTrigger`]: absolute deadlines, one period apart, phased after the plant's publish;
//!   a late cycle skips the ticks it missed (counted as overruns) instead of bursting.
//! - [`StatePoller`] (in `timing`, shared with the benchmark's transport floor): how to wait
//!   for the next joint state without spinning unbounded under SCHED_FIFO: spin for a while
//!   after a cycle and in a short window around the expected arrival, sleep otherwise.
//! - [`StateWatch`]: the deadline on fresh joint states ([`PeerDeadline`], plant-sim's too).

use arm::PERIOD_NS;
use shm_schema::Cause;
pub use timing::poll::{StatePoller, Wait};
use timing::{Expired, PeerDeadline};

/// Absolute-deadline timer for free coupling.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TimerTrigger {
    /// Delay of the deadline after the plant's publish of a state, ns.
    phase_ns: u64,
    next: Option<u64>,
}

impl TimerTrigger {
    pub fn new(phase_ns: u64) -> Self {
        TimerTrigger {
            phase_ns,
            next: None,
        }
    }

    /// The next deadline; `None` until the first state of the run has armed the timer.
    pub fn deadline(&self) -> Option<u64> {
        self.next
    }

    /// Arms the timer from the first state of a run: the first deadline is one period after
    /// that state's publish, plus the phase, when the plant's next state is well in.
    pub fn arm(&mut self, state_publish_ns: u64) {
        self.next = Some(state_publish_ns + self.phase_ns + PERIOD_NS);
    }

    /// After the cycle of the current deadline, finished at `now`: moves to the next deadline,
    /// skipping every tick already missed. Returns the number of ticks skipped.
    pub fn advance(&mut self, now: u64) -> u64 {
        let Some(deadline) = self.next else {
            return 0;
        };
        let mut next = deadline + PERIOD_NS;
        let mut missed = 0;
        if now > next {
            missed = (now - next) / PERIOD_NS + 1;
            next += missed * PERIOD_NS;
        }
        self.next = Some(next);
        missed
    }
}

/// The deadline on fresh joint states: a run faults when no fresh state (its sequence number
/// above the last one) came for `deadline_ns` of waiting, or the first one for
/// `first_deadline_ns`. The counting is [`PeerDeadline`]'s, the same policy plant-sim keeps
/// on torques; this adds what makes a state fresh and when the last one was published.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateWatch {
    deadline: PeerDeadline,
    last_seq: Option<u64>,
    /// Publish time of the last fresh state.
    last_fresh_ns: u64,
}

impl StateWatch {
    pub fn new(deadline_ns: u64, first_deadline_ns: u64) -> Self {
        StateWatch {
            deadline: PeerDeadline::new(deadline_ns, first_deadline_ns),
            last_seq: None,
            last_fresh_ns: 0,
        }
    }

    /// Whether a state with sequence number `seq` is fresh (newer than the last fresh one).
    pub fn is_fresh(&self, seq: u64) -> bool {
        self.last_seq.is_none_or(|l| seq > l)
    }

    /// A fresh state came at `now`: the wait starts again.
    pub fn fresh(&mut self, seq: u64, publish_ns: u64, now: u64) {
        self.last_seq = Some(seq);
        self.last_fresh_ns = publish_ns;
        self.deadline.heard(now);
    }

    /// The loop looked at `now` and found nothing fresh.
    pub fn observe(&mut self, now: u64) {
        self.deadline.looked(now);
    }

    /// A timer tick found nothing fresh: one period of waiting.
    pub fn stale_tick(&mut self, now: u64) {
        self.deadline.missed_tick(now, PERIOD_NS);
    }

    /// Waiting counted so far, ns.
    pub fn waited_ns(&self) -> u64 {
        self.deadline.waited_ns()
    }

    pub fn last_fresh_ns(&self) -> u64 {
        self.last_fresh_ns
    }

    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    /// Whether the deadline has passed, and which one.
    pub fn expired(&self) -> Option<Cause> {
        self.deadline.expired().map(|e| match e {
            Expired::First => Cause::FirstStateTimeout,
            Expired::Later => Cause::StateTimeout,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = PERIOD_NS;

    #[test]
    fn watch_expires_after_the_deadline_of_observed_waiting() {
        let mut w = StateWatch::new(3 * P, 1_000 * P);
        // Before the first state, the longer deadline applies.
        w.observe(0);
        w.observe(400_000);
        assert_eq!(w.expired(), None);
        w.fresh(0, 900_000, 1_000_000);
        assert!(!w.is_fresh(0) && w.is_fresh(1));
        // Polls every 100 µs for 2.9 ms: not yet.
        for i in 1..=29 {
            w.observe(1_000_000 + i * 100_000);
        }
        assert_eq!(w.expired(), None);
        w.observe(1_000_000 + 3_000_000);
        assert_eq!(w.expired(), Some(Cause::StateTimeout));
        assert_eq!(w.waited_ns(), 3 * P);
    }

    #[test]
    fn the_watchers_own_stall_does_not_count() {
        let mut w = StateWatch::new(3 * P, 1_000 * P);
        w.fresh(0, 0, 0);
        // The daemon was descheduled for 100 ms: that look counts 0.5 ms only.
        w.observe(100 * P);
        assert_eq!(w.waited_ns(), 500_000);
        assert_eq!(w.expired(), None);
        // A fresh state resets the wait.
        w.fresh(1, 100 * P, 100 * P);
        assert_eq!(w.waited_ns(), 0);
    }

    #[test]
    fn timer_ticks_without_a_fresh_state_count_one_period_each() {
        let mut w = StateWatch::new(3 * P, 1_000 * P);
        w.fresh(5, 0, 0);
        w.stale_tick(P);
        w.stale_tick(2 * P);
        assert_eq!(w.expired(), None);
        w.stale_tick(50 * P);
        assert_eq!(w.expired(), Some(Cause::StateTimeout));
    }

    #[test]
    fn no_first_state_is_its_own_cause() {
        let mut w = StateWatch::new(3 * P, 10 * P);
        for i in 0..=40 {
            w.observe(i * 250_000);
        }
        assert_eq!(w.expired(), Some(Cause::FirstStateTimeout));
    }

    #[test]
    fn timer_is_armed_by_the_first_state_and_keeps_the_phase() {
        let mut t = TimerTrigger::new(500_000);
        assert_eq!(t.deadline(), None);
        assert_eq!(t.advance(123), 0, "an unarmed timer does nothing");
        t.arm(10 * P);
        assert_eq!(t.deadline(), Some(11 * P + 500_000));
        // On time: next deadline one period later, nothing skipped.
        assert_eq!(t.advance(11 * P + 520_000), 0);
        assert_eq!(t.deadline(), Some(12 * P + 500_000));
    }

    #[test]
    fn a_late_cycle_skips_the_missed_ticks() {
        let mut t = TimerTrigger::new(500_000);
        t.arm(0);
        let d = t.deadline().unwrap();
        // Finished 2.3 periods after its deadline: ticks d+P and d+2P are gone.
        assert_eq!(t.advance(d + 2 * P + 300_000), 2);
        assert_eq!(t.deadline(), Some(d + 3 * P));
        // Finished exactly at the next deadline: not late.
        let d = t.deadline().unwrap();
        assert_eq!(t.advance(d + P), 0);
        assert_eq!(t.deadline(), Some(d + P));
    }
}
