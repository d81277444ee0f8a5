//! Planar kinematics of the boom–arm–bucket chain.
//!
//! Joint angles `q = (q₁, q₂, q₃)`: `q₁` is the boom's angle from the
//! horizontal, `q₂` the arm's angle relative to the boom, `q₃` the bucket's
//! angle relative to the arm (rad, counter-clockwise positive). With the boom
//! pivot `P₀` and link lengths `L₁, L₂, L₃`, the forward kinematics is
//!
//! ```text
//! φ₁ = q₁,  φ₂ = q₁ + q₂,  φ₃ = q₁ + q₂ + q₃          (absolute link angles)
//! P₁ = P₀ + L₁ (cos φ₁, sin φ₁)                        (arm pivot)
//! P₂ = P₁ + L₂ (cos φ₂, sin φ₂)                        (bucket pivot)
//! tip = P₂ + L₃ (cos φ₃, sin φ₃)
//! ```
//!
//! `φ₃` is the *bucket angle*: −90° points the teeth straight down with the
//! opening towards the cab, −180° is the curled (loaded) bucket with its
//! opening up, about −50° empties it towards the cab.

use glam::{DMat2, DVec2};

use crate::excavation::params::ExcavationParams;
use crate::math::{acos, atan2, cos, sin};

/// `(cos a, sin a)`, through the portable [`crate::math`] (glam's own
/// `from_angle` would use the platform's sin/cos on native builds).
fn unit(a: f64) -> DVec2 {
    DVec2::new(cos(a), sin(a))
}

/// The kinematic chain of one excavator.
#[derive(Clone, Debug, PartialEq)]
pub struct Kinematics {
    /// `P₀` (m).
    pub boom_pivot: DVec2,
    pub lengths: [f64; 3],
    pub joint_min: [f64; 3],
    pub joint_max: [f64; 3],
    /// The bucket's outline in its own frame, in bucket lengths
    /// ([`ExcavationParams::bucket_shell`]).
    pub shell: [[f64; 2]; 4],
}

/// Poses of the three links: each link's pivot and absolute angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainPose {
    /// `P₀, P₁, P₂`: boom, arm and bucket pivots (m).
    pub pivots: [DVec2; 3],
    /// `φ₁, φ₂, φ₃`: absolute link angles (rad).
    pub angles: [f64; 3],
    /// Bucket tip (m).
    pub tip: DVec2,
}

/// The default outline of the bucket in its own frame (pivot at the origin,
/// `x` towards the tip, back of the bucket on `+y`): pivot, back corner,
/// bottom corner, tip, as fractions of the bucket length
/// ([`ExcavationParams::bucket_shell`]). The open side is the chord from
/// the tip back to the pivot. Interior area ≈ 0.39 `L₃²` (0.87 m² for
/// `L₃ = 1.5 m`).
pub const BUCKET_SHELL: [[f64; 2]; 4] = [[0.0, 0.0], [0.17, 0.5], [0.6, 0.57], [1.0, 0.0]];

impl Kinematics {
    pub fn new(p: &ExcavationParams) -> Self {
        Self {
            boom_pivot: DVec2::from_array(p.boom_pivot),
            lengths: [p.boom_length, p.arm_length, p.bucket_length],
            joint_min: p.joint_min,
            joint_max: p.joint_max,
            shell: p.bucket_shell,
        }
    }

    /// `q` with every component inside its limits; non-finite components go
    /// to the middle of their range.
    pub fn clamp_joints(&self, q: [f64; 3]) -> [f64; 3] {
        let mut out = q;
        for i in 0..3 {
            out[i] = if q[i].is_finite() {
                q[i].clamp(self.joint_min[i], self.joint_max[i])
            } else {
                0.5 * (self.joint_min[i] + self.joint_max[i])
            };
        }
        out
    }

    /// Forward kinematics (module docs).
    pub fn forward(&self, q: [f64; 3]) -> ChainPose {
        let [l1, l2, l3] = self.lengths;
        let phi = [q[0], q[0] + q[1], q[0] + q[1] + q[2]];
        let p0 = self.boom_pivot;
        let p1 = p0 + l1 * unit(phi[0]);
        let p2 = p1 + l2 * unit(phi[1]);
        let tip = p2 + l3 * unit(phi[2]);
        ChainPose { pivots: [p0, p1, p2], angles: phi, tip }
    }

    /// The bucket tip for joint angles `q`.
    pub fn bucket_tip(&self, q: [f64; 3]) -> DVec2 {
        self.forward(q).tip
    }

    /// Inverse kinematics: joint angles that put the tip at `tip` with bucket
    /// angle `bucket_angle`, with the arm folded below the boom line (the
    /// excavator's working configuration, `q₂ < 0`). An unreachable wrist is
    /// projected onto the reachable annulus; the result is clamped to the
    /// joint limits, so the answer is always a valid, finite pose.
    pub fn inverse(&self, tip: DVec2, bucket_angle: f64) -> [f64; 3] {
        let [l1, l2, l3] = self.lengths;
        // The wrist (bucket pivot) relative to the boom pivot.
        let w = tip - l3 * unit(bucket_angle) - self.boom_pivot;
        let (wx, wy) = (w.x, w.y);
        // `length` is `sqrt(x² + y²)` with IEEE sqrt: the same bits everywhere.
        let d = w.length();
        let (dmin, dmax) = ((l1 - l2).abs() + 1e-6, l1 + l2 - 1e-6);
        let dc = d.clamp(dmin, dmax);
        let c = ((dc * dc - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let q2 = -acos(c);
        let q1 = atan2(wy, wx) - atan2(l2 * sin(q2), l1 + l2 * cos(q2));
        let q3 = bucket_angle - q1 - q2;
        let q = [q1, q2, wrap_near(q3, 0.5 * (self.joint_min[2] + self.joint_max[2]))];
        if q.iter().all(|v| v.is_finite()) { self.clamp_joints(q) } else { self.clamp_joints([f64::NAN; 3]) }
    }

    /// Bucket outline in the world frame (closed polyline, see [`Kinematics::shell`]).
    pub fn bucket_outline(&self, pose: &ChainPose) -> Vec<DVec2> {
        let l3 = self.lengths[2];
        let u = unit(pose.angles[2]);
        // Rotation by φ₃: columns (cos, sin) and (−sin, cos).
        let rotation = DMat2::from_cols(u, u.perp());
        let p = pose.pivots[2];
        self.shell.iter().map(|v| p + l3 * (rotation * DVec2::from_array(*v))).collect()
    }
}

/// `a + 2πn` closest to `reference`.
pub fn wrap_near(a: f64, reference: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let mut x = a;
    if !x.is_finite() {
        return x;
    }
    while x - reference > std::f64::consts::PI {
        x -= tau;
    }
    while reference - x > std::f64::consts::PI {
        x += tau;
    }
    x
}

/// Bucket-tip position `[x, y]` (m) from the joint angles in an excavation
/// observation (its first three entries), by the forward kinematics of the
/// default geometry ([`ExcavationParams::default`]). For plotting tip
/// trajectories from recorded datasets. Missing or non-finite angles give
/// `[NaN, NaN]`.
pub fn bucket_tip_from_obs(obs: &[f32]) -> [f64; 2] {
    if obs.len() < 3 || obs[..3].iter().any(|v| !v.is_finite()) {
        return [f64::NAN; 2];
    }
    let k = Kinematics::new(&ExcavationParams::default());
    k.bucket_tip([obs[0] as f64, obs[1] as f64, obs[2] as f64]).to_array()
}

#[cfg(test)]
#[allow(
    clippy::disallowed_methods,
    reason = "the hand check uses std cos/sin as a reference independent of the libm the code uses"
)]
mod tests {
    use super::*;

    #[test]
    fn inverse_inverts_forward_inside_the_workspace() {
        let k = Kinematics::new(&ExcavationParams::default());
        let deg = std::f64::consts::PI / 180.0;
        for &(x, y, phi) in &[(7.9, -1.6, -100.0), (6.1, -1.6, -150.0), (4.1, 2.4, -50.0), (6.2, 1.5, -120.0)] {
            let q = k.inverse(DVec2::new(x, y), phi * deg);
            let pose = k.forward(q);
            assert!((pose.tip[0] - x).abs() < 1e-9 && (pose.tip[1] - y).abs() < 1e-9, "{x},{y}: {:?}", pose.tip);
            assert!((wrap_near(pose.angles[2], phi * deg) - phi * deg).abs() < 1e-9);
            assert!(q[1] < 0.0, "arm folds below the boom");
        }
    }

    #[test]
    fn inverse_of_unreachable_or_nan_targets_is_a_valid_pose() {
        let k = Kinematics::new(&ExcavationParams::default());
        for t in [[100.0, 0.0], [1.0, 1.8], [f64::NAN, 0.0], [f64::INFINITY, -3.0]] {
            let q = k.inverse(DVec2::from_array(t), -1.0);
            for i in 0..3 {
                assert!(q[i].is_finite() && q[i] >= k.joint_min[i] && q[i] <= k.joint_max[i], "{t:?} {q:?}");
            }
        }
    }

    #[test]
    fn tip_from_observation_matches_forward_kinematics() {
        let k = Kinematics::new(&ExcavationParams::default());
        let q = [0.2f32, -1.2, -0.7];
        let tip = bucket_tip_from_obs(&[q[0], q[1], q[2], 0.0, 0.0]);
        let want = k.bucket_tip([q[0] as f64, q[1] as f64, q[2] as f64]).to_array();
        assert_eq!(tip, want);
        // Hand-checked: boom (1, 1.8) + 5.2∠0.2 + 3∠−1.0 + 1.5∠−1.7.
        let hand_x = 1.0 + 5.2 * 0.2f64.cos() + 3.0 * (-1.0f64).cos() + 1.5 * (-1.7f64).cos();
        let hand_y = 1.8 + 5.2 * 0.2f64.sin() + 3.0 * (-1.0f64).sin() + 1.5 * (-1.7f64).sin();
        assert!((tip[0] - hand_x).abs() < 1e-6 && (tip[1] - hand_y).abs() < 1e-6);
        assert!(bucket_tip_from_obs(&[f32::NAN, 0.0, 0.0])[0].is_nan());
        assert!(bucket_tip_from_obs(&[0.0]).iter().all(|v| v.is_nan()));
    }
}
