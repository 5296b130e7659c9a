//! SLCAN parsers on arbitrary bytes: no panic, chunking does not matter, and every decoded
//! reply or command re-encodes to something that decodes to itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use precess::wire::slcan::{SlcanCommand, SlcanCommandParser, SlcanEvent, SlcanParser};

fuzz_target!(|data: &[u8]| {
    let (chunk, data) = match data.split_first() {
        Some((c, rest)) => (usize::from(*c).max(1), rest),
        None => return,
    };

    // Host side: whole buffer vs chunks of `chunk` bytes.
    let mut whole = SlcanParser::new();
    whole.push(data);
    let a: Vec<SlcanEvent> = whole.by_ref().collect();
    let mut chunked = SlcanParser::new();
    let mut b = Vec::new();
    for c in data.chunks(chunk) {
        chunked.push(c);
        b.extend(chunked.by_ref());
    }
    assert_eq!(a, b);
    assert!(whole.buffered() <= precess::wire::slcan::MAX_LINE);
    for ev in &a {
        if let SlcanEvent::Reply(r) = ev {
            let mut p = SlcanParser::new();
            p.push(r.encode().as_bytes());
            assert_eq!(p.next_event(), Some(*ev));
            assert_eq!(p.next_event(), None);
        }
    }

    // Adapter side.
    let mut cmds = SlcanCommandParser::new();
    cmds.push(data);
    for c in cmds {
        if let Ok(cmd) = c {
            let line = cmd.encode();
            let bytes = line.as_bytes();
            assert_eq!(bytes.last(), Some(&b'\r'));
            assert_eq!(SlcanCommand::decode(&bytes[..bytes.len() - 1]), Ok(cmd));
        }
    }
});
