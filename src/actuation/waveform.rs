//! The cardioid voltage law of the paper (eq:cardioids) and its phase schedule.

use std::f64::consts::PI;

/// `cos(2π/3)`.
const COS_2PI_3: f64 = -0.5;
/// `sin(2π/3) = √3/2`.
const SIN_2PI_3: f64 = 0.866_025_403_784_438_6;

/// Three phase-shifted "cardioid" voltages (paper eq:cardioids):
///
/// ```text
/// V1(t) = V̄/2 (1 + cos t),  V2(t) = V1(t − 2π/3),  V3(t) = V1(t + 2π/3)
/// ```
///
/// with the phase `t = ω·τ + t0` at time `τ = n / f` of tick `n` at tick rate `f`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cardioid {
    /// Peak voltage V̄ of each channel, volts (each channel spans `[0, V̄]`).
    pub amplitude_v: f64,
    /// Phase rate ω, rad/s.
    pub rate_rad_per_s: f64,
    /// Phase at tick 0, t0, rad.
    pub phase0_rad: f64,
}

impl Cardioid {
    /// Phase `t0 + ω·(n / f)` of tick `n` at tick rate `f` (Hz).
    ///
    /// Computed from the integer tick count every call, never accumulated: `n as f64` is exact
    /// for `n < 2^53`, then `n / f` and `ω·(n/f)` are each rounded once (and the sum with `t0`
    /// once more), so the relative error of `ω·τ` is at most about `2·2^-53 ≈ 2.2e-16`
    /// whatever `n` is. After 10⁷ ticks at 1 kHz with ω = π/30 (ω·τ ≈ 1047 rad) that is
    /// ~2e-13 rad absolute, about 1e-15 relative, far below one tick's phase step ω/f = 1e-4
    /// rad. An accumulated `t += ω/f` would instead add one rounding per tick.
    #[inline]
    pub fn phase_rad(&self, tick: u64, tick_rate_hz: f64) -> f64 {
        self.phase0_rad + self.rate_rad_per_s * (tick as f64 / tick_rate_hz)
    }

    /// The three channel voltages at phase `t` (rad), at full amplitude (no envelope).
    ///
    /// Uses one `sin_cos` and the addition theorem: `cos(t ∓ 2π/3) = −cos t / 2 ± (√3/2) sin t`.
    #[inline]
    pub fn volts_at_phase(&self, t: f64) -> [f64; 3] {
        let (s, c) = t.sin_cos();
        let half = 0.5 * self.amplitude_v;
        let c2 = c * COS_2PI_3 + s * SIN_2PI_3; // cos(t - 2π/3)
        let c3 = c * COS_2PI_3 - s * SIN_2PI_3; // cos(t + 2π/3)
        [half * (1.0 + c), half * (1.0 + c2), half * (1.0 + c3)]
    }

    /// Duration of one full cycle of the phase, `2π/ω`, seconds.
    pub fn period_s(&self) -> f64 {
        2.0 * PI / self.rate_rad_per_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_match() {
        assert!((SIN_2PI_3 - 3f64.sqrt() / 2.0).abs() <= f64::EPSILON);
        assert!((SIN_2PI_3 - (2.0 * PI / 3.0).sin()).abs() < 1e-15);
        assert!((COS_2PI_3 - (2.0 * PI / 3.0).cos()).abs() < 1e-15);
    }

    #[test]
    fn shifted_channels_match_direct_cosines() {
        let w = Cardioid {
            amplitude_v: 1500.0,
            rate_rad_per_s: 1.0,
            phase0_rad: 0.0,
        };
        for i in 0..1000 {
            let t = -50.0 + 0.1 * i as f64;
            let v = w.volts_at_phase(t);
            let v1 = |x: f64| 750.0 * (1.0 + x.cos());
            assert!((v[0] - v1(t)).abs() < 1e-9);
            assert!((v[1] - v1(t - 2.0 * PI / 3.0)).abs() < 1e-9);
            assert!((v[2] - v1(t + 2.0 * PI / 3.0)).abs() < 1e-9);
        }
    }
}
