//! `stretch-rig bench ros`: the solver and the rig in this process on loopback (the theory model
//! at Gamma = 10, one participant per node), timed.

use std::time::{Duration, Instant};

use tokio::sync::watch;

use crate::physics::model::TheoryModel;
use crate::rig::core::{DEFAULT_MAX_JUMP_RATIO, SolverCore};
use crate::rig::model::ModelBuildError;
use crate::rig::options::RigOptions;
use crate::ros::rig::{Answer, run_rig};
use crate::ros::solver::run_solver;
use crate::ros::{
    DEFAULT_NAMESPACE, DEFAULT_RIG_NODE, DEFAULT_SOLVER_NODE, NodeIdentity, ParticipantOptions, make_context,
    runtime,
};

use super::AppError;

/// Gamma of the benchmark's cylinder.
pub const BENCH_GAMMA: f64 = 10.0;

/// `count` commands with `window` in flight: the answers, and the time from the first answer to
/// the last. Small steps inside (lambda_min, 3]: every command is accepted and cheap.
pub fn round_trips(count: usize, window: usize) -> Result<(Vec<Answer>, Duration), AppError> {
    let participant = ParticipantOptions { localhost_only: true, ..ParticipantOptions::from_env(true)? };
    let commands: Vec<crate::rig::protocol::Command> =
        (0..count).map(|i| crate::rig::protocol::Command::Stretch(1.0 + (i % 200) as f64 * 0.01)).collect();
    let model = TheoryModel::new(BENCH_GAMMA).map_err(ModelBuildError::from)?;
    let core = SolverCore::new(Box::new(model), DEFAULT_MAX_JUMP_RATIO)?;
    let options = RigOptions { window, ..RigOptions::default() };
    let rt = runtime()?;
    Ok(rt.block_on(async {
        let solver_context = make_context(participant)?;
        let rig_context = make_context(participant)?;
        let (stop, stopped) = watch::channel(false);
        let (_interrupt, interrupted) = watch::channel(false);
        let solver_identity = NodeIdentity::new(DEFAULT_NAMESPACE, DEFAULT_SOLVER_NODE);
        let rig_identity = NodeIdentity::new(DEFAULT_NAMESPACE, DEFAULT_RIG_NODE);
        let solver = run_solver(&solver_context, &solver_identity, core, stopped);
        let rig = async {
            let mut first: Option<Instant> = None;
            let mut last = Instant::now();
            let answers = run_rig(&rig_context, &rig_identity, &commands, &options, interrupted, |_| {
                last = Instant::now();
                first.get_or_insert(last);
            })
            .await;
            let _ = stop.send(true);
            answers.map(|a| (a, last - first.unwrap_or(last)))
        };
        let (answers, report) = tokio::join!(rig, solver);
        report?;
        answers
    })?)
}
