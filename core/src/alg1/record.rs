//! What a run of Alg. 1 records: one [`IterationRecord`] per iteration and
//! the whole [`RunRecord`].

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::Method;
use crate::dataset::{Dataset, Trajectory};
use crate::linalg::Matrix;
use crate::policy::Policy;
#[cfg(doc)]
use crate::task::Task;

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
    /// Whether Σ_{k+1} came from residuals on states no policy was trained
    /// on ([`SigmaEstimate::HeldOut`](super::SigmaEstimate::HeldOut)):
    /// false when there was no estimate, for the in-sample estimate, and
    /// for the methods without a disturbance. Written only when true; files
    /// from before the field read false.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub next_sigma_held_out: bool,
    /// `α Σ̂`, the estimate made after this iteration before any cap (the
    /// full matrix; `Σ_{k+1}` is it, capped if the configuration has a cap).
    /// Empty when there was no estimate (no disturbance, no policy, or no
    /// weight in the iteration: `Σ_k` was kept) and in older files.
    #[serde(default, skip_serializing_if = "Vec::is_empty", with = "crate::lossless")]
    pub next_sigma_raw: Vec<Vec<f64>>,
    /// The β of Eq. (distribution_optimality_variable) behind this
    /// iteration's weights (∞ for uniform weights; `None` for the threshold
    /// methods, which have none, and in older files).
    #[serde(default, skip_serializing_if = "Option::is_none", with = "crate::lossless")]
    pub beta: Option<f64>,
    /// This iteration's collected episodes, in collection order: who, `R`,
    /// the task's other measurements and the weight in this iteration's
    /// policy update.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub collected: Vec<CollectedEpisode>,
    /// The share of the policy update's total weight held by each
    /// demonstrator's trajectories (by name; NaN when nothing had weight).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty", with = "crate::lossless")]
    pub weight_shares: BTreeMap<String, f64>,
    /// Adam steps of this iteration's policy update (epochs × batches).
    #[serde(default)]
    pub optimizer_steps: usize,
    /// π^k's mean squared residual per action component on each
    /// demonstrator's states of every trajectory so far, on its training
    /// states and on its held-out states (`alg1/sigma.rs`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub residuals: BTreeMap<String, SplitResidual>,
}

/// One collected episode as an iteration's record keeps it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CollectedEpisode {
    /// The demonstrator's name.
    pub demonstrator: String,
    /// `R(τ)`.
    #[serde(with = "crate::lossless")]
    pub achievement: f64,
    /// `p(o=1|τ)` in this iteration's policy update (1/0 for the threshold
    /// methods, 1 for the uniform ones).
    #[serde(with = "crate::lossless")]
    pub weight: f64,
    /// The task's other measurements of the episode, by name (the
    /// excavation's deepest cut).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty", with = "crate::lossless")]
    pub metrics: BTreeMap<String, f64>,
}

/// A mean squared residual on the states a policy was trained on and on
/// those held out of every training.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SplitResidual {
    #[serde(with = "crate::lossless")]
    pub in_sample: f64,
    #[serde(with = "crate::lossless")]
    pub held_out: f64,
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
            next_sigma_raw: Vec::new(),
            beta: None,
            collected: Vec::new(),
            weight_shares: BTreeMap::new(),
            optimizer_steps: 0,
            residuals: BTreeMap::new(),
        }
    }

    /// `tr(α Σ̂)`, the raw estimate's trace, when there was one.
    pub fn next_sigma_raw_trace(&self) -> Option<f64> {
        trace_of_rows(&self.next_sigma_raw)
    }
}

/// The trace of a matrix stored as rows (`None` for no rows: no estimate).
pub(crate) fn trace_of_rows(rows: &[Vec<f64>]) -> Option<f64> {
    (!rows.is_empty()).then(|| rows.iter().enumerate().map(|(i, r)| r[i]).sum())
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
