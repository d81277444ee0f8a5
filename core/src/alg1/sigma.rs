//! Alg. 1 line 6: the disturbance `Σ_{k+1}` of Eq. (rw_dart_disturbance),
//! solved as Eq. (loss_dart) on states no policy was trained on
//! (`docs/decisions.md` §20).
//!
//! Every collected trajectory's states are split once, by the trajectory
//! alone, into training states and held-out states, as DART's reference
//! implementation does (BerkeleyAutomation/DART, `experiments/test_dart.py`
//! with `--partition` and `tools/utils.py::filter_data`). DART trains on
//! every `T/50`-th state and holds out the `T/50 − 1` between; here runs of
//! [`held_out_block`] `= T/50` consecutive states are held out, one run in
//! every [`HELD_OUT_STRIDE`] (20 % of the states), from an offset drawn from
//! the episode's seed, so that a held-out state is as far from a trained
//! one as in DART (at most `T/100` steps) while 80 % of the data still
//! trains. Every method's policy trains on the training states only (the BC
//! methods too, so that every method sees the same data); the held-out
//! states estimate Σ with the residuals of the policy just trained, `π^k`,
//! at every iteration alike, the first included.

use serde::{Deserialize, Serialize};

use super::learner::Context;
use crate::dataset::Trajectory;
use crate::disturbance::{Disturbance, Residuals, weighted_residual_moment};
use crate::linalg::Matrix;
use crate::policy::Policy;
use crate::rng::derive_seed;

/// Which states' residuals estimate `Σ_{k+1}` in Eq. (loss_dart)
/// (`docs/decisions.md` §17, §20). The equation's expectation is over
/// trajectories drawn from `p(τ | π^D, Σ_k)`; its Monte Carlo estimate uses
/// this iteration's trajectories `τ_k^e` and the policy `π^k` just trained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaEstimate {
    /// `π^k`'s residuals on the held-out states of `τ_k^e`
    /// ([`is_held_out`]), which no policy was trained on: an estimate of
    /// the learner's error on states of the demonstrator's distribution it
    /// has not seen, as DART's reference code estimates its noise.
    #[default]
    HeldOut,
    /// `π^k`'s residuals on the training states of `τ_k^e`, which it was
    /// trained on: the literal reading of Eq. (loss_dart). It measures the
    /// fit to the training data, so it shrinks the longer the policy trains.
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

    /// What a configuration written before [`MethodConfig::sigma_estimate`](super::MethodConfig::sigma_estimate)
    /// existed was run with: the in-sample estimate.
    pub fn of_older_files() -> Self {
        SigmaEstimate::InSample
    }

    /// The variant named `name` ([`SigmaEstimate::name`]; `_` for `-` too).
    pub fn from_name(name: &str) -> Option<Self> {
        let name = name.trim().replace('_', "-");
        Self::ALL.into_iter().find(|e| e.name().eq_ignore_ascii_case(&name))
    }

    /// Whether step `t` of `tau` is one this estimate uses.
    fn uses(self, tau: &Trajectory, t: usize) -> bool {
        is_held_out(tau, t) == (self == SigmaEstimate::HeldOut)
    }
}

/// One block of states in this many of every trajectory is held out of
/// training (20 %), for the Σ estimate (`docs/decisions.md` §20).
pub const HELD_OUT_STRIDE: usize = 5;

/// The length of a held-out block of a trajectory of `len` steps: DART's
/// gap between two trained states, `len / 50` (at least 1).
pub fn held_out_block(len: usize) -> usize {
    (len / 50).max(1)
}

/// The offset of a trajectory's held-out blocks: drawn from its episode's
/// seed, so that the split depends on the trajectory alone (the same when a
/// run is resumed from its logs or a trajectory comes from a file).
pub fn held_out_offset(tau: &Trajectory) -> usize {
    (derive_seed(tau.header.seed, "held-out", &[]) % HELD_OUT_STRIDE as u64) as usize
}

/// Whether step `t` of `tau` is held out of every policy's training: block
/// `⌊t / L⌋` of length `L` = [`held_out_block`], held out when its index
/// plus the trajectory's offset is a multiple of [`HELD_OUT_STRIDE`].
pub fn is_held_out(tau: &Trajectory, t: usize) -> bool {
    (t / held_out_block(tau.len()) + held_out_offset(tau)).is_multiple_of(HELD_OUT_STRIDE)
}

/// What the disturbance update of one iteration made.
pub(super) struct SigmaUpdate {
    /// `Σ_{k+1}` as it will be injected: [`SigmaUpdate::raw`] capped by the
    /// configuration's cap if it has one, or `Σ_k` kept when there is no
    /// estimate.
    pub disturbance: Disturbance,
    /// `α Σ̂`, the estimate before any cap; `None` when there is none (a
    /// method without disturbance, no policy, or no weight in the iteration).
    pub raw: Option<Matrix>,
}

/// `Σ_{k+1}` by Eq. (rw_dart_disturbance), solved as Eq. (loss_dart):
///
/// `Σ̂ = Σ_e w_e · (1/T_e) Σ_t (π^k(s_t) − a_t^D)(π^k(s_t) − a_t^D)ᵀ / Σ_e w_e`
///
/// over this iteration's trajectories `τ_k^e` (`cx.k`) and their held-out
/// states (or training states, for [`SigmaEstimate::InSample`]), each
/// trajectory weighted by `w_e = p(o=1|τ_k^e)` among all data so far (the
/// policy update's weights), then scaled by α (`disturbance_scale`):
/// `Σ_{k+1} = α Σ̂`, capped only if the configuration has a cap. Methods
/// without disturbance keep Σ = 0; when the iteration has no trajectory
/// with weight or no policy exists yet (DART* before anything passed),
/// `Σ_k` is kept and no raw estimate recorded.
pub(super) fn estimate(cx: &Context<'_>) -> SigmaUpdate {
    if !cx.method.injects_disturbance() {
        return SigmaUpdate { disturbance: Disturbance::zero(cx.action_dim), raw: None };
    }
    let keep = || SigmaUpdate { disturbance: cx.disturbance.clone(), raw: None };
    let Some(policy) = cx.policy else { return keep() };
    let achievements: Vec<f64> = cx.dataset.trajectories.iter().map(|t| t.achievement()).collect();
    let all_weights = cx.weights(&achievements);
    let (mut residuals, mut weights) = (Vec::new(), Vec::new());
    for (tau, w) in cx.dataset.trajectories.iter().zip(&all_weights) {
        if tau.header.iteration == cx.k {
            residuals.push(residuals_where(policy, tau, |t| cx.config.sigma_estimate.uses(tau, t)));
            weights.push(*w);
        }
    }
    let Some(mut sigma) = weighted_residual_moment(&residuals, &weights, cx.action_dim) else { return keep() };
    sigma.scale(cx.config.disturbance_scale);
    SigmaUpdate {
        disturbance: Disturbance::new(sigma.clone()).capped(cx.config.max_disturbance_trace),
        raw: Some(sigma),
    }
}

/// `π_θ(s_t) − a_t^D` along a trajectory: the residuals of Eq. (loss_dart).
pub fn residuals(policy: &Policy, tau: &Trajectory) -> Residuals {
    let n = tau.len();
    let pred = policy.forward_batch(&tau.obs, n);
    let values = pred.iter().zip(&tau.labels).map(|(p, a)| (*p - *a) as f64).collect();
    Residuals { values, dim: tau.header.action_dim }
}

/// [`residuals`] at the steps `t` of `tau` for which `keep(t)` holds.
pub fn residuals_where(policy: &Policy, tau: &Trajectory, keep: impl Fn(usize) -> bool) -> Residuals {
    let all = residuals(policy, tau);
    let d = all.dim;
    let values =
        (0..tau.len()).filter(|&t| keep(t)).flat_map(|t| all.values[t * d..(t + 1) * d].iter().copied()).collect();
    Residuals { values, dim: d }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alg1::{Method, MethodConfig, quick_config, run};
    use crate::registry::TaskKind;

    #[test]
    fn held_out_and_in_sample_estimates_differ_from_the_first_iteration_on() {
        let held = quick_config();
        let inside = MethodConfig { sigma_estimate: SigmaEstimate::InSample, ..quick_config() };
        for method in [Method::TawDi, Method::DartAll, Method::DartStar] {
            let a = run(&mut TaskKind::Reaching.scenario(), method, &held, 3);
            let b = run(&mut TaskKind::Reaching.scenario(), method, &inside, 3);
            for k in 0..2 {
                let (ha, hb) = (a.iterations[k].next_sigma_trace, b.iterations[k].next_sigma_trace);
                assert!(ha > 0.0 && hb > 0.0 && ha != hb, "{method}, k = {k}: {ha} vs {hb}");
            }
        }
    }

    #[test]
    fn a_fifth_of_the_states_is_held_out_in_blocks_of_dart_s_gap_from_an_offset_of_the_trajectorys_own() {
        let r = run(&mut TaskKind::Reaching.scenario(), Method::DartAll, &quick_config(), 2);
        let mut offsets = std::collections::BTreeSet::new();
        for tau in &r.dataset.trajectories {
            let n = tau.len();
            let held: Vec<usize> = (0..n).filter(|&t| is_held_out(tau, t)).collect();
            assert!(held.len().abs_diff(n / HELD_OUT_STRIDE) <= 1, "{} of {n}", held.len());
            offsets.insert(held_out_offset(tau));
        }
        assert!(offsets.len() > 1, "every trajectory has the same offset: {offsets:?}");
        // A 600-step excavation episode: blocks of 12, one in five held out.
        use crate::dataset::{EpisodeHeader, Rollout};
        let mut tau = Trajectory::new(EpisodeHeader::new("x", "d", Rollout::Demonstrator, 1, 1));
        for _ in 0..600 {
            tau.push(&[0.0], &[0.0], &[0.0], 0);
        }
        assert_eq!(held_out_block(600), 12);
        let held: Vec<usize> = (0..600).filter(|&t| is_held_out(&tau, t)).collect();
        assert_eq!(held.len(), 120);
        let runs = 1 + held.windows(2).filter(|w| w[1] != w[0] + 1).count();
        assert_eq!(runs, 10, "ten runs of twelve");
        assert_eq!(held_out_block(60), 1);
    }

    /// Σ_1 is made like every later Σ: π^0's residuals on the held-out
    /// states of iteration 0, computed here by hand.
    #[test]
    fn sigma_1_is_pi_0_on_the_held_out_states_of_iteration_0() {
        let cfg = quick_config();
        let r = run(&mut TaskKind::Reaching.scenario(), Method::DartAll, &cfg, 4);
        // π^0 is not kept in the record: train it again from iteration 0.
        let first: Vec<&Trajectory> = r.dataset.trajectories.iter().filter(|t| t.header.iteration == 0).collect();
        let (od, ad) = (first[0].header.obs_dim, first[0].header.action_dim);
        let mut learner = crate::alg1::Learner::new(Method::DartAll, cfg.clone(), 4, od, ad);
        for (e, tau) in first.iter().enumerate() {
            learner.add_trajectory((*tau).clone(), e);
        }
        learner.update_policy();
        let pi0 = learner.policy().unwrap();
        let mut sigma = Matrix::zeros(ad);
        for tau in &first {
            let mut s_e = Matrix::zeros(ad);
            let held: Vec<usize> = (0..tau.len()).filter(|&t| is_held_out(tau, t)).collect();
            for &t in &held {
                let pred = pi0.forward_batch(tau.obs_at(t), 1);
                let d: Vec<f64> = pred.iter().zip(tau.label_at(t)).map(|(p, a)| (*p - *a) as f64).collect();
                s_e.add_outer(&d, 1.0 / held.len() as f64);
            }
            for (s, v) in sigma.data.iter_mut().zip(&s_e.data) {
                *s += v / first.len() as f64;
            }
        }
        sigma.scale(cfg.disturbance_scale);
        let got = r.iterations[0].next_sigma_trace;
        assert!((got - sigma.trace()).abs() <= 1e-9 * got, "{got} vs {}", sigma.trace());
        assert_eq!(r.iterations[0].next_sigma_raw_trace(), Some(got), "no cap: Σ_1 is the raw estimate");
    }

    #[test]
    fn a_resumed_learner_makes_the_estimate_the_uninterrupted_run_made() {
        let cfg = quick_config();
        let sc = TaskKind::Reaching.scenario();
        let (od, ad) = (sc.task.info().obs_dim, sc.task.info().action_dim);
        for method in [Method::TawDi, Method::DartStar] {
            let r = run(&mut TaskKind::Reaching.scenario(), method, &cfg, 5);
            let k = 2;
            let dataset = crate::dataset::Dataset {
                trajectories: r.dataset.trajectories.iter().filter(|t| t.header.iteration <= k).cloned().collect(),
            };
            let sigma_k = Disturbance::new(Matrix::from_rows(&r.iterations[k].sigma));
            let mut resumed = crate::alg1::Learner::new(method, cfg.clone(), 5, od, ad).resume(
                r.iterations[..k].to_vec(),
                dataset,
                sigma_k,
            );
            resumed.update_policy();
            resumed.update_disturbance();
            assert_eq!(resumed.disturbance().trace(), r.iterations[k].next_sigma_trace, "{method}");
        }
    }
}
