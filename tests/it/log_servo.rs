//! `/servo/state` in the MCAP log: opt-in, its schema, read back typed and summarised.

use crate::common;

use common::log_fixtures::*;
use common::scratch;
use precess::log::{LogOptions, LogWriter, Record, summarize};

fn servo_state(i: u64) -> precess::log::ServoState {
    let x = i as f64;
    precess::log::ServoState {
        t_s: t_s(i),
        reference_phi_rad: 0.5 + 1e-3 * x,
        measured_phi_rad: (i > 3).then_some(0.49 + 1e-3 * x),
        measurement_age_s: (i > 3).then_some(0.033),
        error_rad: (i > 3).then_some(0.01),
        phase_rad: 1.0 + 2e-3 * x,
        feedforward_phase_rad: 1.0 + 2e-3 * x,
        feedback_phase_rad: -1e-4,
        integrator_rad: -0.02,
        amplitude_v: 2000.0,
        feedback: true,
        new_sample: i.is_multiple_of(33),
        feedback_lost: false,
        rate_limited: i < 10,
        band_hold: i % 50 == 7,
        snap: i == 42,
        outlier: i == 41,
        crossing: false,
    }
}

/// `/servo/state` (opt-in, runs with `[servo]`): registered with its JSON schema, read back
/// equal through `precess::log::read` (the measured fields `null` before the first sample),
/// summarised with the servo's error percentiles, and ignored unless enabled.
#[test]
fn servo_state_round_trips_and_is_summarised() {
    let dir = scratch("servo_state");
    let path = dir.join("run.mcap");
    let options = LogOptions {
        servo: true,
        ..LogOptions::default()
    };
    let (writer, tx) = LogWriter::create(&path, options).unwrap();
    for i in 0..200 {
        assert!(tx.send(Record::servo_state(log_time(i), servo_state(i))));
    }
    writer.finish().unwrap();
    let got = typed_messages::<precess::log::ServoState>(&path);
    assert_eq!(got, (0..200).map(servo_state).collect::<Vec<_>>());
    let bytes = std::fs::read(&path).unwrap();
    let m = mcap::MessageStream::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let schema = m.channel.schema.as_ref().unwrap();
    assert_eq!(schema.name, "precess.ServoState");
    let props: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
    for f in [
        "reference_phi_rad",
        "measured_phi_rad",
        "error_rad",
        "phase_rad",
        "integrator_rad",
    ] {
        assert!(props["properties"].get(f).is_some(), "{f}");
    }
    let s = summarize(&path).unwrap().servo.unwrap();
    assert_eq!((s.ticks, s.measured_ticks), (200, 196));
    assert!((s.error_p50_rad - 0.01).abs() < 1e-12 && (s.error_rms_rad - 0.01).abs() < 1e-12);
    assert_eq!((s.snaps, s.outliers, s.samples), (1, 1, 7));

    let off = dir.join("off.mcap");
    let (writer, tx) = LogWriter::create(&off, LogOptions::default()).unwrap();
    assert!(tx.send(Record::servo_state(0, servo_state(0))));
    assert_eq!(writer.finish().unwrap().records_written, 0);
    assert!(summarize(&off).unwrap().servo.is_none());
}
