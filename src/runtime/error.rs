//! Errors of the runtime module.

use nix::errno::Errno;

/// What can go wrong while setting up or running the fixed-rate loop.
///
/// Failing to obtain real-time privileges is *not* an error: see
/// [`RealtimeReport`](super::RealtimeReport), which records it and lets the run go on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RuntimeError {
    /// The tick rate is zero or too high to give a period of at least 1 ns.
    #[error("invalid tick rate {rate_hz} Hz: must be between 1 Hz and 2e9 Hz")]
    InvalidRate {
        /// The rate that was asked for.
        rate_hz: u32,
    },
    /// A tick period of 0 ns.
    #[error("invalid tick period {period_ns} ns: must be at least 1 ns")]
    InvalidPeriod {
        /// The period that was asked for.
        period_ns: u64,
    },
    /// A run duration that is not a finite, positive number of seconds.
    #[error("invalid duration {seconds} s: must be finite and > 0")]
    InvalidDuration {
        /// The duration that was asked for.
        seconds: f64,
    },
    /// Reading a system clock failed (only possible at construction).
    #[error("cannot read clock {clock}: {errno}")]
    Clock {
        /// Which clock (`CLOCK_MONOTONIC`, `CLOCK_REALTIME`).
        clock: &'static str,
        /// The error returned by `clock_gettime`.
        errno: Errno,
    },
    /// The tick thread could not be started.
    #[error("cannot spawn the tick thread: {0}")]
    Spawn(#[source] std::io::Error),
    /// The tick thread panicked; the message is the panic payload if it was a string.
    #[error("the tick thread panicked: {0}")]
    TickThreadPanicked(String),
}
