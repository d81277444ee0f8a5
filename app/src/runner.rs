//! The runs of Alg. 1 the app shows: one [`Session`] per method, advanced
//! either on workers ([`crate::workers`]: the page's Web Workers, native
//! threads) or, where there are none, in slices inside each frame's time
//! budget on the UI thread, ticked round robin.
//!
//! On workers each session is the UI thread's copy of its run: the runner
//! sends the phase's episode jobs and the learner's lines 5–6 out, files
//! the answers in the jobs' order exactly as [`Session::tick`] does (so the
//! record is `alg1::run`'s, bit for bit), and replays the focused
//! session's finished episodes into its own scenario for the scene (the
//! recorded actions from the recorded seed: one physics step per drawn
//! step, no policy, no training). At watchable speed the focused session
//! waits for its replay before it files the next phase, so the student
//! sees every episode as before; in fast-forward only the latest one is
//! replayed and nothing waits.

use std::collections::{HashMap, VecDeque};

use tawdi::Method;
use tawdi::alg1::{EpisodeJob, EpisodeKind, Phase, Session, TickEvent};
use tawdi::dataset::Trajectory;
use web_time::{Duration, Instant};

use crate::settings::RunConfig;
use crate::workers::{Pool, Reply, Request, Setup};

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
    /// The workers, if the run is on them.
    pool: Option<Pool>,
    /// Each session's place in its run on the workers.
    remote: Vec<Remote>,
    /// The focused session's episodes being replayed for the scene.
    replay: Replay,
    /// Why the run on the workers stopped (a worker's failure).
    pub error: Option<String>,
    error_told: bool,
}

/// Where a session's run on the workers is.
#[derive(Debug, Default)]
enum Stage {
    /// Between phases: the next one is the collection of an iteration.
    #[default]
    Start,
    /// Waiting for the phase's episodes (collection or tests).
    Episodes { jobs: Vec<EpisodeJob>, results: Vec<Option<Trajectory>> },
    /// Waiting for π^k and Σ_{k+1}; `sent` is how many trajectories the
    /// learner held when it went (any added since are added again).
    Update { sent: usize },
}

#[derive(Debug, Default)]
struct Remote {
    stage: Stage,
    /// Requests in flight: id → job index (`usize::MAX`: the update).
    pending: HashMap<u64, usize>,
}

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
            pool: None,
            remote: Vec::new(),
            replay: Replay::default(),
            error: None,
            error_told: false,
        }
    }

    /// Run on `pool`'s workers (`None` or no workers: in the frame).
    pub fn with_pool(mut self, pool: Option<Pool>) -> Self {
        if let Some(mut pool) = pool.filter(|p| !p.is_empty()) {
            pool.clear();
            self.remote = self.sessions.iter().map(|_| Remote::default()).collect();
            self.replay = Replay { session: self.focus, ..Replay::default() };
            self.pool = Some(pool);
        }
        self
    }

    /// The workers, handed on to the next runner (a reset).
    pub fn take_pool(&mut self) -> Option<Pool> {
        self.pool.take()
    }

    /// A policy is being trained (on a worker, or in the frame's slices).
    pub fn training(&self) -> bool {
        if self.pool.is_some() {
            self.remote.iter().any(|r| matches!(r.stage, Stage::Update { .. }))
        } else {
            self.sessions.iter().any(|s| matches!(s.phase, Phase::Train { .. }))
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

    /// How many workers the run is on (0: in the frame).
    pub fn workers(&self) -> usize {
        self.pool.as_ref().map_or(0, Pool::len)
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
        if self.pool.is_some() {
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

    /// One frame of a run on the workers: file the answers, send what
    /// follows, replay up to `steps_per_frame` steps of the focused episode.
    /// Returns the number of answers filed and steps replayed.
    fn advance_remote(&mut self, steps_per_frame: usize, fast_forward: bool) -> usize {
        let Some(pool) = self.pool.as_mut() else { return 0 };
        let mut replies = pool.poll();
        replies.extend(pool.lost());
        let mut work = replies.len();
        for reply in replies {
            self.file(reply);
        }
        if self.error.is_none()
            && let Some(failure) = self.pool.as_ref().and_then(Pool::failure)
        {
            self.error = Some(format!("the workers stopped: {failure}"));
        }
        if self.error.is_some() {
            self.status = Status::Paused;
            return work;
        }
        if self.replay.session != self.focus {
            self.replay = Replay { session: self.focus, ..Replay::default() };
        }
        work += self.replay_steps(steps_per_frame.max(1));
        for i in 0..self.sessions.len() {
            self.drive(i, fast_forward);
        }
        if let Some(pool) = self.pool.as_mut() {
            // Hand the requests just made to idle workers now, not next frame.
            for reply in pool.poll() {
                work += 1;
                self.file(reply);
            }
        }
        let idle = self.remote.iter().all(|r| matches!(r.stage, Stage::Start)) && self.replay.is_idle();
        if idle && self.sessions.iter().all(|s| !self.active(s) && (s.is_done() || !s.learner().is_done())) {
            self.status = if self.is_done() { Status::Finished } else { Status::Paused };
        }
        work
    }

    /// File one answer into the session that asked.
    fn file(&mut self, reply: Reply) {
        let id = reply.id();
        let Some(i) = self.remote.iter().position(|r| r.pending.contains_key(&id)) else {
            if let Reply::Failed { id: 0, error } = reply {
                self.error = Some(error);
            }
            return; // a request of a run that was reset
        };
        let at = self.remote[i].pending.remove(&id).unwrap_or(usize::MAX);
        match reply {
            Reply::Failed { error, .. } => {
                self.error = Some(format!("{}: {error}", self.sessions[i].learner().method()))
            }
            Reply::Episode { trajectory, .. } => {
                if let Stage::Episodes { results, .. } = &mut self.remote[i].stage
                    && let Some(slot) = results.get_mut(at)
                {
                    *slot = Some(*trajectory);
                }
            }
            Reply::Updated { learner, .. } => {
                let Stage::Update { sent } = self.remote[i].stage else { return };
                let s = &mut self.sessions[i];
                let added: Vec<Trajectory> = s.learner().dataset().trajectories.get(sent..).unwrap_or(&[]).to_vec();
                s.set_learner(*learner);
                for tau in added {
                    s.add_external_trajectory(tau);
                }
                let tests = s.learner().test_jobs();
                if tests.is_empty() {
                    let mut learner = s.learner().clone();
                    learner.end_iteration();
                    s.set_learner(learner);
                    self.remote[i].stage = Stage::Start;
                } else {
                    self.send_episodes(i, tests);
                }
                if i == self.focus && self.replay.is_idle() {
                    self.sessions[i].phase = Phase::Train { trainer: None };
                }
            }
        }
    }

    /// Send a phase's episode jobs of session `i`.
    fn send_episodes(&mut self, i: usize, jobs: Vec<EpisodeJob>) {
        let setup = Setup { task: self.config.task, support_noise: self.config.support_noise() };
        let Some(pool) = self.pool.as_mut() else { return };
        for (at, job) in jobs.iter().enumerate() {
            let job = job.clone();
            let id = pool.submit(|id| Request::Episode { id, setup, job });
            self.remote[i].pending.insert(id, at);
        }
        let results = vec![None; jobs.len()];
        self.remote[i].stage = Stage::Episodes { jobs, results };
    }

    /// Move session `i` on once its phase's answers are in.
    fn drive(&mut self, i: usize, fast_forward: bool) {
        match &self.remote[i].stage {
            Stage::Start => {
                let s = &self.sessions[i];
                if s.learner().is_done() {
                    if i != self.focus || self.replay.is_idle() {
                        self.sessions[i].phase = Phase::Done;
                    }
                    return;
                }
                if !self.active(s) {
                    return;
                }
                let jobs = s.learner().collection_jobs(s.scenario.demonstrators.len());
                self.send_episodes(i, jobs);
            }
            Stage::Episodes { results, .. } if results.iter().all(Option::is_some) => {
                let watching = i == self.focus && !fast_forward;
                if watching && !self.replay.is_idle() {
                    return;
                }
                let Stage::Episodes { jobs, results } = std::mem::take(&mut self.remote[i].stage) else { return };
                let taus: Vec<Trajectory> = results.into_iter().flatten().collect();
                if i == self.focus {
                    if fast_forward {
                        self.replay.queue.clear();
                        if let (Some(job), Some(tau)) = (jobs.last(), taus.last()) {
                            self.replay.queue.push_back((job.clone(), tau.clone()));
                        }
                    } else {
                        self.replay.queue.extend(jobs.iter().cloned().zip(taus.iter().cloned()));
                    }
                }
                let testing = jobs.first().is_some_and(|j| j.kind == EpisodeKind::Test);
                let s = &mut self.sessions[i];
                let mut learner = s.learner().clone();
                if testing {
                    learner.add_tests(&taus);
                    learner.end_iteration();
                    s.set_learner(learner);
                    s.last_tests = taus;
                    self.remote[i].stage = Stage::Start;
                } else {
                    learner.add_collected(taus);
                    let sent = learner.dataset().len();
                    s.set_learner(learner.clone());
                    let Some(pool) = self.pool.as_mut() else { return };
                    let id = pool.submit(|id| Request::Update { id, learner: Box::new(learner) });
                    self.remote[i].pending.insert(id, usize::MAX);
                    self.remote[i].stage = Stage::Update { sent };
                }
            }
            _ => {}
        }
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
    fn run_frames(runner: &mut Runner, steps_per_frame: usize, fast_forward: bool) {
        for _ in 0..2_000_000 {
            if runner.status != Status::Running {
                return;
            }
            runner.advance(Duration::from_millis(5), steps_per_frame, fast_forward);
            std::thread::sleep(Duration::from_micros(50));
        }
        panic!("the run did not stop");
    }

    #[test]
    fn a_run_on_workers_is_the_core_loop_for_every_method_at_either_speed() {
        for (fast_forward, steps) in [(true, 40), (false, 7)] {
            let config = RunConfig { compare: true, ..small() };
            let mut runner = Runner::new(config.clone()).with_pool(Some(Pool::threads(2)));
            assert_eq!(runner.workers(), 2);
            runner.run();
            run_frames(&mut runner, steps, fast_forward);
            assert_eq!(runner.status, Status::Finished, "{:?}", runner.error);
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
