//! The recorder node (like `ros2 bag record`): subscribes to every rig topic and writes each
//! message, re-serialized to the CDR it arrived as, into a [`BagWriter`].
//!
//! No message is lost at the rig's rates: the subscriptions are reliable with a history of
//! [`LOSSLESS_DEPTH`] (ten times the deepest publisher's), the write path is a buffered append, and
//! [`run_recorder`] reports `ready` only once every topic has matched a publisher, so a rig
//! gated on it ([`crate::ros::rig::run_rig_gated`]) sends nothing before the recorder listens.

use std::path::PathBuf;
use std::pin::Pin;
use std::time::{SystemTime, UNIX_EPOCH};

use futures::{Stream, StreamExt};
use ros2_client::{Context, MessageInfo, Subscription};
use tokio::sync::watch;

use crate::ros::drain::{Drain, Draining};
use crate::ros::matching::until_matched;
use crate::ros::msgs::{CylinderProfile, Float64, RigState, RosMessage, StretchCommand, to_cdr};
use crate::ros::{
    COMMAND_STATE_DEPTH, LATCHED_DEPTH, LOSSLESS_DEPTH, NodeIdentity, RosError, SCALAR_DEPTH, SpinningNode,
    TOPIC_AMPLITUDE, TOPIC_PROFILE, TOPIC_STATE, TOPIC_STRETCH_COMMAND, TOPIC_TENSION, subscription,
};

use super::{BagError, BagTopic, BagWriter, FLUSH_INTERVAL, QosRecord};

/// Default node name of the recorder.
pub const DEFAULT_RECORDER_NODE: &str = "recorder";

/// The rig's topics below `identity`'s namespace, with the QoS their publishers offer, in the
/// order [`run_recorder`] writes them.
pub fn rig_topics(identity: &NodeIdentity) -> Vec<BagTopic> {
    fn topic<M: RosMessage>(identity: &NodeIdentity, name: &str, qos: QosRecord) -> BagTopic {
        BagTopic { topic: identity.topic_path(name), type_name: M::type_name(), schema: M::schema(), qos }
    }
    vec![
        topic::<StretchCommand>(identity, TOPIC_STRETCH_COMMAND, QosRecord::reliable(COMMAND_STATE_DEPTH)),
        topic::<RigState>(identity, TOPIC_STATE, QosRecord::latched(LATCHED_DEPTH)),
        topic::<CylinderProfile>(identity, TOPIC_PROFILE, QosRecord::latched(LATCHED_DEPTH)),
        topic::<Float64>(identity, TOPIC_TENSION, QosRecord::reliable(SCALAR_DEPTH)),
        topic::<Float64>(identity, TOPIC_AMPLITUDE, QosRecord::reliable(SCALAR_DEPTH)),
    ]
}

/// Why the recorder stopped short: its node (subscriptions, DDS) or its bag.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error(transparent)]
    Ros(#[from] RosError),
    /// The bag could not be written.
    #[error("recording: {0}")]
    Bag(#[from] BagError),
}

/// How the recorder stops.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderOptions {
    /// After the stop request, keep recording while messages still come (see [`Drain`]).
    pub drain: Drain,
}

/// What the recorder wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordReport {
    pub bag: PathBuf,
    /// Messages per topic.
    pub counts: Vec<(String, u64)>,
}

impl RecordReport {
    pub fn total(&self) -> u64 {
        self.counts.iter().map(|(_, n)| n).sum()
    }
}

type Item = (usize, Result<(Vec<u8>, MessageInfo), String>);

fn raw<'a, M: RosMessage>(index: usize, sub: &'a Subscription<M>) -> Pin<Box<dyn Stream<Item = Item> + 'a>> {
    Box::pin(sub.async_stream().map(move |r| {
        let bytes = r
            .map_err(|e| format!("{e:?}"))
            .and_then(|(m, info)| to_cdr(&m).map(|b| (b, info)).map_err(|e| e.to_string()));
        (index, bytes)
    }))
}

fn unix_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// Records the rig's topics (`bag` must have been created with [`rig_topics`] of the same
/// namespace, or a subset of them: only the bag's topics are subscribed to) until `shutdown` turns true, then drains and finishes the bag. `ready` turns
/// true once every topic has a matched publisher.
pub async fn run_recorder(
    context: &Context,
    identity: &NodeIdentity,
    mut bag: BagWriter,
    options: &RecorderOptions,
    ready: watch::Sender<bool>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<RecordReport, RecordError> {
    let mut node = SpinningNode::start(context, identity)?;
    // Only the topics the bag was created with (a scene may record a subset); each message is
    // written to its topic's index in the bag.
    let index = |name: &str| bag.topic_index(&identity.topic_path(name));
    let commands = index(TOPIC_STRETCH_COMMAND)
        .map(|i| {
            subscription::<StretchCommand>(&mut node.node, TOPIC_STRETCH_COMMAND, LOSSLESS_DEPTH)
                .map(|s| (i, s))
        })
        .transpose()?;
    let states = index(TOPIC_STATE)
        .map(|i| subscription::<RigState>(&mut node.node, TOPIC_STATE, LOSSLESS_DEPTH).map(|s| (i, s)))
        .transpose()?;
    let profiles = index(TOPIC_PROFILE)
        .map(|i| {
            subscription::<CylinderProfile>(&mut node.node, TOPIC_PROFILE, LOSSLESS_DEPTH).map(|s| (i, s))
        })
        .transpose()?;
    let tensions = index(TOPIC_TENSION)
        .map(|i| subscription::<Float64>(&mut node.node, TOPIC_TENSION, LOSSLESS_DEPTH).map(|s| (i, s)))
        .transpose()?;
    let amplitudes = index(TOPIC_AMPLITUDE)
        .map(|i| subscription::<Float64>(&mut node.node, TOPIC_AMPLITUDE, LOSSLESS_DEPTH).map(|s| (i, s)))
        .transpose()?;
    let outcome = async {
        let mut streams = Vec::new();
        if let Some((i, s)) = &commands {
            streams.push(raw(*i, s));
        }
        if let Some((i, s)) = &states {
            streams.push(raw(*i, s));
        }
        if let Some((i, s)) = &profiles {
            streams.push(raw(*i, s));
        }
        if let Some((i, s)) = &tensions {
            streams.push(raw(*i, s));
        }
        if let Some((i, s)) = &amplitudes {
            streams.push(raw(*i, s));
        }
        let mut merged = futures::stream::select_all(streams);
        let matched = async {
            // Every recorded topic has a publisher (in turn: all of them is what counts).
            if let Some((_, s)) = &commands {
                until_matched(|| s.wait_for_publisher(&node.node)).await;
            }
            if let Some((_, s)) = &states {
                until_matched(|| s.wait_for_publisher(&node.node)).await;
            }
            if let Some((_, s)) = &profiles {
                until_matched(|| s.wait_for_publisher(&node.node)).await;
            }
            if let Some((_, s)) = &tensions {
                until_matched(|| s.wait_for_publisher(&node.node)).await;
            }
            if let Some((_, s)) = &amplitudes {
                until_matched(|| s.wait_for_publisher(&node.node)).await;
            }
        };
        let mut matched = std::pin::pin!(matched);
        let mut is_ready = false;
        let mut ticker = tokio::time::interval(FLUSH_INTERVAL / 10);
        let mut draining = Draining::new(options.drain);
        loop {
            tokio::select! {
                _ = &mut matched, if !is_ready => {
                    is_ready = true;
                    let _ = ready.send(true);
                }
                _ = shutdown.wait_for(|stop| *stop), if !draining.is_stopping() => draining.stop(),
                _ = ticker.tick() => {
                    bag.flush_if_due()?;
                    if draining.is_done() {
                        break;
                    }
                }
                item = merged.next() => match item {
                    Some((index, Ok((bytes, info)))) => {
                        let log = unix_ns();
                        let publish = info
                            .source_timestamp()
                            .map(|t| t.to_nanos())
                            .and_then(|t| u64::try_from(t).ok())
                            .unwrap_or(log);
                        bag.write(index, log, publish, &bytes)?;
                        draining.message();
                    }
                    Some((index, Err(e))) => {
                        crate::node_log!(node.logger, Warn, "recorder: dropped an unreadable message on topic #{index}: {e}")
                    }
                    None => break,
                },
            }
        }
        let counts = bag.counts();
        Ok::<_, RecordError>(counts)
    }
    .await;
    node.stop(move || drop((commands, states, profiles, tensions, amplitudes))).await;
    let counts = outcome?;
    let dir = bag.finish()?;
    Ok(RecordReport { bag: dir, counts })
}
