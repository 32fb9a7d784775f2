//! One node per process: `stretch-rig solver`, `rig` and `record`. Each takes a typed
//! configuration (from the command line, or handed over by `launch` as JSON), validates it before
//! any participant exists, and runs until it is done or SIGINT/SIGTERM.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use tokio::sync::watch;

use crate::physics::material::Material;
use crate::physics::theory::Theory;
use crate::record::recorder::{
    DEFAULT_RECORDER_NODE, RecordReport, RecorderOptions, rig_topics, run_recorder,
};
use crate::record::{BagOptions, BagWriter};
use crate::rig::core::SolverCore;
use crate::rig::material::{LawKind, MaterialData};
use crate::rig::model::ModelSpec;
use crate::rig::options::RigOptions;
use crate::rig::params::Declared;
use crate::rig::protocol::{Command, Protocol};
use crate::ros::msgs::RigState;
use crate::ros::protocol_action::{ServeOptions, serve_run_protocol};
use crate::ros::rig::run_rig_with;
use crate::ros::solver::{SolverReport, run_solver_with};
use crate::ros::{NodeIdentity, ParticipantOptions, make_context, runtime, termination_signal};

use super::AppError;
use super::console::Progress;
use super::csv::CsvOut;
use super::summary::{plateau_error, print_record_report, step_message, summarize};

/// Where a node lives on the graph: its namespace and network range (the domain comes from
/// `ROS_DOMAIN_ID`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Graph {
    pub namespace: String,
    pub localhost_only: bool,
}

impl Graph {
    pub fn participant(&self) -> Result<ParticipantOptions, AppError> {
        Ok(ParticipantOptions::from_env(self.localhost_only)?)
    }

    pub fn identity(&self, name: &str) -> NodeIdentity {
        NodeIdentity::new(&self.namespace, name)
    }
}

/// The solver node's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    pub graph: Graph,
    pub name: String,
    pub gamma: f64,
    /// The law of the cylinders (absent from a configuration: neo-Hookean).
    #[serde(with = "crate::rig::material::serde_form", default)]
    pub material: Material,
    pub model: ModelSpec,
    pub max_jump_ratio: f64,
    /// Publish `/rig/profile`.
    pub profile: bool,
}

impl SolverConfig {
    pub fn identity(&self) -> NodeIdentity {
        self.graph.identity(&self.name)
    }

    /// The checks of the user's input: the node name and the model's options.
    pub fn validate(&self) -> Result<(), AppError> {
        self.identity().node_name()?;
        self.model.validate(self.gamma, self.material)?;
        Ok(())
    }

    /// The node's ROS 2 parameters (see [`crate::rig::params`]): what it runs with.
    pub fn parameters(&self) -> Declared {
        use crate::rig::params::*;
        let mut declared = vec![
            (GAMMA, ParamValue::Double(self.gamma)),
            (MODEL, ParamValue::String(self.model.kind().name().to_owned())),
        ];
        declared.extend(material_parameters(&self.material));
        if let Some(length) = self.model.length() {
            declared.push((LENGTH, ParamValue::Double(length)));
        }
        if let ModelSpec::Fem { config, accuracy } = &self.model {
            declared.push((RADIAL, ParamValue::Integer(config.radial_elements as i64)));
            declared.push((AXIAL, ParamValue::Integer(config.axial_elements as i64)));
            declared.push((GRADING, ParamValue::Double(config.axial_grading)));
            declared.push((ACCURACY, ParamValue::Double(accuracy.unwrap_or(0.0))));
        }
        declared.push((MAX_JUMP_RATIO, ParamValue::Double(self.max_jump_ratio)));
        declared.push((PUBLISH_PROFILE, ParamValue::Bool(self.profile && self.model.resolves_shape())));
        declared
    }

    /// The solver's command handling: the first cylinder is built now (so a model that cannot be
    /// built fails before any node starts), one more for each further rig (see `SolverCore`).
    pub fn core(&self) -> Result<SolverCore, AppError> {
        model_core(self.model, self.gamma, self.material, self.max_jump_ratio)
            .map(|core| core.with_profile(self.profile))
    }
}

/// The law's ROS 2 parameters: `law`, and its parameter if it has one.
fn material_parameters(material: &Material) -> Declared {
    use crate::rig::params::*;
    let mut declared = vec![(LAW, ParamValue::String(LawKind::of(material).name().to_owned()))];
    match MaterialData::from(*material) {
        MaterialData::NeoHookean => {}
        MaterialData::MooneyRivlin { i2_fraction } => {
            declared.push((I2_FRACTION, ParamValue::Double(i2_fraction)))
        }
        MaterialData::Gent { jm } => declared.push((JM, ParamValue::Double(jm))),
    }
    declared
}

/// A solver core for `spec` at `gamma` for cylinders of `material` (see [`SolverConfig::core`]).
pub fn model_core(
    spec: ModelSpec,
    gamma: f64,
    material: Material,
    max_jump_ratio: f64,
) -> Result<SolverCore, AppError> {
    let model = spec.build(gamma, material)?;
    Ok(SolverCore::new(model, max_jump_ratio)?.with_factory(Box::new(move || spec.build(gamma, material))))
}

/// The rig node's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    pub graph: Graph,
    pub name: String,
    /// Resolves `min` in the protocol.
    pub gamma: f64,
    /// With Gamma, resolves `min` (the law's zero-tension stretch) and bounds the stretches
    /// (Gent's locking); absent from a configuration: neo-Hookean.
    #[serde(with = "crate::rig::material::serde_form", default)]
    pub material: Material,
    /// The protocol to run; `None`: serve `RunProtocol` goals until stopped.
    pub protocol: Option<Protocol>,
    pub discovery_timeout_s: f64,
    pub answer_timeout_s: f64,
    pub settle_s: f64,
    /// Write the answers as CSV into this file (`-`: stdout).
    pub csv: Option<PathBuf>,
    /// Wait until a recorder too subscribes to the commands (`launch` records in the launcher).
    pub wait_for_recorder: bool,
}

/// The names the rig's waits have on the command line (the scene's are its `[ros]` keys).
pub const RIG_WAIT_FLAGS: [&str; 3] = ["--discovery-timeout", "--answer-timeout", "--settle"];

impl RigConfig {
    pub fn identity(&self) -> NodeIdentity {
        self.graph.identity(&self.name)
    }

    /// The node's ROS 2 parameters (see [`crate::rig::params`]): what it runs with.
    pub fn parameters(&self) -> Declared {
        use crate::rig::params::*;
        let mut declared = vec![(GAMMA, ParamValue::Double(self.gamma))];
        declared.extend(material_parameters(&self.material));
        declared.extend([
            (
                PROTOCOL,
                ParamValue::String(self.protocol.as_ref().map(Protocol::to_string).unwrap_or_default()),
            ),
            (DISCOVERY_TIMEOUT, ParamValue::Double(self.discovery_timeout_s)),
            (ANSWER_TIMEOUT, ParamValue::Double(self.answer_timeout_s)),
            (SETTLE, ParamValue::Double(self.settle_s)),
        ]);
        declared
    }

    /// The validated plan: the protocol's commands (`None`: the rig serves goals) and the rig's
    /// waits (`names` are what the caller calls the three waits, for the messages).
    pub fn plan(&self, names: [&'static str; 3]) -> Result<(Option<Vec<Command>>, RigOptions), AppError> {
        self.identity().node_name()?;
        // Gamma and the law were checked where they were typed; the theory says `min`.
        let theory = Theory::with_material(self.gamma, self.material)?;
        let commands = self.protocol.as_ref().map(|p| p.commands_for(&theory)).transpose()?;
        let options =
            RigOptions::from_seconds(self.discovery_timeout_s, self.answer_timeout_s, self.settle_s, names)?;
        Ok((commands, options))
    }
}

/// A watch channel that turns true on SIGINT/SIGTERM (spawned on the current runtime).
pub fn shutdown_on_signal() -> watch::Receiver<bool> {
    let (sender, receiver) = watch::channel(false);
    tokio::spawn(async move {
        termination_signal().await;
        let _ = sender.send(true);
    });
    receiver
}

/// `stretch-rig solver`: until Ctrl-C / SIGTERM.
pub fn run_solver_node(config: &SolverConfig) -> Result<SolverReport, AppError> {
    config.validate()?;
    let participant = config.graph.participant()?;
    let identity = config.identity();
    let core = config.core()?;
    let rt = runtime()?;
    let report = rt.block_on(async {
        let context = make_context(participant)?;
        log::info!("solver: Ctrl-C stops it");
        let report =
            run_solver_with(&context, &identity, core, &config.parameters(), shutdown_on_signal(), None)
                .await;
        drop(context);
        report
    })?;
    eprintln!("solver: stopped after {} answers, {} rejected commands", report.answered, report.rejected);
    Ok(report)
}

/// `stretch-rig rig`: the protocol's commands, the answers as CSV; rejected commands fail it.
/// Without a protocol: serves `RunProtocol` goals until Ctrl-C / SIGTERM.
pub fn run_rig_node(config: &RigConfig) -> Result<(), AppError> {
    let participant = config.graph.participant()?;
    let identity = config.identity();
    let (commands, options) = config.plan(RIG_WAIT_FLAGS)?;
    let Some(commands) = commands else {
        if config.csv.is_some() {
            return Err(AppError::CsvWithoutProtocol);
        }
        return serve_goals(config, participant, identity, options);
    };
    let mut out = CsvOut::new(config.csv.as_deref())?;
    let progress = Progress::new(commands.len() as u64, "commands");
    let rt = runtime()?;
    let answers = rt.block_on(async {
        let context = make_context(participant)?;
        // Under `launch` with recording, the launcher's recorder is the second subscriber to
        // wait for (an open gate makes the rig wait for both).
        let gate = config.wait_for_recorder.then(|| watch::channel(true).1);
        let answers = run_rig_with(
            &context,
            &identity,
            &commands,
            &options,
            &config.parameters(),
            shutdown_on_signal(),
            gate,
            |a| {
                out.row(a);
                progress.step(|| step_message(a));
            },
        )
        .await;
        drop(context);
        answers
    });
    drop(progress);
    summarize(&answers?, None)
}

/// The rig without a protocol: the `RunProtocol` action server (see
/// [`crate::ros::protocol_action`]), until Ctrl-C / SIGTERM.
fn serve_goals(
    config: &RigConfig,
    participant: ParticipantOptions,
    identity: NodeIdentity,
    options: RigOptions,
) -> Result<(), AppError> {
    let serve =
        ServeOptions { gamma: config.gamma, material: config.material, rig: options, recorded_in: None };
    let gamma = config.gamma;
    let plateau = move |commands: &[Command], states: &[RigState]| plateau_error(gamma, commands, states);
    let rt = runtime()?;
    let report = rt.block_on(async {
        let context = make_context(participant)?;
        let report = serve_run_protocol(
            &context,
            &identity,
            &config.parameters(),
            &serve,
            &plateau,
            shutdown_on_signal(),
        )
        .await;
        drop(context);
        report
    })?;
    eprintln!(
        "rig: stopped after {} goals ({} succeeded, {} canceled, {} aborted), {} rejected",
        report.accepted, report.succeeded, report.canceled, report.aborted, report.rejected
    );
    Ok(())
}

/// `stretch-rig record`: the recorder node alone, until Ctrl-C / SIGTERM.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordConfig {
    pub graph: Graph,
    /// Folder the bag folder `<scene>-<UTC time>/` goes into.
    pub bag_dir: PathBuf,
    pub scene: String,
}

pub fn run_record_node(config: &RecordConfig) -> Result<RecordReport, AppError> {
    let participant = config.graph.participant()?;
    let identity = config.graph.identity(DEFAULT_RECORDER_NODE);
    identity.node_name()?;
    let topics = rig_topics(&identity);
    let options =
        BagOptions { parent: config.bag_dir.clone(), scene: config.scene.clone(), run_config: None };
    let bag = BagWriter::create(&options, &topics)?;
    log::info!("recorder: recording {} topics into {}; Ctrl-C stops it", topics.len(), bag.dir().display());
    let rt = runtime()?;
    let report = rt.block_on(async {
        let context = make_context(participant)?;
        let (ready, _ready) = watch::channel(false);
        let report =
            run_recorder(&context, &identity, bag, &RecorderOptions::default(), ready, shutdown_on_signal())
                .await;
        drop(context);
        report
    })?;
    print_record_report(&report);
    Ok(report)
}
