//! A CANopen module behind an SLCAN adapter on a byte port: command lines in, the adapter's
//! replies and the module's frames (as SLCAN frame lines) out.

use precess::backend::BackendKind;
use precess::wire::calibration::Calibration;
use precess::wire::canopen::{CanFrame, FeedbackCodes, NmtState, NodeId, encode_tpdo1_feedback};
use precess::wire::peer::{CanOpenNode, SlcanAdapter};
use precess::wire::slcan::SlcanReply;

use super::can::reset_event;
use super::{FarEnd, Lose, Outbox, module_frame};

/// The SLCAN adapter and the CiA 401 module on its bus.
pub struct SlcanEnd {
    adapter: SlcanAdapter,
    node: CanOpenNode,
    /// Bus-off: the module neither hears nor sends (the adapter still answers).
    off_bus: bool,
}

impl SlcanEnd {
    /// A closed adapter in front of a pre-operational module.
    pub fn new(node: NodeId, cal: Calibration) -> Self {
        Self {
            adapter: SlcanAdapter::new(),
            node: CanOpenNode::new(node, cal),
            off_bus: false,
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

    fn on_bytes(&mut self, bytes: &[u8], now_ns: u64, lose: Lose<'_>, out: &mut Outbox) {
        self.adapter.push(bytes);
        while let Some(step) = self.adapter.next_step() {
            if step.malformed {
                out.bad += 1;
            }
            out.bytes.extend_from_slice(step.reply.encode().as_bytes());
            // The adapter acknowledged the frame; it may still be lost on the bus.
            if let Some(f) = step.frame
                && !self.off_bus
                && !lose()
                && let Some(reply) = module_frame(&mut self.node, &f, now_ns, out)
            {
                frame_line(reply, out);
            }
        }
    }

    fn poll(&mut self, now_ns: u64, talk: bool, out: &mut Outbox) {
        let p = self.node.poll(now_ns);
        if let Some(ev) = p.event {
            out.events.push((ev, self.node.codes()));
        }
        if talk && !self.off_bus && self.adapter.is_open() {
            for f in p.frames() {
                frame_line(f, out);
            }
        }
    }

    fn feedback(&mut self, codes: FeedbackCodes, out: &mut Outbox) {
        if !self.off_bus {
            frame_line(encode_tpdo1_feedback(self.node.node(), codes), out);
        }
    }

    fn codes(&self) -> [i32; 3] {
        self.node.codes()
    }

    fn running(&self) -> bool {
        self.adapter.is_open() && self.node.state() == NmtState::Operational
    }

    fn reset(&mut self, out: &mut Outbox) {
        let boot = self.node.reset();
        out.events.push((reset_event(), self.node.codes()));
        if !self.off_bus && self.adapter.is_open() {
            frame_line(boot, out);
        }
    }

    fn set_heartbeat(&mut self, on: bool) {
        self.node.set_producing(on);
    }

    fn emcy(&mut self, code: u16, out: &mut Outbox) {
        if !self.off_bus && self.adapter.is_open() {
            frame_line(self.node.emcy_frame(code), out);
        }
    }

    fn set_bus_off(&mut self, on: bool, out: &mut Outbox) {
        if on && !self.off_bus {
            let ev = self.node.bus_off();
            out.events.push((ev, self.node.codes()));
        } else if !on && self.off_bus && self.adapter.is_open() {
            frame_line(self.node.bus_off_recovered(), out);
        }
        self.off_bus = on;
    }
}
