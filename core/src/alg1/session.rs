//! Alg. 1 in small ticks, for callers with a frame budget (the browser demo):
//! the same [`Learner`] steps and [`EpisodeJob`]s as [`super::run`], cut
//! where a frame may end.

use super::episode::{Episode, EpisodeKind};
use super::jobs::EpisodeJob;
use super::{Learner, Method, MethodConfig, PolicyMismatch};
use crate::dataset::Trajectory;
use crate::disturbance::Disturbance;
use crate::policy::{Policy, Trainer};
use crate::task::Scenario;

/// Where a [`Session`] is in Alg. 1.
#[derive(Clone, Debug)]
pub enum Phase {
    /// Collecting episode `job.index` of the iteration: `job` stepped on
    /// the session's scenario.
    Collect {
        job: EpisodeJob,
        episode: Episode,
    },
    /// Training π^k (`None` when no data is in scope).
    Train {
        trainer: Option<Trainer>,
    },
    /// Testing π^k, episode `job.index`.
    Test {
        job: EpisodeJob,
        episode: Episode,
    },
    Done,
}

/// What a tick did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TickEvent {
    /// Work inside a phase.
    Progress,
    /// An episode was collected.
    EpisodeCollected,
    /// π^k was trained and Σ_{k+1} estimated.
    PolicyUpdated,
    /// An iteration (with its tests) is complete.
    IterationDone,
    /// All K iterations are complete.
    Finished,
}

/// Alg. 1 as a state machine: each [`Session::tick`] is one control step or
/// `batches_per_tick` training batches, so a caller can fill a frame budget.
pub struct Session {
    pub scenario: Scenario,
    learner: Learner,
    pub phase: Phase,
    pub batches_per_tick: usize,
    /// Test episodes of the latest finished iteration.
    pub last_tests: Vec<Trajectory>,
    current_tests: Vec<Trajectory>,
}

impl Session {
    pub fn new(mut scenario: Scenario, method: Method, config: MethodConfig, seed: u64) -> Self {
        let (od, ad) = (scenario.task.info().obs_dim, scenario.task.info().action_dim);
        let mut learner = Learner::new(method, config, seed, od, ad);
        let phase = Self::collect_phase(&mut scenario, &mut learner, 0);
        Self { scenario, learner, phase, batches_per_tick: 1, last_tests: Vec::new(), current_tests: Vec::new() }
    }

    fn collect_phase(scenario: &mut Scenario, learner: &mut Learner, e: usize) -> Phase {
        if learner.is_done() {
            return Phase::Done;
        }
        let job = learner.collection_job(e, scenario.demonstrators.len());
        let episode = job.start(scenario);
        Phase::Collect { job, episode }
    }

    fn test_phase(scenario: &mut Scenario, learner: &Learner, j: usize) -> Phase {
        let job = learner.test_job(j);
        let episode = job.start(scenario);
        Phase::Test { job, episode }
    }

    pub fn is_done(&self) -> bool {
        matches!(self.phase, Phase::Done)
    }

    /// The learner's state (read only: it changes by ticking).
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// Take over `learner`: this session's learner advanced elsewhere on the
    /// same jobs (the page's Web Workers, `app/src/workers.rs`, which run
    /// the session's episodes and its lines 5–6 and keep this session as
    /// the UI's copy). The phase is the caller's to set.
    pub fn set_learner(&mut self, learner: Learner) {
        self.learner = learner;
    }

    /// Use `policy` as the current π (a policy loaded from a file); the
    /// next training replaces it.
    ///
    /// An episode in progress that calls the learner's policy (a test,
    /// DAgger's learner-labelled collection) calls this one from its next
    /// step on; a demonstration in progress stays one.
    pub fn install_policy(&mut self, policy: Policy) -> Result<(), PolicyMismatch> {
        self.learner.install_policy(policy)?;
        if let Phase::Collect { job, .. } | Phase::Test { job, .. } = &mut self.phase
            && job.kind != EpisodeKind::Demonstration
        {
            job.policy = self.learner.policy().cloned();
        }
        Ok(())
    }

    /// The disturbance demonstrations are being collected under.
    pub fn collection_disturbance(&self) -> Disturbance {
        self.learner.collection_disturbance()
    }

    /// Do one small piece of work.
    pub fn tick(&mut self) -> TickEvent {
        let phase = std::mem::replace(&mut self.phase, Phase::Done);
        let (next, event) = match phase {
            Phase::Collect { job, mut episode } => {
                if job.step(&mut episode, &mut self.scenario) {
                    let e = job.index;
                    let tau = episode.finish(self.scenario.task.as_ref());
                    self.learner.add_trajectory(tau, e);
                    if e + 1 < self.learner.config().episodes_per_iteration {
                        (Self::collect_phase(&mut self.scenario, &mut self.learner, e + 1), TickEvent::EpisodeCollected)
                    } else {
                        (Phase::Train { trainer: self.learner.start_training() }, TickEvent::EpisodeCollected)
                    }
                } else {
                    (Phase::Collect { job, episode }, TickEvent::Progress)
                }
            }
            Phase::Train { mut trainer } => {
                let finished = trainer.as_mut().is_none_or(|t| t.step_batches(self.batches_per_tick));
                if finished {
                    self.learner.finish_training(trainer);
                    self.learner.update_disturbance();
                    self.current_tests.clear();
                    if self.learner.config().tests_per_iteration == 0 {
                        self.learner.end_iteration();
                        (Self::collect_phase(&mut self.scenario, &mut self.learner, 0), TickEvent::IterationDone)
                    } else {
                        (Self::test_phase(&mut self.scenario, &self.learner, 0), TickEvent::PolicyUpdated)
                    }
                } else {
                    (Phase::Train { trainer }, TickEvent::Progress)
                }
            }
            Phase::Test { job, mut episode } => {
                if job.step(&mut episode, &mut self.scenario) {
                    let j = job.index;
                    let tau = episode.finish(self.scenario.task.as_ref());
                    self.learner.add_test(&tau);
                    self.current_tests.push(tau);
                    if j + 1 < self.learner.config().tests_per_iteration {
                        (Self::test_phase(&mut self.scenario, &self.learner, j + 1), TickEvent::Progress)
                    } else {
                        self.learner.end_iteration();
                        self.last_tests = std::mem::take(&mut self.current_tests);
                        (Self::collect_phase(&mut self.scenario, &mut self.learner, 0), TickEvent::IterationDone)
                    }
                } else {
                    (Phase::Test { job, episode }, TickEvent::Progress)
                }
            }
            Phase::Done => (Phase::Done, TickEvent::Finished),
        };
        self.phase = next;
        if self.is_done() && event == TickEvent::IterationDone { TickEvent::Finished } else { event }
    }

    /// Tick until the current iteration ends (or the run finishes).
    pub fn run_iteration(&mut self) {
        loop {
            match self.tick() {
                TickEvent::IterationDone | TickEvent::Finished => return,
                _ => {}
            }
        }
    }

    /// Tick to the end.
    pub fn run_to_end(&mut self) {
        while self.tick() != TickEvent::Finished {}
    }

    /// Add a trajectory recorded elsewhere (a human demonstration) to the
    /// current iteration; it is weighted by its achievement like any other.
    pub fn add_external_trajectory(&mut self, tau: Trajectory) {
        let e = self
            .learner
            .dataset()
            .trajectories
            .iter()
            .filter(|t| t.header.iteration == self.learner.iteration())
            .count();
        self.learner.add_trajectory(tau, e);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alg1::quick_config;
    use crate::alg1::run;
    use crate::registry::TaskKind;

    #[test]
    fn session_ticks_equal_the_readable_loop() {
        for method in Method::ALL {
            let a = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 4);
            let mut s = Session::new(TaskKind::Reaching.scenario(), method, quick_config(), 4);
            s.batches_per_tick = 3;
            s.run_to_end();
            assert_eq!(a.iterations, s.learner().history(), "{}", method.name());
            assert_eq!(&a.dataset, s.learner().dataset());
            assert_eq!(a.last_tests, s.last_tests);
        }
    }

    #[test]
    fn a_policy_loaded_between_iterations_changes_nothing_the_next_update_makes() {
        for method in [Method::TawDi, Method::DartStar] {
            let mut whole = Session::new(TaskKind::Reaching.scenario(), method, quick_config(), 6);
            whole.batches_per_tick = 3;
            whole.run_to_end();
            // The held-out states are fixed by the data, not by which policy
            // the learner held: a policy loaded from a file after iteration 0
            // (the same one) leaves every later number as it was.
            let mut s = Session::new(TaskKind::Reaching.scenario(), method, quick_config(), 6);
            s.batches_per_tick = 3;
            s.run_iteration();
            let loaded = s.learner().policy().cloned().expect("π^0 exists");
            s.install_policy(loaded).unwrap();
            s.run_to_end();
            assert_eq!(whole.learner().history(), s.learner().history(), "{method}");
        }
    }
}
