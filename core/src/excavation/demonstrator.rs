//! Scripted soil-stripping demonstrators that follow support points, in the
//! spirit of Jud et al. (2019) as the paper's Sec. V-A describes: the
//! excavation cycle is cut into simple motions between predefined bucket-tip
//! poses (*support points*), and uniform noise `U(−σ, σ)` on every support
//! point's `x` and `y` makes each demonstration different (σ = 0.3 m).
//!
//! One scoop of strip `j` (a third of the excavation area, far to near,
//! `[x_near − 0.1, x_far + 0.1]`) at digging depth `d` below the soil
//! surface `y_s`:
//!
//! | # | motion    | tip target                      | bucket angle φ₃ |
//! |---|-----------|---------------------------------|-----------------|
//! | A | approach  | `(x_far + 0.2, y_s + 1.0)`      | −95°            |
//! | P | penetrate | `(x_far, y_s − d)`              | −100°           |
//! | D | drag      | `(x_near, y_s − d)`             | −120°           |
//! | C | curl      | `(x_near, y_s − d + 0.9)`       | −180°           |
//! | L | lift      | `(x_near − 0.2, 2.0)`           | −180°           |
//! | K | carry     | `w + L₃ (cos φ₃, sin φ₃)`       | −180°           |
//! | U | dump      | `w + L₃ (cos φ₃, sin φ₃)`       | −50°            |
//!
//! where `w = (x_bin − 0.2, 2.5)` is the bucket pivot above the bin centre
//! `x_bin`: dumping is a rotation of the bucket about its pivot. After the
//! dump the bucket returns to `A` of the next strip to dig, or, when every
//! strip is dug, to its rest pose (the nominal initial pose) and holds. The
//! *optimal* demonstrator digs at `d ≈ 1.0 m`, the *sub-optimal* one shallow,
//! `d ≈ 0.3 m`; both approach and enter the soil at the same nominal points,
//! and part where the sub-optimal one turns to drag.
//!
//! ## A policy of the observation
//!
//! The demonstrator is a function of the observation `s_t` and of this
//! episode's (noisy) support points, with no other memory: the same
//! observation always gets the same action (tested), so that a learner can
//! imitate it and DAgger can ask it to label any state.
//!
//! - **Which strip** comes from the depth camera: strip `j` counts as dug when
//!   the mean surface height over its inner columns (0.2 m in from its edges)
//!   is below `y_s − θ`, with `θ = ½ d` (half the demonstrator's own digging
//!   depth). The next strip `j*` is the first (far to near) not yet dug;
//!   `j* = 3` means all are dug. A shallow scoop that left the strip above
//!   its mark makes the demonstrator dig that strip again.
//! - **Where in the cycle** comes from the bucket pose. The cycle is a
//!   polyline in the *path space* `z = (x_tip, y_tip, c·φ₃)` with
//!   `c = 1 m/rad` ([`ANGLE_SCALE`]): the bucket angle tells a loaded bucket
//!   (curled, −180°) from an empty one (−50° … −120°), so the carry legs and
//!   the return legs, which pass the same positions, are far apart in `z`.
//!   The candidate legs are the cycles `A P D C L K U` of strips `j* − 1`
//!   (its drag may already have lowered it below the mark) to the last,
//!   each followed by the return to `A_{j*}` (or the rest pose), and the leg
//!   from the rest pose to `A_{j*}`; a leg that ends at `A_{j*}` continues to
//!   `P_{j*}`. The tip's progress is the nearest point of these legs to
//!   `z(s_t)`: a scoop under way is finished in the strip it is in, even
//!   when soil falling back makes an earlier strip look undug again; the
//!   next strip decides only where the bucket goes after the dump.
//! - **How to move**: pure pursuit. The carrot runs `lookahead` (0.6 m of
//!   path space) ahead of that nearest point, position and bucket angle
//!   together (a shorter angle lead could leave the position carrot under
//!   the tip where the path turns back, at the dump); inverse kinematics
//!   turns it into joint targets `q*`; the command is `a = K (q* − q)`
//!   (`K = 3/s`), scaled as a whole into the actuator limits, and then
//!   kept within a slew rate `Δ = 1.0 rad/s` of the *observed* joint
//!   velocity, `|a − q̇| ≤ Δ` (`demonstrator_slew`): an operator does not
//!   reverse a joint from full speed in one 0.1 s step, and a reversal that
//!   no state announces is what a policy of the observation cannot imitate.
//!   A carrot the arm cannot reach (a joint limit) is moved
//!   on along the path until a reachable one is found, so progress, not
//!   joint motion, decides when a stretch is given up: injected noise cannot
//!   freeze the demonstrator.
//!
//! The support points are made reachable at reset (each replaced by the pose
//! the arm reaches when driven to its inverse kinematics), and the noisy
//! approach, penetration, drag and curl points are clipped to
//! `[x₀ + 0.1, x₁]` of the excavation area `[x₀, x₁]`: with the bucket's
//! back reaching about 0.95 m beyond its teeth when it enters the soil, the
//! soil bed (`soil_beyond = 1.0 m` past `x₁`) leaves it room, and the bench
//! on the cab side is never in the way of the teeth.

use glam::DVec2;

use crate::excavation::kinematics::{Kinematics, wrap_near};
use crate::excavation::params::ExcavationParams;
use crate::excavation::{NUM_COLUMNS, NUM_JOINTS};
use crate::rng::symmetric_uniform;
use crate::task::{Demonstrator, DemonstratorRole};

/// A bucket-tip pose to pass through.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportPoint {
    /// Bucket-tip position (m).
    pub tip: DVec2,
    /// Bucket angle φ₃ (rad).
    pub bucket_angle: f64,
}

impl SupportPoint {
    /// The point in path space `(x, y, c·φ₃)`.
    fn z(&self) -> [f64; 3] {
        [self.tip[0], self.tip[1], ANGLE_SCALE * self.bucket_angle]
    }
}

/// Number of scoops (strips) of a soil-stripping episode.
pub const NUM_SCOOPS: usize = 3;

/// Support points of one scoop: A, P, D, C, L, K, U (module docs).
pub const POINTS_PER_SCOOP: usize = 7;

/// Metres of path per radian of bucket angle in the path space `z`.
pub const ANGLE_SCALE: f64 = 1.0;

/// A carrot counts as reachable when the arm driven to its inverse
/// kinematics puts the tip within this distance of it (m).
const REACH_TOLERANCE: f64 = 0.05;
/// Step of the search for a reachable carrot along the path (m of path).
const REACH_SEARCH_STEP: f64 = 0.1;
/// Closest the approach, penetration, drag and curl points come to the
/// cab-side edge of the excavation area (m).
const DIG_MARGIN: f64 = 0.1;
/// Inset of the columns that judge a strip from its edges (m).
const STRIP_INSET: f64 = 0.2;
/// A strip is dug when its mean height is this far below the initial
/// surface (m): one particle diameter, above the bumpiness of a flat bed.
const STRIP_DUG_DEPTH: f64 = 0.2;

/// The nominal support points of an episode at digging depth `depth` (m):
/// three scoops of [`POINTS_PER_SCOOP`] points each (module docs), then the
/// rest pose.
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
    let sp = |x: f64, y: f64, a: f64| SupportPoint { tip: DVec2::new(x, y), bucket_angle: a * deg };
    let mut out = Vec::new();
    for j in 0..NUM_SCOOPS {
        let x_far = p.pit_x[1] - j as f64 * strip - 0.1;
        let x_near = p.pit_x[1] - (j + 1) as f64 * strip + 0.1;
        out.push(sp(x_far + 0.2, ys + 1.0, -95.0));
        out.push(sp(x_far, ys - depth, -100.0));
        out.push(sp(x_near, ys - depth, -120.0));
        out.push(sp(x_near, ys - depth + 0.9, -180.0));
        out.push(sp(x_near - 0.2, 2.0, -180.0));
        out.push(sp(carry[0], carry[1], -180.0));
        out.push(sp(dump[0], dump[1], -50.0));
    }
    out.push(SupportPoint { tip: DVec2::from_array(p.initial_tip), bucket_angle: p.initial_bucket_angle });
    out
}

/// Where the demonstrator is in its cycle, as read from one observation.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// The next strip to dig, `0..NUM_SCOOPS`, or `NUM_SCOOPS` when all are dug.
    pub next_strip: usize,
    /// The leg being followed, as support points in path order.
    pub leg: Vec<SupportPoint>,
    /// Arc length of the tip's nearest point along `leg` (m of path).
    pub along: f64,
    /// Distance of the tip from `leg` in path space (m).
    pub off_path: f64,
}

/// The support-point controller (module docs).
#[derive(Clone, Debug)]
pub struct ExcavationDemonstrator {
    pub name: String,
    /// Nominal digging depth `d` (m).
    pub depth: f64,
    pub params: ExcavationParams,
    kin: Kinematics,
    /// This episode's support points, noise included, made reachable:
    /// `NUM_SCOOPS · POINTS_PER_SCOOP` points, then the rest pose.
    pub plan: Vec<SupportPoint>,
}

impl ExcavationDemonstrator {
    pub fn new(name: &str, depth: f64, params: &ExcavationParams) -> Self {
        let params = params.sanitised();
        let kin = Kinematics::new(&params);
        let mut d = Self { name: name.into(), depth, kin, plan: Vec::new(), params };
        d.plan = d.reachable_plan(nominal_support_points(&d.params, depth));
        d
    }

    /// Digs about 1.0 m deep (`params.optimal_depth`).
    pub fn optimal(params: &ExcavationParams) -> Self {
        Self::new(DemonstratorRole::Optimal.name(), params.optimal_depth, params)
    }

    /// Digs shallow, about 0.3 m (`params.sub_optimal_depth`).
    pub fn sub_optimal(params: &ExcavationParams) -> Self {
        Self::new(DemonstratorRole::SubOptimal.name(), params.sub_optimal_depth, params)
    }

    fn reachable_plan(&self, plan: Vec<SupportPoint>) -> Vec<SupportPoint> {
        plan.into_iter()
            .map(|sp| {
                let pose = self.kin.forward(self.kin.inverse(sp.tip, sp.bucket_angle));
                SupportPoint { tip: pose.tip, bucket_angle: wrap_near(pose.angles[2], sp.bucket_angle) }
            })
            .collect()
    }

    fn point(&self, strip: usize, k: usize) -> SupportPoint {
        self.plan[strip * POINTS_PER_SCOOP + k]
    }

    fn rest(&self) -> SupportPoint {
        self.plan[NUM_SCOOPS * POINTS_PER_SCOOP]
    }

    fn joints(obs: &[f32]) -> [f64; 3] {
        let g = |i: usize| obs.get(i).copied().filter(|v| v.is_finite()).unwrap_or(0.0) as f64;
        [g(0), g(1), g(2)]
    }

    /// The next strip to dig, judged from the surface heights in `obs`
    /// (module docs): `0..NUM_SCOOPS`, or `NUM_SCOOPS` when all are dug.
    pub fn next_strip(&self, obs: &[f32]) -> usize {
        let p = &self.params;
        let [x0, x1] = p.pit_x;
        let col_w = (x1 - x0) / NUM_COLUMNS as f64;
        let strip_w = (x1 - x0) / NUM_SCOOPS as f64;
        let mark = p.soil_surface - STRIP_DUG_DEPTH;
        let base = 2 * NUM_JOINTS;
        (0..NUM_SCOOPS)
            .find(|&j| {
                let (lo, hi) = (x1 - (j + 1) as f64 * strip_w + STRIP_INSET, x1 - j as f64 * strip_w - STRIP_INSET);
                let (mut sum, mut n) = (0.0, 0usize);
                for c in 0..NUM_COLUMNS {
                    let xc = x0 + (c as f64 + 0.5) * col_w;
                    if xc >= lo && xc <= hi {
                        let h = obs.get(base + c).copied().filter(|v| v.is_finite()).unwrap_or(0.0) as f64;
                        sum += h;
                        n += 1;
                    }
                }
                n > 0 && sum / n as f64 >= mark
            })
            .unwrap_or(NUM_SCOOPS)
    }

    /// Where a leg goes after its dump: `A_{j*}` and on to `P_{j*}`, or the
    /// rest pose when every strip is dug.
    fn target(&self, next: usize) -> Vec<SupportPoint> {
        if next < NUM_SCOOPS { vec![self.point(next, 0), self.point(next, 1)] } else { vec![self.rest()] }
    }

    /// Strip `strip`'s cycle `A P D C L K U`, then [`Self::target`] of `next`.
    fn cycle(&self, strip: usize, next: usize) -> Vec<SupportPoint> {
        (0..POINTS_PER_SCOOP).map(|k| self.point(strip, k)).chain(self.target(next)).collect()
    }

    /// The candidate legs for next strip `j*` (module docs), each with the
    /// index of its vertex `A_{j*}` where it hands over to strip `j*`'s own
    /// cycle (`None` for that cycle, and when every strip is dug).
    fn legs(&self, next: usize) -> Vec<(Vec<SupportPoint>, Option<usize>)> {
        let hands_over = next < NUM_SCOOPS;
        let mut legs: Vec<(Vec<SupportPoint>, Option<usize>)> = (next.saturating_sub(1)..NUM_SCOOPS)
            .map(|strip| (self.cycle(strip, next), (hands_over && strip != next).then_some(POINTS_PER_SCOOP)))
            .collect();
        let start: Vec<SupportPoint> = std::iter::once(self.rest()).chain(self.target(next)).collect();
        legs.push((start, hands_over.then_some(1)));
        legs
    }

    /// Where the observation puts the demonstrator in its cycle.
    ///
    /// A leg's last stretch `A_{j*} → P_{j*}` is strip `j*`'s first: a
    /// nearest point there is handed over to strip `j*`'s cycle, so that a
    /// leg never ends under the tip (which would stall the pursuit).
    pub fn progress(&self, obs: &[f32]) -> Progress {
        let q = self.kin.clamp_joints(Self::joints(obs));
        let pose = self.kin.forward(q);
        let next_strip = self.next_strip(obs);
        let here = [pose.tip[0], pose.tip[1], ANGLE_SCALE * pose.angles[2]];
        let mut best: Option<(Progress, Option<usize>)> = None;
        for (leg, hand) in self.legs(next_strip) {
            let zs: Vec<[f64; 3]> = leg.iter().map(SupportPoint::z).collect();
            let (along, off_path) = nearest_on_polyline(&zs, here);
            if best.as_ref().is_none_or(|(b, _)| off_path < b.off_path) {
                best = Some((Progress { next_strip, leg, along, off_path }, hand));
            }
        }
        let (mut best, hand) = best.expect("there is always a start leg");
        if let Some(h) = hand {
            let zs: Vec<[f64; 3]> = best.leg[..=h].iter().map(SupportPoint::z).collect();
            let s_hand = polyline_length(&zs);
            if best.along >= s_hand {
                best = Progress { along: best.along - s_hand, leg: self.cycle(next_strip, next_strip), ..best };
            }
        }
        best
    }

    /// The joint targets `q*` for `obs`: the inverse kinematics of the
    /// pure-pursuit carrot (module docs).
    pub fn target_joints(&self, obs: &[f32]) -> [f64; 3] {
        let progress = self.progress(obs);
        let zs: Vec<[f64; 3]> = progress.leg.iter().map(SupportPoint::z).collect();
        let end = polyline_length(&zs);
        // The carrot: `lookahead` ahead of the progress, moved on along the
        // path while the arm cannot reach it.
        let mut s = progress.along + self.params.demonstrator_lookahead;
        loop {
            let c = point_along(&zs, s);
            let phi_c = c[2] / ANGLE_SCALE;
            let q_star = self.kin.inverse(DVec2::new(c[0], c[1]), phi_c);
            let reached = self.kin.forward(q_star).tip;
            let miss = crate::math::sqrt(crate::math::sq(reached[0] - c[0]) + crate::math::sq(reached[1] - c[1]));
            if miss <= REACH_TOLERANCE || s >= end {
                return q_star;
            }
            s += REACH_SEARCH_STEP;
        }
    }
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    crate::math::sqrt(crate::math::sq(a[0] - b[0]) + crate::math::sq(a[1] - b[1]) + crate::math::sq(a[2] - b[2]))
}

/// Arc length and distance of the point of polyline `zs` nearest to `p`.
/// The last vertex counts as a hair (1e-6 m) farther than it is, so that a
/// point where one leg ends and the next begins belongs to the next.
fn nearest_on_polyline(zs: &[[f64; 3]], p: [f64; 3]) -> (f64, f64) {
    let mut best = (0.0, dist3(zs[0], p));
    let mut s0 = 0.0;
    let last = zs.len().saturating_sub(2);
    for (i, w) in zs.windows(2).enumerate() {
        let (a, b) = (w[0], w[1]);
        let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
        let len = crate::math::sqrt(len2);
        let u = if len2 > 1e-18 {
            (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1] + (p[2] - a[2]) * ab[2]) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let c = [a[0] + u * ab[0], a[1] + u * ab[1], a[2] + u * ab[2]];
        let d = dist3(c, p) + if i == last && u >= 1.0 { 1e-6 } else { 0.0 };
        if d < best.1 {
            best = (s0 + u * len, d);
        }
        s0 += len;
    }
    best
}

/// The point at arc length `s` along polyline `zs` (clamped to its ends).
fn point_along(zs: &[[f64; 3]], s: f64) -> [f64; 3] {
    let mut s0 = 0.0;
    for w in zs.windows(2) {
        let len = dist3(w[0], w[1]);
        if s <= s0 + len && len > 0.0 {
            let u = ((s - s0) / len).clamp(0.0, 1.0);
            return [0, 1, 2].map(|i| w[0][i] + u * (w[1][i] - w[0][i]));
        }
        s0 += len;
    }
    *zs.last().expect("a leg has points")
}

fn polyline_length(zs: &[[f64; 3]]) -> f64 {
    zs.windows(2).map(|w| dist3(w[0], w[1])).sum()
}

impl Demonstrator for ExcavationDemonstrator {
    fn name(&self) -> &str {
        &self.name
    }

    /// Draw this episode's support points: nominal + `U(−σ, σ)` on `x` and
    /// `y` of each, then made reachable.
    fn reset(&mut self, seed: u64, _obs: &[f32]) {
        let mut rng = crate::rng::rng_from_seed(seed);
        let sigma = self.params.support_point_noise;
        let mut plan = nominal_support_points(&self.params, self.depth);
        for (i, sp) in plan.iter_mut().enumerate() {
            sp.tip[0] += symmetric_uniform(&mut rng, sigma);
            sp.tip[1] += symmetric_uniform(&mut rng, sigma);
            // The points in the soil stay over the excavation area (module docs).
            if i < NUM_SCOOPS * POINTS_PER_SCOOP && i % POINTS_PER_SCOOP < 4 {
                sp.tip[0] = sp.tip[0].clamp(self.params.pit_x[0] + DIG_MARGIN, self.params.pit_x[1]);
            }
        }
        self.plan = self.reachable_plan(plan);
    }

    fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        let q = self.kin.clamp_joints(Self::joints(obs));
        let q_star = self.target_joints(obs);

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
        // Then the slew limit |a − q̇| ≤ Δ around the observed velocity q̇.
        let dmax = self.params.demonstrator_slew;
        for i in 0..3.min(action.len()) {
            let lim = self.params.max_joint_speed[i];
            // A non-finite observed velocity counts as rest.
            let v = obs.get(NUM_JOINTS + i).map(|&v| v as f64).filter(|v| v.is_finite()).unwrap_or(0.0);
            action[i] = (scale * u[i]).clamp(v - dmax, v + dmax).clamp(-lim, lim) as f32;
        }
    }
}
