//! Hardware-in-the-loop over pseudo-terminals: `precess run` (backends `serial`, `slcan`)
//! against `hil-sim --pty`, in real time. Each test takes a few seconds; they run one at a
//! time (2 shared cores, real-time loops).

use crate::common;

use std::io::{Read, Write};
use std::time::{Duration, Instant};

use common::hil::{HilSim, controller, open_raw, serial_guard};
use common::logs::read_mcap;
use common::process::{assert_success, wait_with_timeout};
use common::scratch;
use precess::wire::serial_frame::{LinkState, SerialFrame, SerialMessage};
use serde_json::Value;

const SERIAL: (&str, &str) = ("serial", "config/hil-serial.toml");
const SLCAN: (&str, &str) = ("slcan", "config/hil-slcan.toml");

fn codes(v: &Value) -> [i64; 3] {
    let a = v["codes"].as_array().unwrap();
    [
        a[0].as_i64().unwrap(),
        a[1].as_i64().unwrap(),
        a[2].as_i64().unwrap(),
    ]
}

fn volts(v: &Value) -> [f64; 3] {
    let a = v["volts"].as_array().unwrap();
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn end_to_end((protocol, config): (&str, &str)) {
    let _g = serial_guard();
    let dir = scratch(&format!("e2e-{protocol}"));
    let (sim_log, ctl_log) = (dir.join("sim.mcap"), dir.join("ctl.mcap"));
    let sim = HilSim::start(protocol, config, Some(&sim_log));
    let out = controller(config, &sim.port, 2.0, &ctl_log)
        .output()
        .unwrap();
    assert_success(&out);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("quantisation step"), "{stderr}");
    // Let the last frames arrive, then stop hil-sim so that it finishes its log.
    std::thread::sleep(Duration::from_millis(300));
    assert!(sim.stop().success());

    let ctl = read_mcap(&ctl_log);
    let measured = ctl.get("/shell/measured").map_or(0, Vec::len);
    assert!(
        measured >= 50,
        "only {measured} /shell/measured messages in 2 s at 50 Hz"
    );
    let writes = &ctl["/dac/write"];
    assert!(writes.len() > 1000, "{} writes", writes.len());
    for w in writes {
        assert_eq!(w["result"], "ok", "{w}");
        assert_eq!(w["backend"], protocol);
    }
    assert!(
        writes
            .iter()
            .any(|w| codes(w).iter().any(|c| c.abs() > 1000))
    );
    let events = &ctl["/events"];
    assert!(events.iter().any(|e| e["kind"] == "armed"));
    assert!(
        events
            .iter()
            .any(|e| e["kind"] == "info" && e["detail"].as_str().unwrap().contains("quantisation"))
    );

    // hil-sim decoded exactly what the controller commanded after quantisation.
    let sim_writes = &read_mcap(&sim_log)["/dac/write"];
    assert!(
        sim_writes.len() * 2 > writes.len(),
        "hil-sim got {} of {} writes",
        sim_writes.len(),
        writes.len()
    );
    if protocol == "serial" {
        // Matched by the wire sequence number.
        let by_seq: std::collections::HashMap<u64, &Value> = writes
            .iter()
            .map(|w| (w["sequence"].as_u64().unwrap(), w))
            .collect();
        for s in sim_writes {
            let c = by_seq
                .get(&s["sequence"].as_u64().unwrap())
                .unwrap_or_else(|| panic!("hil-sim got a SET the controller never logged: {s}"));
            assert_eq!(codes(s), codes(c), "{s} vs {c}");
            assert_eq!(volts(s), volts(c), "{s} vs {c}");
        }
    } else {
        // CANopen RPDO2 has no sequence number: hil-sim's writes are a subsequence. The
        // 0 V codes the backend itself sends (after start-up, in the safe state) are not
        // tick writes: skip them.
        let mut it = writes.iter();
        for s in sim_writes.iter().filter(|s| codes(s) != [0; 3]) {
            let c = it
                .find(|c| codes(c) == codes(s))
                .unwrap_or_else(|| panic!("hil-sim got codes out of order or never sent: {s}"));
            assert_eq!(volts(s), volts(c));
        }
    }
}

#[test]
fn serial_end_to_end_decoded_codes_match() {
    end_to_end(SERIAL);
}

#[test]
fn slcan_end_to_end_decoded_codes_match() {
    end_to_end(SLCAN);
}

fn killed_controller((protocol, config): (&str, &str), reason: &str) {
    let _g = serial_guard();
    let dir = scratch(&format!("kill-{protocol}"));
    let mut sim = HilSim::start(protocol, config, None);
    let mut ctl = controller(config, &sim.port, 30.0, &dir.join("ctl.mcap"))
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    sim.wait_for_session(Instant::now());
    std::thread::sleep(Duration::from_millis(800));
    ctl.kill().unwrap(); // SIGKILL: no tear-down, the heartbeat just stops
    let t_kill = Instant::now();
    let _ = ctl.wait();
    let (t, line) = sim
        .wait_for(t_kill, Duration::from_secs(3), |l| {
            l.starts_with("safe_state")
        })
        .unwrap_or_else(|| panic!("no safe state after SIGKILL: {:?}", sim.seen));
    assert!(line.contains(&format!("reason={reason}")), "{line}");
    assert!(line.contains("volts=[0.0, 0.0, 0.0]"), "{line}");
    let since: f64 = line
        .split_whitespace()
        .find_map(|w| w.strip_prefix("since_last_ms="))
        .unwrap()
        .parse()
        .unwrap();
    // Heartbeat 100 ms; the module's timeout is 2 periods (+ the 1 ms poll, + VM jitter).
    assert!((200.0..400.0).contains(&since), "{line}");
    assert!(t - t_kill < Duration::from_millis(1000), "{:?}", t - t_kill);
}

#[test]
fn serial_sigkill_controller_bridge_goes_to_0v() {
    killed_controller(SERIAL, "watchdog");
}

#[test]
fn slcan_sigkill_controller_module_goes_to_0v() {
    killed_controller(SLCAN, "heartbeat_timeout");
}

fn stats_bad(line: &str) -> u64 {
    line.split_whitespace()
        .find_map(|w| w.strip_prefix("bad_frames="))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

fn garbage((protocol, config): (&str, &str), junk: &[&[u8]], min_bad: u64) {
    let _g = serial_guard();
    let dir = scratch(&format!("garbage-{protocol}"));
    let mut sim = HilSim::start(protocol, config, None);
    let t0 = Instant::now();
    {
        let mut f = open_raw(&sim.port);
        for chunk in junk {
            f.write_all(chunk).unwrap();
            std::thread::sleep(Duration::from_millis(60)); // idle gap: truncation is seen
        }
        let mut sink = [0u8; 4096];
        let _ = f.read(&mut sink); // BELs / ACKs, whatever came back
    }
    let line = sim
        .wait_for(t0, Duration::from_secs(3), |l| {
            l.starts_with("stats") && stats_bad(l) >= min_bad
        })
        .unwrap_or_else(|| panic!("bad frames not counted: {:?}", sim.seen));
    assert!(
        sim.child.try_wait().unwrap().is_none(),
        "hil-sim died: {line:?}"
    );
    // Still serving: a controller runs normally afterwards.
    let out = controller(config, &sim.port, 1.0, &dir.join("ctl.mcap"))
        .output()
        .unwrap();
    assert_success(&out);
    assert!(sim.stop().success());
}

#[test]
fn serial_garbage_counted_no_panic() {
    let good = SerialFrame {
        seq: 7,
        message: SerialMessage::Set {
            words: [1000, 2000, 3000],
        },
    }
    .encode();
    let mut bad_crc = good.as_bytes().to_vec();
    *bad_crc.last_mut().unwrap() ^= 0x5A;
    let mut bad_len = good.as_bytes().to_vec();
    bad_len[5] = 9;
    let truncated = &good.as_bytes()[..7];
    let hb = SerialFrame {
        seq: 8,
        message: SerialMessage::Heartbeat {
            state: LinkState::Safe,
        },
    }
    .encode();
    garbage(
        SERIAL,
        &[
            b"\x00\x01garbage\xff\xfe",
            &bad_crc,
            &bad_len,
            truncated,
            &[0xA5, 0x07, 0x01],
            hb.as_bytes(),
        ],
        4,
    );
}

#[test]
fn slcan_garbage_counted_no_panic() {
    garbage(
        SLCAN,
        &[
            b"hello\r",
            b"t12\r",
            b"tZZZ0\r",
            b"t30069\r",
            &[b'A'; 40],
            b"\r",
            b"\x00\xff\xfe\r",
        ],
        4,
    );
}

fn port_vanishes((protocol, config): (&str, &str)) {
    let _g = serial_guard();
    let dir = scratch(&format!("vanish-{protocol}"));
    let log = dir.join("ctl.mcap");
    let mut sim = HilSim::start(protocol, config, None);
    let mut ctl = controller(config, &sim.port, 30.0, &log)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    sim.wait_for_session(Instant::now());
    std::thread::sleep(Duration::from_millis(500));
    sim.child.kill().unwrap(); // the pseudo-terminal master vanishes
    let status = wait_with_timeout(&mut ctl, Duration::from_secs(5))
        .expect("the controller did not exit after the port vanished");
    let mut err = String::new();
    ctl.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("backend fault"), "{err}");
    let s = precess::log::summarize(&log).unwrap();
    assert!(!s.truncated, "log not finished: {s}");
    assert!(!s.faults.is_empty(), "no fault event: {s}");
    assert!(
        s.faults
            .iter()
            .any(|f| f.detail.contains("disconnected") || f.detail.contains("timeout")),
        "{:?}",
        s.faults
    );
}

#[test]
fn serial_port_vanishes_controller_exits_1() {
    port_vanishes(SERIAL);
}

#[test]
fn slcan_port_vanishes_controller_exits_1() {
    port_vanishes(SLCAN);
}
