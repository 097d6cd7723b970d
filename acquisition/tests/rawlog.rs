//! The raw log: what is written reads back byte for byte, a torn file reads
//! up to its last whole chunk, and recovery makes it a complete MCAP.

use std::collections::BTreeMap;
use std::time::Duration;

use proptest::prelude::*;
use underfoot_acquisition::config::Compression;
use underfoot_acquisition::rawlog::{ChannelSpec, LogOptions, RawLog, Times, recover, scan};

fn spec(name: &str) -> ChannelSpec {
    ChannelSpec {
        device: name.into(),
        kind: "opengo".into(),
        raw_encoding: "opengo-udp-text".into(),
        schema_name: "underfoot.Test".into(),
        schema_json: r#"{"type":"object"}"#.into(),
        metadata: BTreeMap::from([("rate_hz".to_string(), "100".to_string())]),
    }
}

fn payload(i: u64) -> Vec<u8> {
    // Varied lengths and bytes, including ones a text layer would mangle.
    (0..(i % 37 + 1)).map(|k| (i * 31 + k * 7) as u8).collect()
}

/// Writes `n` raw messages on two devices, flushing every `flush_every`.
fn write_log(path: &std::path::Path, n: u64, flush_every: u64, finish: bool, c: Compression) {
    let opts = LogOptions {
        compression: c,
        chunk_bytes: 1 << 20,
        flush_period: Duration::from_secs(3600),
    };
    let meta = BTreeMap::from([("take".to_string(), "t1".to_string())]);
    let mut log = RawLog::create(path, opts, &[spec("a"), spec("b")], meta).unwrap();
    for i in 0..n {
        let t = Times {
            log_ns: 1_700_000_000_000_000_000 + i * 1_000_000,
            publish_ns: i * 10_000_000,
        };
        log.write_raw((i % 2) as usize, t, &payload(i)).unwrap();
        log.write_sample((i % 2) as usize, t, br#"{"time_s":0.5}"#)
            .unwrap();
        if (i + 1) % flush_every == 0 {
            log.flush().unwrap();
        }
    }
    if finish {
        log.finish().unwrap();
    } else {
        // A crash: the writer never finishes (its buffers are lost).
        std::mem::forget(log);
    }
}

/// A raw message as read back: topic, log time, publish time, bytes.
type Logged = (String, u64, u64, Vec<u8>);

fn raw_messages(path: &std::path::Path) -> (Vec<Logged>, bool) {
    let mut out = Vec::new();
    let s = scan(path, |m| {
        if m.channel.topic.ends_with("/raw") {
            out.push((
                m.channel.topic.clone(),
                m.log_time_ns,
                m.publish_time_ns,
                m.data.to_vec(),
            ));
        }
    })
    .unwrap();
    (out, s.complete)
}

#[test]
fn a_finished_log_reads_back_exactly() {
    for c in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t1.mcap");
        write_log(&path, 500, 50, true, c);
        let (msgs, complete) = raw_messages(&path);
        assert!(complete, "{c:?}");
        assert_eq!(msgs.len(), 500);
        for (i, (topic, log, publish, data)) in msgs.iter().enumerate() {
            let i = i as u64;
            assert_eq!(
                topic,
                if i.is_multiple_of(2) {
                    "a/raw"
                } else {
                    "b/raw"
                }
            );
            assert_eq!(*log, 1_700_000_000_000_000_000 + i * 1_000_000);
            assert_eq!(*publish, i * 10_000_000);
            assert_eq!(*data, payload(i));
        }
        // The summary other readers index by is there and agrees.
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.unwrap();
        assert_eq!(stats.message_count, 1000);
        assert_eq!(stats.channel_count, 4);
        let topics: Vec<_> = summary.channels.values().map(|c| c.topic.clone()).collect();
        for t in ["a/raw", "a/samples", "b/raw", "b/samples"] {
            assert!(topics.contains(&t.to_string()), "{topics:?}");
        }
    }
}

#[test]
fn a_crash_keeps_every_flushed_message_and_recovery_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t1.mcap");
    write_log(&path, 1000, 100, false, Compression::Zstd);
    // Tear the file in the middle of what follows the last flush too.
    let len = std::fs::metadata(&path).unwrap().len();
    let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    f.set_len(len - 3).unwrap();
    drop(f);
    let (msgs, complete) = raw_messages(&path);
    assert!(!complete);
    // 10 flushes of 100: at least the first 900 survive whole (the last
    // chunk was torn by 3 bytes).
    assert!(msgs.len() >= 900, "{}", msgs.len());
    for (i, m) in msgs.iter().enumerate() {
        assert_eq!(m.3, payload(i as u64));
    }
    let r = recover(&path, Compression::Zstd).unwrap();
    assert_eq!(r.scan.messages as usize, 2 * msgs.len());
    assert!(r.original.as_ref().is_some_and(|o| o.exists()));
    let (again, complete) = raw_messages(&path);
    assert!(complete);
    assert_eq!(again, msgs);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.stats.unwrap().message_count, 2 * msgs.len() as u64);
    // Recovering twice would lose the original: refused.
    assert!(recover(&path, Compression::Zstd).is_err());
}

#[test]
fn not_an_mcap_file_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"hello world, not mcap").unwrap();
    let e = scan(&path, |_| {}).unwrap_err().to_string();
    assert!(
        e.contains("x.mcap") && e.contains("not an MCAP file"),
        "{e}"
    );
}

/// The official Python MCAP reader (`pip install mcap zstandard lz4`; installed
/// by `.ci/run`) reads our logs, zstd and lz4, and finds exactly what we wrote.
#[test]
fn the_python_mcap_library_reads_our_logs() {
    use sha2::{Digest, Sha256};
    let Some(ext) = underfoot_external::needs!()
        .python(&["mcap", "zstandard", "lz4"])
        .check()
    else {
        return;
    };
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/read_mcap.py");
    for c in [Compression::Zstd, Compression::Lz4] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t1.mcap");
        write_log(&path, 300, 40, true, c);
        let o = ext.python().arg(script).arg(&path).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["profile"], "underfoot");
        assert_eq!(v["message_count"], 600);
        assert_eq!(v["metadata"]["underfoot.take"]["take"], "t1");
        for (dev, first) in [("a", 0u64), ("b", 1)] {
            let raw = &v["topics"][format!("{dev}/raw")];
            assert_eq!(raw["message_encoding"], "opengo-udp-text");
            assert!(raw["schema"].is_null());
            assert_eq!(raw["messages"], 150);
            assert_eq!(raw["metadata"]["device"], dev);
            assert_eq!(raw["metadata"]["rate_hz"], "100");
            assert_eq!(
                raw["first_log_time"],
                1_700_000_000_000_000_000u64 + first * 1_000_000
            );
            assert_eq!(raw["first_publish_time"], first * 10_000_000);
            let mut h = Sha256::new();
            for i in (first..300).step_by(2) {
                h.update(payload(i));
            }
            let expected: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
            assert_eq!(raw["sha256"], expected.as_str(), "{c:?} {dev}");
            let samples = &v["topics"][format!("{dev}/samples")];
            assert_eq!(samples["message_encoding"], "json");
            assert_eq!(samples["schema"], "underfoot.Test");
            assert_eq!(samples["schema_encoding"], "jsonschema");
            assert_eq!(samples["messages"], 150);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// Any truncation reads as a prefix of what was written, never an error.
    #[test]
    fn any_truncation_reads_as_a_prefix(cut in 0.0f64..1.0) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        write_log(&path, 300, 20, true, Compression::Lz4);
        let (all, _) = raw_messages(&path);
        let len = std::fs::metadata(&path).unwrap().len();
        let keep = 8 + ((len - 8) as f64 * cut) as u64;
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(keep).unwrap();
        drop(f);
        let (msgs, _) = raw_messages(&path);
        prop_assert!(msgs.len() <= all.len());
        prop_assert_eq!(&msgs[..], &all[..msgs.len()]);
    }
}

/// What a scan found, for comparing two readers.
#[derive(Debug, PartialEq)]
struct Found {
    messages: Vec<(String, u32, u64, u64, Vec<u8>)>,
    chunks: u64,
    readable_bytes: u64,
    complete: bool,
    stopped_by: Option<String>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    topics: Vec<String>,
}

/// The scan as it was before it streamed: the whole file in memory, through
/// mcap's linear reader, record boundaries from the framing beside it.
fn in_memory_scan(path: &std::path::Path) -> Found {
    use mcap::read::{ChunkReader, LinearReader, Options};
    use mcap::records::Record;
    let buf = std::fs::read(path).unwrap();
    let mut found = Found {
        messages: Vec::new(),
        chunks: 0,
        readable_bytes: 0,
        complete: false,
        stopped_by: None,
        metadata: Vec::new(),
        topics: Vec::new(),
    };
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let mut handle = |r: Record<'_>, found: &mut Found| match r {
        Record::Channel(c) => {
            if let std::collections::btree_map::Entry::Vacant(e) = channels.entry(c.id) {
                found.topics.push(c.topic.clone());
                e.insert(c.topic);
            }
        }
        Record::Message { header, data } => found.messages.push((
            channels[&header.channel_id].clone(),
            header.sequence,
            header.log_time,
            header.publish_time,
            data.into_owned(),
        )),
        Record::Metadata(m) => found.metadata.push((m.name, m.metadata)),
        Record::Footer(_) => found.complete = true,
        _ => {}
    };
    let mut offset = 8usize;
    for rec in LinearReader::new_with_options(&buf, Options::IgnoreEndMagic.into()).unwrap() {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                found.stopped_by = Some(e.to_string());
                break;
            }
        };
        let len = 9 + u64::from_le_bytes(buf[offset + 1..offset + 9].try_into().unwrap()) as usize;
        if let Record::Chunk { header, data } = rec {
            let inner: Result<Vec<_>, _> = match ChunkReader::new(header, &data) {
                Ok(r) => r.collect(),
                Err(e) => Err(e),
            };
            match inner {
                Ok(inner) => {
                    found.chunks += 1;
                    for r in inner {
                        handle(r, &mut found);
                    }
                }
                Err(e) => {
                    found.stopped_by = Some(e.to_string());
                    break;
                }
            }
        } else {
            handle(rec, &mut found);
        }
        offset += len;
        found.readable_bytes = offset as u64;
    }
    if found.complete {
        found.readable_bytes = buf.len() as u64;
    }
    found
}

fn streaming_scan(path: &std::path::Path) -> Found {
    let mut messages = Vec::new();
    let s = scan(path, |m| {
        messages.push((
            m.channel.topic.clone(),
            m.sequence,
            m.log_time_ns,
            m.publish_time_ns,
            m.data.to_vec(),
        ))
    })
    .unwrap();
    Found {
        messages,
        chunks: s.chunks,
        readable_bytes: s.readable_bytes,
        complete: s.complete,
        stopped_by: s.stopped_by,
        metadata: s.metadata,
        topics: s.channels.iter().map(|c| c.topic.clone()).collect(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// The streaming scan finds what reading the whole file into memory
    /// found, wherever a finished or crashed log is cut: the same messages,
    /// chunks, readable bytes and metadata, and it stops for the same reason
    /// (now naming the byte where the unreadable record starts).
    #[test]
    fn the_streaming_scan_finds_what_the_in_memory_one_did(
        cut in 0.0f64..1.0,
        compression in 0usize..3,
        finish in any::<bool>(),
    ) {
        let c = [Compression::Zstd, Compression::Lz4, Compression::None][compression];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        write_log(&path, 400, 30, finish, c);
        let len = std::fs::metadata(&path).unwrap().len();
        // Whole files too: a tenth of the cases keep every byte.
        let keep = if cut > 0.9 { len } else { 8 + ((len - 8) as f64 * cut / 0.9) as u64 };
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(keep).unwrap();
        drop(f);
        let mut old = in_memory_scan(&path);
        let mut new = streaming_scan(&path);
        match (&old.stopped_by, &new.stopped_by) {
            (None, None) => {}
            (Some(o), Some(n)) => prop_assert_eq!(
                n,
                &format!("the record at byte {}: {o}", old.readable_bytes)
            ),
            (o, n) => prop_assert!(false, "stopped: {:?} then, {:?} now", o, n),
        }
        old.stopped_by = None;
        new.stopped_by = None;
        prop_assert_eq!(new, old);
    }
}
