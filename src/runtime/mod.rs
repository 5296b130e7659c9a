//! `runtime`: clocks, the fixed-rate tick schedule, real-time setup and timing statistics
//! (SPEC §5).

mod clock;
mod error;

pub use clock::{Clock, MonotonicClock, VirtualClock};
pub use error::RuntimeError;
