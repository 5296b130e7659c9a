//! D/A backends (SPEC §6), the I/O side: one small trait for the role "write three voltages;
//! go to the safe state", with an error whose [`ErrorKind`] drives the control loop's
//! reaction.
//!
//! Configuration is out of the trait's scope, and this module never reads the config: the
//! config builds a [`BackendPlan`] (plain, checked data: `Config::backend_plan`) and
//! [`BackendPlan::open`] opens it; the trait only does I/O. The protocols themselves are
//! pure state machines in [`crate::wire`]; this module owns the threads, ports and sockets.
//!
//! - [`kind`]: which backend ([`BackendKind`]), the name shared by config, backends and log;
//! - [`sim`]: the UC model in-process (the embedded default);
//! - [`factory`]: opening a [`BackendPlan`];
//! - [`link`]: the hardware link drivers (`serial`, `slcan`, `can`) and their I/O thread;
//! - [`transport`]: the serial port and the SocketCAN socket under them;
//! - [`trip`]: what a trip of the far end is ([`TripCause`]) and the recovery's progress.

pub mod factory;
pub mod kind;
pub mod link;
pub mod sim;
pub mod transport;
pub mod trip;

pub use factory::{BackendPlan, FactoryError, HardwareOptions};
pub use kind::BackendKind;
pub use link::HwBackend;
pub use sim::SimBackend;
pub use trip::{RecoveryPoll, Trip, TripCause};

use std::fmt;
use std::sync::Arc;
use std::time::Duration;

use crate::model::ShellSample;
use crate::sense::MeasuredSample;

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
    /// The far end is, or may have been, in its safe state by itself, or no longer applies
    /// what was sent: a [`Trip`] (its [`TripCause`] through [`BackendError::trip_cause`]).
    /// The loop applies `[backend] on_trip`.
    Tripped,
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
            ErrorKind::Tripped => "tripped",
            ErrorKind::Other => "other",
        }
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl crate::wire::canopen::CanOpenError {
    /// The backend error kind this codec failure maps to (here, not in [`crate::wire`], so
    /// that the codecs know nothing of the backends).
    pub fn kind(&self) -> ErrorKind {
        use crate::wire::canopen::CanOpenError;
        match self {
            CanOpenError::SdoAbort { .. }
            | CanOpenError::Protocol(_)
            | CanOpenError::WrongLength { .. }
            | CanOpenError::UnknownNmtCommand(_)
            | CanOpenError::UnknownNmtState(_) => ErrorKind::Protocol,
            _ => ErrorKind::Other,
        }
    }
}

/// A backend failure: its kind plus the implementation's detailed cause.
#[derive(Debug, thiserror::Error)]
#[error("{kind} error in backend {backend}: {source}")]
pub struct BackendError {
    /// What kind of failure this is.
    pub kind: ErrorKind,
    /// Which backend reported it.
    pub backend: BackendKind,
    /// The implementation's own error.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync + 'static>,
}

impl BackendError {
    /// Wraps an implementation error with its kind.
    pub fn new(
        kind: ErrorKind,
        backend: BackendKind,
        source: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>,
    ) -> Self {
        Self {
            kind,
            backend,
            source: source.into(),
        }
    }
}

/// What a backend knows about the shell after a write: the simulator's truth (the sim
/// backend, for `/shell/state`) and a new measured sample (the sim backend's sensor or the
/// far side's feedback, for the servo and `/shell/measured`), each when there is one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Telemetry {
    /// The in-process model's state (the truth; never shown to the servo).
    pub simulated: Option<ShellSample>,
    /// A new feedback sample, delivered once.
    pub measured: Option<MeasuredSample>,
}

impl Telemetry {
    /// Nothing known.
    pub const NONE: Telemetry = Telemetry {
        simulated: None,
        measured: None,
    };

    /// The model's state only.
    pub fn simulated(s: ShellSample) -> Self {
        Self {
            simulated: Some(s),
            measured: None,
        }
    }

    /// A measured sample only.
    pub fn measured(m: MeasuredSample) -> Self {
        Self {
            simulated: None,
            measured: Some(m),
        }
    }
}

/// What a hardware backend put on the wire for the last `write_volts` (plain data, for the
/// loop's `/dac/write` record).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DacWriteInfo {
    /// The backend's sequence number of this write (the serial protocol's wire sequence).
    pub sequence: u64,
    /// DAC codes per channel.
    pub codes: [i32; 3],
    /// High voltages the codes stand for, volts (after quantisation).
    pub volts: [f64; 3],
    /// Not armed: the 0 V codes were written instead of the command.
    pub disarmed: bool,
}

/// Something a backend wants on the run's timeline (start-up report, arming). Built when
/// the backend is opened, so handing it over allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub enum BackendNotice {
    /// The backend is armed: it outputs the commanded voltages.
    Armed,
    /// Free text (calibration report, start-up summary).
    Info(String),
}

/// A way for another thread (the signal watcher) to put the 0 V codes on the wire when the
/// tick thread is stuck: [`trigger`](Self::trigger) asks the backend's I/O thread and waits
/// (bounded) for its confirmation. Cheap to clone.
#[derive(Clone)]
pub struct EmergencyStop(Arc<dyn Fn() -> bool + Send + Sync>);

impl EmergencyStop {
    /// Wraps the action; it returns whether the 0 V codes were confirmed.
    pub fn new(action: impl Fn() -> bool + Send + Sync + 'static) -> Self {
        Self(Arc::new(action))
    }
    /// Runs the action: whether the 0 V codes were confirmed.
    pub fn trigger(&self) -> bool {
        (self.0)()
    }
}

impl fmt::Debug for EmergencyStop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("EmergencyStop")
    }
}

/// The D/A role: every call is fallible, nothing panics.
///
/// Contract: `write_volts` receives voltages that already passed the safety chain (finite,
/// inside the hard window). `safe_state` drives every channel to 0 V; it is called on stop,
/// on signals and after errors, and must be safe to call more than once. After a trip
/// ([`ErrorKind::Tripped`]) the caller may [`begin_recovery`](Self::begin_recovery), must
/// not write until [`poll_recovery`](Self::poll_recovery) says [`RecoveryPoll::Ready`], and
/// must then resume from 0 V through a ramp.
pub trait DacBackend {
    /// Which backend this is (the `backend` of `/dac/write`).
    fn kind(&self) -> BackendKind;
    /// Writes the three channel voltages (high-voltage side, volts) for tick `tick`.
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError>;
    /// Drives all channels to 0 V.
    fn safe_state(&mut self) -> Result<(), BackendError>;
    /// What the backend knows of the shell after the last write (default: nothing).
    fn telemetry(&mut self) -> Telemetry {
        Telemetry::NONE
    }
    /// What the last `write_volts` put on the wire (default: nothing to report).
    fn last_write(&self) -> Option<DacWriteInfo> {
        None
    }
    /// The next pending notice for the run's timeline (default: none).
    fn take_notice(&mut self) -> Option<BackendNotice> {
        None
    }
    /// A handle that puts the 0 V codes on the wire from another thread, for a tick that
    /// has stopped running (default: none — the in-process sim needs none).
    fn emergency_stop(&self) -> Option<EmergencyStop> {
        None
    }
    /// How long the far end goes without the controller before it drops to 0 V by itself
    /// (default `None`: no far end). A tick that finds its previous write older than this
    /// treats it as a [`TripCause::Stall`] before writing anything.
    fn far_end_watchdog(&self) -> Option<Duration> {
        None
    }
    /// After a trip: starts re-running the start-up (non-blocking; the far end ends at
    /// 0 V). Default: this backend cannot recover.
    ///
    /// # Errors
    /// The backend cannot recover (or its I/O has stopped).
    fn begin_recovery(&mut self) -> Result<(), BackendError> {
        Err(BackendError::new(
            ErrorKind::Other,
            self.kind(),
            "this backend cannot recover from a trip",
        ))
    }
    /// Where the recovery begun by [`begin_recovery`](Self::begin_recovery) stands
    /// (non-blocking).
    fn poll_recovery(&mut self) -> RecoveryPoll {
        RecoveryPoll::Failed(BackendError::new(
            ErrorKind::Other,
            self.kind(),
            "this backend cannot recover from a trip",
        ))
    }
}

impl<T: DacBackend + ?Sized> DacBackend for &mut T {
    fn kind(&self) -> BackendKind {
        (**self).kind()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        (**self).write_volts(tick, volts)
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        (**self).safe_state()
    }
    fn telemetry(&mut self) -> Telemetry {
        (**self).telemetry()
    }
    fn last_write(&self) -> Option<DacWriteInfo> {
        (**self).last_write()
    }
    fn take_notice(&mut self) -> Option<BackendNotice> {
        (**self).take_notice()
    }
    fn emergency_stop(&self) -> Option<EmergencyStop> {
        (**self).emergency_stop()
    }
    fn far_end_watchdog(&self) -> Option<Duration> {
        (**self).far_end_watchdog()
    }
    fn begin_recovery(&mut self) -> Result<(), BackendError> {
        (**self).begin_recovery()
    }
    fn poll_recovery(&mut self) -> RecoveryPoll {
        (**self).poll_recovery()
    }
}

impl<T: DacBackend + ?Sized> DacBackend for Box<T> {
    fn kind(&self) -> BackendKind {
        (**self).kind()
    }
    fn write_volts(&mut self, tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        (**self).write_volts(tick, volts)
    }
    fn safe_state(&mut self) -> Result<(), BackendError> {
        (**self).safe_state()
    }
    fn telemetry(&mut self) -> Telemetry {
        (**self).telemetry()
    }
    fn last_write(&self) -> Option<DacWriteInfo> {
        (**self).last_write()
    }
    fn take_notice(&mut self) -> Option<BackendNotice> {
        (**self).take_notice()
    }
    fn emergency_stop(&self) -> Option<EmergencyStop> {
        (**self).emergency_stop()
    }
    fn far_end_watchdog(&self) -> Option<Duration> {
        (**self).far_end_watchdog()
    }
    fn begin_recovery(&mut self) -> Result<(), BackendError> {
        (**self).begin_recovery()
    }
    fn poll_recovery(&mut self) -> RecoveryPoll {
        (**self).poll_recovery()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::CanOpenError;

    #[test]
    fn canopen_sdo_abort_is_a_protocol_error() {
        // What `SdoDownload::check_response` returns for an abort (see `wire::canopen::sdo`).
        let err = CanOpenError::SdoAbort {
            index: 0x6444,
            subindex: 2,
            code: 0x0609_0030,
        };
        assert_eq!(err.kind(), ErrorKind::Protocol);
    }
}
