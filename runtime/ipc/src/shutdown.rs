//! SIGINT and SIGTERM as a flag loops poll: every wait in ravs is bounded (at most 100 ms), so
//! a process ends within that of a signal, with its ports dropped cleanly.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set once SIGINT or SIGTERM arrived.
#[derive(Clone, Debug)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// Installs the handlers (idempotent per process: each call adds its own flag).
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(signal, Arc::clone(&flag))?;
        }
        Ok(Self(flag))
    }

    /// Whether a termination signal arrived.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Asks the loops to end (as a signal would).
    pub fn request(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}
