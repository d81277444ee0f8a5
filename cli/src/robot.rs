//! The bridge subcommands of the `tawdi` binary: their flags (clap) and how
//! each drives `tawdi_bridge`. `main.rs` only dispatches.
//!
//! `--task` parses to [`TaskKind`] and `--method` to [`Method`] here, at the
//! edge; the library below sees no task or method names. The episode
//! commands (`record`, `teleop`, `deploy`) share one control-thread loop
//! ([`run_episodes`]).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result, bail};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, ValueEnum};
use tawdi::alg1::{EpisodeSeeds, Method};
use tawdi::{Policy, TaskKind};
use tawdi_bridge::args;
use tawdi_bridge::config::{BridgeConfig, ConnectError, check_unauthenticated};
use tawdi_bridge::emulator::{self, ClockMode};
use tawdi_bridge::episode::{AbortReason, Actor, EpisodeOutcome, EpisodeSpec, Progress, run_episode};
use tawdi_bridge::link::RobotLink;
use tawdi_bridge::recorder::{EpisodeFileError, EpisodeName};
use tawdi_bridge::safety::{SafetyConfig, SafetyLayer};
use tawdi_bridge::teleop::{KeyboardTeleop, ScriptedTeleop, Teleop};
use tawdi_bridge::train::{InjectedSigma, SigmaFile};

/// Options shared by the commands that talk to a robot.
#[derive(Args, Debug, Clone)]
pub struct RobotArgs {
    /// TOML configuration file.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Pre-shared key file (hex) of the authenticated link; overrides
    /// `[auth] key_file` (also `TAWDI_KEY_FILE`, `TAWDI_KEY`).
    #[arg(long)]
    pub key_file: Option<PathBuf>,
    /// The robot's (or emulator's) UDP address; overrides the config.
    #[arg(long)]
    pub robot: Option<SocketAddr>,
    /// Control rate (Hz); default from the config, else 1/dt of the task.
    #[arg(long, value_parser = args::rate_hz)]
    pub rate_hz: Option<f64>,
    /// Task expected on the robot (sets default rate and limits).
    #[arg(long)]
    pub task: Option<TaskKind>,
    /// Receive NatNet motion capture on this address and take the joint
    /// state from it (`[mocap]` in the config for the rest).
    #[arg(long)]
    pub mocap: Option<SocketAddr>,
    /// Frame rate of the motion capture (Hz), the velocities' time base.
    #[arg(long, value_parser = args::mocap_rate_hz)]
    pub mocap_rate_hz: Option<f64>,
    /// No progress bars (or progress lines when stderr is not a terminal).
    #[arg(long)]
    pub quiet: bool,
    /// Talk to a robot on a non-loopback address WITHOUT a key (refused
    /// otherwise). RISK: anyone on that network can forge the robot's
    /// address and feed the bridge false states, and can spoof the bridge's
    /// address to the robot and drive the machine; the robot's pin on its
    /// peer is by address only. Use it only on a cable between two machines.
    #[arg(long)]
    pub allow_unauthenticated: bool,
}

impl RobotArgs {
    pub fn load(&self) -> Result<BridgeConfig> {
        let mut c = BridgeConfig::load(self.config.as_deref())?;
        if let Some(k) = &self.key_file {
            c.auth.key_file = Some(k.clone());
        }
        if let Some(r) = self.robot {
            c.robot = r;
        }
        if let Some(r) = self.rate_hz {
            c.rate_hz = Some(r);
        }
        if let Some(t) = self.task {
            c.task = t;
        }
        if let Some(m) = self.mocap {
            c.mocap.get_or_insert_with(Default::default).bind = m;
        }
        if let (Some(r), Some(m)) = (self.mocap_rate_hz, c.mocap.as_mut()) {
            m.frame_rate_hz = Some(r);
        }
        // The configuration file's rate passes the same check as the flag's.
        if let Some(r) = c.rate_hz {
            args::check_rate_hz(r).map_err(anyhow::Error::msg)?;
        }
        // Before anything else is read or sent: no unauthenticated link off loopback.
        c.check_link(self.allow_unauthenticated).map_err(flag_hint)?;
        Ok(c)
    }
}

/// A refused unauthenticated link, with the flags that change it (the
/// library's message names the configuration only).
fn flag_hint(e: ConnectError) -> anyhow::Error {
    match e {
        ConnectError::Unauthenticated(u) => anyhow::anyhow!(
            "{u}, or pass --key-file; or pass --allow-unauthenticated to take that risk (a cable between two machines)"
        ),
        e => e.into(),
    }
}

/// The link to the robot ([`BridgeConfig::connect`]), and what the operator
/// is told about it.
fn connect(c: &BridgeConfig, allow_unauthenticated: bool) -> Result<RobotLink> {
    let link = c.connect(allow_unauthenticated).map_err(flag_hint)?;
    if !link.authenticated && !c.robot.ip().is_loopback() {
        eprintln!(
            "WARNING (--allow-unauthenticated): anyone on the network of {} can forge this link's addresses, feed \
             the bridge false states and drive the machine",
            c.robot
        );
    }
    let auth = if link.authenticated { "authenticated (HMAC-SHA-256)" } else { "UNAUTHENTICATED (no key configured)" };
    eprintln!("robot link to {} only: {auth}", c.robot);
    if let Some(m) = &c.mocap {
        eprintln!("joint state from NatNet {}.{} on {}", m.version.major, m.version.minor, m.bind);
    }
    Ok(link.link)
}

/// Progress of one episode, step by step ([`crate::progress::Meter`]).
fn progress_bar(label: String, quiet: bool) -> impl FnMut(Progress) {
    let mut meter: Option<crate::progress::Meter> = None;
    move |p: Progress| {
        let h = p.horizon.max(1) as u64;
        let m = meter.get_or_insert_with(|| crate::progress::Meter::new(label.clone(), h, "steps", quiet));
        m.set((p.t as u64 + 1).min(h));
        if p.t as u64 + 1 >= h {
            m.finish();
        }
    }
}

fn summary(o: &EpisodeOutcome) -> String {
    let mass = o.moved_mass_kg.map(|m| format!("{m:.3} kg")).unwrap_or_else(|| "n/a".into());
    // No score (the robot sent none, no mass reading): said, not "NaN".
    let achievement = if o.achievement.is_finite() {
        format!("{:.4}", o.achievement)
    } else {
        "n/a (no score from the robot)".into()
    };
    format!(
        "{} steps, achievement {}, moved mass {}, lost {} late {} malformed {}, safety stops {}, overruns {}{}{}",
        o.trajectory.len(),
        achievement,
        mass,
        o.link.states_lost,
        o.link.states_late,
        o.link.transport.malformed,
        o.safety.stopped,
        o.loop_stats.overruns,
        o.latched.map(|r| format!(", latched {r:?}")).unwrap_or_default(),
        o.aborted.as_ref().map(|a| format!(", ABORTED: {a}")).unwrap_or_default(),
    )
}

/// After an episode ended by SIGINT/SIGTERM (its stop sent, its log marked
/// aborted): no further episode, a non-zero exit.
fn stop_if_interrupted(o: &EpisodeOutcome, e: usize) -> Result<()> {
    if o.aborted == Some(AbortReason::Interrupted) {
        bail!("episode {e} interrupted by a signal: the stop was sent, the log is marked aborted");
    }
    Ok(())
}

/// What the episode loop does after an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Next {
    Continue,
    Stop,
}

/// The episode loop of `record`, `teleop` and `deploy`: SIGINT/SIGTERM turn
/// into a stop flag, and on the control thread ("tawdi-control", with a
/// fresh safety layer) each episode `e` of `episodes` is run by
/// `episode(e, link, safety, interrupt)`, which returns the outcome and the
/// line to print on stdout once the progress bar is done. An episode ended
/// by a signal ends the command with an error; otherwise `after` decides
/// whether the next episode runs.
fn run_episodes(
    mut link: RobotLink,
    safety: SafetyConfig,
    episodes: Range<usize>,
    mut episode: impl FnMut(usize, &mut RobotLink, &mut SafetyLayer, &Arc<AtomicBool>) -> Result<(EpisodeOutcome, String)>
    + Send
    + 'static,
    mut after: impl FnMut(&EpisodeOutcome, &mut SafetyLayer) -> Next + Send + 'static,
) -> Result<()> {
    let interrupt = tawdi_bridge::episode::install_signal_flag()?;
    let handle = tawdi_bridge::clock::spawn_control_thread("tawdi-control", move || -> Result<()> {
        let mut safety = SafetyLayer::new(safety);
        let result = (|| {
            for e in episodes {
                let (o, line) = episode(e, &mut link, &mut safety, &interrupt)?;
                println!("{line}");
                stop_if_interrupted(&o, e)?;
                if after(&o, &mut safety) == Next::Stop {
                    break;
                }
            }
            Ok(())
        })();
        // The session is over, however it ended: the robot may take another peer.
        link.release();
        result
    })?;
    handle.join().map_err(|_| anyhow::anyhow!("control thread panicked"))?
}

// ---------------------------------------------------------------------------
// emulate
// ---------------------------------------------------------------------------

#[derive(Args, Debug)]
pub struct EmulateArgs {
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Pre-shared key file (hex): serve only authenticated datagrams;
    /// overrides `[auth] key_file` (also `TAWDI_KEY_FILE`, `TAWDI_KEY`).
    #[arg(long)]
    pub key_file: Option<PathBuf>,
    /// Address to serve on (default 127.0.0.1:47800).
    #[arg(long)]
    pub bind: Option<SocketAddr>,
    /// Task to serve (default: excavation when available).
    #[arg(long)]
    pub task: Option<TaskKind>,
    #[arg(long, value_parser = clock_mode())]
    pub clock: Option<ClockMode>,
    /// Command watchdog (ms): zero velocity when commands stop.
    #[arg(long, value_parser = args::timeout_ms)]
    pub command_timeout_ms: Option<f64>,
    #[arg(long, value_parser = args::rate_hz)]
    pub rate_hz: Option<f64>,
    #[arg(long, value_parser = args::probability)]
    pub drop_rate: Option<f64>,
    #[arg(long, value_parser = args::delay_ms)]
    pub delay_ms: Option<f64>,
    #[arg(long, value_parser = args::delay_ms)]
    pub jitter_ms: Option<f64>,
    #[arg(long, value_parser = args::probability)]
    pub duplicate_rate: Option<f64>,
    #[arg(long, value_parser = args::probability)]
    pub reorder_rate: Option<f64>,
    #[arg(long)]
    pub frozen_sensor: bool,
    #[arg(long)]
    pub dead_link: bool,
    #[arg(long)]
    pub fault_seed: Option<u64>,
    /// Stream synthetic NatNet frames of the excavator to this address.
    #[arg(long)]
    pub natnet_out: Option<SocketAddr>,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long, value_parser = args::duration_s)]
    pub duration_s: Option<f64>,
    /// The pin on the bridge lapses after this long without a datagram
    /// from it (ms; default 2000); its `release` ends it at once.
    #[arg(long, value_parser = args::timeout_ms)]
    pub session_timeout_ms: Option<f64>,
    /// Serve on a non-loopback address WITHOUT a key (refused otherwise).
    /// RISK: anyone on that network can spoof the bridge's address and
    /// drive the (emulated) machine, or feed its bridge false states.
    #[arg(long)]
    pub allow_unauthenticated: bool,
}

/// `--clock`: one of [`ClockMode::NAMES`] (listed in the usage error),
/// parsed by the library's `FromStr`.
fn clock_mode() -> impl TypedValueParser<Value = ClockMode> {
    PossibleValuesParser::new(ClockMode::NAMES).try_map(|name| name.parse::<ClockMode>())
}

pub fn emulate(a: EmulateArgs) -> Result<()> {
    let mut full = BridgeConfig::load(a.config.as_deref())?;
    if let Some(k) = &a.key_file {
        full.auth.key_file = Some(k.clone());
    }
    let key = full.auth_key()?;
    let mut c = full.emulator;
    macro_rules! set {
        ($field:expr, $v:expr) => {
            if let Some(v) = $v {
                $field = v;
            }
        };
    }
    set!(c.bind, a.bind);
    set!(c.task, a.task);
    set!(c.clock, a.clock);
    set!(c.command_timeout_ms, a.command_timeout_ms);
    set!(c.session_timeout_ms, a.session_timeout_ms);
    set!(c.fault_seed, a.fault_seed);
    set!(c.faults.drop_rate, a.drop_rate);
    set!(c.faults.delay_ms, a.delay_ms);
    set!(c.faults.jitter_ms, a.jitter_ms);
    set!(c.faults.duplicate_rate, a.duplicate_rate);
    set!(c.faults.reorder_rate, a.reorder_rate);
    if a.rate_hz.is_some() {
        c.rate_hz = a.rate_hz;
    }
    if a.natnet_out.is_some() {
        c.natnet_out = a.natnet_out;
    }
    c.faults.frozen_sensor |= a.frozen_sensor;
    c.faults.dead_link |= a.dead_link;
    args::check_emulator(&c).map_err(anyhow::Error::msg)?;
    check_unauthenticated(c.bind, key.is_some(), a.allow_unauthenticated, "the emulator's address")
        .map_err(|u| flag_hint(u.into()))?;
    let task = c.task;
    let auth = if key.is_some() { "authenticated" } else { "unauthenticated" };
    let h = emulator::spawn_with_key(c, key)?;
    eprintln!("tawdi emulate: serving task {:?} on {} ({auth}; ctrl-c to stop)", task.name(), h.addr);
    let start = std::time::Instant::now();
    loop {
        std::thread::sleep(Duration::from_secs(1));
        let s = &h.stats;
        use std::sync::atomic::Ordering::Relaxed;
        eprintln!(
            "resets {} commands {} steps {} states {} dropped {} watchdog trips {} malformed {} \
             refused: foreign peer {} unauthenticated {} replayed {}",
            s.resets.load(Relaxed),
            s.commands.load(Relaxed),
            s.steps.load(Relaxed),
            s.states_generated.load(Relaxed),
            s.states_dropped.load(Relaxed),
            s.watchdog_trips.load(Relaxed),
            s.malformed.load(Relaxed),
            s.foreign_peer.load(Relaxed),
            s.unauthenticated.load(Relaxed),
            s.replayed.load(Relaxed),
        );
        if a.duration_s.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            h.shutdown();
            return Ok(());
        }
    }
}

// ---------------------------------------------------------------------------
// record / teleop
// ---------------------------------------------------------------------------

#[derive(Args, Debug)]
pub struct RecordArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    /// Episodes to record.
    #[arg(long, default_value_t = 2, value_parser = args::episodes)]
    pub episodes: usize,
    /// Iteration k of Alg. 1 these demonstrations belong to.
    #[arg(long, default_value_t = 0, value_parser = args::iteration)]
    pub iteration: usize,
    /// Σ_k to inject (a sigma.json written by `train`); default Σ = 0.
    #[arg(long)]
    pub sigma: Option<PathBuf>,
    /// Output directory of the episode files.
    #[arg(long, default_value = "episodes")]
    pub out: PathBuf,
    /// Only this scripted demonstrator (default: alternate, as Alg. 1 does).
    #[arg(long)]
    pub demonstrator: Option<String>,
    /// First episode index (for resuming).
    #[arg(long, default_value_t = 0, value_parser = args::episode_index)]
    pub first_episode: usize,
    /// Seed of the episodes (task reset, demonstrator variation, noise).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Wait this long for each command's answer (strict lockstep with the
    /// emulator); default half a control period.
    #[arg(long, value_parser = args::timeout_ms)]
    pub answer_timeout_ms: Option<f64>,
    /// Replace complete episode files of the same iteration and episode
    /// index (refused otherwise). A `.partial` file is never replaced.
    #[arg(long)]
    pub overwrite: bool,
}

/// The warning of a `--sigma` file made for another iteration.
fn warn_mismatch(s: &InjectedSigma) {
    if let Some(m) = &s.mismatch {
        eprintln!("warning: {m}");
    }
}

pub fn record(a: RecordArgs) -> Result<()> {
    let quiet = a.robot.quiet;
    let c = a.robot.load()?;
    let kind = c.task;
    let scenario = kind.scenario();
    let ad = scenario.task.info().action_dim;
    let safety_cfg = c.safety()?;
    let sigma = SigmaFile::injected(a.sigma.as_deref(), a.iteration, ad, safety_cfg.max_sigma_trace)?;
    warn_mismatch(&sigma);
    let rate = c.rate_hz()?;
    let seed = a.seed.unwrap_or(c.seed);
    let mut demos = scenario.demonstrators;
    if let Some(name) = &a.demonstrator {
        demos.retain(|d| d.name() == name);
        if demos.is_empty() {
            bail!("no demonstrator named {name:?} for task {}", kind.name());
        }
    }
    // Nothing recorded before is lost: complete episodes of the same
    // iteration and index need --overwrite, a .partial is never replaced.
    let range = a.first_episode..a.first_episode + a.episodes;
    let existing = tawdi_bridge::recorder::existing_episodes(&a.out, a.iteration, range.clone());
    if let Some(p) = existing.partial.first() {
        bail!(
            "{} exists (another run's recording, or a crash's): not touched; recover it (`tawdi replay`/`export`) \
             and move it away before recording iteration {} episodes {}..{} again",
            p.display(),
            a.iteration,
            range.start,
            range.end
        );
    }
    if !existing.complete.is_empty() {
        let names: Vec<String> = existing.complete.iter().map(|p| p.display().to_string()).collect();
        if !a.overwrite {
            bail!(
                "iteration {} episodes {}..{} are already recorded ({}); pass --overwrite to replace them, or \
                 --first-episode {} to add more",
                a.iteration,
                range.start,
                range.end,
                names.join(", "),
                range.end.max(tawdi_bridge::recorder::next_free_episode(&a.out, a.iteration))
            );
        }
        eprintln!("--overwrite: replacing {}", names.join(", "));
    }
    let link = connect(&c, a.robot.allow_unauthenticated)?;
    let (k, out, overwrite) = (a.iteration, a.out.clone(), a.overwrite);
    let answer_timeout = a.answer_timeout_ms.map(|ms| Duration::from_secs_f64(ms / 1e3));
    let mut actors: Vec<Actor> = demos.into_iter().map(Actor::Demonstrator).collect();
    run_episodes(
        link,
        safety_cfg,
        range,
        move |e, link, safety, interrupt| {
            let n = actors.len();
            let actor = &mut actors[e % n];
            let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(seed, k, e), rate);
            spec.iteration = k;
            spec.episode = e;
            spec.disturbance = sigma.disturbance.clone();
            spec.record = Some((out.clone(), EpisodeName::collection(k, e, &actor.name())?.to_string()));
            spec.replace_recording = overwrite;
            spec.answer_timeout = answer_timeout;
            spec.task = kind;
            spec.interrupt = Some(interrupt.clone());
            let o = run_episode(link, actor, safety, None, &spec, &mut progress_bar(format!("episode {e}"), quiet))?;
            let line = format!(
                "episode {e}: {} → {}",
                summary(&o),
                o.path.as_ref().map(|p| p.display().to_string()).unwrap_or_default()
            );
            Ok((o, line))
        },
        |o, safety| {
            if o.latched.is_some() {
                eprintln!("safety latched; reset for the next episode");
                safety.reset();
            }
            Next::Continue
        },
    )
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TeleopSource {
    Keyboard,
    /// Gamepad (needs the `gamepad` feature).
    Gamepad,
}

#[derive(Args, Debug)]
pub struct TeleopArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    #[arg(long, value_enum, default_value = "keyboard")]
    pub source: TeleopSource,
    /// Joint speed at full deflection (rad/s).
    #[arg(long, default_value_t = 0.3, value_parser = args::speed)]
    pub speed: f32,
    /// Record the demonstrations into this directory.
    #[arg(long)]
    pub record: Option<PathBuf>,
    #[arg(long, default_value_t = 1, value_parser = args::episodes)]
    pub episodes: usize,
    #[arg(long, default_value_t = 0, value_parser = args::iteration)]
    pub iteration: usize,
    #[arg(long)]
    pub sigma: Option<PathBuf>,
}

fn teleop_source(s: TeleopSource, speed: f32) -> Result<Box<dyn Teleop>> {
    match s {
        TeleopSource::Keyboard => Ok(Box::new(KeyboardTeleop::start(speed)?)),
        #[cfg(feature = "gamepad")]
        TeleopSource::Gamepad => {
            Ok(Box::new(tawdi_bridge::teleop::GamepadTeleop::start(speed).map_err(anyhow::Error::msg)?))
        }
        #[cfg(not(feature = "gamepad"))]
        TeleopSource::Gamepad => {
            bail!("this build has no gamepad support: rebuild with `--features gamepad` (needs libudev-dev)")
        }
    }
}

pub fn teleop(a: TeleopArgs) -> Result<()> {
    let quiet = a.robot.quiet;
    let c = a.robot.load()?;
    let ad = c.task.info().action_dim;
    let mut safety_cfg = c.safety()?;
    let sigma = SigmaFile::injected(a.sigma.as_deref(), a.iteration, ad, safety_cfg.max_sigma_trace)?;
    warn_mismatch(&sigma);
    safety_cfg.require_deadman = true;
    let rate = c.rate_hz()?;
    let link = connect(&c, a.robot.allow_unauthenticated)?;
    let source = teleop_source(a.source, a.speed)?;
    eprintln!("teleop: q/a w/s e/d move joints 1-3 (hold = deadman), space e-stop, r reset, x quit");
    let (k, out, seed, task) = (a.iteration, a.record.clone(), c.seed, c.task);
    let mut actor = Actor::Teleop(source);
    run_episodes(
        link,
        safety_cfg,
        0..a.episodes,
        move |e, link, safety, interrupt| {
            let mut spec = EpisodeSpec::new(EpisodeSeeds::collection(seed, k, e), rate);
            spec.iteration = k;
            spec.episode = e;
            spec.disturbance = sigma.disturbance.clone();
            spec.abort_after_silence = Duration::from_secs(3600);
            let name = EpisodeName::collection(k, e, "teleop")?;
            spec.record = out.as_ref().map(|d| (d.clone(), name.to_string()));
            spec.task = task;
            spec.interrupt = Some(interrupt.clone());
            let o =
                run_episode(link, &mut actor, safety, None, &spec, &mut progress_bar(format!("teleop {e}"), quiet))?;
            let line = format!("episode {e}: {}", summary(&o));
            Ok((o, line))
        },
        |o, _| if o.aborted.is_some() { Next::Stop } else { Next::Continue },
    )
}

// ---------------------------------------------------------------------------
// train
// ---------------------------------------------------------------------------

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Directory of recorded episodes (all iterations so far).
    #[arg(long, default_value = "episodes")]
    pub episodes: PathBuf,
    /// Output directory: policy.safetensors, sigma.json, train.json and outputs.json (their manifest).
    #[arg(long, default_value = "model")]
    pub out: PathBuf,
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Method (TAW-DI, DART°, BC°, …); default from the config.
    #[arg(long)]
    pub method: Option<Method>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override the training epochs.
    #[arg(long, value_parser = args::epochs)]
    pub epochs: Option<usize>,
    /// No progress bar (or progress lines when stderr is not a terminal).
    #[arg(long)]
    pub quiet: bool,
}

pub fn train(a: TrainArgs) -> Result<()> {
    let mut c = BridgeConfig::load(a.config.as_deref())?;
    if let Some(m) = a.method {
        c.method = m;
    }
    let method = c.method;
    let dir = tawdi_bridge::recorder::read_dir(&a.episodes)?;
    for (p, e) in &dir.errors {
        eprintln!("skipping {}: {e}", p.display());
    }
    for (p, r) in &dir.partial {
        eprintln!(
            "skipping incomplete {} ({} steps recoverable)",
            p.display(),
            r.partial.as_ref().map(|t| t.len()).unwrap_or(0)
        );
    }
    let ds = dir.dataset();
    let Some(first) = ds.trajectories.first() else { bail!("no complete episodes in {}", a.episodes.display()) };
    // The recording's task, when it is one of ours (the header is a file
    // format: a foreign task's recording still loads).
    if let Ok(kind) = first.header.task.parse::<TaskKind>() {
        c.task = kind;
    }
    let mut cfg = c.training()?;
    if let Some(e) = a.epochs {
        cfg.policy.epochs = e;
    }
    args::check_training(&cfg).map_err(anyhow::Error::msg)?;
    // The cap is checked with the rest of `[safety]` (`SafetyConfig::validate`).
    let safety = c.safety()?;
    eprintln!("training {} on {} episodes …", method.name(), ds.len());
    let meter = crate::progress::Meter::new("training", cfg.policy.epochs as u64, "epochs", a.quiet);
    let o = tawdi_bridge::train::train_iteration_with_progress(
        &ds,
        method,
        &cfg,
        a.seed.unwrap_or(c.seed),
        safety.max_sigma_trace,
        &mut |done, _| meter.set(done as u64),
    )
    .context("nothing was written")?;
    meter.finish();
    tawdi_bridge::train::write_outputs(&a.out, &o)
        .with_context(|| format!("writing {} (nothing written)", a.out.display()))?;
    println!(
        "iteration {}: {} trajectories, weights {:?}, final loss {:.5}, tr Σ_{} = {:.5} → {}",
        o.iteration,
        o.num_trajectories,
        o.record.policy_weights.iter().map(|w| format!("{w:.3}")).collect::<Vec<_>>(),
        o.record.train_losses.last().copied().unwrap_or(f64::NAN),
        o.iteration + 1,
        o.next_sigma.trace(),
        a.out.display()
    );
    Ok(())
}

// ---------------------------------------------------------------------------
// deploy
// ---------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DeadmanSource {
    /// Hold any key on the terminal.
    Keyboard,
    /// Always held — refused unless the robot is on a loopback address
    /// (i.e. the emulator).
    HeldOnLoopback,
}

#[derive(Args, Debug)]
pub struct DeployArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    /// The policy (policy.safetensors from `train`).
    #[arg(long)]
    pub policy: PathBuf,
    #[arg(long, default_value_t = 1, value_parser = args::episodes)]
    pub episodes: usize,
    #[arg(long, value_enum, default_value = "keyboard")]
    pub deadman: DeadmanSource,
    /// Record the deployed episodes into this directory.
    #[arg(long)]
    pub record: Option<PathBuf>,
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn deploy(a: DeployArgs) -> Result<()> {
    let quiet = a.robot.quiet;
    let c = a.robot.load()?;
    // train's policy.safetensors only as part of a whole unit of its outputs.
    tawdi_bridge::train::check_output_file(&a.policy)?;
    let bytes = crate::files::read_bounded(&a.policy, crate::files::MAX_POLICY_BYTES, "policy file")?;
    let policy = Policy::from_safetensors(&bytes).with_context(|| format!("{}: not a policy", a.policy.display()))?;
    let mut safety_cfg = c.safety()?;
    safety_cfg.require_deadman = true;
    let rate = c.rate_hz()?;
    let operator: Box<dyn Teleop> = match a.deadman {
        DeadmanSource::Keyboard => Box::new(KeyboardTeleop::start(0.0)?),
        DeadmanSource::HeldOnLoopback => {
            if !c.robot.ip().is_loopback() {
                bail!("--deadman held-on-loopback is only allowed with a robot on 127.0.0.1 (the emulator)");
            }
            Box::new(ScriptedTeleop::deadman_held())
        }
    };
    let link = connect(&c, a.robot.allow_unauthenticated)?;
    let (out, seed, task) = (a.record.clone(), a.seed.unwrap_or(c.seed), c.task);
    let mut operator = operator;
    let mut actor = Actor::Policy(policy);
    run_episodes(
        link,
        safety_cfg,
        0..a.episodes,
        move |j, link, safety, interrupt| {
            let mut spec = EpisodeSpec::new(EpisodeSeeds::test(seed, 0, j), rate);
            spec.episode = j;
            spec.record = out.as_ref().map(|d| (d.clone(), EpisodeName::deploy(j).to_string()));
            spec.task = task;
            spec.interrupt = Some(interrupt.clone());
            let o = run_episode(
                link,
                &mut actor,
                safety,
                Some(operator.as_mut()),
                &spec,
                &mut progress_bar(format!("deploy {j}"), quiet),
            )?;
            let line = format!("deploy {j}: {}", summary(&o));
            Ok((o, line))
        },
        |_, _| Next::Continue,
    )
}

// ---------------------------------------------------------------------------
// replay / export
// ---------------------------------------------------------------------------

#[derive(Args, Debug)]
pub struct ReplayArgs {
    #[command(flatten)]
    pub robot: RobotArgs,
    /// The episode file (.jsonl, or a .jsonl.partial left by a crash).
    pub episode: PathBuf,
    /// Do not talk to the robot: replay on the core simulator in-process.
    #[arg(long)]
    pub dry_run: bool,
    /// Use the valid steps before a corrupt line (refused otherwise).
    #[arg(long)]
    pub partial: bool,
}

/// A file refused for a damaged line, with the flag that reads its valid
/// steps (the library's message names no flag).
fn partial_hint(e: EpisodeFileError) -> anyhow::Error {
    match e {
        EpisodeFileError::Refused { .. } => anyhow::anyhow!("{e}: pass --partial to use them"),
        e => e.into(),
    }
}

pub fn replay(a: ReplayArgs) -> Result<()> {
    let mut c = a.robot.load()?;
    let file = tawdi_bridge::recorder::read_file(&a.episode, a.partial).map_err(partial_hint)?;
    if file.trajectories.len() > 1 {
        eprintln!("{}: {} episodes in the file, replaying the first", a.episode.display(), file.trajectories.len());
    }
    let Some(tau) = file.trajectories.into_iter().next() else { bail!("{}: no episode", a.episode.display()) };
    eprintln!(
        "replaying {} steps of {}{}",
        tau.len(),
        a.episode.display(),
        file.note.map(|n| format!(" ({n})")).unwrap_or_default()
    );
    // The header's task is text (a file format); parse it here, at the edge.
    let recorded = tau.header.task.parse::<TaskKind>();
    if let Ok(kind) = recorded
        && a.robot.task.is_none()
    {
        c.task = kind;
    }
    let safety: SafetyConfig = c.safety()?;
    let report = if a.dry_run {
        tawdi_bridge::replay::dry_run(&tau, recorded?, safety)?
    } else {
        let mut link = connect(&c, a.robot.allow_unauthenticated)?;
        let rate = c.rate_hz()?;
        tawdi_bridge::replay::replay_on_robot(&mut link, &tau, c.task, safety, rate)?
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Episode files or directories.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output MCAP file.
    #[arg(long, short, default_value = "episodes.mcap")]
    pub out: PathBuf,
    /// Control period for the time stamps (s); default: the recording's
    /// rate, else the dt of its task.
    #[arg(long, value_parser = args::dt_s)]
    pub dt: Option<f64>,
    /// Use the valid steps before a corrupt line (such files are refused otherwise).
    #[arg(long)]
    pub partial: bool,
}

pub fn export(a: ExportArgs) -> Result<()> {
    let mut files = Vec::new();
    for p in &a.inputs {
        if p.is_dir() {
            files.extend(tawdi_bridge::recorder::episode_files(p)?);
        } else {
            files.push(p.clone());
        }
    }
    // Never write over an input (also through another path, a symlink or a hard link).
    if let Some(f) = files.iter().chain(&a.inputs).find(|f| tawdi_bridge::fsio::same_file(f, &a.out)) {
        bail!("refusing to write {} over its input {}", a.out.display(), f.display());
    }
    let mut trajectories = Vec::new();
    let mut steps = 0;
    for p in &files {
        let f = tawdi_bridge::recorder::read_file(p, a.partial).map_err(partial_hint)?;
        if let Some(n) = &f.note {
            eprintln!("{}: {n}", p.display());
        }
        steps += f.steps;
        trajectories.extend(f.trajectories);
    }
    let dt = a.dt.unwrap_or_else(|| tawdi_bridge::mcap::control_period(&trajectories));
    let bytes = tawdi_bridge::mcap::export(&trajectories, dt)?;
    tawdi_bridge::fsio::write_atomic(&a.out, &bytes).with_context(|| a.out.display().to_string())?;
    println!("wrote {} episodes ({steps} steps, {} bytes) to {}", trajectories.len(), bytes.len(), a.out.display());
    Ok(())
}
