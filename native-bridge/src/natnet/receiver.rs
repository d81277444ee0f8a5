//! The motion-capture receiver: NatNet frames over UDP → [`JointState`]s.

use super::joints::{JointModel, JointState, VelocityEstimator};
use super::wire::{Version, decode_frame};

/// Receives NatNet frames over UDP (unicast, or multicast when a group is
/// given — Motive's default is 239.255.42.99 on port 1511) and turns them
/// into joint states.
pub struct MocapReceiver {
    socket: std::net::UdpSocket,
    pub version: Version,
    pub model: JointModel,
    /// Time base of the velocities: `frame_number / frame_rate_hz` when set
    /// (Motive streams at a fixed rate; the emulator at 1/dt of its task),
    /// else the receive time (the frame suffix's timestamp is not decoded).
    pub frame_rate_hz: Option<f64>,
    velocity: VelocityEstimator,
    cutoff_hz: Option<f64>,
    start: std::time::Instant,
    last_frame: Option<i32>,
    /// Datagrams that were not usable frames (counted, dropped).
    pub rejected: u64,
    /// Frames turned into joint states.
    pub accepted: u64,
    /// Only frames from this IP address are used (Motive's), when set.
    pub source: Option<std::net::IpAddr>,
    /// The sender the stream is pinned to: the first one of a valid frame
    /// (from `source` if set). NatNet has no authentication; pinning keeps a
    /// second sender from feeding the joint state mid-run.
    pinned: Option<std::net::SocketAddr>,
    /// Datagrams from another sender than the pinned one (counted, dropped).
    pub foreign: u64,
}

impl MocapReceiver {
    pub fn bind(
        addr: std::net::SocketAddr,
        multicast: Option<std::net::Ipv4Addr>,
        version: Version,
        model: JointModel,
        cutoff_hz: Option<f64>,
    ) -> std::io::Result<Self> {
        let socket = std::net::UdpSocket::bind(addr)?;
        if let Some(group) = multicast {
            socket.join_multicast_v4(&group, &std::net::Ipv4Addr::UNSPECIFIED)?;
        }
        Ok(Self {
            socket,
            version,
            model,
            frame_rate_hz: None,
            velocity: VelocityEstimator::new(cutoff_hz),
            cutoff_hz,
            start: std::time::Instant::now(),
            last_frame: None,
            rejected: 0,
            accepted: 0,
            source: None,
            pinned: None,
            foreign: 0,
        })
    }

    pub fn local_addr(&self) -> std::io::Result<std::net::SocketAddr> {
        self.socket.local_addr()
    }

    /// Forget the velocity history (a new episode: the machine was homed).
    pub fn reset_velocity(&mut self) {
        self.velocity = VelocityEstimator::new(self.cutoff_hz);
    }

    /// Wait up to `timeout` for the next new frame; a zero timeout only looks
    /// at what is queued (without blocking).
    pub fn poll(&mut self, timeout: std::time::Duration) -> std::io::Result<Option<JointState>> {
        let deadline = std::time::Instant::now() + timeout;
        let mut buf = vec![0u8; 65_536];
        let nonblocking = timeout.is_zero();
        self.socket.set_nonblocking(nonblocking)?;
        loop {
            let now = std::time::Instant::now();
            if !nonblocking {
                if now >= deadline {
                    return Ok(None);
                }
                self.socket.set_read_timeout(Some((deadline - now).max(std::time::Duration::from_micros(100))))?;
            }
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(got) => got,
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                    return Ok(None);
                }
                Err(e) => return Err(e),
            };
            let foreign = self.pinned.is_some_and(|p| p != from) || self.source.is_some_and(|ip| ip != from.ip());
            if foreign {
                self.foreign += 1;
                crate::transport::log_refused(self.foreign, "motion capture from another sender", from);
                continue;
            }
            let frame = match decode_frame(&buf[..n], self.version) {
                Ok(f) => f,
                Err(_) => {
                    self.rejected += 1;
                    continue;
                }
            };
            if self.last_frame.is_some_and(|l| frame.frame_number <= l) {
                continue; // a repeated or late frame
            }
            let Ok(angles) = self.model.joint_angles(&frame) else {
                self.rejected += 1;
                continue;
            };
            self.last_frame = Some(frame.frame_number);
            self.pinned = Some(from);
            self.accepted += 1;
            let t = match self.frame_rate_hz {
                Some(r) if r > 0.0 => frame.frame_number as f64 / r,
                _ => self.start.elapsed().as_secs_f64(),
            };
            let velocities = self.velocity.update(t, angles);
            return Ok(Some(JointState { frame_number: frame.frame_number, angles, velocities }));
        }
    }

    /// The newest joint state among the queued frames, without blocking.
    pub fn latest(&mut self) -> std::io::Result<Option<JointState>> {
        let mut last = None;
        while let Some(js) = self.poll(std::time::Duration::ZERO)? {
            last = Some(js);
        }
        Ok(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::natnet::{Frame, Quat, RigidBody, encode_frame};

    #[test]
    fn receiver_over_loopback() {
        let mut rx =
            MocapReceiver::bind("127.0.0.1:0".parse().unwrap(), None, Version::V4_1, JointModel::default(), None)
                .unwrap();
        let tx = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let q = [0.2, -0.7, 0.1];
        let mut bodies = Vec::new();
        let mut link = Quat::from_axis_angle([0.0, 0.0, 1.0], 0.5);
        for i in 0..4 {
            if i > 0 {
                link = link.times(Quat::from_axis_angle([0.0, 1.0, 0.0], q[i - 1]));
            }
            bodies.push(RigidBody {
                id: i as i32 + 1,
                position: [0.0; 3],
                orientation: link.to_natnet(),
                mean_error: 0.0,
                tracking_valid: true,
            });
        }
        tx.send_to(b"junk", rx.local_addr().unwrap()).unwrap();
        let bytes = encode_frame(&Frame { frame_number: 5, rigid_bodies: bodies }, Version::V4_1);
        tx.send_to(&bytes, rx.local_addr().unwrap()).unwrap();
        let js = rx.poll(std::time::Duration::from_secs(5)).unwrap().unwrap();
        assert_eq!(js.frame_number, 5);
        for i in 0..3 {
            assert!((js.angles[i] - q[i]).abs() < 1e-5, "{js:?}");
        }
        assert_eq!(rx.rejected, 1);
        // The same frame again is not new.
        tx.send_to(&bytes, rx.local_addr().unwrap()).unwrap();
        assert_eq!(rx.poll(std::time::Duration::from_millis(200)).unwrap(), None);
        // A second sender is refused, even with a newer frame: the stream is
        // pinned to the first sender of a valid frame.
        let stranger = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut fake = decode_frame(&bytes, Version::V4_1).unwrap();
        fake.frame_number = 6;
        stranger.send_to(&encode_frame(&fake, Version::V4_1), rx.local_addr().unwrap()).unwrap();
        assert_eq!(rx.poll(std::time::Duration::from_millis(200)).unwrap(), None);
        assert_eq!(rx.foreign, 1);
        fake.frame_number = 7;
        tx.send_to(&encode_frame(&fake, Version::V4_1), rx.local_addr().unwrap()).unwrap();
        assert_eq!(rx.poll(std::time::Duration::from_secs(5)).unwrap().unwrap().frame_number, 7);
    }
}
