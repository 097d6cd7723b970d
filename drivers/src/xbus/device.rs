//! An MTi on a serial port: the configuration exchange (blocking, with
//! timeouts and retries), then an async stream of stamped samples.
//!
//! The serial port is read by blocking calls on a std thread of its own, which
//! decodes, stamps and counts, and hands samples to the caller's tokio runtime
//! through a bounded channel; the thread ends when the device is dropped or
//! the port fails.

use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread;
use std::time::{Duration, Instant};

use serialport::SerialPort;
use tokio::sync::mpsc;

use super::XbusError;
use super::frame::{DecodeEvent, FrameDecoder, MASTER_BUS_ID, encode_frame};
use super::message_id as mid;
use super::mtdata2::{XbusSample, decode_mtdata2};
use super::output_config::{OutputSetting, encode_output_config};
use crate::counters::{Arrival, BurstLog, Counters, SequenceTracker};
use crate::stamp::{HostClock, Stamped};

/// Read timeout of the port: how often the reader thread looks for a stop.
const READ_TIMEOUT: Duration = Duration::from_millis(20);
/// Samples held between the reader thread and a slow consumer.
const CHANNEL_DEPTH: usize = 1024;

/// One received sample with the exact bytes of its frame (for byte-for-byte logs).
#[derive(Clone, Debug, PartialEq)]
pub struct XbusRecord {
    pub stamped: Stamped<XbusSample>,
    /// The whole frame, preamble through checksum.
    pub raw: Vec<u8>,
    /// Stream offset of the frame since the port was opened.
    pub offset: u64,
}

/// What the device's stream has seen since the port was opened.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DeviceStats {
    /// Sequence counts from PacketCounter; `malformed` = runs of bytes
    /// between good frames (garbage, false preambles, bad checksums) +
    /// undecodable MTData2 messages.
    pub counters: Counters,
    /// Bytes that belonged to no frame (garbage, false preambles).
    pub skipped_bytes: u64,
    pub bad_checksums: u64,
    pub undecodable: u64,
}

type Item = Result<XbusRecord, XbusError>;

/// An Xsens MTi (or any Xbus device) on a serial port.
pub struct XbusDevice {
    path: String,
    port: Option<Box<dyn SerialPort>>,
    decoder: FrameDecoder,
    /// Bytes read during configuration after the last reply, for the stream.
    leftover: Vec<u8>,
    reply_timeout: Duration,
    tries: u32,
    clock: HostClock,
    stats: Arc<Mutex<DeviceStats>>,
    stop: Arc<AtomicBool>,
    rx: Option<mpsc::Receiver<Item>>,
    device_id: Option<u32>,
}

impl Drop for XbusDevice {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

impl XbusDevice {
    /// Opens `path` at `baud` (8N1, no flow control).
    pub fn open(path: &str, baud: u32) -> Result<XbusDevice, XbusError> {
        let port = serialport::new(path, baud)
            .timeout(READ_TIMEOUT)
            .open()
            .map_err(|source| XbusError::Serial {
                path: path.to_string(),
                source,
            })?;
        Ok(XbusDevice::from_port(path, port))
    }

    /// Wraps a port opened elsewhere; its read timeout should be short (tens of ms).
    pub fn from_port(name: &str, port: Box<dyn SerialPort>) -> XbusDevice {
        XbusDevice {
            path: name.to_string(),
            port: Some(port),
            decoder: FrameDecoder::with_limits(super::frame::DEFAULT_MAX_DATA_LEN, true),
            leftover: Vec::new(),
            reply_timeout: Duration::from_millis(500),
            tries: 3,
            clock: HostClock::new(),
            stats: Arc::default(),
            stop: Arc::default(),
            rx: None,
            device_id: None,
        }
    }

    /// Stamps host times on a shared clock.
    pub fn with_clock(mut self, clock: HostClock) -> XbusDevice {
        self.clock = clock;
        self
    }

    /// How long to wait for each reply, and how many times to send a request.
    pub fn with_reply_timeout(mut self, timeout: Duration, tries: u32) -> XbusDevice {
        self.reply_timeout = timeout;
        self.tries = tries.max(1);
        self
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    /// The device ID read by [`configure`](Self::configure).
    pub fn device_id(&self) -> Option<u32> {
        self.device_id
    }

    /// GoToConfig, ReqDID, SetOutputConfiguration, GoToMeasurement, each
    /// waiting for its reply; returns the device ID. Blocking (up to
    /// timeout × tries per step): call it before streaming, or from
    /// `spawn_blocking`.
    pub fn configure(&mut self, settings: &[OutputSetting]) -> Result<u32, XbusError> {
        self.request("GoToConfig", mid::GO_TO_CONFIG, &[], mid::GO_TO_CONFIG_ACK)?;
        let did = self.request("ReqDID", mid::REQ_DID, &[], mid::DEVICE_ID)?;
        let id = match did[..] {
            [a, b, c, d] => u32::from_be_bytes([a, b, c, d]),
            _ => {
                return Err(XbusError::Payload {
                    message_id: mid::DEVICE_ID,
                    name: mid::name(mid::DEVICE_ID),
                    len: did.len(),
                    expected: "4",
                });
            }
        };
        self.device_id = Some(id);
        let mut payload = Vec::with_capacity(settings.len() * 4);
        encode_output_config(settings, &mut payload);
        self.request(
            "SetOutputConfiguration",
            mid::SET_OUTPUT_CONFIGURATION,
            &payload,
            mid::SET_OUTPUT_CONFIGURATION_ACK,
        )?;
        self.request(
            "GoToMeasurement",
            mid::GO_TO_MEASUREMENT,
            &[],
            mid::GO_TO_MEASUREMENT_ACK,
        )?;
        Ok(id)
    }

    /// Sends one request and waits for the reply `expected`, skipping
    /// everything else (garbage, MTData2 still streaming); returns its data.
    pub fn request(
        &mut self,
        what: &'static str,
        message_id: u8,
        data: &[u8],
        expected: u8,
    ) -> Result<Vec<u8>, XbusError> {
        let path = self.path.clone();
        let port = self.port.as_mut().ok_or_else(|| XbusError::Serial {
            path: path.clone(),
            source: serialport::Error::new(
                serialport::ErrorKind::Unknown,
                "the port has been handed to the streaming thread",
            ),
        })?;
        let mut frame = Vec::new();
        encode_frame(MASTER_BUS_ID, message_id, data, &mut frame)?;
        let mut buf = [0u8; 1024];
        // Bytes not yet fed, left from the previous reply's read.
        let mut pending = std::mem::take(&mut self.leftover);
        for _ in 0..self.tries {
            port.write_all(&frame)?;
            let deadline = Instant::now() + self.reply_timeout;
            loop {
                // One byte at a time, so that whatever follows the reply in
                // the same read is left for the stream.
                let mut reply: Option<Result<Vec<u8>, XbusError>> = None;
                let mut used = 0;
                for &b in &pending {
                    used += 1;
                    self.decoder.feed(&[b], |e| {
                        if let DecodeEvent::Frame(f) = e {
                            if f.message_id == expected {
                                reply = Some(Ok(f.data.to_vec()));
                            } else if f.message_id == mid::ERROR {
                                let code = f.data.first().copied().unwrap_or(0);
                                reply = Some(Err(XbusError::Device {
                                    code,
                                    name: mid::error_name(code),
                                    offset: f.offset,
                                }));
                            }
                        }
                    });
                    if reply.is_some() {
                        break;
                    }
                }
                if let Some(r) = reply {
                    self.leftover = pending[used..].to_vec();
                    return r;
                }
                pending.clear();
                if Instant::now() >= deadline {
                    break;
                }
                match port.read(&mut buf) {
                    Ok(n) => pending.extend_from_slice(&buf[..n]),
                    Err(e) if is_transient(&e) => {}
                    Err(e) => return Err(XbusError::Io(e)),
                }
            }
        }
        Err(XbusError::NoReply {
            request: what,
            expected,
            tries: self.tries,
            timeout_ms: self.reply_timeout.as_millis() as u64,
        })
    }

    /// Starts the reader thread (done by the first [`next`](Self::next) otherwise).
    pub fn start(&mut self) -> Result<(), XbusError> {
        if self.rx.is_some() {
            return Ok(());
        }
        let port = self.port.take().ok_or_else(|| XbusError::Serial {
            path: self.path.clone(),
            source: serialport::Error::new(serialport::ErrorKind::Unknown, "port already taken"),
        })?;
        let (tx, rx) = mpsc::channel(CHANNEL_DEPTH);
        let reader = Reader {
            port,
            decoder: self.decoder.clone(),
            tx,
            stats: self.stats.clone(),
            stop: self.stop.clone(),
            clock: self.clock,
            tracker: SequenceTracker::new(1 << 16),
            log: BurstLog::default(),
            fine: FineClock::default(),
            out: Vec::new(),
        };
        let leftover = std::mem::take(&mut self.leftover);
        thread::Builder::new()
            .name(format!("xbus {}", self.path))
            .spawn(move || reader.run(leftover))?;
        self.rx = Some(rx);
        Ok(())
    }

    /// The next sample with its frame bytes; `None` when the stream has ended
    /// (after an `Err` for a port failure). An `Err` for a device error or an
    /// undecodable message is not fatal: the stream goes on.
    pub async fn next_record(&mut self) -> Option<Item> {
        if self.rx.is_none()
            && let Err(e) = self.start()
        {
            return Some(Err(e));
        }
        self.rx.as_mut()?.recv().await
    }

    /// The next stamped sample (see [`next_record`](Self::next_record)).
    pub async fn next(&mut self) -> Option<Result<Stamped<XbusSample>, XbusError>> {
        self.next_record().await.map(|r| r.map(|r| r.stamped))
    }

    /// The device as a stream of samples (ends when the port closes).
    pub fn into_stream(
        self,
    ) -> impl futures_util::Stream<Item = Result<Stamped<XbusSample>, XbusError>> {
        futures_util::stream::unfold(self, |mut d| async move {
            let item = d.next().await?;
            Some((item, d))
        })
    }

    pub fn counters(&self) -> Counters {
        self.stats().counters
    }

    pub fn stats(&self) -> DeviceStats {
        *self.stats.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

fn is_transient(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
    )
}

/// Unwraps SampleTimeFine across its u32 wrap (every 4.97 days at 10 kHz).
#[derive(Default)]
struct FineClock {
    last: Option<u32>,
    wraps: u64,
}

impl FineClock {
    fn seconds(&mut self, fine: u32) -> f64 {
        let half = 1u32 << 31;
        let mut wraps = self.wraps;
        if let Some(last) = self.last {
            if fine < last && last - fine > half {
                wraps += 1;
            } else if fine > last && fine - last > half {
                // A late sample from before the wrap: not a new epoch.
                return ((wraps.saturating_sub(1) << 32) + u64::from(fine)) as f64 / 10_000.0;
            }
        }
        self.wraps = wraps;
        self.last = Some(fine);
        ((wraps << 32) + u64::from(fine)) as f64 / 10_000.0
    }
}

struct Reader {
    port: Box<dyn SerialPort>,
    decoder: FrameDecoder,
    tx: mpsc::Sender<Item>,
    stats: Arc<Mutex<DeviceStats>>,
    stop: Arc<AtomicBool>,
    clock: HostClock,
    tracker: SequenceTracker,
    log: BurstLog,
    fine: FineClock,
    out: Vec<Item>,
}

impl Reader {
    fn run(mut self, leftover: Vec<u8>) {
        let mut buf = vec![0u8; 4096];
        if !self.process(&leftover) {
            return;
        }
        while !self.stop.load(Ordering::Relaxed) && !self.tx.is_closed() {
            match self.port.read(&mut buf) {
                // A pty reads 0 bytes in some states: wait as on a timeout.
                Ok(0) => thread::sleep(READ_TIMEOUT),
                Ok(n) => {
                    if !self.process(&buf[..n]) {
                        return;
                    }
                }
                Err(e) if is_transient(&e) => {}
                Err(e) => {
                    let _ = self.tx.blocking_send(Err(XbusError::Io(e)));
                    return;
                }
            }
        }
    }

    /// Decodes a chunk and sends its samples; false once nobody listens.
    fn process(&mut self, bytes: &[u8]) -> bool {
        if bytes.is_empty() {
            return true;
        }
        // One stamp per read: the bytes of a chunk arrived together.
        let stamp = self.clock.stamp(None);
        let mut guard = self.stats.lock().unwrap_or_else(PoisonError::into_inner);
        let stats = &mut *guard;
        let (tracker, fine, out, log) = (
            &mut self.tracker,
            &mut self.fine,
            &mut self.out,
            &mut self.log,
        );
        self.decoder.feed(bytes, |e| match e {
            DecodeEvent::Frame(f) if f.message_id == mid::MTDATA2 => match decode_mtdata2(f.data) {
                Ok(sample) => {
                    if let Some(pc) = sample.packet_counter {
                        if tracker.observe(u64::from(pc), &mut stats.counters) == Arrival::Duplicate
                        {
                            return;
                        }
                    } else {
                        stats.counters.received += 1;
                    }
                    let mut stamp = stamp;
                    stamp.device_time_s = sample.sample_time_fine.map(|t| fine.seconds(t));
                    out.push(Ok(XbusRecord {
                        stamped: Stamped { stamp, sample },
                        raw: f.raw.to_vec(),
                        offset: f.offset,
                    }));
                }
                Err(e) => {
                    stats.undecodable += 1;
                    stats.counters.malformed += 1;
                    out.push(Err(XbusError::Sample {
                        offset: f.offset,
                        source: Box::new(e),
                    }));
                }
            },
            DecodeEvent::Frame(f) if f.message_id == mid::ERROR => {
                let code = f.data.first().copied().unwrap_or(0);
                out.push(Err(XbusError::Device {
                    code,
                    name: mid::error_name(code),
                    offset: f.offset,
                }));
            }
            DecodeEvent::BadChecksum { .. } => stats.bad_checksums += 1,
            // One run of bytes between two good frames (garbage, false
            // preambles, bad checksums) is one malformed event.
            DecodeEvent::Skipped { offset, len } => {
                stats.counters.malformed += 1;
                log.note(
                    "Xbus",
                    &format_args!("{len} bytes at stream offset {offset} belong to no frame"),
                );
            }
            _ => {}
        });
        stats.skipped_bytes = self.decoder.stats().skipped_bytes;
        drop(guard);
        for item in self.out.drain(..) {
            if self.tx.blocking_send(item).is_err() {
                return false;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_time_fine_unwraps() {
        let mut c = FineClock::default();
        assert_eq!(
            c.seconds(u32::MAX - 99),
            f64::from(u32::MAX - 99) / 10_000.0
        );
        let after = c.seconds(100);
        assert_eq!(after, ((1u64 << 32) + 100) as f64 / 10_000.0);
        // A late one from before the wrap stays before it.
        assert!(c.seconds(u32::MAX) < after);
        assert_eq!(c.seconds(200), ((1u64 << 32) + 200) as f64 / 10_000.0);
    }
}
