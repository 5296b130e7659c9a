//! The rate limit: the wanted axis goes through a second-order limiter (|φ̇| ≤ v, |φ̈| ≤ a)
//! before the inverse model turns it into a phase, so the shell moves slowly enough to stay
//! quasi-static and the voltages within the slew limit.
//!
//! # Derivation (from the `dynamic` fidelity, [`crate::model::dynamic`])
//!
//! Near a stable equilibrium θ_eq(τ) that moves with the phase, the shell obeys
//! `I θ̈ + c θ̇ + K (θ − θ_eq(τ)) = 0` with K = 2D·U'', ω_n = √(K/I), c = 2ζ√(KI). Its lag
//! e = θ − θ_eq solves `ë + 2ζω_n ė + ω_n² e = −θ̈_eq − 2ζω_n θ̇_eq`: a steady speed leaves
//! `e = −2ζ θ̇_eq/ω_n`, an acceleration `e ≈ −θ̈_eq/ω_n²`. In axis terms (dφ/dθ factors
//! cancel), to keep |e_φ| ≤ ε:
//!
//! ```text
//! |φ̈| ≤ a = ε·ω_n,min²,      |φ̇| ≤ ε·ω_n,min/(2ζ)
//! ```
//!
//! with ω_n,min the smallest natural frequency along the model's branch at the working
//! amplitude and ζ the model's damping ratio. The voltages of the law move at
//! |dV_i/dτ| ≤ (V̄/2)|ṫ| with ṫ = φ̇/(dφ/dt), so the slew limit adds
//! `|φ̇| ≤ (dφ/dt)_min · 2·slew/V̄` (with a margin). The velocity limit is the smaller of the
//! two. A phase that goes faster than a bounded acceleration allows is never commanded, so a
//! step is a smooth move: accelerate, coast, brake (the braking speed √(2a·|Δφ|)).

/// The limits of the shaper.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShaperLimits {
    /// |φ̇| bound, rad/s.
    pub velocity_rad_per_s: f64,
    /// |φ̈| bound, rad/s².
    pub acceleration_rad_per_s2: f64,
}

/// Fraction of the slew limit the shaper may use (the rest is for corrections).
pub const SLEW_MARGIN: f64 = 0.8;

impl ShaperLimits {
    /// The limits of the module doc: tolerance ε (rad), ω_n,min (rad/s), damping ratio ζ,
    /// smallest dφ/dt and the largest phase rate the slew limit allows (rad/s).
    pub fn derive(
        tolerance_rad: f64,
        omega_n_min: f64,
        damping_ratio: f64,
        dphi_dt_min: f64,
        max_phase_rate_rad_per_s: f64,
    ) -> Self {
        let quasi_static_v = tolerance_rad * omega_n_min / (2.0 * damping_ratio.max(1e-3));
        let slew_v = dphi_dt_min * SLEW_MARGIN * max_phase_rate_rad_per_s;
        Self {
            velocity_rad_per_s: quasi_static_v.min(slew_v),
            acceleration_rad_per_s2: tolerance_rad * omega_n_min * omega_n_min,
        }
    }
}

/// A second-order rate limiter on the axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaper {
    limits: ShaperLimits,
    dt_s: f64,
    phi: f64,
    v: f64,
    accel: f64,
    limited: bool,
}

impl Shaper {
    /// At rest at `phi`, stepping every `dt_s`.
    pub fn new(limits: ShaperLimits, dt_s: f64, phi: f64) -> Self {
        Self {
            limits,
            dt_s,
            phi,
            v: 0.0,
            accel: 0.0,
            limited: false,
        }
    }

    /// The limits.
    pub fn limits(&self) -> ShaperLimits {
        self.limits
    }

    /// The shaped axis, rad.
    pub fn phi(&self) -> f64 {
        self.phi
    }

    /// The shaped axis rate, rad/s.
    pub fn velocity(&self) -> f64 {
        self.v
    }

    /// Whether a limit held the last step back.
    pub fn limited(&self) -> bool {
        self.limited
    }

    /// The shaped axis's acceleration in the last step, rad/s².
    pub fn acceleration(&self) -> f64 {
        self.accel
    }

    /// Jumps to `phi` at rest (after a snap, the shell is where it landed).
    pub fn reset(&mut self, phi: f64) {
        self.phi = phi;
        self.v = 0.0;
        self.accel = 0.0;
    }

    /// One step towards `target` moving at `target_rate` (rad/s); returns the shaped axis.
    #[inline]
    pub fn step(&mut self, target: f64, target_rate: f64) -> f64 {
        let (vmax, amax, dt) = (
            self.limits.velocity_rad_per_s,
            self.limits.acceleration_rad_per_s2,
            self.dt_s,
        );
        let e = target - self.phi;
        // The speed that still stops at the target with deceleration a, and no faster than
        // closing the gap in one step; plus the target's own speed.
        // Discrete braking: the largest speed from which steps of −a·dt stop within |e|.
        let adt = amax * dt;
        let brake = (adt * ((2.0 * e.abs() / (adt * dt) + 0.25).sqrt() - 0.5)).min(e.abs() / dt);
        let want = (target_rate + e.signum() * brake).clamp(-vmax, vmax);
        let dv = (want - self.v).clamp(-amax * dt, amax * dt);
        self.limited = (want - self.v).abs() > amax * dt + 1e-12
            || (target_rate + e.signum() * brake).abs() > vmax;
        self.v += dv;
        self.accel = dv / dt;
        self.phi += self.v * dt;
        self.phi
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIM: ShaperLimits = ShaperLimits {
        velocity_rad_per_s: 2.0,
        acceleration_rad_per_s2: 8.0,
    };

    #[test]
    fn step_respects_the_limits_and_arrives_without_overshoot() {
        let dt = 1e-3;
        let mut s = Shaper::new(LIM, dt, 0.0);
        let (mut prev_phi, mut prev_v, mut max_phi) = (0.0, 0.0, 0.0f64);
        for _ in 0..3000 {
            let phi = s.step(1.5, 0.0);
            let v = (phi - prev_phi) / dt;
            assert!(v.abs() <= 2.0 + 1e-9);
            assert!(((v - prev_v) / dt).abs() <= 8.0 + 1e-6);
            max_phi = max_phi.max(phi);
            (prev_phi, prev_v) = (phi, v);
        }
        assert!((s.phi() - 1.5).abs() < 1e-9, "{}", s.phi());
        assert!(max_phi - 1.5 < 1e-4, "overshoot {}", max_phi - 1.5);
        // Time-optimal bound: accelerate to 2 rad/s (0.25 s), coast, brake: ≈ 1.0 s.
        let mut s = Shaper::new(LIM, dt, 0.0);
        let n = (0..3000)
            .position(|_| (s.step(1.5, 0.0) - 1.5).abs() < 1e-6)
            .unwrap();
        assert!((900..1200).contains(&n), "{n} ms");
    }

    #[test]
    fn a_ramp_is_followed_with_no_lag_once_caught_up() {
        let dt = 1e-3;
        let mut s = Shaper::new(LIM, dt, 0.0);
        for i in 0..5000 {
            let tau = i as f64 * dt;
            s.step(0.5 * tau, 0.5);
        }
        assert!((s.phi() - 0.5 * 4.999).abs() < 1e-3, "{}", s.phi());
        assert!((s.velocity() - 0.5).abs() < 1e-6);
    }

    #[test]
    fn derived_limits() {
        let l = ShaperLimits::derive(0.0175, 29.4, 0.05, 0.3, 20.0);
        assert!((l.acceleration_rad_per_s2 - 0.0175 * 29.4 * 29.4).abs() < 1e-9);
        assert!(
            (l.velocity_rad_per_s - (0.0175f64 * 29.4 / 0.1).min(0.3 * 0.8 * 20.0)).abs() < 1e-12
        );
    }
}
