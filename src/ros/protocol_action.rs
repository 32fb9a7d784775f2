//! The rig's `RunProtocol` action (`action/RunProtocol.action`) on ros2-client's action server:
//! `stretch-rig rig` without `--protocol` stays up and runs one goal at a time, each a
//! conversation of [`RigNode::run`] with the solver on a cylinder of its own (a fresh `rig_id`,
//! so it starts at rest). This module is the plumbing around that run: goals accepted or rejected
//! (with the reason on the node's log: stderr and `/rosout`, since a ROS 2 goal response has no
//! field for one), feedback after every answer, cancel after the command in flight, the result.
//!
//! The result's plateau error is the run report's comparison with the theory, which lives above
//! this layer: the caller hands it in ([`PlateauError`]).

use std::cell::Cell;
use std::future::Future;
use std::pin::Pin;
use std::time::{Duration, Instant};

use futures::FutureExt;
use ros2_client::action::{
    ActionServerQosPolicies, AsyncActionServer, CancelHandle, ExecutingGoalHandle, GoalEndStatus,
    NewGoalHandle,
};
use ros2_client::service::ServiceMapping;
use ros2_client::{ActionTypeName, Context, ReadResult};
use tokio::sync::watch;

use super::msgs::{
    INTERFACE_PACKAGE, RUN_PROTOCOL_ACTION_TYPE, RigState, RunProtocolFeedback, RunProtocolGoal,
    RunProtocolResult,
};
use super::rig::{RigNode, RunEnd, rig_id};
use super::{NodeIdentity, RUN_PROTOCOL_ACTION, RosError, private_name, reliable_qos, service_qos};
use crate::node_log;
use crate::physics::material::Material;
use crate::physics::theory::Theory;
use crate::rig::options::{MAX_SETTLE_S, MAX_TIMEOUT_S, RigOptions, wait_seconds};
use crate::rig::params::Declared;
use crate::rig::protocol::{Command, Protocol};

type Server = AsyncActionServer<RunProtocolGoal, RunProtocolResult, RunProtocolFeedback>;
type Executing = ExecutingGoalHandle<RunProtocolGoal>;

/// The plateau of a run's states (answering the commands beside them) against the theory:
/// (commands on it, max |T - T_theory| / T*).
pub type PlateauError<'a> = &'a dyn Fn(&[Command], &[RigState]) -> (usize, f64);

/// How the rig serves goals: its Gamma and law (for `min` in a protocol and the stretches the
/// law admits), its own waits (a goal's 0 means these) and where its runs are recorded, if
/// anywhere.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    pub gamma: f64,
    pub material: Material,
    pub rig: RigOptions,
    pub recorded_in: Option<String>,
}

/// What the server did before it stopped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServeReport {
    pub accepted: u64,
    pub rejected: u64,
    pub succeeded: u64,
    pub canceled: u64,
    pub aborted: u64,
}

/// How long the server waits for a client to ask for a finished goal's result (rclpy asks when
/// the goal is accepted, so it is normally there already).
pub const RESULT_REQUEST_WAIT: Duration = Duration::from_secs(10);

/// Feedback history: deep enough that a client reading with a deep history (the interop test
/// uses 1000) loses none at the theory model's rate; the default client depth of 10 may.
pub const FEEDBACK_DEPTH: usize = 1000;

/// A goal made ready to run: its commands and waits.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalPlan {
    pub commands: Vec<Command>,
    pub options: RigOptions,
    /// The goal's own settle (`None`: the rig's, on its first goal only).
    pub settle: Option<Duration>,
}

/// Checks a goal as the rig's flags are checked; the error is the reason it is rejected.
pub fn plan(goal: &RunProtocolGoal, serve: &ServeOptions) -> Result<GoalPlan, String> {
    let text = goal.protocol.trim();
    if text.is_empty() {
        return Err("the goal names no protocol (e.g. \"cycle:min:5:0.05\")".into());
    }
    let theory = Theory::with_material(serve.gamma, serve.material).map_err(|e| e.to_string())?;
    let commands = Protocol::parse(text)
        .and_then(|p| p.commands_for(&theory))
        .map_err(|e| format!("protocol \"{text}\": {e}"))?;
    if u32::try_from(commands.len()).is_err() {
        return Err(format!("protocol \"{text}\" has {} commands, more than a goal counts", commands.len()));
    }
    let mut options = serve.rig.clone();
    if goal.answer_timeout_s != 0.0 {
        options.answer_timeout = wait_seconds("answer_timeout_s", goal.answer_timeout_s, MAX_TIMEOUT_S)
            .map_err(|e| e.to_string())?;
    }
    let settle = match goal.settle_s {
        0.0 => None,
        s => Some(wait_seconds("settle_s", s, MAX_SETTLE_S).map_err(|e| e.to_string())?),
    };
    options.window = 1;
    Ok(GoalPlan { commands, options, settle })
}

/// Serves `RunProtocol` goals on the rig node `identity` until `shutdown` turns true (a goal
/// still running is then aborted and its result sent).
pub async fn serve_run_protocol(
    context: &Context,
    identity: &NodeIdentity,
    parameters: &Declared,
    serve: &ServeOptions,
    plateau: PlateauError<'_>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<ServeReport, RosError> {
    let mut rig = RigNode::start(context, identity, parameters)?;
    let name = private_name(identity, RUN_PROTOCOL_ACTION)?;
    // ROS 2's action QoS: volatile services and feedback, transient-local status (rclpy's
    // clients ask for transient-local status, which a volatile writer cannot offer).
    let qos = ActionServerQosPolicies {
        goal_service: service_qos(),
        result_service: service_qos(),
        cancel_service: service_qos(),
        feedback_publisher: reliable_qos(FEEDBACK_DEPTH),
        status_publisher: super::latched_qos(),
    };
    let server: Server = AsyncActionServer::new(
        rig.node
            .node
            .create_action_server(
                ServiceMapping::Enhanced,
                &name,
                &ActionTypeName::new(INTERFACE_PACKAGE, RUN_PROTOCOL_ACTION_TYPE),
                qos,
            )
            .map_err(|e| RosError::dds("creating the RunProtocol action server", e))?,
    );
    let logger = rig.node.logger.clone();
    node_log!(
        logger,
        Info,
        "rig: serving RunProtocol goals on {} (one at a time; Ctrl-C stops it)",
        identity.topic_path(&format!("{}/{RUN_PROTOCOL_ACTION}", identity.name))
    );
    let mut report = ServeReport::default();
    // The goal running: its id, the cancel switch, and its progress (k answered of n).
    let progress = Cell::new((0u32, 0u32));
    let mut running: Option<(ros2_client::action::GoalId, watch::Sender<bool>)> = None;
    type Finished = (Executing, GoalEndStatus, RunProtocolResult);
    let mut execution: Option<Pin<Box<dyn Future<Output = Finished> + '_>>> = None;
    let mut stopping = false;
    loop {
        enum Event {
            Stop,
            Goal(ReadResult<NewGoalHandle<RunProtocolGoal>>),
            Cancel(ReadResult<CancelHandle>),
            Done(Finished),
        }
        let event = tokio::select! {
            _ = shutdown.wait_for(|stop| *stop), if !stopping => Event::Stop,
            goal = server.receive_new_goal(), if !stopping => Event::Goal(goal),
            cancel = server.receive_cancel_request() => Event::Cancel(cancel),
            done = async { execution.as_mut().expect("guarded").await }, if execution.is_some() => Event::Done(done),
        };
        match event {
            Event::Stop => {
                // A running goal sees the shutdown too: it ends, aborted, and its result goes out.
                stopping = true;
                if execution.is_none() {
                    break;
                }
            }
            Event::Goal(Err(e)) => node_log!(logger, Warn, "rig: dropped an unreadable goal: {e:?}"),
            Event::Goal(Ok(new)) => {
                let id = new.goal_id();
                let goal = server.get_new_goal(new.clone()).unwrap_or_else(|| RunProtocolGoal {
                    protocol: String::new(),
                    settle_s: 0.0,
                    answer_timeout_s: 0.0,
                });
                let checked = match &running {
                    Some((current, _)) => {
                        let (k, n) = progress.get();
                        Err(format!("goal {current:?} is running (command {k} of {n}); one goal at a time"))
                    }
                    None => plan(&goal, serve),
                };
                let goal_plan = match checked {
                    Ok(goal_plan) => goal_plan,
                    Err(reason) => {
                        report.rejected += 1;
                        node_log!(logger, Warn, "rig: goal {id:?} rejected: {reason}");
                        if let Err(e) = server.reject_goal(new).await {
                            node_log!(logger, Warn, "rig: could not reject goal {id:?}: {e:?}");
                        }
                        continue;
                    }
                };
                let executing = match server.accept_goal(new).await {
                    Ok(accepted) => server.start_executing_goal(accepted).await,
                    Err(e) => Err(e),
                };
                let handle = match executing {
                    Ok(handle) => handle,
                    Err(e) => {
                        node_log!(logger, Warn, "rig: could not start goal {id:?}: {e:?}");
                        continue;
                    }
                };
                report.accepted += 1;
                node_log!(
                    logger,
                    Info,
                    "rig: goal {id:?}: protocol \"{}\", {} commands",
                    goal.protocol.trim(),
                    goal_plan.commands.len()
                );
                let (cancel, canceled) = watch::channel(false);
                running = Some((id, cancel));
                progress.set((0, goal_plan.commands.len() as u32));
                let run = Goal {
                    rig: &rig,
                    server: &server,
                    handle,
                    plan: goal_plan,
                    canceled,
                    shutdown: shutdown.clone(),
                    progress: &progress,
                    plateau,
                    recorded_in: serve.recorded_in.clone().unwrap_or_default(),
                };
                // The execution borrows the rig node until it is done; nothing else uses it.
                execution = Some(Box::pin(run.execute()));
            }
            Event::Cancel(Err(e)) => {
                node_log!(logger, Warn, "rig: dropped an unreadable cancel request: {e:?}")
            }
            Event::Cancel(Ok(request)) => {
                let current = running.as_ref().filter(|(id, _)| request.contains_goal(id));
                let to_cancel: Vec<_> = current.map(|(id, _)| *id).into_iter().collect();
                if let Err(e) = server.respond_to_cancel_requests(&request, to_cancel.iter().copied()).await {
                    node_log!(logger, Warn, "rig: could not answer a cancel request: {e:?}");
                }
                if let Some((id, cancel)) = current {
                    let (k, n) = progress.get();
                    node_log!(
                        logger,
                        Info,
                        "rig: goal {id:?} canceling after the command in flight ({k} of {n} answered)"
                    );
                    let _ = cancel.send(true);
                }
            }
            Event::Done((handle, status, result)) => {
                execution = None;
                running = None;
                match status {
                    GoalEndStatus::Succeeded => report.succeeded += 1,
                    GoalEndStatus::Canceled => report.canceled += 1,
                    GoalEndStatus::Aborted => report.aborted += 1,
                }
                let id = handle.goal_id();
                node_log!(
                    logger,
                    Info,
                    "rig: goal {id:?} {status:?}: {} of {} commands, {} rejected{}",
                    result.commands,
                    result.total,
                    result.rejected,
                    if result.stopped.is_empty() { String::new() } else { format!("; {}", result.stopped) }
                );
                let sent = tokio::time::timeout(
                    RESULT_REQUEST_WAIT,
                    server.send_result_response(handle, status, result),
                );
                match sent.await {
                    Ok(Ok(())) => {}
                    Ok(Err(e)) => {
                        node_log!(logger, Warn, "rig: could not send the result of goal {id:?}: {e:?}")
                    }
                    Err(_) => node_log!(
                        logger,
                        Warn,
                        "rig: no client asked for the result of goal {id:?} within {} s",
                        RESULT_REQUEST_WAIT.as_secs()
                    ),
                }
                if stopping {
                    break;
                }
            }
        }
    }
    drop(execution);
    // The action's endpoints go before the node (see `SpinningNode::stop`).
    drop(server);
    rig.stop().await;
    Ok(report)
}

/// One accepted goal's run.
struct Goal<'a> {
    rig: &'a RigNode,
    server: &'a Server,
    handle: Executing,
    plan: GoalPlan,
    canceled: watch::Receiver<bool>,
    shutdown: watch::Receiver<bool>,
    progress: &'a Cell<(u32, u32)>,
    plateau: PlateauError<'a>,
    recorded_in: String,
}

impl Goal<'_> {
    async fn execute(mut self) -> (Executing, GoalEndStatus, RunProtocolResult) {
        let started = Instant::now();
        let total = self.plan.commands.len() as u32;
        let settle = match self.plan.settle {
            Some(settle) => settle,
            None if self.rig.settled() => Duration::ZERO,
            None => self.plan.options.settle,
        };
        let mut states: Vec<RigState> = Vec::with_capacity(self.plan.commands.len());
        let connected = self
            .rig
            .connect(&self.plan.options, settle, self.plan.commands.len(), &mut self.shutdown, None)
            .await;
        let run = match connected {
            Err(e) => Err(e),
            Ok(()) => {
                // A fresh rig_id per goal: the solver gives it a cylinder of its own, at rest.
                let rig_id = rig_id(self.rig.identity());
                let (server, handle, progress, canceled) =
                    (self.server, &self.handle, self.progress, &self.canceled);
                let logger = self.rig.node.logger.clone();
                self.rig
                    .run(
                        &rig_id,
                        &self.plan.commands,
                        &self.plan.options,
                        &mut self.shutdown,
                        Some(canceled),
                        |a| {
                            states.push(a.state.clone());
                            let k = states.len() as u32;
                            progress.set((k, total));
                            // After a cancel is accepted the goal is no longer executing: the answer
                            // in flight is in the result, not in a feedback.
                            if *canceled.borrow() {
                                return;
                            }
                            let feedback =
                                RunProtocolFeedback { state: a.state.clone(), command: k, commands: total };
                            match server.publish_feedback(handle.clone(), feedback).now_or_never() {
                                Some(Ok(())) => {}
                                Some(Err(e)) => {
                                    node_log!(logger, Warn, "rig: feedback {k} not published: {e:?}")
                                }
                                None => node_log!(logger, Warn, "rig: feedback {k} would block; skipped"),
                            }
                        },
                    )
                    .await
            }
        };
        let k = states.len() as u32;
        let (status, stopped) = match run {
            Ok((_, RunEnd::Completed)) => (GoalEndStatus::Succeeded, String::new()),
            Ok((_, RunEnd::Canceled)) => {
                (GoalEndStatus::Canceled, format!("canceled after command {k} of {total}"))
            }
            Err(RosError::Interrupted { .. }) => (
                GoalEndStatus::Aborted,
                format!("the rig was stopped (SIGINT/SIGTERM) after command {k} of {total}"),
            ),
            Err(e) => (GoalEndStatus::Aborted, format!("{e} (after command {k} of {total})")),
        };
        let (plateau_commands, plateau_error) = (self.plateau)(&self.plan.commands[..states.len()], &states);
        let result = RunProtocolResult {
            commands: k,
            total,
            rejected: states.iter().filter(|s| s.is_error()).count() as u32,
            plateau_commands: plateau_commands as u32,
            plateau_tension_error: if plateau_commands == 0 { -1.0 } else { plateau_error },
            solve_time: states.iter().map(|s| s.solve_time).sum(),
            wall_time: started.elapsed().as_secs_f64(),
            recorded_in: self.recorded_in,
            stopped,
        };
        (self.handle, status, result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn goal(protocol: &str, settle_s: f64, answer_timeout_s: f64) -> RunProtocolGoal {
        RunProtocolGoal { protocol: protocol.into(), settle_s, answer_timeout_s }
    }

    #[test]
    fn goals_are_checked_like_the_rigs_flags() {
        let serve = ServeOptions {
            gamma: 10.0,
            material: Material::NEO_HOOKEAN,
            rig: RigOptions::default(),
            recorded_in: None,
        };
        let plan_of = |g| plan(&g, &serve);
        let ok = plan_of(goal("steps:1,2;hold:1", 0.0, 0.0)).unwrap();
        use Command::{Stretch as S, Tension as T};
        assert_eq!(ok.commands, vec![S(1.0), S(2.0), S(2.0)]);
        // Force segments run too (load control), their tensions checked as the solver checks them.
        let mixed = plan_of(goal("steps:0.4;force-steps:10.8,9", 0.0, 0.0)).unwrap();
        assert_eq!(mixed.commands, vec![S(0.4), T(10.8), T(9.0)]);
        assert_eq!((ok.settle, ok.options.answer_timeout), (None, serve.rig.answer_timeout));
        let own = plan_of(goal("steps:1", 0.25, 3.0)).unwrap();
        assert_eq!(
            (own.settle, own.options.answer_timeout),
            (Some(Duration::from_millis(250)), Duration::from_secs(3))
        );
        for (bad, needle) in [
            (goal("  ", 0.0, 0.0), "names no protocol"),
            (goal("ramp:1:2:0", 0.0, 0.0), "ramp STEP must be finite and > 0"),
            (goal("steps:1", 61.0, 0.0), "settle_s must be a number of seconds from 0 to 60, got 61"),
            (goal("steps:1", 0.0, -1.0), "answer_timeout_s must be"),
            (goal("steps:1", f64::NAN, 0.0), "settle_s"),
            (goal("force-steps:9,1e150", 0.0, 0.0), "T must lie in ["),
            (goal("force-steps:nan", 0.0, 0.0), "tension must be finite"),
        ] {
            let reason = plan_of(bad.clone()).unwrap_err();
            assert!(reason.contains(needle), "{bad:?}: {reason}");
        }
    }
}
