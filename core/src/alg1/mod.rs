//! The iterative loop of Alg. 1 and the methods compared in the paper.
//!
//! ```text
//! for k = 0..K:
//!     for e = 0..E:   collect τ_k^e ~ p(τ, o=1 | π_{θ^D}, ψ_k)      [collection_jobs]
//!     π_{θ^R}^k  ← Eq. (rw_dart_policy)                             [update_policy]
//!     ψ_{k+1}    ← Eq. (rw_dart_disturbance)                        [update_disturbance]
//!     test π^k n times                                              [test_jobs]
//! ```
//!
//! Every method is this loop with two switches: which trajectories count and
//! with what weight ([`Method::selection`]), and whether the demonstrator's
//! actions are disturbed ([`Method::injects_disturbance`]). DAgger, an extra
//! baseline, rolls out the learner and has the demonstrator label its states.
//!
//! [`run`] is the loop as one readable function; [`Session`] is the same loop
//! cut into small ticks for callers with a frame budget (the browser demo).
//! Both are built on the same [`EpisodeJob`]s (`jobs.rs`): an iteration's
//! collection and test episodes are independent, so [`run_on`] hands each
//! phase's jobs to an [`EpisodeRunner`], a scheduler the caller provides
//! (the scenario itself runs them one after the other; `tawdi-threads`'
//! pool on every core). Every schedule gives the same
//! results, bit for bit (tested).

mod config;
mod episode;
mod jobs;
mod learner;
mod method;
mod record;
mod session;
mod sigma;

pub use config::MethodConfig;
pub use episode::{Episode, EpisodeKind, EpisodeSeeds, run_episode};
pub use jobs::{EpisodeJob, EpisodeRunner, ScenarioShape};
pub use learner::{Learner, PolicyMismatch};
pub use method::{Method, Selection, UnknownMethod};
pub(crate) use record::trace_of_rows;
pub use record::{CollectedEpisode, IterationRecord, RunRecord, SplitResidual};
pub use session::{Phase, Session, TickEvent};
pub use sigma::{
    HELD_OUT_STRIDE, SigmaEstimate, held_out_block, held_out_offset, is_held_out, residuals, residuals_where,
};

use crate::task::Scenario;

/// Alg. 1 for one method and one seed, top to bottom, its episodes run one
/// after the other on `scenario`.
pub fn run(scenario: &mut Scenario, method: Method, config: &MethodConfig, seed: u64) -> RunRecord {
    run_on(scenario, method, config, seed)
}

/// Alg. 1 for one method and one seed, each phase's independent episodes
/// run by `runner` (any schedule, the same bits).
///
/// The tests of π^k read only π^k, and nothing of iteration k+1 reads
/// them, so they run beside iteration k+1's collection, training and Σ
/// estimate ([`EpisodeRunner::run_beside`]): on a pool, the serial training
/// overlaps the test episodes. They are filed into iteration k's record
/// ([`Learner::add_tests_of`]), which ends as the loop of the module's
/// header leaves it.
pub fn run_on(runner: &mut dyn EpisodeRunner, method: Method, config: &MethodConfig, seed: u64) -> RunRecord {
    let shape = runner.shape();
    let mut learner = Learner::new(method, config.clone(), seed, shape.obs_dim, shape.action_dim);
    // The test jobs of π^{k-1}, not yet run.
    let mut tests: Vec<EpisodeJob> = Vec::new();
    for k in 0..config.iterations {
        let tested = runner.run_beside(&tests, &mut |runner: &mut dyn EpisodeRunner| {
            let collected = runner.run_episodes(&learner.collection_jobs(shape.demonstrators));
            learner.add_collected(collected);
            learner.update_policy();
            learner.update_disturbance();
        });
        if k > 0 {
            learner.add_tests_of(k - 1, &tested);
        }
        tests = learner.test_jobs();
        learner.end_iteration();
    }
    let last_tests = runner.run_episodes(&tests);
    if let Some(k) = config.iterations.checked_sub(1) {
        learner.add_tests_of(k, &last_tests);
    }
    learner.into_record(last_tests)
}

/// A short protocol on the reaching task for the tests of this module.
#[cfg(test)]
pub(crate) fn quick_config() -> MethodConfig {
    let defaults = crate::registry::TaskKind::Reaching.scenario().defaults;
    MethodConfig {
        iterations: 3,
        tests_per_iteration: 2,
        policy: crate::policy::PolicyConfig { epochs: 8, ..Default::default() },
        ..MethodConfig::for_task(&defaults)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::registry::TaskKind;

    #[test]
    fn same_seed_same_run() {
        for method in [Method::TawDi, Method::Dagger] {
            let a = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 9);
            let b = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 9);
            assert_eq!(a.iterations, b.iterations);
            assert_eq!(a.dataset, b.dataset);
            assert_eq!(a.policy, b.policy);
            let c = run(&mut TaskKind::Reaching.scenario(), method, &quick_config(), 10);
            assert_ne!(a.dataset, c.dataset);
        }
    }

    #[test]
    fn records_are_complete_and_disturbance_follows_the_method() {
        let cfg = quick_config();
        for method in Method::ALL {
            let r = run(&mut TaskKind::Reaching.scenario(), method, &cfg, 1);
            assert_eq!(r.iterations.len(), cfg.iterations);
            for (k, it) in r.iterations.iter().enumerate() {
                assert_eq!(it.iteration, k);
                assert_eq!(it.collected_achievements.len(), cfg.episodes_per_iteration);
                assert_eq!(it.test_achievements.len(), cfg.tests_per_iteration);
                assert_eq!(it.policy_weights.len(), (k + 1) * cfg.episodes_per_iteration);
                if !method.injects_disturbance() {
                    assert_eq!(it.sigma_trace, 0.0);
                }
            }
            // Σ_0 = 0 for everyone; disturbance methods then estimate a Σ > 0.
            assert_eq!(r.iterations[0].sigma_trace, 0.0);
            if method.injects_disturbance() {
                assert!(r.iterations[1].sigma_trace > 0.0, "{}", method.name());
                // Executed − label is exactly the injected noise.
                let tau = r.dataset.trajectories.iter().find(|t| t.header.iteration == 1).unwrap();
                assert!(tau.executed.iter().zip(&tau.labels).any(|(x, l)| x != l));
            }
        }
    }

    #[test]
    fn weighting_follows_the_method() {
        let cfg = quick_config();
        let taw = run(&mut TaskKind::Reaching.scenario(), Method::TawBc, &cfg, 2);
        let bc = run(&mut TaskKind::Reaching.scenario(), Method::BcAll, &cfg, 2);
        let star = run(&mut TaskKind::Reaching.scenario(), Method::BcStar, &cfg, 2);
        let last = |r: &RunRecord| r.iterations.last().unwrap().policy_weights.clone();
        assert!(last(&bc).iter().all(|w| *w == 1.0));
        // Episode 0 is the optimal demonstrator, episode 1 the sub-optimal
        // one; weights are p(o=1|τ), the best exactly 1.
        let w = last(&taw);
        assert!(w[0] > 3.0 * w[1] && w[1] > 0.0, "{w:?}");
        assert!(w.iter().all(|w| *w <= 1.0) && w.contains(&1.0), "{w:?}");
        let s = last(&star);
        assert!(s.iter().all(|w| *w == 0.0 || *w == 1.0));
        assert_eq!(s[0], 1.0);
        assert_eq!(s[1], 0.0);
    }

    /// A trajectory a threshold method filters out and one whose weight is
    /// exactly 0 are the same thing to the optimiser: TAW-BC (TAW-DI) with
    /// every sub-optimal weight 0 trains the policy, and estimates the Σ,
    /// of BC* (DART*) on the same data, bit for bit, in the same number of
    /// Adam steps.
    #[test]
    fn taw_with_every_sub_optimal_weight_zero_is_the_starred_method_bit_for_bit() {
        let seed = 11;
        let base = run(&mut TaskKind::Reaching.scenario(), Method::DartAll, &quick_config(), seed);
        let (od, ad) = (base.dataset.trajectories[0].header.obs_dim, base.dataset.trajectories[0].header.action_dim);
        // Two achievement classes 2 apart (sd 1): with β = 10⁻³ · sd the lower
        // weighs exp(−2000) = 0 exactly and the upper exp(0) = 1.
        let cfg = MethodConfig { temperature: 1e-3, optimal_threshold: 0.0, ..quick_config() };
        for (taw, star) in [(Method::TawBc, Method::BcStar), (Method::TawDi, Method::DartStar)] {
            let mut a = Learner::new(taw, cfg.clone(), seed, od, ad);
            let mut b = Learner::new(star, cfg.clone(), seed, od, ad);
            for k in 0..cfg.iterations {
                for (e, tau) in base.dataset.trajectories.iter().filter(|t| t.header.iteration == k).enumerate() {
                    let mut tau = tau.clone();
                    tau.footer.achievement = if e == 0 { 1.0 } else { -1.0 };
                    a.add_trajectory(tau.clone(), e);
                    b.add_trajectory(tau, e);
                }
                for l in [&mut a, &mut b] {
                    l.update_policy();
                    l.update_disturbance();
                    l.end_iteration();
                }
                let (ra, rb) = (&a.history()[k], &b.history()[k]);
                assert_eq!(ra.policy_weights, rb.policy_weights, "{taw} k = {k}: the weights are 1 and 0");
                assert_eq!(a.policy(), b.policy(), "{taw} vs {star}, k = {k}");
                assert_eq!(a.disturbance(), b.disturbance(), "{taw} vs {star}, k = {k}");
                assert_eq!(ra.optimizer_steps, rb.optimizer_steps);
                assert!(ra.optimizer_steps > 0);
            }
            // The uniform method on the same data takes the same steps too.
            let mut c = Learner::new(Method::BcAll, cfg.clone(), seed, od, ad);
            for (e, tau) in base.dataset.trajectories.iter().filter(|t| t.header.iteration == 0).enumerate() {
                c.add_trajectory(tau.clone(), e);
            }
            c.update_policy();
            c.update_disturbance();
            c.end_iteration();
            assert_eq!(c.history()[0].optimizer_steps, a.history()[0].optimizer_steps);
            assert_ne!(c.policy(), Learner::new(star, cfg.clone(), seed, od, ad).policy(), "the test can fail");
        }
        // With a finite β the sub-optimal data counts, and the policies differ.
        let warm = MethodConfig { temperature: 1.0, ..cfg };
        let mut a = Learner::new(Method::TawBc, warm.clone(), seed, od, ad);
        let mut b = Learner::new(Method::BcStar, warm, seed, od, ad);
        for (e, tau) in base.dataset.trajectories.iter().filter(|t| t.header.iteration == 0).enumerate() {
            let mut tau = tau.clone();
            tau.footer.achievement = if e == 0 { 1.0 } else { -1.0 };
            a.add_trajectory(tau.clone(), e);
            b.add_trajectory(tau, e);
        }
        a.update_policy();
        b.update_policy();
        assert_ne!(a.policy(), b.policy());
    }
}
