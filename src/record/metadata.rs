//! rosbag2's `metadata.yaml` (version 9, storage `mcap`) and the QoS profiles of a channel, as
//! serde types written and read with a YAML library (so quoting and nesting are the library's
//! business, not string concatenation). Third-party readers (`rosbags`, `tests/bag_record.rs`)
//! read what these write.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_yaml_ng::Value;

use super::{BagError, QosRecord};

/// The whole file: one top-level key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    pub rosbag2_bagfile_information: BagfileInformation,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagfileInformation {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: NanosecondsSinceEpoch,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithMessageCount>,
    pub compression_format: String,
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInformation>,
    pub custom_data: BTreeMap<String, String>,
    pub ros_distro: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct NanosecondsSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithMessageCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    /// The list of [`QosProfile`]s; kept as YAML so a copied channel's profiles (`bag recover`)
    /// pass through whatever they hold.
    pub offered_qos_profiles: Value,
    pub type_description_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileInformation {
    pub path: String,
    pub starting_time: NanosecondsSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// One offered QoS profile as rosbag2 records it (in `metadata.yaml` and in the MCAP channel's
/// `offered_qos_profiles`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QosProfile {
    pub history: String,
    pub depth: usize,
    pub reliability: String,
    pub durability: String,
    pub deadline: RmwDuration,
    pub lifespan: RmwDuration,
    pub liveliness: String,
    pub liveliness_lease_duration: RmwDuration,
    pub avoid_ros_namespace_conventions: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RmwDuration {
    pub sec: i64,
    pub nsec: i64,
}

impl RmwDuration {
    /// rosbag2 writes "infinite" durations as the largest rmw duration.
    pub const INFINITE: Self = Self { sec: 9_223_372_036, nsec: 854_775_807 };
}

impl From<&QosRecord> for QosProfile {
    fn from(qos: &QosRecord) -> Self {
        let infinite = RmwDuration::INFINITE;
        Self {
            history: "keep_last".into(),
            depth: qos.depth,
            reliability: if qos.reliable { "reliable" } else { "best_effort" }.into(),
            durability: if qos.transient_local { "transient_local" } else { "volatile" }.into(),
            deadline: infinite,
            lifespan: infinite,
            liveliness: "automatic".into(),
            liveliness_lease_duration: infinite,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// The `offered_qos_profiles` text of a channel offering `qos` (a one-element YAML list).
pub fn qos_profiles_yaml(qos: &QosRecord) -> String {
    serde_yaml_ng::to_string(&[QosProfile::from(qos)])
        .unwrap_or_else(|e| unreachable!("plain strings and numbers serialise: {e}"))
}

/// A channel's `offered_qos_profiles` text as YAML: the list it holds, or the text itself as a
/// string when it is not YAML (rosbag2 before version 9 wrote it as a string).
pub fn parse_qos_profiles(text: &str) -> Value {
    serde_yaml_ng::from_str(text).unwrap_or_else(|_| Value::String(text.to_owned()))
}

impl BagMetadata {
    pub fn to_yaml(&self) -> String {
        serde_yaml_ng::to_string(self)
            .unwrap_or_else(|e| unreachable!("plain strings and numbers serialise: {e}"))
    }

    /// Reads `metadata.yaml` of the bag folder `dir`.
    pub fn read(dir: &Path) -> Result<Self, BagError> {
        let path = dir.join("metadata.yaml");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| BagError::Open { path: path.clone(), detail: e.to_string() })?;
        serde_yaml_ng::from_str(&text).map_err(|e| BagError::Open { path, detail: e.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qos_profiles_round_trip_and_names_needing_quotes_are_quoted() {
        let qos = QosRecord::reliable(1000);
        let text = qos_profiles_yaml(&qos);
        assert!(text.contains("depth: 1000") && text.contains("reliability: reliable"), "{text}");
        let parsed: Vec<QosProfile> = serde_yaml_ng::from_str(&text).unwrap();
        assert_eq!(parsed, [QosProfile::from(&qos)]);
        assert_eq!(parse_qos_profiles("not: [yaml"), Value::String("not: [yaml".into()));

        let topic = TopicMetadata {
            name: "/rig/state: odd # name".into(),
            type_name: "stretch_rig_msgs/msg/RigState".into(),
            serialization_format: "cdr".into(),
            offered_qos_profiles: parse_qos_profiles(&text),
            type_description_hash: "RIHS01_00".into(),
        };
        let yaml = serde_yaml_ng::to_string(&topic).unwrap();
        assert!(yaml.contains("type: stretch_rig_msgs/msg/RigState"), "{yaml}");
        assert_eq!(serde_yaml_ng::from_str::<TopicMetadata>(&yaml).unwrap(), topic);
    }
}
