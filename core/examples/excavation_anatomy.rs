//! Where a learned excavation policy loses soil against the optimal
//! demonstrator: train a method with the task's protocol, then run the final
//! policy's test episodes with the optimal demonstrator labelling every state
//! it visits (as DAgger would), and print, per episode, the moved soil, each
//! dump (when soil entered the bin and how much), the deepest cut, and the
//! label error ‖π(s) − a^D(s)‖² along the episode in 60-step windows. The
//! optimal demonstrator's own episodes on the same test seeds are printed
//! alongside.
//!
//! The longest still spell (every joint slower than 0.05 rad/s) is printed
//! with where the bucket tip sat during it: a policy that stalls shows it.
//! `TRACE=1` prints every 20th step (tip, joints, action, label, bin mass).
//!
//! `cargo run --release -p tawdi --example excavation_anatomy [method] [seeds] [K] [tests] [first seed]`
//! (default `DART* 3 10 10 0`); `EXCAVATION_PARAMS` (JSON) changes the task.
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_types,
    reason = "a program around the core, not the core: it times, reads the environment and writes files (core/clippy.toml)"
)]
use tawdi::alg1::{Episode, EpisodeKind, EpisodeSeeds, Method, MethodConfig, run};
use tawdi::disturbance::Disturbance;
use tawdi::excavation::{self, ExcavationParams};
use tawdi::policy::Policy;
use tawdi::task::Scenario;

/// Soil entering the bin, grouped into dumps: increases of the bin's mass
/// less than `gap` steps apart belong to one dump. `(first step, kg)`.
fn dumps(mass: &[f64], gap: usize) -> Vec<(usize, f64)> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    let mut last_rise = None;
    for t in 1..mass.len() {
        let dm = mass[t] - mass[t - 1];
        if dm.abs() < 1e-9 {
            continue;
        }
        match (last_rise, out.last_mut()) {
            (Some(l), Some(d)) if t - l <= gap => d.1 += dm,
            _ => out.push((t, dm)),
        }
        last_rise = Some(t);
    }
    out
}

/// One episode: moved soil per step, label error per step, deepest cut.
/// What [`episode`] measures.
struct Measured {
    /// The bin's mass after each step (kg).
    mass: Vec<f64>,
    /// ‖π(s) − a^D(s)‖² per step (zero for the demonstrator's own episode).
    err: Vec<f64>,
    deepest: f64,
    r: f64,
    /// The longest still spell: (first step, length, tip position there).
    still: (usize, usize, [f64; 2]),
}

fn episode(sc: &mut Scenario, policy: Option<&Policy>, seeds: EpisodeSeeds) -> Measured {
    let zero = Disturbance::zero(sc.task.info().action_dim);
    let kind = if policy.is_some() { EpisodeKind::LearnerLabelled } else { EpisodeKind::Demonstration };
    let task = sc.task.as_mut();
    let d = sc.demonstrators[0].as_mut();
    let mut ep = Episode::start(kind, task, Some(&mut *d), seeds, &zero.sigma);
    let mut mass = vec![task.payload_mass().unwrap_or(0.0)];
    while !ep.step(task, Some(&mut *d), policy, &zero) {
        mass.push(task.payload_mass().unwrap_or(0.0));
    }
    mass.push(task.payload_mass().unwrap_or(0.0));
    let tau = ep.finish(task);
    let err: Vec<f64> = (0..tau.len())
        .map(|t| tau.label_at(t).iter().zip(tau.executed_at(t)).map(|(a, b)| f64::from(a - b).powi(2)).sum())
        .collect();
    let deepest = tau.footer.extra.get("deepest_cut_m").and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
    let (mut still, mut run) = ((0, 0, [0.0; 2]), 0usize);
    for t in 0..tau.len() {
        let o = tau.obs_at(t);
        if o[3..6].iter().all(|v| v.abs() < 0.05) {
            run += 1;
            if run > still.1 {
                still = (t + 1 - run, run, excavation::bucket_tip_from_obs(o));
            }
        } else {
            run = 0;
        }
    }
    if std::env::var_os("TRACE").is_some() {
        for t in (0..tau.len()).step_by(20) {
            let (o, x, l) = (tau.obs_at(t), tau.executed_at(t), tau.label_at(t));
            let tip = excavation::bucket_tip_from_obs(o);
            println!(
                "    t {t:3} tip ({:5.2}, {:5.2}) q [{:5.2} {:5.2} {:5.2}] a [{:5.2} {:5.2} {:5.2}] a^D [{:5.2} {:5.2} {:5.2}] bin {:4.0} kg",
                tip[0], tip[1], o[0], o[1], o[2], x[0], x[1], x[2], l[0], l[1], l[2], mass[t]
            );
        }
    }
    Measured { mass, err, deepest, r: tau.achievement(), still }
}

fn describe(label: &str, m: &Measured) {
    let Measured { mass, err, deepest: depth, r, still } = m;
    let ds: Vec<String> = dumps(mass, 15).iter().map(|(t, m)| format!("t{t}:{m:.0}")).collect();
    let windows: Vec<String> =
        err.chunks(60).map(|w| format!("{:.3}", w.iter().sum::<f64>() / w.len().max(1) as f64)).collect();
    println!(
        "  {label:8} R {r:6.0} kg  deepest {depth:4.2} m  still {} steps from t{} at tip ({:.2}, {:.2})  dumps [{}]  label error/60 steps [{}]",
        still.1,
        still.0,
        still.2[0],
        still.2[1],
        ds.join(" "),
        windows.join(" ")
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let method = args.first().and_then(|m| Method::from_name(m)).unwrap_or(Method::DartStar);
    let seeds: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(3);
    let k: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(10);
    let tests: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(10);
    let first: u64 = args.get(4).and_then(|a| a.parse().ok()).unwrap_or(0);
    let params =
        ExcavationParams::from_override(std::env::var("EXCAVATION_PARAMS").ok().as_deref()).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        });
    let mut sc = excavation::scenario_with(params);
    let config = MethodConfig { iterations: k, ..MethodConfig::for_task(&sc.defaults) };
    println!("method {} K = {k}, {tests} tests per seed", method.name());
    for seed in first..first + seeds {
        let rec = run(&mut sc, method, &config, seed);
        let policy = rec.policy.expect("a trained policy");
        println!("seed {seed}:");
        for j in 0..tests {
            let s = EpisodeSeeds::test(seed, k - 1, j);
            describe(&format!("test {j}"), &episode(&mut sc, Some(&policy), s));
            describe("optimal", &episode(&mut sc, None, s));
        }
    }
}
