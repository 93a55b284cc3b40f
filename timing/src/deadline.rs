//! The deadline on a peer's messages, one policy for both sides of the loop: fofpidd's
//! deadline on fresh joint states and plant-sim's on torques are both a [`PeerDeadline`].
//!
//! Waiting is counted as the waiting loop observed it, each look adding at most
//! [`MAX_GAP_NS`], so the watcher's own stalls (descheduling, a VM pause) do not count against
//! the peer; a clocked loop (a timer tick, a free-running plant period) that finds nothing
//! counts one period per tick instead. Pure: every call takes the time as an argument, so the
//! policy is unit-tested on made-up times.

/// The most one look adds to the waiting, ns: a look after a longer gap was the watcher's
/// own stall, not the peer's silence.
pub const MAX_GAP_NS: u64 = 500_000;

/// Which deadline passed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expired {
    /// Nothing has come since the watch started (the first deadline applies).
    First,
    /// Nothing has come since the last message.
    Later,
}

/// Counts waiting for a peer's next message against a deadline (`first_ns` until the first
/// message came, `deadline_ns` after it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PeerDeadline {
    deadline_ns: u64,
    first_ns: u64,
    waited_ns: u64,
    last_look: Option<u64>,
    heard: bool,
}

impl PeerDeadline {
    pub fn new(deadline_ns: u64, first_ns: u64) -> Self {
        PeerDeadline {
            deadline_ns,
            first_ns,
            waited_ns: 0,
            last_look: None,
            heard: false,
        }
    }

    /// The waiting starts at `now` (e.g. a state was published and its torque is awaited),
    /// without a message having come.
    pub fn start(&mut self, now: u64) {
        self.waited_ns = 0;
        self.last_look = Some(now);
    }

    /// A message came at `now`: the waiting starts again, and the later deadline applies.
    pub fn heard(&mut self, now: u64) {
        self.heard = true;
        self.start(now);
    }

    /// The loop looked at `now` and found nothing: the time since its last look, at most
    /// [`MAX_GAP_NS`], is waiting.
    pub fn looked(&mut self, now: u64) {
        if let Some(t) = self.last_look {
            self.waited_ns += now.saturating_sub(t).min(MAX_GAP_NS);
        }
        self.last_look = Some(now);
    }

    /// A clocked tick of `period_ns` found nothing: one period of waiting.
    pub fn missed_tick(&mut self, now: u64, period_ns: u64) {
        self.waited_ns += period_ns;
        self.last_look = Some(now);
    }

    /// Waiting counted so far, ns.
    pub fn waited_ns(&self) -> u64 {
        self.waited_ns
    }

    /// Whether a message has come since the watch was made.
    pub fn has_heard(&self) -> bool {
        self.heard
    }

    /// The deadline in force, ns.
    pub fn deadline_ns(&self) -> u64 {
        if self.heard {
            self.deadline_ns
        } else {
            self.first_ns
        }
    }

    /// Whether the deadline in force has passed, and which one.
    pub fn expired(&self) -> Option<Expired> {
        (self.waited_ns >= self.deadline_ns()).then_some(if self.heard {
            Expired::Later
        } else {
            Expired::First
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 1_000_000;

    #[test]
    fn expires_after_the_deadline_of_observed_waiting() {
        let mut w = PeerDeadline::new(3 * P, 1_000 * P);
        // Before the first message, the longer deadline applies.
        w.looked(0);
        w.looked(400_000);
        assert_eq!(w.expired(), None);
        assert_eq!(w.deadline_ns(), 1_000 * P);
        w.heard(P);
        assert!(w.has_heard());
        // Looks every 100 µs for 2.9 ms: not yet.
        for i in 1..=29 {
            w.looked(P + i * 100_000);
        }
        assert_eq!(w.expired(), None);
        w.looked(P + 3 * P);
        assert_eq!(w.expired(), Some(Expired::Later));
        assert_eq!(w.waited_ns(), 3 * P);
    }

    #[test]
    fn the_watchers_own_stall_does_not_count() {
        let mut w = PeerDeadline::new(3 * P, 3 * P);
        w.start(0);
        // Descheduled for 100 ms: that look counts MAX_GAP_NS only.
        w.looked(100 * P);
        assert_eq!(w.waited_ns(), MAX_GAP_NS);
        assert_eq!(w.expired(), None);
        w.heard(100 * P);
        assert_eq!(w.waited_ns(), 0);
    }

    #[test]
    fn clocked_ticks_without_a_message_count_one_period_each() {
        let mut w = PeerDeadline::new(3 * P, 3 * P);
        w.heard(0);
        w.missed_tick(P, P);
        w.missed_tick(2 * P, P);
        assert_eq!(w.expired(), None);
        // However late the tick, it counts one period.
        w.missed_tick(50 * P, P);
        assert_eq!(w.expired(), Some(Expired::Later));
    }

    #[test]
    fn no_first_message_is_its_own_expiry() {
        let mut w = PeerDeadline::new(3 * P, 10 * P);
        for i in 0..=40 {
            w.looked(i * 250_000);
        }
        assert_eq!(w.expired(), Some(Expired::First));
        // `start` restarts the waiting but is not a message.
        w.start(20 * P);
        assert!(!w.has_heard() && w.expired().is_none());
    }
}
