//! The solver node: answers each `StretchCommand` on `stretch_command` with
//! [`SolverCore::answer`] (which reads its `control` and calls [`SolverCore::answer_control`] with
//! the stretch or the tension it imposes; an unknown control is refused by name) and publishes the `RigState` on `state` (plus `tension`, `amplitude`
//! and, for models that resolve the shape, `profile`). The command handling itself is the
//! transport-free [`crate::rig::core`]; this module is the DDS adapter around it.

use futures::StreamExt;
use ros2_client::service::{Server, ServiceMapping};
use ros2_client::{Context, Publisher, ServiceTypeName};
use tokio::sync::watch;

use crate::node_log;
use crate::rig::core::{ExpectedReaders, READER_WAIT, SolverCore};
use crate::rig::params::{Declared, MAX_JUMP_RATIO, ParamValue};

use super::matching::until_matched;
use super::msgs::{
    CylinderProfile, Float64, INTERFACE_PACKAGE, RESET_SERVICE_TYPE, ResetRequest, ResetResponse, RigState,
    StretchCommand,
};
use super::params;
use super::{
    COMMAND_STATE_DEPTH, NodeIdentity, RESET_SERVICE, RosError, SCALAR_DEPTH, SpinningNode, TOPIC_AMPLITUDE,
    TOPIC_PROFILE, TOPIC_STATE, TOPIC_STRETCH_COMMAND, TOPIC_TENSION, latched_publisher, private_name,
    publisher, service_qos, subscription,
};

/// What a solver node did before it stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolverReport {
    pub answered: u64,
    pub rejected: u64,
}

/// Runs the solver node on `context` until `shutdown` becomes true (or its sender is dropped).
pub async fn run_solver(
    context: &Context,
    identity: &NodeIdentity,
    core: SolverCore,
    shutdown: watch::Receiver<bool>,
) -> Result<SolverReport, RosError> {
    run_solver_with(context, identity, core, &Vec::new(), shutdown, None).await
}

/// The longest a stopped solver keeps its writers for [`run_solver_lingering`]'s `release`.
pub const LINGER_MAX: std::time::Duration = std::time::Duration::from_secs(8);

/// [`run_solver`] that, once shut down, keeps its writers (and so their histories) until
/// `release` becomes true (or its sender is dropped; at most [`LINGER_MAX`]): a reliable writer
/// repairs a lost sample only while it exists, so an in-process recorder that is still draining
/// would otherwise lose a last answer whose first transmission was dropped.
pub async fn run_solver_lingering(
    context: &Context,
    identity: &NodeIdentity,
    core: SolverCore,
    shutdown: watch::Receiver<bool>,
    release: Option<watch::Receiver<bool>>,
) -> Result<SolverReport, RosError> {
    run_solver_with(context, identity, core, &Vec::new(), shutdown, release).await
}

/// [`run_solver_lingering`] whose node declares and serves `parameters` (none: no parameter
/// services); a `max_jump_ratio` set on the running node applies from the next command on, the
/// others are refused with their reason (see [`crate::rig::params`]).
pub async fn run_solver_with(
    context: &Context,
    identity: &NodeIdentity,
    mut core: SolverCore,
    parameters: &Declared,
    mut shutdown: watch::Receiver<bool>,
    release: Option<watch::Receiver<bool>>,
) -> Result<SolverReport, RosError> {
    let (mut node, changes) = if parameters.is_empty() {
        (SpinningNode::start(context, identity)?, None)
    } else {
        let (options, runtime) = params::node_options(parameters);
        let mut node = SpinningNode::start_with(context, identity, options)?;
        runtime.serve(context, &mut node.node)?;
        (node, Some(runtime.changes))
    };
    let commands =
        subscription::<StretchCommand>(&mut node.node, TOPIC_STRETCH_COMMAND, COMMAND_STATE_DEPTH)?;
    let states: Publisher<RigState> = latched_publisher(&mut node.node, TOPIC_STATE)?;
    let tensions: Publisher<Float64> = publisher(&mut node.node, TOPIC_TENSION, SCALAR_DEPTH)?;
    let amplitudes: Publisher<Float64> = publisher(&mut node.node, TOPIC_AMPLITUDE, SCALAR_DEPTH)?;
    let profiles: Option<Publisher<CylinderProfile>> =
        if core.publishes_profile() { Some(latched_publisher(&mut node.node, TOPIC_PROFILE)?) } else { None };
    let reset_name = private_name(identity, RESET_SERVICE)?;
    let resets: Server<ResetRequest, ResetResponse> = node
        .node
        .create_server(
            ServiceMapping::Enhanced,
            &reset_name,
            &ServiceTypeName::new(INTERFACE_PACKAGE, RESET_SERVICE_TYPE),
            service_qos(),
            service_qos(),
        )
        .map_err(|e| RosError::dds("creating the reset service", e))?;
    node_log!(
        node.logger,
        Info,
        "solver: {} model, Gamma = {}, node {} on domain {}",
        core.model_field(),
        core.gamma(),
        identity.topic_path(&identity.name),
        context.domain_id(),
    );
    let mut report = SolverReport::default();
    let expected = core.expected_readers();
    let mut readers_checked = expected == ExpectedReaders::default();
    {
        let mut stream = Box::pin(commands.async_stream());
        loop {
            let command = tokio::select! {
                _ = shutdown.wait_for(|stop| *stop) => break,
                request = resets.async_receive_request() => {
                    match request {
                        Ok((id, request)) => {
                            let state = core.reset(&request.rig_id);
                            if state.is_error() {
                                node_log!(node.logger, Warn, "solver: reset of rig '{}' refused: {}", request.rig_id, state.error);
                            } else {
                                node_log!(node.logger, Info, "solver: rig '{}' reset to rest (stretch {})", request.rig_id, state.stretch);
                            }
                            if let Err(e) = resets.async_send_response(id, ResetResponse { state }).await {
                                node_log!(node.logger, Warn, "solver: could not answer a reset: {e:?}");
                            }
                        }
                        Err(e) => node_log!(node.logger, Warn, "solver: dropped an unreadable reset request: {e:?}"),
                    }
                    continue;
                }
                item = stream.next() => match item {
                    Some(Ok((command, _info))) => command,
                    Some(Err(e)) => {
                        node_log!(node.logger, Warn, "solver: dropped an unreadable command: {e:?}");
                        continue;
                    }
                    None => break,
                },
            };
            if !readers_checked {
                readers_checked = true;
                let all_matched = async {
                    // ros2-client knows a writer's readers only from its first match on (a count
                    // before that is logged as an error): wait for the first reader of each
                    // writer that expects one, then count.
                    if expected.state > 0 {
                        until_matched(|| states.wait_for_subscription(&node.node)).await;
                    }
                    if expected.tension > 0 {
                        until_matched(|| tensions.wait_for_subscription(&node.node)).await;
                    }
                    if expected.amplitude > 0 {
                        until_matched(|| amplitudes.wait_for_subscription(&node.node)).await;
                    }
                    if let Some(profiles) = profiles.as_ref().filter(|_| expected.profile > 0) {
                        until_matched(|| profiles.wait_for_subscription(&node.node)).await;
                    }
                    loop {
                        let enough =
                            |expected: usize, count: &dyn Fn() -> usize| expected == 0 || count() >= expected;
                        if enough(expected.state, &|| states.get_subscription_count(&node.node))
                            && enough(expected.tension, &|| tensions.get_subscription_count(&node.node))
                            && enough(expected.amplitude, &|| amplitudes.get_subscription_count(&node.node))
                            && enough(expected.profile, &|| {
                                profiles.as_ref().map_or(usize::MAX, |p| p.get_subscription_count(&node.node))
                            })
                        {
                            break;
                        }
                        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
                    }
                };
                if tokio::time::timeout(READER_WAIT, all_matched).await.is_err() {
                    node_log!(
                        node.logger,
                        Warn,
                        "solver: not every expected reader ({expected:?}) matched within {} s; answering anyway",
                        READER_WAIT.as_secs()
                    );
                }
            }
            for (def, value) in changes.as_ref().map(|c| c.take()).unwrap_or_default() {
                if let (true, ParamValue::Double(ratio)) = (def.name == MAX_JUMP_RATIO.name, &value) {
                    match core.set_max_jump_ratio(*ratio) {
                        Ok(()) => node_log!(
                            node.logger,
                            Info,
                            "solver: max_jump_ratio = {ratio} from seq {} on",
                            command.seq
                        ),
                        Err(e) => node_log!(node.logger, Warn, "solver: max_jump_ratio not changed: {e}"),
                    }
                }
            }
            let (state, profile) = core.answer(&command);
            if state.is_error() {
                report.rejected += 1;
                node_log!(node.logger, Warn, "solver: rejected command seq {}: {}", state.seq, state.error);
            } else {
                report.answered += 1;
            }
            let (tension, amplitude, ok) = (state.tension, state.amplitude, !state.is_error());
            // The state goes first: it is what the rig waits for.
            if let Err(e) = states.async_publish(state).await {
                node_log!(
                    node.logger,
                    Error,
                    "solver: could not publish the state of seq {}: {e:?}",
                    command.seq
                );
            }
            if ok {
                let _ = tensions.async_publish(Float64 { data: tension }).await;
                let _ = amplitudes.async_publish(Float64 { data: amplitude }).await;
            }
            if let (Some(profile), Some(profiles)) = (profile, &profiles) {
                let _ = profiles.async_publish(profile).await;
            }
        }
    }
    if let Some(mut release) = release {
        let _ = tokio::time::timeout(LINGER_MAX, release.wait_for(|released| *released)).await;
    }
    node.stop(move || drop((commands, states, tensions, amplitudes, profiles, resets))).await;
    Ok(report)
}
