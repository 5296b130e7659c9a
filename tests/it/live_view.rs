//! The live view (`precess run --live`, `hil-sim --live`) against a client nobody here wrote:
//! `@foxglove/ws-protocol`'s `FoxgloveClient` over the `ws` package, payloads validated with
//! `ajv` against the advertised schemas (`tests/live/client.mjs`, installed by
//! `tests/live/setup.sh` under `target/live-client`, pinned by its `package-lock.json`).
//!
//! Needs node ≥ 18 and npm. Without them the client tests say so and pass, unless
//! `PRECESS_PEER_TESTS=require` (set by `.ci/run`), when they fail. The address tests need
//! nothing.
//!
//! Timing: what a client costs the loop (lateness and work p99 with and without a client) is
//! a measurement, made by `benches/live_view.sh` (docs/live-view.md, "Speed"); these tests
//! check what the client receives and what the run and its file count.

use crate::common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use common::process::{precess, wait_or_fail};
use common::{repo, scratch};
use serde_json::Value;

/// One at a time, alone on the machine: the runs are real time on 2 cores.
fn serial() -> std::sync::RwLockWriteGuard<'static, ()> {
    common::exclusive()
}

/// The client's directory (set up once), or `None` when node/npm are missing and not
/// required.
fn client_dir() -> Option<PathBuf> {
    static DIR: OnceLock<Option<PathBuf>> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = Command::new("bash")
            .arg(repo("tests/live/setup.sh"))
            .env("CARGO_TARGET_DIR", target_dir())
            .stderr(Stdio::inherit())
            .output()
            .expect("run tests/live/setup.sh");
        let required = std::env::var("PRECESS_PEER_TESTS").as_deref() == Ok("require");
        if out.status.code() == Some(3) && !required {
            eprintln!(
                "skipped: node/npm not available (PRECESS_PEER_TESTS=require makes this fail)"
            );
            return None;
        }
        assert!(
            out.status.success(),
            "tests/live/setup.sh failed: {}",
            out.status
        );
        let text = String::from_utf8_lossy(&out.stdout);
        Some(PathBuf::from(
            text.lines().last().expect("setup.sh printed its directory"),
        ))
    })
    .clone()
}

/// The target directory (`CARGO_TARGET_TMPDIR` is `<target>/tmp`).
fn target_dir() -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("tmp dir inside the target dir")
        .to_owned()
}

/// Runs the client; its JSON output.
fn client(dir: &Path, args: &[&str]) -> Value {
    let out = Command::new("node")
        .arg(dir.join("client.mjs"))
        .args(args)
        .stderr(Stdio::inherit())
        .output()
        .expect("run node");
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Value = serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("client output is not JSON ({e}): {text}"));
    assert!(
        out.status.success() && v.get("error").is_none(),
        "client failed: {v:#}"
    );
    v
}

/// A `precess run` in progress with its stderr lines.
struct Run {
    child: Child,
    stderr: Receiver<String>,
    seen: Vec<String>,
}

impl Run {
    fn start(cmd: &mut Command) -> Run {
        let mut child = cmd
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn precess");
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Run {
            child,
            stderr: rx,
            seen: Vec::new(),
        }
    }

    /// The `ws://…` URL from the `live view: ws://ADDR …` line.
    fn live_url(&mut self) -> String {
        let end = Instant::now() + Duration::from_secs(20);
        while Instant::now() < end {
            if let Ok(line) = self.stderr.recv_timeout(Duration::from_millis(200)) {
                self.seen.push(line.clone());
                if let Some(rest) = line.strip_prefix("live view: ") {
                    return rest.split_whitespace().next().unwrap().to_owned();
                }
            }
        }
        panic!("no live view line: {:?}", self.seen)
    }

    /// Waits for the exit; the `--json` summary from stdout.
    fn finish(mut self, timeout: Duration) -> Value {
        let status = wait_or_fail(&mut self.child, timeout);
        self.seen.extend(self.stderr.try_iter());
        let mut out = String::new();
        std::io::Read::read_to_string(self.child.stdout.as_mut().unwrap(), &mut out).unwrap();
        assert!(
            status.success(),
            "precess: {status}; stderr {:?}",
            self.seen
        );
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("--json output ({e}): {out}"))
    }
}

/// A run config: the default job with a 6 s soft start (an event while the client watches)
/// and the opt-in scene at 10 Hz (so every precess topic of a sim run has messages).
fn config(dir: &Path) -> PathBuf {
    let path = dir.join("live.toml");
    let sim = repo("config/sim.toml");
    std::fs::write(
        &path,
        format!(
            "include = {:?}\n[waveform]\nramp_in_s = 6.0\n[log]\nscene_hz = 10.0\n",
            sim.display().to_string()
        ),
    )
    .unwrap();
    path
}

fn run_cmd(config: &Path, log: &Path, duration_s: u32, live: bool) -> Command {
    let mut c = precess();
    c.arg("run")
        .arg(config)
        .args(["--duration", &duration_s.to_string(), "--json", "--log"])
        .arg(log);
    if live {
        c.arg("--live=127.0.0.1:0");
    }
    c
}

/// Every channel of the file, as (topic, schema name, schema text).
fn file_channels(log: &Path) -> Vec<(String, String, String)> {
    let bytes = std::fs::read(log).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary section");
    let mut v: Vec<_> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().expect("schema");
            (
                c.topic.clone(),
                s.name.clone(),
                String::from_utf8(s.data.to_vec()).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// What the `full` client saw advertised, as (topic, schema name, schema text), sorted.
fn advertised(c: &Value) -> Vec<(String, String, String)> {
    let mut v: Vec<_> = c["topics"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(t, v)| {
            assert_eq!(v["encoding"], "json", "{t}");
            assert_eq!(v["schema_encoding"], "jsonschema", "{t}");
            (
                t.clone(),
                v["schema_name"].as_str().unwrap().to_owned(),
                v["schema"].as_str().unwrap().to_owned(),
            )
        })
        .collect();
    v.sort();
    v
}

/// Checks what the `full` client saw against the file of the same run.
fn check_full_client(c: &Value, log: &Path, hz: f64) {
    assert_eq!(c["subprotocol"], "foxglove.sdk.v1", "{c:#}");
    assert_eq!(c["server_name"], "precess");
    assert_eq!(
        c["capabilities"],
        serde_json::json!([]),
        "read-only: no capability"
    );
    // The same topics and schemas as the MCAP file, byte for byte.
    let topics = c["topics"].as_object().unwrap();
    assert_eq!(advertised(c), file_channels(log));
    for (topic, t) in topics {
        assert_eq!(t["reference"], Value::Null, "{topic}: $ref in the schema");
        assert_eq!(
            t["compile_error"],
            Value::Null,
            "{topic}: schema does not compile"
        );
        assert_eq!(t["invalid"], 0, "{topic}: {}", t["first_invalid"]);
    }
    assert_eq!(topics["/log"]["schema_name"], "foxglove.Log");
    // The sim run's topics all arrived; the per-tick ones at the decimated rate (the wall
    // clock, not the 1 kHz of the loop), the scene below it at its own 10 Hz.
    for topic in ["/actuation/command", "/loop/timing", "/shell/state"] {
        let rate = topics[topic]["rate_hz"].as_f64().unwrap();
        assert!(
            (0.6 * hz..=1.1 * hz).contains(&rate),
            "{topic}: {rate} Hz, decimation {hz} Hz"
        );
    }
    let scene = topics["/shell/scene"]["rate_hz"].as_f64().unwrap();
    assert!((6.0..=11.0).contains(&scene), "/shell/scene {scene} Hz");
    assert!(
        topics["/events"]["count"].as_u64().unwrap() >= 1,
        "ramp_in_done"
    );
    assert!(
        topics["/log"]["count"].as_u64().unwrap() >= 1,
        "client connected"
    );
    // Publishing and parameter writes refused with an error status.
    let refusals = c["refusals"].as_array().unwrap();
    assert_eq!(refusals.len(), 2, "{refusals:?}");
    assert!(refusals.iter().all(|r| r["level"] == 2), "{refusals:?}");
    assert!(
        refusals[0]["message"]
            .as_str()
            .unwrap()
            .contains("clientPublish")
    );
    assert!(
        refusals[1]["message"]
            .as_str()
            .unwrap()
            .contains("parameters")
    );
    // Unsubscribe stops the flow; a reconnect gets advertisements and messages again.
    assert_eq!(c["after_unsubscribe"], 0);
    assert!(c["reconnect_messages"].as_u64().unwrap() >= 3);
    // The foxglove crate names the subprotocol foxglove.sdk.v1 only: a client offering
    // nothing but the old name is refused at the handshake (docs/live-view.md).
    assert_eq!(c["legacy_name_only"]["accepted"], false);
}

/// A client on a real-time run: it sees every topic it asked for, validated against the
/// advertised schemas, as often as `[live] hz` allows; the run's `--json` and its file count
/// what was published, and nothing is dropped from the log. What the client costs the loop's
/// timing is measured by `benches/live_view.sh` (docs/live-view.md, "Speed"), not here.
#[test]
fn foxglove_client_watches_a_real_time_run() {
    let _g = serial();
    let Some(dir) = client_dir() else { return };
    let scratch = scratch("client");
    let cfg = config(&scratch);
    let log = scratch.join("live.mcap");
    let mut run = Run::start(&mut run_cmd(&cfg, &log, 14, true));
    let url = run.live_url();
    let seen = client(
        &dir,
        &["full", &url, "/loop/timing,/events,/log,/shell/scene", "6"],
    );
    let summary = run.finish(Duration::from_secs(40));
    check_full_client(&seen, &log, 50.0);
    let live = &summary["live"];
    assert!(live["clients"].as_u64().unwrap() >= 3, "{live}");
    assert!(live["published"].as_u64().unwrap() > 500, "{live}");
    // The file says so too.
    let s = precess::log::summarize(&log).unwrap();
    let counts = s.live.expect("live counts in the log");
    assert_eq!(counts["published"], live["published"].as_u64().unwrap());
    assert_eq!(s.dropped_records, 0);
}

#[test]
fn a_client_that_stops_reading_does_not_stall_the_run() {
    let _g = serial();
    let Some(dir) = client_dir() else { return };
    let scratch = scratch("stall");
    // Every topic at the full 1 kHz: ~6000 messages/s, far more than the socket buffers and
    // the server's 1024-message outbox hold while the client does not read.
    let cfg = scratch.join("flood.toml");
    std::fs::write(
        &cfg,
        format!(
            "include = {:?}\n[live]\nhz = 1000\n",
            repo("config/sim.toml").display().to_string()
        ),
    )
    .unwrap();
    let log = scratch.join("stall.mcap");
    let started = Instant::now();
    let mut run = Run::start(&mut run_cmd(&cfg, &log, 12, true));
    let url = run.live_url();
    let seen = client(&dir, &["stall", &url, "10"]);
    assert!(seen["received_before_pause"].as_u64().unwrap() >= 1);
    let summary = run.finish(Duration::from_secs(40));
    // On time, every tick run or accounted for, nothing lost from the log.
    assert!(
        started.elapsed() < Duration::from_secs(25),
        "{:?}",
        started.elapsed()
    );
    let timing = &summary["timing"];
    let ticks = timing["ticks"].as_u64().unwrap() + timing["skipped"].as_u64().unwrap();
    assert!(ticks >= 12_000, "{timing}");
    assert_eq!(summary["log"]["records_dropped"], 0, "{summary:#}");
    let live = &summary["live"];
    assert!(live["published"].as_u64().unwrap() > 20_000, "{live}");
    // The server dropped the stalled client's oldest messages and said so.
    assert!(live["overflow_notices"].as_u64().unwrap() >= 1, "{live}");
    let s = precess::log::summarize(&log).unwrap();
    assert!(s.live.unwrap()["overflow_notices"] >= 1);
}

#[test]
fn hil_sim_and_the_controller_both_serve_a_live_view() {
    let _g = serial();
    let Some(dir) = client_dir() else { return };
    let scratch = scratch("hil");
    let sim_log = scratch.join("sim.mcap");
    // A 1 s watchdog (heartbeat 500 ms): this test is about the live views, not about this
    // VM's stalls tripping the bridge (hil_pty tests that).
    let cfg = scratch.join("hil.toml");
    std::fs::write(
        &cfg,
        format!(
            "include = {:?}\n[backend.serial]\nheartbeat_ms = 500\n",
            repo("config/hil-serial.toml").display().to_string()
        ),
    )
    .unwrap();
    let cfg = cfg.display().to_string();
    let mut sim = common::hil::HilSim::start_with_options(
        "serial",
        &cfg,
        Some(&sim_log),
        &["--live=127.0.0.1:0"],
    );
    let since = Instant::now() - Duration::from_secs(60);
    let (_, line) = sim
        .wait_for(since, Duration::from_secs(10), |l| {
            l.starts_with("live ws://")
        })
        .expect("hil-sim printed its live URL");
    let sim_url = line.trim_start_matches("live ").to_owned();
    let log = scratch.join("ctl.mcap");
    let mut ctl = common::hil::controller("config/hil-serial.toml", &sim.port, 12.0, &log);
    ctl.args(["--live=127.0.0.1:0", "--json"]);
    let mut run = Run::start(&mut ctl);
    let ctl_url = run.live_url();
    eprintln!("hil-sim live view {sim_url}, controller live view {ctl_url}");
    std::thread::sleep(Duration::from_millis(500));
    if let Some(status) = run.child.try_wait().unwrap() {
        run.seen.extend(run.stderr.try_iter());
        panic!("controller exited early: {status}: {:?}", run.seen);
    }
    let d = dir.clone();
    let on_sim = std::thread::spawn(move || {
        client(
            &d,
            &[
                "full",
                &sim_url,
                "/dac/write,/far_end/applied,/shell/state,/actuation/command",
                "4",
            ],
        )
    });
    let on_ctl = client(&dir, &["full", &ctl_url, "/dac/write,/shell/measured", "4"]);
    let on_sim = on_sim.join().unwrap();
    run.finish(Duration::from_secs(40));
    sim.stop();
    for (seen, topics) in [
        (
            &on_ctl,
            &["/dac/write", "/shell/measured", "/actuation/command"][..],
        ),
        (
            &on_sim,
            &[
                "/dac/write",
                "/far_end/applied",
                "/shell/state",
                "/actuation/command",
            ][..],
        ),
    ] {
        for t in topics {
            let topic = &seen["topics"][t];
            assert!(topic["count"].as_u64().unwrap() >= 5, "{t}: {topic}");
            assert_eq!(topic["invalid"], 0, "{t}: {}", topic["first_invalid"]);
            assert_eq!(topic["reference"], Value::Null, "{t}");
        }
        assert_eq!(seen["refusals"].as_array().unwrap().len(), 2);
    }
    assert_eq!(on_sim["server_name"], "hil-sim");
    // Each view advertised exactly its own file's channels (hil-sim's has /far_end/applied).
    assert_eq!(advertised(&on_ctl), file_channels(&log));
    assert_eq!(advertised(&on_sim), file_channels(&sim_log));
}

#[test]
fn a_servo_run_serves_servo_state_decimated_like_every_per_tick_topic() {
    let _g = serial();
    let Some(dir) = client_dir() else { return };
    let scratch = scratch("servo");
    let log = scratch.join("servo.mcap");
    let mut run = Run::start(&mut run_cmd(&repo("config/servo.toml"), &log, 12, true));
    let url = run.live_url();
    let seen = client(
        &dir,
        &[
            "full",
            &url,
            "/servo/state,/actuation/command,/shell/measured,/events,/log",
            "4",
        ],
    );
    let summary = run.finish(Duration::from_secs(60));
    assert_eq!(summary["exit"], "completed", "{summary:#}");
    assert!(summary["servo"].is_object(), "{summary:#}");
    // The servo's channel is advertised like every channel of the file, schema for schema.
    let topics = seen["topics"].as_object().unwrap();
    let in_file = file_channels(&log);
    assert!(in_file.iter().any(|c| c.0 == "/servo/state"), "{in_file:?}");
    assert_eq!(advertised(&seen), in_file);
    for (topic, t) in topics {
        assert_eq!(t["reference"], Value::Null, "{topic}: $ref in the schema");
        assert_eq!(t["compile_error"], Value::Null, "{topic}");
        assert_eq!(t["invalid"], 0, "{topic}: {}", t["first_invalid"]);
    }
    // Logged every tick (1 kHz), sent at the 50 Hz decimation like the other per-tick topics.
    for topic in ["/servo/state", "/actuation/command", "/shell/state"] {
        let rate = topics[topic]["rate_hz"].as_f64().unwrap();
        assert!((30.0..=55.0).contains(&rate), "{topic}: {rate} Hz");
    }
}

// ---- addresses: no client needed ----

fn run_virtual(extra: &[&str], log: &Path) -> std::process::Output {
    precess()
        .args(["run", "--virtual-time", "--duration", "1", "--log"])
        .arg(log)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_port_in_use_is_bad_input_named_before_anything_is_output() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let dir = scratch("port");
    let log = dir.join("never.mcap");
    let out = run_virtual(&[&format!("--live={addr}")], &log);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&addr) && err.contains("in use"), "{err}");
    assert_eq!(err.lines().count(), 1, "only the error: {err}");
    assert!(out.stdout.is_empty());
    assert!(!log.exists(), "nothing was written");
}

#[test]
fn non_loopback_needs_live_bind_any_and_warns() {
    let dir = scratch("exposure");
    let log = dir.join("x.mcap");
    let out = run_virtual(&["--live=0.0.0.0:0"], &log);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("0.0.0.0:0") && err.contains("--live-bind-any"),
        "{err}"
    );
    assert!(!log.exists());
    let out = run_virtual(&["--live=0.0.0.0:0", "--live-bind-any"], &log);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning: the live view listens on 0.0.0.0:"),
        "{err}"
    );
    // A config path after --live is not taken for an address silently.
    let out = precess()
        .args(["run", "--virtual-time", "--live", "config/sim.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("\"config/sim.toml\"") && err.contains("--live=ADDR"),
        "{err}"
    );
}

#[test]
fn hil_sim_live_needs_a_log_and_a_free_port() {
    let bin = common::hil::hil_sim_bin();
    let out = Command::new(&bin)
        .args(["--pty", "--live=127.0.0.1:0", "config/hil-serial.toml"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--log"));
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let dir = scratch("hil-port");
    let out = Command::new(&bin)
        .args(["--pty", "--log"])
        .arg(dir.join("sim.mcap"))
        .arg(format!("--live={addr}"))
        .arg("config/hil-serial.toml")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&addr), "{err}");
    assert!(
        out.stdout.is_empty(),
        "no pseudo-terminal path before the error"
    );
}
