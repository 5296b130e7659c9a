//! Unit tests of the loop's steps: the signal decision, the retry policy, the chain's edge
//! events, log times, the settings from a config, and single ticks through the phases.

use std::collections::VecDeque;
use std::ops::ControlFlow;

use super::phases::{SignalStep, write_with_retry};
use super::state::{ChainTally, LogTime, LoopState};
use super::*;
use crate::actuation::{Cardioid, ChainOutput, Envelope, Limits, SafetyChain};
use crate::backend::BackendKind;
use crate::backend::{BackendError, ErrorKind};
use crate::config::{Config, Overrun};
use crate::log::EventDetail;
use crate::log::messages::EventKind;
use crate::runtime::{OverrunPolicy, VirtualClock};

/// Answers writes from a script (then `Ok`), recording what it was asked.
#[derive(Default)]
struct Scripted {
    answers: VecDeque<Option<ErrorKind>>,
    writes: Vec<(u64, [f64; 3])>,
    safe_states: u32,
}

impl Scripted {
    fn failing(kinds: &[ErrorKind]) -> Self {
        Self {
            answers: kinds.iter().copied().map(Some).collect(),
            ..Self::default()
        }
    }
}

impl DacBackend for Scripted {
    fn kind(&self) -> BackendKind {
        BackendKind::Sim
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        self.writes.push((tick, volts));
        match self.answers.pop_front().flatten() {
            Some(kind) => Err(BackendError::new(
                kind,
                BackendKind::Sim,
                "scripted failure",
            )),
            None => Ok(()),
        }
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        self.safe_states += 1;
        Ok(())
    }
}

#[test]
fn signal_decision() {
    use SignalStep::*;
    // (signals, stop due, stop requested) → step
    let table = [
        ((0, false, false), Run),
        ((0, true, false), RampOut),
        ((0, true, true), Run),
        ((1, false, false), RampOut),
        ((1, false, true), Run),
        ((1, true, true), Run),
        ((2, false, false), ZeroNow),
        ((2, false, true), ZeroNow),
        ((5, true, true), ZeroNow),
    ];
    for ((signals, due, requested), want) in table {
        assert_eq!(
            SignalStep::decide(signals, due, requested),
            want,
            "signals {signals}, due {due}, requested {requested}"
        );
    }
}

#[test]
fn retry_policy_retries_timeouts_only() {
    // Timeouts up to WRITE_RETRIES are absorbed within the tick.
    let timeouts = vec![ErrorKind::Timeout; WRITE_RETRIES as usize];
    let mut b = Scripted::failing(&timeouts);
    assert!(write_with_retry(&mut b, 3, [1.0, 2.0, 3.0]).is_ok());
    assert_eq!(b.writes.len(), WRITE_RETRIES as usize + 1);
    assert!(b.writes.iter().all(|w| *w == (3, [1.0, 2.0, 3.0])));
    // One more is returned.
    let timeouts = vec![ErrorKind::Timeout; WRITE_RETRIES as usize + 1];
    let mut b = Scripted::failing(&timeouts);
    let e = write_with_retry(&mut b, 3, [0.0; 3]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Timeout);
    assert_eq!(b.writes.len(), WRITE_RETRIES as usize + 1);
    // Any other kind at once.
    for kind in [
        ErrorKind::Disconnected,
        ErrorKind::BusOff,
        ErrorKind::Protocol,
        ErrorKind::Other,
    ] {
        let mut b = Scripted::failing(&[kind]);
        assert_eq!(
            write_with_retry(&mut b, 0, [0.0; 3]).unwrap_err().kind,
            kind
        );
        assert_eq!(b.writes.len(), 1, "{kind}");
    }
    // A timeout, then another kind: that kind.
    let mut b = Scripted::failing(&[ErrorKind::Timeout, ErrorKind::Protocol]);
    let e = write_with_retry(&mut b, 0, [0.0; 3]).unwrap_err();
    assert_eq!(e.kind, ErrorKind::Protocol);
    assert_eq!(b.writes.len(), 2);
}

fn output(clamped: [bool; 3], slew: [bool; 3], nonfinite: [bool; 3]) -> ChainOutput {
    ChainOutput {
        out_v: [0.0; 3],
        clamped,
        slew_limited: slew,
        nonfinite,
    }
}

#[test]
fn chain_tally_counts_ticks_and_emits_edges() {
    let mut tally = ChainTally::default();
    let mut seen = Vec::new();
    let raw = [1600.0, -600.0, 10.0];
    let ticks = [
        output([true, false, false], [false; 3], [false; 3]),
        output([true, true, false], [false, false, true], [false; 3]),
        output(
            [true, false, false],
            [false, false, true],
            [false, true, false],
        ),
        output([false; 3], [false; 3], [false, true, false]),
        output([true, false, false], [false; 3], [false; 3]),
    ];
    for (i, out) in ticks.iter().enumerate() {
        tally.observe(raw, out, |kind, detail| seen.push((i, kind, detail)));
    }
    let fault = EventDetail::Fault {
        channel: Some(1),
        reason: crate::log::FaultReason::NonfiniteCommand,
    };
    assert_eq!(
        seen,
        vec![
            (
                0,
                EventKind::Clamp,
                EventDetail::Clamp {
                    channel: 0,
                    raw_v: 1600.0
                }
            ),
            (
                1,
                EventKind::Clamp,
                EventDetail::Clamp {
                    channel: 1,
                    raw_v: -600.0
                }
            ),
            (1, EventKind::Slew, EventDetail::Slew { channel: 2 }),
            (2, EventKind::Fault, fault.clone()),
            (3, EventKind::Fault, fault),
            (
                4,
                EventKind::Clamp,
                EventDetail::Clamp {
                    channel: 0,
                    raw_v: 1600.0
                }
            ),
        ]
    );
    assert_eq!(tally.clamped_ticks, [4, 1, 0]);
    assert_eq!(tally.slew_limited_ticks, [0, 0, 2]);
    assert_eq!(tally.nonfinite_commands, 2);
}

#[test]
fn log_times_from_the_clock_or_the_tick() {
    let real = LogTime {
        epoch_offset_ns: Some(1_700_000_000_000_000_000),
        period_ns: 1_000_000,
    };
    assert_eq!(real.at(5_000, 7), 1_700_000_000_000_005_000);
    assert_eq!(real.at(u64::MAX, 7), u64::MAX, "saturates");
    let virt = LogTime {
        epoch_offset_ns: None,
        period_ns: 1_000_000,
    };
    assert_eq!(virt.at(123_456, 7), 7_000_000, "the tick's nominal time");
}

#[test]
fn finished_exit_says_who_stopped() {
    assert!(matches!(LoopExit::finished(false, 0), LoopExit::Completed));
    // The --duration stop with no signal completes.
    assert!(matches!(LoopExit::finished(true, 0), LoopExit::Completed));
    assert!(matches!(
        LoopExit::finished(true, 1),
        LoopExit::Stopped { signals: 1 }
    ));
}

#[test]
fn settings_from_config_and_run_options() {
    let mut cfg = Config::load_embedded_default().unwrap();
    cfg.r#loop.rate_hz = 1000;
    cfg.waveform.ramp_out_s = 2.0;
    cfg.log.scene_hz = 0.0;
    let plain = LoopSettings::from_config(&cfg, &LoopOptions::default());
    assert_eq!(plain.rate_hz, 1000);
    assert_eq!(plain.overrun, OverrunPolicy::Skip);
    assert_eq!(plain.stop_at_tick, None);
    assert_eq!(plain.amplitude_v, cfg.waveform.amplitude_v);
    assert!(!plain.blocking_log);
    assert_eq!(plain.scene_every_ticks, None);
    assert_eq!(plain.radius_m, cfg.shell.radius_m);

    // --duration 10 with a 2 s ramp out: the soft stop starts at 8 s.
    let opts = LoopOptions {
        duration_s: Some(10.0),
        virtual_time: true,
        scene: true,
    };
    let s = LoopSettings::from_config(&cfg, &opts);
    assert_eq!(s.stop_at_tick, Some(8000));
    assert!(s.blocking_log);
    assert_eq!(s.scene_every_ticks, None, "scene_hz = 0: off");
    // A duration shorter than the ramp out stops at once.
    let short = LoopOptions {
        duration_s: Some(1.0),
        ..opts
    };
    assert_eq!(
        LoopSettings::from_config(&cfg, &short).stop_at_tick,
        Some(0)
    );

    cfg.log.scene_hz = 30.0;
    cfg.r#loop.overrun = Overrun::CatchUp;
    let s = LoopSettings::from_config(&cfg, &opts);
    assert_eq!(s.scene_every_ticks, Some(33));
    assert_eq!(s.overrun, OverrunPolicy::CatchUp);
    let no_scene = LoopOptions {
        scene: false,
        ..opts
    };
    assert_eq!(
        LoopSettings::from_config(&cfg, &no_scene).scene_every_ticks,
        None
    );
}

fn actuator() -> Actuator {
    let cardioid = Cardioid {
        amplitude_v: 1500.0,
        rate_rad_per_s: 1.0,
        phase0_rad: 0.0,
    };
    let chain = SafetyChain::new(Limits::default(), 1000.0).unwrap();
    Actuator::new(cardioid, Envelope::new(10, 100, 10), chain)
}

#[test]
fn a_failed_write_ends_the_tick_in_the_safe_state() {
    let settings = LoopSettings::new(1000, 1500.0);
    let mut clock = VirtualClock::new();
    let mut act = actuator();
    let mut b = Scripted {
        answers: VecDeque::from([None, Some(ErrorKind::Disconnected)]),
        ..Scripted::default()
    };
    let (stop, progress) = (StopSignal::new(), Progress::new());
    let mut state = LoopState::start(&mut clock, None, &settings, 0.0).unwrap();
    let t = state.wait_for_tick(&mut clock);
    assert_eq!(t.tick, 0);
    assert!(
        state
            .run_tick(&t, &mut b, &mut act, None, &stop, &progress)
            .is_continue()
    );
    assert_eq!(progress.tick(), 0);
    let t = state.wait_for_tick(&mut clock);
    assert_eq!((t.tick, t.log_time_ns), (1, 1_000_000));
    let ControlFlow::Break(exit) = state.run_tick(&t, &mut b, &mut act, None, &stop, &progress)
    else {
        panic!("a disconnected backend must end the run");
    };
    assert!(matches!(
        exit,
        LoopExit::Fault {
            safe_state_ok: true,
            ..
        }
    ));
    assert_eq!(b.safe_states, 1);
    let report = state.finish(&mut clock, &mut b, exit);
    assert_eq!(b.safe_states, 1, "no second safe state after a fault");
    assert_eq!(report.last_tick, 1);
    assert_eq!(report.last_out_v, [0.0; 3]);
}

#[test]
fn a_second_signal_writes_zero_at_once() {
    let settings = LoopSettings::new(1000, 1500.0);
    let mut clock = VirtualClock::new();
    let mut act = actuator();
    let mut b = Scripted::default();
    let (stop, progress) = (StopSignal::new(), Progress::new());
    let mut state = LoopState::start(&mut clock, None, &settings, 0.0).unwrap();
    for _ in 0..50 {
        let t = state.wait_for_tick(&mut clock);
        assert!(
            state
                .run_tick(&t, &mut b, &mut act, None, &stop, &progress)
                .is_continue()
        );
    }
    assert!(b.writes.last().unwrap().1[0] > 100.0, "on the plateau");
    stop.raise();
    stop.raise();
    let t = state.wait_for_tick(&mut clock);
    let ControlFlow::Break(exit) = state.run_tick(&t, &mut b, &mut act, None, &stop, &progress)
    else {
        panic!("two signals end the run");
    };
    assert!(matches!(exit, LoopExit::Stopped { signals: 2 }));
    assert_eq!(*b.writes.last().unwrap(), (50, [0.0; 3]));
    assert_eq!(b.safe_states, 1);
    let report = state.finish(&mut clock, &mut b, exit);
    assert_eq!(report.last_tick, 50);
    assert_eq!(report.last_out_v, [0.0; 3]);
}
