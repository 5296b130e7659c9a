//! Pacing: the I/O thread never puts a code set on the wire that steps from the previous one
//! by more than the slew limit allows over the time between the two sends (plus one tick's
//! step). The tick's chain limits the slew per tick; a link that falls behind (an I/O thread
//! descheduled between taking a code set and writing it, a full window) would otherwise send
//! a stale code set and then, at once, the newest one — a step the far end applies in a
//! fraction of a millisecond. Paced, it holds the newest code set until the step is allowed
//! (a hold, then a step within the slew limit over the hold), and it always sends the newest
//! code set, never a superseded one.

use std::time::Instant;

use super::io_thread::{Shared, TxCodes};
use crate::wire::calibration::{Calibration, Channel};

use std::sync::atomic::Ordering;

/// The slew limit the I/O thread paces its code sets with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacing {
    /// Slew-rate limit, V/s (the `[limits] slew_v_per_s` the tick's chain applies).
    pub slew_v_per_s: f64,
    /// The chain's largest step per tick, V (`slew_v_per_s / loop.rate_hz`): allowed between
    /// two sends however close together.
    pub tick_step_v: f64,
}

impl Pacing {
    /// Pacing for a chain with `slew_v_per_s` at `tick_rate_hz`.
    pub fn new(slew_v_per_s: f64, tick_rate_hz: f64) -> Self {
        Self {
            slew_v_per_s,
            tick_step_v: slew_v_per_s / tick_rate_hz,
        }
    }

    /// No pacing (every code set goes out as soon as the link takes it).
    pub fn unlimited() -> Self {
        Self {
            slew_v_per_s: f64::INFINITY,
            tick_step_v: f64::INFINITY,
        }
    }
}

/// The code set waiting to go out, and the last one sent.
#[derive(Debug, Clone)]
pub(crate) struct Paced {
    pacing: Pacing,
    cal: Calibration,
    lsb_v: [f64; 3],
    last: Option<(Instant, [i32; 3])>,
    pending: Option<TxCodes>,
}

impl Paced {
    /// Pacing with `cal`'s codes.
    pub(crate) fn new(pacing: Pacing, cal: Calibration) -> Self {
        let lsb_v =
            Channel::ALL.map(|ch| (cal.code_to_volts(ch, 1) - cal.code_to_volts(ch, 0)).abs());
        Self {
            pacing,
            cal,
            lsb_v,
            last: None,
            pending: None,
        }
    }

    /// `codes` went out at `now` outside the pacing (the 0 V codes of a start-up or a safe
    /// state); what was pending is dropped.
    pub(crate) fn restart(&mut self, codes: [i32; 3], now: Instant) {
        self.last = Some((now, codes));
        self.pending = None;
    }

    /// Takes what the tick queued: the newest code set waits, older ones are superseded
    /// (counted in [`Shared::overwritten`]).
    pub(crate) fn offer(&mut self, shared: &Shared) {
        while let Some(c) = shared.queue.pop() {
            if self.pending.replace(c).is_some() {
                shared.overwritten.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Whether going from `from` to `to` `elapsed_s` after sending `from` is within the
    /// slew limit (per channel, plus one tick's step and two LSB).
    fn allowed(&self, from: [i32; 3], to: [i32; 3], elapsed_s: f64) -> bool {
        if self.pacing.slew_v_per_s.is_infinite() {
            return true;
        }
        Channel::ALL.into_iter().all(|ch| {
            let i = ch.index();
            let step =
                (self.cal.code_to_volts(ch, to[i]) - self.cal.code_to_volts(ch, from[i])).abs();
            step <= self.pacing.slew_v_per_s * elapsed_s
                + self.pacing.tick_step_v
                + 2.0 * self.lsb_v[i]
        })
    }

    /// The code set to send at `now`, if one is pending and its step is allowed (it is then
    /// the last one sent).
    pub(crate) fn next(&mut self, now: Instant) -> Option<TxCodes> {
        let p = self.pending?;
        if let Some((at, from)) = self.last {
            let elapsed_s = now.saturating_duration_since(at).as_secs_f64();
            if !self.allowed(from, p.codes, elapsed_s) {
                return None;
            }
        }
        self.pending = None;
        self.last = Some((now, p.codes));
        Some(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::calibration::example_channel;
    use std::time::Duration;

    fn paced() -> (Paced, std::sync::Arc<Shared>) {
        let cal = Calibration::new([example_channel(); 3]).unwrap();
        (
            Paced::new(Pacing::new(20_000.0, 1000.0), cal),
            Shared::new(),
        )
    }

    /// Codes for `v` volts on every channel.
    fn codes(p: &Paced, v: f64) -> [i32; 3] {
        Channel::ALL.map(|ch| p.cal.volts_to_code(ch, v).code)
    }

    #[test]
    fn the_newest_goes_out_and_steps_wait_for_their_time() {
        let (mut p, shared) = paced();
        let t0 = Instant::now();
        p.restart(codes(&p, 0.0), t0);
        for (seq, v) in [(1u16, 5.0), (2, 10.0), (3, 15.0)] {
            shared.queue.force_push(TxCodes {
                seq,
                codes: codes(&p, v),
            });
        }
        p.offer(&shared);
        assert_eq!(shared.overwritten.load(Ordering::Relaxed), 2);
        // 15 V in the same instant: within one tick's step (20 V).
        assert_eq!(p.next(t0).map(|c| c.seq), Some(3));
        // 100 V more at once: held...
        shared.queue.force_push(TxCodes {
            seq: 4,
            codes: codes(&p, 115.0),
        });
        p.offer(&shared);
        assert_eq!(p.next(t0 + Duration::from_millis(1)), None);
        // ... until the slew limit allows it (100 V at 20 kV/s: 5 ms, less one tick's 20 V).
        assert_eq!(p.next(t0 + Duration::from_millis(3)), None);
        assert_eq!(
            p.next(t0 + Duration::from_millis(4)).map(|c| c.seq),
            Some(4)
        );
        assert_eq!(
            p.next(t0 + Duration::from_millis(5)),
            None,
            "nothing pending"
        );
    }

    #[test]
    fn unlimited_pacing_sends_at_once() {
        let cal = Calibration::new([example_channel(); 3]).unwrap();
        let mut p = Paced::new(Pacing::unlimited(), cal);
        let shared = Shared::new();
        let t0 = Instant::now();
        p.restart([0; 3], t0);
        shared.queue.force_push(TxCodes {
            seq: 1,
            codes: [30_000; 3],
        });
        p.offer(&shared);
        assert!(p.next(t0).is_some());
    }
}
