//! The far end of the wire, one type per protocol behind one trait: the serial D/A bridge
//! ([`serial::SerialBridgeEnd`]), an SLCAN adapter in front of a CANopen module
//! ([`slcan::SlcanEnd`]) and the CANopen module on SocketCAN ([`can::SocketCanEnd`]). The
//! protocol state machines are `precess::wire::peer`'s; these types only feed them and
//! collect what they answer.

pub mod can;
pub mod serial;
pub mod slcan;

use precess::backend::BackendKind;
use precess::wire::canopen::{CanFrame, FeedbackCodes};
use precess::wire::peer::{CanOpenNode, PeerEvent};

/// What a far end hands back: what goes on the wire, what happened, and the input counts.
#[derive(Debug, Default)]
pub struct Outbox {
    /// Bytes to write (far ends on a byte port).
    pub bytes: Vec<u8>,
    /// Frames to send (far ends on a CAN port).
    pub frames: Vec<CanFrame>,
    /// What happened, in order, each with the codes output right after it.
    pub events: Vec<(PeerEvent, [i32; 3])>,
    /// Valid frames received.
    pub valid: u64,
    /// Malformed input (bad frames, bad command lines, incomplete frames dropped).
    pub bad: u64,
}

impl Outbox {
    /// Empties the box for the next input (keeps the allocations).
    pub fn clear(&mut self) {
        self.bytes.clear();
        self.frames.clear();
        self.events.clear();
        self.valid = 0;
        self.bad = 0;
    }
}

/// Whether a frame from the controller is lost on its way (fault injection).
pub type Lose<'a> = &'a mut dyn FnMut() -> bool;

/// One protocol's far end: fed what the port received, with the time in nanoseconds since
/// hil-sim started; it answers into an [`Outbox`].
pub trait FarEnd {
    /// The controller backend that talks to this far end (the `backend` of `/dac/write`).
    fn kind(&self) -> BackendKind;
    /// Bytes received on a byte port (a far end on a CAN port gets none); `lose` says for
    /// each frame whether it is lost.
    fn on_bytes(&mut self, _bytes: &[u8], _now_ns: u64, _lose: Lose<'_>, _out: &mut Outbox) {}
    /// A frame received on a CAN port (a far end on a byte port gets none).
    fn on_frame(&mut self, _frame: &CanFrame, _now_ns: u64, _lose: Lose<'_>, _out: &mut Outbox) {}
    /// The line has been quiet for a while: drop what cannot complete.
    fn on_idle(&mut self, _now_ns: u64, _out: &mut Outbox) {}
    /// Runs the timers: the watchdog (the heartbeat consumer, the bridge's frame timeout)
    /// and, when `talk` (a controller is there to hear it), the far end's own heartbeat and
    /// emergencies.
    fn poll(&mut self, now_ns: u64, talk: bool, out: &mut Outbox);
    /// Sends the measured state (TPDO1 or a FEEDBACK frame).
    fn feedback(&mut self, codes: FeedbackCodes, out: &mut Outbox);
    /// The DAC codes output now.
    fn codes(&self) -> [i32; 3];
    /// Whether the controller has brought this far end into its running state (CANopen:
    /// operational; SLCAN: the channel open too; the serial bridge: initialised).
    fn running(&self) -> bool;
    /// Fault: a power-on reset (its boot-up message, if any, into `out`).
    fn reset(&mut self, out: &mut Outbox);
    /// Fault: stops or resumes the far end's own heartbeat.
    fn set_heartbeat(&mut self, on: bool);
    /// Fault: an emergency message (CANopen only).
    fn emcy(&mut self, _code: u16, _out: &mut Outbox) {}
    /// Fault: the module goes bus-off (`true`: error state, deaf and mute) or comes back.
    fn set_bus_off(&mut self, _on: bool, _out: &mut Outbox) {}
}

/// A frame for a CANopen module: its answer (to be sent by the caller in its own framing),
/// the counts and the event.
fn module_frame(
    node: &mut CanOpenNode,
    frame: &CanFrame,
    now_ns: u64,
    out: &mut Outbox,
) -> Option<CanFrame> {
    match node.on_frame(frame, now_ns) {
        Ok(step) => {
            out.valid += 1;
            if let Some(ev) = step.event {
                out.events.push((ev, node.codes()));
            }
            step.reply
        }
        Err(_) => {
            out.bad += 1;
            None
        }
    }
}
