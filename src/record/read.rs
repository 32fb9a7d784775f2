//! Reading bags back: the summary behind `bag info`, every message for `bag export` and
//! `play`, and recovery of the complete chunks of a truncated file.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use super::{BagError, RUN_CONFIG_NAME};

/// The MCAP magic at both ends of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// One topic of a bag as read back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    pub topic: String,
    pub type_name: String,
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

/// The summary of a bag; a truncated or corrupt one is an error ([`BagError::Truncated`] says
/// how many messages are recoverable).
pub fn read_info(path: &Path) -> Result<BagInfo, BagError> {
    read_bag(path).map(|contents| contents.info)
}

/// Every message of a bag, checked end to end (magic, chunk CRCs, summary, footer).
pub fn read_bag(path: &Path) -> Result<BagContents, BagError> {
    match read_bag_recovering(path)? {
        (contents, None) => Ok(contents),
        (contents, Some(detail)) => {
            Err(BagError::Truncated { path: contents.info.path, detail, recovered: contents.messages.len() })
        }
    }
}

/// Like [`read_bag`], but a truncated or damaged file gives what precedes the damage (all
/// complete chunks) and the problem, instead of an error. Errors only when nothing is readable.
pub fn read_bag_recovering(path: &Path) -> Result<(BagContents, Option<String>), BagError> {
    let file = mcap_file(path)?;
    let bytes = fs::read(&file).map_err(|e| BagError::Open { path: file.clone(), detail: e.to_string() })?;
    let corrupt = |detail: String| BagError::Corrupt { path: file.clone(), detail };
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(corrupt(if bytes.is_empty() {
            "the file is empty".into()
        } else {
            "it does not start with the MCAP magic".into()
        }));
    }
    let mut problem: Option<String> = None;
    let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
    let mut messages = Vec::new();
    let (mut start, mut end) = (None::<u64>, None::<u64>);
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| corrupt(e.to_string()))?;
    for item in stream {
        match item {
            Ok(m) => {
                let type_name = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
                let entry = topics.entry(m.channel.topic.clone()).or_insert_with(|| TopicSummary {
                    topic: m.channel.topic.clone(),
                    type_name: type_name.clone(),
                    schema_encoding: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.encoding.clone())
                        .unwrap_or_default(),
                    message_encoding: m.channel.message_encoding.clone(),
                    type_hash: m.channel.metadata.get("topic_type_hash").cloned(),
                    count: 0,
                });
                entry.count += 1;
                start = Some(start.map_or(m.log_time, |t| t.min(m.log_time)));
                end = Some(end.map_or(m.log_time, |t| t.max(m.log_time)));
                messages.push(RawMessage {
                    topic: m.channel.topic.clone(),
                    type_name,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                    data: m.data.into_owned(),
                });
            }
            Err(e) => {
                problem = Some(describe(&e));
                break;
            }
        }
    }
    let mut info = BagInfo {
        path: file.clone(),
        profile: None,
        topics: Vec::new(),
        message_count: messages.len() as u64,
        start_ns: start,
        end_ns: end,
        chunks: 0,
        attachments: Vec::new(),
        metadata: Vec::new(),
        run_config: None,
        file_bytes: bytes.len() as u64,
    };
    if let Some(header) = read_header_profile(&bytes) {
        info.profile = Some(header);
    }
    if problem.is_none() {
        match mcap::Summary::read(&bytes) {
            Ok(Some(summary)) => {
                info.chunks = summary.chunk_indexes.len();
                // Channels without messages are topics too.
                for channel in summary.channels.values() {
                    topics.entry(channel.topic.clone()).or_insert_with(|| TopicSummary {
                        topic: channel.topic.clone(),
                        type_name: channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default(),
                        schema_encoding: channel
                            .schema
                            .as_ref()
                            .map(|s| s.encoding.clone())
                            .unwrap_or_default(),
                        message_encoding: channel.message_encoding.clone(),
                        type_hash: channel.metadata.get("topic_type_hash").cloned(),
                        count: 0,
                    });
                }
                if let Some(stats) = &summary.stats
                    && stats.message_count != info.message_count
                {
                    problem = Some(format!(
                        "the summary counts {} messages, the data holds {}",
                        stats.message_count, info.message_count
                    ));
                }
                info.attachments = summary.attachment_indexes.iter().map(|a| a.name.clone()).collect();
                for index in &summary.metadata_indexes {
                    info.metadata.push(index.name.clone());
                    if index.name == RUN_CONFIG_NAME
                        && let Ok(record) = mcap::read::metadata(&bytes, index)
                    {
                        info.run_config = record.metadata.get("run_config_json").cloned();
                    }
                }
            }
            Ok(None) => {
                problem = Some("the file has no summary section (the recorder did not finish)".into())
            }
            Err(e) => problem = Some(describe(&e)),
        }
    }
    info.topics = topics.into_values().collect();
    if messages.is_empty() && problem.is_some() && info.topics.is_empty() {
        let detail = problem.take().unwrap_or_default();
        return Err(BagError::Truncated { path: file, detail, recovered: 0 });
    }
    Ok((BagContents { info, messages }, problem))
}

/// The data of the attachment `name` of a bag (None if it has none of that name); needs the
/// file's summary, so a truncated bag is an error.
pub fn read_attachment(path: &Path, name: &str) -> Result<Option<Vec<u8>>, BagError> {
    let file = mcap_file(path)?;
    let bytes = fs::read(&file).map_err(|e| BagError::Open { path: file.clone(), detail: e.to_string() })?;
    let corrupt = |detail: String| BagError::Corrupt { path: file.clone(), detail };
    let summary = mcap::Summary::read(&bytes)
        .map_err(|e| corrupt(describe(&e)))?
        .ok_or_else(|| corrupt("the file has no summary section (the recorder did not finish)".into()))?;
    match summary.attachment_indexes.iter().find(|a| a.name == name) {
        None => Ok(None),
        Some(index) => {
            let attachment = mcap::read::attachment(&bytes, index).map_err(|e| corrupt(describe(&e)))?;
            Ok(Some(attachment.data.into_owned()))
        }
    }
}

/// The profile of the MCAP header record (right after the magic), if it parses.
fn read_header_profile(bytes: &[u8]) -> Option<String> {
    let rest = bytes.get(MAGIC.len()..)?;
    if *rest.first()? != 0x01 {
        return None;
    }
    let len = u64::from_le_bytes(rest.get(1..9)?.try_into().ok()?) as usize;
    let body = rest.get(9..9 + len)?;
    let profile_len = u32::from_le_bytes(body.get(..4)?.try_into().ok()?) as usize;
    String::from_utf8(body.get(4..4 + profile_len)?.to_vec()).ok()
}

/// A reader error in words that say what happened to the file.
fn describe(error: &mcap::McapError) -> String {
    match error {
        mcap::McapError::UnexpectedEof => {
            "the file ends in the middle of a record: it was cut short, e.g. the recorder was killed".into()
        }
        mcap::McapError::BadMagic => {
            "the end magic is missing: the file was cut short or not finished".into()
        }
        mcap::McapError::BadFooter => "no footer before the end magic: the file is damaged".into(),
        other => format!("{other}"),
    }
}
