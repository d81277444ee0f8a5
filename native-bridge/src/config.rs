//! The bridge's TOML configuration (`--config bridge.toml`).
//!
//! Every field has a default; a missing table keeps the defaults. The
//! `[safety]` and `[training]` tables are **overlays**: they change only the
//! fields they name, on top of the task's defaults
//! ([`crate::tasks::default_safety`], `MethodConfig::for_task`), and
//! `[[safety.joints]]` entry `i` overlays joint `i`. An unknown field is an
//! error in every table, nested ones included. The documented example is in
//! `docs/bridge.md` (section "Configuration"); a test parses it from there.
//!
//! `task` is a [`TaskKind`] and `method` a [`Method`], parsed with the
//! file: a name that is neither is a TOML error listing the known ones.
//!
//! `[auth]`: the pre-shared key of the authenticated link (docs/protocol.md):
//! `key_file` (hex text), else the environment's `TAWDI_KEY_FILE` (a path)
//! or `TAWDI_KEY` (hex). With a key, authentication is on unless
//! `enabled = false`. The key is never printed.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use tawdi::TaskKind;
use tawdi::alg1::{Method, MethodConfig};

use crate::emulator::{DEFAULT_TASK, EmulatorConfig};
use crate::protocol::{AuthKey, KeyError};
use crate::safety::SafetyConfig;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BridgeConfig {
    pub robot: SocketAddr,
    pub bind: SocketAddr,
    /// The task on the robot (its defaults: rate, safety limits, training).
    pub task: TaskKind,
    pub rate_hz: Option<f64>,
    pub seed: u64,
    /// The method `train` uses, by any of its spellings ([`Method::from_name`]).
    #[serde(with = "method_name")]
    pub method: Method,
    /// Overlay on the task's safety defaults (only the named fields change).
    pub safety: Option<toml::Table>,
    /// Overlay on the task's training defaults (only the named fields change).
    pub training: Option<toml::Table>,
    pub emulator: EmulatorConfig,
    /// The pre-shared key of the authenticated link.
    pub auth: AuthConfig,
    /// Joint state from motion capture (NatNet) instead of the robot's state.
    pub mocap: Option<MocapConfig>,
}

/// The `[auth]` table.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AuthConfig {
    /// A file holding the key as hexadecimal text (16 to 64 bytes).
    pub key_file: Option<PathBuf>,
    /// Authenticate (default: whenever a key is configured). `true` without a
    /// key is an error; `false` turns it off even with a key.
    pub enabled: Option<bool>,
}

/// The `[mocap]` table: where NatNet frames arrive and how to read them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MocapConfig {
    /// Local address to receive on (Motive's data port is 1511).
    pub bind: SocketAddr,
    /// Multicast group to join (Motive's default 239.255.42.99), if any.
    pub multicast: Option<std::net::Ipv4Addr>,
    /// Use only frames from this IP address (the Motive machine). Without it
    /// the stream is pinned to the first sender of a valid frame.
    pub source: Option<std::net::IpAddr>,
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
            source: None,
            version: crate::natnet::Version::V4_1,
            frame_rate_hz: Some(120.0),
            cutoff_hz: Some(20.0),
            model: crate::natnet::JointModel::default(),
        }
    }
}

impl MocapConfig {
    /// Frame rate and cutoff, if given, pass the `--mocap-rate-hz` flag's
    /// check ([`crate::args::MOCAP_RATE_HZ`]): a zero, negative or absurd rate
    /// would turn the velocity estimate into ∞ or NaN.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, v) in [("frame_rate_hz", self.frame_rate_hz), ("cutoff_hz", self.cutoff_hz)] {
            if let Some(v) = v {
                crate::args::MOCAP_RATE_HZ.check(v).map_err(|e| ConfigError::Value(format!("mocap.{name}: {e}")))?;
            }
        }
        Ok(())
    }

    pub fn receiver(&self) -> std::io::Result<crate::natnet::MocapReceiver> {
        let mut rx = crate::natnet::MocapReceiver::bind(
            self.bind,
            self.multicast,
            self.version,
            self.model.clone(),
            self.cutoff_hz,
        )?;
        rx.frame_rate_hz = self.frame_rate_hz;
        rx.source = self.source;
        Ok(rx)
    }
}

impl Default for BridgeConfig {
    fn default() -> Self {
        Self {
            robot: "127.0.0.1:47800".parse().expect("valid address"),
            bind: "0.0.0.0:0".parse().expect("valid address"),
            task: DEFAULT_TASK,
            rate_hz: None,
            seed: 42,
            method: Method::TawDi,
            safety: None,
            training: None,
            emulator: EmulatorConfig::default(),
            auth: AuthConfig::default(),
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
    #[error("[{0}] {1}")]
    Table(String, String),
    /// A value of the right syntax that does not fit its field (a negative
    /// count, a string for a number): `path` is where it is, e.g.
    /// `[safety] link_loss_ticks` or `[emulator.faults] drop_rate`.
    #[error("{path} = {value}: {message}")]
    Field { path: String, value: String, message: String },
    #[error("unknown field `{0}`")]
    UnknownField(String),
    #[error("key {0}: {1}")]
    Key(String, KeyError),
    #[error("[auth] enabled = true, but no key is configured (key_file, TAWDI_KEY_FILE or TAWDI_KEY)")]
    NoKey,
    #[error("{0}")]
    Value(String),
}

/// Merge `over` into `base`: tables field by field, arrays of tables entry
/// by entry (entry `i` onto entry `i`, extra entries appended), anything else
/// replaced.
fn merge(base: &mut toml::Value, over: &toml::Value) {
    use toml::Value;
    match (base, over) {
        (Value::Table(b), Value::Table(o)) => {
            for (k, ov) in o {
                match b.get_mut(k) {
                    Some(bv) => merge(bv, ov),
                    None => {
                        b.insert(k.clone(), ov.clone());
                    }
                }
            }
        }
        (Value::Array(b), Value::Array(o)) if o.iter().chain(b.iter()).all(|v| v.is_table()) => {
            for (i, ov) in o.iter().enumerate() {
                match b.get_mut(i) {
                    Some(bv) => merge(bv, ov),
                    None => b.push(ov.clone()),
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

/// The first key path of `user` that `known` (the parsed value, serialised
/// again) does not have: a field the target type does not know.
fn unknown_key(user: &toml::Value, known: &toml::Value, path: &str) -> Option<String> {
    use toml::Value;
    match (user, known) {
        (Value::Table(u), Value::Table(k)) => u.iter().find_map(|(key, uv)| match k.get(key) {
            None => Some(format!("{path}.{key}")),
            Some(kv) => unknown_key(uv, kv, &format!("{path}.{key}")),
        }),
        (Value::Array(u), Value::Array(k)) => {
            u.iter().zip(k.iter()).enumerate().find_map(|(i, (uv, kv))| unknown_key(uv, kv, &format!("{path}[{i}]")))
        }
        _ => None,
    }
}

/// Largest configuration file read (bytes): 1 MiB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// The first non-finite float (`inf`, `nan`) in `v`, with its path
/// (written by [`field_path`]: `[safety] joints[0].max_velocity`).
fn non_finite(v: &toml::Value, path: &mut Vec<Seg>) -> Option<(String, f64)> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Some((field_path(path), *f)),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            path.push(Seg::Key(k.clone()));
            let found = non_finite(v, path);
            path.pop();
            found
        }),
        toml::Value::Array(a) => a.iter().enumerate().find_map(|(i, v)| {
            path.push(Seg::Index(i));
            let found = non_finite(v, path);
            path.pop();
            found
        }),
        _ => None,
    }
}

/// One step of a key path: a key, or an entry of an array of tables.
#[derive(Clone, Debug)]
enum Seg {
    Key(String),
    Index(usize),
}

/// How a key path is written in messages, as the TOML file writes it: the
/// table, then the key within it — `[safety] link_loss_ticks`,
/// `[safety] joints[3].max_velocity`, `[emulator.faults] drop_rate`, and a
/// bare `seed` at the top level.
fn field_path(path: &[Seg]) -> String {
    let split = match path.iter().position(|s| matches!(s, Seg::Index(_))) {
        Some(p) => p.saturating_sub(1),
        None => path.len().saturating_sub(1),
    };
    let table: Vec<&str> =
        path[..split].iter().filter_map(|s| if let Seg::Key(k) = s { Some(k.as_str()) } else { None }).collect();
    let mut rest = String::new();
    for s in &path[split..] {
        match s {
            Seg::Key(k) if rest.is_empty() => rest.push_str(k),
            Seg::Key(k) => {
                rest.push('.');
                rest.push_str(k);
            }
            Seg::Index(i) => rest.push_str(&format!("[{i}]")),
        }
    }
    if table.is_empty() { rest } else { format!("[{}] {rest}", table.join(".")) }
}

pub use crate::args::number_text;

/// A TOML value as the file would write it (the toml crate is built
/// parse-only, without its writer).
fn toml_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => number_text(*f),
        toml::Value::Boolean(b) => b.to_string(),
        toml::Value::Datetime(d) => format!("{d:?}"),
        toml::Value::Array(a) => format!("[{}]", a.iter().map(toml_text).collect::<Vec<_>>().join(", ")),
        toml::Value::Table(t) => {
            format!("{{ {} }}", t.iter().map(|(k, v)| format!("{k} = {}", toml_text(v))).collect::<Vec<_>>().join(", "))
        }
    }
}

/// The first leaf of `user` that on its own, laid over `base`, makes `read`
/// fail, with its path (written by [`field_path`]), its value and the
/// reader's message: how a type error is named, since serde's errors from a
/// `toml::Value` carry no position. Only run on the error path.
fn failing_leaf(
    base: &toml::Value,
    user: &toml::Value,
    read: impl Fn(toml::Value) -> Result<(), String>,
) -> Option<(String, String, String)> {
    fn leaves(v: &toml::Value, path: &mut Vec<Seg>, out: &mut Vec<(Vec<Seg>, toml::Value)>) {
        match v {
            toml::Value::Table(t) if !t.is_empty() => {
                for (k, v) in t {
                    path.push(Seg::Key(k.clone()));
                    leaves(v, path, out);
                    path.pop();
                }
            }
            toml::Value::Array(a) if !a.is_empty() && a.iter().all(|e| e.is_table()) => {
                for (i, e) in a.iter().enumerate() {
                    path.push(Seg::Index(i));
                    leaves(e, path, out);
                    path.pop();
                }
            }
            _ => out.push((path.clone(), v.clone())),
        }
    }
    /// The overlay holding only `v` at `path`.
    fn single(path: &[Seg], v: &toml::Value) -> toml::Value {
        match path.split_first() {
            None => v.clone(),
            Some((Seg::Key(k), rest)) => {
                let mut t = toml::Table::new();
                t.insert(k.clone(), single(rest, v));
                toml::Value::Table(t)
            }
            Some((Seg::Index(i), rest)) => {
                let mut entries = vec![toml::Value::Table(toml::Table::new()); *i];
                entries.push(single(rest, v));
                toml::Value::Array(entries)
            }
        }
    }
    /// `v` without the leaf at `path`.
    fn without(v: &mut toml::Value, path: &[Seg]) {
        match (v, path) {
            (toml::Value::Table(t), [Seg::Key(k)]) => {
                t.remove(k);
            }
            (toml::Value::Table(t), [Seg::Key(k), rest @ ..]) => {
                if let Some(inner) = t.get_mut(k) {
                    without(inner, rest);
                }
            }
            (toml::Value::Array(a), [Seg::Index(i), rest @ ..]) => {
                if let Some(inner) = a.get_mut(*i) {
                    without(inner, rest);
                }
            }
            _ => {}
        }
    }
    let mut all = Vec::new();
    leaves(user, &mut Vec::new(), &mut all);
    let read_over = |overlay: &toml::Value| {
        let mut probe = base.clone();
        merge(&mut probe, overlay);
        read(probe)
    };
    // The leaf whose removal makes the rest read (one wrong value among
    // right ones); else the first leaf that alone fails over the defaults.
    let culprit = all.iter().find(|(path, _)| {
        let mut rest = user.clone();
        without(&mut rest, path);
        read_over(&rest).is_ok()
    });
    let culprit = culprit.or_else(|| all.iter().find(|(path, value)| read_over(&single(path, value)).is_err()))?;
    let (path, value) = culprit;
    let message = read_over(&single(path, value)).err().or_else(|| read_over(user).err())?;
    Some((field_path(path), toml_text(value), message))
}

/// `base` with the fields of `user` laid over it; unknown fields are errors.
pub fn overlay<T: Serialize + DeserializeOwned>(base: &T, user: &toml::Table, table: &str) -> Result<T, ConfigError> {
    let err = |e: String| ConfigError::Table(table.to_string(), e);
    let mut v = toml::Value::try_from(base).map_err(|e| err(e.to_string()))?;
    let user = toml::Value::Table(user.clone());
    merge(&mut v, &user);
    let t: T = match v.try_into() {
        Ok(t) => t,
        Err(e) => {
            // Name the path of an unknown field when the defaults lack it.
            let base = toml::Value::try_from(base).map_err(|e| err(e.to_string()))?;
            if let Some(path) = unknown_key(&user, &base, table) {
                return Err(ConfigError::UnknownField(path));
            }
            // Name the field whose value does not fit (`[safety] link_loss_ticks`).
            let nest = |v: toml::Value| toml::Value::Table(std::iter::once((table.to_string(), v)).collect());
            let read = |v: toml::Value| {
                let inner = v.get(table).cloned().unwrap_or(toml::Value::Table(toml::Table::new()));
                inner.try_into::<T>().map(|_| ()).map_err(|e| e.message().to_string())
            };
            return Err(match failing_leaf(&nest(base), &nest(user.clone()), read) {
                Some((path, value, message)) => ConfigError::Field { path, value, message },
                None => err(e.message().to_string()),
            });
        }
    };
    let back = toml::Value::try_from(&t).map_err(|e| err(e.to_string()))?;
    if let Some(path) = unknown_key(&user, &back, table) {
        return Err(ConfigError::UnknownField(path));
    }
    Ok(t)
}

impl BridgeConfig {
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        match path {
            None => Ok(Self::default()),
            Some(p) => {
                // A configuration is a few hundred bytes; a huge file is a mistake
                // (and the TOML parser's memory grows with it); a FIFO or a
                // device is not a configuration (it would hang or never end).
                let bytes = crate::fsio::read_regular_bounded(p, MAX_CONFIG_BYTES, "configuration file")
                    .map_err(|e| ConfigError::Value(e.to_string()))?;
                let text = String::from_utf8(bytes)
                    .map_err(|_| ConfigError::Value(format!("{}: not UTF-8 text", p.display())))?;
                Self::parse(&text).map_err(|e| match e {
                    ConfigError::Toml(_, e) => ConfigError::Toml(p.display().to_string(), e),
                    e => e,
                })
            }
        }
    }

    /// Parse a configuration; the `[safety]` and `[training]` overlays are
    /// checked at once against the configured task's defaults (unknown
    /// fields, wrong types).
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let raw: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Toml("config".into(), e))?;
        if let Some((path, v)) = non_finite(&toml::Value::Table(raw.clone()), &mut Vec::new()) {
            return Err(ConfigError::Value(format!(
                "{path} = {v}: numbers in the configuration must be finite (a limit of inf is no limit)"
            )));
        }
        let c: Self = match toml::from_str(text) {
            Ok(c) => c,
            Err(e) => {
                // Name the field (`[emulator] command_timeout_ms`, `seed`), not only the line.
                let base = toml::Value::try_from(Self::default()).map_err(|e| ConfigError::Value(e.to_string()))?;
                let read = |v: toml::Value| v.try_into::<Self>().map(|_| ()).map_err(|e| e.message().to_string());
                return Err(match failing_leaf(&base, &toml::Value::Table(raw), read) {
                    Some((path, value, message)) => ConfigError::Field { path, value, message },
                    None => ConfigError::Toml("config".into(), e),
                });
            }
        };
        c.safety()?;
        c.training()?;
        c.rate_hz()?;
        crate::args::check_emulator(&c.emulator).map_err(|e| ConfigError::Value(format!("[emulator] {e}")))?;
        if let Some(m) = &c.mocap {
            m.validate()?;
        }
        Ok(c)
    }

    /// The pre-shared key, if authentication is on: `[auth] key_file`, else
    /// `TAWDI_KEY_FILE`, else `TAWDI_KEY`.
    pub fn auth_key(&self) -> Result<Option<AuthKey>, ConfigError> {
        if self.auth.enabled == Some(false) {
            return Ok(None);
        }
        let env_file = std::env::var_os("TAWDI_KEY_FILE").map(PathBuf::from);
        let key = if let Some(p) = self.auth.key_file.as_ref().or(env_file.as_ref()) {
            // A key is at most 128 hex digits: a FIFO, a device or a huge file is not one.
            let bytes = crate::fsio::read_regular_bounded(p, 4096, "key file")
                .map_err(|e| ConfigError::Value(e.to_string()))?;
            let text = String::from_utf8_lossy(&bytes);
            Some(AuthKey::from_hex(&text).map_err(|e| ConfigError::Key(p.display().to_string(), e))?)
        } else if let Ok(hex) = std::env::var("TAWDI_KEY") {
            Some(AuthKey::from_hex(&hex).map_err(|e| ConfigError::Key("TAWDI_KEY".into(), e))?)
        } else {
            None
        };
        if key.is_none() && self.auth.enabled == Some(true) {
            return Err(ConfigError::NoKey);
        }
        Ok(key)
    }

    /// Control rate: configured, or 1/dt of the task. A configured rate
    /// passes the `--rate-hz` flag's check ([`crate::args::RATE_HZ`]) — 0 or
    /// NaN would give a 1000 s tick, a huge one commands without pacing.
    pub fn rate_hz(&self) -> Result<f64, ConfigError> {
        match self.rate_hz {
            Some(r) => crate::args::RATE_HZ.check(r).map_err(|e| ConfigError::Value(format!("rate_hz = {r}: {e}"))),
            None => Ok(1.0 / self.task.info().dt),
        }
    }

    /// Safety limits: the task's defaults with the `[safety]` overlay.
    pub fn safety(&self) -> Result<SafetyConfig, ConfigError> {
        let base = crate::tasks::default_safety(self.task);
        let cfg = match &self.safety {
            Some(s) => overlay(&base, s, "safety")?,
            None => base,
        };
        cfg.validate().map_err(|e| ConfigError::Table("safety".into(), e.to_string()))?;
        cfg.check_machine(self.task).map_err(|e| ConfigError::Table("safety".into(), e.to_string()))?;
        Ok(cfg)
    }

    /// The Alg. 1 configuration: the task's suggested one with the
    /// `[training]` overlay.
    pub fn training(&self) -> Result<MethodConfig, ConfigError> {
        let base = MethodConfig::for_task(&self.task.info().defaults);
        let cfg = match &self.training {
            Some(t) => overlay(&base, t, "training")?,
            None => base,
        };
        // The bounds of the flags (`train --epochs` …), named `training.…`.
        crate::args::check_training(&cfg).map_err(|e| ConfigError::Value(e.to_string()))?;
        Ok(cfg)
    }
}

/// A link without a key to an address off loopback, refused unless the
/// operator takes the risk: an address is not an identity, and anyone on
/// that network can forge one (docs/protocol.md, "Authentication").
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "{role} {addr} is not a loopback address and no key is configured: refusing an unauthenticated link that \
     anyone on the network can take over (forged addresses); configure a key ([auth] key_file, TAWDI_KEY_FILE or \
     TAWDI_KEY; docs/protocol.md, Authentication)"
)]
pub struct UnauthenticatedLink {
    /// Whose address it is: "the robot's address", "the emulator's address".
    pub role: &'static str,
    pub addr: SocketAddr,
}

/// The one rule of unauthenticated links: without a key (`keyed` false),
/// only a loopback `addr`, unless `allowed` (the operator took the risk, a
/// cable between two machines).
pub fn check_unauthenticated(
    addr: SocketAddr,
    keyed: bool,
    allowed: bool,
    role: &'static str,
) -> Result<(), UnauthenticatedLink> {
    if !keyed && !addr.ip().is_loopback() && !allowed {
        return Err(UnauthenticatedLink { role, addr });
    }
    Ok(())
}

/// Why [`BridgeConfig::connect`] made no link.
#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    /// The key could not be read (or `[auth] enabled = true` without one).
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Unauthenticated(#[from] UnauthenticatedLink),
    #[error("binding {bind}: {source}")]
    Bind { bind: SocketAddr, source: std::io::Error },
    #[error("motion capture on {bind}: {source}")]
    Mocap { bind: SocketAddr, source: std::io::Error },
}

/// A link made by [`BridgeConfig::connect`], with what the operator is told
/// about it.
pub struct Connection {
    pub link: crate::link::RobotLink,
    /// Every datagram is authenticated (HMAC-SHA-256 with the configured key).
    pub authenticated: bool,
    /// The local address the link was bound to (as asked: port 0 is any).
    pub bind: SocketAddr,
}

impl BridgeConfig {
    /// The robot's address as [`check_unauthenticated`] sees it: refused
    /// without a key off loopback unless `allow_unauthenticated`. The first
    /// check of a command that talks to a robot, before anything is sent.
    pub fn check_link(&self, allow_unauthenticated: bool) -> Result<(), ConnectError> {
        check_unauthenticated(self.robot, self.auth_key()?.is_some(), allow_unauthenticated, "the robot's address")?;
        Ok(())
    }

    /// The link to the robot at `robot`: the key (if any), the rule of
    /// unauthenticated links ([`BridgeConfig::check_link`]), a UDP transport
    /// bound to `127.0.0.1:0` for a robot on loopback and to `bind`
    /// otherwise, and the motion capture receiver of `[mocap]`, if any,
    /// as the source of the joint state.
    pub fn connect(&self, allow_unauthenticated: bool) -> Result<Connection, ConnectError> {
        let key = self.auth_key()?;
        let authenticated = key.is_some();
        check_unauthenticated(self.robot, authenticated, allow_unauthenticated, "the robot's address")?;
        let bind = if self.robot.ip().is_loopback() { SocketAddr::from(([127, 0, 0, 1], 0)) } else { self.bind };
        let t = crate::transport::UdpTransport::connect_with_key(bind, self.robot, key)
            .map_err(|source| ConnectError::Bind { bind, source })?;
        let mut link = crate::link::RobotLink::new(Box::new(t));
        if let Some(m) = &self.mocap {
            let rx = m.receiver().map_err(|source| ConnectError::Mocap { bind: m.bind, source })?;
            link.set_mocap(rx);
        }
        Ok(Connection { link, authenticated, bind })
    }
}

/// `method` as its paper name ([`Method::name`]); read back by any of its
/// spellings ([`Method::from_name`]: `"DARTo"`, `"taw-di"`, …).
mod method_name {
    use serde::{Deserialize, Deserializer, Serializer};
    use tawdi::alg1::Method;

    pub fn serialize<S: Serializer>(m: &Method, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(m.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Method, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_and_method_are_parsed_with_the_file() {
        let c = BridgeConfig::parse("task = \"reaching\"\nmethod = \"DARTo\"\n").unwrap();
        assert_eq!((c.task, c.method), (TaskKind::Reaching, Method::DartAll));
        let d = BridgeConfig::default();
        assert_eq!((d.task, d.method), (TaskKind::Excavation, Method::TawDi));
        let err = BridgeConfig::parse("task = \"juggling\"\n").unwrap_err().to_string();
        assert!(err.contains("juggling") && err.contains("reaching") && err.contains("excavation"), "{err}");
        let err = BridgeConfig::parse("method = \"NOPE\"\n").unwrap_err().to_string();
        assert!(err.contains("unknown method \"NOPE\""), "{err}");
        let err = BridgeConfig::parse("[emulator]\ntask = \"juggling\"\n").unwrap_err().to_string();
        assert!(err.contains("juggling") && err.contains("reaching"), "{err}");
        // Saved with the paper's name, read back the same.
        let v = toml::Value::try_from(BridgeConfig { method: Method::DartAll, ..d }).unwrap();
        assert_eq!((v["method"].as_str(), v["task"].as_str()), (Some("DART°"), Some("excavation")));
        assert_eq!(v.try_into::<BridgeConfig>().unwrap().method, Method::DartAll);
    }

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
        assert_eq!(s.joints[0].max_velocity, 0.5);
        assert_eq!(c.emulator.faults.drop_rate, 0.2);
        assert!(BridgeConfig::parse("robto = 1").is_err(), "typos are errors");
    }

    /// `[safety] max_sigma_trace = 0.3` alone changes that field only: the
    /// excavator keeps its position limits and joint speeds.
    #[test]
    fn partial_safety_table_keeps_the_task_defaults() {
        let c = BridgeConfig::parse("task = \"excavation\"\n[safety]\nmax_sigma_trace = 0.3\n").unwrap();
        let defaults = crate::tasks::default_safety(TaskKind::Excavation);
        let s = c.safety().unwrap();
        assert_eq!(s.max_sigma_trace, Some(0.3));
        assert_eq!(SafetyConfig { max_sigma_trace: defaults.max_sigma_trace, ..s.clone() }, defaults);
        assert!(s.joints.iter().all(|j| j.has_position_limits));
        assert_eq!(s.joints, defaults.joints, "the machine's limits and speeds, not 1 rad/s");
        // One joint entry changes that joint's named field only.
        let c = BridgeConfig::parse("[[safety.joints]]\nmax_velocity = 0.2\n").unwrap();
        let s = c.safety().unwrap();
        assert_eq!(s.joints.len(), 3);
        assert_eq!(s.joints[0].max_velocity, 0.2);
        assert_eq!(s.joints[0].min_position, defaults.joints[0].min_position);
        assert_eq!(s.joints[1..], defaults.joints[1..]);
    }

    /// A partial `[training]` keeps the task's β rule (1 × sd(R)) and threshold.
    #[test]
    fn partial_training_table_keeps_the_task_defaults() {
        let c = BridgeConfig::parse("[training]\niterations = 3\n[training.policy]\nepochs = 7\n").unwrap();
        let base = MethodConfig::for_task(&TaskKind::Excavation.scenario().defaults);
        let t = c.training().unwrap();
        assert_eq!((t.iterations, t.policy.epochs), (3, 7));
        assert_eq!((t.temperature, t.temperature_rule), (base.temperature, base.temperature_rule));
        assert_eq!(t.optimal_threshold, base.optimal_threshold);
        assert!(t.optimal_threshold > 1000.0);
        let mut expected = base.clone();
        expected.iterations = 3;
        expected.policy.epochs = 7;
        assert_eq!(t, expected);
    }

    /// Unknown fields are errors in every table, nested ones included.
    #[test]
    fn unknown_fields_are_errors_in_every_table() {
        for (text, field) in [
            ("[[safety.joints]]\nmax_velocty = 0.5\n", "safety.joints[0].max_velocty"),
            ("[[safety.joints]]\n[[safety.joints]]\nmax_velocty = 0.5\n", "safety.joints[1].max_velocty"),
            ("[safety]\nmax_stale_tick = 3\n", "max_stale_tick"),
            ("[training]\ntemprature = 3.0\n", "training.temprature"),
            ("[training.policy]\nepochz = 3\n", "training.policy.epochz"),
            ("[emulator]\ncommand_timeout = 3\n", "command_timeout"),
            ("[emulator.faults]\ndrop_rat = 0.1\n", "drop_rat"),
            ("[mocap]\nbin = \"0.0.0.0:1\"\n", "bin"),
            ("[mocap.model]\nbody_idz = [1, 2, 3, 4]\n", "body_idz"),
            ("[mocap.version]\nmajor = 4\nminor = 1\npatch = 0\n", "patch"),
            ("[auth]\nkey_fil = \"k\"\n", "key_fil"),
            ("[safety]\ndt = 0.0\n", "dt must be a positive"),
            ("[safety]\nmax_sigma_trace = nan\n", "max_sigma_trace"),
            ("[[safety.joints]]\nmin_position = 2.0\nmax_position = 1.0\n", "min_position 2 > max_position 1"),
            ("[[safety.joints]]\nmax_velocity = -1.0\n", "max_velocity must not be negative"),
            ("[[safety.joints]]\nmax_acceleration = nan\n", "NaN"),
            ("rate_hz = 0.0\n", "rate_hz = 0"),
            ("rate_hz = nan\n", "rate_hz = NaN"),
            ("rate_hz = 1e12\n", "rate_hz = 1000000000000"),
        ] {
            let err = BridgeConfig::parse(text).expect_err(text).to_string();
            assert!(err.contains(field), "{text:?}: {err}");
        }
    }

    /// Issue 34, item 4: limits that would switch the safety layer off, or
    /// describe another machine, are refused, naming the field and the
    /// bound (before, `max_velocity = 1e308`, `max_acceleration = 1e300`,
    /// `max_sigma_trace = 1e300` and a fourth joint all reached the robot).
    #[test]
    fn limits_beyond_the_machine_are_refused_naming_the_field_and_the_bound() {
        let four = "[[safety.joints]]\n".repeat(4);
        for (text, field, bound) in [
            ("[[safety.joints]]\nmax_velocity = 1e308\n", "[safety] joints[0].max_velocity = 1e308", "0.45"),
            ("[[safety.joints]]\n[[safety.joints]]\nmax_velocity = 0.7\n", "joints[1].max_velocity = 0.7", "0.65"),
            ("[[safety.joints]]\nmax_acceleration = 1e300\n", "[safety] joints[0].max_acceleration", "4"),
            ("[safety]\nmax_sigma_trace = 1e300\n", "[safety] max_sigma_trace = 1e300", "2.0650"),
            ("[safety]\nmax_sigma_trace = 2.1\n", "max_sigma_trace = 2.1", "max_speed_i²"),
            (four.as_str(), "[safety] joints = 4 entries", "3 joints (boom, arm, bucket)"),
            (
                "[[safety.joints]]\nhas_velocity_limits = false\n",
                "joints[0].has_velocity_limits = false",
                "switched off",
            ),
            ("[[safety.joints]]\nhas_position_limits = false\n", "joints[0].has_position_limits", "switched off"),
            ("[[safety.joints]]\nmin_position = -10.0\n", "joints[0].min_position = -10", "starts at -0.52"),
            ("[[safety.joints]]\nmax_position = 1e300\n", "joints[0].max_position", "ends at 1.30"),
            (
                "[[safety.joints]]\nhas_deceleration_limits = true\n",
                "joints[0].max_deceleration = inf",
                "acceleration, 4",
            ),
            ("[safety]\ndt = 1e300\n", "[safety] dt = 1e300", "[0.001, 0.1]"),
            ("[safety]\nmax_stale_ticks = 4000000000\n", "[safety] max_stale_ticks", "at most 100"),
            ("[safety]\nlink_loss_ticks = 101\n", "[safety] link_loss_ticks = 101", "at most 100"),
            ("[safety]\nmax_sequence_gap = 1000\n", "max_sequence_gap = 1000", "at most 100"),
            ("[safety]\nposition_offset = 3\n", "[safety] position_offset = Some(3)", "Some(0)"),
            ("task = \"reaching\"\n[[safety.joints]]\nmax_velocity = 2.0\n", "joints[0].max_velocity = 2", "limit, 1"),
            (
                "task = \"reaching\"\n[[safety.joints]]\n[[safety.joints]]\n[[safety.joints]]\n",
                "3 entries",
                "2 joints (x, y)",
            ),
            ("task = \"reaching\"\n[safety]\nmax_stale_ticks = 201\n", "max_stale_ticks = 201", "at most 200"),
        ] {
            let err = BridgeConfig::parse(text).expect_err(text).to_string();
            assert!(err.contains(field) && err.contains(bound), "{text:?}: {err}");
        }
        // At the bounds: accepted (tightening is always allowed).
        for ok in [
            "[[safety.joints]]\nmax_velocity = 0.45\nmax_acceleration = 4.0\n",
            "[safety]\nmax_sigma_trace = 2.065\nmax_stale_ticks = 100\nlink_loss_ticks = 0\ndt = 0.05\n",
            "[[safety.joints]]\nmin_position = 0.0\nmax_position = 0.5\nhas_deceleration_limits = true\nmax_deceleration = 2.0\n",
            "[[safety.joints]]\nmax_velocity = 0.0\n",
        ] {
            BridgeConfig::parse(ok).unwrap_or_else(|e| panic!("{ok:?}: {e}"));
        }
        // The defaults of every task pass their own machine's check.
        for kind in TaskKind::ALL.iter().copied() {
            crate::tasks::default_safety(kind).check_machine(kind).unwrap();
        }
    }

    /// Issue 34, item 5: a value that does not fit its field names the
    /// field's path, as the file writes it (before: "[safety]: invalid
    /// value: integer `-1`, expected u32", no field).
    #[test]
    fn every_config_error_names_its_path() {
        for (text, path) in [
            ("[safety]\nlink_loss_ticks = -1\n", "[safety] link_loss_ticks = -1: invalid value"),
            ("[safety]\nmax_stale_ticks = 9223372036854775807\n", "[safety] max_stale_ticks = 9223372036854775807"),
            ("[safety]\nmax_sequence_gap = 1.5\n", "[safety] max_sequence_gap = 1.5"),
            ("[training]\niterations = -1\n", "[training] iterations = -1"),
            ("[training]\niterations = 1000000\n", "training.iterations: 1000000 is out of range"),
            ("[training]\nepisodes_per_iteration = 0\n", "training.episodes_per_iteration"),
            ("[training.policy]\nepochs = \"many\"\n", "[training.policy] epochs = \"many\""),
            ("[training.policy]\nhidden = [64, -1]\n", "[training.policy] hidden = [64, -1]"),
            ("[[safety.joints]]\n[[safety.joints]]\nmax_velocity = \"fast\"\n", "[safety] joints[1].max_velocity"),
            ("seed = -1\n", "seed = -1: invalid value"),
            ("seed = \"x\"\n", "seed = \"x\""),
            ("robot = \"nowhere\"\n", "robot = \"nowhere\""),
            ("[emulator]\ncommand_timeout_ms = \"x\"\n", "[emulator] command_timeout_ms = \"x\""),
            ("[emulator.faults]\ndrop_rate = true\n", "[emulator.faults] drop_rate = true"),
            ("[emulator]\ncommand_timeout_ms = 1e30\n", "[emulator] command_timeout_ms"),
            ("[emulator.faults]\ndrop_rate = 2.0\n", "[emulator] drop_rate"),
            ("[auth]\nenabled = 1\n", "[auth] enabled = 1"),
            ("[mocap]\nframe_rate_hz = 0.0\n", "mocap.frame_rate_hz"),
            ("safety = 5\n", "safety = 5"),
        ] {
            let err = BridgeConfig::parse(text).expect_err(text).to_string();
            assert!(err.contains(path), "{text:?}: {err}");
        }
    }

    /// The example configuration of docs/bridge.md, read from the file.
    /// The one check of the Σ cap (`train` had a second one): a negative cap
    /// is refused with the file, and by `safety()` for any task (`train`
    /// switches to the recording's task before it asks).
    #[test]
    fn a_negative_sigma_cap_is_refused_by_the_safety_table() {
        let e = BridgeConfig::parse("[safety]\nmax_sigma_trace = -0.5\n").unwrap_err().to_string();
        assert_eq!(e, "[safety] max_sigma_trace must be a non-negative number, not -0.5");
        let mut cap = toml::Table::new();
        cap.insert("max_sigma_trace".into(), toml::Value::Float(-0.5));
        for task in TaskKind::ALL {
            let c = BridgeConfig { task: *task, safety: Some(cap.clone()), ..BridgeConfig::default() };
            let e = c.safety().unwrap_err().to_string();
            assert!(e.contains("max_sigma_trace must be a non-negative number"), "{task:?}: {e}");
        }
    }

    #[test]
    fn motion_capture_rates_must_be_rates() {
        for bad in ["frame_rate_hz = 0.0", "cutoff_hz = -20.0", "frame_rate_hz = 1e9"] {
            match BridgeConfig::parse(&format!("[mocap]\n{bad}\n")) {
                Err(ConfigError::Value(m)) => assert!(m.contains("mocap."), "{bad}: {m}"),
                other => panic!("{bad}: {other:?}"),
            }
        }
        assert!(BridgeConfig::parse("[mocap]\nframe_rate_hz = 240.0\ncutoff_hz = 15.0\n").is_ok());
    }

    #[test]
    fn a_huge_config_file_is_refused_before_it_is_read() {
        let p = std::env::temp_dir().join(format!("tawdi-huge-config-{}.toml", std::process::id()));
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(MAX_CONFIG_BYTES + 1).unwrap(); // sparse: no disk used
        match BridgeConfig::load(Some(&p)) {
            Err(ConfigError::Value(m)) => assert!(m.contains("at most"), "{m}"),
            other => panic!("{other:?}"),
        }
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn non_finite_numbers_in_the_config_are_refused() {
        // Found by the fuzzer: `max_velocity = inf` was accepted (a joint
        // without a speed limit) and the config no longer saved.
        for text in [
            "[[safety.joints]]\nmax_velocity = inf\n",
            "[training]\ntemperature = nan\n",
            "rate_hz = -inf\n",
            "[safety]\njoints = [{ max_jerk = inf }]\n",
        ] {
            match BridgeConfig::parse(text) {
                Err(ConfigError::Value(m)) => assert!(m.contains("finite"), "{text}: {m}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }

    #[test]
    fn documented_example_config_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/bridge.md");
        let doc = std::fs::read_to_string(&path).unwrap();
        let section = &doc[doc.find("## Configuration").expect("a Configuration section")..];
        let start = section.find("```toml\n").expect("a toml block") + "```toml\n".len();
        let block = &section[start..start + section[start..].find("```").unwrap()];
        let c = BridgeConfig::parse(block).unwrap_or_else(|e| panic!("docs/bridge.md example: {e}"));
        let s = c.safety().unwrap();
        let defaults = crate::tasks::default_safety(TaskKind::Excavation);
        assert_eq!(s.joints.len(), defaults.joints.len());
        assert_eq!(s.link_loss_ticks, 1);
        assert!(s.joints.iter().all(|j| j.has_position_limits));
        assert_eq!(c.training().unwrap().temperature, 1.0);
        assert_eq!(c.auth.key_file.as_deref(), Some(Path::new("/etc/tawdi/lab.key")));
    }

    #[test]
    fn an_unauthenticated_link_off_loopback_is_refused_unless_allowed() {
        let off: SocketAddr = "192.0.2.7:47800".parse().unwrap();
        let on: SocketAddr = "127.0.0.1:47800".parse().unwrap();
        let e = check_unauthenticated(off, false, false, "the robot's address").unwrap_err();
        assert_eq!(e, UnauthenticatedLink { role: "the robot's address", addr: off });
        let text = e.to_string();
        assert!(text.starts_with("the robot's address 192.0.2.7:47800 is not a loopback address"), "{text}");
        assert!(!text.contains("--"), "a library message names no flag: {text}");
        assert!(check_unauthenticated(off, false, true, "x").is_ok(), "the risk taken");
        assert!(check_unauthenticated(off, true, false, "x").is_ok(), "a key");
        assert!(check_unauthenticated(on, false, false, "x").is_ok(), "loopback");
        // Through the configuration (no key: `enabled = false`, whatever the environment holds).
        let c = BridgeConfig {
            robot: off,
            auth: AuthConfig { key_file: None, enabled: Some(false) },
            ..BridgeConfig::default()
        };
        assert!(matches!(c.check_link(false), Err(ConnectError::Unauthenticated(_))));
        assert!(c.check_link(true).is_ok());
        assert!(matches!(c.connect(false), Err(ConnectError::Unauthenticated(u)) if u.addr == off));
    }

    #[test]
    fn connect_binds_loopback_for_a_robot_on_loopback_and_authenticates_with_a_key() {
        let dir = std::env::temp_dir().join(format!("tawdi-connect-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let key = dir.join("lab.key");
        std::fs::write(&key, "00112233445566778899aabbccddeeff\n").unwrap();
        let robot: SocketAddr = "127.0.0.1:9".parse().unwrap();
        let plain = BridgeConfig {
            robot,
            auth: AuthConfig { key_file: None, enabled: Some(false) },
            ..BridgeConfig::default()
        };
        let c = plain.connect(false).unwrap();
        assert!(!c.authenticated);
        assert_eq!(c.bind, "127.0.0.1:0".parse().unwrap(), "not the configured {}", plain.bind);
        let keyed = BridgeConfig { auth: AuthConfig { key_file: Some(key.clone()), enabled: None }, ..plain.clone() };
        assert!(keyed.connect(false).unwrap().authenticated);
        // A key that does not read is the configuration's error, before any socket.
        std::fs::write(&key, "not hex").unwrap();
        assert!(matches!(keyed.connect(false), Err(ConnectError::Config(ConfigError::Key(..)))));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn auth_key_from_file_is_on_by_default_and_can_be_disabled() {
        let dir = std::env::temp_dir().join(format!("tawdi-auth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("lab.key");
        std::fs::write(&p, "00112233445566778899aabbccddeeff\n").unwrap();
        let mut c = BridgeConfig::default();
        c.auth.key_file = Some(p.clone());
        let k = c.auth_key().unwrap().expect("a key");
        assert!(!format!("{k:?}").contains("0011"), "never shown");
        c.auth.enabled = Some(false);
        assert!(c.auth_key().unwrap().is_none());
        std::fs::write(&p, "not hex").unwrap();
        c.auth.enabled = None;
        let err = c.auth_key().unwrap_err().to_string();
        assert!(err.contains("hexadecimal") && !err.contains("not hex"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
