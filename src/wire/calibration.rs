//! Calibration of the D/A chain, per channel: high voltage (amplifier output) ↔ amplifier
//! input volts ↔ DAC code.
//!
//! - Amplifier: `hv = gain · v_in + offset` (gain in V/V, offset in V). No figure is built
//!   in: gain and offset come from the configuration, which takes them from the amplifier's
//!   manual (or a bench measurement).
//! - DAC: `bits` wide, output range `[dac_min_v, dac_max_v]`, ideal-DAC convention of most
//!   datasheets: the lowest code gives `dac_min_v`, each code adds one LSB =
//!   `(dac_max_v − dac_min_v) / 2^bits`, so the highest code gives `dac_max_v − 1 LSB`
//!   (a symmetric bipolar DAC then outputs exactly 0 V at code 0, two's complement).
//!   Codes are two's complement (`[−2^(bits−1), 2^(bits−1) − 1]`; INTEGER16 for CANopen
//!   0x6411 with `bits = 16`) or offset binary (`[0, 2^bits − 1]`).
//! - Rounding: to the nearest code (halves away from zero), then clamped into the code range;
//!   a clamped result is flagged `saturated`.
//! - Window ([`Calibration::with_window`]): the high-voltage interval the codes may stand
//!   for (the amplifier's hard window ∩ `[limits]`). Checked once: the code nearest 0 V
//!   must stand for a voltage within half a step of 0 V and inside the window (else the
//!   "safe state" would not be safe). Then every conversion rounds toward the inside at the
//!   edges: a code never stands for a voltage outside the window.
//!
//! Pure: no I/O, no allocation.

use serde::Serialize;

/// How codes map onto the DAC's range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DacEncoding {
    /// Signed codes `[−2^(bits−1), 2^(bits−1) − 1]`, the lowest giving `dac_min_v`.
    TwosComplement,
    /// Unsigned codes `[0, 2^bits − 1]`, 0 giving `dac_min_v`.
    OffsetBinary,
}

/// One of the three channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// Channel 1 (actuator pair 1).
    C1,
    /// Channel 2.
    C2,
    /// Channel 3.
    C3,
}

impl Channel {
    /// All channels in order.
    pub const ALL: [Channel; 3] = [Channel::C1, Channel::C2, Channel::C3];

    /// Zero-based index.
    pub fn index(self) -> usize {
        match self {
            Channel::C1 => 0,
            Channel::C2 => 1,
            Channel::C3 => 2,
        }
    }
}

/// Calibration parameters of one channel (unvalidated; see [`Calibration::new`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelCalibration {
    /// Amplifier gain, output volts per input volt (from the amplifier's manual).
    pub amp_gain_v_per_v: f64,
    /// Amplifier output offset, volts (output for 0 V input).
    pub amp_offset_v: f64,
    /// DAC output for the lowest code, volts.
    pub dac_min_v: f64,
    /// DAC full-scale end of the range, volts (reached one LSB below, see module docs).
    pub dac_max_v: f64,
    /// DAC resolution, 1..=16 bits.
    pub dac_bits: u8,
    /// Code convention.
    pub encoding: DacEncoding,
}

/// Why a calibration was refused; each names the channel (1-based) and the bad value.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// Gain zero or not finite.
    #[error("channel {channel}: amp_gain_v_per_v = {value} must be finite and non-zero")]
    Gain {
        /// Channel, 1-based.
        channel: u8,
        /// The value.
        value: f64,
    },
    /// Offset not finite.
    #[error("channel {channel}: amp_offset_v = {value} must be finite")]
    Offset {
        /// Channel, 1-based.
        channel: u8,
        /// The value.
        value: f64,
    },
    /// DAC range not finite, empty, or with an LSB too small to represent.
    #[error("channel {channel}: DAC range [{min}, {max}] V must be finite with min < max")]
    DacRange {
        /// Channel, 1-based.
        channel: u8,
        /// `dac_min_v`.
        min: f64,
        /// `dac_max_v`.
        max: f64,
    },
    /// Resolution outside 1..=16 bits.
    #[error("channel {channel}: dac_bits = {bits} must be in 1..=16")]
    Bits {
        /// Channel, 1-based.
        channel: u8,
        /// The value.
        bits: u8,
    },
    /// The window is empty, not finite, or does not contain 0 V.
    #[error("window [{min_v}, {max_v}] V must be finite, contain 0 V and have min < max")]
    Window {
        /// Low end, V.
        min_v: f64,
        /// High end, V.
        max_v: f64,
    },
    /// The code nearest 0 V does not stand for (about) 0 V: the safe state would output
    /// `zero_code_hv_v`.
    #[error(
        "channel {channel}: the code nearest 0 V ({zero_code}) stands for {zero_code_hv_v} V, \
         more than half a quantisation step ({half_step_v} V) from 0 V: the safe state would \
         not be 0 V (check amp_offset_v and the DAC range)"
    )]
    ZeroUnreachable {
        /// Channel, 1-based.
        channel: u8,
        /// The code nearest 0 V.
        zero_code: i32,
        /// The voltage it stands for, V.
        zero_code_hv_v: f64,
        /// Half a step, V.
        half_step_v: f64,
    },
    /// The code nearest 0 V stands for a voltage outside the window.
    #[error(
        "channel {channel}: the code nearest 0 V ({zero_code}) stands for {zero_code_hv_v} V, \
         outside the window [{min_v}, {max_v}] V: the safe state would leave the window"
    )]
    ZeroOutsideWindow {
        /// Channel, 1-based.
        channel: u8,
        /// The code nearest 0 V.
        zero_code: i32,
        /// The voltage it stands for, V.
        zero_code_hv_v: f64,
        /// Window low end, V.
        min_v: f64,
        /// Window high end, V.
        max_v: f64,
    },
}

impl ChannelCalibration {
    fn validate(&self, channel: u8) -> Result<(), CalibrationError> {
        let g = self.amp_gain_v_per_v;
        if !(g.is_finite() && g != 0.0) {
            return Err(CalibrationError::Gain { channel, value: g });
        }
        if !self.amp_offset_v.is_finite() {
            return Err(CalibrationError::Offset {
                channel,
                value: self.amp_offset_v,
            });
        }
        let (min, max) = (self.dac_min_v, self.dac_max_v);
        if !(1..=16).contains(&self.dac_bits) {
            return Err(CalibrationError::Bits {
                channel,
                bits: self.dac_bits,
            });
        }
        // A span so small that one LSB underflows to 0 is as unusable as an empty one.
        if !(min.is_finite()
            && max.is_finite()
            && min < max
            && (max - min).is_finite()
            && self.step_input_v() > 0.0)
        {
            return Err(CalibrationError::DacRange { channel, min, max });
        }
        Ok(())
    }

    /// Lowest and highest code.
    pub fn code_range(&self) -> (i32, i32) {
        let n = 1i32 << self.dac_bits.clamp(1, 16);
        match self.encoding {
            DacEncoding::TwosComplement => (-n / 2, n / 2 - 1),
            DacEncoding::OffsetBinary => (0, n - 1),
        }
    }

    /// One DAC LSB, amplifier-input volts.
    pub fn step_input_v(&self) -> f64 {
        (self.dac_max_v - self.dac_min_v) / f64::from(1u32 << self.dac_bits.clamp(1, 16))
    }

    fn code_to_input_v(&self, code: i32) -> f64 {
        let (lo, _) = self.code_range();
        // In f64: `code` may be any i32 (code_to_volts is linear outside the range).
        self.dac_min_v + (f64::from(code) - f64::from(lo)) * self.step_input_v()
    }

    fn code_to_hv(&self, code: i32) -> f64 {
        self.amp_gain_v_per_v * self.code_to_input_v(code) + self.amp_offset_v
    }

    fn hv_to_code(&self, hv_volts: f64, window: Option<(f64, f64)>) -> CodeResult {
        let (lo, hi) = self.code_range();
        if !hv_volts.is_finite() {
            let zero = self.hv_to_code(0.0, window);
            return CodeResult {
                saturated: true,
                non_finite: true,
                ..zero
            };
        }
        let request = match window {
            Some((w_lo, w_hi)) => hv_volts.clamp(w_lo, w_hi),
            None => hv_volts,
        };
        let v_in = (request - self.amp_offset_v) / self.amp_gain_v_per_v;
        let steps = ((v_in - self.dac_min_v) / self.step_input_v()).round();
        let (mut code, saturated) = if steps < 0.0 {
            (lo, true)
        } else if steps > f64::from(hi - lo) {
            (hi, true)
        } else {
            (lo + steps as i32, false)
        };
        if let Some((w_lo, w_hi)) = window {
            // Round toward the inside: at most one step back (the request is inside and
            // rounding moved it by at most half a step), and never out of the code range.
            let hv = self.code_to_hv(code);
            let inward = if (hv > w_hi) == (self.amp_gain_v_per_v > 0.0) {
                -1
            } else {
                1
            };
            if (hv > w_hi || hv < w_lo) && (lo..=hi).contains(&(code + inward)) {
                code += inward;
            }
        }
        CodeResult {
            code,
            saturated,
            non_finite: false,
            quantised_hv_volts: self.code_to_hv(code),
        }
    }

    /// The 16-bit word a serial bridge writes for `code` (two's-complement codes are
    /// sign-extended to 16 bits, offset-binary codes are zero-extended).
    pub fn code_to_word(&self, code: i32) -> u16 {
        code as u16
    }

    /// Inverse of [`code_to_word`](Self::code_to_word).
    pub fn word_to_code(&self, word: u16) -> i32 {
        match self.encoding {
            DacEncoding::TwosComplement => i32::from(word as i16),
            DacEncoding::OffsetBinary => i32::from(word),
        }
    }
}

/// The result of converting a high voltage to a code.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CodeResult {
    /// The code to write.
    pub code: i32,
    /// The request lay outside what the DAC can express (by more than half a step) and was
    /// clamped to the nearest end; also set for a non-finite request.
    pub saturated: bool,
    /// The request was NaN or infinite: the code is the 0 V code (the safe value, as in the
    /// actuation chain's non-finite guard).
    pub non_finite: bool,
    /// The high voltage the code actually produces.
    pub quantised_hv_volts: f64,
}

/// A validated three-channel calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Calibration {
    channels: [ChannelCalibration; 3],
    /// The high-voltage window the codes may stand for (`None`: any code of the DAC).
    window: Option<(f64, f64)>,
}

impl Calibration {
    /// Validates the three channels.
    ///
    /// # Errors
    /// The first [`CalibrationError`] found: gain zero or not finite, offset not finite,
    /// DAC range not finite or `min >= max`, bits outside 1..=16.
    pub fn new(channels: [ChannelCalibration; 3]) -> Result<Self, CalibrationError> {
        for (i, c) in channels.iter().enumerate() {
            c.validate(i as u8 + 1)?;
        }
        Ok(Self {
            channels,
            window: None,
        })
    }

    /// Restricts the codes to those standing for voltages in `[min_v, max_v]` (the hard
    /// window ∩ `[limits]`), after checking that the code nearest 0 V stands for a voltage
    /// within half a step of 0 V and inside the window.
    ///
    /// # Errors
    /// [`CalibrationError::Window`], [`CalibrationError::ZeroUnreachable`] or
    /// [`CalibrationError::ZeroOutsideWindow`], naming the channel and the figures.
    pub fn with_window(self, min_v: f64, max_v: f64) -> Result<Self, CalibrationError> {
        if !(min_v.is_finite() && max_v.is_finite() && min_v <= 0.0 && 0.0 <= max_v)
            || min_v >= max_v
        {
            return Err(CalibrationError::Window { min_v, max_v });
        }
        for ch in Channel::ALL {
            let c = self.channel(ch);
            let zero = c.hv_to_code(0.0, None);
            let channel = ch.index() as u8 + 1;
            let half_step_v = self.quantisation_step_hv_volts(ch) / 2.0;
            // A relative hair of slack: an exact half step is reachable.
            if zero.quantised_hv_volts.abs() > half_step_v * (1.0 + 1e-12) {
                return Err(CalibrationError::ZeroUnreachable {
                    channel,
                    zero_code: zero.code,
                    zero_code_hv_v: zero.quantised_hv_volts,
                    half_step_v,
                });
            }
            if !(min_v..=max_v).contains(&zero.quantised_hv_volts) {
                return Err(CalibrationError::ZeroOutsideWindow {
                    channel,
                    zero_code: zero.code,
                    zero_code_hv_v: zero.quantised_hv_volts,
                    min_v,
                    max_v,
                });
            }
        }
        Ok(Self {
            window: Some((min_v, max_v)),
            ..self
        })
    }

    /// The window the codes are restricted to, if any.
    pub fn window(&self) -> Option<(f64, f64)> {
        self.window
    }

    /// The parameters of one channel.
    pub fn channel(&self, ch: Channel) -> &ChannelCalibration {
        &self.channels[ch.index()]
    }

    /// High voltage → code, rounded to nearest and saturated (see [`CodeResult`]); with a
    /// [window](Self::with_window), the request is clamped into it and the code rounded
    /// toward its inside.
    pub fn volts_to_code(&self, ch: Channel, hv_volts: f64) -> CodeResult {
        self.channel(ch).hv_to_code(hv_volts, self.window)
    }

    /// All three channels at once.
    pub fn volts_to_codes(&self, hv_volts: [f64; 3]) -> [CodeResult; 3] {
        Channel::ALL.map(|ch| self.volts_to_code(ch, hv_volts[ch.index()]))
    }

    /// Code → high voltage. Linear also outside the code range (a receiver such as
    /// `hil-sim` clamps separately with [`code_in_range`](Self::code_in_range)).
    pub fn code_to_volts(&self, ch: Channel, code: i32) -> f64 {
        self.channel(ch).code_to_hv(code)
    }

    /// Whether `code` is a code of this channel's DAC.
    pub fn code_in_range(&self, ch: Channel, code: i32) -> bool {
        let (lo, hi) = self.channel(ch).code_range();
        (lo..=hi).contains(&code)
    }

    /// High-voltage change per code, volts (|gain| · LSB).
    pub fn quantisation_step_hv_volts(&self, ch: Channel) -> f64 {
        let c = self.channel(ch);
        c.amp_gain_v_per_v.abs() * c.step_input_v()
    }

    /// The high-voltage interval the DAC can express, `(low, high)` volts.
    pub fn saturation_hv_range(&self, ch: Channel) -> (f64, f64) {
        let c = self.channel(ch);
        let (lo, hi) = c.code_range();
        let (a, b) = (c.code_to_hv(lo), c.code_to_hv(hi));
        (a.min(b), a.max(b))
    }

    /// The code nearest to 0 V high voltage (the safe value; CANopen error value 0x6444).
    pub fn zero_code(&self, ch: Channel) -> i32 {
        self.volts_to_code(ch, 0.0).code
    }

    /// The start-up report: what the chain can express and how finely.
    pub fn report(&self) -> CalibrationReport {
        CalibrationReport {
            channels: Channel::ALL.map(|ch| {
                let c = self.channel(ch);
                let (code_min, code_max) = c.code_range();
                let (hv_min_v, hv_max_v) = self.saturation_hv_range(ch);
                let zero = self.volts_to_code(ch, 0.0);
                ChannelReport {
                    channel: ch.index() as u8 + 1,
                    calibration: *c,
                    code_min,
                    code_max,
                    step_input_v: c.step_input_v(),
                    step_hv_v: self.quantisation_step_hv_volts(ch),
                    hv_min_v,
                    hv_max_v,
                    zero_code: zero.code,
                    zero_code_hv_v: zero.quantised_hv_volts,
                    zero_reachable: !zero.saturated,
                }
            }),
        }
    }
}

/// Start-up report of one channel (JSON via serde: `channel`, the calibration's own fields,
/// then what follows from them). The calibration is embedded, not copied field by field
/// (flattened in the JSON; a start-up record, not the tick path).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelReport {
    /// Channel, 1-based.
    pub channel: u8,
    /// The channel's calibration as configured.
    #[serde(flatten)]
    pub calibration: ChannelCalibration,
    /// Lowest code.
    pub code_min: i32,
    /// Highest code.
    pub code_max: i32,
    /// One LSB at the amplifier input, V.
    pub step_input_v: f64,
    /// One LSB at the amplifier output, V.
    pub step_hv_v: f64,
    /// Lowest expressible high voltage, V.
    pub hv_min_v: f64,
    /// Highest expressible high voltage, V.
    pub hv_max_v: f64,
    /// Code for 0 V high voltage.
    pub zero_code: i32,
    /// High voltage that code actually gives (≠ 0 with an offset), V.
    pub zero_code_hv_v: f64,
    /// Whether 0 V lies within the expressible range (else `zero_code` is clamped).
    pub zero_reachable: bool,
}

/// Start-up report of the three channels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// Per channel.
    pub channels: [ChannelReport; 3],
}

/// Example figures only (gain 200 V/V, ±10 V 16-bit DAC), for the tests of the wire layer;
/// real values come from the amplifier's manual via the configuration.
#[cfg(test)]
pub(crate) fn example_channel() -> ChannelCalibration {
    ChannelCalibration {
        amp_gain_v_per_v: 200.0,
        amp_offset_v: 0.0,
        dac_min_v: -10.0,
        dac_max_v: 10.0,
        dac_bits: 16,
        encoding: DacEncoding::TwosComplement,
    }
}

#[cfg(test)]
mod tests {
    use super::example_channel as example;
    use super::*;

    #[test]
    fn report_json_keeps_its_fields_in_order() {
        let cal = Calibration::new([example(); 3]).unwrap();
        let json = serde_json::to_string(&cal.report().channels[0]).unwrap();
        let keys: Vec<&str> = json
            .split(',')
            .filter_map(|kv| kv.trim_start_matches('{').split('"').nth(1))
            .collect();
        assert_eq!(
            keys,
            [
                "channel",
                "amp_gain_v_per_v",
                "amp_offset_v",
                "dac_min_v",
                "dac_max_v",
                "dac_bits",
                "encoding",
                "code_min",
                "code_max",
                "step_input_v",
                "step_hv_v",
                "hv_min_v",
                "hv_max_v",
                "zero_code",
                "zero_code_hv_v",
                "zero_reachable"
            ]
        );
    }

    #[test]
    fn validation_names_channel_and_value() {
        let mut bad = [example(); 3];
        bad[1].amp_gain_v_per_v = 0.0;
        let e = Calibration::new(bad).unwrap_err();
        assert_eq!(
            e.to_string(),
            "channel 2: amp_gain_v_per_v = 0 must be finite and non-zero"
        );
        let mut bad = [example(); 3];
        bad[2].dac_bits = 17;
        assert_eq!(
            Calibration::new(bad),
            Err(CalibrationError::Bits {
                channel: 3,
                bits: 17
            })
        );
        let mut bad = [example(); 3];
        bad[0].dac_min_v = 10.0;
        assert!(matches!(
            Calibration::new(bad),
            Err(CalibrationError::DacRange { channel: 1, .. })
        ));
        let mut bad = [example(); 3];
        bad[0].amp_offset_v = f64::NAN;
        assert!(matches!(
            Calibration::new(bad),
            Err(CalibrationError::Offset { channel: 1, .. })
        ));
        let mut bad = [example(); 3];
        bad[0].amp_gain_v_per_v = f64::INFINITY;
        assert!(Calibration::new(bad).is_err());
    }

    #[test]
    fn bipolar_16_bit() {
        let cal = Calibration::new([example(); 3]).unwrap();
        let ch = Channel::C1;
        assert_eq!(cal.zero_code(ch), 0);
        let step = cal.quantisation_step_hv_volts(ch);
        assert!((step - 200.0 * 20.0 / 65536.0).abs() < 1e-12);
        let r = cal.volts_to_code(ch, 1500.0);
        assert!(!r.saturated);
        assert_eq!(
            r.code,
            (1500.0f64 / 200.0 / (20.0 / 65536.0)).round() as i32
        );
        assert!((r.quantised_hv_volts - 1500.0).abs() <= step / 2.0);
        let (lo, hi) = cal.saturation_hv_range(ch);
        assert_eq!(lo, -2000.0);
        assert!((hi - (2000.0 - step)).abs() < 1e-9);
        let r = cal.volts_to_code(ch, 5000.0);
        assert_eq!((r.code, r.saturated), (32767, true));
        let r = cal.volts_to_code(ch, -5000.0);
        assert_eq!((r.code, r.saturated), (-32768, true));
        let r = cal.volts_to_code(ch, f64::NAN);
        assert_eq!((r.code, r.saturated, r.non_finite), (0, true, true));
        assert_eq!(cal.code_to_volts(ch, -32768), -2000.0);
        // Far outside the range: linear, finite, no overflow.
        assert!(cal.code_to_volts(ch, i32::MAX) > 1e7);
        assert!(cal.code_to_volts(ch, i32::MIN) < -1e7);
        assert!(!cal.code_in_range(ch, 32768));
    }

    #[test]
    fn offset_binary_negative_gain_and_offset() {
        let c = ChannelCalibration {
            amp_gain_v_per_v: -150.0,
            amp_offset_v: 500.0,
            dac_min_v: 0.0,
            dac_max_v: 10.0,
            dac_bits: 12,
            encoding: DacEncoding::OffsetBinary,
        };
        let cal = Calibration::new([c; 3]).unwrap();
        let ch = Channel::C2;
        assert_eq!(c.code_range(), (0, 4095));
        // 0 V HV needs v_in = 500/150 = 3.333 V → code round(3.3333/ (10/4096)) = 1365.
        assert_eq!(cal.zero_code(ch), 1365);
        let (lo, hi) = cal.saturation_hv_range(ch);
        assert_eq!(hi, 500.0);
        assert!(lo < -990.0);
        // Higher HV → lower code with a negative gain.
        assert!(cal.volts_to_code(ch, 100.0).code < cal.volts_to_code(ch, 0.0).code);
        let rep = cal.report();
        assert_eq!(rep.channels[1].zero_code, 1365);
        assert!(rep.channels[1].zero_reachable);
        let json = serde_json::to_string(&rep).unwrap();
        assert!(json.contains("\"encoding\":\"offset_binary\""));
        assert_eq!(c.word_to_code(c.code_to_word(4095)), 4095);
    }

    #[test]
    fn one_bit_dac() {
        let c = ChannelCalibration {
            dac_bits: 1,
            ..example()
        };
        let cal = Calibration::new([c; 3]).unwrap();
        assert_eq!(c.code_range(), (-1, 0));
        assert_eq!(cal.code_to_volts(Channel::C3, -1), -2000.0);
        assert_eq!(cal.volts_to_code(Channel::C3, 10.0).code, 0);
        assert_eq!(c.word_to_code(c.code_to_word(-1)), -1);
    }
}
