//! Reading bags back: the summary behind `bag info`, every message for `bag export`, `report`
//! and `play`, and the complete chunks of a truncated or damaged file (for `bag info` and
//! `bag recover`). All of it goes through the validating parser [`super::mcap_parse`]: a bag
//! is read exactly or refused, naming the damage.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use super::mcap_parse::{Channel, Damage, McapFile, parse};
use super::{BagError, RUN_CONFIG_NAME};
use crate::ros::msgs::current_type_name;

/// One topic of a bag as read back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    pub topic: String,
    /// The type's current name (a bag recorded before the interface package's rename names it
    /// `stretch_rig/msg/...`: that name is in `recorded_as`).
    pub type_name: String,
    /// The type name the bag itself holds, when it differs from `type_name` (an old bag).
    pub recorded_as: Option<String>,
    pub schema_encoding: String,
    pub message_encoding: String,
    /// The `topic_type_hash` channel metadata (REP-2011 `RIHS01_...`), if the writer recorded it.
    pub type_hash: Option<String>,
    pub count: u64,
}

/// What `bag info` prints.
#[derive(Debug, Clone)]
pub struct BagInfo {
    pub path: PathBuf,
    pub profile: Option<String>,
    pub topics: Vec<TopicSummary>,
    pub message_count: u64,
    /// Earliest and latest log time, ns since the epoch (None without messages).
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    /// Complete chunks read (of a damaged file: those before the damage).
    pub chunks: usize,
    pub attachments: Vec<String>,
    pub metadata: Vec<String>,
    pub run_config: Option<String>,
    pub file_bytes: u64,
}

impl BagInfo {
    pub fn duration_s(&self) -> f64 {
        match (self.start_ns, self.end_ns) {
            (Some(a), Some(b)) => (b - a) as f64 * 1e-9,
            _ => 0.0,
        }
    }
}

/// One message as stored.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    pub topic: String,
    pub type_name: String,
    pub log_time: u64,
    pub publish_time: u64,
    /// CDR with its encapsulation header.
    pub data: Vec<u8>,
}

/// Every message of a bag, in file order, and its summary.
#[derive(Debug, Clone)]
pub struct BagContents {
    pub info: BagInfo,
    pub messages: Vec<RawMessage>,
}

/// The MCAP file of a bag: `path` itself, or the one `.mcap` in the folder `path`.
pub fn mcap_file(path: &Path) -> Result<PathBuf, BagError> {
    let open = |detail: String| BagError::Open { path: path.to_owned(), detail };
    if !path.is_dir() {
        return if path.exists() { Ok(path.to_owned()) } else { Err(open("no such file or folder".into())) };
    }
    let mut files: Vec<PathBuf> = fs::read_dir(path)
        .map_err(|e| open(e.to_string()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    match files.len() {
        0 => Err(open("the folder holds no .mcap file".into())),
        1 => Ok(files.remove(0)),
        n => Err(open(format!("the folder holds {n} .mcap files; give one of them"))),
    }
}

/// The summary of a bag; a truncated or damaged one is an error ([`BagError::Truncated`] and
/// [`BagError::Damaged`] say what and where, and how many messages are recoverable).
pub fn read_info(path: &Path) -> Result<BagInfo, BagError> {
    read_bag(path).map(|contents| contents.info)
}

/// Every message of a bag, checked end to end ([`mcap_parse`]: magic, every record's bounds,
/// chunk, data-section and summary CRCs, the summary against the data, nothing after the end).
pub fn read_bag(path: &Path) -> Result<BagContents, BagError> {
    match read_bag_recovering(path)? {
        (contents, None) => Ok(contents),
        (contents, Some(damage)) => {
            Err(BagError::damaged(contents.info.path, damage, contents.messages.len()))
        }
    }
}

/// Like [`read_bag`], but a truncated or damaged file gives what precedes the damage (the
/// messages of every complete, CRC-checked chunk before it) and the damage, instead of an error.
/// Errors when the file cannot be read, is no MCAP file, or holds nothing readable.
pub fn read_bag_recovering(path: &Path) -> Result<(BagContents, Option<Damage>), BagError> {
    let (file, bytes) = read_mcap_bytes(path)?;
    let mut parsed = parse(&bytes);
    let (damage, has_header) = (parsed.damage.take(), parsed.header.is_some());
    let contents = contents(&file, bytes.len() as u64, parsed);
    match damage {
        Some(damage) if !has_header => Err(BagError::Corrupt { path: file, damage }),
        Some(damage) if contents.messages.is_empty() && contents.info.topics.is_empty() => {
            Err(BagError::damaged(file, damage, 0))
        }
        damage => Ok((contents, damage)),
    }
}

/// The MCAP file of a bag and all its bytes (a bag is read whole: every check needs them, and
/// nothing is allocated beyond the file's size save decompressed chunks, which are bounded).
pub(crate) fn read_mcap_bytes(path: &Path) -> Result<(PathBuf, Vec<u8>), BagError> {
    let file = mcap_file(path)?;
    let bytes = fs::read(&file).map_err(|e| BagError::Open { path: file.clone(), detail: e.to_string() })?;
    Ok((file, bytes))
}

/// The messages and summary of a parsed file (all of it, or what precedes its damage); the
/// message data moves over, uncopied.
fn contents(file: &Path, file_bytes: u64, mut parsed: McapFile) -> BagContents {
    let parsed_messages = std::mem::take(&mut parsed.messages);
    let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
    let schema_of = |channel: &Channel| parsed.schemas.get(&channel.schema_id);
    // Old bags name our types by the interface package's former name; their definitions and CDR
    // layout are the current ones, so they are read as the current types.
    let type_name_of = |channel: &Channel| {
        let recorded = schema_of(channel).map(|s| s.name.as_str()).unwrap_or_default();
        match current_type_name(recorded) {
            Some(current) => (current, Some(recorded.to_owned())),
            None => (recorded.to_owned(), None),
        }
    };
    let mut type_names: BTreeMap<u16, String> = BTreeMap::new();
    for (id, channel) in &parsed.channels {
        let schema = schema_of(channel);
        let (type_name, recorded_as) = type_name_of(channel);
        type_names.insert(*id, type_name.clone());
        topics.entry(channel.topic.clone()).or_insert_with(|| TopicSummary {
            topic: channel.topic.clone(),
            type_name,
            recorded_as,
            schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
            message_encoding: channel.message_encoding.clone(),
            type_hash: channel.metadata.get("topic_type_hash").cloned(),
            count: 0,
        });
    }
    let mut messages = Vec::with_capacity(parsed_messages.len());
    let (mut start, mut end) = (None::<u64>, None::<u64>);
    for m in parsed_messages {
        // The parser keeps only messages of channels it has read.
        let Some(channel) = parsed.channels.get(&m.channel_id) else { continue };
        if let Some(topic) = topics.get_mut(&channel.topic) {
            topic.count += 1;
        }
        start = Some(start.map_or(m.log_time, |t| t.min(m.log_time)));
        end = Some(end.map_or(m.log_time, |t| t.max(m.log_time)));
        messages.push(RawMessage {
            topic: channel.topic.clone(),
            type_name: type_names.get(&m.channel_id).cloned().unwrap_or_default(),
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data,
        });
    }
    let run_config = parsed
        .metadata
        .iter()
        .find(|m| m.name == RUN_CONFIG_NAME)
        .and_then(|m| m.metadata.get("run_config_json").cloned());
    let info = BagInfo {
        path: file.to_owned(),
        profile: parsed.header.as_ref().map(|h| h.profile.clone()),
        topics: topics.into_values().collect(),
        message_count: messages.len() as u64,
        start_ns: start,
        end_ns: end,
        chunks: parsed.chunks,
        attachments: parsed.attachments.iter().map(|a| a.name.clone()).collect(),
        metadata: parsed.metadata.iter().map(|m| m.name.clone()).collect(),
        run_config,
        file_bytes,
    };
    BagContents { info, messages }
}

/// The data of the attachment `name` of a bag (None if it has none of that name); the whole
/// file is checked first, so a truncated or damaged bag is an error.
pub fn read_attachment(path: &Path, name: &str) -> Result<Option<Vec<u8>>, BagError> {
    let (file, bytes) = read_mcap_bytes(path)?;
    let parsed = parse(&bytes);
    if let Some(damage) = parsed.damage {
        let recovered = parsed.messages.len();
        return Err(BagError::damaged(file, damage, recovered));
    }
    Ok(parsed.attachments.into_iter().find(|a| a.name == name).map(|a| a.data))
}
