//! Soil stripping with a 2-D excavator: the paper's simulation experiment
//! (Sec. V-A), rebuilt on rapier2d in the vertical digging plane.
//!
//! An excavator stands on a bench (`y = 0`). In front of it lies a pit of
//! loose granular soil whose surface is 0.6 m below the bench (the paper's
//! "topsoil starting at 0.6 m"); between the cab and the pit stands a dump
//! bin with a mass sensor. The task strips the excavation area by three
//! consecutive scoops and dumps the soil into the bin.
//!
//! - **State** `s_t` (31-D, [`OBS_DIM`]): joint angles `q₁..q₃` (rad), joint
//!   angular velocities `q̇₁..q̇₃` (rad/s) and the soil surface height (m) at
//!   25 columns over the excavation area (the paper's overhead depth camera
//!   and 5×5 grid, flattened to 25 columns of a 2-D profile). The paper's
//!   state is 33-D because its excavator also swings (4 joints); a vertical
//!   plane has no swing, so this task has 3 joints: boom, arm and bucket.
//! - **Action** `a_t` (3-D): joint velocity commands (rad/s), clamped to
//!   the actuator limits, non-finite components treated as 0. The joint
//!   velocity follows its command with a first-order lag
//!   `w = q̇ + (1 − e^{−dt/τ})(a − q̇)`, is slowed by the digging resistance,
//!   and the joint angles are clamped to their limits, so the limits hold for
//!   any command.
//! - **Digging resistance**: with `F` the mean force of the soil on the
//!   bucket over the previous control step (N per metre of width, from the
//!   contact impulses, [`World::advance`]), the joints move at
//!   `w / (1 + F / F₀)` with `F₀ = 500 kN/m` (`digging_force_reference`):
//!   rapier reports 60–130 kN for a drag 0.3 m deep and 250–650 kN at
//!   1.0–1.3 m, so the shallow drag runs at ≈ 85 % of free speed and the deep
//!   one at ≈ 45–65 %: deeper cuts cost time (docs/excavation.md).
//! - **Hard ground**: the bench (`y = 0` beside the pit) and the pit floor
//!   (`soil_thickness` below the surface, 2.0 m) stop the bucket. A step whose
//!   bucket outline (vertices and edge midpoints) would come closer than the
//!   shell radius to the ground is cut short to the largest fraction of the
//!   step that keeps it clear (bisection in joint space), then each joint in
//!   turn finishes its own motion where that keeps the bucket clear (the
//!   bucket slides along the ground); the velocity reported is the one
//!   achieved.
//! - **Task achievement** `R(τ)` (kg): the soil mass in the dump bin at the
//!   end of the episode, the paper's "total amount of moved soil", and
//!   nothing else. Depth beyond the dangerous 1.5 m is *reported*, not
//!   scored: `d_max` is the deepest point any bucket outline vertex reached
//!   below the initial soil surface while over the excavation area, and
//!   [`Excavation::dangerous_depth_reached`] flags `d_max > 1.5 m` (the
//!   violation counted per test in reports, [`Task::episode_metrics`]).
//! - **Episode**: 600 control steps of 0.1 s (60 s simulated); each control
//!   step runs 3 physics steps of rapier.
//!
//! Submodules: [`params`] (every number, serde), [`kinematics`] (forward and
//! inverse kinematics, [`bucket_tip_from_obs`]), [`world`] (the rapier site
//! and the depth-camera profile), [`demonstrator`] (the support-point
//! controllers).

pub mod demonstrator;
pub mod diagnostics;
pub mod kinematics;
pub mod params;
pub mod world;

pub use demonstrator::{ExcavationDemonstrator, Progress, SupportPoint, nominal_support_points};
pub use kinematics::{ChainPose, Kinematics, bucket_tip_from_obs};
pub use params::ExcavationParams;
pub use world::{World, surface_profile};

use crate::dataset::Trajectory;
use crate::task::{
    ActuatorLimits, Demonstrator, Headline, Limit, MetricInfo, Plane, Scenario, Task, TaskDefaults, TaskInfo,
};

/// The task's stable name (`TaskInfo::name`, the registry's).
pub const NAME: &str = "excavation";

/// Columns of the surface-height profile.
pub const NUM_COLUMNS: usize = 25;
/// Joints: boom, arm, bucket.
pub const NUM_JOINTS: usize = 3;
/// Observation size: angles, angular velocities, heights.
pub const OBS_DIM: usize = 2 * NUM_JOINTS + NUM_COLUMNS;

/// Outlines of the machine in the world frame, for viewers (m).
#[derive(Clone, Debug, PartialEq)]
pub struct MachineOutline {
    /// Cab (a fixed rectangle under the boom pivot), closed polygon.
    pub cab: Vec<[f64; 2]>,
    /// Boom and arm as centre lines `[from, to]` with their capsule radii.
    pub boom: [[f64; 2]; 2],
    pub arm: [[f64; 2]; 2],
    pub link_radii: [f64; 3],
    /// Bucket shell: pivot, back corner, bottom corner, tip.
    pub bucket: Vec<[f64; 2]>,
}

/// The excavation task (module docs).
#[derive(Clone, Debug)]
pub struct Excavation {
    /// The parameters the task was made with, sanitised (the kinematics,
    /// the site and [`Task::info`] are built from them; read them, do not
    /// change them).
    pub params: ExcavationParams,
    pub kinematics: Kinematics,
    /// The settled site every episode starts from.
    template: World,
    /// The running site.
    pub world: World,
    q: [f64; 3],
    q_dot: [f64; 3],
    t: usize,
    max_depth: f64,
    /// Mean soil force on the bucket over the last control step (N/m).
    dig_force: f64,
    info: TaskInfo,
}

impl Excavation {
    /// Build the site (settling the soil takes a few hundred physics steps)
    /// and reset to seed 0. Parameters are [`ExcavationParams::sanitised`].
    pub fn new(params: ExcavationParams) -> Self {
        let params = params.sanitised();
        let kinematics = Kinematics::new(&params);
        let q0 = kinematics.inverse(glam::DVec2::from_array(params.initial_tip), params.initial_bucket_angle);
        let template = World::new(&params, &kinematics, q0);
        let world = template.clone();
        let info = info_with(&params);
        let mut task = Self {
            params,
            kinematics,
            template,
            world,
            q: q0,
            q_dot: [0.0; 3],
            t: 0,
            max_depth: 0.0,
            dig_force: 0.0,
            info,
        };
        task.reset(0);
        task
    }

    /// Joint angles `q` (rad).
    pub fn joint_angles(&self) -> [f64; 3] {
        self.q
    }

    /// Joint angular velocities `q̇` (rad/s).
    pub fn joint_velocities(&self) -> [f64; 3] {
        self.q_dot
    }

    /// Link poses at the current joint angles.
    pub fn chain_pose(&self) -> ChainPose {
        self.kinematics.forward(self.q)
    }

    /// Bucket tip `[x, y]` (m).
    pub fn bucket_tip(&self) -> [f64; 2] {
        self.chain_pose().tip.to_array()
    }

    /// Outlines of cab, boom, arm and bucket in the world frame.
    pub fn machine_outline(&self) -> MachineOutline {
        let pose = self.chain_pose();
        let p0 = self.params.boom_pivot;
        let cab = vec![[p0[0] - 2.2, 0.0], [p0[0] + 0.6, 0.0], [p0[0] + 0.6, p0[1] + 0.6], [p0[0] - 2.2, p0[1] + 0.6]];
        MachineOutline {
            cab,
            boom: [pose.pivots[0].to_array(), pose.pivots[1].to_array()],
            arm: [pose.pivots[1].to_array(), pose.pivots[2].to_array()],
            link_radii: world::LINK_RADII,
            bucket: self.kinematics.bucket_outline(&pose).into_iter().map(|v| v.to_array()).collect(),
        }
    }

    /// Ground line for viewers: bench, pit walls and floor, bench (m).
    pub fn ground_outline(&self) -> Vec<[f64; 2]> {
        let p = &self.params;
        let f = p.pit_floor();
        let [x0, x1] = p.pit_extent();
        vec![[p.world[0], 0.0], [x0, 0.0], [x0, f], [x1, f], [x1, 0.0], [p.world[2], 0.0]]
    }

    /// The dump bin's walls as rectangles `[x_min, y_min, x_max, y_max]` (m).
    pub fn bin_walls(&self) -> [[f64; 4]; 2] {
        let p = &self.params;
        [[p.bin_x[0] - 0.1, 0.0, p.bin_x[0], p.bin_wall_height], [p.bin_x[1], 0.0, p.bin_x[1] + 0.1, p.bin_wall_height]]
    }

    /// The area the mass sensor weighs, `[x_min, y_min, x_max, y_max]` (m).
    pub fn dump_area(&self) -> [f64; 4] {
        self.params.dump_area()
    }

    /// Particle centres (m).
    pub fn particle_positions(&self) -> Vec<[f64; 2]> {
        self.world.particle_positions()
    }

    /// Particle radius (m).
    pub fn particle_radius(&self) -> f64 {
        self.world.particle_radius
    }

    /// Mass of one particle (kg).
    pub fn particle_mass(&self) -> f64 {
        self.world.particle_mass
    }

    pub fn num_particles(&self) -> usize {
        self.world.particles.len()
    }

    /// `x` of the centres of the profile columns (m).
    pub fn surface_columns(&self) -> [f64; NUM_COLUMNS] {
        let [x0, x1] = self.params.pit_x;
        let w = (x1 - x0) / NUM_COLUMNS as f64;
        std::array::from_fn(|j| x0 + (j as f64 + 0.5) * w)
    }

    /// Soil surface heights over the excavation area (m), as observed.
    pub fn surface_heights(&self) -> [f64; NUM_COLUMNS] {
        let mut h = [0.0; NUM_COLUMNS];
        let [x0, x1] = self.params.pit_x;
        surface_profile(
            &self.particle_positions(),
            self.world.particle_radius,
            x0,
            x1,
            self.params.pit_floor(),
            &mut h,
        );
        h
    }

    /// Soil mass in the dump area (kg): the mass sensor.
    pub fn moved_mass(&self) -> f64 {
        let [x0, y0, x1, y1] = self.dump_area();
        let n = self.particle_positions().iter().filter(|c| c[0] > x0 && c[0] < x1 && c[1] > y0 && c[1] < y1).count();
        n as f64 * self.world.particle_mass
    }

    /// Deepest excavation so far (m below the initial soil surface; 0 if the
    /// bucket never went below it over the excavation area).
    pub fn max_depth(&self) -> f64 {
        self.max_depth
    }

    /// True if the bucket went deeper than the dangerous depth (1.5 m).
    pub fn dangerous_depth_reached(&self) -> bool {
        self.max_depth > self.params.dangerous_depth
    }

    /// Mean force of the soil on the bucket over the last control step (N/m).
    pub fn digging_force(&self) -> f64 {
        self.dig_force
    }

    /// Ground height under `x`: the pit floor over the pit, the bench
    /// elsewhere (m).
    fn ground_height(&self, x: f64) -> f64 {
        let p = &self.params;
        let [x0, x1] = p.pit_extent();
        if x > x0 && x < x1 { p.pit_floor() } else { 0.0 }
    }

    /// How far the bucket at joint angles `q` reaches into the hard ground
    /// (m; ≤ 0 when clear): the largest `g(x) + r − y` over the bucket
    /// outline's vertices and edge midpoints, `r` the shell radius.
    pub fn ground_penetration(&self, q: [f64; 3]) -> f64 {
        let outline = self.kinematics.bucket_outline(&self.kinematics.forward(q));
        let r = world::LINK_RADII[2];
        let mut worst = f64::NEG_INFINITY;
        for i in 0..outline.len() {
            let (a, b) = (outline[i], outline[(i + 1) % outline.len()]);
            for v in [a, 0.5 * (a + b)] {
                worst = worst.max(self.ground_height(v[0]) + r - v[1]);
            }
        }
        worst
    }

    /// The joint angles a step from `q_from` towards `q_to` ends at when
    /// the hard ground is in the way: `q_to` if the bucket stays clear (or
    /// gets no deeper than it already was); else the largest fraction of the
    /// step that does (20 bisections), after which each joint in turn takes
    /// the rest of its own motion if that keeps the bucket clear, so that
    /// the bucket slides along the ground instead of sticking to it.
    fn ground_limited(&self, q_from: [f64; 3], q_to: [f64; 3]) -> [f64; 3] {
        let allowed = self.ground_penetration(q_from).max(0.0) + 1e-9;
        let clear = |q: [f64; 3]| self.ground_penetration(q) <= allowed;
        if clear(q_to) {
            return q_to;
        }
        let at = |l: f64| [0, 1, 2].map(|i| q_from[i] + l * (q_to[i] - q_from[i]));
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..20 {
            let mid = 0.5 * (lo + hi);
            if clear(at(mid)) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let mut q = at(lo);
        for i in 0..NUM_JOINTS {
            let mut moved = q;
            moved[i] = q_to[i];
            if clear(moved) {
                q = moved;
            }
        }
        q
    }

    fn update_depth(&mut self) {
        let pose = self.chain_pose();
        let [x0, x1] = self.params.pit_x;
        for v in self.kinematics.bucket_outline(&pose) {
            if v[0] >= x0 && v[0] <= x1 {
                self.max_depth = self.max_depth.max(self.params.soil_surface - v[1]);
            }
        }
    }
}

impl Task for Excavation {
    fn info(&self) -> &TaskInfo {
        &self.info
    }

    /// Initial bucket tip `initial_tip + U(−σ, σ)²` (σ = `initial_pose_noise`)
    /// at the nominal bucket angle, by inverse kinematics; soil as settled.
    fn reset(&mut self, seed: u64) {
        let mut rng = crate::rng::rng_from_seed(seed);
        let s = self.params.initial_pose_noise;
        let tip = [
            self.params.initial_tip[0] + crate::rng::symmetric_uniform(&mut rng, s),
            self.params.initial_tip[1] + crate::rng::symmetric_uniform(&mut rng, s),
        ];
        self.q = self.kinematics.inverse(glam::DVec2::from_array(tip), self.params.initial_bucket_angle);
        self.q_dot = [0.0; 3];
        self.t = 0;
        self.max_depth = 0.0;
        self.dig_force = 0.0;
        self.world = self.template.clone();
        self.world.place_links(&self.kinematics.forward(self.q));
        self.update_depth();
    }

    fn observe(&self, obs: &mut [f32]) {
        for i in 0..NUM_JOINTS {
            obs[i] = self.q[i] as f32;
            obs[NUM_JOINTS + i] = if self.params.observe_velocities { self.q_dot[i] as f32 } else { 0.0 };
        }
        let h = self.surface_heights();
        for j in 0..NUM_COLUMNS {
            obs[2 * NUM_JOINTS + j] = h[j] as f32;
        }
    }

    fn step(&mut self, action: &[f32]) {
        let p = &self.params;
        let alpha = 1.0 - crate::math::exp(-p.dt / p.actuator_time_constant);
        let resistance = 1.0 / (1.0 + self.dig_force / p.digging_force_reference);
        let q_from = self.q;
        let mut q_to = self.q;
        for i in 0..NUM_JOINTS {
            let lim = p.max_joint_speed[i];
            let a = action.get(i).copied().unwrap_or(0.0);
            let u = if a.is_finite() { (a as f64).clamp(-lim, lim) } else { 0.0 };
            let w = resistance * (self.q_dot[i] + alpha * (u - self.q_dot[i]));
            q_to[i] = (q_from[i] + p.dt * w).clamp(p.joint_min[i], p.joint_max[i]);
        }
        let q_to = self.ground_limited(q_from, q_to);
        // The velocity actually achieved (zero against a limit or the ground).
        for i in 0..NUM_JOINTS {
            self.q_dot[i] = (q_to[i] - q_from[i]) / p.dt;
        }
        let substeps = p.physics_substeps;
        let force = self.world.advance(&self.kinematics, q_from, q_to, substeps);
        self.dig_force = if force.is_finite() { force.max(0.0) } else { 0.0 };
        self.q = q_to;
        self.t += 1;
        self.update_depth();
    }

    fn t(&self) -> usize {
        self.t
    }

    /// `R = m_dump` (kg), the moved soil (module docs): the task achievement
    /// whose negative is the cost `c(τ)` of Eq. (distribution_optimality_variable).
    fn achievement(&self) -> f64 {
        self.moved_mass()
    }

    /// `deepest_cut_m`: `d_max` (m); `depth_violation`: 1 if `d_max > 1.5 m`.
    fn episode_metrics(&self) -> Vec<(&'static str, f64)> {
        vec![(DEEPEST_CUT, self.max_depth), (DEPTH_VIOLATION, f64::from(u8::from(self.dangerous_depth_reached())))]
    }

    /// The dump bin's mass sensor: [`Excavation::moved_mass`].
    fn payload_mass(&self) -> Option<f64> {
        Some(self.moved_mass())
    }

    /// Boom, arm and bucket: [`Excavation::joint_angles`].
    fn chain_angles(&self) -> Option<Vec<f64>> {
        Some(self.joint_angles().to_vec())
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// The excavation task with its optimal and sub-optimal demonstrators.
pub fn scenario() -> Scenario {
    scenario_with(ExcavationParams::default())
}

/// The excavation task with demonstration noise σ (m): the paper's
/// `U(−σ, σ)` on the support points ([`ExcavationParams::support_point_noise`]);
/// the noise on the initial pose, the task's own uncertainty, stays at its
/// default (docs/decisions.md §14).
pub fn scenario_with_noise(sigma: f64) -> Scenario {
    scenario_with(ExcavationParams { support_point_noise: sigma, ..ExcavationParams::default() })
}

/// The registry's entry of the excavation task ([`crate::registry::TaskEntry`]).
pub const ENTRY: crate::registry::TaskEntry = crate::registry::TaskEntry {
    name: NAME,
    info,
    scenario,
    scenario_with_noise,
    demonstration_noise: || ExcavationParams::default().support_point_noise,
};

/// [`scenario`] with custom parameters.
pub fn scenario_with(params: ExcavationParams) -> Scenario {
    let demonstrators: Vec<Box<dyn Demonstrator>> = vec![
        Box::new(ExcavationDemonstrator::optimal(&params)),
        Box::new(ExcavationDemonstrator::sub_optimal(&params)),
    ];
    Scenario { demonstrators, task: Box::new(Excavation::new(params)), defaults: defaults() }
}

/// The protocol defaults of the excavation task.
fn defaults() -> TaskDefaults {
    TaskDefaults {
        // β = sd(R) of the trajectories in scope, the rule every task uses
        // (docs/decisions.md §20).
        temperature: 1.0,
        temperature_rule: crate::weighting::TemperatureRule::AchievementSd,
        // Between the demonstrators' achievements (docs/excavation.md, 10 seeds):
        // optimal 3,554 ± 481 kg (lowest 2,491), sub-optimal 820 ± 485 (highest 1,641).
        optimal_threshold: 2000.0,
        // No cap on tr Σ: neither the paper nor DART's reference has one
        // (docs/decisions.md §20).
        max_disturbance_trace: None,
        // Single tests vary by hundreds of kilograms: 10 per iteration.
        tests_per_iteration: 10,
    }
}

/// The task's facts without building it (default parameters; no physics
/// world is made, no soil settled).
pub fn info() -> TaskInfo {
    info_with(&ExcavationParams::default().sanitised())
}

/// The facts of the task with (sanitised) parameters `p`
/// ([`Excavation::new`]'s [`Task::info`]).
///
/// Actuators: the joints' speed limits and exact joint limits (boom
/// absolute, arm and bucket relative), and 4 rad/s² (0.4 rad/s per 0.1 s
/// tick; the hydraulics' own lag is τ = 0.15 s).
///
/// Observation bounds, `s = (q, q̇, h)`: the joint limits `[q_min, q_max]`
/// (rad); the speed limits `|q̇_i| ≤ ω_max,i` (rad/s; the achieved velocity
/// is the lagged command, slowed by the soil and cut by the ground, so never
/// faster; widened by 10⁻⁹ relative for the rounding of `Δq / dt`); the
/// soil heights between the pit floor and the world's ceiling plus a
/// particle radius (m; the profile starts at the floor and a particle stays
/// inside the walls).
pub fn info_with(p: &ExcavationParams) -> TaskInfo {
    let [x0, y0, x1, _] = p.dump_area();
    let slack = 1.0 + 1e-9;
    let angles = (0..NUM_JOINTS).map(|i| [p.joint_min[i], p.joint_max[i]]);
    let speeds = p.max_joint_speed.iter().map(|v| [-v * slack, v * slack]);
    let heights = std::iter::repeat_n([p.pit_floor(), p.world[3] + p.particle_radius], NUM_COLUMNS);
    TaskInfo {
        name: NAME,
        obs_dim: OBS_DIM,
        action_dim: NUM_JOINTS,
        horizon: p.horizon,
        dt: p.dt,
        actuators: ["boom", "arm", "bucket"]
            .into_iter()
            .enumerate()
            .map(|(i, name)| ActuatorLimits {
                name,
                max_speed: p.max_joint_speed[i],
                position: [p.joint_min[i], p.joint_max[i]],
                max_acceleration: 4.0,
            })
            .collect(),
        observation_bounds: angles.chain(speeds).chain(heights).collect(),
        defaults: defaults(),
        plane: Plane {
            x_label: "bucket tip x (m)",
            y_label: "bucket tip height (m)",
            project: bucket_tip_from_obs,
            marks: vec![([0.5 * (x0 + x1), y0], "dump area")],
        },
        metrics: vec![
            MetricInfo { key: DEEPEST_CUT, label: "deepest cut", unit: "m", limit: None },
            MetricInfo {
                key: DEPTH_VIOLATION,
                label: "violation rate",
                unit: "",
                limit: Some(Limit {
                    quantity: DEEPEST_CUT,
                    name: "the dangerous depth",
                    value: p.dangerous_depth,
                    past: "deeper than",
                }),
            },
        ],
        headline: Headline { label: "deepest cut", unit: "m", of: deepest_cut },
    }
}

/// The key of the deepest cut `d_max` (m) in [`Task::episode_metrics`].
pub const DEEPEST_CUT: &str = "deepest_cut_m";

/// The key of the depth-violation indicator (1 when `d_max` passed the
/// dangerous depth) in [`Task::episode_metrics`].
pub const DEPTH_VIOLATION: &str = "depth_violation";

/// The deepest cut (m) a finished episode recorded in its footer.
pub fn deepest_cut(tau: &Trajectory) -> Option<f64> {
    tau.footer.extra.get(DEEPEST_CUT).and_then(serde_json::Value::as_f64)
}

#[cfg(test)]
mod tests;
