//! The far end of the wire, as `hil-sim` (and the SocketCAN test) plays it: a CiA 401
//! analog-output module ([`CanOpenNode`]), the SLCAN adapter in front of it
//! ([`SlcanAdapter`]) and the serial D/A bridge ([`SerialBridge`]).
//!
//! Pure state machines: frames in, replies and [`PeerEvent`]s out, time passed in as
//! nanoseconds of any monotonic clock. The same codecs as the controller's backends.

mod canopen_node;
pub mod canopen_od;
mod serial_bridge;
mod slcan_adapter;

pub use canopen_node::{
    ABORT_BAD_COMMAND, ABORT_BAD_VALUE, ABORT_DEVICE_STATE, ABORT_NO_OBJECT, ABORT_NOT_MAPPABLE,
    CanOpenNode, EMCY_REGISTER_COMMUNICATION, NodePoll, NodeStep,
};
pub use serial_bridge::{BridgeStep, SerialBridge};
pub use slcan_adapter::{AdapterStep, SlcanAdapter};

use crate::wire::calibration::{Calibration, Channel};
use crate::wire::canopen::NmtCommand;

/// Why the peer entered its safe state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafeReason {
    /// The controller's heartbeat (CANopen consumer heartbeat) stopped.
    HeartbeatTimeout,
    /// No valid frame from the controller for the bridge's timeout (serial).
    Watchdog,
    /// The controller asked for it (serial ZERO).
    Commanded,
    /// The far end was reset (power-on): outputs at their power-on 0 V codes.
    Reset,
    /// The module went bus-off (a communication error).
    BusOff,
}

impl SafeReason {
    /// Stable lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            SafeReason::HeartbeatTimeout => "heartbeat_timeout",
            SafeReason::Watchdog => "watchdog",
            SafeReason::Commanded => "commanded",
            SafeReason::Reset => "reset",
            SafeReason::BusOff => "bus_off",
        }
    }
}

/// What the peer did with a frame (or on a timer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PeerEvent {
    /// New output codes applied.
    Codes {
        /// The frame's sequence number (serial protocol only).
        seq: Option<u16>,
        /// The codes now output (clamped into the DAC's range).
        codes: [i32; 3],
        /// At least one code was outside the DAC's range.
        clamped: bool,
    },
    /// The safe state was applied: outputs at the error value (the 0 V codes).
    SafeState {
        /// Why.
        reason: SafeReason,
        /// Time since the last heartbeat / valid frame, ms.
        since_last_ms: f64,
    },
    /// The watch resumed (heartbeat back, or HEARTBEAT active after a ZERO or a trip).
    Recovered,
    /// An NMT command addressed to this node.
    Nmt(NmtCommand),
    /// An SDO download: object, value, accepted.
    Sdo {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// Value (little-endian bytes as u32).
        value: u32,
        /// Whether the object exists (else aborted).
        accepted: bool,
    },
    /// A well-formed frame the peer does not act on (e.g. a PDO while not operational).
    Ignored,
}

fn clamp_codes(cal: &Calibration, codes: [i32; 3]) -> ([i32; 3], bool) {
    let mut clamped = false;
    let out = Channel::ALL.map(|ch| {
        let (lo, hi) = cal.channel(ch).code_range();
        let c = codes[ch.index()];
        if c < lo || c > hi {
            clamped = true;
        }
        c.clamp(lo, hi)
    });
    (out, clamped)
}

/// The calibration the peer tests use (example figures: gain 200 V/V, ±10 V 16-bit DAC).
#[cfg(test)]
fn test_calibration() -> Calibration {
    Calibration::new([crate::wire::calibration::example_channel(); 3]).unwrap()
}
