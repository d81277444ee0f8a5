//! Replay a recorded episode: against the robot (or emulator), or dry.
//!
//! The recorded `executed` commands (before the safety layer) are sent again
//! through a fresh safety layer, after a reset with the episode's seed. With
//! the lockstep emulator the trajectory is reproduced exactly; the report
//! gives the largest deviation of the observations.
//!
//! `--dry-run` talks to no robot: it runs the core task the episode was
//! recorded on (the caller parses the header's task name) in-process, through the same safety layer, and reports the same numbers
//! (and what the safety layer would have changed).

use tawdi::TaskKind;
use tawdi::alg1::EpisodeSeeds;
use tawdi::dataset::Trajectory;

use crate::episode::{Actor, EpisodeError, EpisodeSpec, run_episode};
use crate::link::RobotLink;
use crate::safety::{SafetyConfig, SafetyLayer, TickInputs};

/// How closely a replay followed the recording.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ReplayReport {
    pub steps_recorded: usize,
    pub steps_replayed: usize,
    /// max_t max_i |s_t,i(replay) − s_t,i(recorded)|.
    pub max_obs_error: f64,
    /// Steps the safety layer changed during the replay.
    pub limited_steps: usize,
    pub stopped_steps: usize,
    pub achievement_recorded: f64,
    pub achievement_replayed: f64,
}

fn compare(recorded: &Trajectory, replayed_obs: &[Vec<f32>]) -> f64 {
    let mut err = 0.0f64;
    for (t, o) in replayed_obs.iter().enumerate().take(recorded.len()) {
        for (a, b) in o.iter().zip(recorded.obs_at(t)) {
            err = err.max((*a as f64 - *b as f64).abs());
        }
    }
    err
}

/// Replay `recorded` on the robot behind `link`, which must serve `task`
/// (checked at the reset, [`crate::episode::check_robot`]).
pub fn replay_on_robot(
    link: &mut RobotLink,
    recorded: &Trajectory,
    task: TaskKind,
    safety: SafetyConfig,
    rate_hz: f64,
) -> Result<ReplayReport, EpisodeError> {
    let commands: Vec<Vec<f32>> = (0..recorded.len()).map(|t| recorded.executed_at(t).to_vec()).collect();
    let mut actor = Actor::Replay(commands);
    let mut layer = SafetyLayer::new(SafetyConfig { require_deadman: false, ..safety });
    let seeds = EpisodeSeeds { task: recorded.header.seed, demonstrator: 0, noise: 0 };
    let mut spec = EpisodeSpec::new(seeds, rate_hz);
    spec.task = task;
    spec.max_steps = Some(recorded.len());
    // Strict lockstep: the replay must see every answer to compare it.
    spec.answer_timeout = Some(std::time::Duration::from_secs(1));
    let out = run_episode(link, &mut actor, &mut layer, None, &spec, &mut |_| {})?;
    let obs: Vec<Vec<f32>> = (0..out.trajectory.len()).map(|t| out.trajectory.obs_at(t).to_vec()).collect();
    let flags = &out.trajectory.flags;
    Ok(ReplayReport {
        steps_recorded: recorded.len(),
        steps_replayed: out.trajectory.len(),
        max_obs_error: compare(recorded, &obs),
        limited_steps: flags.iter().filter(|f| *f & crate::safety::flags::LIMITED != 0).count(),
        stopped_steps: flags.iter().filter(|f| *f & crate::safety::flags::STOPPED != 0).count(),
        achievement_recorded: recorded.achievement(),
        achievement_replayed: out.achievement,
    })
}

#[derive(Debug, thiserror::Error)]
pub enum DryRunError {
    #[error("the episode has {got} joints, the safety layer {expected}")]
    Dimension { got: usize, expected: usize },
}

/// Replay `recorded` in-process on the core task `kind` (no robot): the
/// task it was recorded on, parsed from its header by the caller.
pub fn dry_run(recorded: &Trajectory, kind: TaskKind, safety: SafetyConfig) -> Result<ReplayReport, DryRunError> {
    let mut task = kind.scenario().task;
    let mut layer = SafetyLayer::new(SafetyConfig { require_deadman: false, ..safety });
    if layer.num_joints() != recorded.header.action_dim {
        return Err(DryRunError::Dimension { got: recorded.header.action_dim, expected: layer.num_joints() });
    }
    task.reset(recorded.header.seed);
    let mut obs = vec![0.0f32; task.info().obs_dim];
    let mut replayed = Vec::new();
    let (mut limited, mut stopped) = (0, 0);
    for t in 0..recorded.len() {
        if task.done() {
            break;
        }
        task.observe(&mut obs);
        replayed.push(obs.clone());
        let inputs = TickInputs { obs: Some(&obs), deadman: true, fresh_sensor: true, lost_in_gap: 0 };
        let safe = layer.filter(recorded.executed_at(t), inputs);
        if safe.flags & crate::safety::flags::LIMITED != 0 {
            limited += 1;
        }
        if safe.is_stopped() {
            stopped += 1;
        }
        task.step(&safe.velocity);
    }
    Ok(ReplayReport {
        steps_recorded: recorded.len(),
        steps_replayed: replayed.len(),
        max_obs_error: compare(recorded, &replayed),
        limited_steps: limited,
        stopped_steps: stopped,
        achievement_recorded: recorded.achievement(),
        achievement_replayed: task.achievement(),
    })
}
