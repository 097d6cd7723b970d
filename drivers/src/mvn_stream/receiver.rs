//! UDP and TCP receivers of the MVN network stream. Each yields whole
//! messages (fragments reassembled), stamped on arrival, and counts losses,
//! late and repeated messages from the sample counter per sender, character
//! and message type.

use std::collections::HashMap;
use std::io;
use std::net::SocketAddr;

use tokio::io::AsyncReadExt;
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use super::header::{HEADER_LEN, MessageType};
use super::message::{Datagram, MvnPacket};
use super::reassembly::{Reassembled, Reassembler};
use crate::counters::{Arrival, BurstLog, Counters, SequenceTracker};
use crate::stamp::{HostClock, Stamp, Stamped};

/// How MVN sends: datagrams (the default) or a TCP stream of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Transport {
    Udp,
    Tcp,
}

/// As the session config spells it (`transport = "udp"`).
impl std::fmt::Display for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Transport::Udp => "udp",
            Transport::Tcp => "tcp",
        })
    }
}

enum TcpEvent {
    Datagram(u32, Vec<u8>, Stamp),
    /// Bytes skipped to find the next "MXTP".
    Garbage(u32, usize),
    /// The connection ended: its sequence state can go.
    Closed(u32),
}

/// Where a datagram came from: a UDP sender's address or a TCP connection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Source {
    Udp(SocketAddr),
    Tcp(u32),
}

/// Senders tracked at once. Datagrams from further senders are still
/// delivered, but without loss statistics, so that garbage from many
/// addresses cannot grow the receiver's memory.
const MAX_SOURCES: usize = 1024;

enum Input {
    Udp(UdpSocket),
    Tcp {
        rx: mpsc::Receiver<TcpEvent>,
        accept: JoinHandle<()>,
    },
}

type Tap = Box<dyn FnMut(&Stamp, &[u8]) + Send>;

/// A receiver bound to a local address. MVN is the sender in both transports:
/// for TCP it connects to us, so we listen (any number of senders).
pub struct MvnReceiver {
    input: Input,
    local: SocketAddr,
    buf: Vec<u8>,
    state: State,
}

struct State {
    reasm: Reassembler,
    sources: HashMap<Source, u32>,
    trackers: HashMap<(u32, u8, MessageType), SequenceTracker>,
    next_source: u32,
    untracked_warned: bool,
    counters: Counters,
    clock: HostClock,
    log: BurstLog,
    tap: Option<Tap>,
}

impl Drop for MvnReceiver {
    fn drop(&mut self) {
        if let Input::Tcp { accept, .. } = &self.input {
            accept.abort();
        }
    }
}

impl MvnReceiver {
    pub async fn bind(
        addr: SocketAddr,
        transport: Transport,
        clock: HostClock,
    ) -> io::Result<MvnReceiver> {
        let (input, local) = match transport {
            Transport::Udp => {
                let socket = crate::socket::bind_udp(addr, crate::socket::RECV_BUFFER_BYTES)?;
                let local = socket.local_addr()?;
                (Input::Udp(socket), local)
            }
            Transport::Tcp => {
                let listener = TcpListener::bind(addr).await?;
                let local = listener.local_addr()?;
                let (tx, rx) = mpsc::channel(4096);
                let accept = tokio::spawn(accept_loop(listener, clock, tx));
                (Input::Tcp { rx, accept }, local)
            }
        };
        Ok(MvnReceiver::over(input, local, clock))
    }

    /// A UDP receiver on a socket its caller bound already (see
    /// [`crate::socket::adopt_udp`]); needs a tokio runtime, as `bind` does.
    pub fn from_udp_socket(
        socket: std::net::UdpSocket,
        clock: HostClock,
    ) -> io::Result<MvnReceiver> {
        let socket = crate::socket::adopt_udp(socket, crate::socket::RECV_BUFFER_BYTES)?;
        let local = socket.local_addr()?;
        Ok(MvnReceiver::over(Input::Udp(socket), local, clock))
    }

    fn over(input: Input, local: SocketAddr, clock: HostClock) -> MvnReceiver {
        MvnReceiver {
            input,
            local,
            buf: vec![0; 65536],
            state: State {
                reasm: Reassembler::new(),
                sources: HashMap::new(),
                trackers: HashMap::new(),
                next_source: 0,
                untracked_warned: false,
                counters: Counters::default(),
                clock,
                log: BurstLog::default(),
                tap: None,
            },
        }
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Counts over every sender, character and message type.
    pub fn counters(&self) -> Counters {
        self.state.counters
    }

    /// Calls `tap` with every datagram as received, before any parsing (for a
    /// raw log that keeps the bytes exactly).
    pub fn set_raw_tap(&mut self, tap: impl FnMut(&Stamp, &[u8]) + Send + 'static) {
        self.state.tap = Some(Box::new(tap));
    }

    /// The next whole message. Malformed datagrams and duplicates are counted
    /// and skipped; late messages are delivered.
    pub async fn next(&mut self) -> io::Result<Stamped<MvnPacket>> {
        loop {
            let got = match &mut self.input {
                Input::Udp(socket) => {
                    let (n, from) = socket.recv_from(&mut self.buf).await?;
                    let stamp = self.state.clock.stamp(None);
                    self.state.accept(Source::Udp(from), &self.buf[..n], stamp)
                }
                Input::Tcp { rx, .. } => match rx.recv().await {
                    Some(TcpEvent::Datagram(source, bytes, stamp)) => {
                        self.state.accept(Source::Tcp(source), &bytes, stamp)
                    }
                    Some(TcpEvent::Closed(source)) => {
                        self.state.forget(Source::Tcp(source));
                        None
                    }
                    Some(TcpEvent::Garbage(source, n)) => {
                        self.state.counters.malformed += 1;
                        self.state.log.note(
                            "MVN TCP",
                            &format_args!("sender {source}: {n} bytes before the next MXTP header"),
                        );
                        None
                    }
                    None => {
                        return Err(io::Error::new(
                            io::ErrorKind::BrokenPipe,
                            "the TCP listener stopped",
                        ));
                    }
                },
            };
            if let Some(p) = got {
                return Ok(p);
            }
        }
    }

    /// The receiver as a stream of messages; an I/O error is an item, and the
    /// stream never ends by itself.
    pub fn into_stream(self) -> impl futures_util::Stream<Item = io::Result<Stamped<MvnPacket>>> {
        futures_util::stream::unfold(self, |mut r| async move {
            let item = r.next().await;
            Some((item, r))
        })
    }
}

const UNTRACKED: u32 = u32::MAX;

impl State {
    /// The id of a sender that sent a well-formed datagram.
    fn source_id(&mut self, from: Source) -> u32 {
        if let Some(&id) = self.sources.get(&from) {
            return id;
        }
        if self.sources.len() >= MAX_SOURCES {
            if !self.untracked_warned {
                tracing::warn!("MVN: more than {MAX_SOURCES} senders; new ones go untracked");
                self.untracked_warned = true;
            }
            return UNTRACKED;
        }
        let id = self.next_source;
        self.next_source += 1;
        self.sources.insert(from, id);
        id
    }

    /// Drops a closed connection's sequence state.
    fn forget(&mut self, from: Source) {
        if let Some(id) = self.sources.remove(&from) {
            self.trackers.retain(|k, _| k.0 != id);
        }
    }

    fn accept(
        &mut self,
        from: Source,
        bytes: &[u8],
        mut stamp: Stamp,
    ) -> Option<Stamped<MvnPacket>> {
        if let Some(tap) = &mut self.tap {
            tap(&stamp, bytes);
        }
        let d = match Datagram::parse(bytes) {
            Ok(d) => d,
            Err(e) => {
                self.counters.malformed += 1;
                self.log.note("MVN", &e);
                return None;
            }
        };
        let source = self.source_id(from);
        let whole;
        let d = if d.header.is_whole() {
            d
        } else {
            match self.reasm.push(source, &d) {
                Reassembled::Complete(w) => {
                    whole = w;
                    whole
                }
                Reassembled::Pending => return None,
                // A repeated message repeats its last fragment too: count
                // the message once.
                Reassembled::DuplicateFragment => {
                    if d.header.is_last_fragment() {
                        self.counters.duplicated += 1;
                    }
                    return None;
                }
                Reassembled::Inconsistent => {
                    self.counters.malformed += 1;
                    self.log.note(
                        "MVN",
                        &format_args!(
                            "{} sample {}: fragment {} contradicts the others",
                            d.header.message_type.name(),
                            d.header.sample_counter,
                            d.header.fragment_index()
                        ),
                    );
                    return None;
                }
            }
        };
        let message = match d.message() {
            Ok(m) => m,
            Err(e) => {
                self.counters.malformed += 1;
                self.log.note("MVN", &e);
                return None;
            }
        };
        let h = d.header;
        if h.message_type.is_per_sample() && source != UNTRACKED {
            let tracker = self
                .trackers
                .entry((source, h.character, h.message_type))
                .or_insert_with(|| SequenceTracker::new(1 << 32));
            if tracker.observe(u64::from(h.sample_counter), &mut self.counters)
                == Arrival::Duplicate
            {
                return None;
            }
        } else {
            self.counters.received += 1;
        }
        stamp.device_time_s = Some(f64::from(h.time_code_ms) / 1000.0);
        Some(Stamped {
            stamp,
            sample: MvnPacket {
                header: h,
                body: message.to_body(),
            },
        })
    }
}

async fn accept_loop(listener: TcpListener, clock: HostClock, tx: mpsc::Sender<TcpEvent>) {
    let mut next_id = 0u32;
    loop {
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            Err(e) => {
                // Out of file descriptors, say: wait rather than spin.
                tracing::warn!("MVN TCP: accept failed: {e}");
                tokio::time::sleep(std::time::Duration::from_millis(100)).await;
                continue;
            }
        };
        let _ = stream.set_nodelay(true);
        tokio::spawn(read_connection(stream, next_id, clock, tx.clone()));
        next_id += 1;
    }
}

/// Splits one connection's bytes into datagrams by their declared payload
/// size; bytes that do not start a header are skipped up to the next "MXTP".
async fn read_connection(
    mut stream: TcpStream,
    id: u32,
    clock: HostClock,
    tx: mpsc::Sender<TcpEvent>,
) {
    let mut buf: Vec<u8> = Vec::with_capacity(1 << 16);
    let mut chunk = vec![0u8; 1 << 16];
    let mut skipped = 0usize;
    loop {
        let n = match stream.read(&mut chunk).await {
            Ok(0) | Err(_) => {
                let _ = tx.send(TcpEvent::Closed(id)).await;
                return;
            }
            Ok(n) => n,
        };
        buf.extend_from_slice(&chunk[..n]);
        let mut at = 0;
        loop {
            let rest = &buf[at..];
            if rest.len() < 4 {
                break;
            }
            if &rest[..4] != b"MXTP" {
                let skip = rest[1..]
                    .windows(4)
                    .position(|w| w == b"MXTP")
                    .map_or(rest.len().saturating_sub(3), |p| p + 1);
                at += skip;
                skipped += skip;
                continue;
            }
            // One run of garbage is one malformed event, however the reads split it.
            if skipped > 0 {
                if tx.send(TcpEvent::Garbage(id, skipped)).await.is_err() {
                    return;
                }
                skipped = 0;
            }
            if rest.len() < HEADER_LEN {
                break;
            }
            let len = HEADER_LEN + usize::from(u16::from_be_bytes([rest[22], rest[23]]));
            if rest.len() < len {
                break;
            }
            let frame = rest[..len].to_vec();
            at += len;
            if tx
                .send(TcpEvent::Datagram(id, frame, clock.stamp(None)))
                .await
                .is_err()
            {
                return;
            }
        }
        buf.drain(..at);
    }
}
