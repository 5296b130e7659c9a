//! The wire hil-sim listens on, through the controller's own transports: a byte port (a
//! pseudo-terminal it creates, or a serial device) or a SocketCAN socket.

use std::time::Duration;

use precess::backend::BackendError;
use precess::backend::transport::{CanLink, SerialIo, SocketCanLink};
use precess::wire::canopen::CanFrame;

use crate::far_end::Outbox;

/// What a receive gave.
pub enum Received {
    /// Nothing within the timeout.
    Nothing,
    /// This many bytes at the start of the buffer (byte ports).
    Bytes(usize),
    /// One frame (CAN ports).
    Frame(CanFrame),
    /// No controller attached (the pseudo-terminal's slave is closed, the device vanished).
    Gone,
    /// The CAN socket failed (reported, then retried).
    Failed(BackendError),
}

/// Bytes (pseudo-terminal, serial device) or CAN frames.
pub enum Port {
    /// A pseudo-terminal master or a serial device.
    Bytes(SerialIo),
    /// A SocketCAN interface.
    Can(SocketCanLink),
}

impl Port {
    /// Receives within `timeout` into `buf` (byte ports) or one frame (CAN ports).
    pub fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Received {
        match self {
            Port::Bytes(io) => match io.read_timeout(buf, timeout) {
                Ok(0) => Received::Nothing,
                Ok(n) => Received::Bytes(n),
                Err(_) => Received::Gone,
            },
            Port::Can(link) => match link.recv(timeout) {
                Ok(Some(f)) => Received::Frame(f),
                Ok(None) => Received::Nothing,
                Err(e) => Received::Failed(e),
            },
        }
    }

    /// Sends what a far end produced: its bytes on a byte port, its frames on a CAN port
    /// (a far end produces only the kind its port carries). A failed write is dropped: the
    /// controller's own timeouts and the far end's watchdog see to the rest.
    pub fn send(&mut self, out: &Outbox) {
        match self {
            Port::Bytes(io) => {
                if !out.bytes.is_empty() {
                    let _ = io.write_all(&out.bytes);
                }
            }
            Port::Can(link) => {
                for f in &out.frames {
                    let _ = link.send(f);
                }
            }
        }
    }
}
