//! The policy `π_θ(s)`: a deterministic multilayer perceptron trained by
//! weighted behaviour cloning.
//!
//! Implements Eq. (rw_dart_policy) with the squared-error objective of
//! Eq. (bc_objective): the parameters `θ` minimise
//!
//! ```text
//! L(θ) = (1/B) Σ_i w_i ‖π_θ(s_i) − a_i^D‖²      over mini-batches of size B
//! ```
//!
//! where `s_i` is an observation (`obs`), `a_i^D` the demonstrator's label
//! (`labels`) and `w_i` the weight of the trajectory the sample came from
//! (`weights`, from [`crate::weighting`]). The expectation over
//! `p(τ, o=1 | π_{θ^D}, ψ_i)` is the weighted sum; the sum over `i = 1..k`
//! is training on all data collected so far.
//!
//! Shapes: a batch of observations is `(B, obs_dim)` row-major; layer `l`
//! computes `h_{l+1} = act(h_l · W_lᵀ + b_l)` with `W_l` of shape
//! `(out, in)` (PyTorch's `nn.Linear` convention in files; stored transposed
//! in memory so that the inner loops run over contiguous outputs). The last
//! layer is linear. Inputs are whitened, `(s − μ) / σ`, with the statistics of
//! the training data, stored with the policy.
//!
//! Defaults follow DART's reference implementation (Laskey et al. 2017): tanh
//! activations, two hidden layers of 64, Adam with learning rate 0.01,
//! 100 epochs, batch 128.
//!
//! Training is sliceable ([`Trainer::step_batches`]) so that a browser can
//! train inside its frame budget; [`train`] runs it to the end.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::rng::{TawdiRng, rng_from_seed};

/// Hidden-layer activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Tanh,
    Relu,
}

/// Architecture and training hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PolicyConfig {
    /// Hidden layer widths. Default `[64, 64]` (the paper, Sec. V-A).
    pub hidden: Vec<usize>,
    /// Default tanh (DART's reference).
    pub activation: Activation,
    /// Passes over the training set. Default 100 (DART's reference).
    pub epochs: usize,
    /// Mini-batch size B. Default 128 (DART's reference).
    pub batch_size: usize,
    /// Adam step size. Default 0.01 (DART's reference).
    pub learning_rate: f32,
    /// Adam β₁, β₂, ε (Kingma & Ba defaults).
    pub adam_beta1: f32,
    pub adam_beta2: f32,
    pub adam_eps: f32,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            activation: Activation::Tanh,
            epochs: 100,
            batch_size: 128,
            learning_rate: 0.01,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
        }
    }
}

impl PolicyConfig {
    /// Usable hyperparameters: a positive batch size, a finite positive
    /// step size, Adam's `β₁, β₂ ∈ [0, 1)` and `ε > 0` finite, hidden layers
    /// of at least one unit. Checked before training and when a policy file
    /// is loaded (its config must save again as it was read).
    pub fn validate(&self) -> Result<(), PolicyError> {
        let lr = self.learning_rate;
        if self.batch_size == 0 || !lr.is_finite() || lr <= 0.0 {
            return Err(PolicyError::InvalidConfig("batch_size and learning_rate must be positive".into()));
        }
        let beta = |b: f32| b.is_finite() && (0.0..1.0).contains(&b);
        if !beta(self.adam_beta1) || !beta(self.adam_beta2) || !self.adam_eps.is_finite() || self.adam_eps <= 0.0 {
            return Err(PolicyError::InvalidConfig("Adam needs β₁, β₂ in [0, 1) and a positive finite ε".into()));
        }
        if self.hidden.contains(&0) {
            return Err(PolicyError::InvalidConfig("hidden layers must have at least one unit".into()));
        }
        Ok(())
    }
}

/// Errors of training, loading and saving policies.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PolicyError {
    #[error("the training set is empty")]
    EmptyTrainingSet,
    #[error("training data has {got} values, expected a multiple of {dim}")]
    DimensionMismatch { dim: usize, got: usize },
    #[error("training data is not finite at sample {0}")]
    NonFiniteData(usize),
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
    #[error("policy file is truncated ({0})")]
    Truncated(&'static str),
    #[error("policy file header is invalid: {0}")]
    InvalidHeader(String),
    #[error("policy file is not a tawdi policy: {0}")]
    NotAPolicy(String),
    #[error("tensor `{0}` is missing")]
    MissingTensor(String),
    #[error("tensor `{name}` has shape {got:?}, expected {expected:?}")]
    ShapeMismatch { name: String, expected: Vec<usize>, got: Vec<usize> },
    #[error("tensor `{0}` has an unsupported dtype (only F32 is read)")]
    UnsupportedDtype(String),
    #[error("tensor `{0}` holds non-finite values")]
    NonFiniteTensor(String),
}

/// One affine layer, weights stored transposed: `w_t[i * out + o] = W[o][i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Dense {
    pub in_dim: usize,
    pub out_dim: usize,
    pub w_t: Vec<f32>,
    pub b: Vec<f32>,
}

impl Dense {
    fn init(in_dim: usize, out_dim: usize, rng: &mut TawdiRng) -> Self {
        // PyTorch nn.Linear default: U(−1/√in, 1/√in) for weights and biases.
        let bound = 1.0 / (in_dim as f64).sqrt();
        let mut u = || (crate::rng::symmetric_uniform(rng, bound)) as f32;
        let w_t = (0..in_dim * out_dim).map(|_| u()).collect();
        let b = (0..out_dim).map(|_| u()).collect();
        Self { in_dim, out_dim, w_t, b }
    }

    /// `y = x · Wᵀ + b` for a batch `x` of shape `(n, in)`: for every output,
    /// `y[r][o] = (…((b[o] + x[r][0]·W[o][0]) + x[r][1]·W[o][1]) + …)`, the
    /// inputs summed in ascending order (see [`kernels`]).
    fn forward(&self, x: &[f32], n: usize, y: &mut Vec<f32>, pad: &mut Vec<f32>) {
        let (i_dim, o_dim) = (self.in_dim, self.out_dim);
        y.clear();
        y.reserve(n * o_dim);
        for _ in 0..n {
            y.extend_from_slice(&self.b);
        }
        kernels::gemm_acc(n, o_dim, i_dim, x, i_dim, 1, &self.w_t, o_dim, y, o_dim, pad);
    }
}

/// A trained (or initialised) policy: the network and its input whitening.
#[derive(Clone, Debug, PartialEq)]
pub struct Policy {
    pub config: PolicyConfig,
    pub layers: Vec<Dense>,
    /// Whitening: `ŝ = (s − input_mean) / input_std`.
    pub input_mean: Vec<f32>,
    pub input_std: Vec<f32>,
}

impl Policy {
    /// A randomly initialised network with identity whitening.
    pub fn new(obs_dim: usize, action_dim: usize, config: &PolicyConfig, seed: u64) -> Self {
        let mut rng = rng_from_seed(seed);
        let mut sizes = vec![obs_dim];
        sizes.extend(&config.hidden);
        sizes.push(action_dim);
        let layers = sizes.windows(2).map(|w| Dense::init(w[0], w[1], &mut rng)).collect();
        Self { config: config.clone(), layers, input_mean: vec![0.0; obs_dim], input_std: vec![1.0; obs_dim] }
    }

    pub fn obs_dim(&self) -> usize {
        self.layers[0].in_dim
    }

    pub fn action_dim(&self) -> usize {
        self.layers.last().map(|l| l.out_dim).unwrap_or(0)
    }

    pub fn num_parameters(&self) -> usize {
        self.layers.iter().map(|l| l.w_t.len() + l.b.len()).sum()
    }

    fn whiten(&self, obs: &[f32], n: usize, out: &mut Vec<f32>) {
        let d = self.obs_dim();
        out.clear();
        out.extend_from_slice(&obs[..n * d]);
        for row in out.chunks_exact_mut(d) {
            for ((v, &m), &s) in row.iter_mut().zip(&self.input_mean).zip(&self.input_std) {
                *v = (*v - m) / s;
            }
        }
    }

    /// `π_θ(s)` for a batch of `n` observations (row-major `(n, obs_dim)`).
    pub fn forward_batch(&self, obs: &[f32], n: usize) -> Vec<f32> {
        let mut a = Vec::new();
        let mut b = Vec::new();
        let mut pad = Vec::new();
        self.whiten(obs, n, &mut a);
        let last = self.layers.len() - 1;
        for (l, layer) in self.layers.iter().enumerate() {
            layer.forward(&a, n, &mut b, &mut pad);
            if l < last {
                activate(self.config.activation, &mut b);
            }
            std::mem::swap(&mut a, &mut b);
        }
        a
    }

    /// `a = π_θ(s)` for one observation.
    pub fn act(&self, obs: &[f32], action: &mut [f32]) {
        let out = self.forward_batch(obs, 1);
        action.copy_from_slice(&out);
    }

    /// Weighted squared error `Σ_i w_i ‖π(s_i) − a_i‖² / n` over a data set.
    pub fn loss(&self, data: &TrainingData) -> f64 {
        let n = data.len();
        if n == 0 {
            return 0.0;
        }
        let y = self.forward_batch(&data.obs, n);
        let od = data.action_dim;
        let mut total = 0.0f64;
        for r in 0..n {
            let w = data.weights.as_ref().map_or(1.0, |w| w[r]) as f64;
            let mut e2 = 0.0f64;
            for o in 0..od {
                let e = (y[r * od + o] - data.labels[r * od + o]) as f64;
                e2 += e * e;
            }
            total += w * e2;
        }
        total / n as f64
    }
}

fn activate(act: Activation, x: &mut [f32]) {
    match act {
        Activation::Tanh => x.iter_mut().for_each(|v| *v = crate::math::tanh_fast(*v)),
        // `max(v, 0)` as a select: the same value for every input (NaN → 0)
        // except that −0 gives +0 on every target (`f32::max` leaves the
        // sign of a zero to the platform), and it vectorises on SSE2 and
        // simd128 (whose `max` propagates NaN, unlike `f32::max`).
        Activation::Relu => x.iter_mut().for_each(|v| *v = if *v > 0.0 { *v } else { 0.0 }),
    }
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

    fn validate(&self) -> Result<(), PolicyError> {
        if self.obs_dim == 0 || !self.obs.len().is_multiple_of(self.obs_dim) {
            return Err(PolicyError::DimensionMismatch { dim: self.obs_dim, got: self.obs.len() });
        }
        let n = self.len();
        if self.labels.len() != n * self.action_dim {
            return Err(PolicyError::DimensionMismatch { dim: self.action_dim, got: self.labels.len() });
        }
        if let Some(w) = &self.weights
            && w.len() != n
        {
            return Err(PolicyError::DimensionMismatch { dim: 1, got: w.len() });
        }
        if n == 0 {
            return Err(PolicyError::EmptyTrainingSet);
        }
        for r in 0..n {
            let ok = self.obs[r * self.obs_dim..(r + 1) * self.obs_dim].iter().all(|v| v.is_finite())
                && self.labels[r * self.action_dim..(r + 1) * self.action_dim].iter().all(|v| v.is_finite())
                && self.weights.as_ref().is_none_or(|w| w[r].is_finite() && w[r] >= 0.0);
            if !ok {
                return Err(PolicyError::NonFiniteData(r));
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

/// Gradients of one layer (same layout as [`Dense`]).
#[derive(Clone, Debug)]
pub struct Gradients {
    pub w_t: Vec<Vec<f32>>,
    pub b: Vec<Vec<f32>>,
}

/// Mini-batch Adam training of a [`Policy`], resumable between calls.
#[derive(Clone, Debug)]
pub struct Trainer {
    policy: Policy,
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
    pub fn new(config: &PolicyConfig, data: TrainingData, seed: u64) -> Result<Self, PolicyError> {
        config.validate()?;
        data.validate()?;
        let mut policy = Policy::new(data.obs_dim, data.action_dim, config, crate::rng::derive_seed(seed, "init", &[]));
        let (mean, std) = whitening_stats(&data);
        policy.input_mean = mean;
        policy.input_std = std;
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
        let n = data.len();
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
            acts: Vec::new(),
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

    /// Number of mini-batches per epoch.
    pub fn batches_per_epoch(&self) -> usize {
        self.data.len().div_ceil(self.policy.config.batch_size)
    }

    /// Run up to `max_batches` Adam steps. Returns true when training is done.
    pub fn step_batches(&mut self, max_batches: usize) -> bool {
        let n = self.data.len();
        let bs = self.policy.config.batch_size;
        let mut done_batches = 0;
        let mut batch_obs = Vec::with_capacity(bs * self.data.obs_dim);
        let mut batch_lab = Vec::with_capacity(bs * self.data.action_dim);
        let mut batch_w = Vec::with_capacity(bs);
        while !self.is_done() && done_batches < max_batches {
            let end = (self.cursor + bs).min(n);
            batch_obs.clear();
            batch_lab.clear();
            batch_w.clear();
            for &idx in &self.order[self.cursor..end] {
                let i = idx as usize;
                let (od, ad) = (self.data.obs_dim, self.data.action_dim);
                batch_obs.extend_from_slice(&self.data.obs[i * od..(i + 1) * od]);
                batch_lab.extend_from_slice(&self.data.labels[i * ad..(i + 1) * ad]);
                if let Some(w) = &self.data.weights {
                    batch_w.push(w[i]);
                }
            }
            let weights = if self.data.weights.is_some() { Some(&batch_w[..]) } else { None };
            let batch_loss = self.gradients(&batch_obs, &batch_lab, weights, end - self.cursor);
            self.epoch_loss_sum += batch_loss * (end - self.cursor) as f64;
            self.adam_step();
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

    /// Forward and backward pass on one batch; fills `self.grads`, returns
    /// the batch loss `(1/B) Σ_i w_i ‖π(s_i) − a_i‖²`.
    fn gradients(&mut self, obs: &[f32], labels: &[f32], weights: Option<&[f32]>, n: usize) -> f64 {
        let policy = &self.policy;
        let num_layers = policy.layers.len();
        self.acts.resize_with(num_layers + 1, Vec::new);
        policy.whiten(obs, n, &mut self.acts[0]);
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
            gw.iter_mut().for_each(|v| *v = 0.0);
            gb.iter_mut().for_each(|v| *v = 0.0);
            // gb[o] = Σ_r delta[r][o] and gw[i][o] = Σ_r x[r][i]·delta[r][o],
            // both over the samples in ascending order.
            for dr in self.delta[..n * o_dim].chunks_exact(o_dim) {
                for (b, &d) in gb.iter_mut().zip(dr) {
                    *b += d;
                }
            }
            kernels::gemm_acc(i_dim, o_dim, n, x, 1, i_dim, &self.delta, o_dim, gw, o_dim, &mut self.pad);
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
            kernels::gemm_acc(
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

    fn adam_step(&mut self) {
        let c = &self.policy.config;
        let (b1, b2, eps, lr) = (c.adam_beta1, c.adam_beta2, c.adam_eps, c.learning_rate);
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
        let loss = self.gradients(&d.obs, &d.labels, d.weights.as_deref(), d.len());
        (loss, self.grads.clone())
    }
}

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

/// The matrix products of the forward and backward passes.
///
/// One kernel, `C += A·B`, serves all three products (`y = x·Wᵀ + b`, the
/// weight gradients `xᵀ·δ` and the back-propagated errors `δ·W`). It is
/// register-blocked (tiles of `R` rows × [`NR`] columns kept in
/// accumulators that the compiler maps to SIMD registers: SSE2 on the portable
/// x86-64 target, simd128 on wasm32, and AVX2 or AVX-512F in the variants
/// chosen at run time by CPU feature detection, [`kernels::Kernel`]) but every
/// element `C[i][j]` is still the plain left-to-right sum
/// `(…((C[i][j] + A[i][0]·B[0][j]) + A[i][1]·B[1][j]) + …)` over `p`
/// ascending, with separate multiplications and additions (Rust never
/// contracts them into FMA). The result is therefore bit for bit that of the
/// naive triple loop, whatever the tile sizes and whatever SIMD width the
/// target has: native and wasm32 give the same numbers.
pub mod kernels {
    /// Rows of a register tile of the portable kernel.
    pub const MR: usize = 2;
    /// Columns of a register tile (a multiple of 4, the SIMD width of SSE2
    /// and simd128).
    pub const NR: usize = 16;

    /// The compiled variants of the kernel. Every variant computes every
    /// element in the same order (module docs), so all give the same bits;
    /// they differ in SIMD width and in the tile height that the wider
    /// registers allow.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Kernel {
        /// The target's baseline (SSE2 on x86-64, simd128 or scalar on wasm32),
        /// 2 × 16 tiles.
        Portable,
        /// x86-64 with AVX2 (no FMA), 4 × 16 tiles.
        Avx2,
        /// x86-64 with AVX-512F (no FMA), 8 × 16 tiles.
        Avx512,
    }

    impl Kernel {
        /// Every variant, portable first.
        pub const ALL: [Kernel; 3] = [Kernel::Portable, Kernel::Avx2, Kernel::Avx512];

        /// Whether this CPU can run the variant (CPU feature detection,
        /// `cpuid`, on x86-64; only the portable one elsewhere).
        pub fn available(self) -> bool {
            match self {
                Kernel::Portable => true,
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
                #[cfg(not(target_arch = "x86_64"))]
                _ => false,
            }
        }

        /// The fastest variant this CPU runs (detected once).
        pub fn best() -> Kernel {
            static BEST: std::sync::OnceLock<Kernel> = std::sync::OnceLock::new();
            *BEST.get_or_init(|| Kernel::ALL.into_iter().rev().find(|k| k.available()).unwrap_or(Kernel::Portable))
        }

        /// The variant in use on this thread: [`Kernel::best`] unless
        /// [`with_kernel`] chose another.
        pub fn current() -> Kernel {
            CHOSEN.with(|c| c.get()).unwrap_or_else(Kernel::best)
        }

        pub fn name(self) -> &'static str {
            match self {
                Kernel::Portable => "portable",
                Kernel::Avx2 => "avx2",
                Kernel::Avx512 => "avx512f",
            }
        }
    }

    std::thread_local! {
        static CHOSEN: std::cell::Cell<Option<Kernel>> = const { std::cell::Cell::new(None) };
    }

    /// Run `f` with every product on this thread computed by `kernel` (for
    /// the bit-identity tests and the benchmark); an unavailable variant
    /// falls back to the portable one.
    pub fn with_kernel<T>(kernel: Kernel, f: impl FnOnce() -> T) -> T {
        let previous = CHOSEN.with(|c| c.replace(Some(kernel)));
        let out = f();
        CHOSEN.with(|c| c.set(previous));
        out
    }

    /// `c[i·ldc + j] += Σ_{p<k} a[i·ars + p·acs] · b[p·ldb + j]` for
    /// `i < m`, `j < n`, `p` ascending. `A` is read through strides so that
    /// both `x` and `xᵀ` are views of the same buffer. `pad` is scratch for
    /// a column panel narrower than a tile. Computed by [`Kernel::current`].
    #[allow(clippy::too_many_arguments)]
    pub fn gemm_acc(
        m: usize,
        n: usize,
        k: usize,
        a: &[f32],
        ars: usize,
        acs: usize,
        b: &[f32],
        ldb: usize,
        c: &mut [f32],
        ldc: usize,
        pad: &mut Vec<f32>,
    ) {
        match Kernel::current() {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 if Kernel::Avx512.available() => x86::avx512(m, n, k, a, ars, acs, b, ldb, c, ldc, pad),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 if Kernel::Avx2.available() => x86::avx2(m, n, k, a, ars, acs, b, ldb, c, ldc, pad),
            _ => gemm_generic::<MR>(m, n, k, a, ars, acs, b, ldb, c, ldc, pad),
        }
    }

    /// The variants for x86-64 CPU features: the same generic kernel,
    /// compiled with AVX2 or AVX-512F enabled (never FMA, so that the
    /// multiplications and additions stay separate and round as the portable
    /// build's do).
    #[cfg(target_arch = "x86_64")]
    #[allow(unsafe_code)]
    mod x86 {
        /// `$name`: the generic kernel with `$rows`-row tiles, compiled with
        /// `$feature` enabled (`$imp`), called after checking the CPU has it.
        macro_rules! variant {
            ($name:ident, $imp:ident, $feature:tt, $rows:literal) => {
                #[target_feature(enable = $feature)]
                #[allow(clippy::too_many_arguments)]
                fn $imp(
                    m: usize,
                    n: usize,
                    k: usize,
                    a: &[f32],
                    ars: usize,
                    acs: usize,
                    b: &[f32],
                    ldb: usize,
                    c: &mut [f32],
                    ldc: usize,
                    pad: &mut Vec<f32>,
                ) {
                    super::gemm_generic::<$rows>(m, n, k, a, ars, acs, b, ldb, c, ldc, pad)
                }

                #[allow(clippy::too_many_arguments)]
                pub fn $name(
                    m: usize,
                    n: usize,
                    k: usize,
                    a: &[f32],
                    ars: usize,
                    acs: usize,
                    b: &[f32],
                    ldb: usize,
                    c: &mut [f32],
                    ldc: usize,
                    pad: &mut Vec<f32>,
                ) {
                    assert!(std::arch::is_x86_feature_detected!($feature));
                    // SAFETY: the only precondition of calling a function
                    // compiled with `target_feature(enable = $feature)` is that
                    // the CPU has that feature, checked on the line above. The
                    // body is safe Rust.
                    unsafe { $imp(m, n, k, a, ars, acs, b, ldb, c, ldc, pad) }
                }
            };
        }

        variant!(avx2, avx2_impl, "avx2", 4);
        variant!(avx512, avx512_impl, "avx512f", 8);
    }

    /// The kernel with tiles of `R` rows × [`NR`] columns.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn gemm_generic<const R: usize>(
        m: usize,
        n: usize,
        k: usize,
        a: &[f32],
        ars: usize,
        acs: usize,
        b: &[f32],
        ldb: usize,
        c: &mut [f32],
        ldc: usize,
        pad: &mut Vec<f32>,
    ) {
        if m == 0 || n == 0 || k == 0 {
            return;
        }
        let mut j0 = 0;
        while j0 < n {
            let nb = (n - j0).min(NR);
            if nb == NR {
                panel::<R, NR>(m, k, a, ars, acs, &b[j0..], ldb, &mut c[j0..], ldc, nb);
            } else {
                // Copy the narrow panel into a zero-padded one of width 4 or
                // NR; the padding columns are computed and thrown away.
                let w = if nb <= 4 { 4 } else { NR };
                pad.clear();
                pad.resize(k * w, 0.0);
                for p in 0..k {
                    pad[p * w..p * w + nb].copy_from_slice(&b[p * ldb + j0..p * ldb + j0 + nb]);
                }
                if w == 4 {
                    panel::<R, 4>(m, k, a, ars, acs, pad, 4, &mut c[j0..], ldc, nb);
                } else {
                    panel::<R, NR>(m, k, a, ars, acs, pad, NR, &mut c[j0..], ldc, nb);
                }
            }
            j0 += nb;
        }
    }

    /// All rows of one column panel of width `W` (of which `nb` are real),
    /// in tiles of `R` rows, then single rows.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn panel<const R: usize, const W: usize>(
        m: usize,
        k: usize,
        a: &[f32],
        ars: usize,
        acs: usize,
        b: &[f32],
        ldb: usize,
        c: &mut [f32],
        ldc: usize,
        nb: usize,
    ) {
        let mut i0 = 0;
        while i0 + R <= m {
            tile::<R, W>(k, &a[i0 * ars..], ars, acs, b, ldb, &mut c[i0 * ldc..], ldc, nb);
            i0 += R;
        }
        while i0 < m {
            tile::<1, W>(k, &a[i0 * ars..], ars, acs, b, ldb, &mut c[i0 * ldc..], ldc, nb);
            i0 += 1;
        }
    }
    /// One `R × W` tile: accumulators loaded from `c`, `k` rank-1 updates,
    /// stored back (only the first `nb` columns).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn tile<const R: usize, const W: usize>(
        k: usize,
        a: &[f32],
        ars: usize,
        acs: usize,
        b: &[f32],
        ldb: usize,
        c: &mut [f32],
        ldc: usize,
        nb: usize,
    ) {
        let mut acc = [[0.0f32; W]; R];
        for r in 0..R {
            acc[r][..nb].copy_from_slice(&c[r * ldc..r * ldc + nb]);
        }
        // The last element any (r, p) reads; checked once so that the loop
        // below has no bounds checks the optimiser cannot remove.
        assert!((R - 1) * ars + (k - 1) * acs < a.len() && (k - 1) * ldb + W <= b.len());
        for p in 0..k {
            let bp: &[f32; W] = b[p * ldb..p * ldb + W].try_into().expect("W columns");
            for r in 0..R {
                let x = a[r * ars + p * acs];
                for j in 0..W {
                    acc[r][j] += x * bp[j];
                }
            }
        }
        for r in 0..R {
            c[r * ldc..r * ldc + nb].copy_from_slice(&acc[r][..nb]);
        }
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
pub fn train(config: &PolicyConfig, data: TrainingData, seed: u64) -> Result<(Policy, Vec<f64>), PolicyError> {
    let mut trainer = Trainer::new(config, data, seed)?;
    trainer.step_batches(usize::MAX);
    Ok(trainer.finish())
}

// ---------------------------------------------------------------------------
// Saving and loading: the safetensors format.
// ---------------------------------------------------------------------------

/// The safetensors header of one tensor.
#[derive(Serialize, Deserialize)]
struct TensorInfo {
    dtype: String,
    shape: Vec<usize>,
    data_offsets: [usize; 2],
}

const FORMAT_NAME: &str = "tawdi-policy";
const FORMAT_VERSION: &str = "1";
/// Refuse headers larger than this (the safetensors reference does the same).
const MAX_HEADER: usize = 100 * 1024 * 1024;

impl Policy {
    /// Serialise to the safetensors format: an 8-byte little-endian header
    /// length, a JSON header, and the raw little-endian F32 data. Tensors:
    /// `input_mean [obs]`, `input_std [obs]`, `layers.{l}.weight [out, in]`,
    /// `layers.{l}.bias [out]`; `__metadata__` holds the format name and the
    /// [`PolicyConfig`] as JSON. Python reads it with
    /// `safetensors.numpy.load_file` (or by hand with `struct` and `json`).
    pub fn to_safetensors(&self) -> Vec<u8> {
        let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = vec![
            ("input_mean".into(), vec![self.obs_dim()], self.input_mean.clone()),
            ("input_std".into(), vec![self.obs_dim()], self.input_std.clone()),
        ];
        for (l, layer) in self.layers.iter().enumerate() {
            let mut w = vec![0.0f32; layer.w_t.len()];
            for i in 0..layer.in_dim {
                for o in 0..layer.out_dim {
                    w[o * layer.in_dim + i] = layer.w_t[i * layer.out_dim + o];
                }
            }
            tensors.push((format!("layers.{l}.weight"), vec![layer.out_dim, layer.in_dim], w));
            tensors.push((format!("layers.{l}.bias"), vec![layer.out_dim], layer.b.clone()));
        }
        let mut header = serde_json::Map::new();
        let mut meta = serde_json::Map::new();
        meta.insert("format".into(), FORMAT_NAME.into());
        meta.insert("version".into(), FORMAT_VERSION.into());
        meta.insert("num_layers".into(), self.layers.len().to_string().into());
        meta.insert("config".into(), serde_json::to_string(&self.config).expect("config serialises").into());
        header.insert("__metadata__".into(), meta.into());
        let mut offset = 0;
        for (name, shape, data) in &tensors {
            let len = data.len() * 4;
            let info = TensorInfo { dtype: "F32".into(), shape: shape.clone(), data_offsets: [offset, offset + len] };
            header.insert(name.clone(), serde_json::to_value(info).expect("tensor info serialises"));
            offset += len;
        }
        let mut header_bytes = serde_json::to_vec(&header).expect("header serialises");
        // Pad the header with spaces to an 8-byte boundary, as the reference does.
        while !header_bytes.len().is_multiple_of(8) {
            header_bytes.push(b' ');
        }
        let mut out = Vec::with_capacity(8 + header_bytes.len() + offset);
        out.extend_from_slice(&(header_bytes.len() as u64).to_le_bytes());
        out.extend_from_slice(&header_bytes);
        for (_, _, data) in &tensors {
            for v in data {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    /// Parse a policy written by [`Policy::to_safetensors`]. Truncated,
    /// corrupt or foreign files give a [`PolicyError`], never a panic.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Policy, PolicyError> {
        if bytes.len() < 8 {
            return Err(PolicyError::Truncated("no header length"));
        }
        let header_len = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes"));
        if header_len > MAX_HEADER as u64 {
            return Err(PolicyError::InvalidHeader(format!("header length {header_len} is implausible")));
        }
        let header_len = header_len as usize;
        let Some(header_bytes) = bytes.get(8..8 + header_len) else {
            return Err(PolicyError::Truncated("header"));
        };
        let header: serde_json::Map<String, serde_json::Value> =
            serde_json::from_slice(header_bytes).map_err(|e| PolicyError::InvalidHeader(e.to_string()))?;
        let data = &bytes[8 + header_len..];
        let meta = header
            .get("__metadata__")
            .and_then(|m| m.as_object())
            .ok_or_else(|| PolicyError::NotAPolicy("no __metadata__".into()))?;
        if meta.get("format").and_then(|f| f.as_str()) != Some(FORMAT_NAME) {
            return Err(PolicyError::NotAPolicy("metadata format is not tawdi-policy".into()));
        }
        let config: PolicyConfig = meta
            .get("config")
            .and_then(|c| c.as_str())
            .ok_or_else(|| PolicyError::NotAPolicy("no config".into()))
            .and_then(|c| serde_json::from_str(c).map_err(|e| PolicyError::InvalidHeader(e.to_string())))?;
        config.validate()?;
        let num_layers: usize = meta
            .get("num_layers")
            .and_then(|c| c.as_str())
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| PolicyError::NotAPolicy("no num_layers".into()))?;
        if num_layers == 0 || num_layers > 64 {
            return Err(PolicyError::NotAPolicy(format!("{num_layers} layers")));
        }
        let tensor = |name: &str| -> Result<(Vec<usize>, Vec<f32>), PolicyError> {
            let value = header.get(name).ok_or_else(|| PolicyError::MissingTensor(name.into()))?;
            let info: TensorInfo = serde_json::from_value(value.clone())
                .map_err(|e| PolicyError::InvalidHeader(format!("{name}: {e}")))?;
            if info.dtype != "F32" {
                return Err(PolicyError::UnsupportedDtype(name.into()));
            }
            let [start, end] = info.data_offsets;
            let count = info.shape.iter().try_fold(1usize, |acc, &s| acc.checked_mul(s));
            if start > end || count.and_then(|c| c.checked_mul(4)) != Some(end - start) {
                return Err(PolicyError::InvalidHeader(format!("{name}: offsets do not match shape")));
            }
            let raw = data.get(start..end).ok_or(PolicyError::Truncated("tensor data"))?;
            let values: Vec<f32> =
                raw.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
            if values.iter().any(|v| !v.is_finite()) {
                return Err(PolicyError::NonFiniteTensor(name.into()));
            }
            Ok((info.shape, values))
        };
        let expect_shape = |name: &str, got: &[usize], expected: &[usize]| -> Result<(), PolicyError> {
            if got != expected {
                return Err(PolicyError::ShapeMismatch {
                    name: name.into(),
                    expected: expected.to_vec(),
                    got: got.to_vec(),
                });
            }
            Ok(())
        };
        let (mean_shape, input_mean) = tensor("input_mean")?;
        if mean_shape.len() != 1 {
            return Err(PolicyError::ShapeMismatch { name: "input_mean".into(), expected: vec![0], got: mean_shape });
        }
        let obs_dim = mean_shape[0];
        let (std_shape, input_std) = tensor("input_std")?;
        expect_shape("input_std", &std_shape, &[obs_dim])?;
        if input_std.iter().any(|s| *s <= 0.0) {
            return Err(PolicyError::InvalidHeader("input_std must be positive".into()));
        }
        let mut layers = Vec::with_capacity(num_layers);
        let mut in_dim = obs_dim;
        for l in 0..num_layers {
            let wname = format!("layers.{l}.weight");
            let (wshape, w) = tensor(&wname)?;
            if wshape.len() != 2 || wshape[1] != in_dim {
                return Err(PolicyError::ShapeMismatch { name: wname, expected: vec![0, in_dim], got: wshape });
            }
            let out_dim = wshape[0];
            if l + 1 < num_layers && config.hidden.get(l) != Some(&out_dim) {
                return Err(PolicyError::ShapeMismatch { name: wname, expected: config.hidden.clone(), got: wshape });
            }
            let bname = format!("layers.{l}.bias");
            let (bshape, b) = tensor(&bname)?;
            expect_shape(&bname, &bshape, &[out_dim])?;
            let mut w_t = vec![0.0f32; w.len()];
            for o in 0..out_dim {
                for i in 0..in_dim {
                    w_t[i * out_dim + o] = w[o * in_dim + i];
                }
            }
            layers.push(Dense { in_dim, out_dim, w_t, b });
            in_dim = out_dim;
        }
        if config.hidden.len() + 1 != num_layers {
            return Err(PolicyError::NotAPolicy("config.hidden does not match the layers".into()));
        }
        Ok(Policy { config, layers, input_mean, input_std })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy_data(n: usize, weighted: bool, seed: u64) -> TrainingData {
        let mut rng = rng_from_seed(seed);
        let mut d = TrainingData::new(3, 2);
        let mut w = Vec::new();
        for _ in 0..n {
            let s: Vec<f32> = (0..3).map(|_| rng.random_range(-2.0f32..2.0)).collect();
            d.labels.push(libm::sinf(s[0]) + 0.5 * s[1]);
            d.labels.push(s[2] * s[0] - 0.3);
            d.obs.extend(s);
            w.push(rng.random_range(0.1f32..2.0));
        }
        if weighted {
            d.weights = Some(w);
        }
        d
    }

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

    /// The register-blocked product is the naive triple loop bit for bit,
    /// for every shape (full tiles, row and column remainders, narrow
    /// panels) and for strided (transposed) views of `A`.
    #[test]
    fn blocked_gemm_equals_naive_loops_bit_for_bit() {
        let mut rng = rng_from_seed(17);
        let mut pad = Vec::new();
        for &(m, n, k) in &[
            (1, 1, 1),
            (1, 3, 64),
            (7, 3, 5),
            (256, 64, 31),
            (31, 64, 256),
            (5, 17, 9),
            (3, 33, 2),
            (2, 16, 1),
            (9, 20, 4),
        ] {
            for transposed in [false, true] {
                let a: Vec<f32> = (0..m * k).map(|_| rng.random_range(-3.0f32..3.0)).collect();
                let b: Vec<f32> = (0..k * n).map(|_| rng.random_range(-3.0f32..3.0)).collect();
                let c0: Vec<f32> = (0..m * n).map(|_| rng.random_range(-1.0f32..1.0)).collect();
                // A(i, p) is a[i * k + p] (row-major) or a[p * m + i] (a view of Aᵀ).
                let (ars, acs) = if transposed { (1, m) } else { (k, 1) };
                let mut naive = c0.clone();
                for i in 0..m {
                    for j in 0..n {
                        let mut s = naive[i * n + j];
                        for p in 0..k {
                            s += a[i * ars + p * acs] * b[p * n + j];
                        }
                        naive[i * n + j] = s;
                    }
                }
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                for kernel in kernels::Kernel::ALL.into_iter().filter(|k| k.available()) {
                    let mut fast = c0.clone();
                    kernels::with_kernel(kernel, || {
                        kernels::gemm_acc(m, n, k, &a, ars, acs, &b, n, &mut fast, n, &mut pad)
                    });
                    assert_eq!(bits(&naive), bits(&fast), "{kernel:?}: m {m} n {n} k {k} transposed {transposed}");
                }
            }
        }
    }

    /// Every kernel variant this CPU has trains the same policy, bit for
    /// bit, as the portable one (variants the CPU lacks are skipped, and
    /// said so).
    #[test]
    fn every_kernel_variant_trains_the_portable_policy_bit_for_bit() {
        let config = PolicyConfig { epochs: 3, batch_size: 32, hidden: vec![64, 64], ..Default::default() };
        let data = toy_data(300, true, 5);
        let portable = kernels::with_kernel(kernels::Kernel::Portable, || train(&config, data.clone(), 9).unwrap());
        for kernel in kernels::Kernel::ALL {
            if !kernel.available() {
                println!("{}: not on this CPU, skipped", kernel.name());
                continue;
            }
            let other = kernels::with_kernel(kernel, || train(&config, data.clone(), 9).unwrap());
            assert_eq!(portable.0.to_safetensors(), other.0.to_safetensors(), "{}", kernel.name());
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&portable.1), bits(&other.1), "{}: losses", kernel.name());
            println!("{}: same bits as portable", kernel.name());
        }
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
    fn bad_training_data_is_an_error() {
        let config = PolicyConfig::default();
        assert_eq!(Trainer::new(&config, TrainingData::new(3, 2), 0).err(), Some(PolicyError::EmptyTrainingSet));
        let mut d = toy_data(5, false, 1);
        d.obs[4] = f32::NAN;
        assert_eq!(Trainer::new(&config, d, 0).err(), Some(PolicyError::NonFiniteData(1)));
        let mut d = toy_data(5, false, 1);
        d.labels.pop();
        assert!(matches!(Trainer::new(&config, d, 0), Err(PolicyError::DimensionMismatch { .. })));
    }

    #[test]
    fn safetensors_round_trip() {
        let config = PolicyConfig { epochs: 2, hidden: vec![8, 6], ..Default::default() };
        let (policy, _) = train(&config, toy_data(50, true, 1), 7).unwrap();
        let bytes = policy.to_safetensors();
        let back = Policy::from_safetensors(&bytes).unwrap();
        assert_eq!(policy, back);
        let obs = [0.3f32, -0.2, 1.0];
        let (mut a, mut b) = ([0.0f32; 2], [0.0f32; 2]);
        policy.act(&obs, &mut a);
        back.act(&obs, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn a_policy_file_whose_config_would_not_save_again_is_refused() {
        // Found by the fuzzer: 1e39 parses as an f32 step size of ∞, which
        // saves as `null` and then no longer loads.
        let (policy, _) = train(&PolicyConfig { epochs: 1, ..Default::default() }, toy_data(20, false, 1), 7).unwrap();
        let bytes = policy.to_safetensors();
        let header_len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header = std::str::from_utf8(&bytes[8..8 + header_len]).unwrap();
        for (field, bad) in [("learning_rate", "1e39"), ("adam_beta2", "1.5"), ("adam_eps", "-1")] {
            let key = format!("\\\"{field}\\\":");
            let at = header.find(&key).unwrap_or_else(|| panic!("{field} in {header}")) + key.len();
            let end = at + header[at..].find([',', '}']).unwrap();
            let edited = format!("{}{bad}{}", &header[..at], &header[end..]);
            let mut b = (edited.len() as u64).to_le_bytes().to_vec();
            b.extend_from_slice(edited.as_bytes());
            b.extend_from_slice(&bytes[8 + header_len..]);
            // 1e39 is beyond f32: the exact float parser refuses it while
            // reading (InvalidHeader); the others parse and are refused by
            // the config's own check.
            let got = Policy::from_safetensors(&b);
            assert!(
                matches!(got, Err(PolicyError::InvalidConfig(_)) | Err(PolicyError::InvalidHeader(_))),
                "{field} = {bad}: {got:?}"
            );
            assert!(bad == "1e39" || matches!(got, Err(PolicyError::InvalidConfig(_))), "{field} = {bad}: {got:?}");
        }
    }

    #[test]
    fn corrupt_policy_files_are_typed_errors() {
        let (policy, _) = train(&PolicyConfig { epochs: 1, ..Default::default() }, toy_data(20, false, 1), 7).unwrap();
        let bytes = policy.to_safetensors();
        // Every truncation is an error, never a panic.
        for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
            assert!(Policy::from_safetensors(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        assert!(matches!(Policy::from_safetensors(&bytes[..bytes.len() - 1]), Err(PolicyError::Truncated(_))));
        // A huge header length.
        let mut b = bytes.clone();
        b[..8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(Policy::from_safetensors(&b), Err(PolicyError::InvalidHeader(_))));
        // Garbage in the JSON header.
        let mut b = bytes.clone();
        b[9] = b'!';
        assert!(matches!(Policy::from_safetensors(&b), Err(PolicyError::InvalidHeader(_))));
        // A NaN weight.
        let mut b = bytes.clone();
        let n = b.len();
        b[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(Policy::from_safetensors(&b), Err(PolicyError::NonFiniteTensor(_))));
        // Random bytes.
        let mut rng = rng_from_seed(1);
        for _ in 0..200 {
            let len = rng.random_range(0..300);
            let junk: Vec<u8> = (0..len).map(|_| rng.random()).collect();
            assert!(Policy::from_safetensors(&junk).is_err());
        }
    }
}
