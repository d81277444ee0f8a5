//! The protocol and hyperparameters of one run of Alg. 1.

use serde::{Deserialize, Serialize};

use super::SigmaEstimate;
use crate::policy::PolicyConfig;
use crate::weighting::TemperatureRule;

/// The experiment protocol and hyperparameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MethodConfig {
    /// Iterations K (paper: 10).
    pub iterations: usize,
    /// Episodes per iteration E (paper: 2, one per demonstrator).
    pub episodes_per_iteration: usize,
    /// Test episodes of each iteration's policy (paper: 3).
    pub tests_per_iteration: usize,
    /// The temperature value of the weights: `β` itself or its multiple of
    /// the achievements' spread, as [`MethodConfig::temperature_rule`] says.
    pub temperature: f64,
    /// How `β` follows from [`MethodConfig::temperature`] (default: a
    /// multiple of sd(R), `docs/decisions.md` §20). A file written before
    /// this field existed gave β in achievement units, so a missing field
    /// reads as [`TemperatureRule::Absolute`].
    #[serde(default = "TemperatureRule::of_older_files")]
    pub temperature_rule: TemperatureRule,
    /// Achievement at or above which a demonstration is optimal (BC*, DART*).
    pub optimal_threshold: f64,
    /// Optional cap on tr(Σ) (none by default on every task: neither the
    /// paper nor DART's reference caps Σ, `docs/decisions.md` §20).
    pub max_disturbance_trace: Option<f64>,
    /// Multiplier on the estimated Σ (DART's α; 1 = the estimate itself).
    pub disturbance_scale: f64,
    /// Whose residuals estimate Σ (default held out, `docs/decisions.md` §17).
    /// A file written before this field existed was made with the in-sample
    /// estimate, so a missing field reads as [`SigmaEstimate::InSample`].
    #[serde(default = "SigmaEstimate::of_older_files")]
    pub sigma_estimate: SigmaEstimate,
    pub policy: PolicyConfig,
}

impl Default for MethodConfig {
    fn default() -> Self {
        Self {
            iterations: 10,
            episodes_per_iteration: 2,
            tests_per_iteration: 3,
            temperature: 1.0,
            temperature_rule: TemperatureRule::AchievementSd,
            optimal_threshold: 0.0,
            max_disturbance_trace: None,
            disturbance_scale: 1.0,
            sigma_estimate: SigmaEstimate::HeldOut,
            policy: PolicyConfig::default(),
        }
    }
}

impl MethodConfig {
    /// The paper's protocol with a task's suggested β, threshold and cap.
    ///
    /// `β` for the trajectories in scope with achievements `achievements`
    /// is [`MethodConfig::beta`].
    pub fn for_task(defaults: &crate::task::TaskDefaults) -> Self {
        Self {
            temperature: defaults.temperature,
            temperature_rule: defaults.temperature_rule,
            optimal_threshold: defaults.optimal_threshold,
            max_disturbance_trace: defaults.max_disturbance_trace,
            tests_per_iteration: defaults.tests_per_iteration,
            ..Self::default()
        }
    }
}

impl MethodConfig {
    /// `β` of Eq. (distribution_optimality_variable) for the trajectories
    /// in scope, whose achievements are `achievements`
    /// ([`TemperatureRule::beta`]).
    pub fn beta(&self, achievements: &[f64]) -> f64 {
        self.temperature_rule.beta(self.temperature, achievements)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_estimate_names_round_trip_and_a_config_from_before_the_field_reads_as_in_sample() {
        for e in SigmaEstimate::ALL {
            assert_eq!(SigmaEstimate::from_name(e.name()), Some(e));
        }
        assert_eq!(SigmaEstimate::from_name("in_sample"), Some(SigmaEstimate::InSample));
        assert_eq!(SigmaEstimate::from_name("held out"), None);
        // Files without the field were written by code that estimated in sample.
        let old: MethodConfig = serde_json::from_str(r#"{"iterations": 3}"#).unwrap();
        assert_eq!(old.sigma_estimate, SigmaEstimate::InSample);
        assert_eq!(MethodConfig::default().sigma_estimate, SigmaEstimate::HeldOut);
        let fresh: MethodConfig =
            serde_json::from_str(&serde_json::to_string(&MethodConfig::default()).unwrap()).unwrap();
        assert_eq!(fresh, MethodConfig::default());
        assert_eq!(old.temperature_rule, TemperatureRule::Absolute);
        assert_eq!(MethodConfig::default().temperature_rule, TemperatureRule::AchievementSd);
        let c: MethodConfig = serde_json::from_str(r#"{"sigma_estimate": "in_sample"}"#).unwrap();
        assert_eq!(c.sigma_estimate, SigmaEstimate::InSample);
        assert!(serde_json::from_str::<MethodConfig>(r#"{"sigma_estimate": "both"}"#).is_err());
    }
}
