//! `stretch-rig bag info | export | recover`: reading recorded bags.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Subcommand;

use stretch_rig::app::AppError;
use stretch_rig::app::csv::{EXPORT_COLUMNS, StateCsv, StateRow};
use stretch_rig::record::read::read_bag_recovering;
use stretch_rig::record::{BagError, BagInfo, read_bag};
use stretch_rig::rig::protocol::Command;
use stretch_rig::ros::msgs::{CdrError, RigState, RosMessage, StretchCommand, from_cdr};

use super::CliError;

#[derive(Debug, Subcommand)]
pub enum BagCommand {
    /// Summary of a bag: topics, types, message counts, duration. A truncated or damaged bag
    /// prints what is recoverable, names the damage (record and byte offset) and exits 1.
    Info {
        /// The bag folder or its .mcap file.
        bag: PathBuf,
    },
    /// The tension/amplitude/stretch series of a bag (one row per RigState).
    Export {
        /// The bag folder or its .mcap file.
        bag: PathBuf,
        /// Write CSV (the only format so far).
        #[arg(long, required = true)]
        csv: bool,
        /// Output file (default: stdout).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Write the readable part of a truncated or damaged bag (every complete chunk whose CRC
    /// matches, before the damage) into a new, complete bag with indexes and metadata.yaml.
    Recover {
        /// The bag folder or its .mcap file.
        bag: PathBuf,
        /// The new bag folder (must not exist, or be empty; default: BAG-recovered beside BAG).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
}

#[derive(Debug, clap::Args)]
pub struct PlayArgs {
    /// The bag folder or its .mcap file.
    pub bag: PathBuf,
    /// Play recorded time this many times faster (default 1: the original timing).
    #[arg(long, value_name = "R", conflicts_with = "fast")]
    pub rate: Option<f64>,
    /// Publish as fast as possible.
    #[arg(long)]
    pub fast: bool,
    /// Seconds to wait for every topic to have a subscriber before playing anyway.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub wait: f64,
    /// Seconds to wait after the matches before the first message.
    #[arg(long, value_name = "S", default_value_t = 0.5)]
    pub settle: f64,
    /// Use 127.0.0.1 only (as ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST does).
    #[arg(long)]
    pub localhost_only: bool,
    #[command(flatten)]
    pub rerun: stretch_rig::viz::RerunArgs,
}

/// The namespace of a bag's rig topics (that of its `RigState` topic), for the Rerun bridge.
fn bag_namespace(contents: &stretch_rig::record::BagContents) -> String {
    let state = contents.info.topics.iter().find(|t| t.type_name == RigState::type_name());
    match state.and_then(|t| t.topic.rsplit_once('/')) {
        Some(("", _)) => "/".to_owned(),
        Some((namespace, _)) => namespace.to_owned(),
        None => stretch_rig::ros::DEFAULT_NAMESPACE.to_owned(),
    }
}

/// `stretch-rig play`: the bag is read (and checked) in full before any node starts.
pub fn play(args: &PlayArgs) -> Result<(), CliError> {
    use stretch_rig::record::player::{DEFAULT_PLAYER_NODE, PlayOptions, play};
    use stretch_rig::ros::{NodeIdentity, ParticipantOptions, make_context, runtime, termination_signal};
    use stretch_rig::viz::BridgeTopics;
    let seconds = |name: &str, value: f64| {
        std::time::Duration::try_from_secs_f64(value).map_err(|_| {
            CliError::Usage(format!("--{name} must be a finite number of seconds >= 0, got {value}"))
        })
    };
    if let Some(rate) = args.rate {
        stretch_rig::record::player::check_rate(rate).map_err(|e| CliError::Usage(e.to_string()))?;
    }
    let options = PlayOptions {
        rate: if args.fast { None } else { Some(args.rate.unwrap_or(1.0)) },
        wait_for_subscribers: seconds("wait", args.wait)?,
        settle: seconds("settle", args.settle)?,
    };
    let participant = ParticipantOptions::from_env(args.localhost_only)?;
    let contents = read_bag(&args.bag)?;
    let identity = NodeIdentity::new("/", DEFAULT_PLAYER_NODE);
    // `--rerun`: the bridge of live runs draws the replayed topics (one code path, one picture).
    let recording =
        contents.info.path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let bridge = args.rerun.start(participant, &bag_namespace(&contents), &recording, BridgeTopics::All)?;
    let rt = runtime()?;
    let progress = stretch_rig::app::console::Progress::new(contents.messages.len() as u64, "messages");
    let report = rt.block_on(async {
        let context = make_context(participant)?;
        let (stop, stopped) = tokio::sync::watch::channel(false);
        let signals = tokio::spawn(async move {
            termination_signal().await;
            let _ = stop.send(true);
        });
        let report =
            play(&context, &identity, &contents, &options, stopped, || progress.step(String::new)).await;
        signals.abort();
        drop(context);
        report
    });
    drop(progress);
    let drawn = bridge.map(|b| b.finish());
    let report = report?;
    drawn.transpose()?;
    eprintln!(
        "play: {} of {} messages republished on {} topics ({} had subscribers)",
        report.published,
        contents.messages.len(),
        report.topics,
        report.matched_topics
    );
    Ok(())
}

pub fn run(command: &BagCommand) -> Result<(), CliError> {
    match command {
        BagCommand::Info { bag } => info(bag),
        BagCommand::Export { bag, out, .. } => export(bag, out.as_deref()),
        BagCommand::Recover { bag, out } => recover(bag, out.as_deref()),
    }
}

fn print_info(info: &BagInfo) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "bag:        {}", info.path.display())?;
    writeln!(out, "profile:    {}", info.profile.as_deref().unwrap_or("?"))?;
    writeln!(out, "size:       {:.1} KiB", info.file_bytes as f64 / 1024.0)?;
    writeln!(out, "messages:   {}", info.message_count)?;
    writeln!(out, "duration:   {:.6} s", info.duration_s())?;
    if let Some(start) = info.start_ns {
        writeln!(out, "start:      {} ns since the epoch", start)?;
    }
    writeln!(out, "chunks:     {}", info.chunks)?;
    if !info.attachments.is_empty() {
        writeln!(out, "attachments: {}", info.attachments.join(", "))?;
    }
    if !info.metadata.is_empty() {
        writeln!(out, "metadata:   {}", info.metadata.join(", "))?;
    }
    writeln!(out, "topics:")?;
    for t in &info.topics {
        writeln!(
            out,
            "  {:<28} {:<34} {:>8} msgs  ({}, {})",
            t.topic, t.type_name, t.count, t.message_encoding, t.schema_encoding
        )?;
        if let Some(recorded) = &t.recorded_as {
            writeln!(
                out,
                "  {:<28} recorded as {recorded} (the interface package's former name; same layout)",
                ""
            )?;
        }
        if let Some(hash) = &t.type_hash {
            writeln!(out, "  {:<28} type hash {hash}", "")?;
        }
    }
    if let Some(config) = &info.run_config {
        writeln!(out, "run config: {config}")?;
    }
    Ok(())
}

fn info(bag: &Path) -> Result<(), CliError> {
    let (contents, problem) = read_bag_recovering(bag)?;
    print_info(&contents.info)?;
    // The scene the run came from (`run SCENE` attaches it): with the run config, how to rerun it.
    if problem.is_none()
        && let Ok(Some(scene)) =
            stretch_rig::record::read::read_attachment(bag, stretch_rig::scene::SCENE_ATTACHMENT)
    {
        println!("scene ({}):", stretch_rig::scene::SCENE_ATTACHMENT);
        for line in String::from_utf8_lossy(&scene).lines() {
            println!("  | {line}");
        }
    }
    match problem {
        None => Ok(()),
        Some(damage) => {
            println!(
                "recovered:  the {} messages above, in {} complete chunks (everything before the damage)",
                contents.messages.len(),
                contents.info.chunks
            );
            Err(BagError::damaged(contents.info.path, damage, contents.messages.len()).into())
        }
    }
}

/// `bag recover`: exit 0 when the new bag is written (the source's damage is named on stderr).
fn recover(bag: &Path, out: Option<&Path>) -> Result<(), CliError> {
    let recovery = stretch_rig::record::recover::recover(bag, out)?;
    match &recovery.damage {
        Some(damage) => eprintln!("recover: the source bag is damaged: {damage}"),
        None => eprintln!("recover: the source bag is complete; the new bag is a copy of it"),
    }
    println!(
        "recovered {} messages ({} complete chunks), {} attachments and {} metadata records into {}",
        recovery.messages,
        recovery.chunks,
        recovery.attachments,
        recovery.metadata,
        recovery.file.display()
    );
    Ok(())
}

fn export(bag: &Path, out: Option<&Path>) -> Result<(), CliError> {
    let contents = read_bag(bag)?;
    let decode_error = |topic: &str, source: CdrError| AppError::Decode {
        path: contents.info.path.clone(),
        what: "message",
        topic: topic.to_owned(),
        source,
    };
    // Commands of every recorded layout (the one before the control mode reads as stretch
    // commands); a control value this build does not know leaves the row's control empty.
    let mut commanded: HashMap<u64, Command> = HashMap::new();
    for m in contents.messages.iter().filter(|m| m.type_name == StretchCommand::type_name()) {
        let command = StretchCommand::decode(&m.data).map_err(|e| decode_error(&m.topic, e))?;
        if let Ok(control) = command.command() {
            commanded.insert(command.seq, control);
        }
    }
    let start = contents.info.start_ns.unwrap_or(0);
    let mut csv = StateCsv::new(Vec::new(), EXPORT_COLUMNS)?;
    for m in contents.messages.iter().filter(|m| m.type_name == RigState::type_name()) {
        let state: RigState = from_cdr(&m.data).map_err(|e| decode_error(&m.topic, e))?;
        let row = StateRow {
            state: &state,
            commanded: commanded.get(&state.seq).copied(),
            round_trip: None,
            time_s: Some((m.log_time.saturating_sub(start)) as f64 * 1e-9),
        };
        csv.row(&row)?;
    }
    let text = csv.into_inner()?;
    match out {
        Some(path) => std::fs::write(path, text)?,
        None => std::io::stdout().lock().write_all(&text)?,
    }
    Ok(())
}

/// `stretch-rig bench record`.
pub fn bench_record(steps: usize, profile_points: usize, dir: &std::path::Path) -> Result<(), CliError> {
    use std::time::Instant;
    use stretch_rig::record::recorder::rig_topics;
    use stretch_rig::record::{BagOptions, BagWriter};
    use stretch_rig::ros::NodeIdentity;
    use stretch_rig::ros::msgs::{CylinderProfile, Float64, Header, to_cdr};
    // The messages of one step, serialized once (the recorder serializes each; that cost is
    // in `bench ros`'s throughput).
    let command = to_cdr(&StretchCommand::quasi_static(1, 1.5))?;
    let mut state = RigState::rejection(1, 1.5, 10.0, "theory", String::new());
    state.error.clear();
    let state = to_cdr(&state)?;
    let scalar = to_cdr(&Float64 { data: 1.25 })?;
    let profile = (profile_points > 0)
        .then(|| {
            let v: Vec<f64> = (0..profile_points).map(|i| 1.0 + i as f64 * 1e-3).collect();
            to_cdr(&CylinderProfile {
                header: Header::now(),
                seq: 1,
                z: v.clone(),
                radius: v.clone(),
                stretch: v,
                pressure: vec![],
            })
        })
        .transpose()?;
    let mut step: Vec<(usize, &[u8])> = vec![(0, &command), (1, &state), (3, &scalar), (4, &scalar)];
    if let Some(p) = &profile {
        step.push((2, p));
    }
    let per_step: usize = step.iter().map(|(_, b)| b.len()).sum();
    std::fs::create_dir_all(dir)?;
    let topics = rig_topics(&NodeIdentity::new("/rig", "recorder"));
    let options = BagOptions { parent: dir.to_owned(), scene: "bench".into(), run_config: None };
    let start = Instant::now();
    let mut bag = BagWriter::create(&options, &topics)?;
    let mut t = 1_800_000_000_000_000_000u64;
    for _ in 0..steps {
        for &(topic, bytes) in &step {
            t += 1000;
            bag.write(topic, t, t, bytes)?;
        }
    }
    let bag_dir = bag.finish()?;
    let bag_time = start.elapsed().as_secs_f64();
    let file_bytes = std::fs::metadata(bag_dir.join("bench_0.mcap"))?.len();
    std::fs::remove_dir_all(&bag_dir)?;
    // Plain write of the same payload bytes, buffered, synced at the end (as finish() does).
    let plain = dir.join("plain.bin");
    let start = Instant::now();
    {
        let mut out = std::io::BufWriter::new(std::fs::File::create(&plain)?);
        for _ in 0..steps {
            for &(_, bytes) in &step {
                out.write_all(bytes)?;
            }
        }
        out.into_inner().map_err(|e| e.into_error())?.sync_all()?;
    }
    let plain_time = start.elapsed().as_secs_f64();
    std::fs::remove_file(&plain)?;
    let messages = (steps * step.len()) as f64;
    let payload_mb = (steps * per_step) as f64 / 1e6;
    println!(
        "bag writer: {steps} steps x {} messages ({per_step} B of CDR a step{})",
        step.len(),
        if profile.is_some() { format!(", profile of {profile_points} nodes") } else { String::new() }
    );
    println!(
        "  mcap (zstd 256 KiB chunks, indexes): {:.0} messages/s, {:.1} MB/s of payload, {:.3} s, file {:.1} MB ({:.1}x smaller)",
        messages / bag_time,
        payload_mb / bag_time,
        bag_time,
        file_bytes as f64 / 1e6,
        payload_mb * 1e6 / file_bytes as f64
    );
    println!(
        "  plain buffered write of the same bytes: {:.1} MB/s, {:.3} s",
        payload_mb / plain_time,
        plain_time
    );
    Ok(())
}
