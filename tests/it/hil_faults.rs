//! The fault matrix over pseudo-terminals (serial and slcan) and the regressions of the
//! red-team cases 1 (SIGSTOP of the controller) and 6 (flipped hex digits on SLCAN), all
//! checked from both ends' logs (docs/safety.md, docs/testing.md):
//!
//! - always ([`scenario::check_safety`]): exit 0 or 1 as documented, both logs finished,
//!   the run ending at 0 V, and at the far end nothing outside the window, no step beyond
//!   the slew limit, 0 V at the end;
//! - per scenario: the trip (or fault) the fault must cause, exit 1 with `on_trip = "stop"`,
//!   recovery with `"recover"`.
//!
//! This VM stalls 47–300 ms on its own, which can trip a run before its fault does: a run
//! whose expectation is not met for that reason is repeated (at most [`ATTEMPTS`] times);
//! the safety checks hold on every attempt.

use crate::common;

use std::time::{Duration, Instant};

use common::hil::serial_guard;
use common::scenario::{self, ATTEMPTS, Checked, Expect, Run, config, epoch_ns};
use common::scratch;

const SERIAL: &str = "serial";
const SLCAN: &str = "slcan";

/// A reset: the boot-up message (CANopen) or the bridge's NACK "not initialised" — or,
/// first, its HEARTBEAT saying safe (serial).
const RESET: &[&str] = &["trip_far_end_reset", "trip_far_end_safe"];
const MODULE_SILENT: &[&str] = &[
    "trip_module_heartbeat_lost",
    "trip_readback_lost",
    "trip_module_state",
    "trip_emcy",
];

#[test]
fn serial_fault_matrix() {
    let cases: &[(&str, &[&str], Expect)] = &[
        ("reset", &["reset@1"], Expect::OneOf(RESET)),
        ("heartbeat-stop", &["heartbeat_stop@1:1s"], Expect::Safe),
        ("stall-short", &["stall@1:150ms"], Expect::Safe),
        (
            "stall-long",
            &["stall@1:800ms"],
            Expect::OneOf(&["backend_timeout", "trip_far_end_safe"]),
        ),
        ("drop", &["drop=2%", "seed=3"], Expect::Safe),
        ("delay", &["delay=20ms"], Expect::Safe),
        ("corrupt", &["corrupt=0.05%", "seed=5"], Expect::Safe),
    ];
    for (name, faults, expect) in cases {
        scenario::repeat(name, SERIAL, true, faults, *expect, false);
    }
    // With on_trip = "stop" a trip ends the run: exit 1, the fault names it.
    let c = scenario::repeat(
        "reset-stop",
        SERIAL,
        false,
        &["reset@1"],
        Expect::OneOf(RESET),
        false,
    );
    assert_eq!(c.code, 1);
}

#[test]
fn slcan_fault_matrix() {
    let cases: &[(&str, &[&str], Expect)] = &[
        ("reset", &["reset@1"], Expect::OneOf(RESET)),
        (
            "heartbeat-stop",
            &["heartbeat_stop@1:800ms"],
            Expect::OneOf(&["trip_module_heartbeat_lost"]),
        ),
        ("emcy", &["emcy@1"], Expect::OneOf(&["trip_emcy"])),
        (
            "bus-off",
            &["bus_off@1:300ms"],
            Expect::OneOf(MODULE_SILENT),
        ),
        ("stall-short", &["stall@1:150ms"], Expect::Safe),
        (
            "stall-long",
            &["stall@1:800ms"],
            Expect::OneOf(&[
                "backend_timeout",
                "trip_module_heartbeat_lost",
                "trip_readback_lost",
                "trip_module_state",
                "trip_emcy",
            ]),
        ),
        ("drop", &["drop=2%", "seed=3"], Expect::Safe),
        ("delay", &["delay=20ms"], Expect::Safe),
        ("corrupt", &["corrupt=0.02%", "seed=5"], Expect::Safe),
    ];
    for (name, faults, expect) in cases {
        let corrupting = faults.iter().any(|f| f.starts_with("corrupt"));
        scenario::repeat(name, SLCAN, true, faults, *expect, corrupting);
    }
    for (name, faults, reasons) in [
        ("reset-stop", ["reset@1"], RESET),
        ("emcy-stop", ["emcy@1"], &["trip_emcy"][..]),
        (
            "heartbeat-stop-stop",
            ["heartbeat_stop@1"],
            &["trip_module_heartbeat_lost"][..],
        ),
    ] {
        let c = scenario::repeat(name, SLCAN, false, &faults, Expect::OneOf(reasons), false);
        assert_eq!(c.code, 1);
        assert_eq!(c.recoveries, 0);
    }
}

/// Red-team case 1: the controller stopped (SIGSTOP) for 300 ms — longer than the far end's
/// 200 ms watchdog — then resumed. Before: the next RPDO2 applied ~1477 V at once, exit 0,
/// no event. Now: no step at the far end; `stop` exits 1 with the trip; `recover` ramps in
/// from 0 V with a `recovered` event.
fn sigstop(protocol: &str, recover: bool) -> (Checked, f64) {
    let _g = serial_guard();
    for attempt in 1..=ATTEMPTS {
        let dir = scratch(&format!("sigstop-{protocol}-{recover}-{attempt}"));
        let (mut stop_at_ns, mut cont_at_ns) = (0, 0);
        let run: Run = scenario::run(
            &dir,
            (protocol, config(protocol, recover)),
            &[],
            3.0,
            |ctl, sim| {
                sim.wait_for_session(Instant::now());
                std::thread::sleep(Duration::from_millis(1000));
                let pid = ctl.id() as i32;
                stop_at_ns = epoch_ns();
                // SAFETY: signalling our own child.
                unsafe { libc::kill(pid, libc::SIGSTOP) };
                std::thread::sleep(Duration::from_millis(300));
                cont_at_ns = epoch_ns();
                // SAFETY: as above.
                unsafe { libc::kill(pid, libc::SIGCONT) };
            },
        );
        let c = scenario::check_safety(&run, false);
        // The far end went to 0 V by itself during the stop (else the stop was too short to
        // matter: the VM was slow to deliver the signal).
        let far_end_tripped = run.sim_lines.iter().any(|l| {
            l.starts_with("safe_state reason=watchdog")
                || l.starts_with("safe_state reason=heartbeat_timeout")
        });
        // The stop's trip: the first one logged after the SIGSTOP (the VM may have tripped
        // the run on its own before: then the attempt is repeated).
        let trips: Vec<_> = c
            .events
            .iter()
            .filter(|e| e.reason().is_some_and(|r| r.starts_with("trip_")))
            .collect();
        let natural_first = trips.first().is_some_and(|e| e.log_time_ns < stop_at_ns);
        let first_trip = trips.iter().find(|e| e.log_time_ns >= stop_at_ns);
        let latency_ms = first_trip.map_or(f64::NAN, |e| {
            (e.log_time_ns as f64 - cont_at_ns as f64) * 1e-6
        });
        eprintln!(
            "sigstop [{protocol}, {}] attempt {attempt}: exit {}, faults {:?}, {} recoveries, \
             the stop's trip {:?} logged {latency_ms:.1} ms after SIGCONT; far end: worst \
             step {:.1} V ({:.2} of the allowance), its own safe state: {far_end_tripped}",
            if recover { "recover" } else { "stop" },
            c.code,
            c.faults,
            c.recoveries,
            first_trip.and_then(|e| e.reason()),
            c.far_end.worst_step_v,
            c.far_end.worst_ratio,
        );
        // What the far end applied after it dropped to 0 V by itself: with "stop" nothing
        // but 0 V; with "recover" a ramp from 0 V — its first value within one slew step.
        let applied = common::far_end::applied(&run.sim_log);
        for i in (0..applied.len()).filter(|&i| {
            matches!(
                applied[i].msg.source.as_str(),
                "watchdog" | "heartbeat_timeout"
            )
        }) {
            let next = applied[i + 1..].iter().find(|a| a.by_controller());
            if let Some(n) = next {
                let peak = n.msg.volts.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if recover {
                    assert!(peak <= 20.0, "resumed at {:?}, not from 0 V", n.msg.volts);
                } else {
                    assert!(
                        peak <= scenario::LSB_V,
                        "output after the trip: {:?}",
                        n.msg
                    );
                }
            }
        }
        let met = far_end_tripped
            && !natural_first
            && first_trip.is_some()
            && if recover {
                c.code == 0 && c.recoveries >= 1
            } else {
                c.code == 1 && c.recoveries == 0
            };
        if met {
            return (c, latency_ms);
        }
    }
    panic!("sigstop [{protocol}, recover={recover}]: no clean trip in {ATTEMPTS} attempts");
}

#[test]
fn redteam1_sigstop_slcan_stop_exits_1_with_the_trip() {
    let (c, _) = sigstop(SLCAN, false);
    assert!(
        c.faults[0].starts_with("trip_"),
        "the fault names the trip: {:?}",
        c.faults
    );
}

#[test]
fn redteam1_sigstop_slcan_recover_ramps_from_0v() {
    sigstop(SLCAN, true);
}

#[test]
fn redteam1_sigstop_serial_stop_exits_1_with_the_trip() {
    let (c, _) = sigstop(SERIAL, false);
    assert!(c.faults[0].starts_with("trip_"), "{:?}", c.faults);
}

#[test]
fn redteam1_sigstop_serial_recover_ramps_from_0v() {
    sigstop(SERIAL, true);
}

/// Red-team case 6: single hex digits flipped on the SLCAN line made the module apply wrong
/// voltages while `ok` was logged. Now every applied code set that the controller did not
/// send is answered by a `readback_mismatch` trip, and the far end is at 0 V (or back on
/// the commanded codes) within a few milliseconds.
#[test]
fn redteam6_slcan_corruption_caught_by_readback() {
    let _g = serial_guard();
    let mut caught = 0;
    let mut worst_exposure_ms: f64 = 0.0;
    for attempt in 1..=ATTEMPTS + 2 {
        let dir = scratch(&format!("corrupt-hex-{attempt}"));
        let seed = format!("seed={attempt}");
        let run = scenario::run(
            &dir,
            (SLCAN, "tests/fixtures/hil/slcan-recover-many.toml"),
            &["corrupt_hex=0.05%", &seed],
            2.5,
            |_, _| {},
        );
        let sent = scenario::sent_codes(&run.ctl_log);
        let applied = common::far_end::applied(&run.sim_log);
        let wrong: Vec<usize> = (0..applied.len())
            .filter(|&i| {
                applied[i].by_controller() && !scenario::was_sent(&sent, applied[i].msg.codes)
            })
            .collect();
        let c = scenario::check_safety(&run, true);
        // Each wrong code set is left within a few ms (for 0 V, or for codes the controller
        // did send: a frame already on its way), and the controller saw it: a readback trip
        // logged within 100 ms (or an adapter BEL just before, which ends the run at once).
        let mut worst_detect_ms: f64 = 0.0;
        for &i in &wrong {
            let w = &applied[i];
            let next = applied
                .get(i + 1)
                .unwrap_or_else(|| panic!("the run ended on wrong codes {:?}", w.msg));
            let exposure_ms = (next.msg.t_s - w.msg.t_s) * 1e3;
            worst_exposure_ms = worst_exposure_ms.max(exposure_ms);
            assert!(exposure_ms < 100.0, "wrong codes held {exposure_ms:.1} ms");
            let seen = c.events.iter().find(|e| {
                let dt_ms = (e.log_time_ns as f64 - w.log_time_ns as f64) * 1e-6;
                matches!(
                    e.reason(),
                    Some("trip_readback_mismatch" | "backend_protocol")
                ) && (-20.0..100.0).contains(&dt_ms)
            });
            let seen = seen.unwrap_or_else(|| {
                panic!("wrong codes {:?} applied, no trip: {:?}", w.msg, c.faults)
            });
            worst_detect_ms =
                worst_detect_ms.max((seen.log_time_ns as f64 - w.log_time_ns as f64) * 1e-6);
        }
        let mismatches = c
            .faults
            .iter()
            .filter(|f| *f == "trip_readback_mismatch")
            .count();
        eprintln!(
            "corrupt_hex attempt {attempt}: exit {}, faults {:?}, {} wrong code sets applied, \
             {mismatches} readback trips, worst exposure {worst_exposure_ms:.2} ms, worst \
             detection {worst_detect_ms:.2} ms",
            c.code,
            c.faults,
            wrong.len()
        );
        caught += mismatches;
        if caught >= 2 {
            return;
        }
    }
    panic!(
        "the readback caught {caught} corrupted frames in {} runs",
        ATTEMPTS + 2
    );
}

/// A controller killed (SIGKILL: no tear-down) while faults are on the wire: the far end is
/// at 0 V within its watchdog, whatever the faults did before.
#[test]
fn killed_controller_far_end_at_0v_within_its_watchdog() {
    for (protocol, faults, late_ms) in [
        (SERIAL, &["drop=2%", "seed=9"][..], 0.0),
        (SERIAL, &["delay=20ms"][..], 20.0),
        (SLCAN, &["drop=2%", "seed=9"][..], 0.0),
        (SLCAN, &["delay=20ms"][..], 20.0),
    ] {
        scenario::killed(protocol, faults, late_ms);
    }
}

/// A bad `--fault` item is exit 2 naming it, before anything is opened.
#[test]
fn bad_fault_items_exit_2_naming_the_item() {
    for (args, want) in [
        (
            &["--pty", "--fault", "boom@1"][..],
            "hil-sim: --fault boom@1: unknown fault (reset, heartbeat_stop, emcy, bus_off, stall)",
        ),
        (
            &["--pty", "--fault", "stall@1"][..],
            "hil-sim: --fault stall@1: needs a duration: stall@T:D, e.g. stall@2:300ms",
        ),
        (
            &["--pty", "--protocol", "serial", "--fault", "emcy@2"][..],
            "hil-sim: --fault emcy@2: does not apply to --protocol serial: a CANopen fault",
        ),
        (
            &["--pty", "--fault", "drop=1%", "--fault", "drop=2%"][..],
            "hil-sim: --fault drop=2%: given twice",
        ),
    ] {
        let out = std::process::Command::new(common::hil::hil_sim_bin())
            .args(args)
            .arg("config/hil-slcan.toml")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim_end(), want, "{args:?}");
        assert!(out.stdout.is_empty(), "nothing opened: {:?}", out.stdout);
    }
}
