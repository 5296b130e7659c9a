//! The message types written to the MCAP topics (SPEC §7), one struct per topic.
//!
//! Field names are a stable interface: fields may be added, never renamed. Every type derives
//! `Serialize + Deserialize + JsonSchema`; the JSON schema registered in the file is generated
//! from the type itself. Non-finite floats are written as JSON `null` (serde_json's rule);
//! the safety chain guarantees the output voltages are finite.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

pub use super::log_level::LogLevel;
use super::record::EventDetail;
use super::scene::FoxgloveTime;
use crate::backend::BackendKind;
use crate::backend::ErrorKind;

/// Topic names, one constant per channel of a run log.
pub mod topics {
    /// [`ActuationCommand`](super::ActuationCommand), one per tick.
    pub const ACTUATION_COMMAND: &str = "/actuation/command";
    /// [`DacWrite`](super::DacWrite), one per backend write.
    pub const DAC_WRITE: &str = "/dac/write";
    /// [`ShellState`](super::ShellState), the model's state (sim backend: every tick).
    pub const SHELL_STATE: &str = "/shell/state";
    /// [`ShellMeasured`](super::ShellMeasured), feedback received from `hil-sim`.
    pub const SHELL_MEASURED: &str = "/shell/measured";
    /// [`LoopTiming`](super::LoopTiming), one per tick.
    pub const LOOP_TIMING: &str = "/loop/timing";
    /// [`Event`](super::Event): start, arming, snaps, faults, ...
    pub const EVENTS: &str = "/events";
    /// [`LogLine`](super::LogLine) (`foxglove.Log`): tracing messages.
    pub const LOG: &str = "/log";
    /// [`SceneUpdate`](crate::log::SceneUpdate): opt-in 3D mesh of the shell.
    pub const SHELL_SCENE: &str = "/shell/scene";
    /// [`ServoState`](super::ServoState): the servo, every tick of a `[servo]` run.
    pub const SERVO_STATE: &str = "/servo/state";
    /// [`FarEndApplied`](super::FarEndApplied): hil-sim's applied outputs (opt-in).
    pub const FAR_END_APPLIED: &str = "/far_end/applied";
}

/// A message type bound to one topic, with the schema name registered for it.
pub trait TopicMessage: Serialize + JsonSchema {
    /// The MCAP topic this type is written to.
    const TOPIC: &'static str;
    /// The MCAP schema name (encoding `jsonschema`).
    const SCHEMA_NAME: &'static str;
}

/// `/actuation/command`: what the actuation chain computed this tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ActuationCommand {
    /// Run time τ in seconds.
    pub t_s: f64,
    /// Waveform phase t = ω·τ + t0 in radians.
    pub phase_rad: f64,
    /// Configured amplitude V̄ in volts.
    pub amplitude_v: f64,
    /// Ramp envelope in [0, 1].
    pub envelope: f64,
    /// Commanded voltages before the safety chain, volts.
    pub raw_v: [f64; 3],
    /// Voltages sent to the backend after guard, clamp and slew limit, volts.
    pub out_v: [f64; 3],
    /// Per channel: the clamp was active this tick.
    pub clamped: [bool; 3],
    /// Per channel: the slew-rate limit was active this tick.
    pub slew_limited: [bool; 3],
}

/// Outcome of one backend write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum WriteResult {
    /// Written and (where the protocol has one) acknowledged.
    Ok,
    /// The device did not answer in time.
    Timeout,
    /// The link is gone.
    Disconnected,
    /// The CAN controller is bus-off.
    BusOff,
    /// The peer violated the protocol.
    Protocol,
    /// Any other failure.
    Other,
    /// Not armed: the backend wrote 0 V instead of the command.
    Disarmed,
    /// The far end tripped (is, or may have been, at 0 V by itself): nothing was sent.
    Tripped,
}

impl From<ErrorKind> for WriteResult {
    fn from(kind: ErrorKind) -> Self {
        match kind {
            ErrorKind::Timeout => WriteResult::Timeout,
            ErrorKind::Disconnected => WriteResult::Disconnected,
            ErrorKind::BusOff => WriteResult::BusOff,
            ErrorKind::Protocol => WriteResult::Protocol,
            ErrorKind::Tripped => WriteResult::Tripped,
            ErrorKind::Other => WriteResult::Other,
        }
    }
}

/// `/dac/write`: one write to the D/A backend.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DacWrite {
    /// Run time τ in seconds.
    pub t_s: f64,
    /// The backend written to.
    pub backend: BackendKind,
    /// The backend's sequence number of this write.
    pub sequence: u64,
    /// DAC codes per channel.
    pub codes: [i32; 3],
    /// High voltages the codes stand for, volts (after quantisation).
    pub volts: [f64; 3],
    /// Outcome of the write.
    pub result: WriteResult,
}

/// `/shell/state`: the uniform-curvature model's state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ShellState {
    /// Run time τ in seconds.
    pub t_s: f64,
    /// Cone parameter θ wrapped into [0, 2π), radians.
    pub theta_rad: f64,
    /// θ unwrapped (continuous over the run), radians.
    pub theta_unwrapped_rad: f64,
    /// Axis of maximal curvature φ, radians.
    pub phi_rad: f64,
    /// Curvature magnitude k, 1/m.
    pub k_per_m: f64,
    /// Mean curvature coordinate κm.
    pub kappa_m: f64,
    /// Inelastic curvature k̄ in Voigt form (k11, k22, 2k12), 1/m.
    pub kbar_voigt: [f64; 3],
    /// Energy U = ½‖κ − κ̄‖².
    pub energy: f64,
    /// Displacement of the peripheral point A, metres.
    pub w_a_m: f64,
    /// A snap-through happened this tick.
    pub snap: bool,
}

impl ShellState {
    /// The message for a simulated shell sample at run time `t_s`.
    pub fn from_sample(t_s: f64, s: &crate::model::ShellSample) -> Self {
        Self {
            t_s,
            theta_rad: s.theta_rad,
            theta_unwrapped_rad: s.theta_unwrapped_rad,
            phi_rad: s.phi_rad,
            k_per_m: s.k_per_m,
            kappa_m: s.kappa_m,
            kbar_voigt: s.kbar_voigt,
            energy: s.energy,
            w_a_m: s.w_a_m,
            snap: s.snap.is_some(),
        }
    }
}

/// `/shell/measured`: the state reported back by `hil-sim` (or a camera rig).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ShellMeasured {
    /// Run time τ in seconds.
    pub t_s: f64,
    /// Measured θ, radians.
    pub theta_rad: f64,
    /// Measured axis φ, radians.
    pub phi_rad: f64,
    /// Measured displacement of point A, metres.
    pub w_a_m: f64,
}

/// `/servo/state`: what the servo did this tick (runs with `[servo]`). Angles are the axis φ,
/// unwrapped; the measured values are `null` before the first sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ServoState {
    /// Run time τ in seconds.
    pub t_s: f64,
    /// The reference φ_r, radians.
    pub reference_phi_rad: f64,
    /// The last accepted measured axis (unwrapped), radians.
    pub measured_phi_rad: Option<f64>,
    /// Age of the last sample (since it was taken, with the configured latency), seconds.
    pub measurement_age_s: Option<f64>,
    /// Reference − measured axis, radians.
    pub error_rad: Option<f64>,
    /// The phase t commanded, radians.
    pub phase_rad: f64,
    /// The feedforward's phase for the rate-limited reference, radians.
    pub feedforward_phase_rad: f64,
    /// The feedback's part: phase − feedforward phase, radians.
    pub feedback_phase_rad: f64,
    /// The integrator: the estimated model mismatch δ̂, radians of axis.
    pub integrator_rad: f64,
    /// The amplitude V̄ of the law, volts.
    pub amplitude_v: f64,
    /// Feedback enabled.
    pub feedback: bool,
    /// A new sample arrived this tick.
    pub new_sample: bool,
    /// No sample for `feedback_timeout_ms`: the phase is held open loop.
    pub feedback_lost: bool,
    /// The rate limit (or the slew limit of the phase) held the command back.
    pub rate_limited: bool,
    /// The reference lies in an unreachable band: the axis is held at its edge.
    pub band_hold: bool,
    /// A snap-through was detected from the measurements this tick.
    pub snap: bool,
    /// This tick's sample was rejected as an outlier.
    pub outlier: bool,
    /// The phase is crossing a band of the model (pushed past a fold).
    pub crossing: bool,
}

impl ServoState {
    /// The message of one servo tick at run time `t_s`.
    pub fn from_tick(t_s: f64, amplitude_v: f64, s: &crate::control::ServoTick) -> Self {
        Self {
            t_s,
            reference_phi_rad: s.reference_phi_rad,
            measured_phi_rad: s.measured_phi_rad,
            measurement_age_s: s.measurement_age_s,
            error_rad: s.error_rad,
            phase_rad: s.phase_rad,
            feedforward_phase_rad: s.feedforward_phase_rad,
            feedback_phase_rad: s.feedback_phase_rad,
            integrator_rad: s.integrator_rad,
            amplitude_v,
            feedback: s.feedback,
            new_sample: s.new_sample,
            feedback_lost: s.feedback_lost,
            rate_limited: s.rate_limited,
            band_hold: s.band_hold,
            snap: s.snap,
            outlier: s.outlier,
            crossing: s.crossing,
        }
    }
}

/// `/loop/timing`: timing of one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct LoopTiming {
    /// Tick number n (deadline n = start + n·Δτ).
    pub tick: u64,
    /// Wake-up time minus deadline, nanoseconds (negative: early).
    pub lateness_ns: i64,
    /// Time spent in the tick's work, nanoseconds.
    pub work_ns: u64,
    /// Overruns counted so far in the run.
    pub overruns: u64,
}

/// Kind of an [`Event`].
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The run started.
    Start,
    /// A hardware backend was armed.
    Armed,
    /// The soft start reached full amplitude.
    RampInDone,
    /// The soft stop began.
    RampOutStart,
    /// A snap-through (fold of the tracked branch).
    Snap,
    /// A channel was clamped.
    Clamp,
    /// A channel was slew-rate limited.
    Slew,
    /// A fault (non-finite command, backend error, a trip of the far end).
    Fault,
    /// After a trip: the far end was started again and output resumes, ramping in from
    /// 0 V (`on_trip = "recover"`); the detail counts the recoveries so far.
    Recovered,
    /// The run stopped.
    Stop,
    /// The safe state was applied (`hil-sim`, backend).
    SafeState,
    /// Records were dropped because the log queue was full.
    DroppedRecords,
    /// Records were not written after a log failure (count in the detail).
    RecordsLost,
    /// What the real-time setup obtained (SCHED_FIFO, mlockall, ...).
    Realtime,
    /// Anything else worth a line in the timeline.
    Info,
    /// The servo has had no sample for `feedback_timeout_ms`: the phase is held.
    FeedbackLost,
    /// The servo has samples again.
    FeedbackRestored,
    /// The servo detected a snap-through from its measurements.
    ServoSnap,
    /// An unreachable band of the plant (learned), or the reference held at a band's edge.
    Band,
}

impl EventKind {
    /// The stable snake_case name, as serialized.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Start => "start",
            EventKind::Armed => "armed",
            EventKind::RampInDone => "ramp_in_done",
            EventKind::RampOutStart => "ramp_out_start",
            EventKind::Snap => "snap",
            EventKind::Clamp => "clamp",
            EventKind::Slew => "slew",
            EventKind::Fault => "fault",
            EventKind::Recovered => "recovered",
            EventKind::Stop => "stop",
            EventKind::SafeState => "safe_state",
            EventKind::DroppedRecords => "dropped_records",
            EventKind::RecordsLost => "records_lost",
            EventKind::Realtime => "realtime",
            EventKind::Info => "info",
            EventKind::FeedbackLost => "feedback_lost",
            EventKind::FeedbackRestored => "feedback_restored",
            EventKind::ServoSnap => "servo_snap",
            EventKind::Band => "band",
        }
    }
}

impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// hil-sim's `/far_end/applied`: the output the far end applied, one message per change
/// (a controller's codes, its own safe state, a reset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FarEndApplied {
    /// Time since hil-sim started, seconds.
    pub t_s: f64,
    /// The DAC codes now applied, per channel.
    pub codes: [i32; 3],
    /// The high voltages the amplifier now drives (after its window clamp), volts.
    pub volts: [f64; 3],
    /// Why they changed: `controller` (codes received), or the far end's own
    /// `heartbeat_timeout`, `watchdog`, `commanded`, `reset`, `bus_off`.
    pub source: String,
    /// The longest gap between two passes of hil-sim's own loop over the last 100 ms, ms:
    /// how long the far end itself may have stalled (a catch-up after its stall is no step
    /// of the controller's).
    pub far_end_gap_ms: f64,
}

/// `/events`: one entry of the run's timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Event {
    /// Run time τ in seconds.
    pub t_s: f64,
    /// What happened.
    pub kind: EventKind,
    /// Human-readable detail, `key=value` pairs for structured events (formatted by the
    /// writer thread from [`EventDetail`]).
    pub detail: String,
    /// The structured detail the text was formatted from, when there is one (absent for
    /// free text).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub data: Option<EventDetail>,
}

/// `/log`: one tracing event, a `foxglove.Log` (so Foxglove's Log panel shows it) with the
/// run time and the tracing target added.
///
/// `timestamp`, `level` (a number), `message`, `name`, `file` and `line` are the fields of
/// `foxglove.Log`; `t_s` and `target` are precess's. Files written before `/log` became
/// `foxglove.Log` (level names, no `timestamp`/`name`) still decode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LogLine {
    /// Run time τ in seconds (see [`McapTracingLayer`](crate::log::McapTracingLayer)).
    pub t_s: f64,
    /// The level: written as the `foxglove.LogLevel` number, compares equal to its name
    /// (`level == "WARN"`).
    pub level: LogLevel,
    /// The tracing target (usually the module path).
    pub target: String,
    /// The message, followed by any other fields as `key=value`.
    pub message: String,
    /// `foxglove.Log` timestamp: the message's MCAP log time as seconds and nanoseconds.
    #[serde(default)]
    pub timestamp: FoxgloveTime,
    /// `foxglove.Log` name: the process and the target (`precess/precess::cli::run`).
    #[serde(default)]
    pub name: String,
    /// `foxglove.Log` file: the source file of the event, when tracing knows it.
    #[serde(default)]
    pub file: String,
    /// `foxglove.Log` line: the source line of the event (0 when unknown).
    #[serde(default)]
    pub line: u32,
}

macro_rules! topic_message {
    ($ty:ty, $topic:expr, $schema:expr) => {
        impl TopicMessage for $ty {
            const TOPIC: &'static str = $topic;
            const SCHEMA_NAME: &'static str = $schema;
        }
    };
}

topic_message!(
    ActuationCommand,
    topics::ACTUATION_COMMAND,
    "precess.ActuationCommand"
);
topic_message!(DacWrite, topics::DAC_WRITE, "precess.DacWrite");
topic_message!(ShellState, topics::SHELL_STATE, "precess.ShellState");
topic_message!(
    ShellMeasured,
    topics::SHELL_MEASURED,
    "precess.ShellMeasured"
);
topic_message!(LoopTiming, topics::LOOP_TIMING, "precess.LoopTiming");
topic_message!(ServoState, topics::SERVO_STATE, "precess.ServoState");
topic_message!(Event, topics::EVENTS, "precess.Event");
topic_message!(
    FarEndApplied,
    topics::FAR_END_APPLIED,
    "precess.FarEndApplied"
);
topic_message!(LogLine, topics::LOG, "foxglove.Log");
