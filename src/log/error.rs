//! The error type of the logging module: every variant names the file it concerns.

use std::io;
use std::path::PathBuf;

/// A failure while creating, writing or reading an MCAP run log.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The log file (or one of its parent directories) could not be created.
    #[error("cannot create log file {}: {source}", path.display())]
    Create {
        /// The file that was to be created.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// Another process holds the lock on the log file: another run is writing it.
    #[error(
        "log file {} is being written by another run (it holds the file's lock); give another --log",
        path.display()
    )]
    Locked {
        /// The file.
        path: PathBuf,
    },
    /// The disk filled while writing: the reserve was released, the failure recorded and the
    /// file finished (see [`LogError::WriteFailed`]).
    #[error("no space left on the device of {}", path.display())]
    DiskFull {
        /// The file.
        path: PathBuf,
    },
    /// Writing failed during the run: records from the failure on were lost. `file_finished`
    /// says whether the file still got its summary section (else a reader recovers it up to
    /// its last closed chunk).
    #[error(
        "{cause}; {records_lost} records from t = {failed_at_s:.3} s on were not written; {}",
        if *file_finished { "the file was finished with a fault event" } else { "the file is readable up to its last closed chunk" }
    )]
    WriteFailed {
        /// The file.
        path: PathBuf,
        /// The first error.
        cause: Box<LogError>,
        /// Run time of the last record written before the failure, s.
        failed_at_s: f64,
        /// Records not written.
        records_lost: u64,
        /// Whether the summary section and footer were still written.
        file_finished: bool,
    },
    /// The MCAP writer or reader reported an error.
    #[error("MCAP error in {}: {source}", path.display())]
    Mcap {
        /// The MCAP file concerned.
        path: PathBuf,
        /// The mcap crate's error.
        source: mcap::McapError,
    },
    /// Writing or flushing the underlying file failed.
    #[error("I/O error on log file {}: {source}", path.display())]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// A record could not be encoded as JSON.
    #[error("cannot encode a {topic} message for {}: {source}", path.display())]
    Encode {
        /// The file being written.
        path: PathBuf,
        /// The topic of the record.
        topic: &'static str,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// The writer thread could not be started.
    #[error("cannot start the log writer thread for {}: {source}", path.display())]
    Spawn {
        /// The file being written.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// The writer thread panicked; the file may lack its summary section.
    #[error("the log writer thread for {} panicked", path.display())]
    WriterThreadPanicked {
        /// The file being written.
        path: PathBuf,
    },
    /// The writer thread has stopped (after a write failure); `finish` returns the cause.
    #[error("the log writer for {} has stopped; finish() reports why", path.display())]
    WriterStopped {
        /// The file being written.
        path: PathBuf,
    },
    /// The log file could not be opened or read.
    #[error("cannot read log file {}: {source}", path.display())]
    Read {
        /// The file concerned.
        path: PathBuf,
        /// The operating system's error.
        source: io::Error,
    },
    /// The file does not start like an MCAP file (bad magic or unreadable header).
    #[error("{} is not an MCAP file: {source}", path.display())]
    NotMcap {
        /// The file concerned.
        path: PathBuf,
        /// The mcap crate's error.
        source: mcap::McapError,
    },
    /// A message could not be decoded as its topic's schema type.
    #[error("cannot decode a {topic} message in {}: {source}", path.display())]
    Decode {
        /// The file being read.
        path: PathBuf,
        /// The topic of the message.
        topic: &'static str,
        /// serde_json's error.
        source: serde_json::Error,
    },
    /// The file ends before its footer (a killed run's, or damaged) where a finished file
    /// was needed.
    #[error("{} is not a finished MCAP file: {reason}", path.display())]
    Truncated {
        /// The file concerned.
        path: PathBuf,
        /// Why reading stopped.
        reason: String,
    },
    /// The live view could not advertise the log's channels.
    #[error("log {}: {source}", path.display())]
    Live {
        /// The file being written.
        path: PathBuf,
        /// The live view's error.
        source: super::live::LiveError,
    },
    /// The options given to [`LogWriter::create`](super::LogWriter::create) are unusable.
    #[error("invalid log options for {}: {reason}", path.display())]
    InvalidOptions {
        /// The file that was to be created.
        path: PathBuf,
        /// What is wrong.
        reason: &'static str,
    },
}
