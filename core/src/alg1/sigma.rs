//! Alg. 1 line 6: the disturbance `Σ_{k+1}` of Eq. (rw_dart_disturbance),
//! solved as Eq. (loss_dart), and the policies whose residuals estimate it
//! (`docs/decisions.md` §5, §17).
//!
//! [`SigmaEstimator`] owns everything the estimate keeps between the steps
//! of an iteration: the policy an update replaced (`π^{k−1}`, for the
//! held-out estimate), the two cross-fitted policies of an iteration without
//! an earlier one, and which iteration's update put the learner's policy in
//! force. The learner tells it when its policy changes; it answers with the
//! next Σ.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use super::learner::Context;
use crate::dataset::Trajectory;
use crate::disturbance::{Disturbance, Residuals, mean_weight, next_sigma};
use crate::policy::{Policy, Trainer, TrainingData};
use crate::rng::derive_seed;

/// Which policy's residuals estimate `Σ_{k+1}` in Eq. (loss_dart)
/// (`docs/decisions.md` §17). The equation's expectation is over
/// trajectories drawn from `p(τ | π^D, Σ_k)`; its Monte Carlo estimate uses
/// this iteration's trajectories `τ_k^e`, on which `π^k` was just trained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SigmaEstimate {
    /// The residuals of `π^{k−1}`, the policy trained on every trajectory but
    /// this iteration's, on `τ_k^e`: an estimate of the learner's error on
    /// trajectories it has not seen, as DART's reference code holds states
    /// out of training to estimate its noise. Where no earlier policy exists
    /// (`k = 0`, and DART* while no earlier trajectory passed), the estimate
    /// is cross-fitted: two policies, each trained on one half of the
    /// iteration's states ([`cross_fit_fold`]), and every state's residual
    /// from the one that did not see it (`docs/decisions.md` §5).
    #[default]
    HeldOut,
    /// The residuals of `π^k` on `τ_k^e`, which it was trained on: the
    /// literal reading of Eq. (loss_dart). It measures the fit to the
    /// training data, so it shrinks the longer the policy trains.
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
}

/// The state of the Σ estimate between the steps of Alg. 1 (private to the
/// learner, which drives it).
#[derive(Clone, Debug, Default)]
pub(super) struct SigmaEstimator {
    /// `(k, π^{k−1})` for the held-out Σ estimate of iteration `k`
    /// ([`SigmaEstimate::HeldOut`]): the policy iteration `k`'s update
    /// replaced, or the same policy trained again
    /// ([`SigmaEstimator::next_trainer`]); `None` inside if there was none.
    previous: Option<(usize, Option<Policy>)>,
    /// The two cross-fitted policies of the held-out estimate of an
    /// iteration without an earlier policy ([`cross_fits`],
    /// [`cross_fit_fold`]), in fold order, as far as trained; `None` for a
    /// fold without data. Cleared at the end of every iteration.
    cross_fit: Vec<Option<Policy>>,
    /// The iteration whose update put the learner's policy in force, when
    /// the learner made that update itself (not resumed, not installed).
    policy_iteration: Option<usize>,
}

/// What the disturbance update of one iteration made.
pub(super) struct SigmaUpdate {
    /// `Σ_{k+1}`, capped.
    pub disturbance: Disturbance,
    /// Whether it came from the residuals of policies that did not see the
    /// states ([`super::IterationRecord::next_sigma_held_out`]).
    pub held_out: bool,
}

impl SigmaEstimator {
    /// Iteration `k`'s policy update replaced `before` (the policy in force
    /// until then; the same one when nothing was trained).
    pub fn policy_updated(&mut self, k: usize, before: Option<Policy>) {
        // π^{k−1} is known only if the learner made iteration k − 1's update.
        if k > 0 && self.policy_iteration == Some(k - 1) {
            self.previous = Some((k, before));
        }
        self.policy_iteration = Some(k);
    }

    /// A policy came from outside (a file): the next update must not take it
    /// for π^{k−1}; a π^{k−1} already held stays valid (it depends on the
    /// data only).
    pub fn policy_installed(&mut self) {
        self.policy_iteration = None;
    }

    /// The iteration is closed: its cross-fitted policies are spent.
    pub fn end_iteration(&mut self) {
        self.cross_fit.clear();
    }

    /// Whether iteration `k`'s held-out Σ estimate needs a policy this
    /// estimator does not hold: π^{k−1} (the learner was resumed from logs,
    /// or a policy was installed from a file, after iteration k − 1's
    /// update) or a cross-fitted fold not yet trained.
    fn lacks_held_out_policy(&self, cx: &Context<'_>) -> bool {
        if cx.config.sigma_estimate != SigmaEstimate::HeldOut || !cx.method.injects_disturbance() {
            return false;
        }
        if cross_fits(cx) {
            return self.cross_fit.len() < 2;
        }
        let k = cx.k;
        self.policy_iteration != Some(k - 1) && !matches!(&self.previous, Some((tag, _)) if *tag == k)
    }

    /// A trainer for the policy the held-out estimate still lacks
    /// ([`SigmaEstimator::lacks_held_out_policy`]), so that a caller working
    /// in slices trains it in slices; `None` when nothing needs training.
    /// Without an earlier policy ([`cross_fits`]) each call returns the
    /// trainer of the next fold not yet trained; a fold without data is
    /// filed as `None` here and the next fold's trainer returned.
    pub fn next_trainer(&mut self, cx: &Context<'_>) -> Option<Trainer> {
        if !self.lacks_held_out_policy(cx) {
            return None;
        }
        if cross_fits(cx) {
            while self.cross_fit.len() < 2 {
                let trainer = cross_fit_training_data(cx, self.cross_fit.len())
                    .and_then(|(data, seed)| Trainer::new(&cx.config.policy, data, seed).ok());
                if trainer.is_some() {
                    return trainer;
                }
                self.cross_fit.push(None);
            }
            return None;
        }
        let (data, seed) = held_out_training_data(cx)?;
        Trainer::new(&cx.config.policy, data, seed).ok()
    }

    /// Keep the policy trained by [`SigmaEstimator::next_trainer`]'s
    /// trainer: π^{k−1}, or the next cross-fitted fold's.
    pub fn file_trained(&mut self, cx: &Context<'_>, trainer: Trainer) {
        let (policy, _) = trainer.finish();
        if cross_fits(cx) {
            self.cross_fit.push(Some(policy));
        } else {
            self.previous = Some((cx.k, Some(policy)));
        }
    }

    /// `Σ_{k+1}` by Eq. (rw_dart_disturbance), solved as Eq. (loss_dart):
    ///
    /// `Σ̂ = Σ_e w_e · (1/T_e) Σ_t (π(s_t) − a_t^D)(π(s_t) − a_t^D)ᵀ / Σ_e w_e`
    ///
    /// over this iteration's trajectories `τ_k^e` (`cx.k`), each weighted by
    /// its weight among all data so far (`w_e`: the policy update's weights,
    /// one normalising constant: `docs/decisions.md`, "Σ weights"), with the
    /// residuals of `π^{k−1}` (held out, the default; cross-fitted halves
    /// where no earlier policy exists) or `π^k` (in sample) as
    /// [`super::MethodConfig::sigma_estimate`] says, then scaled by α
    /// (`disturbance_scale`) and capped. An iteration that weighs less than
    /// the run's average (`w̄`) moves Σ in proportion and keeps `Σ_k` for the
    /// rest ([`next_sigma`]). Methods without disturbance keep Σ = 0; when no
    /// trajectory of this iteration has weight, Σ stays as it is.
    pub fn estimate(&self, cx: &Context<'_>) -> SigmaUpdate {
        let zero = SigmaUpdate { disturbance: Disturbance::zero(cx.action_dim), held_out: false };
        if !cx.method.injects_disturbance() {
            return zero;
        }
        let held_out = match cx.config.sigma_estimate {
            SigmaEstimate::HeldOut if cross_fits(cx) => self.cross_fit_policies(cx).map(ResidualSource::CrossFit),
            SigmaEstimate::HeldOut => self.held_out_policy(cx).map(ResidualSource::Policy),
            SigmaEstimate::InSample => None,
        };
        let is_held_out = held_out.is_some();
        let Some(source) = held_out.or_else(|| cx.policy.map(|p| ResidualSource::Policy(Cow::Borrowed(p)))) else {
            return zero;
        };
        let achievements: Vec<f64> = cx.dataset.trajectories.iter().map(|t| t.achievement()).collect();
        let all_weights = cx.weights(&achievements);
        let w_bar = mean_weight(&all_weights);
        let (mut residuals, mut weights) = (Vec::new(), Vec::new());
        for (t, w) in cx.dataset.trajectories.iter().zip(&all_weights) {
            if t.header.iteration == cx.k {
                residuals.push(source.residuals(t));
                weights.push(*w);
            }
        }
        if weights.iter().all(|w| *w <= 0.0) {
            return SigmaUpdate { disturbance: cx.disturbance.clone(), held_out: false };
        }
        let sigma = next_sigma(&residuals, &weights, w_bar, cx.config.disturbance_scale, &cx.disturbance.sigma);
        SigmaUpdate {
            disturbance: Disturbance::new(sigma).capped(cx.config.max_disturbance_trace),
            held_out: is_held_out,
        }
    }

    /// The two cross-fitted policies of the held-out estimate of an
    /// iteration without an earlier policy ([`cross_fits`]), trained here
    /// for the folds [`SigmaEstimator::next_trainer`] did not train; `None`
    /// when a fold has no data or its training fails (the estimate is then
    /// in sample, as the record says).
    fn cross_fit_policies<'a>(&'a self, cx: &Context<'_>) -> Option<[Cow<'a, Policy>; 2]> {
        let fold = |f: usize| -> Option<Cow<'a, Policy>> {
            match self.cross_fit.get(f) {
                Some(held) => held.as_ref().map(Cow::Borrowed),
                None => {
                    let (data, seed) = cross_fit_training_data(cx, f)?;
                    let (policy, _) = crate::policy::train(&cx.config.policy, data, seed).ok()?;
                    Some(Cow::Owned(policy))
                }
            }
        };
        Some([fold(0)?, fold(1)?])
    }

    /// `π^{k−1}` for the held-out Σ estimate of iteration `k`: the policy
    /// the learner replaced in iteration `k`'s update or, when it did not
    /// see that update (a run resumed from its logs, a policy installed from
    /// a file), the same policy trained again from the trajectories of
    /// iterations `< k` with iteration `k − 1`'s seed, bit for bit what the
    /// uninterrupted run had (trained here unless
    /// [`SigmaEstimator::next_trainer`] did it already). `None` at `k = 0`
    /// and when no data was in scope (such an iteration is cross-fitted
    /// instead, [`cross_fits`]), or when that training fails (which the
    /// training of π^k on a superset of the data would have done first; the
    /// estimate is then in sample and the iteration's record says so,
    /// [`super::IterationRecord::next_sigma_held_out`]).
    fn held_out_policy<'a>(&'a self, cx: &Context<'_>) -> Option<Cow<'a, Policy>> {
        let k = cx.k;
        if k == 0 {
            return None;
        }
        if let Some((tag, before)) = &self.previous
            && *tag == k
        {
            return before.as_ref().map(Cow::Borrowed);
        }
        let (data, seed) = held_out_training_data(cx)?;
        let (policy, _) = crate::policy::train(&cx.config.policy, data, seed).ok()?;
        Some(Cow::Owned(policy))
    }
}

/// Whether iteration `cx.k`'s held-out Σ estimate is cross-fitted on its
/// own trajectories ([`cross_fit_fold`]) because no earlier policy exists:
/// at `k = 0`, and for DART* while no earlier trajectory passed.
pub(super) fn cross_fits(cx: &Context<'_>) -> bool {
    let earlier: Vec<&Trajectory> = cx.dataset.trajectories.iter().filter(|t| t.header.iteration < cx.k).collect();
    let achievements: Vec<f64> = earlier.iter().map(|t| t.achievement()).collect();
    let weights = cx.weights(&achievements);
    !earlier.iter().zip(&weights).any(|(t, w)| *w > 0.0 && !t.is_empty())
}

/// The data and seed that train the cross-fitted policy of fold `f` for the
/// held-out estimate of an iteration without an earlier policy
/// ([`cross_fits`]): this iteration's trajectories cut to their steps in
/// fold `f` ([`cross_fit_fold`]), weighted as they are among themselves (as
/// π^k's training weighs them when they are all its data), with a seed of
/// its own. `None` when none has weight.
fn cross_fit_training_data(cx: &Context<'_>, f: usize) -> Option<(TrainingData, u64)> {
    let k = cx.k;
    let parts: Vec<Trajectory> =
        cx.dataset.trajectories.iter().filter(|t| t.header.iteration == k).map(|t| fold_part(t, f)).collect();
    let parts: Vec<&Trajectory> = parts.iter().collect();
    let (data, _, _) = cx.training_data_of(&parts);
    (!data.is_empty()).then(|| (data, derive_seed(cx.seed, "cross-fit", &[k as u64, f as u64])))
}

/// The data and seed that train π^{k−1} again: the trajectories of
/// iterations `< k`, weighted as iteration k − 1's update weighed them, with
/// iteration k − 1's training seed. `None` when none has weight.
fn held_out_training_data(cx: &Context<'_>) -> Option<(TrainingData, u64)> {
    let k = cx.k;
    let earlier: Vec<&Trajectory> = cx.dataset.trajectories.iter().filter(|t| t.header.iteration < k).collect();
    let (data, _, _) = cx.training_data_of(&earlier);
    (!data.is_empty()).then(|| (data, derive_seed(cx.seed, "train", &[k as u64 - 1])))
}

/// The trajectories of an iteration without an earlier policy (k = 0, and
/// DART* while nothing passed; [`super::Learner::cross_fits`]) are cut into this
/// many contiguous blocks of (nearly) equal length, alternately in fold 0
/// and fold 1, for the cross-fitted held-out estimate (`docs/decisions.md`
/// §5): each fold
/// holds a share of every phase of an episode, and a held-out state is
/// more than one step from a trained one except at the block ends.
pub const CROSS_FIT_BLOCKS: usize = 6;

/// The fold (0 or 1) of step `t` of a trajectory of `len` steps: block
/// `⌊t · B / len⌋` of the `B` = [`CROSS_FIT_BLOCKS`] (or of `len` blocks of
/// one step, for a trajectory shorter than that), taken modulo 2.
pub fn cross_fit_fold(t: usize, len: usize) -> usize {
    let len = len.max(1);
    (t * CROSS_FIT_BLOCKS.min(len) / len) % 2
}

/// `tau` cut to its steps in fold `f` ([`cross_fit_fold`]); header and
/// footer (hence the achievement and the weight) unchanged.
fn fold_part(tau: &Trajectory, f: usize) -> Trajectory {
    let n = tau.len();
    // `push` keeps the footer's step count that of the part.
    let mut part = Trajectory { footer: tau.footer.clone(), ..Trajectory::new(tau.header.clone()) };
    for t in (0..n).filter(|&t| cross_fit_fold(t, n) == f) {
        part.push(tau.obs_at(t), tau.label_at(t), tau.executed_at(t), tau.flags[t]);
    }
    part
}

/// The policies whose residuals estimate Σ_{k+1}.
enum ResidualSource<'a> {
    /// One policy for every state: π^{k−1} (held out) or π^k (in sample).
    Policy(Cow<'a, Policy>),
    /// Held out without an earlier policy ([`cross_fits`]): the
    /// policies trained on fold 0 and on fold 1 of the iteration's states;
    /// each state's residual is that of the policy trained on the other fold.
    CrossFit([Cow<'a, Policy>; 2]),
}

impl ResidualSource<'_> {
    /// The residuals `π(s_t) − a_t^D` of Eq. (loss_dart) along `tau`.
    fn residuals(&self, tau: &Trajectory) -> Residuals {
        match self {
            ResidualSource::Policy(policy) => residuals(policy, tau),
            ResidualSource::CrossFit(folds) => {
                let [r0, r1] = [residuals(&folds[0], tau), residuals(&folds[1], tau)];
                let (n, d) = (tau.len(), r0.dim);
                let mut values = Vec::with_capacity(n * d);
                for t in 0..n {
                    // A state of fold 0 is held out from the policy of fold 1.
                    let from = if cross_fit_fold(t, n) == 0 { &r1 } else { &r0 };
                    values.extend_from_slice(&from.values[t * d..(t + 1) * d]);
                }
                Residuals { values, dim: d }
            }
        }
    }
}

/// `π_θ(s_t) − a_t^D` along a trajectory: the residuals of Eq. (loss_dart).
pub fn residuals(policy: &Policy, tau: &Trajectory) -> Residuals {
    let n = tau.len();
    let pred = policy.forward_batch(&tau.obs, n);
    let values = pred.iter().zip(&tau.labels).map(|(p, a)| (*p - *a) as f64).collect();
    Residuals { values, dim: tau.header.action_dim }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alg1::{Learner, Method, MethodConfig, quick_config, run};
    use crate::dataset::Dataset;
    use crate::linalg::Matrix;
    use crate::registry::TaskKind;

    #[test]
    fn held_out_and_in_sample_estimates_differ_from_the_first_iteration_on() {
        let held = quick_config();
        let inside = MethodConfig { sigma_estimate: SigmaEstimate::InSample, ..quick_config() };
        for method in [Method::TawDi, Method::DartAll, Method::DartStar] {
            let a = run(&mut TaskKind::Reaching.scenario(), method, &held, 3);
            let b = run(&mut TaskKind::Reaching.scenario(), method, &inside, 3);
            // Σ_1: the cross-fitted halves against π^0 on its own data;
            // Σ_2: π^0 (which never saw τ_1) against π^1 (trained on it).
            for k in 0..2 {
                let (ha, hb) = (a.iterations[k].next_sigma_trace, b.iterations[k].next_sigma_trace);
                assert!(ha > 0.0 && hb > 0.0 && ha != hb, "{method}, k = {k}: {ha} vs {hb}");
            }
            // The records say which estimate each Σ_{k+1} is.
            let held: Vec<bool> = a.iterations.iter().map(|it| it.next_sigma_held_out).collect();
            assert_eq!(held, [true, true, true], "{method}");
            assert!(b.iterations.iter().all(|it| !it.next_sigma_held_out), "{method}");
        }
        let bc = run(&mut TaskKind::Reaching.scenario(), Method::BcAll, &held, 3);
        assert!(bc.iterations.iter().all(|it| !it.next_sigma_held_out));
    }

    #[test]
    fn cross_fit_folds_are_alternate_contiguous_blocks_of_half_the_steps() {
        for len in [6, 7, 100, 600, 601] {
            let folds: Vec<usize> = (0..len).map(|t| cross_fit_fold(t, len)).collect();
            let switches = folds.windows(2).filter(|w| w[0] != w[1]).count();
            assert_eq!(switches, CROSS_FIT_BLOCKS - 1, "len {len}");
            assert_eq!(folds[0], 0);
            let in_0 = folds.iter().filter(|f| **f == 0).count();
            assert!(in_0.abs_diff(len - in_0) <= 2, "len {len}: {in_0} of {len} in fold 0");
        }
        // Too short for six blocks: still two folds, never a panic.
        assert_eq!((0..3).map(|t| cross_fit_fold(t, 3)).collect::<Vec<_>>(), [0, 1, 0]);
        assert_eq!(cross_fit_fold(0, 0), 0);
    }

    #[test]
    fn sigma_1_takes_each_states_residual_from_the_fold_policy_that_did_not_see_it() {
        let cfg = quick_config();
        let seed = 4;
        let r = run(&mut TaskKind::Reaching.scenario(), Method::DartAll, &cfg, seed);
        let first: Vec<&Trajectory> = r.dataset.trajectories.iter().filter(|t| t.header.iteration == 0).collect();
        // By hand: train on each fold's steps, predict the other fold's.
        let fold_policy = |f: usize| {
            let mut data = TrainingData::new(first[0].header.obs_dim, first[0].header.action_dim);
            for tau in &first {
                let n = tau.len();
                for t in (0..n).filter(|&t| cross_fit_fold(t, n) == f) {
                    data.obs.extend_from_slice(&tau.obs[t * data.obs_dim..(t + 1) * data.obs_dim]);
                    data.labels.extend_from_slice(&tau.labels[t * data.action_dim..(t + 1) * data.action_dim]);
                }
            }
            crate::policy::train(&cfg.policy, data, derive_seed(seed, "cross-fit", &[0, f as u64])).unwrap().0
        };
        let folds = [fold_policy(0), fold_policy(1)];
        let mut sigma = Matrix::zeros(first[0].header.action_dim);
        for tau in &first {
            let n = tau.len();
            let mut s_e = Matrix::zeros(sigma.dim);
            for t in 0..n {
                let other = &folds[1 - cross_fit_fold(t, n)];
                let pred = other.forward_batch(&tau.obs[t * other.obs_dim()..(t + 1) * other.obs_dim()], 1);
                let d: Vec<f64> = pred
                    .iter()
                    .zip(&tau.labels[t * sigma.dim..(t + 1) * sigma.dim])
                    .map(|(p, a)| (*p - *a) as f64)
                    .collect();
                s_e.add_outer(&d, 1.0 / n as f64);
            }
            for (s, v) in sigma.data.iter_mut().zip(&s_e.data) {
                *s += v / first.len() as f64;
            }
        }
        sigma.scale(cfg.disturbance_scale);
        let by_hand = Disturbance::new(sigma).capped(cfg.max_disturbance_trace).trace();
        let got = r.iterations[0].next_sigma_trace;
        assert!((got - by_hand).abs() <= 1e-9 * by_hand.max(1e-12), "{got} vs {by_hand}");
        // Not the cap (which any estimate would meet), and not π^0 on the
        // states it was trained on.
        assert!(cfg.max_disturbance_trace.is_none_or(|cap| by_hand < cap), "{by_hand} is at the cap");
        let inside = run(
            &mut TaskKind::Reaching.scenario(),
            Method::DartAll,
            &MethodConfig { sigma_estimate: SigmaEstimate::InSample, ..cfg.clone() },
            seed,
        );
        assert!(inside.iterations[0].next_sigma_trace < got, "{} vs {got}", inside.iterations[0].next_sigma_trace);
    }

    #[test]
    fn dart_star_cross_fits_the_first_iteration_anything_passed_in() {
        let cfg = MethodConfig { optimal_threshold: 0.0, ..quick_config() };
        let r = run(&mut TaskKind::Reaching.scenario(), Method::BcAll, &cfg, 8);
        let (od, ad) = (r.dataset.trajectories[0].header.obs_dim, r.dataset.trajectories[0].header.action_dim);
        let mut learner = Learner::new(Method::DartStar, cfg, 8, od, ad);
        for k in 0..2 {
            for (e, tau) in r.dataset.trajectories.iter().filter(|t| t.header.iteration == k).enumerate() {
                let mut tau = tau.clone();
                // Nothing passes the threshold in iteration 0; both do in 1.
                tau.footer.achievement = if k == 0 { -1.0 } else { 1.0 };
                learner.add_trajectory(tau, e);
            }
            assert!(learner.cross_fits(), "k = {k}");
            learner.update_policy();
            learner.update_disturbance();
            learner.end_iteration();
        }
        let [first, second] = [&learner.history()[0], &learner.history()[1]];
        assert!(first.next_sigma_trace == 0.0 && !first.next_sigma_held_out, "nothing had weight: Σ kept");
        assert!(second.next_sigma_trace > 0.0 && second.next_sigma_held_out, "cross-fitted on iteration 1");
        // With passing trajectories behind it, iteration 2 uses π^1.
        assert!(!learner.cross_fits());
    }

    #[test]
    fn a_resumed_learner_makes_the_held_out_estimate_the_uninterrupted_run_made() {
        let cfg = quick_config();
        let sc = TaskKind::Reaching.scenario();
        let (od, ad) = (sc.task.obs_dim(), sc.task.action_dim());
        for method in [Method::TawDi, Method::DartStar] {
            let r = run(&mut TaskKind::Reaching.scenario(), method, &cfg, 5);
            let k = 2;
            let dataset = Dataset {
                trajectories: r.dataset.trajectories.iter().filter(|t| t.header.iteration <= k).cloned().collect(),
            };
            let sigma_k = Disturbance::new(Matrix::from_rows(&r.iterations[k].sigma));
            let mut resumed =
                Learner::new(method, cfg.clone(), 5, od, ad).resume(r.iterations[..k].to_vec(), dataset, sigma_k);
            resumed.update_policy();
            resumed.update_disturbance();
            // π^{k−1} is trained again from iterations < k: the same bits.
            assert_eq!(resumed.disturbance().trace(), r.iterations[k].next_sigma_trace, "{method}");
        }
    }
}
