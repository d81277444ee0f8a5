//! Speed of the excavation simulator, and of one whole TAW-DI run on it.
//!
//! ```text
//! cargo bench -p tawdi --bench excavation                 # the numbers
//! cargo bench -p tawdi --bench excavation -- sanity [K] [seeds] [TAW-DI,DARTo,...]
//! EXCAVATION_PARAMS='{"particle_radius": 0.1}' cargo bench ... -- sanity
//! cargo bench -p tawdi --bench excavation -- steps [repeats]   # on-CPU cost per control step only
//! cargo bench -p tawdi --bench excavation -- awake [seeds]      # step cost by the number of awake particles
//! cargo bench -p tawdi --bench excavation -- repeat [runs] [seed] # one TAW-DI run repeated: the host's noise
//! ```
//!
//! Prints (medians of several repeats): control steps per second of a
//! demonstration episode, milliseconds per control step and per physics step,
//! the real-time factor (simulated seconds per wall-clock second), the cost
//! of building and resetting the site, and the wall time of one TAW-DI run
//! with the task's protocol (K = 10, E = 2, 10 tests per iteration, default
//! `PolicyConfig`). `sanity` instead runs TAW-DI and DART° for a few seeds
//! and prints the achievements per iteration (a check that learning works).
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_types,
    reason = "a program around the core, not the core: it times, reads the environment and writes files (core/clippy.toml)"
)]

use std::time::Instant;

use tawdi::alg1::{EpisodeKind, EpisodeSeeds, Method, MethodConfig, run, run_episode};
use tawdi::disturbance::Disturbance;
use tawdi::excavation::{self, Excavation, ExcavationParams};
use tawdi::stats::summarize;
use tawdi::task::Task;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

fn speed() {
    let params = ExcavationParams::default();
    println!(
        "excavation: {} control steps of {} s, {} physics substeps, {} solver iterations",
        params.horizon, params.dt, params.physics_substeps, params.solver_iterations
    );

    let t0 = Instant::now();
    let mut sc = excavation::scenario();
    let build = t0.elapsed().as_secs_f64();
    let ex = sc.task.as_any().downcast_ref::<Excavation>().unwrap();
    println!(
        "particles: {} of radius {} m, {:.1} kg each",
        ex.num_particles(),
        ex.particle_radius(),
        ex.particle_mass()
    );
    println!("build + settle the site: {:.1} ms", build * 1e3);

    let mut resets = Vec::new();
    for s in 0..20 {
        let t = Instant::now();
        sc.task.reset(s);
        resets.push(t.elapsed().as_secs_f64());
    }
    println!("reset (clone of the settled site): {:.3} ms (median of 20)", median(resets) * 1e3);

    let repeats = 7;
    for (which, label) in [(0, "optimal"), (1, "sub-optimal")] {
        let mut per_step = Vec::new();
        let mut achieved = 0.0;
        for r in 0..repeats {
            let d = sc.demonstrators[which].as_mut();
            let t = Instant::now();
            let tau = run_episode(
                EpisodeKind::Demonstration,
                sc.task.as_mut(),
                Some(d),
                None,
                &Disturbance::zero(3),
                EpisodeSeeds::collection(r as u64 % 2, 0, which),
            );
            per_step.push(t.elapsed().as_secs_f64() / tau.len() as f64);
            achieved = tau.achievement();
        }
        let step = median(per_step);
        let dt = params.dt;
        println!(
            "{label} demonstration: {:.0} control steps/s, {:.3} ms/control step, {:.3} ms/physics step, real-time factor {:.0}x (last R = {achieved:.0} kg)",
            1.0 / step,
            step * 1e3,
            step * 1e3 / params.physics_substeps as f64,
            dt / step
        );
    }

    // Random-ish flailing keeps every particle awake: the worst case.
    let mut task = Excavation::new(params.clone());
    let mut per_step = Vec::new();
    for r in 0..3u64 {
        task.reset(r);
        let t = Instant::now();
        let mut k = 0u64;
        while !task.done() {
            k += 1;
            let a = [((k / 37) % 3) as f32 - 1.0, ((k / 23) % 3) as f32 - 1.0, ((k / 11) % 3) as f32 - 1.0];
            task.step(&a);
        }
        per_step.push(t.elapsed().as_secs_f64() / task.info().horizon as f64);
    }
    let step = median(per_step);
    println!("bang-bang flailing: {:.3} ms/control step, real-time factor {:.0}x", step * 1e3, params.dt / step);

    let mut sc = excavation::scenario();
    let config = MethodConfig::for_task(&sc.defaults);
    let t = Instant::now();
    let rec = run(&mut sc, Method::TawDi, &config, 0);
    let wall = t.elapsed().as_secs_f64();
    let last = rec.iterations.last().unwrap();
    println!(
        "one TAW-DI run (K = {}, E = {}, {} tests/iteration, {} epochs): {:.1} s wall; final test R = {:?} kg",
        config.iterations,
        config.episodes_per_iteration,
        config.tests_per_iteration,
        config.policy.epochs,
        wall,
        last.test_achievements.iter().map(|r| r.round()).collect::<Vec<_>>()
    );
}

/// The calling thread's on-CPU time in seconds (Linux), if available: on a
/// shared machine the figure other processes disturb least.
fn cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// On-CPU milliseconds per control step (median of `repeats`) of an
/// optimal and a sub-optimal demonstration and of bang-bang flailing, and a
/// checksum of the final states (equal checksums: the same simulation).
fn steps(repeats: usize) {
    let params = params_from_env();
    let mut sc = excavation::scenario_with(params.clone());
    let mut checksum = 0u64;
    let mut mix = |x: f64| checksum = (checksum ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
    for (which, label) in [(0, "optimal"), (1, "sub-optimal")] {
        let mut per_step = Vec::new();
        for r in 0..repeats {
            let d = sc.demonstrators[which].as_mut();
            let c0 = cpu_time().unwrap_or(f64::NAN);
            let tau = run_episode(
                EpisodeKind::Demonstration,
                sc.task.as_mut(),
                Some(d),
                None,
                &Disturbance::zero(3),
                EpisodeSeeds::collection(r as u64, 0, which),
            );
            per_step.push((cpu_time().unwrap_or(f64::NAN) - c0) / tau.len() as f64);
            mix(tau.achievement());
        }
        println!("steps: {label} demonstration {:.4} ms/control step on-CPU", median(per_step) * 1e3);
    }
    let mut task = Excavation::new(params);
    let mut per_step = Vec::new();
    for r in 0..repeats as u64 {
        task.reset(r);
        let c0 = cpu_time().unwrap_or(f64::NAN);
        let mut k = 0u64;
        while !task.done() {
            k += 1;
            let a = [((k / 37) % 3) as f32 - 1.0, ((k / 23) % 3) as f32 - 1.0, ((k / 11) % 3) as f32 - 1.0];
            task.step(&a);
        }
        per_step.push((cpu_time().unwrap_or(f64::NAN) - c0) / task.info().horizon as f64);
        mix(task.achievement());
    }
    println!("steps: bang-bang flailing {:.4} ms/control step on-CPU", median(per_step) * 1e3);
    println!("steps: checksum {checksum:016x}");
}

/// The host's noise on identical work: `repeats` whole TAW-DI runs of seed
/// `seed` with the task's protocol, each after a probe of fixed work (one
/// optimal demonstration of seed 0). Prints each run's on-CPU time and the
/// probe's cost just before it, then medians and ranges, and whether every
/// repeat ended with the first one's test achievements: the same bits, so
/// the spread of the times is the host's, not the run's.
fn repeat(repeats: usize, seed: u64) {
    let params = params_from_env();
    let mut sc = excavation::scenario_with(params.clone());
    let mut probe = excavation::scenario_with(params);
    let config = MethodConfig::for_task(&sc.defaults);
    let (mut runs, mut probes) = (Vec::new(), Vec::new());
    let mut first: Option<Vec<f64>> = None;
    for i in 0..repeats {
        let c0 = cpu_time().unwrap_or(f64::NAN);
        let tau = run_episode(
            EpisodeKind::Demonstration,
            probe.task.as_mut(),
            Some(probe.demonstrators[0].as_mut()),
            None,
            &Disturbance::zero(3),
            EpisodeSeeds::collection(0, 0, 0),
        );
        let per_step = (cpu_time().unwrap_or(f64::NAN) - c0) / tau.len() as f64;
        let (c1, t1) = (cpu_time().unwrap_or(f64::NAN), Instant::now());
        let rec = run(&mut sc, Method::TawDi, &config, seed);
        let (on_cpu, wall) = (cpu_time().unwrap_or(f64::NAN) - c1, t1.elapsed().as_secs_f64());
        let finals = rec.iterations.last().map(|it| it.test_achievements.clone()).unwrap_or_default();
        let same = *first.get_or_insert_with(|| finals.clone()) == finals;
        println!(
            "repeat {i}: probe {:.4} ms/control step on-CPU, then the run {on_cpu:.1} s on-CPU ({wall:.1} s wall), final tests {}",
            per_step * 1e3,
            if same { "as in repeat 0" } else { "DIFFERENT from repeat 0" }
        );
        runs.push(on_cpu);
        probes.push(per_step * 1e3);
    }
    let range = |v: &[f64]| {
        let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| (l.min(*x), h.max(*x)));
        format!("median {:.4}, min {lo:.4}, max {hi:.4}", median(v.to_vec()))
    };
    println!("repeat: TAW-DI seed {seed}, {repeats} runs: on-CPU s {}", range(&runs));
    println!("repeat: probe (optimal demonstration, seed 0): ms per control step {}", range(&probes));
}

/// Print `message` and exit with status 2 (a bad variable or argument).
fn exit_with(message: &str) -> ! {
    eprintln!("{message}");
    std::process::exit(2)
}

/// Parameters from the `EXCAVATION_PARAMS` environment variable (JSON,
/// missing fields default), for trying variants without recompiling.
fn params_from_env() -> ExcavationParams {
    ExcavationParams::from_override(std::env::var("EXCAVATION_PARAMS").ok().as_deref())
        .unwrap_or_else(|e| exit_with(&e))
}

fn sanity(iterations: usize, num_seeds: u64, methods: &[Method]) {
    let params = params_from_env();
    println!("params: {}", serde_json::to_string(&params).unwrap());
    let mut sc = excavation::scenario_with(params);
    // SEEDS="3,4" runs those seeds only (to split a sanity run over cores).
    let seeds: Vec<u64> = match std::env::var("SEEDS") {
        Ok(list) => list
            .split(',')
            .map(|s| {
                s.trim()
                    .parse()
                    .unwrap_or_else(|_| exit_with(&format!("SEEDS: {s:?} is not a seed (e.g. SEEDS=0,1,2)")))
            })
            .collect(),
        Err(_) => (0..num_seeds).collect(),
    };
    if seeds.is_empty() {
        exit_with("no seeds to run");
    }
    let levels = tawdi::experiment::demonstrator_levels(&mut sc, &seeds, 2);
    for (name, s) in &levels {
        println!("demonstrator {name}: {s:?}");
    }
    let mut config = MethodConfig { iterations, ..MethodConfig::for_task(&sc.defaults) };
    // POLICY='{"learning_rate": 0.001}' overrides the learner (JSON, missing fields default).
    if let Ok(json) = std::env::var("POLICY") {
        config.policy = serde_json::from_str(&json)
            .unwrap_or_else(|e| exit_with(&format!("POLICY is not valid PolicyConfig JSON ({e}): {json}")));
    }
    println!("policy: {}", serde_json::to_string(&config.policy).unwrap());
    for &method in methods {
        let (mut finals, mut last_three) = (Vec::new(), Vec::new());
        for &seed in &seeds {
            let t = Instant::now();
            let rec = run(&mut sc, method, &config, seed);
            // The mean test achievement of each iteration's policy.
            let means: Vec<f64> = rec.iterations.iter().map(|it| summarize(&it.test_achievements).mean).collect();
            let tests: Vec<String> = means.iter().map(|m| format!("{m:.0}")).collect();
            let traces: Vec<String> = rec.iterations.iter().map(|it| format!("{:.3}", it.next_sigma_trace)).collect();
            println!(
                "{:7} seed {seed}: test R per iteration [{}]  tr(Σ) [{}]  ({:.0} s)",
                method.name(),
                tests.join(" "),
                traces.join(" "),
                t.elapsed().as_secs_f64()
            );
            finals.extend(means.last().copied());
            last_three.push(summarize(&means[means.len().saturating_sub(3)..]).mean);
        }
        println!(
            "{:7} summary over seeds {seeds:?}: final {:.0} kg, last three {:.0} kg",
            method.name(),
            summarize(&finals).mean,
            summarize(&last_three).mean
        );
    }
}

/// Train TAW-DI for `iterations`, then print the tip path of one test
/// episode of the final policy (a diagnostic of what the policy does).
fn trace(iterations: usize, seed: u64) {
    let mut sc = excavation::scenario_with(params_from_env());
    let config = MethodConfig { iterations, ..MethodConfig::for_task(&sc.defaults) };
    let rec = run(&mut sc, Method::TawDi, &config, seed);
    for it in &rec.iterations {
        println!(
            "iteration {}: collected {:?} tests {:?}",
            it.iteration, it.collected_achievements, it.test_achievements
        );
    }
    let tau = &rec.last_tests[0];
    for (t, o) in tau.obs.chunks(tau.header.obs_dim).enumerate().step_by(10) {
        let tip = excavation::bucket_tip_from_obs(o);
        let a = &tau.executed[t * 3..t * 3 + 3];
        println!(
            "t {t:3} tip ({:5.2},{:5.2}) q [{:6.2} {:6.2} {:6.2}] q̇ [{:5.2} {:5.2} {:5.2}] a [{:5.2} {:5.2} {:5.2}]",
            tip[0], tip[1], o[0], o[1], o[2], o[3], o[4], o[5], a[0], a[1], a[2]
        );
    }
    println!("R = {}", tau.achievement());
}

/// Where the simulation's time goes: the wall time of each control step of
/// the optimal and the sub-optimal demonstrations on `seeds` seeds, binned by
/// the number of soil particles awake after the step. rapier wakes a whole
/// island (every particle touching another) at once, so the bins show whether
/// skipping physics substeps while the soil sleeps could pay (issue 12): the
/// all-asleep bin is the most such a scheme could save. Wall time, one
/// `Instant` pair per step: run it pinned (`taskset -c 1`) on a quiet host.
fn awake(seeds: u64) {
    let mut sc = excavation::scenario_with(params_from_env());
    let n = sc.task.as_any().downcast_ref::<Excavation>().map_or(0, Excavation::num_particles);
    // Upper bounds of the bins, as shares of all particles (none, ≤ 5 %, ≤ 25 %, ≤ 60 %,
    // all), and as particle counts.
    let shares = [0.0, 0.05, 0.25, 0.6, 1.0];
    let upper = shares.map(|u| (u * n as f64).floor() as usize);
    let mut bins = shares.map(|_| (0usize, 0.0f64));
    let (mut obs, mut a) = (vec![0.0f32; sc.task.info().obs_dim], vec![0.0f32; sc.task.info().action_dim]);
    for which in 0..2 {
        for seed in 0..seeds {
            sc.task.reset(seed);
            sc.task.observe(&mut obs);
            let d = sc.demonstrators[which].as_mut();
            d.reset(seed, &obs);
            while !sc.task.done() {
                d.act(&obs, &mut a);
                let t = Instant::now();
                sc.task.step(&a);
                let dt = t.elapsed().as_secs_f64();
                sc.task.observe(&mut obs);
                let awake = sc.task.as_any().downcast_ref::<Excavation>().map_or(0, |ex| ex.world.num_awake());
                let b = upper.iter().position(|u| awake <= *u).unwrap_or(upper.len() - 1);
                bins[b].0 += 1;
                bins[b].1 += dt;
            }
        }
    }
    let total: f64 = bins.iter().map(|b| b.1).sum();
    let steps: usize = bins.iter().map(|b| b.0).sum();
    println!(
        "awake: {steps} control steps of optimal and sub-optimal demonstrations (seeds 0..{seeds}), {n} particles, {:.1} µs per step on average",
        1e6 * total / steps.max(1) as f64
    );
    println!("| particles awake after the step | steps | share of steps | share of time | µs per control step |");
    println!("|---|---|---|---|---|");
    for (i, (k, t)) in bins.iter().enumerate() {
        let label = if i == 0 {
            "none".to_string()
        } else {
            format!("{} – {} (≤ {:.0} %)", upper[i - 1] + 1, upper[i], 100.0 * shares[i])
        };
        println!(
            "| {label} | {k} | {:.1} % | {:.1} % | {:.1} |",
            100.0 * *k as f64 / steps.max(1) as f64,
            100.0 * t / total.max(f64::MIN_POSITIVE),
            1e6 * t / (*k).max(1) as f64
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if args.first().map(String::as_str) == Some("sanity") {
        let k = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5);
        let n = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
        let methods: Vec<Method> = match args.get(3) {
            Some(list) => list.split(',').filter_map(Method::from_name).collect(),
            None => vec![Method::TawDi, Method::DartAll, Method::BcAll],
        };
        sanity(k, n, &methods);
    } else if args.first().map(String::as_str) == Some("steps") {
        steps(args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5));
    } else if args.first().map(String::as_str) == Some("awake") {
        awake(args.get(1).and_then(|s| s.parse().ok()).unwrap_or(4));
    } else if args.first().map(String::as_str) == Some("repeat") {
        let runs = match args.get(1).map(|s| s.parse::<usize>()) {
            None => 5,
            Some(Ok(n)) if (1..=100).contains(&n) => n,
            Some(_) => exit_with(&format!("repeat: runs must be 1 to 100, not {:?}", args[1])),
        };
        let seed = match args.get(2).map(|s| s.parse::<u64>()) {
            None => 0,
            Some(Ok(s)) => s,
            Some(Err(_)) => exit_with(&format!("repeat: {:?} is not a seed", args[2])),
        };
        repeat(runs, seed);
    } else if args.first().map(String::as_str) == Some("trace") {
        let k = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5);
        let seed = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
        trace(k, seed);
    } else {
        speed();
    }
}
