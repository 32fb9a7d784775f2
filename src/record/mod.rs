//! Recording: rosbag2-compatible MCAP bags (`bags/<scene>-<UTC timestamp>/<name>_0.mcap` plus
//! `metadata.yaml`), the recorder node that fills them, and the reader behind `bag info`,
//! `bag export` and `play`.
//!
//! The MCAP follows the `ros2` profile: schema encoding `ros2msg` with the full concatenated
//! definitions, message encoding `cdr` (payloads with their 4-byte encapsulation header),
//! `offered_qos_profiles` in each channel's metadata, zstd chunks, summary and indexes. Chunks
//! close at [`CHUNK_SIZE`] and at least every [`FLUSH_INTERVAL`], so a killed recorder leaves a
//! file whose complete chunks are all readable ([`read`] recovers them, [`recover`] writes them
//! into a complete bag). Every read goes through [`mcap_parse`], which checks every byte.

pub mod mcap_parse;
pub mod metadata;
pub mod player;
pub mod read;
pub mod recorder;
pub mod recover;
pub mod write;

pub use read::{BagContents, BagInfo, RawMessage, TopicSummary, read_bag, read_info};
pub use write::{BagOptions, BagTopic, BagWriter, QosRecord};

use std::path::PathBuf;
use std::time::Duration;

use mcap_parse::Damage;

/// Uncompressed chunk size target (a chunk is closed once it holds this much).
pub const CHUNK_SIZE: u64 = 256 * 1024;
/// The longest a written message stays in an open chunk (and `metadata.yaml` goes stale).
pub const FLUSH_INTERVAL: Duration = Duration::from_secs(1);
/// The free space a new bag needs on its file system (checked once, at start).
pub const MIN_FREE_BYTES: u64 = 16 * 1024 * 1024;
/// Name of the MCAP metadata record (and stem of the attachment) holding the run configuration.
pub const RUN_CONFIG_NAME: &str = "stretch_rig/run_config";

/// Why a bag could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The bag folder cannot be used (checked before anything is written).
    #[error("cannot record into {path}: {detail}")]
    Unwritable { path: PathBuf, detail: String },
    #[error("writing the bag {path}: {detail}")]
    Write { path: PathBuf, detail: String },
    #[error("cannot read {path}: {detail}")]
    Open { path: PathBuf, detail: String },
    /// Not an MCAP file, or damaged before its first record (nothing is readable).
    #[error("{path} is not a readable MCAP bag: {damage}")]
    Corrupt { path: PathBuf, damage: Damage },
    /// The file ends early: cut short, e.g. the recorder was killed.
    #[error(
        "{path} is truncated: {damage}; {recovered} messages before the cut are readable (every \
         complete chunk; `stretch-rig bag recover` writes them into a complete bag)"
    )]
    Truncated { path: PathBuf, damage: Damage, recovered: usize },
    /// Bytes of the file are wrong (a CRC, a length, a field, the summary against the data...).
    #[error(
        "{path} is damaged: {damage}; {recovered} messages before the damage are readable (every \
         complete chunk whose CRC matches; `stretch-rig bag recover` writes them into a complete bag)"
    )]
    Damaged { path: PathBuf, damage: Damage, recovered: usize },
}

impl BagError {
    /// [`BagError::Truncated`] or [`BagError::Damaged`], as the damage is.
    pub fn damaged(path: PathBuf, damage: Damage, recovered: usize) -> Self {
        if damage.is_truncation() {
            Self::Truncated { path, damage, recovered }
        } else {
            Self::Damaged { path, damage, recovered }
        }
    }
}

/// `YYYYMMDDTHHMMSSZ` of a time since the Unix epoch, in UTC (bag folder names).
pub fn utc_stamp(since_epoch: Duration) -> String {
    let secs = i64::try_from(since_epoch.as_secs()).unwrap_or(i64::MAX);
    // Out of chrono's range only beyond the year 262,143.
    let time = chrono::DateTime::from_timestamp(secs, 0).unwrap_or(chrono::DateTime::<chrono::Utc>::MAX_UTC);
    time.format("%Y%m%dT%H%M%SZ").to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps_are_calendar_dates() {
        assert_eq!(utc_stamp(Duration::ZERO), "19700101T000000Z");
        assert_eq!(utc_stamp(Duration::from_secs(951_782_400)), "20000229T000000Z");
        assert_eq!(utc_stamp(Duration::from_secs(1_797_266_555)), "20261214T164235Z");
    }
}
