//! The bridge's TOML configuration (`--config bridge.toml`).
//!
//! Every field has a default; a missing file section keeps the defaults.
//! Example (all keys optional):
//!
//! ```toml
//! robot = "127.0.0.1:47800"   # the robot's (or emulator's) UDP address
//! bind = "0.0.0.0:0"          # local address of the bridge
//! task = "excavation"         # expected task (sets default rate and limits)
//! rate_hz = 10.0              # control rate; default 1/dt of the task
//! seed = 42                   # seeds of episodes (EpisodeSeeds::collection)
//! method = "TAW-DI"
//!
//! [safety]                    # see safety::SafetyConfig
//! max_stale_ticks = 10
//! max_sequence_gap = 10
//! max_sigma_trace = 0.5
//! [[safety.joints]]
//! has_position_limits = true
//! min_position = -0.5
//! max_position = 1.2
//! max_velocity = 0.6
//!
//! [training]                  # tawdi::MethodConfig (β, threshold, policy …)
//! temperature = 1.0
//!
//! [emulator]                  # emulator::EmulatorConfig
//! bind = "127.0.0.1:47800"
//! command_timeout_ms = 200
//! [emulator.faults]
//! drop_rate = 0.0
//! ```

use std::net::SocketAddr;
use std::path::Path;

use serde::{Deserialize, Serialize};
use tawdi::alg1::MethodConfig;
use tawdi::task::TaskKind;

use crate::emulator::{EmulatorConfig, default_task_name};
use crate::safety::SafetyConfig;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BridgeConfig {
    pub robot: SocketAddr,
    pub bind: SocketAddr,
    pub task: String,
    pub rate_hz: Option<f64>,
    pub seed: u64,
    pub method: String,
    pub safety: Option<SafetyConfig>,
    pub training: Option<MethodConfig>,
    pub emulator: EmulatorConfig,
    /// Joint state from motion capture (NatNet) instead of the robot's state.
    pub mocap: Option<MocapConfig>,
}

/// The `[mocap]` table: where NatNet frames arrive and how to read them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MocapConfig {
    /// Local address to receive on (Motive's data port is 1511).
    pub bind: SocketAddr,
    /// Multicast group to join (Motive's default 239.255.42.99), if any.
    pub multicast: Option<std::net::Ipv4Addr>,
    pub version: crate::natnet::Version,
    /// Motive's frame rate (velocities use frame numbers as the time base).
    pub frame_rate_hz: Option<f64>,
    /// Low-pass cutoff of the velocity estimate.
    pub cutoff_hz: Option<f64>,
    pub model: crate::natnet::JointModel,
}

impl Default for MocapConfig {
    fn default() -> Self {
        Self {
            bind: "0.0.0.0:1511".parse().expect("valid address"),
            multicast: None,
            version: crate::natnet::Version::V4_1,
            frame_rate_hz: Some(120.0),
            cutoff_hz: Some(20.0),
            model: crate::natnet::JointModel::default(),
        }
    }
}

impl MocapConfig {
    pub fn receiver(&self) -> std::io::Result<crate::natnet::MocapReceiver> {
        let mut rx = crate::natnet::MocapReceiver::bind(
            self.bind,
            self.multicast,
            self.version,
            self.model.clone(),
            self.cutoff_hz,
        )?;
        rx.frame_rate_hz = self.frame_rate_hz;
        Ok(rx)
    }
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            robot: "127.0.0.1:47800".parse().expect("valid address"),
            bind: "0.0.0.0:0".parse().expect("valid address"),
            task: default_task_name().into(),
            rate_hz: None,
            seed: 42,
            method: "TAW-DI".into(),
            safety: None,
            training: None,
            emulator: EmulatorConfig::default(),
            mocap: None,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{0}: {1}")]
    Io(String, std::io::Error),
    #[error("{0}: {1}")]
    Toml(String, toml::de::Error),
    #[error("unknown task {0:?}")]
    UnknownTask(String),
}

impl BridgeConfig {
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            None => Ok(Self::default()),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| ConfigError::Io(p.display().to_string(), e))?;
                Self::parse(&text).map_err(|e| ConfigError::Toml(p.display().to_string(), e))
            }
        }
    }

    pub fn parse(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    pub fn task_kind(&self) -> Result<TaskKind, ConfigError> {
        TaskKind::from_name(&self.task).ok_or_else(|| ConfigError::UnknownTask(self.task.clone()))
    }

    /// Control rate: configured, or 1/dt of the task.
    pub fn rate_hz(&self) -> Result<f64, ConfigError> {
        match self.rate_hz {
            Some(r) => Ok(r),
            None => Ok(1.0 / self.task_kind()?.scenario().task.dt()),
        }
    }

    /// Safety limits: configured, or the task's defaults.
    pub fn safety(&self) -> Result<SafetyConfig, ConfigError> {
        match &self.safety {
            Some(s) => Ok(s.clone()),
            None => Ok(crate::tasks::default_safety(self.task_kind()?)),
        }
    }

    /// The Alg. 1 configuration: configured, or the task's suggested one.
    pub fn training(&self) -> Result<MethodConfig, ConfigError> {
        match &self.training {
            Some(t) => Ok(t.clone()),
            None => Ok(MethodConfig::for_task(&self.task_kind()?.scenario().defaults)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_parses() {
        let text = r#"
robot = "127.0.0.1:5000"
rate_hz = 20.0
task = "reaching"
[safety]
max_stale_ticks = 3
[[safety.joints]]
max_velocity = 0.5
[[safety.joints]]
has_position_limits = true
min_position = -1.0
max_position = 1.0
[emulator]
command_timeout_ms = 150
[emulator.faults]
drop_rate = 0.2
"#;
        let c = BridgeConfig::parse(text).unwrap();
        assert_eq!(c.robot.port(), 5000);
        assert_eq!(c.rate_hz().unwrap(), 20.0);
        let s = c.safety().unwrap();
        assert_eq!(s.max_stale_ticks, 3);
        assert_eq!(s.joints.len(), 2);
        assert!(s.joints[1].has_position_limits);
        assert_eq!(c.emulator.faults.drop_rate, 0.2);
        assert!(BridgeConfig::parse("robto = 1").is_err(), "typos are errors");
    }
}
