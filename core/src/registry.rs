//! The tasks this crate provides: one line per task.
//!
//! [`TaskKind`] names a task everywhere above the parsing edge (CLI
//! arguments, configuration files and URLs parse to it; nothing below
//! matches on task names). For each kind the registry hands out the
//! cheap facts ([`TaskKind::info`]) and the task with its demonstrators
//! ([`TaskKind::scenario`]).
//!
//! Adding a task: a module implementing [`Task`](crate::task::Task) and
//! [`Demonstrator`](crate::task::Demonstrator) with an `info()` and a
//! `scenario()`, one variant here with its three match arms, and a view in
//! the app (`app/src/tasks/`).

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
