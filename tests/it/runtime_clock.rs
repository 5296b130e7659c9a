//! Integration tests of the runtime's public API: virtual-clock determinism, the schedule on
//! the real monotonic clock, and the allocation-free tick path.
//!
//! Timing assertions are sanity bounds only: this VM stalls 47–300 ms at times.

use precess::runtime::{
    Clock, MonotonicClock, OverrunPolicy, TickDecision, TickSchedule, TimingStats, VirtualClock,
};

fn allocations() -> u64 {
    crate::common::alloc::thread_allocations()
}

/// A simulated run: 1 kHz, a stall every 997 ticks; returns (tick, deadline, wake) per tick.
fn virtual_run(policy: OverrunPolicy) -> Vec<(u64, u64, u64)> {
    let mut clock = VirtualClock::new();
    let mut schedule = TickSchedule::new(1_000_000, 1_000_000, policy).unwrap();
    let mut trace = Vec::with_capacity(20_000);
    for i in 0..20_000u64 {
        let decision = schedule.next(clock.now_ns());
        clock.sleep_until_ns(decision.deadline_ns);
        trace.push((decision.tick, decision.deadline_ns, clock.now_ns()));
        // Work of 1–300 µs, and a 2.5–52.5 ms stall now and then.
        clock.advance_ns(1_000 + (i * 7_919) % 300_000);
        if i % 997 == 996 {
            clock.advance_ns(2_500_000 + (i * 104_729) % 50_000_000);
        }
    }
    trace
}

#[test]
fn virtual_clock_runs_are_bit_identical() {
    for policy in [OverrunPolicy::Skip, OverrunPolicy::CatchUp] {
        let first = virtual_run(policy);
        let second = virtual_run(policy);
        assert_eq!(first, second, "{policy:?}");
        // Deadlines stay on the grid whatever the stalls.
        for &(tick, deadline_ns, wake_ns) in &first {
            assert_eq!(deadline_ns, 1_000_000 + tick * 1_000_000);
            assert!(wake_ns >= deadline_ns);
        }
    }
    // Skip jumps ahead in tick index; catch-up runs every index.
    let skip = virtual_run(OverrunPolicy::Skip);
    let catch_up = virtual_run(OverrunPolicy::CatchUp);
    assert!(skip.last().unwrap().0 > 20_000);
    assert_eq!(catch_up.last().unwrap().0, 19_999);
}

#[test]
fn monotonic_schedule_never_wakes_early() {
    let mut clock = MonotonicClock::new().unwrap();
    let period_ns = 1_000_000;
    let t0_ns = clock.now_ns();
    let start_ns = t0_ns + period_ns;
    let mut schedule = TickSchedule::new(start_ns, period_ns, OverrunPolicy::Skip).unwrap();
    let mut stats = TimingStats::new();
    let mut now_ns = clock.now_ns();
    let mut last_tick = 0;
    loop {
        let decision = schedule.next(now_ns);
        if decision.tick >= 200 {
            break;
        }
        stats.record_decision(&decision);
        clock.sleep_until_ns(decision.deadline_ns);
        let wake_ns = clock.now_ns();
        let lateness_ns = decision.lateness_ns(wake_ns);
        assert!(
            lateness_ns >= 0,
            "tick {} woke {lateness_ns} ns early",
            decision.tick
        );
        now_ns = clock.now_ns();
        stats.record(lateness_ns, now_ns - wake_ns);
        last_tick = decision.tick;
    }
    let elapsed_ns = now_ns - t0_ns;
    // 200 deadlines 1 ms apart starting 1 ms after t0: the last one is 200 ms after t0.
    assert!(elapsed_ns >= 199_000_000, "elapsed {elapsed_ns} ns");
    assert!(elapsed_ns < 5_000_000_000, "elapsed {elapsed_ns} ns");
    assert_eq!(last_tick, 199);
    let summary = stats.summary();
    assert_eq!(summary.ticks + summary.skipped, 200);
    assert!(summary.lateness_min_us >= 0.0);
    println!("200 ticks at 1 kHz, no RT settings: {summary:?}");
}

#[test]
fn tick_path_does_not_allocate() {
    let mut clock = MonotonicClock::new().unwrap();
    let mut virtual_clock = VirtualClock::new();
    let mut schedule = TickSchedule::new(clock.now_ns(), 100_000, OverrunPolicy::Skip).unwrap();
    let mut stats = TimingStats::new();
    let before = allocations();
    let mut now_ns = clock.now_ns();
    for i in 0..500i64 {
        let decision: TickDecision = schedule.next(now_ns);
        stats.record_decision(&decision);
        clock.sleep_until_ns(decision.deadline_ns);
        virtual_clock.sleep_until_ns(decision.deadline_ns);
        virtual_clock.advance_ns(1);
        let wake_ns = clock.now_ns();
        now_ns = clock.now_ns();
        stats.record(decision.lateness_ns(wake_ns), now_ns - wake_ns);
        // Values across the histogram range, negative and beyond its maximum too.
        stats.record(i * 37_000_000 - 1_000, (i as u64) << 28);
        std::hint::black_box(stats.summary());
    }
    assert_eq!(allocations() - before, 0);
    // The counter does count.
    std::hint::black_box(Vec::<u8>::with_capacity(1));
    assert_eq!(allocations() - before, 1);
    assert_eq!(stats.ticks(), 1_000);
}
