//! systemd notification: READY once the process serves, WATCHDOG pings while it is healthy.
//! Outside systemd (no NOTIFY_SOCKET) every call is a no-op.

use std::time::{Duration, Instant};

/// Sends READY=1 with a status line.
pub fn ready(status: &str) {
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready, sd_notify::NotifyState::Status(status)]);
}

/// Sends STOPPING=1.
pub fn stopping() {
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
}

/// Pings the watchdog at half its period, when the unit has one.
#[derive(Debug)]
pub struct Watchdog {
    every: Option<Duration>,
    last: Instant,
}

/// A watchdog period as systemd takes it (µs, at most u32::MAX).
fn usec(d: Duration) -> u32 {
    d.as_micros().min(u32::MAX as u128) as u32
}

impl Watchdog {
    /// Reads WATCHDOG_USEC from the environment.
    pub fn from_env() -> Self {
        let every = sd_notify::watchdog_enabled().map(|d| d / 2);
        Self { every, last: Instant::now() }
    }

    /// Before a step known to block the loop for up to `bound` (a bus reconfiguration):
    /// pings now and gives systemd that long before the next ping is due.
    pub fn allow(&mut self, bound: Duration) {
        if self.every.is_some() {
            let _ = sd_notify::notify(&[
                sd_notify::NotifyState::Watchdog,
                sd_notify::NotifyState::WatchdogUsec(usec(bound)),
            ]);
            self.last = Instant::now();
        }
    }

    /// After such a step: the unit's own period again, from a ping now.
    pub fn restore(&mut self) {
        if let Some(every) = self.every {
            let _ = sd_notify::notify(&[
                sd_notify::NotifyState::WatchdogUsec(usec(2 * every)),
                sd_notify::NotifyState::Watchdog,
            ]);
            self.last = Instant::now();
        }
    }

    /// Call from the loop whenever it made progress; pings when due.
    pub fn kick(&mut self) {
        if let Some(every) = self.every
            && self.last.elapsed() >= every
        {
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
            self.last = Instant::now();
        }
    }
}
