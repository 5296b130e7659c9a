//! Reading run logs in tests, through `precess::log::read` (the streaming reader: also a
//! killed run's file).

use std::collections::BTreeMap;
use std::path::Path;

use precess::log::read::{self, Entry};

/// Every message of a finished MCAP file: topic → JSON values, in file order.
///
/// Checks on the way that every channel is JSON with a `jsonschema` schema, that log times
/// never go backwards within a topic, and that the file was read to its footer.
pub fn read_mcap(path: &Path) -> BTreeMap<String, Vec<serde_json::Value>> {
    let mut reader = read::open(path).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    let mut out: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    while let Some(entry) = reader.next_entry() {
        let Entry::Message(m) = entry.unwrap() else {
            continue;
        };
        let topic = &m.channel.topic;
        assert_eq!(
            m.channel.schema_encoding.as_deref(),
            Some("jsonschema"),
            "{topic}: every channel has a jsonschema schema"
        );
        assert_eq!(m.channel.message_encoding, "json", "{topic}");
        let prev = last_time.insert(topic.clone(), m.log_time_ns).unwrap_or(0);
        assert!(m.log_time_ns >= prev, "{topic}: log time went backwards");
        out.entry(topic.clone())
            .or_default()
            .push(m.decode().unwrap());
    }
    reader.require_complete().unwrap_or_else(|e| panic!("{e}"));
    out
}
