//! Task-specific knowledge the bridge needs beyond the `Task` trait: the
//! moved mass (the excavation's mass sensor) and default safety limits.

use tawdi::excavation::{Excavation, ExcavationParams};
use tawdi::task::{Task, TaskKind};

use crate::safety::{JointLimits, SafetyConfig};

/// Moved soil mass (kg) — what the dump bin's mass sensor reads — for tasks
/// that move soil.
pub fn moved_mass(task: &dyn Task) -> Option<f64> {
    task.as_any().downcast_ref::<Excavation>().map(|e| e.moved_mass())
}

/// Default safety limits for a task.
///
/// - excavation: the machine's joint limits (`joint_min`/`joint_max`, boom
///   absolute, arm and bucket relative) as position limits, its actuator
///   limits as velocity limits, and an acceleration limit of 4 rad/s²
///   (0.4 rad/s per 0.1 s tick; the hydraulics' own lag is τ = 0.15 s);
/// - reaching: the velocity limits, the ±5 m arena (kept 0.5 m clear) and
///   40 m/s².
pub fn default_safety(kind: TaskKind) -> SafetyConfig {
    let scenario = kind.scenario();
    let task = scenario.task;
    let mut cfg = SafetyConfig::for_velocity_limits(&task.action_limits(), task.dt());
    match kind {
        TaskKind::Excavation => {
            let p = ExcavationParams::default();
            for (i, j) in cfg.joints.iter_mut().enumerate() {
                *j = JointLimits {
                    has_position_limits: true,
                    min_position: p.joint_min[i],
                    max_position: p.joint_max[i],
                    has_acceleration_limits: true,
                    max_acceleration: 4.0,
                    ..j.clone()
                };
            }
        }
        TaskKind::Reaching => {
            for j in &mut cfg.joints {
                *j = JointLimits {
                    has_position_limits: true,
                    min_position: -4.5,
                    max_position: 4.5,
                    has_acceleration_limits: true,
                    max_acceleration: 40.0,
                    ..j.clone()
                };
            }
        }
    }
    cfg
}
