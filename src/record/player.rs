//! The player (like `ros2 bag play`): republishes a bag's messages on their recorded topics,
//! with the recorded timing scaled by a rate, or as fast as the graph takes them.

use std::time::Duration;

use ros2_client::names::NameError;
use ros2_client::{Context, MessageTypeName, Name, Publisher, QosProfile};
use tokio::sync::watch;

use crate::ros::matching::until_matched;
use crate::ros::msgs::{CylinderProfile, Float64, RigState, RosMessage, StretchCommand};
use crate::ros::{LOSSLESS_DEPTH, NodeIdentity, RosError, SpinningNode, latched_qos, reliable_qos};

use super::BagContents;

/// Default node name of the player.
pub const DEFAULT_PLAYER_NODE: &str = "player";

/// The slowest and fastest replay rates: a recording of a day stretched by `1 / MIN_RATE` still
/// converts to a `Duration` (about 2.7e7 years), and beyond `MAX_RATE` the timing is "as fast as
/// possible" anyway (`--fast`).
pub const MIN_RATE: f64 = 1e-3;
pub const MAX_RATE: f64 = 1e6;

/// Checks a replay rate against [`MIN_RATE`] and [`MAX_RATE`], naming the limits.
pub fn check_rate(rate: f64) -> Result<f64, RateError> {
    if (MIN_RATE..=MAX_RATE).contains(&rate) { Ok(rate) } else { Err(RateError { value: rate }) }
}

/// A replay rate outside `[MIN_RATE, MAX_RATE]` (or not a number).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error(
    "--rate must be a number from {} to {} (times the recorded speed; --fast for as fast as possible), got {}",
    crate::numfmt::Short(MIN_RATE),
    crate::numfmt::Short(MAX_RATE),
    crate::numfmt::Short(*value)
)]
pub struct RateError {
    pub value: f64,
}

/// Why a bag could not be replayed.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    #[error(transparent)]
    Ros(#[from] RosError),
    #[error(transparent)]
    Rate(#[from] RateError),
    /// A recorded topic name ROS 2 does not accept (a damaged or foreign bag).
    #[error("the bag's topic '{topic}' is not a ROS name: {source}")]
    TopicName { topic: String, source: NameError },
    #[error("cannot replay {topic}: its type {type_name} is not one this build knows")]
    UnknownType { topic: String, type_name: String },
}

impl PlayError {
    /// Whether the failure is the user's input to fix (a rate, a bag that cannot be replayed,
    /// a node name or the environment).
    pub fn is_usage(&self) -> bool {
        match self {
            Self::Ros(e) => e.is_usage(),
            Self::Rate(_) | Self::TopicName { .. } | Self::UnknownType { .. } => true,
        }
    }
}

/// How to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct PlayOptions {
    /// Recorded time runs this many times faster; `None` publishes as fast as possible.
    pub rate: Option<f64>,
    /// How long to wait for every topic to have a subscriber before playing anyway.
    pub wait_for_subscribers: Duration,
    /// Extra wait after the matches (the RustDDS late-joiner effect, as in the rig).
    pub settle: Duration,
}

impl Default for PlayOptions {
    fn default() -> Self {
        Self {
            rate: Some(1.0),
            wait_for_subscribers: Duration::from_secs(5),
            settle: Duration::from_millis(500),
        }
    }
}

/// What the player did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlayReport {
    pub published: u64,
    /// Topics that had a subscriber when playing started.
    pub matched_topics: usize,
    pub topics: usize,
}

enum AnyPublisher {
    Command(Publisher<StretchCommand>),
    State(Publisher<RigState>),
    Profile(Publisher<CylinderProfile>),
    Scalar(Publisher<Float64>),
}

impl AnyPublisher {
    async fn publish(&self, data: &[u8]) -> Result<(), String> {
        async fn one<M: RosMessage + std::fmt::Debug>(p: &Publisher<M>, data: &[u8]) -> Result<(), String> {
            let message = M::decode(data).map_err(|e| e.to_string())?;
            p.async_publish(message).await.map_err(|e| format!("{e:?}"))
        }
        match self {
            Self::Command(p) => one(p, data).await,
            Self::State(p) => one(p, data).await,
            Self::Profile(p) => one(p, data).await,
            Self::Scalar(p) => one(p, data).await,
        }
    }

    async fn matched(&self, node: &ros2_client::Node) {
        match self {
            Self::Command(p) => until_matched(|| p.wait_for_subscription(node)).await,
            Self::State(p) => until_matched(|| p.wait_for_subscription(node)).await,
            Self::Profile(p) => until_matched(|| p.wait_for_subscription(node)).await,
            Self::Scalar(p) => until_matched(|| p.wait_for_subscription(node)).await,
        }
    }

    fn has_subscriber(&self, node: &ros2_client::Node) -> bool {
        let n = match self {
            Self::Command(p) => p.get_subscription_count(node),
            Self::State(p) => p.get_subscription_count(node),
            Self::Profile(p) => p.get_subscription_count(node),
            Self::Scalar(p) => p.get_subscription_count(node),
        };
        n > 0
    }
}

fn make_publisher(
    node: &mut ros2_client::Node,
    topic: &str,
    type_name: &str,
) -> Result<AnyPublisher, PlayError> {
    fn typed<M: RosMessage>(
        node: &mut ros2_client::Node,
        name: &Name,
        qos: &QosProfile,
    ) -> Result<Publisher<M>, RosError> {
        let topic = node
            .create_topic(name, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
            .map_err(|e| RosError::dds("creating a topic", e))?;
        node.create_publisher(&topic, Some(qos.clone())).map_err(|e| RosError::dds("creating a publisher", e))
    }
    let name =
        Name::parse(topic).map_err(|source| PlayError::TopicName { topic: topic.to_owned(), source })?;
    let qos = reliable_qos(LOSSLESS_DEPTH);
    // States and profiles as the solver offers them: a late subscriber gets the latest.
    let latched = latched_qos();
    Ok(if type_name == StretchCommand::type_name() {
        AnyPublisher::Command(typed(node, &name, &qos)?)
    } else if type_name == RigState::type_name() {
        AnyPublisher::State(typed(node, &name, &latched)?)
    } else if type_name == CylinderProfile::type_name() {
        AnyPublisher::Profile(typed(node, &name, &latched)?)
    } else if type_name == Float64::type_name() {
        AnyPublisher::Scalar(typed(node, &name, &qos)?)
    } else {
        return Err(PlayError::UnknownType { topic: topic.to_owned(), type_name: type_name.to_owned() });
    })
}

/// Republishes `bag` (in log-time order) until done or `shutdown` turns true; `on_published`
/// is called after each message (a progress bar).
pub async fn play(
    context: &Context,
    identity: &NodeIdentity,
    bag: &BagContents,
    options: &PlayOptions,
    mut shutdown: watch::Receiver<bool>,
    mut on_published: impl FnMut(),
) -> Result<PlayReport, PlayError> {
    if let Some(rate) = options.rate {
        check_rate(rate)?;
    }
    let mut node = SpinningNode::start(context, identity)?;
    let mut publishers: Vec<(String, AnyPublisher)> = Vec::new();
    let mut failure = None;
    for topic in &bag.info.topics {
        match make_publisher(&mut node.node, &topic.topic, &topic.type_name) {
            Ok(p) => publishers.push((topic.topic.clone(), p)),
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    let outcome = async {
        if let Some(e) = failure {
            return Err(e);
        }
        let all_matched = futures::future::join_all(publishers.iter().map(|(_, p)| p.matched(&node.node)));
        tokio::select! {
            _ = shutdown.wait_for(|s| *s) => return Err(RosError::Interrupted { answered: 0, total: bag.messages.len() }.into()),
            _ = tokio::time::timeout(options.wait_for_subscribers, all_matched) => {}
        }
        let matched_topics = publishers.iter().filter(|(_, p)| p.has_subscriber(&node.node)).count();
        tokio::time::sleep(options.settle).await;
        let mut order: Vec<usize> = (0..bag.messages.len()).collect();
        order.sort_by_key(|&i| bag.messages[i].log_time);
        let first = order.first().map(|&i| bag.messages[i].log_time).unwrap_or(0);
        let start = tokio::time::Instant::now();
        let mut published = 0u64;
        for i in order {
            let message = &bag.messages[i];
            if let Some(rate) = options.rate {
                // Saturating: within the rate limits any real bag's offsets fit a Duration.
                let offset =
                    Duration::try_from_secs_f64((message.log_time - first) as f64 * 1e-9 / rate).unwrap_or(Duration::MAX);
                let deadline = start.checked_add(offset);
                tokio::select! {
                    _ = shutdown.wait_for(|s| *s) => break,
                    _ = async {
                        match deadline {
                            Some(deadline) => tokio::time::sleep_until(deadline).await,
                            None => std::future::pending().await,
                        }
                    } => {}
                }
            } else if *shutdown.borrow() {
                break;
            }
            let Some((_, publisher)) = publishers.iter().find(|(t, _)| *t == message.topic) else { continue };
            publisher
                .publish(&message.data)
                .await
                .map_err(|e| RosError::dds(&format!("republishing on {}", message.topic), e))?;
            published += 1;
            on_published();
        }
        Ok(PlayReport { published, matched_topics, topics: publishers.len() })
    }
    .await;
    // Reliable writers keep unacknowledged samples; give readers a moment to take the tail.
    tokio::time::sleep(Duration::from_millis(300)).await;
    node.stop(move || drop(publishers)).await;
    outcome
}
