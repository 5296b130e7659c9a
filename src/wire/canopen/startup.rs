//! The start-up sequence: the SDO downloads that make the module fail safe by itself
//! (analog output error value and mode, consumer heartbeat), in the order to send them.

use super::{CanOpenError, NodeId, SdoData, SdoDownload};

/// CiA 401 object: analog output error mode (UNSIGNED8; 1 = use the error value).
pub const OBJ_ANALOG_OUTPUT_ERROR_MODE: u16 = 0x6443;
/// CiA 401 object: analog output error value (INTEGER32 here).
pub const OBJ_ANALOG_OUTPUT_ERROR_VALUE: u16 = 0x6444;
/// CiA 301 object: consumer heartbeat time (UNSIGNED32: node id << 16 | time in ms).
pub const OBJ_CONSUMER_HEARTBEAT_TIME: u16 = 0x1016;

/// Settings for [`startup_sdos`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StartupConfig {
    /// The analog-output module.
    pub module: NodeId,
    /// The controller's own node id: the heartbeat the module must watch (0x700 + this).
    pub controller: NodeId,
    /// The controller's heartbeat producer period, ms (≥ 1).
    pub heartbeat_period_ms: u16,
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
    use crate::wire::canopen::test_node as n;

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
}
