//! The safety chain of SPEC §4: non-finite guard → clamp → slew-rate limit.
//!
//! Pure and allocation-free: [`SafetyChain::process`] is called once per tick.

use std::fmt;

/// Lowest voltage the amplifier (HVA1500-3) can output, volts. No configuration can go below.
pub const HARD_MIN_V: f64 = -500.0;
/// Highest voltage the amplifier (HVA1500-3) can output, volts. No configuration can go above.
pub const HARD_MAX_V: f64 = 1500.0;
/// The safe value of every channel, volts.
pub const SAFE_V: f64 = 0.0;

/// Which field of [`Limits`] (or of the chain) was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum LimitsField {
    /// `min_v`.
    MinV,
    /// `max_v`.
    MaxV,
    /// `slew_v_per_s`.
    SlewVPerS,
    /// The chain's tick rate.
    TickRateHz,
}

impl LimitsField {
    /// The key name, as in the `[limits]` config table.
    pub fn as_str(self) -> &'static str {
        match self {
            LimitsField::MinV => "min_v",
            LimitsField::MaxV => "max_v",
            LimitsField::SlewVPerS => "slew_v_per_s",
            LimitsField::TickRateHz => "tick_rate_hz",
        }
    }
}

/// Rejected limits: the field, its value and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{} = {value}: {reason}", field.as_str())]
pub struct LimitsError {
    /// The offending field.
    pub field: LimitsField,
    /// Its value.
    pub value: f64,
    /// Why it is rejected.
    pub reason: &'static str,
}

/// Validated voltage limits: `HARD_MIN_V ≤ min_v ≤ 0 ≤ max_v ≤ HARD_MAX_V`, `min_v < max_v`,
/// and a finite positive slew rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    min_v: f64,
    max_v: f64,
    slew_v_per_s: f64,
}

/// Default slew-rate limit, V/s.
pub const DEFAULT_SLEW_V_PER_S: f64 = 20_000.0;

impl Default for Limits {
    /// The hard window with the default slew rate.
    fn default() -> Self {
        Self {
            min_v: HARD_MIN_V,
            max_v: HARD_MAX_V,
            slew_v_per_s: DEFAULT_SLEW_V_PER_S,
        }
    }
}

impl Limits {
    /// Checks and builds limits. Rejects anything that widens the hard window
    /// `[HARD_MIN_V, HARD_MAX_V]`, excludes the safe 0 V, has `min_v ≥ max_v`, or a slew rate
    /// that is not finite and positive. All checks are containment, so NaN fails.
    pub fn new(min_v: f64, max_v: f64, slew_v_per_s: f64) -> Result<Self, LimitsError> {
        if !(min_v.is_finite() && (HARD_MIN_V..=SAFE_V).contains(&min_v)) {
            return Err(LimitsError {
                field: LimitsField::MinV,
                value: min_v,
                reason: "must lie in [-500, 0] V (narrow the hard window [-500, 1500] V, never widen it; 0 V must stay inside)",
            });
        }
        if !(max_v.is_finite() && (SAFE_V..=HARD_MAX_V).contains(&max_v)) {
            return Err(LimitsError {
                field: LimitsField::MaxV,
                value: max_v,
                reason: "must lie in [0, 1500] V (narrow the hard window [-500, 1500] V, never widen it; 0 V must stay inside)",
            });
        }
        // Both are finite here.
        if min_v >= max_v {
            return Err(LimitsError {
                field: LimitsField::MaxV,
                value: max_v,
                reason: "must be above min_v",
            });
        }
        if !(slew_v_per_s.is_finite() && slew_v_per_s > 0.0) {
            return Err(LimitsError {
                field: LimitsField::SlewVPerS,
                value: slew_v_per_s,
                reason: "must be finite and > 0 V/s",
            });
        }
        Ok(Self {
            min_v,
            max_v,
            slew_v_per_s,
        })
    }

    /// Lower limit, volts.
    pub fn min_v(&self) -> f64 {
        self.min_v
    }
    /// Upper limit, volts.
    pub fn max_v(&self) -> f64 {
        self.max_v
    }
    /// Slew-rate limit, V/s.
    pub fn slew_v_per_s(&self) -> f64 {
        self.slew_v_per_s
    }
}

/// What the chain did to one tick's command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChainOutput {
    /// Voltages to write, volts: finite, inside the hard window ∩ limits.
    pub out_v: [f64; 3],
    /// The channel's command was outside the limits and was clamped.
    pub clamped: [bool; 3],
    /// The channel's step was cut by the slew-rate limit.
    pub slew_limited: [bool; 3],
    /// The channel's command was NaN or ±∞ and was replaced by 0 V (a fault).
    pub nonfinite: [bool; 3],
}

impl ChainOutput {
    /// Whether any channel had a non-finite command.
    pub fn any_nonfinite(&self) -> bool {
        self.nonfinite.iter().any(|&b| b)
    }
    /// Whether any channel was clamped.
    pub fn any_clamped(&self) -> bool {
        self.clamped.iter().any(|&b| b)
    }
    /// Whether any channel was slew limited.
    pub fn any_slew_limited(&self) -> bool {
        self.slew_limited.iter().any(|&b| b)
    }
}

/// The per-tick safety chain, with the previous output as its only state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyChain {
    limits: Limits,
    tick_rate_hz: f64,
    /// Largest step per tick, `slew_v_per_s / tick_rate_hz`, volts.
    max_step_v: f64,
    prev_v: [f64; 3],
}

impl SafetyChain {
    /// A chain for `limits` at `tick_rate_hz`; the previous output starts at 0 V.
    /// Fails if the tick rate is not finite and positive.
    pub fn new(limits: Limits, tick_rate_hz: f64) -> Result<Self, LimitsError> {
        if !(tick_rate_hz.is_finite() && tick_rate_hz > 0.0) {
            return Err(LimitsError {
                field: LimitsField::TickRateHz,
                value: tick_rate_hz,
                reason: "must be finite and > 0 Hz",
            });
        }
        let max_step_v = limits.slew_v_per_s / tick_rate_hz;
        if !(max_step_v.is_finite() && max_step_v > 0.0) {
            return Err(LimitsError {
                field: LimitsField::TickRateHz,
                value: tick_rate_hz,
                reason: "gives a zero or non-finite slew step per tick",
            });
        }
        Ok(Self {
            limits,
            tick_rate_hz,
            max_step_v,
            prev_v: [SAFE_V; 3],
        })
    }

    /// The limits in force.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The tick rate, Hz.
    pub fn tick_rate_hz(&self) -> f64 {
        self.tick_rate_hz
    }

    /// Largest change of a channel per tick, volts.
    pub fn max_step_v(&self) -> f64 {
        self.max_step_v
    }

    /// The last output (0 V before the first tick).
    pub fn last_out_v(&self) -> [f64; 3] {
        self.prev_v
    }

    /// Runs one tick's raw command through the chain and remembers the output.
    ///
    /// Per channel: a NaN/±∞ command becomes 0 V (`nonfinite`); then it is clamped into
    /// `[min_v, max_v]` (`clamped`); then the step from the previous output is cut to
    /// `±slew·Δτ` (`slew_limited`).
    ///
    /// The slew limit never leaves the window. Let `p` (previous output) and `c` (clamped
    /// target) lie in `[min, max]` and `s = max_step_v > 0`. If `fl(c − p) > s`, then the real
    /// `c − p > s` (rounding is monotone and `s` is a float), so `p < p + s < c` and, by
    /// monotone rounding, `p ≤ fl(p + s) ≤ c ≤ max`, and `fl(p + s) ≥ p ≥ min`. The downward
    /// case is symmetric, and otherwise the output is `c` itself. Since the first `p` is 0 V
    /// (inside, because `Limits` requires it) the output stays inside by induction.
    #[inline]
    pub fn process(&mut self, raw_v: [f64; 3]) -> ChainOutput {
        let mut out = ChainOutput::default();
        let (lo, hi, step) = (self.limits.min_v, self.limits.max_v, self.max_step_v);
        // Indexes four arrays in step.
        #[allow(clippy::needless_range_loop)]
        for ch in 0..3 {
            let raw = raw_v[ch];
            let target = if raw.is_finite() {
                raw
            } else {
                out.nonfinite[ch] = true;
                SAFE_V
            };
            let clamped = target.clamp(lo, hi);
            out.clamped[ch] = clamped != target;
            let prev = self.prev_v[ch];
            let delta = clamped - prev;
            let v = if delta > step {
                out.slew_limited[ch] = true;
                prev + step
            } else if delta < -step {
                out.slew_limited[ch] = true;
                prev - step
            } else {
                clamped
            };
            debug_assert!(v.is_finite() && lo <= v && v <= hi);
            out.out_v[ch] = v;
        }
        self.prev_v = out.out_v;
        out
    }

    /// Drives every channel to 0 V **immediately, ignoring the slew limit**: the "second signal"
    /// path of SPEC §4, for when a ramp down is no longer wanted. The next
    /// [`process`](Self::process) slews from 0 V.
    pub fn force_zero(&mut self) -> ChainOutput {
        self.prev_v = [SAFE_V; 3];
        ChainOutput::default()
    }
}

impl fmt::Display for Limits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "[{}, {}] V, slew {} V/s",
            self.min_v, self.max_v, self.slew_v_per_s
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_reject_widening_and_bad_values() {
        assert!(Limits::new(-500.0, 1500.0, 1.0).is_ok());
        assert_eq!(
            Limits::new(-501.0, 1500.0, 1.0).unwrap_err().field,
            LimitsField::MinV
        );
        assert_eq!(
            Limits::new(-500.0, 1500.5, 1.0).unwrap_err().field,
            LimitsField::MaxV
        );
        assert_eq!(
            Limits::new(100.0, 1000.0, 1.0).unwrap_err().field,
            LimitsField::MinV
        );
        assert_eq!(
            Limits::new(-100.0, -10.0, 1.0).unwrap_err().field,
            LimitsField::MaxV
        );
        assert_eq!(
            Limits::new(0.0, 0.0, 1.0).unwrap_err().field,
            LimitsField::MaxV
        );
        assert!(Limits::new(f64::NAN, 1.0, 1.0).is_err());
        assert!(Limits::new(-1.0, f64::INFINITY, 1.0).is_err());
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(
                Limits::new(-1.0, 1.0, s).unwrap_err().field,
                LimitsField::SlewVPerS
            );
        }
        assert_eq!(
            Limits::new(-600.0, 1.0, 1.0).unwrap_err().to_string(),
            "min_v = -600: must lie in [-500, 0] V (narrow the hard window [-500, 1500] V, never widen it; 0 V must stay inside)"
        );
    }

    #[test]
    fn chain_order_and_flags() {
        let lim = Limits::new(-100.0, 1000.0, 1000.0).unwrap();
        let mut c = SafetyChain::new(lim, 1000.0).unwrap(); // 1 V per tick
        let o = c.process([5000.0, f64::NAN, -0.5]);
        assert_eq!(o.out_v, [1.0, 0.0, -0.5]);
        assert_eq!(o.clamped, [true, false, false]);
        assert_eq!(o.slew_limited, [true, false, false]);
        assert_eq!(o.nonfinite, [false, true, false]);
        let o = c.process([f64::INFINITY, 0.0, f64::NEG_INFINITY]);
        assert_eq!(o.out_v, [0.0, 0.0, 0.0]);
        assert_eq!(o.nonfinite, [true, false, true]);
        assert!(SafetyChain::new(lim, 0.0).is_err());
        assert!(SafetyChain::new(lim, f64::NAN).is_err());
    }

    #[test]
    fn force_zero_ignores_slew() {
        let lim = Limits::new(-500.0, 1500.0, 1e9).unwrap();
        let mut c = SafetyChain::new(lim, 1000.0).unwrap();
        c.process([1500.0; 3]);
        assert_eq!(c.last_out_v(), [1500.0; 3]);
        let o = c.force_zero();
        assert_eq!(o.out_v, [0.0; 3]);
        assert_eq!(c.last_out_v(), [0.0; 3]);
    }

    #[test]
    fn slew_never_leaves_window_at_the_edges() {
        // Steps that do not divide the window evenly, targets exactly at the limits.
        let lim = Limits::new(-0.3, 0.7, 0.3).unwrap();
        let mut c = SafetyChain::new(lim, 1.0).unwrap();
        for i in 0..1000 {
            let raw = if i % 7 < 3 { 0.7 } else { -0.3 };
            let o = c.process([raw, -raw, raw * 1e300]);
            for v in o.out_v {
                assert!((-0.3..=0.7).contains(&v), "{v}");
            }
        }
    }
}
