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
//!  5      1   kind         1 command, 2 state, 3 reset, 4 reset_ack, 5 mass, 6 release
//!  6      2   body_len     u16, bytes of body that follow the header
//!  8      4   seq          u32, per sender and kind stream, +1 per message
//! 12      8   stamp_us     u64, sender's monotonic clock in microseconds
//! 20   body_len body       JSON object (fields per kind)
//! ```
//!
//! Decoding never panics: a short, foreign, truncated or malformed datagram
//! is a [`DecodeError`], which the transports count and drop.
//!
//! **Authenticated datagrams** (a pre-shared [`AuthKey`] is configured) carry
//! version byte [`VERSION_AUTH`] (2) and a 32-byte HMAC-SHA-256 tag after the
//! body, computed over header and body (`bytes[0 .. 20 + body_len]`). A
//! receiver with a key refuses version-1 datagrams and wrong tags; a receiver
//! without a key refuses version-2 datagrams (it cannot check them).

use hmac::{Hmac, Mac};
use serde::{Deserialize, Serialize};
use sha2::Sha256;

pub const MAGIC: [u8; 4] = *b"TWDI";
/// Version byte of an unauthenticated datagram.
pub const VERSION: u8 = 1;
/// Version byte of an authenticated datagram (version 1 + a trailing tag).
pub const VERSION_AUTH: u8 = 2;
pub const HEADER_LEN: usize = 20;
/// Length of the HMAC-SHA-256 tag of an authenticated datagram.
pub const TAG_LEN: usize = 32;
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
    Release = 6,
}

impl Kind {
    pub fn from_u8(b: u8) -> Option<Kind> {
        Some(match b {
            1 => Kind::Command,
            2 => Kind::State,
            3 => Kind::Reset,
            4 => Kind::ResetAck,
            5 => Kind::Mass,
            6 => Kind::Release,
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
    /// 25 surface heights). Read by [`observation`]: an entry beyond f32's
    /// range or `null` reads as non-finite (the bridge then aborts the
    /// episode), instead of failing the whole datagram.
    #[serde(deserialize_with = "observation::deserialize")]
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
///
/// On the wire the seed is a **decimal string** (`{"seed":"18446744073709551615"}`):
/// a u64 does not survive a JSON parser that reads numbers as doubles (above
/// 2⁵³). A plain JSON integer is accepted too when decoding.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reset {
    #[serde(with = "seed_string")]
    pub seed: u64,
}

/// Robot → bridge: the episode has started.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResetAck {
    /// The seed of the `reset` it answers, echoed (decimal string on the
    /// wire, like [`Reset::seed`]).
    #[serde(with = "seed_string")]
    pub seed: u64,
    pub task: String,
    pub obs_dim: u32,
    pub action_dim: u32,
    pub horizon: u32,
    /// Control period (s).
    pub dt: f64,
    /// The observation `s_0` after the reset, read like [`State::obs`].
    #[serde(deserialize_with = "observation::deserialize")]
    pub obs: Vec<f32>,
    pub frame: u64,
    /// Sequence number the next `State` will carry, so that the bridge counts
    /// a loss of the very first state packet too.
    #[serde(default)]
    pub next_state_seq: u32,
}

/// Bridge → robot: the session is over — stop, and forget the peer (the
/// robot's pin, `docs/protocol.md`, "The robot's peer"). The body is `{}`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Release {}

/// Mass sensor: the soil moved so far in this episode (kg).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mass {
    pub kg: f64,
    #[serde(default)]
    pub step: u32,
}

/// The one rule for an observation's entries on the wire (`docs/protocol.md`,
/// "Observations"): a JSON number is read as a double and rounded to f32, so
/// a number beyond f32's range (`1e39`) reads as ±∞; `null` (what
/// JavaScript's `JSON.stringify` writes for NaN and ∞) reads as NaN. The
/// datagram itself stays valid: the bridge sees the non-finite entry and ends
/// the episode as aborted, with the stop sent (`episode::run_episode`). What
/// is not JSON at all (`NaN`, `Infinity` tokens, a number beyond a double such
/// as `1e400`) does not parse: the datagram is malformed, like any other.
pub mod observation {
    use serde::{Deserialize, Deserializer};

    /// One entry as f32: out of range → ±∞, `null` → NaN.
    pub fn entry(v: Option<f64>) -> f32 {
        match v {
            Some(x) => x as f32,
            None => f32::NAN,
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
        let raw = Vec::<Option<f64>>::deserialize(d)?;
        Ok(raw.into_iter().map(entry).collect())
    }
}

/// A u64 as a decimal string on the wire; a string or a JSON integer is read.
mod seed_string {
    use serde::de::{self, Visitor};
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(v)
    }

    struct SeedVisitor;

    impl Visitor<'_> for SeedVisitor {
        type Value = u64;

        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a seed: a decimal string of a u64, or a non-negative integer")
        }

        fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }

        fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::custom("negative seed"))
        }

        fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
            // Digits only (no sign, no spaces, no exponent), at most u64::MAX.
            if v.is_empty() || !v.bytes().all(|b| b.is_ascii_digit()) {
                return Err(E::custom("seed string must be decimal digits"));
            }
            v.parse().map_err(|_| E::custom("seed out of the u64 range"))
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        d.deserialize_any(SeedVisitor)
    }
}

/// A pre-shared key for authenticated datagrams (HMAC-SHA-256), 16 to 64
/// bytes. Its `Debug` form never shows the key.
#[derive(Clone, PartialEq, Eq)]
pub struct AuthKey(Vec<u8>);

impl std::fmt::Debug for AuthKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "AuthKey(<{} bytes, redacted>)", self.0.len())
    }
}

/// Why a key was refused.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum KeyError {
    #[error("the key must be hexadecimal (two digits per byte)")]
    NotHex,
    #[error("the key has {0} bytes; 16 to 64 are required")]
    Length(usize),
}

impl AuthKey {
    pub const MIN_LEN: usize = 16;
    pub const MAX_LEN: usize = 64;

    pub fn new(bytes: Vec<u8>) -> Result<Self, KeyError> {
        if !(Self::MIN_LEN..=Self::MAX_LEN).contains(&bytes.len()) {
            return Err(KeyError::Length(bytes.len()));
        }
        Ok(Self(bytes))
    }

    /// A key written as hexadecimal text (surrounding white space ignored).
    pub fn from_hex(text: &str) -> Result<Self, KeyError> {
        let t = text.trim();
        if !t.len().is_multiple_of(2) || !t.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(KeyError::NotHex);
        }
        let bytes = (0..t.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&t[i..i + 2], 16).map_err(|_| KeyError::NotHex))
            .collect::<Result<Vec<u8>, _>>()?;
        Self::new(bytes)
    }

    fn mac(&self) -> Hmac<Sha256> {
        // HMAC takes keys of any length; `new` bounded it anyway.
        <Hmac<Sha256> as Mac>::new_from_slice(&self.0).expect("HMAC accepts any key length")
    }

    /// HMAC-SHA-256 of `data`.
    pub fn tag(&self, data: &[u8]) -> [u8; TAG_LEN] {
        let mut m = self.mac();
        m.update(data);
        m.finalize().into_bytes().into()
    }

    /// Constant-time check of `tag` over `data`.
    pub fn verify(&self, data: &[u8], tag: &[u8]) -> bool {
        let mut m = self.mac();
        m.update(data);
        m.verify_slice(tag).is_ok()
    }
}

/// A decoded message body.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    Command(Command),
    State(State),
    Reset(Reset),
    ResetAck(ResetAck),
    Mass(Mass),
    Release(Release),
}

impl Message {
    pub fn kind(&self) -> Kind {
        match self {
            Message::Command(_) => Kind::Command,
            Message::State(_) => Kind::State,
            Message::Reset(_) => Kind::Reset,
            Message::ResetAck(_) => Kind::ResetAck,
            Message::Mass(_) => Kind::Mass,
            Message::Release(_) => Kind::Release,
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
    /// A version-1 (untagged) datagram where a key is configured.
    #[error("unauthenticated datagram (a key is configured)")]
    Unauthenticated,
    /// A tagged datagram whose HMAC does not verify with our key.
    #[error("authentication tag does not verify")]
    BadTag,
    /// A tagged datagram, but no key is configured to check it.
    #[error("authenticated datagram, but no key is configured")]
    NoKey,
}

/// Why a message could not be encoded.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum EncodeError {
    #[error("message of {0} bytes exceeds the datagram limit")]
    TooLarge(usize),
    #[error("message holds a non-finite number (JSON has no NaN)")]
    NonFinite,
}

/// Encode header and body into one (unauthenticated, version 1) datagram.
pub fn encode(seq: u32, stamp_us: u64, msg: &Message) -> Result<Vec<u8>, EncodeError> {
    encode_with(seq, stamp_us, msg, None)
}

/// Encode a datagram; with a key, an authenticated one (version 2, the
/// HMAC-SHA-256 of header and body appended).
pub fn encode_with(seq: u32, stamp_us: u64, msg: &Message, key: Option<&AuthKey>) -> Result<Vec<u8>, EncodeError> {
    let body = match msg {
        Message::Command(m) => serde_json::to_vec(m),
        Message::State(m) => serde_json::to_vec(m),
        Message::Reset(m) => serde_json::to_vec(m),
        Message::ResetAck(m) => serde_json::to_vec(m),
        Message::Mass(m) => serde_json::to_vec(m),
        Message::Release(m) => serde_json::to_vec(m),
    }
    .map_err(|_| EncodeError::NonFinite)?;
    // serde_json writes NaN/∞ as `null`, which would not decode: refuse.
    if contains_null(&body) {
        return Err(EncodeError::NonFinite);
    }
    let total = HEADER_LEN + body.len() + if key.is_some() { TAG_LEN } else { 0 };
    if total > MAX_DATAGRAM {
        return Err(EncodeError::TooLarge(total));
    }
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(&MAGIC);
    out.push(if key.is_some() { VERSION_AUTH } else { VERSION });
    out.push(msg.kind() as u8);
    out.extend_from_slice(&(body.len() as u16).to_le_bytes());
    out.extend_from_slice(&seq.to_le_bytes());
    out.extend_from_slice(&stamp_us.to_le_bytes());
    out.extend_from_slice(&body);
    if let Some(k) = key {
        let tag = k.tag(&out);
        out.extend_from_slice(&tag);
    }
    Ok(out)
}

fn contains_null(body: &[u8]) -> bool {
    body.windows(4).any(|w| w == b"null")
}

/// Decode one unauthenticated datagram (no key configured). Never panics.
pub fn decode(bytes: &[u8]) -> Result<(Header, Message), DecodeError> {
    decode_with(bytes, None)
}

/// Decode one datagram; with a key, only an authenticated datagram whose tag
/// verifies is accepted. Never panics.
pub fn decode_with(bytes: &[u8], key: Option<&AuthKey>) -> Result<(Header, Message), DecodeError> {
    if bytes.len() < HEADER_LEN {
        return Err(DecodeError::TooShort(bytes.len()));
    }
    if bytes[0..4] != MAGIC {
        return Err(DecodeError::BadMagic);
    }
    let tagged = match (bytes[4], key) {
        (VERSION, None) => false,
        (VERSION, Some(_)) => return Err(DecodeError::Unauthenticated),
        (VERSION_AUTH, Some(_)) => true,
        (VERSION_AUTH, None) => return Err(DecodeError::NoKey),
        (v, _) => return Err(DecodeError::BadVersion(v)),
    };
    let kind = Kind::from_u8(bytes[5]).ok_or(DecodeError::UnknownKind(bytes[5]))?;
    let declared = u16::from_le_bytes([bytes[6], bytes[7]]) as usize;
    let rest = &bytes[HEADER_LEN..];
    let actual = if tagged { rest.len().saturating_sub(TAG_LEN) } else { rest.len() };
    if declared != actual || (tagged && rest.len() < TAG_LEN) {
        return Err(DecodeError::Length { declared, actual });
    }
    let body = &rest[..declared];
    if let Some(k) = key {
        let signed = HEADER_LEN + declared;
        if !k.verify(&bytes[..signed], &bytes[signed..]) {
            return Err(DecodeError::BadTag);
        }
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
        Kind::Release => Message::Release(serde_json::from_slice(body).map_err(err)?),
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
            Message::Release(Release {}),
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
        assert_eq!(&bytes[20..], br#"{"seed":"5"}"#);
    }

    /// Seeds above 2⁵³ go out as decimal strings (exact through any JSON
    /// parser); an ack echoing the string, or a small plain integer, decodes.
    #[test]
    fn seeds_travel_as_decimal_strings() {
        let bytes = encode(0, 0, &Message::Reset(Reset { seed: u64::MAX })).unwrap();
        assert_eq!(&bytes[20..], br#"{"seed":"18446744073709551615"}"#);
        let body = |b: &[u8]| {
            let mut d = encode(0, 0, &Message::Reset(Reset { seed: 0 })).unwrap();
            d.truncate(HEADER_LEN);
            d[6..8].copy_from_slice(&(b.len() as u16).to_le_bytes());
            d.extend_from_slice(b);
            decode(&d).map(|(_, m)| m)
        };
        assert_eq!(body(br#"{"seed":"9007199254740993"}"#), Ok(Message::Reset(Reset { seed: 9_007_199_254_740_993 })));
        assert_eq!(body(br#"{"seed":1234}"#), Ok(Message::Reset(Reset { seed: 1234 })));
        // A seed that went through a double is not silently taken for another.
        assert!(body(br#"{"seed":1.8446744073709552e19}"#).is_err());
        assert!(body(br#"{"seed":"-1"}"#).is_err());
        assert!(body(br#"{"seed":"18446744073709551616"}"#).is_err());
        assert!(body(br#"{"seed":" 12"}"#).is_err());
    }

    fn test_key() -> AuthKey {
        AuthKey::new((0u8..32).collect()).unwrap()
    }

    const VECTOR_TAG_HEX: &str =
        "7c 98 5f 32 14 f4 35 00 9b b3 f5 ca 4b f5 84 94 f9 ad fc 68 bd cd 17 8e 5a 13 a0 51 2c de 86 26";

    /// The authentication test vector of docs/protocol.md, byte for byte (the
    /// tag was computed independently with Python's `hmac`), and the same hex
    /// text is in the document.
    #[test]
    fn documented_authentication_vector() {
        let mut bytes = vec![
            0x54, 0x57, 0x44, 0x49, 0x02, 0x01, 0x28, 0x00, 0x07, 0x00, 0x00, 0x00, 0x87, 0xd6, 0x12, 0x00, 0x00, 0x00,
            0x00, 0x00,
        ];
        bytes.extend_from_slice(br#"{"velocity":[0.1,-0.2,0.3],"stop":false}"#);
        let tag: Vec<u8> = VECTOR_TAG_HEX.split(' ').map(|h| u8::from_str_radix(h, 16).unwrap()).collect();
        bytes.extend_from_slice(&tag);
        let key = test_key();
        let cmd = Message::Command(Command { velocity: vec![0.1, -0.2, 0.3], stop: false });
        assert_eq!(encode_with(7, 1_234_567, &cmd, Some(&key)).unwrap(), bytes);
        let (h, m) = decode_with(&bytes, Some(&key)).unwrap();
        assert_eq!(h, Header { kind: Kind::Command, seq: 7, stamp_us: 1_234_567 });
        assert_eq!(m, cmd);
        let doc = include_str!("../../docs/protocol.md");
        assert!(doc.contains(VECTOR_TAG_HEX), "docs/protocol.md shows the tag");
        assert!(doc.contains("54 57 44 49  02  01  28 00  07 00 00 00  87 d6 12 00 00 00 00 00"));
        assert!(doc.contains("000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f"));
    }

    /// With a key, untagged, wrongly keyed and tampered datagrams are refused;
    /// without one, tagged datagrams are refused (they cannot be checked).
    #[test]
    fn authentication_refuses_what_does_not_verify() {
        let key = test_key();
        let other = AuthKey::new(vec![7u8; 32]).unwrap();
        let msg = state();
        let plain = encode(1, 2, &msg).unwrap();
        let good = encode_with(1, 2, &msg, Some(&key)).unwrap();
        assert_eq!(good.len(), plain.len() + TAG_LEN);
        assert_eq!(decode_with(&good, Some(&key)).unwrap().1, msg);
        assert_eq!(decode_with(&plain, Some(&key)), Err(DecodeError::Unauthenticated));
        assert_eq!(decode_with(&good, None), Err(DecodeError::NoKey));
        let wrong = encode_with(1, 2, &msg, Some(&other)).unwrap();
        assert_eq!(decode_with(&wrong, Some(&key)), Err(DecodeError::BadTag));
        for i in [5, 8, 12, 25, good.len() - 1] {
            let mut t = good.clone();
            t[i] ^= 1;
            assert!(decode_with(&t, Some(&key)).is_err(), "byte {i} flipped");
        }
        assert!(decode_with(&good[..good.len() - 1], Some(&key)).is_err());
        assert!(decode_with(&good[..HEADER_LEN + 3], Some(&key)).is_err());
        assert_eq!(format!("{key:?}"), "AuthKey(<32 bytes, redacted>)");
        assert_eq!(AuthKey::from_hex(" 000102030405060708090a0b0c0d0e0f\n").unwrap().0, (0u8..16).collect::<Vec<_>>());
        assert_eq!(AuthKey::from_hex("0001"), Err(KeyError::Length(2)));
        assert_eq!(AuthKey::from_hex("zz"), Err(KeyError::NotHex));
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

    /// The observation rule (docs/protocol.md, "Observations"): an entry
    /// beyond f32's range or `null` decodes, as a non-finite entry (which the
    /// bridge then aborts on); what is not JSON, or beyond a double, is a
    /// malformed datagram. `applied` keeps the strict reading.
    #[test]
    fn out_of_range_and_null_observation_entries_decode_as_non_finite() {
        let with_obs = |kind: Kind, body: &str| {
            let mut d = encode(0, 0, &Message::Reset(Reset { seed: 0 })).unwrap();
            d.truncate(HEADER_LEN);
            d[5] = kind as u8;
            d[6..8].copy_from_slice(&(body.len() as u16).to_le_bytes());
            d.extend_from_slice(body.as_bytes());
            decode(&d).map(|(_, m)| m)
        };
        let state = |obs: &str| {
            with_obs(Kind::State, &format!(r#"{{"step":1,"frame":2,"obs":[0.5,{obs}],"applied":[0],"command_seq":1}}"#))
        };
        for (token, want) in [("1e39", f32::INFINITY), ("-1e39", f32::NEG_INFINITY), ("3.5e38", f32::INFINITY)] {
            match state(token) {
                Ok(Message::State(s)) => assert_eq!(s.obs, vec![0.5, want], "{token}"),
                other => panic!("{token}: {other:?}"),
            }
        }
        match state("null") {
            Ok(Message::State(s)) => assert!(s.obs[1].is_nan()),
            other => panic!("null: {other:?}"),
        }
        match state("3.4e38") {
            Ok(Message::State(s)) => assert!(s.obs[1].is_finite(), "f32::MAX is in range"),
            other => panic!("{other:?}"),
        }
        for not_json in ["NaN", "Infinity", "1e400", "\"1\""] {
            assert!(matches!(state(not_json), Err(DecodeError::Body(_))), "{not_json}");
        }
        let ack = with_obs(
            Kind::ResetAck,
            r#"{"seed":"1","task":"excavation","obs_dim":2,"action_dim":3,"horizon":1,"dt":0.1,"obs":[1e39,null],"frame":0}"#,
        );
        match ack {
            Ok(Message::ResetAck(a)) => assert!(a.obs.iter().all(|x| !x.is_finite())),
            other => panic!("{other:?}"),
        }
        let applied = with_obs(Kind::State, r#"{"step":1,"frame":2,"obs":[0.5],"applied":[1e39],"command_seq":1}"#);
        assert!(matches!(applied, Err(DecodeError::Body(_))));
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
        let mut v3 = good.clone();
        v3[4] = 3;
        assert_eq!(decode(&v3), Err(DecodeError::BadVersion(3)));
        let mut v2 = good.clone();
        v2[4] = 2;
        assert_eq!(decode(&v2), Err(DecodeError::NoKey), "a tagged datagram needs a key");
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
            let key = AuthKey::new(vec![1u8; 16]).unwrap();
            let _ = decode_with(&bytes, Some(&key));
            let mut tagged = encode_with(1, 2, &state(), Some(&key)).unwrap();
            let cut = bytes.len() % (tagged.len() + 1);
            let _ = decode_with(&tagged[..cut], Some(&key));
            for (i, b) in bytes.iter().enumerate() {
                let j = (*b as usize * 5 + i * 11) % tagged.len();
                tagged[j] ^= b.wrapping_add(1);
            }
            let _ = decode_with(&tagged, Some(&key));
        }
    }
}
