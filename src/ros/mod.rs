//! The ROS 2 graph of the rig (on ros2-client / RustDDS): a rig node that runs a stretch
//! protocol and a solver node that answers each command with one quasi-static step of a
//! [`RigModel`](crate::physics::model::RigModel). The physics knows nothing of this module.
//!
//! Topics (relative to the nodes' namespace, `/rig` by default), all reliable:
//!
//! | topic             | type                              | direction      | QoS                          |
//! |-------------------|-----------------------------------|----------------|------------------------------|
//! | `stretch_command` | `stretch_rig_msgs/StretchCommand` | rig -> solver  | volatile, KeepLast(1000)     |
//! | `state`           | `stretch_rig_msgs/RigState`       | solver -> rig  | transient-local, KeepLast(1) |
//! | `profile`         | `stretch_rig_msgs/CylinderProfile`| solver ->      | transient-local, KeepLast(1) |
//! | `tension`         | `std_msgs/Float64`                | solver ->      | volatile, KeepLast(100)      |
//! | `amplitude`       | `std_msgs/Float64`                | solver ->      | volatile, KeepLast(100)      |
//!
//! Services and actions below the node (`~/name`): the solver's `reset`
//! (`stretch_rig_msgs/srv/Reset`), the rig's `run_protocol` (`stretch_rig_msgs/action/RunProtocol`,
//! served by [`protocol_action`] when the rig runs without a protocol).

pub mod context;
pub mod drain;
pub mod matching;
pub mod msgs;
pub mod params;
pub mod protocol_action;
pub mod rig;
pub mod rosout;
pub mod solver;
pub mod type_hash;

use std::fmt::Debug;
use std::time::Duration;

use ros2_client::Context;
use ros2_client::names::NameError;
use ros2_client::{
    MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription,
    qos::{Durability, History, WhenFull},
};

pub use context::{ParticipantOptions, make_context};
use msgs::RosMessage;

/// The ROS 2 distribution the nodes speak (ros2-client's cargo feature, `kilted` in
/// Cargo.toml: the one place it is chosen), written into the bags' metadata; the interop tests
/// run the same distribution's rclpy.
pub const ROS_DISTRO: &str = ros2_client::distributions::COMPILED_ROS_DISTRO.as_str();

/// Default namespace of both nodes (so the topics are `/rig/...`).
pub const DEFAULT_NAMESPACE: &str = "/rig";
pub const DEFAULT_RIG_NODE: &str = "rig";
pub const DEFAULT_SOLVER_NODE: &str = "solver";

pub const TOPIC_STRETCH_COMMAND: &str = "stretch_command";
pub const TOPIC_STATE: &str = "state";
pub const TOPIC_PROFILE: &str = "profile";
pub const TOPIC_TENSION: &str = "tension";
pub const TOPIC_AMPLITUDE: &str = "amplitude";

/// The solver's reset service and the rig's protocol action, below their nodes.
pub const RESET_SERVICE: &str = "reset";
pub const RUN_PROTOCOL_ACTION: &str = "run_protocol";

/// History depth of commands (the rig's writer) and of the readers of states: the quasi-static
/// rig has one command in flight, but the benchmark and scripted peers send bursts, and a
/// reader's history bounds the burst it can hold before it takes the samples.
pub const COMMAND_STATE_DEPTH: usize = 1000;
/// Depth of the plotting topics (`tension`, `amplitude`): a slow plotter may lose old values.
pub const SCALAR_DEPTH: usize = 100;
/// Depth of the transient-local writers of `state` and `profile`: a late subscriber gets the
/// latest sample. RustDDS's reliable writers keep every sample a matched reader has not yet
/// acknowledged whatever the depth (the depth is what stays once all are acknowledged), so a
/// burst of states still reaches every matched reader.
pub const LATCHED_DEPTH: usize = 1;
/// Depth of the readers that must take every message of every topic (the recorder, the Rerun
/// bridge) and of the player's writers: ten times the deepest publisher's.
pub const LOSSLESS_DEPTH: usize = 10 * COMMAND_STATE_DEPTH;

/// Why a node could not run. The first four kinds are the user's to fix
/// ([`RosError::is_usage`]): a name or an environment variable that ROS 2 does not accept.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    #[error(
        "invalid node name '{name}' in namespace '{namespace}': {source} (the namespace starts \
         with '/', the name is letters, digits and single underscores)"
    )]
    NodeName { namespace: String, name: String, source: NameError },
    #[error("bad topic name '{name}': {source}")]
    TopicName { name: String, source: NameError },
    #[error("ROS_DOMAIN_ID must be an integer from 0 to {max}, got '{value}'", max = context::MAX_DOMAIN_ID)]
    DomainId { value: String },
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE={value} is not supported (use LOCALHOST, SUBNET or SYSTEM_DEFAULT)"
    )]
    DiscoveryRange { value: String },
    #[error("{what}: {detail}")]
    Dds { what: String, detail: String },
    #[error(
        "no solver on {topic} within {seconds} s (domain {domain_id}); start `stretch-rig solver` \
         with the same ROS_DOMAIN_ID, namespace and discovery range"
    )]
    NoSolver { topic: String, seconds: f64, domain_id: u16 },
    #[error(
        "the solver did not answer command seq {seq} ({command}) within {} s",
        crate::numfmt::Short(*seconds)
    )]
    AnswerTimeout { seq: u64, command: crate::rig::protocol::Command, seconds: f64 },
    #[error("interrupted after {answered} of {total} commands")]
    Interrupted { answered: usize, total: usize },
    #[error("the async runtime failed: {0}")]
    Runtime(#[source] std::io::Error),
    #[error("the recorder did not match every rig topic within {seconds} s; nothing was sent")]
    RecorderNotReady { seconds: f64 },
}

impl RosError {
    /// Whether the failure is the user's input to fix (a name or the environment).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            Self::NodeName { .. }
                | Self::TopicName { .. }
                | Self::DomainId { .. }
                | Self::DiscoveryRange { .. }
        )
    }

    pub fn dds(what: &str, error: impl Debug) -> Self {
        Self::Dds { what: what.to_owned(), detail: format!("{error:?}") }
    }
}

/// A node's name and namespace (ROS rules: namespace `/a/b`, name `[A-Za-z_][A-Za-z0-9_]*`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    pub namespace: String,
    pub name: String,
}

impl NodeIdentity {
    pub fn new(namespace: &str, name: &str) -> Self {
        Self { namespace: namespace.to_owned(), name: name.to_owned() }
    }

    pub fn node_name(&self) -> Result<NodeName, RosError> {
        NodeName::new(&self.namespace, &self.name).map_err(|source| RosError::NodeName {
            namespace: self.namespace.clone(),
            name: self.name.clone(),
            source,
        })
    }

    /// The absolute name of a topic relative to this node's namespace.
    pub fn topic_path(&self, topic: &str) -> String {
        if self.namespace == "/" { format!("/{topic}") } else { format!("{}/{topic}", self.namespace) }
    }
}

/// Reliable, volatile, KeepLast(depth): the commands, the scalar topics and every reader of ours
/// (a volatile reader matches volatile and transient-local writers); writers block up to 1 s
/// when the reader lags instead of dropping a command.
pub fn reliable_qos(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(Duration::from_secs(1)))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// The QoS of our services and of the action's services: rclpy's and rclcpp's service default
/// (reliable, volatile, KeepLast 10).
pub fn service_qos() -> QosProfile {
    reliable_qos(SERVICE_DEPTH)
}

/// History depth of service requests and replies (ROS 2's service default).
pub const SERVICE_DEPTH: usize = 10;

/// `NAME` below the node (`<namespace>/<node>/NAME`, as ROS 2's `~/NAME`): where a node's own
/// services and actions live, like its parameter services.
pub fn private_name(identity: &NodeIdentity, name: &str) -> Result<Name, RosError> {
    let node_path = identity.topic_path(&identity.name);
    Name::new(&node_path, name)
        .map_err(|source| RosError::TopicName { name: format!("{node_path}/{name}"), source })
}

/// Reliable, **transient-local**, KeepLast(1): what a late joiner needs of `state` and `profile`
/// (the latest sample). Offered transient-local, so volatile readers (the ROS default) and
/// transient-local ones both match.
pub fn latched_qos() -> QosProfile {
    reliable_qos(LATCHED_DEPTH).durability(Durability::TransientLocal)
}

/// A [`latched_qos`] publisher of `M` on the topic `name`.
pub fn latched_publisher<M: RosMessage>(node: &mut Node, name: &str) -> Result<Publisher<M>, RosError> {
    let qos = latched_qos();
    let topic = topic::<M>(node, name, &qos)?;
    node.create_publisher(&topic, Some(qos)).map_err(|e| RosError::dds("creating a publisher", e))
}

/// A node that logs to `/rosout` (see [`rosout`]), with `options`' parameters.
pub fn create_node(
    context: &Context,
    identity: &NodeIdentity,
    options: NodeOptions,
) -> Result<Node, RosError> {
    context
        .new_node(identity.node_name()?, options.enable_rosout(true))
        .map_err(|e| RosError::dds("creating the node", e))
}

fn topic<M: RosMessage>(
    node: &mut Node,
    name: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
    let name = Name::new("", name).map_err(|source| RosError::TopicName { name: name.to_owned(), source })?;
    node.create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
        .map_err(|e| RosError::dds("creating a topic", e))
}

/// A reliable publisher of `M` on the topic `name` (relative to the node's namespace).
pub fn publisher<M: RosMessage>(node: &mut Node, name: &str, depth: usize) -> Result<Publisher<M>, RosError> {
    let qos = reliable_qos(depth);
    let topic = topic::<M>(node, name, &qos)?;
    node.create_publisher(&topic, Some(qos)).map_err(|e| RosError::dds("creating a publisher", e))
}

/// A reliable subscription to `M` on the topic `name` (relative to the node's namespace).
pub fn subscription<M: RosMessage>(
    node: &mut Node,
    name: &str,
    depth: usize,
) -> Result<Subscription<M>, RosError> {
    let qos = reliable_qos(depth);
    let topic = topic::<M>(node, name, &qos)?;
    node.create_subscription(&topic, Some(qos)).map_err(|e| RosError::dds("creating a subscription", e))
}

/// A node with its spinner running on the current tokio runtime. The spinner keeps the
/// match counts that `wait_for_subscription` and friends read, so it starts with the node.
pub struct SpinningNode {
    pub node: Node,
    /// The node's log lines (stderr and `/rosout`).
    pub logger: rosout::NodeLogger,
    spinner: tokio::task::JoinHandle<()>,
}

impl SpinningNode {
    /// A node without parameters of its own (no parameter services: each is two more DDS
    /// endpoints to discover, and there is nothing to serve).
    pub fn start(context: &Context, identity: &NodeIdentity) -> Result<Self, RosError> {
        Self::start_with(context, identity, NodeOptions::new().start_parameter_services(false))
    }

    /// A node with `options` (e.g. declared parameters and their services).
    pub fn start_with(
        context: &Context,
        identity: &NodeIdentity,
        options: NodeOptions,
    ) -> Result<Self, RosError> {
        let mut node = create_node(context, identity, options)?;
        let logger = rosout::NodeLogger::new(&node);
        let spinner = node.spinner().map_err(|e| RosError::dds("starting the spinner", e))?;
        let spinner_logger = logger.clone();
        let spinner = tokio::spawn(async move {
            if let Err(e) = spinner.spin().await {
                crate::node_log!(spinner_logger, Error, "ros: the spinner failed: {e:?}");
            }
        });
        Ok(Self { node, logger, spinner })
    }

    /// The clean shutdown: drop the node's publishers and subscriptions (`drop_entities`), then
    /// the node (which tells its spinner to stop: once, so ros2-client logs no "cannot notify"
    /// error, as it does when `stop_spinner` came first), then wait for the spinner. The caller
    /// drops the context after this; in that order peers are told the node left.
    pub async fn stop(self, drop_entities: impl FnOnce()) {
        let name = self.logger.name().to_owned();
        drop_entities();
        drop(self.node);
        if tokio::time::timeout(Duration::from_secs(5), self.spinner).await.is_err() {
            log::warn!("ros: the spinner of {name} did not stop within 5 s");
        }
    }
}

/// Resolves on SIGINT (Ctrl-C) or SIGTERM, so a node can shut down cleanly: a killed
/// participant is not seen as gone by its peers until their lease runs out.
pub async fn termination_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    match (signal(SignalKind::interrupt()), signal(SignalKind::terminate())) {
        (Ok(mut interrupt), Ok(mut terminate)) => {
            tokio::select! {
                _ = interrupt.recv() => {}
                _ = terminate.recv() => {}
            }
        }
        _ => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// The runtime the nodes run on. Current-thread: RustDDS does its I/O on its own threads, and
/// one executor thread keeps the command -> state path free of cross-thread task hand-offs.
pub fn runtime() -> Result<tokio::runtime::Runtime, RosError> {
    tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(RosError::Runtime)
}
