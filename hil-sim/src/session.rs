//! The session loop: one thread, one `poll` loop. Read the wire (≤ 1 ms), let the far end
//! answer at once, step amplifier + shell every millisecond of real time, send the measured
//! state back at `--feedback-hz`, report the far end's events on stdout and in the log.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use precess::backend::sensor::SimSensor;
use precess::log::MeasuredSample;
use precess::log::messages::EventKind;
use precess::wire::canopen::{Feedback, FeedbackCodes};
use precess::wire::peer::PeerEvent;

use crate::far_end::{FarEnd, Outbox};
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

/// The port, the far end behind it, the plant and the log.
pub struct Session {
    port: Port,
    far: Box<dyn FarEnd>,
    plant: Plant,
    log: SimLog,
    start: Instant,
    out: Outbox,
    frames: u64,
    bad_frames: u64,
    writes: u64,
    last_valid_ns: Option<u64>,
}

impl Session {
    /// A session starting now.
    pub fn new(port: Port, far: Box<dyn FarEnd>, plant: Plant, log: SimLog) -> Self {
        Self {
            port,
            far,
            plant,
            log,
            start: Instant::now(),
            out: Outbox::default(),
            frames: 0,
            bad_frames: 0,
            writes: 0,
            last_valid_ns: None,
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
        let mut last_rx_ns = 0u64;
        while !stop.load(Ordering::SeqCst) {
            let now = self.now_ns();
            let next_step = self.plant.step_to(now);
            let timeout =
                Duration::from_nanos(next_step.saturating_sub(now).clamp(100_000, 1_000_000));
            self.out.clear();
            match self.port.recv(&mut buf, timeout) {
                Received::Nothing => {
                    if now.saturating_sub(last_rx_ns) > IDLE_NS {
                        self.far.on_idle(self.now_ns(), &mut self.out);
                    }
                }
                Received::Bytes(n) => {
                    last_rx_ns = self.now_ns();
                    self.far.on_bytes(&buf[..n], last_rx_ns, &mut self.out);
                }
                Received::Frame(f) => self.far.on_frame(&f, self.now_ns(), &mut self.out),
                Received::Gone => {
                    // No controller attached (pseudo-terminal slave closed).
                    self.far.on_idle(self.now_ns(), &mut self.out);
                    std::thread::sleep(Duration::from_millis(2));
                }
                Received::Failed(e) => {
                    eprintln!("hil-sim: {e}");
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
            self.deliver();
            if let Some(ev) = self.far.poll(self.now_ns()) {
                self.on_event(ev, self.far.codes());
            }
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
        format!(
            "stats frames={} bad_frames={}",
            self.frames, self.bad_frames
        )
    }

    /// Puts the far end's answer on the wire, counts its input, handles its events.
    fn deliver(&mut self) {
        let out = std::mem::take(&mut self.out);
        self.port.send(&out);
        if out.valid > 0 {
            self.frames += out.valid;
            self.last_valid_ns = Some(self.now_ns());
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
                self.plant.set_codes(codes);
                self.log.dac_write(
                    now,
                    self.far.kind(),
                    seq.map_or(self.writes, u64::from),
                    (codes, self.plant.volts_of(codes)),
                    clamped,
                );
            }
            PeerEvent::SafeState {
                reason,
                since_last_ms,
            } => {
                self.plant.set_codes(codes);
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

    /// Whether a controller is talking to us (feedback is only sent then).
    fn active(&self) -> bool {
        let recent = self
            .last_valid_ns
            .is_some_and(|t| self.now_ns().saturating_sub(t) < ACTIVE_NS);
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
