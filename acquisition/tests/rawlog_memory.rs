//! Scanning and recovering a take stream the file: a 200 MB take torn by a
//! crash scans and recovers with the heap never holding more than a bounded
//! amount (a few chunks), not the file. The heap is measured by a counting
//! global allocator, which is why this test has a binary of its own.

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};
use underfoot_acquisition::config::Compression;
use underfoot_acquisition::rawlog::{
    ChannelSpec, LogOptions, LoggedMessage, RawLog, Times, recover, scan,
};

/// The system allocator, counting the bytes live now and the most live since
/// the last [`reset_peak`].
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let live = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

// SAFETY: every call is forwarded to `System` with the caller's arguments
// unchanged; the counters only observe the sizes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded as is; the caller upholds `alloc`'s contract.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator (so from `System`) with `layout`.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as for `dealloc`; `new_size` is the caller's, checked by it.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                grew(new_size - layout.size());
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Tests of this binary run one at a time: the counters are process-wide.
static SERIAL: Mutex<()> = Mutex::new(());

/// Starts a measurement: the peak is what is live now.
fn reset_peak() -> usize {
    let live = LIVE.load(Ordering::Relaxed);
    PEAK.store(live, Ordering::Relaxed);
    live
}

/// The most bytes live since [`reset_peak`], above what was live then.
fn peak_above(base: usize) -> usize {
    PEAK.load(Ordering::Relaxed).saturating_sub(base)
}

const MB: usize = 1 << 20;

fn spec(k: usize) -> ChannelSpec {
    ChannelSpec {
        device: format!("dev{k}"),
        kind: "xbus".into(),
        raw_encoding: "xbus-frame".into(),
        schema_name: "underfoot.Test".into(),
        schema_json: r#"{"type":"object"}"#.into(),
        metadata: BTreeMap::from([("rate_hz".to_string(), "100".to_string())]),
    }
}

/// Writes a take of about `bytes` on 8 devices from incompressible payloads
/// (so that the file is as large as what it holds), flushing (closing a
/// chunk) every 4 MB as the recorder's chunk size does, and then crashes:
/// the writer never finishes and the file is torn inside its last chunk.
fn write_torn_take(path: &Path, bytes: usize, compression: Compression) {
    const DEVICES: usize = 8;
    const PAYLOAD: usize = 32 << 10;
    let opts = LogOptions {
        compression,
        chunk_bytes: 4 << 20,
        flush_period: Duration::from_secs(3600),
    };
    let specs: Vec<ChannelSpec> = (0..DEVICES).map(spec).collect();
    let meta = BTreeMap::from([("take".to_string(), "t1".to_string())]);
    let mut log = RawLog::create(path, opts, &specs, meta).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut data = vec![0u8; PAYLOAD];
    for i in 0..(bytes / PAYLOAD) as u64 {
        rng.fill_bytes(&mut data);
        let t = Times {
            log_ns: 1_700_000_000_000_000_000 + i * 1_000_000,
            publish_ns: i * 1_000_000,
        };
        let dev = (i % DEVICES as u64) as usize;
        log.write_raw(dev, t, &data).unwrap();
        log.write_sample(dev, t, br#"{"time_s":0.5}"#).unwrap();
        if (i + 1) % 96 == 0 {
            log.flush().unwrap();
        }
    }
    // A crash: buffers lost, no summary.
    std::mem::forget(log);
    let len = std::fs::metadata(path).unwrap().len();
    let f = std::fs::OpenOptions::new().write(true).open(path).unwrap();
    f.set_len(len - 1000).unwrap();
}

/// Every message's topic, sequence, times and bytes, hashed in file order
/// (held as a digest, so that the test itself keeps no copy of the take).
#[derive(Default)]
struct Digests {
    hash: Sha256,
    per_topic: BTreeMap<String, u64>,
}

impl Digests {
    fn add(&mut self, m: &LoggedMessage<'_>) {
        self.hash.update(m.channel.topic.as_bytes());
        self.hash.update(m.sequence.to_le_bytes());
        self.hash.update(m.log_time_ns.to_le_bytes());
        self.hash.update(m.publish_time_ns.to_le_bytes());
        self.hash.update((m.data.len() as u64).to_le_bytes());
        self.hash.update(m.data);
        *self.per_topic.entry(m.channel.topic.clone()).or_default() += 1;
    }
}

fn bounded_memory(compression: Compression) {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    const FILE: usize = 200 * MB;
    // A few chunks' worth (each 4 MB compressed, 4 MB of records, and the
    // recovered file's own chunk and indexes): far below the file's size.
    const BOUND: usize = 64 * MB;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t1.mcap");
    write_torn_take(&path, FILE, compression);
    let file_bytes = std::fs::metadata(&path).unwrap().len();
    assert!(file_bytes > 190 * MB as u64, "{file_bytes}");

    let mut before = Digests::default();
    let base = reset_peak();
    let s = scan(&path, |m| before.add(m)).unwrap();
    let scan_peak = peak_above(base);
    assert!(!s.complete);
    assert!(s.stopped_by.is_some());
    assert!(s.messages > 5000, "{}", s.messages);
    assert!(
        scan_peak < BOUND,
        "scanning a {file_bytes}-byte take held {scan_peak} bytes at its peak"
    );

    let base = reset_peak();
    let r = recover(&path, Compression::Zstd).unwrap();
    let recover_peak = peak_above(base);
    assert!(
        recover_peak < BOUND,
        "recovering a {file_bytes}-byte take held {recover_peak} bytes at its peak"
    );
    assert_eq!(r.scan.messages, s.messages);
    assert_eq!(r.scan.chunks, s.chunks);
    assert_eq!(r.per_topic, before.per_topic);

    // The recovered file is whole and holds exactly what the torn one did.
    let mut after = Digests::default();
    let s2 = scan(&path, |m| after.add(m)).unwrap();
    assert!(s2.complete);
    assert_eq!(s2.messages, s.messages);
    assert_eq!(after.per_topic, before.per_topic);
    assert_eq!(after.hash.finalize(), before.hash.finalize());
    eprintln!(
        "{compression:?}: {file_bytes} bytes, {} messages: peak heap {:.1} MB scanning, {:.1} MB recovering",
        s.messages,
        scan_peak as f64 / MB as f64,
        recover_peak as f64 / MB as f64
    );
}

#[test]
fn a_200_mb_torn_take_scans_and_recovers_in_bounded_memory_zstd() {
    bounded_memory(Compression::Zstd);
}

#[test]
fn a_200_mb_torn_take_scans_and_recovers_in_bounded_memory_uncompressed() {
    bounded_memory(Compression::None);
}
