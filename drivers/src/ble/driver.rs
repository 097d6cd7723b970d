//! The insole driver: scan, connect, subscribe, decode, count, and reconnect
//! with backoff after the link is lost.

use std::time::Duration;

use futures_util::Stream;
use uuid::Uuid;

use crate::counters::{Arrival, Counters, SequenceTracker};
use crate::insole::InsoleSample;
use crate::stamp::{HostClock, Stamped};

use super::BleError;
use super::decoder::{InsoleDecoder, UnderfootDecoder};
use super::profile::SAMPLE_CHARACTERISTIC_UUID;
use super::transport::{BleTransport, NotificationStream, ScanFilter};

/// Exponential backoff between reconnection attempts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Backoff {
    /// Wait before the first attempt after a loss.
    pub initial: Duration,
    /// Ceiling of the wait.
    pub max: Duration,
    /// Growth per failed attempt (values below 1 are taken as 1).
    pub factor: f64,
}

impl Default for Backoff {
    fn default() -> Self {
        Backoff {
            initial: Duration::from_millis(250),
            max: Duration::from_secs(8),
            factor: 2.0,
        }
    }
}

impl Backoff {
    /// Wait before attempt `attempt` (0-based) of one reconnection.
    pub fn delay(&self, attempt: u32) -> Duration {
        let f = self.factor.max(1.0).powi(attempt.min(64) as i32);
        let s = (self.initial.as_secs_f64() * f).min(self.max.as_secs_f64());
        // try_from rejects NaN and overflow; the ceiling is the sane answer then.
        Duration::try_from_secs_f64(s).unwrap_or(self.max)
    }
}

/// What to connect to and how to keep the link.
pub struct BleConfig {
    pub filter: ScanFilter,
    /// The notify characteristic carrying the frames.
    pub characteristic: Uuid,
    /// Longest scan per connection attempt.
    pub scan_timeout: Duration,
    pub backoff: Backoff,
    /// Reconnection attempts after each loss before giving up; `None`: never give up.
    pub max_reconnects: Option<u32>,
    /// No notification for this long counts as a lost link, for stacks that
    /// miss the disconnection (the insole sends at 10..100 Hz); `None`: wait forever.
    pub silence_timeout: Option<Duration>,
    pub decoder: Box<dyn InsoleDecoder>,
}

impl Default for BleConfig {
    /// Our profile: its service, its characteristic, its decoder; 5 s scans,
    /// default backoff, unlimited reconnects, 5 s of silence is a loss.
    fn default() -> Self {
        BleConfig {
            filter: ScanFilter::underfoot(),
            characteristic: Uuid::from_u128(SAMPLE_CHARACTERISTIC_UUID),
            scan_timeout: Duration::from_secs(5),
            backoff: Backoff::default(),
            max_reconnects: None,
            silence_timeout: Some(Duration::from_secs(5)),
            decoder: Box::new(UnderfootDecoder::new()),
        }
    }
}

/// One delivered sample, with the notification it came from. Serialised
/// (feature `serde`) as `listen ble --json` prints it: `time` (insole clock,
/// s), `host_time_s` (the host's monotonic receive time), `side`, `pressure`
/// (N/cm², cells 1..16), `acceleration` (g), `angular` (dps), `force` (N),
/// `cop` (normalised insole frame), `sequence` (the frame's); each f32 as its
/// shortest decimal.
#[derive(Clone, Debug, PartialEq)]
pub struct BleSample {
    pub stamped: Stamped<InsoleSample>,
    /// The notification payload byte for byte, for raw logs.
    pub raw: Vec<u8>,
    /// The frame's sequence number.
    pub sequence: u64,
    /// In order, after a gap, or late (duplicates are never delivered).
    pub arrival: Arrival,
    /// The transport's id of the peripheral.
    pub peripheral: String,
}

struct Link {
    id: String,
    rx: NotificationStream,
}

/// One insole over BLE (one peripheral; run one driver per side). Counters
/// and the sequence tracker live across reconnections, so that frames missed
/// while the link was down count as lost.
pub struct BleInsoleDriver<T: BleTransport> {
    transport: T,
    config: BleConfig,
    clock: HostClock,
    tracker: SequenceTracker,
    counters: Counters,
    link: Option<Link>,
    ever_connected: bool,
    /// The peripheral of the first connection, the only one reconnected to.
    bound: Option<String>,
    reconnects: u64,
    malformed_burst: bool,
    finished: bool,
}

impl<T: BleTransport> BleInsoleDriver<T> {
    pub fn new(transport: T, config: BleConfig) -> BleInsoleDriver<T> {
        let modulus = config.decoder.sequence_modulus();
        BleInsoleDriver {
            transport,
            config,
            clock: HostClock::new(),
            tracker: SequenceTracker::new(modulus),
            counters: Counters::default(),
            link: None,
            ever_connected: false,
            bound: None,
            reconnects: 0,
            malformed_burst: false,
            finished: false,
        }
    }

    /// Stamps on a shared host timeline (several receivers, one origin).
    pub fn with_clock(mut self, clock: HostClock) -> Self {
        self.clock = clock;
        self
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Successful reconnections after a lost link.
    pub fn reconnects(&self) -> u64 {
        self.reconnects
    }

    /// The connected peripheral's id, if a link is up.
    pub fn peripheral(&self) -> Option<&str> {
        self.link.as_ref().map(|l| l.id.as_str())
    }

    pub fn transport(&self) -> &T {
        &self.transport
    }

    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    pub fn into_transport(self) -> T {
        self.transport
    }

    /// The next sample. Connects on the first call; an error of that first
    /// connection (no insole found, say) is returned and the next call tries
    /// again. After a loss it reconnects with backoff; when
    /// [`BleConfig::max_reconnects`] attempts fail it returns
    /// [`BleError::ReconnectsExhausted`] once, then `None`.
    ///
    /// Cancel-safe between samples: a dropped `next()` future loses no
    /// notification (a reconnection in progress starts over).
    pub async fn next(&mut self) -> Option<Result<BleSample, BleError>> {
        loop {
            if self.finished {
                return None;
            }
            if self.link.is_none() {
                let link = if self.ever_connected {
                    self.reconnect().await
                } else {
                    self.open().await
                };
                match link {
                    Ok(l) => {
                        self.ever_connected = true;
                        self.link = Some(l);
                    }
                    Err(e) => return Some(Err(e)),
                }
            }
            let Some(link) = self.link.as_mut() else {
                continue;
            };
            let received = match self.config.silence_timeout {
                None => link.rx.recv().await,
                Some(t) => tokio::time::timeout(t, link.rx.recv())
                    .await
                    .unwrap_or_else(|_| {
                        tracing::warn!("no notification from {} for {t:?}", link.id);
                        None
                    }),
            };
            match received {
                Some(raw) => {
                    if let Some(s) = self.accept(raw) {
                        return Some(Ok(s));
                    }
                }
                None => {
                    if let Some(l) = self.link.take() {
                        tracing::warn!("BLE link to {} lost; reconnecting", l.id);
                        // The stack may already consider it gone: nothing to do then.
                        if let Err(e) = self.transport.disconnect(&l.id).await {
                            tracing::debug!("disconnecting {}: {e}", l.id);
                        }
                    }
                }
            }
        }
    }

    /// The samples as a stream (ends after [`BleError::ReconnectsExhausted`]).
    pub fn into_stream(self) -> impl Stream<Item = Result<BleSample, BleError>> {
        futures_util::stream::unfold(self, |mut d| async move { d.next().await.map(|r| (r, d)) })
    }

    fn accept(&mut self, raw: Vec<u8>) -> Option<BleSample> {
        let frame = match self.config.decoder.decode(&raw) {
            Ok(f) => f,
            Err(e) => {
                self.counters.malformed += 1;
                if !self.malformed_burst {
                    tracing::warn!("malformed BLE frame ({} bytes): {e}", raw.len());
                    self.malformed_burst = true;
                }
                return None;
            }
        };
        self.malformed_burst = false;
        let arrival = self.tracker.observe(frame.sequence, &mut self.counters);
        if arrival == Arrival::Duplicate {
            return None;
        }
        let stamp = self.clock.stamp(frame.device_time_s);
        Some(BleSample {
            stamped: Stamped {
                stamp,
                sample: frame.sample,
            },
            raw,
            sequence: frame.sequence,
            arrival,
            peripheral: self.link.as_ref().map(|l| l.id.clone()).unwrap_or_default(),
        })
    }

    /// One attempt: scan, connect to the first match, subscribe.
    async fn open(&mut self) -> Result<Link, BleError> {
        let c = &self.config;
        let found = self.transport.scan(&c.filter, c.scan_timeout).await?;
        // Once connected, come back to the same insole: with a service-only
        // filter the other foot matches too, and its counter is another stream.
        let bound = self.bound.clone();
        let Some(p) = found
            .into_iter()
            .find(|p| bound.as_ref().is_none_or(|id| *id == p.id))
        else {
            return Err(BleError::NotFound {
                filter: self.config.filter.to_string(),
                scan: self.config.scan_timeout,
            });
        };
        self.transport.connect(&p.id).await?;
        match self
            .transport
            .subscribe(&p.id, self.config.characteristic)
            .await
        {
            Ok(rx) => {
                tracing::info!("BLE insole {} ({:?}) subscribed", p.id, p.name);
                self.bound = Some(p.id.clone());
                Ok(Link { id: p.id, rx })
            }
            Err(e) => {
                // Leave no half-open connection behind for the next attempt.
                let _ = self.transport.disconnect(&p.id).await;
                Err(e)
            }
        }
    }

    async fn reconnect(&mut self) -> Result<Link, BleError> {
        let mut attempt = 0u32;
        let mut last = String::from("connection lost");
        loop {
            if self.config.max_reconnects.is_some_and(|m| attempt >= m) {
                self.finished = true;
                return Err(BleError::ReconnectsExhausted {
                    attempts: attempt,
                    last,
                });
            }
            tokio::time::sleep(self.config.backoff.delay(attempt)).await;
            attempt += 1;
            match self.open().await {
                Ok(l) => {
                    self.reconnects += 1;
                    return Ok(l);
                }
                Err(e) => {
                    tracing::warn!("BLE reconnection attempt {attempt}: {e}");
                    last = e.to_string();
                }
            }
        }
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for BleSample {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let x = &self.stamped.sample;
        let mut m = s.serialize_struct("BleSample", 9)?;
        m.serialize_field("time", &x.device_time_s)?;
        m.serialize_field("host_time_s", &self.stamped.stamp.host_time_s)?;
        m.serialize_field("side", x.side.name())?;
        m.serialize_field("pressure", &x.pressure_n_cm2)?;
        m.serialize_field("acceleration", &x.acceleration_g.to_array())?;
        m.serialize_field("angular", &x.angular_rate_dps.to_array())?;
        m.serialize_field("force", &x.total_force_n)?;
        m.serialize_field("cop", &x.cop.to_array())?;
        m.serialize_field("sequence", &self.sequence)?;
        m.end()
    }
}

#[cfg(all(test, feature = "serde"))]
mod json_tests {
    use super::*;
    use crate::Side;
    use crate::stamp::Stamp;
    use glam::{Vec2, Vec3};

    #[test]
    fn a_sample_serialises_as_the_listener_prints_it() {
        let mut pressure_n_cm2 = [0.0f32; crate::CELL_COUNT];
        pressure_n_cm2[0] = 2.25;
        pressure_n_cm2[15] = 0.5;
        let sample = BleSample {
            stamped: Stamped {
                stamp: Stamp {
                    device_time_s: Some(3.21),
                    host_time_s: 0.75,
                    utc_ns: 0,
                },
                sample: InsoleSample {
                    side: Side::Right,
                    device_time_s: 3.21,
                    pressure_n_cm2,
                    acceleration_g: Vec3::new(0.02, -0.98, 0.1),
                    angular_rate_dps: Vec3::new(12.5, 0.0, -1.0),
                    total_force_n: 380.0,
                    cop: Vec2::new(0.1, -0.05),
                },
            },
            raw: vec![0; 4],
            sequence: 41,
            arrival: Arrival::InOrder,
            peripheral: "sim".into(),
        };
        let zeros = vec!["0.0"; 14].join(",");
        assert_eq!(
            serde_json::to_string(&sample).unwrap(),
            format!(
                concat!(
                    r#"{{"time":3.21,"host_time_s":0.75,"side":"right","pressure":[2.25,{},0.5],"#,
                    r#""acceleration":[0.02,-0.98,0.1],"angular":[12.5,0.0,-1.0],"force":380.0,"cop":[0.1,-0.05],"sequence":41}}"#
                ),
                zeros
            )
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_grows_to_its_ceiling() {
        let b = Backoff {
            initial: Duration::from_millis(100),
            max: Duration::from_millis(500),
            factor: 2.0,
        };
        let d: Vec<u128> = (0..5).map(|a| b.delay(a).as_millis()).collect();
        assert_eq!(d, vec![100, 200, 400, 500, 500]);
        let odd = Backoff {
            factor: f64::NAN,
            ..b
        };
        assert_eq!(odd.delay(u32::MAX), Duration::from_millis(100));
    }
}
