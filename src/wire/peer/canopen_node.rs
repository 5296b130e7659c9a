//! The CiA 401 analog-output module: NMT, the start-up SDOs, SDO reads of its object
//! dictionary (`canopen_od`, described by `config/precess-cia401.eds`), RPDO2, its own
//! heartbeat (0x1017), the consumer heartbeat watch that drops the outputs to the error value
//! and — per its error behaviour (0x1029) — leaves operational, EMCY, and the TPDO2 readback
//! of the applied outputs.

use super::{PeerEvent, SafeReason, clamp_codes};
use crate::wire::calibration::{Calibration, Channel};
use crate::wire::canopen::{
    self, COB_HEARTBEAT, COB_TPDO2, COMM_ERROR_NO_CHANGE, COMM_ERROR_PRE_OPERATIONAL,
    COMM_ERROR_STOPPED, CanFrame, CanOpenMessage, EMCY_BUS_OFF_RECOVERED, EMCY_HEARTBEAT, Emcy,
    NmtCommand, NmtState, NodeId, OBJ_ANALOG_OUTPUT_16, OBJ_ANALOG_OUTPUT_ERROR_MODE,
    OBJ_ANALOG_OUTPUT_ERROR_VALUE, OBJ_CONSUMER_HEARTBEAT_TIME, OBJ_ERROR_BEHAVIOUR,
    OBJ_PRODUCER_HEARTBEAT_TIME, OBJ_TPDO2_COMMUNICATION, OBJ_TPDO2_MAPPING, PDO_COB_ID_INVALID,
    SdoDownload, SdoRequest, SdoResponse, TRANSMISSION_EVENT_DRIVEN, encode_emcy, encode_heartbeat,
    encode_tpdo2_readback, mapping_entry,
};

/// SDO abort code: object does not exist in the object dictionary.
pub const ABORT_NO_OBJECT: u32 = 0x0602_0000;
/// SDO abort code: client/server command specifier not valid or unknown.
pub const ABORT_BAD_COMMAND: u32 = 0x0504_0001;
/// SDO abort code: invalid value for parameter.
pub const ABORT_BAD_VALUE: u32 = 0x0609_0030;
/// SDO abort code: object cannot be mapped to the PDO.
pub const ABORT_NOT_MAPPABLE: u32 = 0x0604_0041;
/// SDO abort code: data cannot be transferred because of the present device state.
pub const ABORT_DEVICE_STATE: u32 = 0x0800_0022;
/// Error register reported with the module's EMCYs: generic error and communication error.
pub const EMCY_REGISTER_COMMUNICATION: u8 = 0x11;

/// A CiA 401 analog-output module with three INTEGER16 outputs (object 0x6411 via RPDO2),
/// error value/mode (0x6443/0x6444), a consumer heartbeat (0x1016 sub 1), a producer
/// heartbeat (0x1017), the error behaviour (0x1029 sub 1, CiA 301 default 0:
/// pre-operational) and TPDO2 (0x1801/0x1A01), which it can map to the applied outputs.
#[derive(Debug, Clone)]
pub struct CanOpenNode {
    node: NodeId,
    cal: Calibration,
    state: NmtState,
    error_value: [i32; 3],
    error_mode: [u8; 3],
    consumer: Option<(u8, u16)>,
    last_hb_ns: Option<u64>,
    tripped: bool,
    codes: [i32; 3],
    producer_ms: u16,
    next_hb_ns: Option<u64>,
    producing: bool,
    comm_error: u8,
    tpdo2_cob: u32,
    tpdo2_type: u8,
    tpdo2_map: [u32; 3],
    tpdo2_count: u8,
}

/// The result of one frame for a [`CanOpenNode`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeStep {
    /// A frame to send back (SDO response, the TPDO2 readback of an applied RPDO2, the
    /// boot-up message after an NMT reset).
    pub reply: Option<CanFrame>,
    /// What happened.
    pub event: Option<PeerEvent>,
}

/// What the module does on its timers ([`CanOpenNode::poll`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodePoll {
    /// The heartbeat watch tripped.
    pub event: Option<PeerEvent>,
    /// Frames to send: the EMCY of a trip, the heartbeat when due.
    pub frames: [Option<CanFrame>; 2],
}

impl NodePoll {
    /// The frames to send, in order.
    pub fn frames(&self) -> impl Iterator<Item = CanFrame> + '_ {
        self.frames.iter().flatten().copied()
    }
}

impl CanOpenNode {
    /// A module just powered on: pre-operational, outputting the 0 V codes, no heartbeat
    /// produced or consumed yet, TPDO2 disabled and unmapped. Its boot-up message is
    /// [`boot_up_frame`](Self::boot_up_frame).
    pub fn new(node: NodeId, cal: Calibration) -> Self {
        let zero = Channel::ALL.map(|ch| cal.zero_code(ch));
        Self {
            node,
            cal,
            state: NmtState::PreOperational,
            error_value: zero,
            error_mode: [0; 3],
            consumer: None,
            last_hb_ns: None,
            tripped: false,
            codes: zero,
            producer_ms: 0,
            next_hb_ns: None,
            producing: true,
            comm_error: COMM_ERROR_PRE_OPERATIONAL,
            tpdo2_cob: PDO_COB_ID_INVALID | u32::from(node.cob(COB_TPDO2)),
            tpdo2_type: TRANSMISSION_EVENT_DRIVEN,
            tpdo2_map: [0; 3],
            tpdo2_count: 0,
        }
    }

    /// The node id.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// The NMT state.
    pub fn state(&self) -> NmtState {
        self.state
    }

    /// The codes currently output.
    pub fn codes(&self) -> [i32; 3] {
        self.codes
    }

    /// Whether the heartbeat watch has tripped (outputs at the error value).
    pub fn is_tripped(&self) -> bool {
        self.tripped
    }

    /// The error value per channel (0x6444 sub 1..3).
    pub fn error_value(&self) -> [i32; 3] {
        self.error_value
    }

    /// The error mode per channel (0x6443 sub 1..3; 1 = apply the error value).
    pub fn error_mode(&self) -> [u8; 3] {
        self.error_mode
    }

    /// The consumer heartbeat (producer node, time ms), once configured.
    pub fn consumer_heartbeat(&self) -> Option<(u8, u16)> {
        self.consumer
    }

    /// The producer heartbeat time (0x1017), ms; 0 = none.
    pub fn producer_heartbeat_ms(&self) -> u16 {
        self.producer_ms
    }

    /// The error behaviour on a communication error (0x1029 sub 1).
    pub fn error_behaviour(&self) -> u8 {
        self.comm_error
    }

    /// TPDO2's COB-ID (0x1801 sub 1, bit 31 set while invalid) and transmission type (sub 2).
    pub fn tpdo2_communication(&self) -> (u32, u8) {
        (self.tpdo2_cob, self.tpdo2_type)
    }

    /// TPDO2's mapping (0x1A01): the number of mapped objects and the entries.
    pub fn tpdo2_mapping(&self) -> (u8, [u32; 3]) {
        (self.tpdo2_count, self.tpdo2_map)
    }

    /// Whether TPDO2 is valid and maps the three outputs: every applied RPDO2 is echoed.
    pub fn readback_enabled(&self) -> bool {
        self.tpdo2_cob & PDO_COB_ID_INVALID == 0
            && self.tpdo2_count == 3
            && self.tpdo2_type == TRANSMISSION_EVENT_DRIVEN
    }

    /// The boot-up message (0x700 + node, `[0x00]`).
    pub fn boot_up_frame(&self) -> CanFrame {
        encode_heartbeat(self.node, NmtState::BootUp)
    }

    /// Power-on reset (a fault, or NMT reset): every setting lost, pre-operational, the 0 V
    /// codes out. Returns the boot-up message to send.
    pub fn reset(&mut self) -> CanFrame {
        let producing = self.producing;
        *self = Self::new(self.node, self.cal);
        self.producing = producing;
        self.boot_up_frame()
    }

    /// Stops or resumes the heartbeat producer (fault injection: a module whose heartbeat
    /// is lost on the way).
    pub fn set_producing(&mut self, on: bool) {
        self.producing = on;
    }

    /// An EMCY frame with `code` (fault injection, and the module's own errors).
    pub fn emcy_frame(&self, code: u16) -> CanFrame {
        encode_emcy(self.node, Emcy::new(code, EMCY_REGISTER_COMMUNICATION))
    }

    /// The error state of a communication error (heartbeat timeout, bus-off): outputs at
    /// the error value where the error mode says so, NMT state per 0x1029 sub 1.
    fn communication_error(&mut self) {
        self.tripped = true;
        for i in 0..3 {
            if self.error_mode[i] == 1 {
                self.codes[i] = self.error_value[i];
            }
        }
        if self.state == NmtState::Operational {
            match self.comm_error {
                COMM_ERROR_PRE_OPERATIONAL => self.state = NmtState::PreOperational,
                COMM_ERROR_STOPPED => self.state = NmtState::Stopped,
                _ => {}
            }
        }
    }

    /// The module went bus-off (fault injection): the communication error state. Returns
    /// the safe-state event; hil-sim keeps it off the bus for the fault's duration.
    pub fn bus_off(&mut self) -> PeerEvent {
        self.communication_error();
        PeerEvent::SafeState {
            reason: SafeReason::BusOff,
            since_last_ms: 0.0,
        }
    }

    /// Back on the bus after a bus-off: the EMCY "recovered from bus off" to send.
    pub fn bus_off_recovered(&self) -> CanFrame {
        self.emcy_frame(EMCY_BUS_OFF_RECOVERED)
    }

    fn download(&mut self, d: &SdoDownload) -> Result<(), u32> {
        let v = d.data.as_u32();
        let tpdo2_valid = self.tpdo2_cob & PDO_COB_ID_INVALID == 0;
        match (d.index, d.subindex) {
            (OBJ_ANALOG_OUTPUT_ERROR_VALUE, s @ 1..=3) => {
                self.error_value[usize::from(s - 1)] = v as i32;
            }
            (OBJ_ANALOG_OUTPUT_ERROR_MODE, s @ 1..=3) => {
                self.error_mode[usize::from(s - 1)] = v as u8;
            }
            (OBJ_CONSUMER_HEARTBEAT_TIME, 1) => {
                let ms = (v & 0xFFFF) as u16;
                self.consumer = (ms > 0).then_some((((v >> 16) & 0x7F) as u8, ms));
                self.last_hb_ns = None;
            }
            (OBJ_PRODUCER_HEARTBEAT_TIME, 0) => {
                self.producer_ms = v as u16;
                self.next_hb_ns = None;
            }
            (OBJ_ERROR_BEHAVIOUR, 1) => {
                if !matches!(
                    v as u8,
                    COMM_ERROR_PRE_OPERATIONAL | COMM_ERROR_NO_CHANGE | COMM_ERROR_STOPPED
                ) {
                    return Err(ABORT_BAD_VALUE);
                }
                self.comm_error = v as u8;
            }
            (OBJ_TPDO2_COMMUNICATION, 1) => {
                let new_valid = v & PDO_COB_ID_INVALID == 0;
                if tpdo2_valid && new_valid && v != self.tpdo2_cob {
                    return Err(ABORT_BAD_VALUE);
                }
                self.tpdo2_cob = v;
            }
            (OBJ_TPDO2_COMMUNICATION, 2) => self.tpdo2_type = v as u8,
            (OBJ_TPDO2_MAPPING, 0) => {
                if tpdo2_valid {
                    return Err(ABORT_DEVICE_STATE);
                }
                if v > 3 {
                    return Err(ABORT_BAD_VALUE);
                }
                self.tpdo2_count = v as u8;
            }
            (OBJ_TPDO2_MAPPING, s @ 1..=3) => {
                if tpdo2_valid || self.tpdo2_count != 0 {
                    return Err(ABORT_DEVICE_STATE);
                }
                // Only the applied outputs, each channel in its own slot, can be mapped.
                if v != mapping_entry(OBJ_ANALOG_OUTPUT_16, s, 16) {
                    return Err(ABORT_NOT_MAPPABLE);
                }
                self.tpdo2_map[usize::from(s - 1)] = v;
            }
            _ => return Err(ABORT_NO_OBJECT),
        }
        Ok(())
    }

    fn sdo(&mut self, request: SdoRequest) -> NodeStep {
        let (resp, event) = match request {
            SdoRequest::Download(d) => {
                let result = self.download(&d);
                let resp = match result {
                    Ok(()) => SdoResponse::DownloadAck {
                        index: d.index,
                        subindex: d.subindex,
                    },
                    Err(code) => SdoResponse::Abort {
                        index: d.index,
                        subindex: d.subindex,
                        code,
                    },
                };
                (
                    resp,
                    PeerEvent::Sdo {
                        index: d.index,
                        subindex: d.subindex,
                        value: d.data.as_u32(),
                        accepted: result.is_ok(),
                    },
                )
            }
            // Uploads (reads) from the object dictionary (`canopen_od`, the EDS's objects).
            SdoRequest::Other {
                command,
                index,
                subindex,
                ..
            } if super::canopen_od::is_upload_request(command) => {
                match super::canopen_od::upload(self, index, subindex) {
                    Ok(data) => {
                        let mut bytes = [0u8; 4];
                        bytes[..data.as_bytes().len()].copy_from_slice(data.as_bytes());
                        (
                            SdoResponse::Other {
                                command: super::canopen_od::upload_command(&data),
                                index,
                                subindex,
                                data: bytes,
                            },
                            PeerEvent::Sdo {
                                index,
                                subindex,
                                value: data.as_u32(),
                                accepted: true,
                            },
                        )
                    }
                    Err(code) => (
                        SdoResponse::Abort {
                            index,
                            subindex,
                            code,
                        },
                        PeerEvent::Sdo {
                            index,
                            subindex,
                            value: 0,
                            accepted: false,
                        },
                    ),
                }
            }
            SdoRequest::Other {
                index, subindex, ..
            } => (
                SdoResponse::Abort {
                    index,
                    subindex,
                    code: ABORT_BAD_COMMAND,
                },
                PeerEvent::Sdo {
                    index,
                    subindex,
                    value: 0,
                    accepted: false,
                },
            ),
        };
        NodeStep {
            reply: Some(resp.encode(self.node)),
            event: Some(event),
        }
    }

    /// Handles one received frame at `now_ns`.
    ///
    /// # Errors
    /// The codec's error for a malformed frame (count it; the node carries on).
    pub fn on_frame(
        &mut self,
        frame: &CanFrame,
        now_ns: u64,
    ) -> Result<NodeStep, canopen::CanOpenError> {
        let none = NodeStep {
            reply: None,
            event: Some(PeerEvent::Ignored),
        };
        Ok(match canopen::decode(frame)? {
            CanOpenMessage::Nmt { command, target } if target.is_none_or(|t| t == self.node) => {
                let mut reply = None;
                match command {
                    NmtCommand::Start => {
                        self.state = NmtState::Operational;
                        self.tripped = false;
                    }
                    NmtCommand::Stop => self.state = NmtState::Stopped,
                    NmtCommand::EnterPreOperational => self.state = NmtState::PreOperational,
                    NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                        reply = Some(self.reset());
                    }
                }
                NodeStep {
                    reply,
                    event: Some(PeerEvent::Nmt(command)),
                }
            }
            CanOpenMessage::SdoRequest { node, request } if node == self.node => self.sdo(request),
            CanOpenMessage::Rpdo2 { node, codes } if node == self.node => {
                if self.state != NmtState::Operational || self.tripped {
                    return Ok(none);
                }
                let (c, clamped) = clamp_codes(&self.cal, codes.map(i32::from));
                self.codes = c;
                let reply = self.readback_enabled().then(|| {
                    let applied = c.map(|x| x.clamp(i32::from(i16::MIN), i32::from(i16::MAX)));
                    encode_tpdo2_readback(self.node, applied.map(|x| x as i16))
                });
                NodeStep {
                    reply,
                    event: Some(PeerEvent::Codes {
                        seq: None,
                        codes: c,
                        clamped,
                    }),
                }
            }
            CanOpenMessage::Heartbeat { node, .. }
                if self.consumer.is_some_and(|(p, _)| p == node.get()) =>
            {
                self.last_hb_ns = Some(now_ns);
                if self.tripped {
                    self.tripped = false;
                    NodeStep {
                        reply: None,
                        event: Some(PeerEvent::Recovered),
                    }
                } else {
                    NodeStep {
                        reply: None,
                        event: None,
                    }
                }
            }
            _ => none,
        })
    }

    /// Runs the timers at `now_ns`: the consumer heartbeat watch (on a timeout: the error
    /// state, the NMT state per 0x1029, an EMCY 0x8130) and the producer heartbeat.
    pub fn poll(&mut self, now_ns: u64) -> NodePoll {
        let mut out = NodePoll::default();
        if let (Some((_, ms)), Some(last)) = (self.consumer, self.last_hb_ns) {
            let since_ns = now_ns.saturating_sub(last);
            if !self.tripped && since_ns > u64::from(ms) * 1_000_000 {
                self.communication_error();
                out.frames[0] = Some(self.emcy_frame(EMCY_HEARTBEAT));
                out.event = Some(PeerEvent::SafeState {
                    reason: SafeReason::HeartbeatTimeout,
                    since_last_ms: since_ns as f64 * 1e-6,
                });
            }
        }
        if self.producer_ms > 0 {
            let period = u64::from(self.producer_ms) * 1_000_000;
            let due = self.next_hb_ns.unwrap_or(now_ns);
            if now_ns >= due {
                let next = due + period;
                self.next_hb_ns = Some(if next <= now_ns {
                    now_ns + period
                } else {
                    next
                });
                if self.producing {
                    out.frames[1] = Some(encode_heartbeat(self.node, self.state));
                }
            }
        }
        out
    }

    /// The heartbeat COB-ID of the producer this node watches, once configured.
    pub fn watched_cob(&self) -> Option<u16> {
        self.consumer.map(|(p, _)| COB_HEARTBEAT + u16::from(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::{
        StartupConfig, decode, encode_heartbeat, encode_nmt, encode_rpdo2, startup_sdos,
    };
    use crate::wire::peer::test_calibration as cal;

    const MS: u64 = 1_000_000;

    fn started(readback: bool) -> (CanOpenNode, NodeId, NodeId) {
        let module = NodeId::new(3).unwrap();
        let ctl = NodeId::new(127).unwrap();
        let mut n = CanOpenNode::new(module, cal());
        let sdos = startup_sdos(&StartupConfig {
            module,
            controller: ctl,
            heartbeat_period_ms: 100,
            module_heartbeat_ms: 100,
            readback,
            zero_codes: [0; 3],
        })
        .unwrap();
        for s in &sdos {
            let step = n.on_frame(&s.encode(), 0).unwrap();
            s.check_response(&step.reply.unwrap()).unwrap();
        }
        (n, module, ctl)
    }

    #[test]
    fn node_startup_pdo_and_heartbeat_watch() {
        let (mut n, module, ctl) = started(false);
        assert_eq!(n.consumer_heartbeat(), Some((127, 200)));
        assert!(!n.readback_enabled());
        // Not operational yet: PDO ignored.
        let pdo = encode_rpdo2(module, [100, 200, 300]);
        assert_eq!(n.on_frame(&pdo, 0).unwrap().event, Some(PeerEvent::Ignored));
        n.on_frame(&encode_nmt(NmtCommand::Start, Some(module)), 0)
            .unwrap();
        let step = n.on_frame(&pdo, 0).unwrap();
        assert!(matches!(
            step.event,
            Some(PeerEvent::Codes {
                codes: [100, 200, 300],
                ..
            })
        ));
        assert_eq!(step.reply, None, "no readback without the mapping");
        let hb = encode_heartbeat(ctl, NmtState::Operational);
        n.on_frame(&hb, 10 * MS).unwrap();
        assert_eq!(n.poll(200 * MS).event, None);
        let p = n.poll(211 * MS);
        assert!(matches!(
            p.event,
            Some(PeerEvent::SafeState {
                reason: SafeReason::HeartbeatTimeout,
                ..
            })
        ));
        // The EMCY of the heartbeat error, and the module left operational (0x1029 = 0).
        let emcy = p.frames().next().unwrap();
        assert!(matches!(
            decode(&emcy),
            Ok(CanOpenMessage::Emcy { emcy, .. }) if emcy.code == 0x8130
        ));
        assert_eq!(n.state(), NmtState::PreOperational);
        assert_eq!(n.codes(), [0; 3]);
        assert_eq!(
            n.on_frame(&pdo, 212 * MS).unwrap().event,
            Some(PeerEvent::Ignored)
        );
        assert_eq!(
            n.on_frame(&hb, 300 * MS).unwrap().event,
            Some(PeerEvent::Recovered)
        );
        // The heartbeat is back, but the module stays pre-operational: no output until the
        // master starts it again.
        assert_eq!(
            n.on_frame(&pdo, 301 * MS).unwrap().event,
            Some(PeerEvent::Ignored)
        );
        n.on_frame(&encode_nmt(NmtCommand::Start, Some(module)), 302 * MS)
            .unwrap();
        assert!(matches!(
            n.on_frame(&pdo, 303 * MS).unwrap().event,
            Some(PeerEvent::Codes { .. })
        ));
    }

    #[test]
    fn producer_heartbeat_carries_the_state() {
        let (mut n, module, _) = started(false);
        assert_eq!(n.producer_heartbeat_ms(), 100);
        let beats = |n: &mut CanOpenNode, t: u64| -> Vec<CanFrame> {
            n.poll(t).frames().filter(|f| f.id() == 0x703).collect()
        };
        assert_eq!(
            beats(&mut n, 0),
            [encode_heartbeat(module, NmtState::PreOperational)]
        );
        assert!(beats(&mut n, 50 * MS).is_empty());
        n.on_frame(&encode_nmt(NmtCommand::Start, None), 60 * MS)
            .unwrap();
        assert_eq!(
            beats(&mut n, 100 * MS),
            [encode_heartbeat(module, NmtState::Operational)]
        );
        n.set_producing(false);
        assert!(beats(&mut n, 200 * MS).is_empty());
        // A reset: the boot-up message, and every setting gone.
        let boot = n.reset();
        assert_eq!(boot.data(), &[0x00]);
        assert_eq!(n.producer_heartbeat_ms(), 0);
        assert_eq!(n.consumer_heartbeat(), None);
        assert_eq!(n.state(), NmtState::PreOperational);
    }

    #[test]
    fn readback_echoes_what_was_applied() {
        let (mut n, module, _) = started(true);
        assert!(n.readback_enabled());
        n.on_frame(&encode_nmt(NmtCommand::Start, Some(module)), 0)
            .unwrap();
        // Beyond the ±10 V 16-bit DAC: clamped, and the echo says so.
        let step = n
            .on_frame(&encode_rpdo2(module, [100, -5, i16::MAX]), 0)
            .unwrap();
        let echo = decode(&step.reply.unwrap()).unwrap();
        assert_eq!(
            echo,
            CanOpenMessage::Tpdo2Readback {
                node: module,
                codes: [100, -5, i16::MAX]
            }
        );
    }

    #[test]
    fn mapping_rules() {
        let module = NodeId::new(3).unwrap();
        let mut n = CanOpenNode::new(module, cal());
        let write = |n: &mut CanOpenNode, index, subindex, data| {
            let d = SdoDownload {
                node: module,
                index,
                subindex,
                data,
            };
            let r = n.on_frame(&d.encode(), 0).unwrap().reply.unwrap();
            d.check_response(&r)
        };
        use crate::wire::canopen::SdoData;
        // Another object cannot be mapped.
        let e = write(&mut n, 0x1A01, 1, SdoData::u32(0x6401_0110)).unwrap_err();
        assert!(
            e.to_string().contains("object cannot be mapped to the PDO"),
            "{e}"
        );
        // 0x1029 accepts 0..=2 only.
        assert!(write(&mut n, 0x1029, 1, SdoData::u8(7)).is_err());
        assert!(write(&mut n, 0x1029, 1, SdoData::u8(1)).is_ok());
        // Mapping while TPDO2 is valid is refused.
        assert!(write(&mut n, 0x1801, 1, SdoData::u32(0x283)).is_ok());
        assert!(write(&mut n, 0x1A01, 0, SdoData::u8(0)).is_err());
    }

    #[test]
    fn node_aborts_unknown_objects() {
        let module = NodeId::new(3).unwrap();
        let mut n = CanOpenNode::new(module, cal());
        let d = canopen::SdoDownload {
            node: module,
            index: 0x2000,
            subindex: 1,
            data: canopen::SdoData::u8(1),
        };
        let step = n.on_frame(&d.encode(), 0).unwrap();
        let e = d.check_response(&step.reply.unwrap()).unwrap_err();
        assert!(matches!(
            e,
            canopen::CanOpenError::SdoAbort {
                code: ABORT_NO_OBJECT,
                ..
            }
        ));
    }
}
