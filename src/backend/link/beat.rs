//! The I/O thread's watch on its own heartbeat: a gap between two heartbeats longer than
//! the far end's watchdog means the far end may have dropped to 0 V — a
//! [`TripCause::Stall`] before anything else is sent.

use std::time::{Duration, Instant};

use crate::backend::BackendKind;
use crate::backend::trip::stall_limit;
use crate::backend::{BackendError, TripCause};

/// The I/O thread's watch on its own heartbeat: the time of the last one sent, and the
/// longest gap the far end's watchdog tolerates ([`stall_limit`]).
#[derive(Debug, Clone, Copy)]
pub struct BeatWatch {
    last: Instant,
    limit: Duration,
}

impl BeatWatch {
    /// A watch for a heartbeat period of `heartbeat_ms`, starting now.
    pub fn new(heartbeat_ms: u32) -> Self {
        Self {
            last: Instant::now(),
            limit: stall_limit(heartbeat_ms),
        }
    }

    /// A heartbeat went out (or the count restarts: start-up) at `now`.
    pub fn beat(&mut self, now: Instant) {
        self.last = now;
    }

    /// The gap since the last heartbeat if it exceeds the limit at `now`.
    pub fn overdue(&self, now: Instant) -> Option<Duration> {
        let gap = now.saturating_duration_since(self.last);
        (gap > self.limit).then_some(gap)
    }

    /// The stall trip for a gap found by [`overdue`](Self::overdue).
    pub fn trip(&self, backend: BackendKind, gap: Duration) -> BackendError {
        BackendError::tripped(
            backend,
            TripCause::Stall,
            format!(
                "no heartbeat sent for {} ms (limit {} ms: the far end's watchdog may have \
                 tripped); nothing more is sent until the start-up is run again",
                gap.as_millis(),
                self.limit.as_millis()
            ),
        )
    }
}
