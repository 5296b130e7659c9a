//! Reading run logs back: a streaming MCAP reader and typed per-topic iterators (SPEC §7).
//!
//! Built on the `mcap` crate's sans-I/O linear reader, front to back, so the file of a killed
//! run (no summary section, no footer, maybe a half-written chunk) is read up to its last
//! complete chunk: chunk CRCs are checked before any of a chunk's messages is yielded, and the
//! reader then says [`ReadStatus::Truncated`] instead of failing.
//!
//! - [`LogReader`]: every message (with its channel) and metadata record, in file order.
//! - [`Topic`]: the messages of one topic decoded as their schema type
//!   ([`ActuationCommand`](super::ActuationCommand), [`ShellState`](super::ShellState),
//!   [`LoopTiming`](super::LoopTiming), [`Event`](super::Event),
//!   [`ServoState`](super::ServoState), ...).
//!
//! ```no_run
//! use precess::log::{ShellState, read};
//! let mut states = read::topic::<ShellState>("runs/x.mcap".as_ref())?;
//! for s in states.by_ref() {
//!     let s = s?;
//!     println!("{} {}", s.log_time_ns, s.message.theta_unwrapped_rad);
//! }
//! states.require_complete()?; // a killed run's file: every closed chunk, then an error
//! # Ok::<(), precess::log::LogError>(())
//! ```
//!
//! Decoding is strict: a message of a schema type decodes only if every field is present and
//! of its type (non-finite floats, written as JSON `null`, do not decode as `f64`). Readers
//! that must accept other versions of a message decode their own view with
//! [`Message::decode`].

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::Read;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use mcap::records::Record as McapRecord;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::de::DeserializeOwned;

use super::error::LogError;
use super::messages::TopicMessage;

/// Opens `path` for reading every message and metadata record ([`LogReader::open`]).
pub fn open(path: &Path) -> Result<LogReader, LogError> {
    LogReader::open(path)
}

/// Opens `path` for the messages of `T`'s topic, decoded as `T`.
pub fn topic<T: TopicMessage + DeserializeOwned>(path: &Path) -> Result<Topic<T>, LogError> {
    Ok(LogReader::open(path)?.topic())
}

/// An attachment of the file (precess stores the source TOML of the configuration).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attachment {
    /// Its name.
    pub name: String,
    /// Its media type.
    pub media_type: String,
    /// Its content.
    pub data: Vec<u8>,
}

/// Every attachment of the file at `path`, in file order; for a killed run's file, those
/// before the damage.
///
/// # Errors
/// [`LogError::Read`] if the file cannot be read, [`LogError::NotMcap`] if it is not MCAP.
pub fn attachments(path: &Path) -> Result<Vec<Attachment>, LogError> {
    let mut reader = LogReader::open(path)?;
    let mut found = Vec::new();
    loop {
        let record = match reader.reader.next_event() {
            Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                let read = reader
                    .file
                    .read(reader.reader.insert(n))
                    .map_err(|source| LogError::Read {
                        path: path.to_owned(),
                        source,
                    })?;
                reader.reader.notify_read(read);
                continue;
            }
            Some(Ok(LinearReadEvent::Record { opcode, data })) => mcap::parse_record(opcode, data),
            Some(Err(_)) | None => return Ok(found),
        };
        match record {
            Ok(McapRecord::Attachment { header, data, .. }) => found.push(Attachment {
                name: header.name,
                media_type: header.media_type,
                data: data.into_owned(),
            }),
            Ok(_) => {}
            Err(_) => return Ok(found),
        }
    }
}

/// A channel of the file: its topic and encodings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// The MCAP channel id.
    pub id: u16,
    /// The topic (`/shell/state`); `<channel N>` for a message whose channel record was not
    /// read.
    pub topic: String,
    /// The message encoding (`json` for every precess topic).
    pub message_encoding: String,
    /// The schema's name (`precess.ShellState`), if the channel has one.
    pub schema_name: Option<String>,
    /// The schema's encoding (`jsonschema` for every precess topic), if the channel has one.
    pub schema_encoding: Option<String>,
}

/// One message as read, borrowed from the reader until the next call.
#[derive(Debug, Clone, Copy)]
pub struct Message<'a> {
    /// Its channel.
    pub channel: &'a ChannelInfo,
    /// The channel's sequence number of the message.
    pub sequence: u32,
    /// MCAP log time, ns (Unix epoch in real-time runs, since the start in virtual time).
    pub log_time_ns: u64,
    /// MCAP publish time, ns.
    pub publish_time_ns: u64,
    /// The encoded message (JSON).
    pub data: &'a [u8],
}

impl Message<'_> {
    /// Decodes the JSON message as `T` (a schema type, a partial view, `serde_json::Value`).
    pub fn decode<T: DeserializeOwned>(&self) -> Result<T, serde_json::Error> {
        serde_json::from_slice(self.data)
    }
}

/// A metadata record (precess writes one: `config`, with the validated config as `toml` and
/// `json`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Metadata {
    /// The record's name.
    pub name: String,
    /// Its key-value pairs.
    pub metadata: BTreeMap<String, String>,
}

/// What [`LogReader::next_entry`] yields.
#[derive(Debug)]
pub enum Entry<'a> {
    /// A message.
    Message(Message<'a>),
    /// A metadata record.
    Metadata(Metadata),
}

/// How far the file was read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadStatus {
    /// Entries remain (or the reader has not been run to the end yet).
    Reading,
    /// Read to the footer: the file was finished.
    Complete,
    /// The file ends early (killed process, disk full, damage): everything up to the last
    /// complete chunk was read.
    Truncated {
        /// Why reading stopped (`no footer`, or the reader's error).
        reason: String,
    },
}

/// A streaming reader of a run log: messages and metadata in file order.
pub struct LogReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, ChannelInfo>,
    /// The data of the message being yielded (copied out of the reader's buffer).
    data: Vec<u8>,
    seen_footer: bool,
    status: ReadStatus,
}

/// The next record of interest, owned, so the reader's buffer is free again.
enum Pending {
    Message(mcap::records::MessageHeader),
    Metadata(Metadata),
}

impl LogReader {
    /// Opens `path` and reads up to the MCAP header.
    ///
    /// Errors: [`LogError::Read`] if the file cannot be opened or read,
    /// [`LogError::NotMcap`] if it does not start like an MCAP file.
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let read_err = |source| LogError::Read {
            path: path.to_owned(),
            source,
        };
        let file = File::open(path).map_err(read_err)?;
        let len = file.metadata().map_err(read_err)?.len();
        // Bounds every buffered record (a damaged length must not allocate the moon) while
        // still admitting any chunk of a file this size; chunk CRCs are checked before any of
        // a chunk's messages is yielded.
        let limit = usize::try_from(len).unwrap_or(usize::MAX).max(256 << 20);
        let reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_record_length_limit(limit)
                .with_prevalidate_chunk_crcs(true),
        );
        let mut this = Self {
            path: path.to_owned(),
            file,
            reader,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            data: Vec::new(),
            seen_footer: false,
            status: ReadStatus::Reading,
        };
        loop {
            match this.reader.next_event() {
                Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                    let read = this.file.read(this.reader.insert(n)).map_err(read_err)?;
                    this.reader.notify_read(read);
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    match mcap::parse_record(opcode, data) {
                        Ok(McapRecord::Header(_)) => return Ok(this),
                        Ok(_) => {}
                        Err(source) => return Err(this.not_mcap(source)),
                    }
                }
                Some(Err(source)) => return Err(this.not_mcap(source)),
                None => return Err(this.not_mcap(mcap::McapError::BadMagic)),
            }
        }
    }

    fn not_mcap(&self, source: mcap::McapError) -> LogError {
        LogError::NotMcap {
            path: self.path.clone(),
            source,
        }
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How far the file was read: [`ReadStatus::Reading`] until
    /// [`next_entry`](Self::next_entry) has returned `None`.
    pub fn status(&self) -> &ReadStatus {
        &self.status
    }

    /// `Ok` if the file was read to its footer; [`LogError::Truncated`] otherwise (also
    /// before the end was reached).
    pub fn require_complete(&self) -> Result<(), LogError> {
        match &self.status {
            ReadStatus::Complete => Ok(()),
            ReadStatus::Truncated { reason } => Err(LogError::Truncated {
                path: self.path.clone(),
                reason: reason.clone(),
            }),
            ReadStatus::Reading => Err(LogError::Truncated {
                path: self.path.clone(),
                reason: "not read to the end".to_owned(),
            }),
        }
    }

    /// The messages of `T`'s topic, decoded as `T`.
    pub fn topic<T: TopicMessage + DeserializeOwned>(self) -> Topic<T> {
        Topic {
            reader: self,
            _message: PhantomData,
        }
    }

    /// The next message or metadata record; `None` at the end of the readable part (see
    /// [`status`](Self::status)). An error reading the file ends the stream.
    pub fn next_entry(&mut self) -> Option<Result<Entry<'_>, LogError>> {
        if self.status != ReadStatus::Reading {
            return None;
        }
        let pending = loop {
            let record = match self.reader.next_event() {
                Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                    match self.file.read(self.reader.insert(n)) {
                        Ok(read) => self.reader.notify_read(read),
                        Err(source) => {
                            self.status = ReadStatus::Truncated {
                                reason: source.to_string(),
                            };
                            return Some(Err(LogError::Read {
                                path: self.path.clone(),
                                source,
                            }));
                        }
                    }
                    continue;
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    mcap::parse_record(opcode, data)
                }
                Some(Err(e)) => Err(e),
                None => {
                    self.status = if self.seen_footer {
                        ReadStatus::Complete
                    } else {
                        ReadStatus::Truncated {
                            reason: "no footer".to_owned(),
                        }
                    };
                    return None;
                }
            };
            match record {
                Ok(McapRecord::Schema { header, .. }) => {
                    self.schemas
                        .insert(header.id, (header.name, header.encoding));
                }
                Ok(McapRecord::Channel(ch)) => {
                    let schema = self.schemas.get(&ch.schema_id);
                    self.channels.insert(
                        ch.id,
                        ChannelInfo {
                            id: ch.id,
                            topic: ch.topic,
                            message_encoding: ch.message_encoding,
                            schema_name: schema.map(|s| s.0.clone()),
                            schema_encoding: schema.map(|s| s.1.clone()),
                        },
                    );
                }
                Ok(McapRecord::Message { header, data }) => {
                    self.data.clear();
                    self.data.extend_from_slice(&data);
                    break Pending::Message(header);
                }
                Ok(McapRecord::Metadata(m)) => {
                    break Pending::Metadata(Metadata {
                        name: m.name,
                        metadata: m.metadata,
                    });
                }
                Ok(McapRecord::Footer(_)) => self.seen_footer = true,
                Ok(_) => {}
                Err(e) => {
                    self.status = ReadStatus::Truncated {
                        reason: e.to_string(),
                    };
                    return None;
                }
            }
        };
        Some(Ok(match pending {
            Pending::Message(header) => {
                let channel =
                    self.channels
                        .entry(header.channel_id)
                        .or_insert_with(|| ChannelInfo {
                            id: header.channel_id,
                            topic: format!("<channel {}>", header.channel_id),
                            message_encoding: String::new(),
                            schema_name: None,
                            schema_encoding: None,
                        });
                Entry::Message(Message {
                    channel,
                    sequence: header.sequence,
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    data: &self.data,
                })
            }
            Pending::Metadata(m) => Entry::Metadata(m),
        }))
    }
}

impl std::fmt::Debug for LogReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogReader")
            .field("path", &self.path)
            .field("status", &self.status)
            .finish_non_exhaustive()
    }
}

/// A message of a topic with its MCAP log time.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// The decoded message.
    pub message: T,
}

/// The messages of one topic decoded as its schema type `T`, in file order.
///
/// Ends at the end of the readable part of the file; [`status`](Self::status) and
/// [`require_complete`](Self::require_complete) then tell whether that was the footer.
#[derive(Debug)]
pub struct Topic<T> {
    reader: LogReader,
    _message: PhantomData<fn() -> T>,
}

impl<T> Topic<T> {
    /// How far the file was read.
    pub fn status(&self) -> &ReadStatus {
        self.reader.status()
    }

    /// `Ok` if the file was read to its footer ([`LogReader::require_complete`]).
    pub fn require_complete(&self) -> Result<(), LogError> {
        self.reader.require_complete()
    }
}

impl<T: TopicMessage + DeserializeOwned> Iterator for Topic<T> {
    type Item = Result<Stamped<T>, LogError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let decoded = match self.reader.next_entry()? {
                Err(e) => return Some(Err(e)),
                Ok(Entry::Message(m)) if m.channel.topic == T::TOPIC => {
                    m.decode::<T>().map(|message| Stamped {
                        log_time_ns: m.log_time_ns,
                        message,
                    })
                }
                Ok(_) => continue,
            };
            return Some(decoded.map_err(|source| LogError::Decode {
                path: self.reader.path.clone(),
                topic: T::TOPIC,
                source,
            }));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::{LogOptions, LogWriter, LoopTiming, Record, ShellMeasured};

    fn timing(i: u64) -> LoopTiming {
        LoopTiming {
            tick: i,
            lateness_ns: i as i64,
            work_ns: 2 * i,
            overruns: 0,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("precess-read-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn write(path: &Path, n: u64) -> Vec<u8> {
        let options = LogOptions {
            chunk_size: 4 * 1024,
            ..LogOptions::default()
        }
        .with_config("a = 1\n", "{\"a\":1}");
        let (writer, tx) = LogWriter::create(path, options).unwrap();
        for i in 0..n {
            assert!(tx.send(Record::loop_timing(i * 1000, timing(i))));
            let m = ShellMeasured {
                t_s: i as f64,
                theta_rad: 0.5,
                phi_rad: 0.25,
                w_a_m: 1e-3,
            };
            assert!(tx.send(Record::shell_measured(i * 1000, m)));
        }
        writer.finish().unwrap();
        std::fs::read(path).unwrap()
    }

    #[test]
    fn typed_topic_of_a_finished_file() {
        let dir = scratch("finished");
        let path = dir.join("run.mcap");
        write(&path, 300);
        let mut t = topic::<LoopTiming>(&path).unwrap();
        let got: Vec<_> = t.by_ref().map(Result::unwrap).collect();
        assert_eq!(got.len(), 300);
        assert_eq!(got[7].message, timing(7));
        assert_eq!(got[7].log_time_ns, 7000);
        assert_eq!(t.status(), &ReadStatus::Complete);
        t.require_complete().unwrap();

        let mut r = open(&path).unwrap();
        let (mut metadata, mut measured) = (Vec::new(), 0);
        while let Some(e) = r.next_entry() {
            match e.unwrap() {
                Entry::Metadata(m) => metadata.push(m),
                Entry::Message(m) if m.channel.topic == "/shell/measured" => {
                    assert_eq!(m.channel.message_encoding, "json");
                    assert_eq!(m.channel.schema_encoding.as_deref(), Some("jsonschema"));
                    assert_eq!(
                        m.channel.schema_name.as_deref(),
                        Some("precess.ShellMeasured")
                    );
                    assert_eq!(m.sequence, measured);
                    let v: serde_json::Value = m.decode().unwrap();
                    assert_eq!(v["theta_rad"], 0.5);
                    measured += 1;
                }
                Entry::Message(_) => {}
            }
        }
        assert_eq!(measured, 300);
        assert_eq!(metadata.len(), 1);
        assert_eq!(metadata[0].name, "config");
        assert_eq!(metadata[0].metadata["json"], "{\"a\":1}");
        assert!(r.next_entry().is_none(), "stays at the end");
    }

    #[test]
    fn cut_file_yields_its_complete_chunks_then_says_truncated() {
        let dir = scratch("cut");
        let path = dir.join("run.mcap");
        let bytes = write(&path, 2000);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let chunks = &summary.chunk_indexes;
        assert!(chunks.len() > 4);
        // Cut inside the third chunk: exactly the timings of the first two are read.
        let third = &chunks[2];
        let cut = (third.chunk_start_offset + third.chunk_length / 2) as usize;
        let expected: usize = chunks[..2]
            .iter()
            .map(|idx| {
                summary
                    .stream_chunk(&bytes, idx)
                    .unwrap()
                    .filter(|m| m.as_ref().unwrap().channel.topic == "/loop/timing")
                    .count()
            })
            .sum();
        let cut_path = dir.join("cut.mcap");
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let mut t = topic::<LoopTiming>(&cut_path).unwrap();
        let got: Vec<_> = t.by_ref().map(Result::unwrap).collect();
        assert_eq!(got.len(), expected);
        assert!(matches!(t.status(), ReadStatus::Truncated { .. }));
        let err = t.require_complete().unwrap_err();
        assert!(err.to_string().contains("cut.mcap"), "{err}");

        std::fs::write(&cut_path, &bytes[..5]).unwrap();
        assert!(matches!(
            open(&cut_path).unwrap_err(),
            LogError::NotMcap { .. }
        ));
        assert!(matches!(
            open(&dir.join("missing.mcap")).unwrap_err(),
            LogError::Read { .. }
        ));
    }
}
