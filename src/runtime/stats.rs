//! Per-run timing statistics: lateness and work-time histograms, overruns, skipped ticks.

use hdrhistogram::Histogram;
use serde::Serialize;

use super::TickDecision;

/// Largest value the histograms resolve: 10 s. Larger values are recorded as 10 s (the
/// exact maximum lateness and work time are kept separately).
pub const HISTOGRAM_MAX_NS: u64 = 10_000_000_000;

/// Significant decimal digits of the histograms (values below 2048 ns are exact).
const SIGNIFICANT_DIGITS: u8 = 3;

fn ns_to_us(ns: u64) -> f64 {
    ns as f64 / 1_000.0
}

/// Lateness percentiles of a run, in µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatenessSummaryUs {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Exact maximum (not from the histogram; may exceed [`HISTOGRAM_MAX_NS`]).
    pub max: f64,
}

/// Work-time percentiles of a run, in µs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WorkSummaryUs {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Exact maximum.
    pub max: f64,
}

/// The timing quality of a run, as reported (percentiles within 0.1 %: 3 significant
/// digits).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimingSummary {
    /// Ticks that ran (recorded with [`TimingStats::record`]).
    pub ticks: u64,
    /// Wake-up lateness (wake time − deadline); early wake-ups count as 0.
    pub lateness_us: LatenessSummaryUs,
    /// The smallest lateness seen, signed: negative means a tick woke early. 0 if no tick.
    pub lateness_min_us: f64,
    /// Time from wake-up to the end of the tick's work.
    pub work_us: WorkSummaryUs,
    /// Ticks that found the next deadline already past (see [`TickDecision::overrun`]).
    pub overruns: u64,
    /// Ticks skipped, never run (see [`TickDecision::skipped`]).
    pub skipped: u64,
}

/// Accumulates per-tick timing without allocating: the histograms are sized once, for
/// values up to [`HISTOGRAM_MAX_NS`], and never resize.
#[derive(Debug, Clone)]
pub struct TimingStats {
    lateness_ns: Histogram<u64>,
    work_ns: Histogram<u64>,
    ticks: u64,
    overruns: u64,
    skipped_ticks: u64,
    min_lateness_ns: i64,
    max_lateness_ns: i64,
    max_work_ns: u64,
}

impl Default for TimingStats {
    fn default() -> Self {
        Self::new()
    }
}

impl TimingStats {
    /// Empty statistics (allocates the two histograms, ≈ 0.4 MB together).
    pub fn new() -> Self {
        let histogram = || {
            let mut histogram = Histogram::new_with_bounds(1, HISTOGRAM_MAX_NS, SIGNIFICANT_DIGITS)
                .expect("constant histogram bounds are valid");
            // Never resize on the tick path (new_with_bounds starts with auto-resize off).
            histogram.auto(false);
            histogram
        };
        Self {
            lateness_ns: histogram(),
            work_ns: histogram(),
            ticks: 0,
            overruns: 0,
            skipped_ticks: 0,
            min_lateness_ns: i64::MAX,
            max_lateness_ns: i64::MIN,
            max_work_ns: 0,
        }
    }

    /// Records one tick: its lateness (wake − deadline, signed) and its work time.
    /// Allocation-free and O(1).
    pub fn record(&mut self, lateness_ns: i64, work_ns: u64) {
        self.ticks += 1;
        self.min_lateness_ns = self.min_lateness_ns.min(lateness_ns);
        self.max_lateness_ns = self.max_lateness_ns.max(lateness_ns);
        self.max_work_ns = self.max_work_ns.max(work_ns);
        self.lateness_ns
            .saturating_record(u64::try_from(lateness_ns).unwrap_or(0));
        self.work_ns.saturating_record(work_ns);
    }

    /// Counts the overrun and the skipped ticks of a schedule decision.
    pub fn record_decision(&mut self, decision: &TickDecision) {
        self.overruns += u64::from(decision.overrun);
        self.skipped_ticks += decision.skipped;
    }

    /// Ticks recorded.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Overruns counted.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// Ticks skipped.
    pub fn skipped_ticks(&self) -> u64 {
        self.skipped_ticks
    }

    /// Smallest lateness recorded (negative: woke early), `None` before the first tick.
    pub fn min_lateness_ns(&self) -> Option<i64> {
        (self.ticks > 0).then_some(self.min_lateness_ns)
    }

    /// Largest lateness recorded, `None` before the first tick.
    pub fn max_lateness_ns(&self) -> Option<i64> {
        (self.ticks > 0).then_some(self.max_lateness_ns)
    }

    /// The percentiles and counters (allocation-free; call it off the tick path anyway).
    pub fn summary(&self) -> TimingSummary {
        // Histogram values are the top of their bucket: never report above the exact max.
        let max_lateness_ns = u64::try_from(self.max_lateness_ns).unwrap_or(0);
        let lateness_at = |q| ns_to_us(self.lateness_ns.value_at_quantile(q).min(max_lateness_ns));
        let work_at = |q| ns_to_us(self.work_ns.value_at_quantile(q).min(self.max_work_ns));
        let signed_us = |ns: Option<i64>| ns.map_or(0.0, |ns| ns as f64 / 1_000.0);
        TimingSummary {
            ticks: self.ticks,
            lateness_us: LatenessSummaryUs {
                p50: lateness_at(0.5),
                p99: lateness_at(0.99),
                p999: lateness_at(0.999),
                max: signed_us(self.max_lateness_ns()),
            },
            lateness_min_us: signed_us(self.min_lateness_ns()),
            work_us: WorkSummaryUs {
                p50: work_at(0.5),
                p99: work_at(0.99),
                max: ns_to_us(self.max_work_ns),
            },
            overruns: self.overruns,
            skipped: self.skipped_ticks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_summary_is_zero() {
        let summary = TimingStats::new().summary();
        assert_eq!(summary.ticks, 0);
        assert_eq!(summary.lateness_us.max, 0.0);
        assert_eq!(summary.lateness_min_us, 0.0);
        assert_eq!(summary.work_us.p99, 0.0);
    }

    #[test]
    fn percentiles_of_a_known_distribution() {
        let mut stats = TimingStats::new();
        // Lateness 1..=1000 µs once each; work 5 µs.
        for us in 1..=1_000i64 {
            stats.record(us * 1_000, 5_000);
        }
        let summary = stats.summary();
        assert_eq!(summary.ticks, 1_000);
        let close = |got: f64, want: f64| (got - want).abs() <= want * 1e-3;
        assert!(close(summary.lateness_us.p50, 500.0), "{summary:?}");
        assert!(close(summary.lateness_us.p99, 990.0), "{summary:?}");
        assert!(close(summary.lateness_us.p999, 999.0), "{summary:?}");
        assert_eq!(summary.lateness_us.max, 1_000.0);
        assert!(summary.lateness_us.p999 <= summary.lateness_us.max);
        assert_eq!(summary.lateness_min_us, 1.0);
        assert!(close(summary.work_us.p50, 5.0));
        assert_eq!(summary.work_us.max, 5.0);
    }

    #[test]
    fn early_wakeups_count_as_zero_but_min_is_kept() {
        let mut stats = TimingStats::new();
        stats.record(-2_500, 0);
        stats.record(-1_000, 0);
        stats.record(3_000, 0);
        let summary = stats.summary();
        assert_eq!(summary.lateness_us.p50, 0.0);
        assert_eq!(summary.lateness_min_us, -2.5);
        assert_eq!(summary.lateness_us.max, 3.0);
        assert_eq!(stats.min_lateness_ns(), Some(-2_500));
    }

    #[test]
    fn huge_values_saturate_and_exact_max_is_kept() {
        let mut stats = TimingStats::new();
        stats.record(60_000_000_000, 20_000_000_000);
        let summary = stats.summary();
        assert_eq!(summary.lateness_us.max, 60_000_000.0);
        assert_eq!(summary.work_us.max, 20_000_000.0);
        // Histogram percentiles are clamped near the 10 s bound.
        assert!(summary.lateness_us.p50 <= 10_010_000.0, "{summary:?}");
        assert!(summary.lateness_us.p50 >= 9_990_000.0, "{summary:?}");
        // ... and never above the exact maximum.
        let mut stats = TimingStats::new();
        stats.record(37_123, 0);
        assert_eq!(stats.summary().lateness_us.p50, 37.123);
    }

    #[test]
    fn decisions_count_overruns_and_skips() {
        let mut stats = TimingStats::new();
        let on_time = TickDecision {
            tick: 0,
            deadline_ns: 0,
            skipped: 0,
            overrun: false,
        };
        stats.record_decision(&on_time);
        stats.record_decision(&TickDecision {
            tick: 300,
            skipped: 299,
            overrun: true,
            ..on_time
        });
        assert_eq!((stats.overruns(), stats.skipped_ticks()), (1, 299));
        let summary = stats.summary();
        assert_eq!((summary.overruns, summary.skipped), (1, 299));
        let json = serde_json::to_value(summary).unwrap();
        for key in ["ticks", "lateness_us", "work_us", "overruns", "skipped"] {
            assert!(json.get(key).is_some(), "{key}");
        }
        for key in ["p50", "p99", "p999", "max"] {
            assert!(json["lateness_us"].get(key).is_some(), "{key}");
        }
    }
}
