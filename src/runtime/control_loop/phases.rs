//! The steps of one tick, in order: signals → (recovering: wait for the backend) → chain →
//! write (with the retry policy; not at all after a stall longer than the far end's
//! watchdog) → bookkeeping (the chain's events, the write record, the command; a trip goes
//! to [`super::supervision`]) → telemetry → timing.
//!
//! The time-critical part (signals, chain, write) comes first and does nothing else;
//! events, records and statistics follow it (copper-rs's `process` / `postprocess`). Every
//! step is allocation-free: records are plain data pushed to the log queue.

use std::ops::ControlFlow;

use crate::actuation::{Actuator, ChainOutput, Command};
use crate::backend::{BackendError, BackendNotice, DacBackend, ErrorKind};
use crate::control::{Servo, ServoEvent};
use crate::log::messages::{
    ActuationCommand, DacWrite, EventKind, LoopTiming, ServoState, ShellMeasured, ShellState,
    WriteResult,
};
use crate::log::{EventDetail, FaultReason, Record};
use crate::sense::MeasuredSample;

use super::state::{LoopState, Tick};
use super::supervision::stall_error;
use super::{LoopExit, Progress, StopSignal, WRITE_RETRIES};

/// What the signals ask of this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SignalStep {
    /// Carry on.
    Run,
    /// Start the soft stop now (first signal, or the `--duration` tick).
    RampOut,
    /// 0 V at once and end the run (second signal).
    ZeroNow,
}

impl SignalStep {
    /// The decision for `signals` received so far, whether the `--duration` stop is due,
    /// and whether the soft stop was already requested.
    pub(super) fn decide(signals: u32, stop_due: bool, stop_requested: bool) -> Self {
        if signals >= 2 {
            SignalStep::ZeroNow
        } else if (signals == 1 || stop_due) && !stop_requested {
            SignalStep::RampOut
        } else {
            SignalStep::Run
        }
    }
}

/// Writes with the error policy: `Timeout` is retried [`WRITE_RETRIES`] times within the
/// tick; any other kind (or a persisting timeout) is returned.
pub(super) fn write_with_retry<B: DacBackend + ?Sized>(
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

/// The `/actuation/command` message of one tick.
#[inline]
fn command_msg(
    t: &Tick,
    phase_rad: f64,
    amplitude_v: f64,
    envelope: f64,
    raw_v: [f64; 3],
    out: &ChainOutput,
) -> ActuationCommand {
    ActuationCommand {
        t_s: t.t_s,
        phase_rad,
        amplitude_v,
        envelope,
        raw_v,
        out_v: out.out_v,
        clamped: out.clamped,
        slew_limited: out.slew_limited,
    }
}

impl LoopState<'_> {
    /// One tick through every step; `Break` ends the run.
    pub(super) fn run_tick<B: DacBackend + ?Sized>(
        &mut self,
        t: &Tick,
        backend: &mut B,
        actuator: &mut Actuator,
        mut servo: Option<&mut Servo>,
        stop: &StopSignal,
        progress: &Progress,
    ) -> ControlFlow<LoopExit> {
        // 1. Signals, and the log's health: a failed log (write error, full disk) stops the
        // run softly — nothing it does from then on would be recorded.
        let signals = stop.count();
        if !self.report.log_failed && self.logger.failed() {
            self.report.log_failed = true;
        }
        let stop_due =
            self.report.log_failed || self.settings.stop_at_tick.is_some_and(|s| t.tick >= s);
        match SignalStep::decide(signals, stop_due, self.stop_requested) {
            SignalStep::ZeroNow => {
                return ControlFlow::Break(self.zero_now(t, backend, actuator, signals));
            }
            SignalStep::RampOut => self.ramp_out(t, actuator, signals),
            SignalStep::Run => {}
        }
        // After a trip, with on_trip = "recover": nothing is written until the backend is
        // started again.
        if self.supervision.is_recovering() {
            match self.recovering_tick(t, backend, actuator, (signals, stop_due)) {
                ControlFlow::Break(exit) => return ControlFlow::Break(exit),
                ControlFlow::Continue(false) => {
                    self.timing(t);
                    return ControlFlow::Continue(());
                }
                ControlFlow::Continue(true) => {}
            }
        }
        // 2. Chain (at the servo's phase, with one), 3. write: the time-critical part —
        // unless the previous write is older than the far end's watchdog (a stall: the far
        // end may be at 0 V by now).
        let cmd = match servo.as_deref_mut() {
            Some(s) => {
                let phase = s.phase(t.tick, actuator.envelope.value(t.tick));
                actuator.command_at_phase(t.tick, phase)
            }
            None => actuator.command(t.tick),
        };
        let watchdog = backend.far_end_watchdog();
        let (written, attempted) = match self.supervision.stalled(watchdog, t.work_start) {
            Some(gap) => (
                Err(stall_error(backend, gap, watchdog.unwrap_or_default())),
                false,
            ),
            None => (write_with_retry(backend, t.tick, cmd.out.out_v), true),
        };

        // 4. Bookkeeping. The write record comes before a fault's safe state, which would
        // overwrite what the backend reports of the failed write.
        self.chain_events(t, &cmd, actuator);
        if attempted {
            self.supervision.wrote(t.work_start);
            self.log_write(backend, t, written.as_ref().err().map(|e| e.kind));
        }
        if let Err(error) = written {
            if error.kind == ErrorKind::Tripped {
                return self.trip(t, backend, actuator, error);
            }
            return ControlFlow::Break(self.fault(t, backend, actuator, error, cmd.out.out_v));
        }
        self.report.last_out_v = cmd.out.out_v;
        let msg = command_msg(
            t,
            cmd.phase_rad,
            self.settings.amplitude_v,
            cmd.envelope,
            cmd.raw_v,
            &cmd.out,
        );
        self.logger.send(Record::command(t.log_time_ns, msg));
        // 5. Telemetry, 6. timing.
        let measured = self.telemetry(t, backend, progress, cmd.phase_rad);
        if let Some(s) = servo {
            self.servo_step(t, s, measured, actuator);
        }
        self.prev_phase = cmd.phase_rad;
        progress.publish_tick(t.tick);
        self.report.last_tick = t.tick;
        self.timing(t);
        if actuator.is_finished(t.tick) && cmd.out.out_v == [0.0; 3] {
            if let Some(silent_ms) = self.feedback_abort {
                return ControlFlow::Break(LoopExit::FeedbackLost { silent_ms });
            }
            return ControlFlow::Break(LoopExit::finished(self.stop_requested, signals));
        }
        ControlFlow::Continue(())
    }

    /// Signals, second one: 0 V now, past the slew limit, and the safe state.
    fn zero_now<B: DacBackend + ?Sized>(
        &mut self,
        t: &Tick,
        backend: &mut B,
        actuator: &mut Actuator,
        signals: u32,
    ) -> LoopExit {
        let out = actuator.force_zero();
        let ok = write_with_retry(backend, t.tick, out.out_v);
        self.log_write(backend, t, ok.as_ref().err().map(|e| e.kind));
        let safe_state_ok = backend.safe_state().is_ok();
        self.report.last_out_v = out.out_v;
        let phase_rad = actuator.waveform.phase_rad(t.tick, actuator.tick_rate_hz());
        let msg = command_msg(t, phase_rad, self.settings.amplitude_v, 0.0, [0.0; 3], &out);
        self.logger.send(Record::command(t.log_time_ns, msg));
        let n = u64::from(signals);
        self.logger.event(
            t.log_time_ns,
            t.t_s,
            EventKind::Stop,
            EventDetail::Count { n },
        );
        self.report.last_tick = t.tick;
        match ok {
            Ok(()) => LoopExit::Stopped { signals },
            Err(error) => LoopExit::Fault {
                error,
                safe_state_ok,
            },
        }
    }

    /// Signals, first one (or the `--duration` tick): the soft stop starts.
    fn ramp_out(&mut self, t: &Tick, actuator: &mut Actuator, signals: u32) {
        actuator.request_stop(t.tick);
        self.stop_requested = true;
        let n = u64::from(signals);
        self.logger.event(
            t.log_time_ns,
            t.t_s,
            EventKind::RampOutStart,
            EventDetail::Count { n },
        );
    }

    /// The chain's events of the tick: faults, clamp and slew edges, the end of the ramp in.
    fn chain_events(&mut self, t: &Tick, cmd: &Command, actuator: &Actuator) {
        let logger = &self.logger;
        self.chain.observe(cmd.raw_v, &cmd.out, |kind, detail| {
            logger.event(t.log_time_ns, t.t_s, kind, detail);
        });
        if !self.ramp_in_logged && actuator.envelope.ramp_in_done(t.tick) {
            self.ramp_in_logged = true;
            self.logger.event(
                t.log_time_ns,
                t.t_s,
                EventKind::RampInDone,
                EventDetail::None,
            );
        }
    }

    /// `/dac/write` for backends that report what they put on the wire; notices to
    /// `/events`.
    fn log_write<B: DacBackend + ?Sized>(
        &self,
        backend: &mut B,
        t: &Tick,
        outcome: Option<ErrorKind>,
    ) {
        if let Some(w) = backend.last_write() {
            let result = match outcome {
                Some(kind) => WriteResult::from(kind),
                None if w.disarmed => WriteResult::Disarmed,
                None => WriteResult::Ok,
            };
            let msg = DacWrite {
                t_s: t.t_s,
                backend: backend.kind(),
                sequence: w.sequence,
                codes: w.codes,
                volts: w.volts,
                result,
            };
            self.logger.send(Record::dac_write(t.log_time_ns, msg));
        }
        while let Some(n) = backend.take_notice() {
            let (kind, detail) = match n {
                BackendNotice::Armed => (EventKind::Armed, EventDetail::None),
                BackendNotice::Info(text) => (EventKind::Info, EventDetail::Text(text)),
            };
            self.logger.event(t.log_time_ns, t.t_s, kind, detail);
        }
    }

    /// The write failed after the retry policy: the safe state, the `fault` event.
    fn fault<B: DacBackend + ?Sized>(
        &mut self,
        t: &Tick,
        backend: &mut B,
        actuator: &Actuator,
        error: BackendError,
        out_v: [f64; 3],
    ) -> LoopExit {
        let safe_state_ok = backend.safe_state().is_ok();
        self.logger.backend_fault(t.log_time_ns, t.t_s, &error);
        self.report.last_tick = t.tick;
        self.report.last_out_v = if safe_state_ok { [0.0; 3] } else { out_v };
        if safe_state_ok {
            // What the outputs are now (the safe state), for the log's last command.
            self.log_zero_command(t, actuator);
        }
        LoopExit::Fault {
            error,
            safe_state_ok,
        }
    }

    /// What the backend knows of the shell: `/shell/state` (and the snap event, the scene,
    /// the published θ) and `/shell/measured`. Returns the measured sample, if a new one
    /// came (for the servo).
    fn telemetry<B: DacBackend + ?Sized>(
        &mut self,
        t: &Tick,
        backend: &mut B,
        progress: &Progress,
        phase_rad: f64,
    ) -> Option<MeasuredSample> {
        let lt = t.log_time_ns;
        let telemetry = backend.telemetry();
        if let Some(s) = telemetry.simulated {
            if let Some((fraction, dtheta_rad)) = s.snap {
                self.report.snaps += 1;
                let phase_rad = self.prev_phase + fraction * (phase_rad - self.prev_phase);
                let detail = EventDetail::Snap {
                    phase_rad,
                    dtheta_rad,
                };
                self.logger.event(lt, t.t_s, EventKind::Snap, detail);
            }
            progress.publish_theta(s.theta_unwrapped_rad);
            if let Some(n) = self.settings.scene_every_ticks
                && t.tick.is_multiple_of(n.max(1))
            {
                self.logger.send(Record::ShellShape {
                    log_time_ns: lt,
                    k_per_m: s.k_per_m,
                    phi_rad: s.phi_rad,
                    radius_m: self.settings.radius_m,
                });
            }
            let msg = ShellState::from_sample(t.t_s, &s);
            self.logger.send(Record::shell_state(lt, msg));
        }
        if let Some(m) = telemetry.measured {
            let msg = ShellMeasured {
                t_s: t.t_s,
                theta_rad: m.theta_rad,
                phi_rad: m.phi_rad,
                w_a_m: m.w_a_m,
            };
            self.logger.send(Record::shell_measured(lt, msg));
        }
        telemetry.measured
    }

    /// The servo's half of the tick after the write: the sample, its events (lost feedback
    /// starts the soft stop with a `fault` event), `/servo/state`.
    fn servo_step(
        &mut self,
        t: &Tick,
        servo: &mut Servo,
        measured: Option<MeasuredSample>,
        actuator: &mut Actuator,
    ) {
        servo.observe(t.tick, measured);
        let lt = t.log_time_ns;
        while let Some(e) = servo.take_event() {
            let axis = |from_rad, to_rad| EventDetail::Axis { from_rad, to_rad };
            let (kind, detail) = match e {
                ServoEvent::FeedbackLost { silent_ms } => (
                    EventKind::FeedbackLost,
                    EventDetail::Millis { ms: silent_ms },
                ),
                ServoEvent::FeedbackRestored => (EventKind::FeedbackRestored, EventDetail::None),
                ServoEvent::Snap { before, after } => (EventKind::ServoSnap, axis(before, after)),
                ServoEvent::Band { lo_rad, hi_rad } => (EventKind::Band, axis(lo_rad, hi_rad)),
                ServoEvent::Abort { silent_ms } => {
                    if self.feedback_abort.is_none() {
                        self.feedback_abort = Some(silent_ms);
                        let detail = EventDetail::Fault {
                            channel: None,
                            reason: FaultReason::FeedbackLost,
                        };
                        self.logger.event(lt, t.t_s, EventKind::Fault, detail);
                        if !self.stop_requested {
                            self.ramp_out(t, actuator, 0);
                        }
                    }
                    continue;
                }
            };
            self.logger.event(lt, t.t_s, kind, detail);
        }
        let msg = ServoState::from_tick(t.t_s, self.settings.amplitude_v, servo.last());
        self.logger.send(Record::servo_state(lt, msg));
    }

    /// The tick's timing: statistics and `/loop/timing`.
    fn timing(&mut self, t: &Tick) {
        let work_ns = t.work_start.elapsed().as_nanos() as u64;
        let lateness_ns = t.decision.lateness_ns(t.wake_ns);
        self.stats.record(lateness_ns, work_ns);
        let msg = LoopTiming {
            tick: t.tick,
            lateness_ns,
            work_ns,
            overruns: self.stats.overruns(),
        };
        self.logger.send(Record::loop_timing(t.log_time_ns, msg));
    }
}
