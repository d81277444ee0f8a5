//! The run off the UI thread: workers that run a session's episode jobs and
//! its Alg. 1 lines 5–6 (training π^k, estimating Σ_{k+1}), and the pool
//! that hands them the work.
//!
//! In the page every worker is a Web Worker with its own instance of the
//! same wasm module (`platform::spawn_workers`, the module compiled once and
//! posted to each); natively a thread. Both speak the same JSON
//! ([`Request`], [`Reply`]): a job ([`EpisodeJob`]) comes back as its
//! trajectory, a learner ([`Learner`], its whole state) comes back trained.
//! JSON keeps every bit (`float_roundtrip`, policies as their safetensors
//! bytes, data sets as their JSON Lines), so a run on workers equals
//! `alg1::run` (tested below and in the page test). The UI thread keeps each
//! session as its copy of the state ([`crate::runner`]) and only files
//! results, draws and replays the focused episode for the scene.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use tawdi::TaskKind;
use tawdi::alg1::{EpisodeJob, Learner};
use tawdi::dataset::Trajectory;
use tawdi::task::Scenario;

/// The scenario a job runs on: the task and the demonstrators' noise σ
/// (`RunConfig::support_noise`), which is all a worker needs to build it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    pub task: TaskKind,
    pub support_noise: f64,
}

impl Setup {
    pub fn scenario(&self) -> Scenario {
        crate::tasks::view_for(self.task).scenario(Some(self.support_noise))
    }
}

/// What the UI thread asks a worker. `id` is the pool's, starting at 1.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Request {
    /// Run one episode job to its end.
    Episode { id: u64, setup: Setup, job: Box<EpisodeJob> },
    /// Alg. 1 lines 5–6 on this learner: train π^k by Eq. (rw_dart_policy),
    /// then Σ_{k+1} by Eq. (rw_dart_disturbance).
    Update { id: u64, learner: Box<Learner> },
}

impl Request {
    pub fn id(&self) -> u64 {
        match self {
            Request::Episode { id, .. } | Request::Update { id, .. } => *id,
        }
    }
}

/// What a worker sends back: its reply and what it spent on it.
#[derive(Clone, Debug, Deserialize)]
struct Answer {
    #[serde(default)]
    times: WorkerTimes,
    reply: Reply,
}

/// Seconds a worker spent on one request, by its own clock: reading the
/// request's JSON, running the episode or the update, writing the reply's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WorkerTimes {
    pub read_s: f64,
    pub episode_s: f64,
    pub update_s: f64,
    pub write_s: f64,
}

impl WorkerTimes {
    /// Every time is a finite, non-negative number of seconds (an answer
    /// with others is still filed; its times are not counted).
    fn is_valid(&self) -> bool {
        [self.read_s, self.episode_s, self.update_s, self.write_s].iter().all(|t| t.is_finite() && *t >= 0.0)
    }

    fn add(&mut self, other: WorkerTimes) {
        self.read_s += other.read_s;
        self.episode_s += other.episode_s;
        self.update_s += other.update_s;
        self.write_s += other.write_s;
    }
}

/// What a worker answers.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub enum Reply {
    Episode {
        id: u64,
        trajectory: Box<Trajectory>,
    },
    Updated {
        id: u64,
        learner: Box<Learner>,
    },
    /// The request could not be done (id 0: it could not be read).
    Failed {
        id: u64,
        error: String,
    },
}

impl Reply {
    pub fn id(&self) -> u64 {
        match self {
            Reply::Episode { id, .. } | Reply::Updated { id, .. } | Reply::Failed { id, .. } => *id,
        }
    }
}

/// A worker's own state: the scenarios it has built, by setup (a page
/// changes σ rarely; at most a few are kept).
#[derive(Default)]
pub struct Worker {
    scenarios: Vec<(Setup, Scenario)>,
}

/// Scenarios a worker keeps.
const KEPT_SCENARIOS: usize = 4;

impl Worker {
    pub fn answer(&mut self, request: Request) -> Reply {
        match request {
            Request::Episode { id, setup, job } => {
                let scenario = self.scenario(setup);
                let info = scenario.task.info();
                if job.demonstrator.is_some_and(|d| d >= scenario.demonstrators.len())
                    || job
                        .policy
                        .as_ref()
                        .is_some_and(|p| p.obs_dim() != info.obs_dim || p.action_dim() != info.action_dim)
                    || job.disturbance.dim() != info.action_dim
                {
                    return Reply::Failed { id, error: format!("the job does not fit the {} scenario", setup.task) };
                }
                Reply::Episode { id, trajectory: Box::new(job.run(scenario)) }
            }
            Request::Update { id, mut learner } => match learner.try_update_policy() {
                Ok(()) => {
                    learner.update_disturbance();
                    Reply::Updated { id, learner }
                }
                Err(e) => Reply::Failed { id, error: format!("training π: {e}") },
            },
        }
    }

    /// [`Worker::answer`] on the wire: a request's JSON in, the answer's
    /// out (the reply and how long the worker took to read the request, do
    /// it and write the reply, the private `Answer`).
    pub fn answer_json(&mut self, text: &str) -> String {
        let t0 = web_time::Instant::now();
        let request = serde_json::from_str::<Request>(text);
        let read_s = t0.elapsed().as_secs_f64();
        let t1 = web_time::Instant::now();
        let (reply, update) = match request {
            Ok(request) => {
                let update = matches!(request, Request::Update { .. });
                (self.answer(request), update)
            }
            Err(e) => (Reply::Failed { id: 0, error: format!("a request the worker cannot read: {e}") }, false),
        };
        let work_s = t1.elapsed().as_secs_f64();
        let t2 = web_time::Instant::now();
        let reply = encode(&reply);
        let times = WorkerTimes {
            read_s,
            episode_s: if update { 0.0 } else { work_s },
            update_s: if update { work_s } else { 0.0 },
            write_s: t2.elapsed().as_secs_f64(),
        };
        // The reply is already JSON: the envelope is written around it
        // rather than parsed back into a value.
        format!("{{\"times\":{},\"reply\":{reply}}}", encode(&times))
    }

    fn scenario(&mut self, setup: Setup) -> &mut Scenario {
        let at = match self.scenarios.iter().position(|(s, _)| *s == setup) {
            Some(at) => at,
            None => {
                if self.scenarios.len() >= KEPT_SCENARIOS {
                    self.scenarios.remove(0);
                }
                self.scenarios.push((setup, setup.scenario()));
                self.scenarios.len() - 1
            }
        };
        &mut self.scenarios[at].1
    }
}

/// JSON of a request or reply. Their numbers are finite by construction
/// (collected data, trained policies); one that cannot be written becomes a
/// `Failed` reply's text, never a panic.
fn encode<T: Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_else(|e| {
        serde_json::to_string(&Reply::Failed { id: 0, error: format!("writing a message: {e}") })
            .unwrap_or_else(|_| String::from("{\"Failed\":{\"id\":0,\"error\":\"writing a message\"}}"))
    })
}

/// One worker as the pool sees it: it takes a message and, later, answers.
pub trait Transport {
    /// Hand the worker a request's JSON.
    fn send(&mut self, text: String);
    /// The answers that arrived since the last call.
    fn receive(&mut self) -> Vec<String>;
    /// Why the worker stopped, if it did (a script that failed to load, a
    /// thread that ended).
    fn failure(&self) -> Option<String>;
    /// Drop whatever the worker is doing and start it afresh (a reset while
    /// it trains): a Web Worker is terminated and started again on the same
    /// compiled module; a thread is left to finish alone, its answer unread.
    fn restart(&mut self);
    /// Call `wake` whenever an answer arrives (the page's workers: their
    /// message event); a worker that cannot is polled at each frame.
    fn set_wakeup(&mut self, wake: std::rc::Rc<dyn Fn()>) {
        let _ = wake;
    }
}

/// The workers and the requests waiting for one.
///
/// A free worker takes the next request; a worker whose one request is an
/// episode also takes the one after it ([`DEPTH`]), so that it starts on it
/// the moment it answers instead of waiting for the UI thread to read the
/// answer and send the next (in the page that wait is the UI thread's
/// frame, often as long as an episode). An update (a training, seconds
/// long) is never followed on its worker: the requests behind it go to
/// the others. Requests sent with [`Pool::submit`] go before those sent
/// with [`Pool::submit_later`] (the tests of a closed iteration, which
/// nothing waits for). Which worker runs what, and in which order, does
/// not change a result: each request carries all its inputs.
pub struct Pool {
    /// Each worker and its requests in flight, oldest first.
    workers: Vec<(Box<dyn Transport>, VecDeque<InFlight>)>,
    /// Since when each worker has had a request (its busy stretch).
    busy_since: Vec<Option<web_time::Instant>>,
    /// When each worker's last answer arrived with nothing left in flight.
    answered_at: Vec<Option<web_time::Instant>>,
    queue: VecDeque<Queued>,
    later: VecDeque<Queued>,
    next_id: u64,
    /// Workers that take no request while `watching` ([`worker_count`]).
    spare: usize,
    watching: bool,
    /// What went through the pool (for the page's status and the bench).
    pub stats: PoolStats,
}

/// Requests a worker holds at most: the one it runs and the next.
pub const DEPTH: usize = 2;

/// How many workers to start on a machine of `cores` cores (`None`: not
/// known) when `exactly` may name a number, at most `cap`, and how many of
/// them sit out while the scene animates ([`Pool::set_watching`]).
///
/// By default every core gets a worker: in fast-forward the UI thread
/// draws about once a second and needs a few percent of a core, and
/// keeping a core for it would halve a 2-core machine's run (measured:
/// docs/performance.md, "The page on Web Workers"). While the scene
/// animates at watchable speed the UI thread draws every frame, so when
/// the workers take every core one of them sits out: the UI thread keeps
/// a core whenever it uses one (docs/decisions.md §22).
pub fn worker_count(cores: Option<usize>, exactly: Option<usize>, cap: usize) -> (usize, usize) {
    let cap = cap.max(1);
    let n = exactly.or(cores).unwrap_or(2).clamp(1, cap);
    let spare = usize::from(n > 1 && cores.is_none_or(|c| n >= c));
    (n, spare)
}

struct Queued {
    id: u64,
    text: String,
    episode: bool,
}

#[derive(Clone, Copy)]
struct InFlight {
    id: u64,
    episode: bool,
}

/// Counters of a pool's traffic.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PoolStats {
    /// Answers received.
    pub answers: u64,
    /// Seconds in which a worker had a request in flight, from sending it
    /// to reading the last answer, summed over the workers (divided by the
    /// wall time and the workers: their use).
    pub busy_s: f64,
    /// Bytes of JSON sent and received.
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// Seconds a worker waited between its last answer's arrival and its
    /// next request (summed; a wait the run's end cuts short is not
    /// counted), the longest such wait, and how many were over 0.1 s.
    pub idle_s: f64,
    pub longest_idle_s: f64,
    pub long_idles: u64,
    /// The workers' own account of their busy time, summed ([`WorkerTimes`]):
    /// what `busy_s` has beyond it is the messages' passage and the wait for
    /// the UI thread to take the answer.
    pub worker: WorkerTimes,
    /// Seconds the UI thread spent writing requests and reading answers.
    pub ui_write_s: f64,
    pub ui_read_s: f64,
}

impl Pool {
    pub fn new(workers: Vec<Box<dyn Transport>>) -> Self {
        let n = workers.len();
        Self {
            workers: workers.into_iter().map(|w| (w, VecDeque::new())).collect(),
            busy_since: vec![None; n],
            answered_at: vec![None; n],
            queue: VecDeque::new(),
            later: VecDeque::new(),
            next_id: 1,
            spare: 0,
            watching: false,
            stats: PoolStats::default(),
        }
    }

    /// This pool with `spare` of its workers sitting out while watching.
    pub fn with_spare(mut self, spare: usize) -> Self {
        self.spare = spare.min(self.workers.len().saturating_sub(1));
        self
    }

    /// While `watching` (the scene animates at watchable speed) the last
    /// `spare` workers take no new request; the rest, and all of them
    /// otherwise, do.
    pub fn set_watching(&mut self, watching: bool) {
        if self.watching != watching {
            self.watching = watching;
            self.dispatch();
        }
    }

    /// The workers that take requests now.
    pub fn active(&self) -> usize {
        self.workers.len() - if self.watching { self.spare } else { 0 }
    }

    /// `n` worker threads (the native app and the tests).
    #[cfg(not(target_arch = "wasm32"))]
    pub fn threads(n: usize) -> Self {
        Self::new((0..n.max(1)).map(|_| Box::new(ThreadWorker::spawn()) as Box<dyn Transport>).collect())
    }

    pub fn len(&self) -> usize {
        self.workers.len()
    }

    /// Call `wake` whenever a worker answers (where workers can say so).
    pub fn set_wakeup(&mut self, wake: std::rc::Rc<dyn Fn()>) {
        for (worker, _) in &mut self.workers {
            worker.set_wakeup(wake.clone());
        }
    }

    pub fn is_empty(&self) -> bool {
        self.workers.is_empty()
    }

    /// Queue the request `make` builds with its id, before those of
    /// [`Pool::submit_later`]; returns the id.
    pub fn submit(&mut self, make: impl FnOnce(u64) -> Request) -> u64 {
        let queued = self.encode(make);
        let id = queued.id;
        self.queue.push_back(queued);
        id
    }

    /// Queue a request that nothing waits for: it goes after every request
    /// of [`Pool::submit`], queued now or later.
    pub fn submit_later(&mut self, make: impl FnOnce(u64) -> Request) -> u64 {
        let queued = self.encode(make);
        let id = queued.id;
        self.later.push_back(queued);
        id
    }

    fn encode(&mut self, make: impl FnOnce(u64) -> Request) -> Queued {
        let id = self.next_id;
        self.next_id += 1;
        let t0 = web_time::Instant::now();
        let request = make(id);
        let episode = matches!(request, Request::Episode { .. });
        let text = encode(&request);
        self.stats.ui_write_s += t0.elapsed().as_secs_f64();
        Queued { id, text, episode }
    }

    /// Requests waiting for a worker.
    pub fn queued(&self) -> usize {
        self.queue.len() + self.later.len()
    }

    /// Collect the answers, then hand out the queued requests.
    /// A message a worker sends that is not a reply is a `Failed` one.
    pub fn poll(&mut self) -> Vec<Reply> {
        let mut replies = Vec::new();
        for (n, (worker, flight)) in self.workers.iter_mut().enumerate() {
            for text in worker.receive() {
                self.stats.answers += 1;
                self.stats.bytes_received += text.len() as u64;
                let t0 = web_time::Instant::now();
                let reply = match serde_json::from_str::<Answer>(&text) {
                    Ok(answer) => {
                        if answer.times.is_valid() {
                            self.stats.worker.add(answer.times);
                        }
                        answer.reply
                    }
                    Err(e) => Reply::Failed {
                        id: flight.front().map_or(0, |f| f.id),
                        error: format!("a worker's answer could not be read: {e}"),
                    },
                };
                self.stats.ui_read_s += t0.elapsed().as_secs_f64();
                // A worker answers in order; an answer it could not tie to
                // a request (id 0) is its oldest one's.
                match flight.iter().position(|f| f.id == reply.id()) {
                    Some(at) => {
                        flight.remove(at);
                    }
                    None if reply.id() == 0 => {
                        flight.pop_front();
                    }
                    None => {}
                }
                if flight.is_empty() {
                    if let Some(at) = self.busy_since[n].take() {
                        self.stats.busy_s += at.elapsed().as_secs_f64();
                    }
                    self.answered_at[n] = Some(web_time::Instant::now());
                }
                replies.push(reply);
            }
        }
        self.dispatch();
        replies
    }

    /// Every free worker takes a request, then every worker running one
    /// episode takes the next ([`Pool`]).
    fn dispatch(&mut self) {
        let active = self.active();
        for depth in 0..DEPTH {
            for n in 0..active {
                let (worker, flight) = &mut self.workers[n];
                let takes = flight.len() == depth && (depth == 0 || flight.iter().all(|f| f.episode));
                if !takes || worker.failure().is_some() {
                    continue;
                }
                let Some(q) = self.queue.pop_front().or_else(|| self.later.pop_front()) else { return };
                self.stats.bytes_sent += q.text.len() as u64;
                if flight.is_empty() {
                    self.busy_since[n] = Some(web_time::Instant::now());
                    if let Some(at) = self.answered_at[n].take() {
                        let idle = at.elapsed().as_secs_f64();
                        self.stats.idle_s += idle;
                        self.stats.longest_idle_s = self.stats.longest_idle_s.max(idle);
                        self.stats.long_idles += u64::from(idle > 0.1);
                    }
                }
                worker.send(q.text);
                flight.push_back(InFlight { id: q.id, episode: q.episode });
            }
        }
    }

    /// Forget the queued requests and restart the workers that are busy
    /// (a reset): the next run's first requests do not wait for the old
    /// run's training.
    pub fn clear(&mut self) {
        self.queue.clear();
        self.later.clear();
        for (n, (worker, flight)) in self.workers.iter_mut().enumerate() {
            if !flight.is_empty() {
                flight.clear();
                worker.restart();
                self.busy_since[n] = None;
            }
        }
    }

    /// Why the workers cannot go on: every one of them has stopped.
    pub fn failure(&self) -> Option<String> {
        let failures: Vec<String> = self.workers.iter().filter_map(|(w, _)| w.failure()).collect();
        (!self.workers.is_empty() && failures.len() == self.workers.len()).then(|| failures.join("; "))
    }

    /// The requests in flight on a worker that has stopped: they will never
    /// be answered, so they are answered `Failed` here (once).
    pub fn lost(&mut self) -> Vec<Reply> {
        let mut lost = Vec::new();
        for (worker, flight) in &mut self.workers {
            if let Some(failure) = worker.failure() {
                for f in flight.drain(..) {
                    lost.push(Reply::Failed { id: f.id, error: format!("the worker stopped: {failure}") });
                }
            }
        }
        lost
    }
}

/// A worker thread (native): the same [`Worker`] behind two channels.
#[cfg(not(target_arch = "wasm32"))]
pub struct ThreadWorker {
    to: Option<std::sync::mpsc::Sender<String>>,
    from: std::sync::mpsc::Receiver<String>,
    stopped: bool,
}

#[cfg(not(target_arch = "wasm32"))]
impl ThreadWorker {
    pub fn spawn() -> Self {
        let (to, requests) = std::sync::mpsc::channel::<String>();
        let (answers, from) = std::sync::mpsc::channel::<String>();
        std::thread::spawn(move || {
            let mut worker = Worker::default();
            while let Ok(text) = requests.recv() {
                if answers.send(worker.answer_json(&text)).is_err() {
                    return;
                }
            }
        });
        Self { to: Some(to), from, stopped: false }
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl Transport for ThreadWorker {
    fn send(&mut self, text: String) {
        if let Some(to) = &self.to
            && to.send(text).is_err()
        {
            self.stopped = true;
        }
    }

    fn receive(&mut self) -> Vec<String> {
        let mut out = Vec::new();
        loop {
            match self.from.try_recv() {
                Ok(text) => out.push(text),
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    self.stopped = true;
                    break;
                }
            }
        }
        out
    }

    fn failure(&self) -> Option<String> {
        self.stopped.then(|| "the worker thread ended".to_string())
    }

    fn restart(&mut self) {
        *self = Self::spawn();
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl Drop for ThreadWorker {
    fn drop(&mut self) {
        // Closing the channel ends the thread after its current request.
        self.to = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::Method;

    #[test]
    fn a_learner_and_a_job_cross_the_wire_bit_for_bit() {
        let config = crate::settings::RunConfig::default()
            .with(&tawdi::parameter::ITERATIONS, 2)
            .with(&tawdi::parameter::EPOCHS, 3);
        let setup = Setup { task: config.task, support_noise: config.support_noise() };
        let mut scenario = setup.scenario();
        let shape = tawdi::alg1::ScenarioShape::of(&scenario);
        let mut learner = Learner::new(Method::TawDi, config.method_config(), 5, shape.obs_dim, shape.action_dim);
        let taus =
            tawdi::alg1::EpisodeRunner::run_episodes(&mut scenario, &learner.collection_jobs(shape.demonstrators));
        learner.add_collected(taus);
        let mut worker = Worker::default();
        let text = encode(&Request::Update { id: 7, learner: Box::new(learner.clone()) });
        let reply = serde_json::from_str::<Answer>(&worker.answer_json(&text)).unwrap().reply;
        let Reply::Updated { id: 7, learner: remote } = reply else { panic!("{reply:?}") };
        learner.update_policy();
        learner.update_disturbance();
        assert_eq!(remote.policy(), learner.policy());
        assert_eq!(remote.disturbance(), learner.disturbance());
        assert_eq!(remote.dataset(), learner.dataset());
        let (mut a, mut b) = (*remote, learner);
        a.end_iteration();
        b.end_iteration();
        assert_eq!(a.history(), b.history());
        // A test job of the trained policy, through the wire.
        let job = b.test_job(1);
        let text = encode(&Request::Episode { id: 8, setup, job: Box::new(job.clone()) });
        let reply = serde_json::from_str::<Answer>(&worker.answer_json(&text)).unwrap().reply;
        let Reply::Episode { id: 8, trajectory } = reply else { panic!("{reply:?}") };
        assert_eq!(*trajectory, job.run(&mut scenario));
    }

    #[test]
    fn a_request_that_cannot_be_read_or_done_is_a_failed_reply() {
        let mut worker = Worker::default();
        for text in ["", "{", "{\"Episode\":{\"id\":3}}", "[1,2]"] {
            let reply = serde_json::from_str::<Answer>(&worker.answer_json(text)).unwrap().reply;
            assert!(matches!(reply, Reply::Failed { id: 0, .. }), "{text}: {reply:?}");
        }
        // A job for another task's sizes.
        let reaching = Setup { task: TaskKind::Reaching, support_noise: TaskKind::Reaching.demonstration_noise() };
        let learner = Learner::new(Method::BcAll, crate::settings::RunConfig::default().method_config(), 1, 9, 4);
        let job = learner.collection_job(0, 2);
        let reply = worker.answer(Request::Episode { id: 4, setup: reaching, job: Box::new(job) });
        assert!(matches!(reply, Reply::Failed { id: 4, .. }), "{reply:?}");
    }

    #[test]
    fn the_pool_gives_each_worker_at_most_two_requests_and_loses_none() {
        let mut pool = Pool::threads(2);
        let config = crate::settings::RunConfig::default();
        let setup = Setup { task: config.task, support_noise: config.support_noise() };
        let scenario = setup.scenario();
        let shape = tawdi::alg1::ScenarioShape::of(&scenario);
        let learner = Learner::new(Method::DartAll, config.method_config(), 2, shape.obs_dim, shape.action_dim);
        let ids: Vec<u64> = (0..5)
            .map(|e| {
                pool.submit(|id| Request::Episode {
                    id,
                    setup,
                    job: Box::new(learner.collection_job(e, shape.demonstrators)),
                })
            })
            .collect();
        let mut got = Vec::new();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
        while got.len() < ids.len() && std::time::Instant::now() < deadline {
            assert!(pool.workers.iter().all(|(_, flight)| flight.len() <= DEPTH));
            got.extend(pool.poll().into_iter().map(|r| r.id()));
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        got.sort();
        assert_eq!(got, ids);
        assert!(pool.failure().is_none());
        // The workers' own account of the episodes fits inside the pool's.
        let (busy, worker) = (pool.stats.busy_s, pool.stats.worker);
        assert!(worker.episode_s > 0.0 && worker.update_s == 0.0, "{worker:?}");
        assert!(worker.read_s + worker.episode_s + worker.write_s <= busy, "{worker:?} in {busy} s");
        assert!(pool.stats.ui_write_s > 0.0 && pool.stats.ui_read_s > 0.0, "{:?}", pool.stats);
        // A reset while both work: the queue is dropped, the busy workers
        // start afresh and answer the next requests.
        for e in 0..4 {
            pool.submit(|id| Request::Episode {
                id,
                setup,
                job: Box::new(learner.collection_job(e, shape.demonstrators)),
            });
        }
        pool.poll();
        pool.clear();
        let next = pool.submit(|id| Request::Episode {
            id,
            setup,
            job: Box::new(learner.collection_job(9, shape.demonstrators)),
        });
        let mut answered = Vec::new();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
        while !answered.contains(&next) && std::time::Instant::now() < deadline {
            answered.extend(pool.poll().into_iter().map(|r| r.id()));
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        assert_eq!(answered, vec![next], "only the request after the reset is answered");
    }

    /// A worker the test answers by hand: what it was sent, in order.
    #[derive(Clone, Default)]
    struct Fake(std::rc::Rc<std::cell::RefCell<(Vec<u64>, Vec<String>)>>);

    impl Transport for Fake {
        fn send(&mut self, text: String) {
            let id = serde_json::from_str::<Request>(&text).unwrap().id();
            self.0.borrow_mut().0.push(id);
        }
        fn receive(&mut self) -> Vec<String> {
            std::mem::take(&mut self.0.borrow_mut().1)
        }
        fn failure(&self) -> Option<String> {
            None
        }
        fn restart(&mut self) {}
    }

    impl Fake {
        fn sent(&self) -> Vec<u64> {
            self.0.borrow().0.clone()
        }
        fn answer(&self, id: u64) {
            self.answer_with(id, WorkerTimes::default());
        }
        fn answer_with(&self, id: u64, times: WorkerTimes) {
            let reply = Reply::Failed { id, error: "answered".into() };
            let text = format!("{{\"times\":{},\"reply\":{}}}", encode(&times), encode(&reply));
            self.0.borrow_mut().1.push(text);
        }
    }

    #[test]
    fn a_worker_takes_a_second_request_only_behind_an_episode_and_the_tests_go_last() {
        let (a, b) = (Fake::default(), Fake::default());
        let mut pool = Pool::new(vec![Box::new(a.clone()), Box::new(b.clone())]);
        let config = crate::settings::RunConfig::default();
        let setup = Setup { task: config.task, support_noise: config.support_noise() };
        let learner = Learner::new(Method::TawDi, config.method_config(), 2, 9, 4);
        let episode = |pool: &mut Pool, later: bool| {
            let make = |id| Request::Episode { id, setup, job: Box::new(learner.collection_job(0, 2)) };
            if later { pool.submit_later(make) } else { pool.submit(make) }
        };
        let update = |pool: &mut Pool| pool.submit(|id| Request::Update { id, learner: Box::new(learner.clone()) });
        let u1 = update(&mut pool);
        let t1 = episode(&mut pool, true);
        let t2 = episode(&mut pool, true);
        let c1 = episode(&mut pool, false);
        pool.poll();
        // The update and the collection go first, one to each; the
        // collection's worker also takes a test, the update's none.
        assert_eq!((a.sent(), b.sent()), (vec![u1], vec![c1, t1]));
        assert_eq!(pool.queued(), 1);
        b.answer(c1);
        let replies = pool.poll();
        assert_eq!(replies.iter().map(Reply::id).collect::<Vec<_>>(), vec![c1]);
        assert_eq!((a.sent(), b.sent()), (vec![u1], vec![c1, t1, t2]));
        // An update behind an episode is taken; nothing goes behind it.
        let u2 = update(&mut pool);
        let t3 = episode(&mut pool, true);
        pool.poll();
        assert_eq!(b.sent(), vec![c1, t1, t2]);
        b.answer(t1);
        pool.poll();
        assert_eq!(b.sent(), vec![c1, t1, t2, u2]);
        b.answer(t2);
        pool.poll();
        assert_eq!((a.sent(), b.sent()), (vec![u1], vec![c1, t1, t2, u2]), "t3 waits for a free worker");
        a.answer(u1);
        pool.poll();
        assert_eq!(a.sent(), vec![u1, t3]);
        assert_eq!(pool.queued(), 0);
        assert_eq!(pool.stats.answers, 4);
    }

    #[test]
    fn every_core_gets_a_worker_and_one_sits_out_while_the_scene_animates() {
        assert_eq!(worker_count(Some(2), None, 8), (2, 1));
        assert_eq!(worker_count(Some(8), None, 8), (8, 1));
        // More cores than the cap: the UI thread has cores to spare.
        assert_eq!(worker_count(Some(16), None, 8), (8, 0));
        assert_eq!(worker_count(Some(1), None, 8), (1, 0));
        assert_eq!(worker_count(None, None, 8), (2, 1));
        // Asked for: as many, capped; one sits out if they take every core.
        assert_eq!(worker_count(Some(4), Some(2), 8), (2, 0));
        assert_eq!(worker_count(Some(2), Some(2), 8), (2, 1));
        assert_eq!(worker_count(Some(2), Some(50), 8), (8, 1));
        assert_eq!(worker_count(Some(2), Some(1), 8), (1, 0));
    }

    #[test]
    fn while_watching_the_spare_worker_takes_nothing_new() {
        let (a, b) = (Fake::default(), Fake::default());
        let mut pool = Pool::new(vec![Box::new(a.clone()), Box::new(b.clone())]).with_spare(1);
        let config = crate::settings::RunConfig::default();
        let setup = Setup { task: config.task, support_noise: config.support_noise() };
        let learner = Learner::new(Method::TawDi, config.method_config(), 2, 9, 4);
        let mut episode =
            || pool.submit(|id| Request::Episode { id, setup, job: Box::new(learner.collection_job(0, 2)) });
        let ids: Vec<u64> = (0..3).map(|_| episode()).collect();
        pool.set_watching(true);
        assert_eq!(pool.active(), 1);
        pool.poll();
        assert_eq!((a.sent(), b.sent()), (ids[..2].to_vec(), vec![]));
        pool.set_watching(false);
        assert_eq!((a.sent(), b.sent()), (ids[..2].to_vec(), vec![ids[2]]));
    }

    #[test]
    fn a_worker_waiting_for_work_counts_as_idle_and_one_at_work_as_busy() {
        let a = Fake::default();
        let mut pool = Pool::new(vec![Box::new(a.clone())]);
        let config = crate::settings::RunConfig::default();
        let setup = Setup { task: config.task, support_noise: config.support_noise() };
        let learner = Learner::new(Method::TawDi, config.method_config(), 2, 9, 4);
        let job = || Box::new(learner.collection_job(0, 2));
        let pause = std::time::Duration::from_millis(30);
        let first = pool.submit(|id| Request::Episode { id, setup, job: job() });
        pool.poll();
        std::thread::sleep(pause);
        a.answer(first);
        pool.poll();
        assert!(pool.stats.busy_s >= pause.as_secs_f64(), "{:?}", pool.stats);
        assert_eq!(pool.stats.idle_s, 0.0);
        std::thread::sleep(pause);
        pool.submit(|id| Request::Episode { id, setup, job: job() });
        pool.poll();
        assert!(pool.stats.idle_s >= pause.as_secs_f64(), "{:?}", pool.stats);
        assert!(pool.stats.busy_s < 2.0 * pause.as_secs_f64() + 0.02, "{:?}", pool.stats);
    }

    #[test]
    fn an_answer_with_absurd_times_is_filed_without_them() {
        let a = Fake::default();
        let mut pool = Pool::new(vec![Box::new(a.clone())]);
        let learner = Learner::new(Method::TawDi, crate::settings::RunConfig::default().method_config(), 2, 9, 4);
        let ids: Vec<u64> =
            (0..2).map(|_| pool.submit(|id| Request::Update { id, learner: Box::new(learner.clone()) })).collect();
        pool.poll();
        a.answer_with(ids[0], WorkerTimes { read_s: -1.0, update_s: 2.0, ..WorkerTimes::default() });
        let replies = pool.poll();
        assert_eq!(replies.iter().map(Reply::id).collect::<Vec<_>>(), vec![ids[0]]);
        assert_eq!(pool.stats.worker, WorkerTimes::default());
        // The next answer, with valid times, is counted.
        a.answer_with(ids[1], WorkerTimes { update_s: 0.5, ..WorkerTimes::default() });
        pool.poll();
        assert_eq!(pool.stats.worker.update_s, 0.5);
    }
}
