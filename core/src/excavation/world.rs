//! The physical site: ground, pit, bin, granular soil and the three
//! kinematically driven links, simulated with rapier2d.
//!
//! - **Ground** (fixed): the bench at `y = 0`, a pit over `pit_extent()` whose floor
//!   is `soil_thickness` below the soil surface, walls and a ceiling around
//!   the world, and the two walls of the dump bin on the bench.
//! - **Soil**: equal balls of radius `r` (rotation locked, so that a heap has
//!   an angle of repose instead of rolling flat, the usual trick for granular
//!   media with spheres), laid on a hexagonal lattice filling the pit and
//!   settled to rest before the first episode. A particle carries the bulk
//!   mass of the pit area it fills: `m_p = ρ · W · H / N` for a slice 1 m thick.
//! - **Links** (kinematic, position based): boom and arm are capsules, the
//!   bucket is three capsules along its shell ([`Kinematics::shell`]). Their poses
//!   follow the joint angles the task integrates (hydraulic excavators are
//!   velocity controlled; the soil's resistance slows the joints through
//!   [`World::advance`]'s force, not through the contact solver),
//!   interpolated linearly over the physics substeps of a control step.
//!
//! Kinematic bodies do not collide with fixed ones in rapier, so the hard
//! ground is enforced by the task itself: a step that would take the bucket
//! into the bench or below the pit floor is cut short
//! ([`crate::excavation::Excavation`]). The soil's push on the bucket is read
//! from the contact impulses ([`World::advance`]) and slows the machine. The
//! walls and ceiling keep every particle inside the world (tested).

use rapier2d::prelude::*;

use crate::excavation::kinematics::{ChainPose, Kinematics};
use crate::excavation::params::ExcavationParams;

/// Radius of the boom, arm and bucket-wall capsules (m).
pub const LINK_RADII: [f64; 3] = [0.25, 0.15, 0.05];

/// The rapier state of the site.
pub struct World {
    pub gravity: Vector,
    pub integration: IntegrationParameters,
    pub bodies: RigidBodySet,
    pub colliders: ColliderSet,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    pipeline: PhysicsPipeline,
    /// Soil particles, in lattice order.
    pub particles: Vec<RigidBodyHandle>,
    /// Boom, arm, bucket.
    pub links: [RigidBodyHandle; 3],
    /// The bucket shell's colliders.
    bucket_colliders: Vec<ColliderHandle>,
    /// Mass of one particle (kg).
    pub particle_mass: f64,
    pub particle_radius: f64,
}

impl Clone for World {
    /// A copy of the state; the pipeline (scratch space only) is new, so a
    /// clone of a world steps exactly like the original from this state on.
    fn clone(&self) -> Self {
        Self {
            gravity: self.gravity,
            integration: self.integration,
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            islands: self.islands.clone(),
            broad_phase: self.broad_phase.clone(),
            narrow_phase: self.narrow_phase.clone(),
            impulse_joints: self.impulse_joints.clone(),
            multibody_joints: self.multibody_joints.clone(),
            soft_bodies: self.soft_bodies.clone(),
            ccd: self.ccd.clone(),
            pipeline: PhysicsPipeline::new(),
            particles: self.particles.clone(),
            links: self.links,
            bucket_colliders: self.bucket_colliders.clone(),
            particle_mass: self.particle_mass,
            particle_radius: self.particle_radius,
        }
    }
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World").field("particles", &self.particles.len()).finish_non_exhaustive()
    }
}

fn v(x: f64, y: f64) -> Vector {
    Vector::new(x as f32, y as f32)
}

/// A rapier pose from a pivot and an angle; sin/cos through the portable
/// [`crate::math`], so native and wasm agree.
fn pose(p: glam::DVec2, angle: f64) -> Pose {
    let (s, c) = (crate::math::sin(angle), crate::math::cos(angle));
    Pose::from_parts(v(p.x, p.y), Rotation::from_cos_sin_unchecked(c as f32, s as f32))
}

/// Centres of the initial hexagonal lattice of particles filling the pit.
pub fn lattice(p: &ExcavationParams) -> Vec<[f64; 2]> {
    let r = p.particle_radius;
    // A hair of clearance so that the lattice starts without overlap.
    let spacing = 2.0 * r * 1.002;
    let row_height = spacing * 0.5 * 3f64.sqrt();
    let [px0, px1] = p.pit_extent();
    let (x0, x1) = (px0 + r * 1.001, px1 - r * 1.001);
    let floor = p.pit_floor();
    let mut out = Vec::new();
    let mut row = 0usize;
    loop {
        let y = floor + r * 1.001 + row as f64 * row_height;
        if y + r > p.soil_surface + 1e-9 {
            break;
        }
        let mut x = x0 + if row % 2 == 1 { 0.5 * spacing } else { 0.0 };
        while x <= x1 + 1e-9 {
            out.push([x, y]);
            x += spacing;
        }
        row += 1;
    }
    out
}

impl World {
    /// Build the site with the links at joint angles `q` and let the soil
    /// settle (until every particle sleeps, or 20 simulated seconds).
    pub fn new(p: &ExcavationParams, kin: &Kinematics, q: [f64; 3]) -> Self {
        let integration = IntegrationParameters {
            dt: (p.dt / p.physics_substeps as f64) as f32,
            num_solver_iterations: p.solver_iterations,
            ..Default::default()
        };
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let [wx0, wy0, wx1, wy1] = p.world;
        let friction = p.soil_friction as f32;
        let mut fixed_box = |x0: f64, y0: f64, x1: f64, y1: f64| {
            colliders.insert(
                ColliderBuilder::cuboid((0.5 * (x1 - x0)) as f32, (0.5 * (y1 - y0)) as f32)
                    .translation(v(0.5 * (x0 + x1), 0.5 * (y0 + y1)))
                    .friction(friction),
            );
        };
        let floor = p.pit_floor();
        let [px0, px1] = p.pit_extent();
        fixed_box(wx0, wy0, px0, 0.0); // bench on the cab side
        fixed_box(px0, wy0, px1, floor); // pit floor
        fixed_box(px1, wy0, wx1, 0.0); // bench beyond the pit
        fixed_box(wx0 - 2.0, wy0 - 2.0, wx0, wy1 + 2.0); // walls and ceiling
        fixed_box(wx1, wy0 - 2.0, wx1 + 2.0, wy1 + 2.0);
        fixed_box(wx0, wy1, wx1, wy1 + 2.0);
        fixed_box(wx0, wy0 - 2.0, wx1, wy0);
        let wall = 0.1;
        fixed_box(p.bin_x[0] - wall, 0.0, p.bin_x[0], p.bin_wall_height);
        fixed_box(p.bin_x[1], 0.0, p.bin_x[1] + wall, p.bin_wall_height);

        let r = p.particle_radius;
        let centres = lattice(p);
        let particle_mass = p.soil_bulk_density * (px1 - px0) * p.soil_thickness / (centres.len().max(1) as f64);
        let density = particle_mass / (std::f64::consts::PI * r * r);
        let mut particles = Vec::with_capacity(centres.len());
        for c in &centres {
            let h = bodies.insert(RigidBodyBuilder::dynamic().translation(v(c[0], c[1])).lock_rotations());
            colliders.insert_with_parent(
                ColliderBuilder::ball(r as f32).friction(friction).restitution(0.0).density(density as f32),
                h,
                &mut bodies,
            );
            particles.push(h);
        }

        let chain = kin.forward(q);
        let mut links = [RigidBodyHandle::invalid(); 3];
        let mut bucket_colliders = Vec::new();
        for i in 0..3 {
            let h = bodies
                .insert(RigidBodyBuilder::kinematic_position_based().pose(pose(chain.pivots[i], chain.angles[i])));
            let rad = LINK_RADII[i] as f32;
            if i < 2 {
                let l = kin.lengths[i];
                colliders.insert_with_parent(
                    ColliderBuilder::capsule_from_endpoints(v(0.0, 0.0), v(l, 0.0), rad).friction(friction),
                    h,
                    &mut bodies,
                );
            } else {
                let l3 = kin.lengths[2];
                for e in kin.shell.windows(2) {
                    let (a, b) = (v(l3 * e[0][0], l3 * e[0][1]), v(l3 * e[1][0], l3 * e[1][1]));
                    bucket_colliders.push(colliders.insert_with_parent(
                        ColliderBuilder::capsule_from_endpoints(a, b, rad).friction(friction),
                        h,
                        &mut bodies,
                    ));
                }
            }
            links[i] = h;
        }

        let mut world = Self {
            gravity: Vector::new(0.0, -9.81),
            integration,
            bodies,
            colliders,
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::default(),
            narrow_phase: NarrowPhase::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            pipeline: PhysicsPipeline::new(),
            particles,
            links,
            bucket_colliders,
            particle_mass,
            particle_radius: r,
        };
        let max_settle = (20.0 / integration.dt as f64) as usize;
        for _ in 0..max_settle {
            world.step_physics();
            if world.all_particles_asleep() {
                break;
            }
        }
        world
    }

    fn step_physics(&mut self) {
        self.pipeline.step(
            self.gravity,
            &self.integration,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    pub fn all_particles_asleep(&self) -> bool {
        self.particles.iter().all(|h| self.bodies[*h].is_sleeping())
    }

    /// Number of particles currently awake.
    pub fn num_awake(&self) -> usize {
        self.particles.iter().filter(|h| !self.bodies[**h].is_sleeping()).count()
    }

    /// Teleport the links to `chain` (at reset), without sweeping the soil.
    pub fn place_links(&mut self, chain: &ChainPose) {
        for i in 0..3 {
            let h = self.links[i];
            self.bodies[h].set_position(pose(chain.pivots[i], chain.angles[i]), false);
        }
    }

    /// Advance one control step while the links move from `q_from` to
    /// `q_to` (interpolated linearly in joint space over the substeps).
    ///
    /// Returns the mean force the soil exerted on the bucket over the step
    /// (N, per metre of machine width): the sum of the magnitudes of the
    /// contact impulses on the bucket's colliders over the substeps, divided
    /// by the control period. It is what resists digging ([`crate::excavation`]).
    pub fn advance(&mut self, kin: &Kinematics, q_from: [f64; 3], q_to: [f64; 3], substeps: usize) -> f64 {
        let mut impulse = 0.0f64;
        for s in 1..=substeps {
            let a = s as f64 / substeps as f64;
            let q = [0, 1, 2].map(|i| q_from[i] + a * (q_to[i] - q_from[i]));
            let chain = kin.forward(q);
            for i in 0..3 {
                let h = self.links[i];
                self.bodies[h].set_next_kinematic_position(pose(chain.pivots[i], chain.angles[i]));
            }
            self.step_physics();
            impulse += self.bucket_impulse();
        }
        impulse / (self.integration.dt as f64 * substeps as f64)
    }

    /// Sum of the contact impulse magnitudes on the bucket in the last
    /// physics step (N·s), summed in collider and contact-graph order.
    fn bucket_impulse(&self) -> f64 {
        let mut total = 0.0f64;
        for h in &self.bucket_colliders {
            for pair in self.narrow_phase.contact_pairs_with(*h) {
                total += pair.total_impulse_magnitude() as f64;
            }
        }
        total
    }

    /// Particle centres (m).
    pub fn particle_positions(&self) -> Vec<[f64; 2]> {
        self.particles
            .iter()
            .map(|h| {
                let t = self.bodies[*h].translation();
                [t.x as f64, t.y as f64]
            })
            .collect()
    }
}

/// The overhead depth camera reduced to a 2-D profile: the soil surface
/// height (m) at `num_columns` equal columns over `[x0, x1]`.
///
/// Each column casts three vertical rays, at its centre and ± a third of its
/// width, and reports the highest hit on a particle's disc; a column whose
/// rays all miss the soil reports `floor` (the pit floor). A ray at `x` hits
/// a disc of centre `(cx, cy)` and radius `r` at `cy + √(r² − (x − cx)²)`.
pub fn surface_profile(particles: &[[f64; 2]], r: f64, x0: f64, x1: f64, floor: f64, heights: &mut [f64]) {
    let n = heights.len();
    let w = (x1 - x0) / n as f64;
    heights.iter_mut().for_each(|h| *h = floor);
    for p in particles {
        // Columns whose rays can touch this disc.
        let lo = (((p[0] - r - x0) / w).floor().max(0.0)) as usize;
        let hi = (((p[0] + r - x0) / w).floor()) as isize;
        if hi < 0 {
            continue;
        }
        let hi = (hi as usize).min(n.saturating_sub(1));
        for (j, h) in heights.iter_mut().enumerate().take(hi + 1).skip(lo) {
            let xc = x0 + (j as f64 + 0.5) * w;
            for x in [xc - w / 3.0, xc, xc + w / 3.0] {
                let dx = x - p[0];
                let d2 = r * r - dx * dx;
                if d2 >= 0.0 {
                    let top = p[1] + crate::math::sqrt(d2);
                    if top > *h {
                        *h = top;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(
    clippy::disallowed_methods,
    reason = "test geometry checks, not numbers that must match wasm32: std math is fine here"
)]
mod tests {
    use super::*;

    #[test]
    fn profile_of_a_known_pile() {
        // A triangular pile of unit-spaced discs (r = 0.5) over [0, 5]: rows
        // of 5, 4, 3, 2, 1 discs, each row offset by half a spacing and
        // √3/2 higher. Columns of width 0.2 → 25 columns.
        let r = 0.5;
        let mut discs = Vec::new();
        for row in 0..5 {
            for i in 0..(5 - row) {
                discs.push([0.5 + i as f64 + 0.5 * row as f64, 0.5 + row as f64 * 0.75f64.sqrt()]);
            }
        }
        let mut h = [0.0; 25];
        surface_profile(&discs, r, 0.0, 5.0, -1.0, &mut h);
        // Column 12 (centre x = 2.5) is under the apex disc: the central ray
        // hits its top, y = 0.5 + 4·√3/2 + 0.5.
        let apex = 1.0 + 4.0 * 0.75f64.sqrt();
        assert!((h[12] - apex).abs() < 1e-12, "{}", h[12]);
        // Symmetric pile, symmetric profile.
        for j in 0..25 {
            assert!((h[j] - h[24 - j]).abs() < 1e-9, "column {j}: {} vs {}", h[j], h[24 - j]);
        }
        // Heights rise towards the apex (non-strictly, discs are bumpy): the
        // outermost column is the lowest and the envelope has slope ≈ √3.
        assert!(h[0] < h[6] && h[6] < h[12]);
        // Column 0 (rays at 0.033, 0.1, 0.167): highest hit on the first
        // disc of the bottom row at x = 1/6 + ... ; check against the formula.
        let x = 0.1 + 0.2 / 3.0;
        let want = 0.5 + (r * r - (x - 0.5) * (x - 0.5)).sqrt();
        assert!((h[0] - want).abs() < 1e-12, "{} vs {want}", h[0]);
        // An empty column reports the floor.
        let mut h2 = [0.0; 25];
        surface_profile(&[[2.5, 0.0]], 0.05, 0.0, 5.0, -1.0, &mut h2);
        assert_eq!(h2[0], -1.0);
        assert!((h2[12] - 0.05).abs() < 1e-12);
    }

    #[test]
    fn lattice_fills_the_pit_below_the_surface() {
        let p = ExcavationParams::default();
        let c = lattice(&p);
        assert!(c.len() > 100, "{}", c.len());
        let r = p.particle_radius;
        for a in &c {
            assert!(a[0] - r >= p.pit_extent()[0] && a[0] + r <= p.pit_extent()[1]);
            assert!(a[1] - r >= p.pit_floor() && a[1] + r <= p.soil_surface + 1e-9);
        }
        for i in 0..c.len() {
            for j in 0..i {
                let d = ((c[i][0] - c[j][0]).powi(2) + (c[i][1] - c[j][1]).powi(2)).sqrt();
                assert!(d >= 2.0 * r, "overlap {i} {j}");
            }
        }
    }
}
