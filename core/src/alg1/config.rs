//! The protocol and hyperparameters of one run of Alg. 1.

use serde::{Deserialize, Serialize};

use super::SigmaEstimate;
use crate::policy::PolicyConfig;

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
    /// Temperature β of the weights, in achievement units.
    pub temperature: f64,
    /// Achievement at or above which a demonstration is optimal (BC*, DART*).
    pub optimal_threshold: f64,
    /// Optional cap on tr(Σ).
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
    pub fn for_task(defaults: &crate::task::TaskDefaults) -> Self {
        Self {
            temperature: defaults.temperature,
            optimal_threshold: defaults.optimal_threshold,
            max_disturbance_trace: defaults.max_disturbance_trace,
            tests_per_iteration: defaults.tests_per_iteration,
            ..Self::default()
        }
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
        let c: MethodConfig = serde_json::from_str(r#"{"sigma_estimate": "in_sample"}"#).unwrap();
        assert_eq!(c.sigma_estimate, SigmaEstimate::InSample);
        assert!(serde_json::from_str::<MethodConfig>(r#"{"sigma_estimate": "both"}"#).is_err());
    }
}
