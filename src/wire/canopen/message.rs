//! Every frame classified: [`CanOpenMessage`], [`decode`] (never panics) and the encoder
//! back to a frame.

use super::sdo::{decode_sdo_request, sdo_frame};
use super::{
    COB_EMCY, COB_HEARTBEAT, COB_NMT, COB_RPDO2, COB_SDO_RX, COB_SDO_TX, COB_SYNC, COB_TPDO1,
    COB_TPDO2, CanFrame, CanOpenError, Emcy, FeedbackCodes, NmtCommand, NmtState, NodeId,
    SdoDownload, SdoRequest, SdoResponse, decode_sdo_response, encode_emcy, encode_heartbeat,
    encode_nmt, encode_rpdo2, encode_sync, encode_tpdo1_feedback, encode_tpdo2_readback,
};

/// Every frame classified by [`decode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CanOpenMessage {
    /// NMT command; `target: None` addresses all nodes.
    Nmt {
        /// The command.
        command: NmtCommand,
        /// Addressed node, `None` for all.
        target: Option<NodeId>,
    },
    /// SYNC, with the optional CiA 301 counter byte.
    Sync {
        /// Counter (1-byte SYNC), `None` for the usual empty SYNC.
        counter: Option<u8>,
    },
    /// Heartbeat or boot-up.
    Heartbeat {
        /// Producer.
        node: NodeId,
        /// Its NMT state.
        state: NmtState,
    },
    /// RPDO2: the three analog output codes.
    Rpdo2 {
        /// Receiving node.
        node: NodeId,
        /// INTEGER16 codes, channel 1..3.
        codes: [i16; 3],
    },
    /// SDO request (client → server).
    SdoRequest {
        /// Server node.
        node: NodeId,
        /// The request.
        request: SdoRequest,
    },
    /// SDO response (server → client).
    SdoResponse {
        /// Server node.
        node: NodeId,
        /// The response.
        response: SdoResponse,
    },
    /// TPDO1 feedback of the measured state.
    Tpdo1Feedback {
        /// Producing node.
        node: NodeId,
        /// Wire codes.
        codes: FeedbackCodes,
    },
    /// TPDO2: the output codes the module applied (readback).
    Tpdo2Readback {
        /// Producing node.
        node: NodeId,
        /// INTEGER16 codes, channel 1..3, as applied.
        codes: [i16; 3],
    },
    /// Emergency (EMCY) from a node.
    Emcy {
        /// Producing node.
        node: NodeId,
        /// Code, error register, manufacturer field.
        emcy: Emcy,
    },
    /// Anything else (other PDOs, node id 0 on node-addressed COB-IDs...).
    Unknown(CanFrame),
}

impl CanOpenMessage {
    /// The frame for this message. `decode(&m.encode()) == Ok(m)` for every message that
    /// [`decode`] produces, except that the unused bytes of an expedited SDO download are
    /// encoded as zero.
    pub fn encode(&self) -> CanFrame {
        match *self {
            CanOpenMessage::Nmt { command, target } => encode_nmt(command, target),
            CanOpenMessage::Sync { counter: None } => encode_sync(),
            CanOpenMessage::Sync { counter: Some(c) } => {
                CanFrame::from_parts(COB_SYNC, [c, 0, 0, 0, 0, 0, 0, 0], 1)
            }
            CanOpenMessage::Heartbeat { node, state } => encode_heartbeat(node, state),
            CanOpenMessage::Rpdo2 { node, codes } => encode_rpdo2(node, codes),
            CanOpenMessage::SdoRequest { node, request } => match request {
                SdoRequest::Download(d) => SdoDownload { node, ..d }.encode(),
                SdoRequest::Other {
                    command,
                    index,
                    subindex,
                    data,
                } => sdo_frame(node.cob(COB_SDO_RX), command, index, subindex, data),
            },
            CanOpenMessage::SdoResponse { node, response } => response.encode(node),
            CanOpenMessage::Tpdo1Feedback { node, codes } => encode_tpdo1_feedback(node, codes),
            CanOpenMessage::Tpdo2Readback { node, codes } => encode_tpdo2_readback(node, codes),
            CanOpenMessage::Emcy { node, emcy } => encode_emcy(node, emcy),
            CanOpenMessage::Unknown(f) => f,
        }
    }
}

fn expect_len(frame: &CanFrame, expected: u8) -> Result<(), CanOpenError> {
    if frame.len() == expected {
        Ok(())
    } else {
        Err(CanOpenError::WrongLength {
            id: frame.id(),
            expected,
            got: frame.len(),
        })
    }
}

/// Classifies any frame, for the controller side and the `hil-sim` side alike.
///
/// Frames on COB-IDs this codec does not use are [`CanOpenMessage::Unknown`]. EMCY
/// (0x080 + node) must have 8 bytes, TPDO2 (0x280 + node) 6.
///
/// # Errors
/// A frame on a known COB-ID whose length or content the protocol forbids:
/// [`CanOpenError::WrongLength`], [`CanOpenError::UnknownNmtCommand`],
/// [`CanOpenError::UnknownNmtState`].
pub fn decode(frame: &CanFrame) -> Result<CanOpenMessage, CanOpenError> {
    let id = frame.id();
    let d = frame.raw_data();
    if id == COB_NMT {
        expect_len(frame, 2)?;
        let command = NmtCommand::from_code(d[0])?;
        let target = match d[1] {
            0 => None,
            n => Some(NodeId::new(n)?),
        };
        return Ok(CanOpenMessage::Nmt { command, target });
    }
    if id == COB_SYNC {
        return match frame.len() {
            0 => Ok(CanOpenMessage::Sync { counter: None }),
            1 => Ok(CanOpenMessage::Sync {
                counter: Some(d[0]),
            }),
            got => Err(CanOpenError::WrongLength {
                id,
                expected: 0,
                got,
            }),
        };
    }
    let Ok(node) = NodeId::new((id & 0x7F) as u8) else {
        return Ok(CanOpenMessage::Unknown(*frame));
    };
    match id & !0x7F {
        COB_HEARTBEAT => {
            expect_len(frame, 1)?;
            Ok(CanOpenMessage::Heartbeat {
                node,
                state: NmtState::from_code(d[0])?,
            })
        }
        COB_RPDO2 => {
            expect_len(frame, 6)?;
            let codes = [
                i16::from_le_bytes([d[0], d[1]]),
                i16::from_le_bytes([d[2], d[3]]),
                i16::from_le_bytes([d[4], d[5]]),
            ];
            Ok(CanOpenMessage::Rpdo2 { node, codes })
        }
        COB_TPDO1 => {
            expect_len(frame, 6)?;
            Ok(CanOpenMessage::Tpdo1Feedback {
                node,
                codes: FeedbackCodes::from_bytes([d[0], d[1], d[2], d[3], d[4], d[5]]),
            })
        }
        COB_TPDO2 => {
            expect_len(frame, 6)?;
            let codes = [
                i16::from_le_bytes([d[0], d[1]]),
                i16::from_le_bytes([d[2], d[3]]),
                i16::from_le_bytes([d[4], d[5]]),
            ];
            Ok(CanOpenMessage::Tpdo2Readback { node, codes })
        }
        COB_EMCY => {
            expect_len(frame, 8)?;
            Ok(CanOpenMessage::Emcy {
                node,
                emcy: Emcy::from_bytes(d),
            })
        }
        COB_SDO_RX => Ok(CanOpenMessage::SdoRequest {
            node,
            request: decode_sdo_request(node, frame)?,
        }),
        COB_SDO_TX => Ok(CanOpenMessage::SdoResponse {
            node,
            response: decode_sdo_response(frame)?,
        }),
        _ => Ok(CanOpenMessage::Unknown(*frame)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decode_classifies_and_rejects() {
        assert_eq!(
            decode(&CanFrame::new(0x000, &[0x01, 0x00]).unwrap()),
            Ok(CanOpenMessage::Nmt {
                command: NmtCommand::Start,
                target: None
            })
        );
        assert_eq!(
            decode(&CanFrame::new(0x000, &[0x03, 0x00]).unwrap()),
            Err(CanOpenError::UnknownNmtCommand(0x03))
        );
        assert_eq!(
            decode(&CanFrame::new(0x000, &[0x01, 0x80]).unwrap()),
            Err(CanOpenError::InvalidNodeId(0x80))
        );
        assert_eq!(
            decode(&CanFrame::new(0x705, &[0x06]).unwrap()),
            Err(CanOpenError::UnknownNmtState(0x06))
        );
        assert!(matches!(
            decode(&CanFrame::new(0x301, &[0; 8]).unwrap()),
            Err(CanOpenError::WrongLength {
                expected: 6,
                got: 8,
                ..
            })
        ));
        // EMCY is decoded (8 bytes, CiA 301); node 0 on a PDO COB-ID is not ours.
        let emcy = CanFrame::new(0x081, &[0x30, 0x81, 0x11, 0, 0, 0, 0, 0]).unwrap();
        assert!(matches!(
            decode(&emcy),
            Ok(CanOpenMessage::Emcy { emcy, .. }) if emcy.code == 0x8130 && emcy.register == 0x11
        ));
        assert!(matches!(
            decode(&CanFrame::new(0x081, &[0; 7]).unwrap()),
            Err(CanOpenError::WrongLength {
                expected: 8,
                got: 7,
                ..
            })
        ));
        let other = CanFrame::new(0x381, &[0; 8]).unwrap();
        assert_eq!(decode(&other), Ok(CanOpenMessage::Unknown(other)));
        let p0 = CanFrame::new(0x300, &[0; 6]).unwrap();
        assert_eq!(decode(&p0), Ok(CanOpenMessage::Unknown(p0)));
        assert_eq!(
            decode(&CanFrame::new(0x080, &[7]).unwrap()),
            Ok(CanOpenMessage::Sync { counter: Some(7) })
        );
    }

    #[test]
    fn decode_every_id_and_length_never_panics_and_reencodes() {
        for id in 0..=0x7FFu16 {
            for len in 0..=8usize {
                let data: [u8; 8] = [0x23, 0x44, 0x64, 1, 0xAA, 0xBB, 0xCC, 0xDD];
                let f = CanFrame::new(id, &data[..len]).unwrap();
                if let Ok(m) = decode(&f) {
                    assert_eq!(decode(&m.encode()), Ok(m), "{f:?}");
                }
            }
        }
    }
}
