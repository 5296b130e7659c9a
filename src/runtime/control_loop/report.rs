//! What a run of the loop did: how it ended and its counters.

use crate::backend::BackendError;

use crate::runtime::TimingSummary;

/// How the loop ended.
#[derive(Debug)]
pub enum LoopExit {
    /// The run completed (ramped out to 0 V).
    Completed,
    /// Stopped by signals: 1 = soft stop completed, 2+ = 0 V at once.
    Stopped {
        /// Signals received.
        signals: u32,
    },
    /// The servo had no measured sample for `feedback_abort_ms`: soft stop to 0 V (a
    /// runtime failure, exit 1).
    FeedbackLost {
        /// The silence when the stop began, ms.
        silent_ms: f64,
    },
    /// A backend error after the retry policy, or a trip that was not (or could no longer
    /// be) recovered; the safe state was attempted.
    Fault {
        /// The error.
        error: BackendError,
        /// Whether the safe state (0 V) was accepted.
        safe_state_ok: bool,
    },
}

impl LoopExit {
    /// The exit of a run whose envelope finished at 0 V: `Stopped` if a signal started the
    /// soft stop, `Completed` otherwise (also when `--duration` did).
    pub(super) fn finished(stop_requested: bool, signals: u32) -> Self {
        if stop_requested && signals > 0 {
            LoopExit::Stopped { signals }
        } else {
            LoopExit::Completed
        }
    }
}

/// What a run did.
#[derive(Debug)]
pub struct LoopReport {
    /// How it ended.
    pub exit: LoopExit,
    /// Timing statistics.
    pub timing: TimingSummary,
    /// The last tick run.
    pub last_tick: u64,
    /// The last voltages written.
    pub last_out_v: [f64; 3],
    /// Snap-throughs seen.
    pub snaps: u64,
    /// Ticks with a clamp active, per channel.
    pub clamped_ticks: [u64; 3],
    /// Ticks with the slew limit active, per channel.
    pub slew_limited_ticks: [u64; 3],
    /// Non-finite commands replaced by 0 V.
    pub nonfinite_commands: u64,
    /// The log failed during the run (write error, full disk): the loop stopped softly; the
    /// run is a failure whatever [`exit`](Self::exit) says.
    pub log_failed: bool,
    /// What the servo did (runs with `[servo]`).
    pub servo: Option<crate::control::ServoReport>,
    /// Trips of the far end (backend reports and the tick's own stalls).
    pub trips: u64,
    /// Recoveries completed (`on_trip = "recover"`).
    pub recoveries: u64,
}
