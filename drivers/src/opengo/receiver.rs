//! The UDP receiver of the OpenGo live stream. The datagrams carry no
//! sequence number: losses, late and repeated samples are counted from the
//! time field on the insoles' sample grid.

use std::collections::HashMap;
use std::io;
use std::net::SocketAddr;

use tokio::net::UdpSocket;

use super::udp::{UdpLayout, UdpSample};
use crate::counters::{Arrival, BurstLog, Counters, SequenceTracker};
use crate::stamp::{HostClock, Stamp, Stamped};

type Tap = Box<dyn FnMut(&Stamp, &[u8]) + Send>;

/// Senders whose losses are tracked; further ones are delivered untracked.
const MAX_SOURCES: usize = 1024;

pub struct OpenGoReceiver {
    socket: UdpSocket,
    layout: UdpLayout,
    rate_hz: f64,
    buf: Vec<u8>,
    sources: HashMap<SocketAddr, SequenceTracker>,
    counters: Counters,
    clock: HostClock,
    log: BurstLog,
    tap: Option<Tap>,
}

fn check_rate(rate_hz: f64) -> io::Result<()> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(())
    } else {
        Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("sample rate {rate_hz} Hz"),
        ))
    }
}

impl OpenGoReceiver {
    /// `rate_hz` is the insoles' sample rate (100 Hz by default in the app):
    /// the time field is read as a sample index on that grid.
    pub async fn bind(
        addr: SocketAddr,
        layout: UdpLayout,
        rate_hz: f64,
        clock: HostClock,
    ) -> io::Result<OpenGoReceiver> {
        check_rate(rate_hz)?;
        let socket = crate::socket::bind_udp(addr, crate::socket::RECV_BUFFER_BYTES)?;
        Ok(OpenGoReceiver::over(socket, layout, rate_hz, clock))
    }

    /// A receiver on a socket its caller bound already (see
    /// [`crate::socket::adopt_udp`]); needs a tokio runtime, as `bind` does.
    pub fn from_udp_socket(
        socket: std::net::UdpSocket,
        layout: UdpLayout,
        rate_hz: f64,
        clock: HostClock,
    ) -> io::Result<OpenGoReceiver> {
        check_rate(rate_hz)?;
        let socket = crate::socket::adopt_udp(socket, crate::socket::RECV_BUFFER_BYTES)?;
        Ok(OpenGoReceiver::over(socket, layout, rate_hz, clock))
    }

    fn over(socket: UdpSocket, layout: UdpLayout, rate_hz: f64, clock: HostClock) -> Self {
        OpenGoReceiver {
            socket,
            layout,
            rate_hz,
            buf: vec![0; 65536],
            sources: HashMap::new(),
            counters: Counters::default(),
            clock,
            log: BurstLog::default(),
            tap: None,
        }
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Calls `tap` with every datagram as received, byte for byte, malformed
    /// and repeated ones included; its stamp has the datagram's time where
    /// the datagram parses.
    pub fn set_raw_tap(&mut self, tap: impl FnMut(&Stamp, &[u8]) + Send + 'static) {
        self.tap = Some(Box::new(tap));
    }

    /// The next sample; malformed datagrams and duplicates are counted and skipped.
    pub async fn next(&mut self) -> io::Result<Stamped<UdpSample>> {
        let mut sample = UdpSample::missing();
        loop {
            let (n, from) = self.socket.recv_from(&mut self.buf).await?;
            let mut stamp = self.clock.stamp(None);
            let bytes = &self.buf[..n];
            let parsed = self.layout.parse_datagram(bytes, &mut sample);
            if let Some(tap) = &mut self.tap {
                // The one parse serves the tap too: it gets the device time
                // of every datagram that reads, and every datagram's bytes.
                let mut at = stamp;
                at.device_time_s = parsed.as_ref().ok().map(|()| sample.time_s);
                tap(&at, bytes);
            }
            if let Err(e) = parsed {
                self.counters.malformed += 1;
                self.log.note("OpenGo UDP", &e);
                continue;
            }
            let index = (sample.time_s * self.rate_hz).round() as u64;
            // Bounded: garbage from many addresses cannot grow the map.
            if !self.sources.contains_key(&from) && self.sources.len() >= MAX_SOURCES {
                self.counters.received += 1;
            } else {
                let tracker = self
                    .sources
                    .entry(from)
                    .or_insert_with(|| SequenceTracker::new(1 << 40));
                if tracker.observe(index, &mut self.counters) == Arrival::Duplicate {
                    continue;
                }
            }
            stamp.device_time_s = Some(sample.time_s);
            return Ok(Stamped { stamp, sample });
        }
    }

    /// The receiver as a stream of samples; an I/O error is an item, and the
    /// stream never ends by itself.
    pub fn into_stream(self) -> impl futures_util::Stream<Item = io::Result<Stamped<UdpSample>>> {
        futures_util::stream::unfold(self, |mut r| async move {
            let item = r.next().await;
            Some((item, r))
        })
    }
}
