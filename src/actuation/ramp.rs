//! The ramp envelope: soft start from 0, plateau at 1, soft stop back to 0.

use std::f64::consts::PI;

/// Raised cosine `(1 − cos πx)/2` on `x ∈ [0, 1]`: 0 → 1, slope 0 at both ends.
#[inline]
fn raised_cosine(x: f64) -> f64 {
    0.5 * (1.0 - (PI * x).cos())
}

/// Converts seconds to a whole number of ticks (rounded to nearest; negative or NaN → 0,
/// saturating at `u64::MAX`).
pub fn seconds_to_ticks(seconds: f64, tick_rate_hz: f64) -> u64 {
    let n = (seconds * tick_rate_hz).round();
    // `as` saturates and maps NaN to 0.
    n as u64
}

/// A smooth envelope in `[0, 1]`, computed from tick counts (never accumulated).
///
/// Shape: a **raised cosine** `(1 − cos πx)/2` for the ramp in and its mirror for the ramp out.
/// It is C¹ (the slope is 0 where a ramp meets the plateau or 0), C∞ inside a ramp; only the
/// second derivative jumps at the ends. A ramp of 0 ticks is a step.
///
/// Schedule: ramp in over ticks `[0, ramp_in]`, plateau at 1, then the stop: ramp out over
/// `ramp_out` ticks starting at the scheduled end `ramp_in + plateau` or earlier if
/// [`request_stop`](Self::request_stop) is called. An early stop starts from the envelope's
/// current value and goes down (`from · (1 + cos πx)/2`), so it never jumps; during a ramp-in
/// the switch point is only C⁰ (the slope changes sign there), on the plateau it is C¹.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    ramp_in_ticks: u64,
    ramp_out_ticks: u64,
    /// First tick of the ramp out.
    stop_tick: u64,
    /// Envelope value at `stop_tick`, where the ramp out starts.
    stop_from: f64,
}

impl Envelope {
    /// An envelope with the given ramp-in, plateau and ramp-out lengths in ticks.
    /// `plateau_ticks = u64::MAX` runs until [`request_stop`](Self::request_stop).
    pub fn new(ramp_in_ticks: u64, plateau_ticks: u64, ramp_out_ticks: u64) -> Self {
        Self {
            ramp_in_ticks,
            ramp_out_ticks,
            stop_tick: ramp_in_ticks.saturating_add(plateau_ticks),
            stop_from: 1.0,
        }
    }

    /// The same from seconds at `tick_rate_hz` (each rounded to whole ticks).
    pub fn from_seconds(
        ramp_in_s: f64,
        plateau_s: f64,
        ramp_out_s: f64,
        tick_rate_hz: f64,
    ) -> Self {
        Self::new(
            seconds_to_ticks(ramp_in_s, tick_rate_hz),
            seconds_to_ticks(plateau_s, tick_rate_hz),
            seconds_to_ticks(ramp_out_s, tick_rate_hz),
        )
    }

    /// Value of the ramp-in/plateau part at `tick` (before any stop).
    #[inline]
    fn rising(&self, tick: u64) -> f64 {
        if tick >= self.ramp_in_ticks {
            1.0
        } else {
            raised_cosine(tick as f64 / self.ramp_in_ticks as f64)
        }
    }

    /// Envelope value at `tick`, in `[0, 1]`.
    #[inline]
    pub fn value(&self, tick: u64) -> f64 {
        if tick < self.stop_tick {
            return self.rising(tick);
        }
        let k = tick - self.stop_tick;
        if k >= self.ramp_out_ticks {
            0.0
        } else {
            let x = k as f64 / self.ramp_out_ticks as f64;
            self.stop_from * (1.0 - raised_cosine(x))
        }
    }

    /// Starts the ramp out at `at_tick` (normally the current tick) if that is earlier than the
    /// stop already scheduled; the ramp out starts from the value the envelope has there. A later
    /// request never postpones a stop.
    pub fn request_stop(&mut self, at_tick: u64) {
        if at_tick < self.stop_tick {
            self.stop_from = self.rising(at_tick);
            self.stop_tick = at_tick;
        }
    }

    /// Whether the ramp out is complete at `tick` (the envelope is 0 from then on).
    pub fn is_finished(&self, tick: u64) -> bool {
        tick >= self.stop_tick.saturating_add(self.ramp_out_ticks)
    }

    /// Whether the ramp in is complete at `tick`.
    pub fn ramp_in_done(&self, tick: u64) -> bool {
        tick >= self.ramp_in_ticks
    }

    /// Length of the ramp in, ticks.
    pub fn ramp_in_ticks(&self) -> u64 {
        self.ramp_in_ticks
    }

    /// Length of the ramp out, ticks.
    pub fn ramp_out_ticks(&self) -> u64 {
        self.ramp_out_ticks
    }

    /// First tick of the ramp out (scheduled or requested).
    pub fn stop_tick(&self) -> u64 {
        self.stop_tick
    }

    /// First tick at which the envelope is 0 for good.
    pub fn end_tick(&self) -> u64 {
        self.stop_tick.saturating_add(self.ramp_out_ticks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape_and_schedule() {
        let e = Envelope::new(10, 5, 10);
        assert_eq!(e.value(0), 0.0);
        assert!((e.value(5) - 0.5).abs() < 1e-15);
        assert_eq!(e.value(10), 1.0);
        assert_eq!(e.value(15), 1.0);
        assert!((e.value(20) - 0.5).abs() < 1e-15);
        assert_eq!(e.value(25), 0.0);
        assert!(!e.is_finished(24));
        assert!(e.is_finished(25));
    }

    #[test]
    fn zero_ramps_are_steps() {
        let e = Envelope::new(0, 3, 0);
        assert_eq!(e.value(0), 1.0);
        assert_eq!(e.value(2), 1.0);
        assert_eq!(e.value(3), 0.0);
        assert!(e.is_finished(3));
    }

    #[test]
    fn early_stop_does_not_jump() {
        let mut e = Envelope::new(100, u64::MAX, 100);
        let before = e.value(30);
        e.request_stop(30);
        assert_eq!(e.value(30), before);
        assert!(e.value(31) <= before);
        assert!(e.is_finished(130));
        // A later request does not postpone it.
        e.request_stop(60);
        assert_eq!(e.stop_tick(), 30);
    }
}
