//! Trips and recovery without a wire (docs/safety.md): property tests that the recovery ramp
//! never steps more than the slew limit allows and that readback matching holds for any
//! in-order echo with losses, and the loop's trip policy against a scripted backend (stop,
//! recover from 0 V, bounded recoveries, the tick's own stall).

// Explicit channel indices read like the rule.
#![allow(clippy::needless_range_loop)]

use std::collections::VecDeque;
use std::time::Duration;

use precess::actuation::{Actuator, Cardioid, Envelope, Limits, SafetyChain};
use precess::backend::BackendKind;
use precess::backend::{BackendError, DacBackend, ErrorKind, RecoveryPoll, TripCause};
use precess::config::OnTrip;
use precess::log::{Event, LogOptions, LogWriter, read};
use precess::runtime::VirtualClock;
use precess::runtime::control_loop::{
    LoopExit, LoopReport, LoopSettings, Progress, StopSignal, TripPolicy, run_loop,
};
use precess::wire::readback::{READBACK_TOLERANCE_CODES, ReadbackMonitor};
use proptest::prelude::*;

use crate::common;

fn actuator(amplitude_v: f64, ramp_in_ticks: u64, slew_v_per_s: f64) -> Actuator {
    let w = Cardioid {
        amplitude_v,
        rate_rad_per_s: std::f64::consts::PI / 3.0,
        phase0_rad: 0.3,
    };
    let env = Envelope::new(ramp_in_ticks, 20_000, 200);
    let chain = SafetyChain::new(Limits::new(-500.0, 1500.0, slew_v_per_s).unwrap(), 1000.0);
    Actuator::new(w, env, chain.unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// After `restart_from_zero` at any tick (with any ramp, any slew), no output steps by
    /// more than the slew limit allows from 0 V on, and with a ramp the first one is 0 V.
    #[test]
    fn recovery_ramp_never_steps_beyond_the_slew_limit(
        amplitude_v in 1.0..=1500.0f64,
        slew in prop_oneof![Just(20_000.0), 10.0..1e6f64],
        trip_tick in 0u64..3000,
        pause in 0u64..500,
        ramp in prop_oneof![Just(0u64), 1u64..2000],
    ) {
        let mut a = actuator(amplitude_v, 500, slew);
        for tick in 0..trip_tick {
            a.command(tick);
        }
        let resume = trip_tick + pause;
        a.restart_from_zero(resume, ramp);
        let step = a.chain().max_step_v();
        let mut prev = [0.0; 3];
        for tick in resume..resume + 2500 {
            let out = a.command(tick).out.out_v;
            for ch in 0..3 {
                prop_assert!(
                    (out[ch] - prev[ch]).abs() <= step * (1.0 + 1e-12),
                    "tick {tick} ch{ch}: {} -> {} (step {step})", prev[ch], out[ch]
                );
                prop_assert!((-500.0..=1500.0).contains(&out[ch]));
            }
            if tick == resume && ramp > 0 {
                prop_assert_eq!(out, [0.0; 3], "the first value after a recovery is 0 V");
            }
            prev = out;
        }
    }

    /// In-order echoes of what was sent, with frames lost on the way and ±1 code of
    /// difference, always match; an echo off by more than one code from every pending code
    /// set never does.
    #[test]
    fn readback_matches_in_order_echoes_with_losses(
        sent in prop::collection::vec(prop::array::uniform3(-32768i32..32768), 1..200),
        lose in prop::collection::vec(any::<bool>(), 200),
        noise in prop::collection::vec(prop::array::uniform3(-1i32..=1), 200),
        bad_offset in 2i32..30_000,
    ) {
        let mut m = ReadbackMonitor::new(500);
        for (i, c) in sent.iter().enumerate() {
            m.on_sent(*c, i as u64);
        }
        let mut echoed = 0;
        for (i, c) in sent.iter().enumerate() {
            if lose[i] {
                continue;
            }
            let e = [c[0] + noise[i][0], c[1] + noise[i][1], c[2] + noise[i][2]];
            prop_assert_eq!(m.on_echo(e), Ok(()), "echo {} of {:?}", i, c);
            echoed += 1;
        }
        // A corrupted echo: beyond the tolerance from every code set still pending.
        let last = sent[sent.len() - 1];
        let bad = [last[0].wrapping_add(bad_offset).clamp(-40_000, 40_000), last[1], last[2]];
        let pending_far = (0..sent.len()).all(|i| {
            (sent[i][0] - bad[0]).abs() > READBACK_TOLERANCE_CODES
                || (sent[i][1] - bad[1]).abs() > READBACK_TOLERANCE_CODES
                || (sent[i][2] - bad[2]).abs() > READBACK_TOLERANCE_CODES
        });
        if echoed > 0 && pending_far {
            prop_assert!(m.on_echo(bad).is_err());
        }
    }
}

/// A backend that trips at `trip_at`, then recovers after `recovery_polls` polls (or fails
/// to), recording every write.
struct Tripping {
    trip_at: VecDeque<u64>,
    recovery_polls: u32,
    polls_left: u32,
    recover_ok: bool,
    watchdog: Option<Duration>,
    writes: Vec<(u64, [f64; 3])>,
    recoveries_begun: u32,
    recovering: bool,
}

impl Tripping {
    fn new(trip_at: &[u64]) -> Self {
        Self {
            trip_at: trip_at.iter().copied().collect(),
            recovery_polls: 50,
            polls_left: 0,
            recover_ok: true,
            watchdog: None,
            writes: Vec::new(),
            recoveries_begun: 0,
            recovering: false,
        }
    }
}

impl DacBackend for Tripping {
    fn kind(&self) -> BackendKind {
        BackendKind::Slcan
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        assert!(!self.recovering, "written at tick {tick} while recovering");
        if self.trip_at.front().is_some_and(|t| tick >= *t) {
            self.trip_at.pop_front();
            return Err(BackendError::tripped(
                BackendKind::Slcan,
                TripCause::ModuleState,
                "scripted",
            ));
        }
        self.writes.push((tick, volts));
        Ok(())
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        Ok(())
    }
    fn far_end_watchdog(&self) -> Option<Duration> {
        self.watchdog
    }
    fn begin_recovery(&mut self) -> Result<(), BackendError> {
        self.recoveries_begun += 1;
        self.recovering = true;
        self.polls_left = self.recovery_polls;
        Ok(())
    }
    fn poll_recovery(&mut self) -> RecoveryPoll {
        if self.polls_left > 0 {
            self.polls_left -= 1;
            return RecoveryPoll::Pending;
        }
        self.recovering = false;
        if self.recover_ok {
            RecoveryPoll::Ready
        } else {
            RecoveryPoll::Failed(BackendError::new(
                ErrorKind::Timeout,
                BackendKind::Slcan,
                "no SDO response",
            ))
        }
    }
}

/// Runs the loop on `b` with `policy` in virtual time, logging to a file; the report and
/// the events.
fn run(b: &mut Tripping, policy: TripPolicy) -> (LoopReport, Vec<Event>) {
    let dir = common::scratch(&format!(
        "trip-{:?}-{}",
        policy.on_trip, policy.max_recoveries
    ));
    let path = dir.join("run.mcap");
    let (writer, sender) = LogWriter::create(&path, LogOptions::default()).unwrap();
    let mut a = actuator(1500.0, 500, 20_000.0);
    let settings = LoopSettings {
        trip: policy,
        blocking_log: true,
        ..LoopSettings::new(1000, 1500.0)
    };
    let report = run_loop(
        &mut VirtualClock::new(),
        b,
        &mut a,
        Some(&sender),
        &settings,
        &StopSignal::new(),
        &Progress::new(),
    )
    .unwrap();
    drop(sender);
    writer.finish().unwrap();
    let events = read::topic::<Event>(&path)
        .unwrap()
        .map(|m| m.unwrap().message)
        .collect();
    (report, events)
}

fn reasons(events: &[Event]) -> Vec<String> {
    events
        .iter()
        .filter(|e| e.kind.as_str() == "fault")
        .map(|e| e.detail.clone())
        .collect()
}

/// Consecutive writes never differ by more than one slew step (20 V at 20 kV/s, 1 kHz), and
/// the first write after each recovery is 0 V.
fn assert_no_step(writes: &[(u64, [f64; 3])]) {
    for w in writes.windows(2) {
        for ch in 0..3 {
            let d = (w[1].1[ch] - w[0].1[ch]).abs();
            assert!(
                d <= 20.0 + 1e-9,
                "step {d} V between {:?} and {:?}",
                w[0],
                w[1]
            );
        }
    }
}

#[test]
fn stop_policy_ends_the_run_at_the_trip() {
    let mut b = Tripping::new(&[1000]);
    let (report, events) = run(&mut b, TripPolicy::default());
    assert!(matches!(
        report.exit,
        LoopExit::Fault {
            safe_state_ok: true,
            ..
        }
    ));
    assert_eq!((report.trips, report.recoveries), (1, 0));
    assert_eq!(b.recoveries_begun, 0);
    assert_eq!(reasons(&events), ["reason=trip_module_state"]);
    assert_eq!(report.last_out_v, [0.0; 3]);
}

#[test]
fn recover_policy_ramps_in_from_0v() {
    let mut b = Tripping::new(&[1000, 5000]);
    let policy = TripPolicy {
        on_trip: OnTrip::Recover,
        max_recoveries: 3,
        resume_ramp_ticks: 500,
    };
    let (report, events) = run(&mut b, policy);
    assert!(
        matches!(report.exit, LoopExit::Completed),
        "{:?}",
        report.exit
    );
    assert_eq!((report.trips, report.recoveries), (2, 2));
    assert_eq!(reasons(&events).len(), 2);
    assert_eq!(
        events
            .iter()
            .filter(|e| e.kind.as_str() == "recovered")
            .count(),
        2
    );
    // Nothing written while recovering (the backend asserts it); the writes before and
    // after each trip: the output jumped to 0 V at the trip (the safe state, not a write),
    // and from there on the first write is 0 V and none steps.
    let after: Vec<_> = b
        .writes
        .iter()
        .filter(|(t, _)| *t > 1000)
        .copied()
        .collect();
    assert_eq!(after[0].1, [0.0; 3], "the first write after a recovery");
    let second: Vec<_> = b
        .writes
        .iter()
        .filter(|(t, _)| *t > 5000)
        .copied()
        .collect();
    assert_eq!(second[0].1, [0.0; 3]);
    assert_no_step(&after[..after.iter().position(|(t, _)| *t > 5000).unwrap()]);
    assert_no_step(&second);
    // The recovery took its 50 polls: ticks 1001..=1050 wrote nothing.
    assert!(after[0].0 >= 1050, "{:?}", after[0]);
}

#[test]
fn recoveries_are_bounded() {
    let mut b = Tripping::new(&[1000, 2000, 3000]);
    let policy = TripPolicy {
        on_trip: OnTrip::Recover,
        max_recoveries: 2,
        resume_ramp_ticks: 100,
    };
    let (report, events) = run(&mut b, policy);
    assert!(matches!(report.exit, LoopExit::Fault { .. }));
    assert_eq!((report.trips, report.recoveries), (3, 2));
    assert_eq!(
        reasons(&events).last().unwrap(),
        "reason=recoveries_exhausted"
    );
}

#[test]
fn a_failed_recovery_is_a_fault() {
    let mut b = Tripping::new(&[1000]);
    b.recover_ok = false;
    let policy = TripPolicy {
        on_trip: OnTrip::Recover,
        max_recoveries: 3,
        resume_ramp_ticks: 100,
    };
    let (report, events) = run(&mut b, policy);
    match report.exit {
        LoopExit::Fault { error, .. } => assert_eq!(error.kind, ErrorKind::Timeout),
        other => panic!("{other:?}"),
    }
    assert_eq!(
        reasons(&events),
        ["reason=trip_module_state", "reason=backend_timeout"]
    );
}

#[test]
fn a_tick_later_than_the_watchdog_writes_nothing_and_trips() {
    // A watchdog of 0: every gap between two writes is longer — the tick's own stall.
    let mut b = Tripping::new(&[]);
    b.watchdog = Some(Duration::ZERO);
    let (report, events) = run(&mut b, TripPolicy::default());
    assert!(matches!(report.exit, LoopExit::Fault { .. }));
    assert_eq!(b.writes.len(), 1, "only the first write went out");
    assert_eq!(reasons(&events), ["reason=trip_stall"]);
}
