//! A simulated BLE insole: one side of a take played as notifications of the
//! underfoot insole profile (`underfoot_drivers::ble::profile`) through the
//! driver's own transport trait, at real-time pace × speed, with injected
//! faults and connection drops.
//!
//! Sequence numbers count the samples played (the export's own gaps are the
//! recording app's, not radio losses), so that the only losses a receiver
//! sees are the injected ones. While the link is down the insole pauses: no
//! frame is missed between a drop and the reconnection, and a receiver's
//! counters match [`SimBleReport::injected`] exactly.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use async_trait::async_trait;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use underfoot_drivers::ble::profile::{
    FRAME_LEN, InsoleFrame, SAMPLE_CHARACTERISTIC_UUID, SERVICE_UUID, advertised_name,
};
use underfoot_drivers::ble::{
    BleError, BleTransport, NotificationStream, PeripheralInfo, ScanFilter, Uuid,
};
use underfoot_drivers::{InsoleSample, Side};

use super::impair::{Impairer, Impairments, Injected};
use crate::take::Take;

/// How the simulated insole behaves.
#[derive(Clone, Debug, PartialEq)]
pub struct SimBleConfig {
    /// Pace relative to real time; 0, negative or infinite: as fast as the
    /// receiver takes them.
    pub speed: f64,
    pub impairments: Impairments,
    /// Close the notification stream after this many samples on one
    /// connection (each connection again), as a link lost to range or
    /// interference; `None`: never.
    pub drop_after: Option<u64>,
    /// Serial in the advertised name.
    pub serial: String,
    /// Sequence number of the first sample (near 2³² to exercise the wrap).
    pub first_sequence: u32,
}

impl Default for SimBleConfig {
    fn default() -> Self {
        SimBleConfig {
            speed: 1.0,
            impairments: Impairments::default(),
            drop_after: None,
            serial: "SIM0001".into(),
            first_sequence: 0,
        }
    }
}

/// What the simulated insole did so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SimBleReport {
    pub injected: Injected,
    /// Samples played (fed to the impairer), of [`SimBleTransport::samples`].
    pub played: u64,
    /// Connections accepted (subscriptions that started playing).
    pub connections: u64,
    /// Streams closed by `drop_after`.
    pub drops: u64,
    /// Every sample has been played; the insole no longer advertises.
    pub finished: bool,
}

/// The samples of one side of a take, in time order, skipping the export's
/// gaps.
pub fn take_samples(take: &Take, side: Side) -> Vec<InsoleSample> {
    let export = take.opengo();
    (0..export.rows())
        .filter_map(|i| export.sample(side, i))
        .collect()
}

struct Play {
    frames: Vec<[u8; FRAME_LEN]>,
    times_s: Vec<f64>,
    next: usize,
    impairer: Impairer,
    report: SimBleReport,
}

/// Notifications buffered towards the receiver.
const CHANNEL_CAPACITY: usize = 64;

/// The report of a transport that has been given away.
#[derive(Clone)]
pub struct ReportHandle(Arc<Mutex<Play>>);

impl ReportHandle {
    pub fn report(&self) -> SimBleReport {
        lock(&self.0).report
    }
}

/// One simulated insole behind [`BleTransport`].
pub struct SimBleTransport {
    info: PeripheralInfo,
    samples: Vec<InsoleSample>,
    speed: f64,
    drop_after: Option<u64>,
    play: Arc<Mutex<Play>>,
    task: Option<JoinHandle<()>>,
    connected: bool,
}

fn lock(p: &Mutex<Play>) -> MutexGuard<'_, Play> {
    // A panicked player leaves consistent counts behind: keep using them.
    p.lock().unwrap_or_else(|e| e.into_inner())
}

impl SimBleTransport {
    /// Plays `samples` (one side, time order) as the insole of `side`.
    pub fn new(samples: Vec<InsoleSample>, side: Side, config: &SimBleConfig) -> SimBleTransport {
        let frames = samples
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let seq = config.first_sequence.wrapping_add(k as u32);
                InsoleFrame::from_sample(s, seq).encode()
            })
            .collect();
        let name = advertised_name(side, &config.serial);
        SimBleTransport {
            info: PeripheralInfo {
                id: format!("sim/{name}"),
                name: Some(name),
                services: vec![Uuid::from_u128(SERVICE_UUID)],
            },
            speed: config.speed,
            drop_after: config.drop_after,
            play: Arc::new(Mutex::new(Play {
                frames,
                times_s: samples.iter().map(|s| s.device_time_s).collect(),
                next: 0,
                impairer: Impairer::new(config.impairments),
                report: SimBleReport::default(),
            })),
            samples,
            task: None,
            connected: false,
        }
    }

    /// One side of a simulated take.
    pub fn from_take(take: &Take, side: Side, config: &SimBleConfig) -> SimBleTransport {
        SimBleTransport::new(take_samples(take, side), side, config)
    }

    /// The samples it plays, in sequence order (sample k has sequence
    /// `first_sequence + k`).
    pub fn samples(&self) -> &[InsoleSample] {
        &self.samples
    }

    pub fn peripheral(&self) -> &PeripheralInfo {
        &self.info
    }

    pub fn report(&self) -> SimBleReport {
        lock(&self.play).report
    }

    /// Reads the report after the transport has been handed to a driver.
    pub fn report_handle(&self) -> ReportHandle {
        ReportHandle(self.play.clone())
    }

    fn check_id(&self, id: &str) -> Result<(), BleError> {
        if id == self.info.id {
            Ok(())
        } else {
            Err(BleError::UnknownPeripheral(id.to_string()))
        }
    }

    fn stop(&mut self) {
        if let Some(t) = self.task.take() {
            t.abort();
        }
    }
}

impl Drop for SimBleTransport {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Plays from where the last connection stopped until the end, a drop or the
/// receiver's going away.
async fn play(
    play: Arc<Mutex<Play>>,
    tx: mpsc::Sender<Vec<u8>>,
    speed: f64,
    drop_after: Option<u64>,
) {
    let paced = speed.is_finite() && speed > 0.0;
    let start = tokio::time::Instant::now();
    let mut first_t: Option<f64> = None;
    let mut fed = 0u64;
    loop {
        let (out, t, close) = {
            let mut p = lock(&play);
            let i = p.next;
            let Some(frame) = p.frames.get(i).copied() else {
                p.report.finished = true;
                return;
            };
            p.next += 1;
            p.report.played += 1;
            fed += 1;
            let last = i + 1 == p.frames.len();
            let mut out: Vec<Vec<u8>> = Vec::new();
            p.impairer.feed(&frame, last, |b, _| out.push(b.to_vec()));
            p.report.injected = p.impairer.injected;
            let close = !last && drop_after.is_some_and(|n| fed >= n);
            if close {
                p.report.drops += 1;
            }
            if last {
                p.report.finished = true;
            }
            (out, p.times_s[i], close)
        };
        if paced {
            let t0 = *first_t.get_or_insert(t);
            let due = Duration::try_from_secs_f64((t - t0) / speed).unwrap_or_default();
            tokio::time::sleep_until(start + due).await;
        }
        for b in out {
            if tx.send(b).await.is_err() {
                return;
            }
        }
        if close {
            return;
        }
    }
}

#[async_trait]
impl BleTransport for SimBleTransport {
    async fn scan(
        &mut self,
        filter: &ScanFilter,
        _timeout: Duration,
    ) -> Result<Vec<PeripheralInfo>, BleError> {
        let on = !lock(&self.play).report.finished;
        Ok(if on && filter.matches(&self.info) {
            vec![self.info.clone()]
        } else {
            vec![]
        })
    }

    async fn connect(&mut self, id: &str) -> Result<(), BleError> {
        self.check_id(id)?;
        if lock(&self.play).report.finished {
            return Err(BleError::Bluetooth(format!("{id} is switched off")));
        }
        self.connected = true;
        Ok(())
    }

    async fn subscribe(
        &mut self,
        id: &str,
        characteristic: Uuid,
    ) -> Result<NotificationStream, BleError> {
        self.check_id(id)?;
        if characteristic != Uuid::from_u128(SAMPLE_CHARACTERISTIC_UUID) {
            return Err(BleError::NoCharacteristic {
                characteristic,
                peripheral: id.to_string(),
            });
        }
        if !self.connected {
            return Err(BleError::Bluetooth(format!("{id} is not connected")));
        }
        self.stop();
        lock(&self.play).report.connections += 1;
        let (tx, rx) = mpsc::channel(CHANNEL_CAPACITY);
        let task = tokio::spawn(play(self.play.clone(), tx, self.speed, self.drop_after));
        self.task = Some(task);
        Ok(rx)
    }

    async fn disconnect(&mut self, id: &str) -> Result<(), BleError> {
        self.check_id(id)?;
        self.stop();
        self.connected = false;
        Ok(())
    }
}
