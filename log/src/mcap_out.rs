//! A small MCAP writer made for the recorder's load: many small messages on a few
//! channels, a chunk closed every few tens of milliseconds of simulated time.
//!
//! Why not the `mcap` crate's writer: it streams every record of a chunk through the
//! compressor a few bytes at a time (a compressor call, a CRC update and a bounds
//! computation per field), which cost three times the compression itself. Here a chunk's
//! records are appended to a plain buffer (one `Vec` push per field, nothing else) and the
//! whole chunk is compressed in one call when it closes (`scripts/log-cost.py --cpu`: a
//! writer thread with the `mcap` crate's writer took over twice the logged command's CPU
//! time, see `log/writer.rs`). The records and their layout are
//! those of the MCAP specification (<https://mcap.dev/spec>); the `mcap` crate's reader
//! reads every file this writes (see the tests in `log::tests`), and the summary section
//! (schemas, channels, statistics, chunk, attachment and metadata indexes, summary offsets)
//! is what Foxglove's indexed reader looks for.
//!
//! Schemas and channels are written at the top of the data section, before any chunk, so a
//! file cut short keeps them whatever survives of the rest.

use std::collections::BTreeMap;
use std::io::Write;

use mcap::records::op;

use crate::writer::{LogCompression, LogError};

/// The MCAP magic, at both ends of a file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

fn put_u16(b: &mut Vec<u8>, v: u16) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_u64(b: &mut Vec<u8>, v: u64) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_str(b: &mut Vec<u8>, s: &str) {
    put_u32(b, s.len() as u32);
    b.extend_from_slice(s.as_bytes());
}
fn put_map(b: &mut Vec<u8>, map: &BTreeMap<String, String>) {
    let len: usize = map.iter().map(|(k, v)| 8 + k.len() + v.len()).sum();
    put_u32(b, len as u32);
    for (k, v) in map {
        put_str(b, k);
        put_str(b, v);
    }
}

/// Start a record of opcode `op` in `b`; returns where its length goes, for [`end`].
fn begin(b: &mut Vec<u8>, opcode: u8) -> usize {
    b.push(opcode);
    let at = b.len();
    put_u64(b, 0);
    at
}

/// Write the length of the record started at `at`.
fn end(b: &mut [u8], at: usize) {
    let len = (b.len() - at - 8) as u64;
    b[at..at + 8].copy_from_slice(&len.to_le_bytes());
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
    metadata: BTreeMap<String, String>,
}

struct ChunkIndex {
    start_ns: u64,
    end_ns: u64,
    offset: u64,
    length: u64,
    message_index_offsets: Vec<(u16, u64)>,
    message_index_length: u64,
    compressed_size: u64,
    uncompressed_size: u64,
}

struct RecordIndex {
    offset: u64,
    length: u64,
    name: String,
    /// Attachments only: log time, create time, data size, media type.
    attachment: Option<(u64, u64, u64, String)>,
}

/// The MCAP writer. Every record is written whole with one `write_all`, so what reaches the
/// OS is always a sequence of complete records (a file cut short ends inside at most one).
/// Records may be held and handed over together ([`McapOut::hold`]).
pub struct McapOut<W: Write> {
    out: W,
    /// Bytes written so far (held ones included).
    pos: u64,
    /// Hold records up to this many bytes before handing them to `out` (0: hand each one
    /// over as it is made).
    hold: usize,
    /// Records made and not yet handed to `out`, whole.
    held: Vec<u8>,
    compression: LogCompression,
    zstd: Option<zstd::bulk::Compressor<'static>>,
    /// The LZ4 frame header every chunk starts with (empty unless LZ4).
    lz4_header: Vec<u8>,
    /// Records of the open chunk, uncompressed. Without compression they follow a
    /// placeholder for the chunk record's header ([`UNCOMPRESSED_CHUNK_HEADER`] bytes,
    /// filled in when the chunk closes), so that the chunk is written from this buffer
    /// as it stands, with no copy.
    chunk: Vec<u8>,
    /// Where the records start in `chunk` (the header placeholder's length, or 0).
    chunk_base: usize,
    /// Time span of the open chunk's messages.
    chunk_span: Option<(u64, u64)>,
    /// Per channel id: the open chunk's message index entries (log time, offset), as
    /// they are written in the file (16 bytes each).
    index: Vec<Vec<u8>>,
    /// A record being assembled for the file.
    record: Vec<u8>,
    /// Zstandard's output, before it is appended to the chunk record.
    compressed: Vec<u8>,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    chunk_indexes: Vec<ChunkIndex>,
    attachments: Vec<RecordIndex>,
    metadata: Vec<RecordIndex>,
    /// Per channel id: messages written.
    counts: Vec<u64>,
    span: Option<(u64, u64)>,
    finished: bool,
}

impl<W: Write> McapOut<W> {
    /// Write the magic and the header record.
    pub fn new(out: W, library: &str, compression: LogCompression) -> Result<Self, LogError> {
        let zstd = match compression {
            LogCompression::Zstd => Some(zstd::bulk::Compressor::new(0).map_err(io)?),
            _ => None,
        };
        let lz4_header = match compression {
            LogCompression::Lz4 => lz4_frame_header()?,
            _ => Vec::new(),
        };
        let mut w = McapOut {
            out,
            pos: 0,
            hold: 0,
            held: Vec::new(),
            compression,
            zstd,
            lz4_header,
            chunk: Vec::with_capacity(1 << 16),
            chunk_base: 0,
            chunk_span: None,
            index: Vec::new(),
            record: Vec::with_capacity(1 << 16),
            compressed: Vec::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk_indexes: Vec::new(),
            attachments: Vec::new(),
            metadata: Vec::new(),
            counts: Vec::new(),
            span: None,
            finished: false,
        };
        if compression == LogCompression::None {
            w.chunk_base = UNCOMPRESSED_CHUNK_HEADER;
            w.chunk.resize(UNCOMPRESSED_CHUNK_HEADER, 0);
        }
        w.record.extend_from_slice(MAGIC);
        let at = begin(&mut w.record, op::HEADER);
        put_str(&mut w.record, "");
        put_str(&mut w.record, library);
        end(&mut w.record, at);
        w.emit()?;
        Ok(w)
    }

    /// Hold records until `bytes` of them are made, or until [`McapOut::flush`], and hand
    /// them to the writer together; 0 (the default) hands each record over as it is made.
    ///
    /// For a writer that is behind (a dry run's writer process): ext4 takes a log in
    /// 260 kB writes at about half the CPU of its 26 kB chunks one by one (larger writes
    /// get larger page-cache folios; `docs/measurements.md`).
    pub fn hold(&mut self, bytes: usize) {
        self.hold = bytes;
    }

    /// Bytes held, not yet handed to the writer.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// Write the assembled record(s) to the file.
    fn emit(&mut self) -> Result<(), LogError> {
        write_or_hold(&mut self.out, &mut self.held, self.hold, &self.record)?;
        self.pos += self.record.len() as u64;
        self.record.clear();
        Ok(())
    }

    /// Hand every held record to the writer.
    fn release(&mut self) -> Result<(), LogError> {
        write_held(&mut self.out, &mut self.held)
    }

    /// Add a schema; returns its id (from 1: 0 means no schema).
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16, LogError> {
        let id = self.schemas.len() as u16 + 1;
        let s = Schema {
            id,
            name: name.into(),
            encoding: encoding.into(),
            data: data.to_vec(),
        };
        write_schema(&mut self.record, &s);
        self.schemas.push(s);
        self.emit()?;
        Ok(id)
    }

    /// Add a channel; returns its id.
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, LogError> {
        let id = self.channels.len() as u16;
        let c = Channel {
            id,
            schema_id,
            topic: topic.into(),
            message_encoding: message_encoding.into(),
            metadata: metadata.clone(),
        };
        write_channel(&mut self.record, &c);
        self.channels.push(c);
        self.index.push(Vec::new());
        self.counts.push(0);
        self.emit()?;
        Ok(id)
    }

    /// Append a message to the open chunk.
    pub fn write_message(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), LogError> {
        self.write_message_with(channel, sequence, log_time, |b| b.extend_from_slice(data))
    }

    /// Append a message to the open chunk, its data appended to the chunk by `encode`
    /// (straight into the chunk: no intermediate buffer, no copy).
    pub fn write_message_with(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time: u64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), LogError> {
        let c = usize::from(channel);
        if c >= self.channels.len() {
            return Err(LogError::Encode {
                what: "message",
                reason: format!("channel {channel} was never added"),
            });
        }
        let b = &mut self.chunk;
        let start = b.len();
        // The message index entry (log time, offset in the chunk's records), as it goes
        // in the file.
        let mut entry = [0u8; 16];
        entry[..8].copy_from_slice(&log_time.to_le_bytes());
        entry[8..].copy_from_slice(&((start - self.chunk_base) as u64).to_le_bytes());
        self.index[c].extend_from_slice(&entry);
        self.counts[c] += 1;
        // The record's header (opcode, length, channel, sequence, log and publish time)
        // in one append; the length is written once the data is.
        let mut header = [0u8; 31];
        header[0] = op::MESSAGE;
        header[9..11].copy_from_slice(&channel.to_le_bytes());
        header[11..15].copy_from_slice(&sequence.to_le_bytes());
        header[15..23].copy_from_slice(&log_time.to_le_bytes());
        header[23..31].copy_from_slice(&log_time.to_le_bytes());
        b.extend_from_slice(&header);
        encode(b);
        let len = (b.len() - start - 9) as u64;
        b[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
        let widen = |s: Option<(u64, u64)>| match s {
            None => Some((log_time, log_time)),
            Some((a, z)) => Some((a.min(log_time), z.max(log_time))),
        };
        self.chunk_span = widen(self.chunk_span);
        self.span = widen(self.span);
        Ok(())
    }

    /// Close the open chunk (if it holds anything): compress it, write it and its message
    /// indexes, and hand everything to the OS (held records too).
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.close_chunk()?;
        self.release()?;
        self.out.flush().map_err(io)
    }

    /// Close the open chunk (if it holds anything): compress it and write it and its
    /// message indexes, or hold them ([`McapOut::hold`]).
    pub fn close_chunk(&mut self) -> Result<(), LogError> {
        if let Some((start_ns, end_ns)) = self.chunk_span.take() {
            self.write_chunk(start_ns, end_ns)?;
        }
        Ok(())
    }

    fn write_chunk(&mut self, start_ns: u64, end_ns: u64) -> Result<(), LogError> {
        if self.compression == LogCompression::None {
            return self.write_uncompressed_chunk(start_ns, end_ns);
        }
        let records = &self.chunk[self.chunk_base..];
        let crc = crc32fast::hash(records);
        let offset = self.pos;
        let name = compression_name(self.compression);
        let b = &mut self.record;
        let at = begin(b, op::CHUNK);
        put_u64(b, start_ns);
        put_u64(b, end_ns);
        put_u64(b, records.len() as u64);
        put_u32(b, crc);
        put_str(b, name);
        // The records' size, written once known: the data is compressed straight into
        // the record.
        let size_at = b.len();
        put_u64(b, 0);
        let data_at = b.len();
        match self.compression {
            // (Not reached: uncompressed chunks are written in place, above.)
            LogCompression::None => b.extend_from_slice(records),
            LogCompression::Lz4 => lz4_frame(records, &self.lz4_header, b)?,
            LogCompression::Zstd => {
                // zstd writes from the start of its buffer: compress aside, then append.
                let bound = zstd::zstd_safe::compress_bound(records.len());
                self.compressed.clear();
                self.compressed.reserve(bound);
                if let Some(z) = self.zstd.as_mut() {
                    z.compress_to_buffer(records, &mut self.compressed)
                        .map_err(io)?;
                }
                b.extend_from_slice(&self.compressed);
            }
        }
        let data_len = (b.len() - data_at) as u64;
        b[size_at..data_at].copy_from_slice(&data_len.to_le_bytes());
        end(b, at);
        let sizes = (data_len, records.len() as u64);
        let entry = index_chunk(b, &mut self.index, (start_ns, end_ns), offset, sizes);
        self.chunk_indexes.push(entry);
        self.chunk.truncate(self.chunk_base);
        self.emit()
    }

    /// [`McapOut::write_chunk`] without compression: the records are already in place
    /// behind the header's placeholder, which is filled in; the message indexes follow
    /// them, and the whole is one write.
    fn write_uncompressed_chunk(&mut self, start_ns: u64, end_ns: u64) -> Result<(), LogError> {
        let base = self.chunk_base;
        let offset = self.pos;
        let b = &mut self.chunk;
        let records = (b.len() - base) as u64;
        let crc = crc32fast::hash(&b[base..]);
        // The header, with the same field writers as a compressed chunk's, in the record
        // buffer (empty between records); its length counts the records behind it.
        let h = &mut self.record;
        let at = begin(h, op::CHUNK);
        put_u64(h, start_ns);
        put_u64(h, end_ns);
        put_u64(h, records);
        put_u32(h, crc);
        put_str(h, compression_name(LogCompression::None));
        put_u64(h, records);
        let len = (h.len() - at - 8) as u64 + records;
        h[at..at + 8].copy_from_slice(&len.to_le_bytes());
        if h.len() != base {
            return Err(LogError::Encode {
                what: "chunk",
                reason: format!(
                    "an uncompressed chunk header of {} bytes, not {base}",
                    h.len()
                ),
            });
        }
        b[..base].copy_from_slice(h);
        h.clear();
        let entry = index_chunk(
            b,
            &mut self.index,
            (start_ns, end_ns),
            offset,
            (records, records),
        );
        self.chunk_indexes.push(entry);
        write_or_hold(&mut self.out, &mut self.held, self.hold, b)?;
        self.pos += b.len() as u64;
        b.truncate(base);
        Ok(())
    }

    /// Write a metadata record (closing the open chunk first: metadata lives outside
    /// chunks).
    pub fn write_metadata(
        &mut self,
        name: &str,
        map: &BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.flush()?;
        let offset = self.pos;
        let at = begin(&mut self.record, op::METADATA);
        put_str(&mut self.record, name);
        put_map(&mut self.record, map);
        end(&mut self.record, at);
        self.metadata.push(RecordIndex {
            offset,
            length: self.record.len() as u64,
            name: name.into(),
            attachment: None,
        });
        self.emit()
    }

    /// Write an attachment (outside chunks, like metadata).
    pub fn attach(
        &mut self,
        name: &str,
        media_type: &str,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), LogError> {
        self.flush()?;
        let offset = self.pos;
        let b = &mut self.record;
        let at = begin(b, op::ATTACHMENT);
        put_u64(b, log_time);
        put_u64(b, log_time);
        put_str(b, name);
        put_str(b, media_type);
        put_u64(b, data.len() as u64);
        b.extend_from_slice(data);
        // The CRC covers the fields before it.
        let crc = crc32fast::hash(&b[at + 8..]);
        put_u32(b, crc);
        end(b, at);
        self.attachments.push(RecordIndex {
            offset,
            length: b.len() as u64,
            name: name.into(),
            attachment: Some((log_time, log_time, data.len() as u64, media_type.into())),
        });
        self.emit()
    }

    /// Close the last chunk and write the data end, the summary section and the footer.
    pub fn finish(&mut self) -> Result<(), LogError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        self.flush()?;
        let b = &mut self.record;
        // A data section CRC of 0 means "not computed".
        let at = begin(b, op::DATA_END);
        put_u32(b, 0);
        end(b, at);
        let summary_start = self.pos + b.len() as u64;
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |b: &mut Vec<u8>, opcode: u8, from: usize| {
            if b.len() > from {
                groups.push((opcode, self.pos + from as u64, (b.len() - from) as u64));
            }
        };
        let from = b.len();
        for s in &self.schemas {
            write_schema(b, s);
        }
        group(b, op::SCHEMA, from);
        let from = b.len();
        for c in &self.channels {
            write_channel(b, c);
        }
        group(b, op::CHANNEL, from);
        let from = b.len();
        let at = begin(b, op::STATISTICS);
        put_u64(b, self.counts.iter().sum());
        put_u16(b, self.schemas.len() as u16);
        put_u32(b, self.channels.len() as u32);
        put_u32(b, self.attachments.len() as u32);
        put_u32(b, self.metadata.len() as u32);
        put_u32(b, self.chunk_indexes.len() as u32);
        let (first, last) = self.span.unwrap_or((0, 0));
        put_u64(b, first);
        put_u64(b, last);
        let counted = self.counts.iter().filter(|n| **n > 0).count();
        put_u32(b, (counted * 10) as u32);
        for (id, n) in self.counts.iter().enumerate() {
            if *n > 0 {
                put_u16(b, id as u16);
                put_u64(b, *n);
            }
        }
        end(b, at);
        group(b, op::STATISTICS, from);
        let from = b.len();
        for c in &self.chunk_indexes {
            let at = begin(b, op::CHUNK_INDEX);
            put_u64(b, c.start_ns);
            put_u64(b, c.end_ns);
            put_u64(b, c.offset);
            put_u64(b, c.length);
            put_u32(b, (c.message_index_offsets.len() * 10) as u32);
            for (id, o) in &c.message_index_offsets {
                put_u16(b, *id);
                put_u64(b, *o);
            }
            put_u64(b, c.message_index_length);
            put_str(b, compression_name(self.compression));
            put_u64(b, c.compressed_size);
            put_u64(b, c.uncompressed_size);
            end(b, at);
        }
        group(b, op::CHUNK_INDEX, from);
        let from = b.len();
        for a in &self.attachments {
            if let Some((log_time, create_time, size, media_type)) = &a.attachment {
                let at = begin(b, op::ATTACHMENT_INDEX);
                put_u64(b, a.offset);
                put_u64(b, a.length);
                put_u64(b, *log_time);
                put_u64(b, *create_time);
                put_u64(b, *size);
                put_str(b, &a.name);
                put_str(b, media_type);
                end(b, at);
            }
        }
        group(b, op::ATTACHMENT_INDEX, from);
        let from = b.len();
        for m in &self.metadata {
            let at = begin(b, op::METADATA_INDEX);
            put_u64(b, m.offset);
            put_u64(b, m.length);
            put_str(b, &m.name);
            end(b, at);
        }
        group(b, op::METADATA_INDEX, from);
        let summary_offset_start = self.pos + b.len() as u64;
        for (opcode, start, length) in &groups {
            let at = begin(b, op::SUMMARY_OFFSET);
            b.push(*opcode);
            put_u64(b, *start);
            put_u64(b, *length);
            end(b, at);
        }
        // A summary CRC of 0 means "not computed".
        let at = begin(b, op::FOOTER);
        put_u64(b, summary_start);
        put_u64(b, summary_offset_start);
        put_u32(b, 0);
        end(b, at);
        b.extend_from_slice(MAGIC);
        self.emit()?;
        self.release()?;
        self.out.flush().map_err(io)
    }

    /// The underlying writer.
    pub fn get_ref(&self) -> &W {
        &self.out
    }

    /// The underlying writer (after [`McapOut::finish`] or [`McapOut::flush`]: records
    /// still held are dropped).
    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Length of an uncompressed chunk record up to its records: opcode, length, start and end
/// time, uncompressed size, CRC, the empty compression name and the records' length.
const UNCOMPRESSED_CHUNK_HEADER: usize = 1 + 8 + 8 + 8 + 8 + 4 + 4 + 8;

/// Hand `bytes` (whole records) to `out`, or hold them in `held` up to `hold` bytes:
/// what is held goes first once the two would pass `hold`.
fn write_or_hold<W: Write>(
    out: &mut W,
    held: &mut Vec<u8>,
    hold: usize,
    bytes: &[u8],
) -> Result<(), LogError> {
    if held.len() + bytes.len() > hold {
        write_held(out, held)?;
    }
    if bytes.len() >= hold {
        out.write_all(bytes).map_err(io)
    } else {
        held.extend_from_slice(bytes);
        Ok(())
    }
}

/// Hand what `held` holds (whole records) to `out`, and empty it.
fn write_held<W: Write>(out: &mut W, held: &mut Vec<u8>) -> Result<(), LogError> {
    if !held.is_empty() {
        out.write_all(held).map_err(io)?;
        held.clear();
    }
    Ok(())
}

/// Append the open chunk's message indexes to `b`, which holds the chunk record (whole)
/// and starts at `offset` in the file: one per channel with messages in the chunk, in
/// channel order, each emptied. Returns the chunk's index entry; `sizes` are the chunk's
/// compressed and uncompressed sizes.
fn index_chunk(
    b: &mut Vec<u8>,
    index: &mut [Vec<u8>],
    (start_ns, end_ns): (u64, u64),
    offset: u64,
    (compressed_size, uncompressed_size): (u64, u64),
) -> ChunkIndex {
    let length = b.len() as u64;
    let mut message_index_offsets = Vec::new();
    for (id, entries) in index.iter_mut().enumerate() {
        if entries.is_empty() {
            continue;
        }
        message_index_offsets.push((id as u16, offset + b.len() as u64));
        let at = begin(b, op::MESSAGE_INDEX);
        put_u16(b, id as u16);
        put_u32(b, entries.len() as u32);
        b.extend_from_slice(entries);
        end(b, at);
        entries.clear();
    }
    ChunkIndex {
        start_ns,
        end_ns,
        offset,
        length,
        message_index_offsets,
        message_index_length: b.len() as u64 - length,
        compressed_size,
        uncompressed_size,
    }
}

/// The name of a chunk compression in MCAP (`""` for none).
fn compression_name(c: LogCompression) -> &'static str {
    match c {
        LogCompression::None => "",
        LogCompression::Lz4 => "lz4",
        LogCompression::Zstd => "zstd",
    }
}

fn write_schema(b: &mut Vec<u8>, s: &Schema) {
    let at = begin(b, op::SCHEMA);
    put_u16(b, s.id);
    put_str(b, &s.name);
    put_str(b, &s.encoding);
    put_u32(b, s.data.len() as u32);
    b.extend_from_slice(&s.data);
    end(b, at);
}

fn write_channel(b: &mut Vec<u8>, c: &Channel) {
    let at = begin(b, op::CHANNEL);
    put_u16(b, c.id);
    put_u16(b, c.schema_id);
    put_str(b, &c.topic);
    put_str(b, &c.message_encoding);
    put_map(b, &c.metadata);
    end(b, at);
}

/// Acceleration of LZ4's fast mode (1 is LZ4's default). On disaster-area's dry run 16
/// buys a tenth of the writer's time for 4 % more bytes than 8; beyond it the file grows
/// faster than the time shrinks (`docs/measurements.md`).
const LZ4_ACCELERATION: i32 = 16;
/// Block size of the LZ4 frames (the frame header says 64 KiB).
const LZ4_BLOCK: usize = 64 * 1024;

/// The header of an LZ4 frame of independent 64 KiB blocks with no checksums (MCAP's chunk
/// CRC covers the data), as liblz4 writes it.
fn lz4_frame_header() -> Result<Vec<u8>, LogError> {
    use lz4::liblz4::{BlockChecksum, BlockMode, BlockSize, ContentChecksum};
    let encoder = lz4::EncoderBuilder::new()
        .block_size(BlockSize::Max64KB)
        .block_mode(BlockMode::Independent)
        .block_checksum(BlockChecksum::NoBlockChecksum)
        .checksum(ContentChecksum::NoChecksum)
        .build(Vec::new())
        .map_err(io)?;
    let (mut frame, result) = encoder.finish();
    result.map_err(io)?;
    // An empty frame: the 7-byte header and the 4-byte end mark.
    if frame.len() != 11 || frame[7..] != [0, 0, 0, 0] {
        return Err(LogError::Encode {
            what: "LZ4 frame header",
            reason: format!("liblz4 wrote an unexpected empty frame: {frame:?}"),
        });
    }
    frame.truncate(7);
    Ok(frame)
}

/// Compress `block` (at most [`LZ4_BLOCK`] bytes) with liblz4 into `out`'s spare
/// capacity, which is first made `capacity` bytes; the compressed length (0 when it does
/// not fit). Straight into the chunk record: the `lz4` crate's `compress_to_buffer` wants
/// an initialised buffer, and copying out of one was 5 % of the writer's instructions on
/// the standstill (`docs/measurements.md`).
fn lz4_compress(block: &[u8], out: &mut Vec<u8>, capacity: usize) -> usize {
    out.reserve(capacity);
    let (Ok(src_len), Ok(cap)) = (i32::try_from(block.len()), i32::try_from(capacity)) else {
        return 0;
    };
    // SAFETY: `block` is `src_len` readable bytes; `out` has `capacity` bytes of spare
    // room, of which liblz4 writes at most `cap` (it returns 0 rather than overrun).
    let n = unsafe {
        let dst = out.as_mut_ptr().add(out.len());
        lz4::liblz4::LZ4_compress_fast(
            block.as_ptr().cast(),
            dst.cast(),
            src_len,
            cap,
            LZ4_ACCELERATION,
        )
    };
    let n = usize::try_from(n).unwrap_or(0).min(capacity);
    // SAFETY: liblz4 wrote these `n` bytes.
    unsafe { out.set_len(out.len() + n) };
    n
}

/// Compress `src` into one LZ4 frame appended to `out`: the header, the blocks compressed
/// with [`LZ4_ACCELERATION`] straight into `out` (a block that does not shrink is stored
/// instead), the end mark.
fn lz4_frame(src: &[u8], header: &[u8], out: &mut Vec<u8>) -> Result<(), LogError> {
    out.extend_from_slice(header);
    for block in src.chunks(LZ4_BLOCK) {
        let size_at = out.len();
        put_u32(out, 0);
        // Room for the worst case (liblz4's unchecked, faster path); a block that does
        // not shrink is stored instead.
        let bound = lz4::block::compress_bound(block.len()).map_err(io)?;
        let n = lz4_compress(block, out, bound);
        if n > 0 && n < block.len() {
            out[size_at..size_at + 4].copy_from_slice(&(n as u32).to_le_bytes());
        } else {
            out.truncate(size_at + 4);
            // The high bit marks a stored block.
            out[size_at..size_at + 4]
                .copy_from_slice(&(block.len() as u32 | 0x8000_0000).to_le_bytes());
            out.extend_from_slice(block);
        }
    }
    put_u32(out, 0);
    Ok(())
}

fn io(source: std::io::Error) -> LogError {
    LogError::Io {
        path: "log".into(),
        source,
    }
}
