//! The messages of the serial protocol and the encoding and decoding of one frame.

use super::{HEADER_LEN, MAX_FRAME_LEN, MAX_PAYLOAD, SOF, SerialFrameError, VERSION};
use super::{crc16, frame_type, payload_len};
use crate::wire::canopen::FeedbackCodes;

/// Status in an ACK.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AckStatus {
    /// 0: applied as sent.
    Applied,
    /// 1: applied, but the bridge clamped at least one word to its DAC range.
    AppliedClamped,
    /// 2: the bridge is in its safe state (answer to ZERO, or SET ignored after a ZERO
    /// until the next HEARTBEAT with state Active).
    SafeState,
}

impl AckStatus {
    fn code(self) -> u8 {
        match self {
            AckStatus::Applied => 0,
            AckStatus::AppliedClamped => 1,
            AckStatus::SafeState => 2,
        }
    }
    fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            0 => AckStatus::Applied,
            1 => AckStatus::AppliedClamped,
            2 => AckStatus::SafeState,
            _ => return None,
        })
    }
}

/// Reason in a NACK.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NackReason {
    /// 1: CRC-valid frame with an invalid payload.
    BadPayload,
    /// 2: type not supported by the bridge.
    UnknownType,
    /// 3: the bridge cannot act now (busy, not initialised).
    Busy,
    /// 4: the bridge's own watchdog tripped; it holds 0 V until a ZERO and then a HEARTBEAT
    /// (Active).
    WatchdogTripped,
}

impl NackReason {
    fn code(self) -> u8 {
        match self {
            NackReason::BadPayload => 1,
            NackReason::UnknownType => 2,
            NackReason::Busy => 3,
            NackReason::WatchdogTripped => 4,
        }
    }
    fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            1 => NackReason::BadPayload,
            2 => NackReason::UnknownType,
            3 => NackReason::Busy,
            4 => NackReason::WatchdogTripped,
            _ => return None,
        })
    }
}

/// State carried by a HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LinkState {
    /// 0: sender is in (or wants) the safe state.
    Safe,
    /// 1: sender is active (controller armed / bridge following SETs).
    Active,
}

/// A message of the serial protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SerialMessage {
    /// Type 1: three raw DAC words (two's-complement bit patterns for signed DACs).
    Set {
        /// Channel 1..3.
        words: [u16; 3],
    },
    /// Type 2: acknowledgement.
    Ack {
        /// Sequence number acknowledged.
        acked_seq: u16,
        /// Outcome.
        status: AckStatus,
    },
    /// Type 3: liveness, both directions.
    Heartbeat {
        /// Sender state.
        state: LinkState,
    },
    /// Type 4: measured state (`hil-sim` → controller).
    Feedback(FeedbackCodes),
    /// Type 5: refusal.
    Nack {
        /// Sequence number refused.
        nacked_seq: u16,
        /// Why.
        reason: NackReason,
    },
    /// Type 6: go to the safe state now.
    Zero,
}

impl SerialMessage {
    /// The type byte.
    pub fn frame_type(&self) -> u8 {
        match self {
            SerialMessage::Set { .. } => frame_type::SET,
            SerialMessage::Ack { .. } => frame_type::ACK,
            SerialMessage::Heartbeat { .. } => frame_type::HEARTBEAT,
            SerialMessage::Feedback(_) => frame_type::FEEDBACK,
            SerialMessage::Nack { .. } => frame_type::NACK,
            SerialMessage::Zero => frame_type::ZERO,
        }
    }

    /// Writes the payload into `out` (at least [`MAX_PAYLOAD`] bytes), returns its length.
    fn write_payload(&self, out: &mut [u8; MAX_PAYLOAD]) -> usize {
        match self {
            SerialMessage::Set { words } => {
                for (i, w) in words.iter().enumerate() {
                    out[2 * i..2 * i + 2].copy_from_slice(&w.to_le_bytes());
                }
                6
            }
            SerialMessage::Ack { acked_seq, status } => {
                out[..2].copy_from_slice(&acked_seq.to_le_bytes());
                out[2] = status.code();
                3
            }
            SerialMessage::Heartbeat { state } => {
                out[0] = match state {
                    LinkState::Safe => 0,
                    LinkState::Active => 1,
                };
                1
            }
            SerialMessage::Feedback(codes) => {
                out[..6].copy_from_slice(&codes.to_bytes());
                6
            }
            SerialMessage::Nack { nacked_seq, reason } => {
                out[..2].copy_from_slice(&nacked_seq.to_le_bytes());
                out[2] = reason.code();
                3
            }
            SerialMessage::Zero => 0,
        }
    }

    /// Parses a payload whose length already matches the type.
    fn parse(ty: u8, p: &[u8]) -> Result<Self, SerialFrameError> {
        let u16_at = |i: usize| u16::from_le_bytes([p[i], p[i + 1]]);
        let bad = |byte| SerialFrameError::BadPayload {
            frame_type: ty,
            byte,
        };
        Ok(match ty {
            frame_type::SET => SerialMessage::Set {
                words: [u16_at(0), u16_at(2), u16_at(4)],
            },
            frame_type::ACK => SerialMessage::Ack {
                acked_seq: u16_at(0),
                status: AckStatus::from_code(p[2]).ok_or(bad(p[2]))?,
            },
            frame_type::HEARTBEAT => SerialMessage::Heartbeat {
                state: match p[0] {
                    0 => LinkState::Safe,
                    1 => LinkState::Active,
                    b => return Err(bad(b)),
                },
            },
            frame_type::FEEDBACK => SerialMessage::Feedback(FeedbackCodes::from_bytes([
                p[0], p[1], p[2], p[3], p[4], p[5],
            ])),
            frame_type::NACK => SerialMessage::Nack {
                nacked_seq: u16_at(0),
                reason: NackReason::from_code(p[2]).ok_or(bad(p[2]))?,
            },
            frame_type::ZERO => SerialMessage::Zero,
            other => return Err(SerialFrameError::UnknownType(other)),
        })
    }
}

/// A frame: sequence number plus message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SerialFrame {
    /// Sender's sequence number (each side counts its own frames, wrapping).
    pub seq: u16,
    /// The message.
    pub message: SerialMessage,
}

/// An encoded frame in a fixed buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct EncodedFrame {
    buf: [u8; MAX_FRAME_LEN],
    len: u8,
}

impl EncodedFrame {
    /// The bytes to write.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len as usize]
    }
}

impl SerialFrame {
    /// Encodes into a fixed buffer (no allocation).
    pub fn encode(&self) -> EncodedFrame {
        let mut payload = [0u8; MAX_PAYLOAD];
        let n = self.message.write_payload(&mut payload);
        let mut buf = [0u8; MAX_FRAME_LEN];
        buf[0] = SOF;
        buf[1] = VERSION;
        buf[2] = self.message.frame_type();
        buf[3..5].copy_from_slice(&self.seq.to_le_bytes());
        buf[5] = n as u8;
        buf[HEADER_LEN..HEADER_LEN + n].copy_from_slice(&payload[..n]);
        let crc = crc16(&buf[1..HEADER_LEN + n]);
        buf[HEADER_LEN + n..HEADER_LEN + n + 2].copy_from_slice(&crc.to_le_bytes());
        EncodedFrame {
            buf,
            len: (HEADER_LEN + n + 2) as u8,
        }
    }

    /// Encodes into `out`, returning the number of bytes written.
    ///
    /// # Errors
    /// [`SerialFrameError::BufferTooSmall`] if `out` cannot hold the frame.
    pub fn encode_into(&self, out: &mut [u8]) -> Result<usize, SerialFrameError> {
        let e = self.encode();
        let bytes = e.as_bytes();
        let have = out.len();
        let dst = out
            .get_mut(..bytes.len())
            .ok_or(SerialFrameError::BufferTooSmall {
                have,
                need: bytes.len(),
            })?;
        dst.copy_from_slice(bytes);
        Ok(bytes.len())
    }
}

/// Decodes one frame at the start of `bytes`; returns it and the bytes it used.
///
/// Checks, in order: SOF, version, type, length against the type, completeness, CRC,
/// payload values.
///
/// # Errors
/// [`SerialFrameError::Truncated`] if `bytes` holds only a valid prefix; any other variant
/// if the bytes at the start cannot be a valid frame.
pub fn decode_frame(bytes: &[u8]) -> Result<(SerialFrame, usize), SerialFrameError> {
    let truncated = |need| SerialFrameError::Truncated {
        have: bytes.len(),
        need,
    };
    match bytes.first() {
        None => return Err(truncated(HEADER_LEN)),
        Some(&SOF) => {}
        Some(&b) => return Err(SerialFrameError::NoSof(b)),
    }
    match bytes.get(1) {
        None => return Err(truncated(HEADER_LEN)),
        Some(&VERSION) => {}
        Some(&v) => return Err(SerialFrameError::BadVersion(v)),
    }
    let expected = match bytes.get(2) {
        Some(&t) => payload_len(t).ok_or(SerialFrameError::UnknownType(t))?,
        None => return Err(truncated(HEADER_LEN)),
    };
    let Some(&len) = bytes.get(5) else {
        return Err(truncated(HEADER_LEN));
    };
    let ty = bytes[2];
    if usize::from(len) != expected {
        return Err(SerialFrameError::BadLength {
            frame_type: ty,
            got: len,
            expected: expected as u8,
        });
    }
    let total = HEADER_LEN + expected + 2;
    let Some(frame) = bytes.get(..total) else {
        return Err(truncated(total));
    };
    let body = &frame[1..HEADER_LEN + expected];
    let computed = crc16(body);
    let carried = u16::from_le_bytes([frame[total - 2], frame[total - 1]]);
    if carried != computed {
        return Err(SerialFrameError::BadCrc {
            got: carried,
            expected: computed,
        });
    }
    let seq = u16::from_le_bytes([frame[3], frame[4]]);
    let message = SerialMessage::parse(ty, &frame[HEADER_LEN..HEADER_LEN + expected])?;
    Ok((SerialFrame { seq, message }, total))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::serial_frame::test_set as set;

    #[test]
    fn set_frame_bytes() {
        let e = set(0x0102).encode();
        let b = e.as_bytes();
        assert_eq!(
            &b[..12],
            &[
                0xA5, 0x01, 0x01, 0x02, 0x01, 0x06, 0x00, 0x80, 0x01, 0x00, 0xFF, 0xFF
            ]
        );
        let crc = crc16(&b[1..12]);
        assert_eq!(&b[12..], &crc.to_le_bytes());
        assert_eq!(decode_frame(b), Ok((set(0x0102), 14)));
    }

    #[test]
    fn zero_frame_is_eight_bytes() {
        let f = SerialFrame {
            seq: 7,
            message: SerialMessage::Zero,
        };
        assert_eq!(f.encode().as_bytes().len(), 8);
        let mut small = [0u8; 7];
        assert_eq!(
            f.encode_into(&mut small),
            Err(SerialFrameError::BufferTooSmall { have: 7, need: 8 })
        );
    }

    #[test]
    fn header_errors_are_immediate() {
        assert_eq!(
            decode_frame(&[0xA5, 0x02]),
            Err(SerialFrameError::BadVersion(2))
        );
        assert_eq!(
            decode_frame(&[0xA5, 0x01, 0x09]),
            Err(SerialFrameError::UnknownType(9))
        );
        assert_eq!(
            decode_frame(&[0xA5, 0x01, 0x01, 0, 0, 0xFF]),
            Err(SerialFrameError::BadLength {
                frame_type: 1,
                got: 0xFF,
                expected: 6
            })
        );
        assert_eq!(
            decode_frame(&[0xA5, 0x01, 0x01, 0, 0, 6, 1]),
            Err(SerialFrameError::Truncated { have: 7, need: 14 })
        );
        assert_eq!(decode_frame(&[0x00]), Err(SerialFrameError::NoSof(0)));
    }

    #[test]
    fn bad_crc_and_payload() {
        let mut b = set(1).encode().as_bytes().to_vec();
        b[7] ^= 0x10;
        assert!(matches!(
            decode_frame(&b),
            Err(SerialFrameError::BadCrc { .. })
        ));
        // CRC-valid ACK with an undefined status.
        let mut raw = vec![0xA5, 0x01, 0x02, 0x00, 0x00, 0x03, 0x05, 0x00, 0x09];
        let crc = crc16(&raw[1..]);
        raw.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(
            decode_frame(&raw),
            Err(SerialFrameError::BadPayload {
                frame_type: 2,
                byte: 9
            })
        );
    }

    #[test]
    fn every_message_round_trips() {
        let msgs = [
            SerialMessage::Set { words: [1, 2, 3] },
            SerialMessage::Ack {
                acked_seq: 65535,
                status: AckStatus::AppliedClamped,
            },
            SerialMessage::Heartbeat {
                state: LinkState::Active,
            },
            SerialMessage::Feedback(FeedbackCodes {
                theta_code: 40000,
                phi_code: -15000,
                w_a_code: 123,
            }),
            SerialMessage::Nack {
                nacked_seq: 9,
                reason: NackReason::WatchdogTripped,
            },
            SerialMessage::Zero,
        ];
        for (i, message) in msgs.into_iter().enumerate() {
            let f = SerialFrame {
                seq: i as u16,
                message,
            };
            let e = f.encode();
            assert_eq!(decode_frame(e.as_bytes()), Ok((f, e.as_bytes().len())));
        }
    }
}
