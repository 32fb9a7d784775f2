//! Command-line definitions (clap) and dispatch.

mod bag;
mod bench;
mod report;
mod ros;
pub mod ros_args;
mod theory;
mod wall;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use stretch_rig::app::AppError;
use stretch_rig::app::error::{EXIT_FAILURE, EXIT_USAGE};
use stretch_rig::physics::theory::{GradientCoefficient, check_gamma};

/// A virtual tensile-test rig for soft elastic cylinders under surface tension
/// (Xuan & Biggins, Phys. Rev. E 95, 053106, 2017). Lengths in the cylinder radius a,
/// forces in pi mu a^2.
#[derive(Debug, Parser)]
#[command(name = "stretch-rig", version, about, long_about = None, propagate_version = true)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// The phase-separation theory at one elastocapillary number: spinodals, binodals, plateau
    /// tension, amplitude; or its predicted hysteresis loop with --cycle.
    Theory(theory::TheoryArgs),
    /// The 1-D wall model: the bead-string domain wall at one Gamma and mean stretch.
    Wall(wall::WallArgs),
    /// Draw figures as PNG.
    Plot {
        #[command(subcommand)]
        figure: PlotCommand,
    },
    /// Time the solvers and print the numbers (speed targets live here, not in tests).
    Bench {
        #[command(subcommand)]
        target: bench::BenchCommand,
    },
    /// The ROS 2 solver node: answers each /rig/stretch_command with one quasi-static step.
    Solver(ros::SolverCommandArgs),
    /// The ROS 2 rig node: runs a stretch protocol against a solver; a summary on stderr, the
    /// answers as CSV with --csv FILE (or --csv - for stdout).
    Rig(ros::RigCommandArgs),
    /// Run a scene (TOML; default: the embedded Gamma = 10 FEM hysteresis cycle): the solver,
    /// the rig and, when the scene records, the recorder in this process (one DDS participant
    /// each); a progress bar on a terminal and a summary on stderr, the answers as CSV with --csv.
    /// `--dry-run` prints what it would start. Flags override the scene.
    Run(ros::SceneRunArgs),
    /// Run a scene with the solver and the rig as child processes (the recorder, if any, in
    /// this one), stopped cleanly on Ctrl-C / SIGTERM.
    Launch(ros::SceneRunArgs),
    /// Figures (PNG) and a markdown table of a run's errors against the theory, from a scene
    /// (its models run in this process, without ROS) or from a recorded bag.
    Report(report::ReportArgs),
    /// The recorder node alone (like `ros2 bag record`): the rig topics into a bag, until Ctrl-C.
    Record(ros::RecordCommandArgs),
    /// Republish a bag onto the ROS 2 graph (recorded timing, --rate R, or --fast).
    Play(bag::PlayArgs),
    /// Read recorded bags.
    Bag {
        #[command(subcommand)]
        action: bag::BagCommand,
    },
}

#[derive(Debug, Subcommand)]
pub enum PlotCommand {
    /// The theory's figures (like the paper's Figs. 2a-c, 3a-b and the Fig. 3c loop), for the
    /// paper's neo-Hookean law or, with --law, another (its files named after it).
    Theory {
        /// Folder the PNGs go to (created if missing).
        #[arg(long, value_name = "DIR", default_value = "out/figures")]
        out: PathBuf,
        /// Gradient coefficient used for the asymptotic wall length.
        #[arg(long, value_enum, default_value_t)]
        gradient: GradientCoefficient,
        #[command(flatten)]
        material: ros::MaterialArgs,
    },
    /// The laws' phase diagram: where a cylinder beads (Gamma > Gamma_c) against Gent's Jm and
    /// Mooney-Rivlin's I2 fraction, shaded by the theory's amplitude (phase_diagram.png).
    PhaseDiagram {
        /// Folder the PNG goes to (created if missing).
        #[arg(long, value_name = "DIR", default_value = "out/figures")]
        out: PathBuf,
    },
    /// The 1-D wall model's figure (like the paper's Fig. 4b-c): wall profiles against the tanh
    /// law, and l_wall against Gamma (finite elements, exact, asymptotic).
    Walls {
        /// Folder the PNG goes to (created if missing).
        #[arg(long, value_name = "DIR", default_value = "out/figures")]
        out: PathBuf,
    },
}

/// Why a command failed. The exit status follows from the kind: 2 for the user's input (as
/// clap's own usage errors), 1 for a failure at run time; the application's errors
/// ([`AppError`]) say which they are.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A command-line value the parser cannot check itself: the user's to fix.
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    App(#[from] AppError),
    #[error(transparent)]
    Plot(#[from] stretch_rig::plot::PlotError),
    /// A solver failed at run time (`context` says where, when the source does not).
    #[error("{}{source}", context.as_ref().map(|c| format!("{c}: ")).unwrap_or_default())]
    Solve { context: Option<String>, source: Box<dyn std::error::Error + Send + Sync> },
    #[error("no mesh of the ladder solved the phase-separated state")]
    NoMeshSolved,
    /// `report`: the report is written, but commands of the run failed.
    #[error(
        "{failed} of {total} commands failed (listed in {}); first: seq {seq}: {error}",
        listed_in.display()
    )]
    FailedCommands { failed: usize, total: usize, listed_in: PathBuf, seq: u64, error: String },
    #[error("cannot write output: {0}")]
    Output(#[from] std::io::Error),
    #[error("cannot write {}: {source}", path.display())]
    OutputPath { path: PathBuf, source: std::io::Error },
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Usage(_) => EXIT_USAGE,
            Self::App(error) => error.exit_code(),
            _ => EXIT_FAILURE,
        }
    }

    /// A solver's run-time failure.
    pub fn solve(source: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        Self::Solve { context: None, source: source.into() }
    }

    /// A solver's run-time failure, `context` saying where.
    pub fn solve_in(context: String, source: impl Into<Box<dyn std::error::Error + Send + Sync>>) -> Self {
        Self::Solve { context: Some(context), source: source.into() }
    }
}

/// The library's errors reach the command line as the application's.
macro_rules! through_app {
    ($($error:ty),* $(,)?) => {
        $(impl From<$error> for CliError {
            fn from(error: $error) -> Self {
                Self::App(error.into())
            }
        })*
    };
}

through_app!(
    stretch_rig::ros::RosError,
    stretch_rig::record::player::PlayError,
    stretch_rig::viz::VizError,
    stretch_rig::record::BagError,
    stretch_rig::report::ReportError,
    stretch_rig::ros::msgs::CdrError,
);

pub fn run(args: Args) -> Result<(), CliError> {
    match args.command {
        Command::Theory(theory_args) => theory::run(&theory_args),
        Command::Wall(wall_args) => wall::run(&wall_args),
        Command::Plot { figure } => {
            let written = match figure {
                PlotCommand::Theory { out, gradient, material } => {
                    stretch_rig::plot::theory::write_law_figures(&out, gradient, material.material()?)?
                }
                PlotCommand::PhaseDiagram { out } => {
                    vec![stretch_rig::plot::phase::write_phase_diagram(&out)?]
                }
                PlotCommand::Walls { out } => stretch_rig::plot::walls::write_figures(&out)?,
            };
            for path in written {
                println!("{}", path.display());
            }
            Ok(())
        }
        Command::Bench { target } => bench::run(&target),
        Command::Solver(args) => ros::run_solver_command(&args),
        Command::Rig(args) => ros::run_rig_command(&args),
        Command::Run(args) => ros::run_scene_command(&args),
        Command::Launch(args) => ros::run_launch_command(&args),
        Command::Record(args) => ros::run_record_command(&args),
        Command::Report(args) => report::run(&args),
        Command::Bag { action } => bag::run(&action),
        Command::Play(args) => bag::play(&args),
    }
}

/// clap value parser for an elastocapillary number: validated by the theory itself, so the
/// message is the one the library gives.
pub fn parse_gamma(text: &str) -> Result<f64, String> {
    let value: f64 = text.trim().parse().map_err(|_| format!("'{text}' is not a number"))?;
    check_gamma(value).map_err(|e| e.to_string())
}
