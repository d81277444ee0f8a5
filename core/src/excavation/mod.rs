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
//!   `q̇ ← q̇ + (1 − e^{−dt/τ})(a − q̇)` and the joint angles are clamped to
//!   their limits, so the limits hold for any command.
//! - **Task achievement** `R(τ)` (kg): the soil mass in the dump bin at the
//!   end of the episode (the paper's "total amount of moved soil"), minus a
//!   penalty for excavating deeper than 1.5 m: `R = m_dump − min(P, λ ·
//!   max(0, d_max − 1.5))`, where `d_max` is the deepest point any bucket
//!   outline vertex reached below the initial soil surface while over the
//!   excavation area, `λ = 10 000 kg/m` (`deep_penalty_per_metre`) and `P =
//!   2 000 kg` (`deep_penalty_cap`): 10 cm too deep cost 1 t, 20 cm or more
//!   2 t, more than the sub-optimal demonstrator moves.
//!   [`Excavation::dangerous_depth_reached`] flags it as well.
//! - **Episode**: 600 control steps of 0.1 s (60 s simulated); each control
//!   step runs 3 physics steps of rapier.
//!
//! Submodules: [`params`] (every number, serde), [`kinematics`] (forward and
//! inverse kinematics, [`bucket_tip_from_obs`]), [`world`] (the rapier site
//! and the depth-camera profile), [`demonstrator`] (the support-point
//! controllers).

pub mod demonstrator;
pub mod kinematics;
pub mod params;
pub mod world;

pub use demonstrator::{ExcavationDemonstrator, SupportPoint, nominal_support_points};
pub use kinematics::{ChainPose, Kinematics, bucket_tip_from_obs};
pub use params::ExcavationParams;
pub use world::{World, surface_profile};

use crate::task::{Demonstrator, Scenario, Task, TaskDefaults};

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
}

impl Excavation {
    /// Build the site (settling the soil takes a few hundred physics steps)
    /// and reset to seed 0. Parameters are [`ExcavationParams::sanitised`].
    pub fn new(params: ExcavationParams) -> Self {
        let params = params.sanitised();
        let kinematics = Kinematics::new(&params);
        let q0 = kinematics.inverse(params.initial_tip, params.initial_bucket_angle);
        let template = World::new(&params, &kinematics, q0);
        let world = template.clone();
        let mut task = Self { params, kinematics, template, world, q: q0, q_dot: [0.0; 3], t: 0, max_depth: 0.0 };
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
        self.chain_pose().tip
    }

    /// Outlines of cab, boom, arm and bucket in the world frame.
    pub fn machine_outline(&self) -> MachineOutline {
        let pose = self.chain_pose();
        let p0 = self.params.boom_pivot;
        let cab = vec![[p0[0] - 2.2, 0.0], [p0[0] + 0.6, 0.0], [p0[0] + 0.6, p0[1] + 0.6], [p0[0] - 2.2, p0[1] + 0.6]];
        MachineOutline {
            cab,
            boom: [pose.pivots[0], pose.pivots[1]],
            arm: [pose.pivots[1], pose.pivots[2]],
            link_radii: world::LINK_RADII,
            bucket: self.kinematics.bucket_outline(&pose),
        }
    }

    /// Ground line for viewers: bench, pit walls and floor, bench (m).
    pub fn ground_outline(&self) -> Vec<[f64; 2]> {
        let p = &self.params;
        let f = p.pit_floor();
        vec![
            [p.world[0], 0.0],
            [p.pit_x[0], 0.0],
            [p.pit_x[0], f],
            [p.pit_x[1], f],
            [p.pit_x[1], 0.0],
            [p.world[2], 0.0],
        ]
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

    /// The achievement's penalty for excess depth (kg).
    pub fn depth_penalty(&self) -> f64 {
        let p = &self.params;
        (p.deep_penalty_per_metre * (self.max_depth - p.dangerous_depth).max(0.0)).min(p.deep_penalty_cap)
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
    fn name(&self) -> &'static str {
        "excavation"
    }
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }
    fn action_dim(&self) -> usize {
        NUM_JOINTS
    }
    fn horizon(&self) -> usize {
        self.params.horizon
    }
    fn dt(&self) -> f64 {
        self.params.dt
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
        self.q = self.kinematics.inverse(tip, self.params.initial_bucket_angle);
        self.q_dot = [0.0; 3];
        self.t = 0;
        self.max_depth = 0.0;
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
        let q_from = self.q;
        let mut q_to = self.q;
        for i in 0..NUM_JOINTS {
            let lim = p.max_joint_speed[i];
            let a = action.get(i).copied().unwrap_or(0.0);
            let u = if a.is_finite() { (a as f64).clamp(-lim, lim) } else { 0.0 };
            let w = self.q_dot[i] + alpha * (u - self.q_dot[i]);
            q_to[i] = (q_from[i] + p.dt * w).clamp(p.joint_min[i], p.joint_max[i]);
            // The velocity actually achieved (zero against a limit).
            self.q_dot[i] = (q_to[i] - q_from[i]) / p.dt;
        }
        let substeps = p.physics_substeps;
        self.world.advance(&self.kinematics, q_from, q_to, substeps);
        self.q = q_to;
        self.t += 1;
        self.update_depth();
    }

    fn t(&self) -> usize {
        self.t
    }

    /// `R = m_dump − min(P, λ · max(0, d_max − 1.5 m))` (kg), module docs:
    /// the task achievement whose negative is the cost `c(τ)` of
    /// Eq. (distribution_optimality_variable).
    fn achievement(&self) -> f64 {
        self.moved_mass() - self.depth_penalty()
    }

    fn action_limits(&self) -> Vec<f32> {
        self.params.max_joint_speed.iter().map(|v| *v as f32).collect()
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// The excavation task with its optimal and sub-optimal demonstrators.
pub fn scenario() -> Scenario {
    scenario_with(ExcavationParams::default())
}

/// [`scenario`] with custom parameters (e.g. the browser's noise slider).
pub fn scenario_with(params: ExcavationParams) -> Scenario {
    let demonstrators: Vec<Box<dyn Demonstrator>> = vec![
        Box::new(ExcavationDemonstrator::optimal(&params)),
        Box::new(ExcavationDemonstrator::sub_optimal(&params)),
    ];
    Scenario {
        demonstrators,
        task: Box::new(Excavation::new(params)),
        defaults: TaskDefaults {
            // 500 kg (about 8 particles) less soil costs a factor e in weight.
            temperature: 500.0,
            // Between the demonstrators' typical achievements (docs/excavation.md).
            optimal_threshold: 1600.0,
            max_disturbance_trace: Some(0.1),
        },
    }
}

#[cfg(test)]
mod tests;
