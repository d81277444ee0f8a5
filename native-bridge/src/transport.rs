//! Transports: how datagrams reach the robot.
//!
//! [`Transport`] is the seam for other links (a serial line with COBS
//! framing, Zenoh or ROS 2 behind cargo features): it moves whole
//! [`Message`]s with their sequence numbers and counts what it had to drop.
//! [`UdpTransport`] is the first implementation: one message per datagram on
//! `std::net::UdpSocket`, no async runtime.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::protocol::{self, DecodeError, Header, MAX_DATAGRAM, Message};

/// Counters of a transport. Monotonic; read with [`TransportStats::snapshot`].
#[derive(Debug, Default)]
pub struct TransportStats {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    /// Datagrams that failed to decode (short, foreign, truncated, malformed).
    pub malformed: AtomicU64,
    /// Datagrams from an address other than the peer.
    pub foreign_peer: AtomicU64,
    pub send_errors: AtomicU64,
}

/// A copy of [`TransportStats`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct StatsSnapshot {
    pub sent: u64,
    pub received: u64,
    pub malformed: u64,
    pub foreign_peer: u64,
    pub send_errors: u64,
}

impl TransportStats {
    pub fn snapshot(&self) -> StatsSnapshot {
        StatsSnapshot {
            sent: self.sent.load(Ordering::Relaxed),
            received: self.received.load(Ordering::Relaxed),
            malformed: self.malformed.load(Ordering::Relaxed),
            foreign_peer: self.foreign_peer.load(Ordering::Relaxed),
            send_errors: self.send_errors.load(Ordering::Relaxed),
        }
    }
}

/// Errors a transport reports to its caller (decode failures are counted,
/// not reported).
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
    #[error("encode: {0}")]
    Encode(#[from] protocol::EncodeError),
}

/// A message link to one peer.
pub trait Transport: Send {
    /// Send `msg` with sequence number `seq`.
    fn send(&self, seq: u32, msg: &Message) -> Result<(), TransportError>;
    /// Wait up to `timeout` for one valid message. Malformed datagrams are
    /// counted and skipped (the wait continues until the deadline). A zero
    /// timeout only takes what is already queued, without blocking.
    fn recv(&self, timeout: Duration) -> Result<Option<(Header, Message)>, TransportError>;
    fn stats(&self) -> StatsSnapshot;
}

/// Microseconds since this process first asked (a monotonic clock for stamps).
pub fn monotonic_us() -> u64 {
    use std::sync::OnceLock;
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_micros() as u64
}

/// UDP to a fixed peer.
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
    peer: SocketAddr,
    stats: TransportStats,
}

impl UdpTransport {
    /// Bind `local` (e.g. `127.0.0.1:0` for an ephemeral port) and talk to `peer`.
    pub fn connect(local: SocketAddr, peer: SocketAddr) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(local)?;
        Ok(Self { socket, peer, stats: TransportStats::default() })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    pub fn peer(&self) -> SocketAddr {
        self.peer
    }
}

/// Result of classifying one received datagram.
pub(crate) fn classify(bytes: &[u8], stats: &TransportStats) -> Option<(Header, Message)> {
    match protocol::decode(bytes) {
        Ok(m) => {
            stats.received.fetch_add(1, Ordering::Relaxed);
            Some(m)
        }
        Err(DecodeError::TooShort(_))
        | Err(DecodeError::BadMagic)
        | Err(DecodeError::BadVersion(_))
        | Err(DecodeError::UnknownKind(_))
        | Err(DecodeError::Length { .. })
        | Err(DecodeError::Body(_)) => {
            stats.malformed.fetch_add(1, Ordering::Relaxed);
            None
        }
    }
}

impl UdpTransport {
    /// A datagram from the expected peer that decodes; anything else is
    /// counted (foreign peer, or by `classify`) and dropped.
    fn accept(&self, datagram: &[u8], from: SocketAddr) -> Option<(Header, Message)> {
        if from != self.peer {
            self.stats.foreign_peer.fetch_add(1, Ordering::Relaxed);
            return None;
        }
        classify(datagram, &self.stats)
    }
}

impl Transport for UdpTransport {
    fn send(&self, seq: u32, msg: &Message) -> Result<(), TransportError> {
        let bytes = protocol::encode(seq, monotonic_us(), msg)?;
        match self.socket.send_to(&bytes, self.peer) {
            Ok(_) => {
                self.stats.sent.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Err(e) => {
                self.stats.send_errors.fetch_add(1, Ordering::Relaxed);
                // A refused datagram (peer not listening yet) is not fatal on UDP.
                if e.kind() == std::io::ErrorKind::ConnectionRefused { Ok(()) } else { Err(e.into()) }
            }
        }
    }

    fn recv(&self, timeout: Duration) -> Result<Option<(Header, Message)>, TransportError> {
        let mut buf = [0u8; MAX_DATAGRAM + 64];
        if timeout.is_zero() {
            // Socket time-outs are rounded up to the kernel's tick (several
            // ms): a drain must not block at all.
            self.socket.set_nonblocking(true)?;
            let got = loop {
                match self.socket.recv_from(&mut buf) {
                    Ok((n, from)) => {
                        if let Some(m) = self.accept(&buf[..n], from) {
                            break Ok(Some(m));
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break Ok(None),
                    Err(e)
                        if matches!(
                            e.kind(),
                            std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::ConnectionReset
                        ) =>
                    {
                        continue;
                    }
                    Err(e) => break Err(e.into()),
                }
            };
            self.socket.set_nonblocking(false)?;
            return got;
        }
        let deadline = Instant::now() + timeout;
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let wait = (deadline - now).max(Duration::from_micros(50));
            self.socket.set_read_timeout(Some(wait))?;
            match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    if let Some(m) = self.accept(&buf[..n], from) {
                        return Ok(Some(m));
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::ConnectionRefused
                            | std::io::ErrorKind::ConnectionReset
                    ) =>
                {
                    continue;
                }
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn stats(&self) -> StatsSnapshot {
        self.stats.snapshot()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{Command, Reset};

    #[test]
    fn udp_round_trip_and_garbage_is_counted() {
        let a = UdpSocket::bind("127.0.0.1:0").unwrap();
        let a_addr = a.local_addr().unwrap();
        let t = UdpTransport::connect("127.0.0.1:0".parse().unwrap(), a_addr).unwrap();
        let t_addr = t.local_addr().unwrap();
        t.send(7, &Message::Reset(Reset { seed: 3 })).unwrap();
        let mut buf = [0u8; 2048];
        let (n, _) = a.recv_from(&mut buf).unwrap();
        let (h, m) = protocol::decode(&buf[..n]).unwrap();
        assert_eq!(h.seq, 7);
        assert_eq!(m, Message::Reset(Reset { seed: 3 }));
        // Garbage, then a valid command: the garbage is counted and skipped.
        a.send_to(b"hello", t_addr).unwrap();
        a.send_to(&[0u8; 40], t_addr).unwrap();
        let cmd = Message::Command(Command { velocity: vec![1.0], stop: false });
        a.send_to(&protocol::encode(1, 0, &cmd).unwrap(), t_addr).unwrap();
        let got = t.recv(Duration::from_secs(5)).unwrap().unwrap();
        assert_eq!(got.1, cmd);
        assert_eq!(t.stats().malformed, 2);
        assert_eq!(t.stats().received, 1);
    }
}
