//! [`LogReader`]: reads every channel of a log back, also from a file cut short.
//!
//! The reader walks the file's records one by one from the start (it does not need the
//! summary section at the end, which a killed process never wrote). It keeps every
//! complete record and every chunk whose compressed data is whole and decompresses; it
//! stops at the first record that runs past the end of the file or does not parse, and
//! [`Recovery`] says where that was and how much was lost. [`repair`] writes a clean copy
//! of what was recovered, with a summary section, that any MCAP tool reads.

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::{self, Record};

use crate::signals::{self, ESTIMATE, MODE_SCHEMA, ON_CHANGE, SAMPLING_KEY};
use crate::writer::LogError;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// `table`'s rows on the times `grid`: at each time, the last row at or before it (the
/// first row before the first).
fn hold(table: &SignalTable, grid: &[f64]) -> SignalTable {
    let mut columns = vec![Vec::with_capacity(grid.len()); table.columns.len()];
    let mut row = 0;
    for &t in grid {
        while row + 1 < table.t_s.len() && table.t_s[row + 1] <= t {
            row += 1;
        }
        for (out, column) in columns.iter_mut().zip(&table.columns) {
            out.push(column.get(row).copied().unwrap_or(0.0));
        }
    }
    SignalTable {
        fields: table.fields.clone(),
        t_s: grid.to_vec(),
        columns,
    }
}

/// A schema as the file declares it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// The schema's name (`"foxglove.Log"`).
    pub name: String,
    /// Its encoding (`"protobuf"`).
    pub encoding: String,
    /// Its data (a descriptor set for protobuf).
    pub data: Vec<u8>,
}

/// The decoded numeric messages of one flat channel: a column per field.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SignalTable {
    /// Field names, in schema order.
    pub fields: Vec<String>,
    /// Message times, s since the start of the run.
    pub t_s: Vec<f64>,
    /// `columns[k][i]` is field `k` of message `i`.
    pub columns: Vec<Vec<f64>>,
}

impl SignalTable {
    /// The column of a field, by name.
    pub fn column(&self, field: &str) -> Option<&[f64]> {
        let k = self.fields.iter().position(|f| f == field)?;
        Some(&self.columns[k])
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }
}

/// One message kept as it was written (channels that are not flat numeric groups).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    /// Log time, ns since the start of the run.
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// Sequence number.
    pub sequence: u32,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// What a channel holds once read.
#[derive(Debug, Clone, PartialEq)]
pub enum ChannelData {
    /// A flat numeric group, decoded.
    Signals(SignalTable),
    /// The mode channel, decoded: (time s, mode).
    Modes(Vec<(f64, String)>),
    /// Any other channel: the messages as written.
    Raw(Vec<RawMessage>),
}

/// One channel of the log.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelLog {
    /// Its topic.
    pub topic: String,
    /// Its schema (`None` for schemaless channels).
    pub schema: Option<SchemaInfo>,
    /// Its message encoding.
    pub message_encoding: String,
    /// Its metadata.
    pub metadata: BTreeMap<String, String>,
    /// Messages read.
    pub message_count: u64,
    /// Messages that did not decode (counted, not kept).
    pub undecodable: u64,
    /// The messages.
    pub data: ChannelData,
}

/// An attachment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentData {
    /// Its name.
    pub name: String,
    /// Its media type.
    pub media_type: String,
    /// Log time, ns.
    pub log_time: u64,
    /// Creation time, ns.
    pub create_time: u64,
    /// Its bytes.
    pub data: Vec<u8>,
}

/// How much of the file could be read.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Recovery {
    /// Size of the file, bytes.
    pub file_bytes: u64,
    /// Bytes up to the end of the last record read whole.
    pub read_bytes: u64,
    /// The file ends with its footer and closing magic (it was finished, not cut short).
    pub complete: bool,
    /// Chunks read.
    pub chunks: u64,
    /// Chunks that were whole but did not decompress or check out, skipped.
    pub bad_chunks: u64,
    /// What stopped the reader before the footer, if anything.
    pub problem: Option<String>,
    /// Time span of the messages in a chunk cut short, when its header could be read
    /// (`[first, last]`, s): what was lost.
    pub lost_span_s: Option<[f64; 2]>,
    /// Time of the last message recovered, s.
    pub last_message_s: f64,
}

impl Recovery {
    /// Bytes that could not be read.
    pub fn lost_bytes(&self) -> u64 {
        self.file_bytes.saturating_sub(self.read_bytes)
    }

    /// A sentence for people.
    pub fn describe(&self) -> String {
        if self.complete && self.bad_chunks == 0 {
            return "complete".to_string();
        }
        let mut s = format!(
            "truncated: {} of {} bytes unreadable, messages recovered up to t = {:.3} s",
            self.lost_bytes(),
            self.file_bytes,
            self.last_message_s
        );
        if let Some([a, b]) = self.lost_span_s {
            s.push_str(&format!(
                "; lost a partial chunk spanning t = {a:.3} s to {b:.3} s ({:.3} s)",
                b - a
            ));
        }
        if self.bad_chunks > 0 {
            s.push_str(&format!("; {} corrupt chunk(s) skipped", self.bad_chunks));
        }
        if let Some(p) = &self.problem {
            s.push_str(&format!(" ({p})"));
        }
        s
    }
}

/// A log read back.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LogReader {
    /// Channels by id.
    pub channels: BTreeMap<u16, ChannelLog>,
    /// Attachments, in file order.
    pub attachments: Vec<AttachmentData>,
    /// Metadata records by name (a later record of the same name replaces an earlier one).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// How much of the file was read.
    pub recovery: Recovery,
}

/// Everything the record walk finds, in file order.
enum Item<'a> {
    Schema(u16, SchemaInfo),
    Channel(records::Channel),
    Message(records::MessageHeader, &'a [u8]),
    Attachment(AttachmentData),
    Metadata(records::Metadata),
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// Read a chunk header from the start of a chunk body that may be cut short.
fn partial_chunk_span(body: &[u8]) -> Option<[f64; 2]> {
    let start = u64::from_le_bytes(body.get(0..8)?.try_into().ok()?);
    let end = u64::from_le_bytes(body.get(8..16)?.try_into().ok()?);
    (end >= start).then(|| [ns_to_s(start), ns_to_s(end)])
}

/// Walk the records of an MCAP file, handing each item to `visit`. Never fails: what could
/// not be read is described in the returned [`Recovery`].
fn walk(bytes: &[u8], mut visit: impl FnMut(Item<'_>)) -> Recovery {
    let mut rec = Recovery {
        file_bytes: bytes.len() as u64,
        ..Default::default()
    };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        rec.problem = Some("the file does not start with the MCAP magic".into());
        return rec;
    }
    let mut pos = MAGIC.len();
    rec.read_bytes = pos as u64;
    let mut in_summary = false;
    let mut last_ns = 0u64;
    loop {
        if pos == bytes.len() {
            rec.problem = Some("the file ends before its footer".into());
            break;
        }
        if bytes.len() - pos < 9 {
            rec.problem = Some(format!("a record header at byte {pos} is cut short"));
            break;
        }
        let op = bytes[pos];
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&bytes[pos + 1..pos + 9]);
        let len = u64::from_le_bytes(len8);
        let body_start = pos + 9;
        let available = (bytes.len() - body_start) as u64;
        if len > available {
            rec.problem = Some(format!(
                "a record (opcode 0x{op:02x}) at byte {pos} needs {len} bytes, {available} remain"
            ));
            if op == mcap::records::op::CHUNK {
                rec.lost_span_s = partial_chunk_span(&bytes[body_start..]);
            }
            break;
        }
        let body = &bytes[body_start..body_start + len as usize];
        let record = match mcap::parse_record(op, body) {
            Ok(r) => r,
            Err(e) => {
                rec.problem = Some(format!("record at byte {pos} does not parse: {e}"));
                break;
            }
        };
        pos = body_start + len as usize;
        match record {
            Record::Footer(_) => {
                rec.complete = bytes.get(pos..) == Some(&MAGIC[..]);
                rec.read_bytes = if rec.complete { bytes.len() } else { pos } as u64;
                if !rec.complete {
                    rec.problem = Some("the footer is not followed by the closing magic".into());
                }
                break;
            }
            Record::DataEnd(_) => in_summary = true,
            _ if in_summary => {}
            Record::Chunk { header, data } => {
                let items: Result<Vec<Record<'_>>, _> =
                    match mcap::read::ChunkReader::new(header, &data) {
                        Ok(reader) => reader.collect(),
                        Err(e) => Err(e),
                    };
                match items {
                    Ok(items) => {
                        rec.chunks += 1;
                        for item in items {
                            if let Some(ns) = visit_record(item, &mut visit) {
                                last_ns = last_ns.max(ns);
                            }
                        }
                    }
                    Err(_) => rec.bad_chunks += 1,
                }
            }
            other => {
                if let Some(ns) = visit_record(other, &mut visit) {
                    last_ns = last_ns.max(ns);
                }
            }
        }
        rec.read_bytes = pos as u64;
    }
    rec.last_message_s = ns_to_s(last_ns);
    rec
}

/// Hand one record to the visitor; returns a message's log time.
fn visit_record(record: Record<'_>, visit: &mut impl FnMut(Item<'_>)) -> Option<u64> {
    match record {
        Record::Schema { header, data } => {
            visit(Item::Schema(
                header.id,
                SchemaInfo {
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                },
            ));
            None
        }
        Record::Channel(c) => {
            visit(Item::Channel(c));
            None
        }
        Record::Message { header, data } => {
            let t = header.log_time;
            visit(Item::Message(header, &data));
            Some(t)
        }
        Record::Attachment { header, data, .. } => {
            visit(Item::Attachment(AttachmentData {
                name: header.name,
                media_type: header.media_type,
                log_time: header.log_time,
                create_time: header.create_time,
                data: data.into_owned(),
            }));
            None
        }
        Record::Metadata(m) => {
            visit(Item::Metadata(m));
            None
        }
        _ => None,
    }
}

/// How to decode one channel's messages.
enum Decoder {
    Flat(Vec<u32>),
    Mode,
    Raw,
}

/// How long a reader waits for a log's writer process to finish the file.
const WRITER_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// The bytes of the log file at `path`, once its writer process has finished it.
///
/// A writer process holds an exclusive `flock` on its log until the file is whole (see
/// `log::writer`): after the run it writes for is killed, it still writes what the run had
/// handed over, for a few milliseconds. A review started at once waits for that (up to
/// [`WRITER_WAIT`], then reads what there is: a writer stuck that long is not finishing).
fn read_log_file(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let start = std::time::Instant::now();
    let mut file = match std::fs::File::open(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => open_when_written(path, start)?,
        other => other?,
    };
    wait_for_writer(&file, start);
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// Wait until no writer process holds `file`'s exclusive `flock` (the file is whole), up
/// to [`WRITER_WAIT`] since `start`; at once where the file system has no locks.
fn wait_for_writer(file: &std::fs::File, start: std::time::Instant) {
    use std::os::unix::io::AsRawFd;
    // SAFETY: flock on a descriptor we own; a shared lock, taken only to wait for the
    // writer's exclusive one, and released when `file` closes.
    while unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) } != 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::WouldBlock || start.elapsed() > WRITER_WAIT {
            // No locks here (some file systems), or a writer that does not finish.
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// A log missing at `path` may still be being written as `NAME.partial-PID`
/// ([`crate::partial`]: a killed run's writer process finishes it, then renames it): wait
/// for each such file's writer (its lock, up to [`WRITER_WAIT`]) and open `path` again.
/// Still missing: an error that names the partial files left (a run whose writer was
/// killed too, or stopped at an error), which `draisine review` reads as logs cut short.
fn open_when_written(path: &Path, start: std::time::Instant) -> std::io::Result<std::fs::File> {
    let partials = crate::partial::partials_of(path);
    for p in &partials {
        let Ok(f) = std::fs::File::open(p) else {
            continue;
        };
        wait_for_writer(&f, start);
    }
    match std::fs::File::open(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let left: Vec<String> = crate::partial::partials_of(path)
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            if left.is_empty() {
                Err(e)
            } else {
                Err(std::io::Error::new(
                    e.kind(),
                    format!(
                        "no such file; a log whose writer did not finish it is left as {}",
                        left.join(", ")
                    ),
                ))
            }
        }
        other => other,
    }
}

impl LogReader {
    /// Read a log file (once its writer process, if one is still writing it, has finished
    /// it).
    pub fn open(path: &Path) -> Result<LogReader, LogError> {
        let bytes = read_log_file(path).map_err(|source| LogError::Io {
            path: path.display().to_string(),
            source,
        })?;
        LogReader::from_bytes(&bytes).map_err(|reason| LogError::NotALog {
            path: path.display().to_string(),
            reason,
        })
    }

    /// Read a log from memory. Fails only when nothing at all could be read (not an MCAP
    /// file); a file cut short reads as far as it goes.
    pub fn from_bytes(bytes: &[u8]) -> Result<LogReader, String> {
        let mut log = LogReader::default();
        let mut schemas: BTreeMap<u16, SchemaInfo> = BTreeMap::new();
        let mut decoders: BTreeMap<u16, Decoder> = BTreeMap::new();
        let mut row = Vec::new();
        let recovery = walk(bytes, |item| match item {
            Item::Schema(id, s) => {
                schemas.insert(id, s);
            }
            Item::Channel(c) => {
                if log.channels.contains_key(&c.id) {
                    return;
                }
                let schema = schemas.get(&c.schema_id).cloned();
                let (decoder, data) = match &schema {
                    Some(s) if s.encoding == "protobuf" && s.name == MODE_SCHEMA => {
                        (Decoder::Mode, ChannelData::Modes(Vec::new()))
                    }
                    Some(s) if s.encoding == "protobuf" && s.name.starts_with("draisine.") => {
                        match signals::flat_fields(&s.name, &s.data) {
                            Some(fields) => {
                                let table = SignalTable {
                                    fields: fields.iter().map(|(_, n)| n.clone()).collect(),
                                    t_s: Vec::new(),
                                    columns: vec![Vec::new(); fields.len()],
                                };
                                let numbers = fields.iter().map(|(n, _)| *n).collect();
                                (Decoder::Flat(numbers), ChannelData::Signals(table))
                            }
                            None => (Decoder::Raw, ChannelData::Raw(Vec::new())),
                        }
                    }
                    _ => (Decoder::Raw, ChannelData::Raw(Vec::new())),
                };
                decoders.insert(c.id, decoder);
                log.channels.insert(
                    c.id,
                    ChannelLog {
                        topic: c.topic,
                        schema,
                        message_encoding: c.message_encoding,
                        metadata: c.metadata,
                        message_count: 0,
                        undecodable: 0,
                        data,
                    },
                );
            }
            Item::Message(h, data) => {
                let (Some(channel), Some(decoder)) = (
                    log.channels.get_mut(&h.channel_id),
                    decoders.get(&h.channel_id),
                ) else {
                    return;
                };
                channel.message_count += 1;
                let t = ns_to_s(h.log_time);
                match (decoder, &mut channel.data) {
                    (Decoder::Flat(numbers), ChannelData::Signals(table)) => {
                        row.resize(numbers.len(), 0.0);
                        if signals::decode_flat(data, numbers, &mut row).is_ok() {
                            table.t_s.push(t);
                            for (col, v) in table.columns.iter_mut().zip(&row) {
                                col.push(*v);
                            }
                        } else {
                            channel.undecodable += 1;
                        }
                    }
                    (Decoder::Mode, ChannelData::Modes(modes)) => {
                        match signals::decode_mode(data) {
                            Ok(m) => modes.push((t, m)),
                            Err(_) => channel.undecodable += 1,
                        }
                    }
                    (_, ChannelData::Raw(raw)) => raw.push(RawMessage {
                        log_time: h.log_time,
                        publish_time: h.publish_time,
                        sequence: h.sequence,
                        data: data.to_vec(),
                    }),
                    _ => channel.undecodable += 1,
                }
            }
            Item::Attachment(a) => log.attachments.push(a),
            Item::Metadata(m) => {
                log.metadata.insert(m.name, m.metadata);
            }
        });
        log.hold_on_change_groups();
        if recovery.read_bytes <= MAGIC.len() as u64 && log.channels.is_empty() {
            return Err(recovery
                .problem
                .unwrap_or_else(|| "no records could be read".to_string()));
        }
        log.recovery = recovery;
        Ok(log)
    }

    /// Put the groups written on change (channel metadata [`SAMPLING_KEY`] =
    /// [`ON_CHANGE`]) on the ticks of `/estimate`, each message's values held until the
    /// next: one row per recorded tick, as if the group had been written every tick
    /// (`message_count` still says how many messages the file holds).
    fn hold_on_change_groups(&mut self) {
        let Some(grid) = self.signals(ESTIMATE.topic).map(|t| t.t_s.clone()) else {
            return;
        };
        for channel in self.channels.values_mut() {
            if channel.metadata.get(SAMPLING_KEY).map(String::as_str) != Some(ON_CHANGE) {
                continue;
            }
            if let ChannelData::Signals(table) = &mut channel.data
                && !table.is_empty()
            {
                *table = hold(table, &grid);
            }
        }
    }

    /// The channel on a topic.
    pub fn channel(&self, topic: &str) -> Option<&ChannelLog> {
        self.channels.values().find(|c| c.topic == topic)
    }

    /// The decoded table of a numeric topic.
    pub fn signals(&self, topic: &str) -> Option<&SignalTable> {
        match &self.channel(topic)?.data {
            ChannelData::Signals(t) => Some(t),
            _ => None,
        }
    }

    /// The mode samples: (time s, mode).
    pub fn modes(&self) -> &[(f64, String)] {
        match self.channel(signals::MODE_TOPIC).map(|c| &c.data) {
            Some(ChannelData::Modes(m)) => m,
            _ => &[],
        }
    }

    /// The raw messages of a topic.
    pub fn raw(&self, topic: &str) -> &[RawMessage] {
        match self.channel(topic).map(|c| &c.data) {
            Some(ChannelData::Raw(m)) => m,
            _ => &[],
        }
    }

    /// An attachment by name.
    pub fn attachment(&self, name: &str) -> Option<&AttachmentData> {
        self.attachments.iter().find(|a| a.name == name)
    }

    /// A metadata value.
    pub fn meta(&self, record: &str, key: &str) -> Option<&str> {
        self.metadata.get(record)?.get(key).map(String::as_str)
    }
}

/// What [`repair`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RepairStats {
    /// Messages copied.
    pub messages: u64,
    /// Channels copied.
    pub channels: u64,
    /// Attachments copied.
    pub attachments: u64,
    /// Metadata records copied.
    pub metadata: u64,
}

/// Write a clean, finished copy of everything that can be read from `bytes` to `out`.
pub fn repair_bytes<W: std::io::Write + std::io::Seek>(
    bytes: &[u8],
    out: W,
) -> Result<(RepairStats, Recovery), LogError> {
    let mut writer = mcap::WriteOptions::new()
        .profile("")
        .library(format!("draisine {} (repair)", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .create(out)?;
    let mut stats = RepairStats::default();
    // The writer assigns its own ids; map the file's ids to them.
    let mut schema_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channel_ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut error: Option<LogError> = None;
    let recovery = walk(bytes, |item| {
        if error.is_some() {
            return;
        }
        let result: Result<(), LogError> = (|| {
            match item {
                Item::Schema(id, s) => {
                    let new = writer.add_schema(&s.name, &s.encoding, &s.data)?;
                    schema_ids.insert(id, new);
                }
                Item::Channel(c) => {
                    if channel_ids.contains_key(&c.id) {
                        return Ok(());
                    }
                    let schema = schema_ids.get(&c.schema_id).copied().unwrap_or(0);
                    let new =
                        writer.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)?;
                    channel_ids.insert(c.id, new);
                    stats.channels += 1;
                }
                Item::Message(h, data) => {
                    if let Some(&id) = channel_ids.get(&h.channel_id) {
                        let header = records::MessageHeader {
                            channel_id: id,
                            ..h
                        };
                        writer.write_to_known_channel(&header, data)?;
                        stats.messages += 1;
                    }
                }
                Item::Attachment(a) => {
                    writer.attach(&mcap::Attachment {
                        log_time: a.log_time,
                        create_time: a.create_time,
                        name: a.name,
                        media_type: a.media_type,
                        data: std::borrow::Cow::Owned(a.data),
                    })?;
                    stats.attachments += 1;
                }
                Item::Metadata(m) => {
                    writer.write_metadata(&m)?;
                    stats.metadata += 1;
                }
            }
            Ok(())
        })();
        if let Err(e) = result {
            error = Some(e);
        }
    });
    if let Some(e) = error {
        return Err(e);
    }
    if recovery.read_bytes <= MAGIC.len() as u64 && stats.channels == 0 {
        return Err(LogError::NotALog {
            path: String::new(),
            reason: recovery.problem.clone().unwrap_or_default(),
        });
    }
    writer.finish()?;
    writer.into_inner().flush().map_err(|source| LogError::Io {
        path: "repaired log".into(),
        source,
    })?;
    Ok((stats, recovery))
}

/// Read the log at `from` and write a clean copy of what it holds to `to`.
pub fn repair(from: &Path, to: &Path) -> Result<(RepairStats, Recovery), LogError> {
    let io = |path: &Path| {
        let path = path.display().to_string();
        move |source| LogError::Io { path, source }
    };
    let bytes = read_log_file(from).map_err(io(from))?;
    let file = std::fs::File::create(to).map_err(io(to))?;
    repair_bytes(&bytes, std::io::BufWriter::new(file)).map_err(|e| match e {
        LogError::NotALog { reason, .. } => LogError::NotALog {
            path: from.display().to_string(),
            reason,
        },
        e => e,
    })
}
