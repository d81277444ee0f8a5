//! The NatNet wire format: `NAT_FRAMEOFDATA` packets ↔ [`Frame`]s.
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
}
