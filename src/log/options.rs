//! [`LogOptions`]: what a run log is created with (queue, chunks, optional channels, the
//! `config` metadata record, attachments, the live view), and [`LogStats`]: what it holds.

use std::collections::BTreeMap;
use std::time::Duration;

use super::live::{LiveServer, LiveStats};

/// Name of the MCAP metadata record holding the run's validated configuration.
pub const CONFIG_METADATA_NAME: &str = "config";

/// Options of a run log.
#[derive(Debug, Clone)]
pub struct LogOptions {
    /// Capacity of the tick → writer queue, in records (at least 1).
    pub queue_capacity: usize,
    /// The writer closes the current chunk and flushes the file at least this often, so a
    /// killed run stays readable up to the last flush.
    pub flush_interval: Duration,
    /// Target uncompressed chunk size in bytes.
    pub chunk_size: u64,
    /// zstd level of the chunks (default 1: the best ratio of the fast levels on these
    /// messages, `precess bench log`).
    pub zstd_level: i32,
    /// zstd worker threads compressing each chunk (0, the default: on the writer thread).
    /// Virtual-time runs (`precess run --virtual-time`, sweep points) use 2, which halves the
    /// writer's critical path on two cores (zstd is three quarters of its work, `precess
    /// bench log`); a real-time log is small and needs no extra threads beside the tick.
    pub compression_threads: u32,
    /// Register the opt-in `/shell/scene` channel; scene records are ignored otherwise.
    pub scene: bool,
    /// Register the `/servo/state` channel (runs with `[servo]`); its records are ignored
    /// otherwise.
    pub servo: bool,
    /// Register hil-sim's opt-in `/far_end/applied` channel; its records are ignored
    /// otherwise.
    pub far_end: bool,
    /// Content of the `config` metadata record, written at creation (e.g. keys `toml` and
    /// `json` holding the validated configuration).
    pub metadata: BTreeMap<String, String>,
    /// MCAP attachments written at creation (e.g. the source TOML files).
    pub attachments: Vec<LogAttachment>,
    /// The live view to feed: every channel registered in the file is advertised on it and
    /// every record written is offered to it ([`live`](super::live)).
    pub live: Option<LiveServer>,
}

/// An MCAP attachment: a file stored whole in the log (`precess run` stores the source TOML
/// of the configuration, media type `application/toml`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogAttachment {
    /// Its name (the file's path as given).
    pub name: String,
    /// Media type.
    pub media_type: String,
    /// Its content.
    pub data: Vec<u8>,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            queue_capacity: 65_536,
            flush_interval: Duration::from_secs(1),
            chunk_size: 1024 * 1024,
            zstd_level: 1,
            compression_threads: 0,
            scene: false,
            servo: false,
            far_end: false,
            metadata: BTreeMap::new(),
            attachments: Vec::new(),
            live: None,
        }
    }
}

impl LogOptions {
    /// Sets the `config` metadata record to the validated configuration as TOML (key `toml`)
    /// and JSON (key `json`, which [`summarize`](super::summarize) reads back).
    pub fn with_config(mut self, toml: impl Into<String>, json: impl Into<String>) -> Self {
        self.metadata.insert("toml".to_owned(), toml.into());
        self.metadata.insert("json".to_owned(), json.into());
        self
    }
}

/// What a finished log contains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct LogStats {
    /// Messages written, including the writer's own `dropped_records` events.
    pub records_written: u64,
    /// Records refused because the queue was full (or sent after the writer stopped).
    pub records_dropped: u64,
    /// Size of the finished file in bytes.
    pub bytes: u64,
    /// What the live view did, when the log fed one.
    pub live: Option<LiveStats>,
}
