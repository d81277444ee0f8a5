//! Transports: how datagrams reach the robot.
//!
//! [`Transport`] is the seam for other links (a serial line with COBS
//! framing, Zenoh or ROS 2 behind cargo features): it moves whole
//! [`Message`]s with their sequence numbers and counts what it had to drop.
//! [`UdpTransport`] is the first implementation: one message per datagram on
//! `std::net::UdpSocket`, no async runtime.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::protocol::{self, AuthKey, DecodeError, Header, Kind, MAX_DATAGRAM, Message};

/// Counters of a transport. Monotonic; read with [`TransportStats::snapshot`].
#[derive(Debug, Default)]
pub struct TransportStats {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    /// Datagrams that failed to decode (short, foreign, truncated, malformed).
    pub malformed: AtomicU64,
    /// Datagrams from an address other than the peer.
    pub foreign_peer: AtomicU64,
    /// Untagged datagrams refused because a key is configured, and tagged
    /// ones whose tag did not verify.
    pub unauthenticated: AtomicU64,
    /// Authenticated datagrams whose `seq` was not newer than the last one
    /// accepted of the same kind (replays).
    pub replayed: AtomicU64,
    pub send_errors: AtomicU64,
}

/// A copy of [`TransportStats`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct StatsSnapshot {
    pub sent: u64,
    pub received: u64,
    pub malformed: u64,
    pub foreign_peer: u64,
    pub unauthenticated: u64,
    pub replayed: u64,
    pub send_errors: u64,
}

impl TransportStats {
    pub fn snapshot(&self) -> StatsSnapshot {
        StatsSnapshot {
            sent: self.sent.load(Ordering::Relaxed),
            received: self.received.load(Ordering::Relaxed),
            malformed: self.malformed.load(Ordering::Relaxed),
            foreign_peer: self.foreign_peer.load(Ordering::Relaxed),
            unauthenticated: self.unauthenticated.load(Ordering::Relaxed),
            replayed: self.replayed.load(Ordering::Relaxed),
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

/// A message link to one peer. `Sync`: the control loop's stop guard sends
/// its stop through a shared reference.
pub trait Transport: Send + Sync {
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

/// Replay protection of authenticated datagrams: the last `seq` accepted per
/// message kind (of one sender). A datagram whose `seq` is not greater is a
/// replay (or a duplicate): refused.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReplayWindow {
    /// Indexed by the kind byte (1 ..= 6).
    last: [Option<u32>; 7],
}

impl ReplayWindow {
    /// Accept `seq` for `kind` if it is newer than the last accepted; record it.
    pub fn accept(&mut self, kind: Kind, seq: u32) -> bool {
        let slot = &mut self.last[kind as usize % 7];
        if slot.is_some_and(|last| seq <= last) {
            return false;
        }
        *slot = Some(seq);
        true
    }
}

/// Log a refused datagram on stderr: the first of each reason, then every
/// power of two (so a flood cannot flood the terminal). Never logs the key.
pub(crate) fn log_refused(count: u64, what: &str, from: SocketAddr) {
    if count.is_power_of_two() {
        eprintln!("tawdi: refused datagram from {from}: {what} ({count} so far)");
    }
}

/// UDP to a fixed peer (the bridge is pinned to one robot address for the
/// whole session; datagrams from any other address are counted and dropped).
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
    peer: SocketAddr,
    stats: TransportStats,
    key: Option<AuthKey>,
    replay: Mutex<ReplayWindow>,
}

impl UdpTransport {
    /// Bind `local` (e.g. `127.0.0.1:0` for an ephemeral port) and talk to `peer`.
    pub fn connect(local: SocketAddr, peer: SocketAddr) -> std::io::Result<Self> {
        Self::connect_with_key(local, peer, None)
    }

    /// As [`UdpTransport::connect`]; with a key, every datagram is
    /// authenticated (sent tagged, received only if the tag verifies and its
    /// `seq` is newer than the last of its kind).
    pub fn connect_with_key(local: SocketAddr, peer: SocketAddr, key: Option<AuthKey>) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(local)?;
        Ok(Self { socket, peer, stats: TransportStats::default(), key, replay: Mutex::new(ReplayWindow::default()) })
    }

    pub fn is_authenticated(&self) -> bool {
        self.key.is_some()
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    pub fn peer(&self) -> SocketAddr {
        self.peer
    }
}

/// What became of one received datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    Malformed,
    Unauthenticated,
    Replayed,
    ForeignPeer,
}

/// Decode (and with a key authenticate) one datagram; count a refusal.
pub(crate) fn classify(
    bytes: &[u8],
    key: Option<&AuthKey>,
    stats: &TransportStats,
) -> Result<(Header, Message), Refusal> {
    match protocol::decode_with(bytes, key) {
        Ok(m) => Ok(m),
        Err(DecodeError::Unauthenticated) | Err(DecodeError::BadTag) => {
            stats.unauthenticated.fetch_add(1, Ordering::Relaxed);
            Err(Refusal::Unauthenticated)
        }
        Err(DecodeError::TooShort(_))
        | Err(DecodeError::BadMagic)
        | Err(DecodeError::BadVersion(_))
        | Err(DecodeError::UnknownKind(_))
        | Err(DecodeError::Length { .. })
        | Err(DecodeError::Body(_))
        | Err(DecodeError::NoKey) => {
            stats.malformed.fetch_add(1, Ordering::Relaxed);
            Err(Refusal::Malformed)
        }
    }
}

impl UdpTransport {
    /// A datagram from the pinned peer that decodes (authenticated and newer
    /// than the last of its kind when a key is set); anything else is
    /// counted, logged and dropped.
    fn accept(&self, datagram: &[u8], from: SocketAddr) -> Option<(Header, Message)> {
        if from != self.peer {
            let n = self.stats.foreign_peer.fetch_add(1, Ordering::Relaxed) + 1;
            log_refused(n, &format!("not the robot {}", self.peer), from);
            return None;
        }
        match classify(datagram, self.key.as_ref(), &self.stats) {
            Ok((h, m)) => {
                if self.key.is_some() {
                    let fresh = self.replay.lock().map(|mut w| w.accept(h.kind, h.seq)).unwrap_or(false);
                    if !fresh {
                        let n = self.stats.replayed.fetch_add(1, Ordering::Relaxed) + 1;
                        log_refused(n, &format!("replayed {:?} seq {}", h.kind, h.seq), from);
                        return None;
                    }
                }
                self.stats.received.fetch_add(1, Ordering::Relaxed);
                Some((h, m))
            }
            Err(Refusal::Unauthenticated) => {
                log_refused(self.stats.unauthenticated.load(Ordering::Relaxed), "authentication failed", from);
                None
            }
            Err(_) => None,
        }
    }
}

impl Transport for UdpTransport {
    fn send(&self, seq: u32, msg: &Message) -> Result<(), TransportError> {
        let bytes = protocol::encode_with(seq, monotonic_us(), msg, self.key.as_ref())?;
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

    /// The bridge's transport is pinned to its robot: a stranger's datagrams
    /// (a valid `reset_ack` or `state` included) are counted, never delivered;
    /// with a key, untagged, wrongly keyed and replayed ones from the robot's
    /// own address are refused too.
    #[test]
    fn foreign_unauthenticated_and_replayed_datagrams_are_refused() {
        use crate::protocol::{ResetAck, encode_with};
        let robot = UdpSocket::bind("127.0.0.1:0").unwrap();
        let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
        let key = AuthKey::new(vec![3u8; 32]).unwrap();
        let t = UdpTransport::connect_with_key(
            "127.0.0.1:0".parse().unwrap(),
            robot.local_addr().unwrap(),
            Some(key.clone()),
        )
        .unwrap();
        let to = t.local_addr().unwrap();
        let ack = |seed| {
            Message::ResetAck(ResetAck {
                seed,
                task: "excavation".into(),
                obs_dim: 1,
                action_dim: 1,
                horizon: 1,
                dt: 0.1,
                obs: vec![0.0],
                frame: 0,
                next_state_seq: 0,
            })
        };
        stranger.send_to(&encode_with(1, 0, &ack(1), Some(&key)).unwrap(), to).unwrap();
        robot.send_to(&protocol::encode(2, 0, &ack(2)).unwrap(), to).unwrap();
        let wrong = AuthKey::new(vec![4u8; 32]).unwrap();
        robot.send_to(&encode_with(3, 0, &ack(3), Some(&wrong)).unwrap(), to).unwrap();
        robot.send_to(&encode_with(10, 0, &ack(10), Some(&key)).unwrap(), to).unwrap();
        robot.send_to(&encode_with(10, 0, &ack(11), Some(&key)).unwrap(), to).unwrap();
        robot.send_to(&encode_with(9, 0, &ack(12), Some(&key)).unwrap(), to).unwrap();
        robot.send_to(&encode_with(11, 0, &ack(13), Some(&key)).unwrap(), to).unwrap();
        let mut got = Vec::new();
        let until = Instant::now() + Duration::from_secs(5);
        while got.len() < 2 && Instant::now() < until {
            if let Some((_, Message::ResetAck(a))) = t.recv(Duration::from_millis(100)).unwrap() {
                got.push(a.seed);
            }
        }
        assert_eq!(got, vec![10, 13]);
        let s = t.stats();
        assert_eq!((s.foreign_peer, s.unauthenticated, s.replayed, s.received), (1, 2, 2, 2));
    }
}
