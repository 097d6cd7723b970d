//! UDP sockets for the live receivers, with a receive buffer large enough
//! for the bursts of many senders (the kernel's default of about 200 kB
//! overflows when 50 suits send in the same millisecond).

use std::io;
use std::net::SocketAddr;

use socket2::{Domain, Protocol, Socket, Type};

/// What the receivers ask for; Linux grants at most `net.core.rmem_max`.
pub const RECV_BUFFER_BYTES: usize = 8 << 20;

/// Binds a non-blocking UDP socket with a receive buffer of `recv_buffer`
/// bytes (or what the system allows; a smaller grant is logged).
pub fn bind_udp(addr: SocketAddr, recv_buffer: usize) -> io::Result<tokio::net::UdpSocket> {
    let socket = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP))?;
    ask_recv_buffer(&socket, addr, recv_buffer);
    socket.bind(&addr.into())?;
    socket.set_nonblocking(true)?;
    tokio::net::UdpSocket::from_std(socket.into())
}

/// Takes over a UDP socket that its caller bound (a test harness that binds
/// port 0 and keeps the socket, so that no other process can take the port
/// between choosing it and listening on it), with the receivers' buffer.
pub fn adopt_udp(
    socket: std::net::UdpSocket,
    recv_buffer: usize,
) -> io::Result<tokio::net::UdpSocket> {
    let addr = socket.local_addr()?;
    let socket = Socket::from(socket);
    ask_recv_buffer(&socket, addr, recv_buffer);
    socket.set_nonblocking(true)?;
    tokio::net::UdpSocket::from_std(socket.into())
}

fn ask_recv_buffer(socket: &Socket, addr: SocketAddr, recv_buffer: usize) {
    if let Err(e) = socket.set_recv_buffer_size(recv_buffer) {
        tracing::warn!("UDP {addr}: cannot set a {recv_buffer}-byte receive buffer: {e}");
    }
    if let Ok(granted) = socket.recv_buffer_size()
        && granted < recv_buffer.min(1 << 20)
    {
        tracing::warn!(
            "UDP {addr}: receive buffer {granted} bytes (asked {recv_buffer}; raise net.core.rmem_max for many senders)"
        );
    }
}
