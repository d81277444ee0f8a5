//! Issue 10, part B: a pinned, authenticated link and a stop on every exit
//! path. Everything on 127.0.0.1; every wait is a bounded loop.

#[path = "../../native-bridge/tests/common/mod.rs"]
mod common;

use std::net::{SocketAddr, UdpSocket};
use std::process::{Command as Process, Stdio};
use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tawdi::TaskKind;
use tawdi::alg1::EpisodeSeeds;
use tawdi_bridge::emulator::{self, ClockMode, EmulatorConfig, Faults};
use tawdi_bridge::episode::{Actor, EpisodeSpec, run_episode};
use tawdi_bridge::link::{LinkError, RobotLink, STOP_REPEATS};
use tawdi_bridge::protocol::{
    self, AuthKey, Command, Message, Reset, ResetAck, State, decode_with, encode, encode_with,
};
use tawdi_bridge::safety::{SafetyLayer, flags};
use tawdi_bridge::tasks::default_safety;
use tawdi_bridge::teleop::{Teleop, TeleopInput};
use tawdi_bridge::transport::UdpTransport;

const TAWDI: &str = env!("CARGO_BIN_EXE_tawdi");

fn demonstrator() -> Actor {
    Actor::Demonstrator(TaskKind::Excavation.scenario().demonstrators.remove(0))
}

fn key() -> AuthKey {
    AuthKey::new((100u8..132).collect()).unwrap()
}

fn keyed_emulator(key: Option<AuthKey>) -> emulator::EmulatorHandle {
    let cfg = EmulatorConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        command_timeout_ms: 1000.0,
        clock: ClockMode::Lockstep,
        ..EmulatorConfig::default()
    };
    emulator::spawn_with_key(cfg, key).unwrap()
}

fn keyed_link(emu: &emulator::EmulatorHandle, key: Option<AuthKey>) -> RobotLink {
    let t = UdpTransport::connect_with_key("127.0.0.1:0".parse().unwrap(), emu.addr, key).unwrap();
    RobotLink::new(Box::new(t))
}

/// A strict-lockstep spec of `steps` steps at 200 Hz.
fn spec(seed: u64, steps: usize) -> EpisodeSpec {
    let mut s = EpisodeSpec::new(EpisodeSeeds::collection(seed, 0, 0), 200.0);
    s.max_steps = Some(steps);
    s.answer_timeout = Some(Duration::from_secs(1));
    s
}

fn observations(o: &tawdi_bridge::episode::EpisodeOutcome) -> Vec<Vec<f32>> {
    (0..o.trajectory.len()).map(|t| o.trajectory.obs_at(t).to_vec()).collect()
}

/// Wait (bounded) until `cond` holds.
fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let until = Instant::now() + Duration::from_secs(20);
    while !cond() {
        assert!(Instant::now() < until, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A second peer's `reset` and commands mid-episode (the takeover of issue
/// 10) are refused by the emulator: the bridge's episode runs to its end and
/// its observations equal those of an undisturbed run, step for step.
#[test]
fn foreign_peer_datagram_never_moves_the_emulated_machine() {
    let clean = {
        let emu = common::emulator(TaskKind::Excavation);
        let mut link = common::link(&emu);
        let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
        run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec(21, 80), &mut |_| {}).unwrap()
    };
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = emu.addr;
    let mut on_progress = |p: tawdi_bridge::episode::Progress| {
        if p.t == 20 {
            stranger.send_to(&encode(0, 0, &Message::Reset(Reset { seed: 99 })).unwrap(), addr).unwrap();
            for seq in 1..20 {
                let cmd = Message::Command(Command { velocity: vec![0.4, -0.6, 1.0], stop: false });
                stranger.send_to(&encode(seq, 0, &cmd).unwrap(), addr).unwrap();
            }
        }
    };
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec(21, 80), &mut on_progress).unwrap();
    wait_until("the stranger's 20 datagrams", || emu.stats.foreign_peer.load(Relaxed) >= 20);
    assert!(o.aborted.is_none(), "{:?}", o.aborted);
    assert_eq!(o.trajectory.len(), 80);
    assert_eq!(observations(&o), observations(&clean), "the stranger moved nothing");
    assert_eq!(emu.stats.resets.load(Relaxed), 1, "the stranger's reset was refused");
    assert_eq!(emu.stats.foreign_peer.load(Relaxed), 20);
    let mut buf = [0u8; 2048];
    stranger.set_nonblocking(true).unwrap();
    assert!(stranger.recv_from(&mut buf).is_err(), "nothing was sent to the stranger");
    // The episode is over, but the session is not (issue 34): another
    // bridge is refused until this one releases the robot.
    let mut other = common::link(&emu);
    assert!(matches!(other.reset(5, 2, Duration::from_millis(100)), Err(LinkError::NoResetAck(2))));
    link.release();
    other.reset(5, 20, Duration::from_millis(250)).unwrap();
}

/// A raw authenticated peer, for the replay checks.
struct Peer {
    socket: UdpSocket,
    robot: SocketAddr,
}

impl Peer {
    fn send(&self, seq: u32, msg: &Message, key: Option<&AuthKey>) {
        self.socket.send_to(&encode_with(seq, 0, msg, key).unwrap(), self.robot).unwrap();
    }

    fn command(&self, seq: u32, v: f32, key: Option<&AuthKey>) {
        self.send(seq, &Message::Command(Command { velocity: vec![v, -v, v], stop: false }), key);
    }
}

/// With a key set, datagrams that are unauthenticated, wrongly keyed or
/// replayed never move the emulated machine; an authenticated bridge runs an
/// episode identical to an unauthenticated one.
#[test]
fn with_a_key_unauthenticated_wrong_key_or_replayed_datagrams_never_move_the_emulated_machine() {
    let k = key();
    let wrong = AuthKey::new(vec![9u8; 32]).unwrap();
    let emu = keyed_emulator(Some(k.clone()));
    let stranger = Peer { socket: UdpSocket::bind("127.0.0.1:0").unwrap(), robot: emu.addr };
    // An idle robot is not taken by an unauthenticated or wrongly keyed reset.
    stranger.send(0, &Message::Reset(Reset { seed: 1 }), None);
    stranger.command(1, 0.3, None);
    stranger.send(2, &Message::Reset(Reset { seed: 1 }), Some(&wrong));
    stranger.command(3, 0.3, Some(&wrong));
    wait_until("4 refusals", || emu.stats.unauthenticated.load(Relaxed) == 4);
    assert_eq!(emu.stats.resets.load(Relaxed), 0);
    assert_eq!(emu.stats.steps.load(Relaxed), 0);

    // The legitimate (keyed) peer starts an episode and moves the machine.
    let peer = Peer { socket: UdpSocket::bind("127.0.0.1:0").unwrap(), robot: emu.addr };
    peer.socket.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    peer.send(0, &Message::Reset(Reset { seed: 4 }), Some(&k));
    let mut buf = [0u8; 2048];
    let (n, _) = peer.socket.recv_from(&mut buf).expect("reset_ack");
    assert!(matches!(decode_with(&buf[..n], Some(&k)), Ok((_, Message::ResetAck(_)))));
    for seq in 1..=5 {
        peer.command(seq, 0.05, Some(&k));
    }
    wait_until("5 steps", || emu.stats.steps.load(Relaxed) == 5);
    let applied = emu.applied();
    assert_eq!(applied, vec![0.05, -0.05, 0.05]);

    // Replays from the peer's own address: the reset (which would home the
    // machine) and an old command; then unauthenticated and wrongly keyed
    // commands from that address; a keyed stranger's reset mid-episode.
    peer.send(0, &Message::Reset(Reset { seed: 4 }), Some(&k));
    peer.command(3, 0.3, Some(&k));
    peer.command(100, 0.3, None);
    peer.command(101, 0.3, Some(&wrong));
    stranger.send(10, &Message::Reset(Reset { seed: 8 }), Some(&k));
    stranger.command(11, 0.3, Some(&k));
    wait_until("the refusals", || {
        emu.stats.replayed.load(Relaxed) == 2
            && emu.stats.unauthenticated.load(Relaxed) == 6
            && emu.stats.foreign_peer.load(Relaxed) == 2
    });
    assert_eq!(emu.stats.resets.load(Relaxed), 1);
    assert_eq!(emu.stats.steps.load(Relaxed), 5);
    assert_eq!(emu.applied(), applied, "nothing else was applied");
    assert_eq!(emu.stats.commands.load(Relaxed), 5);

    // End to end: an authenticated bridge on an authenticated emulator gives
    // the same episode as the unauthenticated pair.
    let run = |key: Option<AuthKey>| {
        let emu = keyed_emulator(key.clone());
        let mut link = keyed_link(&emu, key);
        let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
        let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec(31, 60), &mut |_| {}).unwrap();
        (o, emu.stats.unauthenticated.load(Relaxed))
    };
    let (plain, _) = run(None);
    let (authed, refused) = run(Some(k.clone()));
    assert_eq!(refused, 0);
    assert_eq!(authed.trajectory.len(), 60);
    assert_eq!(authed.link.transport.unauthenticated + authed.link.transport.replayed, 0);
    assert_eq!(observations(&authed), observations(&plain));
    // A bridge without the key gets nothing from a keyed robot.
    let emu = keyed_emulator(Some(k));
    let mut link = keyed_link(&emu, None);
    assert!(matches!(link.reset(1, 2, Duration::from_millis(100)), Err(LinkError::NoResetAck(2))));
    assert_eq!(emu.stats.resets.load(Relaxed), 0);
}

// ---------------------------------------------------------------------------
// A scripted robot on a raw socket (what a robot-side implementation written
// from docs/protocol.md would do), to make the link fail in exact ways.
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, Default)]
struct Script {
    /// Answer only the first `answer` commands, then stay silent.
    answer: Option<u32>,
    /// At this step only, `obs[0]` is `1e39` (∞ as f32).
    non_finite_at: Option<u32>,
    /// At this step, the step counter restarts from 1 (another episode).
    restart_at: Option<u32>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Received {
    seq: u32,
    stop: bool,
    moving: bool,
    at: Instant,
}

struct ScriptedRobot {
    addr: SocketAddr,
    commands: Arc<Mutex<Vec<Received>>>,
    last_state_at: Arc<Mutex<Option<Instant>>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    join: Option<std::thread::JoinHandle<()>>,
}

impl Drop for ScriptedRobot {
    fn drop(&mut self) {
        self.stop.store(true, Relaxed);
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

fn scripted_robot(script: Script) -> ScriptedRobot {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
    let addr = socket.local_addr().unwrap();
    let commands = Arc::new(Mutex::new(Vec::new()));
    let last_state_at = Arc::new(Mutex::new(None));
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let (c2, l2, s2) = (commands.clone(), last_state_at.clone(), stop.clone());
    let join = std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        let (mut step, mut state_seq, mut other_seq, mut answered) = (0u32, 0u32, 0u32, 0u32);
        let started = Instant::now();
        while !s2.load(Relaxed) && started.elapsed() < Duration::from_secs(60) {
            let Ok((n, from)) = socket.recv_from(&mut buf) else { continue };
            match protocol::decode(&buf[..n]) {
                Ok((_, Message::Reset(r))) => {
                    step = 0;
                    let ack = ResetAck {
                        seed: r.seed,
                        task: "excavation".into(),
                        obs_dim: 31,
                        action_dim: 3,
                        horizon: 600,
                        dt: 0.1,
                        obs: vec![0.1; 31],
                        frame: 1,
                        next_state_seq: state_seq,
                    };
                    socket.send_to(&encode(other_seq, 0, &Message::ResetAck(ack)).unwrap(), from).unwrap();
                    other_seq += 1;
                }
                Ok((h, Message::Command(c))) => {
                    let moving = c.velocity.iter().any(|v| *v != 0.0);
                    c2.lock().unwrap().push(Received { seq: h.seq, stop: c.stop, moving, at: Instant::now() });
                    if c.stop || script.answer.is_some_and(|a| answered >= a) {
                        continue;
                    }
                    answered += 1;
                    step += 1;
                    if script.restart_at == Some(step) {
                        step = 1;
                    }
                    let state = State {
                        step,
                        frame: 1 + answered as u64,
                        obs: vec![0.1; 31],
                        applied: c.velocity.clone(),
                        command_seq: h.seq,
                        done: false,
                        achievement: None,
                        timed_out: false,
                    };
                    let mut bytes = encode(state_seq, 0, &Message::State(state)).unwrap();
                    if script.non_finite_at == Some(step) {
                        // obs[0] = 1e39: valid JSON, ∞ as f32 (encode refuses ∞ itself).
                        let body = String::from_utf8(bytes[20..].to_vec()).unwrap();
                        let body = body.replacen("0.1", "1e39", 1);
                        bytes.truncate(20);
                        bytes[6..8].copy_from_slice(&(body.len() as u16).to_le_bytes());
                        bytes.extend_from_slice(body.as_bytes());
                    }
                    state_seq += 1;
                    socket.send_to(&bytes, from).unwrap();
                    *l2.lock().unwrap() = Some(Instant::now());
                }
                _ => {}
            }
        }
    });
    ScriptedRobot { addr, commands, last_state_at, stop, join: Some(join) }
}

fn link_to(addr: SocketAddr) -> RobotLink {
    RobotLink::new(Box::new(UdpTransport::connect("127.0.0.1:0".parse().unwrap(), addr).unwrap()))
}

/// A constant teleoperator (moves the machine as long as it is allowed to).
struct Steady;

impl Teleop for Steady {
    fn name(&self) -> &str {
        "steady"
    }

    fn poll(&mut self, action_dim: usize) -> TeleopInput {
        TeleopInput { velocity: vec![0.05; action_dim], deadman: true, ..TeleopInput::default() }
    }
}

/// The robot stops answering after 30 commands: the bridge's next command
/// may still move (the state answering command 30 had just arrived), every
/// later one is a stop — the machine is stopped at most two control periods
/// after the last state, not 11 ticks later.
#[test]
fn link_loss_stops_the_machine_within_two_control_periods() {
    let robot = scripted_robot(Script { answer: Some(30), ..Script::default() });
    let mut link = link_to(robot.addr);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    // 100 ms periods: an answer is never a whole period late, even with
    // `cargo test` loading both cores (50 ms was, now and then).
    let rate = 10.0;
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), rate);
    spec.abort_after_silence = Duration::from_millis(600);
    let o =
        run_episode(&mut link, &mut Actor::Teleop(Box::new(Steady)), &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert!(o.aborted.is_some());
    let cmds = robot.commands.lock().unwrap().clone();
    let still: Vec<usize> = (0..30).filter(|&i| !cmds[i].moving || cmds[i].stop).collect();
    assert!(still.is_empty(), "moving while answered, but not at commands {still:?}");
    let after: Vec<_> = cmds[30..].to_vec();
    assert!(after.len() > 3);
    assert!(after[1..].iter().all(|c| c.stop && !c.moving), "stop from the second command after the last state");
    let last_state = robot.last_state_at.lock().unwrap().unwrap();
    let first_stop = after.iter().find(|c| c.stop).unwrap();
    let periods = first_stop.at.duration_since(last_state).as_secs_f64() * rate;
    println!("stop {periods:.2} control periods after the last state");
    let lost = o.trajectory.flags.iter().filter(|f| *f & flags::LINK_LOST != 0).count();
    assert!(lost >= 1 && o.safety.link_lost as usize == lost);
    assert_eq!(o.trajectory.flags.iter().position(|f| f & flags::LINK_LOST != 0), Some(31));
}

/// An observation beyond f32's range (`1e39`) in one state, the states
/// before and after it valid: the episode ends at that state, aborted, with
/// the stop sent (docs/protocol.md, "Observations"). Before issue 34 the
/// datagram was dropped as malformed and the episode went on, trainable.
#[test]
fn out_of_range_observation_aborts_the_episode_and_stops_the_machine() {
    let robot = scripted_robot(Script { non_finite_at: Some(12), ..Script::default() });
    let mut link = link_to(robot.addr);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let dir = common::scratch("nonfinite");
    let rate = 20.0;
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), rate);
    spec.max_steps = Some(40);
    spec.abort_after_silence = Duration::from_millis(400);
    spec.record = Some((dir.clone(), "nonfinite".into()));
    let o =
        run_episode(&mut link, &mut Actor::Teleop(Box::new(Steady)), &mut safety, None, &spec, &mut |_| {}).unwrap();
    let why = o.aborted.as_ref().map(|a| a.to_string()).unwrap_or_default();
    assert!(why.contains("non-finite observation from the robot (obs[0] at step 12)"), "{why:?}");
    assert_eq!(o.link.transport.malformed, 0, "{:?}", o.link);
    // Every observation the bridge recorded was finite; it stopped at step 12.
    assert!(o.trajectory.obs.iter().all(|v| v.is_finite()));
    assert_eq!(o.trajectory.len(), 12);
    wait_until("the stops", || robot.commands.lock().unwrap().iter().filter(|c| c.stop).count() >= 3);
    let cmds = robot.commands.lock().unwrap().clone();
    let first_stop = cmds.iter().position(|c| c.stop).unwrap();
    assert_eq!(first_stop, 12, "the command after the 12th state is the stop");
    assert!(cmds[first_stop..].iter().all(|c| c.stop && !c.moving));
    // The log is complete but marked aborted: never trained on.
    let d = tawdi_bridge::recorder::read_dir(&dir).unwrap();
    assert_eq!(d.complete.len(), 1);
    assert_eq!(d.complete[0].1.footer.extra["aborted"], true);
    assert!(d.dataset().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A robot whose episode restarts under the bridge (its step goes back, as
/// after another peer's reset): the episode is saved as aborted, never as
/// complete.
#[test]
fn episode_restarted_under_the_bridge_is_saved_as_aborted() {
    let robot = scripted_robot(Script { restart_at: Some(20), ..Script::default() });
    let mut link = link_to(robot.addr);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let dir = common::scratch("restarted");
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), 200.0);
    spec.answer_timeout = Some(Duration::from_secs(1));
    spec.max_steps = Some(50);
    spec.record = Some((dir.clone(), "restarted".into()));
    let o =
        run_episode(&mut link, &mut Actor::Teleop(Box::new(Steady)), &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert!(o.aborted.as_ref().map(|a| a.to_string()).unwrap_or_default().contains("restarted"), "{:?}", o.aborted);
    let d = tawdi_bridge::recorder::read_dir(&dir).unwrap();
    assert_eq!(d.complete[0].1.footer.extra["aborted"], true);
    assert!(d.dataset().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The robot goes silent shortly before the step limit (a dead link, or a
/// robot taken over by another peer): the episode reaches its limit without
/// the silence abort, and is still saved as aborted — before, it was saved
/// complete with R = f64::MIN (−1.8e308) and `train` would have used it.
#[test]
fn episode_ending_on_a_lost_link_is_saved_as_aborted_not_complete() {
    let robot = scripted_robot(Script { answer: Some(30), ..Script::default() });
    let mut link = link_to(robot.addr);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let dir = common::scratch("lostatend");
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), 50.0);
    spec.max_steps = Some(34);
    spec.abort_after_silence = Duration::from_secs(30);
    spec.record = Some((dir.clone(), "lost".into()));
    let o =
        run_episode(&mut link, &mut Actor::Teleop(Box::new(Steady)), &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert_eq!(o.trajectory.len(), 34);
    assert!(
        o.aborted.as_ref().map(|a| a.to_string()).unwrap_or_default().contains("no state from the robot"),
        "{:?}",
        o.aborted
    );
    let d = tawdi_bridge::recorder::read_dir(&dir).unwrap();
    assert_eq!(d.complete[0].1.footer.extra["aborted"], true);
    assert!(d.dataset().is_empty(), "never trained on");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A policy (here a replayed command) that outputs NaN: the safety layer
/// latches and every later command on the wire is a stop.
#[test]
fn non_finite_policy_output_sends_stops() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut cmds = vec![vec![0.05f32, -0.05, 0.05]; 40];
    cmds[10] = vec![f32::NAN, 0.0, 0.0];
    let o = run_episode(&mut link, &mut Actor::Replay(cmds), &mut safety, None, &spec(3, 40), &mut |_| {}).unwrap();
    assert!(o.sent[..10].iter().all(|v| v.iter().any(|x| *x != 0.0)));
    assert!(o.sent[10..].iter().all(|v| v.iter().all(|x| *x == 0.0)));
    assert!(o.trajectory.flags[10..].iter().all(|f| f & flags::NON_FINITE != 0 && f & flags::STOPPED != 0));
    wait_until("the stops", || emu.stats.stop_commands.load(Relaxed) >= 30 + STOP_REPEATS as u64);
    assert_eq!(emu.applied(), vec![0.0; 3]);
}

/// A teleoperator that panics mid-episode.
struct Panicking(usize);

impl Teleop for Panicking {
    fn name(&self) -> &str {
        "panicking"
    }

    fn poll(&mut self, action_dim: usize) -> TeleopInput {
        self.0 += 1;
        assert!(self.0 < 15, "teleop source failed");
        TeleopInput { velocity: vec![0.05; action_dim], deadman: true, ..TeleopInput::default() }
    }
}

/// A panic inside the control loop unwinds through the stop guard: the
/// machine gets the stop before the panic leaves `run_episode`.
#[test]
fn panic_in_the_control_loop_sends_the_stop() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let spec = spec(4, 100);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut actor = Actor::Teleop(Box::new(Panicking(0)));
        run_episode(&mut link, &mut actor, &mut safety, None, &spec, &mut |_| {})
    }));
    assert!(r.is_err(), "the panic propagates");
    wait_until("the stops", || emu.stats.stop_commands.load(Relaxed) >= STOP_REPEATS as u64);
    assert_eq!(emu.applied(), vec![0.0; 3], "stopped by the bridge's stop commands");
}

/// `tawdi record` killed by SIGTERM mid-episode sends the stop first, marks
/// the episode aborted (complete file, excluded from training) and exits
/// non-zero.
#[test]
fn sigterm_mid_episode_sends_a_stop_first() {
    let emu = common::emulator(TaskKind::Excavation);
    let dir = common::scratch("sigterm");
    let mut child = Process::new(TAWDI)
        .args(["record", "--robot", &emu.addr.to_string(), "--task", "excavation", "--rate-hz", "50"])
        .args(["--episodes", "2", "--seed", "12", "--answer-timeout-ms", "1000", "--out"])
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("tawdi record starts");
    let partial = dir.join("k00_e000_optimal.jsonl.partial");
    let lines = || std::fs::read(&partial).map(|b| b.iter().filter(|c| **c == b'\n').count()).unwrap_or(0);
    wait_until("20 steps on disk", || lines() > 20);
    assert_eq!(emu.stats.stop_commands.load(Relaxed), 0, "no stop before the signal");
    let status = Process::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let until = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < until, "tawdi record did not exit after SIGTERM");
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
    assert!(!status.success(), "interrupted is a failure: {stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(emu.stats.stop_commands.load(Relaxed) >= 1, "the stop reached the robot");
    assert_eq!(emu.applied(), vec![0.0; 3]);
    let d = tawdi_bridge::recorder::read_dir(&dir).unwrap();
    assert_eq!(d.complete.len(), 1, "the interrupted episode is closed, the second never started");
    let footer = &d.complete[0].1.footer.extra;
    assert_eq!(footer["aborted"], true);
    assert_eq!(footer["abort_reason"], "interrupted by a signal");
    assert!(footer["stops_sent"].as_u64().unwrap() >= 1);
    assert!(d.dataset().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Seeds above 2⁵³ travel as decimal strings: a robot that echoes the seed
/// string (treating it as opaque, or parsing it as a u64) is acknowledged at
/// once; a robot that squeezes it through a double is refused loudly (its
/// ack never matches), not silently retried for ever.
#[test]
fn reset_seed_above_2_53_is_acknowledged_exactly() {
    let seed = u64::MAX - 1;
    for through_double in [false, true] {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        let addr = socket.local_addr().unwrap();
        let robot = std::thread::spawn(move || {
            socket.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            let mut buf = [0u8; 2048];
            let mut seen = Vec::new();
            // Answer two resets (the bridge makes two attempts here).
            for _ in 0..2 {
                let Ok((n, from)) = socket.recv_from(&mut buf) else { break };
                let body: serde_json::Value = serde_json::from_slice(&buf[20..n]).unwrap();
                seen.push(body["seed"].clone());
                let echoed = if through_double {
                    serde_json::json!(body["seed"].as_str().unwrap().parse::<f64>().unwrap())
                } else {
                    body["seed"].clone()
                };
                let ack = serde_json::json!({"seed": echoed, "task": "excavation", "obs_dim": 31, "action_dim": 3,
                    "horizon": 600, "dt": 0.1, "obs": vec![0.0; 31], "frame": 0, "next_state_seq": 0});
                let body = serde_json::to_vec(&ack).unwrap();
                let mut d = encode(
                    0,
                    0,
                    &Message::ResetAck(ResetAck {
                        seed: 0,
                        task: String::new(),
                        obs_dim: 0,
                        action_dim: 0,
                        horizon: 0,
                        dt: 0.0,
                        obs: vec![],
                        frame: 0,
                        next_state_seq: 0,
                    }),
                )
                .unwrap();
                d.truncate(20);
                d[6..8].copy_from_slice(&(body.len() as u16).to_le_bytes());
                d.extend_from_slice(&body);
                socket.send_to(&d, from).unwrap();
                if !through_double {
                    break;
                }
            }
            seen
        });
        let mut link = link_to(addr);
        let r = link.reset(seed, 2, Duration::from_millis(300));
        let seen = robot.join().unwrap();
        assert_eq!(seen[0], serde_json::json!("18446744073709551614"), "sent as a decimal string");
        if through_double {
            assert!(matches!(r, Err(LinkError::NoResetAck(2))));
            let s = link.stats();
            assert!(s.transport.malformed + s.ack_seed_mismatch >= 1, "{s:?}");
        } else {
            assert_eq!(r.unwrap().seed, seed);
        }
    }
}

/// The lockstep timing as documented: the emulator answers each command at
/// once (well within the bridge's default wait of half a control period), so
/// at the default wait a fault-free episode has no stale observation.
#[test]
fn lockstep_answers_arrive_within_half_a_period() {
    let emu = common::emulator_with(TaskKind::Excavation, ClockMode::Lockstep, Faults::default(), 1000.0);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(6, 0, 0), 20.0);
    spec.max_steps = Some(20);
    let o = run_episode(&mut link, &mut demonstrator(), &mut safety, None, &spec, &mut |_| {}).unwrap();
    let stale = o.trajectory.flags.iter().filter(|f| *f & flags::STALE_OBSERVATION != 0).count();
    assert_eq!(stale, 0, "every answer within 25 ms (half of a 50 ms period)");
    assert_eq!(o.safety.link_lost, 0);
}

/// `tawdi record` with a key from `TAWDI_KEY_FILE` against an authenticated
/// emulator: the whole episode is authenticated, and the key is not printed.
#[test]
fn authenticated_record_by_the_binary() {
    let k = key();
    let emu = keyed_emulator(Some(k));
    let dir = common::scratch("authrec");
    let hex: String = (100u8..132).map(|b| format!("{b:02x}")).collect();
    let key_file = dir.join("lab.key");
    std::fs::write(&key_file, format!("{hex}\n")).unwrap();
    let out = Process::new(TAWDI)
        .args(["record", "--robot", &emu.addr.to_string(), "--task", "excavation", "--rate-hz", "500"])
        .args(["--episodes", "1", "--out"])
        .arg(dir.join("episodes"))
        .env("TAWDI_KEY_FILE", &key_file)
        .env_remove("TAWDI_KEY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("authenticated (HMAC-SHA-256)"), "{stderr}");
    assert!(!stderr.contains(&hex[..16]) && !String::from_utf8_lossy(&out.stdout).contains(&hex[..16]));
    assert_eq!(emu.stats.resets.load(Relaxed), 1);
    assert_eq!(emu.stats.unauthenticated.load(Relaxed), 0);
    assert!(emu.stats.steps.load(Relaxed) >= 600);
    let d = tawdi_bridge::recorder::read_dir(&dir.join("episodes")).unwrap();
    assert_eq!(d.dataset().len(), 1);
    assert_eq!(d.complete[0].1.footer.extra["unauthenticated"], 0);

    // Both binaries with --key-file: `tawdi emulate` serves authenticated.
    let mut emulate = Process::new(TAWDI)
        .args(["emulate", "--bind", "127.0.0.1:0", "--duration-s", "60", "--key-file"])
        .arg(&key_file)
        .env_remove("TAWDI_KEY")
        .env_remove("TAWDI_KEY_FILE")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(emulate.stderr.take().unwrap()), &mut first).unwrap();
    assert!(first.contains("(authenticated;"), "{first}");
    let addr = first.split(" on ").nth(1).and_then(|r| r.split(' ').next()).expect("the address").to_string();
    let keyed = Process::new(TAWDI)
        .args(["record", "--robot", &addr, "--task", "excavation", "--rate-hz", "500", "--episodes", "1"])
        .arg("--out")
        .arg(dir.join("keyed"))
        .arg("--key-file")
        .arg(&key_file)
        .env_remove("TAWDI_KEY")
        .env_remove("TAWDI_KEY_FILE")
        .output()
        .unwrap();
    let _ = emulate.kill();
    let _ = emulate.wait();
    assert!(keyed.status.success(), "{}", String::from_utf8_lossy(&keyed.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Timing numbers that a configuration file may hold (1e30 ms, ∞, NaN) do
/// not panic the emulator's thread: it keeps answering.
#[test]
fn absurd_emulator_timing_from_a_config_file_does_not_panic() {
    let faults = Faults { delay_ms: f64::NAN, jitter_ms: f64::INFINITY, ..Faults::default() };
    let mut cfg = EmulatorConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        command_timeout_ms: 1e30,
        faults,
        ..EmulatorConfig::default()
    };
    cfg.rate_hz = Some(f64::INFINITY);
    let emu = emulator::spawn(cfg).unwrap();
    let mut link = common::link(&emu);
    link.reset(1, 20, Duration::from_millis(250)).unwrap();
    link.send_command(&[0.01, 0.0, 0.0], false).unwrap();
    wait_until("one step", || emu.stats.steps.load(Relaxed) == 1);
    // Still alive: a second reset is answered.
    link.reset(2, 20, Duration::from_millis(250)).unwrap();
    assert_eq!(emu.stats.resets.load(Relaxed), 2);
}
