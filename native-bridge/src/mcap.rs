//! Export of episodes to MCAP for Foxglove, through Foxglove's own `mcap`
//! crate (<https://mcap.dev/spec>).
//!
//! The file is chunked (zstd, at most 1 MiB of records per chunk before
//! compression), with message indexes after each chunk and a summary section:
//! statistics (message, schema, channel and chunk counts, first and last log
//! time, messages per channel), the schemas and channels again, one chunk
//! index per chunk and the summary offsets. A viewer seeks instead of
//! scanning, and the official readers' `get_summary()` is not empty.
//!
//! Topics (unchanged from the first, hand-written writer): `/tawdi/step`
//! (`t`, `time_s`, `obs`, `label`, `executed`, `flags`, and the excavation's
//! named joints when the observation has 31 values) and `/tawdi/episode`
//! (header and end line, once each). Schemas are JSON Schema
//! (`jsonschema`), messages JSON (`json`); log time = publish time, and the
//! sequence numbers count every message of the file from 0.

use std::collections::BTreeMap;
use std::io::Cursor;

use tawdi::dataset::Trajectory;

pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// The topic of one message per control step.
pub const STEP_TOPIC: &str = "/tawdi/step";
/// The topic of each episode's header and end line.
pub const EPISODE_TOPIC: &str = "/tawdi/episode";
/// The `library` field of the file's header.
pub const LIBRARY: &str = "tawdi-bridge";

/// Opcodes of the top-level records [`read_records`] returns (MCAP spec).
pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const DATA_END: u8 = 0x0F;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
}

/// Why an export could not be written, or bytes are not an MCAP file that
/// [`read_records`] can split or [`read_summary`] can read.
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
    /// The `mcap` crate refused to write (the message says why).
    #[error("writing MCAP: {0}")]
    Write(String),
    /// The `mcap` crate could not read the file (the message says why).
    #[error("reading MCAP: {0}")]
    Read(String),
    /// The file has no summary section (no statistics, no index).
    #[error("the MCAP file has no summary section")]
    NoSummary,
}

fn write_err(e: mcap::McapError) -> McapError {
    McapError::Write(e.to_string())
}

fn read_err(e: mcap::McapError) -> McapError {
    McapError::Read(e.to_string())
}

/// An MCAP file being built in memory, chunked and indexed.
pub struct McapWriter {
    inner: mcap::Writer<Cursor<Vec<u8>>>,
    sequence: u32,
}

impl std::fmt::Debug for McapWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapWriter").field("sequence", &self.sequence).finish_non_exhaustive()
    }
}

impl McapWriter {
    /// Chunk compression: zstd (the MCAP default, read by every MCAP
    /// reader), on this thread (no compression workers), at zstd's
    /// default level.
    pub fn new() -> Result<Self, McapError> {
        let options = mcap::WriteOptions::new()
            .profile("")
            .library(LIBRARY)
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(mcap::WriteOptions::DEFAULT_CHUNK_SIZE));
        let inner = options.create(Cursor::new(Vec::new())).map_err(write_err)?;
        Ok(Self { inner, sequence: 0 })
    }

    /// Add a JSON-Schema schema and a JSON channel on `topic`; returns the channel id.
    pub fn add_json_channel(&mut self, topic: &str, schema_name: &str, json_schema: &str) -> Result<u16, McapError> {
        let schema = self.inner.add_schema(schema_name, "jsonschema", json_schema.as_bytes()).map_err(write_err)?;
        self.inner.add_channel(schema, topic, "json", &BTreeMap::new()).map_err(write_err)
    }

    /// A message at `log_time_ns` (also its publish time).
    pub fn message(&mut self, channel: u16, log_time_ns: u64, payload: &[u8]) -> Result<(), McapError> {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.inner.write_to_known_channel(&header, payload).map_err(write_err)
    }

    /// Close the file: the last chunk and its message indexes, `DataEnd`,
    /// the summary (statistics, schemas, channels, chunk indexes, offsets),
    /// `Footer`, magic.
    pub fn finish(mut self) -> Result<Vec<u8>, McapError> {
        self.inner.finish().map_err(write_err)?;
        Ok(self.inner.into_inner().into_inner())
    }
}

const STEP_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"integer"},"time_s":{"type":"number"},"obs":{"type":"array","items":{"type":"number"}},"label":{"type":"array","items":{"type":"number"}},"executed":{"type":"array","items":{"type":"number"}},"flags":{"type":"integer"},"joint_angle":{"type":"array","items":{"type":"number"}},"joint_velocity":{"type":"array","items":{"type":"number"}},"surface":{"type":"array","items":{"type":"number"}}}}"#;
const EPISODE_SCHEMA: &str = r#"{"type":"object"}"#;

/// The control period (s) of recorded episodes, for the time stamps of an
/// export that is given none: the first episode's `rate_hz` (its header,
/// written by the bridge), if it is a rate the bridge runs at; else the
/// `dt` of the header's task ([`tawdi::TaskKind::info`]); else, for a task
/// this build does not know, the `dt` of [`crate::emulator::DEFAULT_TASK`].
pub fn control_period(trajectories: &[Trajectory]) -> f64 {
    let first = trajectories.first().map(|t| &t.header);
    let recorded = first
        .and_then(|h| h.extra.get("rate_hz").and_then(|r| r.as_f64()))
        .filter(|r| crate::args::check_rate_hz(*r).is_ok())
        .map(|r| 1.0 / r);
    let task = first.and_then(|h| h.task.parse::<tawdi::TaskKind>().ok()).unwrap_or(crate::emulator::DEFAULT_TASK);
    recorded.unwrap_or_else(|| task.info().dt)
}

/// Export trajectories (one after another on the time axis) to MCAP bytes.
/// `dt` is the control period used for the time stamps.
pub fn export(trajectories: &[Trajectory], dt: f64) -> Result<Vec<u8>, McapError> {
    let mut w = McapWriter::new()?;
    let step_ch = w.add_json_channel(STEP_TOPIC, "tawdi.Step", STEP_SCHEMA)?;
    let ep_ch = w.add_json_channel(EPISODE_TOPIC, "tawdi.Episode", EPISODE_SCHEMA)?;
    let mut t0 = 0.0f64;
    for tau in trajectories {
        let ns = |s: f64| (s.max(0.0) * 1e9) as u64;
        let header = serde_json::from_str::<serde_json::Value>(tau.header.to_line().trim()).unwrap_or_default();
        w.message(ep_ch, ns(t0), header.to_string().as_bytes())?;
        for t in 0..tau.len() {
            let time_s = t0 + t as f64 * dt;
            w.message(step_ch, ns(time_s), step_json(tau, t, time_s).to_string().as_bytes())?;
        }
        let end_t = t0 + tau.len() as f64 * dt;
        let footer = serde_json::from_str::<serde_json::Value>(tau.footer.to_line().trim()).unwrap_or_default();
        w.message(ep_ch, ns(end_t), footer.to_string().as_bytes())?;
        t0 = end_t + dt;
    }
    w.finish()
}

/// The `/tawdi/step` message of step `t` at `time_s`.
fn step_json(tau: &Trajectory, t: usize, time_s: f64) -> serde_json::Value {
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
    v
}

/// A parsed top-level record (for tests and checks of a file's layout).
#[derive(Clone, Debug, PartialEq)]
pub struct RawRecord {
    pub op: u8,
    pub content: Vec<u8>,
}

/// Split an MCAP file into its top-level records (chunks are not opened),
/// checking both magics.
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
        let len = usize::try_from(u64::from_le_bytes(l)).unwrap_or(usize::MAX);
        let start = i + 9;
        let end = start.checked_add(len).filter(|e| *e <= body.len()).ok_or(McapError::Overrun(i))?;
        out.push(RawRecord { op, content: body[start..end].to_vec() });
        i = end;
    }
    Ok(out)
}

/// The largest uncompressed chunk [`read_summary`] opens (the writer's chunks
/// are ≈ 1 MiB).
pub const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// What an MCAP file's summary says, and what reading every message found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct McapSummary {
    /// The statistics record: all messages, channels, schemas and chunks.
    pub message_count: u64,
    pub channel_count: u32,
    pub schema_count: u16,
    pub chunk_count: u32,
    /// First and last message log time (ns); 0 and 0 without messages.
    pub start_ns: u64,
    pub end_ns: u64,
    /// The statistics' messages per channel, by topic.
    pub counted_per_topic: BTreeMap<String, u64>,
    /// The chunk index records in the summary.
    pub chunk_indexes: usize,
    /// Entries of the message indexes the chunk indexes point at, by topic.
    pub indexed_per_topic: BTreeMap<String, u64>,
    /// Messages found by reading the whole file (decompressed, CRCs checked), by topic.
    pub read_per_topic: BTreeMap<String, u64>,
}

/// Read an MCAP file's summary and indexes with the `mcap` crate, and stream
/// every message once (checks chunk CRCs and decompression). A file without
/// a summary is [`McapError::NoSummary`]; a damaged one a typed error.
pub fn read_summary(bytes: &[u8]) -> Result<McapSummary, McapError> {
    if bytes.len() < 16 || &bytes[..8] != MAGIC || &bytes[bytes.len() - 8..] != MAGIC {
        return Err(McapError::MissingMagic);
    }
    // The crate allocates the lengths it reads before checking them (a
    // corrupt chunk or record length aborted the process): check the data
    // section's CRC and bound every chunk's size first.
    let records = read_records(bytes)?;
    let mut at = MAGIC.len();
    for r in &records {
        if r.op == op::DATA_END {
            let stored = r.content.get(..4).map_or(0, |b| u32::from_le_bytes(b.try_into().unwrap_or_default()));
            if stored != 0 && stored != crc32(&bytes[..at]) {
                return Err(McapError::Read("the data section's CRC does not match".into()));
            }
            break;
        }
        at += 9 + r.content.len();
    }
    for r in records.iter().filter(|r| r.op == op::CHUNK) {
        let size = r.content.get(16..24).map_or(u64::MAX, |b| u64::from_le_bytes(b.try_into().unwrap_or([0xff; 8])));
        if size > MAX_CHUNK_BYTES {
            return Err(McapError::Read(format!(
                "a chunk declares {size} bytes uncompressed, over the {MAX_CHUNK_BYTES}-byte limit"
            )));
        }
    }
    let summary = mcap::Summary::read(bytes).map_err(read_err)?.ok_or(McapError::NoSummary)?;
    let stats = summary.stats.as_ref().ok_or(McapError::NoSummary)?;
    let topic = |id: &u16| summary.channels.get(id).map_or_else(|| format!("#{id}"), |c| c.topic.clone());
    let counted_per_topic = stats.channel_message_counts.iter().map(|(id, n)| (topic(id), *n)).collect();
    let mut indexed_per_topic = BTreeMap::new();
    for index in summary.chunk_indexes.iter().filter(|i| !i.message_index_offsets.is_empty()) {
        // The crate adds an offset from the file to a length unchecked.
        let in_file = |o: u64| o.checked_add(64).is_some_and(|e| e <= bytes.len() as u64);
        if !index.message_index_offsets.values().all(|o| in_file(*o)) || !in_file(index.chunk_start_offset) {
            return Err(McapError::Read("a chunk index points outside the file".into()));
        }
        for (channel, entries) in summary.read_message_indexes(bytes, index).map_err(read_err)? {
            *indexed_per_topic.entry(channel.topic.clone()).or_insert(0) += entries.len() as u64;
        }
    }
    let mut read_per_topic = BTreeMap::new();
    for m in mcap::MessageStream::new(bytes).map_err(read_err)? {
        *read_per_topic.entry(m.map_err(read_err)?.channel.topic.clone()).or_insert(0) += 1;
    }
    Ok(McapSummary {
        message_count: stats.message_count,
        channel_count: stats.channel_count,
        schema_count: stats.schema_count,
        chunk_count: stats.chunk_count,
        start_ns: stats.message_start_time,
        end_ns: stats.message_end_time,
        counted_per_topic,
        chunk_indexes: summary.chunk_indexes.len(),
        indexed_per_topic,
        read_per_topic,
    })
}

/// CRC-32 (IEEE, reflected, as MCAP and zlib), bit by bit: a check of a
/// file, not a hot path.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = !0u32;
    for b in bytes {
        crc ^= u32::from(*b);
        for _ in 0..8 {
            crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
        }
    }
    !crc
}

#[cfg(test)]
mod tests {
    use super::*;
    use tawdi::dataset::{EpisodeHeader, Rollout};

    fn reaching(steps: usize) -> Trajectory {
        let mut tau = Trajectory::new(EpisodeHeader::new("reaching", "optimal", Rollout::Demonstrator, 2, 2));
        for t in 0..steps {
            tau.push(&[t as f32, 0.5], &[1.0, 0.0], &[1.1, -0.1 * t as f32], 0);
        }
        tau.footer.achievement = -0.25;
        tau
    }

    /// A 600-step excavation-shaped episode (31 observations, 3 actions).
    fn excavation(seed: u32) -> Trajectory {
        let mut tau = Trajectory::new(EpisodeHeader::new("excavation", "optimal", Rollout::Demonstrator, 31, 3));
        for t in 0..600u32 {
            let obs: Vec<f32> = (0..31).map(|i| ((t * 31 + i + seed) as f32 * 0.37).sin()).collect();
            let a = [t as f32 * 1e-3, -0.5, 0.25];
            tau.push(&obs, &a, &[a[0] + 0.01, a[1], a[2] - 0.01], t % 3);
        }
        tau
    }

    #[test]
    fn export_has_a_summary_chunks_and_message_indexes_read_back_by_the_mcap_crate() {
        let eps = [excavation(0), excavation(7)];
        let dt = 0.1;
        let bytes = export(&eps, dt).unwrap();
        let s = read_summary(&bytes).unwrap();
        let per_topic = BTreeMap::from([(STEP_TOPIC.to_string(), 1200), (EPISODE_TOPIC.to_string(), 4)]);
        assert_eq!(s.message_count, 1204);
        assert_eq!((s.channel_count, s.schema_count), (2, 2));
        assert_eq!(s.counted_per_topic, per_topic, "statistics");
        assert_eq!(s.read_per_topic, per_topic, "messages streamed");
        assert_eq!(s.indexed_per_topic, per_topic, "message indexes");
        // 1204 JSON messages of ≈ 1 KiB: more than one 1 MiB chunk, each indexed.
        assert!(s.chunk_count >= 2, "{s:?}");
        assert_eq!(s.chunk_indexes, s.chunk_count as usize);
        // First message at 0; the second episode's end line at 600 + 1 + 600 steps.
        assert_eq!(s.start_ns, 0);
        assert_eq!(s.end_ns, (1201.0 * dt * 1e9) as u64);
        println!(
            "2 × 600 excavation steps: {} bytes, {} chunks (zstd); JSON before compression ≈ {} bytes",
            bytes.len(),
            s.chunk_count,
            eps.iter().map(|t| (0..600).map(|i| step_json(t, i, 0.0).to_string().len()).sum::<usize>()).sum::<usize>()
        );
        // Top level: header, chunks with their message indexes, data end, summary, footer.
        let ops: Vec<u8> = read_records(&bytes).unwrap().iter().map(|r| r.op).collect();
        assert_eq!(ops[0], op::HEADER);
        assert!(!ops.contains(&op::MESSAGE), "every message is inside a chunk");
        assert_eq!(ops.iter().filter(|o| **o == op::CHUNK).count(), s.chunk_count as usize);
        assert!(ops.contains(&op::MESSAGE_INDEX) && ops.contains(&op::STATISTICS) && ops.contains(&op::SUMMARY_OFFSET));
        assert_eq!(ops.last(), Some(&op::FOOTER));
    }

    #[test]
    fn exported_messages_are_the_episodes_steps_with_their_times() {
        let eps = [reaching(5), reaching(3)];
        let dt = 0.05;
        let bytes = export(&eps, dt).unwrap();
        let messages: Vec<_> = mcap::MessageStream::new(&bytes).unwrap().map(Result::unwrap).collect();
        assert_eq!(messages.len(), (5 + 2) + (3 + 2));
        let sequences: Vec<u32> = messages.iter().map(|m| m.sequence).collect();
        assert_eq!(sequences, (0..12).collect::<Vec<u32>>(), "in order, numbered from 0");
        assert!(messages.iter().all(|m| m.log_time == m.publish_time));
        assert!(messages.windows(2).all(|w| w[0].log_time <= w[1].log_time), "log times never decrease");
        let json = |i: usize| serde_json::from_slice::<serde_json::Value>(&messages[i].data).unwrap();
        // Episode 0: header, 5 steps, end line; episode 1 starts one dt after the end line.
        assert_eq!(messages[0].channel.topic, EPISODE_TOPIC);
        assert_eq!(json(0)["task"], "reaching");
        assert_eq!(messages[0].channel.schema.as_ref().unwrap().encoding, "jsonschema");
        assert_eq!(messages[1].channel.message_encoding, "json");
        let mut i = 0;
        let mut t0 = 0.0;
        for tau in &eps {
            assert_eq!(messages[i].log_time, (t0 * 1e9) as u64);
            i += 1;
            for t in 0..tau.len() {
                let time_s = t0 + t as f64 * dt;
                assert_eq!(messages[i].channel.topic, STEP_TOPIC);
                assert_eq!(messages[i].log_time, (time_s * 1e9) as u64);
                assert_eq!(json(i), step_json(tau, t, time_s), "step {t}");
                assert_eq!(json(i)["executed"][1].as_f64().unwrap() as f32, tau.executed_at(t)[1]);
                i += 1;
            }
            let end = t0 + tau.len() as f64 * dt;
            assert_eq!(messages[i].log_time, (end * 1e9) as u64);
            assert_eq!(json(i)["achievement"], -0.25);
            i += 1;
            t0 = end + dt;
        }
    }

    /// The named joints of a 31-value observation are the observation's slices.
    #[test]
    fn the_control_period_is_the_recorded_rate_else_the_tasks_dt() {
        let mut tau = excavation(0);
        tau.header.extra.insert("rate_hz".into(), 20.0.into());
        assert_eq!(control_period(std::slice::from_ref(&tau)), 1.0 / 20.0);
        // A rate the bridge does not run at is not a period.
        for bad in [0.0, -5.0, 1e12] {
            tau.header.extra.insert("rate_hz".into(), bad.into());
            assert_eq!(control_period(std::slice::from_ref(&tau)), tawdi::TaskKind::Excavation.info().dt, "{bad}");
        }
        tau.header.extra.remove("rate_hz");
        for kind in tawdi::TaskKind::ALL {
            tau.header.task = kind.name().to_string();
            assert_eq!(control_period(std::slice::from_ref(&tau)), kind.info().dt, "{kind:?}");
        }
        assert_ne!(
            tawdi::TaskKind::Reaching.info().dt,
            tawdi::TaskKind::Excavation.info().dt,
            "the test tells them apart"
        );
        tau.header.task = "juggling".into();
        assert_eq!(control_period(&[tau]), crate::emulator::DEFAULT_TASK.info().dt);
        assert_eq!(control_period(&[]), crate::emulator::DEFAULT_TASK.info().dt);
    }

    #[test]
    fn excavation_steps_name_their_joints() {
        let tau = excavation(3);
        let bytes = export(std::slice::from_ref(&tau), 0.1).unwrap();
        let m = mcap::MessageStream::new(&bytes).unwrap().map(Result::unwrap).nth(10).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let f = |k: &str| -> Vec<f32> { v[k].as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect() };
        assert_eq!(v["t"], 9);
        assert_eq!(f("obs"), tau.obs_at(9));
        assert_eq!(f("joint_angle"), &tau.obs_at(9)[0..3]);
        assert_eq!(f("joint_velocity"), &tau.obs_at(9)[3..6]);
        assert_eq!(f("surface"), &tau.obs_at(9)[6..31]);
    }

    #[test]
    fn crc32_is_the_ieee_crc() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn an_empty_export_has_channels_and_zero_statistics() {
        let s = read_summary(&export(&[], 0.1).unwrap()).unwrap();
        assert_eq!((s.message_count, s.channel_count, s.start_ns, s.end_ns), (0, 2, 0, 0));
        assert!(s.read_per_topic.is_empty());
    }

    /// Broken files are typed errors with today's messages, never a panic.
    #[test]
    fn broken_files_are_typed_errors() {
        let good = export(&[reaching(4)], 0.1).unwrap();
        assert!(read_records(&good).is_ok());
        assert_eq!(read_records(b"not mcap"), Err(McapError::MissingMagic));
        assert_eq!(read_summary(b"not mcap"), Err(McapError::MissingMagic));
        assert_eq!(McapError::MissingMagic.to_string(), "missing MCAP magic");
        // Four stray bytes before the closing magic: too short for a record.
        let mut short = good[..good.len() - 8].to_vec();
        let at = short.len() - 8;
        let at_short = at;
        short.extend_from_slice(&[op::MESSAGE, 1, 2, 3]);
        short.extend_from_slice(MAGIC);
        assert_eq!(read_records(&short), Err(McapError::TruncatedRecord(at)));
        assert_eq!(McapError::TruncatedRecord(at).to_string(), format!("truncated record at {at}"));
        // A record whose length runs past the end.
        let mut long = good[..good.len() - 8].to_vec();
        let at = long.len() - 8;
        long.push(op::MESSAGE);
        long.extend_from_slice(&u64::MAX.to_le_bytes());
        long.extend_from_slice(MAGIC);
        assert_eq!(read_records(&long), Err(McapError::Overrun(at)));
        assert_eq!(McapError::Overrun(at).to_string(), format!("record at {at} overruns"));
        assert_eq!(read_summary(&short), Err(McapError::TruncatedRecord(at_short)));
        // A flipped bit in the data section fails its CRC.
        let mut flipped = good.clone();
        flipped[good.len() / 4] ^= 1;
        assert_eq!(read_summary(&flipped), Err(McapError::Read("the data section's CRC does not match".into())));
        // Every single-byte corruption, and every truncation, is an error or a
        // summary — never a panic.
        for i in (0..good.len()).step_by(7) {
            let mut bad = good.clone();
            bad[i] ^= 0x5a;
            let _ = read_summary(&bad);
            let _ = read_summary(&good[..i]);
        }
        // A file without a summary section (the first writer's layout).
        let mut bare = MAGIC.to_vec();
        let record = |out: &mut Vec<u8>, op: u8, content: &[u8]| {
            out.push(op);
            out.extend_from_slice(&(content.len() as u64).to_le_bytes());
            out.extend_from_slice(content);
        };
        record(&mut bare, op::HEADER, &[0, 0, 0, 0, 0, 0, 0, 0]);
        record(&mut bare, op::DATA_END, &[0; 4]);
        record(&mut bare, op::FOOTER, &[0; 20]);
        bare.extend_from_slice(MAGIC);
        assert_eq!(read_summary(&bare), Err(McapError::NoSummary));
    }
}
