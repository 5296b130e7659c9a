//! The `slcan` backend: the CANopen master of [`super::can`] through a serial-line
//! CAN adapter speaking the Lawicel ASCII protocol ([`crate::wire::slcan`]), so a USB–CAN adapter
//! (or `hil-sim --protocol slcan`) works without kernel CAN support.
//!
//! Adapter initialisation (also at a recovery): input drained and the answer count
//! forgotten, `C` (its answer is ignored: a closed channel answers BEL), `Sn` (bitrate), `O`
//! (open), each answered by `\r` within the acknowledgement timeout. Every
//! transmitted frame must be answered by `z\r` (or `\r`) in order; a BEL is a `Protocol`
//! error, an answer missing for [`ack_timeout`] a `Timeout`,
//! the port vanishing `Disconnected`.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use super::can::{CanOpenParams, start};
use super::io_thread::{HwBackend, ack_timeout};
use crate::backend::BackendKind;
use crate::backend::transport::{CanLink, SerialIo};
use crate::backend::{BackendError, ErrorKind};
use crate::wire::canopen::CanFrame;
use crate::wire::slcan::{SlcanBitrate, SlcanCommand, SlcanEvent, SlcanParser, SlcanReply};

const KIND: BackendKind = BackendKind::Slcan;

/// Settings of the slcan backend (from `[backend.slcan]`, `--port`, `--arm`).
#[derive(Debug, Clone)]
pub struct SlcanSettings {
    /// Serial device of the adapter.
    pub port: String,
    /// Serial baud rate.
    pub baud: u32,
    /// CAN bit rate, bit/s.
    pub bitrate: u32,
    /// CANopen parameters.
    pub params: CanOpenParams,
}

/// Opens the adapter, runs the adapter and CANopen start-up, starts the I/O thread.
///
/// # Errors
/// `Disconnected` if the port cannot be opened, `Other` for an unsupported bitrate, else the
/// start-up's error (see [`super::can`]).
pub fn open(s: &SlcanSettings) -> Result<HwBackend, BackendError> {
    let bitrate = SlcanBitrate::from_bps(s.bitrate)
        .map_err(|e| BackendError::new(ErrorKind::Other, KIND, e))?;
    let io = SerialIo::open(KIND, &s.port, s.baud)?;
    let link = SlcanLink {
        io,
        parser: SlcanParser::new(),
        pending: VecDeque::new(),
        bitrate,
        ack_timeout: ack_timeout(u32::from(s.params.heartbeat_ms)),
    };
    start(KIND, link, &s.params, &s.port)
}

/// CAN frames over an SLCAN adapter.
pub struct SlcanLink {
    io: SerialIo,
    parser: SlcanParser,
    /// Send times of the commands not yet answered, oldest first.
    pending: VecDeque<Instant>,
    bitrate: SlcanBitrate,
    ack_timeout: Duration,
}

impl SlcanLink {
    fn write_cmd(&mut self, cmd: &SlcanCommand) -> Result<(), BackendError> {
        let line = cmd.encode();
        self.io.send(line.as_bytes())?;
        self.pending.push_back(Instant::now());
        Ok(())
    }

    /// Handles parsed input; returns a received frame if one is complete.
    fn next_frame(&mut self) -> Result<Option<CanFrame>, BackendError> {
        while let Some(ev) = self.parser.next_event() {
            match ev {
                SlcanEvent::Reply(SlcanReply::Frame { frame, .. }) => return Ok(Some(frame)),
                SlcanEvent::Reply(SlcanReply::Bell) => {
                    self.pending.pop_front();
                    return Err(BackendError::new(
                        ErrorKind::Protocol,
                        KIND,
                        "the adapter answered BEL (command refused)",
                    ));
                }
                SlcanEvent::Reply(_) => {
                    self.pending.pop_front();
                }
                SlcanEvent::Error(_) => {}
            }
        }
        Ok(None)
    }

    fn fill(&mut self, timeout: Duration) -> Result<(), BackendError> {
        let mut buf = [0u8; 256];
        let n = self.io.recv(&mut buf, timeout)?;
        self.parser.push(&buf[..n]);
        Ok(())
    }

    fn command_acked(
        &mut self,
        cmd: SlcanCommand,
        tolerate_bell: bool,
    ) -> Result<(), BackendError> {
        self.write_cmd(&cmd)?;
        let t0 = Instant::now();
        while !self.pending.is_empty() {
            if t0.elapsed() > self.ack_timeout {
                return Err(BackendError::new(
                    ErrorKind::Timeout,
                    KIND,
                    format!(
                        "the adapter on {} did not answer {:?} within {} ms",
                        self.io.path(),
                        cmd,
                        self.ack_timeout.as_millis()
                    ),
                ));
            }
            self.fill(Duration::from_millis(2))?;
            match self.next_frame() {
                Err(_) if tolerate_bell => {}
                Err(e) => return Err(e),
                Ok(_) => {}
            }
        }
        Ok(())
    }
}

impl CanLink for SlcanLink {
    fn init(&mut self) -> Result<(), BackendError> {
        // At a recovery the answer count may be off (a line lost or merged on the wire):
        // forget it and whatever is buffered, then start the adapter afresh.
        self.pending.clear();
        self.parser = SlcanParser::new();
        let t0 = Instant::now();
        let mut buf = [0u8; 256];
        while t0.elapsed() < Duration::from_millis(20)
            && self.io.recv(&mut buf, Duration::from_millis(2))? > 0
        {}
        self.command_acked(SlcanCommand::Close, true)?;
        self.command_acked(SlcanCommand::SetBitrate(self.bitrate), false)?;
        self.command_acked(SlcanCommand::Open, false)
    }

    fn send(&mut self, frame: &CanFrame) -> Result<(), BackendError> {
        self.write_cmd(&SlcanCommand::Transmit(*frame))
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BackendError> {
        if let Some(f) = self.next_frame()? {
            return Ok(Some(f));
        }
        self.fill(timeout)?;
        self.next_frame()
    }

    fn unacked(&self) -> usize {
        self.pending.len()
    }

    fn oldest_unacked(&self) -> Option<Duration> {
        self.pending.front().map(Instant::elapsed)
    }

    fn forget_unacked(&mut self) {
        self.pending.clear();
    }
}

impl std::fmt::Debug for SlcanLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SlcanLink")
            .field("port", &self.io.path())
            .field("pending", &self.pending.len())
            .finish()
    }
}
