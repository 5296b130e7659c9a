//! The control loop in virtual time: 1e7 ticks without phase drift, bit-identical runs,
//! the soft stop on a signal, and the fault path of a failing backend.

use crate::common;

use std::f64::consts::PI;

use common::mock::Recorder;

use precess::actuation::{Actuator, Cardioid, Envelope, Limits, SafetyChain};
use precess::backend::BackendKind;
use precess::backend::sim::{SimBackend, SimFidelity};
use precess::backend::{BackendError, DacBackend, ErrorKind};
use precess::model::piezo::cardioid_volts;
use precess::model::{ActuatorParams, ShellParams};
use precess::runtime::VirtualClock;
use precess::runtime::control_loop::{
    LoopExit, LoopReport, LoopSettings, Progress, StopSignal, run_loop,
};

/// Runs the loop at 1 kHz on a virtual clock, no log, until it ends.
fn run_virtual<B: DacBackend + ?Sized>(
    backend: &mut B,
    act: &mut Actuator,
    stop: &StopSignal,
) -> LoopReport {
    let settings = LoopSettings::new(1000, act.waveform.amplitude_v);
    let mut clock = VirtualClock::new();
    run_loop(
        &mut clock,
        backend,
        act,
        None,
        &settings,
        stop,
        &Progress::new(),
    )
    .unwrap()
}

fn actuator(amplitude_v: f64, rate: f64, ramp_s: f64, plateau_s: f64) -> Actuator {
    let cardioid = Cardioid {
        amplitude_v,
        rate_rad_per_s: rate,
        phase0_rad: 0.0,
    };
    let envelope = Envelope::from_seconds(ramp_s, plateau_s, ramp_s, 1000.0);
    Actuator::new(
        cardioid,
        envelope,
        SafetyChain::new(Limits::default(), 1000.0).unwrap(),
    )
}

/// 1e7 ticks: the last plateau tick's voltages equal the cardioid at the exact phase
/// ω·n/f (n integer) to far below one tick's change — no accumulated phase.
#[test]
fn ten_million_ticks_without_phase_drift() {
    let rate = PI / 30.0;
    let plateau_s = 10_000.0; // 1e7 ticks at 1 kHz
    let mut act = actuator(1500.0, rate, 0.0, plateau_s);
    let mut rec = Recorder::default();
    let report = run_virtual(&mut rec, &mut act, &StopSignal::new());
    assert!(matches!(report.exit, LoopExit::Completed));
    assert!(report.last_tick >= 10_000_000, "{}", report.last_tick);
    let one_tick_v = 1500.0 / 2.0 * rate / 1000.0;
    let (tick, volts) = rec
        .writes
        .iter()
        .rev()
        .find(|(t, _)| *t < 10_000_000 - 1)
        .copied()
        .unwrap();
    // exact phase from the integer tick: ω·n/1000 with n < 2^53
    let want = cardioid_volts(1500.0, rate * (tick as f64 / 1000.0));
    for c in 0..3 {
        assert!(
            (volts[c] - want[c]).abs() < 1e-6 * one_tick_v,
            "tick {tick} ch {c}: {} vs {}",
            volts[c],
            want[c]
        );
    }
    // and every tick ran exactly once, in order
    assert_eq!(report.timing.skipped, 0);
}

/// Two virtual-time runs of the sim backend give bit-identical shell trajectories.
#[test]
fn virtual_time_runs_are_bit_identical() {
    let run = || {
        let mut act = actuator(1000.0, PI / 5.0, 0.5, 10.0);
        let mut sim = SimBackend::new(
            ShellParams::paper(),
            &ActuatorParams::paper(),
            SimFidelity::QuasiStatic,
            1000.0,
            0.0,
        );
        let mut thetas = Vec::new();
        // Drive through a wrapper that records the sim's θ after each write.
        struct Wrap<'a>(&'a mut SimBackend, &'a mut Vec<u64>);
        impl DacBackend for Wrap<'_> {
            fn kind(&self) -> BackendKind {
                BackendKind::Sim
            }
            fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
                self.0.write_volts(tick, volts)?;
                self.1.push(self.0.sample().theta_unwrapped_rad.to_bits());
                Ok(())
            }
            fn safe_state(&mut self) -> Result<(), BackendError> {
                self.0.safe_state()
            }
        }
        let r = run_virtual(
            &mut Wrap(&mut sim, &mut thetas),
            &mut act,
            &StopSignal::new(),
        );
        (thetas, r.snaps)
    };
    let (a, _) = run();
    let (b, _) = run();
    assert!(a.len() > 10_000);
    assert_eq!(a, b);
}

/// One signal: the soft stop ramps the output down to 0 V through the slew-limited chain
/// and the loop reports `Stopped`; two signals: 0 V on the next tick.
#[test]
fn signals_soft_stop_then_immediate_zero() {
    // First signal raised before the run: ramp-out from the start.
    let stop = StopSignal::new();
    stop.raise();
    let mut act = actuator(1500.0, PI / 30.0, 0.2, 5.0);
    let mut rec = Recorder::default();
    let r = run_virtual(&mut rec, &mut act, &stop);
    assert!(
        matches!(r.exit, LoopExit::Stopped { signals: 1 }),
        "{:?}",
        r.exit
    );
    assert!(r.last_tick < 400, "soft stop took {} ticks", r.last_tick);
    assert_eq!(rec.writes.last().unwrap().1, [0.0; 3]);
    assert!(rec.safe_states >= 1);

    let stop = StopSignal::new();
    stop.raise();
    stop.raise();
    let mut act = actuator(1500.0, PI / 30.0, 0.2, 5.0);
    let mut rec = Recorder::default();
    let r = run_virtual(&mut rec, &mut act, &stop);
    assert!(matches!(r.exit, LoopExit::Stopped { signals: 2 }));
    assert_eq!(r.last_tick, 0);
    assert_eq!(rec.writes.last().unwrap().1, [0.0; 3]);
}

/// A persistent backend error ends the run as a fault after the safe state; a timeout is
/// retried first.
#[test]
fn backend_fault_goes_to_safe_state() {
    for kind in [
        ErrorKind::Disconnected,
        ErrorKind::Timeout,
        ErrorKind::Protocol,
    ] {
        let mut act = actuator(1500.0, PI / 30.0, 0.2, 5.0);
        let mut rec = Recorder {
            fail_at: Some((300, kind)),
            ..Recorder::default()
        };
        let r = run_virtual(&mut rec, &mut act, &StopSignal::new());
        match r.exit {
            LoopExit::Fault {
                error,
                safe_state_ok,
            } => {
                assert_eq!(error.kind, kind);
                assert!(safe_state_ok);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(r.last_tick, 300);
        assert_eq!(r.last_out_v, [0.0; 3]);
        assert_eq!(rec.safe_states, 1);
    }
}
