//! The CANopen module directly on a SocketCAN interface.

use precess::backend::BackendKind;
use precess::wire::calibration::Calibration;
use precess::wire::canopen::{CanFrame, FeedbackCodes, NmtState, NodeId, encode_tpdo1_feedback};
use precess::wire::peer::{CanOpenNode, PeerEvent, SafeReason};

use super::{FarEnd, Lose, Outbox, module_frame};

/// The CiA 401 module on the bus.
pub struct SocketCanEnd {
    node: CanOpenNode,
    /// Bus-off: the module neither hears nor sends.
    off_bus: bool,
}

impl SocketCanEnd {
    /// A pre-operational module.
    pub fn new(node: NodeId, cal: Calibration) -> Self {
        Self {
            node: CanOpenNode::new(node, cal),
            off_bus: false,
        }
    }
}

impl FarEnd for SocketCanEnd {
    fn kind(&self) -> BackendKind {
        BackendKind::Can
    }

    fn on_frame(&mut self, frame: &CanFrame, now_ns: u64, lose: Lose<'_>, out: &mut Outbox) {
        if self.off_bus || lose() {
            return;
        }
        if let Some(reply) = module_frame(&mut self.node, frame, now_ns, out) {
            out.frames.push(reply);
        }
    }

    fn poll(&mut self, now_ns: u64, talk: bool, out: &mut Outbox) {
        let p = self.node.poll(now_ns);
        if let Some(ev) = p.event {
            out.events.push((ev, self.node.codes()));
        }
        if talk && !self.off_bus {
            out.frames.extend(p.frames());
        }
    }

    fn feedback(&mut self, codes: FeedbackCodes, out: &mut Outbox) {
        if !self.off_bus {
            out.frames
                .push(encode_tpdo1_feedback(self.node.node(), codes));
        }
    }

    fn codes(&self) -> [i32; 3] {
        self.node.codes()
    }

    fn running(&self) -> bool {
        self.node.state() == NmtState::Operational
    }

    fn reset(&mut self, out: &mut Outbox) {
        let boot = self.node.reset();
        out.events.push((reset_event(), self.node.codes()));
        if !self.off_bus {
            out.frames.push(boot);
        }
    }

    fn set_heartbeat(&mut self, on: bool) {
        self.node.set_producing(on);
    }

    fn emcy(&mut self, code: u16, out: &mut Outbox) {
        if !self.off_bus {
            out.frames.push(self.node.emcy_frame(code));
        }
    }

    fn set_bus_off(&mut self, on: bool, out: &mut Outbox) {
        if on && !self.off_bus {
            let ev = self.node.bus_off();
            out.events.push((ev, self.node.codes()));
        } else if !on && self.off_bus {
            out.frames.push(self.node.bus_off_recovered());
        }
        self.off_bus = on;
    }
}

/// The event of a power-on reset (outputs at their 0 V codes).
pub fn reset_event() -> PeerEvent {
    PeerEvent::SafeState {
        reason: SafeReason::Reset,
        since_last_ms: 0.0,
    }
}
