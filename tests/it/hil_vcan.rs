//! The `can` backend on a real SocketCAN interface (`vcan0`), against the CiA 401 module
//! of `precess::wire::peer` running on a second socket in a thread (what `hil-sim --can`
//! runs). Needs kernel CAN, so every test here is `#[ignore]`d on the host (reported as
//! ignored, never as a pass); `tests/vcan/run.sh` runs this same binary, built by `cargo test
//! --workspace`, with `--ignored` in a small VM (`ip link add dev vcan0 type vcan; ip link set
//! up vcan0`).

use crate::common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use precess::backend::link::can::{self, CanOpenParams, CanSettings};
use precess::backend::transport::CanLink;
use precess::backend::transport::SocketCanLink;
use precess::backend::{DacBackend, ErrorKind, RecoveryPoll, TripCause};
use precess::config::CalibrationConfig;
use precess::config::calibration_from;
use precess::wire::canopen::{FeedbackCodes, NmtState, NodeId, encode_tpdo1_feedback};
use precess::wire::peer::{CanOpenNode, PeerEvent, SafeReason};

const IFACE: &str = "vcan0";

fn cal() -> precess::wire::calibration::Calibration {
    calibration_from(&CalibrationConfig {
        gain_v_per_v: [200.0; 3],
        offset_v: [0.0; 3],
        dac_bits: 16,
        dac_min_v: -10.0,
        dac_max_v: 10.0,
    })
    .unwrap()
}

/// The module on its own socket, recording what it did.
struct Module {
    stop: Arc<AtomicBool>,
    events: Arc<Mutex<Vec<(Instant, PeerEvent)>>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Module {
    fn start(node: NodeId) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let events = Arc::new(Mutex::new(Vec::new()));
        let (s, e) = (Arc::clone(&stop), Arc::clone(&events));
        let thread = std::thread::spawn(move || {
            let mut link = SocketCanLink::open(IFACE).expect("open vcan0 (module side)");
            let mut m = CanOpenNode::new(node, cal());
            let t0 = Instant::now();
            let mut next_fb = Duration::ZERO;
            while !s.load(Ordering::SeqCst) {
                let now = t0.elapsed().as_nanos() as u64;
                if let Ok(Some(f)) = link.recv(Duration::from_millis(1))
                    && let Ok(step) = m.on_frame(&f, now)
                {
                    if let Some(r) = step.reply {
                        link.send(&r).unwrap();
                    }
                    if let Some(ev) = step.event {
                        e.lock().unwrap().push((Instant::now(), ev));
                    }
                }
                let p = m.poll(t0.elapsed().as_nanos() as u64);
                for f in p.frames() {
                    link.send(&f).unwrap();
                }
                if let Some(ev) = p.event {
                    e.lock().unwrap().push((Instant::now(), ev));
                }
                if m.state() == NmtState::Operational && t0.elapsed() >= next_fb {
                    next_fb = t0.elapsed() + Duration::from_millis(20);
                    let codes = FeedbackCodes {
                        theta_code: 0x8000,
                        phi_code: 1234,
                        w_a_code: -56,
                    };
                    link.send(&encode_tpdo1_feedback(node, codes)).unwrap();
                }
            }
        });
        Self {
            stop,
            events,
            thread: Some(thread),
        }
    }

    fn events(&self) -> Vec<(Instant, PeerEvent)> {
        self.events.lock().unwrap().clone()
    }
}

impl Drop for Module {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn settings(node: NodeId) -> CanSettings {
    CanSettings {
        interface: IFACE.into(),
        params: CanOpenParams {
            node,
            heartbeat_ms: 50,
            sync: true,
            readback: true,
            pacing: precess::backend::link::pacing::Pacing::new(20_000.0, 1000.0),
            calibration: cal(),
            armed: true,
        },
    }
}

#[test]
#[ignore = "needs vcan0 (kernel CAN): bash tests/vcan/run.sh runs it in a VM"]
fn vcan_startup_pdos_feedback_and_heartbeat_loss() {
    let _g = common::hil::serial_guard();
    let node = NodeId::new(5).unwrap();
    let module = Module::start(node);
    std::thread::sleep(Duration::from_millis(50));
    let mut b = can::open(&settings(node)).expect("start-up against the module");

    // Start-up: every SDO of the list acknowledged (readback mapping included), then NMT
    // start.
    let ev = module.events();
    let sdos = ev
        .iter()
        .filter(|(_, e)| matches!(e, PeerEvent::Sdo { accepted: true, .. }))
        .count();
    assert_eq!(
        sdos,
        precess::wire::canopen::STARTUP_SDO_COUNT + precess::wire::canopen::READBACK_SDO_COUNT,
        "{ev:?}"
    );
    assert!(
        ev.iter()
            .any(|(_, e)| matches!(e, PeerEvent::Nmt(precess::wire::canopen::NmtCommand::Start))),
        "{ev:?}"
    );

    // RPDO2: the quantised codes arrive (and are echoed: no readback trip); TPDO1 feedback
    // comes back.
    let volts = [750.0, -100.0, 1499.0];
    let want = cal().volts_to_codes(volts).map(|c| c.code);
    let mut measured = 0;
    for tick in 0..300 {
        b.write_volts(tick, volts).unwrap();
        if let Some(m) = b.telemetry().measured {
            measured += 1;
            assert!((m.phi_rad - 0.1234).abs() < 1e-9, "{m:?}");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(20));
    let codes = |ev: &[(Instant, PeerEvent)]| -> Vec<(Instant, [i32; 3])> {
        ev.iter()
            .filter_map(|(t, e)| match e {
                PeerEvent::Codes { codes, .. } => Some((*t, *codes)),
                _ => None,
            })
            .collect()
    };
    let got = codes(&module.events());
    assert!(got.len() > 100, "{} RPDO2 frames", got.len());
    assert_eq!(got.last().unwrap().1, want);
    assert!(measured >= 5, "{measured} feedback samples");

    // Heartbeat loss: the tick stops writing, the backend stops its heartbeat (gated on tick
    // liveness), the module trips after 2 × 50 ms, outputs the 0 V codes and goes
    // pre-operational (0x1029 = 0).
    let t_stop = Instant::now();
    std::thread::sleep(Duration::from_millis(600));
    let trip = module
        .events()
        .into_iter()
        .find(|(_, e)| {
            matches!(
                e,
                PeerEvent::SafeState {
                    reason: SafeReason::HeartbeatTimeout,
                    ..
                }
            )
        })
        .expect("the module did not trip on heartbeat loss");
    assert!(
        trip.0 - t_stop < Duration::from_millis(400),
        "{:?}",
        trip.0 - t_stop
    );

    // The tick comes back: the backend reports the trip (its own stall, or the module's
    // state / EMCY) instead of writing, so the module applies nothing until the start-up
    // runs again.
    let e = b.write_volts(300, volts).expect_err("a trip, not a write");
    assert_eq!(e.kind, ErrorKind::Tripped, "{e}");
    assert!(
        matches!(
            e.trip_cause(),
            Some(TripCause::Stall | TripCause::ModuleState | TripCause::Emcy)
        ),
        "{e}"
    );
    b.safe_state().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let after_trip: Vec<_> = codes(&module.events())
        .into_iter()
        .filter(|(t, _)| *t > trip.0)
        .collect();
    assert!(
        after_trip.is_empty(),
        "applied after its trip: {after_trip:?}"
    );

    // Recovery: the start-up again, then output resumes (from the caller's 0 V ramp).
    b.begin_recovery().unwrap();
    let t0 = Instant::now();
    loop {
        match b.poll_recovery() {
            RecoveryPoll::Ready => break,
            RecoveryPoll::Pending => {
                assert!(t0.elapsed() < Duration::from_secs(3), "recovery too slow");
                std::thread::sleep(Duration::from_millis(1));
            }
            RecoveryPoll::Failed(e) => panic!("recovery failed: {e}"),
        }
    }
    for tick in 400..500 {
        b.write_volts(tick, [0.0; 3]).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    b.safe_state().unwrap();
    std::thread::sleep(Duration::from_millis(20));
    let ev = module.events();
    assert!(ev.iter().any(|(_, e)| matches!(e, PeerEvent::Recovered)));
    let last = codes(&ev).last().unwrap().1;
    assert_eq!(last, [0, 0, 0]);
}

#[test]
#[ignore = "needs vcan0 (kernel CAN): bash tests/vcan/run.sh runs it in a VM"]
fn vcan_no_module_is_a_timeout() {
    let _g = common::hil::serial_guard();
    let node = NodeId::new(9).unwrap();
    let t0 = Instant::now();
    let e = can::open(&settings(node))
        .err()
        .expect("nobody answers the SDOs");
    assert_eq!(e.kind, ErrorKind::Timeout, "{e}");
    assert!(t0.elapsed() < Duration::from_secs(3));
}

/// The fault matrix on SocketCAN: `hil-sim --can vcan0 --fault ...` and `precess run` (the
/// `can` backend), both binaries in the VM, checked from both ends' logs like the
/// pseudo-terminal matrix of `tests/it/hil_faults.rs` (no `corrupt`: CAN frames carry a CRC).
#[test]
#[ignore = "needs vcan0 (kernel CAN): bash tests/vcan/run.sh runs it in a VM"]
fn vcan_fault_matrix() {
    use common::scenario::{self, Expect};
    const RESET: &[&str] = &["trip_far_end_reset"];
    let silent: &'static [&'static str] = &[
        "trip_module_heartbeat_lost",
        "trip_readback_lost",
        "trip_module_state",
        "trip_emcy",
    ];
    let cases: &[(&str, &[&str], Expect)] = &[
        ("reset", &["reset@1"], Expect::OneOf(RESET)),
        (
            "heartbeat-stop",
            &["heartbeat_stop@1:800ms"],
            Expect::OneOf(&["trip_module_heartbeat_lost"]),
        ),
        ("emcy", &["emcy@1"], Expect::OneOf(&["trip_emcy"])),
        ("bus-off", &["bus_off@1:300ms"], Expect::OneOf(silent)),
        ("stall-short", &["stall@1:150ms"], Expect::Safe),
        ("stall-long", &["stall@1:800ms"], Expect::OneOf(silent)),
        ("drop", &["drop=2%", "seed=3"], Expect::Safe),
        ("delay", &["delay=20ms"], Expect::Safe),
    ];
    for (name, faults, expect) in cases {
        scenario::repeat(name, "can", true, faults, *expect, false);
    }
    let c = scenario::repeat(
        "reset-stop",
        "can",
        false,
        &["reset@1"],
        Expect::OneOf(RESET),
        false,
    );
    assert_eq!(c.code, 1);
}

/// Red-team case 1 on SocketCAN: the controller stopped for 300 ms; with `recover` it
/// ramps in from 0 V, the far end never steps.
#[test]
#[ignore = "needs vcan0 (kernel CAN): bash tests/vcan/run.sh runs it in a VM"]
fn vcan_sigstop_recovers_from_0v() {
    use common::scenario;
    let _g = common::hil::serial_guard();
    for attempt in 1..=scenario::ATTEMPTS {
        let dir = common::scratch(&format!("vcan-sigstop-{attempt}"));
        let run = scenario::run(
            &dir,
            ("can", scenario::config("can", true)),
            &[],
            3.0,
            |ctl, sim| {
                sim.wait_for_session(Instant::now());
                std::thread::sleep(Duration::from_millis(1000));
                let pid = ctl.id() as i32;
                // SAFETY: signalling our own child.
                unsafe { libc::kill(pid, libc::SIGSTOP) };
                std::thread::sleep(Duration::from_millis(300));
                // SAFETY: as above.
                unsafe { libc::kill(pid, libc::SIGCONT) };
            },
        );
        let c = scenario::check_safety(&run, false);
        eprintln!(
            "vcan sigstop attempt {attempt}: exit {}, faults {:?}, {} recoveries; far end worst \
             step {:.1} V ({:.2} of the allowance)",
            c.code, c.faults, c.recoveries, c.far_end.worst_step_v, c.far_end.worst_ratio
        );
        if c.code == 0 && c.recoveries >= 1 {
            return;
        }
    }
    panic!(
        "no recovery after SIGSTOP in {} attempts",
        scenario::ATTEMPTS
    );
}

/// A controller killed with frames lost or late on the bus: the module at 0 V within its
/// watchdog.
#[test]
#[ignore = "needs vcan0 (kernel CAN): bash tests/vcan/run.sh runs it in a VM"]
fn vcan_killed_controller_module_at_0v() {
    common::scenario::killed("can", &["drop=2%", "seed=9"], 0.0);
    common::scenario::killed("can", &["delay=20ms"], 20.0);
}
