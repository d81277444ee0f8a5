//! Must-show 3 and 4 of issue 5, plus garbage on the wire: faults of the
//! emulated link are detected and end in a safe stop.

mod common;

use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use tawdi::TaskKind;
use tawdi::alg1::EpisodeSeeds;
use tawdi_bridge::emulator::{ClockMode, Faults};
use tawdi_bridge::episode::{Actor, EpisodeSpec, run_episode};
use tawdi_bridge::safety::{SafetyLayer, StopReason, flags};
use tawdi_bridge::tasks::default_safety;
use tawdi_bridge::teleop::{ScriptedTeleop, TeleopInput};

fn demonstrator() -> Actor {
    Actor::Demonstrator(TaskKind::Excavation.scenario().demonstrators.remove(0))
}

/// 20 % of the state packets dropped: every loss is counted from the
/// sequence gaps, and (no gap beyond the limit) the episode runs on.
#[test]
fn dropped_sensor_packets_are_counted_from_sequence_gaps() {
    let faults = Faults { drop_rate: 0.2, ..Faults::default() };
    let emu = common::emulator_with(TaskKind::Excavation, ClockMode::Lockstep, faults, 1000.0);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), 500.0);
    // A dropped answer costs 20 ms of waiting; a slow one (CPU load) is waited for.
    spec.answer_timeout = Some(Duration::from_millis(20));
    spec.max_steps = Some(500);
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut |_| {}).unwrap();
    let last = link.last_state_seq().unwrap();
    let dropped = emu.stats.dropped_seqs.lock().unwrap().clone();
    let dropped_before_last = dropped.iter().filter(|s| **s < last).count() as u64;
    let generated = emu.stats.states_generated.load(Relaxed);
    println!(
        "{} of {generated} state packets dropped ({:.1} %), {} counted lost by the bridge, max gap {}",
        dropped.len(),
        100.0 * dropped.len() as f64 / generated as f64,
        o.link.states_lost,
        o.link.max_gap
    );
    assert!(dropped_before_last > 50, "the fault injector dropped packets");
    assert_eq!(o.link.states_lost, dropped_before_last);
    assert_eq!(o.latched, None, "no gap beyond the limit of {}", safety.config.max_sequence_gap);
    let stale_steps = o.trajectory.flags.iter().filter(|f| *f & flags::STALE_OBSERVATION != 0).count();
    assert!(stale_steps > 0, "steps after a lost state are flagged");
}

/// A frozen sensor (packets keep coming, the frame does not advance) latches
/// the stop; from then on only zero velocity is sent.
#[test]
fn frozen_sensor_latches_the_stop() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let max_stale = safety.config.max_stale_ticks as usize;
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(2, 0, 0), 500.0);
    spec.answer_timeout = Some(Duration::from_secs(1)); // stale only once frozen, even under load
    spec.max_steps = Some(100);
    let freeze_at = 40;
    let mut on_progress = |p: tawdi_bridge::episode::Progress| {
        if p.t == freeze_at {
            emu.update_faults(|f| f.frozen_sensor = true);
        }
    };
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut on_progress).unwrap();
    assert_eq!(o.latched, Some(StopReason::SensorStale));
    let first = o.trajectory.flags.iter().position(|f| f & flags::SENSOR_STALE != 0).expect("a stale step");
    assert!(first > freeze_at && first <= freeze_at + max_stale + 2, "latched at step {first}");
    assert!(o.sent[..first].iter().any(|v| v.iter().any(|x| *x != 0.0)));
    assert!(o.sent[first..].iter().all(|v| v.iter().all(|x| *x == 0.0)), "zero after the latch");
    // Packets kept arriving: it was the frame that froze, not the link.
    assert_eq!(o.link.states_lost, 0);
}

/// The bridge dies mid-motion: the emulator's watchdog zeroes the velocity
/// after its command time-out.
#[test]
fn killed_bridge_makes_the_emulator_stop() {
    let timeout_ms = 100.0;
    let emu = common::emulator_with(TaskKind::Excavation, ClockMode::Realtime, Faults::default(), timeout_ms);
    let mut link = common::link(&emu);
    link.reset(3, 20, Duration::from_millis(250)).unwrap();
    let cmd = [0.05f32, -0.05, 0.05];
    for _ in 0..30 {
        link.send_command(&cmd, false).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    // Bounded wait for the robot to be moving (realtime steps every 0.1 s).
    let until = Instant::now() + Duration::from_secs(10);
    while emu.applied() != cmd.to_vec() && Instant::now() < until {
        link.send_command(&cmd, false).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(emu.applied(), cmd.to_vec(), "moving before the bridge dies");
    drop(link); // the bridge is gone: no more commands
    let until = Instant::now() + Duration::from_secs(10);
    while emu.stats.watchdog_trips.load(Relaxed) == 0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(emu.stats.watchdog_trips.load(Relaxed), 1);
    assert_eq!(emu.applied(), vec![0.0; 3]);
    println!(
        "watchdog: zero velocity {:.1} ms after the last command (time-out {timeout_ms} ms)",
        emu.stats.last_stop_delay_us.load(Relaxed) as f64 / 1e3
    );
}

/// E-stop latched until reset; releasing the deadman gives zero velocity on
/// that very tick — through the whole loop, on the wire.
#[test]
fn estop_latched_until_reset_and_deadman_release_stops_next_tick() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let v = vec![0.05f32, -0.05, 0.05];
    let mut script = Vec::new();
    for k in 0..50 {
        script.push(TeleopInput { velocity: v.clone(), deadman: k != 20, estop: k == 30, reset: k == 40, quit: false });
    }
    let mut cfg = default_safety(TaskKind::Excavation);
    cfg.require_deadman = true;
    let mut safety = SafetyLayer::new(cfg);
    let mut actor = Actor::Teleop(Box::new(ScriptedTeleop::new(script)));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(4, 0, 0), 500.0);
    spec.answer_timeout = Some(Duration::from_secs(1));
    spec.max_steps = Some(50);
    let o = run_episode(&mut link, &mut actor, &mut safety, None, &spec, &mut |_| {}).unwrap();
    let zero = vec![0.0f32; 3];
    assert_eq!(o.sent[19], v);
    assert_eq!(o.sent[20], zero, "deadman released → zero on this tick");
    assert_ne!(o.trajectory.flags[20] & flags::DEADMAN_RELEASED, 0);
    assert_eq!(o.sent[21], v, "deadman is not latched");
    for k in 30..40 {
        assert_eq!(o.sent[k], zero, "e-stop latched at tick {k}");
        assert_ne!(o.trajectory.flags[k] & flags::ESTOP, 0);
    }
    assert_eq!(o.sent[40], v, "cleared by the explicit reset");
    // What the robot applied: the state answering each command echoes it.
    assert_eq!(link.latest().unwrap().applied, v);
}

/// Garbage datagrams from a stranger are counted and dropped by the
/// emulator, which keeps serving the bridge without a loss.
#[test]
fn garbage_on_the_wire_is_counted_and_dropped() {
    use rand::Rng;
    let emu = common::emulator(TaskKind::Excavation);
    let stranger = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rng = tawdi::rng::rng_from_seed(9);
    let mut sent = 0;
    for _ in 0..300 {
        let n = rng.random_range(0..120);
        let mut bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        if n > 8 && rng.random::<bool>() {
            bytes[..4].copy_from_slice(b"TWDI"); // plausible but corrupt
            bytes[4] = 1;
        }
        stranger.send_to(&bytes, emu.addr).unwrap();
        sent += 1;
        // Pace the flood (bounded wait) so that the socket buffer never
        // overflows: every datagram must reach the emulator to be counted.
        let until = Instant::now() + Duration::from_secs(5);
        while emu.stats.malformed.load(Relaxed)
            + emu.stats.stale_commands.load(Relaxed)
            + emu.stats.foreign_peer.load(Relaxed)
            < sent
            && Instant::now() < until
        {
            std::thread::yield_now();
        }
    }
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(5, 0, 0), 500.0);
    spec.max_steps = Some(100);
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert_eq!(o.trajectory.len(), 100);
    assert_eq!(o.link.states_lost, 0);
    // A stranger's commands are refused as a foreign peer's.
    let refused = emu.stats.malformed.load(Relaxed)
        + emu.stats.stale_commands.load(Relaxed)
        + emu.stats.foreign_peer.load(Relaxed);
    assert_eq!(refused, sent);
}

/// Duplicated and reordered state packets are counted late and dropped, never
/// applied twice; a reordered packet first shows as a gap (lost), then late.
#[test]
fn duplicates_and_reordering_are_dropped_not_applied() {
    let faults = Faults { duplicate_rate: 0.2, reorder_rate: 0.05, jitter_ms: 0.2, ..Faults::default() };
    let emu = common::emulator_with(TaskKind::Excavation, ClockMode::Lockstep, faults, 1000.0);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(6, 0, 0), 200.0);
    spec.answer_timeout = Some(Duration::from_millis(20));
    spec.max_steps = Some(400);
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut |_| {}).unwrap();
    let duplicated = emu.stats.states_duplicated.load(Relaxed);
    let reordered = emu.stats.states_reordered.load(Relaxed);
    println!(
        "duplicated {duplicated}, reordered {reordered}; bridge: lost {} late {}",
        o.link.states_lost, o.link.states_late
    );
    assert!(duplicated > 20 && reordered > 5);
    // The stop guard's stops (sent as the episode ended) are applied too.
    let until = Instant::now() + Duration::from_secs(10);
    let settled = || {
        emu.stats.stop_commands.load(Relaxed) >= tawdi_bridge::link::STOP_REPEATS as u64
            && emu.stats.steps.load(Relaxed) == emu.stats.commands.load(Relaxed)
    };
    while !settled() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(2));
    }
    // Each command applied once: one simulator step per command.
    assert_eq!(emu.stats.steps.load(Relaxed), emu.stats.commands.load(Relaxed));
    assert_eq!(emu.stats.stale_commands.load(Relaxed), 0);
    // A reordered packet is overtaken (a gap), nothing is really lost.
    assert!(o.link.states_lost <= reordered, "lost {} > reordered {reordered}", o.link.states_lost);
    assert!(o.link.states_late >= duplicated.saturating_sub(reordered), "duplicates are late");
    assert_eq!(o.latched, None);
}

/// A dead link: no states reach the bridge (stale → latched stop) and no
/// commands reach the robot (its watchdog zeroes the velocity); the episode
/// ends as aborted after the silence limit and is marked so in its log.
#[test]
fn dead_link_stops_both_sides() {
    let emu = common::emulator_with(TaskKind::Excavation, ClockMode::Lockstep, Faults::default(), 100.0);
    let mut link = common::link(&emu);
    let dir = common::scratch("deadlink");
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(7, 0, 0), 200.0);
    spec.abort_after_silence = Duration::from_millis(500);
    spec.record = Some((dir.clone(), "dead".into()));
    let mut on_progress = |p: tawdi_bridge::episode::Progress| {
        if p.t == 30 {
            emu.update_faults(|f| f.dead_link = true);
        }
    };
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut on_progress).unwrap();
    assert_eq!(o.latched, Some(StopReason::SensorStale));
    assert!(o.aborted.is_some());
    let stale_from = o.trajectory.flags.iter().position(|f| f & flags::SENSOR_STALE != 0).unwrap();
    assert!(o.sent[stale_from..].iter().all(|v| v.iter().all(|x| *x == 0.0)));
    let until = Instant::now() + Duration::from_secs(10);
    while emu.stats.watchdog_trips.load(Relaxed) == 0 && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(emu.stats.watchdog_trips.load(Relaxed), 1);
    assert_eq!(emu.applied(), vec![0.0; 3]);
    // The aborted episode is complete on disk but excluded from training.
    let d = tawdi_bridge::recorder::read_dir(&dir).unwrap();
    assert_eq!(d.complete.len(), 1);
    assert!(d.dataset().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A robot serving another task is refused with an error, not a panic.
#[test]
fn wrong_task_on_the_robot_is_an_error() {
    let emu = common::emulator(TaskKind::Reaching);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(8, 0, 0), 200.0);
    spec.task = TaskKind::Excavation;
    let err = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("reaching"), "{err}");
    // The robot's own task with a safety layer of another machine's joints:
    // still refused (the layer does not fit the robot).
    spec.task = TaskKind::Reaching;
    let mut safety3 = SafetyLayer::new(tawdi_bridge::safety::SafetyConfig {
        joints: vec![Default::default(); 3],
        ..Default::default()
    });
    assert!(run_episode(&mut link, &mut demonstrator(), &mut safety3, None, &spec, &mut |_| {}).is_err());
}

/// A free-running (realtime) robot: the simulator steps at its own clock
/// with the latest command; the bridge runs at the same rate without lockstep.
#[test]
fn realtime_robot_episode() {
    let emu = {
        let mut cfg = tawdi_bridge::emulator::EmulatorConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            task: TaskKind::Excavation,
            clock: ClockMode::Realtime,
            command_timeout_ms: 200.0,
            ..Default::default()
        };
        cfg.rate_hz = Some(100.0);
        tawdi_bridge::emulator::spawn(cfg).unwrap()
    };
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(9, 0, 0), 100.0);
    spec.max_steps = Some(100);
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert_eq!(o.trajectory.len(), 100);
    assert!(o.aborted.is_none());
    assert_eq!(o.latched, None, "{:?}", o.link);
    // The robot stepped on its own clock while commands streamed in.
    assert!(emu.stats.steps.load(Relaxed) >= 50);
    assert_eq!(emu.stats.watchdog_trips.load(Relaxed), 0);
    // Some joint moved under the streamed commands (the boom alone once
    // moved less than 1e-3 rad under a loaded machine, in CI).
    let joints = tawdi::excavation::NUM_JOINTS;
    let moved = (1..100)
        .flat_map(|t| (0..joints).map(move |i| (t, i)))
        .map(|(t, i)| (o.trajectory.obs_at(t)[i] - o.trajectory.obs_at(0)[i]).abs())
        .fold(0.0_f32, f32::max);
    assert!(moved > 1e-3, "no joint moved more than {moved} rad in {} robot steps", emu.stats.steps.load(Relaxed));
}
