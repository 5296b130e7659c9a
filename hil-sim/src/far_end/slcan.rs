//! A CANopen module behind an SLCAN adapter on a byte port: command lines in, the adapter's
//! replies and the module's frames (as SLCAN frame lines) out.

use precess::config::BackendKind;
use precess::wire::calibration::Calibration;
use precess::wire::canopen::{CanFrame, FeedbackCodes, NmtState, NodeId, encode_tpdo1_feedback};
use precess::wire::peer::{CanOpenNode, PeerEvent, SlcanAdapter};
use precess::wire::slcan::SlcanReply;

use super::{FarEnd, Outbox, module_frame};

/// The SLCAN adapter and the CiA 401 module on its bus.
pub struct SlcanEnd {
    adapter: SlcanAdapter,
    node: CanOpenNode,
}

impl SlcanEnd {
    /// A closed adapter in front of a pre-operational module.
    pub fn new(node: NodeId, cal: Calibration) -> Self {
        Self {
            adapter: SlcanAdapter::new(),
            node: CanOpenNode::new(node, cal),
        }
    }
}

/// A frame from the bus, as the adapter passes it to the host.
fn frame_line(frame: CanFrame, out: &mut Outbox) {
    let line = SlcanReply::Frame {
        frame,
        timestamp_ms: None,
    }
    .encode();
    out.bytes.extend_from_slice(line.as_bytes());
}

impl FarEnd for SlcanEnd {
    fn kind(&self) -> BackendKind {
        BackendKind::Slcan
    }

    fn on_bytes(&mut self, bytes: &[u8], now_ns: u64, out: &mut Outbox) {
        self.adapter.push(bytes);
        while let Some(step) = self.adapter.next_step() {
            if step.malformed {
                out.bad += 1;
            }
            out.bytes.extend_from_slice(step.reply.encode().as_bytes());
            if let Some(f) = step.frame
                && let Some(reply) = module_frame(&mut self.node, &f, now_ns, out)
            {
                frame_line(reply, out);
            }
        }
    }

    fn poll(&mut self, now_ns: u64) -> Option<PeerEvent> {
        self.node.poll(now_ns)
    }

    fn feedback(&mut self, codes: FeedbackCodes, out: &mut Outbox) {
        frame_line(encode_tpdo1_feedback(self.node.node(), codes), out);
    }

    fn codes(&self) -> [i32; 3] {
        self.node.codes()
    }

    fn running(&self) -> bool {
        self.adapter.is_open() && self.node.state() == NmtState::Operational
    }
}
