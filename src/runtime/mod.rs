//! `runtime`: clocks, the fixed-rate tick schedule, real-time setup and timing statistics
//! (SPEC §5).
//!
//! The pieces compose as follows (this is what [`bench_loop`] does):
//!
//! ```no_run
//! use precess::runtime::{Clock, MonotonicClock, OverrunPolicy, TickSchedule, TimingStats};
//!
//! let mut clock = MonotonicClock::new().unwrap();
//! let period_ns = 1_000_000; // 1 kHz
//! let start_ns = clock.now_ns() + period_ns;
//! let mut schedule = TickSchedule::new(start_ns, period_ns, OverrunPolicy::Skip).unwrap();
//! let mut stats = TimingStats::new();
//! let mut now_ns = clock.now_ns();
//! for _ in 0..1000 {
//!     let decision = schedule.next(now_ns);
//!     stats.record_decision(&decision);
//!     clock.sleep_until_ns(decision.deadline_ns);
//!     let wake_ns = clock.now_ns();
//!     // ... the tick's work for `decision.tick`, at phase tick · period ...
//!     now_ns = clock.now_ns();
//!     stats.record(decision.lateness_ns(wake_ns), now_ns - wake_ns);
//! }
//! println!("{}", serde_json::to_string(&stats.summary()).unwrap());
//! ```

mod bench;
mod clock;
pub mod control_loop;
mod error;
mod rt;
mod schedule;
pub mod signals;
mod stats;

pub use bench::{BenchLoopReport, bench_loop};
pub use clock::{Clock, MonotonicClock, VirtualClock};
pub use error::RuntimeError;
pub use rt::{RealtimeOptions, RealtimeReport, RtOutcome, apply, release_cpu_dma_latency};
pub use schedule::{OverrunPolicy, RatePeriod, TickDecision, TickSchedule, period_ns_for_rate};
pub use stats::{HISTOGRAM_MAX_NS, LatenessSummaryUs, TimingStats, TimingSummary, WorkSummaryUs};
