//! The MCAP file of a run log, written record by record: the log's hot path without the
//! general-purpose writer's per-message overhead.
//!
//! The `mcap` crate's `Writer` streams every message through a CRC hasher and zstd's
//! streaming API in five or six small writes (opcode, length, header fields, data), looks
//! its channel up in two maps and keeps the index in a `BTreeMap` of `Vec`s: about a third of
//! the writer thread's time for this log's ~250-byte JSON messages (profile in
//! docs/running.md). Here a message is appended to the open chunk's buffer as it is
//! serialised (the JSON is encoded in place, after its record header), its index entry to a
//! `Vec` per channel, and a chunk is compressed by one zstd call and checksummed in one pass
//! when it is closed.
//!
//! The file is what the `mcap` crate writes with the options this log used (zstd chunks with
//! message indexes, schemas and channels repeated in the summary, statistics, chunk,
//! attachment and metadata indexes, summary offsets, all CRCs): the crate's reader, python's
//! `mcap` and Foxglove's indexed reader read it (tests in `tests/it/log_roundtrip.rs`).
//! Like the crate's writer, it refuses further writes after a failed one.

use std::io::{self, Write};

use mcap::records::op;

/// The MCAP magic, at both ends of the file.
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Per-message record header in a chunk: opcode, length, channel id, sequence, log time and
/// publish time.
const MESSAGE_HEADER_BYTES: usize = 1 + 8 + 2 + 4 + 8 + 8;

/// Options of an [`McapFile`].
#[derive(Debug, Clone)]
pub(crate) struct McapFileOptions {
    /// Close a chunk once its uncompressed records exceed this many bytes.
    pub chunk_size: usize,
    /// zstd level of the chunks (1: zstd's fastest regular level).
    pub zstd_level: i32,
    /// zstd worker threads per chunk (0: compress on the calling thread). With n > 0 a chunk
    /// is cut into jobs of 512 KiB (zstd's smallest) compressed in parallel; the frame is
    /// an ordinary zstd frame either way.
    pub compression_threads: u32,
    /// `library` field of the header.
    pub library: String,
}

/// One channel's message index entries in the open chunk.
#[derive(Debug, Default)]
struct ChannelIndex {
    /// (log time, offset of the record in the uncompressed chunk).
    entries: Vec<(u64, u64)>,
    /// Messages on this channel in the whole file.
    total: u64,
    registered: bool,
}

struct Schema {
    id: u16,
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Channel {
    id: u16,
    schema_id: u16,
    topic: String,
    message_encoding: String,
}

/// A written chunk, for its chunk index in the summary.
struct ChunkIndex {
    start_time: u64,
    end_time: u64,
    offset: u64,
    length: u64,
    /// (channel id, offset of its message index record).
    message_index_offsets: Vec<(u16, u64)>,
    message_index_length: u64,
    compressed_size: u64,
    uncompressed_size: u64,
}

/// A metadata or attachment index entry.
enum IndexEntry {
    Metadata {
        offset: u64,
        length: u64,
        name: String,
    },
    Attachment {
        offset: u64,
        length: u64,
        log_time: u64,
        create_time: u64,
        data_size: u64,
        name: String,
        media_type: String,
    },
}

/// The sink with its position and the running CRC of everything written (the data section
/// CRC while the data section is written, the summary CRC after).
struct Sink<W> {
    inner: W,
    position: u64,
    crc: crc32fast::Hasher,
}

impl<W: Write> Sink<W> {
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.inner.write_all(bytes)?;
        self.crc.update(bytes);
        self.position += bytes.len() as u64;
        Ok(())
    }
}

/// An MCAP file being written (see the module documentation).
pub(crate) struct McapFile<W: Write> {
    sink: Option<Sink<W>>,
    options: McapFileOptions,
    /// The open chunk's uncompressed records.
    chunk: Vec<u8>,
    /// Log-time bounds of the open chunk (None: no message yet).
    chunk_bounds: Option<(u64, u64)>,
    /// Index entries per channel id.
    channels_index: Vec<ChannelIndex>,
    /// The compressed chunk, reused.
    compressed: Vec<u8>,
    zstd: zstd::bulk::Compressor<'static>,
    /// Scratch buffer for the other records, reused.
    record: Vec<u8>,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    chunk_indexes: Vec<ChunkIndex>,
    indexes: Vec<IndexEntry>,
    bounds: Option<(u64, u64)>,
    message_count: u64,
    metadata_count: u32,
    attachment_count: u32,
    stats: McapFileStats,
    failed: bool,
}

/// Byte counts of a written file.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct McapFileStats {
    /// Uncompressed record bytes of every chunk.
    pub uncompressed_bytes: u64,
    /// Message index bytes after the chunks.
    pub message_index_bytes: u64,
}

fn put_str(buf: &mut Vec<u8>, s: &str) {
    buf.extend_from_slice(&(s.len() as u32).to_le_bytes());
    buf.extend_from_slice(s.as_bytes());
}

fn put_u64(buf: &mut Vec<u8>, v: u64) {
    buf.extend_from_slice(&v.to_le_bytes());
}

fn put_u32(buf: &mut Vec<u8>, v: u32) {
    buf.extend_from_slice(&v.to_le_bytes());
}

fn put_u16(buf: &mut Vec<u8>, v: u16) {
    buf.extend_from_slice(&v.to_le_bytes());
}

/// Starts a record in `buf` (cleared): opcode and a length to be set by [`end_record`].
fn begin_record(buf: &mut Vec<u8>, opcode: u8) {
    buf.clear();
    buf.push(opcode);
    put_u64(buf, 0);
}

fn end_record(buf: &mut [u8]) {
    let len = (buf.len() - 9) as u64;
    buf[1..9].copy_from_slice(&len.to_le_bytes());
}

/// A map<string, string> as MCAP writes it: its byte length, then key and value strings.
fn put_string_map<'a>(buf: &mut Vec<u8>, entries: impl Iterator<Item = (&'a str, &'a str)>) {
    let at = buf.len();
    put_u32(buf, 0);
    for (k, v) in entries {
        put_str(buf, k);
        put_str(buf, v);
    }
    let len = (buf.len() - at - 4) as u32;
    buf[at..at + 4].copy_from_slice(&len.to_le_bytes());
}

impl<W: Write> McapFile<W> {
    /// Writes the magic and the header record.
    /// The sink must be empty (offsets count from its start).
    pub(crate) fn create(inner: W, options: McapFileOptions) -> io::Result<Self> {
        let position = 0;
        let mut zstd = zstd::bulk::Compressor::new(options.zstd_level)?;
        if options.compression_threads > 0 {
            use zstd::zstd_safe::CParameter;
            zstd.set_parameter(CParameter::NbWorkers(options.compression_threads))?;
            zstd.set_parameter(CParameter::JobSize(512 * 1024))?;
        }
        let mut file = Self {
            sink: Some(Sink {
                inner,
                position,
                crc: crc32fast::Hasher::new(),
            }),
            chunk: Vec::with_capacity(options.chunk_size + 64 * 1024),
            compressed: Vec::new(),
            zstd,
            options,
            chunk_bounds: None,
            // Index by channel id; ids start at 1, as the `mcap` crate numbers them.
            channels_index: vec![ChannelIndex::default()],
            record: Vec::with_capacity(4096),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk_indexes: Vec::new(),
            indexes: Vec::new(),
            bounds: None,
            message_count: 0,
            metadata_count: 0,
            attachment_count: 0,
            stats: McapFileStats::default(),
            failed: false,
        };
        file.raw(MAGIC)?;
        let mut rec = std::mem::take(&mut file.record);
        begin_record(&mut rec, op::HEADER);
        put_str(&mut rec, "");
        put_str(&mut rec, &file.options.library);
        end_record(&mut rec);
        let written = file.raw(&rec);
        file.record = rec;
        written?;
        Ok(file)
    }

    fn sink(&mut self) -> io::Result<&mut Sink<W>> {
        match (&mut self.sink, self.failed) {
            (Some(s), false) => Ok(s),
            _ => Err(io::Error::other(
                "the MCAP file refuses writes after a failed one",
            )),
        }
    }

    /// Writes bytes outside any chunk; a failure makes the file refuse further writes.
    fn raw(&mut self, bytes: &[u8]) -> io::Result<()> {
        let result = self.sink()?.write_all(bytes);
        if result.is_err() {
            self.failed = true;
        }
        result
    }

    fn position(&self) -> u64 {
        self.sink.as_ref().map_or(0, |s| s.position)
    }

    /// Writes the record built in `self.record` and returns its offset. The caller closed
    /// the open chunk first (closing it uses the same scratch buffer).
    fn write_scratch_record(&mut self) -> io::Result<u64> {
        debug_assert!(self.chunk.is_empty());
        let offset = self.position();
        let rec = std::mem::take(&mut self.record);
        let written = self.raw(&rec);
        self.record = rec;
        written.map(|()| offset)
    }

    fn schema_record(buf: &mut Vec<u8>, s: &Schema) {
        begin_record(buf, op::SCHEMA);
        put_u16(buf, s.id);
        put_str(buf, &s.name);
        put_str(buf, &s.encoding);
        put_u32(buf, s.data.len() as u32);
        buf.extend_from_slice(&s.data);
        end_record(buf);
    }

    fn channel_record(buf: &mut Vec<u8>, c: &Channel) {
        begin_record(buf, op::CHANNEL);
        put_u16(buf, c.id);
        put_u16(buf, c.schema_id);
        put_str(buf, &c.topic);
        put_str(buf, &c.message_encoding);
        put_string_map(buf, std::iter::empty());
        end_record(buf);
    }

    /// Adds a schema (ids from 1) and writes its record; returns its id.
    pub(crate) fn add_schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> io::Result<u16> {
        self.close_chunk()?;
        let id = self.schemas.len() as u16 + 1;
        let schema = Schema {
            id,
            name: name.to_owned(),
            encoding: encoding.to_owned(),
            data: data.to_vec(),
        };
        Self::schema_record(&mut self.record, &schema);
        self.schemas.push(schema);
        self.write_scratch_record()?;
        Ok(id)
    }

    /// Adds a channel (ids from 1, no metadata) and writes its record; returns its id.
    pub(crate) fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
    ) -> io::Result<u16> {
        self.close_chunk()?;
        let id = self.channels.len() as u16 + 1;
        let channel = Channel {
            id,
            schema_id,
            topic: topic.to_owned(),
            message_encoding: message_encoding.to_owned(),
        };
        Self::channel_record(&mut self.record, &channel);
        self.channels.push(channel);
        self.channels_index.push(ChannelIndex {
            registered: true,
            ..ChannelIndex::default()
        });
        self.write_scratch_record()?;
        Ok(id)
    }

    /// Writes a metadata record (closing the open chunk first).
    pub(crate) fn write_metadata<'a>(
        &mut self,
        name: &str,
        entries: impl Iterator<Item = (&'a str, &'a str)>,
    ) -> io::Result<()> {
        self.close_chunk()?;
        let mut rec = std::mem::take(&mut self.record);
        begin_record(&mut rec, op::METADATA);
        put_str(&mut rec, name);
        put_string_map(&mut rec, entries);
        end_record(&mut rec);
        let length = rec.len() as u64;
        self.record = rec;
        let offset = self.write_scratch_record()?;
        self.metadata_count += 1;
        self.indexes.push(IndexEntry::Metadata {
            offset,
            length,
            name: name.to_owned(),
        });
        Ok(())
    }

    /// Writes an attachment record (closing the open chunk first).
    pub(crate) fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        create_time: u64,
        data: &[u8],
    ) -> io::Result<()> {
        self.close_chunk()?;
        let mut rec = std::mem::take(&mut self.record);
        begin_record(&mut rec, op::ATTACHMENT);
        put_u64(&mut rec, log_time);
        put_u64(&mut rec, create_time);
        put_str(&mut rec, name);
        put_str(&mut rec, media_type);
        put_u64(&mut rec, data.len() as u64);
        rec.extend_from_slice(data);
        let crc = crc32fast::hash(&rec[9..]);
        put_u32(&mut rec, crc);
        end_record(&mut rec);
        let length = rec.len() as u64;
        self.record = rec;
        let offset = self.write_scratch_record()?;
        self.attachment_count += 1;
        self.indexes.push(IndexEntry::Attachment {
            offset,
            length,
            log_time,
            create_time,
            data_size: data.len() as u64,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
        });
        Ok(())
    }

    /// Appends a message to the open chunk: `encode` writes the payload at the end of the
    /// buffer it is given (and nothing else). Returns the payload as written (for the live
    /// view). The chunk is closed first if it is over the target size.
    pub(crate) fn write_message<E>(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<Result<&[u8], E>, io::Error> {
        if self.failed || self.sink.is_none() {
            return Err(io::Error::other(
                "the MCAP file refuses writes after a failed one",
            ));
        }
        let registered = self
            .channels_index
            .get(usize::from(channel_id))
            .is_some_and(|c| c.registered);
        if !registered {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("message on unknown channel {channel_id}"),
            ));
        }
        if self.chunk.len() > self.options.chunk_size {
            self.close_chunk()?;
        }
        let start = self.chunk.len();
        let mut header = [0u8; MESSAGE_HEADER_BYTES];
        header[0] = op::MESSAGE;
        header[9..11].copy_from_slice(&channel_id.to_le_bytes());
        header[11..15].copy_from_slice(&sequence.to_le_bytes());
        header[15..23].copy_from_slice(&log_time.to_le_bytes());
        header[23..31].copy_from_slice(&log_time.to_le_bytes());
        self.chunk.extend_from_slice(&header);
        if let Err(e) = encode(&mut self.chunk) {
            self.chunk.truncate(start);
            return Ok(Err(e));
        }
        let len = (self.chunk.len() - start - 9) as u64;
        self.chunk[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
        let index = &mut self.channels_index[usize::from(channel_id)];
        index.entries.push((log_time, start as u64));
        index.total += 1;
        self.message_count += 1;
        self.chunk_bounds = Some(match self.chunk_bounds {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
        self.bounds = Some(match self.bounds {
            None => (log_time, log_time),
            Some((a, b)) => (a.min(log_time), b.max(log_time)),
        });
        Ok(Ok(&self.chunk[start + MESSAGE_HEADER_BYTES..]))
    }

    /// Compresses and writes the open chunk and its message indexes (nothing if empty).
    fn close_chunk(&mut self) -> io::Result<()> {
        if self.chunk.is_empty() {
            return Ok(());
        }
        let result = self.write_chunk();
        // The chunk is gone either way: after a failure the file refuses writes.
        self.chunk.clear();
        self.chunk_bounds = None;
        for c in &mut self.channels_index {
            c.entries.clear();
        }
        if result.is_err() {
            self.failed = true;
        }
        result
    }

    fn write_chunk(&mut self) -> io::Result<()> {
        let bound = zstd::zstd_safe::compress_bound(self.chunk.len());
        self.compressed.clear();
        self.compressed.reserve(bound);
        let n = self
            .zstd
            .compress_to_buffer(&self.chunk[..], &mut self.compressed)?;
        debug_assert_eq!(n, self.compressed.len());
        let (start_time, end_time) = self.chunk_bounds.unwrap_or((0, 0));
        let uncompressed_crc = crc32fast::hash(&self.chunk);
        let offset = self.position();
        let mut rec = std::mem::take(&mut self.record);
        rec.clear();
        rec.push(op::CHUNK);
        let record_len = 8 + 8 + 8 + 4 + (4 + 4) + 8 + self.compressed.len() as u64;
        put_u64(&mut rec, record_len);
        put_u64(&mut rec, start_time);
        put_u64(&mut rec, end_time);
        put_u64(&mut rec, self.chunk.len() as u64);
        put_u32(&mut rec, uncompressed_crc);
        put_str(&mut rec, "zstd");
        put_u64(&mut rec, self.compressed.len() as u64);
        let mut written = self.raw(&rec);
        if written.is_ok() {
            let compressed = std::mem::take(&mut self.compressed);
            written = self.raw(&compressed);
            self.compressed = compressed;
        }
        let length = self.position() - offset;
        // Message indexes, by channel id.
        let index_start = self.position();
        let mut message_index_offsets = Vec::new();
        if written.is_ok() {
            for (id, c) in self.channels_index.iter().enumerate() {
                if c.entries.is_empty() {
                    continue;
                }
                message_index_offsets.push((id as u16, self.position()));
                rec.clear();
                rec.push(op::MESSAGE_INDEX);
                put_u64(&mut rec, 2 + 4 + 16 * c.entries.len() as u64);
                put_u16(&mut rec, id as u16);
                put_u32(&mut rec, 16 * c.entries.len() as u32);
                for &(t, o) in &c.entries {
                    put_u64(&mut rec, t);
                    put_u64(&mut rec, o);
                }
                written = self.sink.as_mut().map_or(Ok(()), |s| s.write_all(&rec));
                if written.is_err() {
                    break;
                }
            }
        }
        self.record = rec;
        written?;
        self.stats.uncompressed_bytes += self.chunk.len() as u64;
        self.stats.message_index_bytes += self.position() - index_start;
        self.chunk_indexes.push(ChunkIndex {
            start_time,
            end_time,
            offset,
            length,
            message_index_offsets,
            message_index_length: self.position() - index_start,
            compressed_size: self.compressed.len() as u64,
            uncompressed_size: self.chunk.len() as u64,
        });
        Ok(())
    }

    /// Closes the open chunk and flushes the sink, so a reader sees every message so far.
    pub(crate) fn flush(&mut self) -> io::Result<()> {
        self.close_chunk()?;
        let result = self.sink()?.inner.flush();
        if result.is_err() {
            self.failed = true;
        }
        result
    }

    /// Closes the open chunk, writes the data end record, the summary section and the
    /// footer, and flushes. Further writes are refused.
    pub(crate) fn finish(&mut self) -> io::Result<()> {
        self.close_chunk()?;
        let result = self.write_summary();
        self.failed = true;
        result
    }

    fn write_summary(&mut self) -> io::Result<()> {
        let data_crc = self.sink()?.crc.clone().finalize();
        let mut rec = std::mem::take(&mut self.record);
        begin_record(&mut rec, op::DATA_END);
        put_u32(&mut rec, data_crc);
        end_record(&mut rec);
        self.raw(&rec)?;
        // The summary section's CRC starts here.
        self.sink()?.crc = crc32fast::Hasher::new();
        let summary_start = self.position();
        let groups = [
            (op::SCHEMA, self.schema_group(&mut rec)),
            (op::CHANNEL, self.channel_group(&mut rec)),
            (op::STATISTICS, self.statistics_group(&mut rec)),
            (op::CHUNK_INDEX, self.chunk_index_group(&mut rec)),
            (op::ATTACHMENT_INDEX, self.attachment_index_group(&mut rec)),
            (op::METADATA_INDEX, self.metadata_index_group(&mut rec)),
        ];
        let mut offsets = Vec::new();
        for (opcode, recs) in groups.iter().filter(|(_, r)| !r.is_empty()) {
            offsets.push((*opcode, self.position(), recs.len() as u64));
            self.raw(recs)?;
        }
        let summary_offset_start = self.position();
        let mut all = Vec::new();
        for (opcode, start, length) in offsets {
            begin_record(&mut rec, op::SUMMARY_OFFSET);
            rec.push(opcode);
            put_u64(&mut rec, start);
            put_u64(&mut rec, length);
            end_record(&mut rec);
            all.extend_from_slice(&rec);
        }
        self.raw(&all)?;
        // Footer: its CRC covers the summary section and the footer up to the CRC itself.
        rec.clear();
        rec.push(op::FOOTER);
        put_u64(&mut rec, 8 + 8 + 4);
        put_u64(&mut rec, summary_start);
        put_u64(&mut rec, summary_offset_start);
        self.raw(&rec)?;
        let summary_crc = self.sink()?.crc.clone().finalize();
        self.raw(&summary_crc.to_le_bytes())?;
        self.raw(MAGIC)?;
        self.record = rec;
        let result = self.sink()?.inner.flush();
        if result.is_err() {
            self.failed = true;
        }
        result
    }

    /// The summary's schema records, concatenated (`rec`: scratch).
    fn schema_group(&self, rec: &mut Vec<u8>) -> Vec<u8> {
        let mut all = Vec::new();
        for s in &self.schemas {
            Self::schema_record(rec, s);
            all.extend_from_slice(rec);
        }
        all
    }

    /// The summary's channel records.
    fn channel_group(&self, rec: &mut Vec<u8>) -> Vec<u8> {
        let mut all = Vec::new();
        for c in &self.channels {
            Self::channel_record(rec, c);
            all.extend_from_slice(rec);
        }
        all
    }

    /// The statistics record.
    fn statistics_group(&self, rec: &mut Vec<u8>) -> Vec<u8> {
        begin_record(rec, op::STATISTICS);
        put_u64(rec, self.message_count);
        put_u16(rec, self.schemas.len() as u16);
        put_u32(rec, self.channels.len() as u32);
        put_u32(rec, self.attachment_count);
        put_u32(rec, self.metadata_count);
        put_u32(rec, self.chunk_indexes.len() as u32);
        let (start, end) = self.bounds.unwrap_or((0, 0));
        put_u64(rec, start);
        put_u64(rec, end);
        let counts: Vec<(u16, u64)> = self
            .channels_index
            .iter()
            .enumerate()
            .filter(|(_, c)| c.total > 0)
            .map(|(id, c)| (id as u16, c.total))
            .collect();
        put_u32(rec, (counts.len() * 10) as u32);
        for (id, n) in counts {
            put_u16(rec, id);
            put_u64(rec, n);
        }
        end_record(rec);
        rec.clone()
    }

    /// The chunk index records.
    fn chunk_index_group(&self, rec: &mut Vec<u8>) -> Vec<u8> {
        let mut all = Vec::new();
        for ci in &self.chunk_indexes {
            begin_record(rec, op::CHUNK_INDEX);
            put_u64(rec, ci.start_time);
            put_u64(rec, ci.end_time);
            put_u64(rec, ci.offset);
            put_u64(rec, ci.length);
            put_u32(rec, (ci.message_index_offsets.len() * 10) as u32);
            for &(id, o) in &ci.message_index_offsets {
                put_u16(rec, id);
                put_u64(rec, o);
            }
            put_u64(rec, ci.message_index_length);
            put_str(rec, "zstd");
            put_u64(rec, ci.compressed_size);
            put_u64(rec, ci.uncompressed_size);
            end_record(rec);
            all.extend_from_slice(rec);
        }
        all
    }

    /// The attachment index records.
    fn attachment_index_group(&self, rec: &mut Vec<u8>) -> Vec<u8> {
        let mut all = Vec::new();
        for entry in &self.indexes {
            if let IndexEntry::Attachment {
                offset,
                length,
                log_time,
                create_time,
                data_size,
                name,
                media_type,
            } = entry
            {
                begin_record(rec, op::ATTACHMENT_INDEX);
                put_u64(rec, *offset);
                put_u64(rec, *length);
                put_u64(rec, *log_time);
                put_u64(rec, *create_time);
                put_u64(rec, *data_size);
                put_str(rec, name);
                put_str(rec, media_type);
                end_record(rec);
                all.extend_from_slice(rec);
            }
        }
        all
    }

    /// The metadata index records.
    fn metadata_index_group(&self, rec: &mut Vec<u8>) -> Vec<u8> {
        let mut all = Vec::new();
        for entry in &self.indexes {
            if let IndexEntry::Metadata {
                offset,
                length,
                name,
            } = entry
            {
                begin_record(rec, op::METADATA_INDEX);
                put_u64(rec, *offset);
                put_u64(rec, *length);
                put_str(rec, name);
                end_record(rec);
                all.extend_from_slice(rec);
            }
        }
        all
    }

    /// Byte counts so far.
    pub(crate) fn stats(&self) -> McapFileStats {
        self.stats
    }

    /// The sink, once the file is finished (or abandoned).
    pub(crate) fn into_inner(mut self) -> W {
        self.failed = true;
        let sink = self.sink.take().expect("the sink is only taken here");
        sink.inner
    }
}

/// Best effort, like the `mcap` crate's writer: a file dropped unfinished (an early error
/// return) is finished; errors are lost, so callers finish explicitly.
impl<W: Write> Drop for McapFile<W> {
    fn drop(&mut self) {
        if !self.failed && self.sink.is_some() {
            let _ = self.finish();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(chunk_size: usize, threads: u32) -> McapFileOptions {
        McapFileOptions {
            chunk_size,
            zstd_level: 1,
            compression_threads: threads,
            library: "test".into(),
        }
    }

    /// A file with everything this log writes: schemas, channels, the config metadata and
    /// attachments at the start, messages over many chunks, metadata and a flush in the
    /// middle, messages after them.
    /// (channel id, sequence, log time, data) of a message.
    type Sent = (u16, u32, u64, Vec<u8>);

    fn sample(threads: u32) -> (Vec<u8>, Vec<Sent>) {
        let mut f = McapFile::create(Vec::new(), options(4096, threads)).unwrap();
        let s1 = f
            .add_schema("a.A", "jsonschema", br#"{"type":"object"}"#)
            .unwrap();
        let s2 = f.add_schema("b.B", "jsonschema", b"{}").unwrap();
        let c1 = f.add_channel(s1, "/a", "json").unwrap();
        let c2 = f.add_channel(s2, "/b", "json").unwrap();
        let _unused = f.add_channel(s2, "/never", "json").unwrap();
        f.write_metadata("config", [("toml", "x = 1"), ("json", "{}")].into_iter())
            .unwrap();
        f.attach("cfg.toml", "application/toml", 0, 0, b"x = 1\n")
            .unwrap();
        let mut sent = Vec::new();
        for i in 0..2000u32 {
            let (ch, data) = if i % 3 == 0 {
                (c2, format!("{{\"i\":{i}}}"))
            } else {
                (
                    c1,
                    format!("{{\"t_s\":{},\"v\":[{},{}]}}", i, i * 7, i % 13),
                )
            };
            let t = u64::from(i) * 1_000_000;
            let payload = f
                .write_message(ch, i, t, |b| {
                    b.extend_from_slice(data.as_bytes());
                    Ok::<(), ()>(())
                })
                .unwrap()
                .unwrap();
            assert_eq!(payload, data.as_bytes());
            sent.push((ch, i, t, data.into_bytes()));
            if i == 1000 {
                f.write_metadata("run", [("host", "h")].into_iter())
                    .unwrap();
                f.flush().unwrap();
            }
        }
        // An encoder error leaves nothing behind.
        assert_eq!(
            f.write_message(c1, 0, 0, |b| {
                b.extend_from_slice(b"partial");
                Err("no")
            })
            .unwrap(),
            Err("no")
        );
        assert!(f.write_message(99, 0, 0, |_| Ok::<(), ()>(())).is_err());
        f.finish().unwrap();
        assert!(f.write_message(c1, 0, 0, |_| Ok::<(), ()>(())).is_err());
        (f.into_inner(), sent)
    }

    #[test]
    fn the_mcap_crate_reads_it_streaming_and_indexed() {
        for threads in [0, 2] {
            let (file, sent) = sample(threads);
            // Streaming, every CRC checked.
            let got: Vec<_> = mcap::MessageStream::new(&file)
                .unwrap()
                .map(|m| {
                    let m = m.unwrap();
                    (m.channel.id, m.sequence, m.log_time, m.data.into_owned())
                })
                .collect();
            assert_eq!(got, sent);
            // The summary and its indexes.
            let summary = mcap::Summary::read(&file).unwrap().unwrap();
            let stats = summary.stats.clone().unwrap();
            assert_eq!(stats.message_count, 2000);
            assert_eq!(stats.channel_count, 3);
            assert_eq!(stats.schema_count, 2);
            assert_eq!(stats.metadata_count, 2);
            assert_eq!(stats.attachment_count, 1);
            assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
            assert!(summary.chunk_indexes.len() > 10);
            assert_eq!(stats.channel_message_counts.get(&2), Some(&667));
            assert_eq!(stats.message_end_time, 1999 * 1_000_000);
            let mut indexed = Vec::new();
            for ci in &summary.chunk_indexes {
                let indexes = summary.read_message_indexes(&file, ci).unwrap();
                let mut entries: Vec<_> = indexes.values().flatten().collect();
                entries.sort_by_key(|e| (e.log_time, e.offset));
                for e in entries {
                    let m = summary.seek_message(&file, ci, e).unwrap();
                    assert_eq!(m.log_time, e.log_time);
                    indexed.push((m.channel.id, m.sequence, m.log_time, m.data.into_owned()));
                }
            }
            assert_eq!(indexed, sent);
            let names: Vec<_> = summary
                .metadata_indexes
                .iter()
                .map(|i| mcap::read::metadata(&file, i).unwrap().name)
                .collect();
            assert_eq!(names, ["config", "run"]);
            let a = mcap::read::attachment(&file, &summary.attachment_indexes[0]).unwrap();
            assert_eq!(
                (a.name.as_str(), &a.data[..]),
                ("cfg.toml", &b"x = 1\n"[..])
            );
        }
    }

    #[test]
    fn a_file_cut_after_a_flush_keeps_every_flushed_message() {
        let (file, sent) = sample(0);
        // Cut in the middle: a streaming reader recovers every closed chunk before the cut.
        let cut = &file[..file.len() / 2];
        let got = mcap::MessageStream::new(cut)
            .unwrap()
            .take_while(|m| m.is_ok())
            .count();
        assert!(got > 500 && got < sent.len(), "{got}");
    }
}
