//! `stretch-rig solver | rig | run | launch`: the ROS 2 nodes as processes.

use std::io::Write;
use std::process::{Child, Command as ProcessCommand, ExitStatus};
use std::sync::Arc;
use std::time::Duration;

use tokio::sync::watch;

use stretch_rig::physics::model::{RigModel, TheoryModel};
use stretch_rig::record::recorder::{
    DEFAULT_RECORDER_NODE, RecordReport, RecorderOptions, rig_topics, run_recorder,
};
use stretch_rig::record::{BagOptions, BagWriter};
use stretch_rig::ros::protocol::{DEFAULT_PROTOCOL, parse_protocol};
use stretch_rig::ros::rig::{Answer, RigOptions, run_rig, run_rig_gated};
use stretch_rig::ros::solver::{DEFAULT_MAX_JUMP_RATIO, SolverCore, SolverReport, run_solver};
use stretch_rig::ros::{
    DEFAULT_NAMESPACE, DEFAULT_RIG_NODE, DEFAULT_SOLVER_NODE, NodeIdentity, ParticipantOptions, RosError,
    make_context, runtime, termination_signal,
};

use stretch_rig::viz::{BridgeTopics, wait_until_open};

use super::{CliError, parse_gamma};

/// The fidelity the solver node runs (more as they land; the node code does not change).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelKind {
    /// The closed-form phase-separation theory with its hysteresis predictor.
    Theory,
    /// The 1-D wall model on a cylinder of reference length 40 a (the paper's shortest FEM
    /// cylinder): finite walls, the early drop before lambda2, a profile per step.
    Wall1d,
    /// The axisymmetric incompressible neo-Hookean FEM on the same 40 a cylinder (Q2/P1-disc,
    /// 2 x 40 elements): the full model, ~0.1-0.2 s per phase-separated command.
    Fem,
}

/// Reference length of the `wall1d` and `fem` fidelities' cylinder, in `a`.
const WALL1D_LENGTH: f64 = 40.0;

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

#[derive(Debug, clap::Args)]
pub struct SceneArgs {
    #[command(flatten)]
    pub graph: GraphArgs,
    #[command(flatten)]
    pub solver: SolverArgs,
    #[command(flatten)]
    pub rig: RigArgs,
}

/// Recording options of `stretch-rig run`.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Do not record the run (by default every run leaves a bag).
    #[arg(long)]
    pub no_record: bool,
    /// Folder the bag folder `<scene>-<UTC time>/` goes into (created if missing).
    #[arg(long, value_name = "DIR", default_value = "bags")]
    pub bag_dir: std::path::PathBuf,
    /// Scene name: the bag is `<DIR>/<scene>-<UTC time>/<scene>_0.mcap`.
    #[arg(long, value_name = "NAME", default_value = "run")]
    pub scene: String,
}

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub record: RecordArgs,
    #[command(flatten)]
    pub rerun: stretch_rig::viz::RerunArgs,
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

/// The run configuration stored in the bag (a bag alone says how to reproduce its run).
fn run_config(args: &SceneArgs, stretches: &[f64]) -> String {
    let model = clap::ValueEnum::to_possible_value(&args.solver.model).map(|v| v.get_name().to_owned());
    serde_json::json!({
        "stretch_rig_version": env!("CARGO_PKG_VERSION"),
        "command": "run",
        "namespace": args.graph.namespace,
        "solver": {
            "gamma": args.solver.gamma,
            "model": model,
            "max_jump_ratio": args.solver.max_jump_ratio,
            "name": args.solver.solver_name,
        },
        "rig": {
            "protocol": if args.rig.protocol.is_empty() { DEFAULT_PROTOCOL.to_owned() } else { args.rig.protocol.join(";") },
            "commands": stretches.len(),
            "name": args.rig.rig_name,
            "settle_s": args.rig.settle,
            "answer_timeout_s": args.rig.answer_timeout,
        },
    })
    .to_string()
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

fn print_record_report(report: &RecordReport) {
    let counts: Vec<String> = report.counts.iter().map(|(topic, n)| format!("{topic} {n}")).collect();
    eprintln!("recorder: {} messages in {} ({})", report.total(), report.bag.display(), counts.join(", "));
}

impl From<RosError> for CliError {
    fn from(error: RosError) -> Self {
        match error {
            RosError::Config(message) => CliError::Usage(message),
            other => CliError::Ros(other.to_string()),
        }
    }
}

fn seconds(name: &str, value: f64) -> Result<Duration, CliError> {
    Duration::try_from_secs_f64(value).map_err(|_| {
        CliError::Usage(format!("--{name} must be a finite number of seconds >= 0, got {value}"))
    })
}

pub fn build_model(kind: ModelKind, gamma: f64) -> Result<Box<dyn RigModel>, CliError> {
    match kind {
        ModelKind::Theory => {
            Ok(Box::new(TheoryModel::new(gamma).map_err(|e| CliError::Usage(e.to_string()))?))
        }
        ModelKind::Wall1d => Ok(Box::new(
            stretch_rig::physics::wall1d::Wall1dModel::new(
                gamma,
                WALL1D_LENGTH,
                stretch_rig::physics::theory::GradientCoefficient::NeoHookean,
            )
            .map_err(|e| CliError::Usage(e.to_string()))?,
        )),
        ModelKind::Fem => Ok(Box::new(
            stretch_rig::physics::fem::rig::FemModel::new(stretch_rig::physics::fem::FemConfig::new(
                gamma,
                WALL1D_LENGTH,
                2,
                40,
            ))
            .map_err(|e| CliError::Usage(e.to_string()))?,
        )),
    }
}

fn solver_core(args: &SolverArgs) -> Result<SolverCore, CliError> {
    Ok(SolverCore::new(build_model(args.model, args.gamma)?, args.max_jump_ratio)?)
}

fn rig_plan(args: &RigArgs, gamma: f64) -> Result<(Vec<f64>, RigOptions), CliError> {
    let text = if args.protocol.is_empty() { DEFAULT_PROTOCOL.to_owned() } else { args.protocol.join(";") };
    let stretches = parse_protocol(&text, gamma).map_err(|e| CliError::Usage(e.to_string()))?;
    let options = RigOptions {
        discovery_timeout: seconds("discovery-timeout", args.discovery_timeout)?,
        answer_timeout: seconds("answer-timeout", args.answer_timeout)?,
        settle: seconds("settle", args.settle)?,
        window: 1,
    };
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
            core.model().name(),
            core.model().gamma(),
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
    let rt = runtime()?;
    let mut out = CsvOut::new();
    let answers = rt.block_on(async {
        let context = make_context(participant)?;
        let answers =
            run_rig(&context, &identity, &stretches, &options, shutdown_on_signal(), |a| out.row(a)).await;
        drop(context);
        answers
    })?;
    summarize(&answers, None)
}

pub fn run_scene_command(run: &RunArgs) -> Result<(), CliError> {
    let args = &run.scene;
    let participant = ParticipantOptions::from_env(args.graph.localhost_only)?;
    let rig_identity = NodeIdentity::new(&args.graph.namespace, &args.rig.rig_name);
    let solver_identity = NodeIdentity::new(&args.graph.namespace, &args.solver.solver_name);
    let recorder_identity = NodeIdentity::new(&args.graph.namespace, DEFAULT_RECORDER_NODE);
    rig_identity.node_name()?;
    solver_identity.node_name()?;
    let core = solver_core(&args.solver)?;
    let (stretches, options) = rig_plan(&args.rig, args.solver.gamma)?;
    // The Rerun sink and the bag folder are checked (and created) before any node starts.
    let bridge =
        run.rerun.start(participant, &args.graph.namespace, &run.record.scene, BridgeTopics::Outputs)?;
    let bag = if run.record.no_record {
        None
    } else {
        let bag_options = BagOptions {
            parent: run.record.bag_dir.clone(),
            scene: run.record.scene.clone(),
            run_config: Some(run_config(args, &stretches)),
        };
        Some(BagWriter::create(&bag_options, &rig_topics(&recorder_identity)).map_err(bag_error)?)
    };
    let rt = runtime()?;
    let mut out = CsvOut::new();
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
        let recorder = async {
            match (bag, &recorder_context) {
                (Some(bag), Some(context)) => Some(
                    run_recorder(
                        context,
                        &recorder_identity,
                        bag,
                        &RecorderOptions::default(),
                        ready,
                        recorder_stopped,
                    )
                    .await,
                ),
                _ => None,
            }
        };
        let gate = recorder_context.as_ref().map(|_| gate);
        let bridge_ready = bridge.as_ref().map(|b| b.ready());
        let solver = async {
            let report = run_solver(&solver_context, &solver_identity, core, stopped).await;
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
            answers
        };
        let (answers, report, recorded) = tokio::join!(rig, solver, recorder);
        signals.abort();
        drop(rig_context);
        drop(solver_context);
        drop(recorder_context);
        Ok::<_, RosError>((answers, report, recorded))
    });
    let drawn = bridge.map(|b| b.finish());
    let (answers, report, recorded) = outcome?;
    drawn.transpose()?;
    if let Some(recorded) = recorded {
        match recorded {
            Ok(report) => print_record_report(&report),
            Err(e) => {
                answers?;
                return Err(e.into());
            }
        }
    }
    let report = report?;
    summarize(&answers?, Some(report))
}

/// CSV rows on stdout, one per answer, written as the answers arrive.
struct CsvOut {
    out: std::io::Stdout,
    failed: bool,
}

impl CsvOut {
    fn new() -> Self {
        let mut out = std::io::stdout();
        let failed = writeln!(
            out,
            "seq,commanded,stretch,tension,amplitude,bead_fraction,phase,model,solve_time_us,round_trip_us,error"
        )
        .is_err();
        Self { out, failed }
    }

    fn row(&mut self, answer: &Answer) {
        let s = &answer.state;
        self.failed |= writeln!(
            self.out,
            "{},{},{},{},{},{},{},{},{:.3},{:.1},{}",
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
            csv_field(&s.error),
        )
        .is_err();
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

/// `stretch-rig launch`: the solver and the rig as two child processes of this one. The rig's
/// end stops the solver; SIGINT/SIGTERM stop both; children also get SIGTERM if this process
/// dies (PR_SET_PDEATHSIG), so none is left behind.
pub fn run_launch_command(args: &SceneArgs) -> Result<(), CliError> {
    // Validate here, so a bad argument fails before any process starts.
    ParticipantOptions::from_env(args.graph.localhost_only)?;
    NodeIdentity::new(&args.graph.namespace, &args.rig.rig_name).node_name()?;
    NodeIdentity::new(&args.graph.namespace, &args.solver.solver_name).node_name()?;
    solver_core(&args.solver)?;
    rig_plan(&args.rig, args.solver.gamma)?;

    let exe = std::env::current_exe()
        .map_err(|e| CliError::Ros(format!("cannot find this program's path to start the nodes: {e}")))?;
    let mut graph = vec!["--namespace".to_owned(), args.graph.namespace.clone()];
    if args.graph.localhost_only {
        graph.push("--localhost-only".into());
    }
    let s = &args.solver;
    let mut solver_args = vec!["solver".to_owned()];
    solver_args.extend(graph.iter().cloned());
    solver_args.extend([
        "--gamma".into(),
        s.gamma.to_string(),
        "--model".into(),
        clap::ValueEnum::to_possible_value(&s.model).map(|v| v.get_name().to_owned()).unwrap_or_default(),
        "--max-jump-ratio".into(),
        s.max_jump_ratio.to_string(),
        "--solver-name".into(),
        s.solver_name.clone(),
    ]);
    let r = &args.rig;
    let mut rig_args = vec!["rig".to_owned()];
    rig_args.extend(graph);
    rig_args.extend([
        "--gamma".into(),
        s.gamma.to_string(),
        "--rig-name".into(),
        r.rig_name.clone(),
        "--discovery-timeout".into(),
        r.discovery_timeout.to_string(),
        "--answer-timeout".into(),
        r.answer_timeout.to_string(),
        "--settle".into(),
        r.settle.to_string(),
    ]);
    for spec in &r.protocol {
        rig_args.push(format!("--protocol={spec}"));
    }

    let mut solver = spawn_child(&exe, &solver_args)?;
    let mut rig = match spawn_child(&exe, &rig_args) {
        Ok(child) => child,
        Err(e) => {
            stop_children(&mut [&mut solver]);
            return Err(e);
        }
    };
    eprintln!("launch: solver pid {}, rig pid {}", solver.id(), rig.id());
    let rt = runtime()?;
    let interrupted = rt.block_on(async {
        let wait_rig = async {
            loop {
                match rig.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) => tokio::time::sleep(Duration::from_millis(20)).await,
                }
            }
        };
        tokio::select! {
            _ = termination_signal() => true,
            _ = wait_rig => false,
        }
    });
    let statuses = stop_children(&mut [&mut rig, &mut solver]);
    if interrupted {
        return Err(CliError::Ros("interrupted; the solver and the rig were stopped".into()));
    }
    match statuses[0] {
        Some(status) if status.success() => Ok(()),
        Some(status) => Err(CliError::Ros(format!("the rig failed ({status})"))),
        None => Err(CliError::Ros("the rig's exit status is unknown".into())),
    }
}

fn spawn_child(exe: &std::path::Path, args: &[String]) -> Result<Child, CliError> {
    use std::os::unix::process::CommandExt;
    let mut command = ProcessCommand::new(exe);
    command.args(args);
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
            )?;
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
