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
    /// Whether Σ_{k+1} came from residuals of policies that did not see the
    /// states ([`SigmaEstimate::HeldOut`](super::SigmaEstimate::HeldOut) in effect: π^{k−1}'s, or where no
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
