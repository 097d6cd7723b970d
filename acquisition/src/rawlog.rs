//! A take's raw log: one MCAP file, chunked and compressed, CRCs on.
//!
//! Per device two channels: `<name>/raw`, whose messages are the device's
//! bytes exactly as received (`log_time` the host receive time, ns since the
//! Unix epoch; `publish_time` the device time where it has one, else the log
//! time), and `<name>/samples`, decoded JSON with a JSON Schema. The file is
//! wrapped so that the writer's flush (which closes the chunk) also fsyncs
//! it, and the recorder flushes every period: a crash loses at most one
//! period. [`scan`] reads a file up to its last whole chunk, which is what
//! [`recover`] keeps. The format is documented in `docs/raw-log.md`.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{self, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicI32, Ordering};
use std::time::{Duration, Instant};

use mcap::read::ChunkReader;
use mcap::records::{MessageHeader, Metadata, Record};
use serde::Serialize;

use crate::config::Compression;
use crate::error::{AcqError, is_disk_full};

/// The MCAP `profile` of our takes.
pub const PROFILE: &str = "underfoot";
/// The metadata record holding the take: subject, take name, config.
pub const TAKE_METADATA: &str = "underfoot.take";

/// What the recorder knows of a device's channels before the first byte.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelSpec {
    /// The device's name: topics `<device>/raw` and `<device>/samples`.
    pub device: String,
    /// `mvn`, `opengo`, `xbus` or `ble`.
    pub kind: String,
    /// The raw channel's message encoding (what the bytes are), e.g. `mvn-mxtp`.
    pub raw_encoding: String,
    /// The samples' JSON Schema name and text.
    pub schema_name: String,
    pub schema_json: String,
    /// Copied onto both channels (layout, rates, addresses: what decoding needs).
    pub metadata: BTreeMap<String, String>,
}

#[derive(Clone, Copy, Debug)]
pub struct LogOptions {
    pub compression: Compression,
    pub chunk_bytes: u64,
    pub flush_period: Duration,
}

impl Default for LogOptions {
    fn default() -> Self {
        LogOptions {
            compression: Compression::Zstd,
            chunk_bytes: 4 << 20,
            flush_period: Duration::from_millis(250),
        }
    }
}

/// A file whose flush is a flush to the disk (fsync of the data).
pub struct SyncedFile {
    inner: BufWriter<File>,
    written: u64,
    /// The OS error of the last failed write or flush (0: none), shared
    /// with the log: mcap reports an I/O error met while writing a record
    /// as a parse error, which would hide a full disk.
    os_error: Arc<AtomicI32>,
}

impl SyncedFile {
    pub fn new(file: File) -> SyncedFile {
        SyncedFile {
            inner: BufWriter::with_capacity(1 << 20, file),
            written: 0,
            os_error: Arc::new(AtomicI32::new(0)),
        }
    }

    fn keep(&self, e: io::Error) -> io::Error {
        if let Some(code) = e.raw_os_error() {
            self.os_error.store(code, Ordering::Relaxed);
        }
        e
    }
}

impl Write for SyncedFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf).map_err(|e| self.keep(e))?;
        self.written += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush().map_err(|e| self.keep(e))?;
        self.inner.get_ref().sync_data().map_err(|e| self.keep(e))
    }
}

impl Seek for SyncedFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        // A seek writes out the buffer first: on a full disk it is the seek
        // that fails, inside binrw's writing of a chunk header, which mcap
        // then reports as a parse error.
        self.inner.seek(pos).map_err(|e| self.keep(e))
    }
}

/// Per channel, what the log holds so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ChannelCount {
    pub messages: u64,
    pub bytes: u64,
}

/// The writer of one take.
pub struct RawLog {
    path: PathBuf,
    writer: Option<mcap::Writer<SyncedFile>>,
    /// Per device: (raw channel id, samples channel id).
    ids: Vec<(u16, u16)>,
    /// Per device: (raw, samples) counts, also the MCAP sequence numbers.
    counts: Vec<(ChannelCount, ChannelCount)>,
    period: Duration,
    last_flush: Instant,
    flushes: u64,
    /// The file's last OS error (see [`SyncedFile`]).
    os_error: Arc<AtomicI32>,
    /// The file's (device, inode) when created, to tell whether the path
    /// still names it.
    identity: Option<(u64, u64)>,
}

#[cfg(unix)]
fn identity(m: &fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn identity(_: &fs::Metadata) -> Option<(u64, u64)> {
    None
}

/// When a message was received and what the device said its time was, ns
/// since the Unix epoch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Times {
    pub log_ns: u64,
    pub publish_ns: u64,
}

impl RawLog {
    /// Creates the take's file (refusing to replace one) with its channels and
    /// the take's metadata record.
    pub fn create(
        path: &Path,
        options: LogOptions,
        devices: &[ChannelSpec],
        take_metadata: BTreeMap<String, String>,
    ) -> Result<RawLog, AcqError> {
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| AcqError::io(path, e))?;
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        let opts = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(format!("underfoot {}", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .chunk_size(Some(options.chunk_bytes))
            .calculate_chunk_crcs(true)
            .calculate_data_section_crc(true)
            .calculate_summary_section_crc(true);
        let created = file.metadata().ok().as_ref().and_then(identity);
        let synced = SyncedFile::new(file);
        let os_error = Arc::clone(&synced.os_error);
        let mcap_err = |e: mcap::McapError| map_write(path, e, &os_error);
        let mut w = opts.create(synced).map_err(mcap_err)?;
        w.write_metadata(&Metadata {
            name: TAKE_METADATA.into(),
            metadata: take_metadata,
        })
        .map_err(mcap_err)?;
        let mut ids = Vec::with_capacity(devices.len());
        for d in devices {
            let mut meta = d.metadata.clone();
            meta.insert("device".into(), d.device.clone());
            meta.insert("kind".into(), d.kind.clone());
            let raw = w
                .add_channel(0, &format!("{}/raw", d.device), &d.raw_encoding, &meta)
                .map_err(mcap_err)?;
            let schema = w
                .add_schema(&d.schema_name, "jsonschema", d.schema_json.as_bytes())
                .map_err(mcap_err)?;
            let samples = w
                .add_channel(schema, &format!("{}/samples", d.device), "json", &meta)
                .map_err(mcap_err)?;
            ids.push((raw, samples));
        }
        let mut log = RawLog {
            path: path.to_path_buf(),
            writer: Some(w),
            counts: vec![Default::default(); ids.len()],
            ids,
            period: options.flush_period,
            last_flush: Instant::now(),
            flushes: 0,
            os_error,
            identity: created,
        };
        // The channels are on disk before the first sample.
        log.flush()?;
        Ok(log)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// True when the log's path no longer names the file this log writes
    /// (another program moved or replaced it): whatever is written goes to
    /// the moved file, not to the path.
    pub fn replaced(&self) -> bool {
        match self.identity {
            Some(id) => fs::metadata(&self.path)
                .ok()
                .as_ref()
                .and_then(identity)
                .is_none_or(|now| now != id),
            None => false,
        }
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<SyncedFile>, AcqError> {
        self.writer.as_mut().ok_or_else(|| AcqError::Mcap {
            path: self.path.clone(),
            what: "the log was closed by an earlier error".into(),
        })
    }

    fn fail(&mut self, e: mcap::McapError) -> AcqError {
        // A writer that failed once cannot be trusted to write a consistent
        // record again; what it flushed before stays readable.
        if let Some(w) = self.writer.take() {
            std::mem::forget(w);
        }
        map_write(&self.path, e, &self.os_error)
    }

    fn write(
        &mut self,
        device: usize,
        samples: bool,
        t: Times,
        data: &[u8],
    ) -> Result<(), AcqError> {
        let (raw_id, samples_id) = self.ids[device];
        let count = if samples {
            &mut self.counts[device].1
        } else {
            &mut self.counts[device].0
        };
        let header = MessageHeader {
            channel_id: if samples { samples_id } else { raw_id },
            sequence: count.messages as u32,
            log_time: t.log_ns,
            publish_time: t.publish_ns,
        };
        count.messages += 1;
        count.bytes += data.len() as u64;
        let r = self.writer()?.write_to_known_channel(&header, data);
        r.map_err(|e| self.fail(e))
    }

    /// Appends a device's bytes as received.
    pub fn write_raw(&mut self, device: usize, t: Times, data: &[u8]) -> Result<(), AcqError> {
        self.write(device, false, t, data)
    }

    /// Appends a decoded sample (JSON text matching the channel's schema).
    pub fn write_sample(&mut self, device: usize, t: Times, json: &[u8]) -> Result<(), AcqError> {
        self.write(device, true, t, json)
    }

    /// Closes the chunk and fsyncs the file.
    pub fn flush(&mut self) -> Result<(), AcqError> {
        let r = self.writer()?.flush();
        r.map_err(|e| self.fail(e))?;
        self.last_flush = Instant::now();
        self.flushes += 1;
        Ok(())
    }

    /// Flushes when a period has passed since the last flush; true if it did.
    pub fn flush_if_due(&mut self) -> Result<bool, AcqError> {
        if self.last_flush.elapsed() >= self.period {
            self.flush()?;
            return Ok(true);
        }
        Ok(false)
    }

    /// Time until the next flush is due.
    pub fn until_flush(&self) -> Duration {
        self.period.saturating_sub(self.last_flush.elapsed())
    }

    pub fn counts(&self, device: usize) -> (ChannelCount, ChannelCount) {
        self.counts[device]
    }

    pub fn flushes(&self) -> u64 {
        self.flushes
    }

    /// Writes the summary (indexes, statistics, CRCs) and syncs: the file is
    /// then complete.
    pub fn finish(mut self) -> Result<u64, AcqError> {
        let mut w = self.writer.take().ok_or_else(|| AcqError::Mcap {
            path: self.path.clone(),
            what: "the log was closed by an earlier error".into(),
        })?;
        w.finish()
            .map_err(|e| map_write(&self.path, e, &self.os_error))?;
        let mut f = w.into_inner();
        f.flush().map_err(|e| AcqError::io(&self.path, e))?;
        Ok(f.written)
    }
}

/// [`map_mcap`] for an error met writing `path`, where the file's own last
/// OS error tells a full disk that mcap reported as something else.
fn map_write(path: &Path, e: mcap::McapError, os_error: &AtomicI32) -> AcqError {
    let code = os_error.load(Ordering::Relaxed);
    if !matches!(e, mcap::McapError::Io(_)) && code != 0 {
        let io = io::Error::from_raw_os_error(code);
        if is_disk_full(&io) {
            return AcqError::DiskFull {
                path: path.to_path_buf(),
                bytes: fs::metadata(path).map_or(0, |m| m.len()),
                source: io,
            };
        }
    }
    map_mcap(path, e)
}

fn map_mcap(path: &Path, e: mcap::McapError) -> AcqError {
    // What a reader will find: the file's length on disk.
    let bytes = fs::metadata(path).map_or(0, |m| m.len());
    match e {
        mcap::McapError::Io(io) if is_disk_full(&io) => AcqError::DiskFull {
            path: path.to_path_buf(),
            bytes,
            source: io,
        },
        mcap::McapError::Io(io) => AcqError::io(path, io),
        other => AcqError::Mcap {
            path: path.to_path_buf(),
            what: other.to_string(),
        },
    }
}

/// A channel as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: Option<String>,
    pub schema_encoding: Option<String>,
    pub schema_data: Option<Vec<u8>>,
    pub metadata: BTreeMap<String, String>,
}

impl ChannelInfo {
    /// `(device, "raw" | "samples")` of our topics.
    pub fn device_and_stream(&self) -> Option<(&str, &str)> {
        self.topic.rsplit_once('/')
    }
}

/// A message as read back.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedMessage<'a> {
    pub channel: &'a ChannelInfo,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
    pub data: &'a [u8],
}

/// What a scan found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ScanSummary {
    pub file_bytes: u64,
    /// Bytes up to the end of the last whole record.
    pub readable_bytes: u64,
    pub chunks: u64,
    pub messages: u64,
    /// The file ends with a footer and its magic (a finished take).
    pub complete: bool,
    /// Why reading stopped early, if it did (a torn chunk after a crash).
    pub stopped_by: Option<String>,
    pub first_log_time_ns: Option<u64>,
    pub last_log_time_ns: Option<u64>,
    #[serde(skip)]
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    #[serde(skip)]
    pub channels: Vec<ChannelInfo>,
}

/// Bytes read from the file at a time (the reader's buffer).
const READ_BUFFER_BYTES: usize = 1 << 20;

/// Schemas and channels seen so far, in file order.
#[derive(Default)]
struct Seen {
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: Vec<ChannelInfo>,
}

/// Reads a take's log in file order up to its last whole chunk, calling
/// `visit` with each message. A torn end (a crash mid-write) is not an
/// error: it is where [`ScanSummary::stopped_by`] says reading stopped.
///
/// The file is streamed record by record through a buffered reader: what is
/// held at once is one record (a chunk, compressed, and its records,
/// decompressed), never the file, so a take of any length scans in the
/// memory of its largest chunk.
pub fn scan(
    path: &Path,
    mut visit: impl FnMut(&LoggedMessage<'_>),
) -> Result<ScanSummary, AcqError> {
    let file = File::open(path).map_err(|e| AcqError::io(path, e))?;
    let file_bytes = file.metadata().map_err(|e| AcqError::io(path, e))?.len();
    let mut input = BufReader::with_capacity(READ_BUFFER_BYTES, file);
    let mut summary = ScanSummary {
        file_bytes,
        ..ScanSummary::default()
    };
    let mut magic = [0u8; 8];
    let has_magic = file_bytes >= 8
        && match input.read_exact(&mut magic) {
            Ok(()) => true,
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => false,
            Err(e) => return Err(read_error(path, 0, e)),
        };
    if !has_magic || magic != *mcap::MAGIC {
        return Err(AcqError::Mcap {
            path: path.to_path_buf(),
            what: "not an MCAP file (no magic at byte 0)".into(),
        });
    }
    let mut seen = Seen::default();
    // One record's body at a time; its capacity is reused.
    let mut body: Vec<u8> = Vec::new();
    let mut offset: u64 = 8;
    // The framing is walked here (opcode, u64 length, body) with the checks
    // mcap's own linear reader makes, so that a torn file stops where, and
    // for the reason, it always did; each body is then parsed by mcap.
    loop {
        let remaining = file_bytes - offset;
        if remaining == 0 {
            break;
        }
        let stop = |summary: &mut ScanSummary, e: &dyn std::fmt::Display| {
            summary.stopped_by = Some(format!("the record at byte {offset}: {e}"));
        };
        let mut head = [0u8; 9];
        if remaining < head.len() as u64 {
            stop(&mut summary, &mcap::McapError::UnexpectedEof);
            break;
        }
        match input.read_exact(&mut head) {
            Ok(()) => {}
            // The file shrank under us: what is left is a torn end.
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => {
                stop(&mut summary, &mcap::McapError::UnexpectedEof);
                break;
            }
            Err(e) => return Err(read_error(path, offset, e)),
        }
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        if len > file_bytes {
            // A length no file this size can hold (a chunk whose header the
            // writer never came back to fill in): nothing is allocated for it.
            stop(
                &mut summary,
                &mcap::McapError::RecordTooLarge { opcode, len },
            );
            break;
        }
        if len > remaining - head.len() as u64 {
            stop(&mut summary, &mcap::McapError::UnexpectedEof);
            break;
        }
        body.clear();
        match read_body(&mut input, len, &mut body) {
            Ok(true) => {}
            Ok(false) => {
                stop(&mut summary, &mcap::McapError::UnexpectedEof);
                break;
            }
            Err(e) => return Err(read_error(path, offset + head.len() as u64, e)),
        }
        let rec = match mcap::parse_record(opcode, &body) {
            Ok(r) => r,
            Err(e) => {
                stop(&mut summary, &e);
                break;
            }
        };
        let fail = |what: String| AcqError::Mcap {
            path: path.to_path_buf(),
            what: format!("the record at byte {offset}: {what}"),
        };
        let footer = matches!(rec, Record::Footer(_));
        if let Record::Chunk { header, data } = rec {
            // A chunk is kept whole or not at all: its CRC covers it.
            let reader = match ChunkReader::new(header, &data) {
                Ok(r) => r,
                Err(e) => {
                    stop(&mut summary, &e);
                    break;
                }
            };
            let mut inner = Vec::new();
            let mut bad = None;
            for r in reader {
                match r {
                    Ok(r) => inner.push(r),
                    Err(e) => {
                        bad = Some(e);
                        break;
                    }
                }
            }
            if let Some(e) = bad {
                stop(&mut summary, &e);
                break;
            }
            summary.chunks += 1;
            for r in inner {
                handle_record(r, &mut summary, &mut seen, &mut visit).map_err(fail)?;
            }
        } else {
            handle_record(rec, &mut summary, &mut seen, &mut visit).map_err(fail)?;
        }
        offset += head.len() as u64 + len;
        summary.readable_bytes = offset;
        if footer {
            // What follows the footer is its magic: the file is whole.
            break;
        }
    }
    if summary.complete {
        summary.readable_bytes = summary.file_bytes;
    }
    summary.channels = seen.channels;
    Ok(summary)
}

/// Reads `len` bytes into `body`; false if the file ended first.
fn read_body(input: &mut impl Read, len: u64, body: &mut Vec<u8>) -> io::Result<bool> {
    // The length was checked against the file's size: this much is there.
    body.reserve_exact(usize::try_from(len).map_err(io::Error::other)?);
    let n = input.take(len).read_to_end(body)?;
    Ok(n as u64 == len)
}

fn read_error(path: &Path, offset: u64, e: io::Error) -> AcqError {
    AcqError::io(
        path,
        io::Error::new(e.kind(), format!("reading at byte {offset}: {e}")),
    )
}

/// Takes one record (of the file, or of a chunk) into the summary; an error
/// is a log that breaks the format's rules, not a torn end.
fn handle_record(
    rec: Record<'_>,
    summary: &mut ScanSummary,
    seen: &mut Seen,
    visit: &mut impl FnMut(&LoggedMessage<'_>),
) -> Result<(), String> {
    match rec {
        Record::Schema { header, data } => {
            seen.schemas
                .insert(header.id, (header.name, header.encoding, data.into_owned()));
        }
        // A channel record repeated (in the summary) is the same channel.
        Record::Channel(c) if !seen.channels.iter().any(|x| x.id == c.id) => {
            let s = seen.schemas.get(&c.schema_id);
            seen.channels.push(ChannelInfo {
                id: c.id,
                topic: c.topic,
                message_encoding: c.message_encoding,
                schema_name: s.map(|s| s.0.clone()),
                schema_encoding: s.map(|s| s.1.clone()),
                schema_data: s.map(|s| s.2.clone()),
                metadata: c.metadata,
            });
        }
        Record::Message { header, data } => {
            let Some(channel) = seen.channels.iter().find(|c| c.id == header.channel_id) else {
                return Err(format!(
                    "message on channel {} before its channel record",
                    header.channel_id
                ));
            };
            summary.messages += 1;
            summary.first_log_time_ns = Some(
                summary
                    .first_log_time_ns
                    .map_or(header.log_time, |t| t.min(header.log_time)),
            );
            summary.last_log_time_ns = Some(
                summary
                    .last_log_time_ns
                    .map_or(header.log_time, |t| t.max(header.log_time)),
            );
            visit(&LoggedMessage {
                channel,
                sequence: header.sequence,
                log_time_ns: header.log_time,
                publish_time_ns: header.publish_time,
                data: &data,
            });
        }
        Record::Metadata(m) => summary.metadata.push((m.name, m.metadata)),
        Record::Footer(_) => summary.complete = true,
        _ => {}
    }
    Ok(())
}

/// What [`recover`] did with an interrupted take.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Recovery {
    pub file: PathBuf,
    /// The interrupted original, kept beside it; none where the log was
    /// already finished and nothing was rewritten.
    pub original: Option<PathBuf>,
    pub scan: ScanSummary,
    /// Messages kept per topic.
    pub per_topic: BTreeMap<String, u64>,
}

/// `<file><suffix>`, beside the take's log.
fn beside(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(suffix);
    PathBuf::from(name)
}

/// Where [`recover`] keeps the interrupted original: `<file>.interrupted`.
pub fn interrupted_path(path: &Path) -> PathBuf {
    beside(path, ".interrupted")
}

/// Where a recovered copy is written before it replaces the log:
/// `<file>.recovering`. One left behind is a recovery that did not finish.
pub fn recovering_path(path: &Path) -> PathBuf {
    beside(path, ".recovering")
}

/// Where a shorter copy goes when the fuller `.interrupted` file takes its
/// place: `<file>.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    beside(path, ".partial")
}

/// Makes the folder's entries (renames, links) durable.
pub fn sync_dir_of(path: &Path) -> Result<(), AcqError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| AcqError::io(dir, e))
}

/// Messages per topic and the scan of a log, read through once.
pub fn count_topics(path: &Path) -> Result<(ScanSummary, BTreeMap<String, u64>), AcqError> {
    let mut per_topic: BTreeMap<String, u64> = BTreeMap::new();
    let s = scan(path, |m| {
        *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
    })?;
    Ok((s, per_topic))
}

/// Rewrites an interrupted take's log with everything up to its last whole
/// chunk and a summary, so that indexed readers open it; the original is kept
/// as `<file>.interrupted`.
///
/// Each step leaves a state a rerun can tell apart, and the log's path
/// never holds less than it did: the copy is written to `<file>.recovering`
/// and fsynced, the original is hard-linked to `<file>.interrupted` (renamed
/// where the file system has no hard links), and only then does the copy
/// replace the log by a rename. [`crate::recover::recover_session`] finishes
/// whatever a crash left halfway.
pub fn recover(path: &Path, compression: Compression) -> Result<Recovery, AcqError> {
    let original = interrupted_path(path);
    if original.exists() {
        return Err(AcqError::Other(format!(
            "{} exists: this take was already recovered once; move it away to recover again",
            original.display()
        )));
    }
    let tmp = recovering_path(path);
    let (scan, per_topic) = rewrite(path, &tmp, compression)?;
    keep_original(path, &original)?;
    fs::rename(&tmp, path).map_err(|e| AcqError::io(path, e))?;
    sync_dir_of(path)?;
    Ok(Recovery {
        file: path.to_path_buf(),
        original: Some(original),
        scan,
        per_topic,
    })
}

/// Keeps the log at `path` as `original` too, durably.
fn keep_original(path: &Path, original: &Path) -> Result<(), AcqError> {
    match fs::hard_link(path, original) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
            return Err(AcqError::io(original, e));
        }
        // FAT and exFAT (a lab's USB disk) have no hard links: the original
        // moves instead, and a crash before the copy's rename leaves only
        // `.interrupted`, which a rerun recovers from.
        Err(_) => fs::rename(path, original).map_err(|e| AcqError::io(path, e))?,
    }
    sync_dir_of(path)
}

/// Writes what `source` holds up to its last whole chunk into `tmp` (a
/// stale one is replaced) as a finished MCAP, fsynced.
///
/// The source is streamed ([`scan`]) and each message written to the new
/// file as it is read: memory holds a chunk of each and the new file's index
/// (a few kB per 4 MiB chunk), never the take.
pub fn rewrite(
    source: &Path,
    tmp: &Path,
    compression: Compression,
) -> Result<(ScanSummary, BTreeMap<String, u64>), AcqError> {
    let path = source;
    let tmp = tmp.to_path_buf();
    let _ = fs::remove_file(&tmp);
    let file = File::options()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| AcqError::io(&tmp, e))?;
    let compression = match compression {
        Compression::Zstd => Some(mcap::Compression::Zstd),
        Compression::Lz4 => Some(mcap::Compression::Lz4),
        Compression::None => None,
    };
    let mut w = mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(format!(
            "underfoot {} (recovered)",
            env!("CARGO_PKG_VERSION")
        ))
        .compression(compression)
        // The recorder's chunk size, not mcap's 768 KiB default: the writer
        // holds an index entry per chunk (about 3 KB with 120 channels) until
        // the summary, the one part of a recovery's memory that grows with the
        // take; with 4 MiB chunks an hour of 60 devices needs about 20 MB.
        .chunk_size(Some(LogOptions::default().chunk_bytes))
        .calculate_chunk_crcs(true)
        .calculate_data_section_crc(true)
        .calculate_summary_section_crc(true)
        .create(SyncedFile::new(file))
        .map_err(|e| map_mcap(&tmp, e))?;
    let mut ids: BTreeMap<u16, u16> = BTreeMap::new();
    let mut per_topic: BTreeMap<String, u64> = BTreeMap::new();
    let mut failure: Option<mcap::McapError> = None;
    let scan_result = scan(path, |m| {
        if failure.is_some() {
            return;
        }
        let r = (|| -> Result<(), mcap::McapError> {
            let id = match ids.get(&m.channel.id) {
                Some(id) => *id,
                None => {
                    let schema = match (&m.channel.schema_name, &m.channel.schema_data) {
                        (Some(n), Some(d)) => {
                            w.add_schema(n, m.channel.schema_encoding.as_deref().unwrap_or(""), d)?
                        }
                        _ => 0,
                    };
                    let id = w.add_channel(
                        schema,
                        &m.channel.topic,
                        &m.channel.message_encoding,
                        &m.channel.metadata,
                    )?;
                    ids.insert(m.channel.id, id);
                    id
                }
            };
            *per_topic.entry(m.channel.topic.clone()).or_default() += 1;
            w.write_to_known_channel(
                &MessageHeader {
                    channel_id: id,
                    sequence: m.sequence,
                    log_time: m.log_time_ns,
                    publish_time: m.publish_time_ns,
                },
                m.data,
            )
        })();
        if let Err(e) = r {
            failure = Some(e);
        }
    });
    let scan = match scan_result {
        Ok(s) => s,
        Err(e) => {
            drop(w);
            let _ = fs::remove_file(&tmp);
            return Err(e);
        }
    };
    if let Some(e) = failure {
        drop(w);
        let _ = fs::remove_file(&tmp);
        return Err(map_mcap(&tmp, e));
    }
    // Channels without messages and the metadata records come after: their
    // order does not matter to readers, which index by id and name.
    for c in &scan.channels {
        if let std::collections::btree_map::Entry::Vacant(slot) = ids.entry(c.id) {
            let schema = match (&c.schema_name, &c.schema_data) {
                (Some(n), Some(d)) => w
                    .add_schema(n, c.schema_encoding.as_deref().unwrap_or(""), d)
                    .map_err(|e| map_mcap(&tmp, e))?,
                _ => 0,
            };
            let id = w
                .add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                .map_err(|e| map_mcap(&tmp, e))?;
            slot.insert(id);
        }
    }
    for (name, metadata) in &scan.metadata {
        w.write_metadata(&Metadata {
            name: name.clone(),
            metadata: metadata.clone(),
        })
        .map_err(|e| map_mcap(&tmp, e))?;
    }
    w.finish().map_err(|e| map_mcap(&tmp, e))?;
    let mut f = w.into_inner();
    // SyncedFile's flush is an fsync: the copy is whole on disk before
    // anything is renamed.
    f.flush().map_err(|e| AcqError::io(&tmp, e))?;
    drop(f);
    Ok((scan, per_topic))
}

/// The channel of a topic in a scanned log.
pub fn channel<'a>(channels: &'a [ChannelInfo], topic: &str) -> Option<&'a ChannelInfo> {
    channels.iter().find(|c| c.topic == topic)
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    #[test]
    fn a_seek_that_meets_a_full_disk_keeps_its_os_error() {
        // /dev/full refuses every write with ENOSPC (28); the bytes wait in
        // the buffer until the seek writes them out.
        let file = File::options().write(true).open("/dev/full").unwrap();
        let mut f = SyncedFile::new(file);
        f.write_all(b"chunk header").unwrap();
        let e = f.stream_position().unwrap_err();
        assert_eq!(e.raw_os_error(), Some(28));
        assert_eq!(f.os_error.load(Ordering::Relaxed), 28);
        // mcap's error for it is not an I/O error (a parse error, which
        // needs binrw to build here; any non-I/O error takes the same path).
        let mcap_err = mcap::McapError::InvalidSchemaId;
        let path = Path::new("/dev/full");
        assert!(matches!(
            map_write(path, mcap_err, &f.os_error),
            AcqError::DiskFull { .. }
        ));
    }
}
