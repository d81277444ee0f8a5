//! `tawdi_threads`: every core at work, natively.
//!
//! The core describes an iteration's independent work as
//! [`EpisodeJob`]s and accepts their trajectories in the jobs' order
//! ([`tawdi::alg1::run_on`]); the research library describes a grid's runs
//! as [`Job`]s. This crate schedules both on one [`Pool`] of worker threads
//! (rayon's work stealing): the runs of a grid are spread over the
//! threads, and each run's collection and test episodes over the threads
//! its grid leaves idle, so one run (one seed, one method) uses every core
//! and a grid with fewer runs than cores fills the rest. Each worker runs
//! episodes on a scenario of its own ([`PoolEpisodes`]); an episode depends
//! on its job alone, so any number of threads gives the same bits
//! (tested: 1, 2 and 7 threads, `tests/same_bits.rs`). Training and Σ's
//! estimate are one computation each; π^k's tests run beside the next
//! iteration's training ([`tawdi::alg1::run_on`]), so the pool overlaps them.
//!
//! Native only: the core and the research library stay free of threads and
//! build for wasm32; the browser's scheduler is the app's.

use rayon::prelude::*;
use tawdi::alg1::{EpisodeJob, EpisodeRunner, RunRecord, ScenarioShape, run_on};
use tawdi::dataset::Trajectory;
use tawdi::task::Scenario;
use tawdi_research::{Job, JobOutput, Protocol, Sweep, SweepJob, SweepOutput};

/// The pool could not start its threads.
#[derive(Debug, thiserror::Error)]
#[error("cannot start {threads} worker threads: {source}")]
pub struct PoolError {
    threads: usize,
    source: rayon::ThreadPoolBuildError,
}

/// A fixed number of worker threads for runs and their episodes.
pub struct Pool {
    pool: rayon::ThreadPool,
}

impl std::fmt::Debug for Pool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pool").field("threads", &self.threads()).finish()
    }
}

impl Pool {
    /// A pool of `threads` worker threads (at least one).
    pub fn new(threads: usize) -> Result<Self, PoolError> {
        let threads = threads.max(1);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("tawdi-worker-{i}"))
            .build()
            .map_err(|source| PoolError { threads, source })?;
        Ok(Self { pool })
    }

    /// How many worker threads it has.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// `f` of every item on the pool's threads; the results in the items'
    /// order. Work `f` hands to the pool ([`PoolEpisodes`]) fills threads
    /// the items leave idle.
    pub fn map<I: Sync, T: Send>(&self, items: &[I], f: impl Fn(&I) -> T + Sync + Send) -> Vec<T> {
        self.pool.install(|| items.par_iter().map(f).collect())
    }

    /// Run `f` on the pool (one computation whose inner work, such as a
    /// single run's episodes, then uses the pool's threads).
    pub fn install<T: Send>(&self, f: impl FnOnce() -> T + Send) -> T {
        self.pool.install(f)
    }

    /// One run of a protocol's job, its episodes on the pool.
    pub fn run(&self, protocol: &Protocol, job: Job) -> RunRecord {
        let make = || protocol.scenario();
        self.install(|| run_on(&mut PoolEpisodes::new(&make), job.method, &protocol.config, job.seed))
    }

    /// [`Protocol::run_output`], its episodes on the pool.
    pub fn run_output(&self, protocol: &Protocol, job: Job) -> JobOutput {
        protocol.output(&self.run(protocol, job))
    }

    /// [`Sweep::run_output`], its episodes on the pool.
    pub fn sweep_run_output(&self, sweep: &Sweep, job: SweepJob) -> SweepOutput {
        let c = &sweep.configurations[job.configuration];
        SweepOutput { configuration: c.key.clone(), output: self.run_output(&c.protocol, job.job) }
    }
}

/// An [`EpisodeRunner`] on the current pool's threads: each phase's jobs
/// run in parallel, every worker on a scenario of its own made by `make`
/// (equal to the run's: a job resets it from its seeds); the trajectories
/// come back in the jobs' order. Called outside a [`Pool`], it uses
/// rayon's global pool.
#[derive(Clone, Copy)]
pub struct PoolEpisodes<'a> {
    make: &'a (dyn Fn() -> Scenario + Sync),
    shape: ScenarioShape,
}

impl std::fmt::Debug for PoolEpisodes<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoolEpisodes").field("shape", &self.shape).finish()
    }
}

impl<'a> PoolEpisodes<'a> {
    pub fn new(make: &'a (dyn Fn() -> Scenario + Sync)) -> Self {
        let shape = ScenarioShape::of(&make());
        Self { make, shape }
    }
}

impl EpisodeRunner for PoolEpisodes<'_> {
    fn shape(&self) -> ScenarioShape {
        self.shape
    }

    fn run_episodes(&mut self, jobs: &[EpisodeJob]) -> Vec<Trajectory> {
        let make = self.make;
        // One job per split: an episode is long (milliseconds to seconds),
        // the scenario a worker makes is reused for the jobs it takes.
        jobs.par_iter().with_max_len(1).map_init(make, |scenario, job| job.run(scenario)).collect()
    }

    /// `meanwhile` (the next iteration's collection, training and Σ: the
    /// run's critical path) starts on this thread at once; the jobs (π^k's
    /// tests) on the other threads, and on this one when it is done.
    fn run_beside(
        &mut self,
        jobs: &[EpisodeJob],
        meanwhile: &mut (dyn FnMut(&mut dyn EpisodeRunner) + Send),
    ) -> Vec<Trajectory> {
        let mut other = *self;
        let ((), out) = rayon::join(|| meanwhile(&mut other), || self.run_episodes(jobs));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::TaskKind;
    use tawdi::alg1::Method;
    use tawdi::parameter::{EPOCHS, ITERATIONS, TESTS};
    use tawdi_research::Overrides;

    #[test]
    fn map_returns_the_items_in_their_order_on_any_number_of_threads() {
        let items: Vec<usize> = (0..50).collect();
        for threads in [1, 3, 8] {
            let pool = Pool::new(threads).unwrap();
            assert_eq!(pool.threads(), threads);
            assert_eq!(pool.map(&items, |i| i * 2), items.iter().map(|i| i * 2).collect::<Vec<_>>(), "{threads}");
        }
        assert!(Pool::new(2).unwrap().map(&[] as &[usize], |i| *i).is_empty());
        assert_eq!(Pool::new(0).unwrap().threads(), 1, "at least one thread");
    }

    #[test]
    fn a_grid_comes_back_in_grid_order() {
        let o = Overrides::new().with(&ITERATIONS, 1).with(&EPOCHS, 1).with(&TESTS, 1);
        let p = Protocol::new(TaskKind::Reaching, &o, vec![Method::BcAll, Method::BcStar], vec![0, 1]).unwrap();
        let jobs = p.jobs();
        let pool = Pool::new(3).unwrap();
        let runs = pool.map(&jobs, |&j| pool.run(&p, j));
        let order: Vec<(Method, u64)> = runs.iter().map(|r| (r.method, r.seed)).collect();
        assert_eq!(order, jobs.iter().map(|j| (j.method, j.seed)).collect::<Vec<_>>());
    }
}
