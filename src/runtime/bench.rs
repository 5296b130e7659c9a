//! `precess bench loop`: the tick loop with no work, measured on this machine.

use std::hint::black_box;

use serde::Serialize;

use super::{
    Clock, LatenessSummaryUs, MonotonicClock, OverrunPolicy, RealtimeOptions, RealtimeReport,
    RuntimeError, TickDecision, TickSchedule, TimingStats, WorkSummaryUs, apply,
    period_ns_for_rate, release_cpu_dma_latency,
};

/// The result of [`bench_loop`]. Serialises to the SPEC §9 shape `{"rate_hz", "ticks",
/// "lateness_us": {"p50", "p99", "p999", "max"}, "overruns"}` plus the extra fields below.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchLoopReport {
    /// Requested tick rate.
    pub rate_hz: u32,
    /// Ticks that ran (skipped ticks excluded).
    pub ticks: u64,
    /// Wake-up lateness percentiles.
    pub lateness_us: LatenessSummaryUs,
    /// Ticks that found the next deadline already past.
    pub overruns: u64,
    /// Smallest signed lateness (negative would mean an early wake-up).
    pub lateness_min_us: f64,
    /// Time from wake-up to the end of the (near-empty) tick.
    pub work_us: WorkSummaryUs,
    /// Ticks skipped after overruns (policy `skip`).
    pub skipped: u64,
    /// The tick period used.
    pub period_ns: u64,
    /// `1e9 / period_ns`.
    pub effective_rate_hz: f64,
    /// Requested duration.
    pub seconds: f64,
    /// What real-time settings the tick thread obtained.
    pub realtime: RealtimeReport,
}

/// Runs an empty tick loop at `rate_hz` for `seconds` on a dedicated thread (with `opts`
/// applied to it) using [`MonotonicClock`], a [`TickSchedule`] with
/// [`OverrunPolicy::Skip`] and [`TimingStats`], and reports the timing.
///
/// The run covers `round(seconds · effective rate)` deadlines; skipped ticks count towards
/// the duration but not towards `ticks`. Blocks for about `seconds`.
///
/// A CPU DMA latency request in `opts` is released when the run ends (see
/// [`release_cpu_dma_latency`]); `mlockall` stays in force.
///
/// Errors: invalid rate or duration; the thread could not be spawned or panicked; the
/// monotonic clock cannot be read. Real-time settings that are refused are reported in
/// [`BenchLoopReport::realtime`], not as errors.
pub fn bench_loop(
    rate_hz: u32,
    seconds: f64,
    opts: &RealtimeOptions,
) -> Result<BenchLoopReport, RuntimeError> {
    let rate = period_ns_for_rate(rate_hz)?;
    if !seconds.is_finite() || seconds <= 0.0 {
        return Err(RuntimeError::InvalidDuration { seconds });
    }
    let deadlines = ((seconds * 1e9 / rate.period_ns as f64).round() as u64).max(1);
    let opts = *opts;
    let period_ns = rate.period_ns;
    let handle = std::thread::Builder::new()
        .name("precess-tick".into())
        .spawn(move || -> Result<_, RuntimeError> {
            let realtime = apply(&opts);
            let mut clock = MonotonicClock::new()?;
            let mut stats = TimingStats::new();
            let start_ns = clock.now_ns() + period_ns;
            let mut schedule = TickSchedule::new(start_ns, period_ns, OverrunPolicy::Skip)?;
            let mut now_ns = clock.now_ns();
            loop {
                let decision = schedule.next(now_ns);
                if decision.tick >= deadlines {
                    // A stall that skipped past the end: count the skipped ticks that were
                    // still inside the run, so ticks + skipped = deadlines always.
                    let due = decision.tick - decision.skipped;
                    if due < deadlines {
                        stats.record_decision(&TickDecision {
                            skipped: deadlines - due,
                            ..decision
                        });
                    }
                    break;
                }
                stats.record_decision(&decision);
                clock.sleep_until_ns(decision.deadline_ns);
                let wake_ns = clock.now_ns();
                black_box(decision.tick);
                now_ns = clock.now_ns();
                stats.record(decision.lateness_ns(wake_ns), now_ns - wake_ns);
            }
            Ok((stats.summary(), realtime))
        })
        .map_err(RuntimeError::Spawn)?;
    let joined = handle.join().map_err(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "non-string panic payload".into());
        RuntimeError::TickThreadPanicked(message)
    });
    if opts.cpu_dma_latency_us.is_some() {
        release_cpu_dma_latency();
    }
    let (summary, realtime) = joined??;
    Ok(BenchLoopReport {
        rate_hz,
        ticks: summary.ticks,
        lateness_us: summary.lateness_us,
        overruns: summary.overruns,
        lateness_min_us: summary.lateness_min_us,
        work_us: summary.work_us,
        skipped: summary.skipped,
        period_ns,
        effective_rate_hz: rate.effective_rate_hz,
        seconds,
        realtime,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_run_has_the_spec_shape() {
        let report = bench_loop(1_000, 0.05, &RealtimeOptions::none()).unwrap();
        assert_eq!(report.rate_hz, 1_000);
        assert_eq!(report.ticks + report.skipped, 50);
        assert!(report.lateness_min_us >= 0.0);
        let json = serde_json::to_value(&report).unwrap();
        for key in ["rate_hz", "ticks", "lateness_us", "overruns"] {
            assert!(json.get(key).is_some(), "{key}");
        }
        for key in ["p50", "p99", "p999", "max"] {
            assert!(json["lateness_us"][key].is_number(), "{key}");
        }
        assert_eq!(json["realtime"]["sched_fifo"], "not_requested");
    }

    #[test]
    fn bad_input_is_rejected() {
        let none = RealtimeOptions::none();
        assert!(matches!(
            bench_loop(0, 1.0, &none),
            Err(RuntimeError::InvalidRate { rate_hz: 0 })
        ));
        for seconds in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                bench_loop(1_000, seconds, &none),
                Err(RuntimeError::InvalidDuration { .. })
            ));
        }
    }

    /// `cargo test -j1 --lib runtime::bench -- --ignored --nocapture`: 5 s at 1 kHz with
    /// best-effort real-time settings; prints the JSON report.
    #[test]
    #[ignore = "takes 5 s; prints the measured loop timing"]
    fn bench_loop_5_s_best_effort() {
        let report = bench_loop(1_000, 5.0, &RealtimeOptions::best_effort()).unwrap();
        println!("{}", serde_json::to_string_pretty(&report).unwrap());
        println!("realtime: {}", report.realtime);
        assert!(report.ticks > 0);
    }
}
