//! What other threads hold of a running loop: the stop counter they raise and the progress
//! they read (both lock-free).

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

/// Signals received (SIGINT/SIGTERM), counted by whoever handles them.
#[derive(Debug, Clone, Default)]
pub struct StopSignal(Arc<AtomicU32>);

impl StopSignal {
    /// A fresh counter.
    pub fn new() -> Self {
        Self::default()
    }
    /// Records one signal.
    pub fn raise(&self) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }
    /// Signals so far.
    pub fn count(&self) -> u32 {
        self.0.load(Ordering::SeqCst)
    }
}

/// Progress published by the tick thread for a monitor (lock-free).
#[derive(Debug, Clone, Default)]
pub struct Progress {
    tick: Arc<AtomicU64>,
    theta_bits: Arc<AtomicU64>,
}

impl Progress {
    /// A fresh progress record.
    pub fn new() -> Self {
        Self::default()
    }
    /// The last tick run.
    pub fn tick(&self) -> u64 {
        self.tick.load(Ordering::Relaxed)
    }
    /// The last simulated θ (unwrapped), if any.
    pub fn theta(&self) -> f64 {
        f64::from_bits(self.theta_bits.load(Ordering::Relaxed))
    }
    /// Publishes the tick just run.
    pub(super) fn publish_tick(&self, tick: u64) {
        self.tick.store(tick, Ordering::Relaxed);
    }
    /// Publishes the simulated θ (unwrapped) of the tick.
    pub(super) fn publish_theta(&self, theta_rad: f64) {
        self.theta_bits
            .store(theta_rad.to_bits(), Ordering::Relaxed);
    }
}
