//! The loop's state between ticks, its start and its tear-down; the small pieces of
//! bookkeeping it is made of (log queue, log times, the chain's edge events).

use std::time::Instant;

use crate::actuation::ChainOutput;
use crate::backend::{BackendError, DacBackend};
use crate::log::messages::EventKind;
use crate::log::{EventDetail, FaultReason, LogSender, Record};
use crate::runtime::{
    Clock, RuntimeError, TickDecision, TickSchedule, TimingStats, period_ns_for_rate,
};

use super::supervision::Supervision;
use super::{LoopExit, LoopReport, LoopSettings};

/// The log queue as the tick sees it: absent, dropping when full, or (virtual time)
/// waiting for room.
pub(super) struct Logger<'a> {
    sender: Option<&'a LogSender>,
    blocking: bool,
}

impl Logger<'_> {
    #[inline]
    pub(super) fn send(&self, rec: Record) {
        if let Some(s) = self.sender {
            if self.blocking {
                s.send_blocking(rec);
            } else {
                s.send(rec);
            }
        }
    }

    #[inline]
    pub(super) fn event(&self, log_time_ns: u64, t_s: f64, kind: EventKind, detail: EventDetail) {
        self.send(Record::event(log_time_ns, t_s, kind, detail));
    }

    /// Whether the log writer failed (a write error or a full disk): one atomic load.
    #[inline]
    pub(super) fn failed(&self) -> bool {
        self.sender.is_some_and(LogSender::writer_failed)
    }

    /// A backend `fault` event (no channel): the trip's cause, or the error's kind.
    #[inline]
    pub(super) fn backend_fault(&self, log_time_ns: u64, t_s: f64, error: &BackendError) {
        let detail = EventDetail::Fault {
            channel: None,
            reason: FaultReason::from_error(error),
        };
        self.event(log_time_ns, t_s, EventKind::Fault, detail);
    }
}

/// MCAP log times: the clock's time plus its Unix-epoch offset when it has one (real
/// time), else the tick's nominal time since the start (virtual time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct LogTime {
    pub(super) epoch_offset_ns: Option<u64>,
    pub(super) period_ns: u64,
}

impl LogTime {
    /// The log time of tick `tick`, woken at `clock_ns` on the loop's clock.
    #[inline]
    pub(super) fn at(&self, clock_ns: u64, tick: u64) -> u64 {
        match self.epoch_offset_ns {
            Some(off) => off.saturating_add(clock_ns),
            None => tick.saturating_mul(self.period_ns),
        }
    }
}

/// The safety chain's flags over the run: ticks per flag, and an event on each clamp or
/// slew limit that starts (a rising edge) and on every non-finite command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) struct ChainTally {
    prev_clamped: [bool; 3],
    prev_slew: [bool; 3],
    pub(super) clamped_ticks: [u64; 3],
    pub(super) slew_limited_ticks: [u64; 3],
    pub(super) nonfinite_commands: u64,
}

impl ChainTally {
    /// Counts one tick's output and hands its events to `emit`, channel by channel.
    #[inline]
    pub(super) fn observe(
        &mut self,
        raw_v: [f64; 3],
        out: &ChainOutput,
        mut emit: impl FnMut(EventKind, EventDetail),
    ) {
        for ch in 0..3 {
            let channel = ch as u8;
            if out.nonfinite[ch] {
                self.nonfinite_commands += 1;
                let reason = FaultReason::NonfiniteCommand;
                let detail = EventDetail::Fault {
                    channel: Some(channel),
                    reason,
                };
                emit(EventKind::Fault, detail);
            }
            if out.clamped[ch] {
                self.clamped_ticks[ch] += 1;
                if !self.prev_clamped[ch] {
                    let raw_v = raw_v[ch];
                    emit(EventKind::Clamp, EventDetail::Clamp { channel, raw_v });
                }
            }
            if out.slew_limited[ch] {
                self.slew_limited_ticks[ch] += 1;
                if !self.prev_slew[ch] {
                    emit(EventKind::Slew, EventDetail::Slew { channel });
                }
            }
        }
        self.prev_clamped = out.clamped;
        self.prev_slew = out.slew_limited;
    }
}

/// One tick as scheduled: its number, its times and when its work began.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tick {
    pub(super) tick: u64,
    /// Run time τ = tick · Δτ, s.
    pub(super) t_s: f64,
    /// MCAP log time of the tick's records, ns.
    pub(super) log_time_ns: u64,
    pub(super) decision: TickDecision,
    pub(super) wake_ns: u64,
    pub(super) work_start: Instant,
}

/// Everything the loop carries from one tick to the next.
pub(super) struct LoopState<'a> {
    pub(super) settings: &'a LoopSettings,
    pub(super) logger: Logger<'a>,
    schedule: TickSchedule,
    pub(super) stats: TimingStats,
    log_time: LogTime,
    period_s: f64,
    pub(super) report: LoopReport,
    pub(super) chain: ChainTally,
    /// The soft stop has been requested (signal or `--duration`).
    pub(super) stop_requested: bool,
    pub(super) ramp_in_logged: bool,
    /// Waveform phase of the previous tick (a snap's phase is interpolated from it).
    pub(super) prev_phase: f64,
    /// The servo stopped the run for lost feedback (silence in ms).
    pub(super) feedback_abort: Option<f64>,
    /// Trips, recovery, the tick's own stall.
    pub(super) supervision: Supervision,
}

impl<'a> LoopState<'a> {
    /// The schedule (first deadline two periods ahead in real time, to settle), the
    /// statistics and the `start` event.
    pub(super) fn start<C: Clock + ?Sized>(
        clock: &mut C,
        log: Option<&'a LogSender>,
        settings: &'a LoopSettings,
        phase0_rad: f64,
    ) -> Result<Self, RuntimeError> {
        let period_ns = period_ns_for_rate(settings.rate_hz)?.period_ns;
        let lead_ns = if clock.is_virtual() { 0 } else { 2 * period_ns };
        let start_ns = clock.now_ns() + lead_ns;
        let schedule = TickSchedule::new(start_ns, period_ns, settings.overrun)?;
        let stats = TimingStats::new();
        let state = Self {
            settings,
            logger: Logger {
                sender: log,
                blocking: settings.blocking_log && clock.is_virtual(),
            },
            schedule,
            log_time: LogTime {
                epoch_offset_ns: clock.log_epoch_offset_ns(),
                period_ns,
            },
            period_s: period_ns as f64 * 1e-9,
            report: LoopReport {
                exit: LoopExit::Completed,
                timing: stats.summary(),
                last_tick: 0,
                last_out_v: [0.0; 3],
                snaps: 0,
                clamped_ticks: [0; 3],
                slew_limited_ticks: [0; 3],
                nonfinite_commands: 0,
                log_failed: false,
                servo: None,
                trips: 0,
                recoveries: 0,
            },
            stats,
            chain: ChainTally::default(),
            stop_requested: false,
            ramp_in_logged: false,
            prev_phase: phase0_rad,
            feedback_abort: None,
            supervision: Supervision::default(),
        };
        let lt = state.log_time.at(clock.now_ns(), 0);
        state
            .logger
            .event(lt, 0.0, EventKind::Start, EventDetail::None);
        Ok(state)
    }

    /// Sleeps to the next deadline (as the overrun policy decides it) and starts the tick.
    pub(super) fn wait_for_tick<C: Clock + ?Sized>(&mut self, clock: &mut C) -> Tick {
        let decision = self.schedule.next(clock.now_ns());
        self.stats.record_decision(&decision);
        clock.sleep_until_ns(decision.deadline_ns);
        let wake_ns = clock.now_ns();
        let work_start = Instant::now();
        let tick = decision.tick;
        Tick {
            tick,
            t_s: tick as f64 * self.period_s,
            log_time_ns: self.log_time.at(wake_ns, tick),
            decision,
            wake_ns,
            work_start,
        }
    }

    /// Tear-down: 0 V for good (unless a fault already tried), the `stop` event, the
    /// report.
    pub(super) fn finish<C: Clock + ?Sized, B: DacBackend + ?Sized>(
        mut self,
        clock: &mut C,
        backend: &mut B,
        exit: LoopExit,
    ) -> LoopReport {
        let tick = self.report.last_tick + 1;
        let t_s = tick as f64 * self.period_s;
        self.report.exit = exit;
        if !matches!(self.report.exit, LoopExit::Fault { .. }) {
            if let Err(error) = backend.safe_state() {
                let lt = self.log_time.at(clock.now_ns(), tick);
                self.logger.backend_fault(lt, t_s, &error);
                self.report.exit = LoopExit::Fault {
                    error,
                    safe_state_ok: false,
                };
            } else {
                self.report.last_out_v = [0.0; 3];
            }
        }
        let lt = self.log_time.at(clock.now_ns(), tick);
        self.logger
            .event(lt, t_s, EventKind::Stop, EventDetail::None);
        let chain = self.chain;
        self.report.clamped_ticks = chain.clamped_ticks;
        self.report.slew_limited_ticks = chain.slew_limited_ticks;
        self.report.nonfinite_commands = chain.nonfinite_commands;
        self.report.trips = self.supervision.trips;
        self.report.recoveries = self.supervision.recoveries;
        self.report.timing = self.stats.summary();
        self.report
    }
}
