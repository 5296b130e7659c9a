//! `precess run` as a process: MCAP round trip of a virtual-time run (read back with
//! `precess::log::read`, the summary section with the `mcap` crate), SIGINT on a real-time run (finished file ending at 0 V), two signals,
//! SIGKILL (streaming reader recovers the flushed chunks), bad config (exit 2).

use crate::common;

use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use common::logs::read_mcap;
use common::process::{assert_success, precess, wait_or_fail};
use common::{repo, scratch};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use precess::log::LoopTiming;
use precess::log::read::{self, ReadStatus};

/// `precess run CONFIG --virtual-time ARGS --log LOG`, which must succeed.
fn run_virtual(config: &str, args: &[&str], log: &Path) {
    let out = precess()
        .arg("run")
        .arg(repo(config))
        .arg("--virtual-time")
        .args(args)
        .arg("--log")
        .arg(log)
        .output()
        .unwrap();
    assert_success(&out);
}

/// `precess run config/sim.toml --log LOG` on the real clock, started.
fn spawn_real_time(log: &Path, stderr: Stdio) -> Child {
    precess()
        .arg("run")
        .arg(repo("config/sim.toml"))
        .arg("--log")
        .arg(log)
        .stderr(stderr)
        .spawn()
        .unwrap()
}

#[test]
fn virtual_time_run_round_trip() {
    let d = scratch("virtual");
    let log = d.join("run.mcap");
    run_virtual("config/sim.toml", &[], &log);
    let msgs = read_mcap(&log);
    let ticks = msgs["/actuation/command"].len();
    assert_eq!(
        ticks, 64_001,
        "2 s ramp in + 60 s cycle + 2 s ramp out at 1 kHz"
    );
    assert_eq!(msgs["/shell/state"].len(), ticks);
    assert_eq!(msgs["/loop/timing"].len(), ticks);
    let kinds: Vec<&str> = msgs["/events"]
        .iter()
        .map(|e| e["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds.first(), Some(&"start"));
    assert_eq!(kinds.last(), Some(&"stop"));
    assert!(kinds.contains(&"ramp_in_done"));
    let last = msgs["/actuation/command"].last().unwrap();
    assert_eq!(last["out_v"], serde_json::json!([0.0, 0.0, 0.0]));
    // The shell precessed once (θ from π to −π) and point A travelled 3.2 cm (paper).
    let st = &msgs["/shell/state"];
    let rot = st.last().unwrap()["theta_unwrapped_rad"].as_f64().unwrap()
        - st[0]["theta_unwrapped_rad"].as_f64().unwrap();
    assert!(
        (rot.abs() - std::f64::consts::TAU).abs() < 1e-6,
        "rotation {rot}"
    );
    let w: Vec<f64> = st.iter().map(|s| s["w_a_m"].as_f64().unwrap()).collect();
    let travel =
        w.iter().cloned().fold(f64::MIN, f64::max) - w.iter().cloned().fold(f64::MAX, f64::min);
    assert!((travel - 0.032).abs() < 0.001, "travel {travel}");
    // Metadata: the validated config.
    let bytes = std::fs::read(&log).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("finished file has a summary");
    assert!(summary.metadata_indexes.iter().any(|m| m.name == "config"));
    // Identical bytes of the physics in a second run (virtual time is deterministic).
    let log2 = d.join("run2.mcap");
    run_virtual("config/sim.toml", &[], &log2);
    assert_eq!(read_mcap(&log2)["/shell/state"], msgs["/shell/state"]);
}

#[test]
fn sigint_ramps_down_and_finishes_the_log() {
    let d = scratch("sigint");
    let log = d.join("run.mcap");
    let mut child = spawn_real_time(&log, Stdio::piped());
    std::thread::sleep(Duration::from_millis(3000));
    kill(Pid::from_raw(child.id() as i32), Signal::SIGINT).unwrap();
    let t0 = Instant::now();
    let status = wait_or_fail(&mut child, Duration::from_secs(10));
    assert!(status.success(), "exit {status:?}");
    let ramp = t0.elapsed();
    assert!(
        ramp >= Duration::from_millis(1500),
        "the soft stop takes ramp_out_s = 2 s, took {ramp:?}"
    );
    let msgs = read_mcap(&log);
    let last = msgs["/actuation/command"].last().unwrap();
    assert_eq!(last["out_v"], serde_json::json!([0.0, 0.0, 0.0]));
    let kinds: Vec<&str> = msgs["/events"]
        .iter()
        .map(|e| e["kind"].as_str().unwrap())
        .collect();
    assert!(
        kinds.contains(&"ramp_out_start") && kinds.last() == Some(&"stop"),
        "{kinds:?}"
    );
    let s = precess::log::summarize(&log).unwrap();
    assert!(!s.truncated);
}

#[test]
fn second_signal_is_zero_volts_at_once() {
    let d = scratch("sigint2");
    let log = d.join("run.mcap");
    let mut child = spawn_real_time(&log, Stdio::piped());
    std::thread::sleep(Duration::from_millis(2500));
    let pid = Pid::from_raw(child.id() as i32);
    kill(pid, Signal::SIGINT).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    kill(pid, Signal::SIGTERM).unwrap();
    let t0 = Instant::now();
    let status = wait_or_fail(&mut child, Duration::from_secs(5));
    assert!(status.success());
    assert!(
        t0.elapsed() < Duration::from_millis(1500),
        "did not stop at once: {:?}",
        t0.elapsed()
    );
    let msgs = read_mcap(&log);
    assert_eq!(
        msgs["/actuation/command"].last().unwrap()["out_v"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
}

#[test]
fn sigkill_leaves_a_readable_file() {
    let d = scratch("sigkill");
    let log = d.join("run.mcap");
    let mut child = spawn_real_time(&log, Stdio::null());
    std::thread::sleep(Duration::from_millis(3500));
    child.kill().unwrap();
    child.wait().unwrap();
    let s = precess::log::summarize(&log).unwrap();
    assert!(s.truncated, "a killed run has no footer");
    // Flushed at least every second: more than a second of ticks is recovered.
    assert!(s.ticks >= 1000, "recovered only {} ticks", s.ticks);
    // The typed reader recovers the same ticks, and says the file is truncated.
    let mut timings = read::topic::<LoopTiming>(&log).unwrap();
    let n = timings.by_ref().map(Result::unwrap).count() as u64;
    assert_eq!(n, s.ticks);
    assert!(matches!(timings.status(), ReadStatus::Truncated { .. }));
    // The CLI reads it too.
    let out = precess()
        .args(["log", "summary", log.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
}

#[test]
fn bad_config_exits_2_with_the_message() {
    let out = precess()
        .args([
            "run",
            repo("tests/fixtures/config/amplitude_2000.toml")
                .to_str()
                .unwrap(),
            "--virtual-time",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("waveform.amplitude_v = 2000"), "{err}");
    let out = precess()
        .args(["run", "/nonexistent.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = precess()
        .args([
            "run",
            repo("config/sim.toml").to_str().unwrap(),
            "--duration",
            "-1",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--duration"));
}

#[test]
fn scene_channel_is_opt_in() {
    let d = scratch("scene");
    let on = d.join("on.mcap");
    run_virtual("tests/fixtures/run/scene.toml", &["--duration", "5"], &on);
    let msgs = read_mcap(&on);
    let scenes = &msgs["/shell/scene"];
    assert_eq!(scenes.len(), 51, "10 Hz over 5 s, tick 0 included");
    let tri = &scenes[0]["entities"][0]["triangles"][0];
    assert!(tri["points"].as_array().unwrap().len() > 100);
    assert_eq!(tri["indices"].as_array().unwrap().len() % 3, 0);
    let off = d.join("off.mcap");
    run_virtual("config/sim.toml", &["--duration", "5"], &off);
    let bytes = std::fs::read(&off).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(
        summary.channels.values().all(|c| c.topic != "/shell/scene"),
        "scene channel registered while off"
    );
}
