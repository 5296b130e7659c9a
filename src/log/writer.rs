//! [`LogWriter`]: the thread that drains the log queue into one chunked, zstd-compressed
//! MCAP file.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use super::error::LogError;
use super::messages::{
    ActuationCommand, DacWrite, Event, EventKind, FarEndApplied, LogLine, LoopTiming, ServoState,
    ShellMeasured, ShellState, TopicMessage,
};
use super::record::{EventDetail, EventRecord, FaultReason, Record};
use super::scene::SceneUpdate;
use super::sender::{LogSender, Shared};
use super::sink::LogFile;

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
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            queue_capacity: 65_536,
            flush_interval: Duration::from_secs(1),
            chunk_size: 1024 * 1024,
            scene: false,
            servo: false,
            far_end: false,
            metadata: BTreeMap::new(),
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
}

/// Owner of the writer thread of one MCAP run log.
///
/// Create it with [`create`](Self::create), hand the [`LogSender`] to producers, and end with
/// [`finish`](Self::finish), which drains the queue, finishes the MCAP file and reports any
/// error. Dropping a `LogWriter` without `finish` still tries to finish the file, best effort:
/// errors are then lost, so always call `finish` on normal and error exits.
#[derive(Debug)]
pub struct LogWriter {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<LogStats, LogError>>>,
    path: PathBuf,
    has_disk_reserve: bool,
}

impl LogWriter {
    /// Creates the file (and its parent directories), writes the header, schemas, channels
    /// and the `config` metadata record, and starts the writer thread.
    pub fn create(path: &Path, options: LogOptions) -> Result<(LogWriter, LogSender), LogError> {
        if options.queue_capacity == 0 {
            return Err(LogError::InvalidOptions {
                path: path.to_owned(),
                reason: "queue_capacity must be at least 1",
            });
        }
        if options.flush_interval.is_zero() {
            return Err(LogError::InvalidOptions {
                path: path.to_owned(),
                reason: "flush_interval must be positive",
            });
        }
        let state = FileState::create(path, &options)?;
        let has_disk_reserve = state.mcap_sink_has_reserve;
        let shared = Arc::new(Shared::new(options.queue_capacity));
        let thread_shared = shared.clone();
        let flush_interval = options.flush_interval;
        let thread = std::thread::Builder::new()
            .name("precess-log".into())
            .spawn(move || {
                let result = run(state, &thread_shared, flush_interval);
                thread_shared.closed.store(true, Ordering::Release);
                if result.is_err() {
                    thread_shared.failed.store(true, Ordering::Release);
                }
                result
            })
            .map_err(|source| LogError::Spawn {
                path: path.to_owned(),
                source,
            })?;
        let sender = LogSender::new(shared.clone());
        Ok((
            LogWriter {
                shared,
                thread: Some(thread),
                path: path.to_owned(),
                has_disk_reserve,
            },
            sender,
        ))
    }

    /// Another sender for the same queue.
    pub fn sender(&self) -> LogSender {
        LogSender::new(self.shared.clone())
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether a disk-space reserve is held for recording a full disk (none could be
    /// allocated on a nearly full file system: a full disk then loses the file's end).
    pub fn has_disk_reserve(&self) -> bool {
        self.has_disk_reserve
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Waits until the writer thread has written everything queued before this call, closed
    /// the current chunk and flushed the file: a reader (or a kill) from now on sees all of
    /// it. Blocks (until the queue has been emptied once): not for the tick thread. Fails if
    /// the writer thread has stopped.
    pub fn flush(&self) -> Result<(), LogError> {
        let ticket = self.shared.flush_requested.fetch_add(1, Ordering::AcqRel) + 1;
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
        while self.shared.flush_done.load(Ordering::Acquire) < ticket {
            if self.shared.closed.load(Ordering::Acquire) {
                return Err(LogError::WriterStopped {
                    path: self.path.clone(),
                });
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        Ok(())
    }

    /// Stops the writer after it has drained the queue, writes a final `dropped_records`
    /// event if records were dropped since the last one, finishes the MCAP file (summary
    /// section and footer), syncs it to disk and returns what was written.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<LogStats, LogError> {
        let Some(thread) = self.thread.take() else {
            // Only reachable from Drop after finish(): nothing left to do.
            return Ok(LogStats::default());
        };
        self.shared.stop.store(true, Ordering::Release);
        thread.thread().unpark();
        let stats = thread.join().map_err(|_| LogError::WriterThreadPanicked {
            path: self.path.clone(),
        })??;
        Ok(LogStats {
            records_dropped: self.shared.dropped.load(Ordering::Relaxed),
            ..stats
        })
    }
}

impl Drop for LogWriter {
    /// Best effort: finishes the file if [`finish`](LogWriter::finish) was not called; any
    /// error is reported through `tracing` only.
    fn drop(&mut self) {
        if self.thread.is_some()
            && let Err(e) = self.finish_inner()
        {
            tracing::error!("log {} not finished cleanly: {e}", self.path.display());
        }
    }
}

/// Index of each topic's channel in [`FileState::channels`].
const N_TOPICS: usize = 10;

/// Mesh resolution of `/shell/scene`: rings × sectors around the centre.
const SCENE_RINGS: usize = 12;
const SCENE_SECTORS: usize = 48;

fn topic_index(rec: &Record) -> usize {
    match rec {
        Record::ActuationCommand { .. } => 0,
        Record::DacWrite { .. } => 1,
        Record::ShellState { .. } => 2,
        Record::ShellMeasured { .. } => 3,
        Record::LoopTiming { .. } => 4,
        Record::Event { .. } => 5,
        Record::Log { .. } => 6,
        Record::Scene { .. } | Record::ShellShape { .. } => 7,
        Record::ServoState { .. } => 8,
        Record::FarEndApplied { .. } => 9,
    }
}

/// The open MCAP file and the writer thread's bookkeeping.
struct FileState {
    mcap: mcap::Writer<BufWriter<LogFile>>,
    path: PathBuf,
    /// Set by the sink when the disk filled (its reserve released).
    disk_full: Arc<AtomicBool>,
    /// Whether the sink holds a disk-space reserve.
    mcap_sink_has_reserve: bool,
    /// The first write failure, once it happened.
    failure: Option<Failure>,
    /// Channel id per topic index (`None`: an opt-in channel not enabled).
    channels: [Option<u16>; N_TOPICS],
    sequences: [u32; N_TOPICS],
    /// Reused JSON buffer.
    buf: Vec<u8>,
    written: u64,
    last_log_time_ns: u64,
    last_t_s: f64,
    dirty: bool,
}

/// A write failure and what followed it.
struct Failure {
    cause: LogError,
    failed_at_s: f64,
    /// Records the writer took from the queue after the failure (not written).
    drained: u64,
    /// The senders' drop count at the failure (later drops are records lost too).
    dropped_before: u64,
}

fn register<T: TopicMessage>(
    mcap: &mut mcap::Writer<BufWriter<LogFile>>,
    path: &Path,
) -> Result<u16, LogError> {
    let mcap_err = |source| LogError::Mcap {
        path: path.to_owned(),
        source,
    };
    let schema = schemars::schema_for!(T);
    let data = serde_json::to_vec(&schema).map_err(|source| LogError::Encode {
        path: path.to_owned(),
        topic: T::TOPIC,
        source,
    })?;
    let schema_id = mcap
        .add_schema(T::SCHEMA_NAME, "jsonschema", &data)
        .map_err(mcap_err)?;
    mcap.add_channel(schema_id, T::TOPIC, "json", &BTreeMap::new())
        .map_err(mcap_err)
}

impl FileState {
    fn create(path: &Path, options: &LogOptions) -> Result<Self, LogError> {
        let create_err = |source| LogError::Create {
            path: path.to_owned(),
            source,
        };
        let file = LogFile::create(path)?;
        let disk_full = file.disk_full_flag();
        let mcap_sink_has_reserve = file.has_reserve();
        let mcap_err = |source| LogError::Mcap {
            path: path.to_owned(),
            source,
        };
        let mut mcap = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(1)
            .compression_threads(0)
            .chunk_size(Some(options.chunk_size.max(1)))
            .profile("")
            .library(concat!("precess/", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(256 * 1024, file))
            .map_err(|e| match e {
                mcap::McapError::Io(source) => create_err(source),
                other => mcap_err(other),
            })?;
        let mut channels = [None; N_TOPICS];
        channels[0] = Some(register::<ActuationCommand>(&mut mcap, path)?);
        channels[1] = Some(register::<DacWrite>(&mut mcap, path)?);
        channels[2] = Some(register::<ShellState>(&mut mcap, path)?);
        channels[3] = Some(register::<ShellMeasured>(&mut mcap, path)?);
        channels[4] = Some(register::<LoopTiming>(&mut mcap, path)?);
        channels[5] = Some(register::<Event>(&mut mcap, path)?);
        channels[6] = Some(register::<LogLine>(&mut mcap, path)?);
        if options.scene {
            channels[7] = Some(register::<SceneUpdate>(&mut mcap, path)?);
        }
        if options.servo {
            channels[8] = Some(register::<ServoState>(&mut mcap, path)?);
        }
        if options.far_end {
            channels[9] = Some(register::<FarEndApplied>(&mut mcap, path)?);
        }
        mcap.write_metadata(&Metadata {
            name: CONFIG_METADATA_NAME.to_owned(),
            metadata: options.metadata.clone(),
        })
        .map_err(mcap_err)?;
        // Make the header, schemas, channels and config visible at once.
        mcap.flush().map_err(mcap_err)?;
        Ok(Self {
            mcap,
            path: path.to_owned(),
            disk_full,
            mcap_sink_has_reserve,
            failure: None,
            channels,
            sequences: [0; N_TOPICS],
            buf: Vec::with_capacity(4096),
            written: 0,
            last_log_time_ns: 0,
            last_t_s: 0.0,
            dirty: false,
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> LogError {
        LogError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    fn write(&mut self, rec: &Record) -> Result<(), LogError> {
        let index = topic_index(rec);
        let Some(channel_id) = self.channels[index] else {
            return Ok(());
        };
        self.buf.clear();
        let buf = &mut self.buf;
        let encoded = match rec {
            Record::ActuationCommand { msg, .. } => serde_json::to_writer(buf, msg),
            Record::DacWrite { msg, .. } => serde_json::to_writer(buf, msg),
            Record::ShellState { msg, .. } => serde_json::to_writer(buf, msg),
            Record::ShellMeasured { msg, .. } => serde_json::to_writer(buf, msg),
            Record::LoopTiming { msg, .. } => serde_json::to_writer(buf, msg),
            Record::ServoState { msg, .. } => serde_json::to_writer(buf, msg),
            Record::Event { msg, .. } => serde_json::to_writer(buf, &msg.to_event()),
            Record::Log { msg, .. } => serde_json::to_writer(buf, msg),
            Record::Scene { msg, .. } => serde_json::to_writer(buf, msg.as_ref()),
            Record::FarEndApplied { msg, .. } => serde_json::to_writer(buf, msg),
            Record::ShellShape {
                log_time_ns,
                k_per_m,
                phi_rad,
                radius_m,
            } => {
                let (vertices, indices) = crate::model::geometry::disk_mesh(
                    *k_per_m,
                    *phi_rad,
                    *radius_m,
                    SCENE_RINGS,
                    SCENE_SECTORS,
                );
                serde_json::to_writer(
                    buf,
                    &SceneUpdate::shell_mesh(*log_time_ns, &vertices, &indices),
                )
            }
        };
        encoded.map_err(|source| LogError::Encode {
            path: self.path.clone(),
            topic: rec.topic(),
            source,
        })?;
        let log_time = rec.log_time_ns();
        let header = MessageHeader {
            channel_id,
            sequence: self.sequences[index],
            log_time,
            publish_time: log_time,
        };
        self.sequences[index] = self.sequences[index].wrapping_add(1);
        if let Err(e) = self.mcap.write_to_known_channel(&header, &self.buf) {
            return Err(self.mcap_err(e));
        }
        self.written += 1;
        self.dirty = true;
        self.last_log_time_ns = self.last_log_time_ns.max(log_time);
        if let Some(t) = rec.t_s().filter(|t| t.is_finite()) {
            self.last_t_s = t;
        }
        Ok(())
    }

    /// Writes a `dropped_records` event with the total count, stamped with the latest times
    /// seen.
    fn write_dropped(&mut self, total: u64) -> Result<(), LogError> {
        let rec = Record::Event {
            log_time_ns: self.last_log_time_ns,
            msg: EventRecord::new(
                self.last_t_s,
                EventKind::DroppedRecords,
                EventDetail::Count { n: total },
            ),
        };
        self.write(&rec)
    }

    fn flush(&mut self) -> Result<(), LogError> {
        if let Err(e) = self.mcap.flush() {
            return Err(self.mcap_err(e));
        }
        self.dirty = false;
        Ok(())
    }

    /// After a write: an error, or a full disk (the write itself succeeded on the released
    /// reserve), puts the writer in its failure mode.
    fn check(&mut self, result: Result<(), LogError>, shared: &Shared) {
        match result {
            Err(e) => self.fail(e, shared),
            Ok(()) if self.disk_full.load(Ordering::Acquire) => {
                let cause = LogError::DiskFull {
                    path: self.path.clone(),
                };
                self.fail(cause, shared);
            }
            Ok(()) => {}
        }
    }

    /// The failure mode: the senders are told (`failed`, and `closed` so that nothing waits
    /// for the queue), nothing more is written but the fault itself — where the file can still
    /// take it — and, at the stop, the count of records lost and the summary section.
    fn fail(&mut self, cause: LogError, shared: &Shared) {
        if self.failure.is_some() {
            return;
        }
        shared.failed.store(true, Ordering::Release);
        shared.closed.store(true, Ordering::Release);
        let reason = if self.disk_full.load(Ordering::Acquire) {
            FaultReason::LogDiskFull
        } else {
            FaultReason::LogWriteError
        };
        self.failure = Some(Failure {
            cause,
            failed_at_s: self.last_t_s,
            drained: 0,
            dropped_before: shared.dropped.load(Ordering::Relaxed),
        });
        let rec = Record::Event {
            log_time_ns: self.last_log_time_ns,
            msg: EventRecord::new(
                self.last_t_s,
                EventKind::Fault,
                EventDetail::Fault {
                    channel: None,
                    reason,
                },
            ),
        };
        // Best effort: after an I/O error the MCAP writer refuses further writes.
        if self.write(&rec).is_ok() {
            let _ = self.flush();
        }
    }

    /// Finishes a failed file as far as it goes and returns the error for
    /// [`LogWriter::finish`].
    fn finish_failed(mut self, f: Failure, shared: &Shared) -> LogError {
        let records_lost = f.drained
            + shared
                .dropped
                .load(Ordering::Relaxed)
                .saturating_sub(f.dropped_before);
        let rec = Record::Event {
            log_time_ns: self.last_log_time_ns,
            msg: EventRecord::new(
                self.last_t_s,
                EventKind::RecordsLost,
                EventDetail::Count { n: records_lost },
            ),
        };
        let path = self.path.clone();
        let file_finished = self.write(&rec).is_ok() && self.finish().is_ok();
        LogError::WriteFailed {
            path,
            cause: Box::new(f.cause),
            failed_at_s: f.failed_at_s,
            records_lost,
            file_finished,
        }
    }

    fn finish(mut self) -> Result<LogStats, LogError> {
        if let Err(e) = self.mcap.finish() {
            return Err(self.mcap_err(e));
        }
        let io_err = |path: &Path, source| LogError::Io {
            path: path.to_owned(),
            source,
        };
        let sink = self
            .mcap
            .into_inner()
            .into_inner()
            .map_err(|e| io_err(&self.path, e.into_error()))?;
        let file = sink.file();
        file.sync_all().map_err(|e| io_err(&self.path, e))?;
        let bytes = file.metadata().map_err(|e| io_err(&self.path, e))?.len();
        Ok(LogStats {
            records_written: self.written,
            records_dropped: 0,
            bytes,
        })
    }
}

/// Records popped per batch before the writer looks at its timers again.
const BATCH: usize = 1024;

/// The writer thread's loop.
fn run(
    mut state: FileState,
    shared: &Shared,
    flush_interval: Duration,
) -> Result<LogStats, LogError> {
    let mut last_flush = Instant::now();
    let mut reported_dropped = 0u64;
    loop {
        // Read the requests before draining: whatever was queued before them is drained below.
        let stopping = shared.stop.load(Ordering::Acquire);
        let flush_ticket = shared.flush_requested.load(Ordering::Acquire);
        let mut popped = 0;
        while popped < BATCH {
            let Some(rec) = shared.queue.pop() else { break };
            popped += 1;
            if let Some(f) = &mut state.failure {
                f.drained += 1;
                continue;
            }
            let written = state.write(&rec);
            state.check(written, shared);
        }
        let drained = popped < BATCH;
        if drained && stopping {
            return match state.failure.take() {
                None => {
                    let dropped = shared.dropped.load(Ordering::Relaxed);
                    if dropped != reported_dropped {
                        state.write_dropped(dropped)?;
                    }
                    state.finish()
                }
                Some(f) => Err(state.finish_failed(f, shared)),
            };
        }
        if state.failure.is_some() {
            if popped == 0 {
                std::thread::park_timeout(Duration::from_millis(1));
            }
            continue;
        }
        let flush_due = state.dirty && last_flush.elapsed() >= flush_interval;
        let flush_asked = drained && flush_ticket > shared.flush_done.load(Ordering::Acquire);
        if flush_due || flush_asked {
            let dropped = shared.dropped.load(Ordering::Relaxed);
            if dropped != reported_dropped {
                let written = state.write_dropped(dropped);
                state.check(written, shared);
                reported_dropped = dropped;
            }
            let flushed = state.flush();
            state.check(flushed, shared);
            last_flush = Instant::now();
            if flush_asked && state.failure.is_none() {
                shared.flush_done.store(flush_ticket, Ordering::Release);
            }
        }
        if popped == 0 {
            std::thread::park_timeout(Duration::from_millis(1));
        }
    }
}
