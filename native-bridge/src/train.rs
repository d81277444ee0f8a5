//! Alg. 1's updates from recorded episodes, with the core's own functions.
//!
//! The episodes of iterations `0..=k` (recorded by `tawdi record`) become the
//! learner's data set; the learner's history is rebuilt from them (Σ_i and the
//! achievements of each past iteration), and then exactly the simulator's
//! steps run: [`tawdi::alg1::Learner::update_policy`] (weights and
//! Eq. (rw_dart_policy)) and [`tawdi::alg1::Learner::update_disturbance`]
//! (Eq. (rw_dart_disturbance) via Eq. (loss_dart)), giving π^k and Σ_{k+1}.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tawdi::alg1::{IterationRecord, Learner, Method, MethodConfig};
use tawdi::dataset::Dataset;
use tawdi::linalg::Matrix;
use tawdi::{Disturbance, Policy};

/// The disturbance file written by `train` and read by `record`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SigmaFile {
    pub format: String,
    /// The iteration this Σ is for (`k + 1` after training on iteration k).
    pub iteration: usize,
    pub sigma: Vec<Vec<f64>>,
    pub trace: f64,
}

impl SigmaFile {
    pub const FORMAT: &'static str = "tawdi-sigma";

    pub fn new(iteration: usize, d: &Disturbance) -> Self {
        Self { format: Self::FORMAT.into(), iteration, sigma: d.sigma.rows(), trace: d.trace() }
    }

    pub fn disturbance(&self) -> Disturbance {
        Disturbance::new(Matrix::from_rows(&self.sigma))
    }
}

/// What training produced.
#[derive(Debug)]
pub struct TrainOutcome {
    pub iteration: usize,
    pub policy: Option<Policy>,
    /// Σ_{k+1} (capped).
    pub next_sigma: Disturbance,
    pub record: IterationRecord,
    pub num_trajectories: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("no complete episodes to train on")]
    Empty,
    #[error("episodes disagree on dimensions ({0})")]
    Dimensions(String),
}

/// Train π^k and estimate Σ_{k+1} from `dataset` (iterations 0..=k, k the
/// highest iteration present).
pub fn train_iteration(
    dataset: &Dataset,
    method: Method,
    config: &MethodConfig,
    seed: u64,
    max_sigma_trace: Option<f64>,
) -> Result<TrainOutcome, TrainError> {
    let first = dataset.trajectories.first().ok_or(TrainError::Empty)?;
    let (od, ad) = (first.header.obs_dim, first.header.action_dim);
    if let Some(t) = dataset.trajectories.iter().find(|t| t.header.obs_dim != od || t.header.action_dim != ad) {
        return Err(TrainError::Dimensions(format!("{}x{} vs {}x{}", od, ad, t.header.obs_dim, t.header.action_dim)));
    }
    let k = dataset.trajectories.iter().map(|t| t.header.iteration).max().unwrap_or(0);
    let mut learner = Learner::new(method, config.clone(), seed, od, ad);
    // Rebuild the history of iterations 0..k from the logs.
    for i in 0..k {
        let of_i: Vec<_> = dataset.trajectories.iter().filter(|t| t.header.iteration == i).collect();
        let sigma = of_i.first().map(|t| t.header.sigma_matrix()).unwrap_or_else(|| Matrix::zeros(ad));
        let mut record = IterationRecord::new(i, &sigma);
        record.collected_achievements = of_i.iter().map(|t| t.achievement()).collect();
        learner.history.push(record);
    }
    learner.dataset = dataset.clone();
    // Σ_k in force for iteration k (recorded in its episodes' headers).
    if let Some(t) = dataset.trajectories.iter().find(|t| t.header.iteration == k) {
        learner.disturbance = Disturbance::new(t.header.sigma_matrix());
    }
    learner.update_policy();
    learner.update_disturbance();
    let next_sigma = learner.disturbance.clone().capped(max_sigma_trace);
    learner.disturbance = next_sigma.clone();
    learner.end_iteration();
    let record = learner.history.last().cloned().expect("an iteration was closed");
    Ok(TrainOutcome { iteration: k, policy: learner.policy, next_sigma, num_trajectories: dataset.len(), record })
}

/// Write `policy.safetensors`, `sigma.json` and `train.json` into `out`.
pub fn write_outputs(out: &Path, outcome: &TrainOutcome) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    if let Some(p) = &outcome.policy {
        std::fs::write(out.join("policy.safetensors"), p.to_safetensors())?;
    }
    let sigma = SigmaFile::new(outcome.iteration + 1, &outcome.next_sigma);
    std::fs::write(out.join("sigma.json"), serde_json::to_string_pretty(&sigma).unwrap_or_default())?;
    std::fs::write(out.join("train.json"), serde_json::to_string_pretty(&outcome.record).unwrap_or_default())?;
    Ok(())
}
