//! A take recorded from senders in this process over loopback (the demo's
//! live take, `bench record`, tests): each network device's UDP socket is
//! bound here on 127.0.0.1, port 0, and handed to the [`Recorder`] as it is,
//! so that no other program can take the port between its choice and the
//! recorder listening on it; the session's config is a [`SessionConfig`]
//! serialised with the ports the sockets got, not text put together by hand.
//!
//! The recorder does not depend on the simulator: a sender is any function
//! that streams a device's datagrams to an address (the simulator's emitters
//! in the program and the benches).

use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use tokio::sync::watch;

use crate::SessionConfig;
use crate::config::{DeviceConfig, DeviceKind, OperatorConfig, OutputConfig, SubjectConfig};
use crate::error::{AcqError, OpenError};
use crate::recorder::{Recorder, StopReason, TakeOutcome};
use crate::status::{LiveStatus, TakeState};

/// Where the sockets are bound: loopback, any free port.
const ANY_LOOPBACK_PORT: SocketAddr = SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 0);

/// A session whose network devices listen on sockets bound by
/// [`LoopbackSession::bind`].
pub struct LoopbackSession {
    pub config: SessionConfig,
    /// The config as the session keeps it: the serialised [`SessionConfig`]
    /// after a `#` comment line.
    pub config_text: String,
    sockets: Vec<(String, UdpSocket)>,
}

impl LoopbackSession {
    /// Binds a UDP socket on loopback for each `(name, kind)` device (`mvn`
    /// over UDP or `opengo`), and writes the config of a session of
    /// `subject` into `dir` with the ports they got; `comment` heads the
    /// config text (what the session is).
    pub fn bind(
        subject: SubjectConfig,
        dir: PathBuf,
        devices: &[(String, DeviceKind)],
        comment: &str,
    ) -> Result<LoopbackSession, AcqError> {
        let mut sockets = Vec::with_capacity(devices.len());
        let mut configs = Vec::with_capacity(devices.len());
        for (name, kind) in devices {
            if !matches!(kind, DeviceKind::Mvn | DeviceKind::OpenGo) {
                return Err(AcqError::device(
                    name,
                    format!(
                        "a {} device does not stream UDP: only mvn and opengo devices run on loopback",
                        kind.as_str()
                    ),
                ));
            }
            let socket =
                UdpSocket::bind(ANY_LOOPBACK_PORT).map_err(|source| AcqError::DeviceOpen {
                    device: name.clone(),
                    source: OpenError::Bind {
                        addr: ANY_LOOPBACK_PORT,
                        source,
                    },
                })?;
            let port = socket
                .local_addr()
                .map_err(|e| AcqError::device(name, format!("its socket's address: {e}")))?
                .port();
            configs.push(device_config(name, *kind, port));
            sockets.push((name.clone(), socket));
        }
        let config = SessionConfig {
            subject,
            output: OutputConfig {
                dir,
                flush_ms: 250,
                compression: Default::default(),
                chunk_bytes: 4 << 20,
            },
            devices: configs,
            operator: OperatorConfig::default(),
        };
        let toml = toml::to_string(&config).map_err(|e| AcqError::Config {
            file: "the loopback session's config".into(),
            what: e.to_string(),
        })?;
        let config_text = format!("# {comment}\n{toml}");
        // Checked as a config file is: what the session keeps must load.
        let config = SessionConfig::parse(&config_text, "the loopback session's config")?;
        Ok(LoopbackSession {
            config,
            config_text,
            sockets,
        })
    }

    /// Where a device's sender sends: its socket's address.
    pub fn addr(&self, device: &str) -> Option<SocketAddr> {
        let (_, s) = self.sockets.iter().find(|(n, _)| n == device)?;
        s.local_addr().ok()
    }

    /// Opens the session's recorder, with the sockets handed over.
    pub fn open(self) -> Result<Recorder, AcqError> {
        let mut rec = Recorder::open(self.config, self.config_text)?;
        for (name, socket) in self.sockets {
            rec.set_udp_socket(&name, socket);
        }
        Ok(rec)
    }
}

fn device_config(name: &str, kind: DeviceKind, port: u16) -> DeviceConfig {
    DeviceConfig {
        name: name.to_string(),
        kind,
        transport: None,
        port: Some(port),
        address: Some(IpAddr::V4(Ipv4Addr::LOCALHOST)),
        layout: None,
        rate_hz: None,
        path: None,
        baud: None,
        ble_name: None,
        ble_service: None,
        stall_ms: None,
    }
}

/// What a sender streams: called on a thread of its own with the device's
/// address once the take records, and a flag set when the take has ended
/// (the sender should stop); returns what it measured of itself, or why it
/// failed.
pub type SendFn<R> = Box<dyn FnOnce(SocketAddr, Arc<AtomicBool>) -> Result<R, String> + Send>;

/// One device's sender.
pub struct Sender<R> {
    /// The device it sends to, as named in the session.
    pub device: String,
    pub send: SendFn<R>,
}

/// How long a loopback take records.
#[derive(Clone, Copy, Debug)]
pub struct TakeLimits {
    /// The take stops this long after the last sender has returned (what
    /// is in flight on loopback arrives).
    pub tail: Duration,
    /// And at the latest after this long, senders or not.
    pub limit: Duration,
}

/// A loopback take as recorded.
pub struct LoopbackTake<R> {
    pub outcome: TakeOutcome,
    pub reason: StopReason,
    /// Each sender's result, in the order the senders were given.
    pub sent: Vec<(String, R)>,
    /// The recorder's last status of the take (the jumps it confirmed live).
    pub status: LiveStatus,
}

/// Records take `name` of `rec` while `senders` stream to their devices:
/// they start together once the recorder has opened every device, and the
/// take ends `limits.tail` after the last one returns. Each sender's device
/// must be one that [`LoopbackSession`] bound.
pub async fn record<R: Send + 'static>(
    rec: &mut Recorder,
    name: &str,
    senders: Vec<Sender<R>>,
    limits: TakeLimits,
) -> Result<LoopbackTake<R>, AcqError> {
    let mut targets = Vec::with_capacity(senders.len());
    for s in senders {
        let addr = rec
            .udp_socket_addr(&s.device)
            .ok_or_else(|| AcqError::device(&s.device, "has no socket of the loopback session"))?;
        targets.push((s, addr));
    }
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, status_rx) = watch::channel(LiveStatus::idle(&rec.session_name()));
    let last_status = status_rx.clone();
    let ended = Arc::new(AtomicBool::new(false));
    let recording = {
        let ended = ended.clone();
        async move {
            let r = rec
                .record_take(name, Some(limits.limit), stop_rx, status_tx)
                .await;
            ended.store(true, Ordering::Relaxed);
            r
        }
    };
    let sending = send_when_recording(targets, status_rx, ended, stop_tx, limits.tail);
    let (recorded, sent) = tokio::join!(recording, sending);
    let (outcome, reason) = recorded?;
    let status = last_status.borrow().clone();
    Ok(LoopbackTake {
        outcome,
        reason,
        sent: sent?,
        status,
    })
}

/// Starts every sender once the status says the take records, waits for
/// them, and stops the take `tail` later. A take that ends before it
/// records starts none.
async fn send_when_recording<R: Send + 'static>(
    targets: Vec<(Sender<R>, SocketAddr)>,
    mut status: watch::Receiver<LiveStatus>,
    ended: Arc<AtomicBool>,
    stop: watch::Sender<bool>,
    tail: Duration,
) -> Result<Vec<(String, R)>, AcqError> {
    while status.borrow_and_update().state != TakeState::Recording {
        if status.changed().await.is_err() {
            return Ok(Vec::new());
        }
    }
    let mut threads = Vec::with_capacity(targets.len());
    for (s, addr) in targets {
        let ended = ended.clone();
        let send = s.send;
        let thread = std::thread::Builder::new()
            .name(format!("send {}", s.device))
            .spawn(move || send(addr, ended))
            .map_err(|e| AcqError::device(&s.device, format!("starting its sender: {e}")))?;
        threads.push((s.device, thread));
    }
    let joined = tokio::task::spawn_blocking(move || {
        threads
            .into_iter()
            .map(|(device, t)| {
                let r = t
                    .join()
                    .map_err(|_| "it panicked".to_string())
                    .and_then(|r| r);
                (device, r)
            })
            .collect::<Vec<_>>()
    })
    .await
    .map_err(|e| AcqError::Other(format!("the loopback senders: {e}")))?;
    tokio::time::sleep(tail).await;
    let _ = stop.send(true);
    joined
        .into_iter()
        .map(|(device, r)| match r {
            Ok(v) => Ok((device, v)),
            Err(e) => Err(AcqError::device(&device, format!("its sender failed: {e}"))),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subject() -> SubjectConfig {
        SubjectConfig {
            id: "S1".into(),
            weight_kg: 72.5,
            height_m: 1.78,
            shoe_length_cm: 27.0,
            insole_size: 7,
            sex: Some("F".into()),
            age_years: None,
            arm_span_cm: None,
        }
    }

    fn devices() -> Vec<(String, DeviceKind)> {
        vec![
            ("suit".into(), DeviceKind::Mvn),
            ("insoles".into(), DeviceKind::OpenGo),
        ]
    }

    #[test]
    fn the_config_is_the_serialised_session_with_the_bound_ports() {
        let dir = tempfile::tempdir().unwrap();
        let s = LoopbackSession::bind(subject(), dir.path().into(), &devices(), "a test").unwrap();
        assert!(s.config_text.starts_with("# a test\n"));
        // The text is what the session keeps: it reads back as the same config.
        let back = SessionConfig::parse(&s.config_text, "kept").unwrap();
        assert_eq!(back, s.config);
        assert!(
            s.config_text.contains("height_m = 1.78\n"),
            "{}",
            s.config_text
        );
        assert!(!s.config_text.contains("age_years"), "{}", s.config_text);
        assert_eq!(s.config.subject.sex.as_deref(), Some("F"));
        for (name, _) in devices() {
            let d = s.config.devices.iter().find(|d| d.name == name).unwrap();
            let addr = s.addr(&name).unwrap();
            assert_eq!(d.listen_addr(), Some(addr));
            assert_eq!(addr.ip(), IpAddr::V4(Ipv4Addr::LOCALHOST));
            assert_ne!(addr.port(), 0);
        }
        // The sockets are held: the ports cannot be bound again meanwhile.
        let taken = s.addr("suit").unwrap();
        assert_eq!(
            UdpSocket::bind(taken).unwrap_err().kind(),
            std::io::ErrorKind::AddrInUse
        );
    }

    #[test]
    fn a_device_that_streams_no_udp_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = LoopbackSession::bind(
            subject(),
            dir.path().into(),
            &[("imu".into(), DeviceKind::Xbus)],
            "a test",
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("device `imu`"), "{e}");
    }

    /// An OpenGo text datagram with every value: time, then 25 per side.
    fn opengo_datagram(time_s: f64) -> String {
        let mut fields = vec![format!("{time_s:.2}")];
        fields.extend(std::iter::repeat_n("1.0".to_string(), 50));
        fields.join(" ")
    }

    #[test]
    fn every_datagram_sent_is_recorded_through_the_handed_sockets() {
        let dir = tempfile::tempdir().unwrap();
        let s = LoopbackSession::bind(
            subject(),
            dir.path().join("session"),
            &[("insoles".into(), DeviceKind::OpenGo)],
            "a test",
        )
        .unwrap();
        let mut rec = s.open().unwrap();
        let send: SendFn<u64> = Box::new(|to: SocketAddr, _ended| {
            let out = UdpSocket::bind(ANY_LOOPBACK_PORT).map_err(|e| e.to_string())?;
            for k in 0..100 {
                out.send_to(opengo_datagram(k as f64 / 100.0).as_bytes(), to)
                    .map_err(|e| e.to_string())?;
                std::thread::sleep(Duration::from_millis(2));
            }
            Ok(100)
        });
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        let limits = TakeLimits {
            tail: Duration::from_millis(300),
            limit: Duration::from_secs(30),
        };
        let senders = vec![Sender {
            device: "insoles".into(),
            send,
        }];
        let take = rt
            .block_on(record(&mut rec, "t1", senders, limits))
            .unwrap();
        assert_eq!(take.sent, vec![("insoles".to_string(), 100)]);
        assert_eq!(take.reason, StopReason::Requested);
        assert!(take.outcome.error.is_none());
        let d = &take.outcome.entry.devices[0];
        assert_eq!((d.raw_records, d.malformed), (100, 0));
        // A second take listens on the same socket again.
        let again: SendFn<u64> = Box::new(|to: SocketAddr, _| {
            let out = UdpSocket::bind(ANY_LOOPBACK_PORT).map_err(|e| e.to_string())?;
            for k in 0..10 {
                out.send_to(opengo_datagram(k as f64 / 100.0).as_bytes(), to)
                    .map_err(|e| e.to_string())?;
            }
            Ok(10)
        });
        let senders = vec![Sender {
            device: "insoles".into(),
            send: again,
        }];
        let take = rt
            .block_on(record(&mut rec, "t2", senders, limits))
            .unwrap();
        assert_eq!(take.outcome.entry.devices[0].raw_records, 10);
    }

    #[test]
    fn a_sender_for_a_device_without_a_socket_is_refused_before_recording() {
        let dir = tempfile::tempdir().unwrap();
        let s = LoopbackSession::bind(subject(), dir.path().into(), &devices(), "a test").unwrap();
        let mut rec = s.open().unwrap();
        let senders = vec![Sender::<u64> {
            device: "nobody".into(),
            send: Box::new(|_, _| Ok(0)),
        }];
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let limits = TakeLimits {
            tail: Duration::ZERO,
            limit: Duration::from_secs(1),
        };
        let e = rt
            .block_on(record(&mut rec, "t1", senders, limits))
            .err()
            .unwrap();
        assert!(e.to_string().contains("device `nobody`"), "{e}");
        assert!(rec.manifest.take("t1").is_none());
    }
}
