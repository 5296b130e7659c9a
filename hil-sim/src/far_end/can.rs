//! The CANopen module directly on a SocketCAN interface.

use precess::config::BackendKind;
use precess::wire::calibration::Calibration;
use precess::wire::canopen::{CanFrame, FeedbackCodes, NmtState, NodeId, encode_tpdo1_feedback};
use precess::wire::peer::{CanOpenNode, PeerEvent};

use super::{FarEnd, Outbox, module_frame};

/// The CiA 401 module on the bus.
pub struct SocketCanEnd {
    node: CanOpenNode,
}

impl SocketCanEnd {
    /// A pre-operational module.
    pub fn new(node: NodeId, cal: Calibration) -> Self {
        Self {
            node: CanOpenNode::new(node, cal),
        }
    }
}

impl FarEnd for SocketCanEnd {
    fn kind(&self) -> BackendKind {
        BackendKind::Can
    }

    fn on_frame(&mut self, frame: &CanFrame, now_ns: u64, out: &mut Outbox) {
        if let Some(reply) = module_frame(&mut self.node, frame, now_ns, out) {
            out.frames.push(reply);
        }
    }

    fn poll(&mut self, now_ns: u64) -> Option<PeerEvent> {
        self.node.poll(now_ns)
    }

    fn feedback(&mut self, codes: FeedbackCodes, out: &mut Outbox) {
        out.frames
            .push(encode_tpdo1_feedback(self.node.node(), codes));
    }

    fn codes(&self) -> [i32; 3] {
        self.node.codes()
    }

    fn running(&self) -> bool {
        self.node.state() == NmtState::Operational
    }
}
