//! Helpers shared by the integration tests: an emulator on an ephemeral
//! port of 127.0.0.1, a link to it, and scratch directories. The tests of
//! `tawdi-cli` (which spawn the binary) use this file too, through
//! `#[path = "../../native-bridge/tests/common/mod.rs"]`.
#![allow(dead_code)]

use std::path::PathBuf;

use tawdi::TaskKind;
use tawdi_bridge::emulator::{self, ClockMode, EmulatorConfig, EmulatorHandle, Faults};
use tawdi_bridge::link::RobotLink;
use tawdi_bridge::transport::UdpTransport;

pub fn emulator_with(task: TaskKind, clock: ClockMode, faults: Faults, timeout_ms: f64) -> EmulatorHandle {
    let cfg = EmulatorConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        task,
        clock,
        command_timeout_ms: timeout_ms,
        session_timeout_ms: timeout_ms.max(emulator::DEFAULT_SESSION_TIMEOUT_MS),
        rate_hz: None,
        fault_seed: 7,
        faults,
        natnet_out: None,
    };
    emulator::spawn(cfg).expect("emulator starts")
}

pub fn emulator(task: TaskKind) -> EmulatorHandle {
    emulator_with(task, ClockMode::Lockstep, Faults::default(), 1000.0)
}

pub fn link(emu: &EmulatorHandle) -> RobotLink {
    let t = UdpTransport::connect("127.0.0.1:0".parse().unwrap(), emu.addr).expect("bind");
    RobotLink::new(Box::new(t))
}

pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tawdi-bridge-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
