//! The fixed-rate control loop: every tick, the actuation chain's safe voltages go to the
//! backend, and the command, the shell state and the timing go to the log queue.
//!
//! [`run_loop`] is a short loop over the named steps of a loop state (`state.rs`), each in
//! `phases.rs`:
//!
//! 1. **signals**: a second signal means 0 V at once and the end; the first one (or the
//!    `--duration` tick) starts the soft stop;
//! 2. **chain**: waveform × envelope through the safety chain;
//! 3. **write** with the retry policy: a `Timeout` is retried [`WRITE_RETRIES`] times within
//!    the tick, a trip goes to the trip policy (`supervision.rs`: stop, or recover and ramp
//!    in from 0 V), any other error is a fault (safe state, end of the run); a tick whose
//!    previous write is older than the far end's watchdog writes nothing and trips;
//! 4. **bookkeeping**: the chain's events (faults, clamp and slew edges, end of the ramp
//!    in), the `/dac/write` record and the backend's notices, `/actuation/command`;
//! 5. **telemetry**: `/shell/state` (and snaps, the scene) and `/shell/measured`; with a
//!    servo ([`run_servo_loop`]), the sample to the servo, its events and `/servo/state`;
//! 6. **timing**: statistics and `/loop/timing`.
//!
//! The time-critical steps come first; the bookkeeping after them. The tick path allocates
//! nothing and never blocks in real time: log records are plain data pushed to a lock-free
//! queue (a full queue is counted by the sender), events carry structured details
//! formatted by the writer thread. In virtual time the loop may wait for the queue (nothing
//! is lost; there is no deadline to miss). Log times come from the clock
//! ([`Clock::log_epoch_offset_ns`]): Unix-epoch ns in real time, ns since the start in
//! virtual time.

mod handles;
mod phases;
mod report;
mod settings;
mod state;
mod supervision;
#[cfg(test)]
mod tests;

use std::ops::ControlFlow;

use crate::actuation::Actuator;
use crate::backend::DacBackend;
use crate::control::Servo;
use crate::log::LogSender;

use super::{Clock, RuntimeError};

pub use handles::{Progress, StopSignal};
pub use report::{LoopExit, LoopReport};
pub use settings::{LoopOptions, LoopSettings};
pub use supervision::TripPolicy;

/// How many times a `Timeout` write is retried within the tick before the safe state.
pub const WRITE_RETRIES: u32 = 2;

/// Runs the loop until the actuator's envelope is finished (or a second signal, or a
/// fault). The caller owns set-up and tear-down (real-time settings, the log writer).
pub fn run_loop<C: Clock + ?Sized, B: DacBackend + ?Sized>(
    clock: &mut C,
    backend: &mut B,
    actuator: &mut Actuator,
    log: Option<&LogSender>,
    settings: &LoopSettings,
    stop: &StopSignal,
    progress: &Progress,
) -> Result<LoopReport, RuntimeError> {
    run(
        clock, backend, actuator, None, log, settings, stop, progress,
    )
}

/// [`run_loop`] with the phase of every tick from `servo` (the `[servo]` mode of `precess
/// run`): the servo's phase goes through the same law × envelope → safety chain → backend,
/// each measured sample goes to the servo, `/servo/state` is logged every tick, and lost
/// feedback ends the run with a soft stop ([`LoopExit::FeedbackLost`]).
#[allow(clippy::too_many_arguments)]
pub fn run_servo_loop<C: Clock + ?Sized, B: DacBackend + ?Sized>(
    clock: &mut C,
    backend: &mut B,
    actuator: &mut Actuator,
    servo: &mut Servo,
    log: Option<&LogSender>,
    settings: &LoopSettings,
    stop: &StopSignal,
    progress: &Progress,
) -> Result<LoopReport, RuntimeError> {
    let mut report = run(
        clock,
        backend,
        actuator,
        Some(servo),
        log,
        settings,
        stop,
        progress,
    )?;
    report.servo = Some(servo.report());
    Ok(report)
}

#[allow(clippy::too_many_arguments)]
fn run<C: Clock + ?Sized, B: DacBackend + ?Sized>(
    clock: &mut C,
    backend: &mut B,
    actuator: &mut Actuator,
    mut servo: Option<&mut Servo>,
    log: Option<&LogSender>,
    settings: &LoopSettings,
    stop: &StopSignal,
    progress: &Progress,
) -> Result<LoopReport, RuntimeError> {
    let mut state = state::LoopState::start(clock, log, settings, actuator.waveform.phase0_rad)?;
    let exit = loop {
        let tick = state.wait_for_tick(clock);
        let flow = state.run_tick(
            &tick,
            backend,
            actuator,
            servo.as_deref_mut(),
            stop,
            progress,
        );
        if let ControlFlow::Break(exit) = flow {
            break exit;
        }
    };
    Ok(state.finish(clock, backend, exit))
}
