//! The systemd notification protocol (`sd_notify(3)`): READY once the services are open and
//! real-time set-up is done, STATUS with the state, STOPPING on shutdown, and WATCHDOG at half
//! the watchdog interval, but only while the heartbeat it is given moves, so a stuck cycle
//! stops the pings and systemd restarts the service. Without `NOTIFY_SOCKET` every call does
//! nothing. `sd-notify` honours `WATCHDOG_PID`: a watchdog meant for another process is off.

use std::time::{Duration, Instant};

use sd_notify::NotifyState;

pub struct Notifier {
    watchdog: Option<Duration>,
    last_ping: Option<Instant>,
    last_beat: u64,
}

impl Notifier {
    /// Reads `NOTIFY_SOCKET`, `WATCHDOG_USEC` and `WATCHDOG_PID`.
    pub fn from_env() -> Self {
        Notifier {
            watchdog: sd_notify::watchdog_enabled(),
            last_ping: None,
            last_beat: u64::MAX,
        }
    }

    /// The watchdog interval systemd asked for, if any (and if meant for this process).
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    fn send(&self, states: &[NotifyState]) {
        if let Err(e) = sd_notify::notify(states) {
            tracing::warn!("sd_notify: {e}");
        }
    }

    pub fn ready(&self, status: &str) {
        self.send(&[NotifyState::Ready, NotifyState::Status(status)]);
    }

    pub fn status(&self, status: &str) {
        self.send(&[NotifyState::Status(status)]);
    }

    pub fn stopping(&self) {
        self.send(&[NotifyState::Stopping]);
    }

    /// Pings the watchdog if half its interval has passed and `heartbeat` moved since the
    /// last ping. Returns whether it pinged.
    pub fn tick(&mut self, heartbeat: u64) -> bool {
        let Some(interval) = self.watchdog else {
            return false;
        };
        let due = self.last_ping.is_none_or(|t| t.elapsed() >= interval / 2);
        if !due || heartbeat == self.last_beat {
            return false;
        }
        self.last_beat = heartbeat;
        self.last_ping = Some(Instant::now());
        self.send(&[NotifyState::Watchdog]);
        true
    }
}
