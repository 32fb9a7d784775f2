//! Recording over DDS (loopback only, each test in a network namespace of its own via
//! `common::isolated`): `stretch-rig run` leaves a bag that third-party readers decode in full;
//! a recorder killed with SIGKILL leaves every complete chunk readable; an unwritable bag
//! folder fails before any node starts.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use stretch_rig::record::read::read_bag_recovering;
use stretch_rig::record::read_bag;
use stretch_rig::ros::msgs::{RigState, StretchCommand, from_cdr};

const BIN: &str = env!("CARGO_BIN_EXE_stretch-rig");

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `stretch-rig run` with the wall1d model and `protocol` after `settle` seconds, recording into
/// `bag_dir`.
fn wall1d_run_command(domain_id: u16, settle: &str, protocol: &str, bag_dir: &Path) -> std::process::Command {
    let mut command = common::cli(domain_id);
    command
        .args([
            "run",
            "--scene",
            "run",
            "--no-report",
            "--csv",
            "-",
            "--settle",
            settle,
            "--model",
            "wall1d",
            "--protocol",
        ])
        .arg(protocol)
        .arg("--bag-dir")
        .arg(bag_dir);
    command
}

/// [`wall1d_run_command`] with a 0.3 s settle, run to completion.
fn recorded_wall1d_run(domain_id: u16, protocol: &str, bag_dir: &Path) -> std::process::Output {
    wall1d_run_command(domain_id, "0.3", protocol, bag_dir).output().unwrap()
}

#[test]
fn a_recorded_run_decodes_in_full_with_mcap_and_rosbags() {
    let python = common::bag_venv_python();
    if !common::isolated("a_recorded_run_decodes_in_full_with_mcap_and_rosbags") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let parent = temp.path().join("bags");
    let output = recorded_wall1d_run(61, "cycle:1:3:0.1", &parent);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let answers = String::from_utf8_lossy(&output.stdout).lines().count() - 1;
    assert_eq!(answers, 41);
    assert!(stderr.contains(&format!("recorder: {} messages", 5 * answers)), "{stderr}");
    let bag = common::only_bag(&parent);
    assert!(bag.file_name().unwrap().to_string_lossy().starts_with("run-"));
    // Nothing lost: every command, state, profile, tension and amplitude is in the bag.
    let contents = read_bag(&bag).unwrap();
    for t in &contents.info.topics {
        assert_eq!(t.count, answers as u64, "{}", t.topic);
    }
    let seqs: Vec<u64> = contents
        .messages
        .iter()
        .filter(|m| m.topic == "/rig/state")
        .map(|m| from_cdr::<RigState>(&m.data).unwrap().seq)
        .collect();
    assert_eq!(seqs, (1..=answers as u64).collect::<Vec<_>>());
    let first: StretchCommand =
        from_cdr(&contents.messages.iter().find(|m| m.topic == "/rig/stretch_command").unwrap().data)
            .unwrap();
    assert_eq!(first.stretch, 1.0);
    assert!(contents.info.run_config.as_deref().unwrap().contains("\"model\":\"wall1d\""));

    // Third-party readers decode every message.
    let check = Command::new(&python).arg(repo().join("tools/bag_check.py")).arg(&bag).output().unwrap();
    let report = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{report}\n{}", String::from_utf8_lossy(&check.stderr));
    assert!(report.contains(&format!("ok {}", 5 * answers)), "{report}");
    assert!(report.contains(&format!("rosbags /rig/profile {answers}")), "{report}");
    // The Rerun viewer's own MCAP checker decodes every topic (status `ok` on each).
    let mcap_file = std::fs::read_dir(&bag)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .expect("an .mcap file in the bag");
    let rerun = python.with_file_name("rerun");
    let check = Command::new(&rerun).args(["mcap", "check", "--full"]).arg(&mcap_file).output().unwrap();
    let table = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{table}\n{}", String::from_utf8_lossy(&check.stderr));
    for topic in ["/rig/stretch_command", "/rig/state", "/rig/profile", "/rig/tension", "/rig/amplitude"] {
        let line =
            table.lines().find(|l| l.contains(topic)).unwrap_or_else(|| panic!("{topic} missing: {table}"));
        assert!(line.trim_start().starts_with("ok"), "rerun mcap check: {line}");
    }

    // bag info and bag export.
    let info = Command::new(BIN).args(["bag", "info"]).arg(&bag).output().unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success(), "{text}");
    assert!(
        text.contains("stretch_rig_msgs/msg/RigState")
            && text.contains(&format!("messages:   {}", 5 * answers)),
        "{text}"
    );
    let csv = temp.path().join("series.csv");
    let export =
        Command::new(BIN).args(["bag", "export", "--csv", "--out"]).arg(&csv).arg(&bag).output().unwrap();
    assert!(export.status.success(), "{}", String::from_utf8_lossy(&export.stderr));
    let series = std::fs::read_to_string(&csv).unwrap();
    assert!(series.starts_with("time_s,seq,commanded,stretch,tension,amplitude"));
    assert_eq!(series.lines().count(), 1 + answers);
}

#[test]
fn a_recorder_killed_mid_run_leaves_its_complete_chunks_readable() {
    let python = common::bag_venv_python();
    if !common::isolated("a_recorder_killed_mid_run_leaves_its_complete_chunks_readable") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let parent = temp.path().join("bags");
    // A long wall1d run (profiles make ~16 KiB messages, so chunks close often).
    let mut run = wall1d_run_command(62, "0.2", "cycle:1:3:0.001;cycle:1:3:0.001", &parent)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_secs(3));
    assert!(run.try_wait().unwrap().is_none(), "the run (8000 commands) ended before the kill");
    run.kill().unwrap(); // SIGKILL: no destructor, no summary, no footer.
    run.wait().unwrap();
    let bag = common::only_bag(&parent);
    let (contents, problem) = read_bag_recovering(&bag).unwrap();
    let problem = problem.expect("a killed recorder leaves no summary");
    let n = contents.messages.len();
    assert!(n > 50, "{n} messages recovered ({problem})");
    // The recovered states are a gap-free prefix of the run.
    let seqs: Vec<u64> = contents
        .messages
        .iter()
        .filter(|m| m.topic == "/rig/state")
        .map(|m| from_cdr::<RigState>(&m.data).unwrap().seq)
        .collect();
    assert_eq!(seqs, (1..=seqs.len() as u64).collect::<Vec<_>>());
    // metadata.yaml was kept current (rewritten at each flush).
    assert!(std::fs::read_to_string(bag.join("metadata.yaml")).unwrap().contains("version: 9"));
    // bag info: exit 1, the recovered part on stdout, the problem named on stderr.
    let info = Command::new(BIN).args(["bag", "info"]).arg(&bag).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&info.stdout), String::from_utf8_lossy(&info.stderr));
    assert_eq!(info.status.code(), Some(1), "{stdout}{stderr}");
    assert!(
        stderr.contains("truncated") && stderr.contains("run_0.mcap") && !stderr.contains("panicked"),
        "{stderr}"
    );
    assert!(stdout.contains("/rig/state") && stdout.contains("recovered:"), "{stdout}");
    // ... and counts the complete chunks it recovered (issue 14: it said `chunks: 0`).
    assert!(stdout.contains(&format!("chunks:     {}", contents.info.chunks)), "{stdout}");
    assert!(contents.info.chunks >= 2, "{} chunks", contents.info.chunks);
    let export = Command::new(BIN).args(["bag", "export", "--csv"]).arg(&bag).output().unwrap();
    assert_eq!(export.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&export.stderr).contains("truncated"));

    // `bag recover` makes a complete bag of the readable part (issue 14, item 6) that every
    // reader takes: ours (info, export, report), Python `mcap` with its CRC checks and
    // `rosbags` (tools/bag_check.py), decoding every message.
    let recovered = temp.path().join("recovered");
    let output =
        Command::new(BIN).args(["bag", "recover"]).arg(&bag).arg("--out").arg(&recovered).output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.contains(&format!("recovered {n} messages")), "{stdout}");
    let new = read_bag(&recovered).unwrap();
    assert_eq!(new.messages, contents.messages);
    for args in [&["bag", "info"][..], &["bag", "export", "--csv"][..], &["report", "--out"][..]] {
        let mut command = Command::new(BIN);
        command.args(args);
        if args[0] == "report" {
            command.arg(temp.path().join("report"));
        }
        let output = command.arg(&recovered).output().unwrap();
        assert!(output.status.success(), "{args:?}: {}", String::from_utf8_lossy(&output.stderr));
    }
    let check =
        Command::new(&python).arg(repo().join("tools/bag_check.py")).arg(&recovered).output().unwrap();
    let report = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{report}\n{}", String::from_utf8_lossy(&check.stderr));
    assert!(report.contains(&format!("ok {n}")), "{report}");
}

#[test]
fn an_unwritable_bag_folder_fails_before_any_node_starts() {
    if !common::isolated("an_unwritable_bag_folder_fails_before_any_node_starts") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let blocker = temp.path().join("a-file");
    std::fs::write(&blocker, b"").unwrap();
    let output = common::cli(63).args(["run", "--bag-dir"]).arg(blocker.join("bags")).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("cannot record into") && stderr.contains("a-file"), "{stderr}");
    assert!(output.stdout.is_empty(), "no CSV header: nothing ran");
    assert_eq!(std::fs::read_dir(temp.path()).unwrap().count(), 1);
    // --no-record runs without a bag folder at all.
    let output = common::cli(63)
        .args([
            "run",
            "--settle",
            "0.2",
            "--no-record",
            "--no-report",
            "--protocol",
            "steps:1,1.1",
            "--bag-dir",
        ])
        .arg(blocker.join("bags"))
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
}

#[test]
fn a_played_bag_records_back_identically() {
    if !common::isolated("a_played_bag_records_back_identically") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let original = temp.path().join("original");
    let output = recorded_wall1d_run(64, "ramp:1:2:0.1", &original);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let original = common::only_bag(&original);
    let replay = temp.path().join("replay");
    let recorder = common::cli(64)
        .args(["record", "--scene", "replay", "--bag-dir"])
        .arg(&replay)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Recorded timing at 4x: the bag lasts about 0.1 s, so this stays short.
    let play = common::cli(64).args(["play", "--rate", "4", "--wait", "10"]).arg(&original).output().unwrap();
    let play_err = String::from_utf8_lossy(&play.stderr);
    unsafe {
        libc::kill(recorder.id() as i32, libc::SIGTERM);
    }
    let recorded = recorder.wait_with_output().unwrap();
    assert!(play.status.success(), "{play_err}");
    assert!(play_err.contains("55 of 55 messages republished on 5 topics (5 had subscribers)"), "{play_err}");
    assert!(recorded.status.success(), "{}", String::from_utf8_lossy(&recorded.stderr));
    let (a, b) = (read_bag(&original).unwrap(), read_bag(&common::only_bag(&replay)).unwrap());
    assert_eq!(a.info.topics, b.info.topics);
    for topic in a.info.topics.iter().map(|t| &t.topic) {
        let payloads = |c: &stretch_rig::record::BagContents| {
            c.messages.iter().filter(|m| &m.topic == topic).map(|m| m.data.clone()).collect::<Vec<_>>()
        };
        assert_eq!(payloads(&a), payloads(&b), "{topic}: the replay carries the same bytes in order");
    }
    // A damaged bag is refused before any node starts.
    let mcap = original.join("run_0.mcap");
    let bytes = std::fs::read(&mcap).unwrap();
    std::fs::write(&mcap, &bytes[..bytes.len() / 2]).unwrap();
    let play = common::cli(64).args(["play", "--fast"]).arg(&original).output().unwrap();
    let stderr = String::from_utf8_lossy(&play.stderr);
    assert_eq!(play.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("truncated") && !stderr.contains("panicked"), "{stderr}");
}

/// The recorder keeps up with the graph at full speed: 100 commands in flight (the throughput
/// setting of `bench ros`), every message of every topic recorded.
#[test]
fn the_recorder_loses_nothing_at_full_pipelined_rate() {
    use stretch_rig::physics::model::TheoryModel;
    use stretch_rig::record::recorder::{RecorderOptions, rig_topics, run_recorder};
    use stretch_rig::record::{BagOptions, BagWriter};
    use stretch_rig::rig::core::{DEFAULT_MAX_JUMP_RATIO, ExpectedReaders, SolverCore};
    use stretch_rig::rig::options::RigOptions;
    use stretch_rig::ros::rig::run_rig_gated;
    use stretch_rig::ros::solver::run_solver_lingering;
    use stretch_rig::ros::{NodeIdentity, ParticipantOptions, make_context, runtime};
    use tokio::sync::watch;

    if !common::isolated("the_recorder_loses_nothing_at_full_pipelined_rate") {
        return;
    }
    common::require_loopback_only_network();
    let temp = tempfile::tempdir().unwrap();
    let n = 5000usize;
    let stretches: Vec<stretch_rig::rig::protocol::Command> =
        (0..n).map(|i| stretch_rig::rig::protocol::Command::Stretch(1.0 + (i % 200) as f64 * 0.01)).collect();
    let participant = ParticipantOptions { domain_id: 65, localhost_only: true };
    let recorder_identity = NodeIdentity::new("/rig", "recorder");
    let bag_options = BagOptions { parent: temp.path().to_owned(), scene: "burst".into(), run_config: None };
    let bag = BagWriter::create(&bag_options, &rig_topics(&recorder_identity)).unwrap();
    let recorder_options = RecorderOptions::default();
    let rt = runtime().unwrap();
    let (answers, recorded, elapsed) = rt.block_on(async {
        let solver_context = make_context(participant).unwrap();
        let rig_context = make_context(participant).unwrap();
        let recorder_context = make_context(participant).unwrap();
        // The rig and the recorder read the states, the recorder the scalars: the first answer
        // waits until the solver's writers have matched them (as `run` sets it up).
        let readers = ExpectedReaders { state: 2, tension: 1, amplitude: 1, profile: 0 };
        let core = SolverCore::new(Box::new(TheoryModel::new(10.0).unwrap()), DEFAULT_MAX_JUMP_RATIO)
            .unwrap()
            .with_expected_readers(readers);
        let (stop, stopped) = watch::channel(false);
        let (stop_recorder, recorder_stopped) = watch::channel(false);
        let (ready, gate) = watch::channel(false);
        let (_never, no_interrupt) = watch::channel(false);
        let options = RigOptions {
            discovery_timeout: Duration::from_secs(20),
            settle: Duration::from_millis(300),
            window: 100,
            ..RigOptions::default()
        };
        // As `run` does: the solver keeps its writers until the recorder has drained (a reliable
        // writer repairs a lost last sample only while it exists).
        let (release, released) = watch::channel(false);
        let solver_identity = NodeIdentity::new("/rig", "solver");
        let solver = run_solver_lingering(&solver_context, &solver_identity, core, stopped, Some(released));
        let recorder = async {
            let recorded = run_recorder(
                &recorder_context,
                &recorder_identity,
                bag,
                &recorder_options,
                ready,
                recorder_stopped,
            )
            .await;
            let _ = release.send(true);
            recorded
        };
        let rig = async {
            let start = std::time::Instant::now();
            let answers = run_rig_gated(
                &rig_context,
                &NodeIdentity::new("/rig", "rig"),
                &stretches,
                &options,
                no_interrupt,
                Some(gate),
                |_| {},
            )
            .await;
            let elapsed = start.elapsed();
            stop.send(true).unwrap();
            stop_recorder.send(true).unwrap();
            (answers, elapsed)
        };
        let ((answers, elapsed), report, recorded) = tokio::join!(rig, solver, recorder);
        report.unwrap();
        (answers.unwrap(), recorded.unwrap(), elapsed)
    });
    assert_eq!(answers.len(), n);
    println!("{n} steps in {elapsed:?}; recorded {:?}", recorded.counts);
    for (topic, count) in &recorded.counts {
        let expected = if topic.ends_with("/profile") { 0 } else { n as u64 };
        assert_eq!(*count, expected, "{topic}");
    }
    let contents = read_bag(&recorded.bag).unwrap();
    assert_eq!(contents.info.message_count, 4 * n as u64);
}
