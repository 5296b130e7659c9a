//! The start-up sequence: the SDO downloads that make the module fail safe by itself and
//! report on itself — analog output error value and mode, the error behaviour on a
//! communication error, the readback TPDO, its own heartbeat, the consumer heartbeat — in the
//! order to send them.

use super::{COB_TPDO2, CanOpenError, NodeId, OBJ_ANALOG_OUTPUT_16, SdoData, SdoDownload};

/// CiA 401 object: analog output error mode (UNSIGNED8; 1 = use the error value).
pub const OBJ_ANALOG_OUTPUT_ERROR_MODE: u16 = 0x6443;
/// CiA 401 object: analog output error value (INTEGER32 here).
pub const OBJ_ANALOG_OUTPUT_ERROR_VALUE: u16 = 0x6444;
/// CiA 301 object: consumer heartbeat time (UNSIGNED32: node id << 16 | time in ms).
pub const OBJ_CONSUMER_HEARTBEAT_TIME: u16 = 0x1016;
/// CiA 301 object: producer heartbeat time (UNSIGNED16, ms; 0 = off).
pub const OBJ_PRODUCER_HEARTBEAT_TIME: u16 = 0x1017;
/// CiA 301 object: error behaviour; sub 1 = what a communication error (heartbeat consumer
/// timeout, bus-off) does to the NMT state (UNSIGNED8, see [`COMM_ERROR_PRE_OPERATIONAL`]).
pub const OBJ_ERROR_BEHAVIOUR: u16 = 0x1029;
/// CiA 301 object: TPDO2 communication parameter (sub 1 COB-ID, sub 2 transmission type).
pub const OBJ_TPDO2_COMMUNICATION: u16 = 0x1801;
/// CiA 301 object: TPDO2 mapping parameter (sub 0 number of entries, sub 1.. entries).
pub const OBJ_TPDO2_MAPPING: u16 = 0x1A01;

/// 0x1029 sub 1 value: enter pre-operational on a communication error (the CiA 301
/// default): the module then ignores RPDOs until the master sends NMT start again.
pub const COMM_ERROR_PRE_OPERATIONAL: u8 = 0;
/// 0x1029 sub 1 value: no change of the NMT state on a communication error.
pub const COMM_ERROR_NO_CHANGE: u8 = 1;
/// 0x1029 sub 1 value: enter stopped on a communication error.
pub const COMM_ERROR_STOPPED: u8 = 2;
/// Bit 31 of a PDO COB-ID entry: the PDO is not valid (disabled).
pub const PDO_COB_ID_INVALID: u32 = 0x8000_0000;
/// TPDO transmission type 255: event-driven (here: one TPDO2 per RPDO2 applied).
pub const TRANSMISSION_EVENT_DRIVEN: u8 = 0xFF;

/// A PDO mapping entry: object index, subindex and length in bits.
pub fn mapping_entry(index: u16, subindex: u8, bits: u8) -> u32 {
    (u32::from(index) << 16) | (u32::from(subindex) << 8) | u32::from(bits)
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
    /// The module's own heartbeat producer period (0x1017), ms (≥ 1): the controller watches
    /// it.
    pub module_heartbeat_ms: u16,
    /// Map TPDO2 to the applied outputs (0x6411 sub 1..3) so the controller can compare
    /// them with what it sent.
    pub readback: bool,
    /// The DAC code for 0 V high voltage, per channel ([`crate::wire::calibration`]'s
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

/// Number of SDO downloads [`startup_sdos`] produces without the readback mapping.
pub const STARTUP_SDO_COUNT: usize = 9;
/// Number of SDO downloads of the readback mapping (TPDO2 disabled, mapped, enabled).
pub const READBACK_SDO_COUNT: usize = 8;

/// The start-up SDO downloads, in the order to send them (each must be acknowledged):
///
/// 1. 0x6444 sub 1..3 ← `zero_codes[i]` as INTEGER32 (analog output error value);
/// 2. 0x6443 sub 1..3 ← 1 as UNSIGNED8 (error mode: apply the error value), only after the
///    value is in place;
/// 3. 0x1029 sub 1 ← 0 (a communication error — the consumer heartbeat timing out — puts
///    the module in pre-operational: it ignores RPDOs until the master starts it again, so
///    a tripped module never resumes by itself);
/// 4. with `readback`: TPDO2 as the readback of the applied outputs — 0x1801 sub 1 ←
///    0x8000_0280 + node (disabled while mapping), 0x1A01 sub 0 ← 0, sub 1..3 ←
///    0x6411_0110, 0x6411_0210, 0x6411_0310, sub 0 ← 3, 0x1801 sub 2 ← 255 (event-driven:
///    one TPDO2 per RPDO2 applied), 0x1801 sub 1 ← 0x280 + node (enabled);
/// 5. 0x1017 ← `module_heartbeat_ms` as UNSIGNED16 (the module's own heartbeat, which the
///    controller consumes);
/// 6. 0x1016 sub 1 ← `controller << 16 | consumer_time_ms` as UNSIGNED32, last, so the
///    module enters its error state (outputs at the 0 V code) when the controller's
///    heartbeat stops.
///
/// # Errors
/// [`CanOpenError::InvalidHeartbeatPeriod`] if a period is 0 (a consumer time of 0 would
/// disable the module's watch, a producer time of 0 the module's heartbeat).
pub fn startup_sdos(cfg: &StartupConfig) -> Result<Vec<SdoDownload>, CanOpenError> {
    if cfg.heartbeat_period_ms == 0 || cfg.module_heartbeat_ms == 0 {
        return Err(CanOpenError::InvalidHeartbeatPeriod);
    }
    let sdo = |index, subindex, data| SdoDownload {
        node: cfg.module,
        index,
        subindex,
        data,
    };
    let mut list = Vec::with_capacity(STARTUP_SDO_COUNT + READBACK_SDO_COUNT);
    for (sub, zero) in (1u8..).zip(cfg.zero_codes) {
        list.push(sdo(OBJ_ANALOG_OUTPUT_ERROR_VALUE, sub, SdoData::i32(zero)));
    }
    for sub in 1..=3 {
        list.push(sdo(OBJ_ANALOG_OUTPUT_ERROR_MODE, sub, SdoData::u8(1)));
    }
    list.push(sdo(
        OBJ_ERROR_BEHAVIOUR,
        1,
        SdoData::u8(COMM_ERROR_PRE_OPERATIONAL),
    ));
    if cfg.readback {
        let cob = u32::from(cfg.module.cob(COB_TPDO2));
        list.push(sdo(
            OBJ_TPDO2_COMMUNICATION,
            1,
            SdoData::u32(PDO_COB_ID_INVALID | cob),
        ));
        list.push(sdo(OBJ_TPDO2_MAPPING, 0, SdoData::u8(0)));
        for sub in 1..=3 {
            let entry = mapping_entry(OBJ_ANALOG_OUTPUT_16, sub, 16);
            list.push(sdo(OBJ_TPDO2_MAPPING, sub, SdoData::u32(entry)));
        }
        list.push(sdo(OBJ_TPDO2_MAPPING, 0, SdoData::u8(3)));
        list.push(sdo(
            OBJ_TPDO2_COMMUNICATION,
            2,
            SdoData::u8(TRANSMISSION_EVENT_DRIVEN),
        ));
        list.push(sdo(OBJ_TPDO2_COMMUNICATION, 1, SdoData::u32(cob)));
    }
    list.push(sdo(
        OBJ_PRODUCER_HEARTBEAT_TIME,
        0,
        SdoData::u16(cfg.module_heartbeat_ms),
    ));
    let hb = (u32::from(cfg.controller.get()) << 16) | u32::from(cfg.consumer_time_ms());
    list.push(sdo(OBJ_CONSUMER_HEARTBEAT_TIME, 1, SdoData::u32(hb)));
    Ok(list)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::test_node as n;

    fn cfg(readback: bool) -> StartupConfig {
        StartupConfig {
            module: n(1),
            controller: n(0x7F),
            heartbeat_period_ms: 100,
            module_heartbeat_ms: 100,
            readback,
            zero_codes: [-8192, 0, 100],
        }
    }

    #[test]
    fn startup_list() {
        let list = startup_sdos(&cfg(false)).unwrap();
        assert_eq!(list.len(), STARTUP_SDO_COUNT);
        assert_eq!(list[0].index, 0x6444);
        assert_eq!(list[0].data, SdoData::i32(-8192));
        assert_eq!(list[0].encode().data()[0], 0x23);
        assert_eq!(list[3].index, 0x6443);
        assert_eq!(list[3].encode().data()[0], 0x2F);
        assert_eq!((list[6].index, list[6].subindex), (0x1029, 1));
        assert_eq!(list[6].data, SdoData::u8(0));
        assert_eq!((list[7].index, list[7].subindex), (0x1017, 0));
        assert_eq!(list[7].data, SdoData::u16(100));
        assert_eq!(list[8].index, 0x1016);
        assert_eq!(list[8].data.as_u32(), 0x007F_00C8);
        for bad in [
            StartupConfig {
                heartbeat_period_ms: 0,
                ..cfg(false)
            },
            StartupConfig {
                module_heartbeat_ms: 0,
                ..cfg(false)
            },
        ] {
            assert_eq!(
                startup_sdos(&bad),
                Err(CanOpenError::InvalidHeartbeatPeriod)
            );
        }
    }

    #[test]
    fn readback_mapping() {
        let list = startup_sdos(&cfg(true)).unwrap();
        assert_eq!(list.len(), STARTUP_SDO_COUNT + READBACK_SDO_COUNT);
        let objects: Vec<(u16, u8, u32)> = list
            .iter()
            .map(|s| (s.index, s.subindex, s.data.as_u32()))
            .collect();
        assert_eq!(
            objects[7..14],
            [
                (0x1801, 1, 0x8000_0281),
                (0x1A01, 0, 0),
                (0x1A01, 1, 0x6411_0110),
                (0x1A01, 2, 0x6411_0210),
                (0x1A01, 3, 0x6411_0310),
                (0x1A01, 0, 3),
                (0x1801, 2, 0xFF),
            ]
        );
        assert_eq!(objects[14], (0x1801, 1, 0x281));
        // The consumer heartbeat (which arms the module's watch) comes last.
        assert_eq!(objects.last().unwrap().0, 0x1016);
    }
}
