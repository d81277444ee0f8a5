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
//! `scenario()`, a `scenario_with_noise(σ)` and an `ENTRY` ([`TaskEntry`])
//! naming them, and here one variant with its line in [`TaskKind::ALL`] and
//! in [`TaskKind::entry`]. The app draws a task without a view of its own
//! in its plane ([`crate::task::Plane`]); `toy` (the `toy-task` feature) is
//! such a task, run through reproduce, the reports and the app's settings
//! by its own test run.

use std::fmt;
use std::str::FromStr;

use crate::task::{Scenario, TaskInfo};

/// The tasks this crate provides. Non-exhaustive: code outside the core
/// that matches on a kind keeps an arm for tasks it has nothing special for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum TaskKind {
    /// The 2-D reaching task of the paper's Fig. 1 ([`crate::reaching`]).
    Reaching,
    /// The paper's soil-stripping experiment ([`crate::excavation`]).
    Excavation,
    /// A toy third task that proves a task is its module and one registry
    /// entry (the `toy-task` feature, on only in its own test run).
    #[cfg(feature = "toy-task")]
    Toy,
}

/// What the registry knows of a task: its module's functions. Each task
/// module provides one as `ENTRY`; [`TaskKind::entry`] maps the kind to it.
#[derive(Clone, Copy, Debug)]
pub struct TaskEntry {
    /// The stable name ([`TaskKind::name`]).
    pub name: &'static str,
    /// [`TaskKind::info`].
    pub info: fn() -> TaskInfo,
    /// [`TaskKind::scenario`].
    pub scenario: fn() -> Scenario,
    /// [`TaskKind::scenario_with_noise`] for a given σ.
    pub scenario_with_noise: fn(f64) -> Scenario,
    /// [`TaskKind::demonstration_noise`].
    pub demonstration_noise: fn() -> f64,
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
    pub const ALL: &'static [TaskKind] = &[
        TaskKind::Reaching,
        TaskKind::Excavation,
        #[cfg(feature = "toy-task")]
        TaskKind::Toy,
    ];

    /// The task's entry: the one place that maps a kind to its module.
    pub const fn entry(self) -> &'static TaskEntry {
        match self {
            TaskKind::Reaching => &crate::reaching::ENTRY,
            TaskKind::Excavation => &crate::excavation::ENTRY,
            #[cfg(feature = "toy-task")]
            TaskKind::Toy => &crate::toy::ENTRY,
        }
    }

    /// The stable name (`"reaching"`, `"excavation"`): the serde, CLI, URL
    /// and trajectory-header spelling.
    pub const fn name(self) -> &'static str {
        self.entry().name
    }

    /// Sizes, timing, limits, defaults and plot projection, without
    /// building the task (no physics world is made).
    pub fn info(self) -> TaskInfo {
        (self.entry().info)()
    }

    /// The task with its optimal and sub-optimal demonstrators.
    pub fn scenario(self) -> Scenario {
        (self.entry().scenario)()
    }

    /// The demonstration noise σ of [`TaskKind::scenario`] (m): the
    /// half-width of the paper's `U(−σ, σ)` on the demonstrators' plans.
    /// Excavation: the support-point noise (the paper's 0.3 m); reaching:
    /// the sub-optimal demonstrator's aim noise σ_g (docs/decisions.md §14).
    pub fn demonstration_noise(self) -> f64 {
        (self.entry().demonstration_noise)()
    }

    /// The task with demonstration noise σ (m; see
    /// [`TaskKind::demonstration_noise`] for what σ is on each task); `None`
    /// is [`TaskKind::scenario`]. The one home of this mapping: the app's σ
    /// slider and `tawdi reproduce --demonstration-noise` both use it.
    pub fn scenario_with_noise(self, sigma: Option<f64>) -> Scenario {
        match sigma {
            Some(sigma) => (self.entry().scenario_with_noise)(sigma),
            None => self.scenario(),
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
    use crate::task::DemonstratorRole;

    #[test]
    fn names_parse_back_and_unknown_names_list_the_known_ones() {
        for &k in TaskKind::ALL {
            assert_eq!(k.name().parse::<TaskKind>(), Ok(k));
            assert_eq!(k.to_string(), k.name());
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.name()));
        }
        let err = "digging".parse::<TaskKind>().unwrap_err();
        let known: Vec<&str> = TaskKind::ALL.iter().map(|k| k.name()).collect();
        assert_eq!(err.to_string(), format!("unknown task \"digging\" (known: {})", known.join(", ")));
        assert!(known.starts_with(&["reaching", "excavation"]), "{known:?}");
        #[cfg(not(feature = "toy-task"))]
        assert_eq!(err.to_string(), "unknown task \"digging\" (known: reaching, excavation)");
        assert!("Reaching".parse::<TaskKind>().is_err(), "names are exact");
    }

    #[test]
    fn the_registry_info_is_the_info_of_the_task_its_scenario_builds() {
        for &k in TaskKind::ALL {
            let info = k.info();
            let mut scenario = k.scenario();
            let own = scenario.task.info();
            assert_eq!((info.name, own.name), (k.name(), k.name()));
            assert_eq!((info.obs_dim, info.action_dim), (own.obs_dim, own.action_dim), "{k}");
            assert_eq!((info.horizon, info.dt), (own.horizon, own.dt), "{k}");
            assert_eq!(info.actuators, own.actuators, "{k}");
            assert_eq!(info.observation_bounds, own.observation_bounds, "{k}");
            assert_eq!(info.metrics, own.metrics, "{k}");
            assert_eq!(info.defaults, own.defaults, "{k}");
            assert_eq!(info.defaults, scenario.defaults, "{k}");
            assert_eq!((info.plane.x_label, info.plane.y_label), (own.plane.x_label, own.plane.y_label), "{k}");
            assert_eq!(info.plane.marks, own.plane.marks, "{k}");
            assert_eq!((info.headline.label, info.headline.unit), (own.headline.label, own.headline.unit), "{k}");
            // One actuator per action dimension, one bound per observation one.
            assert_eq!((info.actuators.len(), info.observation_bounds.len()), (info.action_dim, info.obs_dim), "{k}");
            for a in &info.actuators {
                assert!(a.position[0] < a.position[1] && a.max_acceleration > 0.0, "{k}: {a:?}");
            }
            // The metrics described are the ones an episode reports, in order.
            let task = scenario.task.as_mut();
            task.reset(0);
            let reported: Vec<&str> = task.episode_metrics().iter().map(|(key, _)| *key).collect();
            let described: Vec<&str> = info.metrics.iter().map(|m| m.key).collect();
            assert_eq!(reported, described, "{k}");
            if let Some((indicator, limit, quantity)) = info.limit() {
                assert_eq!((indicator.limit.as_ref(), quantity.key), (Some(limit), limit.quantity), "{k}");
                assert!(quantity.limit.is_none(), "{k}: {limit:?}");
            }
            // The initial observation lies within the bounds.
            let mut obs = vec![0.0; info.obs_dim];
            task.observe(&mut obs);
            for (o, [lo, hi]) in obs.iter().zip(&info.observation_bounds) {
                assert!(lo < hi && *lo <= f64::from(*o) && f64::from(*o) <= *hi, "{k}: {o} not in [{lo}, {hi}]");
            }
            // The demonstrators are the protocol's roles, in order.
            let names: Vec<&str> = scenario.demonstrators.iter().map(|d| d.name()).collect();
            let roles: Vec<&str> = DemonstratorRole::ALL.iter().map(|r| r.name()).collect();
            assert_eq!(names, roles, "{k}");
        }
    }

    #[test]
    fn the_limit_comes_with_the_quantity_it_is_on() {
        let info = TaskKind::Excavation.info();
        let (indicator, limit, quantity) = info.limit().expect("the dangerous depth");
        assert_eq!((indicator.key, quantity.key, quantity.unit), ("depth_violation", "deepest_cut_m", "m"));
        assert_eq!(limit.value, 1.5);
        assert!(TaskKind::Reaching.info().limit().is_none());
    }

    /// Each demonstrator's achievement on a few seeds, of `scenario`.
    fn demonstrations(scenario: &mut Scenario) -> Vec<f64> {
        use crate::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
        use crate::disturbance::Disturbance;
        let dim = scenario.task.info().action_dim;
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
    fn the_headline_reads_a_finished_episode_and_not_an_empty_one() {
        use crate::alg1::{EpisodeKind, EpisodeSeeds, run_episode};
        use crate::disturbance::Disturbance;
        for &k in TaskKind::ALL {
            let info = k.info();
            let mut scenario = k.scenario();
            let dim = scenario.task.info().action_dim;
            let tau = run_episode(
                EpisodeKind::Demonstration,
                scenario.task.as_mut(),
                Some(scenario.demonstrators[0].as_mut()),
                None,
                &Disturbance::zero(dim),
                EpisodeSeeds::collection(1, 0, 0),
            );
            let v = (info.headline.of)(&tau);
            assert!(v.is_some_and(|v| v.is_finite() && v >= 0.0), "{k}: {v:?}");
            let empty = crate::dataset::Trajectory::new(tau.header.clone());
            assert_eq!((info.headline.of)(&empty), None, "{k}");
        }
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
