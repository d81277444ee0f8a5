//! The learner: the state one method's run carries across the iterations of
//! Alg. 1, and the steps that change it.

use std::collections::BTreeMap;

use super::episode::{EpisodeKind, EpisodeSeeds};
use super::jobs::EpisodeJob;
use super::record::{CollectedEpisode, SplitResidual};
use super::sigma::{self, is_held_out, residuals};
use super::{IterationRecord, Method, MethodConfig, RunRecord, Selection};
use crate::dataset::{Dataset, Trajectory};
use crate::disturbance::Disturbance;
use crate::policy::{Policy, Trainer, TrainingData};
use crate::rng::derive_seed;
use crate::weighting::{achievement_weights, effective_sample_size, threshold_weights, weight_share};

/// State of one method's run between the steps of Alg. 1.
///
/// The state is private: it changes only through the steps of Alg. 1, and
/// from outside only through [`Learner::resume`] (a run rebuilt from logs),
/// [`Learner::install_policy`] (a policy loaded from a file) and
/// [`Learner::cap_disturbance`] (a robot's own Σ limit).
///
/// Serde: the page hands the whole state to a Web Worker for Alg. 1's
/// lines 5–6 and takes it back (`app/src/workers.rs`); JSON with
/// `float_roundtrip` keeps every bit (tested there).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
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

    /// Alg. 1 line 3 as jobs: the `E` episodes `τ_k^e ~ p(τ, o=1 | π_{θ^D},
    /// ψ_k)` of this iteration (DAgger's learner-labelled ones once π
    /// exists), episode `e` with demonstrator `e % demonstrators`. They are
    /// independent: run them anywhere, in any order ([`EpisodeJob`]).
    pub fn collection_jobs(&self, demonstrators: usize) -> Vec<EpisodeJob> {
        (0..self.config.episodes_per_iteration).map(|e| self.collection_job(e, demonstrators)).collect()
    }

    /// Collection episode `e` of this iteration as a job.
    pub fn collection_job(&self, e: usize, demonstrators: usize) -> EpisodeJob {
        let kind = self.episode_kind();
        EpisodeJob {
            kind,
            index: e,
            seeds: EpisodeSeeds::collection(self.seed, self.iteration(), e),
            demonstrator: Some(e % demonstrators.max(1)),
            // A demonstration never calls the learner's policy.
            policy: if kind == EpisodeKind::Demonstration { None } else { self.policy.clone() },
            disturbance: self.collection_disturbance(),
        }
    }

    /// File a finished collected episode.
    pub fn add_trajectory(&mut self, mut tau: Trajectory, e: usize) {
        tau.header.iteration = self.iteration();
        tau.header.episode = e;
        let r = tau.achievement();
        self.pending().collected_achievements.push(r);
        self.dataset.trajectories.push(tau);
    }

    /// File this iteration's collected episodes, the trajectories of
    /// [`Learner::collection_jobs`] in the jobs' order (however they ran).
    pub fn add_collected(&mut self, taus: Vec<Trajectory>) {
        for (e, tau) in taus.into_iter().enumerate() {
            self.add_trajectory(tau, e);
        }
    }

    /// Weights of trajectories in scope for this method.
    pub fn weights(&self, achievements: &[f64]) -> Vec<f64> {
        self.context().weights(achievements)
    }

    /// The training set of Eq. (rw_dart_policy): every training state (not
    /// held out, `alg1/sigma.rs`) of every trajectory so far, with its
    /// trajectory's weight. A trajectory of weight 0 (one a threshold
    /// method filters out, or one whose weight underflows) stays in the
    /// batches, so that every method's optimiser takes the same steps on the
    /// same data (`docs/decisions.md` §20); uniform methods train without
    /// weights (plain BC). When no trajectory has weight the set is empty.
    /// Also returns the weights of all trajectories and how many have weight.
    pub fn training_data(&self) -> (TrainingData, Vec<f64>, usize) {
        let all: Vec<&Trajectory> = self.dataset.trajectories.iter().collect();
        self.context().training_data_of(&all)
    }

    /// [`Learner::training_data`], with the weights, the data's size and
    /// this iteration's collected episodes written into its record.
    fn record_training_data(&mut self) -> TrainingData {
        let (data, weights, num_trajectories) = self.training_data();
        let achievements: Vec<f64> = self.dataset.trajectories.iter().map(|t| t.achievement()).collect();
        let beta = match self.method.selection() {
            Selection::Uniform => Some(f64::INFINITY),
            Selection::Threshold => None,
            Selection::AchievementWeighted => Some(self.config.beta(&achievements)),
        };
        let k = self.iteration();
        let mut shares = BTreeMap::new();
        let mut collected = Vec::new();
        for (tau, w) in self.dataset.trajectories.iter().zip(&weights) {
            let name = &tau.header.demonstrator;
            if !shares.contains_key(name) {
                shares.insert(name.clone(), weight_share(&self.dataset.trajectories, &weights, name));
            }
            if tau.header.iteration == k {
                let metrics = tau.footer.extra.iter().filter_map(|(n, v)| v.as_f64().map(|v| (n.clone(), v))).collect();
                collected.push(CollectedEpisode {
                    demonstrator: name.clone(),
                    achievement: tau.achievement(),
                    weight: *w,
                    metrics,
                });
            }
        }
        let samples = data.weights.as_ref().map_or(data.len(), |w| w.iter().filter(|w| **w > 0.0).count());
        let rec = self.pending();
        rec.effective_trajectories = effective_sample_size(&weights);
        rec.policy_weights = weights;
        rec.num_samples = samples;
        rec.num_trajectories = num_trajectories;
        rec.beta = beta;
        rec.weight_shares = shares;
        rec.collected = collected;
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

    /// Install π^k from a finished trainer, and record the Adam steps it
    /// took.
    pub fn finish_training(&mut self, trainer: Option<Trainer>) {
        if let Some(t) = trainer {
            let steps = t.steps_taken();
            let (policy, losses) = t.finish();
            let rec = self.pending();
            rec.train_losses = losses;
            rec.optimizer_steps = steps;
            self.policy = Some(policy);
        }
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
    /// ([`SigmaEstimate`](super::SigmaEstimate) says on which states; the
    /// estimate, its weights and its special cases are documented where it
    /// is made, `estimate` in `alg1/sigma.rs`). Also records π^k's residual
    /// on each demonstrator's training and held-out states.
    pub fn update_disturbance(&mut self) {
        let update = sigma::estimate(&self.context());
        let held_out = update.raw.is_some() && self.config.sigma_estimate == super::SigmaEstimate::HeldOut;
        let split = self.split_residuals();
        let rec = self.pending();
        rec.next_sigma_trace = update.disturbance.trace();
        rec.next_sigma_held_out = held_out;
        rec.next_sigma_raw = update.raw.map(|m| m.rows()).unwrap_or_default();
        rec.residuals = split;
        self.disturbance = update.disturbance;
    }

    /// π^k's mean squared residual per action component on each
    /// demonstrator's training states and held-out states of every
    /// trajectory so far (empty without a policy).
    fn split_residuals(&self) -> BTreeMap<String, SplitResidual> {
        let Some(policy) = &self.policy else { return BTreeMap::new() };
        // (sum in sample, count in sample, sum held out, count held out)
        let mut acc: BTreeMap<&str, [f64; 4]> = BTreeMap::new();
        for tau in &self.dataset.trajectories {
            let r = residuals(policy, tau);
            let d = r.dim;
            let a = acc.entry(&tau.header.demonstrator).or_insert([0.0; 4]);
            for t in 0..tau.len() {
                let sq: f64 = r.values[t * d..(t + 1) * d].iter().map(|v| v * v).sum();
                let i = if is_held_out(tau, t) { 2 } else { 0 };
                a[i] += sq;
                a[i + 1] += d as f64;
            }
        }
        let mean = |s: f64, n: f64| if n > 0.0 { s / n } else { f64::NAN };
        acc.into_iter()
            .map(|(name, a)| {
                (name.to_string(), SplitResidual { in_sample: mean(a[0], a[1]), held_out: mean(a[2], a[3]) })
            })
            .collect()
    }

    /// The `tests_per_iteration` test episodes of π^k as jobs: the learner
    /// acts alone, undisturbed, from the test seeds of this iteration.
    pub fn test_jobs(&self) -> Vec<EpisodeJob> {
        (0..self.config.tests_per_iteration).map(|j| self.test_job(j)).collect()
    }

    /// Test episode `j` of π^k as a job.
    pub fn test_job(&self, j: usize) -> EpisodeJob {
        EpisodeJob {
            kind: EpisodeKind::Test,
            index: j,
            seeds: EpisodeSeeds::test(self.seed, self.iteration(), j),
            demonstrator: None,
            policy: self.policy.clone(),
            disturbance: Disturbance::zero(self.action_dim),
        }
    }

    /// File a finished test episode.
    pub fn add_test(&mut self, tau: &Trajectory) {
        file_test(self.pending(), tau);
    }

    /// File the test episodes of [`Learner::test_jobs`], in the jobs' order.
    pub fn add_tests(&mut self, taus: &[Trajectory]) {
        for tau in taus {
            self.add_test(tau);
        }
    }

    /// File the test episodes of iteration `k`'s π^k (the trajectories of
    /// that iteration's [`Learner::test_jobs`], in order) after the
    /// iteration was closed: nothing of a later iteration reads them, so a
    /// scheduler may run them beside the next iteration's work
    /// ([`super::run_on`]). The record ends as if they had been filed before
    /// [`Learner::end_iteration`]. `k` is a closed iteration or the current one.
    pub fn add_tests_of(&mut self, k: usize, taus: &[Trajectory]) {
        if k >= self.history.len() {
            self.add_tests(taus);
            return;
        }
        for tau in taus {
            file_test(&mut self.history[k], tau);
        }
    }

    /// What the Σ estimator reads of this learner.
    fn context(&self) -> Context<'_> {
        Context {
            method: self.method,
            config: &self.config,
            obs_dim: self.obs_dim,
            action_dim: self.action_dim,
            k: self.history.len(),
            dataset: &self.dataset,
            policy: self.policy.as_ref(),
            disturbance: &self.disturbance,
        }
    }

    /// Close the iteration.
    pub fn end_iteration(&mut self) {
        let rec = self.pending().clone();
        self.pending = None;
        self.history.push(rec);
    }
}

/// A test episode's achievement and measurements into its iteration's record.
fn file_test(rec: &mut IterationRecord, tau: &Trajectory) {
    rec.test_achievements.push(tau.achievement());
    for (name, value) in &tau.footer.extra {
        if let Some(v) = value.as_f64() {
            rec.test_metrics.entry(name.clone()).or_default().push(v);
        }
    }
}

/// What the Σ estimator reads of a [`Learner`]: everything but its own
/// state, borrowed.
pub(super) struct Context<'a> {
    pub method: Method,
    pub config: &'a MethodConfig,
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
            Selection::AchievementWeighted => achievement_weights(achievements, self.config.beta(achievements)),
        }
    }

    /// [`Learner::training_data`] of `trajectories` alone (weights among
    /// them): the training states of every trajectory with a finite
    /// achievement, zero weights included, unless no trajectory has weight.
    pub fn training_data_of(&self, trajectories: &[&Trajectory]) -> (TrainingData, Vec<f64>, usize) {
        let achievements: Vec<f64> = trajectories.iter().map(|t| t.achievement()).collect();
        let weights = self.weights(&achievements);
        let uniform = self.method.selection() == Selection::Uniform;
        let mut data = TrainingData::new(self.obs_dim, self.action_dim);
        let mut w = Vec::new();
        let num_trajectories = trajectories.iter().zip(&weights).filter(|(t, wt)| **wt > 0.0 && !t.is_empty()).count();
        if num_trajectories == 0 {
            return (data, weights, 0);
        }
        for (tau, &wt) in trajectories.iter().zip(&weights) {
            // Uniform methods have no weights to carry a zero: a trajectory
            // they give none (a non-finite achievement) is left out, as is
            // one with a non-finite achievement for every method.
            if !tau.achievement().is_finite() || (uniform && wt <= 0.0) {
                continue;
            }
            for t in (0..tau.len()).filter(|&t| !is_held_out(tau, t)) {
                data.obs.extend_from_slice(tau.obs_at(t));
                data.labels.extend_from_slice(tau.label_at(t));
                w.push(wt as f32);
            }
        }
        if !uniform {
            data.weights = Some(w);
        }
        (data, weights, num_trajectories)
    }
}
