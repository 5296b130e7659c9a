//! Service data objects: expedited SDO downloads (client → server, COB-ID 0x600 + node),
//! the server's responses (0x580 + node) and the CiA 301 abort codes.

use super::{COB_SDO_RX, COB_SDO_TX, CanFrame, CanOpenError, NodeId, ProtocolViolation};

/// SDO response command byte: expedited download acknowledged.
pub const SDO_DOWNLOAD_RESPONSE: u8 = 0x60;
/// SDO command byte: abort transfer (either direction).
pub const SDO_ABORT: u8 = 0x80;

/// The SDO abort codes of CiA 301 (v4.2, table 22) and their meaning.
pub const SDO_ABORT_CODES: [(u32, &str); 31] = [
    (0x0503_0000, "toggle bit not alternated"),
    (0x0504_0000, "SDO protocol timed out"),
    (0x0504_0001, "command specifier not valid or unknown"),
    (0x0504_0002, "invalid block size (block mode only)"),
    (0x0504_0003, "invalid sequence number (block mode only)"),
    (0x0504_0004, "CRC error (block mode only)"),
    (0x0504_0005, "out of memory"),
    (0x0601_0000, "unsupported access to an object"),
    (0x0601_0001, "attempt to read a write-only object"),
    (0x0601_0002, "attempt to write a read-only object"),
    (
        0x0602_0000,
        "object does not exist in the object dictionary",
    ),
    (0x0604_0041, "object cannot be mapped to the PDO"),
    (
        0x0604_0042,
        "the number and length of the objects to be mapped would exceed the PDO length",
    ),
    (0x0604_0043, "general parameter incompatibility"),
    (
        0x0604_0047,
        "general internal incompatibility in the device",
    ),
    (0x0606_0000, "access failed due to a hardware error"),
    (
        0x0607_0010,
        "data type does not match, length of service parameter does not match",
    ),
    (
        0x0607_0012,
        "data type does not match, length of service parameter too high",
    ),
    (
        0x0607_0013,
        "data type does not match, length of service parameter too low",
    ),
    (0x0609_0011, "subindex does not exist"),
    (0x0609_0030, "invalid value for parameter"),
    (0x0609_0031, "value of parameter written too high"),
    (0x0609_0032, "value of parameter written too low"),
    (0x0609_0036, "maximum value is less than minimum value"),
    (0x060A_0023, "resource not available: SDO connection"),
    (0x0800_0000, "general error"),
    (
        0x0800_0020,
        "data cannot be transferred or stored to the application",
    ),
    (
        0x0800_0021,
        "data cannot be transferred because of local control",
    ),
    (
        0x0800_0022,
        "data cannot be transferred because of the present device state",
    ),
    (
        0x0800_0023,
        "object dictionary dynamic generation failed or no object dictionary is present",
    ),
    (0x0800_0024, "no data available"),
];

/// The meaning of a CiA 301 SDO abort code ([`SDO_ABORT_CODES`]; `"unknown abort code"`
/// otherwise).
pub fn abort_code_description(code: u32) -> &'static str {
    SDO_ABORT_CODES
        .iter()
        .find(|(c, _)| *c == code)
        .map_or("unknown abort code", |(_, text)| text)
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

pub(super) fn sdo_frame(id: u16, cmd: u8, index: u16, sub: u8, data: [u8; 4]) -> CanFrame {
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

pub(super) fn decode_sdo_request(
    node: NodeId,
    frame: &CanFrame,
) -> Result<SdoRequest, CanOpenError> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::test_node as n;
    use crate::wire::canopen::{CanOpenMessage, decode};

    #[test]
    fn abort_code_table() {
        assert_eq!(
            abort_code_description(0x0604_0041),
            "object cannot be mapped to the PDO"
        );
        assert_eq!(abort_code_description(0x0800_0024), "no data available");
        assert_eq!(abort_code_description(0x1234_5678), "unknown abort code");
        // Sorted and unique: every code has one meaning.
        assert!(SDO_ABORT_CODES.windows(2).all(|w| w[0].0 < w[1].0));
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
}
