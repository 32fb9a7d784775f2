//! Rust mirrors of the interface package `msg/` (package `stretch_rig_msgs`) and of the two standard
//! messages the graph uses. CDR is positional (no field names on the wire), so every struct
//! lists the fields of its .msg in the same order with the same types; the .msg text itself is
//! embedded so recorders can write it as the MCAP `ros2msg` schema.

use byteorder::LittleEndian;
use ros2_client::dds::rustdds::cdr_encoding;
use serde::{Deserialize, Serialize, de::DeserializeOwned};

pub use crate::rig::messages::{
    CylinderProfile, Header, LegacyStretchCommand, RigState, StretchCommand, Time, phase_code,
};

/// The interface package of `msg/` (its `package.xml` name): the messages, services and actions
/// of the rig. ROS convention leaves the bare project name to the nodes.
pub const INTERFACE_PACKAGE: &str = "stretch_rig_msgs";

/// The package name bags recorded before the rename carry (`stretch_rig/msg/RigState`): same
/// definitions, same CDR layout, so the reader takes them as the current types
/// ([`current_type_name`]).
pub const LEGACY_INTERFACE_PACKAGE: &str = "stretch_rig";

/// The current name of a recorded type name: `stretch_rig/msg/X` (and `stretch_rig/X`) becomes
/// `stretch_rig_msgs/msg/X`; `None` when the name is already current or not one of ours.
pub fn current_type_name(recorded: &str) -> Option<String> {
    let rest = recorded.strip_prefix(LEGACY_INTERFACE_PACKAGE)?.strip_prefix('/')?;
    let name = rest.strip_prefix("msg/").unwrap_or(rest);
    (!name.is_empty() && !name.contains('/')).then(|| format!("{INTERFACE_PACKAGE}/msg/{name}"))
}

/// A ROS 2 message type: its package/name and its full `ros2msg` definition.
pub trait RosMessage: Serialize + DeserializeOwned + Clone + Send + 'static {
    const PACKAGE: &'static str;
    const NAME: &'static str;
    /// The .msg text of this type alone.
    const DEFINITION: &'static str;

    /// The message in recorded bytes ([`from_cdr`]); a type whose layout grew reads its older
    /// layouts too (bags recorded before).
    fn decode(bytes: &[u8]) -> Result<Self, CdrError> {
        from_cdr(bytes)
    }

    /// `pkg/msg/Name`, as in `ros2 topic info` and MCAP schema names.
    fn type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// The MCAP `ros2msg` schema: this definition, then each dependency after a line of 80 `=`
    /// and `MSG: pkg/Type`. The short name is the one field types use (`std_msgs/Header`), and the
    /// only form Rerun's decoder resolves; Python `mcap-ros2-support` and `rosbags` accept it too
    /// (they also accept `pkg/msg/Type`, which Rerun 0.36 skips).
    fn schema() -> String {
        let mut text = Self::DEFINITION.to_owned();
        if Self::DEFINITION.contains("std_msgs/Header") {
            for (name, definition) in [("std_msgs/Header", HEADER_MSG), ("builtin_interfaces/Time", TIME_MSG)]
            {
                text.push_str(&"=".repeat(80));
                text.push_str("\nMSG: ");
                text.push_str(name);
                text.push('\n');
                text.push_str(definition);
            }
        }
        text
    }
}

/// std_msgs/msg/Header (its definition, without the upstream comments).
pub const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
/// builtin_interfaces/msg/Time.
pub const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
/// std_msgs/msg/Float64.
pub const FLOAT64_MSG: &str = "float64 data\n";

/// std_msgs/msg/Float64: `/rig/tension` and `/rig/amplitude`, so any ROS tool can plot them.
#[derive(Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Float64 {
    pub data: f64,
}

impl RosMessage for Float64 {
    const PACKAGE: &'static str = "std_msgs";
    const NAME: &'static str = "Float64";
    const DEFINITION: &'static str = FLOAT64_MSG;
}

impl RosMessage for StretchCommand {
    const PACKAGE: &'static str = INTERFACE_PACKAGE;
    const NAME: &'static str = "StretchCommand";
    const DEFINITION: &'static str = include_str!("../../msg/msg/StretchCommand.msg");

    /// The current layout, else the one before `control` and `tension` (issue 17), whose commands
    /// all imposed the stretch. CDR has no field names or lengths, so the layout is told by where
    /// the bytes end: the old body ends after `rate` (8-aligned, so no tail padding), where the
    /// current one still needs `control`.
    fn decode(bytes: &[u8]) -> Result<Self, CdrError> {
        from_cdr(bytes)
            .or_else(|current| from_cdr::<LegacyStretchCommand>(bytes).map(Self::from).map_err(|_| current))
    }
}

impl RosMessage for RigState {
    const PACKAGE: &'static str = INTERFACE_PACKAGE;
    const NAME: &'static str = "RigState";
    const DEFINITION: &'static str = include_str!("../../msg/msg/RigState.msg");
}

impl RosMessage for CylinderProfile {
    const PACKAGE: &'static str = INTERFACE_PACKAGE;
    const NAME: &'static str = "CylinderProfile";
    const DEFINITION: &'static str = include_str!("../../msg/msg/CylinderProfile.msg");
}

/// `srv/Reset.srv` and `action/RunProtocol.action` of the interface package: the DDS type names
/// (`stretch_rig_msgs::srv::dds_::Reset_Request_`, `..._Response_`, and the action's
/// `RunProtocol_SendGoal_Request_` etc.) are made by ros2-client from these two names.
pub const RESET_SERVICE_TYPE: &str = "Reset";
pub const RUN_PROTOCOL_ACTION_TYPE: &str = "RunProtocol";

/// The request of `srv/Reset.srv`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ResetRequest {
    pub rig_id: String,
}

/// The response of `srv/Reset.srv`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct ResetResponse {
    pub state: RigState,
}

/// The goal of `action/RunProtocol.action`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RunProtocolGoal {
    pub protocol: String,
    pub settle_s: f64,
    pub answer_timeout_s: f64,
}

/// The result of `action/RunProtocol.action`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RunProtocolResult {
    pub commands: u32,
    pub total: u32,
    pub rejected: u32,
    pub plateau_commands: u32,
    pub plateau_tension_error: f64,
    pub solve_time: f64,
    pub wall_time: f64,
    pub recorded_in: String,
    pub stopped: String,
}

/// The feedback of `action/RunProtocol.action`.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct RunProtocolFeedback {
    pub state: RigState,
    pub command: u32,
    pub commands: u32,
}

impl ros2_client::Message for ResetRequest {}
impl ros2_client::Message for ResetResponse {}
impl ros2_client::Message for RunProtocolGoal {}
impl ros2_client::Message for RunProtocolResult {}
impl ros2_client::Message for RunProtocolFeedback {}

/// The RTPS encapsulation header of little-endian plain CDR (what ROS 2 sends and MCAP stores).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Why bytes could not be turned into a message.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR payload shorter than its 4-byte encapsulation header")]
    Short,
    #[error("unsupported CDR encapsulation {0:02x?} (only little-endian plain CDR)")]
    Encapsulation([u8; 4]),
    #[error("CDR encoding failed: {0}")]
    Codec(String),
}

/// A message as a serialized payload: encapsulation header + little-endian CDR body.
pub fn to_cdr<M: Serialize>(message: &M) -> Result<Vec<u8>, CdrError> {
    let body =
        cdr_encoding::to_vec::<_, LittleEndian>(message).map_err(|e| CdrError::Codec(e.to_string()))?;
    let mut bytes = Vec::with_capacity(CDR_LE_HEADER.len() + body.len());
    bytes.extend_from_slice(&CDR_LE_HEADER);
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// The inverse of [`to_cdr`] (the option bytes of the header are ignored, as DDS does).
pub fn from_cdr<M: DeserializeOwned>(bytes: &[u8]) -> Result<M, CdrError> {
    let header: [u8; 4] = bytes.get(..4).ok_or(CdrError::Short)?.try_into().map_err(|_| CdrError::Short)?;
    if header[..2] != CDR_LE_HEADER[..2] {
        return Err(CdrError::Encapsulation(header));
    }
    let (message, _) = cdr_encoding::from_bytes::<M, LittleEndian>(&bytes[4..])
        .map_err(|e| CdrError::Codec(e.to_string()))?;
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_command() -> StretchCommand {
        StretchCommand {
            header: Header { stamp: Time::new(12, 34), frame_id: "rig".into() },
            seq: 7,
            rig_id: "/rig/a#1".into(),
            stretch: 1.25,
            has_rate: true,
            rate: 0.5,
            control: StretchCommand::CONTROL_TENSION,
            tension: 10.25,
        }
    }

    #[test]
    fn stretch_command_cdr_layout_is_the_positional_ros2_one() {
        let bytes = to_cdr(&sample_command()).unwrap();
        let mut expected = vec![0, 1, 0, 0];
        expected.extend(12i32.to_le_bytes()); // stamp.sec
        expected.extend(34u32.to_le_bytes()); // stamp.nanosec
        expected.extend(4u32.to_le_bytes()); // frame_id length, including the NUL
        expected.extend(b"rig\0");
        expected.extend(7u64.to_le_bytes()); // seq, at offset 16 (8-aligned)
        expected.extend(9u32.to_le_bytes()); // rig_id length, including the NUL
        expected.extend(b"/rig/a#1\0");
        expected.extend([0; 3]); // padding to the 8-aligned stretch
        expected.extend(1.25f64.to_le_bytes());
        expected.push(1); // has_rate
        expected.extend([0; 7]); // padding to the 8-aligned rate
        expected.extend(0.5f64.to_le_bytes());
        expected.push(1); // control = CONTROL_TENSION
        expected.extend([0; 7]); // padding to the 8-aligned tension
        expected.extend(10.25f64.to_le_bytes());
        assert_eq!(bytes, expected);
        assert_eq!(from_cdr::<StretchCommand>(&bytes).unwrap(), sample_command());
        assert_eq!(StretchCommand::decode(&bytes).unwrap(), sample_command());
    }

    #[test]
    fn a_stretch_command_of_the_layout_before_the_control_mode_decodes_as_a_stretch_command() {
        // The old layout: the bytes end after `rate`.
        let old = &to_cdr(&sample_command()).unwrap()[..4 + 64];
        assert!(from_cdr::<StretchCommand>(old).is_err(), "too short for the current layout");
        let command = StretchCommand::decode(old).unwrap();
        assert_eq!((command.seq, command.stretch, command.rate), (7, 1.25, 0.5));
        assert_eq!(command.control, StretchCommand::CONTROL_STRETCH);
        assert!(command.tension.is_nan());
        assert_eq!(command.command(), Ok(crate::rig::protocol::Command::Stretch(1.25)));
        // Bytes neither layout reads are refused with the current layout's reason.
        assert!(matches!(StretchCommand::decode(&old[..20]), Err(CdrError::Codec(_))));
    }

    #[test]
    fn float64_is_a_bare_double() {
        assert_eq!(to_cdr(&Float64 { data: 100.0 }).unwrap(), [0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0x59, 0x40]);
    }

    #[test]
    fn every_message_round_trips() {
        let state = RigState::rejection(3, -1.0, 10.0, "theory", "bad".into());
        let back: RigState = from_cdr(&to_cdr(&state).unwrap()).unwrap();
        assert_eq!(back.error, "bad");
        assert!(back.tension.is_nan() && back.is_error());
        let profile = CylinderProfile {
            header: Header::now(),
            seq: 1,
            z: vec![0.0, 1.0],
            radius: vec![1.0, 0.9],
            stretch: vec![1.0, 1.2],
            pressure: vec![],
        };
        assert_eq!(from_cdr::<CylinderProfile>(&to_cdr(&profile).unwrap()).unwrap(), profile);
        assert!(matches!(from_cdr::<Float64>(&[0, 1]), Err(CdrError::Short)));
        assert!(matches!(
            from_cdr::<Float64>(&[0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
            Err(CdrError::Encapsulation(_))
        ));
    }

    #[test]
    fn legacy_type_names_map_to_the_renamed_package() {
        assert_eq!(
            current_type_name("stretch_rig/msg/RigState").as_deref(),
            Some("stretch_rig_msgs/msg/RigState")
        );
        assert_eq!(
            current_type_name("stretch_rig/StretchCommand").as_deref(),
            Some("stretch_rig_msgs/msg/StretchCommand")
        );
        for current in
            ["stretch_rig_msgs/msg/RigState", "std_msgs/msg/Float64", "stretch_rig/", "stretch_rig/srv/Reset"]
        {
            assert_eq!(current_type_name(current), None, "{current}");
        }
    }

    #[test]
    fn schemas_embed_the_msg_files_and_their_dependencies() {
        assert!(StretchCommand::DEFINITION.contains("float64 stretch"));
        assert!(RigState::DEFINITION.contains("uint8 PHASE_ERROR = 255"));
        let schema = CylinderProfile::schema();
        assert!(schema.contains(&format!("{}\nMSG: std_msgs/Header\n", "=".repeat(80))));
        assert!(schema.ends_with("MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"));
        assert_eq!(Float64::schema(), "float64 data\n");
        assert_eq!(RigState::type_name(), "stretch_rig_msgs/msg/RigState");
    }
}
