//! Training of the policy: weighted behaviour cloning, Eq. (rw_dart_policy)
//! with the objective of Eq. (bc_objective), by mini-batch Adam.
//!
//! The samples ([`TrainingData`]), their whitening statistics, the forward
//! and backward passes ([`Trainer`]), Adam, and [`train`] to the end. What
//! can go wrong before the first step — unusable data or hyperparameters —
//! is a [`TrainingError`].

use rand::Rng;

use super::{Activation, Policy, PolicyConfig, activate, kernels};
use crate::rng::{TawdiRng, rng_from_seed};

/// Errors of training: the data or the hyperparameters are not usable.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrainingError {
    #[error("the training set is empty")]
    EmptyTrainingSet,
    #[error("training data has {got} values, expected a multiple of {dim}")]
    DimensionMismatch { dim: usize, got: usize },
    #[error("training data is not finite at sample {0}")]
    NonFiniteData(usize),
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
}

/// Training samples: observations, demonstrator labels and optional weights.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrainingData {
    pub obs_dim: usize,
    pub action_dim: usize,
    /// `(n, obs_dim)` row-major.
    pub obs: Vec<f32>,
    /// `(n, action_dim)` row-major: the labels `a^D`.
    pub labels: Vec<f32>,
    /// Per-sample weights `w_i`; `None` is plain (unweighted) BC.
    pub weights: Option<Vec<f32>>,
}

impl TrainingData {
    pub fn new(obs_dim: usize, action_dim: usize) -> Self {
        Self { obs_dim, action_dim, ..Default::default() }
    }

    pub fn len(&self) -> usize {
        self.obs.len().checked_div(self.obs_dim).unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn validate(&self) -> Result<(), TrainingError> {
        if self.obs_dim == 0 || !self.obs.len().is_multiple_of(self.obs_dim) {
            return Err(TrainingError::DimensionMismatch { dim: self.obs_dim, got: self.obs.len() });
        }
        let n = self.len();
        if self.labels.len() != n * self.action_dim {
            return Err(TrainingError::DimensionMismatch { dim: self.action_dim, got: self.labels.len() });
        }
        if let Some(w) = &self.weights
            && w.len() != n
        {
            return Err(TrainingError::DimensionMismatch { dim: 1, got: w.len() });
        }
        if n == 0 {
            return Err(TrainingError::EmptyTrainingSet);
        }
        for r in 0..n {
            let ok = self.obs[r * self.obs_dim..(r + 1) * self.obs_dim].iter().all(|v| v.is_finite())
                && self.labels[r * self.action_dim..(r + 1) * self.action_dim].iter().all(|v| v.is_finite())
                && self.weights.as_ref().is_none_or(|w| w[r].is_finite() && w[r] >= 0.0);
            if !ok {
                return Err(TrainingError::NonFiniteData(r));
            }
        }
        Ok(())
    }
}

/// Adam moments for one layer.
#[derive(Clone, Debug)]
struct AdamState {
    m_w: Vec<f32>,
    v_w: Vec<f32>,
    m_b: Vec<f32>,
    v_b: Vec<f32>,
}

/// Gradients of one layer (same layout as [`Dense`](super::Dense)).
#[derive(Clone, Debug)]
pub struct Gradients {
    pub w_t: Vec<Vec<f32>>,
    pub b: Vec<Vec<f32>>,
}

/// One Adam step on one batch of `rows` samples (their observations in the
/// trainer's first activations): [`Trainer::gradients`] then
/// [`Trainer::adam_step`], as one [`kernels::SimdWork`].
struct BatchStep<'a> {
    trainer: &'a mut Trainer,
    labels: &'a [f32],
    weights: Option<&'a [f32]>,
    rows: usize,
}

impl kernels::SimdWork for BatchStep<'_> {
    /// The batch loss.
    type Output = f64;
    #[inline(always)]
    fn run(self) -> f64 {
        let loss = self.trainer.gradients(self.labels, self.weights, self.rows);
        self.trainer.adam_step();
        loss
    }
}

/// Mini-batch Adam training of a [`Policy`], resumable between calls.
#[derive(Clone, Debug)]
pub struct Trainer {
    policy: Policy,
    /// The training data, its observations whitened by `policy`'s statistics.
    data: TrainingData,
    adam: Vec<AdamState>,
    /// β₁ᵗ and β₂ᵗ, kept as running products (portable, unlike `powi`).
    beta1_t: f32,
    beta2_t: f32,
    rng: TawdiRng,
    order: Vec<u32>,
    cursor: usize,
    epoch: usize,
    epoch_loss_sum: f64,
    epoch_losses: Vec<f64>,
    grads: Gradients,
    // Scratch: activations per layer (input included) and back-propagated errors.
    acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
    w_scratch: Vec<f32>,
    pad: Vec<f32>,
}

impl Trainer {
    /// Whitening statistics from `data`, a fresh network from `seed`.
    pub fn new(config: &PolicyConfig, mut data: TrainingData, seed: u64) -> Result<Self, TrainingError> {
        config.validate()?;
        data.validate()?;
        let mut policy = Policy::new(data.obs_dim, data.action_dim, config, crate::rng::derive_seed(seed, "init", &[]));
        let (mean, std) = whitening_stats(&data);
        policy.input_mean = mean;
        policy.input_std = std;
        // The observations are whitened once here, not per batch (the same
        // element-wise operation, so the same bits).
        let n = data.len();
        let mut whitened = Vec::new();
        policy.whiten(&data.obs, n, &mut whitened);
        data.obs = whitened;
        let adam = policy
            .layers
            .iter()
            .map(|l| AdamState {
                m_w: vec![0.0; l.w_t.len()],
                v_w: vec![0.0; l.w_t.len()],
                m_b: vec![0.0; l.b.len()],
                v_b: vec![0.0; l.b.len()],
            })
            .collect();
        let grads = Gradients {
            w_t: policy.layers.iter().map(|l| vec![0.0; l.w_t.len()]).collect(),
            b: policy.layers.iter().map(|l| vec![0.0; l.b.len()]).collect(),
        };
        // Activations per layer, the input first.
        let acts = vec![Vec::new(); policy.layers.len() + 1];
        let mut trainer = Self {
            policy,
            data,
            adam,
            beta1_t: 1.0,
            beta2_t: 1.0,
            rng: rng_from_seed(crate::rng::derive_seed(seed, "shuffle", &[])),
            order: (0..n as u32).collect(),
            cursor: 0,
            epoch: 0,
            epoch_loss_sum: 0.0,
            epoch_losses: Vec::new(),
            grads,
            acts,
            delta: Vec::new(),
            delta_prev: Vec::new(),
            w_scratch: Vec::new(),
            pad: Vec::new(),
        };
        trainer.shuffle();
        Ok(trainer)
    }

    fn shuffle(&mut self) {
        // Fisher–Yates with the seeded generator.
        for i in (1..self.order.len()).rev() {
            let j = self.rng.random_range(0..=i);
            self.order.swap(i, j);
        }
    }

    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    pub fn epoch(&self) -> usize {
        self.epoch
    }

    pub fn is_done(&self) -> bool {
        self.epoch >= self.policy.config.epochs
    }

    /// Mean weighted loss of each finished epoch (as seen during the epoch).
    pub fn epoch_losses(&self) -> &[f64] {
        &self.epoch_losses
    }

    /// Adam steps taken so far: one per mini-batch.
    pub fn steps_taken(&self) -> usize {
        self.epoch * self.batches_per_epoch() + self.cursor.div_ceil(self.policy.config.batch_size)
    }

    /// Number of mini-batches per epoch.
    pub fn batches_per_epoch(&self) -> usize {
        self.data.len().div_ceil(self.policy.config.batch_size)
    }

    /// Run up to `max_batches` Adam steps. Returns true when training is done.
    pub fn step_batches(&mut self, max_batches: usize) -> bool {
        let n = self.data.len();
        let bs = self.policy.config.batch_size;
        let mut done_batches = 0;
        let mut batch_lab = Vec::with_capacity(bs * self.data.action_dim);
        let mut batch_w = Vec::with_capacity(bs);
        while !self.is_done() && done_batches < max_batches {
            let end = (self.cursor + bs).min(n);
            // The batch's observations go straight into the first activations.
            let x0 = &mut self.acts[0];
            x0.clear();
            batch_lab.clear();
            batch_w.clear();
            for &idx in &self.order[self.cursor..end] {
                let i = idx as usize;
                let (od, ad) = (self.data.obs_dim, self.data.action_dim);
                x0.extend_from_slice(&self.data.obs[i * od..(i + 1) * od]);
                batch_lab.extend_from_slice(&self.data.labels[i * ad..(i + 1) * ad]);
                if let Some(w) = &self.data.weights {
                    batch_w.push(w[i]);
                }
            }
            let weights = if self.data.weights.is_some() { Some(&batch_w[..]) } else { None };
            let rows = end - self.cursor;
            let batch_loss = kernels::with_simd(BatchStep { trainer: self, labels: &batch_lab, weights, rows });
            self.epoch_loss_sum += batch_loss * rows as f64;
            self.cursor = end;
            done_batches += 1;
            if self.cursor >= n {
                self.epoch_losses.push(self.epoch_loss_sum / n as f64);
                self.epoch_loss_sum = 0.0;
                self.cursor = 0;
                self.epoch += 1;
                self.shuffle();
            }
        }
        self.is_done()
    }

    /// Forward and backward pass on one batch of `n` whitened observations,
    /// already in `self.acts[0]`; fills `self.grads`, returns
    /// the batch loss `(1/B) Σ_i w_i ‖π(s_i) − a_i‖²`. Inlined into
    /// [`kernels::with_simd`]'s wider code.
    #[inline(always)]
    fn gradients(&mut self, labels: &[f32], weights: Option<&[f32]>, n: usize) -> f64 {
        let policy = &self.policy;
        let num_layers = policy.layers.len();
        for l in 0..num_layers {
            let (before, after) = self.acts.split_at_mut(l + 1);
            policy.layers[l].forward(&before[l], n, &mut after[0], &mut self.pad);
            if l + 1 < num_layers {
                activate(policy.config.activation, &mut after[0]);
            }
        }
        // dL/dy = 2 w_i (y − a) / B.
        let od = policy.action_dim();
        let y = &self.acts[num_layers];
        let inv_b = 1.0 / n as f32;
        self.delta.clear();
        self.delta.resize(n * od, 0.0);
        let mut loss = 0.0f64;
        for r in 0..n {
            let mut e2 = 0.0f64;
            for o in 0..od {
                let e = y[r * od + o] - labels[r * od + o];
                e2 += (e as f64) * (e as f64);
                let g = 2.0 * e * inv_b;
                self.delta[r * od + o] = match weights {
                    Some(w) => w[r] * g,
                    None => g,
                };
            }
            loss += weights.map_or(1.0, |w| w[r] as f64) * e2;
        }
        loss /= n as f64;
        for l in (0..num_layers).rev() {
            let layer = &policy.layers[l];
            let (i_dim, o_dim) = (layer.in_dim, layer.out_dim);
            let x = &self.acts[l];
            let gw = &mut self.grads.w_t[l];
            let gb = &mut self.grads.b[l];
            gb.iter_mut().for_each(|v| *v = 0.0);
            // gb[o] = Σ_r delta[r][o] and gw[i][o] = Σ_r x[r][i]·delta[r][o],
            // both over the samples in ascending order.
            for dr in self.delta[..n * o_dim].chunks_exact(o_dim) {
                for (b, &d) in gb.iter_mut().zip(dr) {
                    *b += d;
                }
            }
            kernels::gemm(
                i_dim,
                o_dim,
                n,
                x,
                1,
                i_dim,
                &self.delta,
                o_dim,
                gw,
                o_dim,
                &mut self.pad,
                kernels::Start::Zero,
            );
            if l == 0 {
                break;
            }
            // delta_prev = (delta · W) ⊙ act'(x); W (out, in) = transpose of w_t.
            self.w_scratch.clear();
            self.w_scratch.resize(o_dim * i_dim, 0.0);
            for i in 0..i_dim {
                for o in 0..o_dim {
                    self.w_scratch[o * i_dim + i] = layer.w_t[i * o_dim + o];
                }
            }
            self.delta_prev.clear();
            self.delta_prev.resize(n * i_dim, 0.0);
            // delta_prev[r][i] = Σ_o delta[r][o]·W[o][i], outputs ascending.
            kernels::gemm(
                n,
                i_dim,
                o_dim,
                &self.delta,
                o_dim,
                1,
                &self.w_scratch,
                i_dim,
                &mut self.delta_prev,
                i_dim,
                &mut self.pad,
                kernels::Start::Zero,
            );
            for (dp, xr) in self.delta_prev.chunks_exact_mut(i_dim).zip(x.chunks_exact(i_dim)) {
                match policy.config.activation {
                    Activation::Tanh => dp.iter_mut().zip(xr).for_each(|(p, &h)| *p *= 1.0 - h * h),
                    Activation::Relu => dp.iter_mut().zip(xr).for_each(|(p, &h)| *p = if h > 0.0 { *p } else { 0.0 }),
                }
            }
            std::mem::swap(&mut self.delta, &mut self.delta_prev);
        }
        loss
    }

    #[inline(always)]
    fn adam_step(&mut self) {
        // This step's index: batches are taken in order, `batch_size` apart,
        // and `cursor` still points at the batch being applied.
        let per_epoch = self.batches_per_epoch();
        let t = self.epoch * per_epoch + self.cursor / self.policy.config.batch_size;
        let c = &self.policy.config;
        let (b1, b2, eps) = (c.adam_beta1, c.adam_beta2, c.adam_eps);
        let lr = c.step_size(t, c.epochs * per_epoch);
        self.beta1_t *= b1;
        self.beta2_t *= b2;
        let bc1 = 1.0 - self.beta1_t;
        let bc2 = 1.0 - self.beta2_t;
        for (l, layer) in self.policy.layers.iter_mut().enumerate() {
            let st = &mut self.adam[l];
            adam_update(&mut layer.w_t, &self.grads.w_t[l], &mut st.m_w, &mut st.v_w, b1, b2, eps, lr, bc1, bc2);
            adam_update(&mut layer.b, &self.grads.b[l], &mut st.m_b, &mut st.v_b, b1, b2, eps, lr, bc1, bc2);
        }
    }

    /// The policy and the per-epoch losses.
    pub fn finish(self) -> (Policy, Vec<f64>) {
        (self.policy, self.epoch_losses)
    }

    /// Gradients of the loss on the whole data set at the current parameters
    /// (for tests and diagnostics).
    pub fn full_gradients(&mut self) -> (f64, Gradients) {
        let d = self.data.clone();
        self.acts[0].clone_from(&d.obs);
        let loss = self.gradients(&d.labels, d.weights.as_deref(), d.len());
        (loss, self.grads.clone())
    }
}

#[inline(always)]
fn adam_update(
    theta: &mut [f32],
    g: &[f32],
    m: &mut [f32],
    v: &mut [f32],
    b1: f32,
    b2: f32,
    eps: f32,
    lr: f32,
    bc1: f32,
    bc2: f32,
) {
    let n = theta.len();
    let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
    for k in 0..n {
        m[k] = b1 * m[k] + (1.0 - b1) * g[k];
        v[k] = b2 * v[k] + (1.0 - b2) * g[k] * g[k];
        let m_hat = m[k] / bc1;
        let v_hat = v[k] / bc2;
        theta[k] -= lr * m_hat / (v_hat.sqrt() + eps);
    }
}

/// Per-dimension mean and standard deviation of the observations, weighted by
/// the sample weights when there are any (so that trajectories the objective
/// ignores do not stretch the input scale: with TAW weighting, the sub-optimal
/// demonstrations would otherwise dominate the spread the network sees). A
/// constant dimension (σ < 1e-6) gets σ = 1 so that whitening leaves it
/// centred. With weights of exactly 1 this equals the unweighted statistics
/// bit for bit.
fn whitening_stats(data: &TrainingData) -> (Vec<f32>, Vec<f32>) {
    let (n, d) = (data.len(), data.obs_dim);
    let w = |r: usize| data.weights.as_ref().map_or(1.0, |w| w[r] as f64);
    let total: f64 = (0..n).map(w).sum();
    if total.is_nan() || total <= 0.0 {
        return (vec![0.0; d], vec![1.0; d]);
    }
    let mut mean = vec![0.0f64; d];
    for r in 0..n {
        for j in 0..d {
            mean[j] += w(r) * data.obs[r * d + j] as f64;
        }
    }
    mean.iter_mut().for_each(|m| *m /= total);
    let mut var = vec![0.0f64; d];
    for r in 0..n {
        for j in 0..d {
            let e = data.obs[r * d + j] as f64 - mean[j];
            var[j] += w(r) * e * e;
        }
    }
    let std = var
        .iter()
        .map(|v| {
            let s = crate::math::sqrt(v / total);
            if s < 1e-6 { 1.0 } else { s as f32 }
        })
        .collect();
    (mean.iter().map(|m| *m as f32).collect(), std)
}

/// Train a policy to the end: Eq. (rw_dart_policy) solved by Adam.
pub fn train(config: &PolicyConfig, data: TrainingData, seed: u64) -> Result<(Policy, Vec<f64>), TrainingError> {
    let mut trainer = Trainer::new(config, data, seed)?;
    trainer.step_batches(usize::MAX);
    Ok(trainer.finish())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::tests::toy_data;

    /// Central finite differences of the loss agree with back-propagation.
    #[test]
    fn gradients_match_finite_differences() {
        for activation in [Activation::Tanh, Activation::Relu] {
            let config = PolicyConfig { hidden: vec![5, 4], activation, ..Default::default() };
            let data = toy_data(7, true, 3);
            let mut trainer = Trainer::new(&config, data.clone(), 11).unwrap();
            let (_, grads) = trainer.full_gradients();
            let base = trainer.policy().clone();
            let h = 1e-3f32;
            let mut checked = 0;
            for l in 0..base.layers.len() {
                for k in 0..base.layers[l].w_t.len() {
                    let mut plus = base.clone();
                    plus.layers[l].w_t[k] += h;
                    let mut minus = base.clone();
                    minus.layers[l].w_t[k] -= h;
                    let fd = (plus.loss(&data) - minus.loss(&data)) / (2.0 * h as f64);
                    let bp = grads.w_t[l][k] as f64;
                    assert!(
                        (fd - bp).abs() < 2e-3 + 2e-2 * bp.abs(),
                        "{activation:?} layer {l} w[{k}]: fd {fd} bp {bp}"
                    );
                    checked += 1;
                }
                for k in 0..base.layers[l].b.len() {
                    let mut plus = base.clone();
                    plus.layers[l].b[k] += h;
                    let mut minus = base.clone();
                    minus.layers[l].b[k] -= h;
                    let fd = (plus.loss(&data) - minus.loss(&data)) / (2.0 * h as f64);
                    let bp = grads.b[l][k] as f64;
                    assert!(
                        (fd - bp).abs() < 2e-3 + 2e-2 * bp.abs(),
                        "{activation:?} layer {l} b[{k}]: fd {fd} bp {bp}"
                    );
                }
            }
            assert!(checked > 30);
        }
    }

    #[test]
    fn training_reduces_loss() {
        let config = PolicyConfig { epochs: 60, batch_size: 32, ..Default::default() };
        let data = toy_data(400, false, 5);
        let init = Trainer::new(&config, data.clone(), 1).unwrap().policy().loss(&data);
        let (policy, losses) = train(&config, data.clone(), 1).unwrap();
        let fin = policy.loss(&data);
        assert_eq!(losses.len(), 60);
        assert!(fin < 0.05 * init, "loss {init} -> {fin}");
    }

    /// Weights of exactly 1.0 are plain BC, bit for bit.
    #[test]
    fn unit_weights_equal_unweighted_training() {
        let config = PolicyConfig { epochs: 5, batch_size: 16, ..Default::default() };
        let plain = toy_data(100, false, 8);
        let mut ones = plain.clone();
        ones.weights = Some(vec![1.0; 100]);
        let (a, la) = train(&config, plain, 2).unwrap();
        let (b, lb) = train(&config, ones, 2).unwrap();
        assert_eq!(a, b);
        assert_eq!(la, lb);
    }

    /// A zero weight removes a sample: training on (A ∪ B, w_B = 0) follows
    /// the same loss landscape as A alone.
    #[test]
    fn zero_weights_ignore_samples() {
        let config = PolicyConfig { epochs: 40, batch_size: 1000, ..Default::default() };
        let mut data = toy_data(50, false, 9);
        let clean = data.clone();
        // Corrupt labels on the second half and give them weight 0.
        let mut w = vec![1.0f32; 50];
        for r in 25..50 {
            data.labels[r * 2] = 100.0;
            w[r] = 0.0;
        }
        data.weights = Some(w.clone());
        let (policy, _) = train(&config, data, 4).unwrap();
        let mut first_half = clean.clone();
        first_half.weights = Some(w);
        assert!(policy.loss(&first_half) < 0.5, "loss {}", policy.loss(&first_half));
    }

    #[test]
    fn same_seed_same_policy() {
        let config = PolicyConfig { epochs: 3, ..Default::default() };
        let a = train(&config, toy_data(200, true, 1), 42).unwrap();
        let b = train(&config, toy_data(200, true, 1), 42).unwrap();
        let c = train(&config, toy_data(200, true, 1), 43).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.0, c.0);
    }

    #[test]
    fn sliced_training_equals_one_call() {
        let config = PolicyConfig { epochs: 4, batch_size: 30, ..Default::default() };
        let data = toy_data(100, true, 1);
        let (a, _) = train(&config, data.clone(), 3).unwrap();
        let mut t = Trainer::new(&config, data, 3).unwrap();
        while !t.step_batches(3) {}
        assert_eq!(a, t.finish().0);
    }

    #[test]
    fn the_step_size_falls_linearly_from_the_first_step_to_the_last() {
        let c = PolicyConfig { learning_rate: 0.01, final_learning_rate: Some(0.002), ..Default::default() };
        assert_eq!(c.step_size(0, 5), 0.01);
        assert!((c.step_size(1, 5) - 0.008).abs() < 1e-9);
        assert!((c.step_size(2, 5) - 0.006).abs() < 1e-9);
        assert_eq!(c.step_size(4, 5), 0.002);
        // Past the end (a resumed trainer cannot get there, but it is defined).
        assert_eq!(c.step_size(9, 5), 0.002);
        let constant = PolicyConfig { final_learning_rate: None, ..c.clone() };
        assert!((0..5).all(|t| constant.step_size(t, 5) == 0.01));
        // One step: the first step is also the last.
        assert_eq!(c.step_size(0, 1), 0.01);
    }

    /// The schedule reaches the trainer: a final step size equal to the
    /// first trains bit for bit like a constant one, a falling one does not.
    #[test]
    fn a_falling_step_size_changes_training_and_a_flat_one_does_not() {
        let flat = PolicyConfig { epochs: 6, batch_size: 16, final_learning_rate: None, ..Default::default() };
        let same = PolicyConfig { final_learning_rate: Some(flat.learning_rate), ..flat.clone() };
        let falling = PolicyConfig { final_learning_rate: Some(0.0), ..flat.clone() };
        let data = toy_data(100, false, 5);
        let (a, _) = train(&flat, data.clone(), 1).unwrap();
        let (b, _) = train(&same, data.clone(), 1).unwrap();
        let (c, _) = train(&falling, data, 1).unwrap();
        assert_eq!(a.layers, b.layers);
        assert_ne!(a.layers, c.layers);
    }

    #[test]
    fn bad_training_data_is_an_error() {
        let config = PolicyConfig::default();
        assert_eq!(Trainer::new(&config, TrainingData::new(3, 2), 0).err(), Some(TrainingError::EmptyTrainingSet));
        let mut d = toy_data(5, false, 1);
        d.obs[4] = f32::NAN;
        assert_eq!(Trainer::new(&config, d, 0).err(), Some(TrainingError::NonFiniteData(1)));
        let mut d = toy_data(5, false, 1);
        d.labels.pop();
        assert!(matches!(Trainer::new(&config, d, 0), Err(TrainingError::DimensionMismatch { .. })));
    }
}
