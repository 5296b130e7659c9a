//! The fixed-rate control loop: every tick, the actuation chain's safe voltages go to the
//! backend, and the command, the shell state and the timing go to the log queue.
//!
//! The tick path allocates nothing and never blocks in real time: log records are plain
//! data pushed to a lock-free queue (a full queue is counted by the sender), events carry
//! structured details formatted by the writer thread. In virtual time the loop may wait for
//! the queue (nothing is lost; there is no deadline to miss).

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::Instant;

use crate::actuation::{Actuator, ChainOutput};
use crate::backend::{BackendError, BackendNotice, DacBackend, ErrorKind, Telemetry};
use crate::log::messages::{
    ActuationCommand, DacWrite, EventKind, LoopTiming, ShellMeasured, ShellState, WriteResult,
};
use crate::log::{EventDetail, FaultReason, LogSender, Record};

use super::{
    Clock, OverrunPolicy, RuntimeError, TickSchedule, TimingStats, TimingSummary,
    period_ns_for_rate,
};

/// How many times a `Timeout` write is retried within the tick before the safe state.
pub const WRITE_RETRIES: u32 = 2;

/// Signals received (SIGINT/SIGTERM), counted by whoever handles them.
#[derive(Debug, Clone, Default)]
pub struct StopSignal(Arc<AtomicU32>);

impl StopSignal {
    /// A fresh counter.
    pub fn new() -> Self {
        Self::default()
    }
    /// Records one signal.
    pub fn raise(&self) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }
    /// Signals so far.
    pub fn count(&self) -> u32 {
        self.0.load(Ordering::SeqCst)
    }
}

/// Progress published by the tick thread for a monitor (lock-free).
#[derive(Debug, Clone, Default)]
pub struct Progress {
    tick: Arc<AtomicU64>,
    theta_bits: Arc<AtomicU64>,
}

impl Progress {
    /// A fresh progress record.
    pub fn new() -> Self {
        Self::default()
    }
    /// The last tick run.
    pub fn tick(&self) -> u64 {
        self.tick.load(Ordering::Relaxed)
    }
    /// The last simulated θ (unwrapped), if any.
    pub fn theta(&self) -> f64 {
        f64::from_bits(self.theta_bits.load(Ordering::Relaxed))
    }
}

/// Loop settings (from the validated config and the command line).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// Tick rate, Hz.
    pub rate_hz: u32,
    /// Overrun policy.
    pub overrun: OverrunPolicy,
    /// Start the soft stop at this tick at the latest (`--duration`).
    pub stop_at_tick: Option<u64>,
    /// Amplitude V̄ (for the command log).
    pub amplitude_v: f64,
    /// Offset to add to the clock's ns for log times (Unix epoch in real time); `None` in
    /// virtual time (log times are ns since the start).
    pub epoch_offset_ns: Option<u64>,
    /// Wait for room in the log queue instead of dropping (virtual time only).
    pub blocking_log: bool,
    /// Publish `/shell/scene` every this many ticks (None: the channel is off and nothing
    /// is computed for it).
    pub scene_every_ticks: Option<u64>,
    /// Disk radius for the scene mesh, m.
    pub radius_m: f64,
}

impl LoopSettings {
    /// Settings with the defaults of a config without `[log] scene_hz`: 1 kHz, skip,
    /// no scene, no forced stop, virtual-time log times.
    pub fn new(rate_hz: u32, amplitude_v: f64) -> Self {
        Self {
            rate_hz,
            overrun: OverrunPolicy::Skip,
            stop_at_tick: None,
            amplitude_v,
            epoch_offset_ns: None,
            blocking_log: false,
            scene_every_ticks: None,
            radius_m: 0.0,
        }
    }
}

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
    /// A backend error after the retry policy; the safe state was attempted.
    Fault {
        /// The error.
        error: BackendError,
        /// Whether the safe state (0 V) was accepted.
        safe_state_ok: bool,
    },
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
}

struct Logger<'a> {
    sender: Option<&'a LogSender>,
    blocking: bool,
}

impl Logger<'_> {
    #[inline]
    fn send(&self, rec: Record) {
        if let Some(s) = self.sender {
            if self.blocking {
                s.send_blocking(rec);
            } else {
                s.send(rec);
            }
        }
    }
    #[inline]
    fn event(&self, log_time_ns: u64, t_s: f64, kind: EventKind, detail: EventDetail) {
        self.send(Record::event(log_time_ns, t_s, kind, detail));
    }
    /// A backend `fault` event (no channel).
    #[inline]
    fn backend_fault(&self, log_time_ns: u64, t_s: f64, kind: ErrorKind) {
        let detail = EventDetail::Fault {
            channel: None,
            reason: FaultReason::from(kind),
        };
        self.event(log_time_ns, t_s, EventKind::Fault, detail);
    }
}

/// `/dac/write` for backends that report what they put on the wire; notices to `/events`.
fn log_backend<B: DacBackend + ?Sized>(
    backend: &mut B,
    logger: &Logger<'_>,
    lt: u64,
    t_s: f64,
    outcome: Option<ErrorKind>,
) {
    if let Some(w) = backend.last_write() {
        let result = match outcome {
            Some(kind) => WriteResult::from(kind),
            None if w.disarmed => WriteResult::Disarmed,
            None => WriteResult::Ok,
        };
        logger.send(Record::dac_write(
            lt,
            DacWrite {
                t_s,
                backend: backend.kind(),
                sequence: w.sequence,
                codes: w.codes,
                volts: w.volts,
                result,
            },
        ));
    }
    while let Some(n) = backend.take_notice() {
        let (kind, detail) = match n {
            BackendNotice::Armed => (EventKind::Armed, EventDetail::None),
            BackendNotice::Info(text) => (EventKind::Info, EventDetail::Text(text)),
        };
        logger.event(lt, t_s, kind, detail);
    }
}

/// The `/actuation/command` message of one tick.
#[inline]
fn command_msg(
    t_s: f64,
    phase_rad: f64,
    amplitude_v: f64,
    envelope: f64,
    raw_v: [f64; 3],
    out: &ChainOutput,
) -> ActuationCommand {
    ActuationCommand {
        t_s,
        phase_rad,
        amplitude_v,
        envelope,
        raw_v,
        out_v: out.out_v,
        clamped: out.clamped,
        slew_limited: out.slew_limited,
    }
}

/// Writes with the error policy: `Timeout` is retried [`WRITE_RETRIES`] times within the
/// tick; any other kind (or a persisting timeout) is returned.
fn write_with_retry<B: DacBackend + ?Sized>(
    backend: &mut B,
    tick: u64,
    volts: [f64; 3],
) -> Result<(), BackendError> {
    let mut attempt = 0;
    loop {
        match backend.write_volts(tick, volts) {
            Ok(()) => return Ok(()),
            Err(e) if e.kind == ErrorKind::Timeout && attempt < WRITE_RETRIES => attempt += 1,
            Err(e) => return Err(e),
        }
    }
}

/// Runs the loop until the actuator's envelope is finished (or a second signal, or a
/// fault). The caller owns set-up and tear-down (real-time settings, the log writer).
#[allow(clippy::too_many_arguments)]
pub fn run_loop<C: Clock + ?Sized, B: DacBackend + ?Sized>(
    clock: &mut C,
    backend: &mut B,
    actuator: &mut Actuator,
    log: Option<&LogSender>,
    settings: &LoopSettings,
    stop: &StopSignal,
    progress: &Progress,
) -> Result<LoopReport, RuntimeError> {
    let period = period_ns_for_rate(settings.rate_hz)?;
    let period_ns = period.period_ns;
    let lead_ns = if clock.is_virtual() { 0 } else { 2 * period_ns };
    let start_ns = clock.now_ns() + lead_ns;
    let mut schedule = TickSchedule::new(start_ns, period_ns, settings.overrun)?;
    let mut stats = TimingStats::new();
    let logger = Logger {
        sender: log,
        blocking: settings.blocking_log && clock.is_virtual(),
    };
    let log_time = |wake_ns: u64, tick: u64| -> u64 {
        match settings.epoch_offset_ns {
            Some(off) => off.saturating_add(wake_ns),
            None => tick.saturating_mul(period_ns),
        }
    };
    let period_s = period_ns as f64 * 1e-9;
    let mut report = LoopReport {
        exit: LoopExit::Completed,
        timing: stats.summary(),
        last_tick: 0,
        last_out_v: [0.0; 3],
        snaps: 0,
        clamped_ticks: [0; 3],
        slew_limited_ticks: [0; 3],
        nonfinite_commands: 0,
    };
    logger.event(
        log_time(clock.now_ns(), 0),
        0.0,
        EventKind::Start,
        EventDetail::None,
    );
    let mut stop_requested = false;
    let mut ramp_in_logged = false;
    let mut prev_clamped = [false; 3];
    let mut prev_slew = [false; 3];
    let mut prev_phase = actuator.waveform.phase0_rad;
    let mut now_ns = clock.now_ns();
    loop {
        let decision = schedule.next(now_ns);
        stats.record_decision(&decision);
        clock.sleep_until_ns(decision.deadline_ns);
        let wake_ns = clock.now_ns();
        let work_start = Instant::now();
        let tick = decision.tick;
        let t_s = tick as f64 * period_s;
        let lt = log_time(wake_ns, tick);

        // Signals: the second one means 0 V now.
        let signals = stop.count();
        if signals >= 2 {
            let out = actuator.force_zero();
            let ok = write_with_retry(backend, tick, out.out_v);
            log_backend(backend, &logger, lt, t_s, ok.as_ref().err().map(|e| e.kind));
            let safe_state_ok = backend.safe_state().is_ok();
            report.last_out_v = out.out_v;
            let phase_rad = actuator.waveform.phase_rad(tick, actuator.tick_rate_hz());
            logger.send(Record::command(
                lt,
                command_msg(t_s, phase_rad, settings.amplitude_v, 0.0, [0.0; 3], &out),
            ));
            logger.event(
                lt,
                t_s,
                EventKind::Stop,
                EventDetail::Count {
                    n: u64::from(signals),
                },
            );
            report.exit = match ok {
                Ok(()) => LoopExit::Stopped { signals },
                Err(error) => LoopExit::Fault {
                    error,
                    safe_state_ok,
                },
            };
            report.last_tick = tick;
            break;
        }
        let stop_due = settings.stop_at_tick.is_some_and(|s| tick >= s);
        if (signals == 1 || stop_due) && !stop_requested {
            actuator.request_stop(tick);
            stop_requested = true;
            logger.event(
                lt,
                t_s,
                EventKind::RampOutStart,
                EventDetail::Count {
                    n: u64::from(signals),
                },
            );
        }

        let cmd = actuator.command(tick);
        let out = cmd.out;
        for ch in 0..3 {
            if out.nonfinite[ch] {
                report.nonfinite_commands += 1;
                logger.event(
                    lt,
                    t_s,
                    EventKind::Fault,
                    EventDetail::Fault {
                        channel: Some(ch as u8),
                        reason: FaultReason::NonfiniteCommand,
                    },
                );
            }
            if out.clamped[ch] {
                report.clamped_ticks[ch] += 1;
                if !prev_clamped[ch] {
                    logger.event(
                        lt,
                        t_s,
                        EventKind::Clamp,
                        EventDetail::Clamp {
                            channel: ch as u8,
                            raw_v: cmd.raw_v[ch],
                        },
                    );
                }
            }
            if out.slew_limited[ch] {
                report.slew_limited_ticks[ch] += 1;
                if !prev_slew[ch] {
                    logger.event(
                        lt,
                        t_s,
                        EventKind::Slew,
                        EventDetail::Slew { channel: ch as u8 },
                    );
                }
            }
        }
        prev_clamped = out.clamped;
        prev_slew = out.slew_limited;
        if !ramp_in_logged && actuator.envelope.ramp_in_done(tick) {
            ramp_in_logged = true;
            logger.event(lt, t_s, EventKind::RampInDone, EventDetail::None);
        }

        let written = write_with_retry(backend, tick, out.out_v);
        log_backend(
            backend,
            &logger,
            lt,
            t_s,
            written.as_ref().err().map(|e| e.kind),
        );
        if let Err(error) = written {
            let safe_state_ok = backend.safe_state().is_ok();
            logger.backend_fault(lt, t_s, error.kind);
            report.exit = LoopExit::Fault {
                error,
                safe_state_ok,
            };
            report.last_tick = tick;
            report.last_out_v = if safe_state_ok { [0.0; 3] } else { out.out_v };
            break;
        }
        report.last_out_v = out.out_v;
        logger.send(Record::command(
            lt,
            command_msg(
                t_s,
                cmd.phase_rad,
                settings.amplitude_v,
                cmd.envelope,
                cmd.raw_v,
                &out,
            ),
        ));
        match backend.telemetry() {
            Telemetry::Simulated(s) => {
                if let Some((fraction, dtheta)) = s.snap {
                    report.snaps += 1;
                    let phase = prev_phase + fraction * (cmd.phase_rad - prev_phase);
                    logger.event(
                        lt,
                        t_s,
                        EventKind::Snap,
                        EventDetail::Snap {
                            phase_rad: phase,
                            dtheta_rad: dtheta,
                        },
                    );
                }
                progress
                    .theta_bits
                    .store(s.theta_unwrapped_rad.to_bits(), Ordering::Relaxed);
                if let Some(n) = settings.scene_every_ticks
                    && tick % n.max(1) == 0
                {
                    logger.send(Record::ShellShape {
                        log_time_ns: lt,
                        k_per_m: s.k_per_m,
                        phi_rad: s.phi_rad,
                        radius_m: settings.radius_m,
                    });
                }
                logger.send(Record::shell_state(lt, ShellState::from_sample(t_s, &s)));
            }
            Telemetry::Measured(m) => logger.send(Record::shell_measured(
                lt,
                ShellMeasured {
                    t_s,
                    theta_rad: m.theta_rad,
                    phi_rad: m.phi_rad,
                    w_a_m: m.w_a_m,
                },
            )),
            Telemetry::None => {}
        }
        prev_phase = cmd.phase_rad;
        progress.tick.store(tick, Ordering::Relaxed);
        report.last_tick = tick;

        let work_ns = work_start.elapsed().as_nanos() as u64;
        let lateness_ns = decision.lateness_ns(wake_ns);
        stats.record(lateness_ns, work_ns);
        logger.send(Record::loop_timing(
            lt,
            LoopTiming {
                tick,
                lateness_ns,
                work_ns,
                overruns: stats.overruns(),
            },
        ));
        if actuator.is_finished(tick) && out.out_v == [0.0; 3] {
            report.exit = if stop_requested && signals > 0 {
                LoopExit::Stopped { signals }
            } else {
                LoopExit::Completed
            };
            break;
        }
        now_ns = clock.now_ns();
    }
    // Tear-down: 0 V for good.
    if !matches!(report.exit, LoopExit::Fault { .. }) {
        let tick = report.last_tick + 1;
        if let Err(error) = backend.safe_state() {
            logger.backend_fault(
                log_time(clock.now_ns(), tick),
                tick as f64 * period_s,
                error.kind,
            );
            report.exit = LoopExit::Fault {
                error,
                safe_state_ok: false,
            };
        } else {
            report.last_out_v = [0.0; 3];
        }
    }
    let tick = report.last_tick + 1;
    logger.event(
        log_time(clock.now_ns(), tick),
        tick as f64 * period_s,
        EventKind::Stop,
        EventDetail::None,
    );
    report.timing = stats.summary();
    Ok(report)
}
