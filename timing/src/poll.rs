//! How a loop waits for a message that comes once a period without spinning unbounded under
//! SCHED_FIFO (the kernel throttles a spinning real-time thread: a ~50 ms stall a second). The
//! daemon waits for joint states with it, and `fofpidctl bench`'s raw iceoryx2 floor echoes
//! with the same policy, so the two differ only by the daemon's own work.

/// How the loop waits while no new state has come.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wait {
    /// Busy-poll once more.
    Spin,
    /// Sleep until this CLOCK_MONOTONIC time, then poll.
    SleepUntil(u64),
}

/// plant-sim's wait for the torque answering a state it published (lockstep): spin this long
/// after the publish, ns (the answer usually comes within it) ...
pub const TORQUE_SPIN_NS: u64 = 300_000;
/// ... then look again after sleeps of this long, ns.
pub const TORQUE_POLL_NS: u64 = 20_000;
/// fofpidd's default spin after each cycle, µs (its `spin_us`).
pub const SPIN_AFTER_CYCLE_US: u64 = 300;

/// Bounded spinning while waiting for a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StatePoller {
    /// Spin this long after each cycle (or after the wait began), ns.
    pub spin_ns: u64,
    /// Start spinning this long before the next state is expected, ns.
    pub lead_ns: u64,
    /// Keep spinning this long after the expected arrival, ns.
    pub window_ns: u64,
    /// Longest sleep towards the window, ns.
    pub max_sleep_ns: u64,
    /// Poll interval outside any window, ns.
    pub poll_ns: u64,
}

impl StatePoller {
    pub fn new(spin_ns: u64) -> Self {
        StatePoller {
            spin_ns,
            lead_ns: 60_000,
            window_ns: 150_000,
            max_sleep_ns: 250_000,
            poll_ns: 20_000,
        }
    }

    /// How to wait at `now`, with the spin-after-cycle phase ending at `spin_until` and the
    /// next state expected at `expected` (one period after the last one's publish) if known.
    pub fn wait(&self, now: u64, spin_until: u64, expected: Option<u64>) -> Wait {
        let in_window =
            expected.is_some_and(|e| now + self.lead_ns >= e && now <= e + self.window_ns);
        if now < spin_until || in_window {
            return Wait::Spin;
        }
        match expected {
            // Sleep to the window's start if it is near.
            Some(e) if e > now + self.lead_ns => {
                Wait::SleepUntil((e - self.lead_ns).min(now + self.max_sleep_ns))
            }
            _ => Wait::SleepUntil(now + self.poll_ns),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 1_000_000;

    #[test]
    fn poller_spins_after_a_cycle_and_around_the_expected_state() {
        let p = StatePoller::new(300_000);
        let cycle_end = 1_000_000;
        let expected = Some(cycle_end + P);
        // Right after the cycle.
        assert_eq!(
            p.wait(cycle_end + 1, cycle_end + 300_000, expected),
            Wait::Spin
        );
        // Between: sleep towards the window, at most 250 µs at a time.
        assert_eq!(
            p.wait(cycle_end + 400_000, cycle_end + 300_000, expected),
            Wait::SleepUntil(cycle_end + 650_000)
        );
        assert_eq!(
            p.wait(cycle_end + 800_000, cycle_end + 300_000, expected),
            Wait::SleepUntil(cycle_end + P - 60_000)
        );
        // In the window: spin, from 60 µs before to 150 µs after the expected arrival.
        for dt in [P - 60_000, P, P + 150_000] {
            assert_eq!(
                p.wait(cycle_end + dt, cycle_end + 300_000, expected),
                Wait::Spin,
                "{dt}"
            );
        }
        // Past the window, the state is late: poll every 20 µs, never spin unbounded.
        let now = cycle_end + P + 150_001;
        assert_eq!(
            p.wait(now, cycle_end + 300_000, expected),
            Wait::SleepUntil(now + 20_000)
        );
        // Nothing expected yet (first state of a run): spin, then poll.
        assert_eq!(p.wait(10, 300_000, None), Wait::Spin);
        assert_eq!(p.wait(400_000, 300_000, None), Wait::SleepUntil(420_000));
    }
}
