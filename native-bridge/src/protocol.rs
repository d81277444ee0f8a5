//! The wire protocol between the bridge and the robot (or its emulator).
//!
//! One message per UDP datagram: a fixed 20-byte little-endian header, then a
//! UTF-8 JSON body (serde). Byte layout, message kinds and the body fields are
//! documented in `docs/protocol.md` so that a microcontroller or another
//! language can implement the robot side.
//!
//! ```text
//! offset size field
//!  0      4   magic        b"TWDI"
//!  4      1   version      1
//!  5      1   kind         1 command, 2 state, 3 reset, 4 reset_ack, 5 mass
//!  6      2   body_len     u16, bytes of body that follow the header
//!  8      4   seq          u32, per sender and kind stream, +1 per message
//! 12      8   stamp_us     u64, sender's monotonic clock in microseconds
//! 20   body_len body       JSON object (fields per kind)
//! ```
//!
//! Decoding never panics: a short, foreign, truncated or malformed datagram
//! is a [`DecodeError`], which the transports count and drop.

use serde::{Deserialize, Serialize};

pub const MAGIC: [u8; 4] = *b"TWDI";
pub const VERSION: u8 = 1;
pub const HEADER_LEN: usize = 20;
/// Largest datagram the bridge sends or accepts (fits an Ethernet MTU with
/// room to spare for the 31-value excavation state).
pub const MAX_DATAGRAM: usize = 1400;

/// Message kinds (header byte 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Kind {
    Command = 1,
    State = 2,
    Reset = 3,
    ResetAck = 4,
    Mass = 5,
}

impl Kind {
    pub fn from_u8(b: u8) -> Option<Kind> {
        Some(match b {
            1 => Kind::Command,
            2 => Kind::State,
            3 => Kind::Reset,
            4 => Kind::ResetAck,
            5 => Kind::Mass,
            _ => return None,
        })
    }
}

/// The fixed header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    pub kind: Kind,
    pub seq: u32,
    /// Sender's monotonic clock (µs since the sender started).
    pub stamp_us: u64,
}

/// Bridge → robot: joint velocity command (rad/s, or m/s for the reaching
/// task), already through the safety layer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Command {
    pub velocity: Vec<f32>,
    /// True asks the robot to stop and hold (an e-stop is latched in the
    /// bridge; the robot applies zero velocity while this is set).
    #[serde(default)]
    pub stop: bool,
}

/// Robot → bridge: the observation `s_t` and what the robot applied.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Steps taken in the current episode (the task's `t`).
    pub step: u32,
    /// Sensor frame counter: advances with every fresh sensor sample. A frozen
    /// sensor keeps sending packets with the same frame.
    pub frame: u64,
    /// Observation `s_t` (excavation: 3 joint angles, 3 joint velocities,
    /// 25 surface heights).
    pub obs: Vec<f32>,
    /// Velocity the robot applied during the last step (zero after its
    /// command time-out).
    pub applied: Vec<f32>,
    /// Sequence number of the last command applied.
    pub command_seq: u32,
    /// The episode is over (horizon reached or ended early).
    #[serde(default)]
    pub done: bool,
    /// Task achievement `R(τ)` once `done` (emulator only; a real robot
    /// leaves it out and the bridge scores from the mass sensor).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub achievement: Option<f64>,
    /// The robot's command watchdog has tripped (no command within its
    /// time-out): it is holding zero velocity.
    #[serde(default)]
    pub timed_out: bool,
}

/// Bridge → robot: start an episode (home, reset the soil). The emulator
/// resets its simulator with `seed`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reset {
    pub seed: u64,
}

/// Robot → bridge: the episode has started.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResetAck {
    pub seed: u64,
    pub task: String,
    pub obs_dim: u32,
    pub action_dim: u32,
    pub horizon: u32,
    /// Control period (s).
    pub dt: f64,
    pub obs: Vec<f32>,
    pub frame: u64,
    /// Sequence number the next `State` will carry, so that the bridge counts
    /// a loss of the very first state packet too.
    #[serde(default)]
    pub next_state_seq: u32,
}

/// Mass sensor: the soil moved so far in this episode (kg).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mass {
    pub kg: f64,
    #[serde(default)]
    pub step: u32,
}

/// A decoded message body.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    Command(Command),
    State(State),
    Reset(Reset),
    ResetAck(ResetAck),
    Mass(Mass),
}

impl Message {
    pub fn kind(&self) -> Kind {
        match self {
            Message::Command(_) => Kind::Command,
            Message::State(_) => Kind::State,
            Message::Reset(_) => Kind::Reset,
            Message::ResetAck(_) => Kind::ResetAck,
            Message::Mass(_) => Kind::Mass,
        }
    }
}

/// Why a datagram was dropped.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DecodeError {
    #[error("datagram of {0} bytes is shorter than the header")]
    TooShort(usize),
    #[error("foreign datagram (bad magic)")]
    BadMagic,
    #[error("unsupported protocol version {0}")]
    BadVersion(u8),
    #[error("unknown message kind {0}")]
    UnknownKind(u8),
    #[error("body length {declared} does not match the {actual} bytes received")]
    Length { declared: usize, actual: usize },
    #[error("malformed body: {0}")]
    Body(String),
}

/// Why a message could not be encoded.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum EncodeError {
    #[error("message of {0} bytes exceeds the datagram limit")]
    TooLarge(usize),
    #[error("message holds a non-finite number (JSON has no NaN)")]
    NonFinite,
}

/// Encode header and body into one datagram.
pub fn encode(seq: u32, stamp_us: u64, msg: &Message) -> Result<Vec<u8>, EncodeError> {
    let body = match msg {
        Message::Command(m) => serde_json::to_vec(m),
        Message::State(m) => serde_json::to_vec(m),
        Message::Reset(m) => serde_json::to_vec(m),
        Message::ResetAck(m) => serde_json::to_vec(m),
        Message::Mass(m) => serde_json::to_vec(m),
    }
    .map_err(|_| EncodeError::NonFinite)?;
    // serde_json writes NaN/∞ as `null`, which would not decode: refuse.
    if contains_null(&body) {
        return Err(EncodeError::NonFinite);
    }
    let total = HEADER_LEN + body.len();
    if total > MAX_DATAGRAM {
        return Err(EncodeError::TooLarge(total));
    }
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(&MAGIC);
    out.push(VERSION);
    out.push(msg.kind() as u8);
    out.extend_from_slice(&(body.len() as u16).to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&stamp_us.to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

fn contains_null(body: &[u8]) -> bool {
    body.windows(4).any(|w| w == b"null")
}

/// Decode one datagram. Never panics.
pub fn decode(bytes: &[u8]) -> Result<(Header, Message), DecodeError> {
    if bytes.len() < HEADER_LEN {
        return Err(DecodeError::TooShort(bytes.len()));
    }
    if bytes[0..4] != MAGIC {
        return Err(DecodeError::BadMagic);
    }
    if bytes[4] != VERSION {
        return Err(DecodeError::BadVersion(bytes[4]));
    }
    let kind = Kind::from_u8(bytes[5]).ok_or(DecodeError::UnknownKind(bytes[5]))?;
    let declared = u16::from_le_bytes([bytes[6], bytes[7]]) as usize;
    let body = &bytes[HEADER_LEN..];
    if declared != body.len() {
        return Err(DecodeError::Length { declared, actual: body.len() });
    }
    let seq = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
    let mut stamp = [0u8; 8];
    stamp.copy_from_slice(&bytes[12..20]);
    let stamp_us = u64::from_le_bytes(stamp);
    let err = |e: serde_json::Error| DecodeError::Body(e.to_string());
    let msg = match kind {
        Kind::Command => Message::Command(serde_json::from_slice(body).map_err(err)?),
        Kind::State => Message::State(serde_json::from_slice(body).map_err(err)?),
        Kind::Reset => Message::Reset(serde_json::from_slice(body).map_err(err)?),
        Kind::ResetAck => Message::ResetAck(serde_json::from_slice(body).map_err(err)?),
        Kind::Mass => Message::Mass(serde_json::from_slice(body).map_err(err)?),
    };
    Ok((Header { kind, seq, stamp_us }, msg))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> Message {
        Message::State(State {
            step: 3,
            frame: 7,
            obs: vec![0.25; 31],
            applied: vec![0.5, -0.5, 0.0],
            command_seq: 2,
            done: false,
            achievement: None,
            timed_out: false,
        })
    }

    #[test]
    fn round_trip_every_kind() {
        let msgs = [
            Message::Command(Command { velocity: vec![0.1, -0.2, 0.3], stop: false }),
            state(),
            Message::Reset(Reset { seed: u64::MAX }),
            Message::ResetAck(ResetAck {
                seed: 1,
                task: "excavation".into(),
                obs_dim: 31,
                action_dim: 3,
                horizon: 100,
                dt: 0.1,
                obs: vec![1.5; 31],
                frame: 0,
                next_state_seq: 17,
            }),
            Message::Mass(Mass { kg: 1.25, step: 9 }),
        ];
        for (i, m) in msgs.iter().enumerate() {
            let bytes = encode(i as u32 + 10, 123_456, m).unwrap();
            let (h, back) = decode(&bytes).unwrap();
            assert_eq!(h.seq, i as u32 + 10);
            assert_eq!(h.stamp_us, 123_456);
            assert_eq!(h.kind, m.kind());
            assert_eq!(&back, m);
        }
    }

    #[test]
    fn header_layout_is_as_documented() {
        let bytes = encode(0x0102_0304, 0x1122_3344_5566_7788, &Message::Reset(Reset { seed: 5 })).unwrap();
        assert_eq!(&bytes[0..4], b"TWDI");
        assert_eq!(bytes[4], 1);
        assert_eq!(bytes[5], 3);
        assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]) as usize, bytes.len() - 20);
        assert_eq!(&bytes[8..12], &[4, 3, 2, 1]);
        assert_eq!(&bytes[12..20], &[0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11]);
        assert_eq!(&bytes[20..], br#"{"seed":5}"#);
    }

    /// The example datagram of docs/protocol.md, byte for byte.
    #[test]
    fn documented_example_round_trips() {
        let mut bytes = vec![
            0x54, 0x57, 0x44, 0x49, 0x01, 0x01, 0x28, 0x00, 0x07, 0x00, 0x00, 0x00, 0x87, 0xd6, 0x12, 0x00, 0x00, 0x00,
            0x00, 0x00,
        ];
        bytes.extend_from_slice(br#"{"velocity":[0.1,-0.2,0.3],"stop":false}"#);
        let (h, m) = decode(&bytes).unwrap();
        assert_eq!(h, Header { kind: Kind::Command, seq: 7, stamp_us: 1_234_567 });
        let cmd = Message::Command(Command { velocity: vec![0.1, -0.2, 0.3], stop: false });
        assert_eq!(m, cmd);
        assert_eq!(encode(7, 1_234_567, &cmd).unwrap(), bytes);
    }

    #[test]
    fn non_finite_commands_cannot_be_sent() {
        let m = Message::Command(Command { velocity: vec![f32::NAN], stop: false });
        assert_eq!(encode(0, 0, &m), Err(EncodeError::NonFinite));
    }

    #[test]
    fn malformed_datagrams_are_errors() {
        let good = encode(1, 2, &state()).unwrap();
        assert_eq!(decode(&good[..5]), Err(DecodeError::TooShort(5)));
        let mut foreign = good.clone();
        foreign[0] = b'X';
        assert_eq!(decode(&foreign), Err(DecodeError::BadMagic));
        let mut v2 = good.clone();
        v2[4] = 2;
        assert_eq!(decode(&v2), Err(DecodeError::BadVersion(2)));
        let mut k = good.clone();
        k[5] = 99;
        assert_eq!(decode(&k), Err(DecodeError::UnknownKind(99)));
        assert!(matches!(decode(&good[..good.len() - 3]), Err(DecodeError::Length { .. })));
        let mut wrong_body = encode(1, 2, &Message::Reset(Reset { seed: 1 })).unwrap();
        wrong_body[5] = Kind::State as u8;
        assert!(matches!(decode(&wrong_body), Err(DecodeError::Body(_))));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
        /// Random bytes, and random corruptions of a valid datagram, never panic.
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200)) {
            let _ = decode(&bytes);
            let mut good = encode(1, 2, &state()).unwrap();
            for (i, b) in bytes.iter().enumerate() {
                let j = (*b as usize * 7 + i * 13) % good.len();
                good[j] ^= b.wrapping_add(1);
            }
            let _ = decode(&good);
            let cut = bytes.len() % (good.len() + 1);
            let _ = decode(&good[..cut]);
        }
    }
}
