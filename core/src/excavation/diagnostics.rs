//! Measurements of the task's properties that the paper's experiment
//! assumes: the demonstrators are imitable from the observation, they keep
//! working under injected disturbance, and they fall into two quality
//! classes. Used by the tests (`excavation/tests.rs`) and printed by
//! `cargo run --release -p tawdi --example excavation_diagnostics`.

use crate::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
use crate::dataset::Trajectory;
use crate::disturbance::Disturbance;
use crate::excavation::{Excavation, ExcavationParams, NUM_JOINTS, scenario_with};
use crate::linalg::Matrix;
use crate::policy::{PolicyConfig, TrainingData, train};
use crate::stats::{Summary, summarize};

/// One demonstration's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoOutcome {
    /// Moved soil `R` (kg).
    pub achievement: f64,
    /// Deepest cut `d_max` (m).
    pub deepest_cut: f64,
}

/// Demonstrations of demonstrator `which` (0 optimal, 1 sub-optimal) on
/// `seeds`, under `N(0, Σ)` (`Σ = 0` for clean ones), with their trajectories.
pub fn demonstrations(
    params: &ExcavationParams,
    which: usize,
    seeds: &[u64],
    sigma: &Matrix,
) -> Vec<(Trajectory, DemoOutcome)> {
    let mut sc = scenario_with(params.clone());
    let disturbance = Disturbance::new(sigma.clone());
    seeds
        .iter()
        .map(|&seed| {
            let tau = run_episode(
                EpisodeKind::Demonstration,
                sc.task.as_mut(),
                Some(sc.demonstrators[which].as_mut()),
                None,
                &disturbance,
                EpisodeSeeds::collection(seed, 0, which),
            );
            let ex = sc.task.as_any().downcast_ref::<Excavation>().expect("the excavation task");
            let outcome = DemoOutcome { achievement: tau.achievement(), deepest_cut: ex.max_depth() };
            (tau, outcome)
        })
        .collect()
}

/// An isotropic disturbance with `tr Σ = trace`.
pub fn isotropic_sigma(trace: f64) -> Matrix {
    Matrix::diagonal(&[trace / NUM_JOINTS as f64; NUM_JOINTS])
}

/// How well the default 64-64 policy imitates a demonstrator.
#[derive(Clone, Debug, PartialEq)]
pub struct ImitationFit {
    /// Mean squared action error on the training demonstrations.
    pub in_sample_mse: f64,
    /// Mean squared action error on the held-out demonstrations.
    pub held_out_mse: f64,
    /// Variance of the held-out labels (the MSE of predicting their mean).
    pub label_variance: f64,
}

fn mse(pred: &[f32], labels: &[f32]) -> f64 {
    let n = labels.len().max(1);
    pred.iter().zip(labels).map(|(p, a)| crate::math::sq((*p - *a) as f64)).sum::<f64>() / n as f64
}

fn stack(trajs: &[&Trajectory]) -> TrainingData {
    let mut data = TrainingData::new(trajs[0].header.obs_dim, trajs[0].header.action_dim);
    for t in trajs {
        data.obs.extend_from_slice(&t.obs);
        data.labels.extend_from_slice(&t.labels);
    }
    data
}

/// Fit a policy (`config`, plain BC) to the `train` trajectories and
/// measure its action error on them and on `held_out`.
pub fn imitation_fit(train_set: &[&Trajectory], held_out: &[&Trajectory], config: &PolicyConfig) -> ImitationFit {
    let data = stack(train_set);
    let test = stack(held_out);
    let (policy, _) = train(config, data.clone(), 0).expect("demonstrations are finite");
    let pred_train = policy.forward_batch(&data.obs, data.len());
    let pred_test = policy.forward_batch(&test.obs, test.len());
    let d = test.action_dim;
    let n = test.len().max(1);
    let mut label_variance = 0.0;
    for i in 0..d {
        let mean = (0..n).map(|r| test.labels[r * d + i] as f64).sum::<f64>() / n as f64;
        label_variance += (0..n).map(|r| crate::math::sq(test.labels[r * d + i] as f64 - mean)).sum::<f64>() / n as f64;
    }
    ImitationFit {
        in_sample_mse: mse(&pred_train, &data.labels),
        held_out_mse: mse(&pred_test, &test.labels),
        label_variance: label_variance / d as f64,
    }
}

/// `folds`-fold cross-validation of [`imitation_fit`] over `trajs`: fold
/// `f` holds out `trajs.len() / folds` consecutive trajectories and trains on
/// the rest (with 10 demonstrations and 5 folds: 8 to train, 2 held out, as
/// the single split, but every demonstration is held out once).
pub fn imitation_cross_validation(trajs: &[&Trajectory], folds: usize, config: &PolicyConfig) -> Vec<ImitationFit> {
    let folds = folds.clamp(1, trajs.len().max(1));
    let size = (trajs.len() / folds).max(1);
    (0..folds)
        .filter_map(|f| {
            let held: Vec<&Trajectory> = trajs.iter().skip(f * size).take(size).copied().collect();
            let train: Vec<&Trajectory> =
                trajs.iter().enumerate().filter(|(k, _)| k / size != f).map(|(_, t)| *t).collect();
            (!held.is_empty() && !train.is_empty()).then(|| imitation_fit(&train, &held, config))
        })
        .collect()
}

/// Summaries of achievement and deepest cut.
pub fn summarize_outcomes(outcomes: &[DemoOutcome]) -> (Summary, Summary) {
    let r: Vec<f64> = outcomes.iter().map(|o| o.achievement).collect();
    let d: Vec<f64> = outcomes.iter().map(|o| o.deepest_cut).collect();
    (summarize(&r), summarize(&d))
}
