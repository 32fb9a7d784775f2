//! `stretch-rig solver | rig | record | run | launch`: the flags of the ROS 2 commands, each
//! defined once (in the groups below, flattened where a command takes them) with its default a
//! named constant of the library, and their conversion into the application's typed
//! configurations. The commands themselves are [`stretch_rig::app`].

use std::path::PathBuf;

use stretch_rig::app::graph::SceneRun;
use stretch_rig::app::launch::launch_scene;
use stretch_rig::app::nodes::{Graph, RecordConfig, RigConfig, SolverConfig};
use stretch_rig::app::run::run_scene;
use stretch_rig::app::{AppError, nodes};
use stretch_rig::physics::material::Material;
use stretch_rig::rig::core::DEFAULT_MAX_JUMP_RATIO;
use stretch_rig::rig::material::{LawKind, material_from};
use stretch_rig::rig::model::{
    DEFAULT_FEM_ACCURACY, DEFAULT_FEM_AXIAL, DEFAULT_FEM_GRADING, DEFAULT_FEM_RADIAL, DEFAULT_GAMMA,
    DEFAULT_LENGTH, ModelKind, ModelSpec,
};
use stretch_rig::rig::options::{DEFAULT_ANSWER_TIMEOUT_S, DEFAULT_DISCOVERY_TIMEOUT_S, DEFAULT_SETTLE_S};
use stretch_rig::rig::params;
use stretch_rig::rig::protocol::{DEFAULT_PROTOCOL, Protocol};
use stretch_rig::ros::{DEFAULT_NAMESPACE, DEFAULT_RIG_NODE, DEFAULT_SOLVER_NODE};
use stretch_rig::scene::{DEFAULT_BAG_DIR, Overrides, Scene};

use super::{CliError, parse_gamma};

/// The help of an option whose default is a library constant: the text and `[default: ...]`
/// (for a scene override: the node's default; the scene's value wins over it).
fn with_default(text: &str, default: impl std::fmt::Display) -> String {
    format!("{text} [default: {default}]")
}

/// Where the nodes live on the graph (every ROS 2 command).
#[derive(Debug, Clone, clap::Args)]
pub struct GraphArgs {
    #[arg(long, value_name = "NS", help = with_default(
        "Namespace of the nodes; the topics are relative to it (`/rig/stretch_command`, ...)",
        DEFAULT_NAMESPACE,
    ))]
    pub namespace: Option<String>,
    /// Use 127.0.0.1 only (as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST does).
    #[arg(long)]
    pub localhost_only: bool,
}

impl GraphArgs {
    fn graph(&self) -> Graph {
        Graph {
            namespace: self.namespace.clone().unwrap_or_else(|| DEFAULT_NAMESPACE.to_owned()),
            localhost_only: self.localhost_only,
        }
    }
}

/// The elastocapillary number (the solver's cylinder; the rig resolves `min` with it).
#[derive(Debug, Clone, clap::Args)]
pub struct GammaArg {
    #[arg(long, short = 'g', value_name = "G", value_parser = parse_gamma, allow_negative_numbers = true,
          help = with_default(params::GAMMA.description, DEFAULT_GAMMA))]
    pub gamma: Option<f64>,
}

impl GammaArg {
    fn gamma(&self) -> f64 {
        self.gamma.unwrap_or(DEFAULT_GAMMA)
    }
}

/// The cylinder's law and its parameter (`solver`, `rig`, `theory`, and the overrides of `run` /
/// `launch`; a scene's `[material]`), checked by the one check of the scene's keys.
#[derive(Debug, Clone, clap::Args)]
pub struct MaterialArgs {
    #[arg(long, value_enum, help = with_default(
        "Hyperelastic law of the cylinder (replaces a scene's [material] law; a law other than the \
         scene's drops the scene's parameter)",
        LawKind::default(),
    ))]
    pub law: Option<LawKind>,
    #[arg(long, value_name = "F", allow_negative_numbers = true, help = params::I2_FRACTION.description)]
    pub i2_fraction: Option<f64>,
    #[arg(long, value_name = "JM", allow_negative_numbers = true, help = params::JM.description)]
    pub jm: Option<f64>,
}

impl MaterialArgs {
    /// The law (neo-Hookean unless given), checked as the scene's `[material]` is.
    pub fn material(&self) -> Result<Material, AppError> {
        Ok(material_from(self.law.unwrap_or_default(), self.i2_fraction, self.jm)?)
    }
}

/// The solver's model and name (`solver`, and the overrides of `run` / `launch`).
#[derive(Debug, Clone, clap::Args)]
pub struct SolverArgs {
    #[arg(long, value_enum, help = with_default(
        "Fidelity of the solver (replaces a scene's [model] kind, whose mesh options are then dropped)",
        ModelKind::default(),
    ))]
    pub model: Option<ModelKind>,
    #[arg(long, value_name = "RATIO", help = with_default(params::MAX_JUMP_RATIO.description, DEFAULT_MAX_JUMP_RATIO))]
    pub max_jump_ratio: Option<f64>,
    #[arg(long, value_name = "NAME", help = with_default("Node name of the solver", DEFAULT_SOLVER_NODE))]
    pub solver_name: Option<String>,
}

/// The model's cylinder and mesh (`solver`; a scene has them as `[cylinder]` and `[model]` keys).
#[derive(Debug, Clone, clap::Args)]
pub struct MeshArgs {
    #[arg(long, value_name = "L", help = with_default(params::LENGTH.description, DEFAULT_LENGTH))]
    pub length: Option<f64>,
    #[arg(long, value_name = "N", help = with_default(params::RADIAL.description, DEFAULT_FEM_RADIAL))]
    pub radial: Option<usize>,
    #[arg(long, value_name = "N", help = with_default(params::AXIAL.description, DEFAULT_FEM_AXIAL))]
    pub axial: Option<usize>,
    #[arg(long, value_name = "G", help = with_default(params::GRADING.description, DEFAULT_FEM_GRADING))]
    pub grading: Option<f64>,
    #[arg(long, value_name = "A", conflicts_with_all = ["radial", "axial", "grading"], help = with_default(
        "FEM: relative error target of tension and amplitude; the solver chooses and adapts the mesh \
         (with --radial, --axial or --grading instead: the fixed mesh)",
        DEFAULT_FEM_ACCURACY,
    ))]
    pub accuracy: Option<f64>,
}

impl MeshArgs {
    fn model_spec(&self, kind: ModelKind, gamma: f64) -> ModelSpec {
        let length = self.length.unwrap_or(DEFAULT_LENGTH);
        match kind {
            ModelKind::Theory => ModelSpec::Theory,
            ModelKind::Wall1d => ModelSpec::Wall1d { length },
            ModelKind::Fem => {
                ModelSpec::fem_from_keys(gamma, length, self.radial, self.axial, self.grading, self.accuracy)
            }
        }
    }
}

/// The rig's protocol, name and waits (`rig`, and the overrides of `run` / `launch`).
#[derive(Debug, Clone, clap::Args)]
pub struct RigArgs {
    #[arg(long, value_name = "SPEC", allow_hyphen_values = true, help = format!(
        "{}{DEFAULT_PROTOCOL}{}",
        "Stretch protocol: `;`-joined segments `ramp:FROM:TO:STEP`, `cycle:FROM:TO:STEP`, \
         `steps:L1,L2,...`, `hold:N`; `min` is the zero-tension stretch of --gamma. Repeat the option \
         to append segments (replaces a scene's [protocol]; the default scene's is ",
        "). `rig` without it stays up and serves RunProtocol goals (see docs/ros.md)"
    ))]
    pub protocol: Vec<String>,
    #[arg(long, value_name = "NAME", help = with_default("Node name of the rig", DEFAULT_RIG_NODE))]
    pub rig_name: Option<String>,
    #[arg(long, value_name = "S", help = with_default(params::DISCOVERY_TIMEOUT.description, DEFAULT_DISCOVERY_TIMEOUT_S))]
    pub discovery_timeout: Option<f64>,
    #[arg(long, value_name = "S", help = with_default(params::ANSWER_TIMEOUT.description, DEFAULT_ANSWER_TIMEOUT_S))]
    pub answer_timeout: Option<f64>,
    #[arg(long, value_name = "S", help = with_default(params::SETTLE.description, DEFAULT_SETTLE_S))]
    pub settle: Option<f64>,
}

/// A configuration `launch` hands its child (hidden: a user gives the flags).
#[derive(Debug, Clone, clap::Args)]
pub struct ResolvedArg {
    /// The node's resolved configuration, as JSON (the other flags are then ignored).
    #[arg(long = "resolved", value_name = "JSON", hide = true)]
    pub resolved: Option<String>,
}

impl ResolvedArg {
    fn config<C: serde::de::DeserializeOwned>(&self) -> Result<Option<C>, AppError> {
        self.resolved.as_deref().map(serde_json::from_str).transpose().map_err(AppError::Resolved)
    }
}

/// A one-node command: where the node lives, its Gamma, its own flags `T`, or (from `launch`)
/// its resolved configuration.
#[derive(Debug, clap::Args)]
pub struct NodeArgs<T: clap::Args> {
    #[command(flatten)]
    pub graph: GraphArgs,
    #[command(flatten)]
    pub gamma: GammaArg,
    #[command(flatten)]
    pub material: MaterialArgs,
    #[command(flatten)]
    pub node: T,
    #[command(flatten)]
    pub resolved: ResolvedArg,
}

impl<T: clap::Args> NodeArgs<T> {
    /// The node's configuration: the one `launch` handed over, else `from_flags` of the graph,
    /// Gamma, the law and the node's flags (with the library's defaults).
    fn config<C: serde::de::DeserializeOwned>(
        &self,
        from_flags: impl FnOnce(Graph, f64, Material, &T) -> Result<C, AppError>,
    ) -> Result<C, AppError> {
        match self.resolved.config()? {
            Some(config) => Ok(config),
            None => from_flags(self.graph.graph(), self.gamma.gamma(), self.material.material()?, &self.node),
        }
    }
}

/// The solver's own flags.
#[derive(Debug, clap::Args)]
pub struct SolverNodeArgs {
    #[command(flatten)]
    pub solver: SolverArgs,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Publish no /rig/profile (and create no profile publisher).
    #[arg(long)]
    pub no_profile: bool,
}

pub type SolverCommandArgs = NodeArgs<SolverNodeArgs>;

impl SolverCommandArgs {
    pub fn solver_config(&self) -> Result<SolverConfig, AppError> {
        self.config(|graph, gamma, material, args| {
            Ok(SolverConfig {
                graph,
                name: args.solver.solver_name.clone().unwrap_or_else(|| DEFAULT_SOLVER_NODE.to_owned()),
                gamma,
                material,
                model: args.mesh.model_spec(args.solver.model.unwrap_or_default(), gamma),
                max_jump_ratio: args.solver.max_jump_ratio.unwrap_or(DEFAULT_MAX_JUMP_RATIO),
                profile: !args.no_profile,
            })
        })
    }
}

/// The rig's own flags.
#[derive(Debug, clap::Args)]
pub struct RigNodeArgs {
    #[command(flatten)]
    pub rig: RigArgs,
    /// Write the answers as CSV into FILE, `-` for stdout (default: no CSV; the summary is on stderr).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

pub type RigCommandArgs = NodeArgs<RigNodeArgs>;

impl RigCommandArgs {
    pub fn rig_config(&self) -> Result<RigConfig, AppError> {
        self.config(|graph, gamma, material, args| {
            let rig = &args.rig;
            // No --protocol: the rig serves RunProtocol goals (`run` and scenes default to
            // DEFAULT_PROTOCOL instead).
            let protocol =
                (!rig.protocol.is_empty()).then(|| Protocol::parse(&rig.protocol.join(";"))).transpose()?;
            Ok(RigConfig {
                graph,
                name: rig.rig_name.clone().unwrap_or_else(|| DEFAULT_RIG_NODE.to_owned()),
                gamma,
                material,
                protocol,
                discovery_timeout_s: rig.discovery_timeout.unwrap_or(DEFAULT_DISCOVERY_TIMEOUT_S),
                answer_timeout_s: rig.answer_timeout.unwrap_or(DEFAULT_ANSWER_TIMEOUT_S),
                settle_s: rig.settle.unwrap_or(DEFAULT_SETTLE_S),
                csv: args.csv.clone(),
                wait_for_recorder: false,
            })
        })
    }
}

/// `stretch-rig record`: the recorder node alone, until Ctrl-C / SIGTERM.
#[derive(Debug, clap::Args)]
pub struct RecordCommandArgs {
    #[command(flatten)]
    pub graph: GraphArgs,
    /// Folder the bag folder `<scene>-<UTC time>/` goes into (created if missing).
    #[arg(long, value_name = "DIR", default_value = DEFAULT_BAG_DIR)]
    pub bag_dir: PathBuf,
    /// Scene name: the bag is `<DIR>/<scene>-<UTC time>/<scene>_0.mcap`.
    #[arg(long, value_name = "NAME", default_value = "record")]
    pub scene: String,
}

/// `stretch-rig run | launch [SCENE]`: a scene, with flags as overrides.
#[derive(Debug, clap::Args)]
pub struct SceneRunArgs {
    /// Scene file (TOML, see launch_scripts/); default: the embedded default scene, the
    /// Gamma = 10 hysteresis cycle with the FEM, recorded, with its report.
    #[arg(value_name = "SCENE")]
    pub scene_file: Option<PathBuf>,
    /// Print the node graph, topics, model and outputs the scene would start; start nothing.
    #[arg(long)]
    pub dry_run: bool,
    #[command(flatten)]
    pub overrides: OverrideArgs,
    /// `--rerun SINK` (replaces [outputs] rerun).
    #[command(flatten)]
    pub rerun: stretch_rig::viz::RerunArgs,
}

/// Command-line values that replace the scene's: the node flags, and the scene's own.
#[derive(Debug, Clone, clap::Args)]
pub struct OverrideArgs {
    #[command(flatten)]
    pub graph: GraphArgs,
    #[command(flatten)]
    pub gamma: GammaArg,
    #[command(flatten)]
    pub material: MaterialArgs,
    #[command(flatten)]
    pub solver: SolverArgs,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Do not record (replaces [outputs] record).
    #[arg(long)]
    pub no_record: bool,
    /// Folder the bag folder `<scene>-<UTC time>/` goes into.
    #[arg(long, value_name = "DIR")]
    pub bag_dir: Option<PathBuf>,
    /// Scene name (the bag is `<DIR>/<NAME>-<UTC time>/<NAME>_0.mcap`).
    #[arg(long = "scene", value_name = "NAME")]
    pub scene_name: Option<String>,
    /// Write no report (replaces [outputs] report).
    #[arg(long)]
    pub no_report: bool,
    /// Write the answers as CSV into FILE, `-` for stdout (replaces [outputs] csv; default: no CSV).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

impl OverrideArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            gamma: self.gamma.gamma,
            law: self.material.law,
            i2_fraction: self.material.i2_fraction,
            jm: self.material.jm,
            model: self.solver.model,
            max_jump_ratio: self.solver.max_jump_ratio,
            protocol: self.rig.protocol.clone(),
            namespace: self.graph.namespace.clone(),
            localhost_only: self.graph.localhost_only,
            rig_name: self.rig.rig_name.clone(),
            solver_name: self.solver.solver_name.clone(),
            settle_s: self.rig.settle,
            discovery_timeout_s: self.rig.discovery_timeout,
            answer_timeout_s: self.rig.answer_timeout,
            no_record: self.no_record,
            bag_dir: self.bag_dir.clone(),
            name: self.scene_name.clone(),
            no_report: self.no_report,
            csv: self.csv.clone(),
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
    .map_err(AppError::from)?;
    Ok(scene)
}

/// What `run` and `launch` do before starting anything: load and validate the scene
/// (`--dry-run` prints it and stops: `None`), then make it ready to run.
fn prepare_scene(args: &SceneRunArgs, launch: bool) -> Result<Option<SceneRun>, CliError> {
    let scene = load_scene(args.scene_file.as_deref(), &args.overrides.overrides())?;
    if args.dry_run {
        print!("{}", scene.describe(launch));
        return Ok(None);
    }
    let sink = args.rerun.rerun.clone().or_else(|| scene.outputs.rerun.sink());
    Ok(Some(SceneRun::prepare(scene, sink)?))
}

pub fn run_solver_command(args: &SolverCommandArgs) -> Result<(), CliError> {
    nodes::run_solver_node(&args.solver_config()?)?;
    Ok(())
}

pub fn run_rig_command(args: &RigCommandArgs) -> Result<(), CliError> {
    Ok(nodes::run_rig_node(&args.rig_config()?)?)
}

pub fn run_record_command(args: &RecordCommandArgs) -> Result<(), CliError> {
    let config =
        RecordConfig { graph: args.graph.graph(), bag_dir: args.bag_dir.clone(), scene: args.scene.clone() };
    nodes::run_record_node(&config)?;
    Ok(())
}

pub fn run_scene_command(args: &SceneRunArgs) -> Result<(), CliError> {
    let Some(run) = prepare_scene(args, false)? else { return Ok(()) };
    Ok(run_scene(&run)?)
}

pub fn run_launch_command(args: &SceneRunArgs) -> Result<(), CliError> {
    let Some(run) = prepare_scene(args, true)? else { return Ok(()) };
    Ok(launch_scene(&run)?)
}

/// `stretch-rig bench ros`: both nodes in this process on loopback, theory model at Gamma = 10.
pub fn bench_ros(count: usize, window: usize) -> Result<(), CliError> {
    use stretch_rig::app::bench::round_trips;
    use stretch_rig::app::summary::percentile;
    use stretch_rig::ros::rig::Answer;
    println!("ROS 2 round trip (theory model, Gamma = 10, loopback, one participant per node)");
    let (answers, _) = round_trips(count, 1)?;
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
    let (answers, elapsed) = round_trips(count, window)?;
    let rate = (answers.len().saturating_sub(1)) as f64 / elapsed.as_secs_f64();
    println!(
        "RigState throughput, {window} commands in flight: {rate:.0} states/s ({} states)",
        answers.len()
    );
    Ok(())
}
