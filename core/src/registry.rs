//! The tasks this crate provides: one line per task.
//!
//! [`TaskKind`] names a task everywhere above the parsing edge (CLI
//! arguments, configuration files and URLs parse to it; nothing below
//! matches on task names). For each kind the registry hands out the
//! cheap facts ([`TaskKind::info`]) and the task with its demonstrators
//! ([`TaskKind::scenario`]), also with the paper's demonstration noise σ
//! set ([`TaskKind::scenario_with_noise`], [`TaskKind::demonstration_noise`]).
//!
//! Adding a task: a module implementing [`Task`](crate::task::Task) and
//! [`Demonstrator`](crate::task::Demonstrator) with an `info()`, a
//! `scenario()` and a `scenario_with_noise(σ)`, one variant here with its
//! match arms, and a view in the app (`app/src/tasks/`).

use std::fmt;
use std::str::FromStr;

use crate::task::{Scenario, TaskInfo};

/// The tasks this crate provides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// The 2-D reaching task of the paper's Fig. 1 ([`crate::reaching`]).
    Reaching,
    /// The paper's soil-stripping experiment ([`crate::excavation`]).
    Excavation,
}

/// A name that is not one of [`TaskKind::ALL`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown task {name:?} (known: {known})")]
pub struct UnknownTask {
    /// The name as given.
    pub name: String,
    /// The known names, comma separated.
    pub known: String,
}

impl TaskKind {
    /// Every task, in the order menus list them.
    pub const ALL: &'static [TaskKind] = &[TaskKind::Reaching, TaskKind::Excavation];

    /// The stable name (`"reaching"`, `"excavation"`): the serde, CLI, URL
    /// and trajectory-header spelling.
    pub const fn name(self) -> &'static str {
        match self {
            TaskKind::Reaching => crate::reaching::NAME,
            TaskKind::Excavation => crate::excavation::NAME,
        }
    }

    /// Sizes, timing, limits, defaults and plot projection, without
    /// building the task (no physics world is made).
    pub fn info(self) -> TaskInfo {
        match self {
            TaskKind::Reaching => crate::reaching::info(),
            TaskKind::Excavation => crate::excavation::info(),
        }
    }

    /// The task with its optimal and sub-optimal demonstrators.
    pub fn scenario(self) -> Scenario {
        match self {
            TaskKind::Reaching => crate::reaching::scenario(),
            TaskKind::Excavation => crate::excavation::scenario(),
        }
    }

    /// The demonstration noise σ of [`TaskKind::scenario`] (m): the
    /// half-width of the paper's `U(−σ, σ)` on the demonstrators' plans.
    /// Excavation: the support-point noise (the paper's 0.3 m); reaching:
    /// the sub-optimal demonstrator's aim noise σ_g (docs/decisions.md §14).
    pub fn demonstration_noise(self) -> f64 {
        match self {
            TaskKind::Reaching => crate::reaching::SUB_OPTIMAL_AIM_NOISE,
            TaskKind::Excavation => crate::excavation::ExcavationParams::default().support_point_noise,
        }
    }

    /// The task with demonstration noise σ (m; see
    /// [`TaskKind::demonstration_noise`] for what σ is on each task); `None`
    /// is [`TaskKind::scenario`]. The one home of this mapping: the app's σ
    /// slider and `tawdi reproduce --demonstration-noise` both use it.
    pub fn scenario_with_noise(self, sigma: Option<f64>) -> Scenario {
        let Some(sigma) = sigma else { return self.scenario() };
        match self {
            TaskKind::Reaching => crate::reaching::scenario_with_noise(sigma),
            TaskKind::Excavation => crate::excavation::scenario_with_noise(sigma),
        }
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskKind {
    type Err = UnknownTask;

    /// The exact [`TaskKind::name`] (names are lower case; no aliases).
    fn from_str(name: &str) -> Result<Self, UnknownTask> {
        Self::ALL.iter().copied().find(|k| k.name() == name).ok_or_else(|| UnknownTask {
            name: name.to_owned(),
            known: Self::ALL.iter().map(|k| k.name()).collect::<Vec<_>>().join(", "),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_unknown_names_list_the_known_ones() {
        for &k in TaskKind::ALL {
            assert_eq!(k.name().parse::<TaskKind>(), Ok(k));
            assert_eq!(k.to_string(), k.name());
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.name()));
        }
        let err = "digging".parse::<TaskKind>().unwrap_err();
        assert_eq!(err.to_string(), "unknown task \"digging\" (known: reaching, excavation)");
        assert!("Reaching".parse::<TaskKind>().is_err(), "names are exact");
    }

    #[test]
    fn info_agrees_with_the_built_scenario() {
        for &k in TaskKind::ALL {
            let info = k.info();
            let scenario = k.scenario();
            let task = scenario.task.as_ref();
            assert_eq!(info.name, k.name());
            assert_eq!(task.name(), k.name());
            assert_eq!(info.obs_dim, task.obs_dim(), "{k}");
            assert_eq!(info.action_dim, task.action_dim(), "{k}");
            assert_eq!(info.horizon, task.horizon(), "{k}");
            assert_eq!(info.dt, task.dt(), "{k}");
            assert_eq!(info.defaults, scenario.defaults, "{k}");
            let speeds: Vec<f32> = info.actuators.iter().map(|a| a.max_speed as f32).collect();
            assert_eq!(speeds, task.action_limits(), "{k}");
            for a in &info.actuators {
                assert!(a.position[0] < a.position[1] && a.max_acceleration > 0.0, "{k}: {a:?}");
            }
        }
    }

    /// Each demonstrator's achievement on a few seeds, of `scenario`.
    fn demonstrations(scenario: &mut Scenario) -> Vec<f64> {
        use crate::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
        use crate::disturbance::Disturbance;
        let dim = scenario.task.action_dim();
        let mut out = Vec::new();
        for d in scenario.demonstrators.iter_mut() {
            for seed in 0..2 {
                let tau = run_episode(
                    EpisodeKind::Demonstration,
                    scenario.task.as_mut(),
                    Some(d.as_mut()),
                    None,
                    &Disturbance::zero(dim),
                    EpisodeSeeds::collection(seed, 0, 0),
                );
                out.push(tau.achievement());
            }
        }
        out
    }

    #[test]
    fn the_default_demonstration_noise_is_the_default_scenario_and_another_sigma_changes_the_demonstrations() {
        for &k in TaskKind::ALL {
            let sigma = k.demonstration_noise();
            let default = demonstrations(&mut k.scenario());
            assert_eq!(demonstrations(&mut k.scenario_with_noise(None)), default, "{k}");
            assert_eq!(demonstrations(&mut k.scenario_with_noise(Some(sigma))), default, "{k}: σ = {sigma}");
            assert_ne!(demonstrations(&mut k.scenario_with_noise(Some(3.0 * sigma))), default, "{k}");
        }
        assert_eq!(TaskKind::Excavation.demonstration_noise(), 0.3, "the paper's σ");
    }

    #[test]
    fn the_projection_reads_the_initial_observation() {
        for &k in TaskKind::ALL {
            let info = k.info();
            let mut scenario = k.scenario();
            scenario.task.reset(1);
            let mut obs = vec![0.0; info.obs_dim];
            scenario.task.observe(&mut obs);
            let p = (info.plane.project)(&obs);
            assert!(p.iter().all(|v| v.is_finite()), "{k}: {p:?}");
            assert!((info.plane.project)(&[f32::NAN; 3]).iter().all(|v| v.is_nan()), "{k}");
            assert!((info.plane.project)(&[]).iter().all(|v| v.is_nan()), "{k}");
        }
    }
}
