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
    /// The task's facts (name, sizes, timing, actuators, …), built from the
    /// parameters this task was made with: a task with a horizon or a control
    /// period other than its defaults reports its own.
    fn info(&self) -> &TaskInfo;
    /// Start a new episode; the initial-state noise is drawn from `seed`.
    fn reset(&mut self, seed: u64);
    /// Write the current observation `s_t` into `obs` (length
    /// [`TaskInfo::obs_dim`]).
    fn observe(&self, obs: &mut [f32]);
    /// Apply `action` for one control period. Implementations clamp the
    /// action to their actuator limits and treat non-finite components as 0.
    fn step(&mut self, action: &[f32]);
    /// Steps taken since the last reset.
    fn t(&self) -> usize;
    /// True when the episode is over (the horizon [`TaskInfo::horizon`] is
    /// reached, or the task ended early).
    fn done(&self) -> bool {
        self.t() >= self.info().horizon
    }
    /// Task achievement `R(τ)` of the episode so far (meaningful when
    /// [`Task::done`]). Higher is better.
    fn achievement(&self) -> f64;
    /// Named measurements of the episode so far besides the achievement, for
    /// reports (e.g. the excavation's deepest cut and its depth violation).
    fn episode_metrics(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
    /// The mass a scale on the task would read (kg), for tasks that move
    /// material (the excavation's dump bin); `None` for tasks without one.
    fn payload_mass(&self) -> Option<f64> {
        None
    }
    /// The angles `q` (rad) of the joints of the task's machine, a serial
    /// chain of revolute joints each relative to its parent, in the order of
    /// [`TaskInfo::actuators`]: what a motion-capture system on the machine
    /// measures (the bridge's emulator streams them). `None` for tasks that
    /// are no chain of joints (the reaching point).
    fn chain_angles(&self) -> Option<Vec<f64>> {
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

/// What callers need to know about a task: sizes, timing, limits, the
/// protocol defaults and how to draw its states.
///
/// A task holds the one of its own parameters ([`Task::info`]); each task
/// module also provides the one of its default parameters without building
/// the task (`reaching::info`, `excavation::info`), which `registry` hands
/// out per `TaskKind`. A test checks that the latter agrees with the task
/// the registry's scenario builds.
#[derive(Clone, Debug)]
pub struct TaskInfo {
    /// The task's stable name (the registry's `TaskKind::name`).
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
    /// The lowest and highest value of each observation dimension that the
    /// task guarantees, `[lo_i, hi_i]` before the observation's rounding to
    /// `f32` (infinite where the task states no bound).
    pub observation_bounds: Vec<[f64; 2]>,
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
    /// The task's limit, if it has one: `(indicator, limit, quantity)`, the
    /// indicator metric of the limit, the limit, and the metric of the
    /// quantity the limit is on ([`Limit::quantity`]); `None` also when no
    /// metric is that quantity.
    pub fn limit(&self) -> Option<(&MetricInfo, &Limit, &MetricInfo)> {
        let (indicator, limit) = self.metrics.iter().find_map(|m| m.limit.as_ref().map(|l| (m, l)))?;
        Some((indicator, limit, self.metric(limit.quantity)?))
    }

    /// Per-dimension actuator limit `|a_i| ≤ limit_i` in the action's `f32`
    /// ([`ActuatorLimits::max_speed`] of each of [`TaskInfo::actuators`]).
    pub fn action_limits(&self) -> Vec<f32> {
        self.actuators.iter().map(|a| a.max_speed as f32).collect()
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
