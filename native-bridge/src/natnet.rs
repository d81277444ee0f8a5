//! Joint state from motion capture: NatNet frames → joint angles and velocities.
//!
//! OptiTrack Motive streams NatNet over UDP (multicast 239.255.42.99:1511 by
//! default). This is a focused, hand-written decoder of the one packet the
//! bridge needs, `NAT_FRAMEOFDATA` (message id 7), up to and including the
//! rigid bodies; everything after them (skeletons, assets, labeled markers,
//! force plates, devices, the frame suffix) is not read. Supported stream
//! versions: **NatNet 3.0 – 4.x** (Motive 2.x – 3.x). From 4.1 on, every data
//! section's count is followed by its size in bytes, which is honoured.
//! Older streams (< 3.0, with per-rigid-body marker lists) are refused with
//! [`NatNetError::UnsupportedVersion`].
//!
//! ```text
//! u16 message id (7), u16 payload size, then the payload:
//! i32 frame number
//! i32 marker-set count   [i32 bytes if ≥ 4.1]  sets: name\0, i32 n, n × 3 f32
//! i32 legacy-marker count [i32 bytes if ≥ 4.1]  n × 3 f32
//! i32 rigid-body count   [i32 bytes if ≥ 4.1]
//!     per body (≥ 3.0): i32 id, 3 f32 position (m), 4 f32 orientation
//!                       (qx, qy, qz, qw), f32 mean marker error (m),
//!                       i16 params (bit 0: tracking valid)
//! ```
//!
//! The crate `natnet` (0.1.0, 2025) was considered: a young single release;
//! `natnet-decode` (0.1.0, 2016) targets NatNet 2.x. The subset here is ~150
//! lines, has no dependencies and is tested against synthetic frames.
//!
//! Joint angles: an excavator's boom, arm and bucket rotate about parallel
//! pitch axes. With rigid bodies on the cab, boom, arm and bucket, the angle
//! of joint i is the rotation of body i relative to body i−1 about the joint
//! axis (expressed in the parent body's frame), measured from a calibration
//! pose: `q_rel = q_parent⁻¹ ⊗ q_child`, `Δ = q_rel ⊗ q_rel,zero⁻¹` (in the
//! parent's frame), and the angle is the signed twist of Δ about the axis,
//! `θ = 2·atan2(v·axis, w)`. Velocities are finite differences of the
//! unwrapped angles over the frame interval, low-pass filtered (first order,
//! cutoff in Hz).

use serde::{Deserialize, Serialize};

pub const NAT_FRAMEOFDATA: u16 = 7;

/// A NatNet stream version.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Version {
    pub major: u8,
    pub minor: u8,
}

impl Version {
    pub const V3_0: Version = Version { major: 3, minor: 0 };
    pub const V4_0: Version = Version { major: 4, minor: 0 };
    pub const V4_1: Version = Version { major: 4, minor: 1 };

    fn has_section_sizes(self) -> bool {
        (self.major == 4 && self.minor > 0) || self.major > 4
    }
}

/// One rigid body of a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody {
    pub id: i32,
    /// Position (m), in Motive's world frame.
    pub position: [f32; 3],
    /// Orientation quaternion `(qx, qy, qz, qw)`, world_from_body.
    pub orientation: [f32; 4],
    pub mean_error: f32,
    pub tracking_valid: bool,
}

/// The part of a frame of data the bridge reads.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub frame_number: i32,
    pub rigid_bodies: Vec<RigidBody>,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum NatNetError {
    #[error("packet truncated at byte {0}")]
    Truncated(usize),
    #[error("not a frame of data (message id {0})")]
    NotAFrame(u16),
    #[error("NatNet {0}.{1} is not supported (3.0 – 4.x are)")]
    UnsupportedVersion(u8, u8),
    #[error("implausible count {0}")]
    BadCount(i32),
    #[error("rigid body {0} not in the frame")]
    MissingBody(i32),
    #[error("rigid body {0} is not tracked")]
    Untracked(i32),
}

struct Reader<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], NatNetError> {
        let end = self.i.checked_add(n).filter(|e| *e <= self.b.len()).ok_or(NatNetError::Truncated(self.i))?;
        let s = &self.b[self.i..end];
        self.i = end;
        Ok(s)
    }
    fn i32(&mut self) -> Result<i32, NatNetError> {
        let s = self.take(4)?;
        Ok(i32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u16(&mut self) -> Result<u16, NatNetError> {
        let s = self.take(2)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }
    fn f32(&mut self) -> Result<f32, NatNetError> {
        let s = self.take(4)?;
        Ok(f32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn count(&mut self) -> Result<usize, NatNetError> {
        let n = self.i32()?;
        // A datagram holds at most ~64 KiB: any larger count is corrupt.
        if !(0..=100_000).contains(&n) {
            return Err(NatNetError::BadCount(n));
        }
        Ok(n as usize)
    }
    fn cstring(&mut self) -> Result<(), NatNetError> {
        let rest = &self.b[self.i..];
        let n = rest.iter().position(|c| *c == 0).ok_or(NatNetError::Truncated(self.b.len()))?;
        self.i += n + 1;
        Ok(())
    }
}

/// Decode the rigid bodies of a `NAT_FRAMEOFDATA` packet. Never panics.
pub fn decode_frame(packet: &[u8], version: Version) -> Result<Frame, NatNetError> {
    if version.major < 3 {
        return Err(NatNetError::UnsupportedVersion(version.major, version.minor));
    }
    let mut r = Reader { b: packet, i: 0 };
    let id = r.u16()?;
    if id != NAT_FRAMEOFDATA {
        return Err(NatNetError::NotAFrame(id));
    }
    let _size = r.u16()?;
    let sizes = version.has_section_sizes();
    let frame_number = r.i32()?;
    // Marker sets.
    let n_sets = r.count()?;
    if sizes {
        r.i32()?;
    }
    for _ in 0..n_sets {
        r.cstring()?;
        let n = r.count()?;
        r.take(12 * n)?;
    }
    // Legacy "other" markers.
    let n_other = r.count()?;
    if sizes {
        r.i32()?;
    }
    r.take(12 * n_other)?;
    // Rigid bodies.
    let n_bodies = r.count()?;
    if sizes {
        r.i32()?;
    }
    let mut rigid_bodies = Vec::with_capacity(n_bodies.min(256));
    for _ in 0..n_bodies {
        let id = r.i32()?;
        let position = [r.f32()?, r.f32()?, r.f32()?];
        let orientation = [r.f32()?, r.f32()?, r.f32()?, r.f32()?];
        let mean_error = r.f32()?;
        let params = r.u16()?;
        rigid_bodies.push(RigidBody { id, position, orientation, mean_error, tracking_valid: params & 1 != 0 });
    }
    Ok(Frame { frame_number, rigid_bodies })
}

/// Encode a synthetic frame (no marker sets, no legacy markers, the rigid
/// bodies, empty remaining sections and a zero suffix) — the test fixture and
/// a reference for the layout.
pub fn encode_frame(frame: &Frame, version: Version) -> Vec<u8> {
    let sizes = version.has_section_sizes();
    let mut p = Vec::new();
    p.extend_from_slice(&frame.frame_number.to_le_bytes());
    let section = |p: &mut Vec<u8>, count: i32, bytes: i32| {
        p.extend_from_slice(&count.to_le_bytes());
        if sizes {
            p.extend_from_slice(&bytes.to_le_bytes());
        }
    };
    section(&mut p, 0, 0); // marker sets
    section(&mut p, 0, 0); // legacy markers
    section(&mut p, frame.rigid_bodies.len() as i32, 38 * frame.rigid_bodies.len() as i32);
    for b in &frame.rigid_bodies {
        p.extend_from_slice(&b.id.to_le_bytes());
        for v in b.position.iter().chain(&b.orientation) {
            p.extend_from_slice(&v.to_le_bytes());
        }
        p.extend_from_slice(&b.mean_error.to_le_bytes());
        p.extend_from_slice(&(b.tracking_valid as u16).to_le_bytes());
    }
    section(&mut p, 0, 0); // skeletons
    if sizes {
        section(&mut p, 0, 0); // assets (4.1+)
    }
    section(&mut p, 0, 0); // labeled markers
    section(&mut p, 0, 0); // force plates
    section(&mut p, 0, 0); // devices
    p.extend_from_slice(&[0u8; 4 + 4 + 8 + 8 + 8 + 8 + 2]); // suffix (timecode … params)
    let mut out = Vec::with_capacity(4 + p.len());
    out.extend_from_slice(&NAT_FRAMEOFDATA.to_le_bytes());
    out.extend_from_slice(&(p.len() as u16).to_le_bytes());
    out.extend_from_slice(&p);
    out
}

// ---------------------------------------------------------------------------
// Quaternions (w, x, y, z order internally, f64).
// ---------------------------------------------------------------------------

/// A unit quaternion `(w, x, y, z)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat(pub [f64; 4]);

impl Quat {
    pub const IDENTITY: Quat = Quat([1.0, 0.0, 0.0, 0.0]);

    /// From NatNet's `(qx, qy, qz, qw)`.
    pub fn from_natnet(q: [f32; 4]) -> Quat {
        Quat([q[3] as f64, q[0] as f64, q[1] as f64, q[2] as f64]).normalized()
    }

    pub fn to_natnet(self) -> [f32; 4] {
        let [w, x, y, z] = self.0;
        [x as f32, y as f32, z as f32, w as f32]
    }

    pub fn from_axis_angle(axis: [f64; 3], angle: f64) -> Quat {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let (s, c) = (angle / 2.0).sin_cos();
        Quat([c, s * axis[0] / n, s * axis[1] / n, s * axis[2] / n])
    }

    pub fn times(self, o: Quat) -> Quat {
        let [w1, x1, y1, z1] = self.0;
        let [w2, x2, y2, z2] = o.0;
        Quat([
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ])
    }

    pub fn conj(self) -> Quat {
        let [w, x, y, z] = self.0;
        Quat([w, -x, -y, -z])
    }

    pub fn normalized(self) -> Quat {
        let n = self.0.iter().map(|v| v * v).sum::<f64>().sqrt();
        if n > 0.0 && n.is_finite() { Quat(self.0.map(|v| v / n)) } else { Quat::IDENTITY }
    }

    /// Rotate a vector.
    pub fn rotate(self, v: [f64; 3]) -> [f64; 3] {
        let p = Quat([0.0, v[0], v[1], v[2]]);
        let r = self.times(p).times(self.conj());
        [r.0[1], r.0[2], r.0[3]]
    }

    /// The signed twist angle about `axis` (unit) of this rotation, in (−π, π].
    pub fn twist_angle(self, axis: [f64; 3]) -> f64 {
        let [w, x, y, z] = self.0;
        let proj = x * axis[0] + y * axis[1] + z * axis[2];
        let a = 2.0 * proj.atan2(w);
        wrap(a)
    }
}

/// Wrap an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let mut a = a % tau;
    if a > std::f64::consts::PI {
        a -= tau;
    }
    if a <= -std::f64::consts::PI {
        a += tau;
    }
    a
}

// ---------------------------------------------------------------------------
// Joint model.
// ---------------------------------------------------------------------------

/// Which rigid bodies make the excavator's chain, and how angles map to the
/// task's joint convention.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointModel {
    /// Streaming ids of cab, boom, arm, bucket (in chain order).
    pub body_ids: [i32; 4],
    /// Joint axis of joints 1–3 in the parent body's frame (unit).
    pub axes: [[f64; 3]; 3],
    /// Relative orientations `q_parent⁻¹ ⊗ q_child` at the calibration pose,
    /// `(w, x, y, z)`.
    pub zero_relative: [[f64; 4]; 3],
    /// Joint angles at the calibration pose (rad).
    pub zero_angles: [f64; 3],
    /// Sign of each joint (+1 or −1) to match the task's convention.
    pub signs: [f64; 3],
}

impl Default for JointModel {
    fn default() -> Self {
        Self {
            body_ids: [1, 2, 3, 4],
            axes: [[0.0, 1.0, 0.0]; 3],
            zero_relative: [[1.0, 0.0, 0.0, 0.0]; 3],
            zero_angles: [0.0; 3],
            signs: [1.0; 3],
        }
    }
}

fn body(frame: &Frame, id: i32) -> Result<&RigidBody, NatNetError> {
    let b = frame.rigid_bodies.iter().find(|b| b.id == id).ok_or(NatNetError::MissingBody(id))?;
    if !b.tracking_valid {
        return Err(NatNetError::Untracked(id));
    }
    Ok(b)
}

impl JointModel {
    fn relatives(&self, frame: &Frame) -> Result<[Quat; 3], NatNetError> {
        let mut q = [Quat::IDENTITY; 4];
        for (i, id) in self.body_ids.iter().enumerate() {
            q[i] = Quat::from_natnet(body(frame, *id)?.orientation);
        }
        Ok([q[0].conj().times(q[1]), q[1].conj().times(q[2]), q[2].conj().times(q[3])])
    }

    /// Record the current frame as the pose with joint angles `angles`.
    pub fn calibrate(&mut self, frame: &Frame, angles: [f64; 3]) -> Result<(), NatNetError> {
        let rel = self.relatives(frame)?;
        for i in 0..3 {
            self.zero_relative[i] = rel[i].0;
        }
        self.zero_angles = angles;
        Ok(())
    }

    /// Joint angles (rad) of a frame.
    pub fn joint_angles(&self, frame: &Frame) -> Result<[f64; 3], NatNetError> {
        let rel = self.relatives(frame)?;
        let mut out = [0.0; 3];
        for i in 0..3 {
            // Rotation since calibration, in the parent's frame.
            let delta = rel[i].times(Quat(self.zero_relative[i]).conj());
            out[i] = wrap(self.zero_angles[i] + self.signs[i] * delta.twist_angle(self.axes[i]));
        }
        Ok(out)
    }
}

/// Joint velocities by filtered differencing of unwrapped angles.
#[derive(Clone, Debug)]
pub struct VelocityEstimator {
    /// First-order low-pass cutoff (Hz); `None` = raw differences.
    pub cutoff_hz: Option<f64>,
    last: Option<(f64, [f64; 3])>,
    velocity: [f64; 3],
}

impl VelocityEstimator {
    pub fn new(cutoff_hz: Option<f64>) -> Self {
        Self { cutoff_hz, last: None, velocity: [0.0; 3] }
    }

    /// Feed angles at time `t` (s); returns the filtered velocities (rad/s).
    pub fn update(&mut self, t: f64, angles: [f64; 3]) -> [f64; 3] {
        if let Some((t0, a0)) = self.last {
            let dt = t - t0;
            if dt > 0.0 {
                let alpha = match self.cutoff_hz {
                    Some(fc) => {
                        let tau = 1.0 / (std::f64::consts::TAU * fc);
                        dt / (tau + dt)
                    }
                    None => 1.0,
                };
                for i in 0..3 {
                    let raw = wrap(angles[i] - a0[i]) / dt;
                    self.velocity[i] += alpha * (raw - self.velocity[i]);
                }
            }
        }
        self.last = Some((t, angles));
        self.velocity
    }
}

/// Joint state from one motion-capture frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState {
    pub frame_number: i32,
    /// rad
    pub angles: [f64; 3],
    /// rad/s
    pub velocities: [f64; 3],
}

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

/// The synthetic motion capture of an excavator whose boom, arm and bucket
/// angles are `q` (rad, each relative to its parent, rotating about +y):
/// rigid bodies 1 (cab, identity), 2 (boom), 3 (arm), 4 (bucket). The
/// emulator streams these; [`JointModel::default`] reads them back.
pub fn excavator_frame(frame_number: i32, q: [f64; 3]) -> Frame {
    let mut link = Quat::IDENTITY;
    let mut rigid_bodies = Vec::with_capacity(4);
    for i in 0..4 {
        if i > 0 {
            link = link.times(Quat::from_axis_angle([0.0, 1.0, 0.0], q[i - 1]));
        }
        rigid_bodies.push(RigidBody {
            id: i as i32 + 1,
            position: [0.0; 3],
            orientation: link.to_natnet(),
            mean_error: 0.0,
            tracking_valid: true,
        });
    }
    Frame { frame_number, rigid_bodies }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncations_and_garbage_never_panic() {
        let f = Frame {
            frame_number: 3,
            rigid_bodies: vec![RigidBody {
                id: 1,
                position: [0.0; 3],
                orientation: [0.0, 0.0, 0.0, 1.0],
                mean_error: 0.0,
                tracking_valid: true,
            }],
        };
        for v in [Version::V3_0, Version::V4_0, Version::V4_1] {
            let bytes = encode_frame(&f, v);
            assert_eq!(decode_frame(&bytes, v).unwrap(), f);
            for cut in 0..bytes.len().min(80) {
                let _ = decode_frame(&bytes[..cut], v);
            }
        }
        assert_eq!(decode_frame(&[1, 0, 0, 0], Version::V3_0), Err(NatNetError::NotAFrame(1)));
        assert!(matches!(
            decode_frame(&[7, 0, 0, 0, 1, 0, 0, 0, 0xff, 0xff, 0xff, 0x7f], Version::V3_0),
            Err(NatNetError::BadCount(_))
        ));
        assert_eq!(decode_frame(&[7, 0], Version { major: 2, minor: 9 }), Err(NatNetError::UnsupportedVersion(2, 9)));
    }

    #[test]
    fn velocity_of_a_ramp() {
        let mut v = VelocityEstimator::new(Some(20.0));
        let mut out = [0.0; 3];
        for k in 0..400 {
            let t = k as f64 / 120.0;
            out = v.update(t, [0.5 * t, -0.25 * t, wrap(3.0 * t)]);
        }
        assert!((out[0] - 0.5).abs() < 1e-6 && (out[1] + 0.25).abs() < 1e-6, "{out:?}");
        assert!((out[2] - 3.0).abs() < 1e-6, "unwrapping across ±π: {out:?}");
    }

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
