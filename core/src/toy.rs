//! A toy third task, compiled only with the `toy-task` feature: it shows that
//! a task is this module and one entry in the registry
//! ([`crate::registry::TaskKind::entry`]), with nothing else touched. Its own
//! test run (`cargo xtask test`, the third-task step) takes it through
//! `tawdi reproduce`, the reports and the app's settings.
//!
//! A point on a line, velocity-controlled from `x_0 ~ U(−0.05, 0.05)` m
//! towards a goal at `x = 1` m; `R(τ) = −|x_T − 1|` (m). The optimal
//! demonstrator aims at the goal, the sub-optimal one at 0.7 m; each draws
//! its aim from `U(−σ, σ)` around the nominal one.

use crate::dataset::Trajectory;
use crate::rng::{rng_from_seed, symmetric_uniform};
use crate::task::{
    ActuatorLimits, Demonstrator, DemonstratorRole, Headline, Plane, Scenario, Task, TaskDefaults, TaskInfo,
};

/// The task's stable name.
pub const NAME: &str = "toy";
/// The goal (m).
const GOAL: f64 = 1.0;
/// Steps of an episode.
const HORIZON: usize = 20;
/// Control period (s).
const DT: f64 = 0.1;
/// Actuator limit (m/s).
const MAX_SPEED: f64 = 1.0;
/// The demonstrators' aim noise σ (m).
const AIM_NOISE: f64 = 0.02;

/// The registry's entry of the toy task.
pub const ENTRY: crate::registry::TaskEntry =
    crate::registry::TaskEntry { name: NAME, info, scenario, scenario_with_noise, demonstration_noise: || AIM_NOISE };

/// The point on its line.
#[derive(Clone, Debug)]
pub struct Toy {
    x: f64,
    t: usize,
    info: TaskInfo,
}

impl Default for Toy {
    fn default() -> Self {
        Self { x: 0.0, t: 0, info: info() }
    }
}

impl Task for Toy {
    fn info(&self) -> &TaskInfo {
        &self.info
    }
    fn reset(&mut self, seed: u64) {
        self.x = symmetric_uniform(&mut rng_from_seed(seed), 0.05);
        self.t = 0;
    }
    fn observe(&self, obs: &mut [f32]) {
        obs[0] = self.x as f32;
    }
    fn step(&mut self, action: &[f32]) {
        let a = action[0];
        let v = if a.is_finite() { f64::from(a).clamp(-MAX_SPEED, MAX_SPEED) } else { 0.0 };
        self.x += DT * v;
        self.t += 1;
    }
    fn t(&self) -> usize {
        self.t
    }
    fn achievement(&self) -> f64 {
        -(self.x - GOAL).abs()
    }
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// A proportional controller towards its aim.
#[derive(Clone, Debug)]
pub struct ToyDemonstrator {
    role: DemonstratorRole,
    aim: f64,
    aim_noise: f64,
    current_aim: f64,
}

impl Demonstrator for ToyDemonstrator {
    fn name(&self) -> &str {
        self.role.name()
    }
    fn reset(&mut self, seed: u64, _obs: &[f32]) {
        self.current_aim = self.aim + symmetric_uniform(&mut rng_from_seed(seed), self.aim_noise);
    }
    fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        action[0] = (2.0 * (self.current_aim - f64::from(obs[0]))).clamp(-MAX_SPEED, MAX_SPEED) as f32;
    }
}

/// The toy task with its two demonstrators.
pub fn scenario() -> Scenario {
    scenario_with_noise(AIM_NOISE)
}

/// The toy task with aim noise σ (m).
pub fn scenario_with_noise(sigma: f64) -> Scenario {
    let demonstrator = |role, aim| -> Box<dyn Demonstrator> {
        Box::new(ToyDemonstrator { role, aim, aim_noise: sigma, current_aim: aim })
    };
    Scenario {
        task: Box::new(Toy::default()),
        demonstrators: vec![
            demonstrator(DemonstratorRole::Optimal, GOAL),
            demonstrator(DemonstratorRole::SubOptimal, 0.7),
        ],
        defaults: defaults(),
    }
}

fn defaults() -> TaskDefaults {
    TaskDefaults {
        temperature: 1.0,
        temperature_rule: crate::weighting::TemperatureRule::AchievementSd,
        optimal_threshold: -0.1,
        max_disturbance_trace: None,
        tests_per_iteration: 2,
    }
}

/// The toy task's facts. Observations: `|x_t| ≤ 0.05 + T · dt · v_max` m
/// (the start's noise plus the farthest the point can go; widened by 10⁻⁹
/// relative for the rounding of the sum of the steps).
pub fn info() -> TaskInfo {
    let reach = (0.05 + HORIZON as f64 * DT * MAX_SPEED) * (1.0 + 1e-9);
    TaskInfo {
        name: NAME,
        obs_dim: 1,
        action_dim: 1,
        horizon: HORIZON,
        dt: DT,
        actuators: vec![ActuatorLimits {
            name: "x",
            max_speed: MAX_SPEED,
            position: [-2.0, 3.0],
            max_acceleration: 20.0,
        }],
        observation_bounds: vec![[-reach, reach]],
        defaults: defaults(),
        plane: Plane {
            x_label: "x (m)",
            y_label: "–",
            project: |obs| match obs {
                // 0 on the axis for a finite x, NaN for a NaN one.
                [x, ..] => [f64::from(*x), f64::from(*x) * 0.0],
                [] => [f64::NAN; 2],
            },
            marks: vec![([GOAL, 0.0], "goal")],
        },
        metrics: Vec::new(),
        headline: Headline { label: "final position", unit: "m", of: final_position },
    }
}

/// `x_T` (m) of a finished episode.
fn final_position(tau: &Trajectory) -> Option<f64> {
    tau.obs.last().map(|x| f64::from(*x))
}
