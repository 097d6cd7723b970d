//! Recording one take: a tokio task per device feeds one writer thread,
//! which appends to the take's MCAP log, flushes (and fsyncs) it every
//! period, watches each device's health and keeps the manifest current.
//!
//! The raw bytes reach the writer through each driver's raw tap, before any
//! parsing, so that a record is kept even when it does not decode.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::mpsc as std_mpsc;
use std::thread;
use std::time::{Duration, Instant};

use chrono::{DateTime, SecondsFormat, Utc};
use tokio::sync::{mpsc, watch};
use underfoot_drivers::ble::{BleConfig, BleInsoleDriver, BleTransport, ScanFilter, Uuid};
use underfoot_drivers::counters::Counters;
use underfoot_drivers::mvn_stream::{Header, MvnReceiver, Transport};
use underfoot_drivers::opengo::{OpenGoReceiver, UdpLayout};
use underfoot_drivers::stamp::{HostClock, Stamp};
use underfoot_drivers::xbus::{NumberFormat, XbusDevice, XbusError};

use crate::config::{DeviceConfig, DeviceKind, NetTransport, SessionConfig};
use crate::error::{AcqError, OpenError};
use crate::health::{DeviceHealth, HealthEvent, LatencyHistogram};
use crate::jumps::{Signal, confirmed};
use crate::lock::{self, TakeLock, read_manifest, update_manifest};
use crate::manifest::{JumpSeen, Manifest, TakeEntry, TakeStatus, check_take_name};
use crate::rawlog::{LogOptions, RawLog, Times};
use crate::samples::{self, Decoded};
use crate::status::{LiveStatus, TakeState};

/// How often the writer looks at the devices and refreshes the status, even
/// when nothing arrives: a stall is seen within stall limit + this.
const TICK: Duration = Duration::from_millis(100);
/// The manifest's counters are refreshed this often during a take.
const MANIFEST_EVERY: Duration = Duration::from_secs(5);
/// State changes (gaps, jumps) reach the manifest within this.
const MANIFEST_COALESCE: Duration = Duration::from_millis(200);
/// The writer is caught up when the newest record it wrote was received
/// this recently, s.
const CAUGHT_UP_S: f64 = 0.1;
/// Warnings kept on the status.
const WARNINGS_KEPT: usize = 8;
/// Devices agreeing on a jump within this, s.
const JUMP_AGREEMENT_S: f64 = 1.0;

enum Event {
    Raw {
        dev: usize,
        host_s: f64,
        utc_ns: i64,
        device_ns: Option<u64>,
        bytes: Vec<u8>,
    },
    Sample {
        dev: usize,
        host_s: f64,
        utc_ns: i64,
        decoded: Decoded,
        counters: Counters,
    },
    Counters {
        dev: usize,
        counters: Counters,
    },
    Warning(String),
    Stop,
}

/// Where a BLE device's link comes from: BlueZ, or one given by the caller
/// (a simulator or a mock).
pub type BleFactory = Box<dyn FnMut() -> Box<dyn BleTransport> + Send>;

/// What a finished take left.
#[derive(Debug)]
pub struct TakeOutcome {
    pub entry: TakeEntry,
    pub file: PathBuf,
    pub bytes: u64,
    pub flushes: u64,
    /// Receive-to-disk (fsync) latency over the take, all devices.
    pub latency: LatencyHistogram,
    /// The error that stopped the take early (a full disk), if any; the file
    /// holds what was flushed before it.
    pub error: Option<AcqError>,
}

/// Why a take ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    Duration,
    Requested,
    Signal,
    Error,
}

/// The operator's words, as `record --json` writes them in `stop`.
impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StopReason::Duration => "its duration",
            StopReason::Requested => "the operator",
            StopReason::Signal => "a signal",
            StopReason::Error => "an error",
        })
    }
}

impl StopReason {
    /// `record --json`'s `stop` value.
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::Duration => "duration",
            StopReason::Requested => "requested",
            StopReason::Signal => "signal",
            StopReason::Error => "error",
        }
    }
}

/// A capture session: its config, folder and manifest.
pub struct Recorder {
    pub config: SessionConfig,
    /// The config's text, kept in the manifest and each take.
    pub config_text: String,
    pub dir: PathBuf,
    pub manifest: Manifest,
    ble: BTreeMap<String, BleFactory>,
    /// Sockets bound by the caller, by device name ([`Recorder::set_udp_socket`]).
    udp: BTreeMap<String, std::net::UdpSocket>,
}

impl Recorder {
    /// Opens (or starts) the session folder of a config.
    pub fn open(config: SessionConfig, config_text: String) -> Result<Recorder, AcqError> {
        let dir = config.output.dir.clone();
        std::fs::create_dir_all(&dir).map_err(|e| AcqError::io(&dir, e))?;
        // Through text, so that the f32 fields keep the value that was written
        // (`to_value` widens 1.78 to 1.7799999713897705).
        let subject = serde_json::to_string(&config.subject)
            .and_then(|text| serde_json::from_str(&text))
            .unwrap_or_default();
        let manifest = Manifest::load_or_new(&dir, subject, config_text.clone())?;
        Ok(Recorder {
            config,
            config_text,
            dir,
            manifest,
            ble: BTreeMap::new(),
            udp: BTreeMap::new(),
        })
    }

    /// Gives a BLE device its links (instead of BlueZ).
    pub fn set_ble_transport(&mut self, device: &str, factory: BleFactory) {
        self.ble.insert(device.to_string(), factory);
    }

    /// Gives a UDP device (MVN over UDP, OpenGo) a socket its caller bound,
    /// to listen on at every take instead of binding the config's port: a
    /// harness that binds port 0 holds the port from the moment it is
    /// chosen, so that no other program can take it first. The socket's
    /// port must be the one the config gives the device (the config text is
    /// what the take's log keeps).
    pub fn set_udp_socket(&mut self, device: &str, socket: std::net::UdpSocket) {
        self.udp.insert(device.to_string(), socket);
    }

    /// The address of the socket handed for `device`, if one was.
    pub fn udp_socket_addr(&self, device: &str) -> Option<std::net::SocketAddr> {
        self.udp.get(device)?.local_addr().ok()
    }

    pub fn session_name(&self) -> String {
        self.dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// The take's MCAP metadata record: who, what, when, with which config.
    fn take_metadata(&self, name: &str, start_utc: &DateTime<Utc>) -> BTreeMap<String, String> {
        let mut meta = BTreeMap::new();
        meta.insert("take".into(), name.to_string());
        meta.insert("session".into(), self.session_name());
        meta.insert(
            "subject".into(),
            serde_json::to_string(&self.config.subject).unwrap_or_default(),
        );
        meta.insert(
            "start_utc".into(),
            start_utc.to_rfc3339_opts(SecondsFormat::Micros, true),
        );
        meta.insert("config".into(), self.config_text.clone());
        meta
    }

    /// The manifest entry of a take starting now.
    fn new_entry(&self, name: &str, file: String, start_utc: &DateTime<Utc>) -> TakeEntry {
        TakeEntry::recording(
            name,
            file,
            start_utc.to_rfc3339_opts(SecondsFormat::Millis, true),
            &self.config,
        )
    }

    /// Binds or opens every device; on a failure the ones already open are
    /// stopped again.
    async fn open_devices(
        &mut self,
        clock: HostClock,
        tx: &std_mpsc::Sender<Event>,
    ) -> Result<Vec<tokio::task::JoinHandle<()>>, AcqError> {
        let mut tasks: Vec<tokio::task::JoinHandle<()>> = Vec::new();
        let weight_kg = self.config.subject.weight_kg;
        for (i, d) in self.config.devices.iter().enumerate() {
            let bound = self.udp.get(&d.name).map(|s| handed_socket(d, s));
            let opened = async {
                let ble = if d.kind == DeviceKind::Ble {
                    Some(match self.ble.get_mut(&d.name) {
                        Some(f) => f(),
                        None => Box::new(
                            underfoot_drivers::ble::BtleplugTransport::new()
                                .await
                                .map_err(OpenError::Bluetooth)?,
                        ) as Box<dyn BleTransport>,
                    })
                } else {
                    None
                };
                let bound = bound.transpose()?;
                open_device(i, d, clock, tx.clone(), weight_kg, ble, bound).await
            }
            .await;
            match opened {
                Ok(t) => tasks.push(t),
                Err(source) => {
                    for t in &tasks {
                        t.abort();
                    }
                    return Err(AcqError::DeviceOpen {
                        device: d.name.clone(),
                        source,
                    });
                }
            }
        }
        Ok(tasks)
    }

    /// Records one take until `duration` passes, `stop` turns true, SIGINT or
    /// SIGTERM arrives, or the log cannot be written. Status snapshots go to
    /// `status` a few times a second.
    pub async fn record_take(
        &mut self,
        name: &str,
        duration: Option<Duration>,
        mut stop: watch::Receiver<bool>,
        status: watch::Sender<LiveStatus>,
    ) -> Result<(TakeOutcome, StopReason), AcqError> {
        check_take_name(name)?;
        // What `recover` (or another recorder) changed since the last take.
        if Manifest::path(&self.dir).exists() {
            self.manifest = read_manifest(&self.dir)?;
        }
        if self.manifest.take(name).is_some() {
            return Err(AcqError::TakeExists {
                name: name.to_string(),
                manifest: Manifest::path(&self.dir),
            });
        }
        let file = format!("{name}.mcap");
        let path = self.dir.join(&file);
        // Held until the take's final state is in the manifest: `recover`
        // leaves a locked take alone, and the kernel drops the lock with a
        // killed recorder, so a dead take is never mistaken for a live one.
        let take_lock = TakeLock::try_acquire(name, &path, &lock::holder("recorder"))?;
        let start = Instant::now();
        let start_utc: DateTime<Utc> = Utc::now();
        let specs: Vec<_> = self
            .config
            .devices
            .iter()
            .map(samples::channel_spec)
            .collect();
        let meta = self.take_metadata(name, &start_utc);
        let options = LogOptions {
            compression: self.config.output.compression,
            chunk_bytes: self.config.output.chunk_bytes,
            flush_period: self.config.flush_period(),
        };
        let log = RawLog::create(&path, options, &specs, meta)?;
        let entry = self.new_entry(name, file, &start_utc);
        let started = update_manifest(
            &self.dir,
            || self.manifest.clone(),
            |m| {
                if m.take(name).is_some() {
                    return Err(AcqError::TakeExists {
                        name: name.to_string(),
                        manifest: Manifest::path(&self.dir),
                    });
                }
                m.takes.push(entry);
                Ok(())
            },
        );
        match started {
            Ok((m, ())) => self.manifest = m,
            Err(e) => {
                // The take never started: its empty log is closed as a valid file.
                let _ = log.finish();
                return Err(e);
            }
        }

        let (tx, rx) = std_mpsc::channel::<Event>();
        let (fail_tx, mut fail_rx) = mpsc::unbounded_channel::<()>();
        let clock = HostClock::starting_at(start);
        let tasks = match self.open_devices(clock, &tx).await {
            Ok(t) => t,
            Err(e) => {
                // Nothing was recorded: the log is closed as a valid empty
                // file and the take marked failed, with the reason.
                let _ = log.finish();
                let note = format!("not started: {e}");
                let (m, ()) = update_manifest(
                    &self.dir,
                    || self.manifest.clone(),
                    |m| {
                        if let Some(t) = m.take_mut(name) {
                            t.status = TakeStatus::Failed;
                            t.stop_utc =
                                Some(Utc::now().to_rfc3339_opts(SecondsFormat::Millis, true));
                            t.notes.push(note);
                        }
                        Ok(())
                    },
                )?;
                self.manifest = m;
                drop(take_lock);
                return Err(e);
            }
        };

        let health: Vec<DeviceHealth> = self
            .config
            .devices
            .iter()
            .map(|d| {
                // One BLE insole cannot tell a jump from a swing phase: only
                // whole-body signals are watched.
                let signal = match d.kind {
                    DeviceKind::Mvn => Some(Signal::Height),
                    DeviceKind::OpenGo | DeviceKind::Xbus => Some(Signal::BodyWeights),
                    DeviceKind::Ble => None,
                };
                DeviceHealth::new(&d.name, d.kind.as_str(), d.stall(), signal)
            })
            .collect();
        let writer = Writer {
            log: Some(log),
            take_lock: Some(take_lock),
            health,
            rx,
            start,
            dir: self.dir.clone(),
            manifest: self.manifest.clone(),
            take: name.to_string(),
            status,
            live: LiveStatus {
                take: name.to_string(),
                state: TakeState::Recording,
                ..LiveStatus::idle(&self.session_name())
            },
            fail: fail_tx,
            dirty: false,
            newest_host_s: 0.0,
            idle: true,
        };
        let writer = thread::Builder::new()
            .name(format!("writer {name}"))
            .spawn(move || writer.run())
            .map_err(|e| AcqError::io(&path, e))?;

        let reason = wait_for_stop(duration, &mut stop, &mut fail_rx).await;
        for t in &tasks {
            t.abort();
        }
        for t in tasks {
            let _ = t.await;
        }
        let _ = tx.send(Event::Stop);
        drop(tx);
        let done = tokio::task::spawn_blocking(move || writer.join())
            .await
            .map_err(|e| AcqError::Other(format!("writer thread: {e}")))?
            .map_err(|_| AcqError::Other("the writer thread panicked".into()))?;
        self.manifest = done.manifest;
        let entry = self
            .manifest
            .take(name)
            .cloned()
            .ok_or_else(|| AcqError::Other(format!("take `{name}` left the manifest")))?;
        let reason = if done.error.is_some() {
            StopReason::Error
        } else {
            reason
        };
        Ok((
            TakeOutcome {
                entry,
                file: path,
                bytes: done.bytes,
                flushes: done.flushes,
                latency: done.latency,
                error: done.error,
            },
            reason,
        ))
    }
}

async fn wait_for_stop(
    duration: Option<Duration>,
    stop: &mut watch::Receiver<bool>,
    fail: &mut mpsc::UnboundedReceiver<()>,
) -> StopReason {
    let sleep = async {
        match duration {
            Some(d) => tokio::time::sleep(d).await,
            None => std::future::pending().await,
        }
    };
    let requested = async {
        loop {
            if *stop.borrow_and_update() {
                return;
            }
            if stop.changed().await.is_err() {
                std::future::pending::<()>().await;
            }
        }
    };
    let signal = shutdown_signal();
    tokio::select! {
        _ = sleep => StopReason::Duration,
        _ = requested => StopReason::Requested,
        _ = signal => StopReason::Signal,
        _ = fail.recv() => StopReason::Error,
    }
}

/// SIGINT or SIGTERM.
async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let (Ok(mut int), Ok(mut term)) = (
            signal(SignalKind::interrupt()),
            signal(SignalKind::terminate()),
        ) else {
            return std::future::pending().await;
        };
        tokio::select! {
            _ = int.recv() => {},
            _ = term.recv() => {},
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

fn send_raw(
    tx: &std_mpsc::Sender<Event>,
    dev: usize,
    host_s: f64,
    utc_ns: i64,
    device_s: Option<f64>,
    bytes: Vec<u8>,
) {
    let _ = tx.send(Event::Raw {
        dev,
        host_s,
        utc_ns,
        device_ns: device_s
            .filter(|t| *t >= 0.0)
            .map(|t| (t * 1e9).round() as u64),
        bytes,
    });
}

/// A UDP receiver's raw tap: every datagram to the writer as received, with
/// the device time in seconds that `device_s` finds in its stamp or bytes.
fn raw_tap(
    tx: &std_mpsc::Sender<Event>,
    dev: usize,
    device_s: fn(&Stamp, &[u8]) -> Option<f64>,
) -> impl FnMut(&Stamp, &[u8]) + Send + 'static {
    let tx = tx.clone();
    move |stamp, bytes| {
        send_raw(
            &tx,
            dev,
            stamp.host_time_s,
            stamp.utc_ns,
            device_s(stamp, bytes),
            bytes.to_vec(),
        );
    }
}

/// Binds or opens a device and spawns the task that feeds the writer.
async fn open_device(
    dev: usize,
    d: &DeviceConfig,
    clock: HostClock,
    tx: std_mpsc::Sender<Event>,
    weight_kg: f32,
    ble: Option<Box<dyn BleTransport>>,
    bound: Option<std::net::UdpSocket>,
) -> Task {
    if bound.is_some() && !matches!(d.kind, DeviceKind::Mvn | DeviceKind::OpenGo) {
        return Err(OpenError::Config(format!(
            "device `{}` ({}) listens on no UDP socket",
            d.name,
            d.kind.as_str()
        )));
    }
    match d.kind {
        DeviceKind::Mvn => open_mvn(dev, d, clock, tx, bound).await,
        DeviceKind::OpenGo => open_opengo(dev, d, clock, tx, weight_kg, bound).await,
        DeviceKind::Xbus => {
            let path = d
                .path
                .clone()
                .ok_or(OpenError::Missing("serial port path"))?;
            let baud = d.baud();
            let name = d.name.clone();
            let first = open_xbus(path.clone(), baud, clock).await?;
            Ok(tokio::spawn(xbus_task(
                dev, name, path, baud, clock, first, tx,
            )))
        }
        DeviceKind::Ble => open_ble(
            dev,
            d,
            clock,
            tx,
            weight_kg,
            ble.ok_or(OpenError::Missing("BLE transport"))?,
        ),
    }
}

type Task = Result<tokio::task::JoinHandle<()>, OpenError>;

/// A copy of the socket handed for `d` (the recorder keeps the original for
/// the next take), when it is bound to the port the config gives.
fn handed_socket(
    d: &DeviceConfig,
    s: &std::net::UdpSocket,
) -> Result<std::net::UdpSocket, OpenError> {
    let local = s.local_addr().map_err(|e| {
        OpenError::Config(format!(
            "device `{}`: the socket handed to the recorder: {e}",
            d.name
        ))
    })?;
    if d.port != Some(local.port()) {
        return Err(OpenError::Config(format!(
            "device `{}`: the socket handed to the recorder is bound to {local}, the config gives port {}",
            d.name,
            d.port.map_or("none".to_string(), |p| p.to_string())
        )));
    }
    let bind = |source| OpenError::Bind {
        addr: local,
        source,
    };
    let socket = s.try_clone().map_err(bind)?;
    // What arrived between takes is no part of this one: a port bound at
    // the take's start would not have received it.
    socket.set_nonblocking(true).map_err(bind)?;
    let mut buf = [0u8; 2048];
    loop {
        match socket.recv_from(&mut buf) {
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
            Err(e) => return Err(bind(e)),
        }
    }
    Ok(socket)
}

async fn open_mvn(
    dev: usize,
    d: &DeviceConfig,
    clock: HostClock,
    tx: std_mpsc::Sender<Event>,
    bound: Option<std::net::UdpSocket>,
) -> Task {
    let addr = d.listen_addr().ok_or(OpenError::Missing("port"))?;
    let transport = match d.transport() {
        NetTransport::Udp => Transport::Udp,
        NetTransport::Tcp => Transport::Tcp,
    };
    let mut rx = match bound {
        Some(_) if transport == Transport::Tcp => {
            return Err(OpenError::Config(format!(
                "device `{}`: a UDP socket was handed for a TCP stream",
                d.name
            )));
        }
        Some(socket) => MvnReceiver::from_udp_socket(socket, clock),
        None => MvnReceiver::bind(addr, transport, clock).await,
    }
    .map_err(|source| OpenError::Bind { addr, source })?;
    // The stream's stamp carries no device time: the datagram's time code is it.
    rx.set_raw_tap(raw_tap(&tx, dev, |_, bytes| {
        Header::parse(bytes)
            .ok()
            .map(|h| f64::from(h.time_code_ms) / 1000.0)
    }));
    Ok(tokio::spawn(async move {
        loop {
            match rx.next().await {
                Ok(p) => {
                    let counters = rx.counters();
                    let ev = match samples::mvn(&p.sample) {
                        Some(decoded) => Event::Sample {
                            dev,
                            host_s: p.stamp.host_time_s,
                            utc_ns: p.stamp.utc_ns,
                            decoded,
                            counters,
                        },
                        None => Event::Counters { dev, counters },
                    };
                    if tx.send(ev).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    let _ = tx.send(Event::Warning(format!("device {dev}: {e}")));
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    }))
}

async fn open_opengo(
    dev: usize,
    d: &DeviceConfig,
    clock: HostClock,
    tx: std_mpsc::Sender<Event>,
    weight_kg: f32,
    bound: Option<std::net::UdpSocket>,
) -> Task {
    let addr = d.listen_addr().ok_or(OpenError::Missing("port"))?;
    let layout = UdpLayout::parse(&samples::opengo_layout_spec(d)).map_err(OpenError::Config)?;
    let mut rx = match bound {
        Some(socket) => OpenGoReceiver::from_udp_socket(socket, layout, d.rate_hz(), clock),
        None => OpenGoReceiver::bind(addr, layout, d.rate_hz(), clock).await,
    }
    .map_err(|source| OpenError::Bind { addr, source })?;
    rx.set_raw_tap(raw_tap(&tx, dev, |stamp, _| stamp.device_time_s));
    Ok(tokio::spawn(async move {
        loop {
            match rx.next().await {
                Ok(s) => {
                    let ev = Event::Sample {
                        dev,
                        host_s: s.stamp.host_time_s,
                        utc_ns: s.stamp.utc_ns,
                        decoded: samples::opengo(&s.sample, weight_kg),
                        counters: rx.counters(),
                    };
                    if tx.send(ev).is_err() {
                        return;
                    }
                }
                Err(e) => {
                    let _ = tx.send(Event::Warning(format!("device {dev}: {e}")));
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        }
    }))
}

fn open_ble(
    dev: usize,
    d: &DeviceConfig,
    clock: HostClock,
    tx: std_mpsc::Sender<Event>,
    weight_kg: f32,
    transport: Box<dyn BleTransport>,
) -> Task {
    let mut filter = ScanFilter::underfoot();
    if let Some(n) = &d.ble_name {
        filter.name = Some(n.clone());
    }
    if let Some(s) = &d.ble_service {
        filter.service = Some(
            Uuid::parse_str(s).map_err(|e| OpenError::Config(format!("ble_service `{s}`: {e}")))?,
        );
    }
    let config = BleConfig {
        filter,
        ..BleConfig::default()
    };
    let mut driver = BleInsoleDriver::new(transport, config).with_clock(clock);
    Ok(tokio::spawn(async move {
        loop {
            match driver.next().await {
                Some(Ok(s)) => {
                    let st = s.stamped.stamp;
                    let decoded = samples::ble(&s, weight_kg);
                    send_raw(&tx, dev, st.host_time_s, st.utc_ns, st.device_time_s, s.raw);
                    let ev = Event::Sample {
                        dev,
                        host_s: st.host_time_s,
                        utc_ns: st.utc_ns,
                        decoded,
                        counters: driver.counters(),
                    };
                    if tx.send(ev).is_err() {
                        return;
                    }
                }
                Some(Err(e)) => {
                    let _ = tx.send(Event::Warning(format!("device {dev}: {e}")));
                }
                None => {
                    let _ = tx.send(Event::Warning(format!(
                        "device {dev}: the BLE driver gave up reconnecting"
                    )));
                    return;
                }
            }
        }
    }))
}

async fn open_xbus(path: String, baud: u32, clock: HostClock) -> Result<XbusDevice, OpenError> {
    tokio::task::spawn_blocking(move || -> Result<XbusDevice, OpenError> {
        let mut dev = XbusDevice::open(&path, baud)
            .map_err(OpenError::Serial)?
            .with_clock(clock);
        dev.configure(&underfoot_drivers::xbus::output_config::recording_outputs(
            NumberFormat::Float32,
            100,
        ))
        .map_err(|source| OpenError::Configure {
            path: path.clone(),
            source,
        })?;
        Ok(dev)
    })
    .await
    .map_err(|e| OpenError::Task(e.to_string()))?
}

/// Reads a tracker; when its port goes away, reopens it every second until
/// it is back (a replugged tracker is configured again).
async fn xbus_task(
    dev: usize,
    name: String,
    path: String,
    baud: u32,
    clock: HostClock,
    first: XbusDevice,
    tx: std_mpsc::Sender<Event>,
) {
    let mut device = Some(first);
    let mut base = Counters::default();
    loop {
        let Some(mut d) = device.take() else {
            tokio::time::sleep(Duration::from_secs(1)).await;
            match open_xbus(path.clone(), baud, clock).await {
                Ok(d) => {
                    let _ = tx.send(Event::Warning(format!("{name}: {path} reopened")));
                    device = Some(d);
                }
                Err(_) => continue,
            }
            continue;
        };
        loop {
            match d.next_record().await {
                Some(Ok(rec)) => {
                    let st = rec.stamped.stamp;
                    send_raw(
                        &tx,
                        dev,
                        st.host_time_s,
                        st.utc_ns,
                        st.device_time_s,
                        rec.raw,
                    );
                    let mut counters = base;
                    counters.add(&d.counters());
                    let ev = Event::Sample {
                        dev,
                        host_s: st.host_time_s,
                        utc_ns: st.utc_ns,
                        decoded: samples::xbus(&rec.stamped.sample, st.device_time_s),
                        counters,
                    };
                    if tx.send(ev).is_err() {
                        return;
                    }
                }
                Some(Err(XbusError::Io(e))) => {
                    let _ = tx.send(Event::Warning(format!("{name}: {path}: {e}")));
                    break;
                }
                Some(Err(e)) => {
                    let _ = tx.send(Event::Warning(format!("{name}: {e}")));
                }
                None => break,
            }
        }
        // Counters of a reopened port start again: keep the earlier ones.
        base.add(&d.counters());
    }
}

struct Writer {
    log: Option<RawLog>,
    /// The take's lock, released once the take's final state is saved.
    take_lock: Option<TakeLock>,
    health: Vec<DeviceHealth>,
    rx: std_mpsc::Receiver<Event>,
    start: Instant,
    dir: PathBuf,
    manifest: Manifest,
    take: String,
    status: watch::Sender<LiveStatus>,
    live: LiveStatus,
    fail: mpsc::UnboundedSender<()>,
    /// The manifest has changes not yet on disk.
    dirty: bool,
    /// The newest host receive time among the records written, s.
    newest_host_s: f64,
    /// The last wait for an event timed out (nothing queued).
    idle: bool,
}

struct WriterDone {
    manifest: Manifest,
    bytes: u64,
    flushes: u64,
    latency: LatencyHistogram,
    error: Option<AcqError>,
}

impl Writer {
    fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn run(mut self) -> WriterDone {
        let mut error: Option<AcqError> = None;
        let mut last_tick = Instant::now();
        let mut last_manifest = Instant::now();
        let mut flushes = 0;
        let mut stopping = false;
        loop {
            let wait = self
                .log
                .as_ref()
                .map_or(TICK, |l| l.until_flush().min(TICK));
            let got = if stopping {
                match self.rx.try_recv() {
                    Ok(e) => Some(e),
                    Err(_) => break,
                }
            } else {
                match self.rx.recv_timeout(wait) {
                    Ok(e) => Some(e),
                    Err(std_mpsc::RecvTimeoutError::Timeout) => None,
                    Err(std_mpsc::RecvTimeoutError::Disconnected) => break,
                }
            };
            self.idle = got.is_none();
            if let Some(ev) = got {
                if matches!(ev, Event::Stop) {
                    stopping = true;
                    continue;
                }
                if let Err(e) = self.handle(ev) {
                    error = Some(e);
                    break;
                }
            }
            if let Some(log) = self.log.as_mut() {
                match log.flush_if_due() {
                    Ok(true) => {
                        let now = self.start.elapsed().as_secs_f64();
                        for h in &mut self.health {
                            h.on_flush(now);
                        }
                    }
                    Ok(false) => {}
                    Err(e) => {
                        error = Some(e);
                        break;
                    }
                }
            }
            if last_tick.elapsed() >= TICK {
                last_tick = Instant::now();
                self.tick();
            }
            // State changes are saved together, at most every
            // MANIFEST_COALESCE: a burst of events is one write.
            let due = if self.dirty {
                MANIFEST_COALESCE
            } else {
                MANIFEST_EVERY
            };
            if !stopping && last_manifest.elapsed() >= due {
                last_manifest = Instant::now();
                self.save_manifest(None);
            }
        }
        let now = self.now_s();
        let mut bytes = 0;
        if let Some(log) = self.log.take() {
            flushes = log.flushes();
            let path = log.path().to_path_buf();
            // Never `complete` on a path that holds another file: the lock
            // keeps our own `recover` off, but not other programs.
            let replaced = log.replaced();
            if error.is_none() {
                match log.finish() {
                    Ok(b) => bytes = b,
                    Err(e) => error = Some(e),
                }
                if replaced && error.is_none() {
                    error = Some(AcqError::Mcap {
                        path: path.clone(),
                        what: "the file was moved or replaced by another program during the take: what was recorded is in the moved file, not in the one at this path".into(),
                    });
                }
            } else {
                // Not finished: the file ends at its last flushed chunk,
                // which is what `recover` keeps.
                drop(log);
            }
            if bytes == 0 {
                bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
            }
        }
        for h in &mut self.health {
            h.on_flush(now);
            h.close(now);
        }
        let status = if error.is_some() {
            TakeStatus::Failed
        } else {
            TakeStatus::Complete
        };
        if let Some(e) = &error {
            let _ = self.fail.send(());
            self.note(format!("stopped: {e}"));
        }
        self.save_manifest(Some(status));
        // Only now may `recover` look at the take: it is finished and says so.
        drop(self.take_lock.take());
        self.live.state = TakeState::Finished;
        self.live.bytes_written = bytes;
        self.publish(now);
        let mut latency = LatencyHistogram::default();
        for h in &self.health {
            latency.merge(&h.latency);
        }
        WriterDone {
            manifest: self.manifest,
            bytes,
            flushes,
            latency,
            error,
        }
    }

    fn handle(&mut self, ev: Event) -> Result<(), AcqError> {
        match ev {
            Event::Raw {
                dev,
                host_s,
                utc_ns,
                device_ns,
                bytes,
            } => {
                let log_ns = utc_ns.max(0) as u64;
                let t = Times {
                    log_ns,
                    publish_ns: device_ns.unwrap_or(log_ns),
                };
                if let Some(log) = self.log.as_mut() {
                    log.write_raw(dev, t, &bytes)?;
                }
                self.newest_host_s = self.newest_host_s.max(host_s);
                if let Some(e) = self.health[dev].on_raw(host_s) {
                    self.event(e);
                }
            }
            Event::Sample {
                dev,
                host_s,
                utc_ns,
                decoded,
                counters,
            } => {
                let log_ns = utc_ns.max(0) as u64;
                let publish_ns = decoded
                    .device_time_s
                    .filter(|t| *t >= 0.0)
                    .map_or(log_ns, |t| (t * 1e9).round() as u64);
                if let Some(log) = self.log.as_mut() {
                    log.write_sample(dev, Times { log_ns, publish_ns }, &decoded.json)?;
                }
                let events = self.health[dev].on_sample(
                    host_s,
                    decoded.device_time_s,
                    decoded.key,
                    decoded.jump_signal,
                    counters,
                );
                for e in events {
                    self.event(e);
                }
            }
            Event::Counters { dev, counters } => self.health[dev].set_counters(counters),
            Event::Warning(w) => {
                let named = self.name_device(&w);
                self.warn(named);
            }
            Event::Stop => {}
        }
        Ok(())
    }

    /// Replaces the `device N` of a task's message with the device's name.
    fn name_device(&self, w: &str) -> String {
        if let Some(rest) = w.strip_prefix("device ")
            && let Some((n, tail)) = rest.split_once(':')
            && let Ok(i) = n.parse::<usize>()
            && let Some(h) = self.health.get(i)
        {
            return format!("{}:{tail}", h.name);
        }
        w.to_string()
    }

    fn warn(&mut self, w: String) {
        tracing::warn!("{w}");
        self.live.warnings.push(w);
        let n = self.live.warnings.len();
        if n > WARNINGS_KEPT {
            self.live.warnings.drain(..n - WARNINGS_KEPT);
        }
    }

    fn note(&mut self, n: String) {
        if let Some(t) = self.manifest.take_mut(&self.take) {
            t.notes.push(n);
        }
    }

    fn event(&mut self, e: HealthEvent) {
        let now = self.now_s();
        match e {
            HealthEvent::Stalled { device, since_s } => {
                self.warn(format!(
                    "{device}: no data since {since_s:.2} s (stalled at {now:.2} s)"
                ));
                self.dirty = true;
            }
            HealthEvent::Resumed { device, after_s } => {
                self.warn(format!("{device}: data again after a {after_s:.2} s gap"));
                self.dirty = true;
            }
            HealthEvent::ClockJump { device, step_s } => {
                self.warn(format!("{device}: device clock stepped {step_s:+.3} s"));
            }
            HealthEvent::Jump { device, jump } => {
                self.warn(format!(
                    "{device}: jump seen, flight {:.2}-{:.2} s",
                    jump.takeoff_s, jump.landing_s
                ));
                if let Some(t) = self.manifest.take_mut(&self.take) {
                    t.jumps.push(JumpSeen {
                        device,
                        takeoff_s: jump.takeoff_s,
                        landing_s: jump.landing_s,
                    });
                }
                self.dirty = true;
            }
        }
    }

    fn tick(&mut self) {
        let now = self.now_s();
        let mut events = Vec::new();
        // A writer behind its queue has not seen what the devices sent since:
        // silence is judged only once it has caught up.
        let caught_up = self.idle || now - self.newest_host_s < CAUGHT_UP_S;
        for h in &mut self.health {
            if !caught_up {
                break;
            }
            if let Some(e) = h.check(now) {
                events.push(e);
            }
        }
        for e in events {
            self.event(e);
        }
        self.publish(now);
    }

    fn publish(&mut self, now: f64) {
        self.live.elapsed_s = now;
        self.live.devices = self.health.iter().map(|h| h.status(now)).collect();
        let per: Vec<_> = self.health.iter().map(|h| h.jumps.clone()).collect();
        self.live.jumps_confirmed = confirmed(&per, JUMP_AGREEMENT_S);
        if let Some(log) = &self.log {
            self.live.bytes_written = std::fs::metadata(log.path()).map_or(0, |m| m.len());
        }
        let _ = self.status.send(self.live.clone());
    }

    fn save_manifest(&mut self, finished: Option<TakeStatus>) {
        self.dirty = false;
        let devices = self.health.iter().map(|h| h.entry()).collect();
        let Some(t) = self.manifest.take_mut(&self.take) else {
            return;
        };
        t.devices = devices;
        if let Some(s) = finished {
            t.status = s;
            t.stop_utc = Some(Utc::now().to_rfc3339_opts(SecondsFormat::Millis, true));
        }
        let entry = t.clone();
        // Only this take's entry is ours: the rest is read from disk, so that
        // what `recover` wrote about other takes meanwhile is kept.
        let saved = update_manifest(
            &self.dir,
            || self.manifest.clone(),
            |m| {
                match m.take_mut(&entry.name) {
                    Some(t) => *t = entry,
                    None => m.takes.push(entry),
                }
                Ok(())
            },
        );
        match saved {
            Ok((m, ())) => self.manifest = m,
            Err(e) => {
                // The take goes on: its log is what matters, and the manifest
                // is written again at the next change.
                let w = format!("cannot write the manifest: {e}");
                self.warn(w);
            }
        }
    }
}
