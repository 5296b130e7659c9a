//! Trips and recovery (docs/safety.md): what the loop does when the far end is, or may have
//! been, at 0 V by itself — the backend reports a trip ([`ErrorKind::Tripped`]), or the tick
//! finds its previous write older than the far end's watchdog (its own stall) — under
//! `[backend] on_trip`:
//!
//! - `stop`: the safe state, a `fault` event naming the trip, the end of the run (exit 1);
//! - `recover`: the safe state, a `fault` event, then the backend re-runs its start-up while
//!   the loop writes nothing ([`LoopState::recovering_tick`]); when it is ready the
//!   actuator restarts from 0 V ([`Actuator::restart_from_zero`]: envelope and slew limiter
//!   both from 0 V) and a `recovered` event is logged. At most `max_recoveries` times; the
//!   next trip is a `recoveries_exhausted` fault and stops the run.
//!
//! Output never resumes with a step: nothing is written between the trip and the end of the
//! start-up, and the first write after it is the ramp's first value from 0 V.

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use crate::actuation::Actuator;
use crate::backend::{BackendError, DacBackend, ErrorKind, RecoveryPoll, TripCause};
use crate::config::OnTrip;
use crate::log::messages::{ActuationCommand, EventKind};
use crate::log::{EventDetail, FaultReason, Record};

use super::LoopExit;
use super::state::{LoopState, Tick};

/// What the loop does on a trip (from `[backend] on_trip`, `max_recoveries` and
/// `waveform.ramp_in_s`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TripPolicy {
    /// Stop or recover.
    pub on_trip: OnTrip,
    /// Recoveries allowed in one run.
    pub max_recoveries: u32,
    /// Length of the ramp in from 0 V after a recovery, ticks.
    pub resume_ramp_ticks: u64,
}

impl Default for TripPolicy {
    /// `stop`, 3 recoveries, no ramp.
    fn default() -> Self {
        Self {
            on_trip: OnTrip::Stop,
            max_recoveries: crate::config::DEFAULT_MAX_RECOVERIES,
            resume_ramp_ticks: 0,
        }
    }
}

/// The loop's trip bookkeeping.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Supervision {
    /// The backend is re-running its start-up: nothing is written.
    recovering: bool,
    /// When the last write was handed to the backend (none yet, or since a recovery).
    last_write: Option<Instant>,
    /// Trips seen.
    pub(super) trips: u64,
    /// Recoveries completed.
    pub(super) recoveries: u64,
}

impl Supervision {
    /// Whether the backend is re-running its start-up.
    pub(super) fn is_recovering(&self) -> bool {
        self.recovering
    }

    /// The tick's own stall: the time since the previous write, when it exceeds the far
    /// end's watchdog (the far end may have dropped to 0 V meanwhile).
    pub(super) fn stalled(&self, watchdog: Option<Duration>, now: Instant) -> Option<Duration> {
        let gap = now.saturating_duration_since(self.last_write?);
        (gap > watchdog?).then_some(gap)
    }

    /// A write was handed to the backend at `at`.
    pub(super) fn wrote(&mut self, at: Instant) {
        self.last_write = Some(at);
    }
}

/// The trip error for a stall the tick found itself (before writing anything).
pub(super) fn stall_error<B: DacBackend + ?Sized>(
    backend: &B,
    gap: Duration,
    watchdog: Duration,
) -> BackendError {
    BackendError::tripped(
        backend.kind(),
        TripCause::Stall,
        format!(
            "the tick's previous write was {} ms ago, longer than the far end's watchdog \
             ({} ms): nothing is written until the start-up is run again",
            gap.as_millis(),
            watchdog.as_millis()
        ),
    )
}

impl LoopState<'_> {
    /// `/actuation/command` at 0 V for tick `t`: the output after a safe state, and while the
    /// backend re-runs its start-up (nothing is written then).
    pub(super) fn log_zero_command(&self, t: &Tick, actuator: &Actuator) {
        let phase_rad = actuator.waveform.phase_rad(t.tick, actuator.tick_rate_hz());
        let msg = ActuationCommand {
            t_s: t.t_s,
            phase_rad,
            amplitude_v: self.settings.amplitude_v,
            envelope: 0.0,
            raw_v: [0.0; 3],
            out_v: [0.0; 3],
            clamped: [false; 3],
            slew_limited: [false; 3],
        };
        self.logger.send(Record::command(t.log_time_ns, msg));
    }

    /// A trip (the write's error is [`ErrorKind::Tripped`]): the safe state, the `fault`
    /// event, then stop or recover as the policy says.
    pub(super) fn trip<B: DacBackend + ?Sized>(
        &mut self,
        t: &Tick,
        backend: &mut B,
        actuator: &mut Actuator,
        error: BackendError,
    ) -> ControlFlow<LoopExit> {
        debug_assert_eq!(error.kind, ErrorKind::Tripped);
        self.supervision.trips += 1;
        let safe_state_ok = backend.safe_state().is_ok();
        let fault = |reason| EventDetail::Fault {
            channel: None,
            reason,
        };
        let reason = FaultReason::from_error(&error);
        self.logger
            .event(t.log_time_ns, t.t_s, EventKind::Fault, fault(reason));
        self.report.last_tick = t.tick;
        if safe_state_ok {
            self.report.last_out_v = [0.0; 3];
            self.log_zero_command(t, actuator);
        }
        let policy = self.settings.trip;
        let left = u64::from(policy.max_recoveries).saturating_sub(self.supervision.recoveries);
        if policy.on_trip == OnTrip::Recover {
            if left == 0 {
                let detail = fault(FaultReason::RecoveriesExhausted);
                self.logger
                    .event(t.log_time_ns, t.t_s, EventKind::Fault, detail);
            } else if safe_state_ok {
                match backend.begin_recovery() {
                    Ok(()) => {
                        actuator.restart_from_zero(t.tick, policy.resume_ramp_ticks);
                        self.supervision.recovering = true;
                        self.supervision.last_write = None;
                        return ControlFlow::Continue(());
                    }
                    Err(e) => {
                        let detail = fault(FaultReason::from_error(&e));
                        self.logger
                            .event(t.log_time_ns, t.t_s, EventKind::Fault, detail);
                    }
                }
            }
        }
        ControlFlow::Break(LoopExit::Fault {
            error,
            safe_state_ok,
        })
    }

    /// A tick while the backend re-runs its start-up: nothing is written; a signal or the
    /// `--duration` stop ends the run at once (the output is at 0 V already). `Continue`
    /// with the backend ready: the tick goes on as a normal one, from 0 V.
    pub(super) fn recovering_tick<B: DacBackend + ?Sized>(
        &mut self,
        t: &Tick,
        backend: &mut B,
        actuator: &mut Actuator,
        (signals, stop_due): (u32, bool),
    ) -> ControlFlow<LoopExit, bool> {
        if signals > 0 || stop_due || actuator.is_finished(t.tick) {
            self.report.last_tick = t.tick;
            return ControlFlow::Break(LoopExit::finished(signals > 0, signals));
        }
        match backend.poll_recovery() {
            RecoveryPoll::Pending => {
                self.log_zero_command(t, actuator);
                self.report.last_tick = t.tick;
                ControlFlow::Continue(false)
            }
            RecoveryPoll::Ready => {
                self.supervision.recovering = false;
                self.supervision.recoveries += 1;
                actuator.restart_from_zero(t.tick, self.settings.trip.resume_ramp_ticks);
                let n = self.supervision.recoveries;
                self.logger.event(
                    t.log_time_ns,
                    t.t_s,
                    EventKind::Recovered,
                    EventDetail::Count { n },
                );
                ControlFlow::Continue(true)
            }
            RecoveryPoll::Failed(error) => {
                self.supervision.recovering = false;
                let safe_state_ok = backend.safe_state().is_ok();
                let detail = EventDetail::Fault {
                    channel: None,
                    reason: FaultReason::from_error(&error),
                };
                self.logger
                    .event(t.log_time_ns, t.t_s, EventKind::Fault, detail);
                self.report.last_tick = t.tick;
                if safe_state_ok {
                    self.log_zero_command(t, actuator);
                }
                ControlFlow::Break(LoopExit::Fault {
                    error,
                    safe_state_ok,
                })
            }
        }
    }
}
