//! A mock D/A backend that records every write, for asserting the exact sequence of
//! voltages; it can be told to fail from a tick on.

use precess::backend::BackendKind;
use precess::backend::{BackendError, DacBackend, ErrorKind};

/// Records every write (the last one overwritten beyond 4 million, for 1e7-tick runs).
#[derive(Default)]
pub struct Recorder {
    /// (tick, volts) of every write.
    pub writes: Vec<(u64, [f64; 3])>,
    /// From this tick on, every write fails with this kind.
    pub fail_at: Option<(u64, ErrorKind)>,
    /// Calls of `safe_state`.
    pub safe_states: u32,
}

impl DacBackend for Recorder {
    fn kind(&self) -> BackendKind {
        BackendKind::Sim
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        if let Some((t, kind)) = self.fail_at
            && tick >= t
        {
            return Err(BackendError::new(kind, BackendKind::Sim, "injected"));
        }
        if self.writes.len() < 4_000_000 {
            self.writes.push((tick, volts));
        } else {
            self.writes[3_999_999] = (tick, volts);
        }
        Ok(())
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        self.safe_states += 1;
        Ok(())
    }
}
