//! An iteration's independent pieces as jobs: the core describes the work,
//! the caller schedules it.
//!
//! Within iteration `k` of Alg. 1 the `E` collection episodes (line 3) do not
//! depend on each other, nor do the `n` test episodes of π^k: each resets
//! the task and the demonstrator from its own derived seeds
//! ([`EpisodeSeeds::collection`], [`EpisodeSeeds::test`]) and reads only the
//! policy and the disturbance fixed before the phase began. An
//! [`EpisodeJob`] is one such episode with every input it reads, so a
//! scheduler may run a phase's jobs in any order, on any thread or Web
//! Worker, each on its own copy of the scenario, and hand the trajectories
//! back in the jobs' order: the learner files them as if one loop had run
//! them ([`Learner::add_collected`], [`Learner::add_tests`]). The training
//! (line 5) and Σ's estimate (line 6) are one computation each and stay with
//! the learner.
//!
//! The core has no threads: [`EpisodeRunner`] is what a scheduler
//! implements, and a [`Scenario`] is the serial one. Across iterations, π^k's
//! tests are independent of iteration k+1 too: [`super::run_on`] hands them
//! to the runner beside the next iteration's work
//! ([`EpisodeRunner::run_beside`]). [`super::run`] is [`super::run_on`]
//! over the scenario itself, and [`super::Session`] ticks the same jobs'
//! episodes step by step.
//!
//! [`Learner::add_collected`]: super::Learner::add_collected
//! [`Learner::add_tests`]: super::Learner::add_tests

use super::episode::{Episode, EpisodeKind, EpisodeSeeds, run_episode};
use crate::dataset::Trajectory;
use crate::disturbance::Disturbance;
use crate::policy::Policy;
use crate::task::{Demonstrator, Scenario, Task};

/// One episode of an iteration with everything it reads: who acts, its
/// seeds, which demonstrator (by its index in [`Scenario::demonstrators`]),
/// the policy π^{k-1} or π^k it may call and the disturbance `N(0, Σ_k)` of
/// Eq. (prob_traj_noise) it is collected under (zero for tests).
///
/// Plain data (serde): the page sends jobs to Web Workers as JSON
/// (`app/src/workers.rs`; `float_roundtrip` and [`Policy`]'s own encoding
/// keep every bit).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeJob {
    /// Who acts (a demonstration, DAgger's learner-labelled episode, a test).
    pub kind: EpisodeKind,
    /// The episode's place in its phase: `e` of a collection, `j` of a test.
    pub index: usize,
    /// The seeds of the task's and the demonstrator's reset and of the noise.
    pub seeds: EpisodeSeeds,
    /// The demonstrator that acts or labels (`demonstrators[e % len]`);
    /// `None` for a test.
    pub demonstrator: Option<usize>,
    /// The learner's policy when the job reads it (DAgger's collection, a
    /// test); `None` otherwise or before the first training.
    pub policy: Option<Policy>,
    /// The disturbance the executed actions get.
    pub disturbance: Disturbance,
}

impl EpisodeJob {
    /// Start the episode on `scenario` (its task and demonstrator reset from
    /// the job's seeds): for callers that step it themselves ([`super::Session`]).
    pub fn start(&self, scenario: &mut Scenario) -> Episode {
        let (task, demonstrator) = self.parts(scenario);
        Episode::start(self.kind, task, demonstrator, self.seeds, &self.disturbance.sigma)
    }

    /// One control step of an episode this job started. True at its end.
    pub fn step(&self, episode: &mut Episode, scenario: &mut Scenario) -> bool {
        let (task, demonstrator) = self.parts(scenario);
        episode.step(task, demonstrator, self.policy.as_ref(), &self.disturbance)
    }

    /// Run the episode to its end on `scenario`.
    pub fn run(&self, scenario: &mut Scenario) -> Trajectory {
        let (task, demonstrator) = self.parts(scenario);
        self.run_with(task, demonstrator)
    }

    /// Run the episode on this task and demonstrator (the job's own
    /// demonstrator, when the caller holds the scenario's parts apart).
    pub fn run_with(&self, task: &mut dyn Task, demonstrator: Option<&mut dyn Demonstrator>) -> Trajectory {
        run_episode(self.kind, task, demonstrator, self.policy.as_ref(), &self.disturbance, self.seeds)
    }

    fn parts<'a>(&self, scenario: &'a mut Scenario) -> (&'a mut dyn Task, Option<&'a mut dyn Demonstrator>) {
        let Scenario { task, demonstrators, .. } = scenario;
        let demonstrator: Option<&'a mut dyn Demonstrator> =
            match self.demonstrator.and_then(|i| demonstrators.get_mut(i)) {
                Some(d) => Some(d.as_mut()),
                None => None,
            };
        (task.as_mut(), demonstrator)
    }
}

/// The sizes a scheduler's scenarios share: what the learner and the jobs
/// need to know of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ScenarioShape {
    pub obs_dim: usize,
    pub action_dim: usize,
    /// How many demonstrators take turns (`demonstrators.len()`).
    pub demonstrators: usize,
}

impl ScenarioShape {
    pub fn of(scenario: &Scenario) -> Self {
        let info = scenario.task.info();
        Self { obs_dim: info.obs_dim, action_dim: info.action_dim, demonstrators: scenario.demonstrators.len() }
    }
}

/// A scheduler of episode jobs: runs a phase's jobs, in any order and
/// anywhere, each on a scenario equal to the one the run was set up with,
/// and returns their trajectories in the jobs' order. Every schedule gives
/// the same bits: an episode depends on its job alone.
pub trait EpisodeRunner {
    /// The sizes of the scenarios the jobs run on.
    fn shape(&self) -> ScenarioShape;

    /// Run `jobs`; the trajectories in the jobs' order.
    fn run_episodes(&mut self, jobs: &[EpisodeJob]) -> Vec<Trajectory>;

    /// Run `jobs` and, at the same time if the runner can, `meanwhile`: work
    /// that does not read their results and may run episodes of its own on
    /// the runner it is handed. Returns the jobs' trajectories in order.
    fn run_beside(
        &mut self,
        jobs: &[EpisodeJob],
        meanwhile: &mut (dyn FnMut(&mut dyn EpisodeRunner) + Send),
    ) -> Vec<Trajectory>;
}

/// The serial runner: one job after the other on this scenario.
impl EpisodeRunner for Scenario {
    fn shape(&self) -> ScenarioShape {
        ScenarioShape::of(self)
    }

    fn run_episodes(&mut self, jobs: &[EpisodeJob]) -> Vec<Trajectory> {
        jobs.iter().map(|job| job.run(self)).collect()
    }

    /// `meanwhile`, then the jobs.
    fn run_beside(
        &mut self,
        jobs: &[EpisodeJob],
        meanwhile: &mut (dyn FnMut(&mut dyn EpisodeRunner) + Send),
    ) -> Vec<Trajectory> {
        meanwhile(self);
        self.run_episodes(jobs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alg1::{Learner, Method, quick_config, run, run_on};
    use crate::registry::TaskKind;

    /// A runner that runs each phase's jobs in reverse order, each on a
    /// scenario of its own: what a thread pool may do.
    struct Shuffled(TaskKind);

    impl EpisodeRunner for Shuffled {
        fn shape(&self) -> ScenarioShape {
            ScenarioShape::of(&self.0.scenario())
        }

        fn run_episodes(&mut self, jobs: &[EpisodeJob]) -> Vec<Trajectory> {
            let mut out: Vec<(usize, Trajectory)> =
                jobs.iter().enumerate().rev().map(|(i, job)| (i, job.run(&mut self.0.scenario()))).collect();
            out.sort_by_key(|(i, _)| *i);
            out.into_iter().map(|(_, tau)| tau).collect()
        }

        /// The jobs first, then `meanwhile`: the other order from the
        /// scenario's.
        fn run_beside(
            &mut self,
            jobs: &[EpisodeJob],
            meanwhile: &mut (dyn FnMut(&mut dyn EpisodeRunner) + Send),
        ) -> Vec<Trajectory> {
            let out = self.run_episodes(jobs);
            meanwhile(self);
            out
        }
    }

    #[test]
    fn any_order_on_fresh_scenarios_gives_the_serial_run_bit_for_bit() {
        for method in Method::ALL {
            let serial = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 5);
            let shuffled = run_on(&mut Shuffled(TaskKind::Reaching), method, &quick_config(), 5);
            assert_eq!(serial.iterations, shuffled.iterations, "{method}");
            assert_eq!(serial.dataset, shuffled.dataset, "{method}");
            assert_eq!(serial.policy, shuffled.policy, "{method}");
            assert_eq!(serial.last_tests, shuffled.last_tests, "{method}");
        }
    }

    #[test]
    fn a_phase_lists_one_job_per_episode_with_its_own_seeds() {
        let cfg = quick_config();
        let scenario = TaskKind::Reaching.scenario();
        let shape = ScenarioShape::of(&scenario);
        let learner = Learner::new(Method::TawDi, cfg.clone(), 3, shape.obs_dim, shape.action_dim);
        let jobs = learner.collection_jobs(shape.demonstrators);
        assert_eq!(jobs.len(), cfg.episodes_per_iteration);
        for (e, job) in jobs.iter().enumerate() {
            assert_eq!(job.index, e);
            assert_eq!(job.seeds, EpisodeSeeds::collection(3, 0, e));
            assert_eq!(job.demonstrator, Some(e % shape.demonstrators));
            assert_eq!(job.kind, EpisodeKind::Demonstration);
        }
        let tests = learner.test_jobs();
        assert_eq!(tests.len(), cfg.tests_per_iteration);
        assert!(tests.iter().all(|j| j.kind == EpisodeKind::Test && j.demonstrator.is_none()));
        assert_ne!(tests[0].seeds, tests[1].seeds);
    }
}
