//! Trips: the far end is, or may have been, at 0 V by itself — or no longer applies what the
//! controller sends. A trip is a [`BackendError`] of kind [`ErrorKind::Tripped`] whose source
//! is a [`Trip`] naming its [`TripCause`]; the loop then applies `[backend] on_trip` (stop,
//! or recover: re-run the start-up and ramp in from 0 V).
//!
//! What a trip looks like, per backend (docs/safety.md):
//!
//! | cause | serial | CANopen (`slcan`, `can`) |
//! |---|---|---|
//! | [`Stall`](TripCause::Stall) | no heartbeat sent for about the bridge's watchdog | no heartbeat sent for about the module's consumer time |
//! | [`FarEndWatchdog`](TripCause::FarEndWatchdog) | NACK "watchdog tripped" | — |
//! | [`FarEndSafe`](TripCause::FarEndSafe) | HEARTBEAT state safe, or a SET acknowledged "safe" | — |
//! | [`FarEndReset`](TripCause::FarEndReset) | NACK "busy / not initialised" | boot-up message |
//! | [`ModuleState`](TripCause::ModuleState) | — | heartbeat state other than operational |
//! | [`ModuleHeartbeatLost`](TripCause::ModuleHeartbeatLost) | — | no module heartbeat for the silence timeout |
//! | [`Emcy`](TripCause::Emcy) | — | any EMCY but "error reset" |
//! | [`ReadbackMismatch`](TripCause::ReadbackMismatch) | — | TPDO2 echo off by more than one code |
//! | [`ReadbackLost`](TripCause::ReadbackLost) | — | no TPDO2 echo for the silence timeout |

use std::fmt;
use std::time::Duration;

use super::{BackendError, ErrorKind};
use crate::backend::BackendKind;

/// Why the backend tripped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum TripCause {
    /// The controller itself stalled (its heartbeat stopped) for about the far end's
    /// watchdog: the far end may have gone to 0 V.
    Stall,
    /// The far end's watchdog tripped (serial NACK "watchdog tripped").
    FarEndWatchdog,
    /// The far end says it is in its safe state (serial HEARTBEAT safe, a SET acknowledged
    /// "safe").
    FarEndSafe,
    /// The far end was reset and lost its start-up configuration (CANopen boot-up, serial
    /// NACK "not initialised").
    FarEndReset,
    /// The module's heartbeat reports a state other than operational.
    ModuleState,
    /// The module's heartbeat stopped.
    ModuleHeartbeatLost,
    /// The module sent an emergency message.
    Emcy,
    /// The module's readback differs from every code set recently sent.
    ReadbackMismatch,
    /// The module stopped echoing the codes it applied.
    ReadbackLost,
}

impl TripCause {
    /// Every cause, in declaration order.
    pub const ALL: [TripCause; 9] = [
        TripCause::Stall,
        TripCause::FarEndWatchdog,
        TripCause::FarEndSafe,
        TripCause::FarEndReset,
        TripCause::ModuleState,
        TripCause::ModuleHeartbeatLost,
        TripCause::Emcy,
        TripCause::ReadbackMismatch,
        TripCause::ReadbackLost,
    ];

    /// Stable lower-case name used in logs.
    pub fn as_str(self) -> &'static str {
        match self {
            TripCause::Stall => "stall",
            TripCause::FarEndWatchdog => "far_end_watchdog",
            TripCause::FarEndSafe => "far_end_safe",
            TripCause::FarEndReset => "far_end_reset",
            TripCause::ModuleState => "module_state",
            TripCause::ModuleHeartbeatLost => "module_heartbeat_lost",
            TripCause::Emcy => "emcy",
            TripCause::ReadbackMismatch => "readback_mismatch",
            TripCause::ReadbackLost => "readback_lost",
        }
    }

    /// A small non-zero code for an atomic (0 = none).
    pub(crate) fn code(self) -> u8 {
        Self::ALL
            .iter()
            .position(|c| *c == self)
            .map_or(0, |i| i as u8 + 1)
    }

    /// The cause of [`code`](Self::code).
    pub(crate) fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code).checked_sub(1)?).copied()
    }
}

impl fmt::Display for TripCause {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The source of an [`ErrorKind::Tripped`] error: the cause and what was seen.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("trip {cause}: {detail}")]
pub struct Trip {
    /// Why.
    pub cause: TripCause,
    /// What was seen (codes, states, times).
    pub detail: String,
}

impl BackendError {
    /// A trip of `backend`.
    pub fn tripped(backend: BackendKind, cause: TripCause, detail: impl Into<String>) -> Self {
        BackendError::new(
            ErrorKind::Tripped,
            backend,
            Trip {
                cause,
                detail: detail.into(),
            },
        )
    }

    /// The trip's cause, when this error is a trip.
    pub fn trip_cause(&self) -> Option<TripCause> {
        if self.kind != ErrorKind::Tripped {
            return None;
        }
        self.source.downcast_ref::<Trip>().map(|t| t.cause)
    }
}

/// Where a recovery ([`DacBackend::begin_recovery`](super::DacBackend::begin_recovery))
/// stands.
#[derive(Debug)]
pub enum RecoveryPoll {
    /// The start-up is still running.
    Pending,
    /// The far end is up again and at 0 V: output may resume, ramping in from 0 V.
    Ready,
    /// The start-up failed: the run must stop.
    Failed(BackendError),
}

/// The far end's silence timeout for a heartbeat period: how long a module heartbeat or a
/// readback echo may be missing before it is a trip — 5 periods, at least 250 ms, like the
/// acknowledgement timeout (this VM stalls for up to ~300 ms).
pub fn silence_timeout(heartbeat_ms: u32) -> Duration {
    Duration::from_millis(u64::from(heartbeat_ms.saturating_mul(5)).max(250))
}

/// The far end's own watchdog for a heartbeat period: 2 periods (the CANopen consumer
/// heartbeat time, the serial bridge's frame timeout).
pub fn far_end_watchdog(heartbeat_ms: u32) -> Duration {
    Duration::from_millis(u64::from(heartbeat_ms.saturating_mul(2)))
}

/// The longest gap between two heartbeats the controller sends before it calls itself
/// stalled: the far end's watchdog. (A gap just under it that still trips the far end, the
/// frame being late on its way, is reported by the far end itself — NACK, HEARTBEAT safe,
/// EMCY, a pre-operational heartbeat — and the far end holds 0 V until the start-up is run
/// again, so it can never step.)
pub fn stall_limit(heartbeat_ms: u32) -> Duration {
    far_end_watchdog(heartbeat_ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn causes_round_trip_their_codes() {
        for c in TripCause::ALL {
            assert_eq!(TripCause::from_code(c.code()), Some(c));
        }
        assert_eq!(TripCause::from_code(0), None);
        assert_eq!(TripCause::from_code(200), None);
    }

    #[test]
    fn trip_errors_carry_their_cause() {
        let e = BackendError::tripped(BackendKind::Slcan, TripCause::Emcy, "EMCY 0x8130");
        assert_eq!(e.kind, ErrorKind::Tripped);
        assert_eq!(e.trip_cause(), Some(TripCause::Emcy));
        assert_eq!(
            e.to_string(),
            "tripped error in backend slcan: trip emcy: EMCY 0x8130"
        );
        let other = BackendError::new(ErrorKind::Timeout, BackendKind::Slcan, "x");
        assert_eq!(other.trip_cause(), None);
    }

    #[test]
    fn timeouts() {
        assert_eq!(far_end_watchdog(100), Duration::from_millis(200));
        assert_eq!(stall_limit(100), Duration::from_millis(200));
        assert_eq!(silence_timeout(100), Duration::from_millis(500));
        assert_eq!(silence_timeout(10), Duration::from_millis(250));
    }
}
