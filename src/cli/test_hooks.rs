//! Fault injection for the integration tests, compiled only with debug assertions (the
//! test profile), never in a release build: `PRECESS_TEST_HANG_AT_TICK=N` makes the tick
//! thread hang for good in the backend write of tick N, as a tick stuck anywhere would,
//! so that the watchdog behind the stop signals can be tested from outside.

use precess::backend::BackendKind;
use precess::backend::{
    BackendError, BackendNotice, DacBackend, DacWriteInfo, EmergencyStop, Telemetry,
};

/// The environment variable naming the tick at which to hang.
pub const HANG_AT_TICK: &str = "PRECESS_TEST_HANG_AT_TICK";

/// Wraps `backend` in a hang at the tick the environment names (or returns it unchanged).
pub fn wrap(backend: Box<dyn DacBackend + Send>) -> Box<dyn DacBackend + Send> {
    match std::env::var(HANG_AT_TICK)
        .ok()
        .and_then(|v| v.parse().ok())
    {
        Some(tick) => Box::new(HangAt {
            inner: backend,
            tick,
        }),
        None => backend,
    }
}

struct HangAt {
    inner: Box<dyn DacBackend + Send>,
    tick: u64,
}

impl DacBackend for HangAt {
    fn kind(&self) -> BackendKind {
        self.inner.kind()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        if tick >= self.tick {
            loop {
                std::thread::park();
            }
        }
        self.inner.write_volts(tick, volts)
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        self.inner.safe_state()
    }
    fn telemetry(&mut self) -> Telemetry {
        self.inner.telemetry()
    }
    fn last_write(&self) -> Option<DacWriteInfo> {
        self.inner.last_write()
    }
    fn take_notice(&mut self) -> Option<BackendNotice> {
        self.inner.take_notice()
    }
    fn emergency_stop(&self) -> Option<EmergencyStop> {
        self.inner.emergency_stop()
    }
}
