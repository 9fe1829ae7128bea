//! Reading recorded files: every channel as fixed-size CDR records decoded by the schema stored
//! in the file itself (so a reader needs no code generated from the message types), recovery of a
//! file whose writer was killed, a text summary and CSV export.
//!
//! A file is read linearly, record by record, through its chunks. A killed writer leaves its last
//! chunk unfinished (a length placeholder of 2⁶⁴ − 1) and no summary or footer: reading stops at
//! the first record that cannot be parsed, keeps every message of the whole chunks before it, and
//! reports the file as incomplete with the reason.

use crate::schema::{CDR_LE_HEADER, FieldSpec, Prim, SchemaError, parse_ros2msg};
use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record as McapRecord;
use mcap::{McapError, WriteOptions};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// One channel's messages.
#[derive(Debug, Clone)]
pub struct ChannelLog {
    pub id: u16,
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_text: String,
    pub message_encoding: String,
    pub channel_metadata: BTreeMap<String, String>,
    /// Fields with their offsets in the CDR body (empty when the schema is not `ros2msg`).
    pub fields: Vec<FieldSpec>,
    /// CDR body size of one message.
    pub body_size: usize,
    /// Log time per message, ns.
    pub log_time_ns: Vec<u64>,
    /// Sequence per message.
    pub sequence: Vec<u32>,
    /// Message bodies (without the 4-byte CDR header), `body_size` each, concatenated.
    pub bodies: Vec<u8>,
    /// Messages whose size did not match the schema (skipped).
    pub malformed: usize,
}

impl ChannelLog {
    /// Number of messages.
    pub fn len(&self) -> usize {
        self.log_time_ns.len()
    }
    /// True without messages.
    pub fn is_empty(&self) -> bool {
        self.log_time_ns.is_empty()
    }
    /// The field named `name`.
    pub fn field(&self, name: &str) -> Option<&FieldSpec> {
        self.fields.iter().find(|f| f.name == name)
    }
    /// Body of message `i`.
    pub fn body(&self, i: usize) -> &[u8] {
        &self.bodies[i * self.body_size..(i + 1) * self.body_size]
    }
    /// Element `k` of field `f` in every message, as f64.
    pub fn column_f64(&self, f: &FieldSpec, k: usize) -> Vec<f64> {
        let off = f.offset + k * f.prim.size();
        (0..self.len()).map(|i| f.prim.read_f64(self.body(i), off)).collect()
    }
    /// Raw little-endian bytes of field `f` in every message, concatenated (`count` elements each).
    pub fn column_bytes(&self, f: &FieldSpec) -> Vec<u8> {
        let n = f.prim.size() * f.count;
        let mut out = Vec::with_capacity(n * self.len());
        for i in 0..self.len() {
            out.extend_from_slice(&self.body(i)[f.offset..f.offset + n]);
        }
        out
    }
}

/// A whole file.
#[derive(Debug, Clone, Default)]
pub struct Log {
    /// Channels in id order.
    pub channels: Vec<ChannelLog>,
    /// Metadata records (name, key/values).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// True when the file ends with its summary, footer and magic (a clean stop).
    pub complete: bool,
    /// Why reading stopped early, for an incomplete file.
    pub stopped_because: Option<String>,
}

impl Log {
    /// The channel with `topic`.
    pub fn channel(&self, topic: &str) -> Option<&ChannelLog> {
        self.channels.iter().find(|c| c.topic == topic)
    }
    /// Total messages.
    pub fn message_count(&self) -> usize {
        self.channels.iter().map(ChannelLog::len).sum()
    }
    /// (first, last) log time over all channels, ns.
    pub fn time_range_ns(&self) -> Option<(u64, u64)> {
        let mut r: Option<(u64, u64)> = None;
        for c in &self.channels {
            if let (Some(&a), Some(&b)) = (c.log_time_ns.first(), c.log_time_ns.last()) {
                r = Some(r.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
            }
        }
        r
    }
}

/// Why a file could not be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read log {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path} is not an MCAP file: {message}")]
    NotMcap { path: String, message: String },
    #[error("log {path}: {source}")]
    Schema { path: String, source: SchemaError },
    #[error("log {path}: message on unknown channel {channel}")]
    UnknownChannel { path: String, channel: u16 },
    #[error("cannot write {path}: {message}")]
    Write { path: String, message: String },
    #[error("log {path} has no channel `{topic}` (channels: {available})")]
    NoSuchChannel { path: String, topic: String, available: String },
}

/// Reads a file (see the module docs for incomplete files).
pub fn read(path: impl AsRef<Path>) -> Result<Log, ReadError> {
    let path = path.as_ref();
    let p = path.display().to_string();
    let data = std::fs::read(path).map_err(|source| ReadError::Io { path: p.clone(), source })?;
    read_bytes(&data, &p)
}

/// Reads an in-memory file; `name` appears in errors.
pub fn read_bytes(data: &[u8], name: &str) -> Result<Log, ReadError> {
    if data.len() < 8 || &data[..8] != mcap::MAGIC {
        return Err(ReadError::NotMcap { path: name.into(), message: "bad start magic".into() });
    }
    let complete =
        mcap::read::footer(data).is_ok() && matches!(mcap::read::Summary::read(data), Ok(Some(_)));
    let mut log = Log { complete, ..Log::default() };
    let mut schemas: BTreeMap<u16, (String, String, String)> = BTreeMap::new();
    let mut index: BTreeMap<u16, usize> = BTreeMap::new();
    let reader = ChunkFlattener::new_with_options(data, Options::IgnoreEndMagic.into())
        .map_err(|e| ReadError::NotMcap { path: name.into(), message: e.to_string() })?;
    let mut in_summary = false;
    for rec in reader {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                log.stopped_because = Some(describe(&e));
                break;
            }
        };
        match rec {
            McapRecord::Schema { header, data } => {
                let text = String::from_utf8_lossy(&data).into_owned();
                schemas.insert(header.id, (header.name, header.encoding, text));
            }
            McapRecord::Channel(c) => {
                if index.contains_key(&c.id) {
                    continue; // repeated in the summary section
                }
                let (sname, senc, stext) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let (fields, body_size) = if senc == "ros2msg" {
                    parse_ros2msg(&sname, &stext)
                        .map_err(|source| ReadError::Schema { path: name.into(), source })?
                } else {
                    (Vec::new(), 0)
                };
                index.insert(c.id, log.channels.len());
                log.channels.push(ChannelLog {
                    id: c.id,
                    topic: c.topic,
                    schema_name: sname,
                    schema_encoding: senc,
                    schema_text: stext,
                    message_encoding: c.message_encoding,
                    channel_metadata: c.metadata,
                    fields,
                    body_size,
                    log_time_ns: Vec::new(),
                    sequence: Vec::new(),
                    bodies: Vec::new(),
                    malformed: 0,
                });
            }
            McapRecord::Message { header, data } => {
                let &i = index.get(&header.channel_id).ok_or(ReadError::UnknownChannel {
                    path: name.into(),
                    channel: header.channel_id,
                })?;
                let c = &mut log.channels[i];
                let ok = c.message_encoding == "cdr"
                    && data.len() >= 4 + c.body_size
                    && data[..4] == CDR_LE_HEADER;
                if ok {
                    c.bodies.extend_from_slice(&data[4..4 + c.body_size]);
                    c.log_time_ns.push(header.log_time);
                    c.sequence.push(header.sequence);
                } else {
                    c.malformed += 1;
                }
            }
            McapRecord::Metadata(m) if !in_summary => log.metadata.push((m.name, m.metadata)),
            McapRecord::Chunk { .. } => {}
            McapRecord::DataEnd(_) => in_summary = true,
            _ => {}
        }
    }
    Ok(log)
}

fn describe(e: &McapError) -> String {
    format!("{e} (the writer was probably killed; messages up to the last whole chunk were kept)")
}

/// What [`recover`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecoverReport {
    pub messages: usize,
    pub channels: usize,
    pub was_complete: bool,
    pub stopped_because: Option<String>,
}

/// Writes a complete, indexed copy of `input` holding every message of its whole chunks, its
/// schemas, channels and metadata. The output is written to a temporary file and renamed, so a
/// failure leaves no half-written file.
pub fn recover(
    input: impl AsRef<Path>,
    output: impl AsRef<Path>,
) -> Result<RecoverReport, ReadError> {
    let log = read(&input)?;
    let out = output.as_ref();
    let op = out.display().to_string();
    let werr =
        |e: &dyn std::fmt::Display| ReadError::Write { path: op.clone(), message: e.to_string() };
    write_via_partial(out, "mcap.partial", &werr, |file| {
        let mut w = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .library(concat!("ankle-log recover ", env!("CARGO_PKG_VERSION")))
            .create(file)
            .map_err(|e| werr(&e))?;
        for (n, m) in &log.metadata {
            w.write_metadata(&mcap::records::Metadata { name: n.clone(), metadata: m.clone() })
                .map_err(|e| werr(&e))?;
        }
        let mut ids = Vec::new();
        for c in &log.channels {
            let sid = w
                .add_schema(&c.schema_name, &c.schema_encoding, c.schema_text.as_bytes())
                .map_err(|e| werr(&e))?;
            ids.push(
                w.add_channel(sid, &c.topic, &c.message_encoding, &c.channel_metadata)
                    .map_err(|e| werr(&e))?,
            );
        }
        // Merge channels back into log-time order.
        let mut order: Vec<(u64, usize, usize)> = Vec::with_capacity(log.message_count());
        for (ci, c) in log.channels.iter().enumerate() {
            order.extend(c.log_time_ns.iter().enumerate().map(|(i, &t)| (t, ci, i)));
        }
        order.sort_unstable();
        let mut msg = Vec::new();
        for &(t, ci, i) in &order {
            let c = &log.channels[ci];
            msg.clear();
            msg.extend_from_slice(&CDR_LE_HEADER);
            msg.extend_from_slice(c.body(i));
            let h = mcap::records::MessageHeader {
                channel_id: ids[ci],
                sequence: c.sequence[i],
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&h, &msg).map_err(|e| werr(&e))?;
        }
        w.finish().map_err(|e| werr(&e))?;
        w.into_inner(); // the writer is done with the file; the helper flushes and syncs it
        Ok(())
    })?;
    Ok(RecoverReport {
        messages: log.message_count(),
        channels: log.channels.len(),
        was_complete: log.complete,
        stopped_because: log.stopped_because,
    })
}

/// A human-readable summary: duration, messages per channel, completeness, and the recorder's and
/// controller's counters where the channels carry them (fields named `*dropped*`, `*overrun*`,
/// `*fault*`: their last values).
pub fn summary(log: &Log, name: &str) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "file: {name}");
    let _ = writeln!(
        s,
        "complete: {}{}",
        if log.complete { "yes (summary and index present)" } else { "NO" },
        log.stopped_because.as_ref().map(|w| format!(" — {w}")).unwrap_or_default()
    );
    if let Some((a, b)) = log.time_range_ns() {
        let _ = writeln!(s, "duration: {:.3} s", (b - a) as f64 * 1e-9);
    }
    let _ = writeln!(s, "messages: {}", log.message_count());
    for c in &log.channels {
        let rate = match (c.log_time_ns.first(), c.log_time_ns.last()) {
            (Some(a), Some(b)) if b > a => (c.len() - 1) as f64 / ((b - a) as f64 * 1e-9),
            _ => 0.0,
        };
        let _ = writeln!(
            s,
            "  {:<12} {:>9} messages  {:>8.1} Hz  schema {} ({})",
            c.topic,
            c.len(),
            rate,
            c.schema_name,
            c.schema_encoding
        );
        if c.malformed > 0 {
            let _ = writeln!(s, "  {:<12} {:>9} malformed messages skipped", "", c.malformed);
        }
    }
    for c in &log.channels {
        let Some(last) = c.len().checked_sub(1) else { continue };
        for f in &c.fields {
            let n = f.name.as_str();
            if f.count == 1
                && (n.contains("dropped") || n.contains("overrun") || n.contains("fault"))
            {
                let v = f.prim.read_f64(c.body(last), f.offset);
                let _ = writeln!(s, "  last {}.{} = {}", c.topic, n, v);
            }
        }
    }
    s
}

/// Writes channel `topic` as CSV: `log_time_s` then one column per field element (arrays as
/// `name_0 … name_{n−1}`), to a temporary file renamed into place.
pub fn export_csv(
    log: &Log,
    name: &str,
    topic: &str,
    out: impl AsRef<Path>,
) -> Result<usize, ReadError> {
    let c = log.channel(topic).ok_or_else(|| ReadError::NoSuchChannel {
        path: name.into(),
        topic: topic.into(),
        available: log.channels.iter().map(|c| c.topic.as_str()).collect::<Vec<_>>().join(", "),
    })?;
    let out = out.as_ref();
    let op = out.display().to_string();
    let werr =
        |e: &dyn std::fmt::Display| ReadError::Write { path: op.clone(), message: e.to_string() };
    write_via_partial(out, "csv.partial", &werr, |w| {
        let mut header = vec!["log_time_s".to_string()];
        for f in &c.fields {
            if f.count == 1 {
                header.push(f.name.clone());
            } else {
                header.extend((0..f.count).map(|k| format!("{}_{k}", f.name)));
            }
        }
        writeln!(w, "{}", header.join(",")).map_err(|e| werr(&e))?;
        let mut line = String::new();
        for i in 0..c.len() {
            use std::fmt::Write as _;
            line.clear();
            let _ = write!(line, "{:.9}", c.log_time_ns[i] as f64 * 1e-9);
            let b = c.body(i);
            for f in &c.fields {
                for k in 0..f.count {
                    let off = f.offset + k * f.prim.size();
                    match f.prim {
                        Prim::F64 | Prim::F32 => {
                            let _ = write!(line, ",{}", f.prim.read_f64(b, off));
                        }
                        _ => {
                            let _ = write!(line, ",{}", f.prim.read_f64(b, off) as i128);
                        }
                    }
                }
            }
            writeln!(w, "{line}").map_err(|e| werr(&e))?;
        }
        Ok(())
    })?;
    Ok(c.len())
}

/// Writes `out` through the temporary `out` with extension `ext`: `body` fills it, it is
/// flushed and synced, then renamed into place. On any error the temporary is removed, so a
/// failure leaves neither a half-written `out` nor a stray temporary (an earlier `out` stays).
fn write_via_partial(
    out: &Path,
    ext: &str,
    werr: &dyn Fn(&dyn std::fmt::Display) -> ReadError,
    body: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<(), ReadError>,
) -> Result<(), ReadError> {
    let tmp = out.with_extension(ext);
    let r = (|| {
        let file = std::fs::File::create(&tmp).map_err(|e| werr(&e))?;
        let mut w = std::io::BufWriter::new(file);
        body(&mut w)?;
        w.flush().map_err(|e| werr(&e))?;
        w.get_ref().sync_all().map_err(|e| werr(&e))?;
        std::fs::rename(&tmp, out).map_err(|e| werr(&e))
    })();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}
