//! One episode on the robot: the control loop of the bridge.
//!
//! Each tick, on the control thread, at an absolute deadline
//! ([`crate::clock::Ticker`]):
//!
//! 1. take the state answering the previous command (waiting at most half a
//!    period), counting sequence gaps and sensor freshness;
//! 2. the actor labels the observation: `a_t^D` from the scripted
//!    demonstrator or the teleoperator, `π(s_t)` from a policy, or the
//!    recorded command for a replay;
//! 3. the disturbance is added *before* the safety layer — the executed
//!    command is `a_t^D + ε_t`, `ε_t ~ N(0, Σ_k)` (Eq. (prob_traj_noise)) —
//!    and the clean `a_t^D` stays the label;
//! 4. the safety layer turns it into a safe velocity, which is sent;
//! 5. the step (observation, label, executed, flags) is written and flushed.
//!
//! The recorded `executed` is the command *before* the safety layer (the
//! core's convention: before actuator clamping); what the limiter did is in
//! the flags ([`crate::safety::flags`]), and the replay reproduces it by
//! running the same layer again.
//!
//! **A stop on every exit path.** A [`StopGuard`] is armed before the reset:
//! whenever the loop ends — the horizon, an abort (link silence, a
//! non-finite observation, the robot restarting the episode, a signal, the
//! operator), an error returned with `?`, or a panic unwinding — it sends the
//! stop command [`crate::link::STOP_REPEATS`] times. SIGINT/SIGTERM set a flag
//! ([`install_signal_flag`]) that the loop checks every tick.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tawdi::alg1::EpisodeSeeds;
use tawdi::dataset::{EpisodeFooter, EpisodeHeader, Rollout, StepRecord, Trajectory};
use tawdi::rng::rng_from_seed;
use tawdi::task::Demonstrator;
use tawdi::{Disturbance, Policy, TaskKind};

use crate::clock::{LoopStats, Ticker};
use crate::link::{LinkError, LinkStats, RobotLink, StopGuard};
use crate::protocol::ResetAck;
use crate::recorder::{EpisodeRecorder, RecordError};
use crate::safety::{SafetyCounters, SafetyLayer, StopReason, TickInputs, flags};
use crate::teleop::{Teleop, TeleopInput};

/// Who chooses the commands.
pub enum Actor {
    /// A scripted demonstrator `π_{θ^D}` (labels any observation).
    Demonstrator(Box<dyn Demonstrator>),
    /// A human operator.
    Teleop(Box<dyn Teleop>),
    /// A learned policy `π_θ`.
    Policy(Policy),
    /// Recorded commands, replayed one per step.
    Replay(Vec<Vec<f32>>),
}

impl Actor {
    pub fn name(&self) -> String {
        match self {
            Actor::Demonstrator(d) => d.name().to_string(),
            Actor::Teleop(t) => format!("teleop:{}", t.name()),
            Actor::Policy(_) => "policy".into(),
            Actor::Replay(_) => "replay".into(),
        }
    }

    fn rollout(&self) -> Rollout {
        match self {
            Actor::Policy(_) => Rollout::Learner,
            _ => Rollout::Demonstrator,
        }
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct EpisodeSpec {
    pub iteration: usize,
    pub episode: usize,
    pub seeds: EpisodeSeeds,
    /// Σ_k injected on demonstrations (ignored for policies and replays).
    pub disturbance: Disturbance,
    pub rate_hz: f64,
    /// Record to `<dir>/<name>.jsonl`.
    pub record: Option<(PathBuf, String)>,
    /// Whether a complete `<name>.jsonl` already there may be replaced
    /// (`record --overwrite`); otherwise the episode refuses to start.
    pub replace_recording: bool,
    /// Stop after this many steps even if the robot does not say done.
    pub max_steps: Option<usize>,
    /// End the episode (aborted) after this long without an answer from the
    /// robot. (The safety layer has stopped it long before: `max_stale_ticks`.)
    pub abort_after_silence: Duration,
    /// How long to wait for the state answering a command. `None`: half a
    /// control period (a late state is used at the next tick and the step is
    /// flagged `STALE_OBSERVATION`). A longer wait makes the loop strictly
    /// lockstep with an emulator (deterministic under CPU load; a slow answer
    /// costs an overrun instead of a stale observation).
    pub answer_timeout: Option<Duration>,
    /// The task the robot must serve: its reset acknowledgement is checked
    /// against it on every reset ([`check_robot`]; default
    /// [`crate::emulator::DEFAULT_TASK`]).
    pub task: TaskKind,
    /// Set by a signal handler ([`install_signal_flag`]): the episode ends
    /// (aborted, the stop sent) at the next tick.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// Why an episode ended before its horizon, as its end line records it
/// (`abort_reason`, beside `"aborted": true`): the text is the
/// [`Display`](std::fmt::Display) of the reason, the very strings the bridge
/// has always written, and reads back with [`FromStr`](std::str::FromStr) or
/// serde (a string), so old episode files still read. A text this build does
/// not know (another version's, another recorder's) is kept as written
/// ([`AbortReason::Other`]): reading never fails.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AbortReason {
    /// SIGINT or SIGTERM ([`install_signal_flag`]).
    #[error("interrupted by a signal")]
    Interrupted,
    /// The robot's step counter went backwards (another peer reset it).
    #[error("the robot restarted the episode (its step went backwards)")]
    EpisodeRestarted,
    /// A state whose observation has `entries` values, its reset
    /// acknowledgement `expected`.
    #[error("the robot's state has {entries} observation entries, its reset_ack {expected} (at step {step})")]
    StateShape { entries: usize, expected: usize, step: usize },
    /// `obs[index]` is NaN or infinite.
    #[error("non-finite observation from the robot (obs[{index}] at step {step})")]
    NonFiniteObservation { index: usize, step: usize },
    /// No answer for longer than `abort_after_silence` (`seconds` is
    /// written to a tenth of a second).
    #[error("no state from the robot for {ticks} ticks ({seconds:.1} s)")]
    Silence { ticks: u32, seconds: f64 },
    /// The operator's quit button.
    #[error("operator quit")]
    OperatorQuit,
    /// The step limit was reached with the robot silent for the last
    /// `ticks` ticks: no demonstration of the task.
    #[error("no state from the robot in the last {ticks} ticks of the episode")]
    SilentEnd { ticks: u32 },
    /// The episode ended before its first step.
    #[error("no step was taken")]
    NoStep,
    /// A recorded reason this build does not know, as written.
    #[error("{0}")]
    Other(String),
}

impl AbortReason {
    /// The reason recorded in an episode's end line, if it was aborted.
    pub fn of_footer(footer: &EpisodeFooter) -> Option<Self> {
        let aborted = footer.extra.get("aborted").and_then(|v| v.as_bool()).unwrap_or(false);
        let reason = footer.extra.get("abort_reason").and_then(|v| v.as_str());
        match (aborted, reason) {
            (_, Some(r)) => Some(r.parse().unwrap_or_else(|never: std::convert::Infallible| match never {})),
            (true, None) => Some(Self::Other(String::new())),
            (false, None) => None,
        }
    }
}

/// The fields of `text` between the literal `parts` (`parts.len() - 1` of
/// them), if `text` is `parts[0] field parts[1] field … parts[n]`.
fn fields<'a>(text: &'a str, parts: &[&str]) -> Option<Vec<&'a str>> {
    let (first, rest) = parts.split_first()?;
    let mut text = text.strip_prefix(first)?;
    let mut out = Vec::with_capacity(rest.len());
    for (i, part) in rest.iter().enumerate() {
        // The last part ends the text; the others are the next occurrence.
        let end = if i + 1 == rest.len() { text.strip_suffix(part)?.len() } else { text.find(part)? };
        out.push(&text[..end]);
        text = &text[end + part.len()..];
    }
    text.is_empty().then_some(out)
}

impl std::str::FromStr for AbortReason {
    type Err = std::convert::Infallible;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        // A number as the reason writes it (a plain unsigned decimal).
        fn n<T: std::str::FromStr>(s: &str) -> Option<T> {
            s.bytes().all(|b| b.is_ascii_digit()).then(|| s.parse().ok()).flatten()
        }
        let parsed = match text {
            "interrupted by a signal" => Some(Self::Interrupted),
            "the robot restarted the episode (its step went backwards)" => Some(Self::EpisodeRestarted),
            "operator quit" => Some(Self::OperatorQuit),
            "no step was taken" => Some(Self::NoStep),
            _ => None,
        }
        .or_else(|| {
            let f =
                fields(text, &["the robot's state has ", " observation entries, its reset_ack ", " (at step ", ")"])?;
            Some(Self::StateShape { entries: n(f[0])?, expected: n(f[1])?, step: n(f[2])? })
        })
        .or_else(|| {
            let f = fields(text, &["non-finite observation from the robot (obs[", "] at step ", ")"])?;
            Some(Self::NonFiniteObservation { index: n(f[0])?, step: n(f[1])? })
        })
        .or_else(|| {
            let f = fields(text, &["no state from the robot in the last ", " ticks of the episode"])?;
            Some(Self::SilentEnd { ticks: n(f[0])? })
        })
        .or_else(|| {
            let f = fields(text, &["no state from the robot for ", " ticks (", " s)"])?;
            let seconds: f64 = f[1].parse().ok().filter(|s: &f64| s.is_finite() && *s >= 0.0)?;
            // Only the spelling the reason writes, so the text reads back the same.
            (format!("{seconds:.1}") == f[1]).then_some(())?;
            Some(Self::Silence { ticks: n(f[0])?, seconds })
        });
        Ok(parsed.unwrap_or_else(|| Self::Other(text.to_string())))
    }
}

impl serde::Serialize for AbortReason {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for AbortReason {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        Ok(text.parse().unwrap_or_else(|never: std::convert::Infallible| match never {}))
    }
}

/// Make SIGINT and SIGTERM set the returned flag instead of killing the
/// process, so the control loop ends through its stop guard (a second
/// signal kills the process at once, for an operator who insists).
pub fn install_signal_flag() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // Order matters: the conditional shutdown sees the flag still unset
        // on the first signal, set on the second.
        signal_hook::flag::register_conditional_shutdown(sig, 1, flag.clone())?;
        signal_hook::flag::register(sig, flag.clone())?;
    }
    Ok(flag)
}

impl EpisodeSpec {
    pub fn new(seeds: EpisodeSeeds, rate_hz: f64) -> Self {
        Self {
            iteration: 0,
            episode: 0,
            seeds,
            disturbance: Disturbance::zero(0),
            rate_hz,
            record: None,
            replace_recording: false,
            max_steps: None,
            abort_after_silence: Duration::from_secs(3),
            answer_timeout: None,
            task: crate::emulator::DEFAULT_TASK,
            interrupt: None,
        }
    }
}

/// Progress of an episode, for the CLI.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub t: usize,
    pub horizon: usize,
    pub flags: u32,
}

/// What an episode produced.
#[derive(Debug)]
pub struct EpisodeOutcome {
    pub trajectory: Trajectory,
    pub path: Option<PathBuf>,
    /// The observation after the last step.
    pub final_obs: Vec<f32>,
    /// The safe commands sent, one per step.
    pub sent: Vec<Vec<f32>>,
    pub achievement: f64,
    pub moved_mass_kg: Option<f64>,
    pub link: LinkStats,
    pub safety: SafetyCounters,
    pub latched: Option<StopReason>,
    pub loop_stats: LoopStats,
    /// Why the episode ended early, if it did.
    pub aborted: Option<AbortReason>,
    pub duration_s: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    #[error("link: {0}")]
    Link(#[from] LinkError),
    #[error("record: {0}")]
    Record(#[from] RecordError),
    /// The robot's reset acknowledgement names another task (or one this
    /// build does not know: `got` is the wire's text).
    #[error("the robot serves task {got:?}, this episode needs \"{expected}\"")]
    Task { got: String, expected: TaskKind },
    #[error(
        "the robot's task has obs_dim {obs_dim}, action_dim {action_dim}; the actor needs {expected_obs}/{expected_action}"
    )]
    Dimension { obs_dim: usize, action_dim: usize, expected_obs: usize, expected_action: usize },
    /// The reset acknowledgement does not describe a robot of the task's
    /// shape ([`check_robot`]): `field` is the acknowledgement's field.
    #[error(
        "the robot's reset_ack (seed {seed}) says {field} = {got}; task \"{task}\" has {expected}: not this machine"
    )]
    Shape { seed: u64, task: TaskKind, field: &'static str, got: String, expected: String },
}

/// The one check of the robot's shape, made on every reset by
/// [`run_episode`] (so by every command that talks to a robot: record,
/// teleop, deploy, replay): the acknowledgement's task is `task`, its
/// `obs_dim` and `action_dim` are the task's, its observation has `obs_dim`
/// entries, its horizon is at least 1 and at most ten times the task's, and
/// its `dt` is a positive control period of at most a second. (A non-finite
/// entry of the observation is not a shape error: it ends the episode as
/// aborted, the rule of `docs/protocol.md`, "Observations".)
pub fn check_robot(ack: &ResetAck, task: TaskKind) -> Result<(), EpisodeError> {
    // The acknowledgement's task is wire text: parsed here, at the edge.
    if ack.task.parse::<TaskKind>().ok() != Some(task) {
        return Err(EpisodeError::Task { got: ack.task.clone(), expected: task });
    }
    let info = task.info();
    let shape =
        |field, got: String, expected: String| Err(EpisodeError::Shape { seed: ack.seed, task, field, got, expected });
    if ack.obs_dim as usize != info.obs_dim {
        return shape("obs_dim", ack.obs_dim.to_string(), info.obs_dim.to_string());
    }
    if ack.action_dim as usize != info.action_dim {
        return shape("action_dim", ack.action_dim.to_string(), info.action_dim.to_string());
    }
    if ack.obs.len() != info.obs_dim {
        return shape("obs (entries)", ack.obs.len().to_string(), info.obs_dim.to_string());
    }
    if ack.horizon == 0 || ack.horizon as usize > 10 * info.horizon {
        return shape(
            "horizon",
            ack.horizon.to_string(),
            format!("1 ..= {} steps (ten times its {})", 10 * info.horizon, info.horizon),
        );
    }
    if !(ack.dt.is_finite() && ack.dt > 0.0 && ack.dt <= 1.0) {
        return shape("dt", ack.dt.to_string(), "a control period in (0, 1] s".into());
    }
    Ok(())
}

/// Run one episode on the robot behind `link`.
///
/// `operator` supplies the deadman, e-stop and reset buttons when the actor is
/// not itself a teleoperator (deploy); `None` means no buttons (a deadman
/// then reads as released, so a layer that requires it stays stopped).
pub fn run_episode(
    link: &mut RobotLink,
    actor: &mut Actor,
    safety: &mut SafetyLayer,
    mut operator: Option<&mut dyn Teleop>,
    spec: &EpisodeSpec,
    progress: &mut dyn FnMut(Progress),
) -> Result<EpisodeOutcome, EpisodeError> {
    let started = Instant::now();
    // Armed before anything can fail: every way out of this function sends
    // the stop (an early error too — harmless on a robot that stands still).
    let guard = StopGuard::new(link.stop_sender(), safety.num_joints());
    if let Some(f) = &spec.interrupt {
        link.set_interrupt(f.clone());
    }
    let ack = link.reset(spec.seeds.task, 20, Duration::from_millis(250))?;
    check_robot(&ack, spec.task)?;
    let (od, ad, horizon) = (ack.obs_dim as usize, ack.action_dim as usize, ack.horizon as usize);
    if let Actor::Policy(p) = actor
        && (p.obs_dim() != od || p.action_dim() != ad)
    {
        return Err(EpisodeError::Dimension {
            obs_dim: od,
            action_dim: ad,
            expected_obs: p.obs_dim(),
            expected_action: p.action_dim(),
        });
    }
    if safety.num_joints() != ad {
        return Err(EpisodeError::Dimension {
            obs_dim: od,
            action_dim: ad,
            expected_obs: od,
            expected_action: safety.num_joints(),
        });
    }
    let mut obs = ack.obs.clone();
    // The robot was just reset and stands still: the rate limiter starts from
    // zero velocity, not from the end of the previous episode.
    safety.start_episode();
    let name = actor.name();
    if let Actor::Demonstrator(d) = actor {
        d.reset(spec.seeds.demonstrator, &obs);
    }
    // Σ applies to demonstrations only, capped by the safety layer.
    let injects = matches!(actor, Actor::Demonstrator(_) | Actor::Teleop(_));
    let disturbance = if injects && spec.disturbance.dim() == ad {
        safety.config.cap_disturbance(spec.disturbance.clone())
    } else {
        Disturbance::zero(ad)
    };
    let mut header = EpisodeHeader::new(&ack.task, &name, actor.rollout(), od, ad);
    header.iteration = spec.iteration;
    header.episode = spec.episode;
    header.seed = spec.seeds.task;
    header.sigma = disturbance.sigma.rows();
    header.extra.insert("source".into(), "tawdi-bridge".into());
    header.extra.insert("rate_hz".into(), spec.rate_hz.into());
    header.extra.insert("demonstrator_seed".into(), spec.seeds.demonstrator.into());
    header.extra.insert("noise_seed".into(), spec.seeds.noise.into());
    let mut recorder = match &spec.record {
        Some((dir, name)) => Some(EpisodeRecorder::create(dir, name, &header, spec.replace_recording)?),
        None => None,
    };
    let mut trajectory = Trajectory::new(header);
    let mut noise_rng = rng_from_seed(spec.seeds.noise);
    let mut eps = vec![0.0f64; ad];
    let mut label = vec![0.0f32; ad];
    let mut executed = vec![0.0f32; ad];
    let mut sent = Vec::new();
    let mut ticker = Ticker::from_rate_hz(spec.rate_hz);
    let half = ticker.period() / 2;
    let mut awaited: Option<u32> = None;
    let mut last_answer = Instant::now();
    let mut silent = 0u32;
    let mut aborted = None;
    let mut fresh = true;
    let mut after_send: Option<crate::link::PollResult> = None;
    let max_steps = spec.max_steps.unwrap_or(horizon).min(horizon.max(1) * 4);
    let mut t = 0usize;
    let mut received = link.stats().states_received;
    loop {
        let (_, _next) = ticker.wait();
        let mut lost_in_gap = 0;
        if spec.interrupt.as_ref().is_some_and(|f| f.load(Ordering::Relaxed)) {
            aborted = Some(AbortReason::Interrupted);
            break;
        }
        if awaited.is_some() {
            // 1. What arrived since the answer to the last command (nothing
            //    more in lockstep; newer frames from a free-running robot).
            let late = link.poll(None, Instant::now())?;
            let p = after_send.take().unwrap_or_default();
            lost_in_gap = p.lost_in_gap.max(late.lost_in_gap);
            fresh = p.fresh_sensor || late.fresh_sensor;
            if p.answered || late.answered && link.latest().is_some_and(|s| Some(s.command_seq) >= awaited) {
                silent = 0;
                last_answer = Instant::now();
            } else {
                silent += 1;
            }
            if link.episode_restarted() {
                aborted = Some(AbortReason::EpisodeRestarted);
                break;
            }
            if let Some(s) = link.latest() {
                // The robot's shape was checked at the reset; a state of
                // another size is another machine (or a broken one).
                if s.obs.len() != od {
                    aborted = Some(AbortReason::StateShape { entries: s.obs.len(), expected: od, step: t });
                    break;
                }
                obs.clone_from(&s.obs);
                if s.done && s.obs.iter().all(|x| x.is_finite()) {
                    break;
                }
            }
        }
        // Did any state arrive since the previous tick? (Link loss stops the
        // machine after `link_loss_ticks` silent ticks.)
        let now_received = link.stats().states_received;
        safety.note_link(now_received > received || awaited.is_none());
        received = now_received;
        if let Some(i) = obs.iter().position(|x| !x.is_finite()) {
            aborted = Some(AbortReason::NonFiniteObservation { index: i, step: t });
            break;
        }
        if t >= max_steps {
            break;
        }
        if last_answer.elapsed() > spec.abort_after_silence {
            aborted = Some(AbortReason::Silence { ticks: silent, seconds: last_answer.elapsed().as_secs_f64() });
            break;
        }
        // 2. The actor's label.
        let mut buttons = TeleopInput::default();
        let mut replay_done = false;
        match actor {
            Actor::Demonstrator(d) => d.act(&obs, &mut label),
            Actor::Teleop(op) => {
                buttons = op.poll(ad);
                buttons.velocity.resize(ad, 0.0);
                label.copy_from_slice(&buttons.velocity);
            }
            Actor::Policy(p) => p.act(&obs, &mut label),
            Actor::Replay(cmds) => match cmds.get(t) {
                Some(c) if c.len() == ad => label.copy_from_slice(c),
                _ => replay_done = true,
            },
        }
        if replay_done {
            break;
        }
        if let Some(op) = operator.as_deref_mut() {
            let b = op.poll(ad);
            buttons.deadman = b.deadman;
            buttons.estop |= b.estop;
            buttons.reset |= b.reset;
            buttons.quit |= b.quit;
        }
        if buttons.quit {
            aborted = Some(AbortReason::OperatorQuit);
            break;
        }
        if buttons.reset {
            safety.reset();
        }
        if buttons.estop {
            safety.estop();
        }
        // 3. Disturbance before the limiter: executed = a^D + ε.
        disturbance.sample(&mut noise_rng, &mut eps);
        for i in 0..ad {
            executed[i] = label[i] + eps[i] as f32;
        }
        // 4. Safety, then send.
        let inputs = TickInputs { obs: Some(&obs), deadman: buttons.deadman, fresh_sensor: fresh, lost_in_gap };
        let safe = safety.filter(&executed, inputs);
        let seq = link.send_command(&safe.velocity, safe.is_stopped())?;
        awaited = Some(seq);
        // Wait (half a period, or `answer_timeout`) for the state answering this command.
        after_send = Some(link.poll(awaited, Instant::now() + spec.answer_timeout.unwrap_or(half))?);
        let mut step_flags = safe.flags;
        if !fresh {
            step_flags |= flags::STALE_OBSERVATION;
        }
        // 5. Record (JSON has no NaN: a non-finite label or command is logged as 0
        //    with the NON_FINITE flag, the robot got zero anyway).
        let finite = |v: &[f32]| v.iter().map(|x| if x.is_finite() { *x } else { 0.0 }).collect::<Vec<f32>>();
        let (l, e) = (finite(&label), finite(&executed));
        trajectory.push(&obs, &l, &e, step_flags);
        if let Some(r) = recorder.as_mut() {
            r.step(&StepRecord { t, obs: obs.clone(), label: l, executed: e, flags: step_flags })?;
        }
        sent.push(safe.velocity);
        progress(Progress { t, horizon, flags: step_flags });
        t += 1;
    }
    // The loop is over, whatever ended it: stop the machine now (the guard
    // also covers the `?` and panic exits above).
    drop(guard);
    let final_obs = link.latest().map(|s| s.obs.clone()).unwrap_or(obs);
    let moved_mass_kg = link.mass().map(|m| m.kg);
    let achievement = link.latest().and_then(|s| s.achievement).or(moved_mass_kg).unwrap_or(f64::NAN);
    // An episode that reached its step limit with the robot gone silent (a
    // dead link, or a robot taken over by another peer) is not a
    // demonstration of the task (it was saved complete, with no score, i.e.
    // R = f64::MIN in the log): aborted, never trained on.
    if aborted.is_none() && safety.silent_ticks() >= 2 {
        aborted = Some(AbortReason::SilentEnd { ticks: safety.silent_ticks() });
    }
    if aborted.is_none() && trajectory.is_empty() {
        aborted = Some(AbortReason::NoStep);
    }
    let link_stats = link.stats();
    let duration_s = started.elapsed().as_secs_f64();
    let mut footer = EpisodeFooter { steps: trajectory.len(), achievement, extra: Default::default() };
    if let Some(m) = moved_mass_kg {
        footer.extra.insert("moved_mass_kg".into(), m.into());
    }
    footer.extra.insert("duration_s".into(), duration_s.into());
    footer.extra.insert("states_lost".into(), link_stats.states_lost.into());
    footer.extra.insert("states_late".into(), link_stats.states_late.into());
    footer.extra.insert("malformed".into(), link_stats.transport.malformed.into());
    footer.extra.insert("overruns".into(), ticker.stats.overruns.into());
    footer.extra.insert("safety_stops".into(), safety.counters.stopped.into());
    footer.extra.insert("link_lost_ticks".into(), safety.counters.link_lost.into());
    footer.extra.insert("foreign_peer".into(), link_stats.transport.foreign_peer.into());
    footer.extra.insert("unauthenticated".into(), link_stats.transport.unauthenticated.into());
    footer.extra.insert("replayed".into(), link_stats.transport.replayed.into());
    footer.extra.insert("stops_sent".into(), link_stats.stops_sent.into());
    // Always present: false rather than omitted.
    let latched = match safety.latched() {
        Some(r) => serde_json::to_value(r).unwrap_or(serde_json::Value::Bool(true)),
        None => serde_json::Value::Bool(false),
    };
    footer.extra.insert("latched".into(), latched);
    footer.extra.insert("aborted".into(), aborted.is_some().into());
    if let Some(a) = &aborted {
        footer.extra.insert("abort_reason".into(), a.to_string().into());
    }
    trajectory.footer = footer.clone();
    // An episode without a single step (the operator quit at once, the
    // first observation was non-finite) holds no demonstration: its file is
    // removed rather than saved as complete.
    let path = match recorder {
        Some(r) if trajectory.is_empty() => {
            r.discard_empty()?;
            None
        }
        Some(r) => Some(r.finish(&footer)?),
        None => None,
    };
    Ok(EpisodeOutcome {
        trajectory,
        path,
        final_obs,
        sent,
        achievement,
        moved_mass_kg,
        link: link_stats,
        safety: safety.counters,
        latched: safety.latched(),
        loop_stats: ticker.stats,
        aborted,
        duration_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every reason with the exact text the bridge wrote before it was a
    /// type (episode files hold these strings in `abort_reason`).
    fn recorded() -> Vec<(AbortReason, &'static str)> {
        vec![
            (AbortReason::Interrupted, "interrupted by a signal"),
            (AbortReason::EpisodeRestarted, "the robot restarted the episode (its step went backwards)"),
            (
                AbortReason::StateShape { entries: 32, expected: 31, step: 4 },
                "the robot's state has 32 observation entries, its reset_ack 31 (at step 4)",
            ),
            (
                AbortReason::NonFiniteObservation { index: 1, step: 0 },
                "non-finite observation from the robot (obs[1] at step 0)",
            ),
            (AbortReason::Silence { ticks: 30, seconds: 3.1 }, "no state from the robot for 30 ticks (3.1 s)"),
            (AbortReason::OperatorQuit, "operator quit"),
            (AbortReason::SilentEnd { ticks: 5 }, "no state from the robot in the last 5 ticks of the episode"),
            (AbortReason::NoStep, "no step was taken"),
        ]
    }

    #[test]
    fn abort_reasons_keep_their_recorded_text_and_read_back_from_it() {
        for (reason, text) in recorded() {
            assert_eq!(reason.to_string(), text);
            assert_eq!(text.parse::<AbortReason>(), Ok(reason.clone()), "{text}");
            let json = serde_json::to_value(&reason).unwrap();
            assert_eq!(json, serde_json::Value::String(text.into()), "serialised as the same string");
            assert_eq!(serde_json::from_value::<AbortReason>(json).unwrap(), reason);
        }
        // Seconds are written to a tenth of a second, and the text reads back the same.
        let s = AbortReason::Silence { ticks: 31, seconds: 3.04 };
        assert_eq!(s.to_string(), "no state from the robot for 31 ticks (3.0 s)");
        assert_eq!(s.to_string().parse::<AbortReason>().unwrap().to_string(), s.to_string());
    }

    #[test]
    fn an_unknown_abort_reason_is_kept_as_written() {
        for text in [
            "",
            "the robot caught fire",
            "interrupted by a signal ",
            "non-finite observation from the robot (obs[x] at step 0)",
            "no state from the robot for 30 ticks (3.10 s)",
            "no state from the robot for -1 ticks (3.1 s)",
            "the robot's state has 32 observation entries, its reset_ack 31 (at step 4) and more)",
            "non-finite observation from the robot (obs[é",
            "no state from the robot for é ticks (3.1 s)",
        ] {
            let r: AbortReason = text.parse().unwrap();
            assert_eq!(r, AbortReason::Other(text.into()), "{text:?}");
            assert_eq!(r.to_string(), text);
        }
    }

    #[test]
    fn the_reason_of_an_end_line_reads_from_old_files() {
        let line =
            r#"{"kind":"end","steps":3,"achievement":-1.0,"aborted":true,"abort_reason":"interrupted by a signal"}"#;
        let footer: EpisodeFooter = serde_json::from_str(line).unwrap();
        assert_eq!(AbortReason::of_footer(&footer), Some(AbortReason::Interrupted));
        let done: EpisodeFooter =
            serde_json::from_str(r#"{"kind":"end","steps":3,"achievement":-1.0,"aborted":false}"#).unwrap();
        assert_eq!(AbortReason::of_footer(&done), None);
    }
}
