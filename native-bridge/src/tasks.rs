//! What the bridge needs of a task beyond the `Task` trait, read from the
//! core's registry ([`TaskKind::info`]): default safety limits.

use tawdi::TaskKind;
use tawdi::task::Task;

use crate::safety::{JointLimits, SafetyConfig};

/// Moved soil mass (kg) — what the dump bin's mass sensor reads — for tasks
/// that move material ([`Task::payload_mass`]).
pub fn moved_mass(task: &dyn Task) -> Option<f64> {
    task.payload_mass()
}

/// Default safety limits for a task: each actuator's speed limit, position
/// envelope and acceleration limit from [`tawdi::task::ActuatorLimits`]
/// (excavation: the machine's exact joint limits and 4 rad/s²; reaching: the
/// ±5 m arena kept 0.5 m clear and 40 m/s²).
pub fn default_safety(kind: TaskKind) -> SafetyConfig {
    let info = kind.info();
    // The limits pass through f32 as the actions do.
    let mut cfg = SafetyConfig::for_velocity_limits(&info.action_limits(), info.dt);
    for (j, a) in cfg.joints.iter_mut().zip(&info.actuators) {
        *j = JointLimits {
            has_position_limits: true,
            min_position: a.position[0],
            max_position: a.position[1],
            has_acceleration_limits: true,
            max_acceleration: a.max_acceleration,
            ..j.clone()
        };
    }
    cfg
}
