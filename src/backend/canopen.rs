//! CANopen codec (CiA 301 / CiA 401 subset) for the analog-output module behind the `can` and
//! `slcan` backends, and for `hil-sim`, which plays that module: one codec, both ends.
//!
//! Pure: no I/O, no allocation. Encoders return [`CanFrame`] values (a fixed 8-byte array);
//! [`decode`] classifies any frame and never panics.
//!
//! # Frames used
//!
//! | COB-ID          | what                          | data                                   |
//! |-----------------|-------------------------------|----------------------------------------|
//! | `0x000`         | NMT command                   | `[command, node]` (node 0 = all nodes) |
//! | `0x080`         | SYNC                          | empty (or a 1-byte counter)            |
//! | `0x180 + node`  | TPDO1: measured state (hil-sim) | θ u16, φ i16, w_A i16, LE (see [`FeedbackCodes`]) |
//! | `0x300 + node`  | RPDO2: object 0x6411 sub 1..3 | three INTEGER16, little-endian         |
//! | `0x580 + node`  | SDO server → client           | 8 bytes                                |
//! | `0x600 + node`  | SDO client → server           | 8 bytes                                |
//! | `0x700 + node`  | heartbeat                     | `[state]`                              |
//!
//! # Module mapping caveat
//!
//! RPDO2 here is 6 bytes: the module's RPDO2 mapping (object 0x1601) must hold exactly the
//! three entries 0x6411 sub 1..3. CiA 401 devices whose default mapping has four entries
//! expect 8 bytes and may reject a 6-byte PDO; such a module needs remapping (not done by
//! [`startup_sdos`]).
//!
//! # Start-up SDOs
//!
//! [`startup_sdos`] produces the expedited downloads that make the module fail safe by
//! itself: 0x6444 sub 1..3 (analog output error value, INTEGER32 = the DAC code for 0 V),
//! then 0x6443 sub 1..3 (analog output error mode, UNSIGNED8 = 1: apply the error value),
//! then 0x1016 sub 1 (consumer heartbeat time: the module watches the controller's heartbeat
//! and enters its error state when it stops).

use std::fmt;

/// Largest 11-bit (standard) CAN identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;

/// COB-ID of NMT commands.
pub const COB_NMT: u16 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u16 = 0x080;
/// Base COB-ID of TPDO1 (feedback sent by `hil-sim`).
pub const COB_TPDO1: u16 = 0x180;
/// Base COB-ID of RPDO2 (the three analog outputs).
pub const COB_RPDO2: u16 = 0x300;
/// Base COB-ID of SDO responses (server → client).
pub const COB_SDO_TX: u16 = 0x580;
/// Base COB-ID of SDO requests (client → server).
pub const COB_SDO_RX: u16 = 0x600;
/// Base COB-ID of heartbeat / boot-up messages.
pub const COB_HEARTBEAT: u16 = 0x700;

/// CiA 401 object: analog output, INTEGER16, sub 1..3 (our three channels).
pub const OBJ_ANALOG_OUTPUT_16: u16 = 0x6411;
/// CiA 401 object: analog output error mode (UNSIGNED8; 1 = use the error value).
pub const OBJ_ANALOG_OUTPUT_ERROR_MODE: u16 = 0x6443;
/// CiA 401 object: analog output error value (INTEGER32 here).
pub const OBJ_ANALOG_OUTPUT_ERROR_VALUE: u16 = 0x6444;
/// CiA 301 object: consumer heartbeat time (UNSIGNED32: node id << 16 | time in ms).
pub const OBJ_CONSUMER_HEARTBEAT_TIME: u16 = 0x1016;

/// SDO response command byte: expedited download acknowledged.
pub const SDO_DOWNLOAD_RESPONSE: u8 = 0x60;
/// SDO command byte: abort transfer (either direction).
pub const SDO_ABORT: u8 = 0x80;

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

impl CanOpenError {
    /// The backend error kind this failure maps to.
    pub fn kind(&self) -> super::ErrorKind {
        match self {
            CanOpenError::SdoAbort { .. }
            | CanOpenError::Protocol(_)
            | CanOpenError::WrongLength { .. }
            | CanOpenError::UnknownNmtCommand(_)
            | CanOpenError::UnknownNmtState(_) => super::ErrorKind::Protocol,
            _ => super::ErrorKind::Other,
        }
    }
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

/// Text for the common CiA 301 SDO abort codes (`"unknown abort code"` otherwise).
pub fn abort_code_description(code: u32) -> &'static str {
    match code {
        0x0503_0000 => "toggle bit not alternated",
        0x0504_0000 => "SDO protocol timed out",
        0x0504_0001 => "command specifier not valid or unknown",
        0x0504_0005 => "out of memory",
        0x0601_0000 => "unsupported access to an object",
        0x0601_0001 => "attempt to read a write-only object",
        0x0601_0002 => "attempt to write a read-only object",
        0x0602_0000 => "object does not exist in the object dictionary",
        0x0604_0041 => "object cannot be mapped to the PDO",
        0x0604_0043 => "general parameter incompatibility",
        0x0606_0000 => "access failed due to a hardware error",
        0x0607_0010 => "data type does not match, length of service parameter does not match",
        0x0607_0012 => "data type does not match, length of service parameter too high",
        0x0607_0013 => "data type does not match, length of service parameter too low",
        0x0609_0011 => "subindex does not exist",
        0x0609_0030 => "invalid value for parameter",
        0x0609_0031 => "value of parameter written too high",
        0x0609_0032 => "value of parameter written too low",
        0x0800_0000 => "general error",
        0x0800_0020 => "data cannot be transferred or stored to the application",
        0x0800_0021 => "data cannot be transferred because of local control",
        0x0800_0022 => "data cannot be transferred because of the present device state",
        _ => "unknown abort code",
    }
}

/// A classic CAN data frame with an 11-bit identifier and up to 8 data bytes.
///
/// Invariants (held by every constructor): `id <= 0x7FF`, `len <= 8`, and the bytes past
/// `len` are zero, so that equality compares only what is on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A frame with identifier `id` and payload `data`.
    ///
    /// # Errors
    /// [`CanOpenError::InvalidId`] if `id > 0x7FF`, [`CanOpenError::InvalidLength`] if
    /// `data.len() > 8`.
    pub fn new(id: u16, data: &[u8]) -> Result<Self, CanOpenError> {
        if id > MAX_STANDARD_ID {
            return Err(CanOpenError::InvalidId(id));
        }
        if data.len() > 8 {
            return Err(CanOpenError::InvalidLength(data.len()));
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Ok(Self {
            id,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// Internal constructor for identifiers and lengths already known to be valid.
    fn from_parts(id: u16, data: [u8; 8], len: u8) -> Self {
        debug_assert!(id <= MAX_STANDARD_ID && len <= 8);
        let mut data = data;
        for b in data.iter_mut().skip(len as usize) {
            *b = 0;
        }
        Self { id, len, data }
    }

    /// The 11-bit identifier.
    pub fn id(&self) -> u16 {
        self.id
    }

    /// The data length code (0..=8).
    pub fn len(&self) -> u8 {
        self.len
    }

    /// Whether the frame carries no data.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The data bytes actually carried (`len` of them).
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// All eight data bytes (zero past `len`).
    pub fn raw_data(&self) -> [u8; 8] {
        self.data
    }
}

/// A CANopen node id, 1..=127.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// Validates a node id.
    ///
    /// # Errors
    /// [`CanOpenError::InvalidNodeId`] unless `1 <= id <= 127`.
    pub fn new(id: u8) -> Result<Self, CanOpenError> {
        if (1..=127).contains(&id) {
            Ok(Self(id))
        } else {
            Err(CanOpenError::InvalidNodeId(id))
        }
    }

    /// The raw node id.
    pub fn get(self) -> u8 {
        self.0
    }

    fn cob(self, base: u16) -> u16 {
        base + u16::from(self.0)
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// NMT command specifiers (CiA 301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtCommand {
    /// 0x01: enter Operational.
    Start,
    /// 0x02: enter Stopped.
    Stop,
    /// 0x80: enter Pre-operational.
    EnterPreOperational,
    /// 0x81: reset the application.
    ResetNode,
    /// 0x82: reset communication.
    ResetCommunication,
}

impl NmtCommand {
    /// The command specifier byte.
    pub fn code(self) -> u8 {
        match self {
            NmtCommand::Start => 0x01,
            NmtCommand::Stop => 0x02,
            NmtCommand::EnterPreOperational => 0x80,
            NmtCommand::ResetNode => 0x81,
            NmtCommand::ResetCommunication => 0x82,
        }
    }

    /// Parses a command specifier byte.
    ///
    /// # Errors
    /// [`CanOpenError::UnknownNmtCommand`] for any other byte.
    pub fn from_code(code: u8) -> Result<Self, CanOpenError> {
        Ok(match code {
            0x01 => NmtCommand::Start,
            0x02 => NmtCommand::Stop,
            0x80 => NmtCommand::EnterPreOperational,
            0x81 => NmtCommand::ResetNode,
            0x82 => NmtCommand::ResetCommunication,
            other => return Err(CanOpenError::UnknownNmtCommand(other)),
        })
    }
}

/// NMT states as carried by heartbeat messages (CiA 301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// 0x00: boot-up message.
    BootUp,
    /// 0x04: Stopped.
    Stopped,
    /// 0x05: Operational.
    Operational,
    /// 0x7F: Pre-operational.
    PreOperational,
}

impl NmtState {
    /// The state byte.
    pub fn code(self) -> u8 {
        match self {
            NmtState::BootUp => 0x00,
            NmtState::Stopped => 0x04,
            NmtState::Operational => 0x05,
            NmtState::PreOperational => 0x7F,
        }
    }

    /// Parses a state byte.
    ///
    /// # Errors
    /// [`CanOpenError::UnknownNmtState`] for any other byte.
    pub fn from_code(code: u8) -> Result<Self, CanOpenError> {
        Ok(match code {
            0x00 => NmtState::BootUp,
            0x04 => NmtState::Stopped,
            0x05 => NmtState::Operational,
            0x7F => NmtState::PreOperational,
            other => return Err(CanOpenError::UnknownNmtState(other)),
        })
    }
}

/// NMT command frame (COB 0x000): `[command, node]`; `None` addresses all nodes (node 0).
pub fn encode_nmt(command: NmtCommand, target: Option<NodeId>) -> CanFrame {
    let node = target.map_or(0, NodeId::get);
    CanFrame::from_parts(COB_NMT, [command.code(), node, 0, 0, 0, 0, 0, 0], 2)
}

/// SYNC frame (COB 0x080, no data).
pub fn encode_sync() -> CanFrame {
    CanFrame::from_parts(COB_SYNC, [0; 8], 0)
}

/// Heartbeat producer frame (COB 0x700 + node, one state byte).
pub fn encode_heartbeat(node: NodeId, state: NmtState) -> CanFrame {
    CanFrame::from_parts(
        node.cob(COB_HEARTBEAT),
        [state.code(), 0, 0, 0, 0, 0, 0, 0],
        1,
    )
}

/// RPDO2 frame (COB 0x300 + node): object 0x6411 sub 1..3 as INTEGER16 little-endian.
pub fn encode_rpdo2(node: NodeId, codes: [i16; 3]) -> CanFrame {
    let mut d = [0u8; 8];
    for (i, c) in codes.iter().enumerate() {
        d[2 * i..2 * i + 2].copy_from_slice(&c.to_le_bytes());
    }
    CanFrame::from_parts(node.cob(COB_RPDO2), d, 6)
}

/// Data of an expedited SDO download: 1 to 4 bytes, little-endian as CiA 301 wants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoData {
    bytes: [u8; 4],
    len: u8,
}

impl SdoData {
    /// 1 to 4 raw bytes.
    ///
    /// # Errors
    /// [`CanOpenError::InvalidSdoSize`] unless `1 <= bytes.len() <= 4`.
    pub fn from_slice(bytes: &[u8]) -> Result<Self, CanOpenError> {
        if !(1..=4).contains(&bytes.len()) {
            return Err(CanOpenError::InvalidSdoSize(bytes.len()));
        }
        let mut b = [0u8; 4];
        b[..bytes.len()].copy_from_slice(bytes);
        Ok(Self {
            bytes: b,
            len: bytes.len() as u8,
        })
    }

    /// An UNSIGNED8.
    pub fn u8(v: u8) -> Self {
        Self {
            bytes: [v, 0, 0, 0],
            len: 1,
        }
    }

    /// An UNSIGNED16.
    pub fn u16(v: u16) -> Self {
        let b = v.to_le_bytes();
        Self {
            bytes: [b[0], b[1], 0, 0],
            len: 2,
        }
    }

    /// An INTEGER16.
    pub fn i16(v: i16) -> Self {
        Self::u16(v as u16)
    }

    /// An UNSIGNED32.
    pub fn u32(v: u32) -> Self {
        Self {
            bytes: v.to_le_bytes(),
            len: 4,
        }
    }

    /// An INTEGER32.
    pub fn i32(v: i32) -> Self {
        Self::u32(v as u32)
    }

    /// The bytes carried (1..=4).
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..self.len as usize]
    }

    /// The value as an unsigned little-endian integer (zero-extended).
    pub fn as_u32(&self) -> u32 {
        u32::from_le_bytes(self.bytes)
    }

    /// Number of bytes (1..=4).
    pub fn len(&self) -> u8 {
        self.len
    }

    /// Always false: an expedited payload has at least one byte.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The client command byte for this size: 0x2F, 0x2B, 0x27, 0x23 for 1, 2, 3, 4 bytes.
    pub fn download_command(&self) -> u8 {
        0x23 | ((4 - self.len) << 2)
    }
}

/// An expedited SDO download request (client → server, COB 0x600 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SdoDownload {
    /// Server node.
    pub node: NodeId,
    /// Object index.
    pub index: u16,
    /// Object subindex.
    pub subindex: u8,
    /// Value written.
    pub data: SdoData,
}

impl SdoDownload {
    /// The request frame: `[cmd, index lo, index hi, subindex, d0..d3]`, unused bytes 0.
    pub fn encode(&self) -> CanFrame {
        let i = self.index.to_le_bytes();
        let mut d = [
            self.data.download_command(),
            i[0],
            i[1],
            self.subindex,
            0,
            0,
            0,
            0,
        ];
        d[4..8].copy_from_slice(&self.data.bytes);
        CanFrame::from_parts(self.node.cob(COB_SDO_RX), d, 8)
    }

    /// Checks the server's answer to this request.
    ///
    /// # Errors
    /// [`CanOpenError::SdoAbort`] if the server aborted (0x80) this object;
    /// [`CanOpenError::Protocol`] for a wrong COB-ID, a mismatching object or any other
    /// command byte; [`CanOpenError::WrongLength`] if the frame is not 8 bytes.
    pub fn check_response(&self, frame: &CanFrame) -> Result<(), CanOpenError> {
        let expected = self.node.cob(COB_SDO_TX);
        if frame.id() != expected {
            return Err(CanOpenError::Protocol(ProtocolViolation::UnexpectedCobId {
                expected,
                got: frame.id(),
            }));
        }
        let response = decode_sdo_response(frame)?;
        let want = (self.index, self.subindex);
        match response {
            SdoResponse::DownloadAck { index, subindex } => {
                if (index, subindex) == want {
                    Ok(())
                } else {
                    Err(CanOpenError::Protocol(ProtocolViolation::ObjectMismatch {
                        expected: want,
                        got: (index, subindex),
                    }))
                }
            }
            SdoResponse::Abort {
                index,
                subindex,
                code,
            } => Err(CanOpenError::SdoAbort {
                index,
                subindex,
                code,
            }),
            SdoResponse::Other { command, .. } => Err(CanOpenError::Protocol(
                ProtocolViolation::UnexpectedCommand(command),
            )),
        }
    }
}

/// A request seen by an SDO server (COB 0x600 + node), as `hil-sim` decodes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// An expedited download with its size indicated (0x23/0x27/0x2B/0x2F).
    Download(SdoDownload),
    /// Any other client command (upload, segmented, abort...), kept raw so that the server
    /// can answer with an abort.
    Other {
        /// Command byte.
        command: u8,
        /// Object index.
        index: u16,
        /// Object subindex.
        subindex: u8,
        /// Bytes 4..8.
        data: [u8; 4],
    },
}

/// A response seen by an SDO client (COB 0x580 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// 0x60: download acknowledged.
    DownloadAck {
        /// Object index.
        index: u16,
        /// Object subindex.
        subindex: u8,
    },
    /// 0x80: transfer aborted.
    Abort {
        /// Object index.
        index: u16,
        /// Object subindex.
        subindex: u8,
        /// The 32-bit abort code.
        code: u32,
    },
    /// Any other command byte, kept raw.
    Other {
        /// Command byte.
        command: u8,
        /// Object index.
        index: u16,
        /// Object subindex.
        subindex: u8,
        /// Bytes 4..8.
        data: [u8; 4],
    },
}

impl SdoResponse {
    /// The response frame from `node` (COB 0x580 + node, 8 bytes, unused bytes 0).
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let (cmd, index, sub, data) = match *self {
            SdoResponse::DownloadAck { index, subindex } => {
                (SDO_DOWNLOAD_RESPONSE, index, subindex, [0; 4])
            }
            SdoResponse::Abort {
                index,
                subindex,
                code,
            } => (SDO_ABORT, index, subindex, code.to_le_bytes()),
            SdoResponse::Other {
                command,
                index,
                subindex,
                data,
            } => (command, index, subindex, data),
        };
        sdo_frame(node.cob(COB_SDO_TX), cmd, index, sub, data)
    }
}

fn sdo_frame(id: u16, cmd: u8, index: u16, sub: u8, data: [u8; 4]) -> CanFrame {
    let i = index.to_le_bytes();
    CanFrame::from_parts(
        id,
        [cmd, i[0], i[1], sub, data[0], data[1], data[2], data[3]],
        8,
    )
}

fn sdo_fields(frame: &CanFrame) -> Result<(u8, u16, u8, [u8; 4]), CanOpenError> {
    if frame.len() != 8 {
        return Err(CanOpenError::WrongLength {
            id: frame.id(),
            expected: 8,
            got: frame.len(),
        });
    }
    let d = frame.raw_data();
    Ok((
        d[0],
        u16::from_le_bytes([d[1], d[2]]),
        d[3],
        [d[4], d[5], d[6], d[7]],
    ))
}

/// Decodes the SDO part of a server response frame (the COB-ID is not checked).
///
/// # Errors
/// [`CanOpenError::WrongLength`] unless the frame has 8 bytes.
pub fn decode_sdo_response(frame: &CanFrame) -> Result<SdoResponse, CanOpenError> {
    let (command, index, subindex, data) = sdo_fields(frame)?;
    Ok(match command {
        SDO_DOWNLOAD_RESPONSE => SdoResponse::DownloadAck { index, subindex },
        SDO_ABORT => SdoResponse::Abort {
            index,
            subindex,
            code: u32::from_le_bytes(data),
        },
        command => SdoResponse::Other {
            command,
            index,
            subindex,
            data,
        },
    })
}

fn decode_sdo_request(node: NodeId, frame: &CanFrame) -> Result<SdoRequest, CanOpenError> {
    let (command, index, subindex, data) = sdo_fields(frame)?;
    // Expedited download with size indicated: ccs = 1 (bits 7..5 = 001), e = 1, s = 1,
    // bit 4 reserved 0. n = bits 3..2 = number of unused bytes.
    if command & 0xF3 == 0x23 {
        let n = usize::from((command >> 2) & 0x03);
        let len = 4 - n;
        let mut bytes = [0u8; 4];
        bytes[..len].copy_from_slice(&data[..len]);
        return Ok(SdoRequest::Download(SdoDownload {
            node,
            index,
            subindex,
            data: SdoData {
                bytes,
                len: len as u8,
            },
        }));
    }
    Ok(SdoRequest::Other {
        command,
        index,
        subindex,
        data,
    })
}

/// Resolution of the wrapped angle θ on the wire: one u16 is a full turn, 2π/65536 rad.
pub const THETA_RAD_PER_LSB: f64 = std::f64::consts::TAU / 65536.0;
/// Resolution of φ on the wire: 1e-4 rad per LSB (i16 covers ±3.2767 rad ⊃ (−π/2, π/2]).
pub const PHI_RAD_PER_LSB: f64 = 1e-4;
/// Resolution of w at point A on the wire: 1e-5 m = 10 µm per LSB (i16 covers ±0.32767 m).
pub const W_A_M_PER_LSB: f64 = 1e-5;

/// The measured shell state in SI units (what `/shell/measured` logs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// Wrapped angle θ, rad (any finite value is wrapped into [0, 2π) on encoding).
    pub theta_rad: f64,
    /// Axis angle φ, rad, nominally in (−π/2, π/2].
    pub phi_rad: f64,
    /// Displacement of point A, m.
    pub w_a_m: f64,
}

/// The measured state as carried on the wire (TPDO1 and the serial FEEDBACK frame).
///
/// Scaling (little-endian on the wire, 6 bytes):
/// - `theta_code` u16: θ wrapped into [0, 2π), 2π/65536 rad per LSB (≈ 95.9 µrad); the wrap
///   is exact, so there is no saturation.
/// - `phi_code` i16: φ in units of 1e-4 rad, saturating at ±3.2767 rad (never reached for
///   φ ∈ (−π/2, π/2]).
/// - `w_a_code` i16: w_A in units of 1e-5 m (10 µm), saturating at ±0.32767 m.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FeedbackCodes {
    /// θ, 2π/65536 rad per LSB.
    pub theta_code: u16,
    /// φ, 1e-4 rad per LSB.
    pub phi_code: i16,
    /// w_A, 1e-5 m per LSB.
    pub w_a_code: i16,
}

/// Result of quantising a [`Feedback`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct QuantisedFeedback {
    /// The wire codes.
    pub codes: FeedbackCodes,
    /// Whether φ or w_A had to be clamped to the i16 range.
    pub saturated: bool,
}

fn quantise_i16(v: f64, lsb: f64) -> (i16, bool) {
    let q = (v / lsb).round();
    if q > f64::from(i16::MAX) {
        (i16::MAX, true)
    } else if q < f64::from(i16::MIN) {
        (i16::MIN, true)
    } else {
        (q as i16, false)
    }
}

impl FeedbackCodes {
    /// Quantises a state, rounding to nearest and saturating φ and w_A.
    ///
    /// # Errors
    /// [`CanOpenError::NonFinite`] if any value is NaN or infinite.
    pub fn quantise(fb: &Feedback) -> Result<QuantisedFeedback, CanOpenError> {
        if !(fb.theta_rad.is_finite() && fb.phi_rad.is_finite() && fb.w_a_m.is_finite()) {
            return Err(CanOpenError::NonFinite);
        }
        let turns = fb.theta_rad.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
        // `turns` is in [0, 1]; 1.0 (rounding) and the round-up both wrap to 0.
        let theta_code = ((turns * 65536.0).round() as u32 & 0xFFFF) as u16;
        let (phi_code, s1) = quantise_i16(fb.phi_rad, PHI_RAD_PER_LSB);
        let (w_a_code, s2) = quantise_i16(fb.w_a_m, W_A_M_PER_LSB);
        Ok(QuantisedFeedback {
            codes: FeedbackCodes {
                theta_code,
                phi_code,
                w_a_code,
            },
            saturated: s1 || s2,
        })
    }

    /// Back to SI units: θ ∈ [0, 2π), φ and w_A at their resolution.
    pub fn to_feedback(&self) -> Feedback {
        Feedback {
            theta_rad: f64::from(self.theta_code) * THETA_RAD_PER_LSB,
            phi_rad: f64::from(self.phi_code) * PHI_RAD_PER_LSB,
            w_a_m: f64::from(self.w_a_code) * W_A_M_PER_LSB,
        }
    }

    /// The 6 wire bytes: θ, φ, w_A, each little-endian.
    pub fn to_bytes(&self) -> [u8; 6] {
        let t = self.theta_code.to_le_bytes();
        let p = self.phi_code.to_le_bytes();
        let w = self.w_a_code.to_le_bytes();
        [t[0], t[1], p[0], p[1], w[0], w[1]]
    }

    /// Parses the 6 wire bytes.
    pub fn from_bytes(b: [u8; 6]) -> Self {
        Self {
            theta_code: u16::from_le_bytes([b[0], b[1]]),
            phi_code: i16::from_le_bytes([b[2], b[3]]),
            w_a_code: i16::from_le_bytes([b[4], b[5]]),
        }
    }
}

/// Feedback TPDO1 frame (COB 0x180 + node, 6 bytes) as `hil-sim` sends it.
pub fn encode_tpdo1_feedback(node: NodeId, codes: FeedbackCodes) -> CanFrame {
    let b = codes.to_bytes();
    CanFrame::from_parts(
        node.cob(COB_TPDO1),
        [b[0], b[1], b[2], b[3], b[4], b[5], 0, 0],
        6,
    )
}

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
    /// Anything else (EMCY, other PDOs, node id 0 on node-addressed COB-IDs...).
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
/// Frames on COB-IDs this codec does not use are [`CanOpenMessage::Unknown`].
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

/// Settings for [`startup_sdos`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StartupConfig {
    /// The analog-output module.
    pub module: NodeId,
    /// The controller's own node id: the heartbeat the module must watch (0x700 + this).
    pub controller: NodeId,
    /// The controller's heartbeat producer period, ms (≥ 1).
    pub heartbeat_period_ms: u16,
    /// The DAC code for 0 V high voltage, per channel ([`super::calibration`]'s
    /// `zero_code`), written as the analog output error value.
    pub zero_codes: [i32; 3],
}

impl StartupConfig {
    /// The consumer heartbeat time the module is given: twice the producer period
    /// (saturating at 65535 ms), so that one late heartbeat does not trip it but two do.
    pub fn consumer_time_ms(&self) -> u16 {
        self.heartbeat_period_ms.saturating_mul(2)
    }
}

/// Number of SDO downloads [`startup_sdos`] produces.
pub const STARTUP_SDO_COUNT: usize = 7;

/// The start-up SDO downloads, in the order to send them (each must be acknowledged):
///
/// 1. 0x6444 sub 1..3 ← `zero_codes[i]` as INTEGER32 (analog output error value);
/// 2. 0x6443 sub 1..3 ← 1 as UNSIGNED8 (error mode: apply the error value), only after the
///    value is in place;
/// 3. 0x1016 sub 1 ← `controller << 16 | consumer_time_ms` as UNSIGNED32, so the module
///    enters its error state (outputs at the 0 V code) when the controller's heartbeat stops.
///
/// # Errors
/// [`CanOpenError::InvalidHeartbeatPeriod`] if the period is 0 (a consumer time of 0 would
/// disable the module's watch).
pub fn startup_sdos(cfg: &StartupConfig) -> Result<[SdoDownload; STARTUP_SDO_COUNT], CanOpenError> {
    if cfg.heartbeat_period_ms == 0 {
        return Err(CanOpenError::InvalidHeartbeatPeriod);
    }
    let sdo = |index, subindex, data| SdoDownload {
        node: cfg.module,
        index,
        subindex,
        data,
    };
    let hb = (u32::from(cfg.controller.get()) << 16) | u32::from(cfg.consumer_time_ms());
    Ok([
        sdo(
            OBJ_ANALOG_OUTPUT_ERROR_VALUE,
            1,
            SdoData::i32(cfg.zero_codes[0]),
        ),
        sdo(
            OBJ_ANALOG_OUTPUT_ERROR_VALUE,
            2,
            SdoData::i32(cfg.zero_codes[1]),
        ),
        sdo(
            OBJ_ANALOG_OUTPUT_ERROR_VALUE,
            3,
            SdoData::i32(cfg.zero_codes[2]),
        ),
        sdo(OBJ_ANALOG_OUTPUT_ERROR_MODE, 1, SdoData::u8(1)),
        sdo(OBJ_ANALOG_OUTPUT_ERROR_MODE, 2, SdoData::u8(1)),
        sdo(OBJ_ANALOG_OUTPUT_ERROR_MODE, 3, SdoData::u8(1)),
        sdo(OBJ_CONSUMER_HEARTBEAT_TIME, 1, SdoData::u32(hb)),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn frame_validation() {
        assert!(CanFrame::new(0x7FF, &[0; 8]).is_ok());
        assert_eq!(
            CanFrame::new(0x800, &[]),
            Err(CanOpenError::InvalidId(0x800))
        );
        assert_eq!(
            CanFrame::new(0x100, &[0; 9]),
            Err(CanOpenError::InvalidLength(9))
        );
        assert_eq!(NodeId::new(0), Err(CanOpenError::InvalidNodeId(0)));
        assert_eq!(NodeId::new(128), Err(CanOpenError::InvalidNodeId(128)));
    }

    #[test]
    fn nmt_sync_heartbeat_bytes() {
        let f = encode_nmt(NmtCommand::Start, Some(n(5)));
        assert_eq!((f.id(), f.data()), (0x000, &[0x01, 0x05][..]));
        let f = encode_nmt(NmtCommand::ResetNode, None);
        assert_eq!(f.data(), &[0x81, 0x00]);
        assert_eq!(encode_nmt(NmtCommand::Stop, None).data()[0], 0x02);
        assert_eq!(
            encode_nmt(NmtCommand::EnterPreOperational, None).data()[0],
            0x80
        );
        let s = encode_sync();
        assert_eq!((s.id(), s.len()), (0x080, 0));
        let h = encode_heartbeat(n(3), NmtState::Operational);
        assert_eq!((h.id(), h.data()), (0x703, &[0x05][..]));
        assert_eq!(
            encode_heartbeat(n(3), NmtState::PreOperational).data(),
            &[0x7F]
        );
        assert_eq!(encode_heartbeat(n(3), NmtState::Stopped).data(), &[0x04]);
    }

    #[test]
    fn rpdo2_layout() {
        let f = encode_rpdo2(n(1), [1, -1, 0x1234]);
        assert_eq!(f.id(), 0x301);
        assert_eq!(f.data(), &[0x01, 0x00, 0xFF, 0xFF, 0x34, 0x12]);
        assert_eq!(
            decode(&f),
            Ok(CanOpenMessage::Rpdo2 {
                node: n(1),
                codes: [1, -1, 0x1234]
            })
        );
    }

    #[test]
    fn sdo_download_commands() {
        let cases: [(SdoData, u8); 4] = [
            (SdoData::u32(0xDEAD_BEEF), 0x23),
            (SdoData::from_slice(&[1, 2, 3]).unwrap(), 0x27),
            (SdoData::u16(7), 0x2B),
            (SdoData::u8(1), 0x2F),
        ];
        for (data, cmd) in cases {
            let req = SdoDownload {
                node: n(2),
                index: 0x6443,
                subindex: 1,
                data,
            };
            let f = req.encode();
            assert_eq!(f.id(), 0x602);
            assert_eq!(f.len(), 8);
            assert_eq!(&f.data()[..4], &[cmd, 0x43, 0x64, 0x01]);
            assert_eq!(
                decode(&f),
                Ok(CanOpenMessage::SdoRequest {
                    node: n(2),
                    request: SdoRequest::Download(req)
                })
            );
        }
        assert_eq!(
            SdoData::from_slice(&[]),
            Err(CanOpenError::InvalidSdoSize(0))
        );
        assert_eq!(
            SdoData::from_slice(&[0; 5]),
            Err(CanOpenError::InvalidSdoSize(5))
        );
    }

    #[test]
    fn sdo_response_check() {
        let req = SdoDownload {
            node: n(4),
            index: 0x6444,
            subindex: 2,
            data: SdoData::i32(-5),
        };
        let ok = SdoResponse::DownloadAck {
            index: 0x6444,
            subindex: 2,
        }
        .encode(n(4));
        assert_eq!(ok.id(), 0x584);
        assert_eq!(req.check_response(&ok), Ok(()));

        let abort = SdoResponse::Abort {
            index: 0x6444,
            subindex: 2,
            code: 0x0609_0030,
        }
        .encode(n(4));
        assert_eq!(&abort.data()[4..], &[0x30, 0x00, 0x09, 0x06]);
        let err = req.check_response(&abort).unwrap_err();
        assert_eq!(
            err,
            CanOpenError::SdoAbort {
                index: 0x6444,
                subindex: 2,
                code: 0x0609_0030
            }
        );
        assert_eq!(err.kind(), super::super::ErrorKind::Protocol);
        assert!(err.to_string().contains("invalid value for parameter"));

        let wrong_obj = SdoResponse::DownloadAck {
            index: 0x6444,
            subindex: 3,
        }
        .encode(n(4));
        assert!(matches!(
            req.check_response(&wrong_obj),
            Err(CanOpenError::Protocol(
                ProtocolViolation::ObjectMismatch { .. }
            ))
        ));
        let other = CanFrame::new(0x584, &[0x43, 0x44, 0x64, 2, 0, 0, 0, 0]).unwrap();
        assert_eq!(
            req.check_response(&other),
            Err(CanOpenError::Protocol(
                ProtocolViolation::UnexpectedCommand(0x43)
            ))
        );
        let wrong_node = SdoResponse::DownloadAck {
            index: 0x6444,
            subindex: 2,
        }
        .encode(n(5));
        assert!(matches!(
            req.check_response(&wrong_node),
            Err(CanOpenError::Protocol(ProtocolViolation::UnexpectedCobId {
                expected: 0x584,
                got: 0x585
            }))
        ));
        let short = CanFrame::new(0x584, &[0x60, 0x44, 0x64, 2]).unwrap();
        assert!(matches!(
            req.check_response(&short),
            Err(CanOpenError::WrongLength { expected: 8, .. })
        ));
    }

    #[test]
    fn feedback_scaling_and_saturation() {
        let q = FeedbackCodes::quantise(&Feedback {
            theta_rad: std::f64::consts::PI,
            phi_rad: -std::f64::consts::FRAC_PI_2,
            w_a_m: 0.0123,
        })
        .unwrap();
        assert!(!q.saturated);
        assert_eq!(q.codes.theta_code, 32768);
        assert_eq!(q.codes.phi_code, -15708);
        assert_eq!(q.codes.w_a_code, 1230);
        // Unwrapped θ wraps; a value just below 2π rounds to 0 (not to 65536).
        let q = FeedbackCodes::quantise(&Feedback {
            theta_rad: -1e-9,
            phi_rad: 0.0,
            w_a_m: 1.0,
        })
        .unwrap();
        assert_eq!(q.codes.theta_code, 0);
        assert!(q.saturated);
        assert_eq!(q.codes.w_a_code, i16::MAX);
        assert_eq!(
            FeedbackCodes::quantise(&Feedback {
                theta_rad: f64::NAN,
                phi_rad: 0.0,
                w_a_m: 0.0
            }),
            Err(CanOpenError::NonFinite)
        );
        let f = encode_tpdo1_feedback(n(9), q.codes);
        assert_eq!(f.id(), 0x189);
        assert_eq!(
            decode(&f),
            Ok(CanOpenMessage::Tpdo1Feedback {
                node: n(9),
                codes: q.codes
            })
        );
    }

    #[test]
    fn startup_list() {
        let cfg = StartupConfig {
            module: n(1),
            controller: n(0x7F),
            heartbeat_period_ms: 100,
            zero_codes: [-8192, 0, 100],
        };
        let list = startup_sdos(&cfg).unwrap();
        assert_eq!(list[0].index, 0x6444);
        assert_eq!(list[0].data, SdoData::i32(-8192));
        assert_eq!(list[0].encode().data()[0], 0x23);
        assert_eq!(list[3].index, 0x6443);
        assert_eq!(list[3].encode().data()[0], 0x2F);
        assert_eq!(list[6].index, 0x1016);
        assert_eq!(list[6].data.as_u32(), 0x007F_00C8);
        assert_eq!(
            startup_sdos(&StartupConfig {
                heartbeat_period_ms: 0,
                ..cfg
            }),
            Err(CanOpenError::InvalidHeartbeatPeriod)
        );
    }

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
        // EMCY and node 0 on a PDO COB-ID are not ours.
        let emcy = CanFrame::new(0x081, &[0; 8]).unwrap();
        assert_eq!(decode(&emcy), Ok(CanOpenMessage::Unknown(emcy)));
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
