//! The iterative loop of Alg. 1 and the methods compared in the paper.
//!
//! ```text
//! for k = 0..K:
//!     for e = 0..E:   collect τ_k^e ~ p(τ, o=1 | π_{θ^D}, ψ_k)      [collect_episode]
//!     π_{θ^R}^k  ← Eq. (rw_dart_policy)                             [update_policy]
//!     ψ_{k+1}    ← Eq. (rw_dart_disturbance)                        [update_disturbance]
//!     test π^k n times                                              [evaluate]
//! ```
//!
//! Every method is this loop with two switches: which trajectories count and
//! with what weight ([`Method::selection`]), and whether the demonstrator's
//! actions are disturbed ([`Method::injects_disturbance`]). DAgger, an extra
//! baseline, rolls out the learner and has the demonstrator label its states.
//!
//! [`run`] is the loop as one readable function; [`Session`] is the same loop
//! cut into small ticks for callers with a frame budget (the browser demo).
//! Both call the same [`Learner`] steps and give identical results (tested).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::dataset::{Dataset, EpisodeHeader, Rollout, Trajectory};
use crate::disturbance::{Disturbance, Residuals, mean_weight, next_sigma};
use crate::linalg::Matrix;
use crate::policy::{Policy, PolicyConfig, Trainer, TrainingData};
use crate::rng::{TawdiRng, derive_seed, rng_from_seed};
use crate::task::{Demonstrator, Scenario, Task};
use crate::weighting::{achievement_weights, effective_sample_size, threshold_weights};

/// The methods of the paper's evaluation, plus DAgger.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Method {
    /// Behaviour cloning on the demonstrations above the optimality threshold.
    #[serde(rename = "BC*")]
    BcStar,
    /// Behaviour cloning on all demonstrations, uniformly.
    #[serde(rename = "BC°")]
    BcAll,
    /// DART on the demonstrations above the threshold.
    #[serde(rename = "DART*")]
    DartStar,
    /// DART on all demonstrations, uniformly.
    #[serde(rename = "DART°")]
    DartAll,
    /// Task-achievement weighting without disturbance injection (ablation).
    #[serde(rename = "TAW-BC")]
    TawBc,
    /// Task-achievement-weighted disturbance injection (the paper's method).
    #[serde(rename = "TAW-DI")]
    TawDi,
    /// DAgger: the learner acts, the demonstrators label (extra baseline).
    #[serde(rename = "DAgger")]
    Dagger,
}

/// How trajectories enter the policy and disturbance updates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Selection {
    /// Every trajectory with weight 1 (plain BC / DART).
    Uniform,
    /// Weight 1 at or above the optimality threshold, else 0.
    Threshold,
    /// `w ∝ exp(R/β)`, Eq. (distribution_optimality_variable).
    AchievementWeighted,
}

impl Method {
    pub const ALL: [Method; 7] = [
        Method::TawDi,
        Method::TawBc,
        Method::DartAll,
        Method::DartStar,
        Method::BcAll,
        Method::BcStar,
        Method::Dagger,
    ];

    /// The paper's name: "TAW-DI", "DART°", "BC*", …
    pub fn name(self) -> &'static str {
        match self {
            Method::BcStar => "BC*",
            Method::BcAll => "BC°",
            Method::DartStar => "DART*",
            Method::DartAll => "DART°",
            Method::TawBc => "TAW-BC",
            Method::TawDi => "TAW-DI",
            Method::Dagger => "DAgger",
        }
    }

    /// Parse a paper name; ASCII spellings `BCo`, `DARTo`, `BC-all`,
    /// `DART-all`, `BC-star`, `DART-star` and lower case are accepted too
    /// (the same as `name.parse::<Method>()`).
    pub fn from_name(name: &str) -> Option<Method> {
        let n = name.to_ascii_lowercase().replace('°', "o");
        Some(match n.as_str() {
            "bc*" | "bc-star" | "bcstar" => Method::BcStar,
            "bco" | "bc-all" | "bcall" => Method::BcAll,
            "dart*" | "dart-star" | "dartstar" => Method::DartStar,
            "darto" | "dart-all" | "dartall" => Method::DartAll,
            "taw-bc" | "tawbc" => Method::TawBc,
            "taw-di" | "tawdi" => Method::TawDi,
            "dagger" => Method::Dagger,
            _ => return None,
        })
    }

    pub fn selection(self) -> Selection {
        match self {
            Method::BcStar | Method::DartStar => Selection::Threshold,
            Method::BcAll | Method::DartAll | Method::Dagger => Selection::Uniform,
            Method::TawBc | Method::TawDi => Selection::AchievementWeighted,
        }
    }

    pub fn injects_disturbance(self) -> bool {
        matches!(self, Method::DartStar | Method::DartAll | Method::TawDi)
    }

    /// One sentence for a student.
    pub fn summary(self) -> &'static str {
        match self {
            Method::BcStar => "Copy only the demonstrations judged optimal by a threshold; no disturbances.",
            Method::BcAll => "Copy every demonstration equally; no disturbances.",
            Method::DartStar => {
                "Copy only the optimal demonstrations, collected while noise pushes the demonstrator off course so that it shows how to recover."
            }
            Method::DartAll => "Copy every demonstration equally, collected under noise that teaches recovery.",
            Method::TawBc => "Copy every demonstration, weighted by how well it achieved the task; no disturbances.",
            Method::TawDi => {
                "Weight every demonstration by its task achievement, and inject noise whose size is estimated from the well-weighted demonstrations."
            }
            Method::Dagger => "Let the learner drive and have the demonstrators label the states it visits.",
        }
    }
}

/// A name that is none of the methods' spellings ([`Method::from_name`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown method {0:?} (known: TAW-DI, TAW-BC, DART°/DARTo, DART*, BC°/BCo, BC*, DAgger)")]
pub struct UnknownMethod(pub String);

impl std::str::FromStr for Method {
    type Err = UnknownMethod;

    fn from_str(name: &str) -> Result<Self, UnknownMethod> {
        Method::from_name(name).ok_or_else(|| UnknownMethod(name.to_owned()))
    }
}

impl std::fmt::Display for Method {
    /// The paper's name ([`Method::name`]).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which policy's residuals estimate `Σ_{k+1}` in Eq. (loss_dart)
/// (`docs/decisions.md` §17). The equation's expectation is over
/// trajectories drawn from `p(τ | π^D, Σ_k)`; its Monte Carlo estimate uses
/// this iteration's trajectories `τ_k^e`, on which `π^k` was just trained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaEstimate {
    /// The residuals of `π^{k−1}`, the policy trained on every trajectory but
    /// this iteration's, on `τ_k^e`: an estimate of the learner's error on
    /// trajectories it has not seen, as DART's reference code holds states
    /// out of training to estimate its noise. Where no earlier policy exists
    /// (`k = 0`, and DART* while no earlier trajectory passed), the estimate
    /// is cross-fitted: two policies, each trained on one half of the
    /// iteration's states ([`cross_fit_fold`]), and every state's residual
    /// from the one that did not see it (`docs/decisions.md` §5).
    #[default]
    HeldOut,
    /// The residuals of `π^k` on `τ_k^e`, which it was trained on: the
    /// literal reading of Eq. (loss_dart). It measures the fit to the
    /// training data, so it shrinks the longer the policy trains.
    InSample,
}

impl SigmaEstimate {
    /// Every variant, in a stable order.
    pub const ALL: [SigmaEstimate; 2] = [SigmaEstimate::HeldOut, SigmaEstimate::InSample];

    /// The command-line and report spelling: `held-out` or `in-sample`.
    pub fn name(self) -> &'static str {
        match self {
            SigmaEstimate::HeldOut => "held-out",
            SigmaEstimate::InSample => "in-sample",
        }
    }

    /// What a configuration written before [`MethodConfig::sigma_estimate`]
    /// existed was run with: the in-sample estimate.
    pub fn of_older_files() -> Self {
        SigmaEstimate::InSample
    }

    /// The variant named `name` ([`SigmaEstimate::name`]; `_` for `-` too).
    pub fn from_name(name: &str) -> Option<Self> {
        let name = name.trim().replace('_', "-");
        Self::ALL.into_iter().find(|e| e.name().eq_ignore_ascii_case(&name))
    }
}

/// The experiment protocol and hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MethodConfig {
    /// Iterations K (paper: 10).
    pub iterations: usize,
    /// Episodes per iteration E (paper: 2, one per demonstrator).
    pub episodes_per_iteration: usize,
    /// Test episodes of each iteration's policy (paper: 3).
    pub tests_per_iteration: usize,
    /// Temperature β of the weights, in achievement units.
    pub temperature: f64,
    /// Achievement at or above which a demonstration is optimal (BC*, DART*).
    pub optimal_threshold: f64,
    /// Optional cap on tr(Σ).
    pub max_disturbance_trace: Option<f64>,
    /// Multiplier on the estimated Σ (DART's α; 1 = the estimate itself).
    pub disturbance_scale: f64,
    /// Whose residuals estimate Σ (default held out, `docs/decisions.md` §17).
    /// A file written before this field existed was made with the in-sample
    /// estimate, so a missing field reads as [`SigmaEstimate::InSample`].
    #[serde(default = "SigmaEstimate::of_older_files")]
    pub sigma_estimate: SigmaEstimate,
    pub policy: PolicyConfig,
}

impl Default for MethodConfig {
    fn default() -> Self {
        Self {
            iterations: 10,
            episodes_per_iteration: 2,
            tests_per_iteration: 3,
            temperature: 1.0,
            optimal_threshold: 0.0,
            max_disturbance_trace: None,
            disturbance_scale: 1.0,
            sigma_estimate: SigmaEstimate::HeldOut,
            policy: PolicyConfig::default(),
        }
    }
}

impl MethodConfig {
    /// The paper's protocol with a task's suggested β, threshold and cap.
    pub fn for_task(defaults: &crate::task::TaskDefaults) -> Self {
        Self {
            temperature: defaults.temperature,
            optimal_threshold: defaults.optimal_threshold,
            max_disturbance_trace: defaults.max_disturbance_trace,
            tests_per_iteration: defaults.tests_per_iteration,
            ..Self::default()
        }
    }
}

/// What one iteration produced. Its JSON form keeps every number exactly,
/// NaN included ([`crate::lossless`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    pub iteration: usize,
    /// Σ_k, in force while this iteration's demonstrations were collected.
    #[serde(with = "crate::lossless")]
    pub sigma: Vec<Vec<f64>>,
    #[serde(with = "crate::lossless")]
    pub sigma_trace: f64,
    /// Achievement of this iteration's collected episodes.
    #[serde(with = "crate::lossless")]
    pub collected_achievements: Vec<f64>,
    /// Weights of every trajectory collected so far, as used by the policy
    /// update of this iteration (in collection order).
    #[serde(with = "crate::lossless")]
    pub policy_weights: Vec<f64>,
    /// Effective number of trajectories behind the policy.
    #[serde(with = "crate::lossless")]
    pub effective_trajectories: f64,
    /// Training samples with non-zero weight.
    pub num_samples: usize,
    pub num_trajectories: usize,
    /// Loss per epoch of this iteration's training.
    #[serde(with = "crate::lossless")]
    pub train_losses: Vec<f64>,
    /// Test achievements of π^k.
    #[serde(with = "crate::lossless")]
    pub test_achievements: Vec<f64>,
    /// The task's other measurements of each test episode
    /// ([`Task::episode_metrics`]), by name, in test order.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty", with = "crate::lossless")]
    pub test_metrics: BTreeMap<String, Vec<f64>>,
    /// tr(Σ_{k+1}), the estimate made after this iteration.
    #[serde(with = "crate::lossless")]
    pub next_sigma_trace: f64,
    /// Whether Σ_{k+1} came from residuals of policies that did not see the
    /// states ([`SigmaEstimate::HeldOut`] in effect: π^{k−1}'s, or where no
    /// earlier policy exists the cross-fitted halves') rather than π^k's:
    /// false while no trajectory had weight, for the in-sample estimate, and
    /// for the methods without a disturbance. Written only when true; files from before the field read
    /// false, which is what made them.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub next_sigma_held_out: bool,
}

impl IterationRecord {
    /// An iteration about to start under `Σ_k = sigma`, nothing recorded yet.
    pub fn new(iteration: usize, sigma: &Matrix) -> Self {
        Self {
            iteration,
            sigma_trace: sigma.trace(),
            sigma: sigma.rows(),
            collected_achievements: Vec::new(),
            policy_weights: Vec::new(),
            effective_trajectories: 0.0,
            num_samples: 0,
            num_trajectories: 0,
            train_losses: Vec::new(),
            test_achievements: Vec::new(),
            test_metrics: BTreeMap::new(),
            next_sigma_trace: 0.0,
            next_sigma_held_out: false,
        }
    }
}

/// A whole run of one method on one seed.
#[derive(Clone, Debug)]
pub struct RunRecord {
    pub method: Method,
    pub seed: u64,
    pub iterations: Vec<IterationRecord>,
    pub dataset: Dataset,
    pub policy: Option<Policy>,
    /// The last iteration's test episodes.
    pub last_tests: Vec<Trajectory>,
}

// ---------------------------------------------------------------------------
// One episode, step by step.
// ---------------------------------------------------------------------------

/// Who acts in an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeKind {
    /// The demonstrator acts, disturbed by `N(0, Σ)`; its clean action is the label.
    Demonstration,
    /// The learner acts; the demonstrator labels (DAgger).
    LearnerLabelled,
    /// The learner acts alone (testing).
    Test,
}

/// An episode in progress. Holds no borrow, so it can live in a state machine.
#[derive(Clone, Debug)]
pub struct Episode {
    pub kind: EpisodeKind,
    pub trajectory: Trajectory,
    noise_rng: TawdiRng,
    obs: Vec<f32>,
    label: Vec<f32>,
    executed: Vec<f32>,
    eps: Vec<f64>,
}

/// Seeds of episode `e` of iteration `k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EpisodeSeeds {
    pub task: u64,
    pub demonstrator: u64,
    pub noise: u64,
}

impl EpisodeSeeds {
    pub fn collection(seed: u64, k: usize, e: usize) -> Self {
        let idx = [k as u64, e as u64];
        Self {
            task: derive_seed(seed, "episode", &idx),
            demonstrator: derive_seed(seed, "demonstrator", &idx),
            noise: derive_seed(seed, "noise", &idx),
        }
    }

    pub fn test(seed: u64, k: usize, j: usize) -> Self {
        let idx = [k as u64, j as u64];
        Self { task: derive_seed(seed, "test", &idx), demonstrator: derive_seed(seed, "test-demo", &idx), noise: 0 }
    }
}

impl Episode {
    /// Reset the task (and the demonstrator, if any) and start recording.
    pub fn start(
        kind: EpisodeKind,
        task: &mut dyn Task,
        demonstrator: Option<&mut dyn Demonstrator>,
        seeds: EpisodeSeeds,
        sigma: &Matrix,
    ) -> Self {
        task.reset(seeds.task);
        let mut obs = vec![0.0; task.obs_dim()];
        task.observe(&mut obs);
        let name = match demonstrator {
            Some(d) => {
                d.reset(seeds.demonstrator, &obs);
                d.name().to_string()
            }
            None => "policy".to_string(),
        };
        let rollout = if kind == EpisodeKind::Demonstration { Rollout::Demonstrator } else { Rollout::Learner };
        let mut header = EpisodeHeader::new(task.name(), &name, rollout, task.obs_dim(), task.action_dim());
        header.seed = seeds.task;
        header.sigma = sigma.rows();
        let ad = task.action_dim();
        Self {
            kind,
            trajectory: Trajectory::new(header),
            noise_rng: rng_from_seed(seeds.noise),
            obs,
            label: vec![0.0; ad],
            executed: vec![0.0; ad],
            eps: vec![0.0; ad],
        }
    }

    /// Advance one control step. Returns true when the episode is over.
    pub fn step(
        &mut self,
        task: &mut dyn Task,
        demonstrator: Option<&mut dyn Demonstrator>,
        policy: Option<&Policy>,
        disturbance: &Disturbance,
    ) -> bool {
        if task.done() {
            return true;
        }
        task.observe(&mut self.obs);
        match self.kind {
            EpisodeKind::Demonstration => {
                let d = demonstrator.expect("a demonstration needs a demonstrator");
                d.act(&self.obs, &mut self.label);
                // Executed action a^D + ε, ε ~ N(0, Σ_k): Eq. (prob_traj_noise).
                disturbance.sample(&mut self.noise_rng, &mut self.eps);
                for i in 0..self.label.len() {
                    self.executed[i] = self.label[i] + self.eps[i] as f32;
                }
            }
            EpisodeKind::LearnerLabelled | EpisodeKind::Test => {
                act_or_stop(policy, &self.obs, &mut self.executed);
                match demonstrator {
                    Some(d) => d.act(&self.obs, &mut self.label),
                    None => self.label.copy_from_slice(&self.executed),
                }
            }
        }
        self.trajectory.push(&self.obs, &self.label, &self.executed, 0);
        task.step(&self.executed);
        task.done()
    }

    /// Score the episode and return it.
    pub fn finish(mut self, task: &dyn Task) -> Trajectory {
        self.trajectory.footer.achievement = task.achievement();
        for (name, value) in task.episode_metrics() {
            if let Some(v) = serde_json::Number::from_f64(value) {
                self.trajectory.footer.extra.insert(name.to_string(), serde_json::Value::Number(v));
            }
        }
        self.trajectory.footer.steps = self.trajectory.len();
        self.trajectory
    }
}

/// The learner's action, or zero (stop) without a policy or on a non-finite
/// output.
fn act_or_stop(policy: Option<&Policy>, obs: &[f32], action: &mut [f32]) {
    match policy {
        Some(p) => {
            p.act(obs, action);
            if action.iter().any(|a| !a.is_finite()) {
                action.iter_mut().for_each(|a| *a = 0.0);
            }
        }
        None => action.iter_mut().for_each(|a| *a = 0.0),
    }
}

fn reborrow<'a>(d: &'a mut Option<&mut dyn Demonstrator>) -> Option<&'a mut dyn Demonstrator> {
    match d {
        Some(d) => Some(&mut **d),
        None => None,
    }
}

/// Run one episode to its end.
pub fn run_episode(
    kind: EpisodeKind,
    task: &mut dyn Task,
    mut demonstrator: Option<&mut dyn Demonstrator>,
    policy: Option<&Policy>,
    disturbance: &Disturbance,
    seeds: EpisodeSeeds,
) -> Trajectory {
    let mut ep = Episode::start(kind, task, reborrow(&mut demonstrator), seeds, &disturbance.sigma);
    while !ep.step(task, reborrow(&mut demonstrator), policy, disturbance) {}
    ep.finish(task)
}

// ---------------------------------------------------------------------------
// The learner: state carried across iterations, and the steps of Alg. 1.
// ---------------------------------------------------------------------------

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
    /// `(k, π^{k−1})` for the held-out Σ estimate of iteration `k`
    /// ([`SigmaEstimate::HeldOut`]): the policy iteration `k`'s update
    /// replaced, or the same policy trained again
    /// ([`Learner::start_held_out_training`]); `None` inside if there was none.
    policy_before: Option<(usize, Option<Policy>)>,
    /// The two cross-fitted policies of the held-out estimate of an
    /// iteration without an earlier policy ([`Learner::cross_fits`],
    /// [`cross_fit_fold`]), in fold order, as far as trained; `None` for a
    /// fold without data. Cleared at the end of every iteration.
    cross_fit: Vec<Option<Policy>>,
    /// The iteration whose update put [`Learner::policy`] in force, when
    /// this learner made that update itself (not resumed, not installed).
    policy_iteration: Option<usize>,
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
            policy_before: None,
            cross_fit: Vec::new(),
            policy_iteration: None,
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
        self.policy_before = None;
        self.cross_fit.clear();
        self.policy_iteration = None;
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
        // The next update must not take the installed policy for π^{k−1}; a
        // π^{k−1} already held stays valid (it depends on the data only).
        self.policy_iteration = None;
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
        match self.method.selection() {
            Selection::Uniform => achievement_weights(achievements, f64::INFINITY),
            Selection::Threshold => threshold_weights(achievements, self.config.optimal_threshold),
            Selection::AchievementWeighted => achievement_weights(achievements, self.config.temperature),
        }
    }

    /// The training set of Eq. (rw_dart_policy): every step of every
    /// trajectory so far, with its trajectory's weight. Uniform methods train
    /// without weights (plain BC); zero-weight trajectories are left out.
    /// Also returns the weights of all trajectories and how many are in scope.
    pub fn training_data(&self) -> (TrainingData, Vec<f64>, usize) {
        let all: Vec<&Trajectory> = self.dataset.trajectories.iter().collect();
        self.training_data_of(&all)
    }

    /// [`Learner::training_data`] of `trajectories` alone (weights among them).
    fn training_data_of(&self, trajectories: &[&Trajectory]) -> (TrainingData, Vec<f64>, usize) {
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
        // π^{k−1} is known only if this learner made iteration k − 1's update.
        let known = k > 0 && self.policy_iteration == Some(k - 1);
        let before = match trainer {
            Some(t) => {
                let (policy, losses) = t.finish();
                self.pending().train_losses = losses;
                self.policy.replace(policy)
            }
            None => self.policy.clone(),
        };
        if known {
            self.policy_before = Some((k, before));
        }
        self.policy_iteration = Some(k);
    }

    /// Whether iteration `k`'s held-out Σ estimate needs a π^{k−1} this
    /// learner does not hold (it was resumed from logs, or a policy was
    /// installed from a file, after iteration k − 1's update).
    fn lacks_held_out_policy(&self) -> bool {
        let k = self.iteration();
        if self.config.sigma_estimate != SigmaEstimate::HeldOut || !self.method.injects_disturbance() {
            return false;
        }
        if self.cross_fits() {
            return self.cross_fit.len() < 2;
        }
        self.policy_iteration != Some(k - 1) && !matches!(&self.policy_before, Some((tag, _)) if *tag == k)
    }

    /// Whether this iteration's held-out Σ estimate is cross-fitted on its
    /// own trajectories ([`cross_fit_fold`]) because no earlier policy
    /// exists: at `k = 0`, and for DART* while no earlier trajectory passed.
    pub fn cross_fits(&self) -> bool {
        let k = self.iteration();
        let earlier: Vec<&Trajectory> = self.dataset.trajectories.iter().filter(|t| t.header.iteration < k).collect();
        let achievements: Vec<f64> = earlier.iter().map(|t| t.achievement()).collect();
        let weights = self.weights(&achievements);
        !earlier.iter().zip(&weights).any(|(t, w)| *w > 0.0 && !t.is_empty())
    }

    /// The data and seed that train the cross-fitted policy of fold `f` for
    /// the held-out estimate of an iteration without an earlier policy
    /// ([`Learner::cross_fits`]): this iteration's trajectories cut to their
    /// steps in fold `f` ([`cross_fit_fold`]), weighted as they are among
    /// themselves (as π^k's training weighs them when they are all its data),
    /// with a seed of its own. `None` when none has weight.
    fn cross_fit_training_data(&self, f: usize) -> Option<(TrainingData, u64)> {
        let k = self.iteration();
        let parts: Vec<Trajectory> =
            self.dataset.trajectories.iter().filter(|t| t.header.iteration == k).map(|t| fold_part(t, f)).collect();
        let parts: Vec<&Trajectory> = parts.iter().collect();
        let (data, _, _) = self.training_data_of(&parts);
        (!data.is_empty()).then(|| (data, derive_seed(self.seed, "cross-fit", &[k as u64, f as u64])))
    }

    /// The data and seed that train π^{k−1} again: the trajectories of
    /// iterations `< k`, weighted as iteration k − 1's update weighed them,
    /// with iteration k − 1's training seed. `None` when none has weight.
    fn held_out_training_data(&self) -> Option<(TrainingData, u64)> {
        let k = self.iteration();
        let earlier: Vec<&Trajectory> = self.dataset.trajectories.iter().filter(|t| t.header.iteration < k).collect();
        let (data, _, _) = self.training_data_of(&earlier);
        (!data.is_empty()).then(|| (data, derive_seed(self.seed, "train", &[k as u64 - 1])))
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
        if !self.lacks_held_out_policy() {
            return None;
        }
        if self.cross_fits() {
            while self.cross_fit.len() < 2 {
                let trainer = self
                    .cross_fit_training_data(self.cross_fit.len())
                    .and_then(|(data, seed)| Trainer::new(&self.config.policy, data, seed).ok());
                if trainer.is_some() {
                    return trainer;
                }
                self.cross_fit.push(None);
            }
            return None;
        }
        let (data, seed) = self.held_out_training_data()?;
        Trainer::new(&self.config.policy, data, seed).ok()
    }

    /// Keep the policy trained by [`Learner::start_held_out_training`]'s
    /// trainer for this iteration's held-out Σ estimate: π^{k−1}, or the
    /// next cross-fitted fold's ([`Learner::cross_fits`]).
    pub fn finish_held_out_training(&mut self, trainer: Trainer) {
        let (policy, _) = trainer.finish();
        if self.cross_fits() {
            self.cross_fit.push(Some(policy));
        } else {
            self.policy_before = Some((self.iteration(), Some(policy)));
        }
    }

    /// The two cross-fitted policies of the held-out estimate of an
    /// iteration without an earlier policy ([`Learner::cross_fits`]), trained
    /// here for the folds [`Learner::start_held_out_training`] did not
    /// train; `None` when a fold has no data or its training fails (the
    /// estimate is then in sample, as the record says).
    fn cross_fit_policies(&self) -> Option<[std::borrow::Cow<'_, Policy>; 2]> {
        let fold = |f: usize| -> Option<std::borrow::Cow<'_, Policy>> {
            match self.cross_fit.get(f) {
                Some(held) => held.as_ref().map(std::borrow::Cow::Borrowed),
                None => {
                    let (data, seed) = self.cross_fit_training_data(f)?;
                    let (policy, _) = crate::policy::train(&self.config.policy, data, seed).ok()?;
                    Some(std::borrow::Cow::Owned(policy))
                }
            }
        };
        Some([fold(0)?, fold(1)?])
    }

    /// `π^{k−1}` for the held-out Σ estimate of iteration `k`: the policy
    /// this learner replaced in iteration `k`'s update or, when it did not
    /// see that update (a run resumed from its logs, a policy installed from
    /// a file), the same policy trained again from the trajectories of
    /// iterations `< k` with iteration `k − 1`'s seed, bit for bit what the
    /// uninterrupted run had (trained here unless
    /// [`Learner::start_held_out_training`] did it already). `None` at
    /// `k = 0` and when no data was in scope (such an iteration is
    /// cross-fitted instead, [`Learner::cross_fits`]), or when that training
    /// fails (which the training of π^k on a superset of the data would have
    /// done first; the estimate is then in sample and the iteration's record
    /// says so, [`IterationRecord::next_sigma_held_out`]).
    fn held_out_policy(&self) -> Option<std::borrow::Cow<'_, Policy>> {
        let k = self.iteration();
        if k == 0 {
            return None;
        }
        if let Some((tag, before)) = &self.policy_before
            && *tag == k
        {
            return before.as_ref().map(std::borrow::Cow::Borrowed);
        }
        let (data, seed) = self.held_out_training_data()?;
        let (policy, _) = crate::policy::train(&self.config.policy, data, seed).ok()?;
        Some(std::borrow::Cow::Owned(policy))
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
    /// Eq. (loss_dart) over this iteration's trajectories, each weighted by
    /// its weight among all data so far (the policy update's weights, one
    /// normalising constant: `docs/decisions.md`, "Σ weights"), with the
    /// residuals of `π^{k−1}` (held out, the default) or `π^k` (in sample)
    /// as [`MethodConfig::sigma_estimate`] says. An iteration that weighs
    /// less than the run's average moves Σ in proportion and keeps `Σ_k` for
    /// the rest ([`next_sigma`]). Methods without disturbance keep Σ = 0; when
    /// no trajectory of this iteration has weight, Σ stays as it is.
    pub fn update_disturbance(&mut self) {
        let k = self.iteration();
        let injects = self.method.injects_disturbance();
        let held_out = match (self.config.sigma_estimate, injects) {
            (SigmaEstimate::HeldOut, true) if self.cross_fits() => self.cross_fit_policies().map(Estimator::CrossFit),
            (SigmaEstimate::HeldOut, true) => self.held_out_policy().map(Estimator::Previous),
            _ => None,
        };
        let is_held_out = held_out.is_some();
        let estimator =
            held_out.or_else(|| self.policy.as_ref().map(|p| Estimator::Previous(std::borrow::Cow::Borrowed(p))));
        let mut used_held_out = false;
        let next = match (estimator, injects) {
            (Some(estimator), true) => {
                let achievements: Vec<f64> = self.dataset.trajectories.iter().map(|t| t.achievement()).collect();
                let all_weights = self.weights(&achievements);
                let w_bar = mean_weight(&all_weights);
                let (mut residuals, mut weights) = (Vec::new(), Vec::new());
                for (t, w) in self.dataset.trajectories.iter().zip(&all_weights) {
                    if t.header.iteration == k {
                        residuals.push(estimator.residuals(t));
                        weights.push(*w);
                    }
                }
                if weights.iter().all(|w| *w <= 0.0) {
                    self.disturbance.clone()
                } else {
                    used_held_out = is_held_out;
                    let sigma =
                        next_sigma(&residuals, &weights, w_bar, self.config.disturbance_scale, &self.disturbance.sigma);
                    Disturbance::new(sigma).capped(self.config.max_disturbance_trace)
                }
            }
            _ => Disturbance::zero(self.action_dim),
        };
        self.pending().next_sigma_trace = next.trace();
        self.pending().next_sigma_held_out = used_held_out;
        self.disturbance = next;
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

    /// Close the iteration.
    pub fn end_iteration(&mut self) {
        let rec = self.pending().clone();
        self.pending = None;
        self.history.push(rec);
        self.cross_fit.clear();
    }
}

/// The trajectories of an iteration without an earlier policy (k = 0, and
/// DART* while nothing passed; [`Learner::cross_fits`]) are cut into this
/// many contiguous blocks of (nearly) equal length, alternately in fold 0
/// and fold 1, for the cross-fitted held-out estimate (`docs/decisions.md`
/// §5): each fold
/// holds a share of every phase of an episode, and a held-out state is
/// more than one step from a trained one except at the block ends.
pub const CROSS_FIT_BLOCKS: usize = 6;

/// The fold (0 or 1) of step `t` of a trajectory of `len` steps: block
/// `⌊t · B / len⌋` of the `B` = [`CROSS_FIT_BLOCKS`] (or of `len` blocks of
/// one step, for a trajectory shorter than that), taken modulo 2.
pub fn cross_fit_fold(t: usize, len: usize) -> usize {
    let len = len.max(1);
    (t * CROSS_FIT_BLOCKS.min(len) / len) % 2
}

/// `tau` cut to its steps in fold `f` ([`cross_fit_fold`]); header and
/// footer (hence the achievement and the weight) unchanged.
fn fold_part(tau: &Trajectory, f: usize) -> Trajectory {
    let n = tau.len();
    // `push` keeps the footer's step count that of the part.
    let mut part = Trajectory { footer: tau.footer.clone(), ..Trajectory::new(tau.header.clone()) };
    for t in (0..n).filter(|&t| cross_fit_fold(t, n) == f) {
        part.push(tau.obs_at(t), tau.label_at(t), tau.executed_at(t), tau.flags[t]);
    }
    part
}

/// The policies whose residuals estimate Σ_{k+1}.
enum Estimator<'a> {
    /// One policy for every state: π^{k−1} (held out) or π^k (in sample).
    Previous(std::borrow::Cow<'a, Policy>),
    /// Held out without an earlier policy ([`Learner::cross_fits`]): the
    /// policies trained on fold 0 and on fold 1 of the iteration's states;
    /// each state's residual is that of the policy trained on the other fold.
    CrossFit([std::borrow::Cow<'a, Policy>; 2]),
}

impl Estimator<'_> {
    /// The residuals `π(s_t) − a_t^D` of Eq. (loss_dart) along `tau`.
    fn residuals(&self, tau: &Trajectory) -> Residuals {
        match self {
            Estimator::Previous(policy) => residuals(policy, tau),
            Estimator::CrossFit(folds) => {
                let [r0, r1] = [residuals(&folds[0], tau), residuals(&folds[1], tau)];
                let (n, d) = (tau.len(), r0.dim);
                let mut values = Vec::with_capacity(n * d);
                for t in 0..n {
                    // A state of fold 0 is held out from the policy of fold 1.
                    let from = if cross_fit_fold(t, n) == 0 { &r1 } else { &r0 };
                    values.extend_from_slice(&from.values[t * d..(t + 1) * d]);
                }
                Residuals { values, dim: d }
            }
        }
    }
}

/// `π_θ(s_t) − a_t^D` along a trajectory: the residuals of Eq. (loss_dart).
pub fn residuals(policy: &Policy, tau: &Trajectory) -> Residuals {
    let n = tau.len();
    let pred = policy.forward_batch(&tau.obs, n);
    let values = pred.iter().zip(&tau.labels).map(|(p, a)| (*p - *a) as f64).collect();
    Residuals { values, dim: tau.header.action_dim }
}

/// Alg. 1 for one method and one seed, top to bottom.
pub fn run(scenario: &mut Scenario, method: Method, config: &MethodConfig, seed: u64) -> RunRecord {
    let task = scenario.task.as_mut();
    let mut learner = Learner::new(method, config.clone(), seed, task.obs_dim(), task.action_dim());
    let mut last_tests = Vec::new();
    for _k in 0..config.iterations {
        for e in 0..config.episodes_per_iteration {
            let num_demos = scenario.demonstrators.len();
            let demonstrator = scenario.demonstrators[e % num_demos].as_mut();
            learner.collect_episode(task, demonstrator, e);
        }
        learner.update_policy();
        learner.update_disturbance();
        last_tests = learner.evaluate(task);
        learner.end_iteration();
    }
    learner.into_record(last_tests)
}

// ---------------------------------------------------------------------------
// The same loop in small ticks.
// ---------------------------------------------------------------------------

/// Where a [`Session`] is in Alg. 1.
#[derive(Clone, Debug)]
pub enum Phase {
    Collect {
        e: usize,
        episode: Episode,
    },
    /// Training π^k (`trainer`), after π^{k−1} (`held_out`) when the
    /// held-out Σ estimate needs it trained again
    /// ([`Learner::start_held_out_training`]).
    Train {
        held_out: Option<Box<Trainer>>,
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
        let (od, ad) = (scenario.task.obs_dim(), scenario.task.action_dim());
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
                if episode.step(task, Some(demonstrator), self.learner.policy.as_ref(), &disturbance) {
                    let tau = episode.finish(task);
                    self.learner.add_trajectory(tau, e);
                    if e + 1 < self.learner.config.episodes_per_iteration {
                        (Self::collect_phase(&mut self.scenario, &mut self.learner, e + 1), TickEvent::EpisodeCollected)
                    } else {
                        let held_out = self.learner.start_held_out_training().map(Box::new);
                        (Phase::Train { held_out, trainer: self.learner.start_training() }, TickEvent::EpisodeCollected)
                    }
                } else {
                    (Phase::Collect { e, episode }, TickEvent::Progress)
                }
            }
            Phase::Train { held_out: Some(mut t), trainer } => {
                if t.step_batches(self.batches_per_tick) {
                    self.learner.finish_held_out_training(*t);
                    // Without an earlier policy the estimate trains two
                    // cross-fitted folds, one after the other.
                    let held_out = self.learner.start_held_out_training().map(Box::new);
                    (Phase::Train { held_out, trainer }, TickEvent::Progress)
                } else {
                    (Phase::Train { held_out: Some(t), trainer }, TickEvent::Progress)
                }
            }
            Phase::Train { held_out: None, mut trainer } => {
                let finished = trainer.as_mut().is_none_or(|t| t.step_batches(self.batches_per_tick));
                if finished {
                    self.learner.finish_training(trainer);
                    self.learner.update_disturbance();
                    self.current_tests.clear();
                    if self.learner.config.tests_per_iteration == 0 {
                        self.learner.end_iteration();
                        (Self::collect_phase(&mut self.scenario, &mut self.learner, 0), TickEvent::IterationDone)
                    } else {
                        (Phase::Test { j: 0, episode: self.learner.start_test(task, 0) }, TickEvent::PolicyUpdated)
                    }
                } else {
                    (Phase::Train { held_out: None, trainer }, TickEvent::Progress)
                }
            }
            Phase::Test { j, mut episode } => {
                let zero = Disturbance::zero(self.learner.action_dim);
                if episode.step(task, None, self.learner.policy.as_ref(), &zero) {
                    let tau = episode.finish(task);
                    self.learner.add_test(&tau);
                    self.current_tests.push(tau);
                    if j + 1 < self.learner.config.tests_per_iteration {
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
        let e =
            self.learner.dataset.trajectories.iter().filter(|t| t.header.iteration == self.learner.iteration()).count();
        self.learner.add_trajectory(tau, e);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::TaskKind;

    fn quick_config() -> MethodConfig {
        let defaults = TaskKind::Reaching.scenario().defaults;
        MethodConfig {
            iterations: 3,
            tests_per_iteration: 2,
            policy: PolicyConfig { epochs: 8, ..Default::default() },
            ..MethodConfig::for_task(&defaults)
        }
    }

    #[test]
    fn method_names_round_trip() {
        for m in Method::ALL {
            assert_eq!(Method::from_name(m.name()), Some(m));
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.name()));
        }
        assert_eq!(Method::from_name("DARTo"), Some(Method::DartAll));
    }

    #[test]
    fn same_seed_same_run() {
        for method in [Method::TawDi, Method::Dagger] {
            let a = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 9);
            let b = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 9);
            assert_eq!(a.iterations, b.iterations);
            assert_eq!(a.dataset, b.dataset);
            assert_eq!(a.policy, b.policy);
            let c = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 10);
            assert_ne!(a.dataset, c.dataset);
        }
    }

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
    fn records_are_complete_and_disturbance_follows_the_method() {
        let cfg = quick_config();
        for method in Method::ALL {
            let r = run(&mut TaskKind::Reaching.scenario(), method, &cfg, 1);
            assert_eq!(r.iterations.len(), cfg.iterations);
            for (k, it) in r.iterations.iter().enumerate() {
                assert_eq!(it.iteration, k);
                assert_eq!(it.collected_achievements.len(), cfg.episodes_per_iteration);
                assert_eq!(it.test_achievements.len(), cfg.tests_per_iteration);
                assert_eq!(it.policy_weights.len(), (k + 1) * cfg.episodes_per_iteration);
                if !method.injects_disturbance() {
                    assert_eq!(it.sigma_trace, 0.0);
                }
            }
            // Σ_0 = 0 for everyone; disturbance methods then estimate a Σ > 0.
            assert_eq!(r.iterations[0].sigma_trace, 0.0);
            if method.injects_disturbance() {
                assert!(r.iterations[1].sigma_trace > 0.0, "{}", method.name());
                // Executed − label is exactly the injected noise.
                let tau = r.dataset.trajectories.iter().find(|t| t.header.iteration == 1).unwrap();
                assert!(tau.executed.iter().zip(&tau.labels).any(|(x, l)| x != l));
            }
        }
    }

    #[test]
    fn sigma_estimate_names_round_trip_and_a_config_from_before_the_field_reads_as_in_sample() {
        for e in SigmaEstimate::ALL {
            assert_eq!(SigmaEstimate::from_name(e.name()), Some(e));
        }
        assert_eq!(SigmaEstimate::from_name("in_sample"), Some(SigmaEstimate::InSample));
        assert_eq!(SigmaEstimate::from_name("held out"), None);
        // Files without the field were written by code that estimated in sample.
        let old: MethodConfig = serde_json::from_str(r#"{"iterations": 3}"#).unwrap();
        assert_eq!(old.sigma_estimate, SigmaEstimate::InSample);
        assert_eq!(MethodConfig::default().sigma_estimate, SigmaEstimate::HeldOut);
        let fresh: MethodConfig =
            serde_json::from_str(&serde_json::to_string(&MethodConfig::default()).unwrap()).unwrap();
        assert_eq!(fresh, MethodConfig::default());
        let c: MethodConfig = serde_json::from_str(r#"{"sigma_estimate": "in_sample"}"#).unwrap();
        assert_eq!(c.sigma_estimate, SigmaEstimate::InSample);
        assert!(serde_json::from_str::<MethodConfig>(r#"{"sigma_estimate": "both"}"#).is_err());
    }

    #[test]
    fn held_out_and_in_sample_estimates_differ_from_the_first_iteration_on() {
        let held = quick_config();
        let inside = MethodConfig { sigma_estimate: SigmaEstimate::InSample, ..quick_config() };
        for method in [Method::TawDi, Method::DartAll, Method::DartStar] {
            let a = run(&mut TaskKind::Reaching.scenario(), method, &held, 3);
            let b = run(&mut TaskKind::Reaching.scenario(), method, &inside, 3);
            // Σ_1: the cross-fitted halves against π^0 on its own data;
            // Σ_2: π^0 (which never saw τ_1) against π^1 (trained on it).
            for k in 0..2 {
                let (ha, hb) = (a.iterations[k].next_sigma_trace, b.iterations[k].next_sigma_trace);
                assert!(ha > 0.0 && hb > 0.0 && ha != hb, "{method}, k = {k}: {ha} vs {hb}");
            }
            // The records say which estimate each Σ_{k+1} is.
            let held: Vec<bool> = a.iterations.iter().map(|it| it.next_sigma_held_out).collect();
            assert_eq!(held, [true, true, true], "{method}");
            assert!(b.iterations.iter().all(|it| !it.next_sigma_held_out), "{method}");
        }
        let bc = run(&mut TaskKind::Reaching.scenario(), Method::BcAll, &held, 3);
        assert!(bc.iterations.iter().all(|it| !it.next_sigma_held_out));
    }

    #[test]
    fn cross_fit_folds_are_alternate_contiguous_blocks_of_half_the_steps() {
        for len in [6, 7, 100, 600, 601] {
            let folds: Vec<usize> = (0..len).map(|t| cross_fit_fold(t, len)).collect();
            let switches = folds.windows(2).filter(|w| w[0] != w[1]).count();
            assert_eq!(switches, CROSS_FIT_BLOCKS - 1, "len {len}");
            assert_eq!(folds[0], 0);
            let in_0 = folds.iter().filter(|f| **f == 0).count();
            assert!(in_0.abs_diff(len - in_0) <= 2, "len {len}: {in_0} of {len} in fold 0");
        }
        // Too short for six blocks: still two folds, never a panic.
        assert_eq!((0..3).map(|t| cross_fit_fold(t, 3)).collect::<Vec<_>>(), [0, 1, 0]);
        assert_eq!(cross_fit_fold(0, 0), 0);
    }

    #[test]
    fn sigma_1_takes_each_states_residual_from_the_fold_policy_that_did_not_see_it() {
        let cfg = quick_config();
        let seed = 4;
        let r = run(&mut TaskKind::Reaching.scenario(), Method::DartAll, &cfg, seed);
        let first: Vec<&Trajectory> = r.dataset.trajectories.iter().filter(|t| t.header.iteration == 0).collect();
        // By hand: train on each fold's steps, predict the other fold's.
        let fold_policy = |f: usize| {
            let mut data = TrainingData::new(first[0].header.obs_dim, first[0].header.action_dim);
            for tau in &first {
                let n = tau.len();
                for t in (0..n).filter(|&t| cross_fit_fold(t, n) == f) {
                    data.obs.extend_from_slice(&tau.obs[t * data.obs_dim..(t + 1) * data.obs_dim]);
                    data.labels.extend_from_slice(&tau.labels[t * data.action_dim..(t + 1) * data.action_dim]);
                }
            }
            crate::policy::train(&cfg.policy, data, derive_seed(seed, "cross-fit", &[0, f as u64])).unwrap().0
        };
        let folds = [fold_policy(0), fold_policy(1)];
        let mut sigma = Matrix::zeros(first[0].header.action_dim);
        for tau in &first {
            let n = tau.len();
            let mut s_e = Matrix::zeros(sigma.dim);
            for t in 0..n {
                let other = &folds[1 - cross_fit_fold(t, n)];
                let pred = other.forward_batch(&tau.obs[t * other.obs_dim()..(t + 1) * other.obs_dim()], 1);
                let d: Vec<f64> = pred
                    .iter()
                    .zip(&tau.labels[t * sigma.dim..(t + 1) * sigma.dim])
                    .map(|(p, a)| (*p - *a) as f64)
                    .collect();
                s_e.add_outer(&d, 1.0 / n as f64);
            }
            for (s, v) in sigma.data.iter_mut().zip(&s_e.data) {
                *s += v / first.len() as f64;
            }
        }
        sigma.scale(cfg.disturbance_scale);
        let by_hand = Disturbance::new(sigma).capped(cfg.max_disturbance_trace).trace();
        let got = r.iterations[0].next_sigma_trace;
        assert!((got - by_hand).abs() <= 1e-9 * by_hand.max(1e-12), "{got} vs {by_hand}");
        // Not the cap (which any estimate would meet), and not π^0 on the
        // states it was trained on.
        assert!(cfg.max_disturbance_trace.is_none_or(|cap| by_hand < cap), "{by_hand} is at the cap");
        let inside = run(
            &mut TaskKind::Reaching.scenario(),
            Method::DartAll,
            &MethodConfig { sigma_estimate: SigmaEstimate::InSample, ..cfg.clone() },
            seed,
        );
        assert!(inside.iterations[0].next_sigma_trace < got, "{} vs {got}", inside.iterations[0].next_sigma_trace);
    }

    #[test]
    fn dart_star_cross_fits_the_first_iteration_anything_passed_in() {
        let cfg = MethodConfig { optimal_threshold: 0.0, ..quick_config() };
        let r = run(&mut TaskKind::Reaching.scenario(), Method::BcAll, &cfg, 8);
        let (od, ad) = (r.dataset.trajectories[0].header.obs_dim, r.dataset.trajectories[0].header.action_dim);
        let mut learner = Learner::new(Method::DartStar, cfg, 8, od, ad);
        for k in 0..2 {
            for (e, tau) in r.dataset.trajectories.iter().filter(|t| t.header.iteration == k).enumerate() {
                let mut tau = tau.clone();
                // Nothing passes the threshold in iteration 0; both do in 1.
                tau.footer.achievement = if k == 0 { -1.0 } else { 1.0 };
                learner.add_trajectory(tau, e);
            }
            assert!(learner.cross_fits(), "k = {k}");
            learner.update_policy();
            learner.update_disturbance();
            learner.end_iteration();
        }
        let [first, second] = [&learner.history()[0], &learner.history()[1]];
        assert!(first.next_sigma_trace == 0.0 && !first.next_sigma_held_out, "nothing had weight: Σ kept");
        assert!(second.next_sigma_trace > 0.0 && second.next_sigma_held_out, "cross-fitted on iteration 1");
        // With passing trajectories behind it, iteration 2 uses π^1.
        assert!(!learner.cross_fits());
    }

    #[test]
    fn a_session_trains_a_missing_held_out_policy_in_slices_with_the_same_bits() {
        for method in [Method::TawDi, Method::DartStar] {
            let mut whole = Session::new(TaskKind::Reaching.scenario(), method, quick_config(), 6);
            whole.batches_per_tick = 3;
            whole.run_to_end();
            // A policy loaded from a file after iteration 0: the session no
            // longer holds π^0 for iteration 1's held-out estimate.
            let mut s = Session::new(TaskKind::Reaching.scenario(), method, quick_config(), 6);
            s.batches_per_tick = 3;
            s.run_iteration();
            let loaded = s.learner().policy().cloned().expect("π^0 exists");
            s.install_policy(loaded).unwrap();
            let mut held_out_ticks = 0;
            while s.tick() != TickEvent::Finished {
                if matches!(s.phase, Phase::Train { held_out: Some(_), .. }) {
                    held_out_ticks += 1;
                }
            }
            assert!(held_out_ticks > 1, "{method}: π^0 trained again in {held_out_ticks} ticks");
            assert_eq!(whole.learner().history(), s.learner().history(), "{method}");
        }
    }

    #[test]
    fn a_resumed_learner_makes_the_held_out_estimate_the_uninterrupted_run_made() {
        let cfg = quick_config();
        let sc = TaskKind::Reaching.scenario();
        let (od, ad) = (sc.task.obs_dim(), sc.task.action_dim());
        for method in [Method::TawDi, Method::DartStar] {
            let r = run(&mut TaskKind::Reaching.scenario(), method, &cfg, 5);
            let k = 2;
            let dataset = Dataset {
                trajectories: r.dataset.trajectories.iter().filter(|t| t.header.iteration <= k).cloned().collect(),
            };
            let sigma_k = Disturbance::new(Matrix::from_rows(&r.iterations[k].sigma));
            let mut resumed =
                Learner::new(method, cfg.clone(), 5, od, ad).resume(r.iterations[..k].to_vec(), dataset, sigma_k);
            resumed.update_policy();
            resumed.update_disturbance();
            // π^{k−1} is trained again from iterations < k: the same bits.
            assert_eq!(resumed.disturbance().trace(), r.iterations[k].next_sigma_trace, "{method}");
        }
    }

    #[test]
    fn weighting_follows_the_method() {
        let cfg = quick_config();
        let taw = run(&mut TaskKind::Reaching.scenario(), Method::TawBc, &cfg, 2);
        let bc = run(&mut TaskKind::Reaching.scenario(), Method::BcAll, &cfg, 2);
        let star = run(&mut TaskKind::Reaching.scenario(), Method::BcStar, &cfg, 2);
        let last = |r: &RunRecord| r.iterations.last().unwrap().policy_weights.clone();
        assert!(last(&bc).iter().all(|w| *w == 1.0));
        // Episode 0 is the optimal demonstrator, episode 1 the sub-optimal one.
        let w = last(&taw);
        assert!(w[0] > 10.0 * w[1], "{w:?}");
        let s = last(&star);
        assert!(s.iter().all(|w| *w == 0.0 || *w == 1.0));
        assert_eq!(s[0], 1.0);
        assert_eq!(s[1], 0.0);
    }
}
