//! `hil-sim`: the simulated HVA1500-3 amplifier + shell on the far end of the controller's
//! wire (SPEC §6, §9).
//!
//! ```text
//! hil-sim --pty | --serial PATH | --can IFACE [--protocol serial|slcan] [--log FILE]
//!         [--feedback-hz HZ] [--feedback-latency-ms MS] [--feedback-noise-rad RAD]
//!         [--feedback-seed N] [--feedback-stop-after-s S] [--lag-ms MS]
//!         [--fault ITEM]... CONFIG
//! ```
//!
//! The shell is CONFIG's `[shell]`/`[actuators]` with its `[plant]` overrides; the feedback
//! is sampled, delayed and noisy like a camera rig's (`precess::sense::sim`).
//!
//! One thread, one `poll` loop ([`session`]): read the wire (≤ 1 ms, through the
//! controller's own transports, [`port`]), answer at once with the shared state machines
//! (`precess::wire::peer`: the serial bridge, or an SLCAN adapter in front of a CiA 401
//! module, [`far_end`]), step amplifier + shell every millisecond of real time ([`plant`]),
//! send the measured state back at `--feedback-hz`, apply the module's safe state when the
//! controller's heartbeat / frames stop. Serves one controller after another until
//! SIGINT/SIGTERM. `--fault` injects the faults of [`fault`] (a schedule from each session's
//! first frame, and rates).
//!
//! Standard output, one line each, flushed: the pseudo-terminal path first (`--pty`; the
//! interface name with `--can`), then
//! `session ...`, `safe_state reason=... since_last_ms=... volts=[...]`, `recovered`,
//! `nmt ...`, `sdo ...`, `stats frames=N bad_frames=M` (at most twice a second, when the
//! counts change), `fault ITEM` and `fault_end ...` (`--fault`). Exit codes ([`args`]): 0 after a signal, 2 bad input, 1 runtime failure.

mod args;
mod far_end;
mod fault;
mod log;
mod plant;
mod port;
mod session;

use std::io::Write as _;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::Parser;
use precess::backend::BackendKind;
use precess::backend::transport::{SerialIo, SocketCanLink};
use precess::config::live::{check_exposure, parse_bind};
use precess::config::{Config, calibration_from};
use precess::log::LiveServer;
use precess::log::live;
use precess::log::messages::EventKind;
use precess::wire::calibration::Calibration;
use precess::wire::canopen::NodeId;

use args::{Args, Failure, Protocol};
use far_end::FarEnd;
use far_end::can::SocketCanEnd;
use far_end::serial::SerialBridgeEnd;
use far_end::slcan::SlcanEnd;
use fault::{FaultPlan, Injector, Wire};
use plant::Plant;
use port::Port;
use session::Session;

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// One line on stdout, flushed at once (the tests and scripts read it as it comes).
fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => f.report(),
    }
}

/// The module's node id and the controller's heartbeat period, ms, from the config's
/// backend (the serial bridge has no node id; its watchdog uses the heartbeat too).
fn node_and_heartbeat(cfg: &Config) -> (u8, u32) {
    match cfg.backend.kind {
        BackendKind::Can => {
            let c = cfg.backend.can.clone().unwrap_or_default();
            (c.node_id, c.heartbeat_ms)
        }
        BackendKind::Slcan => {
            let c = cfg.backend.slcan.clone().unwrap_or_default();
            (c.node_id, c.heartbeat_ms)
        }
        _ => {
            let s = cfg.backend.serial.clone().unwrap_or_default();
            (1, s.heartbeat_ms)
        }
    }
}

/// Opens the port the arguments name and the far end that answers on it.
fn open_wire(
    a: &Args,
    cfg: &Config,
    protocol: Protocol,
    (node, heartbeat_ms): (NodeId, u32),
    cal: Calibration,
) -> Result<(Port, Box<dyn FarEnd>), Failure> {
    let runtime = |e: precess::backend::BackendError| Failure::Runtime(e.source.to_string());
    if let Some(iface) = &a.can {
        let link = SocketCanLink::open(iface).map_err(runtime)?;
        // Like the pseudo-terminal's path: the device a controller is given with --port.
        say(iface);
        return Ok((Port::Can(link), Box::new(SocketCanEnd::new(node, cal))));
    }
    let kind = match protocol {
        Protocol::Slcan => BackendKind::Slcan,
        Protocol::Serial => BackendKind::Serial,
    };
    let io = if a.pty {
        let io = SerialIo::open_pty(kind).map_err(runtime)?;
        say(io.path());
        io
    } else if let Some(p) = &a.serial {
        let baud = match protocol {
            Protocol::Slcan => cfg.backend.slcan.as_ref().map_or(115_200, |s| s.baud),
            Protocol::Serial => cfg.backend.serial.as_ref().map_or(115_200, |s| s.baud),
        };
        SerialIo::open(kind, p, baud).map_err(runtime)?
    } else {
        return Err(Failure::BadInput(
            "give one of --pty, --serial PATH, --can IFACE".into(),
        ));
    };
    let far: Box<dyn FarEnd> = match protocol {
        Protocol::Serial => Box::new(SerialBridgeEnd::new(cal, heartbeat_ms.saturating_mul(2))),
        Protocol::Slcan => Box::new(SlcanEnd::new(node, cal)),
    };
    Ok((Port::Bytes(io), far))
}

/// Binds the live view if `--live` was given (before anything is printed: a port in use is
/// exit 2 naming it).
fn start_live(a: &Args, cfg: &Config) -> Result<Option<LiveServer>, Failure> {
    let Some(addr) = &a.live else {
        return Ok(None);
    };
    let bad = |e: &dyn std::fmt::Display| Failure::BadInput(format!("--live: {e}"));
    let bind =
        parse_bind(addr.as_deref().unwrap_or(args::DEFAULT_LIVE_BIND)).map_err(|e| bad(&e))?;
    let exposed = check_exposure(bind, a.live_bind_any).map_err(|e| bad(&e))?;
    let server = LiveServer::start(&live::LiveOptions {
        bind,
        hz: cfg.live.hz,
        name: "hil-sim".to_owned(),
    })
    .map_err(|e| match e {
        live::LiveError::Start { .. } => Failure::Runtime(format!("--live: {e}")),
        e => bad(&e),
    })?;
    if exposed {
        eprintln!(
            "hil-sim: warning: the live view listens on {} (not loopback): anyone who can \
             reach this machine can watch (read-only)",
            server.local_addr()
        );
    }
    Ok(Some(server))
}

fn run(a: Args) -> Result<(), Failure> {
    let cfg = Config::load(&a.config).map_err(|e| Failure::BadInput(e.to_string()))?;
    let bad = |m: String| Failure::BadInput(format!("{}: {m}", a.config.display()));
    let cal_cfg = cfg
        .backend
        .calibration
        .as_ref()
        .ok_or_else(|| bad("hil-sim needs [backend.calibration] (the module's DAC)".into()))?;
    let cal = calibration_from(cal_cfg).map_err(|e| bad(format!("backend.calibration: {e}")))?;
    // The simulated shell: [shell]/[actuators] with the [plant] overrides.
    let shell = cfg.plant_shell_params().map_err(|e| bad(e.to_string()))?;
    let act = cfg
        .plant_actuator_params()
        .map_err(|e| bad(e.to_string()))?;
    a.check()?;
    let protocol = a.protocol.unwrap_or(match cfg.backend.kind {
        BackendKind::Slcan | BackendKind::Can => Protocol::Slcan,
        _ => Protocol::Serial,
    });
    let (node_id, heartbeat_ms) = node_and_heartbeat(&cfg);
    let node = NodeId::new(node_id).map_err(|e| bad(e.to_string()))?;
    let plan = FaultPlan::parse(&a.fault).map_err(|e| Failure::BadInput(e.to_string()))?;
    let wire = match (&a.can, protocol) {
        (Some(_), _) => Wire::Can,
        (None, Protocol::Slcan) => Wire::Slcan,
        (None, Protocol::Serial) => Wire::Serial,
    };
    plan.check(wire)
        .map_err(|e| Failure::BadInput(e.to_string()))?;

    // SAFETY: the handler only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }

    precess::log::live::install_stderr_subscriber();
    let live = start_live(&a, &cfg)?;
    let (port, far) = open_wire(&a, &cfg, protocol, (node, heartbeat_ms), cal)?;
    if let Some(server) = &live {
        say(&format!("live {}", server.url()));
    }
    let log = log::SimLog::open(a.log.as_deref(), &cfg, live.clone())?;
    let plant = Plant::new(cal, shell, &act, cfg.plant_fidelity(), a.lag_ms);
    let faults = !plan.is_empty();
    let session = Session::new(port, far, plant, log, Injector::new(plan));
    if faults {
        session.event(EventKind::Info, format!("faults {}", a.fault.join(" ")));
    }
    session.event(
        EventKind::Start,
        format!("hil-sim {protocol:?} node={node} heartbeat_ms={heartbeat_ms}"),
    );
    eprintln!(
        "hil-sim: {} on {}, watchdog {} ms",
        match wire {
            Wire::Can => "CANopen",
            Wire::Slcan => "Slcan",
            Wire::Serial => "Serial",
        },
        match (&a.can, &a.serial) {
            (Some(c), _) => c.clone(),
            (_, Some(s)) => s.clone(),
            _ => "pty".into(),
        },
        2 * heartbeat_ms
    );
    let sensor = precess::sense::SimSensor::new(
        precess::sense::SensorSpec {
            rate_hz: a.feedback_hz,
            latency_s: a.feedback_latency_ms * 1e-3,
            noise_rad: a.feedback_noise_rad,
            quantisation_rad: 0.0,
            seed: a.feedback_seed,
            stop_after_s: None,
        },
        precess::model::AxisMap::of_shell(&shell),
    );
    let result = session.run(&STOP, sensor, a.feedback_stop_after_s);
    if let Some(server) = &live {
        server.stop();
    }
    result
}
