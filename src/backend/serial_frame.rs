//! Binary protocol of the serial D/A bridge (`serial` backend; `hil-sim --protocol serial`).
//! The full description is `docs/serial-protocol.md`; this comment is its summary.
//!
//! # Frame (all multi-byte fields little-endian)
//!
//! | offset  | size | field                                                        |
//! |---------|------|--------------------------------------------------------------|
//! | 0       | 1    | SOF `0xA5`                                                   |
//! | 1       | 1    | version `0x01`                                               |
//! | 2       | 1    | type (below)                                                 |
//! | 3       | 2    | sequence number, u16, wraps                                  |
//! | 5       | 1    | payload length N, fixed per type, ≤ [`MAX_PAYLOAD`] = 16     |
//! | 6       | N    | payload                                                      |
//! | 6 + N   | 2    | CRC-16/IBM-3740 (a.k.a. CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0) over bytes 1 .. 6+N (version through payload) |
//!
//! | type | name      | N | payload                                                    |
//! |------|-----------|---|------------------------------------------------------------|
//! | 1    | SET       | 6 | three u16 raw DAC words, channel 1..3                      |
//! | 2    | ACK       | 3 | acknowledged sequence u16, status u8 ([`AckStatus`])       |
//! | 3    | HEARTBEAT | 1 | sender state u8 ([`LinkState`])                            |
//! | 4    | FEEDBACK  | 6 | θ u16, φ i16, w_A i16 ([`FeedbackCodes`] scaling)          |
//! | 5    | NACK      | 3 | refused sequence u16, reason u8 ([`NackReason`])           |
//! | 6    | ZERO      | 0 | go to the safe state (0 V on every channel) now            |
//!
//! # Resynchronisation
//!
//! The decoder scans for SOF, then checks version, type and that the length equals the
//! type's length *before* waiting for the rest, so a corrupted header is rejected at once
//! and the decoder never waits for more than [`MAX_FRAME_LEN`] bytes. After any failure it
//! drops only the SOF byte and scans again from the next byte, so a valid frame that starts
//! inside the rejected bytes is still found. A candidate that stays incomplete (a stray
//! `0xA5` at the end of a burst) is dropped by [`SerialFrameDecoder::on_idle`], which the
//! transport calls after an inter-frame gap.

use crate::wire::canopen::FeedbackCodes;

/// Start-of-frame byte.
pub const SOF: u8 = 0xA5;
/// Protocol version carried in byte 1.
pub const VERSION: u8 = 0x01;
/// Header bytes before the payload (SOF, version, type, seq ×2, length).
pub const HEADER_LEN: usize = 6;
/// Largest payload any type may declare.
pub const MAX_PAYLOAD: usize = 16;
/// Largest frame on the wire.
pub const MAX_FRAME_LEN: usize = HEADER_LEN + MAX_PAYLOAD + 2;

/// The CRC used: CRC-16/IBM-3740 (CRC-16/CCITT-FALSE); check value `"123456789"` → 0x29B1.
pub const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// CRC-16/IBM-3740 of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC16.checksum(bytes)
}

/// Frame type byte values.
pub mod frame_type {
    /// Three DAC words.
    pub const SET: u8 = 1;
    /// Acknowledgement.
    pub const ACK: u8 = 2;
    /// Liveness.
    pub const HEARTBEAT: u8 = 3;
    /// Measured state.
    pub const FEEDBACK: u8 = 4;
    /// Refusal.
    pub const NACK: u8 = 5;
    /// Safe state now.
    pub const ZERO: u8 = 6;
}

/// Payload length each known type requires, `None` for an unknown type.
pub fn payload_len(frame_type: u8) -> Option<usize> {
    match frame_type {
        frame_type::SET => Some(6),
        frame_type::ACK => Some(3),
        frame_type::HEARTBEAT => Some(1),
        frame_type::FEEDBACK => Some(6),
        frame_type::NACK => Some(3),
        frame_type::ZERO => Some(0),
        _ => None,
    }
}

/// Errors of the serial frame codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
#[non_exhaustive]
pub enum SerialFrameError {
    /// The CRC carried by the frame differs from the one computed over it.
    #[error("bad CRC: frame carries {got:#06x}, computed {expected:#06x}")]
    BadCrc {
        /// CRC in the frame.
        got: u16,
        /// CRC computed over version..payload.
        expected: u16,
    },
    /// The length byte does not match the type (or exceeds [`MAX_PAYLOAD`]).
    #[error("frame type {frame_type} with payload length {got}, expected {expected}")]
    BadLength {
        /// Type byte.
        frame_type: u8,
        /// Length byte.
        got: u8,
        /// Length the type requires.
        expected: u8,
    },
    /// A type byte this protocol does not define.
    #[error("unknown frame type {0}")]
    UnknownType(u8),
    /// A version byte other than [`VERSION`].
    #[error("unsupported protocol version {0} (expected {VERSION})")]
    BadVersion(u8),
    /// Fewer bytes than the frame needs (one-shot decoding, or an idle line mid-frame).
    #[error("truncated frame: {have} of {need} bytes")]
    Truncated {
        /// Bytes available.
        have: usize,
        /// Bytes needed.
        need: usize,
    },
    /// The buffer does not start with [`SOF`].
    #[error("no start-of-frame: first byte {0:#04x}")]
    NoSof(u8),
    /// A CRC-valid frame whose payload holds a value its type does not define.
    #[error("frame type {frame_type}: invalid payload byte {byte:#04x}")]
    BadPayload {
        /// Type byte.
        frame_type: u8,
        /// The offending byte.
        byte: u8,
    },
    /// The output buffer is too small for the encoded frame.
    #[error("output buffer of {have} bytes, frame needs {need}")]
    BufferTooSmall {
        /// Buffer size.
        have: usize,
        /// Frame size.
        need: usize,
    },
}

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
    /// 4: the bridge's own watchdog tripped; it holds 0 V until a HEARTBEAT (Active).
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

/// Counters of a [`SerialFrameDecoder`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecoderStats {
    /// Valid frames decoded.
    pub frames: u64,
    /// Rejected frame candidates (each reported as an error).
    pub bad_frames: u64,
    /// Bytes skipped while looking for SOF.
    pub skipped_bytes: u64,
}

/// Streaming decoder: push any chunks, pop frames or typed errors. Never panics; feeding
/// byte by byte gives the same results as feeding everything at once.
#[derive(Debug, Clone, Default)]
pub struct SerialFrameDecoder {
    buf: Vec<u8>,
    start: usize,
    stats: DecoderStats,
}

impl SerialFrameDecoder {
    /// An empty decoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start >= self.buf.len() / 2 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next frame or error; `None` when more bytes are needed.
    pub fn next_frame(&mut self) -> Option<Result<SerialFrame, SerialFrameError>> {
        let pending = &self.buf[self.start..];
        let skip = pending
            .iter()
            .position(|&b| b == SOF)
            .unwrap_or(pending.len());
        self.start += skip;
        self.stats.skipped_bytes += skip as u64;
        if self.start == self.buf.len() {
            return None;
        }
        match decode_frame(&self.buf[self.start..]) {
            Ok((frame, used)) => {
                self.start += used;
                self.stats.frames += 1;
                Some(Ok(frame))
            }
            Err(SerialFrameError::Truncated { .. }) => None,
            Err(e) => {
                self.start += 1;
                self.stats.bad_frames += 1;
                Some(Err(e))
            }
        }
    }

    /// Call after an inter-frame gap on the line: an incomplete candidate held at the
    /// front is dropped (its SOF byte only; scanning resumes after it) and reported as
    /// [`SerialFrameError::Truncated`]. Call [`next_frame`](Self::next_frame) again
    /// afterwards: bytes after the dropped SOF may hold a complete frame.
    pub fn on_idle(&mut self) -> Option<SerialFrameError> {
        if self.start >= self.buf.len() {
            return None;
        }
        match decode_frame(&self.buf[self.start..]) {
            Err(e @ SerialFrameError::Truncated { .. }) => {
                self.start += 1;
                self.stats.bad_frames += 1;
                Some(e)
            }
            _ => None,
        }
    }

    /// Bytes held and not yet consumed.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }
}

impl Iterator for SerialFrameDecoder {
    type Item = Result<SerialFrame, SerialFrameError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(seq: u16) -> SerialFrame {
        SerialFrame {
            seq,
            message: SerialMessage::Set {
                words: [0x8000, 0x0001, 0xFFFF],
            },
        }
    }

    #[test]
    fn crc_check_value() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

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
    fn stream_resyncs_after_garbage_and_corruption() {
        let mut d = SerialFrameDecoder::new();
        let mut corrupt = set(1).encode().as_bytes().to_vec();
        corrupt[9] ^= 0x01;
        d.push(&[0x00, 0xA5, 0xA5, 0x13]);
        d.push(&corrupt);
        d.push(set(2).encode().as_bytes());
        let out: Vec<_> = d.by_ref().collect();
        assert_eq!(out.last(), Some(&Ok(set(2))));
        assert!(out[..out.len() - 1].iter().all(Result::is_err));
        let s = d.stats();
        assert_eq!(s.frames, 1);
        assert!(s.bad_frames >= 3);
        assert_eq!(d.buffered(), 0);
    }

    #[test]
    fn stray_sof_before_idle_is_dropped() {
        let mut d = SerialFrameDecoder::new();
        // A stray SOF + plausible start of a SET header, then a short ZERO frame (11 bytes in
        // all): the decoder waits for the 14 bytes of a SET until told the line went idle.
        let zero = SerialFrame {
            seq: 3,
            message: SerialMessage::Zero,
        };
        d.push(&[0xA5, 0x01, 0x01]);
        d.push(zero.encode().as_bytes());
        assert_eq!(d.next_frame(), None);
        assert!(matches!(
            d.on_idle(),
            Some(SerialFrameError::Truncated { .. })
        ));
        let out: Vec<_> = d.by_ref().collect();
        assert_eq!(out, vec![Ok(zero)]);
        assert_eq!(d.on_idle(), None);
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
