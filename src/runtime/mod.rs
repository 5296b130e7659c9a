//! `runtime`: clocks, the fixed-rate tick schedule, real-time setup and timing statistics
//! (SPEC §5).

mod clock;
mod error;
mod rt;
mod schedule;
mod stats;

pub use clock::{Clock, MonotonicClock, VirtualClock};
pub use error::RuntimeError;
pub use rt::{RealtimeOptions, RealtimeReport, RtOutcome, apply};
pub use schedule::{OverrunPolicy, RatePeriod, TickDecision, TickSchedule, period_ns_for_rate};
pub use stats::{LatenessSummaryUs, TimingStats, TimingSummary, WorkSummaryUs};
