//! CANopen decode on arbitrary frames: no panic, and every decoded message re-encodes to a
//! frame that decodes to the same message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use precess::wire::canopen::{CanFrame, decode};

fuzz_target!(|data: &[u8]| {
    if data.len() < 3 {
        return;
    }
    let id = u16::from_le_bytes([data[0], data[1]]);
    let len = usize::from(data[2] & 0x0F).min(data.len() - 3);
    let payload = &data[3..3 + len];
    let Ok(frame) = CanFrame::new(id, payload) else {
        assert!(id > 0x7FF || len > 8);
        return;
    };
    assert_eq!(frame.data(), payload);
    if let Ok(m) = decode(&frame) {
        let again = m.encode();
        assert_eq!(again.id(), frame.id());
        assert_eq!(again.len(), frame.len());
        assert_eq!(decode(&again), Ok(m));
    }
});
