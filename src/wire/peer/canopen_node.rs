//! The CiA 401 analog-output module: NMT, the start-up SDOs, RPDO2 and the consumer
//! heartbeat watch that drops the outputs to the error value.

use super::{PeerEvent, SafeReason, clamp_codes};
use crate::wire::calibration::{Calibration, Channel};
use crate::wire::canopen::{
    self, COB_HEARTBEAT, CanFrame, CanOpenMessage, NmtCommand, NmtState, NodeId,
    OBJ_ANALOG_OUTPUT_ERROR_MODE, OBJ_ANALOG_OUTPUT_ERROR_VALUE, OBJ_CONSUMER_HEARTBEAT_TIME,
    SdoRequest, SdoResponse,
};

/// SDO abort code: object does not exist in the object dictionary.
pub const ABORT_NO_OBJECT: u32 = 0x0602_0000;
/// SDO abort code: client/server command specifier not valid or unknown.
pub const ABORT_BAD_COMMAND: u32 = 0x0504_0001;
/// A CiA 401 analog-output module with three INTEGER16 outputs (object 0x6411 via RPDO2),
/// error value/mode (0x6444/0x6443) and a consumer heartbeat (0x1016 sub 1).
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
}

/// The result of one frame for a [`CanOpenNode`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeStep {
    /// A frame to send back (SDO response).
    pub reply: Option<CanFrame>,
    /// What happened.
    pub event: Option<PeerEvent>,
}

impl CanOpenNode {
    /// A module in pre-operational state outputting the 0 V codes.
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

    /// The consumer heartbeat (producer node, time ms), once configured.
    pub fn consumer_heartbeat(&self) -> Option<(u8, u16)> {
        self.consumer
    }

    fn apply_error_state(&mut self) {
        for i in 0..3 {
            if self.error_mode[i] == 1 {
                self.codes[i] = self.error_value[i];
            }
        }
    }

    fn sdo(&mut self, request: SdoRequest) -> NodeStep {
        let (resp, event) = match request {
            SdoRequest::Download(d) => {
                let v = d.data.as_u32();
                let ok = match (d.index, d.subindex) {
                    (OBJ_ANALOG_OUTPUT_ERROR_VALUE, s @ 1..=3) => {
                        self.error_value[usize::from(s - 1)] = v as i32;
                        true
                    }
                    (OBJ_ANALOG_OUTPUT_ERROR_MODE, s @ 1..=3) => {
                        self.error_mode[usize::from(s - 1)] = v as u8;
                        true
                    }
                    (OBJ_CONSUMER_HEARTBEAT_TIME, 1) => {
                        let ms = (v & 0xFFFF) as u16;
                        self.consumer = (ms > 0).then_some((((v >> 16) & 0x7F) as u8, ms));
                        self.last_hb_ns = None;
                        true
                    }
                    _ => false,
                };
                let resp = if ok {
                    SdoResponse::DownloadAck {
                        index: d.index,
                        subindex: d.subindex,
                    }
                } else {
                    SdoResponse::Abort {
                        index: d.index,
                        subindex: d.subindex,
                        code: ABORT_NO_OBJECT,
                    }
                };
                (
                    resp,
                    PeerEvent::Sdo {
                        index: d.index,
                        subindex: d.subindex,
                        value: v,
                        accepted: ok,
                    },
                )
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
                match command {
                    NmtCommand::Start => self.state = NmtState::Operational,
                    NmtCommand::Stop => self.state = NmtState::Stopped,
                    NmtCommand::EnterPreOperational => self.state = NmtState::PreOperational,
                    NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                        *self = Self::new(self.node, self.cal);
                    }
                }
                NodeStep {
                    reply: None,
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
                NodeStep {
                    reply: None,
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

    /// Runs the heartbeat watch at `now_ns`.
    pub fn poll(&mut self, now_ns: u64) -> Option<PeerEvent> {
        let (_, ms) = self.consumer?;
        let last = self.last_hb_ns?;
        let since_ns = now_ns.saturating_sub(last);
        if !self.tripped && since_ns > u64::from(ms) * 1_000_000 {
            self.tripped = true;
            self.apply_error_state();
            return Some(PeerEvent::SafeState {
                reason: SafeReason::HeartbeatTimeout,
                since_last_ms: since_ns as f64 * 1e-6,
            });
        }
        None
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
        StartupConfig, encode_heartbeat, encode_nmt, encode_rpdo2, startup_sdos,
    };
    use crate::wire::peer::test_calibration as cal;

    const MS: u64 = 1_000_000;

    #[test]
    fn node_startup_pdo_and_heartbeat_watch() {
        let module = NodeId::new(3).unwrap();
        let ctl = NodeId::new(127).unwrap();
        let mut n = CanOpenNode::new(module, cal());
        let sdos = startup_sdos(&StartupConfig {
            module,
            controller: ctl,
            heartbeat_period_ms: 100,
            zero_codes: [0; 3],
        })
        .unwrap();
        for s in &sdos {
            let step = n.on_frame(&s.encode(), 0).unwrap();
            s.check_response(&step.reply.unwrap()).unwrap();
        }
        assert_eq!(n.consumer_heartbeat(), Some((127, 200)));
        // Not operational yet: PDO ignored.
        let pdo = encode_rpdo2(module, [100, 200, 300]);
        assert_eq!(n.on_frame(&pdo, 0).unwrap().event, Some(PeerEvent::Ignored));
        n.on_frame(&encode_nmt(NmtCommand::Start, Some(module)), 0)
            .unwrap();
        let ev = n.on_frame(&pdo, 0).unwrap().event;
        assert!(matches!(
            ev,
            Some(PeerEvent::Codes {
                codes: [100, 200, 300],
                ..
            })
        ));
        let hb = encode_heartbeat(ctl, NmtState::Operational);
        n.on_frame(&hb, 10 * MS).unwrap();
        assert_eq!(n.poll(200 * MS), None);
        let ev = n.poll(211 * MS);
        assert!(matches!(
            ev,
            Some(PeerEvent::SafeState {
                reason: SafeReason::HeartbeatTimeout,
                ..
            })
        ));
        assert_eq!(n.codes(), [0; 3]);
        assert_eq!(
            n.on_frame(&pdo, 212 * MS).unwrap().event,
            Some(PeerEvent::Ignored)
        );
        assert_eq!(
            n.on_frame(&hb, 300 * MS).unwrap().event,
            Some(PeerEvent::Recovered)
        );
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
