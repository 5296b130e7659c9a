//! The fixed-rate tick schedule: absolute deadlines, overrun detection, skip or catch up.
//!
//! Pure logic: no clock is read here, the caller passes `now_ns`.

use serde::{Deserialize, Serialize};

use super::RuntimeError;

const NS_PER_S: u64 = 1_000_000_000;

/// What to do with ticks whose deadline passed while an earlier tick was still running.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunPolicy {
    /// Jump to the first deadline not yet past; the missed ticks are counted in
    /// [`TickDecision::skipped`], never run. Serialised as `"skip"`. The default.
    #[default]
    Skip,
    /// Run every missed tick, back to back without sleeping, until the schedule is caught
    /// up. Serialised as `"catch_up"`.
    CatchUp,
}

/// A tick period for a requested rate, and the rate it really gives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RatePeriod {
    /// The requested rate.
    pub rate_hz: u32,
    /// `round(1e9 / rate_hz)` ns, halves rounded up.
    pub period_ns: u64,
    /// `1e9 / period_ns`: the rate the loop really runs at.
    pub effective_rate_hz: f64,
    /// `true` when `rate_hz` divides 1e9, so `effective_rate_hz == rate_hz`.
    pub exact: bool,
}

/// The period in ns for a rate in Hz.
///
/// The period is `1e9 / rate_hz` rounded to the nearest ns (halves up), so it is exact only
/// when `rate_hz` divides 1e9 (1 kHz → 1 000 000 ns exactly); otherwise the rounding is
/// reported in [`RatePeriod::effective_rate_hz`] and [`RatePeriod::exact`] (3 Hz →
/// 333 333 333 ns, 3.000000003 Hz). Callers computing a phase must use `tick · period_ns`,
/// not `tick / rate_hz`, to stay consistent with the deadlines.
///
/// Errors: [`RuntimeError::InvalidRate`] for 0 Hz and for rates above 2e9 Hz (period would
/// round to 0 ns).
pub fn period_ns_for_rate(rate_hz: u32) -> Result<RatePeriod, RuntimeError> {
    if rate_hz == 0 {
        return Err(RuntimeError::InvalidRate { rate_hz });
    }
    let rate = u64::from(rate_hz);
    let period_ns = (NS_PER_S + rate / 2) / rate;
    if period_ns == 0 {
        return Err(RuntimeError::InvalidRate { rate_hz });
    }
    Ok(RatePeriod {
        rate_hz,
        period_ns,
        effective_rate_hz: NS_PER_S as f64 / period_ns as f64,
        exact: NS_PER_S.is_multiple_of(rate),
    })
}

/// The tick to run next, as decided by [`TickSchedule::next`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct TickDecision {
    /// Index of the tick to run; its phase is `tick · period_ns` after the start.
    pub tick: u64,
    /// `start_ns + tick · period_ns`: sleep until then, then run the tick.
    pub deadline_ns: u64,
    /// Ticks jumped over (never run) just before this one; only [`OverrunPolicy::Skip`]
    /// skips.
    pub skipped: u64,
    /// The tick that was due next had its deadline strictly in the past when `next` was
    /// called: the previous tick (its wake-up lateness plus its work) overran its slot.
    pub overrun: bool,
}

impl TickDecision {
    /// Lateness of this tick: `wake_ns − deadline_ns` (negative if woken early, which
    /// `clock_nanosleep` with `TIMER_ABSTIME` never does). Saturates at the `i64` range.
    pub fn lateness_ns(&self, wake_ns: u64) -> i64 {
        let lateness = i128::from(wake_ns) - i128::from(self.deadline_ns);
        lateness.clamp(i128::from(i64::MIN), i128::from(i64::MAX)) as i64
    }
}

/// Absolute deadlines `start_ns + n · period_ns` (integer arithmetic, so no drift however
/// many ticks) and the overrun policy.
///
/// Call [`next`](Self::next) once before each tick with the current time; the first call
/// (before tick 0) should come before `start_ns`, or it counts as an overrun.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TickSchedule {
    start_ns: u64,
    period_ns: u64,
    policy: OverrunPolicy,
    next_tick: u64,
}

impl TickSchedule {
    /// A schedule whose tick 0 is due at `start_ns`.
    ///
    /// Errors: [`RuntimeError::InvalidPeriod`] if `period_ns` is 0.
    pub fn new(start_ns: u64, period_ns: u64, policy: OverrunPolicy) -> Result<Self, RuntimeError> {
        if period_ns == 0 {
            return Err(RuntimeError::InvalidPeriod { period_ns });
        }
        Ok(Self {
            start_ns,
            period_ns,
            policy,
            next_tick: 0,
        })
    }

    /// Deadline of tick 0.
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// Time between consecutive deadlines.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// What happens after an overrun.
    pub fn policy(&self) -> OverrunPolicy {
        self.policy
    }

    /// The tick that [`next`](Self::next) returns if nothing has overrun.
    pub fn next_tick(&self) -> u64 {
        self.next_tick
    }

    /// `start_ns + tick · period_ns`, computed in `u128` (exact); saturates at `u64::MAX`
    /// (after 584 years of nanoseconds).
    pub fn deadline_ns(&self, tick: u64) -> u64 {
        let deadline = u128::from(self.start_ns) + u128::from(tick) * u128::from(self.period_ns);
        u64::try_from(deadline).unwrap_or(u64::MAX)
    }

    /// The first tick whose deadline is not yet past at `now_ns` (deadline ≥ `now_ns`).
    pub fn first_tick_not_before(&self, now_ns: u64) -> u64 {
        now_ns
            .saturating_sub(self.start_ns)
            .div_ceil(self.period_ns)
    }

    /// Decides the next tick, given the time `now_ns` at which the previous tick finished.
    ///
    /// Let `n` be [`next_tick`](Self::next_tick). If `now_ns ≤ deadline(n)` the answer is
    /// tick `n`, not an overrun. If `now_ns > deadline(n)` (strictly past), it is an
    /// overrun and:
    /// - [`OverrunPolicy::Skip`] answers the first tick `k` with `deadline(k) ≥ now_ns`, and
    ///   `skipped = k − n = ⌈(now_ns − deadline(n)) / period_ns⌉`. Example at 1 kHz: tick
    ///   10 wakes exactly on its deadline and stalls for exactly 300 ms, finishing on
    ///   tick 310's deadline: ticks 11..=309 are skipped (299) and tick 310 runs at once
    ///   with lateness 0. One more ns of stall (or any work time up to 1 ms) makes it 300
    ///   skipped, tick 311 next.
    /// - [`OverrunPolicy::CatchUp`] answers tick `n` anyway (its deadline is past, so the
    ///   caller's sleep returns at once): the late ticks run back to back. In the example
    ///   ticks 11..=310 (300 ticks) run without sleeping, 299 of them flagged `overrun`.
    pub fn next(&mut self, now_ns: u64) -> TickDecision {
        let due = self.next_tick;
        let due_deadline_ns = self.deadline_ns(due);
        let overrun = now_ns > due_deadline_ns;
        let tick = match self.policy {
            OverrunPolicy::Skip if overrun => self.first_tick_not_before(now_ns),
            _ => due,
        };
        self.next_tick = tick.saturating_add(1);
        TickDecision {
            tick,
            deadline_ns: self.deadline_ns(tick),
            skipped: tick - due,
            overrun,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::{Clock, VirtualClock};

    const MS: u64 = 1_000_000;

    fn schedule(start_ns: u64, period_ns: u64, policy: OverrunPolicy) -> TickSchedule {
        TickSchedule::new(start_ns, period_ns, policy).unwrap()
    }

    /// One tick on the virtual clock: decide, sleep, return (decision, lateness).
    fn step(clock: &mut VirtualClock, schedule: &mut TickSchedule) -> (TickDecision, i64) {
        let decision = schedule.next(clock.now_ns());
        clock.sleep_until_ns(decision.deadline_ns);
        (decision, decision.lateness_ns(clock.now_ns()))
    }

    #[test]
    fn ten_million_ticks_end_exactly_on_start_plus_n_periods() {
        // 3 Hz has a rounded period (333 333 333 ns); the start is not a multiple of it.
        let period_ns = period_ns_for_rate(3).unwrap().period_ns;
        let start_ns = 123_456_789;
        let n: u64 = 10_000_000;
        for policy in [OverrunPolicy::Skip, OverrunPolicy::CatchUp] {
            let mut clock = VirtualClock::new();
            let mut schedule = schedule(start_ns, period_ns, policy);
            for expected_tick in 0..n {
                let (decision, lateness_ns) = step(&mut clock, &mut schedule);
                assert_eq!(decision.tick, expected_tick);
                assert_eq!(decision.skipped, 0);
                assert!(!decision.overrun);
                assert_eq!(lateness_ns, 0);
            }
            let (decision, _) = step(&mut clock, &mut schedule);
            assert_eq!(decision.tick, n);
            assert_eq!(clock.now_ns(), start_ns + n * period_ns);
            assert_eq!(decision.deadline_ns, 123_456_789 + 3_333_333_330_000_000);
        }
    }

    /// Runs ticks 0..=10 on time, stalls `stall_ns` inside tick 10, returns what follows.
    fn after_stall(policy: OverrunPolicy, stall_ns: u64) -> (VirtualClock, TickSchedule) {
        let mut clock = VirtualClock::new();
        let mut schedule = schedule(0, MS, policy);
        for _ in 0..=10 {
            step(&mut clock, &mut schedule);
        }
        assert_eq!(clock.now_ns(), 10 * MS);
        clock.advance_ns(stall_ns);
        (clock, schedule)
    }

    #[test]
    fn skip_after_exact_300_ms_stall_skips_299_and_runs_tick_310_on_time() {
        let (mut clock, mut schedule) = after_stall(OverrunPolicy::Skip, 300 * MS);
        let (decision, lateness_ns) = step(&mut clock, &mut schedule);
        assert_eq!(
            decision,
            TickDecision {
                tick: 310,
                deadline_ns: 310 * MS,
                skipped: 299,
                overrun: true
            }
        );
        assert_eq!(lateness_ns, 0);
        let (decision, _) = step(&mut clock, &mut schedule);
        assert_eq!(
            (decision.tick, decision.skipped, decision.overrun),
            (311, 0, false)
        );
        assert_eq!(clock.now_ns(), 311 * MS);
    }

    #[test]
    fn skip_after_300_ms_stall_plus_work_skips_300() {
        for extra_ns in [1, 500_000, MS - 1, MS] {
            let (mut clock, mut schedule) = after_stall(OverrunPolicy::Skip, 300 * MS + extra_ns);
            let (decision, lateness_ns) = step(&mut clock, &mut schedule);
            assert_eq!(
                (decision.tick, decision.skipped),
                (311, 300),
                "extra {extra_ns}"
            );
            assert!(decision.overrun);
            assert_eq!(lateness_ns, 0);
            assert_eq!(clock.now_ns(), 311 * MS);
        }
        let (mut clock, mut schedule) = after_stall(OverrunPolicy::Skip, 301 * MS + 1);
        let (decision, _) = step(&mut clock, &mut schedule);
        assert_eq!((decision.tick, decision.skipped), (312, 301));
    }

    #[test]
    fn skipped_formula_is_ceil_of_lateness_over_period() {
        let period_ns = 1_000;
        for late_ns in 1..5_000 {
            let mut schedule = schedule(0, period_ns, OverrunPolicy::Skip);
            let decision = schedule.next(late_ns);
            assert_eq!(decision.skipped, late_ns.div_ceil(period_ns));
            assert!(decision.deadline_ns >= late_ns);
            assert!(decision.deadline_ns - late_ns < period_ns);
        }
    }

    #[test]
    fn catch_up_after_300_ms_stall_runs_300_ticks_back_to_back() {
        let (mut clock, mut schedule) = after_stall(OverrunPolicy::CatchUp, 300 * MS);
        let stall_end_ns = clock.now_ns();
        let mut back_to_back = 0;
        let mut overruns = 0;
        let mut first_lateness_ns = None;
        loop {
            let (decision, lateness_ns) = step(&mut clock, &mut schedule);
            assert_eq!(decision.skipped, 0);
            if clock.now_ns() != stall_end_ns {
                // The first tick that had to sleep: caught up.
                assert_eq!(
                    (decision.tick, decision.overrun, lateness_ns),
                    (311, false, 0)
                );
                break;
            }
            assert_eq!(decision.tick, 11 + back_to_back);
            first_lateness_ns.get_or_insert(lateness_ns);
            back_to_back += 1;
            overruns += u64::from(decision.overrun);
        }
        assert_eq!(back_to_back, 300);
        assert_eq!(overruns, 299);
        assert_eq!(first_lateness_ns, Some(299 * MS as i64));
    }

    #[test]
    fn first_call_after_start_is_an_overrun() {
        let mut skip = schedule(1_000, 100, OverrunPolicy::Skip);
        assert_eq!(
            skip.next(1_250),
            TickDecision {
                tick: 3,
                deadline_ns: 1_300,
                skipped: 3,
                overrun: true
            }
        );
        let mut on_time = schedule(1_000, 100, OverrunPolicy::Skip);
        assert!(!on_time.next(1_000).overrun);
        let mut catch_up = schedule(1_000, 100, OverrunPolicy::CatchUp);
        assert_eq!(catch_up.next(1_250).tick, 0);
        assert_eq!(catch_up.next(1_250).tick, 1);
    }

    #[test]
    fn lateness_is_signed_and_saturating() {
        let decision = TickDecision {
            tick: 0,
            deadline_ns: 1_000,
            skipped: 0,
            overrun: false,
        };
        assert_eq!(decision.lateness_ns(1_250), 250);
        assert_eq!(decision.lateness_ns(900), -100);
        let far = TickDecision {
            deadline_ns: u64::MAX,
            ..decision
        };
        assert_eq!(far.lateness_ns(0), i64::MIN);
    }

    #[test]
    fn deadlines_are_exact_and_saturate() {
        let schedule = schedule(7, 1_000_000, OverrunPolicy::Skip);
        assert_eq!(schedule.deadline_ns(1_000_000), 7 + 1_000_000_000_000);
        assert_eq!(schedule.deadline_ns(u64::MAX), u64::MAX);
        assert_eq!(schedule.first_tick_not_before(0), 0);
        assert_eq!(schedule.first_tick_not_before(7), 0);
        assert_eq!(schedule.first_tick_not_before(8), 1);
        assert_eq!(schedule.first_tick_not_before(1_000_007), 1);
        assert!(matches!(
            TickSchedule::new(0, 0, OverrunPolicy::Skip),
            Err(RuntimeError::InvalidPeriod { period_ns: 0 })
        ));
    }

    #[test]
    fn period_for_rate_reports_rounding() {
        let khz = period_ns_for_rate(1_000).unwrap();
        assert_eq!(
            (khz.period_ns, khz.exact, khz.effective_rate_hz),
            (1_000_000, true, 1e3)
        );
        let three = period_ns_for_rate(3).unwrap();
        assert_eq!((three.period_ns, three.exact), (333_333_333, false));
        assert!((three.effective_rate_hz - 3.000_000_003).abs() < 1e-9);
        assert_eq!(period_ns_for_rate(7).unwrap().period_ns, 142_857_143);
        assert_eq!(period_ns_for_rate(1).unwrap().period_ns, 1_000_000_000);
        assert_eq!(period_ns_for_rate(2_000_000_000).unwrap().period_ns, 1);
        for rate_hz in [0, 2_000_000_001, u32::MAX] {
            assert!(matches!(
                period_ns_for_rate(rate_hz),
                Err(RuntimeError::InvalidRate { .. })
            ));
        }
    }

    #[test]
    fn policy_serde_is_lower_snake_case() {
        assert_eq!(
            serde_json::to_string(&OverrunPolicy::Skip).unwrap(),
            "\"skip\""
        );
        assert_eq!(
            serde_json::to_string(&OverrunPolicy::CatchUp).unwrap(),
            "\"catch_up\""
        );
        let parsed: OverrunPolicy = serde_json::from_str("\"catch_up\"").unwrap();
        assert_eq!(parsed, OverrunPolicy::CatchUp);
        assert!(serde_json::from_str::<OverrunPolicy>("\"CatchUp\"").is_err());
        assert_eq!(OverrunPolicy::default(), OverrunPolicy::Skip);
    }

    proptest::proptest! {
        /// Random stalls: tick indices only move forward by 1 + skipped, deadlines stay on
        /// the grid, skip never leaves a late tick, catch-up never skips.
        #[test]
        fn random_stalls_keep_the_grid(
            stalls_ns in proptest::collection::vec(0u64..5_000_000, 1..200),
            catch_up in proptest::bool::ANY,
        ) {
            let policy = if catch_up { OverrunPolicy::CatchUp } else { OverrunPolicy::Skip };
            let period_ns = 1_000_000;
            let mut clock = VirtualClock::starting_at(5);
            let mut schedule = schedule(17, period_ns, policy);
            let mut expected_tick = 0;
            let mut ran = 0u64;
            let mut skipped = 0u64;
            for stall_ns in stalls_ns {
                let (decision, lateness_ns) = step(&mut clock, &mut schedule);
                proptest::prop_assert_eq!(decision.tick, expected_tick + decision.skipped);
                proptest::prop_assert_eq!(decision.deadline_ns, 17 + decision.tick * period_ns);
                proptest::prop_assert!(lateness_ns >= 0);
                if policy == OverrunPolicy::Skip {
                    proptest::prop_assert_eq!(lateness_ns, 0);
                } else {
                    proptest::prop_assert_eq!(decision.skipped, 0);
                }
                ran += 1;
                skipped += decision.skipped;
                expected_tick = decision.tick + 1;
                clock.advance_ns(stall_ns);
            }
            proptest::prop_assert_eq!(ran + skipped, expected_tick);
        }
    }
}
