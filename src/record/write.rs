//! The bag writer: one MCAP file (`<name>_0.mcap`) and its rosbag2 `metadata.yaml` in a fresh
//! folder.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions};

use crate::ros::type_hash::rihs01;

use super::metadata::{
    BagMetadata, BagfileInformation, FileInformation, Nanoseconds, NanosecondsSinceEpoch, TopicMetadata,
    TopicWithMessageCount, parse_qos_profiles, qos_profiles_yaml,
};
use super::{BagError, CHUNK_SIZE, FLUSH_INTERVAL, MIN_FREE_BYTES, RUN_CONFIG_NAME, utc_stamp};

/// The offered QoS of a topic, as rosbag2 records it (reliable or best effort, volatile or
/// transient local, KeepLast depth; the other policies at their defaults).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QosRecord {
    pub depth: usize,
    pub reliable: bool,
    pub transient_local: bool,
}

impl QosRecord {
    pub fn reliable(depth: usize) -> Self {
        Self { depth, reliable: true, transient_local: false }
    }

    /// Reliable, transient-local, KeepLast(depth) (`/rig/state`, `/rig/profile`).
    pub fn latched(depth: usize) -> Self {
        Self { depth, reliable: true, transient_local: true }
    }
}

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagTopic {
    /// Absolute topic name (`/rig/state`).
    pub topic: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// The full `ros2msg` definition (the type's .msg and each dependency's).
    pub schema: String,
    pub qos: QosRecord,
}

/// Where and how a bag is written.
#[derive(Debug, Clone)]
pub struct BagOptions {
    /// The folder bags go into (`bags`); created if missing.
    pub parent: PathBuf,
    /// The scene name: the bag folder is `<scene>-<UTC timestamp>`, the file `<scene>_0.mcap`.
    pub scene: String,
    /// The run configuration (JSON), stored as a metadata record and an attachment.
    pub run_config: Option<String>,
}

struct TopicState {
    channel: u16,
    /// Absolute topic name.
    topic: String,
    /// `pkg/msg/Type`.
    type_name: String,
    /// The offered QoS profiles as YAML (the `offered_qos_profiles` channel metadata, unindented).
    qos_yaml: String,
    /// REP-2011 hash of the topic's type (`RIHS01_...`).
    type_hash: String,
    count: u64,
}

/// A channel copied from another bag as recorded there (`bag recover`): schema and channel
/// metadata are written back unchanged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CopiedChannel {
    pub topic: String,
    /// The schema's name (`pkg/msg/Type`), encoding and data.
    pub type_name: String,
    pub schema_encoding: String,
    pub schema: Vec<u8>,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// An open bag. Call [`BagWriter::finish`]; dropped unfinished, it still closes the MCAP.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: Vec<TopicState>,
    first_ns: Option<u64>,
    last_ns: u64,
    unflushed: bool,
    last_flush: Instant,
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// Fails unless `parent` can take a new bag: creatable, writable, and with
/// [`MIN_FREE_BYTES`] free. Leaves nothing behind it did not find (a `parent` it created is
/// removed again, whatever the verdict: a check that passes writes nothing either).
pub fn check_writable(parent: &Path) -> Result<(), BagError> {
    let unwritable = |detail: String| BagError::Unwritable { path: parent.to_owned(), detail };
    let existed = parent.is_dir();
    fs::create_dir_all(parent).map_err(|e| unwritable(format!("cannot create the folder: {e}")))?;
    let cleanup = |error: BagError| {
        if !existed {
            let _ = fs::remove_dir(parent);
        }
        error
    };
    let probe = parent.join(format!(".stretch-rig-write-test-{}", std::process::id()));
    let written = File::create(&probe).and_then(|mut f| f.write_all(b"x").and_then(|_| f.sync_all()));
    let _ = fs::remove_file(&probe);
    written.map_err(|e| cleanup(unwritable(format!("the folder is not writable: {e}"))))?;
    if let Some(free) = free_bytes(parent)
        && free < MIN_FREE_BYTES
    {
        return Err(cleanup(unwritable(format!(
            "only {:.1} MiB free on its file system (a bag needs at least {} MiB)",
            free as f64 / 1048576.0,
            MIN_FREE_BYTES / 1048576
        ))));
    }
    if !existed {
        let _ = fs::remove_dir(parent);
    }
    Ok(())
}

/// Bytes available to this user on the file system holding `path` (None if unknown).
fn free_bytes(path: &Path) -> Option<u64> {
    let stat = nix::sys::statvfs::statvfs(path).ok()?;
    Some(stat.blocks_available() as u64 * stat.fragment_size() as u64)
}

impl BagWriter {
    /// Checks the folder ([`check_writable`]), then creates `<parent>/<scene>-<UTC>/` with the
    /// MCAP (schemas and channels of every topic, the run configuration) and a first
    /// `metadata.yaml`. On failure nothing of the new bag is left behind.
    pub fn create(options: &BagOptions, topics: &[BagTopic]) -> Result<Self, BagError> {
        if options.scene.is_empty() || options.scene.contains(['/', '\0']) {
            return Err(BagError::Unwritable {
                path: options.parent.clone(),
                detail: format!("bad scene name '{}' (no '/', not empty)", options.scene),
            });
        }
        check_writable(&options.parent)?;
        fs::create_dir_all(&options.parent).map_err(|e| BagError::Unwritable {
            path: options.parent.clone(),
            detail: format!("cannot create the folder: {e}"),
        })?;
        let since_epoch = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
        let base = format!("{}-{}", options.scene, utc_stamp(since_epoch));
        let mut dir = options.parent.join(&base);
        let mut suffix = 1;
        loop {
            match fs::create_dir(&dir) {
                Ok(()) => break,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && suffix < 100 => {
                    dir = options.parent.join(format!("{base}-{suffix}"));
                    suffix += 1;
                }
                Err(e) => {
                    return Err(BagError::Unwritable {
                        path: dir,
                        detail: format!("cannot create the bag folder: {e}"),
                    });
                }
            }
        }
        let file_name = format!("{}_0.mcap", options.scene);
        match Self::open(&dir, &file_name, options, topics) {
            Ok(writer) => Ok(writer),
            Err(e) => {
                let _ = fs::remove_dir_all(&dir);
                Err(e)
            }
        }
    }

    fn open(
        dir: &Path,
        file_name: &str,
        options: &BagOptions,
        topics: &[BagTopic],
    ) -> Result<Self, BagError> {
        let path = dir.join(file_name);
        let fail = |e: &dyn std::fmt::Display| BagError::Write { path: path.clone(), detail: e.to_string() };
        let mut mcap = Self::create_mcap(&path)?;
        let mut states = Vec::with_capacity(topics.len());
        for topic in topics {
            let schema = mcap
                .add_schema(&topic.type_name, "ros2msg", topic.schema.as_bytes())
                .map_err(|e| fail(&e))?;
            let type_hash = rihs01(&topic.type_name, &topic.schema).map_err(|e| fail(&e))?;
            // The channel metadata rosbag2's MCAP storage plugin writes (Jazzy and later).
            let qos_yaml = qos_profiles_yaml(&topic.qos);
            let metadata = BTreeMap::from([
                ("offered_qos_profiles".to_owned(), qos_yaml.clone()),
                ("topic_type_hash".to_owned(), type_hash.clone()),
            ]);
            let channel = mcap.add_channel(schema, &topic.topic, "cdr", &metadata).map_err(|e| fail(&e))?;
            states.push(TopicState {
                channel,
                topic: topic.topic.clone(),
                type_name: topic.type_name.clone(),
                qos_yaml,
                type_hash,
                count: 0,
            });
        }
        if let Some(config) = &options.run_config {
            let mut metadata = BTreeMap::from([("run_config_json".to_owned(), config.clone())]);
            metadata.insert("scene".into(), options.scene.clone());
            metadata.insert("stretch_rig_version".into(), env!("CARGO_PKG_VERSION").into());
            mcap.write_metadata(&Metadata { name: RUN_CONFIG_NAME.into(), metadata })
                .map_err(|e| fail(&e))?;
            let now = now_ns();
            mcap.attach(&Attachment {
                log_time: now,
                create_time: now,
                name: "run_config.json".into(),
                media_type: "application/json".into(),
                data: Cow::Borrowed(config.as_bytes()),
            })
            .map_err(|e| fail(&e))?;
        }
        mcap.flush().map_err(|e| fail(&e))?;
        Self::opened(dir, file_name, mcap, states)
    }

    /// The MCAP file every bag of ours is: profile `ros2`, zstd chunks of [`CHUNK_SIZE`].
    fn create_mcap(path: &Path) -> Result<mcap::Writer<BufWriter<File>>, BagError> {
        let fail =
            |e: &dyn std::fmt::Display| BagError::Write { path: path.to_owned(), detail: e.to_string() };
        let file = File::create(path).map_err(|e| fail(&e))?;
        WriteOptions::new()
            .profile("ros2")
            .library(format!("stretch-rig {} (mcap-rs)", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(|e| fail(&e))
    }

    fn opened(
        dir: &Path,
        file_name: &str,
        mcap: mcap::Writer<BufWriter<File>>,
        topics: Vec<TopicState>,
    ) -> Result<Self, BagError> {
        let writer = Self {
            dir: dir.to_owned(),
            file_name: file_name.to_owned(),
            mcap: Some(mcap),
            topics,
            first_ns: None,
            last_ns: 0,
            unflushed: false,
            last_flush: Instant::now(),
        };
        writer.write_metadata_yaml()?;
        Ok(writer)
    }

    /// A bag in the existing, empty folder `dir` (file `file_name`) with `channels` copied as
    /// they are (`bag recover`); topic `i` of [`BagWriter::write`] is `channels[i]`. Nothing is
    /// cleaned up on failure: the folder is the caller's.
    pub fn create_copy(dir: &Path, file_name: &str, channels: &[CopiedChannel]) -> Result<Self, BagError> {
        let path = dir.join(file_name);
        let fail = |e: &dyn std::fmt::Display| BagError::Write { path: path.clone(), detail: e.to_string() };
        let mut mcap = Self::create_mcap(&path)?;
        let mut states = Vec::with_capacity(channels.len());
        for c in channels {
            let schema =
                mcap.add_schema(&c.type_name, &c.schema_encoding, &c.schema).map_err(|e| fail(&e))?;
            let channel =
                mcap.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata).map_err(|e| fail(&e))?;
            states.push(TopicState {
                channel,
                topic: c.topic.clone(),
                type_name: c.type_name.clone(),
                qos_yaml: c.metadata.get("offered_qos_profiles").cloned().unwrap_or_default(),
                type_hash: c.metadata.get("topic_type_hash").cloned().unwrap_or_default(),
                count: 0,
            });
        }
        mcap.flush().map_err(|e| fail(&e))?;
        Self::opened(dir, file_name, mcap, states)
    }

    /// Writes a metadata record and an attachment exactly as given (`bag recover`).
    pub fn copy_records(
        &mut self,
        metadata: &[(String, BTreeMap<String, String>)],
        attachments: &[Attachment<'_>],
    ) -> Result<(), BagError> {
        let path = self.mcap_path();
        let fail = |e: &dyn std::fmt::Display| BagError::Write { path: path.clone(), detail: e.to_string() };
        let mcap = self.mcap.as_mut().ok_or_else(|| fail(&"the bag is closed"))?;
        for (name, metadata) in metadata {
            mcap.write_metadata(&Metadata { name: name.clone(), metadata: metadata.clone() })
                .map_err(|e| fail(&e))?;
        }
        for attachment in attachments {
            mcap.attach(attachment).map_err(|e| fail(&e))?;
        }
        mcap.flush().map_err(|e| fail(&e))
    }

    /// Stores a file in the bag as an MCAP attachment and, when `metadata` is given, a metadata
    /// record `name` beside it (e.g. the scene a run came from), then flushes: call it before
    /// the first message.
    pub fn attach(
        &mut self,
        attachment_name: &str,
        media_type: &str,
        data: &[u8],
        metadata: Option<(&str, BTreeMap<String, String>)>,
    ) -> Result<(), BagError> {
        let path = self.mcap_path();
        let fail = |e: &dyn std::fmt::Display| BagError::Write { path: path.clone(), detail: e.to_string() };
        let mcap = self.mcap.as_mut().ok_or_else(|| fail(&"the bag is closed"))?;
        if let Some((name, metadata)) = metadata {
            mcap.write_metadata(&Metadata { name: name.into(), metadata }).map_err(|e| fail(&e))?;
        }
        let now = now_ns();
        mcap.attach(&Attachment {
            log_time: now,
            create_time: now,
            name: attachment_name.into(),
            media_type: media_type.into(),
            data: Cow::Borrowed(data),
        })
        .map_err(|e| fail(&e))?;
        mcap.flush().map_err(|e| fail(&e))
    }

    /// The bag folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The MCAP file.
    pub fn mcap_path(&self) -> PathBuf {
        self.dir.join(&self.file_name)
    }

    /// The index (into the `topics` given to [`BagWriter::create`]) of a topic name.
    pub fn topic_index(&self, topic: &str) -> Option<usize> {
        self.topics.iter().position(|t| t.topic == topic)
    }

    /// Messages written so far, per topic (in the order given at creation).
    pub fn counts(&self) -> Vec<(String, u64)> {
        self.topics.iter().map(|t| (t.topic.clone(), t.count)).collect()
    }

    /// Writes one serialized message (CDR with its encapsulation header) of topic `index`;
    /// closes the open chunk if it is older than [`FLUSH_INTERVAL`].
    pub fn write(
        &mut self,
        index: usize,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<(), BagError> {
        let path = self.mcap_path();
        let mcap = self
            .mcap
            .as_mut()
            .ok_or_else(|| BagError::Write { path: path.clone(), detail: "the bag is closed".into() })?;
        let state = self
            .topics
            .get_mut(index)
            .ok_or_else(|| BagError::Write { path: path.clone(), detail: format!("no topic #{index}") })?;
        let header = MessageHeader {
            channel_id: state.channel,
            sequence: state.count as u32,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        mcap.write_to_known_channel(&header, data)
            .map_err(|e| BagError::Write { path, detail: e.to_string() })?;
        state.count += 1;
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |t| t.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        self.unflushed = true;
        self.flush_if_due()
    }

    /// Closes the open chunk and rewrites `metadata.yaml` if the last flush is older than
    /// [`FLUSH_INTERVAL`] (call it from a timer too, so a quiet topic does not hold data back).
    pub fn flush_if_due(&mut self) -> Result<(), BagError> {
        if self.unflushed && self.last_flush.elapsed() >= FLUSH_INTERVAL { self.flush() } else { Ok(()) }
    }

    /// Ends the current chunk, hands everything to the OS and refreshes `metadata.yaml`:
    /// a process killed after this leaves all messages so far readable.
    pub fn flush(&mut self) -> Result<(), BagError> {
        if let Some(mcap) = self.mcap.as_mut() {
            mcap.flush().map_err(|e| BagError::Write {
                path: self.dir.join(&self.file_name),
                detail: e.to_string(),
            })?;
        }
        self.unflushed = false;
        self.last_flush = Instant::now();
        self.write_metadata_yaml()
    }

    /// Writes the summary, indexes and footer, syncs the file and writes the final
    /// `metadata.yaml`. Returns the bag folder.
    pub fn finish(mut self) -> Result<PathBuf, BagError> {
        let path = self.mcap_path();
        let fail = |e: &dyn std::fmt::Display| BagError::Write { path: path.clone(), detail: e.to_string() };
        if let Some(mut mcap) = self.mcap.take() {
            mcap.finish().map_err(|e| fail(&e))?;
            let file = mcap.into_inner().into_inner().map_err(|e| fail(&e.into_error()))?;
            file.sync_all().map_err(|e| fail(&e))?;
        }
        self.write_metadata_yaml()?;
        Ok(self.dir.clone())
    }

    /// The rosbag2 metadata (version 9, storage `mcap`) of what is written so far.
    pub fn metadata(&self) -> BagMetadata {
        let total: u64 = self.topics.iter().map(|t| t.count).sum();
        let start = NanosecondsSinceEpoch { nanoseconds_since_epoch: self.first_ns.unwrap_or(0) };
        let duration =
            Nanoseconds { nanoseconds: self.last_ns.saturating_sub(start.nanoseconds_since_epoch) };
        let topics = self.topics.iter().map(|t| TopicWithMessageCount {
            topic_metadata: TopicMetadata {
                name: t.topic.clone(),
                type_name: t.type_name.clone(),
                serialization_format: "cdr".into(),
                offered_qos_profiles: parse_qos_profiles(&t.qos_yaml),
                type_description_hash: t.type_hash.clone(),
            },
            message_count: t.count,
        });
        BagMetadata {
            rosbag2_bagfile_information: BagfileInformation {
                version: 9,
                storage_identifier: "mcap".into(),
                duration,
                starting_time: start,
                message_count: total,
                topics_with_message_count: topics.collect(),
                compression_format: String::new(),
                compression_mode: String::new(),
                relative_file_paths: vec![self.file_name.clone()],
                files: vec![FileInformation {
                    path: self.file_name.clone(),
                    starting_time: start,
                    duration,
                    message_count: total,
                }],
                custom_data: BTreeMap::from([("recorder".to_owned(), "stretch-rig".to_owned())]),
                ros_distro: crate::ros::ROS_DISTRO.into(),
            },
        }
    }

    /// Replaces `metadata.yaml` atomically (write then rename).
    fn write_metadata_yaml(&self) -> Result<(), BagError> {
        let path = self.dir.join("metadata.yaml");
        let temp = self.dir.join(".metadata.yaml.tmp");
        fs::write(&temp, self.metadata().to_yaml())
            .and_then(|_| fs::rename(&temp, &path))
            .map_err(|e| BagError::Write { path, detail: e.to_string() })
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        if let Some(mut mcap) = self.mcap.take() {
            let _ = mcap.finish();
            let _ = self.write_metadata_yaml();
        }
    }
}
