//! `hil-sim`: the simulated HVA1500-3 amplifier + shell on the far end of the controller's
//! wire (SPEC §6, §9).
//!
//! ```text
//! hil-sim --pty | --serial PATH | --can IFACE [--protocol serial|slcan] [--log FILE] CONFIG
//! ```
//!
//! One thread, one `poll` loop: read the wire (≤ 1 ms), answer at once with the shared
//! codecs (`precess::wire::peer`: the serial bridge, or an SLCAN adapter in front of a
//! CiA 401 module), step amplifier + shell every millisecond of real time, send the
//! measured state back at `--feedback-hz`, apply the module's safe state when the
//! controller's heartbeat / frames stop. Serves one controller after another until
//! SIGINT/SIGTERM.
//!
//! Standard output, one line each, flushed: the pseudo-terminal path first (`--pty`), then
//! `session ...`, `safe_state reason=... since_last_ms=... volts=[...]`, `recovered`,
//! `nmt ...`, `sdo ...`, `stats frames=N bad_frames=M` (at most twice a second, when the
//! counts change). Exit codes: 0 after a signal, 2 bad input, 1 runtime failure.

use std::io::Write as _;
use std::os::fd::{AsRawFd, OwnedFd};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use clap::{Parser, ValueEnum};
use precess::backend::sim::{SimBackend, SimFidelity};
use precess::backend::transport::{SerialIo, poll_read};
use precess::backend::{DacBackend, Telemetry};
use precess::config::calibration_from;
use precess::config::{BackendKind, Config, Fidelity};
use precess::log::messages::EventKind;
use precess::log::{
    ActuationCommand, DacWrite, EventDetail, LogOptions, LogSender, LogWriter, Record, ShellState,
    WriteResult,
};
use precess::wire::calibration::{Calibration, Channel};
use precess::wire::canopen::{
    self, CanFrame, FeedbackCodes, NmtState, NodeId, encode_tpdo1_feedback,
};
use precess::wire::peer::{CanOpenNode, PeerEvent, SerialBridge};
use precess::wire::serial_frame::{SerialFrameDecoder, SerialMessage};
use precess::wire::slcan::{SlcanCommand, SlcanCommandParser, SlcanReply};

/// The amplifier's hard output window (SPEC §4), volts.
const WINDOW_V: (f64, f64) = (-500.0, 1500.0);
/// Model step, ns (1 kHz real time).
const STEP_NS: u64 = 1_000_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Protocol {
    /// The binary serial D/A bridge protocol (docs/serial-protocol.md).
    Serial,
    /// A Lawicel SLCAN adapter in front of a CANopen CiA 401 module.
    Slcan,
}

/// Simulated HVA1500-3 amplifier + shell for hardware-in-the-loop runs.
#[derive(Debug, Parser)]
#[command(name = "hil-sim", version)]
struct Args {
    /// Create a pseudo-terminal and print its path on the first line of stdout.
    #[arg(long, conflicts_with_all = ["serial", "can"])]
    pty: bool,
    /// Listen on this serial device.
    #[arg(long, value_name = "PATH", conflicts_with = "can")]
    serial: Option<String>,
    /// Listen on this SocketCAN interface (CANopen directly).
    #[arg(long, value_name = "IFACE")]
    can: Option<String>,
    /// Wire protocol on a pseudo-terminal or serial device (default: from the config's
    /// backend.kind, else serial).
    #[arg(long, value_enum)]
    protocol: Option<Protocol>,
    /// Write an MCAP log of what hil-sim received and simulated.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Rate of the measured-state feedback, Hz.
    #[arg(long, default_value_t = 50.0)]
    feedback_hz: f64,
    /// Amplifier first-order lag time constant, ms (0: ideal amplifier).
    #[arg(long, default_value_t = 0.0)]
    lag_ms: f64,
    /// The run configuration the controller uses (shell, calibration, CANopen settings).
    config: PathBuf,
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(m)) => {
            eprintln!("hil-sim: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Runtime(m)) => {
            eprintln!("hil-sim: {m}");
            ExitCode::from(1)
        }
    }
}

enum Failure {
    BadInput(String),
    Runtime(String),
}

/// The wire: bytes (pseudo-terminal, serial device) or CAN frames.
enum Port {
    Pty(OwnedFd),
    Serial(SerialIo),
    Can(precess::backend::transport::SocketCanLink),
}

impl Port {
    /// Reads bytes within `timeout`: `Ok(0)` nothing; `Err` when no peer is attached.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> std::io::Result<usize> {
        match self {
            Port::Pty(fd) => poll_read(fd.as_raw_fd(), buf, timeout),
            Port::Serial(s) => s.read_timeout(buf, timeout),
            Port::Can(_) => Ok(0),
        }
    }

    fn write(&mut self, bytes: &[u8]) {
        match self {
            Port::Pty(fd) => {
                let mut off = 0;
                while off < bytes.len() {
                    // SAFETY: valid buffer and descriptor.
                    let n = unsafe {
                        libc::write(
                            fd.as_raw_fd(),
                            bytes[off..].as_ptr().cast(),
                            bytes.len() - off,
                        )
                    };
                    if n <= 0 {
                        return;
                    }
                    off += n as usize;
                }
            }
            Port::Serial(s) => {
                let _ = s.write_all(bytes);
            }
            Port::Can(_) => {}
        }
    }
}

fn open_pty() -> Result<(OwnedFd, PathBuf), Failure> {
    use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};
    let r = nix::pty::openpty(None, None).map_err(|e| Failure::Runtime(format!("openpty: {e}")))?;
    let mut t = tcgetattr(&r.slave).map_err(|e| Failure::Runtime(format!("tcgetattr: {e}")))?;
    cfmakeraw(&mut t);
    tcsetattr(&r.slave, SetArg::TCSANOW, &t)
        .map_err(|e| Failure::Runtime(format!("tcsetattr: {e}")))?;
    let path =
        nix::unistd::ttyname(&r.slave).map_err(|e| Failure::Runtime(format!("ttyname: {e}")))?;
    // The controller opens the slave itself (exclusively); ours is closed so that its
    // hang-up is seen.
    drop(r.slave);
    Ok((r.master, path))
}

/// Amplifier (calibration inverse, window clamp, first-order lag) + shell model.
struct Plant {
    cal: Calibration,
    shell: SimBackend,
    target_v: [f64; 3],
    out_v: [f64; 3],
    clamped: [bool; 3],
    lag_ms: f64,
    tick: u64,
}

impl Plant {
    fn set_codes(&mut self, codes: [i32; 3]) {
        for ch in Channel::ALL {
            let v = self.cal.code_to_volts(ch, codes[ch.index()]);
            let c = v.clamp(WINDOW_V.0, WINDOW_V.1);
            self.clamped[ch.index()] = c != v;
            self.target_v[ch.index()] = c;
        }
    }

    fn step(&mut self) {
        let a = if self.lag_ms > 0.0 {
            1.0 - (-1.0 / self.lag_ms).exp()
        } else {
            1.0
        };
        for i in 0..3 {
            self.out_v[i] += a * (self.target_v[i] - self.out_v[i]);
        }
        let _ = self.shell.write_volts(self.tick, self.out_v);
        self.tick += 1;
    }

    fn sample(&mut self) -> precess::model::ShellSample {
        match self.shell.telemetry() {
            Telemetry::Simulated(s) => s,
            _ => precess::model::ShellSample::default(),
        }
    }
}

/// What answers on the wire.
enum Wire {
    Serial {
        dec: SerialFrameDecoder,
        bridge: SerialBridge,
    },
    Slcan {
        parser: SlcanCommandParser,
        open: bool,
        node: CanOpenNode,
    },
    Can {
        node: CanOpenNode,
    },
}

struct Sim {
    port: Port,
    wire: Wire,
    plant: Plant,
    log: Option<LogSender>,
    start: Instant,
    epoch_ns: u64,
    frames: u64,
    bad_frames: u64,
    writes: u64,
    last_valid_ns: Option<u64>,
    backend: BackendKind,
}

impl Sim {
    fn now_ns(&self) -> u64 {
        self.start.elapsed().as_nanos() as u64
    }

    fn event(&self, kind: EventKind, text: String) {
        if let Some(l) = &self.log {
            let now = self.now_ns();
            l.send_blocking(Record::event(
                self.epoch_ns + now,
                now as f64 * 1e-9,
                kind,
                EventDetail::Text(text),
            ));
        }
    }

    fn on_event(&mut self, ev: PeerEvent) {
        let now = self.now_ns();
        match ev {
            PeerEvent::Codes {
                seq,
                codes,
                clamped,
            } => {
                self.writes += 1;
                self.plant.set_codes(codes);
                if let Some(l) = &self.log {
                    let volts =
                        Channel::ALL.map(|ch| self.plant.cal.code_to_volts(ch, codes[ch.index()]));
                    l.send_blocking(Record::dac_write(
                        self.epoch_ns + now,
                        DacWrite {
                            t_s: now as f64 * 1e-9,
                            backend: self.backend,
                            sequence: seq.map_or(self.writes, u64::from),
                            codes,
                            volts,
                            result: if clamped {
                                WriteResult::Protocol
                            } else {
                                WriteResult::Ok
                            },
                        },
                    ));
                }
            }
            PeerEvent::SafeState {
                reason,
                since_last_ms,
            } => {
                let codes = match &self.wire {
                    Wire::Serial { bridge, .. } => bridge.codes(),
                    Wire::Slcan { node, .. } | Wire::Can { node } => node.codes(),
                };
                self.plant.set_codes(codes);
                let text = format!(
                    "reason={} since_last_ms={since_last_ms:.1} codes={codes:?} volts={:?}",
                    reason.as_str(),
                    self.plant.target_v
                );
                say(&format!("safe_state {text}"));
                self.event(EventKind::SafeState, text);
            }
            PeerEvent::Recovered => {
                say("recovered");
                self.event(EventKind::Info, "recovered".into());
            }
            PeerEvent::Nmt(c) => {
                say(&format!("nmt {c:?}"));
                self.event(EventKind::Info, format!("nmt {c:?}"));
            }
            PeerEvent::Sdo {
                index,
                subindex,
                value,
                accepted,
            } => {
                let t = format!(
                    "sdo {index:#06x}:{subindex}={value:#x} {}",
                    if accepted { "ok" } else { "abort" }
                );
                say(&t);
                self.event(EventKind::Info, t);
            }
            PeerEvent::Ignored => {}
        }
    }

    fn valid(&mut self) {
        self.frames += 1;
        self.last_valid_ns = Some(self.now_ns());
    }

    fn on_can_frame(&mut self, f: &CanFrame) {
        let now = self.now_ns();
        let node = match &mut self.wire {
            Wire::Slcan { node, .. } | Wire::Can { node } => node,
            Wire::Serial { .. } => return,
        };
        match node.on_frame(f, now) {
            Ok(step) => {
                if let Some(r) = step.reply {
                    self.send_can(&r);
                }
                self.valid();
                if let Some(ev) = step.event {
                    self.on_event(ev);
                }
            }
            Err(_) => self.bad_frames += 1,
        }
    }

    fn send_can(&mut self, f: &CanFrame) {
        match &mut self.port {
            Port::Can(link) => {
                let _ = precess::backend::transport::CanLink::send(link, f);
            }
            p => {
                let line = SlcanReply::Frame {
                    frame: *f,
                    timestamp_ms: None,
                }
                .encode();
                p.write(line.as_bytes());
            }
        }
    }

    fn on_bytes(&mut self, bytes: &[u8]) {
        let now = self.now_ns();
        match &mut self.wire {
            Wire::Serial { dec, .. } => {
                dec.push(bytes);
                loop {
                    let Wire::Serial { dec, bridge } = &mut self.wire else {
                        return;
                    };
                    let Some(r) = dec.next_frame() else { break };
                    match r {
                        Ok(f) => {
                            let step = bridge.on_frame(&f, now);
                            if let Some(reply) = step.reply {
                                self.port.write(reply.encode().as_bytes());
                            }
                            self.valid();
                            if let Some(ev) = step.event {
                                self.on_event(ev);
                            }
                        }
                        Err(_) => self.bad_frames += 1,
                    }
                }
            }
            Wire::Slcan { parser, .. } => {
                parser.push(bytes);
                loop {
                    let Wire::Slcan { parser, open, .. } = &mut self.wire else {
                        return;
                    };
                    let Some(r) = parser.next_command() else {
                        break;
                    };
                    let reply = match r {
                        Ok(SlcanCommand::Open) | Ok(SlcanCommand::ListenOnly) if !*open => {
                            *open = true;
                            SlcanReply::Ack
                        }
                        Ok(SlcanCommand::Close) if *open => {
                            *open = false;
                            SlcanReply::Ack
                        }
                        Ok(SlcanCommand::SetBitrate(_)) if !*open => SlcanReply::Ack,
                        Ok(SlcanCommand::Timestamps(_)) => SlcanReply::Ack,
                        Ok(SlcanCommand::Status) => SlcanReply::Status(0),
                        Ok(SlcanCommand::Version) => SlcanReply::Version {
                            hardware: 0x10,
                            software: 0x10,
                        },
                        Ok(SlcanCommand::SerialNumber) => SlcanReply::SerialNumber(0x4853),
                        Ok(SlcanCommand::Transmit(f)) if *open => {
                            self.port.write(SlcanReply::TransmitAck.encode().as_bytes());
                            self.on_can_frame(&f);
                            continue;
                        }
                        Ok(_) => SlcanReply::Bell,
                        Err(_) => {
                            self.bad_frames += 1;
                            SlcanReply::Bell
                        }
                    };
                    self.port.write(reply.encode().as_bytes());
                }
            }
            Wire::Can { .. } => {}
        }
    }

    fn idle(&mut self) {
        if let Wire::Serial { dec, .. } = &mut self.wire {
            while dec.on_idle().is_some() {
                self.bad_frames += 1;
            }
            // Bytes behind a dropped stray SOF may hold complete frames.
            self.on_bytes(&[]);
        }
    }

    /// Whether a controller is talking to us (feedback is only sent then).
    fn active(&self) -> bool {
        let recent = self
            .last_valid_ns
            .is_some_and(|t| self.now_ns().saturating_sub(t) < 1_000_000_000);
        match &self.wire {
            Wire::Serial { .. } => recent,
            Wire::Slcan { open, node, .. } => {
                recent && *open && node.state() == NmtState::Operational
            }
            Wire::Can { node } => recent && node.state() == NmtState::Operational,
        }
    }

    fn poll_watchdog(&mut self) {
        let now = self.now_ns();
        let ev = match &mut self.wire {
            Wire::Serial { bridge, .. } => bridge.poll(now),
            Wire::Slcan { node, .. } | Wire::Can { node } => node.poll(now),
        };
        if let Some(ev) = ev {
            self.on_event(ev);
        }
    }

    fn send_feedback(&mut self) {
        let s = self.plant.sample();
        let now = self.now_ns();
        if let Some(l) = &self.log {
            let t_s = now as f64 * 1e-9;
            l.send_blocking(Record::shell_state(
                self.epoch_ns + now,
                ShellState::from_sample(t_s, &s),
            ));
            l.send_blocking(Record::command(
                self.epoch_ns + now,
                ActuationCommand {
                    t_s,
                    phase_rad: 0.0,
                    amplitude_v: 0.0,
                    envelope: 1.0,
                    raw_v: self.plant.target_v,
                    out_v: self.plant.out_v,
                    clamped: self.plant.clamped,
                    slew_limited: [false; 3],
                },
            ));
        }
        if !self.active() {
            return;
        }
        let fb = canopen::Feedback {
            theta_rad: s.theta_rad,
            phi_rad: s.phi_rad,
            w_a_m: s.w_a_m,
        };
        let Ok(q) = FeedbackCodes::quantise(&fb) else {
            return;
        };
        match &mut self.wire {
            Wire::Serial { bridge, .. } => {
                let f = bridge.frame(SerialMessage::Feedback(q.codes));
                self.port.write(f.encode().as_bytes());
            }
            Wire::Slcan { node, .. } | Wire::Can { node } => {
                let f = encode_tpdo1_feedback(node.node(), q.codes);
                self.send_can(&f);
            }
        }
    }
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
    let shell = cfg.shell_params().map_err(|e| bad(e.to_string()))?;
    let act = cfg.actuator_params().map_err(|e| bad(e.to_string()))?;
    if !(a.feedback_hz.is_finite() && a.feedback_hz > 0.0 && a.feedback_hz <= 1000.0) {
        return Err(Failure::BadInput(format!(
            "--feedback-hz {}: must lie in (0, 1000]",
            a.feedback_hz
        )));
    }
    if !(a.lag_ms.is_finite() && a.lag_ms >= 0.0) {
        return Err(Failure::BadInput(format!(
            "--lag-ms {}: must be finite and >= 0",
            a.lag_ms
        )));
    }
    let fidelity = match cfg.model.fidelity {
        Fidelity::Dynamic => SimFidelity::Dynamic {
            damping_ratio: cfg.model.damping_ratio,
        },
        Fidelity::QuasiStatic | Fidelity::Analysis => SimFidelity::QuasiStatic,
    };
    let protocol = a.protocol.unwrap_or(match cfg.backend.kind {
        BackendKind::Slcan | BackendKind::Can => Protocol::Slcan,
        _ => Protocol::Serial,
    });
    let (node_id, heartbeat_ms) = match cfg.backend.kind {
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
    };
    let node = NodeId::new(node_id).map_err(|e| bad(e.to_string()))?;

    // SAFETY: the handler only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGPIPE, libc::SIG_IGN);
    }

    let (port, wire, backend) = if let Some(iface) = &a.can {
        let link = precess::backend::transport::SocketCanLink::open(iface)
            .map_err(|e| Failure::Runtime(e.to_string()))?;
        (
            Port::Can(link),
            Wire::Can {
                node: CanOpenNode::new(node, cal),
            },
            BackendKind::Can,
        )
    } else {
        let port = if a.pty {
            let (fd, path) = open_pty()?;
            say(&path.display().to_string());
            Port::Pty(fd)
        } else if let Some(p) = &a.serial {
            let baud = match protocol {
                Protocol::Slcan => cfg.backend.slcan.as_ref().map_or(115_200, |s| s.baud),
                Protocol::Serial => cfg.backend.serial.as_ref().map_or(115_200, |s| s.baud),
            };
            Port::Serial(
                SerialIo::open(
                    match protocol {
                        Protocol::Slcan => BackendKind::Slcan,
                        Protocol::Serial => BackendKind::Serial,
                    },
                    p,
                    baud,
                )
                .map_err(|e| Failure::Runtime(e.to_string()))?,
            )
        } else {
            return Err(Failure::BadInput(
                "give one of --pty, --serial PATH, --can IFACE".into(),
            ));
        };
        match protocol {
            Protocol::Serial => (
                port,
                Wire::Serial {
                    dec: SerialFrameDecoder::new(),
                    bridge: SerialBridge::new(cal, heartbeat_ms.saturating_mul(2)),
                },
                BackendKind::Serial,
            ),
            Protocol::Slcan => (
                port,
                Wire::Slcan {
                    parser: SlcanCommandParser::new(),
                    open: false,
                    node: CanOpenNode::new(node, cal),
                },
                BackendKind::Slcan,
            ),
        }
    };

    let (writer, sender) = match &a.log {
        Some(p) => {
            let toml = cfg
                .to_toml_string()
                .map_err(|e| Failure::Runtime(e.to_string()))?;
            let json = cfg.to_json().map_err(|e| Failure::Runtime(e.to_string()))?;
            let (w, s) = LogWriter::create(p, LogOptions::default().with_config(toml, json))
                .map_err(|e| Failure::Runtime(format!("log {}: {e}", p.display())))?;
            (Some(w), Some(s))
        }
        None => (None, None),
    };
    let epoch_ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let mut sim = Sim {
        port,
        wire,
        plant: Plant {
            cal,
            shell: SimBackend::new(shell, &act, fidelity, 1e9 / STEP_NS as f64, 0.0),
            target_v: [0.0; 3],
            out_v: [0.0; 3],
            clamped: [false; 3],
            lag_ms: a.lag_ms,
            tick: 0,
        },
        log: sender,
        start: Instant::now(),
        epoch_ns,
        frames: 0,
        bad_frames: 0,
        writes: 0,
        last_valid_ns: None,
        backend,
    };
    let zero = Channel::ALL.map(|ch| cal.zero_code(ch));
    sim.plant.set_codes(zero);
    sim.plant.out_v = sim.plant.target_v;
    sim.event(
        EventKind::Start,
        format!("hil-sim {protocol:?} node={node} heartbeat_ms={heartbeat_ms}"),
    );
    eprintln!(
        "hil-sim: {:?} on {}, watchdog {} ms",
        protocol,
        match (&a.can, &a.serial) {
            (Some(c), _) => c.clone(),
            (_, Some(s)) => s.clone(),
            _ => "pty".into(),
        },
        2 * heartbeat_ms
    );

    let fb_period_ns = (1e9 / a.feedback_hz) as u64;
    let mut next_fb = fb_period_ns;
    let mut next_stats = 500_000_000u64;
    let mut reported = (0u64, 0u64);
    let mut session_active = false;
    let mut buf = [0u8; 4096];
    let mut last_rx_ns = 0u64;
    while !STOP.load(Ordering::SeqCst) {
        let now = sim.now_ns();
        // Step the plant to real time.
        while sim.plant.tick * STEP_NS <= now {
            sim.plant.step();
        }
        let until_step = (sim.plant.tick * STEP_NS).saturating_sub(now);
        let timeout = Duration::from_nanos(until_step.clamp(100_000, 1_000_000));
        if let Port::Can(link) = &mut sim.port {
            match precess::backend::transport::CanLink::recv(link, timeout) {
                Ok(Some(f)) => sim.on_can_frame(&f),
                Ok(None) => {}
                Err(e) => {
                    eprintln!("hil-sim: {e}");
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
        } else {
            match sim.port.read(&mut buf, timeout) {
                Ok(0) => {
                    if now.saturating_sub(last_rx_ns) > 20_000_000 {
                        sim.idle();
                    }
                }
                Ok(n) => {
                    last_rx_ns = sim.now_ns();
                    let chunk = buf[..n].to_vec();
                    sim.on_bytes(&chunk);
                }
                Err(_) => {
                    // No controller attached (pseudo-terminal slave closed).
                    sim.idle();
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
        }
        sim.poll_watchdog();
        let now = sim.now_ns();
        if now >= next_fb {
            next_fb = now + fb_period_ns;
            sim.send_feedback();
        }
        let active = sim.active();
        if active != session_active {
            session_active = active;
            say(if active {
                "session active"
            } else {
                "session idle"
            });
        }
        if now >= next_stats {
            next_stats = now + 500_000_000;
            if (sim.frames, sim.bad_frames) != reported {
                reported = (sim.frames, sim.bad_frames);
                let t = format!("stats frames={} bad_frames={}", sim.frames, sim.bad_frames);
                say(&t);
                sim.event(EventKind::Info, t);
            }
        }
    }
    say(&format!(
        "stats frames={} bad_frames={}",
        sim.frames, sim.bad_frames
    ));
    sim.event(
        EventKind::Stop,
        format!("frames={} bad_frames={}", sim.frames, sim.bad_frames),
    );
    drop(sim.log.take());
    if let Some(w) = writer {
        w.finish()
            .map_err(|e| Failure::Runtime(format!("log: {e}")))?;
    }
    Ok(())
}
