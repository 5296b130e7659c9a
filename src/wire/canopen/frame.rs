//! Frames and COB-IDs: the classic CAN frame the codec works on, the node id, and the
//! COB-IDs of the services this codec uses.

use std::fmt;

use super::CanOpenError;

/// Largest 11-bit (standard) CAN identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;

/// COB-ID of NMT commands.
pub const COB_NMT: u16 = 0x000;
/// COB-ID of SYNC.
pub const COB_SYNC: u16 = 0x080;
/// Base COB-ID of TPDO1 (feedback sent by `hil-sim`).
pub const COB_TPDO1: u16 = 0x180;
/// Base COB-ID of TPDO2 (the module's readback of the outputs it applied, when mapped).
pub const COB_TPDO2: u16 = 0x280;
/// Base COB-ID of RPDO2 (the three analog outputs).
pub const COB_RPDO2: u16 = 0x300;
/// Base COB-ID of SDO responses (server → client).
pub const COB_SDO_TX: u16 = 0x580;
/// Base COB-ID of SDO requests (client → server).
pub const COB_SDO_RX: u16 = 0x600;
/// Base COB-ID of heartbeat / boot-up messages.
pub const COB_HEARTBEAT: u16 = 0x700;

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
    pub(super) fn from_parts(id: u16, data: [u8; 8], len: u8) -> Self {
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

    /// The COB-ID `base + node` of a node-addressed service.
    pub fn cob(self, base: u16) -> u16 {
        base + u16::from(self.0)
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
