//! `[backend]` and its sub-tables: which D/A backend, its device settings and the
//! calibration of the D/A chain.

use serde::{Deserialize, Serialize};

use crate::backend::BackendKind;
use crate::wire::calibration::{Calibration, CalibrationError, ChannelCalibration, DacEncoding};

/// `[backend] on_trip`: what a run does when the far end trips (is, or may have been, at
/// 0 V by itself: docs/safety.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnTrip {
    /// Safe state, a `fault` event naming the trip, exit 1 (default).
    #[default]
    Stop,
    /// Safe state, re-run the backend's start-up, ramp in from 0 V over
    /// `waveform.ramp_in_s`, a `recovered` event; at most `backend.max_recoveries` times,
    /// then as `stop`.
    Recover,
}

/// Default of `[backend] max_recoveries`.
pub const DEFAULT_MAX_RECOVERIES: u32 = 3;
/// Largest `[backend] max_recoveries` accepted.
pub const MAX_RECOVERIES_LIMIT: u32 = 10_000;

fn default_max_recoveries() -> u32 {
    DEFAULT_MAX_RECOVERIES
}

fn default_true() -> bool {
    true
}

/// `[backend]`. After validation the subtable of the selected hardware kind is `Some`
/// (defaults filled in), and hardware kinds have a `calibration`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BackendConfig {
    /// The backend (default sim).
    pub kind: BackendKind,
    /// What a trip of the far end does (default stop).
    pub on_trip: OnTrip,
    /// With `on_trip = "recover"`: recoveries allowed in one run, 0..=10000 (default 3); the
    /// next trip stops the run.
    #[serde(default = "default_max_recoveries")]
    pub max_recoveries: u32,
    /// `[backend.can]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub can: Option<CanConfig>,
    /// `[backend.slcan]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slcan: Option<SlcanConfig>,
    /// `[backend.serial]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub serial: Option<SerialConfig>,
    /// `[backend.calibration]`: required by the hardware kinds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationConfig>,
}

impl Default for BackendConfig {
    fn default() -> Self {
        Self {
            kind: BackendKind::default(),
            on_trip: OnTrip::default(),
            max_recoveries: DEFAULT_MAX_RECOVERIES,
            can: None,
            slcan: None,
            serial: None,
            calibration: None,
        }
    }
}

/// The CANopen settings shared by `[backend.can]` and `[backend.slcan]` (same key names,
/// same defaults, same checks): the one definition of the keys `node_id`, `heartbeat_ms`
/// and `bitrate`, which [`canopen_table!`] declares in both tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanOpenSettings {
    /// Node id of the analog-output module, 1..=127.
    pub node_id: u8,
    /// Heartbeat producer time, ms, 1..=65535.
    pub heartbeat_ms: u32,
    /// CAN bit rate, bit/s, one of [`CAN_BITRATES`].
    pub bitrate: u32,
}

impl CanOpenSettings {
    /// The defaults of both tables: node 1, a 100 ms heartbeat, 500 kbit/s.
    pub const DEFAULT: Self = Self {
        node_id: 1,
        heartbeat_ms: 100,
        bitrate: 500_000,
    };
}

/// CAN bit rates accepted (those of the Lawicel `S0`..`S8` set).
pub const CAN_BITRATES: [u32; 9] = [
    10_000, 20_000, 50_000, 100_000, 125_000, 250_000, 500_000, 800_000, 1_000_000,
];

/// Declares a table that carries the CANopen keys: the struct with its fields in the order
/// written (the order of the keys when the config is written back), where `canopen node_id,`
/// (likewise `heartbeat_ms`, `bitrate`) stands for that key of [`CanOpenSettings`] with its
/// type and default; every other field is written `pub name: Type = default,`. Generates the
/// `Default` from those defaults and `canopen()`. Plain fields rather than
/// `#[serde(flatten)]`, which would lose `deny_unknown_fields`, the key named in a value's
/// error, and the field list the unknown-key check reads.
macro_rules! canopen_table {
    ($(#[$meta:meta])* pub struct $name:ident { $($body:tt)* }) => {
        canopen_table!(@field [$(#[$meta])* pub struct $name] [] [] $($body)*);
    };
    (@field $head:tt [$($fields:tt)*] [$($defaults:tt)*] canopen node_id, $($rest:tt)*) => {
        canopen_table!(@field $head
            [$($fields)* #[doc = "Node id, 1..=127 (default 1)."] pub node_id: u8,]
            [$($defaults)* node_id: CanOpenSettings::DEFAULT.node_id,]
            $($rest)*);
    };
    (@field $head:tt [$($fields:tt)*] [$($defaults:tt)*] canopen heartbeat_ms, $($rest:tt)*) => {
        canopen_table!(@field $head
            [$($fields)* #[doc = "Heartbeat period, ms, 1..=65535 (default 100)."]
             pub heartbeat_ms: u32,]
            [$($defaults)* heartbeat_ms: CanOpenSettings::DEFAULT.heartbeat_ms,]
            $($rest)*);
    };
    (@field $head:tt [$($fields:tt)*] [$($defaults:tt)*] canopen bitrate, $($rest:tt)*) => {
        canopen_table!(@field $head
            [$($fields)* #[doc = "CAN bit rate, bit/s, one of [`CAN_BITRATES`] (default \
                                  500 000; informational for SocketCAN)."]
             pub bitrate: u32,]
            [$($defaults)* bitrate: CanOpenSettings::DEFAULT.bitrate,]
            $($rest)*);
    };
    (@field $head:tt [$($fields:tt)*] [$($defaults:tt)*]
        $(#[$attr:meta])* pub $field:ident: $ty:ty = $default:expr, $($rest:tt)*) => {
        canopen_table!(@field $head
            [$($fields)* $(#[$attr])* pub $field: $ty,]
            [$($defaults)* $field: $default,]
            $($rest)*);
    };
    (@field [$(#[$meta:meta])* pub struct $name:ident] [$($fields:tt)*] [$($defaults:tt)*]) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $($fields)*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($defaults)* }
            }
        }

        impl $name {
            /// The shared CANopen settings.
            pub fn canopen(&self) -> CanOpenSettings {
                CanOpenSettings {
                    node_id: self.node_id,
                    heartbeat_ms: self.heartbeat_ms,
                    bitrate: self.bitrate,
                }
            }
        }
    };
}

canopen_table! {
    /// `[backend.can]`: SocketCAN.
    pub struct CanConfig {
        /// Interface name (default `can0`; `--port` overrides).
        pub interface: String = "can0".to_owned(),
        canopen node_id,
        canopen heartbeat_ms,
        /// Send SYNC frames (default false).
        pub sync: bool = false,
        canopen bitrate,
        /// Map the module's TPDO2 to the outputs it applied and compare with what was sent
        /// (default true; false for a module that cannot map 0x6411 into a TPDO).
        #[serde(default = "default_true")]
        pub readback: bool = true,
    }
}

canopen_table! {
    /// `[backend.slcan]`: serial-line CAN adapter.
    pub struct SlcanConfig {
        /// Serial device; `None` means it must come from `--port`.
        #[serde(skip_serializing_if = "Option::is_none")]
        pub port: Option<String> = None,
        /// Serial baud rate (default 115 200).
        pub baud: u32 = 115_200,
        canopen bitrate,
        canopen node_id,
        canopen heartbeat_ms,
        /// Map the module's TPDO2 to the outputs it applied and compare with what was sent
        /// (default true; false for a module that cannot map 0x6411 into a TPDO: then a frame
        /// corrupted on the serial line goes unnoticed, docs/safety.md).
        #[serde(default = "default_true")]
        pub readback: bool = true,
    }
}

/// `[backend.serial]`: the serial D/A bridge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SerialConfig {
    /// Serial device; `None` means it must come from `--port`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub port: Option<String>,
    /// Baud rate (default 115 200).
    pub baud: u32,
    /// Heartbeat period, ms (default 100).
    pub heartbeat_ms: u32,
}

impl Default for SerialConfig {
    fn default() -> Self {
        Self {
            port: None,
            baud: 115_200,
            heartbeat_ms: 100,
        }
    }
}

/// `[backend.calibration]`: high voltage ↔ amplifier input ↔ DAC code. No default gain: take
/// it from the amplifier's manual.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Amplifier gain per channel, output volts per input volt (finite, non-zero).
    pub gain_v_per_v: [f64; 3],
    /// Amplifier output offset per channel, volts (default 0).
    #[serde(default)]
    pub offset_v: [f64; 3],
    /// DAC resolution, bits, 1..=24.
    pub dac_bits: u8,
    /// Amplifier input volts at the lowest DAC code.
    pub dac_min_v: f64,
    /// Amplifier input volts at the highest DAC code (> `dac_min_v`).
    pub dac_max_v: f64,
}

/// The calibration of `[backend.calibration]`: the same DAC for the three channels, two's
/// complement codes (CANopen 0x6411 is INTEGER16; the serial bridge gets them
/// sign-extended).
///
/// # Errors
/// The first channel whose parameters the calibration refuses (e.g. more than 16 bits).
pub fn calibration_from(c: &CalibrationConfig) -> Result<Calibration, CalibrationError> {
    let ch = |i: usize| ChannelCalibration {
        amp_gain_v_per_v: c.gain_v_per_v[i],
        amp_offset_v: c.offset_v[i],
        dac_min_v: c.dac_min_v,
        dac_max_v: c.dac_max_v,
        dac_bits: c.dac_bits,
        encoding: DacEncoding::TwosComplement,
    };
    Calibration::new([ch(0), ch(1), ch(2)])
}

impl crate::config::Config {
    /// The calibration of `[backend.calibration]` restricted to the window the codes may stand
    /// for: the hard window ∩ `[limits]` (see [`Calibration::with_window`]). `None` without a
    /// `[backend.calibration]` table. Checked when the config is loaded, so a calibration
    /// whose 0 V code is not 0 V never reaches a backend.
    ///
    /// # Errors
    /// The calibration's own checks, then the window checks, naming the channel.
    pub fn windowed_calibration(&self) -> Option<Result<Calibration, CalibrationError>> {
        let c = self.backend.calibration.as_ref()?;
        let (lo, hi) = (
            self.limits.min_v.max(crate::actuation::HARD_MIN_V),
            self.limits.max_v.min(crate::actuation::HARD_MAX_V),
        );
        Some(calibration_from(c).and_then(|cal| cal.with_window(lo, hi)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tables declared by `canopen_table!` keep the keys, their order (as the config is
    /// written back into a log) and the defaults of the structs written out by hand.
    #[test]
    fn canopen_tables_keep_their_keys_order_and_defaults() {
        assert_eq!(
            toml::to_string(&CanConfig::default()).unwrap(),
            "interface = \"can0\"\nnode_id = 1\nheartbeat_ms = 100\nsync = false\n\
             bitrate = 500000\nreadback = true\n"
        );
        assert_eq!(
            toml::to_string(&SlcanConfig::default()).unwrap(),
            "baud = 115200\nbitrate = 500000\nnode_id = 1\nheartbeat_ms = 100\nreadback = true\n"
        );
        assert_eq!(
            crate::config::source::fields_of::<SlcanConfig>(),
            [
                "port",
                "baud",
                "bitrate",
                "node_id",
                "heartbeat_ms",
                "readback"
            ]
        );
        assert_eq!(
            SlcanConfig::default().canopen(),
            CanConfig::default().canopen()
        );
        assert_eq!(CanConfig::default().canopen(), CanOpenSettings::DEFAULT);
    }
}
