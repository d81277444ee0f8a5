//! Tuning aid: BC on N optimal demonstrations (optionally disturbed), then
//! a traced test rollout of the learned policy with the demonstrator's
//! label at each state. `cargo run --release -p tawdi --example excavation_rollout [n] [trace] [test_seed]`
use tawdi::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
use tawdi::disturbance::Disturbance;
use tawdi::excavation::diagnostics::{demonstrations, isotropic_sigma};
use tawdi::excavation::{Excavation, ExcavationDemonstrator, ExcavationParams, OBS_DIM};
use tawdi::policy::{PolicyConfig, TrainingData, train};
use tawdi::task::{Demonstrator, Task};

fn main() {
    let arg = |i: usize| std::env::args().nth(i).and_then(|a| a.parse::<f64>().ok());
    let n = arg(1).unwrap_or(10.0) as u64;
    let tr = arg(2).unwrap_or(0.0);
    let test_seed = arg(3).unwrap_or(100.0) as u64;
    let params = ExcavationParams::default();
    let seeds: Vec<u64> = (0..n).collect();
    let demos = demonstrations(&params, 0, &seeds, &isotropic_sigma(tr));
    let mut data = TrainingData::new(OBS_DIM, 3);
    for (t, _) in &demos {
        data.obs.extend_from_slice(&t.obs);
        data.labels.extend_from_slice(&t.labels);
    }
    let (policy, losses) = train(&PolicyConfig::default(), data, 0).unwrap();
    println!("final loss {:.5}", losses.last().unwrap());
    let mut total = 0.0;
    for s in 0..5u64 {
        let mut task = Excavation::new(params.clone());
        let tau = run_episode(
            EpisodeKind::Test,
            &mut task,
            None,
            Some(&policy),
            &Disturbance::zero(3),
            EpisodeSeeds::test(test_seed + s, 0, 0),
        );
        println!("test {s}: R {:.0} deepest {:.2}", tau.achievement(), task.max_depth());
        total += tau.achievement();
    }
    println!("mean test R {:.0}", total / 5.0);
    // Traced rollout with the demonstrator's labels.
    let mut task = Excavation::new(params.clone());
    let mut d = ExcavationDemonstrator::optimal(&params);
    let seeds = EpisodeSeeds::test(test_seed, 0, 0);
    task.reset(seeds.task);
    let mut obs = vec![0.0f32; OBS_DIM];
    task.observe(&mut obs);
    d.reset(seeds.demonstrator, &obs);
    let mut a = [0.0f32; 3];
    let mut l = [0.0f32; 3];
    for t in 0..600 {
        task.observe(&mut obs);
        policy.act(&obs, &mut a);
        d.act(&obs, &mut l);
        if t % 10 == 0 {
            let pose = task.chain_pose();
            let pr = d.progress(&obs);
            println!(
                "t {t:3} tip ({:.2},{:.2}) φ {:4.0}° strip {} along {:.2} off {:.2} π {:?} aD {:?} m {:.0}",
                pose.tip[0],
                pose.tip[1],
                pose.angles[2].to_degrees(),
                pr.next_strip,
                pr.along,
                pr.off_path,
                a.map(|v| (v * 100.0).round() / 100.0),
                l.map(|v| (v * 100.0).round() / 100.0),
                task.moved_mass()
            );
        }
        task.step(&a);
    }
}
