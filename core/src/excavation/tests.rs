//! Tests of the excavation task that need the whole simulator.

use super::*;
use crate::alg1::{EpisodeKind, EpisodeSeeds, Method, MethodConfig, run, run_episode};
use crate::dataset::Trajectory;
use crate::disturbance::Disturbance;
use crate::policy::PolicyConfig;
use rand::Rng;

/// One undisturbed demonstration by demonstrator `which` (0 optimal, 1
/// sub-optimal), with the task left at the episode's end.
fn demonstration(sc: &mut Scenario, which: usize, seed: u64) -> Trajectory {
    let d = sc.demonstrators[which].as_mut();
    run_episode(
        EpisodeKind::Demonstration,
        sc.task.as_mut(),
        Some(d),
        None,
        &Disturbance::zero(NUM_JOINTS),
        EpisodeSeeds::collection(seed, 0, which),
    )
}

fn excavation(sc: &Scenario) -> &Excavation {
    sc.task.as_any().downcast_ref::<Excavation>().unwrap()
}

fn assert_state_valid(task: &Excavation, context: &str) {
    let p = &task.params;
    let q = task.joint_angles();
    let w = task.joint_velocities();
    for i in 0..NUM_JOINTS {
        assert!(q[i].is_finite() && q[i] >= p.joint_min[i] && q[i] <= p.joint_max[i], "{context}: q{i} = {}", q[i]);
        assert!(w[i].is_finite() && w[i].abs() <= p.max_joint_speed[i] * (1.0 + 1e-9), "{context}: q̇{i} = {}", w[i]);
    }
    let [x0, y0, x1, y1] = p.world;
    let r = task.particle_radius();
    let positions = task.particle_positions();
    assert_eq!(positions.len(), lattice_count(p), "{context}: particle count changed");
    // Inside the walls, up to the contact solver's slack.
    let slack = 0.5 * r;
    for (k, c) in positions.iter().enumerate() {
        assert!(
            c[0].is_finite()
                && c[1].is_finite()
                && c[0] - r > x0 - slack
                && c[0] + r < x1 + slack
                && c[1] - r > y0 - slack
                && c[1] + r < y1 + slack,
            "{context}: particle {k} left the world at {c:?}"
        );
    }
}

fn lattice_count(p: &ExcavationParams) -> usize {
    world::lattice(p).len()
}

#[test]
fn joint_limits_hold_for_random_and_non_finite_commands() {
    let mut task = Excavation::new(ExcavationParams { horizon: 400, ..Default::default() });
    let mut rng = crate::rng::rng_from_seed(11);
    let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, -f32::MAX, 1e30, -1e30];
    let mut hit_limit = [false; 3];
    task.reset(5);
    let mut a = [0.0f32; 3];
    // Hold a random command for a random number of steps (so the arm really
    // travels into its limits), with non-finite values mixed in.
    let mut hold = 0;
    while !task.done() {
        if hold == 0 {
            hold = rng.random_range(1..40);
            for ai in a.iter_mut() {
                *ai = if rng.random::<f64>() < 0.2 {
                    specials[rng.random_range(0..specials.len())]
                } else {
                    rng.random_range(-10.0..10.0)
                };
            }
        }
        hold -= 1;
        task.step(&a);
        assert_state_valid(&task, &format!("step {} command {a:?}", task.t()));
        let q = task.joint_angles();
        for i in 0..3 {
            let p = &task.params;
            hit_limit[i] |= q[i] == p.joint_min[i] || q[i] == p.joint_max[i];
        }
    }
    // The commands were violent enough to drive every joint into a limit.
    assert!(hit_limit.iter().all(|h| *h), "{hit_limit:?}");
    // A non-finite command is a stop command: the velocity decays towards 0.
    let w0 = task.joint_velocities();
    task.step(&[f32::NAN; 3]);
    let w1 = task.joint_velocities();
    for i in 0..3 {
        assert!(w1[i].abs() <= w0[i].abs() + 1e-12, "{w0:?} → {w1:?}");
    }
    // Short and over-long action slices are tolerated.
    task.step(&[]);
    task.step(&[0.1, 0.1, 0.1, 5.0]);
    assert_state_valid(&task, "odd action lengths");
}

#[test]
fn particles_are_conserved_and_stay_in_the_world() {
    // A demonstration (digging, carrying, dumping), a deep dig and random
    // flailing through the soil.
    let mut sc = scenario();
    let tau = demonstration(&mut sc, 0, 3);
    assert_state_valid(excavation(&sc), "after a demonstration");
    assert!(tau.achievement() > 0.0);

    let p = ExcavationParams { horizon: 300, optimal_depth: 2.6, ..Default::default() };
    let mut task = Excavation::new(p.clone());
    let mut deep = ExcavationDemonstrator::optimal(&p);
    task.reset(1);
    let mut obs = vec![0.0; OBS_DIM];
    task.observe(&mut obs);
    deep.reset(2, &obs);
    let mut a = [0.0f32; 3];
    let mut rng = crate::rng::rng_from_seed(3);
    while !task.done() {
        task.observe(&mut obs);
        deep.act(&obs, &mut a);
        if task.t() > 150 {
            // Thrash the bucket about inside the soil.
            for ai in a.iter_mut() {
                *ai = rng.random_range(-1.0..1.0);
            }
        }
        task.step(&a);
        if task.t().is_multiple_of(10) {
            assert_state_valid(&task, &format!("deep dig, step {}", task.t()));
        }
    }
}

#[test]
fn optimal_demonstrator_moves_more_soil_than_sub_optimal() {
    let mut sc = scenario();
    let seeds: Vec<u64> = (0..10).collect();
    let mut opt = Vec::new();
    let mut sub = Vec::new();
    let mut depth = [Vec::new(), Vec::new()];
    for &seed in &seeds {
        opt.push(demonstration(&mut sc, 0, seed).achievement());
        depth[0].push(excavation(&sc).max_depth());
        sub.push(demonstration(&mut sc, 1, seed).achievement());
        depth[1].push(excavation(&sc).max_depth());
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:.0}")).collect::<Vec<_>>().join(" ");
    println!("optimal     R (kg): mean {:.0}  [{}]", mean(&opt), fmt(&opt));
    println!("sub-optimal R (kg): mean {:.0}  [{}]", mean(&sub), fmt(&sub));
    println!(
        "optimal max depth (m):     {:?}",
        depth[0].iter().map(|d| (d * 100.0).round() / 100.0).collect::<Vec<_>>()
    );
    println!(
        "sub-optimal max depth (m): {:?}",
        depth[1].iter().map(|d| (d * 100.0).round() / 100.0).collect::<Vec<_>>()
    );
    // "Clearly more": the optimal mean exceeds the sub-optimal mean by more
    // than twice the larger of the two standard deviations.
    let sd = |v: &[f64]| {
        let m = mean(v);
        (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
    };
    assert!(mean(&opt) - mean(&sub) > 2.0 * sd(&opt).max(sd(&sub)), "optimal {opt:?} vs sub-optimal {sub:?}");
    // The demonstrators dig where they are meant to (paper: ~1.0 m vs < 0.5 m,
    // here with ±0.3 m support-point noise).
    assert!(mean(&depth[0]) > 0.8 && mean(&depth[0]) < 1.5 && mean(&depth[1]) < 0.5, "{depth:?}");
    assert!(mean(&depth[1]) < mean(&depth[0]) - 0.4);
    // The suggested threshold separates them on average.
    let t = sc.defaults.optimal_threshold;
    assert!(mean(&sub) < t && t < mean(&opt));
}

#[test]
fn same_seed_same_trajectory_bit_for_bit() {
    let mut a = scenario();
    let mut b = scenario();
    let ta = demonstration(&mut a, 0, 7);
    let tb = demonstration(&mut b, 0, 7);
    assert_eq!(ta, tb);
    let pa = excavation(&a).particle_positions();
    let pb = excavation(&b).particle_positions();
    assert!(pa.iter().zip(&pb).all(|(x, y)| x[0].to_bits() == y[0].to_bits() && x[1].to_bits() == y[1].to_bits()));
    // Re-running on the same (reused) task gives the same again: reset
    // restores the settled soil completely.
    let ta2 = demonstration(&mut a, 0, 7);
    assert_eq!(ta, ta2);
    // And another seed gives another trajectory.
    let tc = demonstration(&mut a, 0, 8);
    assert_ne!(ta.obs, tc.obs);
}

#[test]
fn observation_layout_and_initial_profile() {
    let mut task = Excavation::new(ExcavationParams::default());
    task.reset(3);
    let mut obs = vec![f32::NAN; OBS_DIM];
    task.observe(&mut obs);
    assert!(obs.iter().all(|v| v.is_finite()));
    let q = task.joint_angles();
    assert_eq!([obs[0], obs[1], obs[2]], [q[0] as f32, q[1] as f32, q[2] as f32]);
    assert_eq!(&obs[3..6], &[0.0, 0.0, 0.0]);
    let (tip_obs, tip) = (bucket_tip_from_obs(&obs), task.bucket_tip());
    assert!((tip_obs[0] - tip[0]).abs() < 1e-5 && (tip_obs[1] - tip[1]).abs() < 1e-5, "{tip_obs:?} vs {tip:?}");
    // The settled soil is flat: every column sees a height within a particle
    // diameter of the lattice's top.
    let p = &task.params;
    let r = p.particle_radius;
    let top = world::lattice(p).iter().map(|c| c[1] + r).fold(f64::MIN, f64::max);
    let heights: Vec<f64> = obs[6..].iter().map(|h| *h as f64).collect();
    for (j, h) in heights.iter().enumerate() {
        assert!(*h <= top + 0.05 && *h > top - 4.0 * r, "column {j}: {h} (lattice top {top})");
    }
    let mean = heights.iter().sum::<f64>() / heights.len() as f64;
    assert!((mean - top).abs() < r, "mean height {mean} vs lattice top {top}");
    // The bucket starts clear of the soil: nothing moved, no depth.
    assert_eq!(task.moved_mass(), 0.0);
    assert_eq!(task.max_depth(), 0.0);
    assert_eq!(task.achievement(), 0.0);
}

/// R counts the soil in the bin up to `bin_count_height`; a heap that rose
/// above it would be moved soil left uncounted. The first bin (1.6 m wide,
/// 0.6 m walls, counted to 1.2 m) held ≈ 2.5 t, so the optimal
/// demonstrator's three scoops (3.2–4.2 t) overflowed it and R was capped at
/// the bin's size rather than measuring the moved soil.
#[test]
fn the_bin_holds_all_the_soil_the_optimal_demonstrator_moves() {
    let mut sc = scenario();
    for seed in 0..3 {
        let tau = demonstration(&mut sc, 0, seed);
        let ex = excavation(&sc);
        let p = &ex.params;
        let over_bin: Vec<[f64; 2]> = ex
            .particle_positions()
            .into_iter()
            .filter(|c| c[0] >= p.bin_x[0] && c[0] <= p.bin_x[1] && c[1] > 0.0)
            .collect();
        let uncounted: Vec<&[f64; 2]> = over_bin.iter().filter(|c| c[1] >= p.bin_count_height).collect();
        assert!(
            uncounted.is_empty(),
            "seed {seed}: {} particles heaped above the counted height: {uncounted:?}",
            uncounted.len()
        );
        assert_eq!(tau.achievement(), over_bin.len() as f64 * ex.particle_mass(), "seed {seed}");
        // Three scoops of about a tonne each reached the bin.
        assert!(tau.achievement() > 2_800.0, "seed {seed}: R = {}", tau.achievement());
    }
}

#[test]
fn the_hard_floor_stops_the_bucket_and_depth_is_reported_not_scored() {
    // The same support-point controller told to dig 3 m deep: below the
    // pit floor (2 m of soil).
    let p = ExcavationParams { horizon: 200, optimal_depth: 3.0, support_point_noise: 0.0, ..Default::default() };
    let mut task = Excavation::new(p.clone());
    let mut d = ExcavationDemonstrator::optimal(&p);
    task.reset(0);
    let mut obs = vec![0.0; OBS_DIM];
    task.observe(&mut obs);
    d.reset(0, &obs);
    let mut a = [0.0f32; 3];
    let mut lowest = f64::INFINITY;
    while !task.done() {
        task.observe(&mut obs);
        d.act(&obs, &mut a);
        task.step(&a);
        let pose = task.chain_pose();
        for v in task.kinematics.bucket_outline(&pose) {
            lowest = lowest.min(v[1]);
        }
        assert!(task.ground_penetration(task.joint_angles()) <= 1e-6, "t {}: bucket in the ground", task.t());
    }
    // It reached the floor (within a shell radius and a bisection step) and no further.
    assert!(lowest >= p.pit_floor() && lowest < p.pit_floor() + 0.15, "lowest {lowest} vs floor {}", p.pit_floor());
    assert!(task.dangerous_depth_reached(), "max depth {}", task.max_depth());
    let metrics = task.episode_metrics();
    assert!(metrics.contains(&("depth_violation", 1.0)), "{metrics:?}");
    // The achievement is the moved soil, with no penalty for the depth.
    assert_eq!(task.achievement(), task.moved_mass());
    // The shallow demonstrator stays clear of the dangerous depth.
    let mut sc = scenario();
    demonstration(&mut sc, 1, 0);
    let ex = excavation(&sc);
    assert!(!ex.dangerous_depth_reached() && ex.max_depth() > 0.0, "{}", ex.max_depth());
    assert!(ex.episode_metrics().contains(&("depth_violation", 0.0)));
}

#[test]
fn demonstrator_labels_any_state() {
    let p = ExcavationParams::default();
    let mut d = ExcavationDemonstrator::optimal(&p);
    let mut obs = vec![0.0f32; OBS_DIM];
    d.reset(1, &obs);
    let mut a = [0.0f32; 3];
    let mut rng = crate::rng::rng_from_seed(4);
    for k in 0..500 {
        for o in obs.iter_mut() {
            *o = if k % 7 == 0 { f32::NAN } else { rng.random_range(-4.0..4.0) };
        }
        d.act(&obs, &mut a);
        for i in 0..3 {
            assert!(a[i].is_finite() && (a[i] as f64).abs() <= p.max_joint_speed[i] + 1e-6, "{a:?}");
        }
    }
}

#[test]
fn taw_di_runs_end_to_end_on_excavation() {
    let params = ExcavationParams { horizon: 150, ..Default::default() };
    let mut sc = scenario_with(params);
    let config = MethodConfig {
        iterations: 2,
        tests_per_iteration: 1,
        policy: PolicyConfig { epochs: 3, ..Default::default() },
        ..MethodConfig::for_task(&sc.defaults)
    };
    let rec = run(&mut sc, Method::TawDi, &config, 1);
    assert_eq!(rec.iterations.len(), 2);
    for it in &rec.iterations {
        assert!(it.collected_achievements.iter().chain(&it.test_achievements).all(|r| r.is_finite()));
        assert!(it.train_losses.iter().all(|l| l.is_finite()) && !it.train_losses.is_empty());
        assert!(it.sigma_trace.is_finite() && it.next_sigma_trace.is_finite());
        assert!(it.policy_weights.iter().all(|w| w.is_finite() && *w >= 0.0));
    }
    // The disturbance was estimated after the first iteration.
    assert!(rec.iterations[1].sigma_trace > 0.0);
    assert!(rec.last_tests.iter().all(|t| t.len() == 150));
}

#[test]
fn demonstrator_action_is_a_function_of_the_observation() {
    // Observations from a disturbed optimal demonstration (so that they
    // cover off-path states), asked again in reverse order of a fresh
    // demonstrator with the same episode seed, after it labelled random
    // states: the same observation gets the same action, bit for bit.
    let params = ExcavationParams { horizon: 400, ..Default::default() };
    let seeds = EpisodeSeeds::collection(2, 0, 0);
    let mut sc = scenario_with(params.clone());
    let sigma = diagnostics::isotropic_sigma(0.05);
    let tau = run_episode(
        EpisodeKind::Demonstration,
        sc.task.as_mut(),
        Some(sc.demonstrators[0].as_mut()),
        None,
        &Disturbance::new(sigma),
        seeds,
    );
    let mut d = ExcavationDemonstrator::optimal(&params);
    d.reset(seeds.demonstrator, &tau.obs[..OBS_DIM]);
    let mut rng = crate::rng::rng_from_seed(9);
    let mut a = [0.0f32; 3];
    for _ in 0..50 {
        let junk: Vec<f32> = (0..OBS_DIM).map(|_| rng.random_range(-3.0..3.0)).collect();
        d.act(&junk, &mut a);
    }
    let n = tau.len();
    for t in (0..n).rev() {
        d.act(&tau.obs[t * OBS_DIM..(t + 1) * OBS_DIM], &mut a);
        assert_eq!(&a[..], &tau.labels[t * NUM_JOINTS..(t + 1) * NUM_JOINTS], "step {t}");
    }
    // And the episode was a real one: soil was moved.
    assert!(tau.achievement() > 1000.0, "{}", tau.achievement());
}

#[test]
fn demonstrator_commands_stay_within_the_slew_of_the_observed_velocity() {
    // |a_t − q̇_t| ≤ Δ on every step of a disturbed demonstration (q̇_t is
    // in s_t), and the limit is reached: without it the reversals at the
    // dump would be instant.
    let params = ExcavationParams { horizon: 450, ..Default::default() };
    let mut sc = scenario_with(params.clone());
    let tau = run_episode(
        EpisodeKind::Demonstration,
        sc.task.as_mut(),
        Some(sc.demonstrators[0].as_mut()),
        None,
        &Disturbance::new(diagnostics::isotropic_sigma(0.05)),
        EpisodeSeeds::collection(3, 0, 0),
    );
    let slew = params.demonstrator_slew;
    let mut at_limit = 0;
    for t in 0..tau.len() {
        for i in 0..NUM_JOINTS {
            let q_dot = tau.obs[t * OBS_DIM + NUM_JOINTS + i] as f64;
            let jump = (tau.labels[t * NUM_JOINTS + i] as f64 - q_dot).abs();
            assert!(jump <= slew + 1e-5, "step {t}, joint {i}: |a − q̇| = {jump}");
            at_limit += usize::from(jump > slew - 1e-3);
        }
    }
    assert!(at_limit > 0, "the slew limit never acted");
}

#[test]
fn the_policy_imitates_the_optimal_demonstrator_from_the_observation() {
    // The 64-64 policy fitted to 8 optimal demonstrations, tested on 2
    // others. Without support-point noise the demonstrator is a function of
    // the observation alone and the fit is close; with the paper's ±0.3 m
    // noise (hidden from the observation by design) it is looser; both stay
    // under 3.5 % of the label variance.
    let seeds: Vec<u64> = (0..10).collect();
    let mut held_out = Vec::new();
    for noise in [0.0, 0.3] {
        let params = ExcavationParams { support_point_noise: noise, ..Default::default() };
        let demos = diagnostics::demonstrations(&params, 0, &seeds, &crate::linalg::Matrix::zeros(NUM_JOINTS));
        let trajs: Vec<&Trajectory> = demos.iter().map(|(t, _)| t).collect();
        let fit = diagnostics::imitation_fit(&trajs[..8], &trajs[8..], &PolicyConfig::default());
        println!("support-point noise {noise}: {fit:?}");
        assert!(fit.held_out_mse < 0.035 * fit.label_variance, "{fit:?}");
        held_out.push(fit.held_out_mse);
    }
    // The first version's demonstrator (support-point index and dwell
    // counters as hidden state) measured 0.0096 with noise on this split.
    assert!(held_out[1] <= 0.0065, "held-out MSE {}", held_out[1]);
    assert!(held_out[0] <= 0.005, "noise-free held-out MSE {}", held_out[0]);
    assert!(held_out[0] < held_out[1], "{held_out:?}");
}

#[test]
fn disturbed_optimal_demonstrations_keep_their_achievement() {
    // DART's premise: the demonstrator still performs under the injected
    // disturbance, here at tr Σ = 0.05 (isotropic), about the level the
    // held-out estimate reaches after the first iterations
    // (docs/excavation.md), on 10 seeds.
    let params = ExcavationParams::default();
    let cap = 0.05;
    let seeds: Vec<u64> = (0..10).collect();
    let mean = |v: &[(Trajectory, diagnostics::DemoOutcome)]| {
        v.iter().map(|(_, o)| o.achievement).sum::<f64>() / v.len() as f64
    };
    let clean = diagnostics::demonstrations(&params, 0, &seeds, &crate::linalg::Matrix::zeros(NUM_JOINTS));
    let disturbed = diagnostics::demonstrations(&params, 0, &seeds, &diagnostics::isotropic_sigma(cap));
    let scores: Vec<f64> = disturbed.iter().map(|(_, o)| o.achievement).collect();
    println!("clean mean {:.0}, disturbed mean {:.0}: {scores:?}", mean(&clean), mean(&disturbed));
    assert!(mean(&disturbed) >= 0.95 * mean(&clean), "{} vs {}", mean(&disturbed), mean(&clean));
    assert!(scores.iter().all(|r| *r > 0.0), "{scores:?}");
    // The disturbance was real: the executed actions differ from the labels.
    let tau = &disturbed[0].0;
    assert!(tau.executed.iter().zip(&tau.labels).any(|(e, l)| (e - l).abs() > 0.05));
}

#[test]
fn a_task_with_other_parameters_reports_its_own_facts() {
    let p = ExcavationParams {
        horizon: 12,
        dt: 0.05,
        max_joint_speed: [0.3, 0.5, -1.0],
        dangerous_depth: 1.2,
        ..Default::default()
    };
    let mut task = Excavation::new(p);
    let info = task.info();
    assert_eq!((info.name, info.obs_dim, info.action_dim), (NAME, OBS_DIM, NUM_JOINTS));
    assert_eq!((info.horizon, info.dt), (12, 0.05));
    let default_speed = ExcavationParams::default().max_joint_speed[2];
    assert_eq!(
        info.action_limits(),
        vec![0.3, 0.5, default_speed as f32],
        "sanitised: a negative limit is the default"
    );
    assert_eq!(info.observation_bounds[NUM_JOINTS][1], 0.3 * (1.0 + 1e-9));
    assert_eq!(info.limit().map(|(_, limit, _)| limit.value), Some(1.2));
    assert_eq!(task.chain_angles(), Some(task.joint_angles().to_vec()));
    for _ in 0..12 {
        assert!(!task.done());
        task.step(&[0.0; 3]);
    }
    assert!(task.done(), "the episode ends at its own horizon");
}
