//! CLOCK_MONOTONIC, the time base all three processes share, and absolute-deadline sleeps.

use std::cell::Cell;

/// CLOCK_MONOTONIC now, in ns.
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_ns` (`clock_nanosleep` with
/// TIMER_ABSTIME: no drift from relative sleeps, restarted after signals).
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            break;
        }
    }
}

/// Where cycle code reads the time: passed in, never read inside (copper-rs style), so the
/// same code runs on CLOCK_MONOTONIC in a process and on a [`FakeClock`] in a test.
pub trait Clock {
    fn now_ns(&self) -> u64;
}

/// CLOCK_MONOTONIC.
#[derive(Clone, Copy, Debug, Default)]
pub struct Monotonic;

impl Clock for Monotonic {
    #[inline]
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }
}

/// A clock that moves only when told to: each reading returns the current time and then
/// advances it by `step_ns`.
#[derive(Debug, Default)]
pub struct FakeClock {
    now: Cell<u64>,
    step: Cell<u64>,
}

impl FakeClock {
    pub fn new(start_ns: u64) -> Self {
        FakeClock {
            now: Cell::new(start_ns),
            step: Cell::new(0),
        }
    }
    /// Every later reading advances the clock by `step_ns` after returning.
    pub fn with_step(self, step_ns: u64) -> Self {
        self.step.set(step_ns);
        self
    }
    pub fn set(&self, ns: u64) {
        self.now.set(ns);
    }
    pub fn advance(&self, ns: u64) {
        self.now.set(self.now.get() + ns);
    }
}

impl Clock for FakeClock {
    fn now_ns(&self) -> u64 {
        let t = self.now.get();
        self.now.set(t + self.step.get());
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_reaches_deadline() {
        let start = monotonic_ns();
        let deadline = start + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
        // A deadline in the past returns at once.
        sleep_until_ns(start);
    }

    #[test]
    fn fake_clock_steps() {
        let c = FakeClock::new(10).with_step(5);
        assert_eq!((c.now_ns(), c.now_ns()), (10, 15));
        c.set(100);
        c.advance(1);
        assert_eq!(c.now_ns(), 101);
    }
}
