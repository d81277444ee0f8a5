//! The emulated robot: the core's simulator served over the wire protocol.
//!
//! `tawdi emulate` binds a UDP socket (127.0.0.1 in tests) and behaves like
//! the excavator: it answers [`Reset`](crate::protocol::Reset) by resetting the simulator with the
//! given seed, applies joint velocity [`Command`]s and streams [`State`]s
//! (and [`Mass`] readings when the task has a moved mass).
//!
//! Two clocks:
//! - [`ClockMode::Lockstep`] (default): one simulator step per new command,
//!   answered at once with the state. Deterministic given the seed and the
//!   commands, so `replay` reproduces a recorded trajectory exactly.
//! - [`ClockMode::Realtime`]: the simulator steps at its own rate with the
//!   latest command, like hardware.
//!
//! In both, a command watchdog: no command for `command_timeout` → the robot
//! applies zero velocity (and reports `timed_out`) until commands resume.
//!
//! **Pinned peer, for the whole session.** A `reset` makes its sender the
//! peer when the robot has none; from then on a `reset`, a command or a
//! `release` from any other address is refused and counted (`foreign_peer`),
//! between episodes too, until the peer ends the session with a `release`
//! (kind 6) or has been silent for `session_timeout_ms` (a bridge that died
//! without a word; its watchdog stopped the machine long before). A second
//! peer cannot take the machine over, mid-episode or between episodes
//! (`docs/protocol.md`, "The robot's peer"). **Authentication** ([`spawn_with_key`]): with a key only
//! datagrams whose HMAC verifies are accepted, and per sender and kind only a
//! `seq` newer than the last accepted (replays refused).
//!
//! Fault knobs ([`Faults`], changeable while running): drop rate, delay and
//! jitter, duplicates, reordering of state packets, a frozen sensor (state
//! packets keep coming with the same frame and observation) and a dead link
//! (nothing in, nothing out).

use std::collections::HashMap;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rand::Rng;
use serde::{Deserialize, Serialize};
use tawdi::TaskKind;
use tawdi::rng::{TawdiRng, rng_from_seed};
use tawdi::task::Task;

use crate::protocol::{self, AuthKey, Command, DecodeError, Kind, MAX_DATAGRAM, Mass, Message, ResetAck, State};
use crate::transport::{ReplayWindow, log_refused, monotonic_us};

/// How the emulator advances its simulator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockMode {
    /// One simulator step per new command, answered at once.
    Lockstep,
    /// The simulator steps at its own rate with the latest command.
    Realtime,
}

/// A name that is none of [`ClockMode::NAMES`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown clock mode {0:?} (known: lockstep, realtime)")]
pub struct UnknownClockMode(pub String);

impl ClockMode {
    /// Every mode's name, the serde and command-line spelling.
    pub const NAMES: [&'static str; 2] = ["lockstep", "realtime"];

    /// The mode's name (`"lockstep"`, `"realtime"`).
    pub const fn name(self) -> &'static str {
        match self {
            ClockMode::Lockstep => "lockstep",
            ClockMode::Realtime => "realtime",
        }
    }
}

impl std::fmt::Display for ClockMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ClockMode {
    type Err = UnknownClockMode;

    /// The exact [`ClockMode::name`].
    fn from_str(name: &str) -> Result<Self, UnknownClockMode> {
        [ClockMode::Lockstep, ClockMode::Realtime]
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| UnknownClockMode(name.to_owned()))
    }
}

/// Fault injection on the emulator's link.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Faults {
    /// Probability of dropping a state packet.
    pub drop_rate: f64,
    /// Fixed delay of outgoing packets (ms).
    pub delay_ms: f64,
    /// Extra uniform delay `U(0, jitter)` (ms).
    pub jitter_ms: f64,
    /// Probability of sending a state packet twice.
    pub duplicate_rate: f64,
    /// Probability of holding a state packet back so the next overtakes it.
    pub reorder_rate: f64,
    /// The sensor freezes: frame and observation stop changing.
    pub frozen_sensor: bool,
    /// Nothing is received or sent.
    pub dead_link: bool,
}

/// Emulator configuration (the `[emulator]` table of the TOML config).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EmulatorConfig {
    pub bind: SocketAddr,
    /// The task served (`task = "excavation"` or `"reaching"` in TOML).
    pub task: TaskKind,
    pub clock: ClockMode,
    /// Command watchdog (ms).
    pub command_timeout_ms: f64,
    /// The pin on the peer lapses after this long without a datagram from
    /// it (ms); a `release` ends it at once. At least the command time-out.
    pub session_timeout_ms: f64,
    /// Realtime step rate; default 1/dt of the task.
    pub rate_hz: Option<f64>,
    /// Seed of the fault injector.
    pub fault_seed: u64,
    pub faults: Faults,
    /// Also stream synthetic NatNet 4.1 frames of the machine's rigid bodies
    /// (the excavator's cab, boom, arm and bucket; [`crate::natnet::chain_frame`]
    /// of the task's [`tawdi::task::Task::chain_angles`]) to this address, one
    /// per sensor frame, sent before the state; nothing for a task that is no
    /// chain of joints.
    pub natnet_out: Option<SocketAddr>,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        Self {
            bind: "127.0.0.1:47800".parse().expect("valid address"),
            task: DEFAULT_TASK,
            clock: ClockMode::Lockstep,
            command_timeout_ms: 200.0,
            session_timeout_ms: DEFAULT_SESSION_TIMEOUT_MS,
            rate_hz: None,
            fault_seed: 0,
            faults: Faults::default(),
            natnet_out: None,
        }
    }
}

/// The emulator's default `session_timeout_ms`: long enough for a bridge's
/// pause between two episodes (closing a log, `fsync`), short enough that a
/// bridge restarted after a crash gets in within its reset retries (5 s).
pub const DEFAULT_SESSION_TIMEOUT_MS: f64 = 2000.0;

/// The task the emulator (and the bridge) serves by default.
pub const DEFAULT_TASK: TaskKind = TaskKind::Excavation;

/// Moved soil mass (kg) if the task has one.
pub fn moved_mass(task: &dyn Task) -> Option<f64> {
    crate::tasks::moved_mass(task)
}

/// Counters of a running emulator.
#[derive(Debug, Default)]
pub struct EmulatorStats {
    pub commands: AtomicU64,
    /// Commands with a sequence number not newer than the last applied.
    pub stale_commands: AtomicU64,
    /// Applied commands that asked for a stop (`stop: true`).
    pub stop_commands: AtomicU64,
    pub malformed: AtomicU64,
    /// Resets, commands and releases from an address other than the pinned
    /// peer while the session is pinned (refused).
    pub foreign_peer: AtomicU64,
    /// Sessions ended by the peer's `release`.
    pub releases: AtomicU64,
    /// With a key: untagged datagrams and tags that do not verify (refused).
    pub unauthenticated: AtomicU64,
    /// With a key: datagrams whose `seq` is not newer than the last one of the
    /// same sender and kind (refused).
    pub replayed: AtomicU64,
    pub resets: AtomicU64,
    pub steps: AtomicU64,
    pub states_generated: AtomicU64,
    pub states_dropped: AtomicU64,
    pub states_duplicated: AtomicU64,
    pub states_reordered: AtomicU64,
    pub dead_link_drops: AtomicU64,
    pub watchdog_trips: AtomicU64,
    /// Time from the last command to the watchdog's zero velocity (µs).
    pub last_stop_delay_us: AtomicU64,
    /// Sequence numbers of the dropped state packets.
    pub dropped_seqs: Mutex<Vec<u32>>,
    /// The velocity currently applied.
    pub applied: Mutex<Vec<f32>>,
}

/// A running emulator.
pub struct EmulatorHandle {
    pub addr: SocketAddr,
    pub faults: Arc<Mutex<Faults>>,
    pub stats: Arc<EmulatorStats>,
    stop: Arc<AtomicBool>,
    join: Option<std::thread::JoinHandle<()>>,
}

impl EmulatorHandle {
    pub fn set_faults(&self, f: Faults) {
        *self.faults.lock().expect("faults lock") = f;
    }

    pub fn update_faults(&self, f: impl FnOnce(&mut Faults)) {
        f(&mut self.faults.lock().expect("faults lock"));
    }

    pub fn applied(&self) -> Vec<f32> {
        self.stats.applied.lock().expect("applied lock").clone()
    }

    /// Stop the emulator thread and wait for it.
    pub fn shutdown(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }

    /// Block until the thread ends (the CLI).
    pub fn wait(mut self) {
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

impl Drop for EmulatorHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
}

/// Start an emulator on its own thread (unauthenticated).
pub fn spawn(config: EmulatorConfig) -> Result<EmulatorHandle, EmulatorError> {
    spawn_with_key(config, None)
}

/// Start an emulator; with a key it speaks only authenticated datagrams.
pub fn spawn_with_key(config: EmulatorConfig, key: Option<AuthKey>) -> Result<EmulatorHandle, EmulatorError> {
    let kind = config.task;
    let socket = UdpSocket::bind(config.bind)?;
    let addr = socket.local_addr()?;
    let faults = Arc::new(Mutex::new(config.faults.clone()));
    let stats = Arc::new(EmulatorStats::default());
    let stop = Arc::new(AtomicBool::new(false));
    let mut emu = Emulator::new(kind, config, socket, faults.clone(), stats.clone());
    emu.key = key;
    let stop2 = stop.clone();
    let join = std::thread::Builder::new().name("tawdi-emulator".into()).spawn(move || emu.run(&stop2))?;
    Ok(EmulatorHandle { addr, faults, stats, stop, join: Some(join) })
}

struct Outgoing {
    due: Instant,
    bytes: Vec<u8>,
}

struct Emulator {
    task: Box<dyn Task>,
    config: EmulatorConfig,
    socket: UdpSocket,
    faults: Arc<Mutex<Faults>>,
    stats: Arc<EmulatorStats>,
    rng: TawdiRng,
    peer: Option<SocketAddr>,
    /// When the peer was last heard from (any accepted datagram).
    peer_heard: Option<Instant>,
    key: Option<AuthKey>,
    /// Replay windows per sender (authenticated mode).
    windows: HashMap<SocketAddr, ReplayWindow>,
    last_command_seq: Option<u32>,
    last_command_at: Option<Instant>,
    command: Vec<f32>,
    applied: Vec<f32>,
    timed_out: bool,
    frame: u64,
    frozen: Option<(u64, Vec<f32>)>,
    state_seq: u32,
    other_seq: u32,
    queue: Vec<Outgoing>,
    started: bool,
}

impl Emulator {
    fn new(
        kind: TaskKind,
        config: EmulatorConfig,
        socket: UdpSocket,
        faults: Arc<Mutex<Faults>>,
        stats: Arc<EmulatorStats>,
    ) -> Self {
        let task = kind.scenario().task;
        let ad = task.info().action_dim;
        let rng = rng_from_seed(config.fault_seed);
        *stats.applied.lock().expect("applied lock") = vec![0.0; ad];
        Self {
            task,
            config,
            socket,
            faults,
            stats,
            rng,
            peer: None,
            peer_heard: None,
            key: None,
            windows: HashMap::new(),
            last_command_seq: None,
            last_command_at: None,
            command: vec![0.0; ad],
            applied: vec![0.0; ad],
            timed_out: false,
            frame: 0,
            frozen: None,
            state_seq: 0,
            other_seq: 0,
            queue: Vec::new(),
            started: false,
        }
    }

    fn faults(&self) -> Faults {
        self.faults.lock().expect("faults lock").clone()
    }

    fn run(&mut self, stop: &AtomicBool) {
        let period = millis(1e3 / self.config.rate_hz.unwrap_or(1.0 / self.task.info().dt).max(1e-3))
            .max(Duration::from_micros(100));
        let mut next_tick = Instant::now() + period;
        let mut buf = [0u8; MAX_DATAGRAM + 64];
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            let mut wait = Duration::from_millis(1);
            if self.config.clock == ClockMode::Realtime {
                wait = wait.min(next_tick.saturating_duration_since(now));
            }
            if let Some(due) = self.queue.iter().map(|o| o.due).min() {
                wait = wait.min(due.saturating_duration_since(now));
            }
            let _ = self.socket.set_read_timeout(Some(wait.max(Duration::from_micros(50))));
            if let Ok((n, from)) = self.socket.recv_from(&mut buf) {
                let bytes = buf[..n].to_vec();
                self.on_datagram(&bytes, from);
            }
            self.watchdog();
            if self.config.clock == ClockMode::Realtime && Instant::now() >= next_tick {
                next_tick += period;
                if Instant::now() > next_tick {
                    next_tick = Instant::now() + period;
                }
                if self.started {
                    self.step_and_publish();
                }
            }
            self.flush();
        }
    }

    fn on_datagram(&mut self, bytes: &[u8], from: SocketAddr) {
        if self.faults().dead_link {
            self.stats.dead_link_drops.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let (header, msg) = match protocol::decode_with(bytes, self.key.as_ref()) {
            Ok(m) => m,
            Err(DecodeError::Unauthenticated | DecodeError::BadTag) => {
                let n = self.stats.unauthenticated.fetch_add(1, Ordering::Relaxed) + 1;
                log_refused(n, "authentication failed", from);
                return;
            }
            Err(_) => {
                self.stats.malformed.fetch_add(1, Ordering::Relaxed);
                return;
            }
        };
        if self.key.is_some() {
            if self.windows.len() >= 1024 && !self.windows.contains_key(&from) {
                // Bounded memory under a flood of authenticated senders (only
                // key holders get here); the peer's window is kept.
                let peer = self.peer.and_then(|p| self.windows.remove(&p).map(|w| (p, w)));
                self.windows.clear();
                self.windows.extend(peer);
            }
            if !self.windows.entry(from).or_default().accept(header.kind, header.seq) {
                let n = self.stats.replayed.fetch_add(1, Ordering::Relaxed) + 1;
                log_refused(n, &format!("replayed {:?} seq {}", header.kind, header.seq), from);
                return;
            }
        }
        let is_peer = Some(from) == self.peer;
        let refused = match msg {
            Message::Command(_) | Message::Release(_) => !is_peer,
            Message::Reset(_) => !is_peer && self.pinned(),
            _ => false,
        };
        if refused {
            let n = self.stats.foreign_peer.fetch_add(1, Ordering::Relaxed) + 1;
            log_refused(n, "not the peer of the session in progress", from);
            return;
        }
        if is_peer || matches!(msg, Message::Reset(_)) {
            self.peer_heard = Some(Instant::now());
        }
        match msg {
            Message::Release(_) => {
                // The session is over: hold still, forget the peer.
                self.stats.releases.fetch_add(1, Ordering::Relaxed);
                self.command.iter_mut().for_each(|c| *c = 0.0);
                self.applied.iter_mut().for_each(|c| *c = 0.0);
                *self.stats.applied.lock().expect("applied lock") = self.applied.clone();
                self.started = false;
                self.peer = None;
                self.peer_heard = None;
                self.queue.clear();
            }
            Message::Reset(r) => {
                self.peer = Some(from);
                self.stats.resets.fetch_add(1, Ordering::Relaxed);
                self.task.reset(r.seed);
                self.last_command_seq = None;
                self.last_command_at = None;
                self.command.iter_mut().for_each(|c| *c = 0.0);
                self.applied.iter_mut().for_each(|c| *c = 0.0);
                self.timed_out = false;
                self.started = true;
                self.frame += 1;
                self.send_natnet(self.frame);
                let obs = self.observe();
                let ack = ResetAck {
                    seed: r.seed,
                    task: self.task.info().name.into(),
                    obs_dim: self.task.info().obs_dim as u32,
                    action_dim: self.task.info().action_dim as u32,
                    horizon: self.task.info().horizon as u32,
                    dt: self.task.info().dt,
                    obs,
                    frame: self.frame,
                    next_state_seq: self.state_seq,
                };
                self.send_now(Message::ResetAck(ack));
            }
            Message::Command(c) => {
                self.stats.commands.fetch_add(1, Ordering::Relaxed);
                if self.last_command_seq.is_some_and(|s| header.seq <= s) {
                    self.stats.stale_commands.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                self.last_command_seq = Some(header.seq);
                self.last_command_at = Some(Instant::now());
                self.timed_out = false;
                if c.stop {
                    self.stats.stop_commands.fetch_add(1, Ordering::Relaxed);
                }
                self.set_command(&c);
                if self.config.clock == ClockMode::Lockstep {
                    self.step_and_publish();
                }
            }
            // A robot ignores what robots send.
            Message::State(_) | Message::ResetAck(_) | Message::Mass(_) => {}
        }
    }

    /// The session is pinned to the peer: it has one, and heard from it
    /// within the session time-out (never shorter than the command
    /// time-out). Episodes ending do not release it; only the peer's
    /// `release` or its silence does (a bridge that died releases the robot
    /// once its watchdog has stopped the machine).
    fn pinned(&self) -> bool {
        let timeout = millis(self.config.session_timeout_ms.max(self.config.command_timeout_ms));
        self.peer.is_some() && self.peer_heard.is_some_and(|t| t.elapsed() <= timeout)
    }

    fn set_command(&mut self, c: &Command) {
        let ad = self.task.info().action_dim;
        for i in 0..ad {
            let v = c.velocity.get(i).copied().unwrap_or(0.0);
            self.command[i] = if c.stop || !v.is_finite() { 0.0 } else { v };
        }
    }

    fn watchdog(&mut self) {
        let timeout = millis(self.config.command_timeout_ms);
        if let Some(at) = self.last_command_at {
            let since = at.elapsed();
            if !self.timed_out && since > timeout {
                self.timed_out = true;
                self.command.iter_mut().for_each(|c| *c = 0.0);
                self.applied.iter_mut().for_each(|c| *c = 0.0);
                *self.stats.applied.lock().expect("applied lock") = self.applied.clone();
                self.stats.watchdog_trips.fetch_add(1, Ordering::Relaxed);
                self.stats.last_stop_delay_us.store(since.as_micros() as u64, Ordering::Relaxed);
            }
        }
    }

    fn observe(&mut self) -> Vec<f32> {
        let mut obs = vec![0.0; self.task.info().obs_dim];
        self.task.observe(&mut obs);
        obs
    }

    fn step_and_publish(&mut self) {
        if !self.task.done() {
            self.applied.copy_from_slice(&self.command);
            if self.timed_out {
                self.applied.iter_mut().for_each(|c| *c = 0.0);
            }
            let a = self.applied.clone();
            self.task.step(&a);
            self.stats.steps.fetch_add(1, Ordering::Relaxed);
            *self.stats.applied.lock().expect("applied lock") = self.applied.clone();
        }
        let faults = self.faults();
        let mut obs = self.observe();
        let mut frame = self.frame + 1;
        if faults.frozen_sensor {
            let (f, o) = self.frozen.get_or_insert_with(|| (frame - 1, obs.clone())).clone();
            frame = f;
            obs = o;
        } else {
            self.frozen = None;
            self.frame = frame;
        }
        if !faults.frozen_sensor && !faults.dead_link {
            self.send_natnet(frame);
        }
        let done = self.task.done();
        let state = State {
            step: self.task.t() as u32,
            frame,
            obs,
            applied: self.applied.clone(),
            command_seq: self.last_command_seq.unwrap_or(0),
            done,
            achievement: if done { Some(self.task.achievement()) } else { None },
            timed_out: self.timed_out,
        };
        self.publish_state(state, &faults);
        if let Some(kg) = moved_mass(self.task.as_ref()) {
            self.send_now(Message::Mass(Mass { kg, step: self.task.t() as u32 }));
        }
    }

    fn send_natnet(&self, frame: u64) {
        let Some(addr) = self.config.natnet_out else {
            return;
        };
        let Some(q) = self.task.chain_angles() else {
            return;
        };
        let f = crate::natnet::chain_frame(frame as i32, &q);
        let _ = self.socket.send_to(&crate::natnet::encode_frame(&f, crate::natnet::Version::V4_1), addr);
    }

    fn publish_state(&mut self, state: State, faults: &Faults) {
        self.stats.states_generated.fetch_add(1, Ordering::Relaxed);
        let seq = self.state_seq;
        self.state_seq = self.state_seq.wrapping_add(1);
        if faults.drop_rate > 0.0 && self.rng.random::<f64>() < faults.drop_rate {
            self.stats.states_dropped.fetch_add(1, Ordering::Relaxed);
            self.stats.dropped_seqs.lock().expect("dropped lock").push(seq);
            return;
        }
        let Ok(bytes) = protocol::encode_with(seq, monotonic_us(), &Message::State(state), self.key.as_ref()) else {
            return;
        };
        let mut delay = faults.delay_ms.max(0.0);
        if faults.jitter_ms > 0.0 {
            delay += faults.jitter_ms * self.rng.random::<f64>();
        }
        if faults.reorder_rate > 0.0 && self.rng.random::<f64>() < faults.reorder_rate {
            // Held back by more than a control period: the next one overtakes.
            delay += 2.0 * self.task.info().dt * 1e3;
            self.stats.states_reordered.fetch_add(1, Ordering::Relaxed);
        }
        let due = Instant::now() + millis(delay);
        let dup = faults.duplicate_rate > 0.0 && self.rng.random::<f64>() < faults.duplicate_rate;
        if dup {
            self.stats.states_duplicated.fetch_add(1, Ordering::Relaxed);
            self.queue.push(Outgoing { due, bytes: bytes.clone() });
        }
        self.queue.push(Outgoing { due, bytes });
        self.flush();
    }

    fn send_now(&mut self, msg: Message) {
        let seq = self.other_seq;
        self.other_seq = self.other_seq.wrapping_add(1);
        if let Ok(bytes) = protocol::encode_with(seq, monotonic_us(), &msg, self.key.as_ref()) {
            self.queue.push(Outgoing { due: Instant::now(), bytes });
            self.flush();
        }
    }

    fn flush(&mut self) {
        let Some(peer) = self.peer else {
            self.queue.clear();
            return;
        };
        let dead = self.faults().dead_link;
        let now = Instant::now();
        // Stable order by due time.
        self.queue.sort_by_key(|o| o.due);
        let mut i = 0;
        while i < self.queue.len() {
            if self.queue[i].due <= now {
                let o = self.queue.remove(i);
                if dead {
                    self.stats.dead_link_drops.fetch_add(1, Ordering::Relaxed);
                } else {
                    let _ = self.socket.send_to(&o.bytes, peer);
                }
            } else {
                i += 1;
            }
        }
    }
}

/// A duration of `ms` milliseconds that never panics: NaN or negative → 0,
/// anything above an hour → an hour (a configuration file may hold any
/// number; the command line validates its own).
fn millis(ms: f64) -> Duration {
    if ms.is_nan() || ms <= 0.0 {
        return Duration::ZERO;
    }
    Duration::from_secs_f64(ms.min(3.6e6) / 1e3)
}

/// The kind byte of a datagram, for tools that only route.
pub fn peek_kind(bytes: &[u8]) -> Option<Kind> {
    bytes.get(5).and_then(|b| Kind::from_u8(*b))
}
