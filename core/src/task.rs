//! The task and demonstrator interfaces.
//!
//! A [`Task`] is an episodic environment with the dynamics
//! `p(s_{t+1} | s_t, a_t)` of Eq. (prob_traj): it resets from a seed (the
//! uniform noise on the initial state is drawn from it), exposes an
//! observation `s_t`, advances with an action `a_t`, and scores the finished
//! episode with its *task achievement* `R(τ)` (higher is better; the paper's
//! cost is `c(τ) = −R(τ)`).
//!
//! A [`Demonstrator`] is the paper's `π_{θ^D}`: a feedback policy that labels
//! *any* observation, so that it keeps demonstrating sensibly after an injected
//! disturbance pushed the system off its path (DART's requirement) and so that
//! it can label the learner's states for DAgger.

use std::any::Any;

/// An episodic task.
///
/// Implementations are deterministic given the seed of [`Task::reset`] and the
/// sequence of actions: no hidden randomness.
pub trait Task: Send {
    /// A short stable name (`"reaching"`, `"excavation"`).
    fn name(&self) -> &'static str;
    /// Dimension of the observation `s_t`.
    fn obs_dim(&self) -> usize;
    /// Dimension of the action `a_t`.
    fn action_dim(&self) -> usize;
    /// Maximum number of steps `T` of an episode.
    fn horizon(&self) -> usize;
    /// Control period in seconds.
    fn dt(&self) -> f64;
    /// Start a new episode; the initial-state noise is drawn from `seed`.
    fn reset(&mut self, seed: u64);
    /// Write the current observation `s_t` into `obs` (length [`Task::obs_dim`]).
    fn observe(&self, obs: &mut [f32]);
    /// Apply `action` for one control period. Implementations clamp the
    /// action to their actuator limits and treat non-finite components as 0.
    fn step(&mut self, action: &[f32]);
    /// Steps taken since the last reset.
    fn t(&self) -> usize;
    /// True when the episode is over (the horizon is reached, or the task
    /// ended early).
    fn done(&self) -> bool {
        self.t() >= self.horizon()
    }
    /// Task achievement `R(τ)` of the episode so far (meaningful when
    /// [`Task::done`]). Higher is better.
    fn achievement(&self) -> f64;
    /// Named measurements of the episode so far besides the achievement, for
    /// reports (e.g. the excavation's deepest cut and its depth violation).
    fn episode_metrics(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// Per-dimension actuator limit `|a_i| ≤ limit_i`.
    fn action_limits(&self) -> Vec<f32>;
    /// The mass a scale on the task would read (kg), for tasks that move
    /// material (the excavation's dump bin); `None` for tasks without one.
    fn payload_mass(&self) -> Option<f64> {
        None
    }
    /// For viewers that know the concrete type.
    fn as_any(&self) -> &dyn Any;
}

/// A demonstrator `π_{θ^D}`: a feedback policy over observations.
pub trait Demonstrator: Send {
    /// A short stable name, recorded with every trajectory: a task's own
    /// demonstrators are named by their [`DemonstratorRole::name`]
    /// (`"optimal"`, `"sub_optimal"`); others by what they are (`"human"`).
    fn name(&self) -> &str;
    /// Prepare for a new episode. Scripted demonstrators draw their episode
    /// variation (e.g. noise on support points) from `seed`; `obs` is the
    /// initial observation.
    fn reset(&mut self, seed: u64, obs: &[f32]);
    /// The demonstrator's action `a_t^D` for observation `obs`.
    fn act(&mut self, obs: &[f32], action: &mut [f32]);
}

/// The quality class of a task's demonstrator in the paper's protocol: the
/// optimal demonstrator achieves the task, the sub-optimal one does not.
/// Its [`DemonstratorRole::name`] is what trajectories record
/// ([`crate::dataset::EpisodeHeader::demonstrator`]) and what reports key
/// their per-demonstrator numbers by; code that acts on a class compares
/// roles, never the strings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DemonstratorRole {
    /// Achieves the task (the paper's optimal demonstrator).
    Optimal,
    /// Falls short of the task (the paper's sub-optimal demonstrator).
    SubOptimal,
}

impl DemonstratorRole {
    /// Every role, in the order episodes of an iteration use them.
    pub const ALL: [DemonstratorRole; 2] = [DemonstratorRole::Optimal, DemonstratorRole::SubOptimal];

    /// The recorded name: `"optimal"`, `"sub_optimal"`.
    pub const fn name(self) -> &'static str {
        match self {
            DemonstratorRole::Optimal => "optimal",
            DemonstratorRole::SubOptimal => "sub_optimal",
        }
    }

    /// The name in prose: `"optimal"`, `"sub-optimal"`.
    pub const fn label(self) -> &'static str {
        match self {
            DemonstratorRole::Optimal => "optimal",
            DemonstratorRole::SubOptimal => "sub-optimal",
        }
    }

    /// The role recorded as `name` (`None` for a demonstrator outside the
    /// protocol, e.g. `"human"`).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// A measurement a task reports of each episode besides its achievement
/// ([`Task::episode_metrics`]; the records' `test_metrics`), described for
/// reports and lessons.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricInfo {
    /// The key under which [`Task::episode_metrics`] reports it.
    pub key: &'static str,
    /// What it is, in prose ("deepest cut").
    pub label: &'static str,
    /// Its unit ("m"; empty for an indicator).
    pub unit: &'static str,
    /// For an indicator (1 when the episode went past a limit, else 0), the
    /// limit: reports show the share of episodes that went past it.
    pub limit: Option<Limit>,
}

/// A limit an episode must stay within, of which a [`MetricInfo`] is the
/// indicator.
#[derive(Clone, Debug, PartialEq)]
pub struct Limit {
    /// The [`MetricInfo::key`] of the quantity the limit is on.
    pub quantity: &'static str,
    /// The limit's name in prose ("the dangerous depth").
    pub name: &'static str,
    /// Its value, in the quantity's unit.
    pub value: f64,
    /// Going past it, in prose ("deeper than").
    pub past: &'static str,
}

/// The one measurement of a finished episode, besides its achievement, that a
/// lesson or a summary quotes (the reaching point's sideways offset, the
/// excavation's deepest cut).
#[derive(Clone, Debug)]
pub struct Headline {
    /// What it is, in prose.
    pub label: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// Its value for a finished episode (`None` where the trajectory cannot
    /// say, e.g. an empty one).
    pub of: fn(&crate::dataset::Trajectory) -> Option<f64>,
}

/// Defaults a task suggests for the experiment protocol.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskDefaults {
    /// The temperature value of the weights (with
    /// [`TaskDefaults::temperature_rule`]).
    pub temperature: f64,
    /// How β follows from `temperature` (every task: a multiple of sd(R)).
    pub temperature_rule: crate::weighting::TemperatureRule,
    /// Achievement at or above which a demonstration counts as optimal for
    /// the starred baselines (BC*, DART*).
    pub optimal_threshold: f64,
    /// Optional cap on tr(Σ) for disturbance injection.
    pub max_disturbance_trace: Option<f64>,
    /// Test episodes of each iteration's policy (the paper: 3; more where
    /// single tests vary widely).
    pub tests_per_iteration: usize,
}

/// A task together with its demonstrators, ready for an experiment.
pub struct Scenario {
    pub task: Box<dyn Task>,
    /// Demonstrators, in the order episodes of an iteration use them
    /// (episode `e` uses `demonstrators[e % len]`).
    pub demonstrators: Vec<Box<dyn Demonstrator>>,
    pub defaults: TaskDefaults,
}

/// What callers need to know about a task without building it: sizes,
/// timing, limits, the protocol defaults and how to draw its states.
///
/// Each task module provides one (`reaching::info`, `excavation::info`)
/// from its default parameters; `registry` hands it out per
/// `TaskKind`. A test checks that it agrees with the built scenario.
#[derive(Clone, Debug)]
pub struct TaskInfo {
    /// The task's stable name (the same as [`Task::name`]).
    pub name: &'static str,
    /// Dimension of the observation `s_t`.
    pub obs_dim: usize,
    /// Dimension of the action `a_t`.
    pub action_dim: usize,
    /// Steps `T` of an episode.
    pub horizon: usize,
    /// Control period (s).
    pub dt: f64,
    /// The limits of each actuated coordinate, one per action dimension.
    pub actuators: Vec<ActuatorLimits>,
    /// The protocol defaults ([`Scenario::defaults`]).
    pub defaults: TaskDefaults,
    /// How a state is drawn in a 2-D plot.
    pub plane: Plane,
    /// The measurements each episode reports besides its achievement, in
    /// the order [`Task::episode_metrics`] gives them.
    pub metrics: Vec<MetricInfo>,
    /// The measurement lessons and summaries quote beside the achievement.
    pub headline: Headline,
}

impl TaskInfo {
    /// The indicator metric of a limit and the limit, if the task has one.
    pub fn limit(&self) -> Option<(&MetricInfo, &Limit)> {
        self.metrics.iter().find_map(|m| m.limit.as_ref().map(|l| (m, l)))
    }

    /// The metric reported under `key`.
    pub fn metric(&self, key: &str) -> Option<&MetricInfo> {
        self.metrics.iter().find(|m| m.key == key)
    }
}

/// Limits of one actuated coordinate (a joint of the excavator, an axis of
/// the reaching point): what a safety layer enforces on a real machine.
#[derive(Clone, Debug, PartialEq)]
pub struct ActuatorLimits {
    /// Name for reports and configuration files ("boom", "x", …).
    pub name: &'static str,
    /// Actuator limit `|a_i| ≤ max_speed` (the action's unit per second:
    /// rad/s for joints, m/s for the point).
    pub max_speed: f64,
    /// Lowest and highest position the coordinate may take.
    pub position: [f64; 2],
    /// Largest safe change of the command per second (per s²).
    pub max_acceleration: f64,
}

/// The projection of an observation into a plane, for trajectory plots.
#[derive(Clone, Debug)]
pub struct Plane {
    /// Label of the horizontal axis, with its unit.
    pub x_label: &'static str,
    /// Label of the vertical axis, with its unit.
    pub y_label: &'static str,
    /// Where an observation lies in the plane (`[NaN, NaN]` for an
    /// observation the projection cannot read).
    pub project: fn(&[f32]) -> [f64; 2],
    /// Fixed landmarks to mark (the goal, the dump area) with their labels.
    pub marks: Vec<([f64; 2], &'static str)>,
}
