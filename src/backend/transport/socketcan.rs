//! SocketCAN transport for the `can` backend (and `hil-sim --can`): a raw CAN socket from
//! the `socketcan` crate, with error frames enabled so that bus-off is seen.
//!
//! Kernel facts: a host without `CONFIG_CAN` refuses `AF_CAN` sockets (errno 97,
//! "Address family not supported"), reported as `Disconnected` with that text. A transmit
//! queue that stays full (`ENOBUFS`: nobody acknowledges on the bus) for the
//! acknowledgement timeout is a `Timeout`; `ENETDOWN`/`ENODEV` are `Disconnected`; an error
//! frame with the bus-off bit is `BusOff`.

use std::io;
use std::time::{Duration, Instant};

use socketcan::{CanSocket, EmbeddedFrame, Frame, Socket, SocketOptions, StandardId};

use super::CanLink;
use crate::backend::BackendKind;
use crate::backend::{BackendError, ErrorKind};
use crate::wire::canopen::CanFrame;

const KIND: BackendKind = BackendKind::Can;
/// `CAN_ERR_BUSOFF` of <linux/can/error.h>.
const CAN_ERR_BUSOFF: u32 = 0x40;

/// A raw CAN socket bound to one interface.
pub struct SocketCanLink {
    sock: CanSocket,
    iface: String,
    enobufs_since: Option<Instant>,
    timeout: Duration,
}

impl std::fmt::Debug for SocketCanLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SocketCanLink")
            .field("iface", &self.iface)
            .finish()
    }
}

fn kind_of(e: &io::Error) -> ErrorKind {
    match e.raw_os_error() {
        Some(libc::ENETDOWN)
        | Some(libc::ENODEV)
        | Some(libc::ENXIO)
        | Some(libc::EAFNOSUPPORT) => ErrorKind::Disconnected,
        Some(libc::ENOBUFS) | Some(libc::EAGAIN) => ErrorKind::Timeout,
        _ => ErrorKind::Other,
    }
}

/// Codec frame → socketcan frame.
pub fn to_socketcan(f: &CanFrame) -> Option<socketcan::CanFrame> {
    let id = StandardId::new(f.id())?;
    socketcan::CanFrame::new(id, f.data())
}

/// socketcan data frame → codec frame (`None` for remote, error or extended frames).
pub fn from_socketcan(f: &socketcan::CanFrame) -> Option<CanFrame> {
    match f {
        socketcan::CanFrame::Data(d) if !d.is_extended() => {
            CanFrame::new(d.raw_id() as u16, d.data()).ok()
        }
        _ => None,
    }
}

impl SocketCanLink {
    /// Opens `iface` with error frames enabled.
    ///
    /// # Errors
    /// `Disconnected` if the socket cannot be opened or bound.
    pub fn open(iface: &str) -> Result<Self, BackendError> {
        let sock = CanSocket::open(iface).map_err(|e| {
            BackendError::new(
                ErrorKind::Disconnected,
                KIND,
                format!("cannot open CAN interface {iface}: {e}"),
            )
        })?;
        let _ = sock.set_error_filter_accept_all();
        Ok(Self {
            sock,
            iface: iface.to_owned(),
            enobufs_since: None,
            timeout: Duration::from_millis(500),
        })
    }

    /// Sets how long a full transmit queue is tolerated before `Timeout`.
    pub fn set_tx_timeout(&mut self, t: Duration) {
        self.timeout = t;
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }
}

impl CanLink for SocketCanLink {
    fn init(&mut self) -> Result<(), BackendError> {
        Ok(())
    }

    fn send(&mut self, frame: &CanFrame) -> Result<(), BackendError> {
        let f = to_socketcan(frame)
            .ok_or_else(|| BackendError::new(ErrorKind::Other, KIND, "frame not representable"))?;
        match self.sock.write_frame(&f) {
            Ok(()) => {
                self.enobufs_since = None;
                Ok(())
            }
            Err(e) => match kind_of(&e) {
                ErrorKind::Timeout => {
                    let since = *self.enobufs_since.get_or_insert_with(Instant::now);
                    if since.elapsed() > self.timeout {
                        Err(BackendError::new(
                            ErrorKind::Timeout,
                            KIND,
                            format!(
                                "{}: transmit queue full for {} ms (nobody acknowledges?): {e}",
                                self.iface,
                                since.elapsed().as_millis()
                            ),
                        ))
                    } else {
                        Ok(())
                    }
                }
                kind => Err(BackendError::new(
                    kind,
                    KIND,
                    format!("write to {}: {e}", self.iface),
                )),
            },
        }
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BackendError> {
        let timeout = timeout.max(Duration::from_micros(100));
        match self.sock.read_frame_timeout(timeout) {
            Ok(socketcan::CanFrame::Error(ef)) => {
                if ef.error_bits() & CAN_ERR_BUSOFF != 0 {
                    Err(BackendError::new(
                        ErrorKind::BusOff,
                        KIND,
                        format!("{}: the CAN controller went bus-off", self.iface),
                    ))
                } else {
                    Ok(None)
                }
            }
            Ok(f) => Ok(from_socketcan(&f)),
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock
                        | io::ErrorKind::TimedOut
                        | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) => Err(BackendError::new(
                kind_of(&e),
                KIND,
                format!("read from {}: {e}", self.iface),
            )),
        }
    }
}
