//! # tawdi — Task-Achievement-Weighted Disturbance Injection
//!
//! A pure implementation of TAW-DI (Tahara et al., "Disturbance-injected Robust
//! Imitation Learning with Task Achievement") and its baselines: BC*, BC°,
//! DART*, DART°, TAW-BC, TAW-DI and DAgger.
//!
//! The crate does no I/O, reads no clock, starts no thread and never asks the OS
//! for entropy: every random draw comes from a seed ([`rng`]), so a seed fixes
//! every result, on native and on `wasm32-unknown-unknown` alike. Transcendental
//! functions go through [`math`] (the `libm` crate) so that the numbers are the
//! same on every platform.
//!
//! Reading order, following the paper:
//! - [`policy`]: the deterministic MLP policy `π_θ(s)` trained by weighted
//!   behaviour cloning, Eq. (rw_dart_policy).
//! - [`weighting`]: trajectory weights `p(o=1|τ) ∝ exp(−c(τ))`,
//!   Eq. (distribution_optimality_variable).
//! - [`disturbance`]: the Gaussian disturbance `N(0, Σ)` and its estimate,
//!   Eq. (loss_dart).
//! - [`alg1`]: the iterative loop of Alg. 1 and the methods.
//! - [`task`]: the task and demonstrator interfaces; [`reaching`] is the 2-D
//!   reaching task of the paper's Fig. 1; [`excavation`] is the paper's
//!   soil-stripping experiment, a 2-D excavator on granular soil (rapier2d);
//!   [`registry`] names them ([`TaskKind`]) and hands out their facts and
//!   scenarios.
//! - [`dataset`]: trajectories and their JSON Lines serialisation.
//! - [`stats`]: means and 95 % intervals over seeds for reproduction reports.
//! - [`palette`]: one colour and line style per method, for every viewer.

pub mod alg1;
pub mod dataset;
pub mod disturbance;
pub mod excavation;
pub mod experiment;
pub mod linalg;
pub mod lossless;
pub mod math;
pub mod palette;
pub mod parameter;
pub mod policy;
pub mod reaching;
pub mod registry;
pub mod rng;
pub mod stats;
pub mod task;
#[cfg(feature = "toy-task")]
pub mod toy;
pub mod weighting;

pub use alg1::{Method, MethodConfig};
pub use dataset::{Dataset, Trajectory};
pub use disturbance::Disturbance;
pub use policy::{Policy, PolicyConfig};
pub use registry::TaskKind;
pub use task::{Demonstrator, DemonstratorRole, Task, TaskInfo};
