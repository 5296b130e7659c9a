//! What travels through the log queue: [`Record`], one variant per topic, each stamped with
//! its MCAP log time.
//!
//! Every payload the tick thread sends is plain old data: building a record allocates
//! nothing. Events from the tick path carry a structured [`EventDetail`] that the writer
//! thread formats into [`Event::detail`](super::Event::detail); only non-real-time threads use
//! [`EventDetail::Text`].

use std::fmt;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::messages::{
    ActuationCommand, DacWrite, Event, EventKind, FarEndApplied, LogLine, LoopTiming, ServoState,
    ShellMeasured, ShellState,
};
use super::scene::SceneUpdate;
use crate::backend::{BackendError, ErrorKind, TripCause};

/// Why a fault was raised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FaultReason {
    /// The waveform produced NaN or ±∞; the channel was set to 0 V.
    NonfiniteCommand,
    /// The backend timed out.
    BackendTimeout,
    /// The backend's link is gone.
    BackendDisconnected,
    /// The CAN controller went bus-off.
    BackendBusOff,
    /// The backend's peer violated the protocol.
    BackendProtocol,
    /// Any other backend failure.
    BackendOther,
    /// The log's disk filled: the run stops, records from then on are lost.
    LogDiskFull,
    /// Writing the log failed: the run stops, records from then on are lost.
    LogWriteError,
    /// The control loop stopped running (stuck in a tick) and a stop signal found it so:
    /// emergency 0 V, log finished, exit 1.
    TickHung,
    /// The servo had no measured sample for `feedback_abort_ms`.
    FeedbackLost,
    /// The far end tripped (cause unknown).
    BackendTripped,
    /// Trip: the controller stalled for about the far end's watchdog.
    TripStall,
    /// Trip: the far end's watchdog tripped.
    TripFarEndWatchdog,
    /// Trip: the far end reports its safe state.
    TripFarEndSafe,
    /// Trip: the far end was reset.
    TripFarEndReset,
    /// Trip: the module is not operational.
    TripModuleState,
    /// Trip: the module's heartbeat stopped.
    TripModuleHeartbeatLost,
    /// Trip: the module sent an EMCY.
    TripEmcy,
    /// Trip: the module's readback differs from what was sent.
    TripReadbackMismatch,
    /// Trip: the module's readback stopped.
    TripReadbackLost,
    /// `on_trip = "recover"`, but `max_recoveries` were used up: the run stops.
    RecoveriesExhausted,
}

impl FaultReason {
    /// The stable snake_case name, as serialized.
    pub fn as_str(self) -> &'static str {
        match self {
            FaultReason::NonfiniteCommand => "nonfinite_command",
            FaultReason::BackendTimeout => "backend_timeout",
            FaultReason::BackendDisconnected => "backend_disconnected",
            FaultReason::BackendBusOff => "backend_bus_off",
            FaultReason::BackendProtocol => "backend_protocol",
            FaultReason::BackendOther => "backend_other",
            FaultReason::LogDiskFull => "log_disk_full",
            FaultReason::LogWriteError => "log_write_error",
            FaultReason::TickHung => "tick_hung",
            FaultReason::FeedbackLost => "feedback_lost",
            FaultReason::BackendTripped => "backend_tripped",
            FaultReason::TripStall => "trip_stall",
            FaultReason::TripFarEndWatchdog => "trip_far_end_watchdog",
            FaultReason::TripFarEndSafe => "trip_far_end_safe",
            FaultReason::TripFarEndReset => "trip_far_end_reset",
            FaultReason::TripModuleState => "trip_module_state",
            FaultReason::TripModuleHeartbeatLost => "trip_module_heartbeat_lost",
            FaultReason::TripEmcy => "trip_emcy",
            FaultReason::TripReadbackMismatch => "trip_readback_mismatch",
            FaultReason::TripReadbackLost => "trip_readback_lost",
            FaultReason::RecoveriesExhausted => "recoveries_exhausted",
        }
    }

    /// The reason for a backend error: its trip cause when it is a trip, else its kind.
    pub fn from_error(e: &BackendError) -> Self {
        e.trip_cause()
            .map_or(FaultReason::from(e.kind), FaultReason::from)
    }
}

impl From<TripCause> for FaultReason {
    fn from(cause: TripCause) -> Self {
        match cause {
            TripCause::Stall => FaultReason::TripStall,
            TripCause::FarEndWatchdog => FaultReason::TripFarEndWatchdog,
            TripCause::FarEndSafe => FaultReason::TripFarEndSafe,
            TripCause::FarEndReset => FaultReason::TripFarEndReset,
            TripCause::ModuleState => FaultReason::TripModuleState,
            TripCause::ModuleHeartbeatLost => FaultReason::TripModuleHeartbeatLost,
            TripCause::Emcy => FaultReason::TripEmcy,
            TripCause::ReadbackMismatch => FaultReason::TripReadbackMismatch,
            TripCause::ReadbackLost => FaultReason::TripReadbackLost,
        }
    }
}

impl From<ErrorKind> for FaultReason {
    fn from(kind: ErrorKind) -> Self {
        match kind {
            ErrorKind::Timeout => FaultReason::BackendTimeout,
            ErrorKind::Disconnected => FaultReason::BackendDisconnected,
            ErrorKind::BusOff => FaultReason::BackendBusOff,
            ErrorKind::Protocol => FaultReason::BackendProtocol,
            ErrorKind::Tripped => FaultReason::BackendTripped,
            ErrorKind::Other => FaultReason::BackendOther,
        }
    }
}

impl fmt::Display for FaultReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Structured detail of an event. All variants but [`Text`](Self::Text) are allocation-free.
///
/// [`Display`](fmt::Display) gives the text written to `Event.detail`: space-separated
/// `key=value` pairs (floats in Rust's shortest round-trip form), empty for `None`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EventDetail {
    /// No detail.
    None,
    /// A snap-through at this waveform phase, with the jump of θ.
    Snap {
        /// Waveform phase t, radians.
        phase_rad: f64,
        /// Jump of θ from the vanished minimum to the new one, radians.
        dtheta_rad: f64,
    },
    /// A channel was clamped into the voltage window.
    Clamp {
        /// Channel 0, 1 or 2.
        channel: u8,
        /// The command before clamping, volts.
        raw_v: f64,
    },
    /// A channel was slew-rate limited.
    Slew {
        /// Channel 0, 1 or 2.
        channel: u8,
    },
    /// A fault, optionally on one channel.
    Fault {
        /// The channel concerned, if the fault is channel-specific.
        channel: Option<u8>,
        /// Why.
        reason: FaultReason,
    },
    /// A count (e.g. dropped records so far, or overruns).
    Count {
        /// The count.
        n: u64,
    },
    /// Free text; allocates, so for non-real-time threads only.
    Text(String),
    /// A span of the axis: a servo snap (from, to) or an unreachable band (lo, hi).
    Axis {
        /// From (or lower edge), rad.
        from_rad: f64,
        /// To (or upper edge), rad.
        to_rad: f64,
    },
    /// A duration, e.g. the servo's silence on lost feedback.
    Millis {
        /// Milliseconds.
        ms: f64,
    },
}

impl fmt::Display for EventDetail {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EventDetail::None => Ok(()),
            EventDetail::Snap {
                phase_rad,
                dtheta_rad,
            } => write!(f, "phase_rad={phase_rad} dtheta_rad={dtheta_rad}"),
            EventDetail::Clamp { channel, raw_v } => write!(f, "channel={channel} raw_v={raw_v}"),
            EventDetail::Slew { channel } => write!(f, "channel={channel}"),
            EventDetail::Fault {
                channel: Some(channel),
                reason,
            } => write!(f, "channel={channel} reason={reason}"),
            EventDetail::Fault {
                channel: None,
                reason,
            } => write!(f, "reason={reason}"),
            EventDetail::Count { n } => write!(f, "n={n}"),
            EventDetail::Text(text) => f.write_str(text),
            EventDetail::Axis { from_rad, to_rad } => {
                write!(f, "from_rad={from_rad} to_rad={to_rad}")
            }
            EventDetail::Millis { ms } => write!(f, "ms={ms}"),
        }
    }
}

/// An event as sent through the queue; the writer turns it into an [`Event`].
#[derive(Debug, Clone, PartialEq)]
pub struct EventRecord {
    /// Run time τ in seconds.
    pub t_s: f64,
    /// What happened.
    pub kind: EventKind,
    /// Structured detail, formatted by the writer thread.
    pub detail: EventDetail,
}

impl EventRecord {
    /// An event with the given detail.
    pub fn new(t_s: f64, kind: EventKind, detail: EventDetail) -> Self {
        Self { t_s, kind, detail }
    }

    /// Formats the detail (allocates: writer side only) into the message written to `/events`.
    /// Free text goes into `detail` only; structured details also go into `data`.
    pub fn to_event(&self) -> Event {
        let detail = self.detail.to_string();
        let data = match self.detail {
            EventDetail::Text(_) => None,
            ref d => Some(d.clone()),
        };
        Event {
            t_s: self.t_s,
            kind: self.kind,
            detail,
            data,
        }
    }
}

/// One entry of the log queue: a message for one topic and its MCAP log time.
///
/// `log_time_ns` is supplied by the caller: Unix-epoch nanoseconds in real-time runs,
/// nanoseconds since the run's start in virtual-time runs. The writer uses it as both log
/// time and publish time.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// `/actuation/command`.
    ActuationCommand {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: ActuationCommand,
    },
    /// `/dac/write`.
    DacWrite {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: DacWrite,
    },
    /// `/shell/state`.
    ShellState {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: ShellState,
    },
    /// `/shell/measured`.
    ShellMeasured {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: ShellMeasured,
    },
    /// `/loop/timing`.
    LoopTiming {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: LoopTiming,
    },
    /// `/servo/state` (ignored unless the writer was created with `servo: true`).
    ServoState {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: ServoState,
    },
    /// `/events`.
    Event {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The event; its detail is formatted by the writer.
        msg: EventRecord,
    },
    /// `/log` (allocates: not for the tick path).
    Log {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: LogLine,
    },
    /// `/shell/scene` from the cylinder's parameters: plain data on the queue, the writer
    /// thread builds the triangle mesh (so the tick path never allocates for the scene).
    /// Ignored unless the writer was created with `scene: true`.
    ShellShape {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// Curvature magnitude k, 1/m.
        k_per_m: f64,
        /// Axis φ, rad.
        phi_rad: f64,
        /// Disk radius L, m.
        radius_m: f64,
    },
    /// `/far_end/applied` (hil-sim; ignored unless the writer was created with
    /// `far_end: true`).
    FarEndApplied {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: FarEndApplied,
    },
    /// `/shell/scene` (boxed; ignored unless the writer was created with `scene: true`).
    Scene {
        /// MCAP log time, ns.
        log_time_ns: u64,
        /// The message.
        msg: Box<SceneUpdate>,
    },
}

impl Record {
    /// The caller-supplied MCAP log time.
    pub fn log_time_ns(&self) -> u64 {
        match self {
            Record::ActuationCommand { log_time_ns, .. }
            | Record::DacWrite { log_time_ns, .. }
            | Record::ShellState { log_time_ns, .. }
            | Record::ShellMeasured { log_time_ns, .. }
            | Record::LoopTiming { log_time_ns, .. }
            | Record::ServoState { log_time_ns, .. }
            | Record::Event { log_time_ns, .. }
            | Record::Log { log_time_ns, .. }
            | Record::Scene { log_time_ns, .. }
            | Record::FarEndApplied { log_time_ns, .. }
            | Record::ShellShape { log_time_ns, .. } => *log_time_ns,
        }
    }

    /// The topic this record is written to.
    pub fn topic(&self) -> &'static str {
        use super::messages::topics;
        match self {
            Record::ActuationCommand { .. } => topics::ACTUATION_COMMAND,
            Record::DacWrite { .. } => topics::DAC_WRITE,
            Record::ShellState { .. } => topics::SHELL_STATE,
            Record::ShellMeasured { .. } => topics::SHELL_MEASURED,
            Record::LoopTiming { .. } => topics::LOOP_TIMING,
            Record::ServoState { .. } => topics::SERVO_STATE,
            Record::Event { .. } => topics::EVENTS,
            Record::Log { .. } => topics::LOG,
            Record::Scene { .. } | Record::ShellShape { .. } => topics::SHELL_SCENE,
            Record::FarEndApplied { .. } => topics::FAR_END_APPLIED,
        }
    }

    /// The run time `t_s` of the payload, where it has one.
    pub fn t_s(&self) -> Option<f64> {
        match self {
            Record::ActuationCommand { msg, .. } => Some(msg.t_s),
            Record::DacWrite { msg, .. } => Some(msg.t_s),
            Record::ShellState { msg, .. } => Some(msg.t_s),
            Record::ShellMeasured { msg, .. } => Some(msg.t_s),
            Record::ServoState { msg, .. } => Some(msg.t_s),
            Record::Event { msg, .. } => Some(msg.t_s),
            Record::Log { msg, .. } => Some(msg.t_s),
            Record::FarEndApplied { msg, .. } => Some(msg.t_s),
            Record::LoopTiming { .. } | Record::Scene { .. } | Record::ShellShape { .. } => None,
        }
    }

    /// `/actuation/command` record.
    pub fn command(log_time_ns: u64, msg: ActuationCommand) -> Self {
        Record::ActuationCommand { log_time_ns, msg }
    }

    /// `/dac/write` record.
    pub fn dac_write(log_time_ns: u64, msg: DacWrite) -> Self {
        Record::DacWrite { log_time_ns, msg }
    }

    /// `/shell/state` record.
    pub fn shell_state(log_time_ns: u64, msg: ShellState) -> Self {
        Record::ShellState { log_time_ns, msg }
    }

    /// `/shell/measured` record.
    pub fn shell_measured(log_time_ns: u64, msg: ShellMeasured) -> Self {
        Record::ShellMeasured { log_time_ns, msg }
    }

    /// `/servo/state` record.
    pub fn servo_state(log_time_ns: u64, msg: ServoState) -> Self {
        Record::ServoState { log_time_ns, msg }
    }

    /// `/loop/timing` record.
    pub fn loop_timing(log_time_ns: u64, msg: LoopTiming) -> Self {
        Record::LoopTiming { log_time_ns, msg }
    }

    /// `/events` record (allocation-free unless `detail` is [`EventDetail::Text`]).
    pub fn event(log_time_ns: u64, t_s: f64, kind: EventKind, detail: EventDetail) -> Self {
        Record::Event {
            log_time_ns,
            msg: EventRecord::new(t_s, kind, detail),
        }
    }

    /// `/log` record.
    pub fn log_line(log_time_ns: u64, msg: LogLine) -> Self {
        Record::Log { log_time_ns, msg }
    }

    /// `/shell/scene` record (boxes the scene).
    pub fn scene(log_time_ns: u64, msg: SceneUpdate) -> Self {
        Record::Scene {
            log_time_ns,
            msg: Box::new(msg),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detail_formatting() {
        let snap = EventDetail::Snap {
            phase_rad: 1.5,
            dtheta_rad: -3.0,
        };
        assert_eq!(snap.to_string(), "phase_rad=1.5 dtheta_rad=-3");
        let clamp = EventDetail::Clamp {
            channel: 2,
            raw_v: 1600.25,
        };
        assert_eq!(clamp.to_string(), "channel=2 raw_v=1600.25");
        assert_eq!(EventDetail::Slew { channel: 1 }.to_string(), "channel=1");
        let fault = EventDetail::Fault {
            channel: Some(0),
            reason: FaultReason::NonfiniteCommand,
        };
        assert_eq!(fault.to_string(), "channel=0 reason=nonfinite_command");
        let fault = EventDetail::Fault {
            channel: None,
            reason: FaultReason::from(ErrorKind::BusOff),
        };
        assert_eq!(fault.to_string(), "reason=backend_bus_off");
        assert_eq!(EventDetail::Count { n: 42 }.to_string(), "n=42");
        assert_eq!(EventDetail::None.to_string(), "");
        assert_eq!(EventDetail::Text("hello".into()).to_string(), "hello");
        // Floats keep full precision (shortest round trip).
        let p = std::f64::consts::FRAC_PI_2;
        let s = EventDetail::Snap {
            phase_rad: p,
            dtheta_rad: 0.1,
        }
        .to_string();
        let back: f64 = s
            .split(' ')
            .next()
            .and_then(|kv| kv.strip_prefix("phase_rad="))
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn event_json_has_kind_detail_and_data() {
        let rec = EventRecord::new(
            2.5,
            EventKind::Fault,
            EventDetail::Fault {
                channel: None,
                reason: FaultReason::BackendTimeout,
            },
        );
        let v = serde_json::to_value(rec.to_event()).unwrap();
        assert_eq!(v["kind"], "fault");
        assert_eq!(v["detail"], "reason=backend_timeout");
        assert_eq!(v["data"]["fault"]["reason"], "backend_timeout");
        let text = EventRecord::new(0.0, EventKind::RampInDone, EventDetail::Text("x".into()));
        let v = serde_json::to_value(text.to_event()).unwrap();
        assert_eq!(v["kind"], "ramp_in_done");
        assert!(v.get("data").is_none());
    }

    #[test]
    fn record_stays_small() {
        // The queue holds `capacity` of these: keep the biggest payload modest.
        assert!(
            std::mem::size_of::<Record>() <= 128,
            "Record is {} bytes",
            std::mem::size_of::<Record>()
        );
    }
}
