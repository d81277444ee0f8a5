//! Tests of the excavation task that need the whole simulator.

use super::*;
use crate::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
use crate::disturbance::Disturbance;

fn demo_episode(which: usize, seed: u64) -> (f64, f64, usize) {
    let mut sc = scenario();
    let d = sc.demonstrators[which].as_mut();
    let tau = run_episode(
        EpisodeKind::Demonstration,
        sc.task.as_mut(),
        Some(d),
        None,
        &Disturbance::zero(3),
        EpisodeSeeds::collection(seed, 0, 0),
    );
    let ex = sc.task.as_any().downcast_ref::<Excavation>().unwrap();
    (tau.achievement(), ex.max_depth(), ex.num_particles())
}

#[test]
#[ignore = "diagnostic print-out"]
fn diag_demonstrators() {
    for seed in 0..6 {
        for which in 0..2 {
            println!("seed {seed} demo {which}: {:?}", demo_episode(which, seed));
        }
    }
}

/// Step-by-step trace of one demonstration (`DEMO=0|1 SEED=n`), a tuning aid.
#[test]
#[ignore = "diagnostic print-out"]
fn diag_trace() {
    let which: usize = std::env::var("DEMO")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let seed: u64 = std::env::var("SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let mut task = Excavation::new(ExcavationParams::default());
    let p = task.params.clone();
    let mut d = if which == 0 {
        ExcavationDemonstrator::optimal(&p)
    } else {
        ExcavationDemonstrator::sub_optimal(&p)
    };
    task.reset(seed);
    let mut obs = vec![0.0; OBS_DIM];
    task.observe(&mut obs);
    d.reset(seed + 1, &obs);
    let mut a = [0.0f32; 3];
    while !task.done() {
        task.observe(&mut obs);
        d.act(&obs, &mut a);
        task.step(&a);
        if task.t() % 10 == 0 {
            let tip = task.bucket_tip();
            let phi = task.chain_pose().angles[2].to_degrees();
            println!(
                "t {:3} idx {:2} tip ({:5.2},{:5.2}) phi {:6.1} q {:?} mass {:6.0} depth {:.2} awake {}",
                task.t(),
                d.index,
                tip[0],
                tip[1],
                phi,
                task.joint_angles()
                    .map(|v| (v.to_degrees() * 10.0).round() / 10.0),
                task.moved_mass(),
                task.max_depth(),
                task.world.num_awake()
            );
        }
    }
    println!(
        "plan {:?}",
        d.plan
            .iter()
            .map(|s| (s.tip, s.bucket_angle.to_degrees()))
            .collect::<Vec<_>>()
    );
}
