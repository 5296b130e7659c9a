//! The session loop: one thread, one `poll` loop. Read the wire (≤ 1 ms), let the far end
//! answer at once, step amplifier + shell every millisecond of real time, send the measured
//! state back at `--feedback-hz`, report the far end's events on stdout and in the log, and
//! apply the `--fault` plan ([`crate::fault`]).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use precess::log::messages::EventKind;
use precess::sense::{MeasuredSample, SimSensor};
use precess::wire::canopen::{CanFrame, Feedback, FeedbackCodes};
use precess::wire::peer::PeerEvent;

use crate::far_end::{FarEnd, Outbox};
use crate::fault::{Injector, Scheduled};
use crate::log::SimLog;
use crate::plant::Plant;
use crate::port::{Port, Received};
use crate::say;

/// A byte port quiet for this long is idle (an incomplete frame is dropped).
const IDLE_NS: u64 = 20_000_000;
/// A controller that sent no valid frame for this long is gone (no more feedback).
const ACTIVE_NS: u64 = 1_000_000_000;
/// Period of the `stats` line (when the counts change).
const STATS_NS: u64 = 500_000_000;
/// Window of the far end's own loop gaps reported with each applied output.
const GAP_WINDOW_NS: u64 = 100_000_000;
/// At most this many reads (4 KiB or one frame each) of what is already waiting before the
/// timers run.
const MAX_DRAIN_READS: usize = 64;

/// Input held back by `--fault delay=D`.
enum Held {
    Bytes(Vec<u8>),
    Frame(CanFrame),
}

/// A fault that ends at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ending {
    Heartbeat,
    BusOff,
}

/// The port, the far end behind it, the plant, the log and the fault plan.
pub struct Session {
    port: Port,
    far: Box<dyn FarEnd>,
    plant: Plant,
    log: SimLog,
    faults: Injector,
    start: Instant,
    out: Outbox,
    frames: u64,
    bad_frames: u64,
    writes: u64,
    last_valid_ns: Option<u64>,
    /// When the current session started (its first valid frame), ns.
    session_start: Option<u64>,
    held: VecDeque<(u64, Held)>,
    endings: Vec<(u64, Ending)>,
    /// The codes the far end applies (what the last `/far_end/applied` said).
    applied: [i32; 3],
    /// Recent gaps between two passes of the loop: (time, gap), ns.
    gaps: VecDeque<(u64, u64)>,
}

impl Session {
    /// A session starting now.
    pub fn new(
        port: Port,
        far: Box<dyn FarEnd>,
        plant: Plant,
        log: SimLog,
        faults: Injector,
    ) -> Self {
        let applied = far.codes();
        Self {
            port,
            far,
            plant,
            log,
            faults,
            start: Instant::now(),
            out: Outbox::default(),
            frames: 0,
            bad_frames: 0,
            writes: 0,
            last_valid_ns: None,
            session_start: None,
            held: VecDeque::new(),
            endings: Vec::new(),
            applied,
            gaps: VecDeque::new(),
        }
    }

    fn now_ns(&self) -> u64 {
        self.start.elapsed().as_nanos() as u64
    }

    /// An event in the log.
    pub fn event(&self, kind: EventKind, text: String) {
        self.log.event(self.now_ns(), kind, text);
    }

    /// Serves until `stop` is set, then logs the final counts and finishes the log.
    ///
    /// # Errors
    /// The log's failure to finish.
    pub fn run(
        mut self,
        stop: &AtomicBool,
        mut sensor: SimSensor,
        feedback_stop_after_s: Option<f64>,
    ) -> Result<(), crate::Failure> {
        let mut active_since: Option<u64> = None;
        let mut next_stats = STATS_NS;
        let mut reported = (0u64, 0u64);
        let mut session_active = false;
        let mut buf = [0u8; 4096];
        let bytes_capacity = buf.len();
        let mut last_rx_ns = 0u64;
        let mut last_pass_ns = self.now_ns();
        while !stop.load(Ordering::SeqCst) {
            let now = self.now_ns();
            self.note_gap(now, now.saturating_sub(last_pass_ns));
            last_pass_ns = now;
            let next_step = self.plant.step_to(now);
            let timeout =
                Duration::from_nanos(next_step.saturating_sub(now).clamp(100_000, 1_000_000));
            self.out.clear();
            // Everything already waiting is read before the timers run: after a stall of
            // this process (the VM descheduling it), the controller's heartbeat may sit
            // behind a full buffer, and a real module would have seen it on time. Bounded,
            // so a flood cannot keep the watch from running.
            let mut timeout = timeout;
            for _ in 0..MAX_DRAIN_READS {
                let more = match self.port.recv(&mut buf, timeout) {
                    Received::Nothing => {
                        if now.saturating_sub(last_rx_ns) > IDLE_NS && self.held.is_empty() {
                            self.far.on_idle(self.now_ns(), &mut self.out);
                        }
                        false
                    }
                    Received::Bytes(n) => {
                        last_rx_ns = self.now_ns();
                        let bytes = &mut buf[..n];
                        self.faults.corrupt(bytes);
                        self.hold_or_handle(Held::Bytes(bytes.to_vec()));
                        n == bytes_capacity
                    }
                    Received::Frame(f) => {
                        self.hold_or_handle(Held::Frame(f));
                        true
                    }
                    Received::Gone => {
                        // No controller attached (pseudo-terminal slave closed).
                        self.far.on_idle(self.now_ns(), &mut self.out);
                        std::thread::sleep(Duration::from_millis(2));
                        false
                    }
                    Received::Failed(e) => {
                        eprintln!("hil-sim: {e}");
                        std::thread::sleep(Duration::from_millis(10));
                        false
                    }
                };
                if !more {
                    break;
                }
                timeout = Duration::ZERO;
            }
            self.release_held();
            self.deliver();
            self.out.clear();
            let talk = self.recent();
            self.far.poll(self.now_ns(), talk, &mut self.out);
            self.deliver();
            self.run_faults();
            let now = self.now_ns();
            // The feedback: sampled at --feedback-hz, noisy and late as configured.
            if let Some(m) = sensor.observe(now as f64 * 1e-9, &self.plant.sample()) {
                let cut = feedback_stop_after_s
                    .zip(active_since)
                    .is_some_and(|(s, since)| now.saturating_sub(since) as f64 * 1e-9 > s);
                self.send_feedback(m, cut);
            }
            let active = self.active();
            if active && active_since.is_none() {
                active_since = Some(now);
            }
            if active != session_active {
                session_active = active;
                say(if active {
                    "session active"
                } else {
                    "session idle"
                });
            }
            if now >= next_stats {
                next_stats = now + STATS_NS;
                if (self.frames, self.bad_frames) != reported {
                    reported = (self.frames, self.bad_frames);
                    let t = self.stats();
                    say(&t);
                    self.event(EventKind::Info, t);
                }
            }
        }
        say(&self.stats());
        self.event(
            EventKind::Stop,
            format!("frames={} bad_frames={}", self.frames, self.bad_frames),
        );
        self.log.finish()
    }

    fn stats(&self) -> String {
        let mut s = format!(
            "stats frames={} bad_frames={}",
            self.frames, self.bad_frames
        );
        if self.faults.dropped + self.faults.corrupted > 0 {
            s.push_str(&format!(
                " dropped={} corrupted_bytes={}",
                self.faults.dropped, self.faults.corrupted
            ));
        }
        s
    }

    fn note_gap(&mut self, now: u64, gap: u64) {
        while self
            .gaps
            .front()
            .is_some_and(|(t, _)| now.saturating_sub(*t) > GAP_WINDOW_NS)
        {
            self.gaps.pop_front();
        }
        self.gaps.push_back((now, gap));
    }

    /// The longest gap of the loop over the window, ms.
    fn recent_gap_ms(&self) -> f64 {
        self.gaps.iter().map(|(_, g)| *g).max().unwrap_or(0) as f64 * 1e-6
    }

    /// Input from the controller: handled now, or held for `--fault delay=D`.
    fn hold_or_handle(&mut self, input: Held) {
        let delay = self.faults.delay_ns();
        if delay > 0 {
            self.held.push_back((self.now_ns() + delay, input));
        } else {
            self.handle(input);
        }
    }

    fn release_held(&mut self) {
        let now = self.now_ns();
        while self.held.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, input)) = self.held.pop_front() {
                self.handle(input);
            }
        }
    }

    fn handle(&mut self, input: Held) {
        let now = self.now_ns();
        let faults = &mut self.faults;
        let mut lose = || faults.lose();
        match input {
            Held::Bytes(b) => self.far.on_bytes(&b, now, &mut lose, &mut self.out),
            Held::Frame(f) => self.far.on_frame(&f, now, &mut lose, &mut self.out),
        }
    }

    /// The scheduled faults due now (the schedule counts from the session's first frame).
    fn run_faults(&mut self) {
        let now = self.now_ns();
        let ended: Vec<Ending> = self
            .endings
            .iter()
            .filter(|(t, _)| *t <= now)
            .map(|(_, e)| *e)
            .collect();
        self.endings.retain(|(t, _)| *t > now);
        for e in ended {
            self.out.clear();
            match e {
                Ending::Heartbeat => self.far.set_heartbeat(true),
                Ending::BusOff => self.far.set_bus_off(false, &mut self.out),
            }
            self.fault_line(&format!("fault_end {e:?}"));
            self.deliver();
        }
        let Some(start) = self.session_start else {
            return;
        };
        while let Some((fault, item)) = self.faults.due(now.saturating_sub(start)) {
            let item = item.to_owned();
            self.fault_line(&format!("fault {item}"));
            self.out.clear();
            match fault {
                Scheduled::Reset => self.far.reset(&mut self.out),
                Scheduled::HeartbeatStop { for_ns } => {
                    self.far.set_heartbeat(false);
                    if let Some(d) = for_ns {
                        self.endings.push((now + d, Ending::Heartbeat));
                    }
                }
                Scheduled::Emcy { code } => self.far.emcy(code, &mut self.out),
                Scheduled::BusOff { for_ns } => {
                    self.far.set_bus_off(true, &mut self.out);
                    self.endings.push((now + for_ns, Ending::BusOff));
                }
                Scheduled::Stall { for_ns } => std::thread::sleep(Duration::from_nanos(for_ns)),
            }
            self.deliver();
        }
    }

    fn fault_line(&self, text: &str) {
        say(text);
        self.event(EventKind::Info, text.to_owned());
    }

    /// Puts the far end's answer on the wire, counts its input, handles its events.
    fn deliver(&mut self) {
        let out = std::mem::take(&mut self.out);
        self.port.send(&out);
        if out.valid > 0 {
            self.frames += out.valid;
            let now = self.now_ns();
            self.last_valid_ns = Some(now);
            if self.session_start.is_none() {
                self.session_start = Some(now);
                self.faults.restart();
            }
        }
        self.bad_frames += out.bad;
        for &(ev, codes) in &out.events {
            self.on_event(ev, codes);
        }
        self.out = out;
    }

    /// `codes`: what the far end outputs right after the event.
    fn on_event(&mut self, ev: PeerEvent, codes: [i32; 3]) {
        let now = self.now_ns();
        match ev {
            PeerEvent::Codes {
                seq,
                codes,
                clamped,
            } => {
                self.writes += 1;
                self.log.dac_write(
                    now,
                    self.far.kind(),
                    seq.map_or(self.writes, u64::from),
                    (codes, self.plant.volts_of(codes)),
                    clamped,
                );
                self.apply(codes, "controller");
            }
            PeerEvent::SafeState {
                reason,
                since_last_ms,
            } => {
                self.apply(codes, reason.as_str());
                let text = format!(
                    "reason={} since_last_ms={since_last_ms:.1} codes={codes:?} volts={:?}",
                    reason.as_str(),
                    self.plant.target_v()
                );
                say(&format!("safe_state {text}"));
                self.event(EventKind::SafeState, text);
            }
            PeerEvent::Recovered => {
                say("recovered");
                self.event(EventKind::Info, "recovered".into());
            }
            PeerEvent::Nmt(c) => {
                self.apply(codes, "controller");
                say(&format!("nmt {c:?}"));
                self.event(EventKind::Info, format!("nmt {c:?}"));
            }
            PeerEvent::Sdo {
                index,
                subindex,
                value,
                accepted,
            } => {
                let t = format!(
                    "sdo {index:#06x}:{subindex}={value:#x} {}",
                    if accepted { "ok" } else { "abort" }
                );
                say(&t);
                self.event(EventKind::Info, t);
            }
            PeerEvent::Ignored => {}
        }
    }

    /// The far end now applies `codes`: the plant's input, and `/far_end/applied` when they
    /// changed.
    fn apply(&mut self, codes: [i32; 3], source: &str) {
        self.plant.set_codes(codes);
        if codes != self.applied {
            self.applied = codes;
            let gap = self.recent_gap_ms();
            self.log
                .applied(self.now_ns(), codes, self.plant.target_v(), source, gap);
        }
    }

    /// Whether a controller sent a valid frame lately (the far end's own heartbeat and
    /// emergencies go out only then: nobody reads a pseudo-terminal without a controller).
    fn recent(&self) -> bool {
        self.last_valid_ns
            .is_some_and(|t| self.now_ns().saturating_sub(t) < ACTIVE_NS)
    }

    /// Whether a controller is talking to us (feedback is only sent then).
    fn active(&mut self) -> bool {
        let recent = self.recent();
        if !recent && self.session_start.is_some() {
            // The session is over: the next controller gets the schedule from its start.
            self.session_start = None;
            self.endings.clear();
            self.far.set_heartbeat(true);
            let mut out = Outbox::default();
            self.far.set_bus_off(false, &mut out);
        }
        recent && self.far.running()
    }

    /// Logs the plant and sends the measured sample `m` (unless `cut`, or no controller).
    fn send_feedback(&mut self, m: MeasuredSample, cut: bool) {
        self.log.plant(self.now_ns(), &self.plant);
        if !self.active() || cut {
            return;
        }
        let fb = Feedback {
            theta_rad: m.theta_rad,
            phi_rad: m.phi_rad,
            w_a_m: m.w_a_m,
        };
        let Ok(q) = FeedbackCodes::quantise(&fb) else {
            return;
        };
        self.out.clear();
        self.far.feedback(q.codes, &mut self.out);
        self.deliver();
    }
}
