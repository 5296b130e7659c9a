//! D/A backends (SPEC §6): one small trait for the role "write three voltages; go to the safe
//! state", with an error whose [`ErrorKind`] drives the control loop's reaction.
//!
//! Configuration is out of the trait's scope: a factory builds a backend from a validated
//! config; the trait only does I/O.

pub mod calibration;
pub mod canopen;
pub mod serial_frame;
pub mod slcan;

use std::fmt;

/// What kind of failure a backend reports; the loop decides between retry and safe state on
/// this alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The device did not answer in time (acknowledgement, SDO response, ...).
    Timeout,
    /// The link is gone (port vanished, interface down, peer closed).
    Disconnected,
    /// The CAN controller went bus-off.
    BusOff,
    /// The peer answered with something the protocol does not allow.
    Protocol,
    /// Anything else.
    Other,
}

impl ErrorKind {
    /// Stable lower-case name used in logs and JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::Disconnected => "disconnected",
            ErrorKind::BusOff => "bus_off",
            ErrorKind::Protocol => "protocol",
            ErrorKind::Other => "other",
        }
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A backend failure: its kind plus the implementation's detailed cause.
#[derive(Debug, thiserror::Error)]
#[error("{kind} error in backend {backend}: {source}")]
pub struct BackendError {
    /// What kind of failure this is.
    pub kind: ErrorKind,
    /// Which backend reported it (`sim`, `can`, `slcan`, `serial`).
    pub backend: &'static str,
    /// The implementation's own error.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync + 'static>,
}

impl BackendError {
    /// Wraps an implementation error with its kind.
    pub fn new(
        kind: ErrorKind,
        backend: &'static str,
        source: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
    ) -> Self {
        Self {
            kind,
            backend,
            source: source.into(),
        }
    }
}

/// The D/A role: every call is fallible, nothing panics.
///
/// Contract: `write_volts` receives voltages that already passed the safety chain (finite,
/// inside the hard window). `safe_state` drives every channel to 0 V; it is called on stop,
/// on signals and after errors, and must be safe to call more than once.
pub trait DacBackend {
    /// Short stable name (`sim`, `can`, `slcan`, `serial`).
    fn name(&self) -> &'static str;
    /// Writes the three channel voltages (high-voltage side, volts) for tick `tick`.
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError>;
    /// Drives all channels to 0 V.
    fn safe_state(&mut self) -> Result<(), BackendError>;
}

impl<T: DacBackend + ?Sized> DacBackend for &mut T {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        (**self).write_volts(tick, volts)
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        (**self).safe_state()
    }
}

impl<T: DacBackend + ?Sized> DacBackend for Box<T> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        (**self).write_volts(tick, volts)
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        (**self).safe_state()
    }
}
