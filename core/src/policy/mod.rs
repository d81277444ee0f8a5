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
//! train inside its frame budget; [`train()`] runs it to the end.
//!
//! The code: the network (this module), its training (`train.rs`: the data,
//! the gradients, Adam; failures are a [`TrainingError`]), the matrix
//! products of both ([`kernels`]) and the policy file (`safetensors.rs`;
//! failures to read one are a [`PolicyFileError`]).

use serde::{Deserialize, Serialize};

use crate::rng::{TawdiRng, rng_from_seed};

pub mod kernels;
mod safetensors;
mod train;

pub use safetensors::PolicyFileError;
pub use train::{Gradients, Trainer, TrainingData, TrainingError, train};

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
    /// If set, the step size falls linearly from `learning_rate` at the
    /// first Adam step to this value at the last one
    /// ([`PolicyConfig::step_size`]); `None` keeps it constant (DART's
    /// reference). Default 0.0005 (docs/decisions.md §16).
    pub final_learning_rate: Option<f32>,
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
            final_learning_rate: Some(0.0005),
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
    pub fn validate(&self) -> Result<(), TrainingError> {
        match self.invalid_reason() {
            Some(why) => Err(TrainingError::InvalidConfig(why.into())),
            None => Ok(()),
        }
    }

    /// The Adam step size `η_t` of step `t` out of `n` (0-based):
    /// `η_t = η₀ + (η_end − η₀) · t / (n − 1)`, with `η₀ = learning_rate`
    /// and `η_end = final_learning_rate` (constant `η₀` without one), so
    /// the first step takes `η₀` and the last `η_end`.
    pub fn step_size(&self, t: usize, n: usize) -> f32 {
        match self.final_learning_rate {
            None => self.learning_rate,
            Some(end) => {
                let u = (t as f64 / n.saturating_sub(1).max(1) as f64).min(1.0);
                (self.learning_rate as f64 + (end as f64 - self.learning_rate as f64) * u) as f32
            }
        }
    }

    /// What [`PolicyConfig::validate`] refuses, if anything: the one check
    /// behind both the training error and the policy file error.
    fn invalid_reason(&self) -> Option<&'static str> {
        let lr = self.learning_rate;
        if self.batch_size == 0 || !lr.is_finite() || lr <= 0.0 {
            return Some("batch_size and learning_rate must be positive");
        }
        if self.final_learning_rate.is_some_and(|f| !f.is_finite() || f < 0.0) {
            return Some("final_learning_rate must be finite and not negative");
        }
        let beta = |b: f32| b.is_finite() && (0.0..1.0).contains(&b);
        if !beta(self.adam_beta1) || !beta(self.adam_beta2) || !self.adam_eps.is_finite() || self.adam_eps <= 0.0 {
            return Some("Adam needs β₁, β₂ in [0, 1) and a positive finite ε");
        }
        if self.hidden.contains(&0) {
            return Some("hidden layers must have at least one unit");
        }
        None
    }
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
    #[inline(always)]
    fn forward(&self, x: &[f32], n: usize, y: &mut Vec<f32>, pad: &mut Vec<f32>) {
        let (i_dim, o_dim) = (self.in_dim, self.out_dim);
        y.clear();
        y.resize(n * o_dim, 0.0);
        kernels::gemm(n, o_dim, i_dim, x, i_dim, 1, &self.w_t, o_dim, y, o_dim, pad, kernels::Start::Row(&self.b));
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

    #[inline(always)]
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

#[inline(always)]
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    /// A small regression problem (3 inputs, 2 outputs, optional weights)
    /// shared by the training, kernel and policy file tests.
    pub(super) fn toy_data(n: usize, weighted: bool, seed: u64) -> TrainingData {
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
}
