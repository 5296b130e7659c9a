//! The serial D/A bridge on a byte port: the frame decoder in front of the bridge's state
//! machine.

use precess::backend::BackendKind;
use precess::wire::calibration::Calibration;
use precess::wire::canopen::FeedbackCodes;
use precess::wire::peer::SerialBridge;
use precess::wire::serial_frame::{SerialFrameDecoder, SerialMessage};

use super::can::reset_event;
use super::{FarEnd, Lose, Outbox};

/// The serial bridge of `docs/serial-protocol.md`.
pub struct SerialBridgeEnd {
    dec: SerialFrameDecoder,
    bridge: SerialBridge,
}

impl SerialBridgeEnd {
    /// A bridge whose watchdog trips after `timeout_ms` without a valid frame.
    pub fn new(cal: Calibration, timeout_ms: u32) -> Self {
        Self {
            dec: SerialFrameDecoder::new(),
            bridge: SerialBridge::new(cal, timeout_ms),
        }
    }

    /// Handles every complete frame held by the decoder.
    fn drain(&mut self, now_ns: u64, lose: Lose<'_>, out: &mut Outbox) {
        while let Some(r) = self.dec.next_frame() {
            match r {
                // A lost frame never reaches the bridge (no answer: as if its CRC failed).
                Ok(_) if lose() => {}
                Ok(f) => {
                    let step = self.bridge.on_frame(&f, now_ns);
                    if let Some(reply) = step.reply {
                        out.bytes.extend_from_slice(reply.encode().as_bytes());
                    }
                    out.valid += 1;
                    if let Some(ev) = step.event {
                        out.events.push((ev, self.bridge.codes()));
                    }
                }
                Err(_) => out.bad += 1,
            }
        }
    }
}

impl FarEnd for SerialBridgeEnd {
    fn kind(&self) -> BackendKind {
        BackendKind::Serial
    }

    fn on_bytes(&mut self, bytes: &[u8], now_ns: u64, lose: Lose<'_>, out: &mut Outbox) {
        self.dec.push(bytes);
        self.drain(now_ns, lose, out);
    }

    fn on_idle(&mut self, now_ns: u64, out: &mut Outbox) {
        while self.dec.on_idle().is_some() {
            out.bad += 1;
        }
        // Bytes behind a dropped stray SOF may hold complete frames.
        self.drain(now_ns, &mut || false, out);
    }

    fn poll(&mut self, now_ns: u64, talk: bool, out: &mut Outbox) {
        if let Some(ev) = self.bridge.poll(now_ns) {
            out.events.push((ev, self.bridge.codes()));
        }
        if let Some(hb) = self.bridge.heartbeat(now_ns)
            && talk
        {
            out.bytes.extend_from_slice(hb.encode().as_bytes());
        }
    }

    fn feedback(&mut self, codes: FeedbackCodes, out: &mut Outbox) {
        let f = self.bridge.frame(SerialMessage::Feedback(codes));
        out.bytes.extend_from_slice(f.encode().as_bytes());
    }

    fn codes(&self) -> [i32; 3] {
        self.bridge.codes()
    }

    fn running(&self) -> bool {
        !self.bridge.is_safe()
    }

    fn reset(&mut self, out: &mut Outbox) {
        self.bridge.reset();
        out.events.push((reset_event(), self.bridge.codes()));
    }

    fn set_heartbeat(&mut self, on: bool) {
        self.bridge.set_producing(on);
    }
}
