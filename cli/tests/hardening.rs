//! Issue 34 (hardening, second pass): a session-long pin with an explicit
//! release, no unauthenticated link off loopback without the flag, one check
//! of the robot's shape on every reset, and one rule for non-finite
//! observations (the one documented in docs/protocol.md). Everything on
//! 127.0.0.1; every wait is a bounded loop.

#[path = "../../native-bridge/tests/common/mod.rs"]
mod common;

use std::net::{SocketAddr, UdpSocket};
use std::process::Command as Process;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::atomic::{AtomicBool, AtomicU32};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tawdi::TaskKind;
use tawdi::alg1::EpisodeSeeds;
use tawdi_bridge::episode::{Actor, EpisodeSpec, run_episode};
use tawdi_bridge::link::{LinkError, RobotLink};
use tawdi_bridge::protocol::{self, Command, Message, Reset, encode};
use tawdi_bridge::safety::SafetyLayer;
use tawdi_bridge::tasks::default_safety;
use tawdi_bridge::teleop::{Teleop, TeleopInput};
use tawdi_bridge::transport::UdpTransport;

const TAWDI: &str = env!("CARGO_BIN_EXE_tawdi");

fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let until = Instant::now() + Duration::from_secs(20);
    while !cond() {
        assert!(Instant::now() < until, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A stranger on the lab network: a raw socket speaking the protocol.
struct Stranger {
    socket: UdpSocket,
    robot: SocketAddr,
}

impl Stranger {
    fn new(robot: SocketAddr) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        Self { socket, robot }
    }

    /// Send a reset and 20 moving commands; true if the robot acknowledged.
    fn take_over(&self, seed: u64) -> bool {
        self.socket.send_to(&encode(0, 0, &Message::Reset(Reset { seed })).unwrap(), self.robot).unwrap();
        for seq in 1..=20 {
            let cmd = Message::Command(Command { velocity: vec![0.4, -0.6, 1.0], stop: false });
            self.socket.send_to(&encode(seq, 0, &cmd).unwrap(), self.robot).unwrap();
        }
        let mut buf = [0u8; 2048];
        let until = Instant::now() + Duration::from_millis(300);
        while Instant::now() < until {
            if let Ok((n, _)) = self.socket.recv_from(&mut buf)
                && matches!(protocol::decode(&buf[..n]), Ok((_, Message::ResetAck(_))))
            {
                return true;
            }
        }
        false
    }
}

/// Issue 34, item 1: while a bridge records several episodes, a second
/// peer's reset sent the moment an episode ends (the reaching task reaches
/// its horizon, `done`) is refused, and so are its commands: the pin lasts
/// the whole session, not one episode. The bridge's next reset is answered
/// and its episode is undisturbed. The bridge's `release` ends the session:
/// then (and only then) another peer may start one.
#[test]
fn a_second_peer_cannot_take_the_machine_over_between_episodes() {
    let emu = common::emulator(TaskKind::Reaching);
    let mut link = common::link(&emu);
    let stranger = Stranger::new(emu.addr);
    let mut episodes = Vec::new();
    for e in 0..3 {
        let mut safety = SafetyLayer::new(default_safety(TaskKind::Reaching));
        let mut actor = Actor::Demonstrator(TaskKind::Reaching.scenario().demonstrators.remove(0));
        let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(3, 0, e), 500.0);
        spec.task = TaskKind::Reaching;
        spec.answer_timeout = Some(Duration::from_secs(1));
        let o = run_episode(&mut link, &mut actor, &mut safety, None, &spec, &mut |_| {}).unwrap();
        assert!(o.aborted.is_none(), "episode {e}: {:?}", o.aborted);
        let steps_before = emu.stats.steps.load(Relaxed);
        // The episode is over (done at the horizon): the takeover of issue 34.
        assert!(!stranger.take_over(900 + e as u64), "episode {e}: the stranger's reset was acknowledged");
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(emu.stats.steps.load(Relaxed), steps_before, "episode {e}: the stranger moved the machine");
        episodes.push(o);
    }
    assert_eq!(emu.stats.resets.load(Relaxed), 3, "only the bridge's resets");
    assert!(emu.stats.foreign_peer.load(Relaxed) >= 3 * 21, "{}", emu.stats.foreign_peer.load(Relaxed));
    assert!(episodes.iter().all(|o| o.trajectory.len() == episodes[0].trajectory.len()));
    // The release ends the session: now a stranger may start one.
    assert_eq!(link.release(), 3);
    wait_until("the release", || emu.stats.releases.load(Relaxed) >= 1);
    assert!(stranger.take_over(77), "after the release the robot takes another peer");
    assert!(matches!(link.reset(5, 2, Duration::from_millis(100)), Err(LinkError::NoResetAck(2))));
}

/// A bridge that dies without a word (no release) does not keep the robot
/// forever: after `session_timeout_ms` of silence another bridge gets in.
#[test]
fn a_silent_peer_loses_the_pin_after_the_session_timeout() {
    let cfg = tawdi_bridge::emulator::EmulatorConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        command_timeout_ms: 100.0,
        session_timeout_ms: 300.0,
        ..Default::default()
    };
    let emu = tawdi_bridge::emulator::spawn(cfg).unwrap();
    let first = UdpTransport::connect("127.0.0.1:0".parse().unwrap(), emu.addr).unwrap();
    let mut first = RobotLink::new(Box::new(first));
    first.reset(1, 5, Duration::from_millis(100)).unwrap();
    std::mem::forget(first); // a `kill -9`: no release
    let mut second = common::link(&emu);
    let started = Instant::now();
    second.reset(2, 20, Duration::from_millis(100)).unwrap();
    assert!(started.elapsed() >= Duration::from_millis(150), "refused while pinned: {:?}", started.elapsed());
    assert!(emu.stats.foreign_peer.load(Relaxed) >= 1);
}

/// No key and a robot (or emulator bind address) off loopback: refused
/// before anything is sent, unless `--allow-unauthenticated`, whose help
/// says what it risks.
#[test]
fn an_unauthenticated_link_off_loopback_is_refused_unless_the_risk_is_taken() {
    let dir = common::scratch("offloop");
    for cmd in [
        vec!["record", "--robot", "192.0.2.7:47800", "--episodes", "1", "--out"],
        vec!["teleop", "--robot", "192.0.2.7:47800", "--record"],
        vec!["deploy", "--robot", "192.0.2.7:47800", "--deadman", "keyboard", "--policy", "none", "--record"],
    ] {
        let out = Process::new(TAWDI)
            .args(&cmd)
            .arg(dir.join("out"))
            .env_remove("TAWDI_KEY")
            .env_remove("TAWDI_KEY_FILE")
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{cmd:?}");
        assert!(err.contains("--allow-unauthenticated"), "{cmd:?}: {err}");
        assert!(err.contains("not a loopback address") && err.contains("192.0.2.7:47800"), "{cmd:?}: {err}");
    }
    let out = Process::new(TAWDI)
        .args(["emulate", "--bind", "0.0.0.0:0", "--duration-s", "1"])
        .env_remove("TAWDI_KEY")
        .env_remove("TAWDI_KEY_FILE")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--allow-unauthenticated"));
    for sub in ["record", "emulate", "deploy", "teleop", "replay"] {
        let help = Process::new(TAWDI).args([sub, "--help"]).output().unwrap();
        let text = String::from_utf8_lossy(&help.stdout);
        assert!(text.contains("--allow-unauthenticated") && text.contains("RISK"), "{sub}: {text}");
    }
    assert!(!dir.join("out").exists(), "nothing written");
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------
// A scripted robot (a robot-side implementation written from the document),
// to give the bridge exactly the wrong shape or the wrong number.
// ---------------------------------------------------------------------------

#[derive(Clone, Default)]
struct Script {
    /// `obs_dim` of the reset_ack of reset `i` (the last entry repeats;
    /// empty = 31, the excavation's).
    ack_obs_dim: Vec<u32>,
    /// The episode is done at this step (default 600).
    done_at: Option<u32>,
    /// At this step only, `obs[1]` is this token, as written on the wire.
    token_at: Option<(u32, String)>,
}

struct ScriptedRobot {
    addr: SocketAddr,
    resets: Arc<AtomicU32>,
    stops: Arc<AtomicU32>,
    moving_after_token: Arc<Mutex<Vec<bool>>>,
    stop: Arc<AtomicBool>,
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

/// `obs` as the JSON array a robot writes, with entry 1 replaced by `token`.
fn obs_json(n: u32, token: Option<&str>) -> String {
    let entries: Vec<String> = (0..n)
        .map(|i| {
            if i == 1
                && let Some(t) = token
            {
                t.to_string()
            } else {
                "0.1".to_string()
            }
        })
        .collect();
    format!("[{}]", entries.join(","))
}

fn datagram(kind: u8, seq: u32, body: &str) -> Vec<u8> {
    // A valid header from the encoder, then the hand-written body.
    let mut d = encode(seq, 0, &Message::Reset(Reset { seed: 0 })).unwrap();
    d.truncate(20);
    d[5] = kind;
    d[6..8].copy_from_slice(&(body.len() as u16).to_le_bytes());
    d.extend_from_slice(body.as_bytes());
    d
}

fn scripted_robot(script: Script) -> ScriptedRobot {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
    let addr = socket.local_addr().unwrap();
    let resets = Arc::new(AtomicU32::new(0));
    let stops = Arc::new(AtomicU32::new(0));
    let moving_after_token = Arc::new(Mutex::new(Vec::new()));
    let stop = Arc::new(AtomicBool::new(false));
    let (r2, st2, m2, s2) = (resets.clone(), stops.clone(), moving_after_token.clone(), stop.clone());
    let join = std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        let (mut step, mut state_seq, mut other_seq, mut dim, mut token_sent) = (0u32, 0u32, 0u32, 31u32, false);
        let started = Instant::now();
        while !s2.load(Relaxed) && started.elapsed() < Duration::from_secs(60) {
            let Ok((n, from)) = socket.recv_from(&mut buf) else { continue };
            match protocol::decode(&buf[..n]) {
                Ok((_, Message::Reset(r))) => {
                    let i = r2.fetch_add(1, Relaxed) as usize;
                    dim = script.ack_obs_dim.get(i).or(script.ack_obs_dim.last()).copied().unwrap_or(31);
                    step = 0;
                    token_sent = false;
                    let body = format!(
                        r#"{{"seed":"{}","task":"excavation","obs_dim":{dim},"action_dim":3,"horizon":600,"dt":0.1,"obs":{},"frame":1,"next_state_seq":{state_seq}}}"#,
                        r.seed,
                        obs_json(dim, None)
                    );
                    socket.send_to(&datagram(4, other_seq, &body), from).unwrap();
                    other_seq += 1;
                }
                Ok((h, Message::Command(c))) => {
                    // Stops are answered like any command (lockstep).
                    if c.stop {
                        st2.fetch_add(1, Relaxed);
                    } else if token_sent {
                        m2.lock().unwrap().push(c.velocity.iter().any(|v| *v != 0.0));
                    }
                    step += 1;
                    let token = match &script.token_at {
                        Some((at, t)) if *at == step => {
                            token_sent = true;
                            Some(t.as_str())
                        }
                        _ => None,
                    };
                    let done = step >= script.done_at.unwrap_or(600);
                    let body = format!(
                        r#"{{"step":{step},"frame":{},"obs":{},"applied":[0,0,0],"command_seq":{},"done":{done}{}}}"#,
                        1 + step,
                        obs_json(dim, token),
                        h.seq,
                        if done { r#","achievement":1.5"# } else { "" }
                    );
                    socket.send_to(&datagram(2, state_seq, &body), from).unwrap();
                    state_seq += 1;
                }
                _ => {}
            }
        }
    });
    ScriptedRobot { addr, resets, stops, moving_after_token, stop, join: Some(join) }
}

/// Issue 34, item 2: `record` against a robot whose reset acknowledgement
/// carries the wrong observation dimension — on the first reset, or only on
/// a later one — fails (non-zero exit, naming the field) and records nothing
/// of that robot; the episode recorded before the wrong reset stays as it
/// was. Before, it recorded `"obs_dim":2` with exit 0.
#[test]
fn record_refuses_a_robot_of_the_wrong_shape_on_every_reset() {
    for (ack_obs_dim, complete_before) in [(vec![2], 0), (vec![31, 2], 1), (vec![31, 31, 40], 2)] {
        let robot = scripted_robot(Script { ack_obs_dim: ack_obs_dim.clone(), done_at: Some(5), ..Script::default() });
        let dir = common::scratch(&format!("shape{}", ack_obs_dim.len()));
        let out = Process::new(TAWDI)
            .args(["record", "--robot", &robot.addr.to_string(), "--task", "excavation", "--rate-hz", "200"])
            .args(["--episodes", "3", "--quiet", "--out"])
            .arg(&dir)
            .env_remove("TAWDI_KEY")
            .env_remove("TAWDI_KEY_FILE")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{ack_obs_dim:?}: exit 0\n{err}");
        let bad = ack_obs_dim.last().unwrap();
        assert!(err.contains(&format!("obs_dim = {bad}")) && err.contains("31"), "{ack_obs_dim:?}: {err}");
        let d = tawdi_bridge::recorder::read_dir(&dir).unwrap();
        assert_eq!(d.complete.len(), complete_before, "{ack_obs_dim:?}");
        assert!(d.partial.is_empty(), "{ack_obs_dim:?}");
        assert!(d.complete.iter().all(|(_, t)| t.header.obs_dim == 31), "{ack_obs_dim:?}");
        assert_eq!(robot.resets.load(Relaxed) as usize, complete_before + 1);
        // The stop went out on the refusal too.
        wait_until("the stops", || robot.stops.load(Relaxed) >= 3 * (complete_before as u32 + 1));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The same check for a robot whose *state* changes shape mid-episode: the
/// episode ends, aborted (never trained on).
#[test]
fn a_state_of_another_shape_aborts_the_episode() {
    let robot =
        scripted_robot(Script { token_at: Some((4, "0.1,0.1".into())), done_at: Some(30), ..Script::default() });
    let mut link = RobotLink::new(Box::new(UdpTransport::connect("127.0.0.1:0".parse().unwrap(), robot.addr).unwrap()));
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), 200.0);
    spec.answer_timeout = Some(Duration::from_millis(500));
    let o =
        run_episode(&mut link, &mut Actor::Teleop(Box::new(Steady)), &mut safety, None, &spec, &mut |_| {}).unwrap();
    let why = o.aborted.map(|a| a.to_string()).unwrap_or_default();
    assert!(why.contains("32 observation entries") && why.contains("31"), "{why}");
    assert!(o.trajectory.len() <= 4, "{}", o.trajectory.len());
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

/// The rows of docs/protocol.md's table of observation entries ("Observations"):
/// the tokens of the first column and what the third column says the
/// bridge does (`aborted` or `malformed`).
fn documented_observation_rule() -> Vec<(String, &'static str)> {
    let doc = include_str!("../../docs/protocol.md");
    let section = &doc[doc.find("### Observations").expect("docs/protocol.md has an Observations section")..];
    let table = &section[..section[4..].find("\n#").map_or(section.len(), |i| i + 4)];
    let mut rows = Vec::new();
    for line in table.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let outcome = if cells[3].contains("aborted") {
            "aborted"
        } else if cells[3].contains("malformed") {
            "malformed"
        } else {
            panic!("a row that says neither: {line}")
        };
        for token in cells[1].split('`').skip(1).step_by(2) {
            rows.push((token.to_string(), outcome));
        }
    }
    rows
}

/// Issue 34, item 3: the one rule for non-finite and out-of-range
/// observations, as documented — every token of docs/protocol.md's table,
/// sent by a robot at step 5 only, does what the table says: `1e39` (∞ as
/// f32), `-1e39` and `null` end the episode at once, aborted, the stop sent
/// and nothing moving after it; what is not JSON is dropped as malformed and
/// the episode goes on. Before, `1e39` was dropped and the episode stayed
/// trainable, which protocol.md contradicted. Also: docs/bridge.md says the
/// same (it points to this table and no longer says the datagram is dropped).
#[test]
fn non_finite_observations_follow_the_documented_rule() {
    let rows = documented_observation_rule();
    let tokens: Vec<&str> = rows.iter().map(|(t, _)| t.as_str()).collect();
    for must in ["1e39", "-1e39", "null", "NaN", "1e400"] {
        assert!(tokens.contains(&must), "docs/protocol.md's table lists {must}: {tokens:?}");
    }
    let bridge_md = include_str!("../../docs/bridge.md");
    assert!(bridge_md.contains("protocol.md#observations"), "docs/bridge.md points to the rule");
    assert!(!bridge_md.contains("a datagram carrying `1e39` is refused as malformed"), "the old contradiction");
    for (token, outcome) in rows {
        let robot =
            scripted_robot(Script { token_at: Some((5, token.clone())), done_at: Some(20), ..Script::default() });
        let t = UdpTransport::connect("127.0.0.1:0".parse().unwrap(), robot.addr).unwrap();
        let mut link = RobotLink::new(Box::new(t));
        let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
        let dir = common::scratch(&format!("obsrule{}", token.len()));
        let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), 100.0);
        spec.answer_timeout = Some(Duration::from_millis(300));
        spec.record = Some((dir.clone(), "rule".into()));
        let o = run_episode(&mut link, &mut Actor::Teleop(Box::new(Steady)), &mut safety, None, &spec, &mut |_| {})
            .unwrap();
        let d = tawdi_bridge::recorder::read_dir(&dir).unwrap();
        let footer = &d.complete[0].1.footer;
        match outcome {
            "aborted" => {
                let why = o.aborted.as_ref().map(|a| a.to_string()).unwrap_or_default();
                assert!(why.contains("non-finite observation from the robot (obs[1]"), "{token}: {why:?}");
                assert_eq!(o.link.transport.malformed, 0, "{token}: decoded, not dropped");
                assert_eq!(o.trajectory.len(), 5, "{token}: ends at the state that carries it");
                assert_eq!(footer.extra["aborted"], true, "{token}");
                assert!(d.dataset().is_empty(), "{token}: never trained on");
                wait_until("the stops", || robot.stops.load(Relaxed) >= 3);
                assert!(robot.moving_after_token.lock().unwrap().iter().all(|m| !m), "{token}: moved after it");
            }
            _ => {
                assert!(o.aborted.is_none(), "{token}: {:?}", o.aborted);
                assert_eq!(o.link.transport.malformed, 1, "{token}");
                assert_eq!(o.trajectory.len(), 20, "{token}");
                assert_eq!(d.dataset().len(), 1, "{token}: a complete episode");
            }
        }
        assert!(o.trajectory.obs.iter().all(|v| v.is_finite()), "{token}: only finite observations recorded");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A reset acknowledgement with a non-finite `obs` (the robot's `s_0`):
/// the same rule, at step 0 — aborted, stop sent, no step recorded.
#[test]
fn a_non_finite_first_observation_aborts_at_step_zero() {
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    socket.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
    let addr = socket.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let s2 = stop.clone();
    let stops = Arc::new(AtomicU32::new(0));
    let st2 = stops.clone();
    let robot = std::thread::spawn(move || {
        let mut buf = [0u8; 2048];
        let started = Instant::now();
        while !s2.load(Relaxed) && started.elapsed() < Duration::from_secs(30) {
            let Ok((n, from)) = socket.recv_from(&mut buf) else { continue };
            match protocol::decode(&buf[..n]) {
                Ok((_, Message::Reset(r))) => {
                    let body = format!(
                        r#"{{"seed":"{}","task":"excavation","obs_dim":31,"action_dim":3,"horizon":600,"dt":0.1,"obs":{},"frame":1}}"#,
                        r.seed,
                        obs_json(31, Some("1e39"))
                    );
                    socket.send_to(&datagram(4, 0, &body), from).unwrap();
                }
                Ok((_, Message::Command(c))) if c.stop => {
                    st2.fetch_add(1, Relaxed);
                }
                _ => {}
            }
        }
    });
    let mut link = RobotLink::new(Box::new(UdpTransport::connect("127.0.0.1:0".parse().unwrap(), addr).unwrap()));
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), 100.0);
    let o =
        run_episode(&mut link, &mut Actor::Teleop(Box::new(Steady)), &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert!(o.aborted.map(|a| a.to_string()).unwrap_or_default().contains("obs[1] at step 0"));
    assert_eq!(o.trajectory.len(), 0);
    wait_until("the stops", || stops.load(Relaxed) >= 3);
    stop.store(true, Relaxed);
    let _ = robot.join();
}

/// Issue 34, item 8: `teleop --record` without a terminal on stdin (here
/// /dev/null) refuses to start — before, it exited 0 and wrote a 0-step
/// episode with R = −1.797e308 — and writes nothing.
#[test]
fn teleop_without_a_terminal_refuses_to_start_and_writes_nothing() {
    let emu = common::emulator(TaskKind::Excavation);
    let dir = common::scratch("teleopnotty");
    let out = Process::new(TAWDI)
        .args(["teleop", "--robot", &emu.addr.to_string(), "--record"])
        .arg(&dir)
        .env_remove("TAWDI_KEY")
        .env_remove("TAWDI_KEY_FILE")
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("not a terminal"), "{err}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing written");
    assert_eq!(emu.stats.resets.load(Relaxed), 0, "never reset the robot");
    let _ = std::fs::remove_dir_all(&dir);
}

/// An operator who quits before the first step: the episode is aborted and
/// its file removed, never saved as a complete (empty) episode.
#[test]
fn an_episode_without_a_step_is_never_saved_as_complete() {
    let emu = common::emulator(TaskKind::Excavation);
    let mut link = common::link(&emu);
    let mut safety = SafetyLayer::new(default_safety(TaskKind::Excavation));
    let dir = common::scratch("emptyepisode");
    let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(1, 0, 0), 100.0);
    spec.record = Some((dir.clone(), "k00_e000_teleop".into()));
    let quit = tawdi_bridge::teleop::ScriptedTeleop::new(vec![TeleopInput { quit: true, ..TeleopInput::default() }]);
    let o = run_episode(&mut link, &mut Actor::Teleop(Box::new(quit)), &mut safety, None, &spec, &mut |_| {}).unwrap();
    assert_eq!(o.trajectory.len(), 0);
    assert!(o.aborted.is_some());
    assert!(o.path.is_none());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "no .jsonl, no .partial");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `train`'s outputs are read as one unit: a `sigma.json` or
/// `policy.safetensors` without the `outputs.json` that names it (what a
/// `train` killed between its renames leaves) is refused by `record
/// --sigma` and `deploy --policy` before anything connects.
#[test]
fn outputs_of_an_interrupted_train_are_refused_by_their_readers() {
    let dir = common::scratch("tornmodel");
    let sigma = tawdi_bridge::train::SigmaFile::new(1, &tawdi::Disturbance::zero(3));
    std::fs::write(dir.join("sigma.json"), serde_json::to_vec(&sigma).unwrap()).unwrap();
    std::fs::write(dir.join("policy.safetensors"), b"not read").unwrap();
    for args in [
        vec!["record", "--sigma", "SIGMA", "--episodes", "1", "--out", "OUT"],
        vec!["deploy", "--policy", "POLICY", "--deadman", "held-on-loopback"],
    ] {
        let args: Vec<String> = args
            .iter()
            .map(|a| match *a {
                "SIGMA" => dir.join("sigma.json").display().to_string(),
                "POLICY" => dir.join("policy.safetensors").display().to_string(),
                "OUT" => dir.join("episodes").display().to_string(),
                a => a.to_string(),
            })
            .collect();
        let out =
            Process::new(TAWDI).args(&args).env_remove("TAWDI_KEY").env_remove("TAWDI_KEY_FILE").output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(err.contains("no outputs.json beside it") && err.contains("run `tawdi train` again"), "{err}");
    }
    assert!(!dir.join("episodes").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
