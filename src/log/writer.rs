//! [`LogWriter`]: the thread that drains the log queue into one chunked, zstd-compressed
//! MCAP file.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions};

use super::channels::{Registry, advertise, register};
use super::error::LogError;
use super::live::{LiveFeed, LiveStats};
use super::messages::{
    ActuationCommand, DacWrite, Event, EventKind, FarEndApplied, LogLine, LoopTiming, ServoState,
    ShellMeasured, ShellState,
};
use super::options::{CONFIG_METADATA_NAME, LogOptions, LogStats};
use super::record::{EventDetail, EventRecord, FaultReason, Record};
use super::scene::SceneUpdate;
use super::sender::{LogSender, QueueState};
use super::sink::LogFile;

/// Owner of the writer thread of one MCAP run log.
///
/// Create it with [`create`](Self::create), hand the [`LogSender`] to producers, and end with
/// [`finish`](Self::finish), which drains the queue, finishes the MCAP file and reports any
/// error. Dropping a `LogWriter` without `finish` still tries to finish the file, best effort:
/// errors are then lost, so always call `finish` on normal and error exits.
#[derive(Debug)]
pub struct LogWriter {
    shared: Arc<QueueState>,
    thread: Option<JoinHandle<Result<LogStats, LogError>>>,
    path: PathBuf,
    has_disk_reserve: bool,
    /// Metadata records waiting for the writer thread ([`write_metadata`](Self::write_metadata)).
    pending_metadata: PendingMetadata,
}

/// Metadata records handed to the writer thread outside the tick queue.
type PendingMetadata = Arc<Mutex<Vec<Metadata>>>;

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
        let mut state = FileState::create(path, &options)?;
        let has_disk_reserve = state.mcap_sink_has_reserve;
        let pending_metadata = PendingMetadata::default();
        state.pending_metadata = pending_metadata.clone();
        let shared = Arc::new(QueueState::new(options.queue_capacity));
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
                pending_metadata,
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

    /// Hands a metadata record `name` (e.g. `run`: what ran, where, with which real-time
    /// settings) to the writer thread, which writes it next (within a millisecond when idle).
    /// Does not wait, so it can come between a backend's start-up and the first tick
    /// (a watchdog may be running); [`flush`](Self::flush) waits until it is in the file.
    /// Takes a lock: not for the tick thread.
    pub fn write_metadata(
        &self,
        name: impl Into<String>,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        if self.shared.closed.load(Ordering::Acquire) {
            return Err(LogError::WriterStopped {
                path: self.path.clone(),
            });
        }
        if let Ok(mut pending) = self.pending_metadata.lock() {
            pending.push(Metadata {
                name: name.into(),
                metadata,
            });
        }
        if let Some(t) = &self.thread {
            t.thread().unpark();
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
    /// The live view's side of the writer, when one is fed.
    live: Option<LiveFeed>,
    pending_metadata: PendingMetadata,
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
        let mcap = WriteOptions::new()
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
        let mut mcap = Registry {
            mcap,
            registered: Vec::new(),
        };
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
        for a in &options.attachments {
            mcap.attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                data: std::borrow::Cow::Borrowed(&a.data),
            })
            .map_err(mcap_err)?;
        }
        // Make the header, schemas, channels and config visible at once.
        mcap.flush().map_err(mcap_err)?;
        let live = match &options.live {
            Some(server) => Some(advertise(server, &mcap, &channels, path)?),
            None => None,
        };
        Ok(Self {
            mcap: mcap.mcap,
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
            live,
            pending_metadata: PendingMetadata::default(),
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
        if let Some(live) = &mut self.live {
            live.offer(index, log_time, &self.buf);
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

    /// Writes the metadata records handed over by [`LogWriter::write_metadata`] (a `try_lock`
    /// and an emptiness check when there are none; `wait`: take the lock even if contended).
    fn write_pending_metadata(&mut self, wait: bool) -> Result<(), LogError> {
        let locked = if wait {
            self.pending_metadata.lock().ok()
        } else {
            self.pending_metadata.try_lock().ok()
        };
        let pending = match locked {
            Some(mut p) if !p.is_empty() => std::mem::take(&mut *p),
            _ => return Ok(()),
        };
        for m in &pending {
            if let Err(e) = self.mcap.write_metadata(m) {
                return Err(self.mcap_err(e));
            }
            self.dirty = true;
        }
        Ok(())
    }

    /// The live view's counts as an `info` event (`live clients=… published=…`), written
    /// before the file is finished.
    fn write_live_stats(&mut self) -> Result<Option<LiveStats>, LogError> {
        let Some(stats) = self.live.as_mut().map(LiveFeed::stats) else {
            return Ok(None);
        };
        let rec = Record::Event {
            log_time_ns: self.last_log_time_ns,
            msg: EventRecord::new(
                self.last_t_s,
                EventKind::Info,
                EventDetail::Text(format!(
                    "live clients={} subscriptions={} published={} decimated={} \
                     overflow_notices={}",
                    stats.clients,
                    stats.subscriptions,
                    stats.published,
                    stats.decimated,
                    stats.overflow_notices
                )),
            ),
        };
        self.write(&rec)?;
        Ok(Some(stats))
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
    fn check(&mut self, result: Result<(), LogError>, shared: &QueueState) {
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
    fn fail(&mut self, cause: LogError, shared: &QueueState) {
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
    fn finish_failed(mut self, f: Failure, shared: &QueueState) -> LogError {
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
        let file_finished = self.write(&rec).is_ok() && self.finish_file().is_ok();
        LogError::WriteFailed {
            path,
            cause: Box::new(f.cause),
            failed_at_s: f.failed_at_s,
            records_lost,
            file_finished,
        }
    }

    /// Writes what waits (metadata, the live view's counts), closes the live channels and
    /// finishes the file.
    fn finish(mut self) -> Result<LogStats, LogError> {
        self.write_pending_metadata(true)?;
        let live = self.write_live_stats()?;
        Ok(LogStats {
            live,
            ..self.finish_file()?
        })
    }

    /// Closes the live channels (clients see them go) and finishes the MCAP file: summary
    /// section, footer, sync.
    fn finish_file(mut self) -> Result<LogStats, LogError> {
        self.live = None;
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
            live: None,
        })
    }
}

/// Records popped per batch before the writer looks at its timers again.
const BATCH: usize = 1024;

/// The writer thread's loop.
fn run(
    mut state: FileState,
    shared: &QueueState,
    flush_interval: Duration,
) -> Result<LogStats, LogError> {
    let mut last_flush = Instant::now();
    let mut reported_dropped = 0u64;
    loop {
        // Read the requests before draining: whatever was queued before them is drained below.
        let stopping = shared.stop.load(Ordering::Acquire);
        let flush_ticket = shared.flush_requested.load(Ordering::Acquire);
        if let Some(live) = &mut state.live {
            live.tick();
        }
        if state.failure.is_none() {
            let written = state.write_pending_metadata(false);
            state.check(written, shared);
        }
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
