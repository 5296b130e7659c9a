//! The `serial` backend: the binary protocol of `docs/serial-protocol.md`
//! ([`crate::wire::serial_frame`]) to a microcontroller D/A bridge (or `hil-sim --protocol serial`).
//!
//! Start-up (in the I/O thread, the constructor waits for it): ZERO, which the bridge must
//! answer with ACK (status safe) within the acknowledgement timeout (three tries), then a
//! HEARTBEAT (active). Running: every queued code set becomes a SET frame whose sequence
//! number is the one logged on `/dac/write`; at most [`WINDOW`] SETs are unacknowledged;
//! an ACK acknowledges its SET and every earlier one (a frame lost to a CRC error is
//! covered by the next ACK); a NACK is a `Protocol` error; no ACK for
//! [`ack_timeout`] is a `Timeout`; the port vanishing is `Disconnected`. HEARTBEAT (active)
//! every `heartbeat_ms` while the tick is alive. FEEDBACK frames become `/shell/measured`.
//!
//! Trips ([`TripCause`]): a NACK "watchdog tripped" (`far_end_watchdog`), a NACK "busy / not
//! initialised" (`far_end_reset`: the bridge was reset), a SET acknowledged "safe" or the
//! bridge's HEARTBEAT turning safe after it was active (`far_end_safe`), the I/O thread's
//! own heartbeat gap ([`BeatWatch`], `stall`). Other NACKs stay `Protocol` errors. Recovery
//! re-runs the start-up (ZERO, then HEARTBEAT active), the only sequence that clears the
//! bridge's trip.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::beat::BeatWatch;
use super::io_thread::{Every, HwBackend, IoLoop, Shared, TxCodes, WINDOW, ack_timeout, start_io};
use super::pacing::{Paced, Pacing};
use crate::backend::BackendKind;
use crate::backend::transport::SerialIo;
use crate::backend::trip::far_end_watchdog;
use crate::backend::{BackendError, ErrorKind, TripCause};
use crate::sense::MeasuredSample;
use crate::wire::calibration::{Calibration, Channel};
use crate::wire::canopen::FeedbackCodes;
use crate::wire::serial_frame::{
    AckStatus, LinkState, NackReason, SerialFrame, SerialFrameDecoder, SerialMessage,
};

const KIND: BackendKind = BackendKind::Serial;

/// The bridge's answer to one sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Answer {
    Ack(AckStatus),
    Nack(NackReason),
}

impl Answer {
    /// The error of a NACK for a SET or ZERO of `seq`: a trip where the reason says the
    /// bridge is at 0 V by itself, else a protocol error.
    fn nack_error(reason: NackReason, seq: u16) -> BackendError {
        match reason {
            NackReason::WatchdogTripped => BackendError::tripped(
                KIND,
                TripCause::FarEndWatchdog,
                format!("NACK for seq {seq}: the bridge's watchdog tripped (it holds 0 V)"),
            ),
            NackReason::Busy => BackendError::tripped(
                KIND,
                TripCause::FarEndReset,
                format!("NACK for seq {seq}: the bridge is not initialised (reset?); it holds 0 V"),
            ),
            other => BackendError::new(
                ErrorKind::Protocol,
                KIND,
                format!("NACK for seq {seq}: {other:?}"),
            ),
        }
    }
}

/// Settings of the serial backend (from `[backend.serial]`, `--port`, `--arm`).
#[derive(Debug, Clone)]
pub struct SerialSettings {
    /// Serial device.
    pub port: String,
    /// Baud rate.
    pub baud: u32,
    /// Heartbeat period, ms.
    pub heartbeat_ms: u32,
    /// The validated calibration.
    pub calibration: Calibration,
    /// Output the commanded voltages (else only the 0 V codes).
    pub armed: bool,
    /// The slew limit the I/O thread paces its SETs with.
    pub pacing: Pacing,
}

/// Opens the port, runs the start-up handshake and starts the I/O thread.
///
/// # Errors
/// `Disconnected` if the port cannot be opened, `Timeout` if the bridge does not answer,
/// `Protocol` if it answers wrongly.
pub fn open(s: &SerialSettings) -> Result<HwBackend, BackendError> {
    let io = SerialIo::open(KIND, &s.port, s.baud)?;
    let shared = Shared::new();
    let sh = Arc::clone(&shared);
    let cal = s.calibration;
    let pacing = s.pacing;
    let hb = Duration::from_millis(u64::from(s.heartbeat_ms));
    let thread = start_io(
        KIND,
        format!("{KIND}-io"),
        &shared,
        Duration::from_secs(5),
        move || Link::new(io, sh, cal, hb, pacing),
    )?;
    let summary = format!(
        "serial bridge on {} answered the start-up handshake",
        s.port
    );
    let watchdog = far_end_watchdog(s.heartbeat_ms);
    Ok(HwBackend::with_report(
        KIND,
        shared,
        thread,
        (cal, watchdog),
        s.armed,
        &summary,
    ))
}

struct Link {
    io: SerialIo,
    shared: Arc<Shared>,
    cal: Calibration,
    dec: SerialFrameDecoder,
    hb: Every,
    hb_period: Duration,
    ack_timeout: Duration,
    in_flight: Vec<(u16, Instant)>,
    last_rx: Instant,
    safe_handled: u64,
    recover_handled: u64,
    beats: BeatWatch,
    /// The bridge's HEARTBEAT said active since the last start-up.
    bridge_active_seen: bool,
    /// The bridge's HEARTBEAT turned safe after it was active.
    bridge_went_safe: bool,
    paced: Paced,
}

impl Link {
    fn new(
        io: SerialIo,
        shared: Arc<Shared>,
        cal: Calibration,
        hb: Duration,
        pacing: Pacing,
    ) -> Self {
        let ms = hb.as_millis() as u32;
        Self {
            io,
            shared,
            cal,
            dec: SerialFrameDecoder::new(),
            hb: Every::new(hb),
            hb_period: hb,
            ack_timeout: ack_timeout(ms),
            in_flight: Vec::with_capacity(WINDOW + 1),
            last_rx: Instant::now(),
            safe_handled: 0,
            recover_handled: 0,
            beats: BeatWatch::new(ms),
            bridge_active_seen: false,
            bridge_went_safe: false,
            paced: Paced::new(pacing, cal),
        }
    }

    fn zero_codes(&self) -> [i32; 3] {
        Channel::ALL.map(|ch| self.cal.zero_code(ch))
    }

    fn send(&mut self, message: SerialMessage, seq: u16) -> Result<(), BackendError> {
        let f = SerialFrame { seq, message }.encode();
        self.io.send(f.as_bytes())?;
        self.shared.frames_sent.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// A HEARTBEAT (active) with the next wire sequence number.
    fn heartbeat(&mut self) -> Result<(), BackendError> {
        let seq = self.shared.next_seq();
        self.send(
            SerialMessage::Heartbeat {
                state: LinkState::Active,
            },
            seq,
        )?;
        self.beats.beat(Instant::now());
        Ok(())
    }

    /// Reads and handles input for up to `timeout`; returns acknowledgements seen.
    fn pump(&mut self, timeout: Duration) -> Result<Vec<(u16, Answer)>, BackendError> {
        let mut buf = [0u8; 256];
        let n = self.io.recv(&mut buf, timeout)?;
        let mut acks = Vec::new();
        if n == 0 {
            if self.last_rx.elapsed() > Duration::from_millis(20) {
                while self.dec.on_idle().is_some() {
                    self.shared.bad_input.fetch_add(1, Ordering::Relaxed);
                }
            }
            return Ok(acks);
        }
        self.last_rx = Instant::now();
        self.dec.push(&buf[..n]);
        while let Some(r) = self.dec.next_frame() {
            match r {
                Ok(f) => match f.message {
                    SerialMessage::Ack { acked_seq, status } => {
                        acks.push((acked_seq, Answer::Ack(status)));
                    }
                    SerialMessage::Nack { nacked_seq, reason } => {
                        acks.push((nacked_seq, Answer::Nack(reason)));
                    }
                    SerialMessage::Feedback(codes) => self.feedback(codes),
                    SerialMessage::Heartbeat { state } => match state {
                        LinkState::Active => self.bridge_active_seen = true,
                        LinkState::Safe if self.bridge_active_seen => {
                            self.bridge_went_safe = true;
                        }
                        LinkState::Safe => {}
                    },
                    SerialMessage::Set { .. } | SerialMessage::Zero => {
                        self.shared.bad_input.fetch_add(1, Ordering::Relaxed);
                    }
                },
                Err(_) => {
                    self.shared.bad_input.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        Ok(acks)
    }

    fn feedback(&self, codes: FeedbackCodes) {
        let f = codes.to_feedback();
        self.shared.publish_feedback(MeasuredSample {
            theta_rad: f.theta_rad,
            phi_rad: f.phi_rad,
            w_a_m: f.w_a_m,
        });
    }

    /// Sends ZERO and waits for its ACK (safe); three tries.
    fn zero_and_wait(&mut self) -> Result<(), BackendError> {
        for _ in 0..3 {
            let seq = self.shared.next_seq();
            self.send(SerialMessage::Zero, seq)?;
            let t0 = Instant::now();
            while t0.elapsed() < self.ack_timeout {
                for (s, r) in self.pump(Duration::from_millis(2))? {
                    if s == seq {
                        return match r {
                            Answer::Ack(_) => Ok(()),
                            Answer::Nack(reason) => Err(BackendError::new(
                                ErrorKind::Protocol,
                                KIND,
                                format!("NACK for ZERO seq {seq}: {reason:?}"),
                            )),
                        };
                    }
                }
            }
        }
        Err(BackendError::new(
            ErrorKind::Timeout,
            KIND,
            format!(
                "no ACK to ZERO from the bridge on {} within {} ms (3 tries)",
                self.io.path(),
                self.ack_timeout.as_millis()
            ),
        ))
    }
}

impl IoLoop for Link {
    fn startup(&mut self) -> Result<(), BackendError> {
        self.in_flight.clear();
        self.zero_and_wait()?;
        self.bridge_active_seen = false;
        self.bridge_went_safe = false;
        self.heartbeat()?;
        let zero = self.zero_codes();
        self.paced.restart(zero, Instant::now());
        Ok(())
    }

    fn run(&mut self) -> Result<(), BackendError> {
        let words = |cal: &Calibration, codes: [i32; 3]| {
            Channel::ALL.map(|ch| cal.channel(ch).code_to_word(codes[ch.index()]))
        };
        self.beats.beat(Instant::now());
        // After a commanded safe state the bridge holds 0 V on purpose: a heartbeat gap is
        // then no hazard until codes come again.
        let mut parked = false;
        while !self.shared.stop.load(Ordering::SeqCst) {
            let now = Instant::now();
            if !parked && let Some(gap) = self.beats.overdue(now) {
                return Err(self.beats.trip(KIND, gap));
            }
            let req = self.shared.safe_req.load(Ordering::SeqCst);
            if req > self.safe_handled {
                self.in_flight.clear();
                self.zero_and_wait()?;
                self.safe_handled = req;
                self.shared.safe_done.store(req, Ordering::SeqCst);
                let zero = self.zero_codes();
                self.paced.restart(zero, Instant::now());
                parked = true;
                continue;
            }
            self.paced.offer(&self.shared);
            while self.in_flight.len() < WINDOW {
                let Some(TxCodes { seq, codes }) = self.paced.next(Instant::now()) else {
                    break;
                };
                if parked {
                    if let Some(gap) = self.beats.overdue(now) {
                        return Err(self.beats.trip(KIND, gap));
                    }
                    parked = false;
                    self.bridge_went_safe = false;
                }
                self.send(
                    SerialMessage::Set {
                        words: words(&self.cal, codes),
                    },
                    seq,
                )?;
                self.in_flight.push((seq, Instant::now()));
            }
            if self.hb.due(now) && self.shared.tick_alive(2 * self.hb_period) {
                self.heartbeat()?;
            }
            let wait = if self.shared.queue.is_empty() || self.in_flight.len() >= WINDOW {
                Duration::from_millis(1)
            } else {
                Duration::ZERO
            };
            for (seq, r) in self.pump(wait)? {
                let Some(i) = self.in_flight.iter().position(|(s, _)| *s == seq) else {
                    continue;
                };
                match r {
                    Answer::Nack(reason) => return Err(Answer::nack_error(reason, seq)),
                    Answer::Ack(AckStatus::SafeState) => {
                        return Err(BackendError::tripped(
                            KIND,
                            TripCause::FarEndSafe,
                            format!("SET seq {seq} acknowledged \"safe\": the bridge holds 0 V"),
                        ));
                    }
                    Answer::Ack(_) => {}
                }
                self.in_flight.drain(..=i);
                self.shared.acks.fetch_add(1, Ordering::Relaxed);
            }
            if self.bridge_went_safe && !parked {
                return Err(BackendError::tripped(
                    KIND,
                    TripCause::FarEndSafe,
                    "the bridge's HEARTBEAT says safe: it holds 0 V",
                ));
            }
            if let Some((seq, t)) = self.in_flight.first()
                && t.elapsed() > self.ack_timeout
            {
                return Err(BackendError::new(
                    ErrorKind::Timeout,
                    KIND,
                    format!(
                        "no ACK for SET seq {seq} within {} ms",
                        self.ack_timeout.as_millis()
                    ),
                ));
            }
        }
        Ok(())
    }

    fn put_zero(&mut self) -> Result<(), BackendError> {
        self.zero_and_wait()
    }

    fn listen(&mut self, timeout: Duration) -> Result<(), BackendError> {
        self.pump(timeout).map(drop)
    }

    fn shared(&self) -> &Shared {
        &self.shared
    }

    fn safe_handled(&mut self) -> &mut u64 {
        &mut self.safe_handled
    }

    fn recover_handled(&mut self) -> &mut u64 {
        &mut self.recover_handled
    }
}
