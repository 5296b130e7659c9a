//! Process data: RPDO2 (the three analog outputs, object 0x6411), the SYNC that may follow
//! it, TPDO1 carrying the measured state back (the same scaling as the serial protocol's
//! FEEDBACK frame) and TPDO2, the module's readback of the output codes it applied.

use super::{COB_RPDO2, COB_SYNC, COB_TPDO1, COB_TPDO2, CanFrame, CanOpenError, NodeId};

/// CiA 401 object: analog output, INTEGER16, sub 1..3 (our three channels).
pub const OBJ_ANALOG_OUTPUT_16: u16 = 0x6411;

/// SYNC frame (COB 0x080, no data).
pub fn encode_sync() -> CanFrame {
    CanFrame::from_parts(COB_SYNC, [0; 8], 0)
}

/// RPDO2 frame (COB 0x300 + node): object 0x6411 sub 1..3 as INTEGER16 little-endian.
pub fn encode_rpdo2(node: NodeId, codes: [i16; 3]) -> CanFrame {
    let mut d = [0u8; 8];
    for (i, c) in codes.iter().enumerate() {
        d[2 * i..2 * i + 2].copy_from_slice(&c.to_le_bytes());
    }
    CanFrame::from_parts(node.cob(COB_RPDO2), d, 6)
}

/// TPDO2 frame (COB 0x280 + node): the codes the module applied to 0x6411 sub 1..3, as
/// INTEGER16 little-endian — the same layout as RPDO2 (the readback mapping that
/// [`startup_sdos`](super::startup_sdos) configures: 0x1A01 = 0x6411 sub 1..3, 16 bits each).
pub fn encode_tpdo2_readback(node: NodeId, codes: [i16; 3]) -> CanFrame {
    let mut d = [0u8; 8];
    for (i, c) in codes.iter().enumerate() {
        d[2 * i..2 * i + 2].copy_from_slice(&c.to_le_bytes());
    }
    CanFrame::from_parts(node.cob(COB_TPDO2), d, 6)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::test_node as n;
    use crate::wire::canopen::{CanOpenMessage, decode};

    #[test]
    fn sync_bytes() {
        let s = encode_sync();
        assert_eq!((s.id(), s.len()), (0x080, 0));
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
    fn tpdo2_readback_layout() {
        let f = encode_tpdo2_readback(n(2), [1, -1, 0x1234]);
        assert_eq!(f.id(), 0x282);
        assert_eq!(f.data(), &[0x01, 0x00, 0xFF, 0xFF, 0x34, 0x12]);
        assert_eq!(
            decode(&f),
            Ok(CanOpenMessage::Tpdo2Readback {
                node: n(2),
                codes: [1, -1, 0x1234]
            })
        );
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
}
