//! The servo over a pseudo-terminal: `precess run` with `[servo]` on the serial backend
//! against `hil-sim --pty`, in real time; the feedback comes over the wire (FEEDBACK frames,
//! 20 ms late, noisy), the plant is hil-sim's (α 1.10), not the controller's model. And
//! hil-sim told to stop sending feedback: the servo holds, then stops at 0 V (exit 1).

use crate::common;

use std::time::{Duration, Instant};

use common::hil::{HilSim, controller, serial_guard};
use common::process::wait_with_timeout;
use common::scratch;
use precess::log::read;
use precess::log::{ActuationCommand, Event, ServoState, ShellState};

const CONFIG: &str = "tests/fixtures/run/hil-servo.toml";

fn topic<T: precess::log::TopicMessage + serde::de::DeserializeOwned>(
    p: &std::path::Path,
) -> Vec<T> {
    read::topic::<T>(p)
        .unwrap()
        .map(|m| m.unwrap().message)
        .collect()
}

#[test]
fn the_servo_closes_the_loop_over_the_wire() {
    let _g = serial_guard();
    let dir = scratch("servo-wire");
    let (sim_log, ctl_log) = (dir.join("sim.mcap"), dir.join("ctl.mcap"));
    let sim = HilSim::start_with_options(
        "serial",
        CONFIG,
        Some(&sim_log),
        &[
            "--feedback-hz",
            "100",
            "--feedback-latency-ms",
            "20",
            "--feedback-noise-rad",
            "0.002",
        ],
    );
    // 0.5 s ramp in, then 0.3 rad, 0.9 rad from 1.5 s; stopped (soft) at 4 s.
    let out = controller(CONFIG, &sim.port, 4.0, &ctl_log)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::thread::sleep(Duration::from_millis(300));
    assert!(sim.stop().success());

    let servo = topic::<ServoState>(&ctl_log);
    let samples = servo.iter().filter(|s| s.new_sample).count();
    assert!(
        samples >= 200,
        "{samples} feedback samples in 4 s at 100 Hz"
    );
    // The controller's view: the measured axis reached the reference.
    let late: Vec<&ServoState> = servo
        .iter()
        .filter(|s| s.t_s > 2.8 && s.t_s < 3.4)
        .collect();
    assert!(!late.is_empty());
    for s in &late {
        assert!((s.reference_phi_rad - 0.9).abs() < 1e-12);
        let e = s.error_rad.expect("measured").abs().to_degrees();
        assert!(e < 1.0, "error {e}° at {} s", s.t_s);
    }
    // The plant's truth (hil-sim's log, its own clock): at rest near 0.9 rad before the stop.
    let truth = topic::<ShellState>(&sim_log);
    let ph: Vec<f64> = truth.iter().map(|s| s.phi_rad).collect();
    let near = ph
        .iter()
        .filter(|p| (**p - 0.9).abs().to_degrees() < 1.0)
        .count();
    assert!(
        near >= 50,
        "hil-sim's shell was near 0.9 rad in only {near} samples"
    );
}

#[test]
fn feedback_stopped_by_hil_sim_holds_then_stops_at_0_v() {
    let _g = serial_guard();
    let dir = scratch("servo-lost");
    let ctl_log = dir.join("ctl.mcap");
    let mut sim = HilSim::start_with_options(
        "serial",
        CONFIG,
        None,
        &["--feedback-hz", "100", "--feedback-stop-after-s", "1.5"],
    );
    let started = Instant::now();
    let mut ctl = controller(CONFIG, &sim.port, 20.0, &ctl_log)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    sim.wait_for_session(started);
    let status = wait_with_timeout(&mut ctl, Duration::from_secs(10))
        .expect("the controller did not stop after losing its feedback");
    let mut err = String::new();
    std::io::Read::read_to_string(&mut ctl.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("no feedback sample"), "{err}");
    // A finished log: feedback lost, the fault, the soft stop ending at 0 V.
    let s = precess::log::summarize(&ctl_log).unwrap();
    assert!(!s.truncated, "{s}");
    let events = topic::<Event>(&ctl_log);
    let lost = events
        .iter()
        .position(|e| e.kind.as_str() == "feedback_lost");
    let fault = events
        .iter()
        .position(|e| e.kind.as_str() == "fault" && e.detail == "reason=feedback_lost");
    assert!(
        lost.is_some() && fault.is_some() && lost < fault,
        "{events:?}"
    );
    let last = topic::<ActuationCommand>(&ctl_log).pop().unwrap();
    assert_eq!(last.out_v, [0.0; 3]);
    assert!(sim.stop().success());
}
