//! The transports under the link drivers: a serial port ([`serial::SerialIo`], also the
//! pseudo-terminal `hil-sim` serves on) and a SocketCAN socket ([`socketcan::SocketCanLink`]),
//! and [`CanLink`], what the CANopen master needs of anything that moves CAN frames
//! (SocketCAN here, an SLCAN adapter in [`crate::backend::link::slcan`]).

pub mod serial;
pub mod socketcan;

pub use serial::{SerialIo, io_kind, poll_read};
pub use socketcan::SocketCanLink;

use std::time::Duration;

use super::BackendError;
use crate::wire::canopen::CanFrame;

/// Moves CAN frames (SocketCAN socket, SLCAN adapter): used by the CANopen master's I/O
/// thread, and by `hil-sim --can` on the module's side.
pub trait CanLink: Send + 'static {
    /// Brings the link up (adapter: close, bitrate, open).
    ///
    /// # Errors
    /// The link's error.
    fn init(&mut self) -> Result<(), BackendError>;
    /// Queues one frame for the bus.
    ///
    /// # Errors
    /// The link's error.
    fn send(&mut self, frame: &CanFrame) -> Result<(), BackendError>;
    /// The next received frame within `timeout` (`None`: nothing arrived).
    ///
    /// # Errors
    /// The link's error (e.g. `Protocol` for an adapter's BEL, `BusOff`).
    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BackendError>;
    /// Frames sent and not yet acknowledged by the adapter (0 for SocketCAN).
    fn unacked(&self) -> usize {
        0
    }
    /// How long the oldest unacknowledged frame has waited.
    fn oldest_unacked(&self) -> Option<Duration> {
        None
    }
    /// Forgets the frames waiting for an acknowledgement (after a fault, when answers may
    /// have been lost or merged on the wire and the count can no longer be trusted).
    fn forget_unacked(&mut self) {}
}
