//! A serial port for the I/O threads (`serial` and `slcan` backends) and for `hil-sim`:
//! opened and configured with `serialport` (raw 8N1, no flow control, exclusive), read with
//! `poll(2)` and a short timeout so that a vanished device (USB unplugged, pseudo-terminal
//! master closed) is seen as `POLLHUP`/`EIO` and reported as [`ErrorKind::Disconnected`].
//! [`SerialIo::open_pty`] serves the master side of a new pseudo-terminal the same way.

use std::io::{self, Write};
use std::os::fd::{AsRawFd, FromRawFd, IntoRawFd};
use std::time::Duration;

use crate::backend::BackendKind;
use crate::backend::{BackendError, ErrorKind};

/// An open serial device.
pub struct SerialIo {
    port: serialport::TTYPort,
    path: String,
    backend: BackendKind,
}

impl std::fmt::Debug for SerialIo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialIo")
            .field("path", &self.path)
            .finish()
    }
}

/// Maps an I/O error of the port to a backend error kind.
pub fn io_kind(e: &io::Error) -> ErrorKind {
    match e.kind() {
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock => ErrorKind::Timeout,
        io::ErrorKind::NotFound
        | io::ErrorKind::BrokenPipe
        | io::ErrorKind::UnexpectedEof
        | io::ErrorKind::NotConnected => ErrorKind::Disconnected,
        _ => match e.raw_os_error() {
            Some(libc::EIO) | Some(libc::ENXIO) | Some(libc::ENODEV) | Some(libc::EBADF) => {
                ErrorKind::Disconnected
            }
            _ => ErrorKind::Other,
        },
    }
}

impl SerialIo {
    /// Opens `path` at `baud` (raw mode) and discards anything pending.
    ///
    /// # Errors
    /// `Disconnected` if the device does not exist or cannot be opened.
    pub fn open(backend: BackendKind, path: &str, baud: u32) -> Result<Self, BackendError> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(100))
            .open_native()
            .map_err(|e| {
                BackendError::new(
                    ErrorKind::Disconnected,
                    backend,
                    format!("cannot open serial port {path}: {e}"),
                )
            })?;
        let io = Self {
            port,
            path: path.to_owned(),
            backend,
        };
        // Best effort: a pseudo-terminal may not support every flush.
        let _ = serialport::SerialPort::clear(&io.port, serialport::ClearBuffer::All);
        Ok(io)
    }

    /// Creates a pseudo-terminal in raw mode and returns its master side as a port, with the
    /// path of the slave (the device a controller opens, exclusively). The slave is closed
    /// here, so that a controller's hang-up is seen (reads report it until one opens it).
    ///
    /// # Errors
    /// `Other` if the pseudo-terminal cannot be created or configured.
    pub fn open_pty(backend: BackendKind) -> Result<Self, BackendError> {
        use nix::sys::termios::{SetArg, cfmakeraw, tcgetattr, tcsetattr};
        let fail = |what: &str, e: nix::Error| {
            BackendError::new(ErrorKind::Other, backend, format!("{what}: {e}"))
        };
        let r = nix::pty::openpty(None, None).map_err(|e| fail("openpty", e))?;
        let mut t = tcgetattr(&r.slave).map_err(|e| fail("tcgetattr", e))?;
        cfmakeraw(&mut t);
        tcsetattr(&r.slave, SetArg::TCSANOW, &t).map_err(|e| fail("tcsetattr", e))?;
        let path = nix::unistd::ttyname(&r.slave).map_err(|e| fail("ttyname", e))?;
        drop(r.slave);
        // SAFETY: the descriptor is open and owned by nothing else once taken from `r.master`.
        let mut port = unsafe { serialport::TTYPort::from_raw_fd(r.master.into_raw_fd()) };
        // `from_raw_fd` locks the master exclusively; nothing else opens it, and the lock
        // must not stand in the way of the slave's own exclusive open (best effort).
        let _ = port.set_exclusive(false);
        Ok(Self {
            port,
            path: path.display().to_string(),
            backend,
        })
    }

    /// The device path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Writes all of `bytes` (the port's own write timeout applies).
    ///
    /// # Errors
    /// The I/O error (see [`io_kind`]).
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)
    }

    /// Reads what is available within `timeout` (`Ok(0)`: nothing arrived).
    ///
    /// # Errors
    /// `UnexpectedEof` when the other end hung up, else the I/O error.
    pub fn read_timeout(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        poll_read(self.port.as_raw_fd(), buf, timeout)
    }

    /// [`write_all`](Self::write_all) for a link driver: the failure as its backend's error
    /// (`write to PATH: ...`, kind from [`io_kind`]).
    ///
    /// # Errors
    /// The write's failure.
    pub fn send(&mut self, bytes: &[u8]) -> Result<(), BackendError> {
        self.write_all(bytes).map_err(|e| {
            BackendError::new(
                io_kind(&e),
                self.backend,
                format!("write to {}: {e}", self.path),
            )
        })
    }

    /// [`read_timeout`](Self::read_timeout) for a link driver: the failure as its backend's
    /// error (`read from PATH: ...`, kind from [`io_kind`]; a timed-out read is `Other`, not
    /// a device `Timeout`: only a missing answer is).
    ///
    /// # Errors
    /// The read's failure (a hang-up is `Disconnected`).
    pub fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> Result<usize, BackendError> {
        self.read_timeout(buf, timeout).map_err(|e| {
            let kind = match io_kind(&e) {
                ErrorKind::Timeout => ErrorKind::Other,
                k => k,
            };
            BackendError::new(kind, self.backend, format!("read from {}: {e}", self.path))
        })
    }
}

/// `poll` then `read` on a raw descriptor: `Ok(0)` on timeout, `UnexpectedEof` on hang-up.
///
/// # Errors
/// The I/O error; a hang-up without data is `UnexpectedEof`.
pub fn poll_read(fd: i32, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // ppoll, not poll: a timeout under a millisecond (hil-sim's 100 µs) would round to 0 and
    // spin a core.
    // Zeroed then set: some targets' timespec has padding fields.
    // SAFETY: timespec is plain old data; all-zero is a valid value.
    let mut ts: libc::timespec = unsafe { std::mem::zeroed() };
    ts.tv_sec = libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX);
    // Below 1e9: fits every target's tv_nsec.
    ts.tv_nsec = timeout.subsec_nanos() as _;
    // SAFETY: one valid pollfd, count 1; a valid timespec; no signal mask.
    let n = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
    if n < 0 {
        let e = io::Error::last_os_error();
        return if e.kind() == io::ErrorKind::Interrupted {
            Ok(0)
        } else {
            Err(e)
        };
    }
    if n == 0 {
        return Ok(0);
    }
    if pfd.revents & libc::POLLIN != 0 {
        // SAFETY: buf is valid for buf.len() bytes.
        let r = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
        if r > 0 {
            return Ok(r as usize);
        }
        if r == 0 {
            return Err(io::Error::new(io::ErrorKind::UnexpectedEof, "end of file"));
        }
        let e = io::Error::last_os_error();
        return match e.kind() {
            io::ErrorKind::Interrupted | io::ErrorKind::WouldBlock => Ok(0),
            _ => Err(e),
        };
    }
    if pfd.revents & (libc::POLLHUP | libc::POLLERR | libc::POLLNVAL) != 0 {
        return Err(io::Error::new(
            io::ErrorKind::UnexpectedEof,
            "the other end hung up",
        ));
    }
    Ok(0)
}
