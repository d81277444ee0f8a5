//! Export of episodes to MCAP for Foxglove, written by hand.
//!
//! The `mcap` crate pulls in binrw, compression codecs and more; the subset
//! needed here is small, so it is written directly from the MCAP
//! specification (<https://mcap.dev/spec>): magic, `Header`, one `Schema`
//! (JSON Schema) and `Channel` per topic, `Message` records, `DataEnd`,
//! an empty summary (`Footer` with zero offsets) and the closing magic. No
//! chunks, no compression, no index — Foxglove reads such files by scanning.
//!
//! Record framing: `opcode: u8, length: u64 LE, content`. Strings are
//! `u32 LE length + UTF-8`, byte arrays `u32 LE length + bytes`, maps
//! `u32 LE byte length + entries`. Message payloads (the rest of the record)
//! are JSON, `message_encoding = "json"`.
//!
//! Topics: `/tawdi/step` (`t`, `obs`, `label`, `executed`, `flags`, and the
//! excavation's named joints when the observation has 31 values) and
//! `/tawdi/episode` (header and end line, once each).

use tawdi::dataset::Trajectory;

pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_DATA_END: u8 = 0x0F;

fn put_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

fn record(out: &mut Vec<u8>, op: u8, content: &[u8]) {
    out.push(op);
    out.extend_from_slice(&(content.len() as u64).to_le_bytes());
    out.extend_from_slice(content);
}

/// An MCAP file being built in memory.
#[derive(Debug)]
pub struct McapWriter {
    out: Vec<u8>,
    next_schema: u16,
    next_channel: u16,
    sequence: u32,
}

impl Default for McapWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl McapWriter {
    pub fn new() -> Self {
        let mut out = MAGIC.to_vec();
        let mut c = Vec::new();
        put_str(&mut c, ""); // profile
        put_str(&mut c, "tawdi-bridge");
        record(&mut out, OP_HEADER, &c);
        Self { out, next_schema: 1, next_channel: 1, sequence: 0 }
    }

    /// Add a JSON-Schema schema and a JSON channel on `topic`; returns the channel id.
    pub fn add_json_channel(&mut self, topic: &str, schema_name: &str, json_schema: &str) -> u16 {
        let schema_id = self.next_schema;
        self.next_schema += 1;
        let mut c = Vec::new();
        c.extend_from_slice(&schema_id.to_le_bytes());
        put_str(&mut c, schema_name);
        put_str(&mut c, "jsonschema");
        c.extend_from_slice(&(json_schema.len() as u32).to_le_bytes());
        c.extend_from_slice(json_schema.as_bytes());
        record(&mut self.out, OP_SCHEMA, &c);
        let channel_id = self.next_channel;
        self.next_channel += 1;
        let mut c = Vec::new();
        c.extend_from_slice(&channel_id.to_le_bytes());
        c.extend_from_slice(&schema_id.to_le_bytes());
        put_str(&mut c, topic);
        put_str(&mut c, "json");
        c.extend_from_slice(&0u32.to_le_bytes()); // empty metadata map
        record(&mut self.out, OP_CHANNEL, &c);
        channel_id
    }

    /// A message at `log_time_ns`.
    pub fn message(&mut self, channel: u16, log_time_ns: u64, payload: &[u8]) {
        let mut c = Vec::with_capacity(22 + payload.len());
        c.extend_from_slice(&channel.to_le_bytes());
        c.extend_from_slice(&self.sequence.to_le_bytes());
        self.sequence += 1;
        c.extend_from_slice(&log_time_ns.to_le_bytes());
        c.extend_from_slice(&log_time_ns.to_le_bytes()); // publish time
        c.extend_from_slice(payload);
        record(&mut self.out, OP_MESSAGE, &c);
    }

    /// Close the file: `DataEnd`, `Footer` (no summary), magic.
    pub fn finish(mut self) -> Vec<u8> {
        record(&mut self.out, OP_DATA_END, &0u32.to_le_bytes());
        let mut f = Vec::new();
        f.extend_from_slice(&0u64.to_le_bytes()); // summary_start
        f.extend_from_slice(&0u64.to_le_bytes()); // summary_offset_start
        f.extend_from_slice(&0u32.to_le_bytes()); // summary_crc
        record(&mut self.out, OP_FOOTER, &f);
        self.out.extend_from_slice(MAGIC);
        self.out
    }
}

const STEP_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"integer"},"time_s":{"type":"number"},"obs":{"type":"array","items":{"type":"number"}},"label":{"type":"array","items":{"type":"number"}},"executed":{"type":"array","items":{"type":"number"}},"flags":{"type":"integer"},"joint_angle":{"type":"array","items":{"type":"number"}},"joint_velocity":{"type":"array","items":{"type":"number"}},"surface":{"type":"array","items":{"type":"number"}}}}"#;
const EPISODE_SCHEMA: &str = r#"{"type":"object"}"#;

/// Export trajectories (one after another on the time axis) to MCAP bytes.
/// `dt` is the control period used for the time stamps.
pub fn export(trajectories: &[Trajectory], dt: f64) -> Vec<u8> {
    let mut w = McapWriter::new();
    let step_ch = w.add_json_channel("/tawdi/step", "tawdi.Step", STEP_SCHEMA);
    let ep_ch = w.add_json_channel("/tawdi/episode", "tawdi.Episode", EPISODE_SCHEMA);
    let mut t0 = 0.0f64;
    for tau in trajectories {
        let ns = |s: f64| (s.max(0.0) * 1e9) as u64;
        let header = serde_json::from_str::<serde_json::Value>(tau.header.to_line().trim()).unwrap_or_default();
        w.message(ep_ch, ns(t0), header.to_string().as_bytes());
        for t in 0..tau.len() {
            let time_s = t0 + t as f64 * dt;
            let obs = tau.obs_at(t);
            let mut v = serde_json::json!({
                "t": t,
                "time_s": time_s,
                "obs": obs,
                "label": tau.label_at(t),
                "executed": tau.executed_at(t),
                "flags": tau.flags[t],
            });
            if obs.len() == 31 {
                v["joint_angle"] = serde_json::json!(&obs[0..3]);
                v["joint_velocity"] = serde_json::json!(&obs[3..6]);
                v["surface"] = serde_json::json!(&obs[6..31]);
            }
            w.message(step_ch, ns(time_s), v.to_string().as_bytes());
        }
        let end_t = t0 + tau.len() as f64 * dt;
        let footer = serde_json::from_str::<serde_json::Value>(tau.footer.to_line().trim()).unwrap_or_default();
        w.message(ep_ch, ns(end_t), footer.to_string().as_bytes());
        t0 = end_t + dt;
    }
    w.finish()
}

/// A parsed record (for tests and `tawdi export --check`).
#[derive(Clone, Debug, PartialEq)]
pub struct RawRecord {
    pub op: u8,
    pub content: Vec<u8>,
}

/// Why bytes are not an MCAP file [`read_records`] can split.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
pub enum McapError {
    /// The file does not start and end with [`MAGIC`].
    #[error("missing MCAP magic")]
    MissingMagic,
    /// A record's opcode and length do not fit before the closing magic
    /// (offset from the end of the opening magic).
    #[error("truncated record at {0}")]
    TruncatedRecord(usize),
    /// A record's length runs past the closing magic.
    #[error("record at {0} overruns")]
    Overrun(usize),
}

/// Split an MCAP file into records, checking both magics.
pub fn read_records(bytes: &[u8]) -> Result<Vec<RawRecord>, McapError> {
    if bytes.len() < 16 || &bytes[..8] != MAGIC || &bytes[bytes.len() - 8..] != MAGIC {
        return Err(McapError::MissingMagic);
    }
    let body = &bytes[8..bytes.len() - 8];
    let mut i = 0;
    let mut out = Vec::new();
    while i < body.len() {
        if i + 9 > body.len() {
            return Err(McapError::TruncatedRecord(i));
        }
        let op = body[i];
        let mut l = [0u8; 8];
        l.copy_from_slice(&body[i + 1..i + 9]);
        let len = u64::from_le_bytes(l) as usize;
        let start = i + 9;
        let end = start.checked_add(len).filter(|e| *e <= body.len()).ok_or(McapError::Overrun(i))?;
        out.push(RawRecord { op, content: body[start..end].to_vec() });
        i = end;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::dataset::{EpisodeHeader, Rollout};

    #[test]
    fn export_is_well_formed() {
        let mut tau = Trajectory::new(EpisodeHeader::new("reaching", "optimal", Rollout::Demonstrator, 2, 2));
        for t in 0..5 {
            tau.push(&[t as f32, 0.5], &[1.0, 0.0], &[1.1, -0.1], 0);
        }
        tau.footer.achievement = -0.25;
        let bytes = export(&[tau.clone(), tau], 0.05);
        let recs = read_records(&bytes).unwrap();
        let ops: Vec<u8> = recs.iter().map(|r| r.op).collect();
        assert_eq!(ops[0], OP_HEADER);
        assert_eq!(&ops[1..5], &[OP_SCHEMA, OP_CHANNEL, OP_SCHEMA, OP_CHANNEL]);
        assert_eq!(ops.iter().filter(|o| **o == OP_MESSAGE).count(), 2 * (5 + 2));
        assert_eq!(&ops[ops.len() - 2..], &[OP_DATA_END, OP_FOOTER]);
        // Message: channel u16, sequence u32, log_time u64, publish_time u64, JSON.
        let m = recs.iter().find(|r| r.op == OP_MESSAGE && r.content[0] == 1).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.content[22..]).unwrap();
        assert_eq!(v["t"], 0);
        assert_eq!(v["executed"][0].as_f64().unwrap() as f32, 1.1);
        // Log times never decrease.
        let times: Vec<u64> = recs
            .iter()
            .filter(|r| r.op == OP_MESSAGE)
            .map(|r| u64::from_le_bytes(r.content[6..14].try_into().unwrap()))
            .collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]));
    }

    /// Broken files are typed errors with today's messages, never a panic.
    #[test]
    fn broken_files_are_typed_errors() {
        let good = export(&[], 0.1);
        assert!(read_records(&good).is_ok());
        assert_eq!(read_records(b"not mcap"), Err(McapError::MissingMagic));
        assert_eq!(McapError::MissingMagic.to_string(), "missing MCAP magic");
        // Four stray bytes before the closing magic: too short for a record.
        let mut short = good[..good.len() - 8].to_vec();
        let at = short.len() - 8;
        short.extend_from_slice(&[OP_MESSAGE, 1, 2, 3]);
        short.extend_from_slice(MAGIC);
        assert_eq!(read_records(&short), Err(McapError::TruncatedRecord(at)));
        assert_eq!(McapError::TruncatedRecord(at).to_string(), format!("truncated record at {at}"));
        // A record whose length runs past the end.
        let mut long = good[..good.len() - 8].to_vec();
        let at = long.len() - 8;
        long.push(OP_MESSAGE);
        long.extend_from_slice(&u64::MAX.to_le_bytes());
        long.extend_from_slice(MAGIC);
        assert_eq!(read_records(&long), Err(McapError::Overrun(at)));
        assert_eq!(McapError::Overrun(at).to_string(), format!("record at {at} overruns"));
    }
}
