//! The tick side of every hardware backend ([`HwBackend`]) and the state it shares with the
//! backend's I/O thread ([`Shared`]).
//!
//! # What blocks where
//!
//! - The tick thread (`write_volts`) never blocks and never allocates on success: it reads
//!   the link state (atomics), quantises the voltages, and pushes the codes into a bounded
//!   lock-free queue with `force_push`. A full queue drops the *oldest* pending codes (the
//!   newest command always wins; the count is reported when the backend closes), so a link
//!   slower than the tick adds no latency.
//! - The I/O thread owns the port. It blocks only in `poll`/`read`/`write` with short
//!   timeouts (≤ 2 ms), sends the codes (at most [`WINDOW`] unacknowledged frames on links
//!   with acknowledgements), the heartbeat, reads acks and feedback, and publishes errors
//!   and feedback through atomics.
//! - `safe_state` is synchronous: it empties the queue, asks the I/O thread to put the 0 V
//!   codes on the wire and waits (≤ [`SAFE_STATE_TIMEOUT`]) until the I/O thread confirms
//!   (acknowledged where the protocol acknowledges).
//!
//! Errors: `Disconnected`, `Protocol`, `BusOff`, `Timeout` and trips (`Tripped`, with their
//! [`TripCause`]) are latched by the I/O thread (the loop then goes to the safe state
//! anyway); the next `write_volts` returns them. After a trip the loop may ask for a
//! recovery: the I/O thread, which meanwhile sends nothing but the safe state, re-runs the
//! start-up ([`IoLoop::startup`]) and, if it succeeds, clears the error and runs again.
//!
//! The I/O thread watches its own heartbeat ([`BeatWatch`](super::beat::BeatWatch)): a gap
//! longer than the far end's watchdog — the process stopped, the tick or
//! the I/O thread starved — is a [`TripCause::Stall`] before anything else is sent, so no
//! code ever goes out to a far end that may have dropped to 0 V in the meantime.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU16, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_queue::ArrayQueue;

use crate::backend::BackendKind;
use crate::backend::trip::{RecoveryPoll, TripCause};
use crate::backend::{BackendError, BackendNotice, DacBackend, DacWriteInfo, ErrorKind, Telemetry};
use crate::sense::MeasuredSample;
use crate::wire::calibration::{Calibration, Channel};

/// Codes waiting for the I/O thread (capacity of the tick → I/O queue).
pub const QUEUE_CAPACITY: usize = 8;
/// Frames sent and not yet acknowledged, at most (links with acknowledgements).
pub const WINDOW: usize = 4;
/// How long `safe_state` waits for the I/O thread to confirm the 0 V codes.
pub const SAFE_STATE_TIMEOUT: Duration = Duration::from_millis(500);

/// Acknowledgement timeout for a heartbeat period: 5 periods, at least 250 ms (this VM
/// stalls for up to ~300 ms; a real link is faster, the module's own watchdog is 2 periods).
pub fn ack_timeout(heartbeat_ms: u32) -> Duration {
    Duration::from_millis(u64::from(heartbeat_ms.saturating_mul(5)).max(250))
}

/// One set of codes for the I/O thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TxCodes {
    /// Sequence number (the serial protocol's wire sequence; a write counter otherwise).
    pub seq: u16,
    /// DAC codes, channel 1..3.
    pub codes: [i32; 3],
}

fn kind_code(kind: ErrorKind) -> u8 {
    match kind {
        ErrorKind::Timeout => 1,
        ErrorKind::Disconnected => 2,
        ErrorKind::BusOff => 3,
        ErrorKind::Protocol => 4,
        ErrorKind::Tripped => 6,
        _ => 5,
    }
}

fn code_kind(code: u8) -> Option<ErrorKind> {
    Some(match code {
        0 => return None,
        1 => ErrorKind::Timeout,
        2 => ErrorKind::Disconnected,
        3 => ErrorKind::BusOff,
        4 => ErrorKind::Protocol,
        6 => ErrorKind::Tripped,
        _ => ErrorKind::Other,
    })
}

/// The state shared by the tick side and the I/O thread (atomics and a lock-free queue; the
/// only lock holds the text of a latched error, written once, read with `try_lock`).
#[derive(Debug)]
pub struct Shared {
    /// Codes tick → I/O thread.
    pub queue: ArrayQueue<TxCodes>,
    /// Codes dropped because the queue was full (the oldest went).
    pub overwritten: AtomicU64,
    error: AtomicU8,
    trip_cause: AtomicU8,
    error_text: Mutex<String>,
    /// Set by the tick side when the backend closes.
    pub stop: AtomicBool,
    /// Set by the I/O thread when it has exited.
    pub exited: AtomicBool,
    /// Safe-state requests issued by the tick side.
    pub safe_req: AtomicU64,
    /// Safe-state requests completed by the I/O thread.
    pub safe_done: AtomicU64,
    /// Recovery requests issued by the tick side.
    pub recover_req: AtomicU64,
    /// Recovery requests completed (the start-up succeeded).
    pub recover_done: AtomicU64,
    /// Recovery requests that failed (the start-up's error is latched).
    pub recover_failed: AtomicU64,
    fb_seq: AtomicU64,
    fb: [AtomicU64; 3],
    /// Nanoseconds since `base` of the tick's last `write_volts` (0: none yet).
    last_touch_ns: AtomicU64,
    /// The next wire sequence number.
    pub wire_seq: AtomicU16,
    /// Frames the I/O thread wrote.
    pub frames_sent: AtomicU64,
    /// Acknowledgements received.
    pub acks: AtomicU64,
    /// Undecodable input seen by the I/O thread (counted, not fatal).
    pub bad_input: AtomicU64,
    base: Instant,
}

impl Shared {
    /// Fresh state.
    pub fn new() -> Arc<Self> {
        Arc::new(Self {
            queue: ArrayQueue::new(QUEUE_CAPACITY),
            overwritten: AtomicU64::new(0),
            error: AtomicU8::new(0),
            trip_cause: AtomicU8::new(0),
            error_text: Mutex::new(String::new()),
            stop: AtomicBool::new(false),
            exited: AtomicBool::new(false),
            safe_req: AtomicU64::new(0),
            safe_done: AtomicU64::new(0),
            recover_req: AtomicU64::new(0),
            recover_done: AtomicU64::new(0),
            recover_failed: AtomicU64::new(0),
            fb_seq: AtomicU64::new(0),
            fb: [AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0)],
            last_touch_ns: AtomicU64::new(0),
            wire_seq: AtomicU16::new(0),
            frames_sent: AtomicU64::new(0),
            acks: AtomicU64::new(0),
            bad_input: AtomicU64::new(0),
            base: Instant::now(),
        })
    }

    /// Latches an error (the first one wins) with its description.
    pub fn fail(&self, kind: ErrorKind, text: impl Into<String>) {
        if self
            .error
            .compare_exchange(0, kind_code(kind), Ordering::SeqCst, Ordering::SeqCst)
            .is_ok()
            && let Ok(mut t) = self.error_text.lock()
        {
            *t = text.into();
        }
    }

    /// Latches `e` (the first error wins), its trip cause too.
    pub fn latch(&self, e: &BackendError) {
        if self.error.load(Ordering::SeqCst) != 0 {
            return;
        }
        let text = match e.source.downcast_ref::<crate::backend::Trip>() {
            Some(t) => t.detail.clone(),
            None => e.source.to_string(),
        };
        if let Some(c) = e.trip_cause() {
            self.trip_cause.store(c.code(), Ordering::SeqCst);
        }
        self.fail(e.kind, text);
    }

    /// Clears the latched error (a recovery succeeded).
    pub fn clear_error(&self) {
        if let Ok(mut t) = self.error_text.lock() {
            t.clear();
        }
        self.trip_cause.store(0, Ordering::SeqCst);
        self.error.store(0, Ordering::SeqCst);
    }

    /// Replaces the latched error by `e` (a recovery failed: its error is the one to report).
    pub fn replace_error(&self, e: &BackendError) {
        self.clear_error();
        self.latch(e);
    }

    /// The latched error kind, if any.
    pub fn error_kind(&self) -> Option<ErrorKind> {
        code_kind(self.error.load(Ordering::SeqCst))
    }

    /// The latched error as a [`BackendError`] (allocates: error path only).
    pub fn error(&self, backend: BackendKind) -> Option<BackendError> {
        let kind = self.error_kind()?;
        let text = self
            .error_text
            .try_lock()
            .map(|t| t.clone())
            .unwrap_or_else(|_| kind.as_str().to_owned());
        if kind == ErrorKind::Tripped {
            let cause = TripCause::from_code(self.trip_cause.load(Ordering::SeqCst))
                .unwrap_or(TripCause::FarEndSafe);
            return Some(BackendError::tripped(backend, cause, text));
        }
        Some(BackendError::new(kind, backend, text))
    }

    /// Publishes a feedback sample (single writer: the I/O thread).
    pub fn publish_feedback(&self, m: MeasuredSample) {
        self.fb_seq.fetch_add(1, Ordering::SeqCst);
        self.fb[0].store(m.theta_rad.to_bits(), Ordering::SeqCst);
        self.fb[1].store(m.phi_rad.to_bits(), Ordering::SeqCst);
        self.fb[2].store(m.w_a_m.to_bits(), Ordering::SeqCst);
        self.fb_seq.fetch_add(1, Ordering::SeqCst);
    }

    /// The latest feedback and its publication count (even), if consistent.
    pub fn feedback(&self) -> Option<(u64, MeasuredSample)> {
        for _ in 0..4 {
            let s1 = self.fb_seq.load(Ordering::SeqCst);
            if s1 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let m = MeasuredSample {
                theta_rad: f64::from_bits(self.fb[0].load(Ordering::SeqCst)),
                phi_rad: f64::from_bits(self.fb[1].load(Ordering::SeqCst)),
                w_a_m: f64::from_bits(self.fb[2].load(Ordering::SeqCst)),
            };
            if self.fb_seq.load(Ordering::SeqCst) == s1 {
                return Some((s1, m));
            }
        }
        None
    }

    /// Records that the tick thread is alive.
    pub fn touch(&self) {
        let ns = self.base.elapsed().as_nanos() as u64;
        self.last_touch_ns.store(ns.max(1), Ordering::Relaxed);
    }

    /// Whether the tick thread wrote within `within` (true before its first write): the I/O
    /// thread stops the heartbeat when the tick stalls, so the module's watchdog trips.
    pub fn tick_alive(&self, within: Duration) -> bool {
        let t = self.last_touch_ns.load(Ordering::Relaxed);
        t == 0 || self.base.elapsed().as_nanos() as u64 - t <= within.as_nanos() as u64
    }

    /// The next wire sequence number.
    pub fn next_seq(&self) -> u16 {
        self.wire_seq.fetch_add(1, Ordering::Relaxed)
    }
}

/// A hardware backend as the loop sees it: calibration, arming, the queue to its I/O thread.
/// Built by [`serial::open`](super::serial::open), [`slcan::open`](super::slcan::open) and
/// [`can::open`](super::can::open).
pub struct HwBackend {
    kind: BackendKind,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    cal: Calibration,
    zero_codes: [i32; 3],
    zero_volts: [f64; 3],
    armed: bool,
    last: Option<DacWriteInfo>,
    writes: u64,
    notices: VecDeque<BackendNotice>,
    fb_seen: u64,
    watchdog: Duration,
}

impl HwBackend {
    /// Wraps a started I/O thread whose far end's watchdog is `watchdog`. `notices` are
    /// handed to the loop first (start-up report).
    pub(crate) fn new(
        kind: BackendKind,
        shared: Arc<Shared>,
        thread: JoinHandle<()>,
        (cal, watchdog): (Calibration, Duration),
        armed: bool,
        notices: Vec<BackendNotice>,
    ) -> Self {
        let zero = Channel::ALL.map(|ch| cal.volts_to_code(ch, 0.0));
        let mut notices: VecDeque<_> = notices.into();
        if armed {
            notices.push_back(BackendNotice::Armed);
        }
        Self {
            kind,
            shared,
            thread: Some(thread),
            cal,
            zero_codes: zero.map(|z| z.code),
            zero_volts: zero.map(|z| z.quantised_hv_volts),
            armed,
            last: None,
            writes: 0,
            notices,
            fb_seen: 0,
            watchdog,
        }
    }

    /// Whether the backend outputs the commanded voltages (else only the 0 V codes).
    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &Calibration {
        &self.cal
    }

    /// Codes dropped because the I/O thread was behind (the newest always wins).
    pub fn overwritten(&self) -> u64 {
        self.shared.overwritten.load(Ordering::Relaxed)
    }

    fn close(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for HwBackend {
    fn drop(&mut self) {
        self.close();
        let over = self.overwritten();
        if over > 0 {
            eprintln!(
                "note: backend {}: {over} queued code sets were superseded before the link \
                 sent them (link slower than the tick)",
                self.kind
            );
        }
    }
}

impl DacBackend for HwBackend {
    fn kind(&self) -> BackendKind {
        self.kind
    }

    fn write_volts(&mut self, _tick: u64, volts: [f64; 3]) -> Result<(), BackendError> {
        self.shared.touch();
        let (codes, qv, disarmed) = if self.armed {
            let r = self.cal.volts_to_codes(volts);
            (r.map(|c| c.code), r.map(|c| c.quantised_hv_volts), false)
        } else {
            (self.zero_codes, self.zero_volts, true)
        };
        let seq = self.shared.next_seq();
        self.writes += 1;
        self.last = Some(DacWriteInfo {
            sequence: u64::from(seq),
            codes,
            volts: qv,
            disarmed,
        });
        if let Some(e) = self.shared.error(self.kind) {
            return Err(e);
        }
        if self.shared.exited.load(Ordering::SeqCst) {
            return Err(BackendError::new(
                ErrorKind::Disconnected,
                self.kind,
                "the I/O thread has stopped",
            ));
        }
        if self
            .shared
            .queue
            .force_push(TxCodes { seq, codes })
            .is_some()
        {
            self.shared.overwritten.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    }

    fn emergency_stop(&self) -> Option<super::super::EmergencyStop> {
        let shared = self.shared.clone();
        Some(super::super::EmergencyStop::new(move || {
            while shared.queue.pop().is_some() {}
            let req = shared.safe_req.fetch_add(1, Ordering::SeqCst) + 1;
            let t0 = Instant::now();
            while shared.safe_done.load(Ordering::SeqCst) < req {
                if shared.exited.load(Ordering::SeqCst) || t0.elapsed() > SAFE_STATE_TIMEOUT {
                    return false;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            true
        }))
    }

    fn safe_state(&mut self) -> Result<(), BackendError> {
        while self.shared.queue.pop().is_some() {}
        let req = self.shared.safe_req.fetch_add(1, Ordering::SeqCst) + 1;
        let t0 = Instant::now();
        loop {
            if self.shared.safe_done.load(Ordering::SeqCst) >= req {
                return Ok(());
            }
            if self.shared.exited.load(Ordering::SeqCst) {
                return Err(self.shared.error(self.kind).unwrap_or_else(|| {
                    BackendError::new(
                        ErrorKind::Disconnected,
                        self.kind,
                        "the I/O thread has stopped",
                    )
                }));
            }
            if t0.elapsed() > SAFE_STATE_TIMEOUT {
                return Err(BackendError::new(
                    ErrorKind::Timeout,
                    self.kind,
                    format!(
                        "0 V codes not confirmed within {} ms",
                        SAFE_STATE_TIMEOUT.as_millis()
                    ),
                ));
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }

    fn telemetry(&mut self) -> Telemetry {
        match self.shared.feedback() {
            Some((seq, m)) if seq != self.fb_seen && seq != 0 => {
                self.fb_seen = seq;
                Telemetry::measured(m)
            }
            _ => Telemetry::NONE,
        }
    }

    fn last_write(&self) -> Option<DacWriteInfo> {
        self.last
    }

    fn take_notice(&mut self) -> Option<BackendNotice> {
        self.notices.pop_front()
    }

    fn far_end_watchdog(&self) -> Option<Duration> {
        Some(self.watchdog)
    }

    fn begin_recovery(&mut self) -> Result<(), BackendError> {
        if self.shared.exited.load(Ordering::SeqCst) {
            return Err(self.shared.error(self.kind).unwrap_or_else(|| {
                BackendError::new(
                    ErrorKind::Disconnected,
                    self.kind,
                    "the I/O thread has stopped",
                )
            }));
        }
        while self.shared.queue.pop().is_some() {}
        self.shared.recover_req.fetch_add(1, Ordering::SeqCst);
        Ok(())
    }

    fn poll_recovery(&mut self) -> RecoveryPoll {
        let req = self.shared.recover_req.load(Ordering::SeqCst);
        if self.shared.recover_done.load(Ordering::SeqCst) >= req {
            return RecoveryPoll::Ready;
        }
        if self.shared.recover_failed.load(Ordering::SeqCst) >= req
            || self.shared.exited.load(Ordering::SeqCst)
        {
            return RecoveryPoll::Failed(self.shared.error(self.kind).unwrap_or_else(|| {
                BackendError::new(ErrorKind::Other, self.kind, "the recovery failed")
            }));
        }
        RecoveryPoll::Pending
    }
}

/// Heartbeat/deadline helper for I/O threads.
#[derive(Debug, Clone, Copy)]
pub struct Every {
    period: Duration,
    next: Instant,
}

impl Every {
    /// Due at once, then every `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            next: Instant::now(),
        }
    }
    /// Whether it is due at `now` (then schedules the next one).
    pub fn due(&mut self, now: Instant) -> bool {
        if now >= self.next {
            self.next += self.period;
            if self.next < now {
                self.next = now + self.period;
            }
            true
        } else {
            false
        }
    }
}

/// What a backend's I/O thread runs: the start-up (the constructor waits for its result),
/// then the running loop; after a latched error the degraded loop, which sends nothing but
/// still tries the safe state (not when the link is gone) and runs the start-up again when
/// the tick side asks for a recovery.
pub(crate) trait IoLoop {
    /// Brings the device up (handshake, start-up SDOs), ending with the 0 V codes out.
    fn startup(&mut self) -> Result<(), BackendError>;
    /// Runs until [`Shared::stop`]; an error ends it.
    fn run(&mut self) -> Result<(), BackendError>;
    /// Puts the 0 V codes on the wire, acknowledged where the protocol acknowledges.
    fn put_zero(&mut self) -> Result<(), BackendError>;
    /// Reads input for up to `timeout` (in the degraded loop).
    fn listen(&mut self, timeout: Duration) -> Result<(), BackendError>;
    /// The state shared with the tick side.
    fn shared(&self) -> &Shared;
    /// The safe-state requests handled so far (compared with [`Shared::safe_req`]).
    fn safe_handled(&mut self) -> &mut u64;
    /// The recovery requests handled so far (compared with [`Shared::recover_req`]).
    fn recover_handled(&mut self) -> &mut u64;

    /// After a latched error: no more codes or heartbeats, but every safe-state request is
    /// still tried, until [`Shared::stop`] or the link is gone (`false`), or a recovery
    /// request whose start-up succeeded (`true`: the error is cleared, run again).
    fn degraded(&mut self) -> bool {
        while !self.shared().stop.load(Ordering::SeqCst) {
            let req = self.shared().safe_req.load(Ordering::SeqCst);
            if req > *self.safe_handled() {
                *self.safe_handled() = req;
                match self.put_zero() {
                    Ok(()) => self.shared().safe_done.store(req, Ordering::SeqCst),
                    Err(e) if e.kind == ErrorKind::Disconnected => return false,
                    Err(_) => {}
                }
            }
            let rec = self.shared().recover_req.load(Ordering::SeqCst);
            if rec > *self.recover_handled() {
                *self.recover_handled() = rec;
                while self.shared().queue.pop().is_some() {}
                match self.startup() {
                    Ok(()) => {
                        self.shared().clear_error();
                        self.shared().recover_done.store(rec, Ordering::SeqCst);
                        return true;
                    }
                    Err(e) => {
                        tracing::error!(target: "precess::backend", "recovery failed: {e}");
                        self.shared().replace_error(&e);
                        self.shared().recover_failed.store(rec, Ordering::SeqCst);
                        if e.kind == ErrorKind::Disconnected {
                            return false;
                        }
                    }
                }
            }
            if let Err(e) = self.listen(Duration::from_millis(1))
                && e.kind == ErrorKind::Disconnected
            {
                return false;
            }
        }
        false
    }
}

/// Starts the I/O thread `name` on what `make` builds there and waits up to `timeout` for
/// its start-up; on failure or time-out the thread is told to stop and is joined, and the
/// error returned. When the loop ends the thread sets [`Shared::exited`].
pub(crate) fn start_io<T: IoLoop>(
    kind: BackendKind,
    name: String,
    shared: &Arc<Shared>,
    timeout: Duration,
    make: impl FnOnce() -> T + Send + 'static,
) -> Result<JoinHandle<()>, BackendError> {
    let (tx, rx) = std::sync::mpsc::channel();
    let sh = Arc::clone(shared);
    let thread = std::thread::Builder::new()
        .name(name)
        .spawn(move || {
            let mut io = make();
            let r = io.startup();
            let ok = r.is_ok();
            let _ = tx.send(r);
            while ok && let Err(e) = io.run() {
                if e.kind == ErrorKind::Tripped {
                    tracing::warn!(target: "precess::backend", "{kind}: {e}");
                }
                sh.latch(&e);
                if e.kind == ErrorKind::Disconnected || !io.degraded() {
                    break;
                }
            }
            sh.exited.store(true, Ordering::SeqCst);
        })
        .map_err(|e| BackendError::new(ErrorKind::Other, kind, e))?;
    let started = rx.recv_timeout(timeout).unwrap_or_else(|_| {
        Err(BackendError::new(
            ErrorKind::Timeout,
            kind,
            "start-up did not finish",
        ))
    });
    match started {
        Ok(()) => Ok(thread),
        Err(e) => {
            shared.stop.store(true, Ordering::SeqCst);
            let _ = thread.join();
            Err(e)
        }
    }
}

impl HwBackend {
    /// A started backend whose first notice is `summary` followed by the calibration
    /// report (also printed on stderr).
    pub(crate) fn with_report(
        kind: BackendKind,
        shared: Arc<Shared>,
        thread: JoinHandle<()>,
        (cal, watchdog): (Calibration, Duration),
        armed: bool,
        summary: &str,
    ) -> Self {
        let text = calibration_text(kind, &cal);
        eprint!("{text}");
        let notice = BackendNotice::Info(format!(
            "{summary}; {}",
            text.trim_end().replace('\n', "; ")
        ));
        Self::new(kind, shared, thread, (cal, watchdog), armed, vec![notice])
    }
}

/// The calibration report as text lines (stderr and the `info` event).
pub fn calibration_text(backend: BackendKind, cal: &Calibration) -> String {
    let mut s = String::new();
    for c in cal.report().channels {
        s.push_str(&format!(
            "{backend}: channel {}: quantisation step {:.4} V (HV), {:.6} V (amplifier input); \
             saturation range [{:.1}, {:.1}] V; 0 V code {} (gives {:.4} V{})\n",
            c.channel,
            c.step_hv_v,
            c.step_input_v,
            c.hv_min_v,
            c.hv_max_v,
            c.zero_code,
            c.zero_code_hv_v,
            if c.zero_reachable {
                ""
            } else {
                ", 0 V NOT reachable"
            }
        ));
    }
    s
}
