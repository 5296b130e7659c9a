//! Serial frame decoder on arbitrary bytes: no panic, byte-at-a-time equals whole-buffer,
//! bounded buffering, and every decoded frame round-trips through the encoder.
#![no_main]

use libfuzzer_sys::fuzz_target;
use precess::wire::serial_frame::{MAX_FRAME_LEN, SerialFrameDecoder, decode_frame};

fuzz_target!(|data: &[u8]| {
    let mut whole = SerialFrameDecoder::new();
    whole.push(data);
    let a: Vec<_> = whole.by_ref().collect();
    // Whatever is left is one incomplete candidate: never more than a frame.
    assert!(whole.buffered() < MAX_FRAME_LEN);

    let mut bytewise = SerialFrameDecoder::new();
    let mut b = Vec::new();
    for byte in data {
        bytewise.push(std::slice::from_ref(byte));
        b.extend(bytewise.by_ref());
    }
    assert_eq!(a, b);
    assert_eq!(whole.stats(), bytewise.stats());

    for f in a.iter().flatten() {
        let e = f.encode();
        assert_eq!(decode_frame(e.as_bytes()), Ok((*f, e.as_bytes().len())));
    }

    // Idle handling drains everything eventually.
    let mut guard = 0;
    while whole.on_idle().is_some() {
        whole.by_ref().for_each(drop);
        guard += 1;
        assert!(guard <= MAX_FRAME_LEN);
    }
    whole.by_ref().for_each(drop);
    assert!(whole.buffered() < MAX_FRAME_LEN);
});
