//! Shared fixtures for the MCAP log tests: deterministic records of every kind.

use std::path::Path;

use precess::backend::BackendKind;
use precess::log::read;
use precess::log::{
    ActuationCommand, DacWrite, EventDetail, EventKind, FaultReason, LogLine, LoopTiming, Record,
    SceneUpdate, ServoState, ShellMeasured, ShellState, Stamped, TopicMessage, WriteResult,
};
use serde::de::DeserializeOwned;

/// Log time of tick `i` at 1 kHz, in ns since start (virtual-time convention).
pub fn log_time(i: u64) -> u64 {
    i * 1_000_000
}

/// Run time of tick `i`, seconds.
pub fn t_s(i: u64) -> f64 {
    i as f64 * 1e-3
}

pub fn command(i: u64) -> ActuationCommand {
    let x = i as f64;
    ActuationCommand {
        t_s: t_s(i),
        phase_rad: 0.01 * x,
        amplitude_v: 1500.0,
        envelope: (x / 100.0).min(1.0),
        raw_v: [x, 2.0 * x + 0.5, -x / 3.0],
        // Ends at 0 V on the last tick of any run that stops on a multiple of 100.
        out_v: if i % 100 == 99 {
            [0.0; 3]
        } else {
            [x, 1.5, -0.25]
        },
        clamped: [i.is_multiple_of(10), false, i.is_multiple_of(5)],
        slew_limited: [false, i.is_multiple_of(4), false],
    }
}

pub fn dac_write(i: u64) -> DacWrite {
    DacWrite {
        t_s: t_s(i),
        backend: BackendKind::Slcan,
        sequence: i,
        codes: [i as i32, -(i as i32), 32767],
        volts: [1.0, 2.0, 3.0],
        result: if i % 50 == 7 {
            WriteResult::BusOff
        } else {
            WriteResult::Ok
        },
    }
}

pub fn shell_state(i: u64) -> ShellState {
    let x = i as f64;
    ShellState {
        t_s: t_s(i),
        theta_rad: (0.02 * x) % std::f64::consts::TAU,
        theta_unwrapped_rad: 0.02 * x,
        phi_rad: 0.01 * x,
        k_per_m: 3.28,
        kappa_m: -1.5e-3,
        kbar_voigt: [3.28, 3.1, 1e-9],
        energy: 0.5 * x,
        w_a_m: 1e-3,
        snap: i % 100 == 42,
    }
}

pub fn shell_measured(i: u64) -> ShellMeasured {
    ShellMeasured {
        t_s: t_s(i),
        theta_rad: 0.1,
        phi_rad: 0.2,
        w_a_m: 3e-4,
    }
}

/// Lateness `i` µs, work 2 µs, overruns = i / 10.
pub fn timing(i: u64) -> LoopTiming {
    LoopTiming {
        tick: i,
        lateness_ns: i as i64 * 1000,
        work_ns: 2000,
        overruns: i / 10,
    }
}

/// Cycles through the kinds and details (a fault every 7th event).
pub fn event_parts(i: u64) -> (EventKind, EventDetail) {
    match i % 7 {
        0 => (EventKind::Start, EventDetail::None),
        1 => (
            EventKind::Snap,
            EventDetail::Snap {
                phase_rad: 0.5 * i as f64,
                dtheta_rad: -2.0,
            },
        ),
        2 => (
            EventKind::Clamp,
            EventDetail::Clamp {
                channel: 2,
                raw_v: 1600.0,
            },
        ),
        3 => (EventKind::Slew, EventDetail::Slew { channel: 1 }),
        4 => (
            EventKind::Fault,
            EventDetail::Fault {
                channel: Some(0),
                reason: FaultReason::NonfiniteCommand,
            },
        ),
        5 => (EventKind::Realtime, EventDetail::Count { n: i }),
        _ => (EventKind::Info, EventDetail::Text(format!("note {i}"))),
    }
}

pub fn log_line(i: u64) -> LogLine {
    LogLine {
        t_s: t_s(i),
        level: "INFO".into(),
        target: "precess::test".into(),
        message: format!("line {i}"),
        timestamp: precess::log::FoxgloveTime::from_ns(log_time(i)),
        name: "precess/precess::test".into(),
        file: String::new(),
        line: 0,
    }
}

pub fn scene(i: u64) -> SceneUpdate {
    let z = i as f64 * 1e-4;
    SceneUpdate::shell_mesh(
        log_time(i),
        &[
            [0.0, 0.0, z],
            [0.1, 0.0, 0.0],
            [0.0, 0.1, 0.0],
            [0.1, 0.1, z],
        ],
        &[0, 1, 2, 1, 3, 2],
    )
}

/// The eight records of tick `i`, one per topic.
/// A `/servo/state` message (runs with `[servo]`; not in [`records_of_tick`]): measured
/// values from tick 3 on, `null` before.
pub fn servo_state(i: u64) -> ServoState {
    let x = i as f64;
    let measured = (i >= 3).then_some(0.01 * x - 0.001);
    ServoState {
        t_s: t_s(i),
        reference_phi_rad: 0.01 * x,
        measured_phi_rad: measured,
        measurement_age_s: measured.map(|_| 0.033),
        error_rad: measured.map(|m| 0.01 * x - m),
        phase_rad: 0.02 * x,
        feedforward_phase_rad: 0.019 * x,
        feedback_phase_rad: 0.001 * x,
        integrator_rad: -0.002,
        amplitude_v: 2000.0,
        feedback: true,
        new_sample: i.is_multiple_of(33),
        feedback_lost: false,
        rate_limited: i < 10,
        band_hold: false,
        snap: false,
        outlier: i == 66,
        crossing: false,
    }
}

pub fn records_of_tick(i: u64) -> [Record; 8] {
    let lt = log_time(i);
    let (kind, detail) = event_parts(i);
    [
        Record::command(lt, command(i)),
        Record::dac_write(lt, dac_write(i)),
        Record::shell_state(lt, shell_state(i)),
        Record::shell_measured(lt, shell_measured(i)),
        Record::loop_timing(lt, timing(i)),
        Record::event(lt, t_s(i), kind, detail),
        Record::log_line(lt, log_line(i)),
        Record::scene(lt, scene(i)),
    ]
}

/// Every message of `T`'s topic through `precess::log::read`, from a finished file.
pub fn read_typed<T: TopicMessage + DeserializeOwned>(path: &Path) -> Vec<Stamped<T>> {
    let mut topic = read::topic::<T>(path).unwrap();
    let out = topic.by_ref().map(Result::unwrap).collect();
    topic.require_complete().unwrap();
    out
}

/// The messages of [`read_typed`] with their log times checked against the fixtures'.
pub fn typed_messages<T: TopicMessage + DeserializeOwned>(path: &Path) -> Vec<T> {
    read_typed::<T>(path)
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            assert_eq!(s.log_time_ns, log_time(i as u64), "{} #{i}", T::TOPIC);
            s.message
        })
        .collect()
}
