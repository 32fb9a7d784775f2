//! Why an application command failed, by kind; the exit status follows from the kind
//! ([`AppError::exit_code`]): 2 for the user's input (a bad scene, flag or name, caught before
//! anything starts), 1 for a failure at run time.

use std::path::PathBuf;
use std::process::ExitStatus;

use crate::physics::theory::TheoryError;
use crate::record::BagError;
use crate::record::player::PlayError;
use crate::record::recorder::RecordError;
use crate::report::ReportError;
use crate::rig::core::CoreError;
use crate::rig::material::MaterialSpecError;
use crate::rig::model::{ModelBuildError, ModelSpecError};
use crate::rig::options::WaitError;
use crate::rig::protocol::ProtocolError;
use crate::ros::RosError;
use crate::ros::msgs::CdrError;
use crate::scene::SceneError;
use crate::viz::VizError;

/// The exit status of a failure that is the user's to fix (as clap's own usage errors).
pub const EXIT_USAGE: u8 = 2;
/// The exit status of a failure at run time.
pub const EXIT_FAILURE: u8 = 1;

#[derive(Debug, thiserror::Error)]
pub enum AppError {
    // The user's input.
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    ModelSpec(#[from] ModelSpecError),
    #[error(transparent)]
    Material(#[from] MaterialSpecError),
    /// Gamma or a stretch the theory of the cylinder's law refuses.
    #[error(transparent)]
    Theory(#[from] TheoryError),
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error(transparent)]
    Wait(#[from] WaitError),
    #[error(transparent)]
    Core(#[from] CoreError),
    /// `--csv` on a rig without a protocol (a rig serving goals writes no CSV).
    #[error(
        "--csv needs --protocol: without one the rig serves RunProtocol goals, whose answers go to \
         the action's feedback, not to a CSV file"
    )]
    CsvWithoutProtocol,
    /// The configuration `launch` hands a child node does not parse.
    #[error("--resolved: not a node configuration: {0}")]
    Resolved(#[source] serde_json::Error),

    // Run time.
    /// A node could not run (a bad name or environment is the user's input).
    #[error(transparent)]
    Ros(#[from] RosError),
    /// A bag could not be replayed (a bad rate or a bag this build cannot replay is the
    /// user's input).
    #[error(transparent)]
    Play(#[from] PlayError),
    /// A model that validated could not be built (e.g. a FEM set-up that did not converge).
    #[error(transparent)]
    Model(#[from] ModelBuildError),
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The recorder failed (a bad name or environment is the user's input).
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Viz(#[from] VizError),
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A recorded message (`what`: "message", or its type) that does not decode.
    #[error("{}: a {what} on {topic} does not decode: {source}", path.display())]
    Decode { path: PathBuf, what: &'static str, topic: String, source: CdrError },
    #[error("{} holds no RigState messages (was /rig/state recorded?)", path.display())]
    NoStates { path: PathBuf },
    #[error(transparent)]
    Cdr(#[from] CdrError),
    #[error("cannot create the CSV folder {}: {source}", path.display())]
    CsvFolder { path: PathBuf, source: std::io::Error },
    #[error("cannot write the CSV file {}: {source}", path.display())]
    CsvFile { path: PathBuf, source: std::io::Error },
    #[error("cannot write output: {0}")]
    Output(#[from] std::io::Error),
    #[error("the solver rejected {rejected} of {total} commands; first: seq {seq}: {error}")]
    Rejected { rejected: usize, total: usize, seq: u64, error: String },
    #[error("interrupted; the solver and the rig were stopped")]
    Interrupted,
    #[error("the rig failed ({0})")]
    RigFailed(ExitStatus),
    #[error("the rig's exit status is unknown")]
    RigStatusUnknown,
    #[error("cannot find this program's path to start the nodes: {0}")]
    NoProgram(#[source] std::io::Error),
    #[error("cannot start `{} {node}`: {source}", program.display())]
    Spawn { program: PathBuf, node: &'static str, source: std::io::Error },
}

impl AppError {
    /// Whether the failure is the user's input to fix.
    pub fn is_usage(&self) -> bool {
        match self {
            Self::Scene(_)
            | Self::ModelSpec(_)
            | Self::Material(_)
            | Self::Theory(_)
            | Self::Protocol(_)
            | Self::Wait(_)
            | Self::Core(_)
            | Self::Resolved(_)
            | Self::CsvWithoutProtocol
            | Self::Model(ModelBuildError::Spec(_))
            | Self::Viz(VizError::NotBuilt) => true,
            Self::Ros(e) | Self::Record(RecordError::Ros(e)) => e.is_usage(),
            Self::Play(e) => e.is_usage(),
            _ => false,
        }
    }

    /// [`EXIT_USAGE`] for the user's input, [`EXIT_FAILURE`] for the rest.
    pub fn exit_code(&self) -> u8 {
        if self.is_usage() { EXIT_USAGE } else { EXIT_FAILURE }
    }
}
