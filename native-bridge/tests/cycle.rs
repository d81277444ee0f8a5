//! Must-show 1, 2 and 7 of issue 5: a whole TAW-DI cycle over the wire, 1,000
//! fault-free control cycles, and Σ recovered from a long recording.

mod common;

use tawdi::TaskKind;
use tawdi::alg1::{EpisodeSeeds, Method, MethodConfig};
use tawdi::linalg::Matrix;
use tawdi::{Disturbance, Policy};
use tawdi_bridge::episode::{Actor, EpisodeSpec, run_episode};
use tawdi_bridge::safety::{SafetyLayer, flags};
use tawdi_bridge::tasks::default_safety;
use tawdi_bridge::teleop::ScriptedTeleop;

const SEED: u64 = 42;

/// Must-show 1: record 2 episodes against the emulator with the scripted
/// demonstrators, train (weights, π⁰, Σ¹ by the core's own functions), deploy
/// the policy with the deadman held, and read the moved mass.
#[test]
fn whole_tawdi_cycle_over_the_wire() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let dir = common::scratch("cycle");
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut actors: Vec<Actor> =
        TaskKind::Excavation.scenario().demonstrators.into_iter().map(Actor::Demonstrator).collect();
    let mut achievements = Vec::new();
    for e in 0..2 {
        let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(SEED, 0, e), 500.0);
        spec.answer_timeout = Some(std::time::Duration::from_secs(1));
        spec.episode = e;
        spec.record = Some((dir.clone(), format!("k00_e{e:03}")));
        let o = run_episode(&mut link, &mut actors[e], &mut safety, None, &spec, &mut |_| {}).unwrap();
        assert!(o.aborted.is_none(), "{:?}", o.aborted);
        assert_eq!(o.trajectory.len(), 600);
        let mass = o.moved_mass_kg.expect("the emulator's mass sensor reports");
        println!("demo {e} ({}): achievement {:.1}, moved mass {mass:.1} kg", actors[e].name(), o.achievement);
        assert!(o.path.as_ref().unwrap().exists());
        achievements.push(o.achievement);
    }
    // Train from the files, as `tawdi train` does.
    let ds = tawdi_bridge::recorder::read_dir(&dir).unwrap().dataset();
    assert_eq!(ds.len(), 2);
    let mut cfg = MethodConfig::for_task(&TaskKind::Excavation.scenario().defaults);
    cfg.policy.epochs = 30;
    let out = tawdi_bridge::train::train_iteration(&ds, Method::TawDi, &cfg, SEED, Some(0.5)).unwrap();
    let w = &out.record.policy_weights;
    assert_eq!(w.len(), 2);
    // p(o=1|τ): the best demonstration has probability 1.
    assert_eq!(w.iter().copied().fold(0.0, f64::max), 1.0, "weights {w:?}");
    // The better demonstration weighs more (Eq. (distribution_optimality_variable)).
    let best = if achievements[0] > achievements[1] { 0 } else { 1 };
    assert!(w[best] >= w[1 - best], "weights {w:?} achievements {achievements:?}");
    assert!(out.next_sigma.trace() > 0.0 && out.next_sigma.trace() <= 0.5 + 1e-9, "tr Σ¹ = {}", out.next_sigma.trace());
    let model = dir.join("model");
    tawdi_bridge::train::write_outputs(&model, &out).unwrap();
    let policy = Policy::from_safetensors(&std::fs::read(model.join("policy.safetensors")).unwrap()).unwrap();

    // Deploy: the deadman is required and held.
    let mut cfg = default_safety(TaskKind::Excavation);
    cfg.require_deadman = true;
    let mut safety = SafetyLayer::new(cfg.clone());
    let mut deadman = ScriptedTeleop::deadman_held();
    let mut actor = Actor::Policy(policy.clone());
    let mut spec = EpisodeSpec::new(EpisodeSeeds::test(SEED, 0, 0), 500.0);
    spec.answer_timeout = Some(std::time::Duration::from_secs(1));
    let o = run_episode(&mut link, &mut actor, &mut safety, Some(&mut deadman), &spec, &mut |_| {}).unwrap();
    let mass = o.moved_mass_kg.expect("moved mass reported after deploy");
    println!("deploy: achievement {:.1}, moved mass {mass:.1} kg", o.achievement);
    assert!(mass.is_finite() && mass >= 0.0);
    assert_eq!(o.trajectory.len(), 600);
    assert!(o.sent.iter().any(|v| v.iter().any(|x| *x != 0.0)), "the policy moved the machine");

    // Without the deadman the same policy never moves it.
    let mut safety = SafetyLayer::new(cfg);
    let mut actor = Actor::Policy(policy);
    let mut spec = EpisodeSpec::new(EpisodeSeeds::test(SEED, 0, 1), 500.0);
    spec.answer_timeout = Some(std::time::Duration::from_secs(1));
    spec.max_steps = Some(30);
    let o = run_episode(&mut link, &mut actor, &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert!(o.sent.iter().all(|v| v.iter().all(|x| *x == 0.0)));
    assert!(o.trajectory.flags.iter().all(|f| f & flags::DEADMAN_RELEASED != 0));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Must-show 2: 1,000 control cycles without faults lose nothing, and what
/// came over the wire is what the simulator computes in-process.
#[test]
fn thousand_cycles_lose_nothing() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    link.latencies_us = Some(Vec::new());
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut actor = Actor::Demonstrator(TaskKind::Excavation.scenario().demonstrators.remove(0));
    let mut trajectories = Vec::new();
    for (e, steps) in [(0usize, 600usize), (1, 400)] {
        let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(SEED, 0, e), 200.0);
        spec.max_steps = Some(steps);
        spec.answer_timeout = Some(std::time::Duration::from_secs(1));
        let o = run_episode(&mut link, &mut actor, &mut safety, None, &spec, &mut |_| {}).unwrap();
        assert_eq!(o.trajectory.len(), steps);
        println!("episode {e}: loop {:?}, {:.2} s", o.loop_stats, o.duration_s);
        trajectories.push(o.trajectory);
    }
    let s = link.stats();
    assert_eq!(s.commands_sent, 1000);
    // Each episode ends with the stop guard's stop commands; the lockstep
    // emulator answers those too (until the horizon, with a zero-velocity step).
    let stops = s.stops_sent;
    assert_eq!(stops, 2 * tawdi_bridge::link::STOP_REPEATS as u64);
    assert!(s.states_received >= 1000 && s.states_received <= 1000 + stops, "{s:?}");
    assert_eq!(s.states_lost, 0);
    assert_eq!(s.states_late, 0);
    assert_eq!(s.transport.malformed, 0);
    use std::sync::atomic::Ordering::Relaxed;
    let wait = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while emu.stats.stop_commands.load(Relaxed) < stops && std::time::Instant::now() < wait {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    assert_eq!(emu.stats.stop_commands.load(Relaxed), stops);
    assert_eq!(emu.stats.commands.load(Relaxed), 1000 + stops);
    let steps = emu.stats.steps.load(Relaxed);
    assert!((1000..=1000 + stops).contains(&steps), "{steps}");
    assert_eq!(emu.stats.stale_commands.load(Relaxed), 0);
    for tau in &trajectories {
        assert!(tau.flags.iter().all(|f| f & flags::STALE_OBSERVATION == 0), "every observation was fresh");
        let r = tawdi_bridge::replay::dry_run(tau, TaskKind::Excavation, default_safety(TaskKind::Excavation)).unwrap();
        assert_eq!(r.max_obs_error, 0.0, "wire observations equal the in-process simulator's");
    }
    let mut lat = link.latencies_us.take().unwrap();
    lat.sort_unstable();
    assert_eq!(lat.len(), 1000);
    println!("command→state latency (µs, includes one simulator step): p50 {} p99 {}", lat[500], lat[990]);
}

/// Must-show 7: over a long recording, the covariance of (executed − label)
/// matches the injected Σ within sampling error.
#[test]
fn executed_minus_label_has_covariance_sigma() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let sigma = Matrix::from_rows(&[vec![0.02, 0.006, 0.0], vec![0.006, 0.03, -0.004], vec![0.0, -0.004, 0.05]]);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut actors: Vec<Actor> =
        TaskKind::Excavation.scenario().demonstrators.into_iter().map(Actor::Demonstrator).collect();
    let mut d: Vec<[f64; 3]> = Vec::new();
    for e in 0..3 {
        let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(SEED, 1, e), 500.0);
        spec.answer_timeout = Some(std::time::Duration::from_secs(1));
        spec.iteration = 1;
        spec.disturbance = Disturbance::new(sigma.clone());
        let o = run_episode(&mut link, &mut actors[e % 2], &mut safety, None, &spec, &mut |_| {}).unwrap();
        assert_eq!(o.trajectory.header.sigma_matrix(), sigma, "Σ recorded in the header");
        for t in 0..o.trajectory.len() {
            let (x, l) = (o.trajectory.executed_at(t), o.trajectory.label_at(t));
            d.push([0, 1, 2].map(|i| (x[i] - l[i]) as f64));
        }
    }
    let n = d.len() as f64;
    assert!(n >= 1800.0);
    for i in 0..3 {
        for j in 0..3 {
            let s_ij = d.iter().map(|v| v[i] * v[j]).sum::<f64>() / n;
            let truth = sigma.get(i, j);
            // Standard error of a Gaussian (co)variance estimate with known mean.
            let se = ((sigma.get(i, i) * sigma.get(j, j) + truth * truth) / n).sqrt();
            println!("Σ[{i}][{j}] = {truth:+.4}, estimate {s_ij:+.4} (se {se:.4})");
            assert!((s_ij - truth).abs() < 4.0 * se, "Σ[{i}][{j}]: {s_ij} vs {truth} (se {se})");
        }
    }
}
