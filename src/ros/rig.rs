//! The rig node: sends a protocol's commands (each imposing a stretch or a tension) and collects
//! the solver's answers.
//! Quasi-static by default: each command waits for the `RigState` answering it.
//!
//! Every command carries the rig's identity for this run ([`rig_id`]), and the rig accepts a
//! state only when it echoes that identity and a seq in flight: a second rig on the same solver
//! (which gets a cylinder of its own) never mixes into this one's answers.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::{Context, Publisher};
use tokio::sync::watch;

use super::drain::Drain;
use super::matching::until_matched;
use super::msgs::{RigState, StretchCommand};
use super::{
    COMMAND_STATE_DEPTH, NodeIdentity, RosError, SpinningNode, TOPIC_STATE, TOPIC_STRETCH_COMMAND, publisher,
    subscription,
};
use crate::rig::options::RigOptions;
use crate::rig::params::Declared;
use crate::rig::protocol::Command;

/// The `rig_id` of one rig run: `<namespace>/<node name>#<16 hex digits>`, the digits random
/// per call (so two runs of one rig name, or a restarted rig, are told apart too).
pub fn rig_id(identity: &NodeIdentity) -> String {
    use std::hash::{BuildHasher, Hasher};
    // RandomState is seeded from the OS per process and advanced per instance; mixing in the
    // pid and the time keeps ids of concurrent processes apart even if seeds were to repeat.
    let mut hasher = std::collections::hash_map::RandomState::new().build_hasher();
    hasher.write_u32(std::process::id());
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    hasher.write_u128(nanos.as_nanos());
    format!("{}#{:016x}", identity.topic_path(&identity.name), hasher.finish())
}

/// One answered command.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// What the rig imposed: a stretch or a tension.
    pub commanded: Command,
    pub state: RigState,
    /// Command sent -> state received, on the rig's clock.
    pub round_trip: Duration,
}

/// Runs `commands` through the solver; `on_answer` sees each answer as it arrives. Stops with
/// [`RosError::Interrupted`] when `shutdown` becomes true.
pub async fn run_rig(
    context: &Context,
    identity: &NodeIdentity,
    commands: &[Command],
    options: &RigOptions,
    shutdown: watch::Receiver<bool>,
    on_answer: impl FnMut(&Answer),
) -> Result<Vec<Answer>, RosError> {
    run_rig_gated(context, identity, commands, options, shutdown, None, on_answer).await
}

/// [`run_rig`] that, once the solver is matched, also waits (up to the discovery timeout) for
/// `gate` to turn true before the first command: e.g. a recorder's "every topic matched".
pub async fn run_rig_gated(
    context: &Context,
    identity: &NodeIdentity,
    commands: &[Command],
    options: &RigOptions,
    shutdown: watch::Receiver<bool>,
    gate: Option<watch::Receiver<bool>>,
    on_answer: impl FnMut(&Answer),
) -> Result<Vec<Answer>, RosError> {
    run_rig_with(context, identity, commands, options, &Vec::new(), shutdown, gate, on_answer).await
}

/// [`run_rig_gated`] whose node declares and serves `parameters` (none: no parameter services);
/// the rig's are all read-only while it runs (see [`crate::rig::params`]).
#[allow(clippy::too_many_arguments)]
pub async fn run_rig_with(
    context: &Context,
    identity: &NodeIdentity,
    commands: &[Command],
    options: &RigOptions,
    parameters: &Declared,
    mut shutdown: watch::Receiver<bool>,
    gate: Option<watch::Receiver<bool>>,
    on_answer: impl FnMut(&Answer),
) -> Result<Vec<Answer>, RosError> {
    let rig = RigNode::start(context, identity, parameters)?;
    let recorded = gate.is_some();
    let outcome = async {
        rig.connect(options, options.settle, commands.len(), &mut shutdown, gate).await?;
        let rig_id = rig_id(identity);
        rig.run(&rig_id, commands, options, &mut shutdown, None, on_answer).await.map(|(answers, _)| answers)
    }
    .await;
    if recorded && outcome.is_ok() {
        // A command the recorder's reader lost (a loaded loopback drops datagrams) is repaired
        // at the writer's next heartbeat, but only while the writer lives: it is kept for one
        // repair round, the recorder's drain idle. (Without this a bag once held 18 of a theory
        // run's 21 commands: the whole run took milliseconds, and its writer went with it.)
        tokio::time::sleep(Drain::default().idle).await;
    }
    rig.stop().await;
    outcome
}

/// The rig's node and its two endpoints: commands out, states in. One conversation with the
/// solver at a time ([`run`](Self::run)); the action server runs one per goal on the same node.
pub struct RigNode {
    pub node: SpinningNode,
    commands: Publisher<StretchCommand>,
    states: ros2_client::Subscription<RigState>,
    identity: NodeIdentity,
    domain_id: u16,
    /// The settle has been waited once (see [`connect`](Self::connect)).
    settled: std::cell::Cell<bool>,
}

/// How a [`RigNode::run`] ended without an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// Every command was answered.
    Completed,
    /// `cancel` turned true: stopped after the command in flight.
    Canceled,
}

impl RigNode {
    /// The node with `parameters` (none: no parameter services) and its command and state
    /// endpoints.
    pub fn start(
        context: &Context,
        identity: &NodeIdentity,
        parameters: &Declared,
    ) -> Result<Self, RosError> {
        let mut node = if parameters.is_empty() {
            SpinningNode::start(context, identity)?
        } else {
            let (options, runtime) = super::params::node_options(parameters);
            let mut node = SpinningNode::start_with(context, identity, options)?;
            runtime.serve(context, &mut node.node)?;
            node
        };
        let commands: Publisher<StretchCommand> =
            publisher(&mut node.node, TOPIC_STRETCH_COMMAND, COMMAND_STATE_DEPTH)?;
        let states = subscription::<RigState>(&mut node.node, TOPIC_STATE, COMMAND_STATE_DEPTH)?;
        Ok(Self {
            node,
            commands,
            states,
            identity: identity.clone(),
            domain_id: context.domain_id(),
            settled: std::cell::Cell::new(false),
        })
    }

    pub fn identity(&self) -> &NodeIdentity {
        &self.identity
    }

    /// Whether a [`connect`](Self::connect) has waited its settle (the solver is matched since).
    pub fn settled(&self) -> bool {
        self.settled.get()
    }

    /// Waits for the solver (both directions matched, up to the discovery timeout), then for
    /// `gate` (a recorder's "every topic matched", and both subscribers of the commands), then
    /// `settle`. `total` is the commands of the run, for the error of an interruption.
    pub async fn connect(
        &self,
        options: &RigOptions,
        settle: Duration,
        total: usize,
        shutdown: &mut watch::Receiver<bool>,
        gate: Option<watch::Receiver<bool>>,
    ) -> Result<(), RosError> {
        let (commands, states, node) = (&self.commands, &self.states, &self.node.node);
        let matched = async {
            until_matched(|| commands.wait_for_subscription(node)).await;
            until_matched(|| states.wait_for_publisher(node)).await;
        };
        let discovered = async {
            if options.discovery_timeout.is_zero() {
                // No wait: only a solver matched already counts. (A zero tokio timeout races the
                // match: its timer fires only when the runtime next turns its timer wheel.)
                futures::FutureExt::now_or_never(matched).is_some()
            } else {
                tokio::time::timeout(options.discovery_timeout, matched).await.is_ok()
            }
        };
        tokio::select! {
            _ = shutdown.wait_for(|stop| *stop) => {
                return Err(RosError::Interrupted { answered: 0, total });
            }
            found = discovered => if !found {
                return Err(RosError::NoSolver {
                    topic: self.identity.topic_path(TOPIC_STRETCH_COMMAND),
                    seconds: options.discovery_timeout.as_secs_f64(),
                    domain_id: self.domain_id,
                });
            },
        }
        if let Some(mut gate) = gate {
            let opened = tokio::time::timeout(options.discovery_timeout, gate.wait_for(|open| *open)).await;
            if !matches!(opened, Ok(Ok(_))) {
                return Err(RosError::RecorderNotReady { seconds: options.discovery_timeout.as_secs_f64() });
            }
            // The recorder's readers seeing our writer is not our writer seeing them (RustDDS
            // matches the two ends at different times): commands published before the writer
            // has matched the recorder's reader never reach the bag. Wait for both subscribers.
            let both_matched = async {
                while commands.get_subscription_count(node) < 2 {
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            };
            if tokio::time::timeout(options.discovery_timeout, both_matched).await.is_err() {
                return Err(RosError::RecorderNotReady { seconds: options.discovery_timeout.as_secs_f64() });
            }
        }
        tokio::time::sleep(settle).await;
        self.settled.set(true);
        Ok(())
    }

    /// Runs `commands` through the solver as rig `rig_id` (at most `options.window` commands in
    /// flight); `on_answer` sees each answer as it arrives. Stops with
    /// [`RosError::Interrupted`] when `shutdown` turns true, and after the commands in flight
    /// ([`RunEnd::Canceled`]) when `cancel` does.
    pub async fn run(
        &self,
        rig_id: &str,
        commands: &[Command],
        options: &RigOptions,
        shutdown: &mut watch::Receiver<bool>,
        cancel: Option<&watch::Receiver<bool>>,
        mut on_answer: impl FnMut(&Answer),
    ) -> Result<(Vec<Answer>, RunEnd), RosError> {
        let window = options.window.clamp(1, COMMAND_STATE_DEPTH);
        let mut stream = Box::pin(self.states.async_stream());
        let mut answers = Vec::with_capacity(commands.len());
        let mut in_flight: HashMap<u64, (Command, Instant)> = HashMap::with_capacity(window);
        let mut next = 0usize;
        let mut canceled = false;
        while answers.len() < commands.len() {
            canceled = canceled || cancel.as_ref().is_some_and(|c| *c.borrow());
            while !canceled && in_flight.len() < window && next < commands.len() {
                let seq = next as u64 + 1;
                let command = commands[next];
                let sent = Instant::now();
                self.commands
                    .async_publish(StretchCommand::imposing(seq, command).from_rig(rig_id))
                    .await
                    .map_err(|e| RosError::dds("publishing a stretch command", e))?;
                in_flight.insert(seq, (command, sent));
                next += 1;
            }
            let oldest = in_flight
                .iter()
                .min_by_key(|(seq, _)| **seq)
                .map(|(&seq, &(command, sent))| (seq, command, sent));
            let Some((oldest_seq, oldest_command, oldest_sent)) = oldest else { break };
            let deadline = tokio::time::Instant::from_std(oldest_sent + options.answer_timeout);
            let item = tokio::select! {
                _ = shutdown.wait_for(|stop| *stop) => {
                    return Err(RosError::Interrupted { answered: answers.len(), total: commands.len() });
                }
                _ = tokio::time::sleep_until(deadline) => {
                    return Err(RosError::AnswerTimeout {
                        seq: oldest_seq,
                        command: oldest_command,
                        seconds: options.answer_timeout.as_secs_f64(),
                    });
                }
                item = stream.next() => item,
            };
            let received = Instant::now();
            match item {
                Some(Ok((state, _info))) => {
                    // States for other rigs' (or earlier runs') commands are not ours.
                    if state.rig_id != rig_id {
                        continue;
                    }
                    if let Some((commanded, sent)) = in_flight.remove(&state.seq) {
                        let answer = Answer { commanded, state, round_trip: received - sent };
                        on_answer(&answer);
                        answers.push(answer);
                    }
                }
                Some(Err(e)) => {
                    crate::node_log!(self.node.logger, Warn, "rig: dropped an unreadable state: {e:?}")
                }
                None => return Err(RosError::dds("reading states", "the subscription stream ended")),
            }
        }
        let end = if answers.len() < commands.len() { RunEnd::Canceled } else { RunEnd::Completed };
        Ok((answers, end))
    }

    /// The clean shutdown of [`SpinningNode::stop`], endpoints first.
    pub async fn stop(self) {
        let Self { node, commands, states, .. } = self;
        node.stop(move || drop((commands, states))).await;
    }
}
