//! The safety layer between every command source and the robot.
//!
//! Every velocity command — a teleoperator's, the scripted demonstrator's
//! plus the injected disturbance, a learned policy's, a replayed log's —
//! passes through [`SafetyLayer::filter`] before it is sent. In order:
//!
//! 1. **Latched stops** (cleared only by [`SafetyLayer::reset`]): an e-stop,
//!    a non-finite command (NaN/∞), a stale sensor (no fresh frame for more
//!    than `max_stale_ticks` ticks, e.g. a frozen motion-capture stream) and
//!    a sequence gap of more than `max_sequence_gap` lost state packets.
//!    While latched the output is zero.
//! 2. **Deadman** (when required, i.e. teleop and deploy): released → zero
//!    velocity on this very tick (not latched; holding it again resumes,
//!    ramping up under the acceleration limit). **Link loss** likewise: after
//!    `link_loss_ticks` (default 1) consecutive control periods in which no
//!    state arrived ([`SafetyLayer::note_link`]), the output is a stop until
//!    states arrive again (flag [`flags::LINK_LOST`]): with the default the
//!    stop goes out at most two periods after the last state. If the silence
//!    lasts, the stale sensor latches.
//! 3. **Limits** per joint, with ros2_control's `JointLimits` field names:
//!    velocity `|v| ≤ max_velocity`; position, so that `q + v·dt` stays
//!    within `[min_position, max_position]` and the joint can still brake
//!    (`|v| ≤ √(2·max_deceleration·distance)`); acceleration, so that
//!    `|v − v_prev| ≤ max_acceleration·dt`. When a position bound and the
//!    acceleration bound conflict, the position bound wins (flag
//!    [`flags::POSITION_LIMITED`]).
//!
//! A stop sets the output to zero at once, bypassing the acceleration limit:
//! a stop is a brake, not a trajectory.
//!
//! The disturbance is added *before* this layer (the executed command is
//! `a^D + ε`); the clean demonstrator action `a^D` stays the label.

use serde::{Deserialize, Serialize};
use tawdi::Disturbance;

/// Per-step flag bits written to the log (`StepRecord::flags`).
pub mod flags {
    /// Some component was changed by a velocity, acceleration or position limit.
    pub const LIMITED: u32 = 1 << 0;
    /// A position bound overrode the acceleration bound.
    pub const POSITION_LIMITED: u32 = 1 << 1;
    /// The output is zero because of a stop (latched or deadman).
    pub const STOPPED: u32 = 1 << 2;
    pub const DEADMAN_RELEASED: u32 = 1 << 3;
    pub const ESTOP: u32 = 1 << 4;
    pub const NON_FINITE: u32 = 1 << 5;
    pub const SENSOR_STALE: u32 = 1 << 6;
    pub const SEQUENCE_GAP: u32 = 1 << 7;
    /// The observation of this step was not fresh (no new state in the tick).
    pub const STALE_OBSERVATION: u32 = 1 << 8;
    /// No state arrived for `link_loss_ticks` ticks: stopped (not latched).
    pub const LINK_LOST: u32 = 1 << 9;
}

/// Limits of one joint, named as in ros2_control's `joint_limits::JointLimits`
/// (`has_*` switches; effort and jerk are carried for completeness but a
/// velocity-commanded excavator does not use them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointLimits {
    pub has_position_limits: bool,
    /// rad (m for the reaching task).
    pub min_position: f64,
    pub max_position: f64,
    pub has_velocity_limits: bool,
    /// rad/s.
    pub max_velocity: f64,
    pub has_acceleration_limits: bool,
    /// rad/s².
    pub max_acceleration: f64,
    pub has_deceleration_limits: bool,
    /// rad/s², used for the braking distance to a position limit.
    pub max_deceleration: f64,
    pub has_jerk_limits: bool,
    pub max_jerk: f64,
    pub has_effort_limits: bool,
    pub max_effort: f64,
}

impl Default for JointLimits {
    fn default() -> Self {
        Self {
            has_position_limits: false,
            min_position: f64::NEG_INFINITY,
            max_position: f64::INFINITY,
            has_velocity_limits: true,
            max_velocity: 1.0,
            has_acceleration_limits: false,
            max_acceleration: f64::INFINITY,
            has_deceleration_limits: false,
            max_deceleration: f64::INFINITY,
            has_jerk_limits: false,
            max_jerk: f64::INFINITY,
            has_effort_limits: false,
            max_effort: f64::INFINITY,
        }
    }
}

/// Configuration of the safety layer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetyConfig {
    /// One entry per commanded joint.
    pub joints: Vec<JointLimits>,
    /// Control period (s), for the position and acceleration bounds.
    pub dt: f64,
    /// Index of the first joint position in the observation (`obs[i..i+n]`),
    /// or `None` when positions are not observed (no position limits).
    pub position_offset: Option<usize>,
    /// Control ticks without a fresh sensor frame before a latched stop.
    pub max_stale_ticks: u32,
    /// Lost state packets in one gap before a latched stop.
    pub max_sequence_gap: u32,
    /// Consecutive control periods without any state from the robot after
    /// which the output is a stop (not latched; it lifts when states arrive
    /// again). Default 1: the first tick that follows a whole period without
    /// a state sends a stop, at most two periods after the last state. `n`
    /// tolerates `n − 1` lost states in a row (stop within `n + 1` periods);
    /// 0 disables the check (the stale sensor still latches).
    pub link_loss_ticks: u32,
    /// Require the deadman input (teleop and deploy).
    pub require_deadman: bool,
    /// Cap on tr(Σ) for injected disturbances.
    pub max_sigma_trace: Option<f64>,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            joints: vec![JointLimits::default(); 3],
            dt: 0.1,
            position_offset: Some(0),
            max_stale_ticks: 10,
            max_sequence_gap: 10,
            link_loss_ticks: 1,
            require_deadman: false,
            max_sigma_trace: Some(0.5),
        }
    }
}

/// Why [`SafetyConfig::validate`] refuses a configuration.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum SafetyConfigError {
    /// `dt` is not a positive finite number of seconds.
    #[error("dt must be a positive number of seconds, not {0}")]
    Dt(f64),
    #[error("at least one joint is needed")]
    NoJoints,
    /// Some limit of joint `joint` is NaN.
    #[error("joints[{joint}]: NaN in a limit")]
    NanLimit { joint: usize },
    #[error("joints[{joint}]: max_velocity must be a finite speed, not {max_velocity}")]
    InfiniteVelocity { joint: usize, max_velocity: f64 },
    #[error("joints[{joint}]: min_position {min_position} > max_position {max_position}")]
    PositionRange { joint: usize, min_position: f64, max_position: f64 },
    /// A velocity, acceleration or deceleration bound (named by `limit`) is
    /// negative.
    #[error("joints[{joint}]: {limit} must not be negative ({value})")]
    NegativeLimit { joint: usize, limit: &'static str, value: f64 },
    /// `max_sigma_trace` is set but not a non-negative finite number.
    #[error("max_sigma_trace must be a non-negative number, not {0}")]
    SigmaTrace(f64),
    /// A value beyond what the machine it describes allows
    /// ([`SafetyConfig::check_machine`]): `field` is its path in `[safety]`.
    #[error("{field} = {value}: {bound}")]
    Machine { field: String, value: String, bound: String },
}

/// The longest a count of ticks in `[safety]` may stand for (s): a stale
/// sensor, a gap or a silence longer than this is not a tolerance but the
/// check switched off (the episode itself is aborted after 3 s of silence).
pub const MAX_TICKS_S: f64 = 10.0;

impl SafetyConfig {
    /// Velocity limits from the task's actuator limits, nothing else.
    pub fn for_velocity_limits(limits: &[f32], dt: f64) -> Self {
        Self {
            joints: limits.iter().map(|&v| JointLimits { max_velocity: v as f64, ..JointLimits::default() }).collect(),
            dt,
            ..Self::default()
        }
    }

    /// Check the numbers a configuration file may set: a positive finite
    /// `dt`; per joint no NaN, `min_position ≤ max_position`, non-negative
    /// velocity/acceleration/deceleration bounds; a positive finite
    /// `max_sigma_trace` if set.
    pub fn validate(&self) -> Result<(), SafetyConfigError> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(SafetyConfigError::Dt(self.dt));
        }
        if self.joints.is_empty() {
            return Err(SafetyConfigError::NoJoints);
        }
        for (i, j) in self.joints.iter().enumerate() {
            let all = [
                j.min_position,
                j.max_position,
                j.max_velocity,
                j.max_acceleration,
                j.max_deceleration,
                j.max_jerk,
                j.max_effort,
            ];
            if all.iter().any(|x| x.is_nan()) {
                return Err(SafetyConfigError::NanLimit { joint: i });
            }
            if !j.max_velocity.is_finite() {
                return Err(SafetyConfigError::InfiniteVelocity { joint: i, max_velocity: j.max_velocity });
            }
            if j.min_position > j.max_position {
                return Err(SafetyConfigError::PositionRange {
                    joint: i,
                    min_position: j.min_position,
                    max_position: j.max_position,
                });
            }
            for (name, v) in [
                ("max_velocity", j.max_velocity),
                ("max_acceleration", j.max_acceleration),
                ("max_deceleration", j.max_deceleration),
            ] {
                if v < 0.0 {
                    return Err(SafetyConfigError::NegativeLimit { joint: i, limit: name, value: v });
                }
            }
        }
        if let Some(t) = self.max_sigma_trace
            && !(t.is_finite() && t >= 0.0)
        {
            return Err(SafetyConfigError::SigmaTrace(t));
        }
        Ok(())
    }

    /// Check the configuration against the machine it describes, the task's
    /// actuators ([`tawdi::task::ActuatorLimits`]): one joint entry per
    /// actuator; each joint's velocity, position and acceleration limits on
    /// and no looser than the actuator's (`max_velocity ≤ max_speed`, the
    /// position range inside the actuator's, `max_acceleration` and, when on,
    /// `max_deceleration` ≤ its `max_acceleration`); `dt` in
    /// [1 ms, the task's dt] (a longer one loosens the per-tick acceleration
    /// bound); `position_offset` the task's own; `max_stale_ticks`,
    /// `max_sequence_gap` and `link_loss_ticks` at most [`MAX_TICKS_S`] of the
    /// task's ticks; `max_sigma_trace` at most `Σ_i max_speed_i²` (a
    /// disturbance whose standard deviation exceeds every actuator's speed
    /// is no demonstration). Each error names the field and the bound.
    pub fn check_machine(&self, kind: tawdi::TaskKind) -> Result<(), SafetyConfigError> {
        let info = kind.info();
        let defaults = crate::tasks::default_safety(kind);
        let err = |field: String, value: String, bound: String| Err(SafetyConfigError::Machine { field, value, bound });
        let num = crate::config::number_text;
        let names: Vec<&str> = info.actuators.iter().map(|a| a.name).collect();
        if self.joints.len() != info.actuators.len() {
            return err(
                "joints".into(),
                format!("{} entries", self.joints.len()),
                format!("the {} machine has {} joints ({})", kind.name(), names.len(), names.join(", ")),
            );
        }
        for (i, (j, a)) in self.joints.iter().zip(&info.actuators).enumerate() {
            let f = |name: &str| format!("joints[{i}].{name}");
            // The defaults pass the limits through f32 (as the task's action limits do).
            let speed = a.max_speed.max(a.max_speed as f32 as f64);
            for (name, on) in [
                ("has_velocity_limits", j.has_velocity_limits),
                ("has_position_limits", j.has_position_limits),
                ("has_acceleration_limits", j.has_acceleration_limits),
            ] {
                if !on {
                    return err(f(name), "false".into(), format!("the {}'s limit cannot be switched off", a.name));
                }
            }
            if j.max_velocity > speed {
                return err(
                    f("max_velocity"),
                    num(j.max_velocity),
                    format!("above the {}'s actuator limit, {}", a.name, num(speed)),
                );
            }
            if j.min_position < a.position[0] {
                return err(
                    f("min_position"),
                    num(j.min_position),
                    format!("below the {}'s range, which starts at {}", a.name, a.position[0]),
                );
            }
            if j.max_position > a.position[1] {
                return err(
                    f("max_position"),
                    num(j.max_position),
                    format!("above the {}'s range, which ends at {}", a.name, a.position[1]),
                );
            }
            if j.max_acceleration > a.max_acceleration {
                return err(
                    f("max_acceleration"),
                    num(j.max_acceleration),
                    format!("above the {}'s largest safe acceleration, {}", a.name, a.max_acceleration),
                );
            }
            if j.has_deceleration_limits && !(0.0..=a.max_acceleration).contains(&j.max_deceleration) {
                return err(
                    f("max_deceleration"),
                    num(j.max_deceleration),
                    format!("above the {}'s largest safe acceleration, {}", a.name, a.max_acceleration),
                );
            }
        }
        if !(self.dt >= 1e-3 && self.dt <= info.dt) {
            return err("dt".into(), num(self.dt), format!("must be in [0.001, {}] s (the task's period)", info.dt));
        }
        if self.position_offset != defaults.position_offset {
            return err(
                "position_offset".into(),
                format!("{:?}", self.position_offset),
                format!("the joint positions of the {} observation are at {:?}", kind.name(), defaults.position_offset),
            );
        }
        let max_ticks = (MAX_TICKS_S / info.dt).ceil() as u32;
        for (name, v) in [
            ("max_stale_ticks", self.max_stale_ticks),
            ("max_sequence_gap", self.max_sequence_gap),
            ("link_loss_ticks", self.link_loss_ticks),
        ] {
            if v > max_ticks {
                return err(
                    name.into(),
                    v.to_string(),
                    format!(
                        "at most {max_ticks} ({MAX_TICKS_S} s of {} s ticks): more switches the check off",
                        info.dt
                    ),
                );
            }
        }
        let variance: f64 = info.actuators.iter().map(|a| a.max_speed * a.max_speed).sum();
        if let Some(t) = self.max_sigma_trace
            && t > variance
        {
            return err(
                "max_sigma_trace".into(),
                num(t),
                format!("at most {variance:.4}, the sum of the squared actuator speeds (Σ_i max_speed_i²)"),
            );
        }
        Ok(())
    }

    /// The cap on Σ: scale a disturbance down to `max_sigma_trace`.
    pub fn cap_disturbance(&self, d: Disturbance) -> Disturbance {
        d.capped(self.max_sigma_trace)
    }
}

/// Why the layer stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    EStop,
    NonFinite,
    SensorStale,
    SequenceGap,
}

impl StopReason {
    fn flag(self) -> u32 {
        match self {
            StopReason::EStop => flags::ESTOP,
            StopReason::NonFinite => flags::NON_FINITE,
            StopReason::SensorStale => flags::SENSOR_STALE,
            StopReason::SequenceGap => flags::SEQUENCE_GAP,
        }
    }
}

/// What the layer knows about the world this tick.
#[derive(Clone, Copy, Debug)]
pub struct TickInputs<'a> {
    /// Current observation (joint positions are read from it), if any.
    pub obs: Option<&'a [f32]>,
    pub deadman: bool,
    /// A fresh sensor frame arrived since the previous tick.
    pub fresh_sensor: bool,
    /// Largest run of lost state packets seen since the previous tick.
    pub lost_in_gap: u32,
}

/// The output of one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct SafeCommand {
    pub velocity: Vec<f32>,
    pub flags: u32,
}

impl SafeCommand {
    pub fn is_stopped(&self) -> bool {
        self.flags & flags::STOPPED != 0
    }
}

/// Counters, for reports and logs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SafetyCounters {
    pub ticks: u64,
    pub limited: u64,
    pub stopped: u64,
    pub latches: u64,
    /// Ticks stopped because of link loss ([`flags::LINK_LOST`]).
    pub link_lost: u64,
}

/// The stateful filter.
#[derive(Clone, Debug)]
pub struct SafetyLayer {
    pub config: SafetyConfig,
    latched: Option<StopReason>,
    previous: Vec<f64>,
    stale_ticks: u32,
    silent_ticks: u32,
    pub counters: SafetyCounters,
}

impl SafetyLayer {
    pub fn new(config: SafetyConfig) -> Self {
        let n = config.joints.len();
        Self {
            config,
            latched: None,
            previous: vec![0.0; n],
            stale_ticks: 0,
            silent_ticks: 0,
            counters: SafetyCounters::default(),
        }
    }

    pub fn num_joints(&self) -> usize {
        self.config.joints.len()
    }

    /// Latch an emergency stop.
    pub fn estop(&mut self) {
        self.latch(StopReason::EStop);
    }

    fn latch(&mut self, reason: StopReason) {
        if self.latched.is_none() {
            self.counters.latches += 1;
            self.latched = Some(reason);
        }
    }

    /// The latched stop, if any.
    pub fn latched(&self) -> Option<StopReason> {
        self.latched
    }

    /// Explicitly clear a latched stop (the operator's reset button).
    pub fn reset(&mut self) {
        self.latched = None;
        self.stale_ticks = 0;
        self.silent_ticks = 0;
        self.previous.iter_mut().for_each(|v| *v = 0.0);
    }

    /// A new episode starts on a robot that was reset and stands still: the
    /// acceleration bound starts again from zero velocity. A latched stop
    /// stays latched (only [`SafetyLayer::reset`] clears it).
    pub fn start_episode(&mut self) {
        self.previous.iter_mut().for_each(|v| *v = 0.0);
        self.silent_ticks = 0;
    }

    /// Before [`SafetyLayer::filter`]: did any state arrive from the robot
    /// since the previous tick? (Callers that have no link, like the dry
    /// run, never call it.)
    pub fn note_link(&mut self, state_arrived: bool) {
        self.silent_ticks = if state_arrived { 0 } else { self.silent_ticks.saturating_add(1) };
    }

    /// Consecutive ticks so far without any state from the robot.
    pub fn silent_ticks(&self) -> u32 {
        self.silent_ticks
    }

    /// The link is silent for `link_loss_ticks` ticks or more.
    pub fn link_lost(&self) -> bool {
        self.config.link_loss_ticks > 0 && self.silent_ticks >= self.config.link_loss_ticks
    }

    /// One control tick: turn `command` into a safe velocity.
    pub fn filter(&mut self, command: &[f32], inputs: TickInputs<'_>) -> SafeCommand {
        let n = self.num_joints();
        self.counters.ticks += 1;
        let mut out_flags = 0;
        // Sensor health.
        if inputs.fresh_sensor {
            self.stale_ticks = 0;
        } else {
            self.stale_ticks = self.stale_ticks.saturating_add(1);
        }
        if self.stale_ticks > self.config.max_stale_ticks {
            self.latch(StopReason::SensorStale);
        }
        if inputs.lost_in_gap > self.config.max_sequence_gap {
            self.latch(StopReason::SequenceGap);
        }
        if command.len() != n || command.iter().any(|c| !c.is_finite()) {
            self.latch(StopReason::NonFinite);
        }
        let stop_flags = if let Some(reason) = self.latched {
            Some(flags::STOPPED | reason.flag())
        } else if self.config.require_deadman && !inputs.deadman {
            Some(flags::STOPPED | flags::DEADMAN_RELEASED)
        } else if self.link_lost() {
            self.counters.link_lost += 1;
            Some(flags::STOPPED | flags::LINK_LOST)
        } else {
            None
        };
        if let Some(f) = stop_flags {
            self.previous.iter_mut().for_each(|v| *v = 0.0);
            self.counters.stopped += 1;
            return SafeCommand { velocity: vec![0.0; n], flags: out_flags | f };
        }
        let positions = match (self.config.position_offset, inputs.obs) {
            (Some(off), Some(obs)) if obs.len() >= off + n => Some(&obs[off..off + n]),
            _ => None,
        };
        let dt = self.config.dt;
        let mut velocity = vec![0.0f32; n];
        for i in 0..n {
            let lim = &self.config.joints[i];
            let want = command[i] as f64;
            let mut lo = f64::NEG_INFINITY;
            let mut hi = f64::INFINITY;
            if lim.has_velocity_limits {
                let v = lim.max_velocity.abs();
                lo = -v;
                hi = v;
            }
            // Acceleration bound around the previous output.
            let (mut a_lo, mut a_hi) = (f64::NEG_INFINITY, f64::INFINITY);
            if lim.has_acceleration_limits {
                let dv = lim.max_acceleration.abs() * dt;
                a_lo = self.previous[i] - dv;
                a_hi = self.previous[i] + dv;
            }
            // Position bound (with braking distance).
            let (mut p_lo, mut p_hi) = (f64::NEG_INFINITY, f64::INFINITY);
            if let (true, Some(q)) = (lim.has_position_limits, positions) {
                let q = q[i] as f64;
                if q.is_finite() {
                    let room_up = lim.max_position - q;
                    let room_down = q - lim.min_position;
                    p_hi = (room_up / dt).max(0.0);
                    p_lo = -(room_down / dt).max(0.0);
                    if lim.has_deceleration_limits && lim.max_deceleration.is_finite() {
                        let d = lim.max_deceleration.abs();
                        p_hi = p_hi.min((2.0 * d * room_up.max(0.0)).sqrt());
                        p_lo = p_lo.max(-(2.0 * d * room_down.max(0.0)).sqrt());
                    }
                } else {
                    // No trustworthy position: do not move this joint.
                    p_lo = 0.0;
                    p_hi = 0.0;
                }
            }
            let hard_lo = lo.max(p_lo);
            let hard_hi = hi.min(p_hi);
            let mut v = want.clamp(hard_lo, hard_hi);
            // Acceleration: within the hard bounds where possible.
            let acc_lo = a_lo.max(hard_lo);
            let acc_hi = a_hi.min(hard_hi);
            if acc_lo <= acc_hi {
                v = v.clamp(acc_lo, acc_hi);
            } else {
                // The acceleration window lies outside the hard bounds: the
                // position/velocity bound wins.
                v = if a_lo > hard_hi { hard_hi } else { hard_lo };
                out_flags |= flags::POSITION_LIMITED;
            }
            if (v - want).abs() > 1e-9 {
                out_flags |= flags::LIMITED;
            }
            // f32 rounding must not push past a bound.
            let mut vf = v as f32;
            if (vf as f64) > hard_hi {
                vf = next_down(vf);
            }
            if (vf as f64) < hard_lo {
                vf = -next_down(-vf);
            }
            velocity[i] = vf;
            self.previous[i] = vf as f64;
        }
        if out_flags & flags::LIMITED != 0 {
            self.counters.limited += 1;
        }
        SafeCommand { velocity, flags: out_flags }
    }
}

/// The largest f32 below `x` (for finite `x`).
fn next_down(x: f32) -> f32 {
    if x == 0.0 {
        return -f32::from_bits(1);
    }
    let bits = x.to_bits();
    if x > 0.0 { f32::from_bits(bits - 1) } else { f32::from_bits(bits + 1) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn limits() -> SafetyConfig {
        let j = JointLimits {
            has_position_limits: true,
            min_position: -1.0,
            max_position: 1.5,
            has_velocity_limits: true,
            max_velocity: 0.8,
            has_acceleration_limits: true,
            max_acceleration: 4.0,
            has_deceleration_limits: true,
            max_deceleration: 6.0,
            ..JointLimits::default()
        };
        SafetyConfig {
            joints: vec![j; 3],
            dt: 0.05,
            position_offset: Some(0),
            require_deadman: true,
            ..SafetyConfig::default()
        }
    }

    fn ok(obs: &[f32]) -> TickInputs<'_> {
        TickInputs { obs: Some(obs), deadman: true, fresh_sensor: true, lost_in_gap: 0 }
    }

    /// The joint-limit table of docs/protocol.md is the code's default.
    #[test]
    fn documented_joint_limits_are_the_defaults() {
        let doc = include_str!("../../docs/protocol.md");
        let d = crate::tasks::default_safety(tawdi::TaskKind::Excavation);
        let mut rows = 0;
        for line in doc.lines() {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            let Some(i) = ["boom", "arm", "bucket"].iter().position(|n| cells.get(2) == Some(n)) else { continue };
            let num = |k: usize| cells[k].parse::<f64>().unwrap();
            let j = &d.joints[i];
            assert!(j.has_position_limits && j.has_velocity_limits && j.has_acceleration_limits);
            assert!((num(3) - j.min_position).abs() < 1e-4, "{line}");
            assert!((num(4) - j.max_position).abs() < 1e-4, "{line}");
            assert!((num(5) - j.max_velocity).abs() < 1e-6, "{line}");
            assert!((num(6) - j.max_acceleration).abs() < 1e-9, "{line}");
            rows += 1;
        }
        assert_eq!(rows, 3);
        assert_eq!(d.link_loss_ticks, 1);
        assert_eq!(d.max_stale_ticks, 10);
    }

    /// Each refusal names the joint and the number, in the words the
    /// configuration errors have always used.
    #[test]
    fn invalid_configs_are_typed_errors_with_their_old_words() {
        let joint = |f: fn(&mut JointLimits)| {
            let mut c = limits();
            f(&mut c.joints[1]);
            c.validate().map_err(|e| (e.clone(), e.to_string()))
        };
        assert_eq!(limits().validate(), Ok(()));
        let e = SafetyConfig { dt: 0.0, ..limits() }.validate().unwrap_err();
        assert_eq!(
            (e.clone(), e.to_string()),
            (SafetyConfigError::Dt(0.0), "dt must be a positive number of seconds, not 0".into())
        );
        let e = SafetyConfig { joints: vec![], ..limits() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "at least one joint is needed");
        assert_eq!(
            joint(|j| j.max_jerk = f64::NAN),
            Err((SafetyConfigError::NanLimit { joint: 1 }, "joints[1]: NaN in a limit".into()))
        );
        assert_eq!(
            joint(|j| j.max_velocity = f64::INFINITY).unwrap_err().1,
            "joints[1]: max_velocity must be a finite speed, not inf"
        );
        assert_eq!(joint(|j| j.min_position = 2.0).unwrap_err().1, "joints[1]: min_position 2 > max_position 1.5");
        assert_eq!(
            joint(|j| j.max_acceleration = -0.5),
            Err((
                SafetyConfigError::NegativeLimit { joint: 1, limit: "max_acceleration", value: -0.5 },
                "joints[1]: max_acceleration must not be negative (-0.5)".into()
            ))
        );
        let e = SafetyConfig { max_sigma_trace: Some(-1.0), ..limits() }.validate().unwrap_err();
        assert_eq!(e.to_string(), "max_sigma_trace must be a non-negative number, not -1");
    }

    #[test]
    fn estop_is_latched_until_reset() {
        let mut s = SafetyLayer::new(limits());
        let obs = [0.0f32; 6];
        assert!(s.filter(&[0.1, 0.1, 0.1], ok(&obs)).velocity.iter().all(|v| *v > 0.0));
        s.estop();
        for _ in 0..50 {
            let out = s.filter(&[0.5, 0.5, 0.5], ok(&obs));
            assert_eq!(out.velocity, vec![0.0; 3]);
            assert_ne!(out.flags & flags::ESTOP, 0);
        }
        s.reset();
        let out = s.filter(&[0.1, 0.1, 0.1], ok(&obs));
        assert!(out.velocity.iter().all(|v| *v > 0.0), "{out:?}");
    }

    #[test]
    fn deadman_release_zeroes_the_next_tick() {
        let mut s = SafetyLayer::new(limits());
        let obs = [0.0f32; 6];
        for _ in 0..20 {
            s.filter(&[0.8, -0.8, 0.5], ok(&obs));
        }
        let released = TickInputs { deadman: false, ..ok(&obs) };
        let out = s.filter(&[0.8, -0.8, 0.5], released);
        assert_eq!(out.velocity, vec![0.0; 3]);
        assert_ne!(out.flags & flags::DEADMAN_RELEASED, 0);
        // Not latched: holding it again resumes (ramping up).
        let out = s.filter(&[0.8, -0.8, 0.5], ok(&obs));
        assert!((out.velocity[0] - 0.2).abs() < 1e-6, "{out:?}");
        assert!(s.latched().is_none());
    }

    /// A tick after a whole period without a state: the output is a stop
    /// (default `link_loss_ticks` = 1), not latched; it lifts when states return.
    #[test]
    fn link_loss_stops_within_two_ticks() {
        let mut s = SafetyLayer::new(limits());
        assert_eq!(s.config.link_loss_ticks, 1);
        let obs = [0.0f32; 6];
        for _ in 0..20 {
            s.note_link(true);
            s.filter(&[0.8, -0.8, 0.5], ok(&obs));
        }
        for _ in 0..5 {
            s.note_link(false);
            let out = s.filter(&[0.8, -0.8, 0.5], ok(&obs));
            assert_eq!(out.velocity, vec![0.0; 3]);
            assert_eq!(out.flags & (flags::STOPPED | flags::LINK_LOST), flags::STOPPED | flags::LINK_LOST);
        }
        assert_eq!(s.counters.link_lost, 5);
        assert!(s.latched().is_none());
        s.note_link(true);
        assert!(!s.filter(&[0.8, -0.8, 0.5], ok(&obs)).is_stopped(), "lifts when states return");
        // Configurable: 2 tolerates one silent period; 0 disables.
        let mut s = SafetyLayer::new(SafetyConfig { link_loss_ticks: 2, ..limits() });
        s.note_link(false);
        assert!(!s.filter(&[0.1, 0.1, 0.1], ok(&obs)).is_stopped());
        s.note_link(false);
        assert!(s.filter(&[0.1, 0.1, 0.1], ok(&obs)).is_stopped());
        let mut s = SafetyLayer::new(SafetyConfig { link_loss_ticks: 0, ..limits() });
        for _ in 0..5 {
            s.note_link(false);
        }
        assert!(!s.filter(&[0.1, 0.1, 0.1], ok(&obs)).is_stopped());
    }

    #[test]
    fn stale_sensor_and_gaps_latch() {
        let mut s = SafetyLayer::new(limits());
        let obs = [0.0f32; 6];
        let stale = TickInputs { fresh_sensor: false, ..ok(&obs) };
        for _ in 0..10 {
            assert!(!s.filter(&[0.1; 3], stale).is_stopped());
        }
        assert!(s.filter(&[0.1; 3], stale).is_stopped());
        assert_eq!(s.latched(), Some(StopReason::SensorStale));
        assert!(s.filter(&[0.1; 3], ok(&obs)).is_stopped(), "fresh data does not clear the latch");
        s.reset();
        assert!(!s.filter(&[0.1; 3], ok(&obs)).is_stopped());
        let gap = TickInputs { lost_in_gap: 11, ..ok(&obs) };
        assert!(s.filter(&[0.1; 3], gap).is_stopped());
        assert_eq!(s.latched(), Some(StopReason::SequenceGap));
    }

    #[test]
    fn sigma_is_capped() {
        let cfg = SafetyConfig { max_sigma_trace: Some(0.3), ..SafetyConfig::default() };
        let d = cfg.cap_disturbance(Disturbance::new(tawdi::linalg::Matrix::diagonal(&[1.0, 1.0, 1.0])));
        assert!((d.trace() - 0.3).abs() < 1e-9);
    }

    fn any_f32() -> impl Strategy<Value = f32> {
        prop_oneof![
            4 => -10.0f32..10.0,
            1 => Just(f32::NAN),
            1 => Just(f32::INFINITY),
            1 => Just(f32::NEG_INFINITY),
            1 => Just(f32::MAX),
            1 => Just(-f32::MAX),
            1 => any::<f32>(),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]
        /// Any sequence of commands — NaN and ∞ included — from any joint
        /// position keeps the output within the velocity limits, keeps
        /// `q + v·dt` within the position limits (or moving back inside), and
        /// changes velocity by at most `max_acceleration·dt` unless a stop or
        /// a position bound forced it.
        #[test]
        fn output_stays_within_limits(
            steps in proptest::collection::vec((proptest::collection::vec(any_f32(), 3), proptest::collection::vec(-2.0f32..2.0, 3), any::<bool>(), 0u32..3), 1..60)
        ) {
            let cfg = limits();
            let mut s = SafetyLayer::new(cfg.clone());
            let mut prev = [0.0f64; 3];
            for (cmd, q, deadman, reset) in steps {
                if reset == 0 { s.reset(); prev = [0.0; 3]; }
                let mut obs = q.clone();
                obs.extend_from_slice(&[0.0; 3]);
                let out = s.filter(&cmd, TickInputs { obs: Some(&obs), deadman, fresh_sensor: true, lost_in_gap: 0 });
                prop_assert_eq!(out.velocity.len(), 3);
                for i in 0..3 {
                    let v = out.velocity[i] as f64;
                    let j = &cfg.joints[i];
                    prop_assert!(v.is_finite());
                    prop_assert!(v.abs() <= j.max_velocity + 1e-12, "velocity {} over limit", v);
                    let qi = q[i] as f64;
                    let next = qi + v * cfg.dt;
                    if qi <= j.max_position { prop_assert!(next <= j.max_position + 1e-6, "crosses max: q={} v={}", qi, v); }
                    else { prop_assert!(v <= 0.0); }
                    if qi >= j.min_position { prop_assert!(next >= j.min_position - 1e-6, "crosses min: q={} v={}", qi, v); }
                    else { prop_assert!(v >= 0.0); }
                    if out.flags & (flags::STOPPED | flags::POSITION_LIMITED) == 0 {
                        prop_assert!((v - prev[i]).abs() <= j.max_acceleration * cfg.dt + 1e-5, "jump {} -> {}", prev[i], v);
                    }
                    if out.is_stopped() { prop_assert_eq!(v, 0.0); }
                    prev[i] = v;
                }
                if cmd.iter().any(|c| !c.is_finite()) {
                    prop_assert!(out.is_stopped());
                    prop_assert_eq!(s.latched(), Some(StopReason::NonFinite));
                }
            }
        }
    }
}
