//! The shape of the three-phase voltage law (`[waveform] shape`).
//!
//! Both shapes are the same rotating law, each channel swinging peak-to-peak by the
//! amplitude V̄ around a centre, the channels 2π/3 apart:
//!
//! ```text
//! V_i(t) = centre + (V̄/2) cos(t − s_i),   s = (0, 2π/3, −2π/3)
//! ```
//!
//! - **cardioid** (eq:cardioids, the paper's): centre = V̄/2, every channel in `[0, V̄]`;
//!   V̄ ≤ 1500 V. The paper kept the voltages positive because the MFCs respond
//!   asymmetrically to negative voltage.
//! - **window**: centre = the middle of the `[limits]` window, `(min_v + max_v)/2` (500 V in
//!   the hard window), V̄ ≤ `max_v − min_v` (2000 V): a third more deviatoric authority than
//!   the cardioid at 1500 V, paid for by driving the MFCs down to −500 V, where their
//!   response is weaker and hysteretic (the model assumes it linear).
//!
//! Only the deviatoric part (the cos terms) rotates the axis; the centre adds an isotropic
//! curvature `3(χ₁+χ₂)·centre/2` for the paper's directions, a small change of k̄P.

use std::f64::consts::PI;

/// `cos(2π/3)`.
const COS_2PI_3: f64 = -0.5;
/// `sin(2π/3) = √3/2`.
const SIN_2PI_3: f64 = 0.866_025_403_784_438_6;

/// The shape of the voltage law: where each channel's swing is centred.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Shape {
    /// eq:cardioids: centred at V̄/2, every channel in `[0, V̄]` (default).
    #[default]
    Cardioid,
    /// Centred at `centre_v`, the middle of the voltage window.
    Window {
        /// Centre of every channel's swing, volts.
        centre_v: f64,
    },
}

impl Shape {
    /// The window shape centred in `[min_v, max_v]`.
    pub fn window(min_v: f64, max_v: f64) -> Self {
        Shape::Window {
            centre_v: 0.5 * (min_v + max_v),
        }
    }

    /// The config spelling: `cardioid` or `window`.
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Cardioid => "cardioid",
            Shape::Window { .. } => "window",
        }
    }

    /// Centre of the swing at amplitude V̄, volts.
    #[inline]
    pub fn centre_v(&self, amplitude_v: f64) -> f64 {
        match *self {
            Shape::Cardioid => 0.5 * amplitude_v,
            Shape::Window { centre_v } => centre_v,
        }
    }

    /// The three channel voltages at amplitude V̄ and phase t (no envelope, no chain).
    ///
    /// One `sin_cos` and the addition theorem, as [`Cardioid::volts_at_phase`]
    /// (which the cardioid shape equals to the last bit).
    ///
    /// [`Cardioid::volts_at_phase`]: super::Cardioid::volts_at_phase
    #[inline]
    pub fn volts_at_phase(&self, amplitude_v: f64, t: f64) -> [f64; 3] {
        let (s, c) = t.sin_cos();
        let half = 0.5 * amplitude_v;
        let c2 = c * COS_2PI_3 + s * SIN_2PI_3; // cos(t - 2π/3)
        let c3 = c * COS_2PI_3 - s * SIN_2PI_3; // cos(t + 2π/3)
        match *self {
            Shape::Cardioid => [half * (1.0 + c), half * (1.0 + c2), half * (1.0 + c3)],
            Shape::Window { centre_v } => [
                centre_v + half * c,
                centre_v + half * c2,
                centre_v + half * c3,
            ],
        }
    }

    /// The largest amplitude this shape may have in `[min_v, max_v]`: 1500 V for the
    /// cardioid (the amplifier's top, whatever the limits: the chain clamps), `max_v − min_v`
    /// for the window.
    pub fn max_amplitude_v(&self, min_v: f64, max_v: f64) -> f64 {
        match self {
            Shape::Cardioid => super::HARD_MAX_V,
            Shape::Window { .. } => max_v - min_v,
        }
    }

    /// The largest phase rate, rad/s, at which no channel of the law at amplitude V̄ moves
    /// faster than `slew_v_per_s`: |dV_i/dτ| ≤ (V̄/2)|ṫ|, so `2·slew/V̄`.
    pub fn max_phase_rate_rad_per_s(amplitude_v: f64, slew_v_per_s: f64) -> f64 {
        if amplitude_v > 0.0 {
            2.0 * slew_v_per_s / amplitude_v
        } else {
            f64::INFINITY
        }
    }
}

/// The channel shifts s_i of the law, rad.
pub const CHANNEL_SHIFTS_RAD: [f64; 3] = [0.0, 2.0 * PI / 3.0, -2.0 * PI / 3.0];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuation::Cardioid;

    #[test]
    fn cardioid_shape_is_bit_identical_to_the_cardioid() {
        let w = Cardioid {
            amplitude_v: 1500.0,
            rate_rad_per_s: 1.0,
            phase0_rad: 0.0,
        };
        for i in 0..2000 {
            let t = -37.0 + 0.037 * i as f64;
            assert_eq!(
                Shape::Cardioid.volts_at_phase(1500.0, t),
                w.volts_at_phase(t)
            );
        }
    }

    #[test]
    fn window_is_centred_and_swings_peak_to_peak() {
        let s = Shape::window(-500.0, 1500.0);
        assert_eq!(s.centre_v(2000.0), 500.0);
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for i in 0..36_000 {
            let t = std::f64::consts::TAU * i as f64 / 36_000.0;
            let v = s.volts_at_phase(2000.0, t);
            for ch in 0..3 {
                let direct = 500.0 + 1000.0 * (t - CHANNEL_SHIFTS_RAD[ch]).cos();
                assert!((v[ch] - direct).abs() < 1e-9);
                lo[ch] = lo[ch].min(v[ch]);
                hi[ch] = hi[ch].max(v[ch]);
            }
        }
        for ch in 0..3 {
            assert!((lo[ch] + 500.0).abs() < 1e-6 && (hi[ch] - 1500.0).abs() < 1e-6);
        }
        assert_eq!(s.max_amplitude_v(-500.0, 1500.0), 2000.0);
        assert_eq!(Shape::Cardioid.max_amplitude_v(-500.0, 1000.0), 1500.0);
    }
}
