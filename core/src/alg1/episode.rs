//! One episode, step by step: a demonstration under `N(0, Σ_k)`, a
//! learner-driven episode labelled by the demonstrator (DAgger), or a test.

use crate::dataset::{EpisodeHeader, Rollout, Trajectory};
use crate::disturbance::Disturbance;
use crate::linalg::Matrix;
use crate::policy::Policy;
use crate::rng::{TawdiRng, derive_seed, rng_from_seed};
use crate::task::{Demonstrator, Task};

/// Who acts in an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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
        let mut obs = vec![0.0; task.info().obs_dim];
        task.observe(&mut obs);
        let name = match demonstrator {
            Some(d) => {
                d.reset(seeds.demonstrator, &obs);
                d.name().to_string()
            }
            None => "policy".to_string(),
        };
        let rollout = if kind == EpisodeKind::Demonstration { Rollout::Demonstrator } else { Rollout::Learner };
        let mut header =
            EpisodeHeader::new(task.info().name, &name, rollout, task.info().obs_dim, task.info().action_dim);
        header.seed = seeds.task;
        header.sigma = sigma.rows();
        let ad = task.info().action_dim;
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
