//! Emergency messages (CiA 301 EMCY, COB-ID 0x080 + node): an error code, the error
//! register and five manufacturer-specific bytes. The controller treats every EMCY but an
//! "error reset" (code 0x0000) as a trip of the module.

use super::{CanFrame, NodeId};

/// Base COB-ID of EMCY messages (0x080 + node; 0x080 itself is SYNC).
pub const COB_EMCY: u16 = 0x080;

/// EMCY error code: error reset or no error (sent when an error condition clears).
pub const EMCY_NO_ERROR: u16 = 0x0000;
/// EMCY error code: generic error.
pub const EMCY_GENERIC: u16 = 0x1000;
/// EMCY error code: life guard or heartbeat consumer error (the controller's heartbeat
/// stopped).
pub const EMCY_HEARTBEAT: u16 = 0x8130;
/// EMCY error code: recovered from bus-off.
pub const EMCY_BUS_OFF_RECOVERED: u16 = 0x8140;

/// One emergency message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Emcy {
    /// CiA 301 emergency error code (see [`emcy_code_description`]).
    pub code: u16,
    /// The producer's error register (object 0x1001).
    pub register: u8,
    /// Manufacturer-specific error field.
    pub data: [u8; 5],
}

impl Emcy {
    /// An emergency with `code` and `register`, no manufacturer data.
    pub fn new(code: u16, register: u8) -> Self {
        Self {
            code,
            register,
            data: [0; 5],
        }
    }

    /// Whether this EMCY reports an error (every code but "error reset / no error").
    pub fn is_error(&self) -> bool {
        self.code != EMCY_NO_ERROR
    }

    /// Parses the 8 data bytes: code (LE), register, manufacturer field.
    pub fn from_bytes(d: [u8; 8]) -> Self {
        Self {
            code: u16::from_le_bytes([d[0], d[1]]),
            register: d[2],
            data: [d[3], d[4], d[5], d[6], d[7]],
        }
    }

    /// The 8 data bytes.
    pub fn to_bytes(&self) -> [u8; 8] {
        let c = self.code.to_le_bytes();
        let m = self.data;
        [c[0], c[1], self.register, m[0], m[1], m[2], m[3], m[4]]
    }
}

/// EMCY frame from `node` (COB 0x080 + node, 8 bytes).
pub fn encode_emcy(node: NodeId, emcy: Emcy) -> CanFrame {
    CanFrame::from_parts(node.cob(COB_EMCY), emcy.to_bytes(), 8)
}

/// The CiA 301 emergency error code classes (Table 21 of CiA 301 v4.2): the text for `code`,
/// by its exact value where CiA 301 defines one, else by its class (high byte, then high
/// nibble).
pub fn emcy_code_description(code: u16) -> &'static str {
    match code {
        0x0000 => "error reset or no error",
        0x8110 => "CAN overrun (objects lost)",
        0x8120 => "CAN in error passive mode",
        0x8130 => "life guard error or heartbeat error",
        0x8140 => "recovered from bus off",
        0x8150 => "CAN-ID collision",
        0x8210 => "PDO not processed due to length error",
        0x8220 => "PDO length exceeded",
        0x8230 => "DAM MPDO not processed, destination object not available",
        0x8240 => "unexpected SYNC data length",
        0x8250 => "RPDO timeout",
        _ => match code >> 8 {
            0x10 => "generic error",
            0x20..=0x2F => "current",
            0x30..=0x3F => "voltage",
            0x40..=0x4F => "temperature",
            0x50 => "device hardware",
            0x60..=0x6F => "device software",
            0x70 => "additional modules",
            0x80 | 0x81 => "communication",
            0x82 => "protocol error",
            0x90 => "external error",
            0xF0 => "additional functions",
            0xFF => "device specific",
            _ => "unknown emergency error code",
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::test_node as n;
    use crate::wire::canopen::{CanOpenMessage, decode};

    #[test]
    fn emcy_bytes_and_decode() {
        let e = Emcy {
            code: EMCY_HEARTBEAT,
            register: 0x11,
            data: [1, 2, 3, 4, 5],
        };
        let f = encode_emcy(n(3), e);
        assert_eq!(f.id(), 0x083);
        assert_eq!(f.data(), &[0x30, 0x81, 0x11, 1, 2, 3, 4, 5]);
        assert_eq!(
            decode(&f),
            Ok(CanOpenMessage::Emcy {
                node: n(3),
                emcy: e
            })
        );
        assert!(e.is_error());
        assert!(!Emcy::new(EMCY_NO_ERROR, 0).is_error());
    }

    #[test]
    fn emcy_descriptions() {
        assert_eq!(
            emcy_code_description(0x8130),
            "life guard error or heartbeat error"
        );
        assert_eq!(emcy_code_description(0x1000), "generic error");
        assert_eq!(emcy_code_description(0x3110), "voltage");
        assert_eq!(emcy_code_description(0x5030), "device hardware");
        assert_eq!(emcy_code_description(0xFF42), "device specific");
        assert_eq!(
            emcy_code_description(0xA000),
            "unknown emergency error code"
        );
    }
}
