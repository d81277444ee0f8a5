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

    /// [`Worker::answer`] on the wire: a request's JSON in, the reply's out.
    pub fn answer_json(&mut self, text: &str) -> String {
        let reply = match serde_json::from_str::<Request>(text) {
            Ok(request) => self.answer(request),
            Err(e) => Reply::Failed { id: 0, error: format!("a request the worker cannot read: {e}") },
        };
        encode(&reply)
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

/// The workers and the requests waiting for one. Each worker has at most
/// one request at a time, so a queued request goes to whichever is free
/// first and a pause takes effect after the jobs in flight.
pub struct Pool {
    workers: Vec<(Box<dyn Transport>, Option<u64>)>,
    /// When each worker's request went out.
    sent_at: Vec<Option<web_time::Instant>>,
    /// When each worker's last answer arrived.
    answered_at: Vec<Option<web_time::Instant>>,
    queue: VecDeque<(u64, String)>,
    next_id: u64,
    /// What went through the pool (for the page's status and the bench).
    pub stats: PoolStats,
}

/// Counters of a pool's traffic.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct PoolStats {
    /// Answers received.
    pub answers: u64,
    /// Seconds from sending a request to its answer, summed over the
    /// workers (divided by the wall time and the workers: their use).
    pub busy_s: f64,
    /// Bytes of JSON sent and received.
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// Seconds a worker waited between an answer's arrival and its next
    /// request while requests were queued or about to be (summed), the
    /// longest such wait, and how many waits were over 0.1 s.
    pub idle_s: f64,
    pub longest_idle_s: f64,
    pub long_idles: u64,
}

impl Pool {
    pub fn new(workers: Vec<Box<dyn Transport>>) -> Self {
        let n = workers.len();
        Self {
            workers: workers.into_iter().map(|w| (w, None)).collect(),
            sent_at: vec![None; n],
            answered_at: vec![None; n],
            queue: VecDeque::new(),
            next_id: 1,
            stats: PoolStats::default(),
        }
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

    /// Queue the request `make` builds with its id; returns the id.
    pub fn submit(&mut self, make: impl FnOnce(u64) -> Request) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.queue.push_back((id, encode(&make(id))));
        id
    }

    /// Collect the answers, then give every free worker the next request.
    /// A message a worker sends that is not a reply is a `Failed` one.
    pub fn poll(&mut self) -> Vec<Reply> {
        let mut replies = Vec::new();
        for (n, (worker, busy)) in self.workers.iter_mut().enumerate() {
            for text in worker.receive() {
                self.stats.answers += 1;
                self.stats.bytes_received += text.len() as u64;
                if let Some(at) = self.sent_at[n].take() {
                    self.stats.busy_s += at.elapsed().as_secs_f64();
                }
                self.answered_at[n] = Some(web_time::Instant::now());
                let reply = serde_json::from_str::<Reply>(&text).unwrap_or_else(|e| Reply::Failed {
                    id: busy.unwrap_or(0),
                    error: format!("a worker's answer could not be read: {e}"),
                });
                if *busy == Some(reply.id()) || reply.id() == 0 {
                    *busy = None;
                }
                replies.push(reply);
            }
        }
        for (n, (worker, busy)) in self.workers.iter_mut().enumerate() {
            if busy.is_none()
                && worker.failure().is_none()
                && let Some((id, text)) = self.queue.pop_front()
            {
                self.stats.bytes_sent += text.len() as u64;
                self.sent_at[n] = Some(web_time::Instant::now());
                if let Some(at) = self.answered_at[n].take() {
                    let idle = at.elapsed().as_secs_f64();
                    self.stats.idle_s += idle;
                    self.stats.longest_idle_s = self.stats.longest_idle_s.max(idle);
                    self.stats.long_idles += u64::from(idle > 0.1);
                }
                worker.send(text);
                *busy = Some(id);
            }
        }
        replies
    }

    /// Forget the queued requests and restart the workers that are busy
    /// (a reset): the next run's first requests do not wait for the old
    /// run's training.
    pub fn clear(&mut self) {
        self.queue.clear();
        for (worker, busy) in &mut self.workers {
            if busy.take().is_some() {
                worker.restart();
            }
        }
    }

    /// Why the workers cannot go on: every one of them has stopped.
    pub fn failure(&self) -> Option<String> {
        let failures: Vec<String> = self.workers.iter().filter_map(|(w, _)| w.failure()).collect();
        (!self.workers.is_empty() && failures.len() == self.workers.len()).then(|| failures.join("; "))
    }

    /// A request in flight on a worker that has stopped: it will never be
    /// answered, so it is answered `Failed` here (once).
    pub fn lost(&mut self) -> Vec<Reply> {
        let mut lost = Vec::new();
        for (worker, busy) in &mut self.workers {
            if let Some(failure) = worker.failure()
                && let Some(id) = busy.take()
            {
                lost.push(Reply::Failed { id, error: format!("the worker stopped: {failure}") });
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
        let reply: Reply = serde_json::from_str(&worker.answer_json(&text)).unwrap();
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
        let reply: Reply = serde_json::from_str(&worker.answer_json(&text)).unwrap();
        let Reply::Episode { id: 8, trajectory } = reply else { panic!("{reply:?}") };
        assert_eq!(*trajectory, job.run(&mut scenario));
    }

    #[test]
    fn a_request_that_cannot_be_read_or_done_is_a_failed_reply() {
        let mut worker = Worker::default();
        for text in ["", "{", "{\"Episode\":{\"id\":3}}", "[1,2]"] {
            let reply: Reply = serde_json::from_str(&worker.answer_json(text)).unwrap();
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
    fn the_pool_gives_each_worker_one_request_at_a_time_and_loses_none() {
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
            let busy = pool.workers.iter().filter(|(_, b)| b.is_some()).count();
            assert!(busy <= pool.len());
            got.extend(pool.poll().into_iter().map(|r| r.id()));
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        got.sort();
        assert_eq!(got, ids);
        assert!(pool.failure().is_none());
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
}
