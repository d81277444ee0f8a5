//! The runs of Alg. 1 the app shows: one [`Session`] per method, computed
//! either on workers ([`crate::workers`], driven by [`crate::remote`]: the
//! page's Web Workers, native threads) or, where there are none, in slices
//! inside each frame's time budget on the UI thread, ticked round robin.
//!
//! On workers each session is the UI thread's copy of its run: every frame
//! takes the coordinator's learners into the sessions, and replays the
//! focused session's finished episodes into its own scenario for the scene
//! (the recorded actions from the recorded seed: one physics step per drawn
//! step, no policy, no training). At watchable speed the focused run waits
//! for that replay before it files its next phase, so the student sees
//! every episode as before; in fast-forward only the latest one is replayed
//! and nothing waits (docs/decisions.md §22).

use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

use tawdi::Method;
use tawdi::alg1::{EpisodeJob, EpisodeKind, Phase, Session, TickEvent};
use tawdi::dataset::Trajectory;
use tawdi::policy::Policy;
use web_time::{Duration, Instant};

use crate::remote::{Coordinator, RemoteRun};
use crate::settings::RunConfig;
use crate::workers::{Pool, Setup};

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
    /// The run on the workers, if it is on them (shared with the workers'
    /// message events, which pump it between frames).
    remote: Option<Rc<RefCell<Coordinator>>>,
    /// The coordinator's run versions the sessions hold.
    seen: Vec<u64>,
    /// The focused session's episodes being replayed for the scene.
    replay: Replay,
    /// Why the run on the workers stopped (a worker's failure).
    pub error: Option<String>,
    error_told: bool,
}

/// Steps of the scene's replay per frame in fast-forward (at least; more if
/// the steps/frame setting asks for more): an excavation episode in 50
/// frames, at a few milliseconds of physics a frame.
const FAST_FORWARD_REPLAY_STEPS: usize = 12;

/// The focused session's finished episodes, replayed step by step.
#[derive(Debug, Default)]
struct Replay {
    session: usize,
    queue: VecDeque<(EpisodeJob, Trajectory)>,
    /// The trajectory being replayed and the next step.
    current: Option<(Trajectory, usize)>,
}

impl Replay {
    fn is_idle(&self) -> bool {
        self.current.is_none() && self.queue.is_empty()
    }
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
        Self {
            config,
            sessions,
            focus,
            status: Status::Ready,
            target_iterations: 0,
            next: 0,
            remote: None,
            seen: Vec::new(),
            replay: Replay::default(),
            error: None,
            error_told: false,
        }
    }

    /// Run on `pool`'s workers (`None` or no workers: in the frame). Call
    /// before the first frame's [`Runner::advance`].
    pub fn with_pool(mut self, pool: Option<Pool>) -> Self {
        self.use_pool(pool);
        self
    }

    /// [`Runner::with_pool`] on this runner, in place.
    pub fn use_pool(&mut self, pool: Option<Pool>) {
        let Some(mut pool) = pool.filter(|p| !p.is_empty()) else { return };
        pool.clear();
        let runs =
            self.sessions.iter().map(|s| RemoteRun::new(s.learner().clone(), s.scenario.demonstrators.len())).collect();
        let setup = Setup { task: self.config.task, support_noise: self.config.support_noise() };
        let coordinator = Rc::new(RefCell::new(Coordinator::new(setup, pool, runs)));
        // A worker's answer is filed at once, between frames.
        let weak = Rc::downgrade(&coordinator);
        let wake: Rc<dyn Fn()> = Rc::new(move || {
            if let Some(c) = weak.upgrade()
                && let Ok(mut c) = c.try_borrow_mut()
            {
                c.wakes += 1;
                c.pump();
            }
        });
        if let Some(pool) = coordinator.borrow_mut().pool_mut() {
            pool.set_wakeup(wake);
        }
        self.seen = vec![0; self.sessions.len()];
        self.replay = Replay { session: self.focus, ..Replay::default() };
        self.remote = Some(coordinator);
    }

    /// The workers, handed on to the next runner (a reset).
    pub fn take_pool(&mut self) -> Option<Pool> {
        self.remote.take().and_then(|c| c.borrow_mut().take_pool())
    }

    /// A policy is being trained (on a worker, or in the frame's slices).
    pub fn training(&self) -> bool {
        match &self.remote {
            Some(c) => c.borrow().runs.iter().any(RemoteRun::is_training),
            None => self.sessions.iter().any(|s| matches!(s.phase, Phase::Train { .. })),
        }
    }

    /// [`Runner::error`], the first time it is asked for.
    pub fn new_error(&mut self) -> Option<String> {
        if self.error_told {
            return None;
        }
        self.error_told = self.error.is_some();
        self.error.clone()
    }

    /// The workers' traffic (`null` in the frame).
    pub fn worker_stats(&self) -> serde_json::Value {
        self.remote.as_ref().map_or(serde_json::Value::Null, |c| c.borrow().stats())
    }

    /// How many workers the run is on (0: in the frame).
    pub fn workers(&self) -> usize {
        self.remote.as_ref().map_or(0, |c| c.borrow().workers())
    }

    /// The workers that take requests now (one may sit out while the scene
    /// animates, [`crate::workers::worker_count`]).
    pub fn active_workers(&self) -> usize {
        self.remote.as_ref().map_or(0, |c| c.borrow().active_workers())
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
            self.tell_remote(true);
        }
    }

    /// Run one more iteration of every session, then pause.
    pub fn step_iteration(&mut self) {
        if !self.is_done() {
            self.target_iterations = self.completed_iterations() + 1;
            self.status = Status::Running;
            self.tell_remote(true);
        }
    }

    pub fn pause(&mut self) {
        if self.status == Status::Running {
            self.status = Status::Paused;
            self.tell_remote(false);
        }
    }

    fn tell_remote(&mut self, running: bool) {
        if let Some(c) = &self.remote {
            let mut c = c.borrow_mut();
            c.target_iterations = self.target_iterations;
            c.running = running && self.error.is_none();
        }
    }

    /// Add a trajectory recorded elsewhere (a human demonstration, an
    /// imported data set) to every session's current iteration.
    pub fn add_external_trajectory(&mut self, tau: &Trajectory) {
        for s in &mut self.sessions {
            s.add_external_trajectory(tau.clone());
        }
        if let Some(c) = &self.remote {
            c.borrow_mut().add_external_trajectory(tau);
        }
    }

    /// Use `policy` as session `i`'s π (a loaded file) until its next
    /// training; `tests` are its rollouts, shown as the latest tests.
    pub fn install_policy(&mut self, i: usize, policy: Policy, tests: Vec<Trajectory>) {
        let Some(s) = self.sessions.get_mut(i) else { return };
        if s.install_policy(policy.clone()).is_err() {
            return;
        }
        s.last_tests = tests.clone();
        if let Some(c) = &self.remote {
            c.borrow_mut().install_policy(i, policy, tests);
        }
    }

    fn active(&self, s: &Session) -> bool {
        !s.is_done() && s.learner().history().len() < self.target_iterations
    }

    /// Advance the running sessions. In the frame: at watchable speed each
    /// session takes at most `steps_per_frame` control steps (training
    /// always fills the budget); in fast-forward every tick fills the
    /// budget. On workers: file what they answered and replay up to
    /// `steps_per_frame` steps of the focused episode. Returns the number of
    /// ticks (answers and replayed steps) done.
    pub fn advance(&mut self, budget: Duration, steps_per_frame: usize, fast_forward: bool) -> usize {
        if self.status != Status::Running {
            return 0;
        }
        if self.remote.is_some() {
            return self.advance_remote(steps_per_frame, fast_forward);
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

    /// One frame of a run on the workers.
    fn advance_remote(&mut self, steps_per_frame: usize, fast_forward: bool) -> usize {
        let Some(coordinator) = self.remote.clone() else { return 0 };
        if self.replay.session != self.focus {
            self.replay = Replay { session: self.focus, ..Replay::default() };
        }
        self.hold(fast_forward);
        let mut work = coordinator.borrow_mut().pump();
        work += self.sync_remote(fast_forward);
        if self.error.is_some() {
            self.status = Status::Paused;
            self.tell_remote(false);
            return work;
        }
        let replay = if fast_forward { steps_per_frame.max(FAST_FORWARD_REPLAY_STEPS) } else { steps_per_frame.max(1) };
        work += self.replay_steps(replay);
        self.hold(fast_forward);
        if !self.replay.is_idle() || !fast_forward {
            // Let a phase the replay just released be filed this frame.
            work += coordinator.borrow_mut().pump();
            work += self.sync_remote(fast_forward);
        }
        let c = coordinator.borrow();
        for (i, s) in self.sessions.iter_mut().enumerate() {
            let replaying = i == self.replay.session && !self.replay.is_idle();
            if replaying {
                continue;
            }
            if s.learner().is_done() && c.runs[i].is_idle() {
                s.phase = Phase::Done;
            } else if c.runs[i].is_training() && !matches!(s.phase, Phase::Train { .. }) {
                s.phase = Phase::Train { trainer: None };
            }
        }
        // In fast-forward the run does not wait for the scene: a replay
        // still going when the last phase is filed is dropped.
        let idle = c.is_idle() && (fast_forward || self.replay.is_idle());
        drop(c);
        if idle
            && self
                .sessions
                .iter()
                .all(|s| s.learner().is_done() || s.learner().history().len() >= self.target_iterations)
        {
            self.replay = Replay { session: self.focus, ..Replay::default() };
            for s in &mut self.sessions {
                if s.learner().is_done() {
                    s.phase = Phase::Done;
                }
            }
            self.status = if self.is_done() { Status::Finished } else { Status::Paused };
            self.tell_remote(false);
        }
        work
    }

    /// The focused run holds its next phase while its replay is shown at
    /// watchable speed, and runs its tests as a phase of their own there
    /// (the scene shows them before the next collection); every other run,
    /// and the focused one in fast-forward, tests π^k beside iteration k+1.
    /// At watchable speed the pool's spare worker sits out (the UI thread
    /// draws every frame).
    fn hold(&self, fast_forward: bool) {
        if let Some(c) = &self.remote {
            let idle = self.replay.is_idle();
            let mut c = c.borrow_mut();
            for (i, run) in c.runs.iter_mut().enumerate() {
                let shown = i == self.focus && !fast_forward;
                run.hold = shown && !idle;
                run.overlap = !shown;
            }
            if let Some(pool) = c.pool_mut() {
                pool.set_watching(!fast_forward);
            }
        }
    }

    /// Take the coordinator's learners into the sessions, and the focused
    /// run's filed phases into the replay. Returns the number of phases.
    fn sync_remote(&mut self, fast_forward: bool) -> usize {
        let Some(coordinator) = self.remote.clone() else { return 0 };
        let mut c = coordinator.borrow_mut();
        if self.error.is_none() {
            self.error = c.error.clone();
        }
        let mut phases = 0;
        for (i, run) in c.runs.iter_mut().enumerate() {
            let filed = run.take_filed();
            phases += filed.len();
            if i == self.focus {
                if fast_forward {
                    if let Some((jobs, taus)) = filed.last()
                        && let (Some(job), Some(tau)) = (jobs.last(), taus.last())
                    {
                        self.replay.queue.clear();
                        self.replay.queue.push_back((job.clone(), tau.clone()));
                    }
                } else {
                    for (jobs, taus) in filed {
                        self.replay.queue.extend(jobs.into_iter().zip(taus));
                    }
                }
            }
            if self.seen.get(i) != Some(&run.version) {
                let s = &mut self.sessions[i];
                s.set_learner(run.learner.clone());
                s.last_tests = run.last_tests.clone();
                self.seen[i] = run.version;
            }
        }
        phases
    }

    /// Replay up to `steps` steps of the focused session's finished
    /// episodes into its scenario and its phase (what the scene draws).
    fn replay_steps(&mut self, steps: usize) -> usize {
        let Some(s) = self.sessions.get_mut(self.replay.session) else { return 0 };
        let mut done = 0;
        while done < steps {
            if self.replay.current.is_none() {
                let Some((job, tau)) = self.replay.queue.pop_front() else { break };
                let episode = job.start(&mut s.scenario);
                s.phase = if job.kind == EpisodeKind::Test {
                    Phase::Test { job, episode }
                } else {
                    Phase::Collect { job, episode }
                };
                self.replay.current = Some((tau, 0));
            }
            let Some((tau, t)) = self.replay.current.as_mut() else { break };
            if *t >= tau.len() {
                self.replay.current = None;
                continue;
            }
            if let Phase::Collect { episode, .. } | Phase::Test { episode, .. } = &mut s.phase {
                let step = tau.step_record(*t);
                episode.trajectory.push(&step.obs, &step.label, &step.executed, step.flags);
                s.scenario.task.step(&step.executed);
            }
            *t += 1;
            done += 1;
        }
        done
    }

    /// A method's session, if this runner trains it.
    pub fn session_of(&self, method: Method) -> Option<&Session> {
        self.sessions.iter().find(|s| s.learner().method() == method)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::workers::Pool;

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

    /// Advance until the status leaves Running (bounded in frames).
    /// Returns, per session, whether its tests were seen running beside a
    /// later iteration while a policy was out training.
    fn run_frames(runner: &mut Runner, steps_per_frame: usize, fast_forward: bool) -> Vec<bool> {
        let mut beside = vec![false; runner.sessions.len()];
        for _ in 0..2_000_000 {
            if runner.status != Status::Running {
                return beside;
            }
            runner.advance(Duration::from_millis(5), steps_per_frame, fast_forward);
            if let Some(c) = &runner.remote {
                for (seen, run) in beside.iter_mut().zip(&c.borrow().runs) {
                    *seen |= run.tests_beside() > 0 && run.is_training();
                }
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        panic!("the run did not stop");
    }

    #[test]
    fn a_run_on_workers_is_the_core_loop_for_every_method_at_either_speed() {
        for (fast_forward, steps) in [(true, 40), (false, 7)] {
            let config = RunConfig { compare: true, ..small() };
            let mut runner = Runner::new(config.clone()).with_pool(Some(Pool::threads(2).with_spare(1)));
            assert_eq!(runner.workers(), 2);
            runner.run();
            let beside = run_frames(&mut runner, steps, fast_forward);
            assert_eq!(runner.status, Status::Finished, "{:?}", runner.error);
            // The spare worker sat out at watchable speed.
            assert_eq!(runner.active_workers(), if fast_forward { 2 } else { 1 });
            // π^k's tests ran beside π^{k+1}'s training, except the focused
            // run's at watchable speed (the scene shows them in order).
            for (i, seen) in beside.iter().enumerate() {
                assert_eq!(*seen, fast_forward || i != runner.focus, "session {i}, fast-forward {fast_forward}");
            }
            for s in &runner.sessions {
                let view = crate::tasks::view_for(config.task);
                let mut scenario = view.scenario(Some(config.support_noise()));
                let method = s.learner().method();
                let reference = tawdi::alg1::run(&mut scenario, method, &config.method_config(), config.seed);
                assert_eq!(s.learner().history(), reference.iterations, "{method} (fast-forward {fast_forward})");
                assert_eq!(s.learner().dataset(), &reference.dataset, "{method}");
                assert_eq!(s.last_tests, reference.last_tests, "{method}");
                assert!(s.is_done());
            }
        }
    }

    #[test]
    fn on_workers_step_runs_one_iteration_and_pause_holds_the_state() {
        let mut runner = Runner::new(RunConfig { compare: true, ..small() }).with_pool(Some(Pool::threads(2)));
        runner.step_iteration();
        run_frames(&mut runner, 5, false);
        assert_eq!(runner.status, Status::Paused);
        assert!(runner.sessions.iter().all(|s| s.learner().history().len() == 1));
        // Paused mid-iteration: nothing is filed until Run.
        runner.run();
        runner.advance(Duration::from_millis(5), 5, true);
        runner.pause();
        let before: Vec<usize> = runner.sessions.iter().map(|s| s.learner().dataset().len()).collect();
        std::thread::sleep(Duration::from_millis(300));
        for _ in 0..50 {
            runner.advance(Duration::from_millis(5), 5, true);
        }
        let after: Vec<usize> = runner.sessions.iter().map(|s| s.learner().dataset().len()).collect();
        assert_eq!(before, after);
        runner.run();
        run_frames(&mut runner, 5, true);
        assert_eq!(runner.status, Status::Finished, "{:?}", runner.error);
        // The workers pass on to the next run (a reset), which starts clean.
        let pool = runner.take_pool();
        let mut next = Runner::new(small()).with_pool(pool);
        next.run();
        run_frames(&mut next, 5, true);
        assert_eq!(next.status, Status::Finished);
        assert_eq!(next.focused().learner().history().len(), 2);
    }

    #[test]
    fn a_trajectory_added_while_the_workers_train_is_kept() {
        let config = RunConfig { compare: true, ..small() };
        let mut runner = Runner::new(config.clone()).with_pool(Some(Pool::threads(1)));
        let view = crate::tasks::view_for(config.task);
        let mut scenario = view.scenario(Some(config.support_noise()));
        let job = runner.focused().learner().collection_job(0, scenario.demonstrators.len());
        let mut tau = job.run(&mut scenario);
        tau.header.demonstrator = "outside".into();
        runner.run();
        // Until some method's policy is out on a worker.
        for _ in 0..200_000 {
            runner.advance(Duration::from_millis(5), 5, true);
            if runner.training() {
                break;
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        assert!(runner.training(), "no training was seen in flight");
        runner.add_external_trajectory(&tau);
        run_frames(&mut runner, 5, true);
        assert_eq!(runner.status, Status::Finished, "{:?}", runner.error);
        for s in &runner.sessions {
            let n = s.learner().dataset().trajectories.iter().filter(|t| t.header.demonstrator == "outside").count();
            assert_eq!(n, 1, "{}", s.learner().method());
        }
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
