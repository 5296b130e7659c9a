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
//! | 4    | FEEDBACK  | 6 | θ u16, φ i16, w_A i16 ([`FeedbackCodes`](crate::wire::canopen::FeedbackCodes) scaling) |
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
//!
//! Files: `message` (the messages, one frame's encoding and decoding), `decoder` (the
//! streaming decoder with resynchronisation).

mod decoder;
mod message;

pub use decoder::{DecoderStats, SerialFrameDecoder};
pub use message::{
    AckStatus, EncodedFrame, LinkState, NackReason, SerialFrame, SerialMessage, decode_frame,
};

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

/// A SET frame with sequence `seq` (tests).
#[cfg(test)]
fn test_set(seq: u16) -> SerialFrame {
    SerialFrame {
        seq,
        message: SerialMessage::Set {
            words: [0x8000, 0x0001, 0xFFFF],
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }
}
