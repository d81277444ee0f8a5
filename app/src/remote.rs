//! A run of Alg. 1 on the workers ([`crate::workers`]): the learners, the
//! phase each is in, and the requests in flight. [`Coordinator::pump`] files
//! the answers that have arrived and sends what follows; in the page it runs
//! as soon as a worker answers (the worker's message event), not at the next
//! frame, so a phase's turnaround does not wait for the browser to paint.
//! The runner ([`crate::runner`]) copies the learners into its sessions for
//! the views each frame.
//!
//! The answers are filed exactly as [`tawdi::alg1::Session::tick`] files
//! them: a phase's trajectories in its jobs' order (`add_collected`,
//! `add_tests`), then lines 5–6 on a worker, so the record is `alg1::run`'s.
//! As in [`tawdi::alg1::run_on`], the tests of π^k may run beside iteration
//! k+1 ([`RemoteRun::overlap`]): nothing of iteration k+1 reads them, and
//! they are filed into iteration k's record when they are in
//! (`add_tests_of`), so the record is the same.

use std::collections::{HashMap, VecDeque};

use tawdi::alg1::{EpisodeJob, EpisodeKind, Learner};
use tawdi::dataset::Trajectory;
use tawdi::policy::Policy;

use crate::workers::{Pool, Reply, Request, Setup};

/// Moves of one run in one pump, at most ([`Coordinator::pump`]): more
/// than it can make (the tests beside of a few iterations, a phase, the
/// next collection).
const MAX_MOVES: usize = 16;

/// Where one method's run is.
#[derive(Debug, Default)]
enum Stage {
    /// Between phases: the next one is the collection of an iteration.
    #[default]
    Start,
    /// Waiting for the phase's episodes (collection or tests).
    Episodes { jobs: Vec<EpisodeJob>, results: Vec<Option<Trajectory>> },
    /// Waiting for π^k and Σ_{k+1}; `sent` is how many trajectories the
    /// learner held when it went (any added since are added again), and
    /// `tests` the tests of earlier iterations filed since (filed again).
    Update { sent: usize, tests: Vec<(usize, Vec<Trajectory>)> },
}

/// The tests of a closed iteration `k`, running beside the next one.
#[derive(Debug)]
struct Beside {
    k: usize,
    jobs: Vec<EpisodeJob>,
    results: Vec<Option<Trajectory>>,
}

/// What a request in flight is for.
#[derive(Clone, Copy, Debug)]
enum Slot {
    /// Job `at` of the stage's phase.
    Phase(usize),
    /// Test `at` of iteration `k`'s tests beside the next iteration.
    Beside {
        k: usize,
        at: usize,
    },
    Update,
}

/// One method's run on the workers.
pub struct RemoteRun {
    /// The learner, as the answers filed so far leave it.
    pub learner: Learner,
    /// The latest iteration's test episodes.
    pub last_tests: Vec<Trajectory>,
    /// Phases filed since [`RemoteRun::take_filed`]: their jobs and
    /// trajectories (for the scene's replay).
    filed: Vec<(Vec<EpisodeJob>, Vec<Trajectory>)>,
    /// Don't file a finished phase yet (the scene is still replaying the
    /// previous one at watchable speed).
    pub hold: bool,
    /// Run π^k's tests beside iteration k+1 when the run goes on to it
    /// (the runner's choice: fast-forward, or a run the scene does not
    /// show); else they are a phase of their own, before k+1.
    pub overlap: bool,
    /// Bumped whenever `learner` or `last_tests` changes.
    pub version: u64,
    demonstrators: usize,
    stage: Stage,
    /// Tests of closed iterations still running, oldest first.
    beside: VecDeque<Beside>,
    /// The iteration `last_tests` are of.
    last_tested: Option<usize>,
    /// Requests in flight.
    pending: HashMap<u64, Slot>,
}

impl RemoteRun {
    pub fn new(learner: Learner, demonstrators: usize) -> Self {
        Self {
            learner,
            last_tests: Vec::new(),
            filed: Vec::new(),
            hold: false,
            overlap: false,
            version: 0,
            demonstrators,
            stage: Stage::Start,
            beside: VecDeque::new(),
            last_tested: None,
            pending: HashMap::new(),
        }
    }

    /// Between phases, nothing in flight.
    pub fn is_idle(&self) -> bool {
        matches!(self.stage, Stage::Start) && self.beside.is_empty()
    }

    /// File iteration `k`'s tests (in its jobs' order): into its record,
    /// and as the latest tests unless a later iteration's are in.
    fn file_tests(&mut self, k: usize, jobs: Vec<EpisodeJob>, taus: Vec<Trajectory>) {
        self.learner.add_tests_of(k, &taus);
        if let Stage::Update { tests, .. } = &mut self.stage {
            tests.push((k, taus.clone()));
        }
        if self.last_tested.is_none_or(|last| last <= k) {
            self.last_tests = taus.clone();
            self.last_tested = Some(k);
        }
        self.filed.push((jobs, taus));
        self.version += 1;
    }

    /// Closed iterations whose tests are still running beside a later one.
    pub fn tests_beside(&self) -> usize {
        self.beside.len()
    }

    /// A policy is out being trained.
    pub fn is_training(&self) -> bool {
        matches!(self.stage, Stage::Update { .. })
    }

    /// The phases filed since the last call.
    pub fn take_filed(&mut self) -> Vec<(Vec<EpisodeJob>, Vec<Trajectory>)> {
        std::mem::take(&mut self.filed)
    }
}

/// The runs of one configuration on one pool.
pub struct Coordinator {
    setup: Setup,
    pool: Option<Pool>,
    pub runs: Vec<RemoteRun>,
    /// Runs stop sending phases once they have this many iterations.
    pub target_iterations: usize,
    /// False: paused (nothing is filed or sent; answers wait in the pool).
    pub running: bool,
    /// Why the run stopped (a worker's failure).
    pub error: Option<String>,
    /// Calls of [`Coordinator::pump`] (a frame's or a worker's answer's),
    /// and those of them a worker's answer made.
    pub pumps: u64,
    pub wakes: u64,
}

impl Coordinator {
    pub fn new(setup: Setup, pool: Pool, runs: Vec<RemoteRun>) -> Self {
        Self { setup, pool: Some(pool), runs, target_iterations: 0, running: false, error: None, pumps: 0, wakes: 0 }
    }

    pub fn workers(&self) -> usize {
        self.pool.as_ref().map_or(0, Pool::len)
    }

    /// The workers that take requests now ([`Pool::active`]).
    pub fn active_workers(&self) -> usize {
        self.pool.as_ref().map_or(0, Pool::active)
    }

    /// The pool, for the next run (a reset).
    pub fn take_pool(&mut self) -> Option<Pool> {
        self.pool.take()
    }

    /// The pool's counters and the pumps, for the page's status.
    pub fn stats(&self) -> serde_json::Value {
        let stats = self.pool.as_ref().map(|p| p.stats).unwrap_or_default();
        serde_json::json!({ "pool": stats, "pumps": self.pumps, "wakes": self.wakes })
    }

    /// The pool, to hook its workers' message events to this coordinator.
    pub fn pool_mut(&mut self) -> Option<&mut Pool> {
        self.pool.as_mut()
    }

    /// Every run is between phases.
    pub fn is_idle(&self) -> bool {
        self.runs.iter().all(RemoteRun::is_idle)
    }

    fn active(&self, i: usize) -> bool {
        let l = &self.runs[i].learner;
        self.running && !l.is_done() && l.history().len() < self.target_iterations
    }

    /// File the answers that arrived, then send what follows. Returns the
    /// number of answers filed.
    pub fn pump(&mut self) -> usize {
        self.pumps += 1;
        if !self.running || self.error.is_some() {
            return 0;
        }
        let Some(pool) = self.pool.as_mut() else { return 0 };
        let mut replies = pool.poll();
        replies.extend(pool.lost());
        let mut filed = replies.len();
        for reply in replies {
            self.file(reply);
        }
        if self.error.is_none()
            && let Some(failure) = self.pool.as_ref().and_then(Pool::failure)
        {
            self.error = Some(format!("the workers stopped: {failure}"));
        }
        if self.error.is_some() {
            return filed;
        }
        for i in 0..self.runs.len() {
            // Every move the answers allow, in one go (tests beside filed,
            // a phase's tests filed, the next collection sent): each move
            // files or sends a phase, so there are a few at most.
            for _ in 0..MAX_MOVES {
                if !self.drive(i) {
                    break;
                }
            }
        }
        // Hand the requests just made to idle workers now.
        if let Some(pool) = self.pool.as_mut() {
            for reply in pool.poll() {
                filed += 1;
                self.file(reply);
            }
        }
        filed
    }

    /// Add a trajectory recorded elsewhere (a human's, an imported one) to
    /// every run's current iteration, as `Session::add_external_trajectory`.
    pub fn add_external_trajectory(&mut self, tau: &Trajectory) {
        for run in &mut self.runs {
            add_external(&mut run.learner, tau.clone());
            run.version += 1;
        }
    }

    /// Use `policy` as run `i`'s π (a loaded file) until its next training,
    /// `tests` (its rollouts) as the latest tests until the next ones; test
    /// jobs already out keep the policy they were sent with.
    pub fn install_policy(&mut self, i: usize, policy: Policy, tests: Vec<Trajectory>) {
        if let Some(run) = self.runs.get_mut(i)
            && run.learner.install_policy(policy).is_ok()
        {
            run.last_tests = tests;
            run.version += 1;
        }
    }

    /// File one answer into the run that asked.
    fn file(&mut self, reply: Reply) {
        let id = reply.id();
        let Some(i) = self.runs.iter().position(|r| r.pending.contains_key(&id)) else {
            if let Reply::Failed { id: 0, error } = reply {
                self.error = Some(error);
            }
            return; // a request of a run that was reset
        };
        let running = self.running;
        let target = self.target_iterations;
        let run = &mut self.runs[i];
        let Some(slot) = run.pending.remove(&id) else { return };
        match (reply, slot) {
            (Reply::Failed { error, .. }, _) => self.error = Some(format!("{}: {error}", run.learner.method())),
            (Reply::Episode { trajectory, .. }, Slot::Phase(at)) => {
                if let Stage::Episodes { results, .. } = &mut run.stage
                    && let Some(slot) = results.get_mut(at)
                {
                    *slot = Some(*trajectory);
                }
            }
            (Reply::Episode { trajectory, .. }, Slot::Beside { k, at }) => {
                if let Some(slot) = run.beside.iter_mut().find(|b| b.k == k).and_then(|b| b.results.get_mut(at)) {
                    *slot = Some(*trajectory);
                }
            }
            (Reply::Updated { learner, .. }, Slot::Update) => {
                let (sent, tests) = match &mut run.stage {
                    Stage::Update { sent, tests } => (*sent, std::mem::take(tests)),
                    _ => return,
                };
                let added: Vec<Trajectory> = run.learner.dataset().trajectories.get(sent..).unwrap_or(&[]).to_vec();
                run.learner = *learner;
                for tau in added {
                    add_external(&mut run.learner, tau);
                }
                for (k, taus) in tests {
                    run.learner.add_tests_of(k, &taus);
                }
                run.version += 1;
                let tests = run.learner.test_jobs();
                let next = run.learner.iteration() + 1;
                let goes_on = running && next < target && next < run.learner.config().iterations;
                if tests.is_empty() {
                    run.learner.end_iteration();
                    run.stage = Stage::Start;
                } else if run.overlap && goes_on {
                    let k = run.learner.iteration();
                    run.learner.end_iteration();
                    run.stage = Stage::Start;
                    self.send_episodes(i, tests, Some(k));
                } else {
                    self.send_episodes(i, tests, None);
                }
            }
            (reply, slot) => {
                self.error = Some(format!("an answer that does not fit its request: {reply:?} for {slot:?}"));
            }
        }
    }

    /// Send a phase's episode jobs of run `i`; with `beside: Some(k)` they
    /// are iteration `k`'s tests, to run beside the next iteration after
    /// every other request.
    fn send_episodes(&mut self, i: usize, jobs: Vec<EpisodeJob>, beside: Option<usize>) {
        let setup = self.setup;
        let Some(pool) = self.pool.as_mut() else { return };
        let run = &mut self.runs[i];
        for (at, job) in jobs.iter().enumerate() {
            let job = Box::new(job.clone());
            let request = |id| Request::Episode { id, setup, job };
            let (id, slot) = match beside {
                Some(k) => (pool.submit_later(request), Slot::Beside { k, at }),
                None => (pool.submit(request), Slot::Phase(at)),
            };
            run.pending.insert(id, slot);
        }
        let results = vec![None; jobs.len()];
        match beside {
            Some(k) => run.beside.push_back(Beside { k, jobs, results }),
            None => run.stage = Stage::Episodes { jobs, results },
        }
    }

    /// Move run `i` on once its phase's answers are in; true if it moved.
    fn drive(&mut self, i: usize) -> bool {
        let active = self.active(i);
        let run = &mut self.runs[i];
        if run.beside.front().is_some_and(|b| b.results.iter().all(Option::is_some)) {
            let Some(Beside { k, jobs, results }) = run.beside.pop_front() else { return false };
            run.file_tests(k, jobs, results.into_iter().flatten().collect());
            return true;
        }
        match &run.stage {
            Stage::Start if active => {
                let jobs = run.learner.collection_jobs(run.demonstrators);
                self.send_episodes(i, jobs, None);
                true
            }
            Stage::Episodes { results, .. } if !run.hold && results.iter().all(Option::is_some) => {
                let Stage::Episodes { jobs, results } = std::mem::take(&mut run.stage) else { return false };
                let taus: Vec<Trajectory> = results.into_iter().flatten().collect();
                let testing = jobs.first().is_some_and(|j| j.kind == EpisodeKind::Test);
                if testing {
                    let k = run.learner.iteration();
                    run.file_tests(k, jobs, taus);
                    run.learner.end_iteration();
                    run.stage = Stage::Start;
                    true
                } else {
                    run.filed.push((jobs, taus.clone()));
                    run.version += 1;
                    run.learner.add_collected(taus);
                    let sent = run.learner.dataset().len();
                    let learner = Box::new(run.learner.clone());
                    run.stage = Stage::Update { sent, tests: Vec::new() };
                    let Some(pool) = self.pool.as_mut() else { return false };
                    let id = pool.submit(|id| Request::Update { id, learner });
                    self.runs[i].pending.insert(id, Slot::Update);
                    true
                }
            }
            _ => false,
        }
    }
}

/// `Session::add_external_trajectory` on a bare learner: the trajectory
/// joins the current iteration after those already in it.
fn add_external(learner: &mut Learner, tau: Trajectory) {
    let k = learner.iteration();
    let e = learner.dataset().trajectories.iter().filter(|t| t.header.iteration == k).count();
    learner.add_trajectory(tau, e);
}
