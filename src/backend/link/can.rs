//! The CANopen master shared by the `can` (SocketCAN) and `slcan` (serial-line adapter)
//! backends: one I/O thread per backend, generic over a [`CanLink`] that moves frames.
//!
//! Start-up, in the I/O thread (the constructor waits for the result): the link's own
//! initialisation, one heartbeat, the [`startup_sdos`] (0x6444 error value = the 0 V code,
//! 0x6443 error mode = 1, 0x1029 = pre-operational on a communication error, the TPDO2
//! readback mapping when `readback`, 0x1017 module heartbeat = `heartbeat_ms`, 0x1016
//! consumer heartbeat = 2 × `heartbeat_ms`), each answered within [`ack_timeout`] or the
//! start-up fails (`Timeout`; an SDO abort is `Protocol`, its code named), then NMT start,
//! an operational heartbeat from the module, the 0 V codes and (with readback) their echo.
//! Running: RPDO2 (0x300 + node) with the queued codes (then SYNC if configured), the
//! heartbeat producer (0x700 + [`controller_node`]) every `heartbeat_ms` while the tick is
//! alive, TPDO1 feedback (0x180 + node) to `/shell/measured`.
//!
//! Supervision ([`TripCause`]): the module's boot-up (`far_end_reset`), a heartbeat state
//! other than operational (`module_state`), its heartbeat missing for the
//! [`silence_timeout`] (`module_heartbeat_lost`), an EMCY (`emcy`), a TPDO2 echo matching no
//! recently sent codes within one code (`readback_mismatch`) or no echo for the silence
//! timeout (`readback_lost`), and the I/O thread's own heartbeat gap (`stall`). Errors come
//! from the link (`Disconnected`, `BusOff`, `Timeout` when an adapter stops acknowledging,
//! `Protocol` for a BEL).

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::beat::BeatWatch;
use super::io_thread::{Every, HwBackend, IoLoop, Shared, TxCodes, WINDOW, ack_timeout, start_io};
use super::pacing::{Paced, Pacing};
use crate::backend::BackendKind;
use crate::backend::transport::{CanLink, SocketCanLink};
use crate::backend::trip::{far_end_watchdog, silence_timeout};
use crate::backend::{BackendError, ErrorKind, TripCause};
use crate::sense::MeasuredSample;
use crate::wire::calibration::{Calibration, Channel};
use crate::wire::canopen::{
    self, CanFrame, CanOpenMessage, ModuleTrip, ModuleWatch, NmtCommand, NmtState, NodeId,
    SdoDownload, StartupConfig, emcy_code_description, encode_heartbeat, encode_nmt, encode_rpdo2,
    encode_sync, startup_sdos,
};
use crate::wire::readback::{READBACK_TOLERANCE_CODES, ReadbackMonitor, ReadbackTrip};

/// The node id the controller uses for its own heartbeat: 127, or 126 if the module is 127.
pub fn controller_node(module: NodeId) -> NodeId {
    let id = if module.get() == 127 { 126 } else { 127 };
    NodeId::new(id).unwrap_or(module)
}

/// CANopen settings of a backend.
#[derive(Debug, Clone, Copy)]
pub struct CanOpenParams {
    /// The analog-output module.
    pub node: NodeId,
    /// Heartbeat producer period, ms (1..=65535).
    pub heartbeat_ms: u16,
    /// Send SYNC after each RPDO2.
    pub sync: bool,
    /// Map the module's TPDO2 to the applied outputs and compare it with what was sent.
    pub readback: bool,
    /// The validated calibration.
    pub calibration: Calibration,
    /// Output the commanded voltages (else only the 0 V codes).
    pub armed: bool,
    /// The slew limit the I/O thread paces its RPDO2s with.
    pub pacing: Pacing,
}

/// Settings of the `can` backend (from `[backend.can]`, `--port`, `--arm`).
#[derive(Debug, Clone)]
pub struct CanSettings {
    /// SocketCAN interface, e.g. `can0`.
    pub interface: String,
    /// CANopen parameters.
    pub params: CanOpenParams,
}

/// Opens the SocketCAN interface, runs the CANopen start-up and starts the I/O thread.
///
/// # Errors
/// `Disconnected` if the interface cannot be opened (no kernel CAN: errno 97), `Timeout` if
/// an SDO is not answered, `Protocol` if one is aborted.
pub fn open(s: &CanSettings) -> Result<HwBackend, BackendError> {
    let link = SocketCanLink::open(&s.interface)?;
    start(BackendKind::Can, link, &s.params, &s.interface)
}

/// Starts the CANopen I/O thread on `link`, waits for the start-up to finish.
///
/// # Errors
/// The start-up's error (see the module docs).
pub fn start<L: CanLink>(
    kind: BackendKind,
    link: L,
    p: &CanOpenParams,
    device: &str,
) -> Result<HwBackend, BackendError> {
    let cal = p.calibration;
    let zero_codes = Channel::ALL.map(|ch| cal.zero_code(ch));
    let startup = StartupConfig {
        module: p.node,
        controller: controller_node(p.node),
        heartbeat_period_ms: p.heartbeat_ms,
        module_heartbeat_ms: p.heartbeat_ms,
        readback: p.readback,
        zero_codes,
    };
    let sdos = startup_sdos(&startup).map_err(|e| BackendError::new(ErrorKind::Other, kind, e))?;
    let shared = Shared::new();
    let sh = Arc::clone(&shared);
    let params = *p;
    let thread = start_io(
        kind,
        format!("{kind}-io"),
        &shared,
        Duration::from_secs(10),
        move || {
            Master::new(
                kind,
                link,
                sh,
                params,
                (startup.controller, zero_codes),
                sdos,
            )
        },
    )?;
    let hb = u32::from(p.heartbeat_ms);
    let summary = format!(
        "CANopen module {} on {device}: start-up SDOs acknowledged (error value = 0 V codes \
         {zero_codes:?}, error mode 1, pre-operational on a communication error, consumer \
         heartbeat {} ms of node {}, module heartbeat {hb} ms watched with a {} ms timeout, \
         readback {}), NMT start sent, module operational",
        p.node,
        startup.consumer_time_ms(),
        startup.controller,
        silence_timeout(hb).as_millis(),
        if p.readback {
            "TPDO2 = 0x6411 sub 1..3 as applied, confirmed"
        } else {
            "off"
        },
    );
    Ok(HwBackend::with_report(
        kind,
        shared,
        thread,
        (cal, far_end_watchdog(hb)),
        p.armed,
        &summary,
    ))
}

struct Master<L: CanLink> {
    kind: BackendKind,
    link: L,
    shared: Arc<Shared>,
    p: CanOpenParams,
    controller: NodeId,
    zero_codes: [i32; 3],
    sdos: Vec<SdoDownload>,
    hb: Every,
    hb_period: Duration,
    ack_timeout: Duration,
    silence: Duration,
    safe_handled: u64,
    recover_handled: u64,
    beats: BeatWatch,
    watch: ModuleWatch,
    readback: ReadbackMonitor,
    /// Time base of the supervision state machines (ns since the thread started).
    epoch: Instant,
    /// In the start-up (echoes of earlier frames are not yet compared).
    starting: bool,
    paced: Paced,
}

/// Frames handled per pass of the running loop, at most (then it sends again).
const RX_BATCH: usize = 64;

fn to_i16(codes: [i32; 3]) -> [i16; 3] {
    codes.map(|c| c.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16)
}

/// What [`Master::handle`] made of a received frame.
enum Seen {
    /// Nothing the caller waits for.
    Other,
    /// An SDO response from the module (checked by the caller).
    SdoResponse(CanFrame),
    /// An operational heartbeat of the module.
    Operational,
    /// A readback echo that matched.
    Echo,
}

impl<L: CanLink> Master<L> {
    fn new(
        kind: BackendKind,
        link: L,
        shared: Arc<Shared>,
        p: CanOpenParams,
        (controller, zero_codes): (NodeId, [i32; 3]),
        sdos: Vec<SdoDownload>,
    ) -> Self {
        let hb_ms = u32::from(p.heartbeat_ms);
        let silence = silence_timeout(hb_ms);
        let silence_ms = silence.as_millis() as u32;
        Self {
            kind,
            link,
            shared,
            p,
            controller,
            zero_codes,
            sdos,
            hb: Every::new(Duration::from_millis(u64::from(p.heartbeat_ms))),
            hb_period: Duration::from_millis(u64::from(p.heartbeat_ms)),
            ack_timeout: ack_timeout(hb_ms),
            silence,
            safe_handled: 0,
            recover_handled: 0,
            beats: BeatWatch::new(hb_ms),
            watch: ModuleWatch::new(p.node, silence_ms),
            readback: ReadbackMonitor::new(silence_ms),
            epoch: Instant::now(),
            starting: false,
            paced: Paced::new(p.pacing, p.calibration),
        }
    }

    fn err(&self, kind: ErrorKind, text: String) -> BackendError {
        BackendError::new(kind, self.kind, text)
    }

    fn now_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64
    }

    fn heartbeat_if_due(&mut self, force_alive: bool) -> Result<(), BackendError> {
        let now = Instant::now();
        if self.hb.due(now) && (force_alive || self.shared.tick_alive(2 * self.hb_period)) {
            self.send(&encode_heartbeat(self.controller, NmtState::Operational))?;
            self.beats.beat(now);
        }
        Ok(())
    }

    fn send(&mut self, f: &CanFrame) -> Result<(), BackendError> {
        self.link.send(f)?;
        self.shared.frames_sent.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// RPDO2 with `codes` (then SYNC if configured), recorded for the readback.
    fn send_codes(&mut self, codes: [i32; 3]) -> Result<(), BackendError> {
        self.send(&encode_rpdo2(self.p.node, to_i16(codes)))?;
        if self.p.sync {
            self.send(&encode_sync())?;
        }
        if self.p.readback {
            // What the module can echo: the INTEGER16 actually sent.
            let sent = to_i16(codes).map(i32::from);
            self.readback.on_sent(sent, self.now_ns());
        }
        Ok(())
    }

    fn module_trip(&self, t: ModuleTrip) -> BackendError {
        let node = self.p.node;
        let (cause, detail) = match t {
            ModuleTrip::BootUp => (
                TripCause::FarEndReset,
                format!(
                    "module {node} sent a boot-up message: it reset and lost its start-up configuration"
                ),
            ),
            ModuleTrip::State(state) => (
                TripCause::ModuleState,
                format!("module {node} reports NMT state {state:?}, not operational"),
            ),
            ModuleTrip::HeartbeatLost { since_ms } => (
                TripCause::ModuleHeartbeatLost,
                format!(
                    "no heartbeat from module {node} for {since_ms} ms (timeout {} ms)",
                    self.watch.timeout_ms()
                ),
            ),
            ModuleTrip::Emcy(e) => (
                TripCause::Emcy,
                format!(
                    "EMCY from module {node}: code {:#06x} ({}), error register {:#04x}, data {:02x?}",
                    e.code,
                    emcy_code_description(e.code),
                    e.register,
                    e.data
                ),
            ),
        };
        BackendError::tripped(self.kind, cause, detail)
    }

    fn readback_trip(&self, t: ReadbackTrip) -> BackendError {
        let node = self.p.node;
        match t {
            ReadbackTrip::Mismatch { echoed, nearest } => BackendError::tripped(
                self.kind,
                TripCause::ReadbackMismatch,
                format!(
                    "module {node} applied codes {echoed:?}; the nearest sent recently was \
                     {nearest:?} (tolerance ±{READBACK_TOLERANCE_CODES} code)"
                ),
            ),
            ReadbackTrip::Lost { since_ms } => BackendError::tripped(
                self.kind,
                TripCause::ReadbackLost,
                format!(
                    "module {node} echoed none of the codes sent for {since_ms} ms (timeout {} ms)",
                    self.silence.as_millis()
                ),
            ),
        }
    }

    /// One received frame: feedback published, supervision fed (a trip is an error).
    fn handle(&mut self, f: &CanFrame) -> Result<Seen, BackendError> {
        let node = self.p.node;
        let msg = match canopen::decode(f) {
            Ok(m) => m,
            Err(_) => {
                self.shared.bad_input.fetch_add(1, Ordering::Relaxed);
                return Ok(Seen::Other);
            }
        };
        if let Some(t) = self.watch.on_message(&msg, self.now_ns()) {
            return Err(self.module_trip(t));
        }
        Ok(match msg {
            CanOpenMessage::Tpdo1Feedback { node: n, codes } if n == node => {
                let fb = codes.to_feedback();
                self.shared.publish_feedback(MeasuredSample {
                    theta_rad: fb.theta_rad,
                    phi_rad: fb.phi_rad,
                    w_a_m: fb.w_a_m,
                });
                Seen::Other
            }
            CanOpenMessage::Tpdo2Readback { node: n, codes } if n == node && self.p.readback => {
                match self.readback.on_echo(codes.map(i32::from)) {
                    Ok(()) => Seen::Echo,
                    // During a start-up the module may still be echoing frames sent before
                    // the trip (it froze, or its input was delayed): they come before the
                    // echo of the 0 V codes the start-up waits for, and are no trip.
                    Err(_) if self.starting => Seen::Other,
                    Err(t) => return Err(self.readback_trip(t)),
                }
            }
            CanOpenMessage::SdoResponse { node: n, .. } if n == node => Seen::SdoResponse(*f),
            CanOpenMessage::Heartbeat {
                node: n,
                state: NmtState::Operational,
            } if n == node => Seen::Operational,
            _ => Seen::Other,
        })
    }

    /// Receives and handles frames for up to `within` until `pick` takes one.
    fn wait_for<T>(
        &mut self,
        within: Duration,
        what: &str,
        pick: impl Fn(&Seen) -> Option<T>,
    ) -> Result<T, BackendError> {
        let t0 = Instant::now();
        loop {
            if t0.elapsed() > within {
                return Err(self.err(
                    ErrorKind::Timeout,
                    format!(
                        "module {}: {what} within {} ms",
                        self.p.node,
                        within.as_millis()
                    ),
                ));
            }
            self.heartbeat_if_due(true)?;
            if let Some(f) = self.link.recv(Duration::from_millis(2))?
                && let Some(t) = pick(&self.handle(&f)?)
            {
                return Ok(t);
            }
        }
    }

    fn check_unacked(&self) -> Result<(), BackendError> {
        if let Some(age) = self.link.oldest_unacked()
            && age > self.ack_timeout
        {
            return Err(self.err(
                ErrorKind::Timeout,
                format!(
                    "the adapter acknowledged nothing for {} ms",
                    age.as_millis()
                ),
            ));
        }
        Ok(())
    }

    /// The supervision's timers at `now_ns`.
    fn supervise(&mut self, now_ns: u64) -> Result<(), BackendError> {
        if let Some(t) = self.watch.poll(now_ns) {
            return Err(self.module_trip(t));
        }
        if self.p.readback
            && let Some(t) = self.readback.poll(now_ns)
        {
            return Err(self.readback_trip(t));
        }
        Ok(())
    }

    /// The start-up sequence of the module docs (the watch disarmed, the readback history
    /// empty, echoes of earlier frames ignored).
    fn start_up(&mut self) -> Result<(), BackendError> {
        self.watch.disarm();
        self.readback.clear();
        self.link.init()?;
        self.heartbeat_if_due(true)?;
        for sdo in self.sdos.clone() {
            self.send(&sdo.encode())?;
            let what = format!("no SDO response for {:#06x}:{}", sdo.index, sdo.subindex);
            let f = self.wait_for(self.ack_timeout, &what, |s| match s {
                Seen::SdoResponse(f) => Some(*f),
                _ => None,
            })?;
            sdo.check_response(&f).map_err(|e| {
                let readback_object = sdo.index == canopen::OBJ_TPDO2_MAPPING
                    || sdo.index == canopen::OBJ_TPDO2_COMMUNICATION;
                let hint = match e {
                    canopen::CanOpenError::SdoAbort { .. } if readback_object => {
                        " (this module cannot map its outputs into TPDO2: set readback = false \
                         in the backend's table to run without readback, docs/safety.md)"
                    }
                    _ => "",
                };
                self.err(e.kind(), format!("start-up SDO: {e}{hint}"))
            })?;
        }
        self.send(&encode_nmt(NmtCommand::Start, Some(self.p.node)))?;
        let hb_ms = self.p.heartbeat_ms;
        self.wait_for(
            self.silence,
            &format!("no operational heartbeat after NMT start (0x1017 = {hb_ms} ms)"),
            |s| matches!(s, Seen::Operational).then_some(()),
        )?;
        let zero = self.zero_codes;
        self.send_codes(zero)?;
        if self.p.readback {
            self.wait_for(
                self.silence,
                "no TPDO2 readback of the 0 V codes (a module that cannot echo its \
                 outputs needs readback = false)",
                |s| matches!(s, Seen::Echo).then_some(()),
            )?;
        }
        self.watch.arm(self.now_ns());
        self.beats.beat(Instant::now());
        self.paced.restart(zero, Instant::now());
        Ok(())
    }
}

impl<L: CanLink> IoLoop for Master<L> {
    fn startup(&mut self) -> Result<(), BackendError> {
        self.starting = true;
        let r = self.start_up();
        self.starting = false;
        r
    }

    fn run(&mut self) -> Result<(), BackendError> {
        self.beats.beat(Instant::now());
        // After a commanded safe state the module holds 0 V on purpose: gaps and its own
        // reaction to the controller's silence are no hazard until codes come again.
        let mut parked = false;
        while !self.shared.stop.load(Ordering::SeqCst) {
            let now = Instant::now();
            if !parked && let Some(gap) = self.beats.overdue(now) {
                return Err(self.beats.trip(self.kind, gap));
            }
            let req = self.shared.safe_req.load(Ordering::SeqCst);
            if req > self.safe_handled {
                self.put_zero()?;
                self.safe_handled = req;
                self.shared.safe_done.store(req, Ordering::SeqCst);
                self.watch.disarm();
                self.readback.clear();
                self.paced.restart(self.zero_codes, Instant::now());
                parked = true;
                continue;
            }
            self.paced.offer(&self.shared);
            while self.link.unacked() < WINDOW {
                let Some(TxCodes { codes, .. }) = self.paced.next(Instant::now()) else {
                    break;
                };
                if parked {
                    if let Some(gap) = self.beats.overdue(now) {
                        return Err(self.beats.trip(self.kind, gap));
                    }
                    parked = false;
                    self.watch.arm(self.now_ns());
                }
                self.send_codes(codes)?;
            }
            self.heartbeat_if_due(false)?;
            let wait = if self.shared.queue.is_empty() || self.link.unacked() >= WINDOW {
                Duration::from_millis(1)
            } else {
                Duration::ZERO
            };
            // Everything that arrived (the echoes come one per RPDO2), a bounded batch.
            let mut wait = wait;
            for _ in 0..RX_BATCH {
                let Some(f) = self.link.recv(wait)? else {
                    break;
                };
                wait = Duration::ZERO;
                match self.handle(&f) {
                    Err(_) if parked => {}
                    r => {
                        r?;
                    }
                }
            }
            if !parked {
                self.supervise(self.now_ns())?;
            }
            self.check_unacked()?;
        }
        Ok(())
    }

    fn put_zero(&mut self) -> Result<(), BackendError> {
        // After a fault the adapter's answer count may be off: wait for the answers from
        // here on only (an earlier frame's answer may come first: a few frames early at
        // most, and the module's own watchdog covers a 0 V frame lost on the wire).
        self.link.forget_unacked();
        self.send(&encode_rpdo2(self.p.node, to_i16(self.zero_codes)))?;
        if self.p.sync {
            self.send(&encode_sync())?;
        }
        let t0 = Instant::now();
        while self.link.unacked() > 0 {
            if t0.elapsed() > self.ack_timeout {
                return Err(self.err(
                    ErrorKind::Timeout,
                    "the adapter did not acknowledge the 0 V codes".into(),
                ));
            }
            match self.link.recv(Duration::from_millis(1)) {
                Ok(Some(f)) => drop(self.handle(&f)),
                Ok(None) => {}
                // An earlier command refused (BEL): an answer all the same.
                Err(e) if e.kind == ErrorKind::Protocol => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    fn listen(&mut self, timeout: Duration) -> Result<(), BackendError> {
        self.link.recv(timeout).map(drop)
    }

    fn shared(&self) -> &Shared {
        &self.shared
    }

    fn safe_handled(&mut self) -> &mut u64 {
        &mut self.safe_handled
    }

    fn recover_handled(&mut self) -> &mut u64 {
        &mut self.recover_handled
    }
}
