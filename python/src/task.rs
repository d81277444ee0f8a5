//! One task of the registry as an environment: reset, observe, step, its
//! bounds, its metrics and its demonstrators.
//!
//! This module is the crate's one home of the core's [`Task`] and
//! [`Demonstrator`] calls (`info`, `episode_metrics`, `payload_mass`):
//! everything else reads tasks through [`EnvTask`] and [`TaskKind`].

use tawdi::TaskKind;
use tawdi::rng::derive_seed;
use tawdi::task::{Demonstrator, Scenario, Task, TaskInfo};

use crate::error::{Error, Result, check_finite, check_len};

/// Per-dimension lower and upper bounds (`f32`, as Gymnasium's `Box`).
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    /// Lower bounds.
    pub low: Vec<f32>,
    /// Upper bounds.
    pub high: Vec<f32>,
}

/// The largest `f32` at or below `x`.
fn f32_down(x: f64) -> f32 {
    let f = x as f32;
    if f64::from(f) > x { f.next_down() } else { f }
}

/// The smallest `f32` at or above `x`.
fn f32_up(x: f64) -> f32 {
    let f = x as f32;
    if f64::from(f) < x { f.next_up() } else { f }
}

impl Bounds {
    /// Bounds `[lo_i, hi_i]` rounded outwards to `f32`: an `f64` value in
    /// `[lo_i, hi_i]` observed as `f32` (round to nearest) lies in the result.
    fn outward(pairs: impl IntoIterator<Item = (f64, f64)>) -> Self {
        let (low, high) = pairs.into_iter().map(|(lo, hi)| (f32_down(lo), f32_up(hi))).unzip();
        Self { low, high }
    }
}

/// The action bounds: `|a_i| ≤ v_max,i`, the actuator limits of
/// [`TaskInfo::actuators`] (the task clamps any action to them).
pub fn action_bounds(info: &TaskInfo) -> Bounds {
    Bounds::outward(info.actuators.iter().map(|a| (-a.max_speed, a.max_speed)))
}

/// The observation bounds the task guarantees
/// ([`TaskInfo::observation_bounds`]: the reaching arena, the excavation's
/// joint and speed limits and soil heights; the whole line where a task
/// states no bound).
pub fn observation_bounds(info: &TaskInfo) -> Bounds {
    Bounds::outward(info.observation_bounds.iter().map(|[lo, hi]| (*lo, *hi)))
}

/// The seed a demonstrator handed out by an [`EnvTask`] is reset with when
/// the task is reset with `seed` (`docs/decisions.md`, the Python
/// environments): derived, so that its draws are not the task's own.
pub fn demonstrator_seed(seed: u64) -> u64 {
    derive_seed(seed, "python-env-demonstrator", &[])
}

/// The task `kind` with its demonstrators and demonstration noise σ (m;
/// `None`: the task's default), σ checked against its domain like `tawdi reproduce
/// --demonstration-noise` ([`tawdi::parameter::DEMONSTRATION_NOISE`]).
pub fn scenario(kind: TaskKind, demonstration_noise: Option<f64>) -> Result<Scenario> {
    let mut overrides = tawdi_research::protocol::Overrides::new();
    if let Some(s) = demonstration_noise {
        overrides = overrides.with(&tawdi::parameter::DEMONSTRATION_NOISE, s);
    }
    Ok(kind.scenario_with_noise(overrides.setup(kind)?.demonstration_noise))
}

/// The index of the demonstrator called `name` among `demonstrators` of `kind`.
pub fn find_demonstrator(kind: TaskKind, demonstrators: &[Box<dyn Demonstrator>], name: &str) -> Result<usize> {
    demonstrators.iter().position(|d| d.name() == name).ok_or_else(|| Error::UnknownDemonstrator {
        task: kind.name(),
        name: name.to_string(),
        known: demonstrators.iter().map(|d| d.name()).collect::<Vec<_>>().join(", "),
    })
}

/// What one step did.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutcome {
    /// `s_{t+1}`.
    pub obs: Vec<f32>,
    /// The episode ended before its horizon (the task's own end).
    pub terminated: bool,
    /// The horizon `T` was reached.
    pub truncated: bool,
}

/// A task with its demonstrators, as an environment.
pub struct EnvTask {
    kind: TaskKind,
    task: Box<dyn Task>,
    demonstrators: Vec<Box<dyn Demonstrator>>,
    /// Reset at least once.
    started: bool,
    /// The observations of the episode so far (`t + 1` rows), for drawing its path.
    path: Vec<f32>,
}

impl EnvTask {
    /// The task `kind` with demonstration noise σ (m; `None`: the task's
    /// default, [`TaskKind::scenario_with_noise`]).
    pub fn new(kind: TaskKind, demonstration_noise: Option<f64>) -> Result<Self> {
        let scenario = scenario(kind, demonstration_noise)?;
        Ok(Self { kind, task: scenario.task, demonstrators: scenario.demonstrators, started: false, path: Vec::new() })
    }

    /// The task's registry name.
    pub fn kind(&self) -> TaskKind {
        self.kind
    }

    /// The task's facts ([`Task::info`]).
    pub fn info(&self) -> &TaskInfo {
        self.task.info()
    }

    /// The task itself, for viewers.
    pub fn task(&self) -> &dyn Task {
        self.task.as_ref()
    }

    /// The observations of the episode so far, `(t + 1) × obs_dim` row-major.
    pub fn path(&self) -> &[f32] {
        &self.path
    }

    /// The current observation `s_t`.
    pub fn observe(&self) -> Vec<f32> {
        let mut obs = vec![0.0; self.info().obs_dim];
        self.task.observe(&mut obs);
        obs
    }

    /// Start an episode: the task's `reset(seed)` (the initial-state noise
    /// drawn from `seed`, exactly as in Rust), then every demonstrator's
    /// reset with [`demonstrator_seed`]. Returns `s_0`.
    pub fn reset(&mut self, seed: u64) -> Vec<f32> {
        self.task.reset(seed);
        let obs = self.observe();
        for d in &mut self.demonstrators {
            d.reset(demonstrator_seed(seed), &obs);
        }
        self.started = true;
        self.path = obs.clone();
        obs
    }

    /// Apply `action` for one control period (clamped to the actuator
    /// limits by the task). A wrong length, a non-finite entry, a step
    /// before the first reset or after the episode's end is an error, and
    /// the task is left as it was.
    pub fn step(&mut self, action: &[f32]) -> Result<StepOutcome> {
        check_len("action", action, self.info().action_dim)?;
        check_finite("action", action)?;
        if !self.started {
            return Err(Error::Episode("step() before the first reset()"));
        }
        if self.task.done() {
            return Err(Error::Episode("the episode is over: call reset() before step()"));
        }
        self.task.step(action);
        let obs = self.observe();
        self.path.extend_from_slice(&obs);
        let done = self.task.done();
        let truncated = self.task.t() >= self.info().horizon;
        Ok(StepOutcome { obs, terminated: done && !truncated, truncated })
    }

    /// Steps taken since the reset.
    pub fn t(&self) -> usize {
        self.task.t()
    }

    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.task.done()
    }

    /// Task achievement `R(τ)` of the episode so far.
    pub fn achievement(&self) -> f64 {
        self.task.achievement()
    }

    /// The task's measurements of the episode so far: `achievement`
    /// (`R(τ)`), each of the task's episode metrics (the excavation's
    /// `deepest_cut_m` and `depth_violation`) and, for tasks with a scale,
    /// `moved_soil_kg` (the dump bin's mass sensor).
    pub fn metrics(&self) -> Vec<(&'static str, f64)> {
        let mut out = vec![("achievement", self.task.achievement())];
        out.extend(self.task.episode_metrics());
        if let Some(m) = self.task.payload_mass() {
            out.push(("moved_soil_kg", m));
        }
        out
    }

    /// The demonstrators' names, in the scenario's order.
    pub fn demonstrator_names(&self) -> Vec<String> {
        self.demonstrators.iter().map(|d| d.name().to_string()).collect()
    }

    /// The index of the demonstrator called `name`.
    pub fn demonstrator_index(&self, name: &str) -> Result<usize> {
        find_demonstrator(self.kind, &self.demonstrators, name)
    }

    /// Demonstrator `index`'s action `a^D` for `obs` (checked: length and finiteness).
    pub fn demonstrator_act(&mut self, index: usize, obs: &[f32]) -> Result<Vec<f32>> {
        check_len("observation", obs, self.info().obs_dim)?;
        check_finite("observation", obs)?;
        let mut action = vec![0.0; self.info().action_dim];
        self.demonstrators[index].act(obs, &mut action);
        Ok(action)
    }

    /// Reset demonstrator `index` for an episode starting at `obs`, with `seed`.
    pub fn demonstrator_reset(&mut self, index: usize, seed: u64, obs: &[f32]) -> Result<()> {
        check_len("observation", obs, self.info().obs_dim)?;
        check_finite("observation", obs)?;
        self.demonstrators[index].reset(seed, obs);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn within(b: &Bounds, obs: &[f32]) -> bool {
        obs.iter().zip(b.low.iter().zip(&b.high)).all(|(o, (lo, hi))| lo <= o && o <= hi)
    }

    #[test]
    fn a_reset_is_the_tasks_own_reset_for_the_same_seed() {
        for &kind in TaskKind::ALL {
            let mut env = EnvTask::new(kind, None).unwrap();
            for seed in [0, 7, u64::MAX] {
                let mut scenario = kind.scenario();
                scenario.task.reset(seed);
                let mut expected = vec![0.0; kind.info().obs_dim];
                scenario.task.observe(&mut expected);
                assert_eq!(env.reset(seed), expected, "{kind} seed {seed}");
            }
            assert_ne!(env.reset(1), env.reset(2), "{kind}: seeds matter");
        }
    }

    #[test]
    fn the_reaching_observation_saturates_at_the_arena() {
        let mut env = EnvTask::new(TaskKind::Reaching, None).unwrap();
        let b = observation_bounds(env.info());
        let mut top = f32::MIN;
        env.reset(3);
        while !env.done() {
            let obs = env.step(&[1.0, 1.0]).unwrap().obs;
            assert!(within(&b, &obs), "{obs:?}");
            top = top.max(obs[1]);
        }
        let arena = TaskKind::Reaching.info().observation_bounds[1][1];
        assert_eq!((f64::from(top), arena), (5.0, 5.0), "the unstable y reaches the arena's edge and stops there");
    }

    #[test]
    fn demonstrations_and_wild_actions_stay_within_the_observation_bounds() {
        for &kind in TaskKind::ALL {
            let info = kind.info();
            let b = observation_bounds(&info);
            assert_eq!((b.low.len(), b.high.len()), (info.obs_dim, info.obs_dim));
            let mut env = EnvTask::new(kind, None).unwrap();
            let steps = if kind == TaskKind::Excavation { 120 } else { info.horizon };
            for (seed, d) in [(0, Some(0)), (1, Some(1)), (2, None)] {
                let mut obs = env.reset(seed);
                assert!(within(&b, &obs), "{kind}: {obs:?}");
                for t in 0..steps {
                    let action = match d {
                        Some(d) => env.demonstrator_act(d, &obs).unwrap(),
                        // Full speed, alternating every 10 steps: joints hit their limits.
                        None => {
                            action_bounds(&info).high.iter().map(|h| if (t / 10) % 2 == 0 { *h } else { -*h }).collect()
                        }
                    };
                    obs = env.step(&action).unwrap().obs;
                    assert!(within(&b, &obs), "{kind} seed {seed} t {t}: {obs:?} not in {b:?}");
                }
            }
        }
    }

    #[test]
    fn bad_actions_are_refused_and_leave_the_task_as_it_was() {
        let mut env = EnvTask::new(TaskKind::Reaching, None).unwrap();
        assert_eq!(env.step(&[0.0, 0.0]).unwrap_err().to_string(), "step() before the first reset()");
        let s0 = env.reset(4);
        assert_eq!(env.step(&[f32::NAN, 0.0]).unwrap_err().to_string(), "action[0] = NaN is not a finite number");
        assert_eq!(env.step(&[0.0]).unwrap_err().to_string(), "action has shape [1], expected (2,)");
        assert_eq!((env.t(), env.observe()), (0, s0));
        while !env.done() {
            env.step(&[0.0, 0.0]).unwrap();
        }
        assert!(env.step(&[0.0, 0.0]).unwrap_err().to_string().contains("the episode is over"));
    }

    #[test]
    fn the_last_step_is_a_truncation_at_the_horizon() {
        let mut env = EnvTask::new(TaskKind::Reaching, None).unwrap();
        env.reset(0);
        let horizon = env.info().horizon;
        for t in 1..=horizon {
            let out = env.step(&[0.5, 0.0]).unwrap();
            assert_eq!((out.truncated, out.terminated), (t == horizon, false), "t = {t}");
        }
    }

    #[test]
    fn unknown_demonstrators_and_bad_noise_are_named() {
        let env = EnvTask::new(TaskKind::Reaching, None).unwrap();
        assert_eq!(env.demonstrator_index("sub_optimal").unwrap(), 1);
        let e = env.demonstrator_index("expert").unwrap_err().to_string();
        assert_eq!(e, "task reaching has no demonstrator \"expert\" (known: optimal, sub_optimal)");
        let e = EnvTask::new(TaskKind::Reaching, Some(-1.0)).err().unwrap().to_string();
        assert!(e.starts_with("demonstration_noise: -1 is out of range"), "{e}");
    }

    #[test]
    fn the_excavation_metrics_name_the_moved_soil_and_the_deepest_cut() {
        let mut env = EnvTask::new(TaskKind::Excavation, None).unwrap();
        env.reset(0);
        let names: Vec<&str> = env.metrics().iter().map(|m| m.0).collect();
        assert_eq!(names, ["achievement", "deepest_cut_m", "depth_violation", "moved_soil_kg"]);
        let m = env.metrics();
        assert_eq!(m[0].1, m[3].1, "R is the moved soil");
    }
}
