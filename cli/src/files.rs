//! The files the commands read whole, bounded: regular files only (a FIFO
//! or a device such as `/dev/zero` behind a symlink is refused before it is
//! read, `tawdi_bridge::fsio::read_regular_bounded`) and no larger than what
//! such a file can be.

use std::path::Path;

use anyhow::{Context, Result};

/// The largest `shard.json` read. A shard of the paper's excavation protocol
/// (8 methods × 20 seeds) is a few MB; this leaves room for sweeps and many
/// more seeds per shard while a hostile or mistaken file costs at most this
/// much memory (twice, while it parses).
pub const MAX_SHARD_BYTES: u64 = 256 << 20;

/// The largest `policy.safetensors` read by `deploy` (the default policy is
/// tens of KB).
pub const MAX_POLICY_BYTES: u64 = 256 << 20;

/// A shard's `shard.json` as text.
pub fn read_shard(path: &Path) -> Result<String> {
    let bytes = tawdi_bridge::fsio::read_regular_bounded(path, MAX_SHARD_BYTES, "shard file")?;
    String::from_utf8(bytes).with_context(|| format!("{}: not UTF-8 text, not a shard file", path.display()))
}

/// A whole file of at most `limit` bytes (`what` names it in errors).
pub fn read_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>> {
    Ok(tawdi_bridge::fsio::read_regular_bounded(path, limit, what)?)
}
