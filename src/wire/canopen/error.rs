//! Errors of the CANopen codec.

use std::fmt;

use super::abort_code_description;

/// Errors of the CANopen codec.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CanOpenError {
    /// A CAN identifier above the 11-bit range.
    #[error("CAN identifier {0:#x} exceeds the 11-bit range (max 0x7ff)")]
    InvalidId(u16),
    /// More than 8 data bytes.
    #[error("CAN data length {0} exceeds 8 bytes")]
    InvalidLength(usize),
    /// A node id outside 1..=127.
    #[error("CANopen node id {0} outside 1..=127")]
    InvalidNodeId(u8),
    /// An SDO payload outside 1..=4 bytes (expedited transfer).
    #[error("expedited SDO payload of {0} bytes (must be 1..=4)")]
    InvalidSdoSize(usize),
    /// A frame whose data length does not fit its message type.
    #[error("frame {id:#05x}: {got} data bytes, expected {expected}")]
    WrongLength {
        /// COB-ID of the frame.
        id: u16,
        /// Length the message type requires.
        expected: u8,
        /// Length received.
        got: u8,
    },
    /// An NMT command byte that CiA 301 does not define.
    #[error("unknown NMT command {0:#04x}")]
    UnknownNmtCommand(u8),
    /// A heartbeat state byte that CiA 301 does not define.
    #[error("unknown NMT state {0:#04x} in heartbeat")]
    UnknownNmtState(u8),
    /// The server aborted an SDO transfer.
    #[error("SDO abort for {index:#06x}:{subindex}: code {code:#010x} ({})", abort_code_description(*.code))]
    SdoAbort {
        /// Object index.
        index: u16,
        /// Object subindex.
        subindex: u8,
        /// The 32-bit CiA 301 abort code.
        code: u32,
    },
    /// The peer answered with a frame the protocol does not allow here.
    #[error("protocol error: {0}")]
    Protocol(ProtocolViolation),
    /// A physical value that cannot be encoded (NaN or infinite).
    #[error("non-finite value cannot be encoded")]
    NonFinite,
    /// A heartbeat period that cannot be used (zero).
    #[error("heartbeat period must be at least 1 ms")]
    InvalidHeartbeatPeriod,
}

/// What was wrong with an SDO response ([`CanOpenError::Protocol`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ProtocolViolation {
    /// The response came from a different COB-ID than `0x580 + node`.
    UnexpectedCobId {
        /// COB-ID expected.
        expected: u16,
        /// COB-ID received.
        got: u16,
    },
    /// The response acknowledges a different object than the request.
    ObjectMismatch {
        /// Index and subindex requested.
        expected: (u16, u8),
        /// Index and subindex acknowledged.
        got: (u16, u8),
    },
    /// The response's command byte is neither 0x60 nor 0x80.
    UnexpectedCommand(u8),
}

impl fmt::Display for ProtocolViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProtocolViolation::UnexpectedCobId { expected, got } => {
                write!(
                    f,
                    "SDO response on COB-ID {got:#05x}, expected {expected:#05x}"
                )
            }
            ProtocolViolation::ObjectMismatch { expected, got } => write!(
                f,
                "SDO response for {:#06x}:{}, expected {:#06x}:{}",
                got.0, got.1, expected.0, expected.1
            ),
            ProtocolViolation::UnexpectedCommand(c) => {
                write!(f, "SDO response command {c:#04x} (expected 0x60 or 0x80)")
            }
        }
    }
}
