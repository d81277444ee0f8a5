//! Joint state from rigid bodies: orientations → joint angles and velocities.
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

use super::wire::{Frame, NatNetError, RigidBody};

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

/// The synthetic motion capture of a serial chain of revolute joints whose
/// angles are `q` (rad, each relative to its parent, rotating about +y):
/// rigid body 1 the base (identity), body `i + 2` the link after joint `i`;
/// for the excavator's boom, arm and bucket, bodies 1 (cab), 2 (boom),
/// 3 (arm), 4 (bucket). The emulator streams these; [`JointModel::default`]
/// reads the excavator's back.
pub fn chain_frame(frame_number: i32, q: &[f64]) -> Frame {
    let mut link = Quat::IDENTITY;
    let mut rigid_bodies = Vec::with_capacity(q.len() + 1);
    for i in 0..=q.len() {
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
    fn the_default_model_reads_the_angles_of_an_excavator_chain_frame_back() {
        let q = [0.4, -1.1, 0.7];
        let f = chain_frame(9, &q);
        assert_eq!((f.frame_number, f.rigid_bodies.len()), (9, 4));
        let read = JointModel::default().joint_angles(&f).unwrap();
        assert!(read.iter().zip(q).all(|(r, q)| (r - q).abs() < 1e-6), "{read:?}");
        assert_eq!(chain_frame(1, &[]).rigid_bodies.len(), 1, "a chain without joints is its base");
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
}
