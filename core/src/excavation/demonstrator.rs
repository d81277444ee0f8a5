//! Scripted soil-stripping demonstrators that follow support points, in the
//! spirit of Jud et al. (2019) as the paper's Sec. V-A describes: the
//! excavation cycle is cut into simple motions between predefined bucket-tip
//! poses (*support points*), and uniform noise `U(−σ, σ)` on every support
//! point's `x` and `y` makes each demonstration different (σ = 0.3 m).
//!
//! One scoop over a third of the excavation area, `[x_near − 0.1, x_far + 0.1]`, at
//! digging depth `d` below the soil surface `y_s`:
//!
//! | # | motion    | tip target                      | bucket angle φ₃ |
//! |---|-----------|---------------------------------|-----------------|
//! | 1 | approach  | `(x_far + 0.2, y_s + 1.0)`      | −95°            |
//! | 2 | penetrate | `(x_far, y_s − d)`              | −100°           |
//! | 3 | drag      | `(x_near, y_s − d)`             | −120°           |
//! | 4 | curl      | `(x_near, y_s − d + 0.9)`       | −180°           |
//! | 5 | lift      | `(x_near − 0.2, 2.0)`           | −180°           |
//! | 6 | carry     | `w + L₃ (cos φ₃, sin φ₃)`       | −180°           |
//! | 7 | dump      | `w + L₃ (cos φ₃, sin φ₃)`       | −50°            |
//!
//! where `w = (x_bin − 0.2, 2.5)` is the bucket pivot above the bin centre
//! `x_bin`: dumping is a rotation of the bucket about its pivot.
//!
//! Three scoops strip the area from the far strip to the near one; then the
//! bucket returns to its rest pose and holds. The *optimal* demonstrator
//! digs at `d ≈ 1.0 m`, the *sub-optimal* one shallow, `d ≈ 0.3 m`.
//!
//! It is a feedback controller over the observation: the joint angles give
//! the tip by forward kinematics; a pure-pursuit carrot runs `lookahead`
//! metres ahead of the tip's projection on the segment to the next support
//! point (the bucket angle is interpolated along the segment 0.15 m ahead of
//! the tip); inverse kinematics turns the carrot and that angle into joint
//! targets `q*`; the command is `a = K (q* − q)`, scaled as a whole into the actuator
//! limits.
//! A support point counts as reached when the tip is within 0.15 m of it
//! (of its reachable projection) and the bucket angle within 7°, or when
//! the arm has stalled for 10 steps (a joint limit in the way). So it labels
//! any state and recovers from injected disturbances; its only memory is the
//! index of the next support point (and the dwell timer).

use crate::excavation::kinematics::{Kinematics, wrap_near};
use crate::excavation::params::ExcavationParams;
use crate::rng::symmetric_uniform;
use crate::task::Demonstrator;

/// A bucket-tip pose to pass through.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportPoint {
    /// Bucket-tip position (m).
    pub tip: [f64; 2],
    /// Bucket angle φ₃ (rad).
    pub bucket_angle: f64,
    /// Control steps to hold this pose once reached.
    pub dwell_steps: usize,
}

/// Number of scoops of a soil-stripping episode.
pub const NUM_SCOOPS: usize = 3;

/// Support points of one scoop (before noise).
pub const POINTS_PER_SCOOP: usize = 7;

/// The nominal support points of an episode at digging depth `depth` (m):
/// three scoops (module docs), then the rest pose.
pub fn nominal_support_points(p: &ExcavationParams, depth: f64) -> Vec<SupportPoint> {
    let deg = std::f64::consts::PI / 180.0;
    let ys = p.soil_surface;
    let strip = (p.pit_x[1] - p.pit_x[0]) / NUM_SCOOPS as f64;
    // Carry and dump share the bucket pivot (wrist) position `w`, above the
    // bin: dumping is a rotation of the bucket about its pivot.
    let w = [0.5 * (p.bin_x[0] + p.bin_x[1]) - 0.2, 2.5];
    let l3 = p.bucket_length;
    let tip_at = |angle: f64| [w[0] + l3 * crate::math::cos(angle * deg), w[1] + l3 * crate::math::sin(angle * deg)];
    let (carry, dump) = (tip_at(-180.0), tip_at(-50.0));
    // No dwell at the dump: the soil pours out while the bucket turns, and a
    // dwell would show the learner identical states with different labels.
    let hold = 0;
    let sp =
        |x: f64, y: f64, a: f64, dwell: usize| SupportPoint { tip: [x, y], bucket_angle: a * deg, dwell_steps: dwell };
    let mut out = Vec::new();
    for j in 0..NUM_SCOOPS {
        let x_far = p.pit_x[1] - j as f64 * strip - 0.1;
        let x_near = p.pit_x[1] - (j + 1) as f64 * strip + 0.1;
        out.push(sp(x_far + 0.2, ys + 1.0, -95.0, 0));
        out.push(sp(x_far, ys - depth, -100.0, 0));
        out.push(sp(x_near, ys - depth, -120.0, 0));
        out.push(sp(x_near, ys - depth + 0.9, -180.0, 0));
        out.push(sp(x_near - 0.2, 2.0, -180.0, 0));
        out.push(sp(carry[0], carry[1], -180.0, 0));
        out.push(sp(dump[0], dump[1], -50.0, hold));
    }
    out.push(SupportPoint { tip: p.initial_tip, bucket_angle: p.initial_bucket_angle, dwell_steps: 0 });
    out
}

/// The support-point controller (module docs).
#[derive(Clone, Debug)]
pub struct ExcavationDemonstrator {
    pub name: String,
    /// Nominal digging depth `d` (m).
    pub depth: f64,
    pub params: ExcavationParams,
    kin: Kinematics,
    /// This episode's support points, noise included.
    pub plan: Vec<SupportPoint>,
    /// Index of the support point being approached.
    pub index: usize,
    /// Start of the current segment (tip, bucket angle).
    segment_start: ([f64; 2], f64),
    dwell_left: usize,
    /// Consecutive steps without joint motion.
    stalled: usize,
    /// Joint angles at the previous call of `act`.
    previous_q: Option<[f64; 3]>,
}

/// Tolerances for "support point reached".
const REACHED_DISTANCE: f64 = 0.15;
const REACHED_ANGLE: f64 = 0.12;
/// How far ahead of the tip the bucket-angle target runs (m).
const ANGLE_LEAD: f64 = 0.15;
/// Joint speed below which the arm counts as not moving (rad/s), and for
/// how many steps.
const STALL_SPEED: f64 = 0.005;
const STALL_STEPS: usize = 10;

impl ExcavationDemonstrator {
    pub fn new(name: &str, depth: f64, params: &ExcavationParams) -> Self {
        let params = params.sanitised();
        let kin = Kinematics::new(&params);
        let plan = nominal_support_points(&params, depth);
        Self {
            name: name.into(),
            depth,
            kin,
            segment_start: (params.initial_tip, params.initial_bucket_angle),
            params,
            plan,
            index: 0,
            dwell_left: 0,
            stalled: 0,
            previous_q: None,
        }
    }

    /// Digs about 1.0 m deep (`params.optimal_depth`).
    pub fn optimal(params: &ExcavationParams) -> Self {
        Self::new("optimal", params.optimal_depth, params)
    }

    /// Digs shallow, about 0.3 m (`params.sub_optimal_depth`).
    pub fn sub_optimal(params: &ExcavationParams) -> Self {
        Self::new("sub_optimal", params.sub_optimal_depth, params)
    }

    /// True once every scoop is done and the bucket is heading to rest.
    pub fn finished_scoops(&self) -> bool {
        self.index >= NUM_SCOOPS * POINTS_PER_SCOOP
    }

    fn joints(obs: &[f32]) -> [f64; 3] {
        let g = |i: usize| obs.get(i).copied().filter(|v| v.is_finite()).unwrap_or(0.0) as f64;
        [g(0), g(1), g(2)]
    }

    /// The reachable version of a support point: where the tip and bucket
    /// angle end up if the arm is driven to the point's inverse kinematics.
    fn reachable(&self, sp: &SupportPoint) -> ([f64; 2], f64) {
        let q = self.kin.inverse(sp.tip, sp.bucket_angle);
        let pose = self.kin.forward(q);
        (pose.tip, pose.angles[2])
    }
}

impl Demonstrator for ExcavationDemonstrator {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self, seed: u64, obs: &[f32]) {
        let mut rng = crate::rng::rng_from_seed(seed);
        let sigma = self.params.support_point_noise;
        self.plan = nominal_support_points(&self.params, self.depth);
        for sp in self.plan.iter_mut() {
            sp.tip[0] += symmetric_uniform(&mut rng, sigma);
            sp.tip[1] += symmetric_uniform(&mut rng, sigma);
        }
        self.index = 0;
        self.dwell_left = 0;
        self.stalled = 0;
        self.previous_q = None;
        let pose = self.kin.forward(self.kin.clamp_joints(Self::joints(obs)));
        self.segment_start = (pose.tip, pose.angles[2]);
    }

    fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        let q = self.kin.clamp_joints(Self::joints(obs));
        let pose = self.kin.forward(q);
        let (tip, phi) = (pose.tip, pose.angles[2]);
        let last = self.plan.len() - 1;

        // Advance past support points that are reached (and held).
        let target = self.plan[self.index.min(last)];
        let (goal_tip, goal_phi) = self.reachable(&target);
        let dist = ((tip[0] - goal_tip[0]).powi(2) + (tip[1] - goal_tip[1]).powi(2)).sqrt();
        let dphi = (wrap_near(phi, goal_phi) - goal_phi).abs();
        // A joint limit can leave the arm stalled short of a support point:
        // after `STALL_STEPS` steps without motion, move on.
        // (Judged from the change of the joint angles, so that it does not
        // depend on the velocity entries of the observation.)
        let step = self.params.dt * STALL_SPEED;
        let moving = self.previous_q.is_none_or(|p| (0..3).any(|i| (q[i] - p[i]).abs() > step));
        self.previous_q = Some(q);
        self.stalled = if moving || self.dwell_left > 0 { 0 } else { self.stalled + 1 };
        let stalled = self.stalled >= STALL_STEPS;
        if self.index < last && ((dist < REACHED_DISTANCE && dphi < REACHED_ANGLE) || stalled) {
            self.stalled = 0;
            if self.dwell_left == 0 && target.dwell_steps > 0 {
                self.dwell_left = target.dwell_steps;
            }
            if self.dwell_left > 1 {
                self.dwell_left -= 1;
            } else {
                self.dwell_left = 0;
                self.segment_start = (target.tip, target.bucket_angle);
                self.index += 1;
            }
        }
        let target = self.plan[self.index.min(last)];

        // Pure pursuit along the segment from the previous support point.
        let (a, phi_a) = self.segment_start;
        let b = target.tip;
        let ab = [b[0] - a[0], b[1] - a[1]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1];
        // The position target runs `lookahead` ahead of the tip's projection
        // `s` on the segment; the bucket angle follows `s` with a short lead
        // (0.15 m), so that the bucket turns as the tip progresses rather than
        // ahead of it (turning early would dig the bucket's bottom in).
        let (s_carrot, s_angle) = if len2 > 1e-12 {
            let len = len2.sqrt();
            let s = (((tip[0] - a[0]) * ab[0] + (tip[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0);
            let lead = ANGLE_LEAD.min(self.params.demonstrator_lookahead);
            ((s + self.params.demonstrator_lookahead / len).min(1.0), (s + lead / len).min(1.0))
        } else {
            (1.0, 1.0)
        };
        let carrot = [a[0] + s_carrot * ab[0], a[1] + s_carrot * ab[1]];
        let phi_b = wrap_near(target.bucket_angle, phi_a);
        let phi_carrot = phi_a + s_angle * (phi_b - phi_a);
        let q_star = self.kin.inverse(carrot, phi_carrot);

        // a = K (q* − q), scaled down as a whole if any joint would exceed its
        // actuator limit, so that the joints keep moving in step and the tip
        // stays on its path.
        let k = self.params.demonstrator_gain;
        let u = [0, 1, 2].map(|i| k * (q_star[i] - q[i]));
        let mut scale: f64 = 1.0;
        for i in 0..3 {
            let lim = self.params.max_joint_speed[i];
            if u[i].abs() > lim {
                scale = scale.min(lim / u[i].abs());
            }
        }
        for i in 0..3.min(action.len()) {
            let lim = self.params.max_joint_speed[i];
            action[i] = (scale * u[i]).clamp(-lim, lim) as f32;
        }
    }
}
