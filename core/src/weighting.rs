//! Trajectory weights from task achievement.
//!
//! Implements Eq. (distribution_optimality_variable):
//! `p(o=1|τ) = α exp(−c(τ))`.
//!
//! Symbols → code: the cost `c(τ)` is written through the task achievement
//! `R(τ)` (`achievements[e]`) and a temperature `β` (`temperature`) as
//! `c(τ) = −R(τ)/β`; the normalising constant `α` is chosen so that the
//! weights have mean 1 over the trajectories in scope:
//!
//! ```text
//! w_e = exp((R_e − max_j R_j) / β) / mean_j exp((R_j − max_j R_j) / β)
//! ```
//!
//! Subtracting `max R` changes nothing after normalisation but keeps `exp`
//! from overflowing. `β → ∞` gives uniform weights (exactly 1.0 each), which
//! turns TAW-BC into BC° and TAW-DI into DART°. See `docs/decisions.md`.
//!
//! ```
//! let w = tawdi::weighting::achievement_weights(&[1.0, 0.0], 1.0);
//! assert!((w[0] + w[1] - 2.0).abs() < 1e-12);
//! assert!((w[0] / w[1] - std::f64::consts::E).abs() < 1e-12);
//! ```

/// Mean-1 weights `w_e ∝ exp(R_e / β)` for the achievements in scope.
///
/// Non-finite achievements get weight 0 (a failed or corrupt episode teaches
/// nothing); if no achievement is finite, all weights are 0. A temperature of
/// `f64::INFINITY` gives uniform weights of exactly 1.0.
///
/// Implements Eq. (distribution_optimality_variable) with `c(τ) = −R(τ)/β`.
pub fn achievement_weights(achievements: &[f64], temperature: f64) -> Vec<f64> {
    assert!(temperature > 0.0, "temperature β must be positive, got {temperature}");
    let finite: Vec<bool> = achievements.iter().map(|r| r.is_finite()).collect();
    let num_finite = finite.iter().filter(|f| **f).count();
    if num_finite == 0 {
        return vec![0.0; achievements.len()];
    }
    if temperature.is_infinite() {
        return finite.iter().map(|&f| if f { 1.0 } else { 0.0 }).collect();
    }
    let r_max = achievements.iter().copied().filter(|r| r.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    let unnormalised: Vec<f64> = achievements
        .iter()
        .map(|&r| if r.is_finite() { crate::math::exp((r - r_max) / temperature) } else { 0.0 })
        .collect();
    // The best trajectory has weight exp(0) = 1, so the sum is ≥ 1: no 0/0.
    let mean = unnormalised.iter().sum::<f64>() / achievements.len() as f64;
    unnormalised.iter().map(|w| w / mean).collect()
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
    fn threshold_filter() {
        assert_eq!(threshold_weights(&[0.9, 0.2, 0.5], 0.5), vec![1.0, 0.0, 1.0]);
    }

    proptest! {
        #[test]
        fn weights_are_non_negative_with_mean_one(
            rs in proptest::collection::vec(-1e6f64..1e6, 1..30),
            beta in 1e-3f64..1e3,
        ) {
            let w = achievement_weights(&rs, beta);
            prop_assert!(w.iter().all(|x| *x >= 0.0 && x.is_finite()));
            let mean = w.iter().sum::<f64>() / w.len() as f64;
            prop_assert!((mean - 1.0).abs() < 1e-9, "mean {}", mean);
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
