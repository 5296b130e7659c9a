//! The servo of one run: built at start-up from the validated config (the inverse table,
//! the reference checked against the model's bands, the limits), then one
//! [`Servo::phase`] and one [`Servo::observe`] per tick, allocation-free.

use std::f64::consts::PI;

use super::feedback::{Observer, ObserverSettings, SampleOutcome, unwrap_near};
use super::feedforward::{Band, InverseTable, MAX_BANDS};
use super::law::Law;
use super::plan::{FeedforwardKind, ServoPlan};
use super::reference::Reference;
use super::shaper::{SLEW_MARGIN, Shaper, ShaperLimits};
use crate::actuation::{Shape, seconds_to_ticks};
use crate::model::ModelError;
use crate::sense::MeasuredSample;

/// Phase beyond a fold the command goes to make a crossing snap, rad.
pub const CROSSING_OVERDRIVE_RAD: f64 = 0.05;
/// Phase rate while crossing a model band, rad/s.
pub const CROSSING_RATE_RAD_PER_S: f64 = 1.0;
/// Events kept between two [`Servo::take_event`] drains.
const EVENT_SLOTS: usize = 8;

/// Why the servo cannot run this config (exit 2: before anything is output).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServoError {
    /// The config has no `[servo]` table.
    #[error("no [servo] table")]
    NoServo,
    /// A model parameter the servo's model refuses.
    #[error("servo model: {0}")]
    Model(#[from] ModelError),
    /// A reference inside a band the model cannot reach at this amplitude.
    #[error(
        "servo reference φ = {phi_rad:.6} rad ({:.3}°) lies in the unreachable band ({:.6}, {:.6}) rad \
         of the model at waveform.amplitude_v = {amplitude_v} V (at or below V̄**, a snap-through \
         jumps over it): choose another reference, or more amplitude (shape = \"window\" gives up to \
         limits.max_v − limits.min_v)",
        phi_rad.to_degrees(), band.lo_rad, band.hi_rad
    )]
    Unreachable {
        /// The offending reference angle, rad.
        phi_rad: f64,
        /// The band (the copy nearest the angle).
        band: Band,
        /// The working amplitude, volts.
        amplitude_v: f64,
    },
    /// The model's branch does not pass through the start axis (below V̄*?).
    #[error(
        "servo: the model has no stable equilibrium with the axis at the start φ = {phi_rad} rad at \
         waveform.amplitude_v = {amplitude_v} V"
    )]
    NoBranch {
        /// The start axis, rad.
        phi_rad: f64,
        /// The working amplitude, volts.
        amplitude_v: f64,
    },
}

/// Something the servo wants on the run's timeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoEvent {
    /// No sample for `feedback_timeout_ms`: the phase is held open loop.
    FeedbackLost {
        /// Silence so far, ms.
        silent_ms: f64,
    },
    /// Samples again: closed loop resumes.
    FeedbackRestored,
    /// No sample for `feedback_abort_ms`: the run must stop (soft stop, exit 1).
    Abort {
        /// Silence so far, ms.
        silent_ms: f64,
    },
    /// The measured axis jumped: a snap-through, from `before` to `after` (rad).
    Snap {
        /// Axis before, rad.
        before: f64,
        /// Axis after, rad.
        after: f64,
    },
    /// A band of the plant is unreachable (learned from a snap), or the reference lies in
    /// one and the axis is held at its edge.
    Band {
        /// Lower edge, rad.
        lo_rad: f64,
        /// Upper edge, rad.
        hi_rad: f64,
    },
}

/// What the servo did this tick (for `/servo/state`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoTick {
    /// Reference φ_r, rad.
    pub reference_phi_rad: f64,
    /// Last accepted measurement (unwrapped), rad.
    pub measured_phi_rad: Option<f64>,
    /// Age of the last sample, s.
    pub measurement_age_s: Option<f64>,
    /// φ_r − measured, rad.
    pub error_rad: Option<f64>,
    /// The phase commanded, rad.
    pub phase_rad: f64,
    /// The phase of the feedforward alone (for the shaped reference), rad.
    pub feedforward_phase_rad: f64,
    /// Phase − feedforward phase, rad.
    pub feedback_phase_rad: f64,
    /// δ̂, rad of axis.
    pub integrator_rad: f64,
    /// Feedback enabled and used.
    pub feedback: bool,
    /// A new sample arrived this tick.
    pub new_sample: bool,
    /// Feedback lost: phase held.
    pub feedback_lost: bool,
    /// The rate limit held the shaped axis back.
    pub rate_limited: bool,
    /// The reference lies in a band: the axis is held at its edge.
    pub band_hold: bool,
    /// A snap was detected this tick.
    pub snap: bool,
    /// The sample of this tick was rejected as an outlier.
    pub outlier: bool,
    /// Crossing a model band (phase pushed past a fold).
    pub crossing: bool,
}

/// What the servo did over the run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ServoReport {
    /// Snaps detected from the measurements.
    pub snaps: u64,
    /// Samples rejected as outliers.
    pub outliers: u64,
    /// Times the feedback was lost.
    pub feedback_lost: u64,
    /// The run was stopped for lost feedback.
    pub aborted: bool,
    /// Unreachable bands of the plant learned from snaps (lo, hi), rad.
    pub learned_bands: Vec<(f64, f64)>,
    /// The model's own unreachable bands at this amplitude (lo, hi), rad.
    pub model_bands: Vec<(f64, f64)>,
}

/// Side of a band.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Below,
    Above,
}

/// The closed-loop axis controller of one run.
#[derive(Debug, Clone)]
pub struct Servo {
    table: InverseTable,
    /// Phases of the folds at each model band's lower and upper edge.
    folds: [(f64, f64); MAX_BANDS],
    /// The feedforward law in use.
    feedforward: FeedforwardKind,
    feedback: bool,
    reference: Reference,
    shaper: Shaper,
    observer: Observer,
    dt_s: f64,
    plateau_start: u64,
    plateau_end: u64,
    latency_ticks: u64,
    hist: Vec<f64>,
    timeout_ticks: u64,
    abort_ticks: u64,
    integral_time_s: f64,
    band_margin_rad: f64,
    max_phase_step: f64,
    /// The model is `dynamic` (`[model] fidelity`).
    dynamic: bool,
    phase: f64,
    phi_start: f64,
    started: bool,
    lost: bool,
    aborted: bool,
    lost_count: u64,
    crossing_side: Option<Side>,
    /// After a snap across a band: the side the shell landed on, kept until the reference
    /// gets there too or clearly turns back (no way back across a fold without a command).
    latch: Option<(Band, Side)>,
    band_hold: bool,
    events: [Option<ServoEvent>; EVENT_SLOTS],
    n_events: usize,
    last: ServoTick,
}

impl Servo {
    /// The servo of a plan (`Config::servo_plan`): builds the inverse table of the model's
    /// branch at the plan's amplitude for its shape, derives the rate limits, and refuses a
    /// reference inside an unreachable band.
    pub fn new(plan: &ServoPlan) -> Result<Self, ServoError> {
        let table = Self::model_table(plan);
        Self::with_table(plan, table)
    }

    /// The inverse table of the plan's model at its shape and amplitude (what
    /// [`new`](Self::new) builds; runs of the same model may share it).
    pub fn model_table(plan: &ServoPlan) -> InverseTable {
        let law = Law::new(&plan.shell, &plan.actuators, plan.shape, plan.amplitude_v);
        InverseTable::build(&law, 0.0, 0.0)
    }

    /// [`new`](Self::new) with a table built by [`model_table`](Self::model_table) for the
    /// same model, shape and amplitude.
    pub fn with_table(plan: &ServoPlan, table: InverseTable) -> Result<Self, ServoError> {
        let s = &plan.settings;
        let shape: Shape = plan.shape;
        let amplitude_v = plan.amplitude_v;
        let law = Law::new(&plan.shell, &plan.actuators, shape, amplitude_v);
        let phi_start = 0.0;
        if table.phase_of(phi_start).is_err() {
            return Err(ServoError::NoBranch {
                phi_rad: phi_start,
                amplitude_v,
            });
        }
        let reference = plan.reference.clone();
        for (a, b) in reference.covered_intervals() {
            for band in table.bands() {
                if band.meets(a, b) {
                    let phi = if band.near(a).contains(a) || a == b {
                        a
                    } else {
                        0.5 * (band.near(a).lo_rad + band.near(a).hi_rad)
                    };
                    return Err(ServoError::Unreachable {
                        phi_rad: phi,
                        band: band.near(phi),
                        amplitude_v,
                    });
                }
            }
        }
        let mut folds = [(f64::NAN, f64::NAN); MAX_BANDS];
        for (i, b) in table.bands().enumerate() {
            let edge = |phi: f64, near: f64| {
                law.stable_phase_of(table.axis().theta_of_phi(phi), near)
                    .map_or(f64::NAN, |r| r.t)
            };
            folds[i] = (
                edge(b.lo_rad, 2.0 * b.lo_rad),
                edge(b.hi_rad, 2.0 * b.hi_rad),
            );
        }
        let rate_hz = plan.tick_rate_hz;
        let dt_s = 1.0 / rate_hz;
        let max_rate = Shape::max_phase_rate_rad_per_s(amplitude_v, plan.slew_v_per_s);
        let limits = ShaperLimits::derive(
            s.quasi_static_tolerance_rad,
            table.omega_n_min(),
            plan.damping_ratio,
            table.dphi_dt_min(),
            max_rate,
        );
        let latency_ticks = seconds_to_ticks(s.sensor_latency_ms * 1e-3, rate_hz);
        let envelope = plan.envelope;
        let ms_ticks = |ms: f64| seconds_to_ticks(ms * 1e-3, rate_hz).max(1);
        let phase = table.phase_of(phi_start).map_or(0.0, |(t, _)| t);
        let dynamic = plan.dynamic;
        Ok(Self {
            folds,
            feedforward: s.feedforward,
            feedback: s.feedback,
            reference,
            shaper: Shaper::new(limits, dt_s, phi_start),
            observer: {
                let o = Observer::new(ObserverSettings {
                    integral_time_s: s.integral_time_s,
                    max_correction_rad: s.max_correction_rad,
                    gate_rad: s.outlier_gate_rad,
                    dynamic_allowance_rad: if dynamic {
                        2.0 * s.quasi_static_tolerance_rad
                    } else {
                        0.0
                    },
                });
                if dynamic {
                    o.with_lowpass(table.omega_n_min() / 3.0)
                } else {
                    o
                }
            },
            dt_s,
            plateau_start: envelope.ramp_in_ticks(),
            plateau_end: envelope.stop_tick(),
            latency_ticks,
            hist: vec![phi_start; (latency_ticks as usize + 2).max(4)],
            timeout_ticks: ms_ticks(s.feedback_timeout_ms),
            abort_ticks: ms_ticks(s.feedback_abort_ms),
            integral_time_s: s.integral_time_s,
            band_margin_rad: s.band_margin_rad,
            dynamic,
            max_phase_step: SLEW_MARGIN * max_rate * dt_s,
            phase,
            phi_start,
            started: false,
            lost: false,
            aborted: false,
            lost_count: 0,
            crossing_side: None,
            latch: None,
            band_hold: false,
            events: [None; EVENT_SLOTS],
            n_events: 0,
            last: ServoTick::default(),
            table,
        })
    }

    /// The inverse table (the model's branch).
    pub fn table(&self) -> &InverseTable {
        &self.table
    }

    /// The rate limits in use.
    pub fn limits(&self) -> ShaperLimits {
        self.shaper.limits()
    }

    /// What the servo did in the last tick.
    pub fn last(&self) -> &ServoTick {
        &self.last
    }

    /// Whether the run must stop (feedback lost for `feedback_abort_ms`).
    pub fn aborted(&self) -> bool {
        self.aborted
    }

    /// The next event for the timeline.
    pub fn take_event(&mut self) -> Option<ServoEvent> {
        if self.n_events == 0 {
            return None;
        }
        let e = self.events[0].take();
        self.events.rotate_left(1);
        self.n_events -= 1;
        e
    }

    fn push_event(&mut self, e: ServoEvent) {
        if self.n_events < EVENT_SLOTS {
            self.events[self.n_events] = Some(e);
            self.n_events += 1;
        }
    }

    /// The run's summary.
    pub fn report(&self) -> ServoReport {
        ServoReport {
            snaps: self.observer.snaps(),
            outliers: self.observer.outliers(),
            feedback_lost: self.lost_count,
            aborted: self.aborted,
            learned_bands: self
                .observer
                .bands()
                .map(|b| (b.lo_rad, b.hi_rad))
                .collect(),
            model_bands: self.table.bands().map(|b| (b.lo_rad, b.hi_rad)).collect(),
        }
    }

    /// The feedforward phase of axis `phi` and dφ/dt there (in a model band: Err).
    #[inline]
    fn ff_phase(&self, phi: f64) -> Result<(f64, f64), Band> {
        match self.feedforward {
            FeedforwardKind::Paper => Ok((2.0 * phi, 0.5)),
            FeedforwardKind::Model => self.table.phase_of(phi).map_err(|u| u.band),
        }
    }

    /// The model's axis for an applied phase (nearest `near`).
    fn model_phi(&self, t: f64, near: f64) -> f64 {
        match self.feedforward {
            FeedforwardKind::Paper => 0.5 * t,
            FeedforwardKind::Model => self.table.phi_of(t, near),
        }
    }

    /// Where the shell is believed to be: the last accepted sample, else the shaped axis.
    fn shell_phi(&self) -> f64 {
        self.observer
            .last_accepted()
            .filter(|_| self.feedback)
            .unwrap_or(self.shaper.phi())
    }

    /// A known band (the model's or a learned one) containing `phi`.
    fn band_containing(&self, phi: f64) -> Option<Band> {
        let model = self.table.bands();
        let learned = self.observer.bands();
        model
            .chain(learned)
            .find(|b| b.contains(phi))
            .map(|b| b.near(phi))
    }

    /// The reference with known bands replaced by their edge on the shell's side, and held
    /// on the landing side of a snap until the reference crosses the band too (or turns back
    /// by more than half the band's width: a commanded crossing back).
    fn effective(&mut self, phi: f64, rate: f64) -> (f64, f64, bool) {
        if let Some((band, side)) = self.latch {
            let b = band.near(phi);
            // A reference that turns back by half the band's width is a commanded crossing
            // back; nearer, it only grazed the fold.
            let back = 0.5 * (b.hi_rad - b.lo_rad);
            let m = self.band_margin_rad;
            match side {
                Side::Above if phi >= b.hi_rad || phi < b.lo_rad - back => self.latch = None,
                Side::Below if phi <= b.lo_rad || phi > b.hi_rad + back => self.latch = None,
                Side::Above => return (b.hi_rad + m, 0.0, true),
                Side::Below => return (b.lo_rad - m, 0.0, true),
            }
        }
        match self.band_containing(phi) {
            None => (phi, rate, false),
            Some(b) => {
                let shell = self.shell_phi();
                let above = shell >= 0.5 * (b.lo_rad + b.hi_rad);
                let edge = if above {
                    b.hi_rad + self.band_margin_rad
                } else {
                    b.lo_rad - self.band_margin_rad
                };
                (edge, 0.0, true)
            }
        }
    }

    /// The phase of tick `tick` at ramp envelope `envelope`.
    pub fn phase(&mut self, tick: u64, envelope: f64) -> f64 {
        let tau = (tick as f64 - self.plateau_start as f64) * self.dt_s;
        let plateau = tick >= self.plateau_start && tick < self.plateau_end && envelope >= 1.0;
        let mut out = ServoTick {
            feedback: self.feedback,
            ..ServoTick::default()
        };
        self.check_silence(tick);
        out.feedback_lost = self.lost;
        let (phi_r, rate_r) = if tau >= 0.0 {
            self.reference.at(tau)
        } else {
            (self.phi_start, 0.0)
        };
        out.reference_phi_rad = phi_r;
        let mut delta = if self.feedback {
            self.observer.delta()
        } else {
            0.0
        };
        let mut model_phi;
        if self.lost || !plateau {
            // Hold the phase (feedback lost, ramps): open loop, nothing integrates.
            if !self.started {
                self.phase = self.ff_phase(self.phi_start).map_or(self.phase, |p| p.0);
            }
            model_phi = self.hist[self.slot(tick.saturating_sub(1))];
            if !self.started {
                model_phi = self.phi_start;
            }
            out.feedforward_phase_rad = self.phase;
        } else {
            self.started = true;
            let (target, target_rate, hold) = self.effective(phi_r, rate_r);
            out.band_hold = hold;
            let phi_s = self.shaper.step(target, target_rate);
            out.rate_limited = self.shaper.limited();
            if self.feedback {
                self.observer.move_anchor(phi_s);
                delta = self.observer.delta();
            }
            let wanted = phi_s - delta;
            out.feedforward_phase_rad = self.ff_phase(phi_s).map_or(self.phase, |p| p.0);
            let (t, crossing) = match self.ff_phase(wanted) {
                Ok((t, _)) => {
                    self.crossing_side = None;
                    (t, false)
                }
                Err(_) => (self.crossing_phase(wanted, target), true),
            };
            out.crossing = crossing;
            let step = if crossing {
                CROSSING_RATE_RAD_PER_S * self.dt_s
            } else {
                self.max_phase_step
            };
            let want_step = t - self.phase;
            let clamped = want_step.clamp(-step, step);
            let limited = clamped != want_step;
            self.phase += clamped;
            out.rate_limited |= limited && !crossing;
            model_phi = if limited || crossing {
                self.model_phi(self.phase, wanted)
            } else {
                wanted
            };
            if hold
                && !self.band_hold
                && let Some(b) = self.band_containing(phi_r)
            {
                self.push_event(ServoEvent::Band {
                    lo_rad: b.lo_rad,
                    hi_rad: b.hi_rad,
                });
            }
            self.band_hold = hold;
        }
        let slot = self.slot(tick);
        self.hist[slot] = model_phi;
        out.phase_rad = self.phase;
        out.feedback_phase_rad = self.phase - out.feedforward_phase_rad;
        out.integrator_rad = delta;
        out.measured_phi_rad = self.observer.last_accepted();
        out.measurement_age_s = self.observer.last_sample_tick().map(|s| {
            tick.saturating_sub(s) as f64 * self.dt_s + self.latency_ticks as f64 * self.dt_s
        });
        out.error_rad = out.measured_phi_rad.map(|m| phi_r - m);
        self.last = out;
        self.phase
    }

    /// The phase that crosses (or holds at) the model band containing `wanted`: past the
    /// fold of the shell's arm towards `target`, or just inside the arm the shell is on.
    fn crossing_phase(&mut self, wanted: f64, target: f64) -> f64 {
        let Some((i, m)) = self
            .table
            .bands()
            .enumerate()
            .find(|(_, m)| m.contains(wanted))
        else {
            return self.phase;
        };
        let b = m.near(wanted);
        let turns = ((b.lo_rad - m.lo_rad) / PI).round();
        let (lo_fold, hi_fold) = self.folds[i];
        let (lo_fold, hi_fold) = (lo_fold + 2.0 * PI * turns, hi_fold + 2.0 * PI * turns);
        let up = target >= b.hi_rad;
        let od = CROSSING_OVERDRIVE_RAD;
        let side = self
            .crossing_side
            .unwrap_or(if up { Side::Below } else { Side::Above });
        let side = if self.feedback {
            // The measurement says which arm the shell is on.
            let shell = self.shell_phi();
            if shell >= b.hi_rad {
                Side::Above
            } else if shell <= b.lo_rad {
                Side::Below
            } else {
                side
            }
        } else {
            // Feedforward only: the model's arm flips once the phase passed the fold.
            match side {
                Side::Below if self.phase >= lo_fold + 0.5 * od => Side::Above,
                Side::Above if self.phase <= hi_fold - 0.5 * od => Side::Below,
                s => s,
            }
        };
        self.crossing_side = Some(side);
        match (side, up) {
            (Side::Below, true) => lo_fold + od,
            (Side::Below, false) => lo_fold - od,
            (Side::Above, false) => hi_fold - od,
            (Side::Above, true) => hi_fold + od,
        }
    }

    fn slot(&self, tick: u64) -> usize {
        (tick % self.hist.len() as u64) as usize
    }

    fn check_silence(&mut self, tick: u64) {
        if !self.feedback {
            return;
        }
        let since = tick.saturating_sub(self.observer.last_sample_tick().unwrap_or(0));
        let silent_ms = since as f64 * self.dt_s * 1e3;
        if since > self.timeout_ticks && !self.lost {
            self.lost = true;
            self.lost_count += 1;
            self.push_event(ServoEvent::FeedbackLost { silent_ms });
        }
        if since > self.abort_ticks && !self.aborted {
            self.aborted = true;
            self.push_event(ServoEvent::Abort { silent_ms });
        }
    }

    /// Takes the sample that arrived at `tick` (if any).
    pub fn observe(&mut self, tick: u64, sample: Option<MeasuredSample>) {
        let Some(m) = sample.filter(|_| self.feedback) else {
            return;
        };
        self.last.new_sample = true;
        let taken = tick.saturating_sub(self.latency_ticks);
        let model_phi = if tick - taken < self.hist.len() as u64 {
            self.hist[self.slot(taken)]
        } else {
            self.hist[self.slot(tick)]
        };
        if !self.started {
            // Before the plateau: the shell is where it is; start from the measured axis.
            let phi = unwrap_near(m.phi_rad, self.phi_start);
            if phi.is_finite() && self.ff_phase(phi).is_ok() {
                self.phi_start = phi;
                self.shaper.reset(phi);
                for h in &mut self.hist {
                    *h = phi;
                }
            }
        }
        let gap = self
            .observer
            .last_sample_tick()
            .map_or(1, |l| tick.saturating_sub(l).max(1));
        let gain = 1.0 - (-(gap as f64 * self.dt_s) / self.integral_time_s).exp();
        let in_plateau = self.started && taken >= self.plateau_start && taken < self.plateau_end;
        if self.lost && !self.aborted {
            self.lost = false;
            self.push_event(ServoEvent::FeedbackRestored);
        }
        if !in_plateau {
            // Ramps: the amplitude is not the model's; the sample only says where the shell is.
            self.observer.follow(tick, m.phi_rad);
            return;
        }
        // A dynamic shell lags its quasi-static equilibrium while the wanted axis
        // accelerates: that lag is no mismatch, so the level waits (the slope holds it).
        let accelerating = self.dynamic
            && self.shaper.acceleration().abs()
                > 0.05 * self.shaper.limits().acceleration_rad_per_s2;
        let integrate = self.crossing_side.is_none() && !accelerating;
        let gap_s = gap as f64 * self.dt_s;
        let outcome = self
            .observer
            .sample(tick, m.phi_rad, model_phi, integrate, gain, gap_s);
        match outcome {
            SampleOutcome::Accepted | SampleOutcome::Resync => {}
            SampleOutcome::Outlier => self.last.outlier = true,
            SampleOutcome::Snap { before, after } => {
                self.last.snap = true;
                self.push_event(ServoEvent::Snap { before, after });
                if let Some(b) = self.band_containing(0.5 * (before + after)) {
                    self.push_event(ServoEvent::Band {
                        lo_rad: b.lo_rad,
                        hi_rad: b.hi_rad,
                    });
                    let side = if after > before {
                        Side::Above
                    } else {
                        Side::Below
                    };
                    self.latch = Some((b, side));
                }
                if self.started {
                    // The shell is where it landed: the shaped axis restarts there, so the
                    // phase stays where the snap happened (no way back across the fold).
                    self.shaper.reset(after);
                }
            }
        }
    }
}
