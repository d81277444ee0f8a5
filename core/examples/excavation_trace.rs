//! Tuning aid: one demonstration step by step (tip, bucket angle, the
//! demonstrator's reading of the observation, action, soil force, moved soil,
//! depth). `cargo run --release -p tawdi --example excavation_trace [seed] [0 optimal | 1 sub-optimal]
//! [every n steps] [F₀ in N/m] [tr Σ]`; `PLAN=1` prints the episode's support points.
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_types,
    reason = "a program around the core, not the core: it times, reads the environment and writes files (core/clippy.toml)"
)]
use tawdi::excavation::{Excavation, ExcavationDemonstrator, ExcavationParams, OBS_DIM};
use tawdi::task::{Demonstrator, Task};
fn main() {
    let seed: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(0);
    let which: usize = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(0);
    let every: usize = std::env::args().nth(3).and_then(|a| a.parse().ok()).unwrap_or(10);
    let mut p = ExcavationParams::default();
    if let Some(f) = std::env::args().nth(4).and_then(|a| a.parse().ok()) {
        p.digging_force_reference = f;
    }
    let mut task = Excavation::new(p.clone());
    let mut d = if which == 0 { ExcavationDemonstrator::optimal(&p) } else { ExcavationDemonstrator::sub_optimal(&p) };
    let seeds = tawdi::alg1::EpisodeSeeds::collection(seed, 0, which);
    task.reset(seeds.task);
    let mut obs = vec![0.0f32; OBS_DIM];
    task.observe(&mut obs);
    d.reset(seeds.demonstrator, &obs);
    let tr: f64 = std::env::args().nth(5).and_then(|a| a.parse().ok()).unwrap_or(0.0);
    let dist = tawdi::disturbance::Disturbance::new(tawdi::excavation::diagnostics::isotropic_sigma(tr));
    let mut noise_rng = tawdi::rng::rng_from_seed(seeds.noise);
    let mut eps = [0.0f64; 3];
    let mut a = [0.0f32; 3];
    if std::env::var_os("PLAN").is_some() {
        for (i, sp) in d.plan.iter().enumerate() {
            println!("plan {i}: ({:.2},{:.2}) {:.0}°", sp.tip[0], sp.tip[1], sp.bucket_angle.to_degrees());
        }
    }
    for t in 0..600 {
        task.observe(&mut obs);
        d.act(&obs, &mut a);
        if t % every == 0 {
            let pr = d.progress(&obs);
            let pose = task.chain_pose();
            let qs = d.target_joints(&obs);
            println!(
                "   q {:?} q* {:?}",
                task.joint_angles().map(|v| (v * 100.0).round() / 100.0),
                qs.map(|v| (v * 100.0).round() / 100.0)
            );
            println!(
                "t {t:3} tip ({:.2},{:.2}) φ {:.0}° strip {} leg0 ({:.2},{:.2}) len {} along {:.2} off {:.2} a {:?} F {:.0} m {:.0} d {:.2}",
                pose.tip[0],
                pose.tip[1],
                pose.angles[2].to_degrees(),
                pr.next_strip,
                pr.leg[0].tip[0],
                pr.leg[0].tip[1],
                pr.leg.len(),
                pr.along,
                pr.off_path,
                a,
                task.digging_force(),
                task.moved_mass(),
                task.max_depth()
            );
        }
        dist.sample(&mut noise_rng, &mut eps);
        let ex = [a[0] + eps[0] as f32, a[1] + eps[1] as f32, a[2] + eps[2] as f32];
        task.step(&ex);
    }
    println!("R {:.0}", task.achievement());
}
