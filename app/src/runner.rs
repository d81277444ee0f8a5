//! Runs of Alg. 1 advanced in slices inside each frame's time budget (wasm
//! has no threads): one [`Session`] per method, ticked round robin.

use tawdi::Method;
use tawdi::alg1::{Phase, Session, TickEvent};
use web_time::{Duration, Instant};

use crate::settings::RunConfig;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Built, not started.
    Ready,
    Running,
    Paused,
    Finished,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Ready => "ready",
            Status::Running => "running",
            Status::Paused => "paused",
            Status::Finished => "finished",
        }
    }
}

pub struct Runner {
    /// The configuration the sessions were built with.
    pub config: RunConfig,
    pub sessions: Vec<Session>,
    /// The session the scene shows.
    pub focus: usize,
    pub status: Status,
    /// Sessions stop ticking once they have this many finished iterations
    /// (K for Run, one more for Step).
    target_iterations: usize,
    next: usize,
}

impl Runner {
    pub fn new(config: RunConfig) -> Self {
        let view = crate::tasks::view_for(config.task);
        let sessions: Vec<Session> = config
            .methods()
            .into_iter()
            .map(|method| {
                let scenario = view.scenario(Some(config.support_noise()));
                let method_config = config.method_config();
                Session::new(scenario, method, method_config, config.seed)
            })
            .collect();
        let focus = sessions.iter().position(|s| s.learner().method() == config.method).unwrap_or(0);
        Self { config, sessions, focus, status: Status::Ready, target_iterations: 0, next: 0 }
    }

    pub fn focused(&self) -> &Session {
        &self.sessions[self.focus]
    }

    pub fn iterations(&self) -> usize {
        self.config.count(&tawdi::parameter::ITERATIONS).max(1)
    }

    /// Finished iterations of the slowest session.
    pub fn completed_iterations(&self) -> usize {
        self.sessions.iter().map(|s| s.learner().history().len()).min().unwrap_or(0)
    }

    pub fn is_done(&self) -> bool {
        self.sessions.iter().all(Session::is_done)
    }

    pub fn run(&mut self) {
        if !self.is_done() {
            self.target_iterations = self.iterations();
            self.status = Status::Running;
        }
    }

    /// Run one more iteration of every session, then pause.
    pub fn step_iteration(&mut self) {
        if !self.is_done() {
            self.target_iterations = self.completed_iterations() + 1;
            self.status = Status::Running;
        }
    }

    pub fn pause(&mut self) {
        if self.status == Status::Running {
            self.status = Status::Paused;
        }
    }

    fn active(&self, s: &Session) -> bool {
        !s.is_done() && s.learner().history().len() < self.target_iterations
    }

    /// Advance the running sessions. At watchable speed each session takes
    /// at most `steps_per_frame` control steps (training always fills the
    /// budget); in fast-forward every tick fills the budget. Returns the
    /// number of ticks done.
    pub fn advance(&mut self, budget: Duration, steps_per_frame: usize, fast_forward: bool) -> usize {
        if self.status != Status::Running {
            return 0;
        }
        let start = Instant::now();
        let n = self.sessions.len();
        let mut steps = vec![0usize; n];
        let mut ticks = 0;
        loop {
            let mut progressed = false;
            for _ in 0..n {
                let i = self.next;
                self.next = (self.next + 1) % n;
                if !self.active(&self.sessions[i]) {
                    continue;
                }
                let controlling = matches!(self.sessions[i].phase, Phase::Collect { .. } | Phase::Test { .. });
                if controlling && !fast_forward && steps[i] >= steps_per_frame {
                    continue;
                }
                let event = self.sessions[i].tick();
                ticks += 1;
                progressed = true;
                if controlling {
                    steps[i] += 1;
                }
                if event == TickEvent::Finished {
                    continue;
                }
            }
            if !progressed || start.elapsed() >= budget {
                break;
            }
        }
        if self.sessions.iter().all(|s| !self.active(s)) {
            self.status = if self.is_done() { Status::Finished } else { Status::Paused };
        }
        ticks
    }

    /// A method's session, if this runner trains it.
    pub fn session_of(&self, method: Method) -> Option<&Session> {
        self.sessions.iter().find(|s| s.learner().method() == method)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> RunConfig {
        RunConfig::default().with(&tawdi::parameter::ITERATIONS, 2).with(&tawdi::parameter::EPOCHS, 3)
    }

    #[test]
    fn sliced_run_equals_the_core_loop() {
        let config = small();
        let mut runner = Runner::new(config.clone());
        runner.run();
        while runner.status == Status::Running {
            runner.advance(Duration::from_millis(1), 3, false);
        }
        assert_eq!(runner.status, Status::Finished);
        let view = crate::tasks::view_for(config.task);
        let mut scenario = view.scenario(Some(config.support_noise()));
        let method_config = config.method_config();
        let reference = tawdi::alg1::run(&mut scenario, config.method, &method_config, config.seed);
        assert_eq!(runner.focused().learner().history(), reference.iterations);
    }

    #[test]
    fn step_runs_exactly_one_iteration_of_every_method() {
        let mut runner = Runner::new(RunConfig { compare: true, ..small() });
        assert_eq!(runner.sessions.len(), Method::ALL.len());
        runner.step_iteration();
        while runner.status == Status::Running {
            runner.advance(Duration::from_millis(5), 100, true);
        }
        assert_eq!(runner.status, Status::Paused);
        assert!(runner.sessions.iter().all(|s| s.learner().history().len() == 1));
    }

    #[test]
    fn default_support_noise_is_the_core_scenario() {
        // σ at its default must reproduce the core's own scenario exactly.
        let config = small();
        let view = crate::tasks::view_for(config.task);
        let mut ours = view.scenario(Some(view.default_support_noise()));
        let mut core = tawdi::TaskKind::Reaching.scenario();
        let mc = config.method_config();
        let a = tawdi::alg1::run(&mut ours, Method::TawDi, &mc, 3);
        let b = tawdi::alg1::run(&mut core, Method::TawDi, &mc, 3);
        assert_eq!(a.iterations, b.iterations);
    }
}
