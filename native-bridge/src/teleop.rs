//! Teleoperation sources: what the operator's hands say each tick.
//!
//! - [`ScriptedTeleop`]: a fixed sequence of inputs (tests, demos).
//! - [`KeyboardTeleop`]: keys on a terminal (`stty` raw mode, a reader
//!   thread): `q/a`, `w/s`, `e/d` drive joints 1–3 up/down; motion keys are
//!   the deadman (velocity only while a key repeats, released 250 ms after the
//!   last key press); `space` latches the e-stop, `r` resets it, `x` quits.
//! - `GamepadTeleop` (feature `gamepad`, gilrs; needs libudev-dev): left
//!   stick → joints 1–2, right stick Y → joint 3, the right shoulder button
//!   is the deadman, `South` e-stop, `Start` reset.

use std::sync::mpsc::{Receiver, TryRecvError};
use std::time::{Duration, Instant};

/// Why a teleoperation source could not start.
#[derive(Debug, thiserror::Error)]
pub enum TeleopError {
    /// The keyboard's reader thread could not be started.
    #[error(transparent)]
    Keyboard(std::io::Error),
    /// Standard input is not a terminal (a pipe, a file, `/dev/null`): no
    /// operator can press a key, so no deadman can be held.
    #[error(
        "standard input is not a terminal: the keyboard teleop (and its deadman) needs one; run it in a terminal, \
         or use --source gamepad"
    )]
    NoTerminal,
    /// gilrs found no usable gamepad backend (feature `gamepad`). Its error
    /// is kept as text: gilrs's error type may hold the backend itself.
    #[error("{0}")]
    Gamepad(String),
}

/// One tick of operator input.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TeleopInput {
    /// Requested joint velocities (may be empty for a deadman-only source).
    pub velocity: Vec<f32>,
    pub deadman: bool,
    /// Latch the e-stop.
    pub estop: bool,
    /// Clear a latched stop.
    pub reset: bool,
    /// End the episode.
    pub quit: bool,
}

/// A source of operator input.
pub trait Teleop: Send {
    fn name(&self) -> &str;
    /// Input for the current tick (`dim` joints).
    fn poll(&mut self, dim: usize) -> TeleopInput;
}

/// A scripted operator: input `k` on tick `k`, then the last one forever.
#[derive(Clone, Debug)]
pub struct ScriptedTeleop {
    pub script: Vec<TeleopInput>,
    k: usize,
}

impl ScriptedTeleop {
    pub fn new(script: Vec<TeleopInput>) -> Self {
        Self { script, k: 0 }
    }

    /// Deadman always held, no motion: the deadman source of `deploy` tests.
    pub fn deadman_held() -> Self {
        Self::new(vec![TeleopInput { deadman: true, ..TeleopInput::default() }])
    }
}

impl Teleop for ScriptedTeleop {
    fn name(&self) -> &str {
        "scripted"
    }
    fn poll(&mut self, dim: usize) -> TeleopInput {
        let mut input = self.script.get(self.k).or(self.script.last()).cloned().unwrap_or_default();
        input.velocity.resize(dim, 0.0);
        self.k += 1;
        input
    }
}

/// Keyboard teleop on a terminal.
pub struct KeyboardTeleop {
    keys: Receiver<u8>,
    speed: f32,
    velocity: Vec<f32>,
    last_motion: Option<Instant>,
    restore: Option<String>,
}

impl KeyboardTeleop {
    /// Put the terminal in raw mode (restored on drop) and read keys.
    /// Without a terminal on standard input: [`TeleopError::NoTerminal`]
    /// (before, a `/dev/null` stdin read as "quit" at once and an empty
    /// episode was saved).
    pub fn start(speed: f32) -> Result<Self, TeleopError> {
        use std::io::IsTerminal;
        if !std::io::stdin().is_terminal() {
            return Err(TeleopError::NoTerminal);
        }
        let saved = std::process::Command::new("stty")
            .arg("-g")
            .stdin(std::process::Stdio::inherit())
            .output()
            .ok()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
        let _ = std::process::Command::new("stty").args(["-icanon", "-echo", "min", "1"]).status();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::Builder::new()
            .name("tawdi-keyboard".into())
            .spawn(move || {
                use std::io::Read;
                let mut stdin = std::io::stdin();
                let mut b = [0u8; 1];
                while let Ok(1) = stdin.read(&mut b) {
                    if tx.send(b[0]).is_err() {
                        break;
                    }
                }
            })
            .map_err(TeleopError::Keyboard)?;
        Ok(Self { keys: rx, speed, velocity: Vec::new(), last_motion: None, restore: saved })
    }
}

impl Drop for KeyboardTeleop {
    fn drop(&mut self) {
        if let Some(s) = &self.restore {
            let _ = std::process::Command::new("stty").arg(s).status();
        }
    }
}

/// The key map of [`KeyboardTeleop`], as pure code: key → (joint, sign).
pub fn key_motion(key: u8) -> Option<(usize, f32)> {
    match key {
        b'q' => Some((0, 1.0)),
        b'a' => Some((0, -1.0)),
        b'w' => Some((1, 1.0)),
        b's' => Some((1, -1.0)),
        b'e' => Some((2, 1.0)),
        b'd' => Some((2, -1.0)),
        _ => None,
    }
}

impl Teleop for KeyboardTeleop {
    fn name(&self) -> &str {
        "keyboard"
    }
    fn poll(&mut self, dim: usize) -> TeleopInput {
        let mut input = TeleopInput::default();
        self.velocity.resize(dim, 0.0);
        let mut pressed = vec![0.0f32; dim];
        let mut any = false;
        loop {
            match self.keys.try_recv() {
                Ok(k) => match k {
                    b' ' => input.estop = true,
                    b'r' => input.reset = true,
                    b'x' => input.quit = true,
                    k => {
                        if let Some((j, s)) = key_motion(k)
                            && j < dim
                        {
                            pressed[j] = s * self.speed;
                            any = true;
                        }
                    }
                },
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    input.quit = true;
                    break;
                }
            }
        }
        if any {
            self.velocity = pressed;
            self.last_motion = Some(Instant::now());
        }
        let held = self.last_motion.is_some_and(|t| t.elapsed() < Duration::from_millis(250));
        if !held {
            self.velocity.iter_mut().for_each(|v| *v = 0.0);
        }
        input.deadman = held;
        input.velocity = self.velocity.clone();
        input
    }
}

#[cfg(feature = "gamepad")]
pub use gamepad::GamepadTeleop;

#[cfg(feature = "gamepad")]
mod gamepad {
    use super::{Teleop, TeleopError, TeleopInput};
    use gilrs::{Axis, Button, Gilrs};

    /// A gamepad via gilrs.
    pub struct GamepadTeleop {
        gilrs: Gilrs,
        pub speed: f32,
    }

    impl GamepadTeleop {
        /// Refused without a connected gamepad: no device, no deadman.
        pub fn start(speed: f32) -> Result<Self, TeleopError> {
            let gilrs = Gilrs::new().map_err(|e| TeleopError::Gamepad(e.to_string()))?;
            if gilrs.gamepads().next().is_none() {
                return Err(TeleopError::Gamepad(
                    "no gamepad is connected: connect one, or use --source keyboard".into(),
                ));
            }
            Ok(Self { gilrs, speed })
        }
    }

    impl Teleop for GamepadTeleop {
        fn name(&self) -> &str {
            "gamepad"
        }
        fn poll(&mut self, dim: usize) -> TeleopInput {
            while self.gilrs.next_event().is_some() {}
            let mut input = TeleopInput { velocity: vec![0.0; dim], ..TeleopInput::default() };
            if let Some((_, pad)) = self.gilrs.gamepads().next() {
                let axes = [Axis::LeftStickY, Axis::LeftStickX, Axis::RightStickY];
                for (i, a) in axes.iter().enumerate().take(dim) {
                    input.velocity[i] = pad.value(*a) * self.speed;
                }
                input.deadman = pad.is_pressed(Button::RightTrigger);
                input.estop = pad.is_pressed(Button::South);
                input.reset = pad.is_pressed(Button::Start);
            }
            input
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripted_repeats_its_last_input() {
        let mut s = ScriptedTeleop::new(vec![
            TeleopInput { velocity: vec![1.0], deadman: true, ..Default::default() },
            TeleopInput { velocity: vec![0.5, 0.5], deadman: false, ..Default::default() },
        ]);
        assert_eq!(s.poll(3).velocity, vec![1.0, 0.0, 0.0]);
        let b = s.poll(3);
        assert!(!b.deadman);
        assert_eq!(s.poll(3), b);
    }

    #[test]
    fn key_map_covers_three_joints_both_ways() {
        let mut seen = std::collections::HashSet::new();
        for k in b"qawsed" {
            let (j, s) = key_motion(*k).unwrap();
            seen.insert((j, s as i32));
        }
        assert_eq!(seen.len(), 6);
        assert_eq!(key_motion(b' '), None);
    }

    /// A source that cannot start says why in the words of its cause.
    #[test]
    fn start_errors_read_as_their_cause() {
        let io = std::io::Error::other("no threads left");
        assert_eq!(TeleopError::Keyboard(io).to_string(), "no threads left");
        assert_eq!(TeleopError::Gamepad("no backend".into()).to_string(), "no backend");
    }
}
