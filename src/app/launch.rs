//! `stretch-rig launch`: the solver and the rig as two child processes of this one, each handed
//! its resolved configuration ([`SolverConfig`](super::nodes::SolverConfig),
//! [`RigConfig`](super::nodes::RigConfig) as JSON after `--resolved`), and
//! the recorder and the Rerun bridge (when the scene asks) in this process. The rig's end stops
//! the solver, then the recorder drains and closes the bag; SIGINT/SIGTERM stop both children
//! first; children also get SIGTERM if this process dies (`PR_SET_PDEATHSIG`), so none is left
//! behind.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use serde::Serialize;

use crate::ros::solver::LINGER_MAX;
use crate::ros::{RosError, make_context, runtime, termination_signal};
use crate::viz::{BridgeHandle, wait_until_open};

use super::AppError;
use super::graph::{RecorderLink, SceneRun, recorder};
use super::nodes::{RIG_WAIT_FLAGS, model_core};
use super::summary::{discard_empty_bag, print_record_report};

/// The option after which a node subcommand takes its configuration as JSON (hidden: `launch`
/// passes it, a user gives the flags).
pub const RESOLVED_FLAG: &str = "--resolved";

/// How long a stopped child has to exit cleanly before it is killed.
pub const CHILD_STOP_TIMEOUT: Duration = Duration::from_secs(5);

/// A child node: the subcommand and the configuration it is handed.
struct ChildNode<'a, C: Serialize> {
    subcommand: &'static str,
    config: &'a C,
}

impl<C: Serialize> ChildNode<'_, C> {
    fn spawn(&self, program: &Path, domain_id: u16) -> Result<Child, AppError> {
        let json = serde_json::to_string(self.config).expect("a node configuration serializes");
        let mut command = Command::new(program);
        command.args([self.subcommand, RESOLVED_FLAG, &json]).env("ROS_DOMAIN_ID", domain_id.to_string());
        die_with_parent(&mut command);
        command.spawn().map_err(|source| AppError::Spawn {
            program: program.to_owned(),
            node: self.subcommand,
            source,
        })
    }
}

/// Makes the process `command` spawns get SIGTERM when this one dies (`PR_SET_PDEATHSIG`), so
/// a child is not left running after a killed parent.
pub fn die_with_parent(command: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the forked child before exec; prctl is async-signal-safe
    // and only sets this child's parent-death signal.
    unsafe {
        command.pre_exec(|| nix::sys::prctl::set_pdeathsig(Signal::SIGTERM).map_err(std::io::Error::from));
    }
}

/// Runs the scene as child processes (see the module docs).
pub fn launch_scene(run: &SceneRun) -> Result<(), AppError> {
    let scene = &run.scene;
    let participant = run.participant()?;
    let solver_config = run.solver_config();
    let rig_config = run.rig_config();
    // Everything a child would check is checked here, before any child, bag or bridge exists.
    let rig_options = run.rig_options()?;
    solver_config.validate()?;
    rig_config.plan(RIG_WAIT_FLAGS)?;
    model_core(scene.model, scene.gamma, scene.material, scene.max_jump_ratio)?;
    let recorder_identity = run.recorder_identity();
    // The Rerun bridge runs in the launcher, like the recorder (no extra process).
    let bridge = run.start_bridge(participant)?;
    let bag = run.create_bag()?;

    let program = std::env::current_exe().map_err(AppError::NoProgram)?;
    let domain = participant.domain_id;
    let rt = runtime()?;
    let mut solver = ChildNode { subcommand: "solver", config: &solver_config }.spawn(&program, domain)?;
    // The bridge sees the solver's first answer: the rig starts once it has matched the solver.
    if let Some(bridge) = &bridge {
        if !rt.block_on(wait_until_open(Some(bridge.ready()), rig_options.discovery_timeout)) {
            log::warn!("launch: the Rerun bridge has not seen the solver yet; starting the rig anyway");
        }
    }
    let mut rig = match (ChildNode { subcommand: "rig", config: &rig_config }).spawn(&program, domain) {
        Ok(child) => child,
        Err(e) => {
            stop_children(&mut [&mut solver]);
            return Err(e);
        }
    };
    log::info!("launch: solver pid {}, rig pid {}", solver.id(), rig.id());
    let outcome = rt.block_on(async {
        let recorder_context = match &bag {
            Some(_) => match make_context(participant) {
                Ok(context) => Some(context),
                Err(e) => {
                    stop_children(&mut [&mut rig, &mut solver]);
                    return Err(e);
                }
            },
            None => None,
        };
        let (link, recorder) = recorder(bag, recorder_context.as_ref(), &recorder_identity);
        let RecorderLink { stop: stop_recorder, done: mut recorder_finished, .. } = link;
        let supervise = async {
            let wait_rig = async {
                loop {
                    match rig.try_wait() {
                        Ok(Some(_)) | Err(_) => break,
                        Ok(None) => tokio::time::sleep(Duration::from_millis(20)).await,
                    }
                }
            };
            let interrupted = tokio::select! {
                _ = termination_signal() => true,
                _ = wait_rig => false,
            };
            if !interrupted {
                // The rig is done: the recorder drains while the solver still runs (its writers
                // can repair a lost last answer only while they exist), then the solver stops.
                let _ = stop_recorder.send(true);
                let _ = tokio::time::timeout(LINGER_MAX, recorder_finished.wait_for(|done| *done)).await;
            }
            let statuses = stop_children(&mut [&mut rig, &mut solver]);
            let _ = stop_recorder.send(true);
            (interrupted, statuses)
        };
        let ((interrupted, statuses), recorded) = tokio::join!(supervise, recorder);
        drop(recorder_context);
        Ok::<_, RosError>((interrupted, statuses, recorded))
    });
    let drawn = bridge.map(BridgeHandle::finish);
    let (interrupted, statuses, recorded) = outcome?;
    drawn.transpose()?;
    let rig_succeeded = statuses[0].is_some_and(|status| status.success());
    let bag_dir: Option<PathBuf> = match recorded {
        Some(Ok(report)) => {
            print_record_report(&report);
            if !rig_succeeded && !interrupted {
                discard_empty_bag(&report);
            }
            Some(report.bag)
        }
        Some(Err(e)) => return Err(e.into()),
        None => None,
    };
    if interrupted {
        return Err(AppError::Interrupted);
    }
    // A rig that ran but had commands rejected exits 1: its report (from the bag) still lists
    // them, then the launch fails too.
    let rig_outcome = match statuses[0] {
        Some(status) if status.success() => Ok(()),
        Some(status) if status.code() == Some(1) => Err(AppError::RigFailed(status)),
        Some(status) => return Err(AppError::RigFailed(status)),
        None => return Err(AppError::RigStatusUnknown),
    };
    // The rig's answers are in the bag (the children keep their own), so the report reads it.
    match (&scene.outputs.report, bag_dir) {
        (Some(_), Some(dir)) => run.write_report(super::report::from_bag(&dir)?)?,
        (Some(_), None) => {
            log::info!(
                "launch: no report: the scene does not record, and the answers stay in the rig process"
            );
        }
        _ => {}
    }
    rig_outcome
}

/// SIGTERM to every child still running, a wait of up to [`CHILD_STOP_TIMEOUT`] for a clean exit
/// (each closes its participant), then SIGKILL for any that did not stop. Returns each child's
/// status.
fn stop_children(children: &mut [&mut Child]) -> Vec<Option<ExitStatus>> {
    for child in children.iter_mut() {
        // Our own child, not reaped yet (try_wait says so), so the pid is still its.
        if let Ok(None) = child.try_wait()
            && let Ok(pid) = i32::try_from(child.id())
        {
            let _ = kill(Pid::from_raw(pid), Signal::SIGTERM);
        }
    }
    let deadline = std::time::Instant::now() + CHILD_STOP_TIMEOUT;
    children
        .iter_mut()
        .map(|child| {
            loop {
                match child.try_wait() {
                    Ok(Some(status)) => break Some(status),
                    Ok(None) if std::time::Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_millis(20))
                    }
                    Ok(None) => {
                        log::warn!(
                            "launch: pid {} did not stop within {} s; killing it",
                            child.id(),
                            CHILD_STOP_TIMEOUT.as_secs()
                        );
                        let _ = child.kill();
                        break child.wait().ok();
                    }
                    Err(_) => break None,
                }
            }
        })
        .collect()
}
