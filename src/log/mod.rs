//! MCAP logging (SPEC §7): one chunked, zstd-compressed MCAP file per run, JSON messages with
//! `jsonschema` schemas, written by a dedicated thread.
//!
//! - [`messages`]: one struct per topic ([`ActuationCommand`], [`DacWrite`], [`ShellState`],
//!   [`ShellMeasured`], [`LoopTiming`], [`Event`], [`LogLine`], [`ServoState`] for runs with
//!   `[servo]`) and [`SceneUpdate`] for the opt-in `/shell/scene`.
//! - [`Record`]: what the tick thread sends; plain old data, so sending allocates nothing.
//! - [`LogWriter`] / [`LogSender`]: a bounded lock-free queue to the writer thread. A full
//!   queue drops and counts, never waits; the count lands in the file as a
//!   `dropped_records` event.
//! - [`McapTracingLayer`]: `tracing` events to `/log`.
//! - [`read`]: reading a run log back, also a killed run's: every message in file order
//!   ([`LogReader`]) or one topic as its schema type ([`read::topic`]).
//! - [`summarize`]: `precess log summary FILE`, robust to files of killed runs.
//!
//! ```no_run
//! use precess::log::{LogOptions, LogWriter, Record, LoopTiming};
//! let (writer, tx) = LogWriter::create("runs/x.mcap".as_ref(), LogOptions::default())?;
//! tx.send(Record::loop_timing(0, LoopTiming { tick: 0, lateness_ns: 12_000, work_ns: 3_000, overruns: 0 }));
//! let stats = writer.finish()?;
//! # Ok::<(), precess::log::LogError>(())
//! ```

mod channels;
mod error;
pub mod live;
mod log_level;
pub mod messages;
mod options;
pub mod read;
mod record;
mod scene;
pub mod schema;
mod sender;
mod sink;
mod summary;
mod tracing_layer;
mod writer;

pub use error::LogError;
pub use live::{LiveOptions, LiveServer, LiveStats};
pub use messages::{
    ActuationCommand, DacWrite, Event, EventKind, FarEndApplied, LogLevel, LogLine, LoopTiming,
    ServoState, ShellMeasured, ShellState, TopicMessage, WriteResult, topics,
};
pub use options::{CONFIG_METADATA_NAME, LogAttachment, LogOptions, LogStats};
pub use read::{LogReader, ReadStatus, Stamped};
pub use record::{EventDetail, EventRecord, FaultReason, Record};
pub use scene::{
    Color, FoxgloveTime, KeyValuePair, Pose, Quaternion, SceneEntity, SceneEntityDeletion,
    SceneUpdate, TriangleListPrimitive, Vector3,
};
pub use sender::LogSender;
pub use sink::RESERVE_BYTES;
pub use summary::{FaultEntry, PercentilesUs, RunSummary, ServoSummary, summarize};
pub use tracing_layer::{LogClock, McapTracingLayer};
pub use writer::LogWriter;
