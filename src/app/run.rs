//! `stretch-rig run`: a scene's solver, rig and (when it records) recorder in this process, one
//! DDS participant each, wired with watch channels: the rig stops on a signal; the solver on a
//! signal or when the rig is done; the recorder after both (it drains what is still in flight).

use std::sync::Arc;

use tokio::sync::watch;

use crate::report::RunRecord;
use crate::ros::rig::run_rig_with;
use crate::ros::solver::run_solver_with;
use crate::ros::{RosError, make_context, runtime, termination_signal};
use crate::viz::{BridgeHandle, wait_until_open};

use super::AppError;
use super::console::Progress;
use super::csv::CsvOut;
use super::graph::{RecorderLink, SceneRun, recorder};
use super::summary::{discard_empty_bag, print_record_report, step_message, summarize};

/// Runs the scene; prints the answers as CSV, writes its bag and report. Rejected commands fail
/// the run (exit 1), after the report that lists them.
pub fn run_scene(run: &SceneRun) -> Result<(), AppError> {
    let scene = &run.scene;
    let participant = run.participant()?;
    let solver_config = run.solver_config();
    let rig_config = run.rig_config();
    let (rig_identity, solver_identity) = (rig_config.identity(), solver_config.identity());
    let (rig_parameters, solver_parameters) = (rig_config.parameters(), solver_config.parameters());
    let recorder_identity = run.recorder_identity();
    rig_identity.node_name()?;
    solver_identity.node_name()?;
    let options = run.rig_options()?;
    let commands = scene.commands.clone();
    // The bag folder was checked before the model is built; the bag is created before any node
    // starts.
    let core = solver_config.core()?.with_expected_readers(run.expected_readers());
    // The CSV file next (cheap, and it prints the header), the Rerun sink, the bag last.
    let mut out = CsvOut::new(scene.outputs.csv.as_deref())?;
    let progress = Progress::new(commands.len() as u64, "commands");
    let bridge = run.start_bridge(participant)?;
    let bag = run.create_bag()?;
    let bag_dir = bag.as_ref().map(|b| b.dir().to_owned());
    let started = std::time::Instant::now();
    let rt = runtime()?;
    let outcome = rt.block_on(async {
        // One participant per node, as when they run as separate processes.
        let solver_context = make_context(participant)?;
        let rig_context = make_context(participant)?;
        let recorder_context = match bag {
            Some(_) => Some(make_context(participant)?),
            None => None,
        };
        let (interrupt, interrupted) = watch::channel(false);
        let (stop, stopped) = watch::channel(false);
        let stop = Arc::new(stop);
        let stop_on_signal = Arc::clone(&stop);
        let signals = tokio::spawn(async move {
            termination_signal().await;
            let _ = interrupt.send(true);
            let _ = stop_on_signal.send(true);
        });
        // The solver keeps its writers until the recorder has drained (reliable repairs of the
        // last answers need the writers' histories): `released` is the recorder's `done`.
        let (link, recorder) = recorder(bag, recorder_context.as_ref(), &recorder_identity);
        let RecorderLink { stop: stop_recorder, ready: gate, done: released } = link;
        let gate = recorder_context.as_ref().map(|_| gate);
        let bridge_ready = bridge.as_ref().map(|b| b.ready());
        let stop_recorder = &stop_recorder;
        let solver = async {
            let report = run_solver_with(
                &solver_context,
                &solver_identity,
                core,
                &solver_parameters,
                stopped,
                Some(released),
            )
            .await;
            let _ = stop_recorder.send(true);
            report
        };
        let rig = async {
            // The Rerun bridge has matched the solver's writers before the first command.
            wait_until_open(bridge_ready, options.discovery_timeout).await;
            let answers = run_rig_with(
                &rig_context,
                &rig_identity,
                &commands,
                &options,
                &rig_parameters,
                interrupted,
                gate,
                |a| {
                    out.row(a);
                    progress.step(|| step_message(a));
                },
            )
            .await;
            let _ = stop.send(true);
            let _ = stop_recorder.send(true);
            answers
        };
        let (answers, report, recorded) = tokio::join!(rig, solver, recorder);
        signals.abort();
        drop(rig_context);
        drop(solver_context);
        drop(recorder_context);
        Ok::<_, RosError>((answers, report, recorded))
    });
    // The bridge drains and closes its sink whatever happened to the nodes.
    drop(progress);
    let drawn = bridge.map(BridgeHandle::finish);
    let (answers, report, recorded) = outcome?;
    drawn.transpose()?;
    if let Some(recorded) = recorded {
        match recorded {
            Ok(record) => {
                print_record_report(&record);
                if answers.is_err() || report.is_err() {
                    discard_empty_bag(&record);
                }
            }
            Err(e) => {
                answers?;
                return Err(e.into());
            }
        }
    }
    let report = report?;
    let answers = answers?;
    // Rejected commands fail the run (exit 1), but only after the report that lists them.
    let summary = summarize(&answers, Some(report));
    let record = RunRecord {
        scene: scene.name.clone(),
        source: match &bag_dir {
            Some(dir) => format!(
                "ROS run of scene {} (`stretch-rig run`), recorded in {}",
                scene.origin,
                dir.display()
            ),
            None => format!("ROS run of scene {} (`stretch-rig run`)", scene.origin),
        },
        gamma: scene.gamma,
        material: scene.material,
        model: scene.model.kind().name().to_owned(),
        model_detail: Some(scene.model.describe()),
        states: answers.iter().map(|a| a.state.clone()).collect(),
        commands: answers.iter().map(|a| a.commanded).collect(),
        figures: scene.outputs.figures.clone(),
        wall_time_s: Some(started.elapsed().as_secs_f64()),
    };
    run.write_report(record)?;
    summary
}
