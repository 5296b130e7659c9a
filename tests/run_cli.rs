//! `precess run` as a process: MCAP round trip of a virtual-time run (read back with the
//! `mcap` crate), SIGINT on a real-time run (finished file ending at 0 V), two signals,
//! SIGKILL (streaming reader recovers the flushed chunks), bad config (exit 2).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

const BIN: &str = env!("CARGO_BIN_EXE_precess");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("precess-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// All messages of a finished file: topic → list of JSON values, in file order.
fn read_all(path: &Path) -> BTreeMap<String, Vec<serde_json::Value>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(m.channel.message_encoding, "json");
        let prev = last_time.insert(topic.clone(), m.log_time).unwrap_or(0);
        assert!(m.log_time >= prev, "{topic}: log time went backwards");
        out.entry(topic)
            .or_default()
            .push(serde_json::from_slice(&m.data).unwrap());
    }
    out
}

fn wait_with_timeout(child: &mut Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("process did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn virtual_time_run_round_trip() {
    let d = tmp("virtual");
    let log = d.join("run.mcap");
    let out = Command::new(BIN)
        .args([
            "run",
            repo("config/sim.toml").to_str().unwrap(),
            "--virtual-time",
            "--log",
            log.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let msgs = read_all(&log);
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
    let out = Command::new(BIN)
        .args([
            "run",
            repo("config/sim.toml").to_str().unwrap(),
            "--virtual-time",
            "--log",
            log2.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(read_all(&log2)["/shell/state"], msgs["/shell/state"]);
}

#[test]
fn sigint_ramps_down_and_finishes_the_log() {
    let d = tmp("sigint");
    let log = d.join("run.mcap");
    let mut child = Command::new(BIN)
        .args([
            "run",
            repo("config/sim.toml").to_str().unwrap(),
            "--log",
            log.to_str().unwrap(),
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(3000));
    kill(Pid::from_raw(child.id() as i32), Signal::SIGINT).unwrap();
    let t0 = Instant::now();
    let status = wait_with_timeout(&mut child, Duration::from_secs(10));
    assert!(status.success(), "exit {status:?}");
    let ramp = t0.elapsed();
    assert!(
        ramp >= Duration::from_millis(1500),
        "the soft stop takes ramp_out_s = 2 s, took {ramp:?}"
    );
    let msgs = read_all(&log);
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
    let d = tmp("sigint2");
    let log = d.join("run.mcap");
    let mut child = Command::new(BIN)
        .args([
            "run",
            repo("config/sim.toml").to_str().unwrap(),
            "--log",
            log.to_str().unwrap(),
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    let pid = Pid::from_raw(child.id() as i32);
    kill(pid, Signal::SIGINT).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    kill(pid, Signal::SIGTERM).unwrap();
    let t0 = Instant::now();
    let status = wait_with_timeout(&mut child, Duration::from_secs(5));
    assert!(status.success());
    assert!(
        t0.elapsed() < Duration::from_millis(1500),
        "did not stop at once: {:?}",
        t0.elapsed()
    );
    let msgs = read_all(&log);
    assert_eq!(
        msgs["/actuation/command"].last().unwrap()["out_v"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
}

#[test]
fn sigkill_leaves_a_readable_file() {
    let d = tmp("sigkill");
    let log = d.join("run.mcap");
    let mut child = Command::new(BIN)
        .args([
            "run",
            repo("config/sim.toml").to_str().unwrap(),
            "--log",
            log.to_str().unwrap(),
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(3500));
    child.kill().unwrap();
    child.wait().unwrap();
    let s = precess::log::summarize(&log).unwrap();
    assert!(s.truncated, "a killed run has no footer");
    // Flushed at least every second: more than a second of ticks is recovered.
    assert!(s.ticks >= 1000, "recovered only {} ticks", s.ticks);
    // The CLI reads it too.
    let out = Command::new(BIN)
        .args(["log", "summary", log.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success());
}

#[test]
fn bad_config_exits_2_with_the_message() {
    let out = Command::new(BIN)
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
    let out = Command::new(BIN)
        .args(["run", "/nonexistent.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = Command::new(BIN)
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
    let d = tmp("scene");
    let on = d.join("on.mcap");
    let out = Command::new(BIN)
        .args([
            "run",
            repo("tests/fixtures/run/scene.toml").to_str().unwrap(),
            "--virtual-time",
            "--duration",
            "5",
            "--log",
            on.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let msgs = read_all(&on);
    let scenes = &msgs["/shell/scene"];
    assert_eq!(scenes.len(), 51, "10 Hz over 5 s, tick 0 included");
    let tri = &scenes[0]["entities"][0]["triangles"][0];
    assert!(tri["points"].as_array().unwrap().len() > 100);
    assert_eq!(tri["indices"].as_array().unwrap().len() % 3, 0);
    let off = d.join("off.mcap");
    let out = Command::new(BIN)
        .args([
            "run",
            repo("config/sim.toml").to_str().unwrap(),
            "--virtual-time",
            "--duration",
            "5",
            "--log",
            off.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let bytes = std::fs::read(&off).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(
        summary.channels.values().all(|c| c.topic != "/shell/scene"),
        "scene channel registered while off"
    );
}
