//! Trajectory weights from task achievement.
//!
//! Implements Eq. (distribution_optimality_variable):
//! `p(o=1|τ) = α exp(−c(τ))`.
//!
//! Symbols → code: the cost `c(τ)` is written through the task achievement
//! `R(τ)` (`achievements[e]`) and a temperature `β` as
//! `c(τ) = (max_j R_j − R(τ)) / β`, and the normalising constant `α` is 1:
//! the best trajectory in scope has `p(o=1|τ) = 1`, every other less, so a
//! weight is the probability itself (`docs/decisions.md` §20):
//!
//! ```text
//! w_e = exp((R_e − max_j R_j) / β)
//! ```
//!
//! `β` follows a [`TemperatureRule`]: by default it is a multiple of the
//! standard deviation of the achievements in scope (scale-free: the same
//! rule on every task, fixed before any run, `docs/decisions.md` §20).
//! `β → ∞` gives uniform weights (exactly 1.0 each), which turns TAW-BC into
//! BC° and TAW-DI into DART°.
//!
//! ```
//! let w = tawdi::weighting::achievement_weights(&[1.0, 0.0], 1.0);
//! assert_eq!(w[0], 1.0);
//! assert!((w[0] / w[1] - std::f64::consts::E).abs() < 1e-12);
//! ```

use serde::{Deserialize, Serialize};

/// How the temperature `β` of Eq. (distribution_optimality_variable) is
/// set from a configuration's `temperature` value (`docs/decisions.md` §20).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TemperatureRule {
    /// `β = temperature × sd(R)`, the population standard deviation of the
    /// finite achievements in scope: a trajectory one standard deviation
    /// below the best weighs `e^{−1/temperature}` of it, on any task and in
    /// any unit. No spread (fewer than two distinct achievements) gives
    /// `β = ∞`: uniform weights.
    #[default]
    AchievementSd,
    /// `β = temperature`, in the task's achievement units (the rule of
    /// files written before the field existed).
    Absolute,
}

impl TemperatureRule {
    /// The rule of a configuration written before the field existed.
    pub fn of_older_files() -> Self {
        TemperatureRule::Absolute
    }

    /// `β` for the achievements in scope.
    pub fn beta(self, temperature: f64, achievements: &[f64]) -> f64 {
        match self {
            TemperatureRule::Absolute => temperature,
            TemperatureRule::AchievementSd => {
                let sd = achievement_sd(achievements);
                if sd > 0.0 && sd.is_finite() { temperature * sd } else { f64::INFINITY }
            }
        }
    }
}

/// Population standard deviation of the finite achievements (0 for fewer
/// than two).
pub fn achievement_sd(achievements: &[f64]) -> f64 {
    let finite: Vec<f64> = achievements.iter().copied().filter(|r| r.is_finite()).collect();
    if finite.len() < 2 {
        return 0.0;
    }
    let n = finite.len() as f64;
    let mean = finite.iter().sum::<f64>() / n;
    (finite.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>() / n).sqrt()
}

/// `p(o=1|τ_e) = exp((R_e − max_j R_j) / β)` for the achievements in scope.
///
/// Non-finite achievements get weight 0 (a failed or corrupt episode teaches
/// nothing); if no achievement is finite, all weights are 0. A temperature of
/// `f64::INFINITY` gives uniform weights of exactly 1.0; the best trajectory
/// always has exactly 1.0.
///
/// Implements Eq. (distribution_optimality_variable) with
/// `c(τ) = (max R − R(τ))/β` and `α = 1`.
pub fn achievement_weights(achievements: &[f64], temperature: f64) -> Vec<f64> {
    assert!(temperature > 0.0, "temperature β must be positive, got {temperature}");
    let finite: Vec<bool> = achievements.iter().map(|r| r.is_finite()).collect();
    if temperature.is_infinite() {
        return finite.iter().map(|&f| if f { 1.0 } else { 0.0 }).collect();
    }
    let r_max = achievements.iter().copied().filter(|r| r.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    achievements
        .iter()
        .map(|&r| if r.is_finite() { crate::math::exp((r - r_max) / temperature) } else { 0.0 })
        .collect()
}

/// The threshold filter of the starred baselines (BC*, DART*): weight 1 for a
/// trajectory whose achievement is at least `threshold`, 0 otherwise.
pub fn threshold_weights(achievements: &[f64], threshold: f64) -> Vec<f64> {
    achievements.iter().map(|&r| if r.is_finite() && r >= threshold { 1.0 } else { 0.0 }).collect()
}

/// The share of the total weight held by the trajectories of
/// `demonstrator`: `Σ_{τ of d} w_τ / Σ_τ w_τ` over `trajectories` zipped
/// with their `weights` (NaN when no trajectory has weight). How much of
/// the policy's training comes from, e.g., the sub-optimal demonstrator.
pub fn weight_share(trajectories: &[crate::dataset::Trajectory], weights: &[f64], demonstrator: &str) -> f64 {
    let total: f64 = weights.iter().sum();
    let mine: f64 =
        trajectories.iter().zip(weights).filter(|(t, _)| t.header.demonstrator == demonstrator).map(|(_, w)| w).sum();
    if total > 0.0 { mine / total } else { f64::NAN }
}

/// Effective sample size `(Σw)² / Σw²` of a set of weights: how many
/// trajectories the weighted set is worth.
pub fn effective_sample_size(weights: &[f64]) -> f64 {
    let s: f64 = weights.iter().sum();
    let s2: f64 = weights.iter().map(|w| w * w).sum();
    if s2 == 0.0 { 0.0 } else { s * s / s2 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn uniform_at_infinite_temperature() {
        let w = achievement_weights(&[3.0, -1.0, 0.5], f64::INFINITY);
        assert_eq!(w, vec![1.0, 1.0, 1.0]);
    }

    #[test]
    fn equal_achievements_give_exact_ones() {
        let w = achievement_weights(&[0.25; 4], 0.1);
        assert_eq!(w, vec![1.0; 4]);
    }

    #[test]
    fn order_and_ratio_follow_exp() {
        let w = achievement_weights(&[0.0, -0.1, -0.3], 0.1);
        assert!(w[0] > w[1] && w[1] > w[2]);
        assert!((w[0] / w[2] - libm::exp(3.0)).abs() < 1e-9);
    }

    #[test]
    fn non_finite_gets_zero() {
        let w = achievement_weights(&[1.0, f64::NAN, 1.0], 1.0);
        assert_eq!(w[1], 0.0);
        assert!(w[0] > 0.0);
        assert_eq!(achievement_weights(&[f64::NAN], 1.0), vec![0.0]);
    }

    #[test]
    fn the_sd_rule_sets_beta_from_the_spread_and_no_spread_is_uniform() {
        let rule = TemperatureRule::AchievementSd;
        // Two classes 2 apart: sd = 1, so the lower weighs e^{−2/m}.
        let rs = [3.0, 1.0, 3.0, 1.0];
        assert_eq!(rule.beta(1.0, &rs), 1.0);
        assert_eq!(rule.beta(0.5, &rs), 0.5);
        let w = achievement_weights(&rs, rule.beta(1.0, &rs));
        assert!((w[1] - libm::exp(-2.0)).abs() < 1e-15, "{w:?}");
        assert_eq!(rule.beta(1.0, &[2.0, 2.0]), f64::INFINITY);
        assert_eq!(rule.beta(1.0, &[2.0, f64::NAN]), f64::INFINITY);
        assert_eq!(TemperatureRule::Absolute.beta(7.0, &rs), 7.0);
    }

    #[test]
    fn threshold_filter() {
        assert_eq!(threshold_weights(&[0.9, 0.2, 0.5], 0.5), vec![1.0, 0.0, 1.0]);
    }

    proptest! {
        #[test]
        fn weights_are_probabilities_with_the_best_at_one(
            rs in proptest::collection::vec(-1e6f64..1e6, 1..30),
            beta in 1e-3f64..1e3,
        ) {
            let w = achievement_weights(&rs, beta);
            prop_assert!(w.iter().all(|x| (0.0..=1.0).contains(x)));
            let best = rs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            for (r, w) in rs.iter().zip(&w) {
                if *r == best { prop_assert_eq!(*w, 1.0); }
            }
        }

        /// The sd rule is scale-free: achievements in other units (× c, + b)
        /// give the same weights.
        #[test]
        fn the_sd_rule_gives_the_same_weights_in_any_unit(
            rs in proptest::collection::vec(-1e3f64..1e3, 2..20),
            scale in 1e-2f64..1e2,
            shift in -1e3f64..1e3,
        ) {
            let rule = TemperatureRule::AchievementSd;
            let w = achievement_weights(&rs, rule.beta(1.0, &rs));
            let moved: Vec<f64> = rs.iter().map(|r| r * scale + shift).collect();
            let v = achievement_weights(&moved, rule.beta(1.0, &moved));
            for (a, b) in w.iter().zip(&v) {
                prop_assert!((a - b).abs() < 1e-6, "{} vs {}", a, b);
            }
        }
    }

    #[test]
    fn weight_share_is_the_demonstrators_part_of_the_total() {
        use crate::dataset::{EpisodeHeader, Rollout, Trajectory};
        let tau = |d: &str| Trajectory::new(EpisodeHeader::new("reaching", d, Rollout::Demonstrator, 2, 2));
        let ts = [tau("optimal"), tau("sub_optimal"), tau("sub_optimal")];
        assert_eq!(weight_share(&ts, &[2.0, 1.0, 1.0], "sub_optimal"), 0.5);
        assert_eq!(weight_share(&ts, &[2.0, 1.0, 1.0], "optimal"), 0.5);
        assert_eq!(weight_share(&ts, &[2.0, 1.0, 1.0], "human"), 0.0);
        assert!(weight_share(&ts, &[0.0; 3], "optimal").is_nan());
    }
}
