//! A 2-D reaching task in which errors compound (the paper's Fig. 1).
//!
//! A point mass at `p = (x, y)` is velocity-controlled towards a goal at
//! `G = (1, 0)` m; the plant is laterally unstable,
//!
//! ```text
//! p_{t+1} = p_t + dt · (clamp(a_t, ±v_max) + (0, λ · y_t))
//! ```
//!
//! so that a policy which does not push back against lateral error drifts away
//! exponentially (rate `λ`), the covariate shift that disturbance injection is
//! meant to cure. The observation is `s = (x, y)`, the action the commanded
//! velocity `a = (v_x, v_y)`, and the task achievement is the negative final
//! distance to the goal, `R(τ) = −‖p_T − G‖` (metres; 0 is perfect).
//!
//! Two scripted demonstrators, both proportional feedback controllers that
//! cancel the instability and so label any state:
//! - *optimal*: heads for `G`;
//! - *sub-optimal*: drifts to the side and stops short, heading for
//!   `G + (−0.15, 0.25)` — a demonstrator who is "good enough" but not right.
//!
//! Each episode draws its start from `U(−σ_s, σ_s)²` around the origin and each
//! demonstrator draws its aim point from `U(−σ_g, σ_g)²` around its nominal one.

use crate::dataset::Trajectory;
use crate::task::{
    ActuatorLimits, Demonstrator, DemonstratorRole, Headline, Plane, Scenario, Task, TaskDefaults, TaskInfo,
};

/// The task's stable name (`TaskInfo::name`, the registry's).
pub const NAME: &str = "reaching";

/// Parameters of the reaching task.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ReachingParams {
    /// Goal `G` (m).
    pub goal: [f64; 2],
    /// Nominal start (m).
    pub start: [f64; 2],
    /// Half-width σ_s of the uniform start noise (m).
    pub start_noise: f64,
    /// Lateral instability rate λ (1/s).
    pub instability: f64,
    /// Velocity limit per axis (m/s).
    pub max_speed: f64,
    /// Control period (s).
    pub dt: f64,
    /// Steps per episode T.
    pub horizon: usize,
}

impl Default for ReachingParams {
    fn default() -> Self {
        Self {
            goal: [1.0, 0.0],
            start: [0.0, 0.0],
            start_noise: 0.02,
            instability: 3.0,
            max_speed: 1.0,
            dt: 0.05,
            horizon: 60,
        }
    }
}

/// The reaching task.
#[derive(Clone, Debug)]
pub struct Reaching {
    /// The parameters the task was made with (its [`Task::info`] is built
    /// from them; read them, do not change them).
    pub params: ReachingParams,
    pub position: [f64; 2],
    t: usize,
    info: TaskInfo,
}

impl Reaching {
    pub fn new(params: ReachingParams) -> Self {
        let position = params.start;
        let info = info_with(&params);
        Self { params, position, t: 0, info }
    }

    pub fn distance_to_goal(&self) -> f64 {
        let dx = self.position[0] - self.params.goal[0];
        let dy = self.position[1] - self.params.goal[1];
        crate::math::sqrt(dx * dx + dy * dy)
    }
}

impl Task for Reaching {
    fn info(&self) -> &TaskInfo {
        &self.info
    }
    fn reset(&mut self, seed: u64) {
        let mut rng = crate::rng::rng_from_seed(seed);
        let s = self.params.start_noise;
        self.position = [
            self.params.start[0] + crate::rng::symmetric_uniform(&mut rng, s),
            self.params.start[1] + crate::rng::symmetric_uniform(&mut rng, s),
        ];
        self.t = 0;
    }
    fn observe(&self, obs: &mut [f32]) {
        obs[0] = self.position[0] as f32;
        obs[1] = self.position[1] as f32;
    }
    fn step(&mut self, action: &[f32]) {
        let v = self.params.max_speed;
        let clamp = |a: f32| if a.is_finite() { (a as f64).clamp(-v, v) } else { 0.0 };
        let (vx, vy) = (clamp(action[0]), clamp(action[1]));
        let drift = self.params.instability * self.position[1];
        self.position[0] += self.params.dt * vx;
        self.position[1] += self.params.dt * (vy + drift);
        // Keep the state bounded (an arena of ±5 m) so that a diverging
        // policy gives a finite, very poor score rather than overflow.
        self.position[0] = self.position[0].clamp(-ARENA, ARENA);
        self.position[1] = self.position[1].clamp(-ARENA, ARENA);
        self.t += 1;
    }
    fn t(&self) -> usize {
        self.t
    }
    fn achievement(&self) -> f64 {
        -self.distance_to_goal()
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// A proportional controller towards an aim point that cancels the known
/// lateral instability.
#[derive(Clone, Debug)]
pub struct ReachingDemonstrator {
    pub name: String,
    /// Nominal aim point (m).
    pub aim: [f64; 2],
    /// Half-width σ_g of the per-episode uniform noise on the aim (m).
    pub aim_noise: f64,
    /// Proportional gain (1/s).
    pub gain: f64,
    /// The plant's λ, which the demonstrator compensates.
    pub instability: f64,
    pub max_speed: f64,
    /// This episode's aim.
    pub current_aim: [f64; 2],
}

/// The optimal demonstrator's default aim noise σ_g (m).
pub const OPTIMAL_AIM_NOISE: f64 = 0.02;
/// The sub-optimal demonstrator's default aim noise σ_g (m): the task's
/// demonstration noise σ ([`scenario_with_noise`]).
pub const SUB_OPTIMAL_AIM_NOISE: f64 = 0.1;

impl ReachingDemonstrator {
    pub fn optimal(params: &ReachingParams) -> Self {
        Self::new(DemonstratorRole::Optimal.name(), params.goal, OPTIMAL_AIM_NOISE, params)
    }

    pub fn sub_optimal(params: &ReachingParams) -> Self {
        Self::new(
            DemonstratorRole::SubOptimal.name(),
            [params.goal[0] - 0.15, params.goal[1] + 0.25],
            SUB_OPTIMAL_AIM_NOISE,
            params,
        )
    }

    pub fn new(name: &str, aim: [f64; 2], aim_noise: f64, params: &ReachingParams) -> Self {
        Self {
            name: name.into(),
            aim,
            aim_noise,
            gain: 3.0,
            instability: params.instability,
            max_speed: params.max_speed,
            current_aim: aim,
        }
    }
}

impl Demonstrator for ReachingDemonstrator {
    fn name(&self) -> &str {
        &self.name
    }
    fn reset(&mut self, seed: u64, _obs: &[f32]) {
        let mut rng = crate::rng::rng_from_seed(seed);
        self.current_aim = [
            self.aim[0] + crate::rng::symmetric_uniform(&mut rng, self.aim_noise),
            self.aim[1] + crate::rng::symmetric_uniform(&mut rng, self.aim_noise),
        ];
    }
    fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        let (x, y) = (obs[0] as f64, obs[1] as f64);
        let v = self.max_speed;
        let ax = self.gain * (self.current_aim[0] - x);
        let ay = self.gain * (self.current_aim[1] - y) - self.instability * y;
        action[0] = ax.clamp(-v, v) as f32;
        action[1] = ay.clamp(-v, v) as f32;
    }
}

/// The reaching task with its optimal and sub-optimal demonstrators.
pub fn scenario() -> Scenario {
    scenario_with(ReachingParams::default())
}

/// The reaching task with demonstration noise σ (m): the sub-optimal
/// demonstrator's aim noise σ_g is σ and the optimal one's σ / 5 (their
/// defaults' ratio, [`OPTIMAL_AIM_NOISE`] and [`SUB_OPTIMAL_AIM_NOISE`]), so
/// σ = [`SUB_OPTIMAL_AIM_NOISE`] is [`scenario`] (docs/decisions.md §14).
pub fn scenario_with_noise(sigma: f64) -> Scenario {
    let params = ReachingParams::default();
    let mut optimal = ReachingDemonstrator::optimal(&params);
    optimal.aim_noise = sigma * (OPTIMAL_AIM_NOISE / SUB_OPTIMAL_AIM_NOISE);
    let mut sub_optimal = ReachingDemonstrator::sub_optimal(&params);
    sub_optimal.aim_noise = sigma;
    let mut scenario = scenario_with(params);
    scenario.demonstrators = vec![Box::new(optimal), Box::new(sub_optimal)];
    scenario
}

/// The registry's entry of the reaching task ([`crate::registry::TaskEntry`]).
pub const ENTRY: crate::registry::TaskEntry = crate::registry::TaskEntry {
    name: NAME,
    info,
    scenario,
    scenario_with_noise,
    demonstration_noise: || SUB_OPTIMAL_AIM_NOISE,
};

/// The reaching task with custom parameters.
pub fn scenario_with(params: ReachingParams) -> Scenario {
    Scenario {
        demonstrators: vec![
            Box::new(ReachingDemonstrator::optimal(&params)),
            Box::new(ReachingDemonstrator::sub_optimal(&params)),
        ],
        task: Box::new(Reaching::new(params)),
        defaults: defaults(),
    }
}

/// The protocol defaults of the reaching task.
fn defaults() -> TaskDefaults {
    TaskDefaults {
        // β = sd(R) of the trajectories in scope, the rule every task uses
        // (docs/decisions.md §20).
        temperature: 1.0,
        temperature_rule: crate::weighting::TemperatureRule::AchievementSd,
        // Within 10 cm of the goal counts as optimal for BC*/DART*.
        optimal_threshold: -0.1,
        // No cap on tr Σ (docs/decisions.md §20).
        max_disturbance_trace: None,
        tests_per_iteration: 3,
    }
}

/// Half-width of the arena the state is kept in (m; [`Reaching`]'s `step`).
const ARENA: f64 = 5.0;

/// The task's facts without building it (default parameters).
pub fn info() -> TaskInfo {
    info_with(&ReachingParams::default())
}

/// The facts of the task with parameters `p` ([`Reaching::new`]'s
/// [`Task::info`]).
///
/// Actuators: the velocity limit per axis, the arena kept 0.5 m clear as
/// the position envelope, and 40 m/s² (the velocity limit reached in
/// 0.025 s, half a control period). Observation bounds: the arena,
/// `[−5, 5]` m per axis (`step` clamps the point to it; for a start inside
/// it).
pub fn info_with(p: &ReachingParams) -> TaskInfo {
    let axis = |name| ActuatorLimits {
        name,
        max_speed: p.max_speed,
        position: [-(ARENA - 0.5), ARENA - 0.5],
        max_acceleration: 40.0,
    };
    TaskInfo {
        name: NAME,
        obs_dim: 2,
        action_dim: 2,
        horizon: p.horizon,
        dt: p.dt,
        actuators: vec![axis("x"), axis("y")],
        observation_bounds: vec![[-ARENA, ARENA]; 2],
        defaults: defaults(),
        plane: Plane {
            x_label: "x (m)",
            y_label: "y (m)",
            project: position_from_obs,
            marks: vec![(p.goal, "goal"), (p.start, "start")],
        },
        metrics: Vec::new(),
        headline: Headline { label: "sideways offset", unit: "m", of: final_sideways_offset },
    }
}

/// `|y|` (m) of a finished episode's last observation: how far to the side
/// of the axis the point ended (the optimal demonstrator aims on it).
pub fn final_sideways_offset(tau: &Trajectory) -> Option<f64> {
    let d = tau.header.obs_dim;
    tau.obs.chunks(d.max(1)).last().and_then(|o| o.get(1)).map(|y| f64::from(*y).abs())
}

/// The point's position `[x, y]` (m) from an observation; `[NaN, NaN]` for
/// a too short one.
pub fn position_from_obs(obs: &[f32]) -> [f64; 2] {
    match obs {
        [x, y, ..] => [f64::from(*x), f64::from(*y)],
        _ => [f64::NAN; 2],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
    use crate::disturbance::Disturbance;

    fn demo_achievement(which: usize, seed: u64) -> f64 {
        let mut sc = scenario();
        let d = sc.demonstrators[which].as_mut();
        let tau = run_episode(
            EpisodeKind::Demonstration,
            sc.task.as_mut(),
            Some(d),
            None,
            &Disturbance::zero(2),
            EpisodeSeeds::collection(seed, 0, 0),
        );
        tau.achievement()
    }

    #[test]
    fn optimal_demonstrator_beats_sub_optimal() {
        let mut sub_sum = 0.0;
        for seed in 0..20 {
            let opt = demo_achievement(0, seed);
            let sub = demo_achievement(1, seed);
            assert!(opt > -0.06, "optimal {opt}");
            assert!(sub < opt - 0.1, "sub-optimal {sub} vs optimal {opt}");
            sub_sum += sub;
        }
        assert!(sub_sum / 20.0 < -0.25, "sub-optimal mean {}", sub_sum / 20.0);
    }

    #[test]
    fn open_loop_errors_compound() {
        // Pushing straight right with no lateral feedback drifts away.
        let mut task = Reaching::new(ReachingParams::default());
        task.reset(3);
        let y0 = task.position[1];
        while !task.done() {
            task.step(&[1.0, 0.0]);
        }
        assert!(task.position[1].abs() > 10.0 * y0.abs().max(1e-3) || task.position[1].abs() >= 5.0);
    }

    #[test]
    fn a_task_with_other_parameters_reports_its_own_facts() {
        let params = ReachingParams { horizon: 7, dt: 0.01, max_speed: 2.5, goal: [0.5, 0.2], ..Default::default() };
        let mut task = Reaching::new(params);
        let own = task.info();
        assert_eq!((own.horizon, own.dt, own.action_limits()), (7, 0.01, vec![2.5, 2.5]));
        assert_eq!(own.plane.marks[0], ([0.5, 0.2], "goal"));
        task.reset(0);
        for _ in 0..7 {
            assert!(!task.done());
            task.step(&[10.0, 0.0]);
        }
        assert!(task.done(), "the episode ends at its own horizon");
        assert!((task.position[0] - 7.0 * 0.01 * 2.5).abs() < 0.03, "its own dt and speed limit: {:?}", task.position);
        let default = super::info();
        assert_eq!((default.horizon, default.dt), (60, 0.05), "the module's info is the defaults'");
    }

    #[test]
    fn non_finite_actions_stop() {
        let mut task = Reaching::new(ReachingParams { instability: 0.0, ..Default::default() });
        task.reset(1);
        let p = task.position;
        task.step(&[f32::NAN, f32::INFINITY]);
        assert_eq!(task.position, p);
        task.step(&[100.0, -100.0]);
        assert!((task.position[0] - p[0] - 0.05).abs() < 1e-12);
    }
}
