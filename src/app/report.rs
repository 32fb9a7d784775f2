//! Where a report's answers come from: a recorded bag ([`from_bag`]) or the scene's models run in
//! this process without ROS ([`run_in_process`]: the solver node's own command handling,
//! [`SolverCore`], so the numbers are the ones a node would publish, minus the transport).

use std::path::Path;

use crate::physics::material::Material;
use crate::record::read::read_attachment;
use crate::record::read_bag;
use crate::report::RunRecord;
use crate::rig::core::SolverCore;
use crate::rig::material::parse_model_field;
use crate::rig::messages::{RigState, StretchCommand};
use crate::rig::protocol::Command;
use crate::ros::msgs::{RosMessage, from_cdr};
use crate::scene::{Overrides, SCENE_ATTACHMENT, Scene};

use super::AppError;

/// How far an in-process run is, for [`run_in_process_with_progress`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub done: usize,
    pub total: usize,
    pub failed: usize,
    pub elapsed_s: f64,
}

/// How often [`run_in_process_with_progress`] reports, at most.
pub const PROGRESS_INTERVAL: std::time::Duration = std::time::Duration::from_secs(2);

/// Runs a scene's protocol through its model in this process (no DDS): the solver node's
/// command handling, one command after the other, as the quasi-static rig would send them.
pub fn run_in_process(scene: &Scene) -> Result<RunRecord, AppError> {
    run_in_process_with_progress(scene, PROGRESS_INTERVAL, |_| {})
}

/// [`run_in_process`] that calls `progress` after a command once `every` has passed since the
/// last call (the CLI: [`PROGRESS_INTERVAL`]), and after the last command if it called it
/// before, so a long FEM run does not look hung.
pub fn run_in_process_with_progress(
    scene: &Scene,
    every: std::time::Duration,
    mut progress: impl FnMut(Progress),
) -> Result<RunRecord, AppError> {
    let started = std::time::Instant::now();
    let model = scene.model.build(scene.gamma, scene.material)?;
    let mut core = SolverCore::new(model, scene.max_jump_ratio)?.with_profile(false);
    let total = scene.commands.len();
    let mut states: Vec<RigState> = Vec::with_capacity(total);
    let mut failed = 0;
    let mut last_report = started;
    let mut reported = false;
    for (i, &command) in scene.commands.iter().enumerate() {
        let state = core.answer(&StretchCommand::imposing(i as u64 + 1, command)).0;
        failed += usize::from(state.is_error());
        states.push(state);
        let done = i + 1;
        if last_report.elapsed() >= every || (reported && done == total) {
            last_report = std::time::Instant::now();
            reported = true;
            progress(Progress { done, total, failed, elapsed_s: started.elapsed().as_secs_f64() });
        }
    }
    Ok(RunRecord {
        scene: scene.name.clone(),
        source: format!(
            "scene {} run in this process without ROS (the solver's command handling)",
            scene.origin
        ),
        gamma: scene.gamma,
        material: scene.material,
        model: scene.model.kind().name().to_owned(),
        model_detail: Some(scene.model.describe()),
        states,
        commands: scene.commands.clone(),
        figures: scene.outputs.figures.clone(),
        wall_time_s: Some(started.elapsed().as_secs_f64()),
    })
}

/// The run recorded in a bag: its `RigState`s (by seq), and the scene attached to it, if any.
pub fn from_bag(path: &Path) -> Result<RunRecord, AppError> {
    let contents = read_bag(path)?;
    let mut states: Vec<RigState> = Vec::new();
    for m in contents.messages.iter().filter(|m| m.type_name == RigState::type_name()) {
        states.push(from_cdr(&m.data).map_err(|source| AppError::Decode {
            path: contents.info.path.clone(),
            what: "RigState",
            topic: m.topic.clone(),
            source,
        })?);
    }
    if states.is_empty() {
        return Err(AppError::NoStates { path: contents.info.path.clone() });
    }
    states.sort_by_key(|s| s.seq);
    states.dedup_by_key(|s| s.seq);
    // What each state's command imposed, from the recorded commands (older layouts read as
    // stretch commands); a state whose command was not recorded imposed its stretch.
    let mut imposed = std::collections::HashMap::new();
    for m in contents.messages.iter().filter(|m| m.type_name == StretchCommand::type_name()) {
        if let Ok(command) = StretchCommand::decode(&m.data)
            && let Ok(control) = command.command()
        {
            imposed.insert(command.seq, control);
        }
    }
    let commands =
        states.iter().map(|s| imposed.get(&s.seq).copied().unwrap_or(Command::Stretch(s.stretch))).collect();
    let first = &states[0];
    // `RigState.model` carries the law after the fidelity (see `rig::material::model_field`); a
    // field that is not one (a foreign bag) is taken as the fidelity of a neo-Hookean run.
    let (model, material) = match parse_model_field(&first.model) {
        Some((fidelity, material)) => (fidelity.to_owned(), material),
        None => (first.model.clone(), Material::NEO_HOOKEAN),
    };
    let gamma = first.gamma;
    let stem = contents.info.path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut scene_name = stem.strip_suffix("_0").unwrap_or(&stem).to_owned();
    let mut figures = Vec::new();
    let mut model_detail = None;
    if let Ok(Some(bytes)) = read_attachment(path, SCENE_ATTACHMENT)
        && let Ok(text) = String::from_utf8(bytes)
        && let Ok(scene) = Scene::parse(&text, "(attached to the bag)", &scene_name, &Overrides::default())
    {
        scene_name = scene.name.clone();
        figures = scene.outputs.figures.clone();
        model_detail = Some(scene.model.describe());
    }
    Ok(RunRecord {
        scene: scene_name,
        source: format!("bag {}", contents.info.path.display()),
        gamma,
        material,
        model,
        model_detail,
        states,
        commands,
        figures,
        wall_time_s: Some(contents.info.duration_s()),
    })
}
