//! `stretch-rig solver | rig | run | launch`: the ROS 2 nodes as processes.

use std::io::Write;
use std::process::{Child, Command as ProcessCommand, ExitStatus};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::watch;

use stretch_rig::physics::fem::FemConfig;
use stretch_rig::physics::model::TheoryModel;
use stretch_rig::record::recorder::{
    DEFAULT_RECORDER_NODE, RecordReport, RecorderOptions, rig_topics, run_recorder,
};
use stretch_rig::record::write::check_writable;
use stretch_rig::record::{BagOptions, BagWriter};
use stretch_rig::rig::core::{DEFAULT_MAX_JUMP_RATIO, ExpectedReaders, SolverCore};
use stretch_rig::rig::options::RigOptions;
use stretch_rig::rig::protocol::{DEFAULT_PROTOCOL, parse_protocol};
use stretch_rig::ros::rig::{Answer, run_rig, run_rig_gated};
use stretch_rig::ros::solver::{LINGER_MAX, SolverReport, run_solver, run_solver_lingering};
use stretch_rig::ros::{
    DEFAULT_NAMESPACE, DEFAULT_RIG_NODE, DEFAULT_SOLVER_NODE, NodeIdentity, ParticipantOptions, RosError,
    TOPIC_AMPLITUDE, TOPIC_PROFILE, TOPIC_STATE, TOPIC_TENSION, make_context, runtime, termination_signal,
};
use stretch_rig::scene::{
    DEFAULT_FEM_AXIAL, DEFAULT_FEM_RADIAL, DEFAULT_LENGTH, ModelSpec, Overrides, SCENE_ATTACHMENT,
    SCENE_METADATA, Scene,
};

use stretch_rig::viz::{BridgeHandle, BridgeOptions, BridgeTopics, RerunSink, wait_until_open};

use super::{CliError, parse_gamma};

/// The fidelity the solver node runs (more as they land; the node code does not change).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelKind {
    /// The closed-form phase-separation theory with its hysteresis predictor.
    Theory,
    /// The 1-D wall model on a cylinder of reference length --length (default 40 a, the paper's
    /// shortest FEM cylinder): finite walls, the early drop before lambda2, a profile per step.
    Wall1d,
    /// The axisymmetric incompressible neo-Hookean FEM on the same cylinder (Q2/P1-disc,
    /// default 2 x 40 elements): the full model, ~0.1-0.2 s per phase-separated command.
    Fem,
}

impl ModelKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::Theory => "theory",
            Self::Wall1d => "wall1d",
            Self::Fem => "fem",
        }
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct GraphArgs {
    /// Namespace of the nodes; the topics are relative to it (`/rig/stretch_command`, ...).
    #[arg(long, value_name = "NS", default_value = DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Use 127.0.0.1 only (as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST does).
    #[arg(long)]
    pub localhost_only: bool,
}

#[derive(Debug, Clone, clap::Args)]
pub struct SolverArgs {
    /// Elastocapillary number Gamma = gamma/(mu a) of the solver's cylinder.
    #[arg(long, short = 'g', value_name = "G", default_value = "10", value_parser = parse_gamma, allow_negative_numbers = true)]
    pub gamma: f64,
    /// Fidelity of the solver.
    #[arg(long, value_enum, default_value = "theory")]
    pub model: ModelKind,
    /// Largest stretch change of one command, as a factor either way; bigger jumps are rejected.
    #[arg(long, value_name = "RATIO", default_value_t = DEFAULT_MAX_JUMP_RATIO)]
    pub max_jump_ratio: f64,
    /// Node name of the solver.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_SOLVER_NODE)]
    pub solver_name: String,
    /// Reference length L/a of the wall1d and fem cylinders.
    #[arg(long, value_name = "L", default_value_t = DEFAULT_LENGTH)]
    pub length: f64,
    /// FEM elements across the radius.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_FEM_RADIAL)]
    pub radial: usize,
    /// FEM elements along L/2.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_FEM_AXIAL)]
    pub axial: usize,
    /// FEM axial grading (ratio of consecutive element lengths from the bead centre out).
    #[arg(long, value_name = "G", default_value_t = 1.0)]
    pub grading: f64,
    /// FEM: relative error target of tension and amplitude; the solver chooses and adapts the
    /// mesh (--radial, --axial and --grading are then unused).
    #[arg(long, value_name = "A", conflicts_with_all = ["radial", "axial", "grading"])]
    pub accuracy: Option<f64>,
    /// Publish no /rig/profile (and create no profile publisher).
    #[arg(long)]
    pub no_profile: bool,
}

impl SolverArgs {
    fn model_spec(&self) -> ModelSpec {
        match self.model {
            ModelKind::Theory => ModelSpec::Theory,
            ModelKind::Wall1d => ModelSpec::Wall1d { length: self.length },
            ModelKind::Fem => {
                let mut config = FemConfig::new(self.gamma, self.length, self.radial, self.axial);
                config.axial_grading = self.grading;
                ModelSpec::Fem { config, accuracy: self.accuracy }
            }
        }
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct RigArgs {
    /// Stretch protocol: `;`-joined segments `ramp:FROM:TO:STEP`, `cycle:FROM:TO:STEP`,
    /// `steps:L1,L2,...`, `hold:N`; `min` is the zero-tension stretch of --gamma.
    /// Repeat the option to append segments.
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub protocol: Vec<String>,
    /// Node name of the rig.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_RIG_NODE)]
    pub rig_name: String,
    /// Seconds to wait for the solver to be discovered.
    #[arg(long, value_name = "S", default_value_t = 15.0)]
    pub discovery_timeout: f64,
    /// Seconds to wait for each answer.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub answer_timeout: f64,
    /// Seconds to wait after discovery before the first command.
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub settle: f64,
    /// Also write the CSV rows into FILE.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<std::path::PathBuf>,
    /// Wait until a recorder too subscribes to the commands (`launch` records in the launcher).
    #[arg(long, hide = true)]
    pub wait_for_recorder: bool,
}

#[derive(Debug, clap::Args)]
pub struct SolverCommandArgs {
    #[command(flatten)]
    pub graph: GraphArgs,
    #[command(flatten)]
    pub solver: SolverArgs,
}

#[derive(Debug, clap::Args)]
pub struct RigCommandArgs {
    #[command(flatten)]
    pub graph: GraphArgs,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Gamma used to resolve `min` in the protocol (the solver has its own).
    #[arg(long, short = 'g', value_name = "G", default_value = "10", value_parser = parse_gamma, allow_negative_numbers = true)]
    pub gamma: f64,
}

/// `stretch-rig run | launch [SCENE]`: a scene, with the old flags as overrides.
#[derive(Debug, clap::Args)]
pub struct SceneRunArgs {
    /// Scene file (TOML, see launch_scripts/); default: the embedded default scene, the
    /// Gamma = 10 hysteresis cycle with the FEM, recorded, with its report.
    #[arg(value_name = "SCENE")]
    pub scene_file: Option<std::path::PathBuf>,
    /// Print the node graph, topics, model and outputs the scene would start; start nothing.
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub overrides: OverrideArgs,
    /// `--rerun SINK` (replaces [outputs] rerun).
    #[command(flatten)]
    pub rerun: stretch_rig::viz::RerunArgs,
}

impl SceneRunArgs {
    /// The Rerun bridge's sink: `--rerun`, else the scene's `[outputs] rerun`.
    fn rerun_sink(&self, scene: &Scene) -> Option<RerunSink> {
        self.rerun.rerun.clone().or_else(|| scene.outputs.rerun.sink())
    }
}

/// The readers of the solver's topics in a one-process run: the rig (state), the recorder (the
/// topics the scene records) and the Rerun bridge (state and profile).
fn expected_readers(scene: &Scene, bridge: bool) -> ExpectedReaders {
    let recorded =
        |topic: &str| usize::from(scene.outputs.record && scene.outputs.topics.iter().any(|t| t == topic));
    let profile_published = scene.outputs.profile || bridge;
    ExpectedReaders {
        state: 1 + recorded(TOPIC_STATE) + usize::from(bridge),
        tension: recorded(TOPIC_TENSION),
        amplitude: recorded(TOPIC_AMPLITUDE),
        profile: if profile_published { recorded(TOPIC_PROFILE) + usize::from(bridge) } else { 0 },
    }
}

/// Starts the Rerun bridge of a run (before any other node, so an .rrd that cannot be created
/// fails before anything else is started or written).
fn start_bridge(
    sink: Option<&RerunSink>,
    scene: &Scene,
    participant: ParticipantOptions,
) -> Result<Option<BridgeHandle>, CliError> {
    let Some(sink) = sink else { return Ok(None) };
    let options = BridgeOptions {
        participant,
        namespace: scene.ros.namespace.clone(),
        topics: BridgeTopics::Outputs,
        recording_name: scene.name.clone(),
    };
    Ok(Some(BridgeHandle::start(sink, &options)?))
}

/// Command-line values that replace the scene's.
#[derive(Debug, Clone, clap::Args)]
pub struct OverrideArgs {
    /// Elastocapillary number Gamma = gamma/(mu a) (replaces [cylinder]).
    #[arg(long, short = 'g', value_name = "G", value_parser = parse_gamma, allow_negative_numbers = true)]
    pub gamma: Option<f64>,
    /// Fidelity of the solver (replaces [model] kind; the scene's mesh options are dropped).
    #[arg(long, value_enum)]
    pub model: Option<ModelKind>,
    /// Largest stretch change of one command, as a factor either way.
    #[arg(long, value_name = "RATIO")]
    pub max_jump_ratio: Option<f64>,
    /// Stretch protocol (replaces [protocol]): `;`-joined `ramp:FROM:TO:STEP`,
    /// `cycle:FROM:TO:STEP`, `steps:L1,L2,...`, `hold:N`; repeat to append.
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true)]
    pub protocol: Vec<String>,
    /// Namespace of the nodes.
    #[arg(long, value_name = "NS")]
    pub namespace: Option<String>,
    /// Use 127.0.0.1 only (as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST does).
    #[arg(long)]
    pub localhost_only: bool,
    #[arg(long, value_name = "NAME")]
    pub rig_name: Option<String>,
    #[arg(long, value_name = "NAME")]
    pub solver_name: Option<String>,
    /// Seconds to wait for the solver to be discovered.
    #[arg(long, value_name = "S")]
    pub discovery_timeout: Option<f64>,
    /// Seconds to wait for each answer.
    #[arg(long, value_name = "S")]
    pub answer_timeout: Option<f64>,
    /// Seconds to wait after discovery before the first command.
    #[arg(long, value_name = "S")]
    pub settle: Option<f64>,
    /// Do not record (replaces [outputs] record).
    #[arg(long)]
    pub no_record: bool,
    /// Folder the bag folder `<scene>-<UTC time>/` goes into.
    #[arg(long, value_name = "DIR")]
    pub bag_dir: Option<std::path::PathBuf>,
    /// Scene name (the bag is `<DIR>/<NAME>-<UTC time>/<NAME>_0.mcap`).
    #[arg(long = "scene", value_name = "NAME")]
    pub scene_name: Option<String>,
    /// Write no report (replaces [outputs] report).
    #[arg(long)]
    pub no_report: bool,
}

impl OverrideArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            gamma: self.gamma,
            model: self.model.map(|m| m.name().to_owned()),
            max_jump_ratio: self.max_jump_ratio,
            protocol: self.protocol.clone(),
            namespace: self.namespace.clone(),
            localhost_only: self.localhost_only,
            rig_name: self.rig_name.clone(),
            solver_name: self.solver_name.clone(),
            settle_s: self.settle,
            discovery_timeout_s: self.discovery_timeout,
            answer_timeout_s: self.answer_timeout,
            no_record: self.no_record,
            bag_dir: self.bag_dir.clone(),
            name: self.scene_name.clone(),
            no_report: self.no_report,
        }
    }
}

/// The scene of `run` / `launch` / `report`, validated: a bad one is a usage error (exit 2)
/// before anything starts or is written.
pub fn load_scene(file: Option<&std::path::Path>, overrides: &Overrides) -> Result<Scene, CliError> {
    let scene = match file {
        Some(path) => Scene::load(path, overrides),
        None => Scene::default_scene(overrides),
    }
    .map_err(|e| CliError::Usage(e.to_string()))?;
    Ok(scene)
}

/// The DDS participant options of a scene: its domain (else `ROS_DOMAIN_ID`) and range.
fn scene_participant(scene: &Scene) -> Result<ParticipantOptions, CliError> {
    let mut options = ParticipantOptions::from_env(scene.ros.localhost_only)?;
    if let Some(domain) = scene.ros.domain_id {
        options.domain_id = domain;
    }
    Ok(options)
}

/// The bag of a scene, with the scene text and the resolved configuration attached. The folder
/// was checked before (so a failure here is exit 1, and leaves nothing behind).
fn create_scene_bag(scene: &Scene, recorder: &NodeIdentity) -> Result<BagWriter, CliError> {
    let topics: Vec<_> = rig_topics(recorder)
        .into_iter()
        .filter(|t| scene.outputs.topics.iter().any(|name| recorder.topic_path(name) == t.topic))
        .collect();
    let options = BagOptions {
        parent: scene.outputs.bag_dir.clone(),
        scene: scene.name.clone(),
        run_config: Some(scene.config_json()),
    };
    let mut bag = BagWriter::create(&options, &topics).map_err(bag_error)?;
    if let Err(e) = bag.attach(
        SCENE_ATTACHMENT,
        "application/toml",
        scene.text.as_bytes(),
        Some((SCENE_METADATA, scene.metadata())),
    ) {
        let dir = bag.dir().to_owned();
        drop(bag);
        let _ = std::fs::remove_dir_all(dir);
        return Err(bag_error(e));
    }
    Ok(bag)
}

/// Writes the scene's report (if it asks for one) from a run's answers.
fn write_scene_report(scene: &Scene, record: stretch_rig::report::RunRecord) -> Result<(), CliError> {
    let Some(dir) = &scene.outputs.report else { return Ok(()) };
    let written = stretch_rig::report::write(&record, dir).map_err(|e| CliError::Bag(e.to_string()))?;
    for path in written {
        eprintln!("report: {}", path.display());
    }
    Ok(())
}

/// The recorder of a scene, when it records (`None` when it does not): runs until `stopped`,
/// then drains what is still in flight and closes the bag; `done` becomes true when it has (at
/// once when it does not record).
async fn record_if_asked(
    bag: Option<BagWriter>,
    context: Option<&ros2_client::Context>,
    identity: &NodeIdentity,
    ready: watch::Sender<bool>,
    stopped: watch::Receiver<bool>,
    done: watch::Sender<bool>,
) -> Option<Result<RecordReport, RosError>> {
    let recorded = match (bag, context) {
        (Some(bag), Some(context)) => {
            Some(run_recorder(context, identity, bag, &RecorderOptions::default(), ready, stopped).await)
        }
        _ => None,
    };
    let _ = done.send(true);
    recorded
}

/// `stretch-rig record`: the recorder node alone, until Ctrl-C / SIGTERM.
#[derive(Debug, clap::Args)]
pub struct RecordCommandArgs {
    #[command(flatten)]
    pub graph: GraphArgs,
    /// Folder the bag folder `<scene>-<UTC time>/` goes into (created if missing).
    #[arg(long, value_name = "DIR", default_value = "bags")]
    pub bag_dir: std::path::PathBuf,
    /// Scene name: the bag is `<DIR>/<scene>-<UTC time>/<scene>_0.mcap`.
    #[arg(long, value_name = "NAME", default_value = "record")]
    pub scene: String,
}

fn bag_error(error: stretch_rig::record::BagError) -> CliError {
    CliError::Bag(error.to_string())
}

pub fn run_record_command(args: &RecordCommandArgs) -> Result<(), CliError> {
    let participant = ParticipantOptions::from_env(args.graph.localhost_only)?;
    let identity = NodeIdentity::new(&args.graph.namespace, DEFAULT_RECORDER_NODE);
    identity.node_name()?;
    let topics = rig_topics(&identity);
    let options = BagOptions { parent: args.bag_dir.clone(), scene: args.scene.clone(), run_config: None };
    let bag = BagWriter::create(&options, &topics).map_err(bag_error)?;
    eprintln!("recorder: recording {} topics into {}; Ctrl-C stops it", topics.len(), bag.dir().display());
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
    Ok(())
}

/// Removes the bag of a failed run when it holds no message at all (a run that failed before its
/// first command leaves nothing behind; a bag with messages is kept: it shows what happened).
fn discard_empty_bag(report: &RecordReport) {
    if report.total() == 0 && std::fs::remove_dir_all(&report.bag).is_ok() {
        eprintln!("recorder: removed the empty bag {} of the failed run", report.bag.display());
    }
}

fn print_record_report(report: &RecordReport) {
    let counts: Vec<String> = report.counts.iter().map(|(topic, n)| format!("{topic} {n}")).collect();
    eprintln!("recorder: {} messages in {} ({})", report.total(), report.bag.display(), counts.join(", "));
}

impl From<stretch_rig::rig::core::CoreError> for CliError {
    fn from(error: stretch_rig::rig::core::CoreError) -> Self {
        CliError::Usage(error.to_string())
    }
}

impl From<RosError> for CliError {
    fn from(error: RosError) -> Self {
        match error {
            RosError::Config(message) => CliError::Usage(message),
            other => CliError::Ros(other.to_string()),
        }
    }
}

/// The rig's waits of a scene (checked at load already; checked again so a scene built in code
/// cannot bypass the limits).
fn scene_rig_options(scene: &Scene) -> Result<RigOptions, CliError> {
    RigOptions::from_seconds(
        scene.ros.discovery_timeout_s,
        scene.ros.answer_timeout_s,
        scene.ros.settle_s,
        ["[ros] discovery_timeout_s", "[ros] answer_timeout_s", "[ros] settle_s"],
    )
    .map_err(|e| CliError::Usage(e.to_string()))
}

/// The solver's command handling for `spec`: the first cylinder is built now (so a bad model is
/// a usage error before any node starts), one more for each further rig (see `SolverCore`).
fn model_core(spec: ModelSpec, gamma: f64, max_jump_ratio: f64) -> Result<SolverCore, CliError> {
    let model = spec.build(gamma).map_err(CliError::Usage)?;
    Ok(SolverCore::new(model, max_jump_ratio)?.with_factory(Box::new(move || spec.build(gamma))))
}

fn solver_core(args: &SolverArgs) -> Result<SolverCore, CliError> {
    Ok(model_core(args.model_spec(), args.gamma, args.max_jump_ratio)?.with_profile(!args.no_profile))
}

fn rig_plan(args: &RigArgs, gamma: f64) -> Result<(Vec<f64>, RigOptions), CliError> {
    let text = if args.protocol.is_empty() { DEFAULT_PROTOCOL.to_owned() } else { args.protocol.join(";") };
    let stretches = parse_protocol(&text, gamma).map_err(|e| CliError::Usage(e.to_string()))?;
    let options = RigOptions::from_seconds(
        args.discovery_timeout,
        args.answer_timeout,
        args.settle,
        ["--discovery-timeout", "--answer-timeout", "--settle"],
    )
    .map_err(|e| CliError::Usage(e.to_string()))?;
    Ok((stretches, options))
}

/// A watch channel that turns true on SIGINT/SIGTERM (spawned on the current runtime).
fn shutdown_on_signal() -> watch::Receiver<bool> {
    let (sender, receiver) = watch::channel(false);
    tokio::spawn(async move {
        termination_signal().await;
        let _ = sender.send(true);
    });
    receiver
}

pub fn run_solver_command(args: &SolverCommandArgs) -> Result<(), CliError> {
    let participant = ParticipantOptions::from_env(args.graph.localhost_only)?;
    let identity = NodeIdentity::new(&args.graph.namespace, &args.solver.solver_name);
    identity.node_name()?;
    let core = solver_core(&args.solver)?;
    let rt = runtime()?;
    let report = rt.block_on(async {
        let context = make_context(participant)?;
        eprintln!(
            "solver: {} model, Gamma = {}, node {} on domain {}{}; Ctrl-C stops it",
            core.model_name(),
            core.gamma(),
            identity.topic_path(&identity.name),
            context.domain_id(),
            if participant.localhost_only { ", localhost only" } else { "" },
        );
        let report = run_solver(&context, &identity, core, shutdown_on_signal()).await;
        drop(context);
        report
    })?;
    eprintln!("solver: stopped after {} answers, {} rejected commands", report.answered, report.rejected);
    Ok(())
}

pub fn run_rig_command(args: &RigCommandArgs) -> Result<(), CliError> {
    let participant = ParticipantOptions::from_env(args.graph.localhost_only)?;
    let identity = NodeIdentity::new(&args.graph.namespace, &args.rig.rig_name);
    identity.node_name()?;
    let (stretches, options) = rig_plan(&args.rig, args.gamma)?;
    let mut out = CsvOut::new(args.rig.csv.as_deref())?;
    let rt = runtime()?;
    let answers = rt.block_on(async {
        let context = make_context(participant)?;
        // Under `launch` with recording, the launcher's recorder is the second subscriber to
        // wait for (an open gate makes the rig wait for both).
        let gate = args.rig.wait_for_recorder.then(|| watch::channel(true).1);
        let answers =
            run_rig_gated(&context, &identity, &stretches, &options, shutdown_on_signal(), gate, |a| {
                out.row(a)
            })
            .await;
        drop(context);
        answers
    })?;
    summarize(&answers, None)
}

/// What `run` and `launch` do before starting anything: load and validate the scene (`--dry-run`
/// prints it and stops: `None`), print its notes, resolve the Rerun sink (refused in a build
/// without the feature) and check the bag folder.
fn prepare_scene(args: &SceneRunArgs, launch: bool) -> Result<Option<(Scene, Option<RerunSink>)>, CliError> {
    let scene = load_scene(args.scene_file.as_deref(), &args.overrides.overrides())?;
    if args.dry_run {
        print!("{}", scene.describe(launch));
        return Ok(None);
    }
    for note in &scene.notes {
        eprintln!("scene: {note}");
    }
    let sink = args.rerun_sink(&scene);
    if sink.is_some() && !cfg!(feature = "rerun") {
        return Err(stretch_rig::viz::VizError::NotBuilt.into());
    }
    if scene.outputs.record {
        check_writable(&scene.outputs.bag_dir).map_err(bag_error)?;
    }
    Ok(Some((scene, sink)))
}

pub fn run_scene_command(args: &SceneRunArgs) -> Result<(), CliError> {
    let Some((scene, sink)) = prepare_scene(args, false)? else { return Ok(()) };
    let participant = scene_participant(&scene)?;
    let rig_identity = NodeIdentity::new(&scene.ros.namespace, &scene.ros.rig_name);
    let solver_identity = NodeIdentity::new(&scene.ros.namespace, &scene.ros.solver_name);
    let recorder_identity = NodeIdentity::new(&scene.ros.namespace, DEFAULT_RECORDER_NODE);
    rig_identity.node_name()?;
    solver_identity.node_name()?;
    let options = scene_rig_options(&scene)?;
    let stretches = scene.stretches.clone();
    // The bag folder was checked before the model is built; the bag is created before any node
    // starts.
    // The bridge draws the shapes from /rig/profile.
    let core = model_core(scene.model, scene.gamma, scene.max_jump_ratio)?
        .with_profile(scene.outputs.profile || sink.is_some())
        .with_expected_readers(expected_readers(&scene, sink.is_some()));
    // The CSV file next (cheap, and it prints the header), the Rerun sink, the bag last.
    let mut out = CsvOut::new(scene.outputs.csv.as_deref())?;
    let bridge = start_bridge(sink.as_ref(), &scene, participant)?;
    let bag = if scene.outputs.record { Some(create_scene_bag(&scene, &recorder_identity)?) } else { None };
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
        // The rig stops on a signal; the solver on a signal or when the rig is done; the
        // recorder after both (it drains what is still in flight).
        let (interrupt, interrupted) = watch::channel(false);
        let (stop, stopped) = watch::channel(false);
        let (stop_recorder, recorder_stopped) = watch::channel(false);
        let (ready, gate) = watch::channel(false);
        let stop = Arc::new(stop);
        let stop_on_signal = Arc::clone(&stop);
        let signals = tokio::spawn(async move {
            termination_signal().await;
            let _ = interrupt.send(true);
            let _ = stop_on_signal.send(true);
        });
        // The solver keeps its writers until the recorder has drained (reliable repairs of the
        // last answers need the writers' histories).
        let (release, released) = watch::channel(false);
        let recorder = record_if_asked(
            bag,
            recorder_context.as_ref(),
            &recorder_identity,
            ready,
            recorder_stopped,
            release,
        );
        let gate = recorder_context.as_ref().map(|_| gate);
        let bridge_ready = bridge.as_ref().map(|b| b.ready());
        let stop_recorder = &stop_recorder;
        let solver = async {
            let report =
                run_solver_lingering(&solver_context, &solver_identity, core, stopped, Some(released)).await;
            let _ = stop_recorder.send(true);
            report
        };
        let rig = async {
            // The Rerun bridge has matched the solver's writers before the first command.
            wait_until_open(bridge_ready, options.discovery_timeout).await;
            let answers =
                run_rig_gated(&rig_context, &rig_identity, &stretches, &options, interrupted, gate, |a| {
                    out.row(a)
                })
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
    let record = stretch_rig::report::RunRecord {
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
        model: scene.model.kind().to_owned(),
        model_detail: Some(scene.model.describe()),
        states: answers.iter().map(|a| a.state.clone()).collect(),
        figures: scene.outputs.figures.clone(),
        wall_time_s: Some(started.elapsed().as_secs_f64()),
    };
    write_scene_report(&scene, record)?;
    summary
}

/// CSV rows on stdout (and into the scene's CSV file), one per answer, written as they arrive.
struct CsvOut {
    out: std::io::Stdout,
    file: Option<std::io::BufWriter<std::fs::File>>,
    failed: bool,
}

const CSV_HEADER: &str = "seq,commanded,stretch,tension,amplitude,bead_fraction,phase,model,solve_time_us,\
                          round_trip_us,tension_error_estimate,amplitude_error_estimate,error";

impl CsvOut {
    /// Creates the CSV file (and its folder) first: an unwritable path fails before any node.
    fn new(file: Option<&std::path::Path>) -> Result<Self, CliError> {
        let file = match file {
            None => None,
            Some(path) => {
                if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                    std::fs::create_dir_all(parent).map_err(|e| {
                        CliError::Bag(format!("cannot create the CSV folder {}: {e}", parent.display()))
                    })?;
                }
                let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(|e| {
                    CliError::Bag(format!("cannot write the CSV file {}: {e}", path.display()))
                })?);
                writeln!(f, "{CSV_HEADER}")?;
                Some(f)
            }
        };
        let mut out = std::io::stdout();
        let failed = writeln!(out, "{CSV_HEADER}").is_err();
        Ok(Self { out, file, failed })
    }

    fn row(&mut self, answer: &Answer) {
        let s = &answer.state;
        let row = format!(
            "{},{},{},{},{},{},{},{},{:.3},{:.1},{},{},{}",
            s.seq,
            answer.commanded,
            s.stretch,
            s.tension,
            s.amplitude,
            s.bead_fraction,
            s.phase_name(),
            s.model,
            s.solve_time * 1e6,
            answer.round_trip.as_secs_f64() * 1e6,
            s.tension_error_estimate,
            s.amplitude_error_estimate,
            csv_field(&s.error),
        );
        self.failed |= writeln!(self.out, "{row}").is_err();
        if let Some(file) = self.file.as_mut() {
            self.failed |= writeln!(file, "{row}").and_then(|_| file.flush()).is_err();
        }
    }
}

/// A CSV field, quoted (RFC 4180) when it holds a comma, a quote or a newline.
pub(super) fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_owned()
    }
}

/// Percentile (nearest rank) of sorted values.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn summarize(answers: &[Answer], report: Option<SolverReport>) -> Result<(), CliError> {
    let rejected: Vec<&Answer> = answers.iter().filter(|a| a.state.is_error()).collect();
    let mut trips: Vec<f64> = answers.iter().map(|a| a.round_trip.as_secs_f64() * 1e6).collect();
    trips.sort_by(f64::total_cmp);
    eprintln!(
        "rig: {} commands answered ({} rejected); round trip p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        answers.len(),
        rejected.len(),
        percentile(&trips, 50.0),
        percentile(&trips, 99.0),
        trips.last().copied().unwrap_or(f64::NAN),
    );
    if let Some(report) = report {
        eprintln!("solver: {} answers, {} rejected commands", report.answered, report.rejected);
    }
    std::io::stdout().flush()?;
    match rejected.first() {
        None => Ok(()),
        Some(first) => Err(CliError::Ros(format!(
            "the solver rejected {} of {} commands; first: seq {}: {}",
            rejected.len(),
            answers.len(),
            first.state.seq,
            first.state.error
        ))),
    }
}

/// `stretch-rig launch`: the solver and the rig as two child processes of this one, and the
/// recorder (when the scene records) in this process. The rig's end stops the solver, then the
/// recorder drains and closes the bag; SIGINT/SIGTERM stop both children first; children also
/// get SIGTERM if this process dies (PR_SET_PDEATHSIG), so none is left behind.
pub fn run_launch_command(args: &SceneRunArgs) -> Result<(), CliError> {
    // Everything is validated here, so a bad scene fails before any process starts.
    let Some((scene, sink)) = prepare_scene(args, true)? else { return Ok(()) };
    let participant = scene_participant(&scene)?;
    // Everything a child would check is checked here, before any child, bag or bridge exists.
    let rig_options = scene_rig_options(&scene)?;
    NodeIdentity::new(&scene.ros.namespace, &scene.ros.rig_name).node_name()?;
    NodeIdentity::new(&scene.ros.namespace, &scene.ros.solver_name).node_name()?;
    model_core(scene.model, scene.gamma, scene.max_jump_ratio)?;
    let recorder_identity = NodeIdentity::new(&scene.ros.namespace, DEFAULT_RECORDER_NODE);
    // The Rerun bridge runs in the launcher, like the recorder (no extra process).
    let bridge = start_bridge(sink.as_ref(), &scene, participant)?;
    let bag = if scene.outputs.record { Some(create_scene_bag(&scene, &recorder_identity)?) } else { None };

    let exe = std::env::current_exe()
        .map_err(|e| CliError::Ros(format!("cannot find this program's path to start the nodes: {e}")))?;
    let mut graph = vec!["--namespace".to_owned(), scene.ros.namespace.clone()];
    if participant.localhost_only {
        graph.push("--localhost-only".into());
    }
    let mut solver_args = vec!["solver".to_owned()];
    solver_args.extend(graph.iter().cloned());
    solver_args.extend([
        "--gamma".into(),
        scene.gamma.to_string(),
        "--model".into(),
        scene.model.kind().into(),
        "--max-jump-ratio".into(),
        scene.max_jump_ratio.to_string(),
        "--solver-name".into(),
        scene.ros.solver_name.clone(),
    ]);
    match scene.model {
        ModelSpec::Theory => {}
        ModelSpec::Wall1d { length } => solver_args.extend(["--length".into(), length.to_string()]),
        ModelSpec::Fem { config, accuracy: Some(accuracy) } => solver_args.extend([
            "--length".into(),
            config.length.to_string(),
            "--accuracy".into(),
            accuracy.to_string(),
        ]),
        ModelSpec::Fem { config, accuracy: None } => solver_args.extend([
            "--length".into(),
            config.length.to_string(),
            "--radial".into(),
            config.radial_elements.to_string(),
            "--axial".into(),
            config.axial_elements.to_string(),
            "--grading".into(),
            config.axial_grading.to_string(),
        ]),
    }
    if !scene.outputs.profile && bridge.is_none() {
        solver_args.push("--no-profile".into());
    }
    let mut rig_args = vec!["rig".to_owned()];
    rig_args.extend(graph);
    rig_args.extend([
        "--gamma".into(),
        scene.gamma.to_string(),
        "--rig-name".into(),
        scene.ros.rig_name.clone(),
        "--discovery-timeout".into(),
        scene.ros.discovery_timeout_s.to_string(),
        "--answer-timeout".into(),
        scene.ros.answer_timeout_s.to_string(),
        "--settle".into(),
        scene.ros.settle_s.to_string(),
        format!("--protocol={}", scene.protocol),
    ]);
    if let Some(csv) = &scene.outputs.csv {
        rig_args.extend(["--csv".into(), csv.display().to_string()]);
    }
    if bag.is_some() {
        rig_args.push("--wait-for-recorder".into());
    }
    let domain = participant.domain_id.to_string();
    let rt = runtime()?;
    let mut solver = spawn_child(&exe, &solver_args, &domain)?;
    // The bridge sees the solver's first answer: the rig starts once it has matched the solver.
    if let Some(bridge) = &bridge {
        if !rt.block_on(wait_until_open(Some(bridge.ready()), rig_options.discovery_timeout)) {
            eprintln!("launch: the Rerun bridge has not seen the solver yet; starting the rig anyway");
        }
    }
    let mut rig = match spawn_child(&exe, &rig_args, &domain) {
        Ok(child) => child,
        Err(e) => {
            stop_children(&mut [&mut solver]);
            return Err(e);
        }
    };
    eprintln!("launch: solver pid {}, rig pid {}", solver.id(), rig.id());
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
        let (stop_recorder, recorder_stopped) = watch::channel(false);
        let (ready, _ready) = watch::channel(false);
        let (recorder_done, mut recorder_finished) = watch::channel(false);
        let recorder = record_if_asked(
            bag,
            recorder_context.as_ref(),
            &recorder_identity,
            ready,
            recorder_stopped,
            recorder_done,
        );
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
    let bag_dir = match recorded {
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
        return Err(CliError::Ros("interrupted; the solver and the rig were stopped".into()));
    }
    // A rig that ran but had commands rejected exits 1: its report (from the bag) still lists
    // them, then the launch fails too.
    let rig_outcome = match statuses[0] {
        Some(status) if status.success() => Ok(()),
        Some(status) if status.code() == Some(1) => Err(CliError::Ros(format!("the rig failed ({status})"))),
        Some(status) => return Err(CliError::Ros(format!("the rig failed ({status})"))),
        None => return Err(CliError::Ros("the rig's exit status is unknown".into())),
    };
    // The rig's answers are in the bag (the children keep their own), so the report reads it.
    match (&scene.outputs.report, bag_dir) {
        (Some(_), Some(dir)) => {
            let record = stretch_rig::report::from_bag(&dir).map_err(|e| CliError::Bag(e.to_string()))?;
            write_scene_report(&scene, record)?;
        }
        (Some(_), None) => {
            eprintln!(
                "launch: no report: the scene does not record, and the answers stay in the rig process"
            );
        }
        _ => {}
    }
    rig_outcome
}

fn spawn_child(exe: &std::path::Path, args: &[String], domain_id: &str) -> Result<Child, CliError> {
    use std::os::unix::process::CommandExt;
    let mut command = ProcessCommand::new(exe);
    command.args(args).env("ROS_DOMAIN_ID", domain_id);
    // SAFETY: prctl is async-signal-safe; it only sets this child's parent-death signal.
    unsafe {
        command.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) == -1 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    command.spawn().map_err(|e| CliError::Ros(format!("cannot start `{} {}`: {e}", exe.display(), args[0])))
}

/// SIGTERM to every child still running, a wait of up to 5 s for a clean exit (each closes its
/// participant), then SIGKILL for any that did not stop. Returns each child's status.
fn stop_children(children: &mut [&mut Child]) -> Vec<Option<ExitStatus>> {
    for child in children.iter_mut() {
        if let Ok(None) = child.try_wait()
            && let Ok(pid) = i32::try_from(child.id())
        {
            // SAFETY: kill(2) on our own child's pid, which is not reaped yet (try_wait said so).
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
        }
    }
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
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
                        eprintln!("launch: pid {} did not stop within 5 s; killing it", child.id());
                        let _ = child.kill();
                        break child.wait().ok();
                    }
                    Err(_) => break None,
                }
            }
        })
        .collect()
}

/// `stretch-rig bench ros`: both nodes in this process on loopback, theory model at Gamma = 10.
pub fn bench_ros(count: usize, window: usize) -> Result<(), CliError> {
    let participant = ParticipantOptions { localhost_only: true, ..ParticipantOptions::from_env(true)? };
    // Small steps inside (lambda_min, 3]: every command is accepted and cheap.
    let stretches: Vec<f64> = (0..count).map(|i| 1.0 + (i % 200) as f64 * 0.01).collect();
    let rt = runtime()?;
    let measure = |window: usize| -> Result<(Vec<Answer>, Duration), CliError> {
        let options = RigOptions { window, ..RigOptions::default() };
        Ok(rt.block_on(async {
            let solver_context = make_context(participant)?;
            let rig_context = make_context(participant)?;
            let core = SolverCore::new(
                Box::new(TheoryModel::new(10.0).map_err(|e| RosError::Config(e.to_string()))?),
                10.0,
            )
            .map_err(|e| RosError::Config(e.to_string()))?;
            let (stop, stopped) = watch::channel(false);
            let (_interrupt, interrupted) = watch::channel(false);
            let solver_identity = NodeIdentity::new(DEFAULT_NAMESPACE, DEFAULT_SOLVER_NODE);
            let rig_identity = NodeIdentity::new(DEFAULT_NAMESPACE, DEFAULT_RIG_NODE);
            let solver = run_solver(&solver_context, &solver_identity, core, stopped);
            let rig = async {
                let mut first: Option<std::time::Instant> = None;
                let mut last = std::time::Instant::now();
                let answers = run_rig(&rig_context, &rig_identity, &stretches, &options, interrupted, |_| {
                    last = std::time::Instant::now();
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
    };
    println!("ROS 2 round trip (theory model, Gamma = 10, loopback, one participant per node)");
    let (answers, _) = measure(1)?;
    let us = |f: &dyn Fn(&Answer) -> f64| {
        let mut values: Vec<f64> = answers.iter().map(f).collect();
        values.sort_by(f64::total_cmp);
        values
    };
    let trips = us(&|a| a.round_trip.as_secs_f64() * 1e6);
    let transport = us(&|a| (a.round_trip.as_secs_f64() - a.state.solve_time) * 1e6);
    let solves = us(&|a| a.state.solve_time * 1e6);
    println!(
        "{:<34} {:>10} {:>10} {:>10}",
        format!("{count} commands, 1 in flight"),
        "p50 [us]",
        "p99 [us]",
        "max [us]"
    );
    for (name, values) in [("round trip", &trips), ("round trip minus solve", &transport), ("solve", &solves)]
    {
        println!(
            "{:<34} {:>10.1} {:>10.1} {:>10.1}",
            name,
            percentile(values, 50.0),
            percentile(values, 99.0),
            values.last().copied().unwrap_or(f64::NAN)
        );
    }
    println!("target: round trip p50 < 200 us, p99 < 1000 us");
    let (answers, elapsed) = measure(window)?;
    let rate = (answers.len().saturating_sub(1)) as f64 / elapsed.as_secs_f64();
    println!(
        "RigState throughput, {window} commands in flight: {rate:.0} states/s ({} states)",
        answers.len()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let values: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&values, 50.0), 50.0);
        assert_eq!(percentile(&values, 99.0), 99.0);
        assert_eq!(percentile(&values, 100.0), 100.0);
        assert!(percentile(&[], 50.0).is_nan());
    }
}
