//! The CANopen master shared by the `can` (SocketCAN) and `slcan` (serial-line adapter)
//! backends: one I/O thread per backend, generic over a [`CanLink`] that moves frames.
//!
//! Start-up, in the I/O thread (the constructor waits for the result): the link's own
//! initialisation, one heartbeat, the [`startup_sdos`] (0x6444 error value = the 0 V code,
//! 0x6443 error mode = 1, 0x1016 consumer heartbeat = 2 × `heartbeat_ms`), each answered
//! within [`ack_timeout`] or the start-up fails (`Timeout`; an SDO abort is `Protocol`), then
//! NMT start and the 0 V codes. Running: RPDO2 (0x300 + node) with the queued codes (then
//! SYNC if configured), the heartbeat producer (0x700 + [`controller_node`]) every
//! `heartbeat_ms` while the tick is alive, TPDO1 feedback (0x180 + node) to
//! `/shell/measured`. Errors come from the link (`Disconnected`, `BusOff`, `Timeout` when
//! an adapter stops acknowledging, `Protocol` for a BEL).

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::io_thread::{Every, HwBackend, IoLoop, Shared, TxCodes, WINDOW, ack_timeout, start_io};
use crate::backend::transport::{CanLink, SocketCanLink};
use crate::backend::{BackendError, ErrorKind};
use crate::config::BackendKind;
use crate::log::MeasuredSample;
use crate::wire::calibration::{Calibration, Channel};
use crate::wire::canopen::{
    self, CanFrame, CanOpenMessage, NmtCommand, NmtState, NodeId, STARTUP_SDO_COUNT, SdoDownload,
    StartupConfig, encode_heartbeat, encode_nmt, encode_rpdo2, encode_sync, startup_sdos,
};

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
    /// The validated calibration.
    pub calibration: Calibration,
    /// Output the commanded voltages (else only the 0 V codes).
    pub armed: bool,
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
        move || Master {
            kind,
            link,
            shared: sh,
            p: params,
            controller: startup.controller,
            zero_codes,
            sdos,
            hb: Every::new(Duration::from_millis(u64::from(params.heartbeat_ms))),
            hb_period: Duration::from_millis(u64::from(params.heartbeat_ms)),
            ack_timeout: ack_timeout(u32::from(params.heartbeat_ms)),
            safe_handled: 0,
        },
    )?;
    let summary = format!(
        "CANopen module {} on {device}: start-up SDOs acknowledged (error value = 0 V codes \
         {zero_codes:?}, error mode 1, consumer heartbeat {} ms of node {}), NMT start sent",
        p.node,
        startup.consumer_time_ms(),
        startup.controller,
    );
    Ok(HwBackend::with_report(
        kind, shared, thread, cal, p.armed, &summary,
    ))
}

struct Master<L: CanLink> {
    kind: BackendKind,
    link: L,
    shared: Arc<Shared>,
    p: CanOpenParams,
    controller: NodeId,
    zero_codes: [i32; 3],
    sdos: [SdoDownload; STARTUP_SDO_COUNT],
    hb: Every,
    hb_period: Duration,
    ack_timeout: Duration,
    safe_handled: u64,
}

fn to_i16(codes: [i32; 3]) -> [i16; 3] {
    codes.map(|c| c.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16)
}

impl<L: CanLink> Master<L> {
    fn err(&self, kind: ErrorKind, text: String) -> BackendError {
        BackendError::new(kind, self.kind, text)
    }

    fn heartbeat_if_due(&mut self, force_alive: bool) -> Result<(), BackendError> {
        if self.hb.due(Instant::now())
            && (force_alive || self.shared.tick_alive(2 * self.hb_period))
        {
            self.send(&encode_heartbeat(self.controller, NmtState::Operational))?;
        }
        Ok(())
    }

    fn send(&mut self, f: &CanFrame) -> Result<(), BackendError> {
        self.link.send(f)?;
        self.shared.frames_sent.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    fn handle(&mut self, f: &CanFrame) -> Option<CanOpenMessage> {
        match canopen::decode(f) {
            Ok(CanOpenMessage::Tpdo1Feedback { node, codes }) if node == self.p.node => {
                let fb = codes.to_feedback();
                self.shared.publish_feedback(MeasuredSample {
                    theta_rad: fb.theta_rad,
                    phi_rad: fb.phi_rad,
                    w_a_m: fb.w_a_m,
                });
                None
            }
            Ok(m) => Some(m),
            Err(_) => {
                self.shared.bad_input.fetch_add(1, Ordering::Relaxed);
                None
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
}

impl<L: CanLink> IoLoop for Master<L> {
    fn startup(&mut self) -> Result<(), BackendError> {
        self.link.init()?;
        self.heartbeat_if_due(true)?;
        for sdo in self.sdos {
            self.send(&sdo.encode())?;
            let t0 = Instant::now();
            loop {
                if t0.elapsed() > self.ack_timeout {
                    return Err(self.err(
                        ErrorKind::Timeout,
                        format!(
                            "no SDO response from node {} for {:#06x}:{} within {} ms",
                            self.p.node,
                            sdo.index,
                            sdo.subindex,
                            self.ack_timeout.as_millis()
                        ),
                    ));
                }
                self.heartbeat_if_due(true)?;
                let Some(f) = self.link.recv(Duration::from_millis(2))? else {
                    continue;
                };
                if f.id() == canopen::COB_SDO_TX + u16::from(self.p.node.get()) {
                    sdo.check_response(&f)
                        .map_err(|e| self.err(e.kind(), e.to_string()))?;
                    break;
                }
                self.handle(&f);
            }
        }
        self.send(&encode_nmt(NmtCommand::Start, Some(self.p.node)))?;
        self.send(&encode_rpdo2(self.p.node, to_i16(self.zero_codes)))?;
        Ok(())
    }

    fn run(&mut self) -> Result<(), BackendError> {
        while !self.shared.stop.load(Ordering::SeqCst) {
            let req = self.shared.safe_req.load(Ordering::SeqCst);
            if req > self.safe_handled {
                self.put_zero()?;
                self.safe_handled = req;
                self.shared.safe_done.store(req, Ordering::SeqCst);
                continue;
            }
            while self.link.unacked() < WINDOW {
                let Some(TxCodes { codes, .. }) = self.shared.queue.pop() else {
                    break;
                };
                self.send(&encode_rpdo2(self.p.node, to_i16(codes)))?;
                if self.p.sync {
                    self.send(&encode_sync())?;
                }
            }
            self.heartbeat_if_due(false)?;
            let wait = if self.shared.queue.is_empty() || self.link.unacked() >= WINDOW {
                Duration::from_millis(1)
            } else {
                Duration::ZERO
            };
            if let Some(f) = self.link.recv(wait)? {
                self.handle(&f);
            }
            self.check_unacked()?;
        }
        Ok(())
    }

    fn put_zero(&mut self) -> Result<(), BackendError> {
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
            if let Some(f) = self.link.recv(Duration::from_millis(1))? {
                self.handle(&f);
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
}
