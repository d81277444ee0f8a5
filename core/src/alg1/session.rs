//! Alg. 1 in small ticks, for callers with a frame budget (the browser demo):
//! the same [`Learner`] steps as [`super::run`], cut where a frame may end.

use super::episode::Episode;
use super::{Learner, Method, MethodConfig, PolicyMismatch};
use crate::dataset::Trajectory;
use crate::disturbance::Disturbance;
use crate::policy::{Policy, Trainer};
use crate::task::Scenario;

/// Where a [`Session`] is in Alg. 1.
#[derive(Clone, Debug)]
pub enum Phase {
    Collect {
        e: usize,
        episode: Episode,
    },
    /// Training π^k (`None` when no data is in scope).
    Train {
        trainer: Option<Trainer>,
    },
    Test {
        j: usize,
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
        let num_demos = scenario.demonstrators.len();
        let demonstrator = scenario.demonstrators[e % num_demos].as_mut();
        let episode = learner.start_collection(scenario.task.as_mut(), demonstrator, e);
        Phase::Collect { e, episode }
    }

    pub fn is_done(&self) -> bool {
        matches!(self.phase, Phase::Done)
    }

    /// The learner's state (read only: it changes by ticking).
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// Use `policy` as the current π (a policy loaded from a file); the
    /// next training replaces it.
    pub fn install_policy(&mut self, policy: Policy) -> Result<(), PolicyMismatch> {
        self.learner.install_policy(policy)
    }

    /// The disturbance demonstrations are being collected under.
    pub fn collection_disturbance(&self) -> Disturbance {
        self.learner.collection_disturbance()
    }

    /// Do one small piece of work.
    pub fn tick(&mut self) -> TickEvent {
        let phase = std::mem::replace(&mut self.phase, Phase::Done);
        let task = self.scenario.task.as_mut();
        let (next, event) = match phase {
            Phase::Collect { e, mut episode } => {
                let num_demos = self.scenario.demonstrators.len();
                let demonstrator = self.scenario.demonstrators[e % num_demos].as_mut();
                let disturbance = self.learner.collection_disturbance();
                if episode.step(task, Some(demonstrator), self.learner.policy(), &disturbance) {
                    let tau = episode.finish(task);
                    self.learner.add_trajectory(tau, e);
                    if e + 1 < self.learner.config().episodes_per_iteration {
                        (Self::collect_phase(&mut self.scenario, &mut self.learner, e + 1), TickEvent::EpisodeCollected)
                    } else {
                        (Phase::Train { trainer: self.learner.start_training() }, TickEvent::EpisodeCollected)
                    }
                } else {
                    (Phase::Collect { e, episode }, TickEvent::Progress)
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
                        (Phase::Test { j: 0, episode: self.learner.start_test(task, 0) }, TickEvent::PolicyUpdated)
                    }
                } else {
                    (Phase::Train { trainer }, TickEvent::Progress)
                }
            }
            Phase::Test { j, mut episode } => {
                let zero = Disturbance::zero(self.learner.action_dim());
                if episode.step(task, None, self.learner.policy(), &zero) {
                    let tau = episode.finish(task);
                    self.learner.add_test(&tau);
                    self.current_tests.push(tau);
                    if j + 1 < self.learner.config().tests_per_iteration {
                        (Phase::Test { j: j + 1, episode: self.learner.start_test(task, j + 1) }, TickEvent::Progress)
                    } else {
                        self.learner.end_iteration();
                        self.last_tests = std::mem::take(&mut self.current_tests);
                        (Self::collect_phase(&mut self.scenario, &mut self.learner, 0), TickEvent::IterationDone)
                    }
                } else {
                    (Phase::Test { j, episode }, TickEvent::Progress)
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
