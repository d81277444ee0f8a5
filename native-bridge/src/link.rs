//! The bridge's side of the robot link: resets, commands, and the latest
//! state with sequence-gap accounting.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use crate::protocol::{Command, Mass, Message, Release, Reset, ResetAck, State};
use crate::transport::{StatsSnapshot, Transport, TransportError};

/// Link statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    pub commands_sent: u64,
    pub states_received: u64,
    /// State packets missing from sequence gaps (`seq − last − 1` summed).
    pub states_lost: u64,
    /// State packets that arrived with an old or repeated sequence number
    /// (duplicates, reordered late arrivals); dropped.
    pub states_late: u64,
    /// Largest single gap.
    pub max_gap: u32,
    /// `reset_ack`s whose seed was not the one of our `reset` (ignored).
    pub ack_seed_mismatch: u64,
    /// Stop commands sent by the stop guard ([`StopSender`]).
    pub stops_sent: u64,
    pub transport: StatsSnapshot,
}

/// How many times a stop is sent when the control loop ends (each a new
/// command `seq`, [`STOP_SPACING`] apart), so one lost datagram does not
/// leave the machine moving until its watchdog fires.
pub const STOP_REPEATS: u32 = 3;
/// Pause between the repeated stops.
pub const STOP_SPACING: Duration = Duration::from_millis(2);

/// Sends the stop command on the link's command stream, from anywhere (a
/// `Drop` guard, an error path): shares the transport and the command
/// sequence counter with its [`RobotLink`].
#[derive(Clone)]
pub struct StopSender {
    transport: Arc<dyn Transport>,
    command_seq: Arc<AtomicU32>,
    sent: Arc<AtomicU64>,
}

impl StopSender {
    /// Send `{"velocity": [0; action_dim], "stop": true}` [`STOP_REPEATS`]
    /// times; returns how many went out (errors are ignored: this runs on
    /// the way out, when nothing else can be done).
    pub fn send_stop(&self, action_dim: usize) -> u32 {
        let mut ok = 0;
        for i in 0..STOP_REPEATS {
            if i > 0 {
                std::thread::sleep(STOP_SPACING);
            }
            let seq = self.command_seq.fetch_add(1, Ordering::Relaxed).wrapping_add(1);
            let msg = Message::Command(Command { velocity: vec![0.0; action_dim], stop: true });
            if self.transport.send(seq, &msg).is_ok() {
                ok += 1;
                self.sent.fetch_add(1, Ordering::Relaxed);
            }
        }
        ok
    }
}

/// Sends the stop ([`StopSender::send_stop`]) when dropped: on every way out
/// of the control loop — a normal end, an error returned with `?`, a panic
/// unwinding through it.
pub struct StopGuard {
    sender: StopSender,
    action_dim: usize,
}

impl StopGuard {
    pub fn new(sender: StopSender, action_dim: usize) -> Self {
        Self { sender, action_dim }
    }
}

impl Drop for StopGuard {
    fn drop(&mut self) {
        self.sender.send_stop(self.action_dim);
    }
}

/// What the latest poll produced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PollResult {
    /// A state with a newer sensor frame than at the previous poll arrived.
    pub fresh_sensor: bool,
    /// A state answering (or following) the awaited command arrived.
    pub answered: bool,
    /// Largest gap of lost state packets seen in this poll.
    pub lost_in_gap: u32,
}

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("transport: {0}")]
    Transport(#[from] TransportError),
    #[error("the robot did not acknowledge the reset after {0} attempts")]
    NoResetAck(u32),
    #[error("interrupted (signal)")]
    Interrupted,
}

/// The robot as the bridge sees it.
pub struct RobotLink {
    transport: Arc<dyn Transport>,
    command_seq: Arc<AtomicU32>,
    stops_sent: Arc<AtomicU64>,
    interrupt: Option<Arc<AtomicBool>>,
    /// A state's `step` went backwards within the episode: the robot started
    /// another episode under us.
    restarted: bool,
    reset_seq: u32,
    last_state_seq: Option<u32>,
    next_expected: Option<u32>,
    latest: Option<State>,
    last_frame: u64,
    mass: Option<Mass>,
    stats: LinkStats,
    sent_at: Vec<(u32, Instant)>,
    /// Command → state latencies (µs) of answered commands, when enabled.
    pub latencies_us: Option<Vec<u64>>,
    /// Sequence number of the next `release` (its own stream).
    release_seq: u32,
    /// The session was ended ([`RobotLink::release`]); a drop does not send
    /// it again.
    released: bool,
    /// Joint state from motion capture, overriding the robot's own.
    mocap: Option<crate::natnet::MocapReceiver>,
    mocap_frame: Option<i32>,
    prev_mocap_obs: Option<Vec<f32>>,
}

impl RobotLink {
    pub fn new(transport: Box<dyn Transport>) -> Self {
        Self {
            transport: Arc::from(transport),
            command_seq: Arc::new(AtomicU32::new(0)),
            stops_sent: Arc::new(AtomicU64::new(0)),
            interrupt: None,
            restarted: false,
            reset_seq: 0,
            last_state_seq: None,
            next_expected: None,
            latest: None,
            last_frame: 0,
            mass: None,
            stats: LinkStats::default(),
            sent_at: Vec::new(),
            latencies_us: None,
            release_seq: 0,
            released: false,
            mocap: None,
            mocap_frame: None,
            prev_mocap_obs: None,
        }
    }

    pub fn stats(&self) -> LinkStats {
        LinkStats {
            transport: self.transport.stats(),
            stops_sent: self.stops_sent.load(Ordering::Relaxed),
            ..self.stats
        }
    }

    /// A handle that sends the stop command on this link's command stream.
    pub fn stop_sender(&self) -> StopSender {
        StopSender {
            transport: self.transport.clone(),
            command_seq: self.command_seq.clone(),
            sent: self.stops_sent.clone(),
        }
    }

    /// A flag (set by a signal handler) that makes [`RobotLink::reset`] give
    /// up at once with [`LinkError::Interrupted`].
    pub fn set_interrupt(&mut self, flag: Arc<AtomicBool>) {
        self.interrupt = Some(flag);
    }

    fn interrupted(&self) -> bool {
        self.interrupt.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// The robot's `step` went backwards since the reset: another episode
    /// was started on it (the episode in progress is void).
    pub fn episode_restarted(&self) -> bool {
        self.restarted
    }

    /// Take joint angles and velocities (`obs[0..3]`, `obs[3..6]`) from
    /// motion capture instead of the robot's state, and judge sensor
    /// freshness by the motion-capture frame number.
    pub fn set_mocap(&mut self, rx: crate::natnet::MocapReceiver) {
        self.mocap = Some(rx);
    }

    pub fn mocap(&self) -> Option<&crate::natnet::MocapReceiver> {
        self.mocap.as_ref()
    }

    /// Patch `obs` with the newest motion-capture joint state; true if a new
    /// frame arrived.
    fn apply_mocap(&mut self, obs: &mut [f32]) -> Result<bool, LinkError> {
        let Some(rx) = self.mocap.as_mut() else {
            return Ok(false);
        };
        let js = rx.latest().map_err(TransportError::from)?;
        if let Some(js) = js {
            self.mocap_frame = Some(js.frame_number);
            if obs.len() >= 6 {
                for i in 0..3 {
                    obs[i] = js.angles[i] as f32;
                    obs[3 + i] = js.velocities[i] as f32;
                }
            }
            return Ok(true);
        }
        Ok(false)
    }

    /// Sequence number of the newest state received.
    pub fn last_state_seq(&self) -> Option<u32> {
        self.last_state_seq
    }

    pub fn latest(&self) -> Option<&State> {
        self.latest.as_ref()
    }

    pub fn mass(&self) -> Option<&Mass> {
        self.mass.as_ref()
    }

    /// Start an episode: send `Reset` until acknowledged (`attempts` tries,
    /// `timeout` each). Only an ack whose seed equals ours (as a u64) counts;
    /// another is counted (`ack_seed_mismatch`), reported once, and ignored.
    pub fn reset(&mut self, seed: u64, attempts: u32, timeout: Duration) -> Result<ResetAck, LinkError> {
        self.latest = None;
        self.mass = None;
        self.restarted = false;
        self.sent_at.clear();
        for _ in 0..attempts {
            if self.interrupted() {
                return Err(LinkError::Interrupted);
            }
            let seq = self.reset_seq;
            self.reset_seq = self.reset_seq.wrapping_add(1);
            self.transport.send(seq, &Message::Reset(Reset { seed }))?;
            let deadline = Instant::now() + timeout;
            while let Some(left) = deadline.checked_duration_since(Instant::now()) {
                match self.transport.recv(left)? {
                    Some((_, Message::ResetAck(mut ack))) if ack.seed == seed => {
                        // States drained while waiting belong to the previous
                        // episode (answers to its final stop commands).
                        self.latest = None;
                        self.restarted = false;
                        self.last_frame = ack.frame;
                        self.next_expected = Some(ack.next_state_seq);
                        if let Some(rx) = self.mocap.as_mut() {
                            rx.reset_velocity();
                        }
                        let mut obs = std::mem::take(&mut ack.obs);
                        self.apply_mocap(&mut obs)?;
                        ack.obs = obs;
                        if self.mocap.is_some() && ack.obs.len() >= 6 {
                            self.prev_mocap_obs = Some(ack.obs[..6].to_vec());
                        }
                        // The robot restarts its command stream check at a
                        // reset; ours continues, which it accepts (newer).
                        return Ok(ack);
                    }
                    Some((_, Message::ResetAck(ack))) => {
                        self.stats.ack_seed_mismatch += 1;
                        if self.stats.ack_seed_mismatch == 1 {
                            eprintln!(
                                "tawdi: reset_ack for seed {:?}, expected {seed:?}: ignored (the robot must echo the seed string)",
                                ack.seed.to_string()
                            );
                        }
                    }
                    Some((h, Message::State(s))) => self.on_state(h.seq, s),
                    Some(_) => {}
                    None => break,
                }
                if self.interrupted() {
                    return Err(LinkError::Interrupted);
                }
            }
        }
        let t = self.transport.stats();
        eprintln!(
            "tawdi: no reset_ack after {attempts} attempts (refused meanwhile: {} malformed, {} unauthenticated, \
             {} replayed, {} from other addresses, {} acks for another seed). Is the robot running at that \
             address, with the same key setting? A robot with a key ignores unauthenticated resets; a bridge \
             without one counts the robot's authenticated answers as malformed. A robot pinned to another \
             bridge refuses the reset until that bridge releases it or falls silent.",
            t.malformed, t.unauthenticated, t.replayed, t.foreign_peer, self.stats.ack_seed_mismatch
        );
        Err(LinkError::NoResetAck(attempts))
    }

    /// End the session with the robot: send `release` [`STOP_REPEATS`]
    /// times (each a new `seq`, [`STOP_SPACING`] apart), after which the
    /// robot holds still and accepts another peer (`docs/protocol.md`, "The
    /// robot's peer"). Returns how many went out. Sent once per link: by the
    /// commands when they end, else when the link is dropped. A robot that
    /// misses all of them keeps the pin until its session time-out.
    pub fn release(&mut self) -> u32 {
        if self.released {
            return 0;
        }
        self.released = true;
        let mut ok = 0;
        for i in 0..STOP_REPEATS {
            if i > 0 {
                std::thread::sleep(STOP_SPACING);
            }
            let seq = self.release_seq;
            self.release_seq = self.release_seq.wrapping_add(1);
            if self.transport.send(seq, &Message::Release(Release {})).is_ok() {
                ok += 1;
            }
        }
        ok
    }

    /// Send a (safe) command; returns its sequence number.
    pub fn send_command(&mut self, velocity: &[f32], stop: bool) -> Result<u32, LinkError> {
        let seq = self.command_seq.fetch_add(1, Ordering::Relaxed).wrapping_add(1);
        let msg = Message::Command(Command { velocity: velocity.to_vec(), stop });
        self.transport.send(seq, &msg)?;
        self.stats.commands_sent += 1;
        if self.latencies_us.is_some() {
            self.sent_at.push((seq, Instant::now()));
            if self.sent_at.len() > 64 {
                self.sent_at.remove(0);
            }
        }
        Ok(seq)
    }

    fn on_state(&mut self, seq: u32, s: State) {
        if let Some(next) = self.next_expected {
            if seq < next {
                self.stats.states_late += 1;
                return;
            }
            let gap = seq - next;
            self.stats.states_lost += gap as u64;
            self.stats.max_gap = self.stats.max_gap.max(gap);
        }
        if self.latest.as_ref().is_some_and(|l| s.step < l.step) {
            self.restarted = true;
        }
        self.last_state_seq = Some(seq);
        self.next_expected = Some(seq.wrapping_add(1));
        self.stats.states_received += 1;
        if let Some(lat) = self.latencies_us.as_mut()
            && let Some(pos) = self.sent_at.iter().position(|(q, _)| *q == s.command_seq)
        {
            lat.push(self.sent_at[pos].1.elapsed().as_micros() as u64);
            self.sent_at.drain(..=pos);
        }
        self.latest = Some(s);
    }

    /// Receive until a state answering command `awaited` (or newer) arrives,
    /// or `deadline`; then take whatever else is already queued.
    pub fn poll(&mut self, awaited: Option<u32>, deadline: Instant) -> Result<PollResult, LinkError> {
        let mut result = PollResult::default();
        let lost_before = self.stats.states_lost;
        let mut max_gap_here = 0u32;
        let answered = |l: &Option<State>| match (awaited, l) {
            (Some(a), Some(s)) => s.command_seq >= a,
            (None, _) => true,
            _ => false,
        };
        loop {
            let now = Instant::now();
            let done = answered(&self.latest);
            let wait = if done || now >= deadline { Duration::ZERO } else { deadline - now };
            let got = if wait.is_zero() {
                // Drain without blocking (a minimal wait).
                self.transport.recv(Duration::ZERO)?
            } else {
                self.transport.recv(wait)?
            };
            match got {
                Some((h, Message::State(s))) => {
                    let before = self.stats.states_lost;
                    self.on_state(h.seq, s);
                    max_gap_here = max_gap_here.max((self.stats.states_lost - before) as u32);
                }
                Some((_, Message::Mass(m))) => self.mass = Some(m),
                Some(_) => {}
                None => {
                    if done || Instant::now() >= deadline {
                        break;
                    }
                }
            }
        }
        let _ = lost_before;
        result.answered = answered(&self.latest);
        result.lost_in_gap = max_gap_here;
        if self.mocap.is_some() {
            if let Some(mut s) = self.latest.take() {
                let mut obs = std::mem::take(&mut s.obs);
                let patched = self.apply_mocap(&mut obs);
                s.obs = obs;
                self.latest = Some(s);
                result.fresh_sensor = patched?;
            } else {
                result.fresh_sensor = self.apply_mocap(&mut [])?;
            }
            // A state arriving without a new frame keeps the last frame's values.
            if !result.fresh_sensor
                && let (Some(s), Some(prev)) = (self.latest.as_mut(), self.prev_mocap_obs.as_ref())
                && s.obs.len() >= 6
            {
                s.obs[..6].copy_from_slice(prev);
            }
            if let Some(s) = &self.latest
                && s.obs.len() >= 6
            {
                self.prev_mocap_obs = Some(s.obs[..6].to_vec());
            }
        } else if let Some(s) = &self.latest
            && s.frame > self.last_frame
        {
            result.fresh_sensor = true;
            self.last_frame = s.frame;
        }
        Ok(result)
    }
}

impl Drop for RobotLink {
    /// A link dropped without [`RobotLink::release`] (an error, a panic)
    /// still ends its session.
    fn drop(&mut self) {
        self.release();
    }
}
