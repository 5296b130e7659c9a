//! The object dictionary the CiA 401 module of [`CanOpenNode`] answers SDO uploads (reads)
//! from, its supervision and readback objects (0x1017, 0x1029, 0x1801, 0x1A01, written by
//! the master) included, as described by `config/precess-cia401.eds` (one source of truth
//! for the values is this file; `tests/it/canopen_peer.rs` reads the EDS and this dictionary
//! against each other through a third-party CANopen master).
//!
//! Only expedited uploads (≤ 4 bytes) exist here: every object is at most an UNSIGNED32.

use super::canopen_node::CanOpenNode;
use crate::wire::canopen::{
    COB_RPDO2, COB_TPDO1, OBJ_ANALOG_OUTPUT_16, OBJ_ANALOG_OUTPUT_ERROR_MODE,
    OBJ_ANALOG_OUTPUT_ERROR_VALUE, OBJ_CONSUMER_HEARTBEAT_TIME, OBJ_ERROR_BEHAVIOUR,
    OBJ_PRODUCER_HEARTBEAT_TIME, OBJ_TPDO2_COMMUNICATION, OBJ_TPDO2_MAPPING, SdoData,
};

/// 0x1000 device type: CiA 401 (0x0191) with analog outputs (bit 3 of the additional
/// information, i.e. bit 19).
pub const DEVICE_TYPE: u32 = 0x0008_0191;
/// 0x1018 sub 1 vendor-ID: 0, no CiA-assigned vendor (a simulation; a real module reports
/// its manufacturer's).
pub const VENDOR_ID: u32 = 0x0000_0000;
/// 0x1018 sub 2 product code: ASCII "PCS1" (precess CiA 401 simulation).
pub const PRODUCT_CODE: u32 = 0x5043_5331;
/// 0x1018 sub 3 revision number: major 1, minor 0.
pub const REVISION_NUMBER: u32 = 0x0001_0000;
/// 0x1018 sub 4 serial number.
pub const SERIAL_NUMBER: u32 = 0x0000_0001;

/// 0x1001 error register.
pub const OBJ_ERROR_REGISTER: u16 = 0x1001;
/// 0x1000 device type.
pub const OBJ_DEVICE_TYPE: u16 = 0x1000;
/// 0x1018 identity object.
pub const OBJ_IDENTITY: u16 = 0x1018;
/// 0x1401 RPDO2 communication parameters.
pub const OBJ_RPDO2_COMM: u16 = 0x1401;
/// 0x1601 RPDO2 mapping.
pub const OBJ_RPDO2_MAPPING: u16 = 0x1601;
/// 0x1800 TPDO1 communication parameters.
pub const OBJ_TPDO1_COMM: u16 = 0x1800;
/// 0x1A00 TPDO1 mapping.
pub const OBJ_TPDO1_MAPPING: u16 = 0x1A00;
/// 0x2001 measured state (manufacturer-specific): θ UNSIGNED16, φ INTEGER16, w_A INTEGER16,
/// mapped into TPDO1 only (see [`FeedbackCodes`](crate::wire::canopen::FeedbackCodes)).
pub const OBJ_MEASURED_STATE: u16 = 0x2001;

/// SDO abort: object does not exist.
const ABORT_NO_OBJECT: u32 = 0x0602_0000;
/// SDO abort: subindex does not exist.
const ABORT_NO_SUBINDEX: u32 = 0x0609_0011;
/// SDO abort: unsupported access (0x2001 is PDO-only).
const ABORT_UNSUPPORTED: u32 = 0x0601_0000;

/// A PDO mapping entry: object, subindex, length in bits.
const fn mapping(index: u16, subindex: u8, bits: u8) -> u32 {
    ((index as u32) << 16) | ((subindex as u32) << 8) | bits as u32
}

/// The value of object `index` sub `subindex` of `node`, or the SDO abort code.
pub fn upload(node: &CanOpenNode, index: u16, subindex: u8) -> Result<SdoData, u32> {
    let id = u32::from(node.node().get());
    let channel = |s: u8| usize::from(s) - 1;
    let array3 = |s: u8, f: &dyn Fn(usize) -> SdoData| match s {
        0 => Ok(SdoData::u8(3)),
        1..=3 => Ok(f(channel(s))),
        _ => Err(ABORT_NO_SUBINDEX),
    };
    match index {
        OBJ_DEVICE_TYPE if subindex == 0 => Ok(SdoData::u32(DEVICE_TYPE)),
        // Generic + communication error while the heartbeat watch has tripped (what its
        // EMCY reported), else none.
        OBJ_ERROR_REGISTER if subindex == 0 => Ok(SdoData::u8(if node.is_tripped() {
            super::canopen_node::EMCY_REGISTER_COMMUNICATION
        } else {
            0
        })),
        OBJ_DEVICE_TYPE | OBJ_ERROR_REGISTER => Err(ABORT_NO_SUBINDEX),
        OBJ_IDENTITY => match subindex {
            0 => Ok(SdoData::u8(4)),
            1 => Ok(SdoData::u32(VENDOR_ID)),
            2 => Ok(SdoData::u32(PRODUCT_CODE)),
            3 => Ok(SdoData::u32(REVISION_NUMBER)),
            4 => Ok(SdoData::u32(SERIAL_NUMBER)),
            _ => Err(ABORT_NO_SUBINDEX),
        },
        OBJ_CONSUMER_HEARTBEAT_TIME => match subindex {
            0 => Ok(SdoData::u8(1)),
            1 => Ok(SdoData::u32(
                node.consumer_heartbeat()
                    .map_or(0, |(p, ms)| (u32::from(p) << 16) | u32::from(ms)),
            )),
            _ => Err(ABORT_NO_SUBINDEX),
        },
        OBJ_PRODUCER_HEARTBEAT_TIME if subindex == 0 => {
            Ok(SdoData::u16(node.producer_heartbeat_ms()))
        }
        OBJ_PRODUCER_HEARTBEAT_TIME => Err(ABORT_NO_SUBINDEX),
        OBJ_ERROR_BEHAVIOUR => match subindex {
            0 => Ok(SdoData::u8(1)),
            1 => Ok(SdoData::u8(node.error_behaviour())),
            _ => Err(ABORT_NO_SUBINDEX),
        },
        // TPDO2, the readback of the applied outputs: configured by the master (disabled,
        // nothing mapped, at power-on).
        OBJ_TPDO2_COMMUNICATION => {
            let (cob_id, transmission_type) = node.tpdo2_communication();
            match subindex {
                0 => Ok(SdoData::u8(2)),
                1 => Ok(SdoData::u32(cob_id)),
                2 => Ok(SdoData::u8(transmission_type)),
                _ => Err(ABORT_NO_SUBINDEX),
            }
        }
        OBJ_TPDO2_MAPPING => {
            let (count, map) = node.tpdo2_mapping();
            match subindex {
                0 => Ok(SdoData::u8(count)),
                1..=3 => Ok(SdoData::u32(map[usize::from(subindex) - 1])),
                _ => Err(ABORT_NO_SUBINDEX),
            }
        }
        OBJ_RPDO2_COMM | OBJ_TPDO1_COMM => {
            let base = if index == OBJ_RPDO2_COMM {
                COB_RPDO2
            } else {
                COB_TPDO1
            };
            match subindex {
                0 => Ok(SdoData::u8(2)),
                1 => Ok(SdoData::u32(u32::from(base) + id)),
                // Asynchronous, event-driven (manufacturer-specific 0xFE for the TPDO,
                // device-profile 0xFF for the RPDO).
                2 => Ok(SdoData::u8(if index == OBJ_RPDO2_COMM {
                    0xFF
                } else {
                    0xFE
                })),
                _ => Err(ABORT_NO_SUBINDEX),
            }
        }
        OBJ_RPDO2_MAPPING => array3(subindex, &|c| {
            SdoData::u32(mapping(OBJ_ANALOG_OUTPUT_16, c as u8 + 1, 16))
        }),
        OBJ_TPDO1_MAPPING => array3(subindex, &|c| {
            SdoData::u32(mapping(OBJ_MEASURED_STATE, c as u8 + 1, 16))
        }),
        OBJ_ANALOG_OUTPUT_16 => array3(subindex, &|c| SdoData::i16(node.codes()[c] as i16)),
        OBJ_ANALOG_OUTPUT_ERROR_MODE => array3(subindex, &|c| SdoData::u8(node.error_mode()[c])),
        OBJ_ANALOG_OUTPUT_ERROR_VALUE => array3(subindex, &|c| SdoData::i32(node.error_value()[c])),
        OBJ_MEASURED_STATE => match subindex {
            0 => Ok(SdoData::u8(3)),
            1..=3 => Err(ABORT_UNSUPPORTED),
            _ => Err(ABORT_NO_SUBINDEX),
        },
        _ => Err(ABORT_NO_OBJECT),
    }
}

/// The expedited upload response command byte for `data`: 0x43, 0x47, 0x4B, 0x4F for 4, 3,
/// 2, 1 bytes (scs = 2, n = unused bytes, e = 1, s = 1).
pub fn upload_command(data: &SdoData) -> u8 {
    0x43 | ((4 - data.len()) << 2)
}

/// Whether an SDO client command byte initiates an upload (ccs = 2).
pub fn is_upload_request(command: u8) -> bool {
    command & 0xE0 == 0x40
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::{NodeId, SdoResponse, decode_sdo_response};
    use crate::wire::peer::test_calibration as cal;

    fn read(n: &mut CanOpenNode, index: u16, subindex: u8) -> SdoResponse {
        let i = index.to_le_bytes();
        let frame = crate::wire::canopen::CanFrame::new(
            0x600 + u16::from(n.node().get()),
            &[0x40, i[0], i[1], subindex, 0, 0, 0, 0],
        )
        .unwrap();
        let step = n.on_frame(&frame, 0).unwrap();
        decode_sdo_response(&step.reply.unwrap()).unwrap()
    }

    #[test]
    fn error_register_shows_a_communication_error_while_tripped() {
        use crate::wire::canopen::{NmtState, SdoDownload, encode_heartbeat};
        const MS: u64 = 1_000_000;
        let mut n = CanOpenNode::new(NodeId::new(5).unwrap(), cal());
        let byte = |r: SdoResponse| match r {
            SdoResponse::Other { data, .. } => data[0],
            other => panic!("{other:?}"),
        };
        assert_eq!(byte(read(&mut n, 0x1001, 0)), 0);
        // Consumer heartbeat: producer 127, 200 ms.
        let d = SdoDownload {
            node: n.node(),
            index: 0x1016,
            subindex: 1,
            data: SdoData::u32((127 << 16) | 200),
        };
        n.on_frame(&d.encode(), 0).unwrap();
        let hb = encode_heartbeat(NodeId::new(127).unwrap(), NmtState::Operational);
        n.on_frame(&hb, 0).unwrap();
        n.poll(300 * MS);
        assert!(n.is_tripped());
        assert_eq!(byte(read(&mut n, 0x1001, 0)), 0x11);
        n.on_frame(&hb, 310 * MS).unwrap();
        assert!(!n.is_tripped());
        assert_eq!(byte(read(&mut n, 0x1001, 0)), 0);
    }

    #[test]
    fn identity_device_type_and_mappings_are_readable() {
        let mut n = CanOpenNode::new(NodeId::new(5).unwrap(), cal());
        let value = |r: SdoResponse| match r {
            SdoResponse::Other {
                command,
                data,
                index,
                ..
            } => (command, u32::from_le_bytes(data), index),
            other => panic!("{other:?}"),
        };
        assert_eq!(value(read(&mut n, 0x1000, 0)), (0x43, DEVICE_TYPE, 0x1000));
        assert_eq!(value(read(&mut n, 0x1018, 0)).0, 0x4F);
        assert_eq!(value(read(&mut n, 0x1018, 2)).1, PRODUCT_CODE);
        assert_eq!(value(read(&mut n, 0x1401, 1)).1, 0x305);
        assert_eq!(value(read(&mut n, 0x1800, 1)).1, 0x185);
        assert_eq!(value(read(&mut n, 0x1601, 2)).1, 0x6411_0210);
        assert_eq!(value(read(&mut n, 0x6443, 0)).1, 3);
        assert_eq!(value(read(&mut n, 0x6411, 1)).0, 0x4B);
        assert!(matches!(
            read(&mut n, 0x6443, 4),
            SdoResponse::Abort {
                code: ABORT_NO_SUBINDEX,
                ..
            }
        ));
        assert!(matches!(
            read(&mut n, 0x2345, 0),
            SdoResponse::Abort {
                code: ABORT_NO_OBJECT,
                ..
            }
        ));
        // Writes still work as before, and read back.
        let d = crate::wire::canopen::SdoDownload {
            node: n.node(),
            index: 0x6444,
            subindex: 2,
            data: SdoData::i32(-7),
        };
        n.on_frame(&d.encode(), 0).unwrap();
        assert_eq!(value(read(&mut n, 0x6444, 2)).1 as i32, -7);
        assert!(is_upload_request(0x40) && !is_upload_request(0x23));
        // The supervision and readback objects read back what was written.
        assert_eq!(value(read(&mut n, 0x1017, 0)).1 & 0xFFFF, 0);
        assert_eq!(
            value(read(&mut n, 0x1029, 1)).1 & 0xFF,
            0,
            "pre-operational"
        );
        assert_eq!(
            value(read(&mut n, 0x1801, 1)).1,
            0x8000_0285,
            "invalid at power-on"
        );
        assert_eq!(value(read(&mut n, 0x1A01, 0)).1 & 0xFF, 0);
        for (index, subindex, data) in [
            (0x1017, 0, SdoData::u16(100)),
            (0x1029, 1, SdoData::u8(2)),
            (0x1A01, 1, SdoData::u32(0x6411_0110)),
            (0x1A01, 0, SdoData::u8(1)),
        ] {
            let d = crate::wire::canopen::SdoDownload {
                node: n.node(),
                index,
                subindex,
                data,
            };
            n.on_frame(&d.encode(), 0).unwrap();
        }
        assert_eq!(value(read(&mut n, 0x1017, 0)), (0x4B, 100, 0x1017));
        assert_eq!(value(read(&mut n, 0x1029, 1)).1 & 0xFF, 2);
        assert_eq!(value(read(&mut n, 0x1A01, 0)).1 & 0xFF, 1);
        assert_eq!(value(read(&mut n, 0x1A01, 1)).1, 0x6411_0110);
        assert!(matches!(
            read(&mut n, 0x1A01, 4),
            SdoResponse::Abort {
                code: ABORT_NO_SUBINDEX,
                ..
            }
        ));
    }
}
