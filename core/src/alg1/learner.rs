//! The learner: the state one method's run carries across the iterations of
//! Alg. 1, and the steps that change it.

use super::episode::{Episode, EpisodeKind, EpisodeSeeds};
use super::sigma::{self, SigmaEstimator};
use super::{IterationRecord, Method, MethodConfig, RunRecord, Selection};
use crate::dataset::{Dataset, Trajectory};
use crate::disturbance::Disturbance;
use crate::linalg::Matrix;
use crate::policy::{Policy, Trainer, TrainingData};
use crate::rng::derive_seed;
use crate::task::{Demonstrator, Task};
use crate::weighting::{achievement_weights, effective_sample_size, threshold_weights};

/// State of one method's run between the steps of Alg. 1.
///
/// The state is private: it changes only through the steps of Alg. 1, and
/// from outside only through [`Learner::resume`] (a run rebuilt from logs),
/// [`Learner::install_policy`] (a policy loaded from a file) and
/// [`Learner::cap_disturbance`] (a robot's own Σ limit).
#[derive(Clone, Debug)]
pub struct Learner {
    method: Method,
    config: MethodConfig,
    seed: u64,
    obs_dim: usize,
    action_dim: usize,
    /// Every trajectory collected so far (τ_0^0 … τ_k^E).
    dataset: Dataset,
    /// π^k, once trained.
    policy: Option<Policy>,
    /// What the Σ estimate keeps between the steps of an iteration.
    estimator: SigmaEstimator,
    /// Σ_k, the disturbance in force for the next collection.
    disturbance: Disturbance,
    history: Vec<IterationRecord>,
    /// Scratch for the iteration in progress.
    pending: Option<IterationRecord>,
}

/// A policy whose sizes are not the learner's.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the policy maps {got_obs} → {got_action} values, the task {want_obs} → {want_action}")]
pub struct PolicyMismatch {
    pub got_obs: usize,
    pub got_action: usize,
    pub want_obs: usize,
    pub want_action: usize,
}

impl Learner {
    pub fn new(method: Method, config: MethodConfig, seed: u64, obs_dim: usize, action_dim: usize) -> Self {
        Self {
            method,
            config,
            seed,
            obs_dim,
            action_dim,
            dataset: Dataset::default(),
            policy: None,
            estimator: SigmaEstimator::default(),
            // Σ_0 = 0: the first iteration is plain demonstration (DART's
            // reference starts the same way).
            disturbance: Disturbance::zero(action_dim),
            history: Vec::new(),
            pending: None,
        }
    }

    /// Continue a run from its logs: `history` holds the records of the
    /// iterations `0..history.len()` already closed, `dataset` every
    /// trajectory so far (those of the current iteration `history.len()`
    /// included), and `disturbance` the Σ_k in force for the current
    /// iteration. Consumes a fresh learner (one made by [`Learner::new`]).
    pub fn resume(mut self, history: Vec<IterationRecord>, dataset: Dataset, disturbance: Disturbance) -> Self {
        self.history = history;
        self.dataset = dataset;
        self.disturbance = disturbance;
        self.pending = None;
        // π^{k−1} is not in the logs: the held-out Σ estimate trains it again.
        self.estimator = SigmaEstimator::default();
        self
    }

    /// Use `policy` as π^k (a policy loaded from a file), if its sizes fit.
    pub fn install_policy(&mut self, policy: Policy) -> Result<(), PolicyMismatch> {
        if policy.obs_dim() != self.obs_dim || policy.action_dim() != self.action_dim {
            return Err(PolicyMismatch {
                got_obs: policy.obs_dim(),
                got_action: policy.action_dim(),
                want_obs: self.obs_dim,
                want_action: self.action_dim,
            });
        }
        self.policy = Some(policy);
        self.estimator.policy_installed();
        Ok(())
    }

    /// Scale Σ_k down to `tr Σ ≤ max_trace` ([`Disturbance::capped`]), for
    /// a limit beyond the method's own (a robot's safety configuration).
    pub fn cap_disturbance(&mut self, max_trace: Option<f64>) {
        self.disturbance = self.disturbance.clone().capped(max_trace);
    }

    pub fn method(&self) -> Method {
        self.method
    }

    pub fn config(&self) -> &MethodConfig {
        &self.config
    }

    /// The run's seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Every trajectory collected so far (τ_0^0 … τ_k^E).
    pub fn dataset(&self) -> &Dataset {
        &self.dataset
    }

    /// π^k, once trained (or installed).
    pub fn policy(&self) -> Option<&Policy> {
        self.policy.as_ref()
    }

    /// Σ_k, the disturbance in force for the next collection.
    pub fn disturbance(&self) -> &Disturbance {
        &self.disturbance
    }

    /// The records of the iterations closed so far.
    pub fn history(&self) -> &[IterationRecord] {
        &self.history
    }

    /// The run so far as a [`RunRecord`].
    pub fn into_record(self, last_tests: Vec<Trajectory>) -> RunRecord {
        RunRecord {
            method: self.method,
            seed: self.seed,
            iterations: self.history,
            dataset: self.dataset,
            policy: self.policy,
            last_tests,
        }
    }

    /// The iteration the next episode belongs to.
    pub fn iteration(&self) -> usize {
        self.history.len()
    }

    pub fn is_done(&self) -> bool {
        self.history.len() >= self.config.iterations
    }

    fn pending(&mut self) -> &mut IterationRecord {
        let k = self.history.len();
        let sigma = self.disturbance.sigma.clone();
        self.pending.get_or_insert_with(|| IterationRecord::new(k, &sigma))
    }

    /// What kind of episode `e` of the current iteration is.
    pub fn episode_kind(&self) -> EpisodeKind {
        if self.method == Method::Dagger && self.policy.is_some() {
            EpisodeKind::LearnerLabelled
        } else {
            EpisodeKind::Demonstration
        }
    }

    /// The disturbance the next demonstration is collected under.
    pub fn collection_disturbance(&self) -> Disturbance {
        if self.method.injects_disturbance() { self.disturbance.clone() } else { Disturbance::zero(self.action_dim) }
    }

    /// Alg. 1 line 3: start collecting `τ_k^e ~ p(τ, o=1 | π_{θ^D}, ψ_k)`.
    pub fn start_collection(&mut self, task: &mut dyn Task, demonstrator: &mut dyn Demonstrator, e: usize) -> Episode {
        let k = self.iteration();
        let sigma = self.collection_disturbance().sigma;
        Episode::start(self.episode_kind(), task, Some(demonstrator), EpisodeSeeds::collection(self.seed, k, e), &sigma)
    }

    /// File a finished collected episode.
    pub fn add_trajectory(&mut self, mut tau: Trajectory, e: usize) {
        tau.header.iteration = self.iteration();
        tau.header.episode = e;
        let r = tau.achievement();
        self.pending().collected_achievements.push(r);
        self.dataset.trajectories.push(tau);
    }

    /// Collect episode `e` of the current iteration in one call.
    pub fn collect_episode(&mut self, task: &mut dyn Task, demonstrator: &mut dyn Demonstrator, e: usize) {
        let disturbance = self.collection_disturbance();
        let mut ep = self.start_collection(task, demonstrator, e);
        while !ep.step(task, Some(demonstrator), self.policy.as_ref(), &disturbance) {}
        let tau = ep.finish(task);
        self.add_trajectory(tau, e);
    }

    /// Weights of trajectories in scope for this method.
    pub fn weights(&self, achievements: &[f64]) -> Vec<f64> {
        self.context().weights(achievements)
    }

    /// The training set of Eq. (rw_dart_policy): every step of every
    /// trajectory so far, with its trajectory's weight. Uniform methods train
    /// without weights (plain BC); zero-weight trajectories are left out.
    /// Also returns the weights of all trajectories and how many are in scope.
    pub fn training_data(&self) -> (TrainingData, Vec<f64>, usize) {
        let all: Vec<&Trajectory> = self.dataset.trajectories.iter().collect();
        self.context().training_data_of(&all)
    }

    /// [`Learner::training_data`], with the weights and the data's size
    /// written into this iteration's record.
    fn record_training_data(&mut self) -> TrainingData {
        let (data, weights, num_trajectories) = self.training_data();
        let rec = self.pending();
        rec.effective_trajectories = effective_sample_size(&weights);
        rec.policy_weights = weights;
        rec.num_samples = data.len();
        rec.num_trajectories = num_trajectories;
        data
    }

    /// Seed of this iteration's training.
    pub fn training_seed(&self) -> u64 {
        derive_seed(self.seed, "train", &[self.iteration() as u64])
    }

    /// A trainer for Eq. (rw_dart_policy), or `None` when no data is in scope
    /// (e.g. BC* before any demonstration passed the threshold).
    ///
    /// The data this learner collected itself is finite by construction;
    /// data loaded from outside goes through [`Learner::try_update_policy`].
    pub fn start_training(&mut self) -> Option<Trainer> {
        self.try_start_training().expect("collected data is finite")
    }

    /// [`Learner::start_training`] for a data set that came from outside (a
    /// file): non-finite data or an invalid configuration is an error.
    pub fn try_start_training(&mut self) -> Result<Option<Trainer>, crate::policy::TrainingError> {
        let data = self.record_training_data();
        if data.is_empty() {
            return Ok(None);
        }
        Trainer::new(&self.config.policy, data, self.training_seed()).map(Some)
    }

    /// Install π^k from a finished trainer (π^{k−1} is kept for the
    /// held-out Σ estimate).
    pub fn finish_training(&mut self, trainer: Option<Trainer>) {
        let k = self.iteration();
        let before = match trainer {
            Some(t) => {
                let (policy, losses) = t.finish();
                self.pending().train_losses = losses;
                self.policy.replace(policy)
            }
            None => self.policy.clone(),
        };
        self.estimator.policy_updated(k, before);
    }

    /// Whether this iteration's held-out Σ estimate is cross-fitted on its
    /// own trajectories ([`cross_fit_fold`](super::cross_fit_fold)) because
    /// no earlier policy exists: at `k = 0`, and for DART* while no earlier
    /// trajectory passed.
    pub fn cross_fits(&self) -> bool {
        sigma::cross_fits(&self.context())
    }

    /// A trainer for the π^{k−1} that iteration `k`'s held-out Σ estimate
    /// needs when this learner does not hold it, so that a caller working
    /// in slices (the app's frames) trains it in slices too instead of
    /// inside [`Learner::update_disturbance`]; `None` when nothing needs
    /// training. Hand it, finished, to [`Learner::finish_held_out_training`].
    ///
    /// Without an earlier policy ([`Learner::cross_fits`]: at `k = 0`, and for
    /// DART* while nothing passed) the estimate needs the two cross-fitted
    /// policies instead:
    /// each call returns the trainer of the next fold not yet trained, so a
    /// caller asks again after finishing one. A fold without data is filed
    /// as `None` here and the next fold's trainer returned.
    pub fn start_held_out_training(&mut self) -> Option<Trainer> {
        self.with_estimator(|estimator, cx| estimator.next_trainer(cx))
    }

    /// Keep the policy trained by [`Learner::start_held_out_training`]'s
    /// trainer for this iteration's held-out Σ estimate: π^{k−1}, or the
    /// next cross-fitted fold's ([`Learner::cross_fits`]).
    pub fn finish_held_out_training(&mut self, trainer: Trainer) {
        self.with_estimator(|estimator, cx| estimator.file_trained(cx, trainer));
    }

    /// Alg. 1 line 5: `π^k` by Eq. (rw_dart_policy), in one call.
    pub fn update_policy(&mut self) {
        let mut trainer = self.start_training();
        if let Some(t) = trainer.as_mut() {
            t.step_batches(usize::MAX);
        }
        self.finish_training(trainer);
    }

    /// [`Learner::update_policy`] on data from outside: the same steps, with
    /// an error instead of a panic when the data or configuration is invalid.
    pub fn try_update_policy(&mut self) -> Result<(), crate::policy::TrainingError> {
        let mut trainer = self.try_start_training()?;
        if let Some(t) = trainer.as_mut() {
            t.step_batches(usize::MAX);
        }
        self.finish_training(trainer);
        Ok(())
    }

    /// Alg. 1 line 6: `Σ_{k+1}` by Eq. (rw_dart_disturbance), solved as
    /// Eq. (loss_dart) over this iteration's trajectories
    /// ([`SigmaEstimate`](super::SigmaEstimate) says whose residuals; the
    /// estimate, its weights and its special cases are documented where it
    /// is made, `SigmaEstimator::estimate` in `alg1/sigma.rs`).
    pub fn update_disturbance(&mut self) {
        let update = self.estimator.estimate(&self.context());
        let rec = self.pending();
        rec.next_sigma_trace = update.disturbance.trace();
        rec.next_sigma_held_out = update.held_out;
        self.disturbance = update.disturbance;
    }

    /// Start test episode `j` of π^k.
    pub fn start_test(&self, task: &mut dyn Task, j: usize) -> Episode {
        let seeds = EpisodeSeeds::test(self.seed, self.iteration(), j);
        Episode::start(EpisodeKind::Test, task, None, seeds, &Matrix::zeros(self.action_dim))
    }

    /// File a finished test episode.
    pub fn add_test(&mut self, tau: &Trajectory) {
        let rec = self.pending();
        rec.test_achievements.push(tau.achievement());
        for (name, value) in &tau.footer.extra {
            if let Some(v) = value.as_f64() {
                rec.test_metrics.entry(name.clone()).or_default().push(v);
            }
        }
    }

    /// Test π^k `tests_per_iteration` times; returns the test episodes.
    pub fn evaluate(&mut self, task: &mut dyn Task) -> Vec<Trajectory> {
        let zero = Disturbance::zero(self.action_dim);
        let mut out = Vec::new();
        for j in 0..self.config.tests_per_iteration {
            let mut ep = self.start_test(task, j);
            while !ep.step(task, None, self.policy.as_ref(), &zero) {}
            let tau = ep.finish(task);
            self.add_test(&tau);
            out.push(tau);
        }
        out
    }

    /// What the Σ estimator reads of this learner.
    fn context(&self) -> Context<'_> {
        Context {
            method: self.method,
            config: &self.config,
            seed: self.seed,
            obs_dim: self.obs_dim,
            action_dim: self.action_dim,
            k: self.history.len(),
            dataset: &self.dataset,
            policy: self.policy.as_ref(),
            disturbance: &self.disturbance,
        }
    }

    /// Run `f` on the Σ estimator, which may change, and this learner's
    /// [`Learner::context`] (the estimator is taken out meanwhile: a move,
    /// no copy).
    fn with_estimator<T>(&mut self, f: impl FnOnce(&mut SigmaEstimator, &Context<'_>) -> T) -> T {
        let mut estimator = std::mem::take(&mut self.estimator);
        let out = f(&mut estimator, &self.context());
        self.estimator = estimator;
        out
    }

    /// Close the iteration.
    pub fn end_iteration(&mut self) {
        let rec = self.pending().clone();
        self.pending = None;
        self.history.push(rec);
        self.estimator.end_iteration();
    }
}

/// What the Σ estimator reads of a [`Learner`]: everything but its own
/// state, borrowed.
pub(super) struct Context<'a> {
    pub method: Method,
    pub config: &'a MethodConfig,
    pub seed: u64,
    pub obs_dim: usize,
    pub action_dim: usize,
    /// The iteration in progress.
    pub k: usize,
    /// Every trajectory so far (τ_0^0 … τ_k^E).
    pub dataset: &'a Dataset,
    /// π^k, once trained.
    pub policy: Option<&'a Policy>,
    /// Σ_k.
    pub disturbance: &'a Disturbance,
}

impl Context<'_> {
    /// Weights of trajectories in scope for this method.
    pub fn weights(&self, achievements: &[f64]) -> Vec<f64> {
        match self.method.selection() {
            Selection::Uniform => achievement_weights(achievements, f64::INFINITY),
            Selection::Threshold => threshold_weights(achievements, self.config.optimal_threshold),
            Selection::AchievementWeighted => achievement_weights(achievements, self.config.temperature),
        }
    }

    /// [`Learner::training_data`] of `trajectories` alone (weights among them).
    pub fn training_data_of(&self, trajectories: &[&Trajectory]) -> (TrainingData, Vec<f64>, usize) {
        let achievements: Vec<f64> = trajectories.iter().map(|t| t.achievement()).collect();
        let weights = self.weights(&achievements);
        let uniform = self.method.selection() == Selection::Uniform;
        let mut data = TrainingData::new(self.obs_dim, self.action_dim);
        let mut w = Vec::new();
        let mut num_trajectories = 0;
        for (tau, &wt) in trajectories.iter().zip(&weights) {
            if wt <= 0.0 || tau.is_empty() {
                continue;
            }
            num_trajectories += 1;
            data.obs.extend_from_slice(&tau.obs);
            data.labels.extend_from_slice(&tau.labels);
            w.extend(std::iter::repeat_n(wt as f32, tau.len()));
        }
        if !uniform {
            data.weights = Some(w);
        }
        (data, weights, num_trajectories)
    }
}
