//! The rig and solver nodes over DDS (loopback only): in one process through the library, and
//! as processes through the command line. Each test uses its own ROS domain, and runs in a
//! loopback-only network namespace of its own (`common::isolated`), which the processes it starts
//! inherit.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use stretch_rig::physics::model::{RigModel, TheoryModel};
use stretch_rig::rig::core::{DEFAULT_MAX_JUMP_RATIO, SolverCore};
use stretch_rig::rig::options::RigOptions;
use stretch_rig::rig::protocol::{Command as RigCommand, DEFAULT_PROTOCOL, parse_protocol};
use stretch_rig::ros::msgs::RigState;
use stretch_rig::ros::rig::{Answer, run_rig};
use stretch_rig::ros::solver::run_solver;
use stretch_rig::ros::{NodeIdentity, ParticipantOptions, RosError, make_context, runtime};
use tokio::sync::watch;

fn loopback(domain_id: u16) -> ParticipantOptions {
    ParticipantOptions { domain_id, localhost_only: true }
}

fn fast_options() -> RigOptions {
    RigOptions {
        discovery_timeout: Duration::from_secs(20),
        settle: Duration::from_millis(500),
        ..RigOptions::default()
    }
}

/// Runs the solver and the rig in one process, each with its own participant.
fn run_scene(domain_id: u16, commands: &[RigCommand], options: &RigOptions) -> Result<Vec<Answer>, RosError> {
    common::require_loopback_only_network();
    let rt = runtime().unwrap();
    rt.block_on(async {
        let solver_context = make_context(loopback(domain_id))?;
        let rig_context = make_context(loopback(domain_id))?;
        let core =
            SolverCore::new(Box::new(TheoryModel::new(10.0).unwrap()), DEFAULT_MAX_JUMP_RATIO).unwrap();
        let (stop, stopped) = watch::channel(false);
        let (_never, no_interrupt) = watch::channel(false);
        let solver_identity = NodeIdentity::new("/rig", "solver");
        let solver = run_solver(&solver_context, &solver_identity, core, stopped);
        let rig = async {
            let answers = run_rig(
                &rig_context,
                &NodeIdentity::new("/rig", "rig"),
                commands,
                options,
                no_interrupt,
                |_| {},
            )
            .await;
            stop.send(true).unwrap();
            answers
        };
        let (answers, report) = tokio::join!(rig, solver);
        report?;
        answers
    })
}

#[test]
fn rig_and_solver_reproduce_the_theory_hysteresis_cycle_over_dds() {
    if !common::isolated("rig_and_solver_reproduce_the_theory_hysteresis_cycle_over_dds") {
        return;
    }
    let commands = parse_protocol(DEFAULT_PROTOCOL, 10.0).unwrap();
    let stretches: Vec<f64> = commands.iter().map(|c| c.value()).collect();
    let answers = run_scene(21, &commands, &fast_options()).unwrap();
    assert_eq!(answers.len(), stretches.len());
    let mut theory = TheoryModel::new(10.0).unwrap();
    let mut separated = 0;
    for (i, (answer, &stretch)) in answers.iter().zip(&stretches).enumerate() {
        let expected = theory.step(stretch).unwrap();
        let state = &answer.state;
        assert_eq!(state.seq, i as u64 + 1);
        assert_eq!((state.stretch, answer.commanded), (stretch, RigCommand::Stretch(stretch)));
        assert_eq!(state.tension, expected.tension, "seq {}", state.seq);
        assert_eq!(state.amplitude, expected.amplitude);
        assert_eq!(state.bead_fraction, expected.bead_fraction);
        assert_eq!(state.model, "theory");
        assert_eq!(state.gamma, 10.0);
        assert!(state.error.is_empty());
        separated += usize::from(state.phase == RigState::PHASE_SEPARATED);
    }
    // The loop: separated on part of the way up and part of the way down.
    assert!(separated > 10 && separated < stretches.len() - 10, "{separated}");
}

#[test]
fn the_solver_rejects_bad_commands_with_error_states_and_keeps_serving() {
    if !common::isolated("the_solver_rejects_bad_commands_with_error_states_and_keeps_serving") {
        return;
    }
    let stretches = [1.0, f64::NAN, -1.0, 0.0, 1000.0, 1.5];
    let answers = run_scene(22, &stretches.map(RigCommand::Stretch), &fast_options()).unwrap();
    assert_eq!(answers.len(), 6);
    for (answer, needle) in answers[1..5].iter().zip(["finite", "> 0", "> 0", "jump"]) {
        assert_eq!(answer.state.phase, RigState::PHASE_ERROR);
        assert!(answer.state.error.contains(needle), "{}", answer.state.error);
    }
    let last = &answers[5].state;
    assert!(!last.is_error());
    let mut theory = TheoryModel::new(10.0).unwrap();
    theory.step(1.0).unwrap();
    assert_eq!(last.tension, theory.step(1.5).unwrap().tension);
}

#[test]
fn the_rig_reports_a_missing_solver() {
    if !common::isolated("the_rig_reports_a_missing_solver") {
        return;
    }
    let options = RigOptions { discovery_timeout: Duration::from_millis(1500), ..RigOptions::default() };
    let rt = runtime().unwrap();
    let result = rt.block_on(async {
        let context = make_context(loopback(23))?;
        let (_never, no_interrupt) = watch::channel(false);
        run_rig(
            &context,
            &NodeIdentity::new("/rig", "rig"),
            &[RigCommand::Stretch(1.0)],
            &options,
            no_interrupt,
            |_| {},
        )
        .await
    });
    let message = result.unwrap_err().to_string();
    assert!(message.contains("no solver on /rig/stretch_command within 1.5 s (domain 23)"), "{message}");
    assert!(message.contains("stretch-rig solver"), "{message}");
}

#[test]
fn cli_run_prints_the_default_cycle_as_csv() {
    if !common::isolated("cli_run_prints_the_default_cycle_as_csv") {
        return;
    }
    let output = common::cli(24)
        .args(["run", "--model", "theory", "--settle", "0.3", "--no-record", "--no-report", "--csv", "-"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(lines[0].starts_with("seq,commanded,stretch,tension,amplitude,bead_fraction,phase,model"));
    assert_eq!(lines.len(), 1 + parse_protocol(DEFAULT_PROTOCOL, 10.0).unwrap().len());
    assert!(stdout.contains(",separated,theory,"));
    assert!(stderr.contains("0 rejected"), "{stderr}");
    // Issue 16: without --csv, no data on stdout; the summary on stderr.
    let output = common::cli(24)
        .args([
            "run",
            "--model",
            "theory",
            "--settle",
            "0.3",
            "--no-record",
            "--no-report",
            "--protocol",
            "steps:1,2",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(output.stdout.is_empty(), "{}", String::from_utf8_lossy(&output.stdout));
    assert!(stderr.contains("rig: 2 commands answered (0 rejected)"), "{stderr}");
}

#[test]
fn cli_solver_and_rig_as_separate_processes() {
    if !common::isolated("cli_solver_and_rig_as_separate_processes") {
        return;
    }
    // The solver is put into /lab the ROS 2 way (`--ros-args -r __ns:=`), the rig by its option:
    // they meet only if the remapping took effect.
    let solver = common::cli(25)
        .args(["solver", "--gamma", "8", "--ros-args", "-r", "__ns:=/lab", "-r", "__node:=solver8"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let output = common::cli(25)
        .args([
            "rig",
            "--namespace",
            "/lab",
            "--protocol",
            "steps:1,1.2",
            "--protocol",
            "hold:1",
            "--csv",
            "-",
        ])
        .output()
        .unwrap();
    // SIGTERM: the solver shuts down cleanly and says what it did.
    unsafe_sigterm(solver.id());
    let solver_out = solver.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(stdout.lines().count(), 4, "{stdout}");
    assert!(solver_out.status.success());
    let solver_err = String::from_utf8_lossy(&solver_out.stderr);
    assert!(solver_err.contains("stopped after 3 answers, 0 rejected"), "{solver_err}");
}

fn unsafe_sigterm(pid: u32) {
    let status = Command::new("kill").args(["-TERM", &pid.to_string()]).status().unwrap();
    assert!(status.success());
}

#[test]
fn cli_rig_without_solver_fails_clearly() {
    if !common::isolated("cli_rig_without_solver_fails_clearly") {
        return;
    }
    // With a protocol: `rig` without one stays up serving RunProtocol goals instead.
    let output =
        common::cli(26).args(["rig", "--protocol", "steps:1", "--discovery-timeout", "1"]).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no solver on /rig/stretch_command within 1 s"), "{stderr}");
}

#[test]
fn cli_bad_ros_input_exits_2_without_panicking() {
    if !common::isolated("cli_bad_ros_input_exits_2_without_panicking") {
        return;
    }
    for (env, args, needle) in [
        (Some("abc"), vec!["solver"], "ROS_DOMAIN_ID must be an integer"),
        (None, vec!["rig", "--protocol", "steps:1,-2"], "finite and > 0"),
        (None, vec!["run", "--namespace", "rig"], "invalid node name"),
        (None, vec!["solver", "--max-jump-ratio", "0.5"], "jump ratio"),
        (None, vec!["launch", "--gamma", "nan"], "Gamma"),
    ] {
        let mut command = common::cli(27);
        if let Some(value) = env {
            command.env("ROS_DOMAIN_ID", value);
        }
        let output = command.args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn cli_launch_runs_both_nodes_as_processes() {
    if !common::isolated("cli_launch_runs_both_nodes_as_processes") {
        return;
    }
    let output = common::cli(28)
        .args([
            "launch",
            "--model",
            "theory",
            "--no-record",
            "--no-report",
            "--protocol",
            "ramp:1:2:0.25",
            "--settle",
            "0.3",
            "--csv",
            "-",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert_eq!(String::from_utf8_lossy(&output.stdout).lines().count(), 6);
    for pid in child_pids(&stderr) {
        assert!(!std::path::Path::new(&format!("/proc/{pid}")).exists(), "pid {pid} is still running");
    }
}

#[test]
fn cli_launch_stops_both_children_on_sigterm() {
    if !common::isolated("cli_launch_stops_both_children_on_sigterm") {
        return;
    }
    // A long hold, so the run is still going when it is stopped.
    let mut launch = common::cli(29)
        .args([
            "launch",
            "--model",
            "theory",
            "--no-record",
            "--protocol",
            "steps:1;hold:1000000",
            "--settle",
            "0.2",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = launch.stderr.take().unwrap();
    let reader = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap());
    std::thread::sleep(Duration::from_secs(3));
    let started = Instant::now();
    unsafe_sigterm(launch.id());
    let status = launch.wait().unwrap();
    let stderr = reader.join().unwrap();
    assert!(started.elapsed() < Duration::from_secs(8), "stopping took {:?}", started.elapsed());
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let pids = child_pids(&stderr);
    assert_eq!(pids.len(), 2, "{stderr}");
    for pid in pids {
        assert!(!std::path::Path::new(&format!("/proc/{pid}")).exists(), "pid {pid} is still running");
    }
}

/// The pids from `launch: solver pid A, rig pid B`.
fn child_pids(stderr: &str) -> Vec<u32> {
    let line = stderr.lines().find(|l| l.starts_with("launch: solver pid")).unwrap_or("");
    line.split(|c: char| !c.is_ascii_digit()).filter_map(|t| t.parse().ok()).collect()
}

/// Issue 14 item 3: `stretch-rig solver` plus two `stretch-rig rig` processes (`ramp:1:2:0.01`
/// and `ramp:3:4:0.01 --rig-name rig2`) both exited 0 with each other's answers in their CSVs
/// (rows whose stretch differs from the commanded one). Now each rig gets a cylinder of its own
/// (from rest, so the second ramp starts at 1.5: 3 would be a x14 jump from rest, refused as it
/// would be on a solver of its own) and accepts only the states that echo its rig_id.
#[test]
fn two_rig_processes_on_one_solver_each_get_only_their_own_answers() {
    if !common::isolated("two_rig_processes_on_one_solver_each_get_only_their_own_answers") {
        return;
    }
    let solver = common::cli(30).args(["solver", "--gamma", "10"]).stderr(Stdio::piped()).spawn().unwrap();
    let rig = |protocol: &str, name: &str| {
        common::cli(30)
            .args(["rig", "--protocol", protocol, "--rig-name", name, "--settle", "0.5", "--csv", "-"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let first = rig("ramp:1:2:0.01", "rig");
    let second = rig("ramp:1.5:2.5:0.01", "rig2");
    let (first, second) = (first.wait_with_output().unwrap(), second.wait_with_output().unwrap());
    unsafe_sigterm(solver.id());
    let solver_out = solver.wait_with_output().unwrap();
    let solver_err = String::from_utf8_lossy(&solver_out.stderr);
    for (output, from, to) in [(&first, 1.0, 2.0), (&second, 1.5, 2.5)] {
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "{stderr}\nsolver: {solver_err}");
        let stdout = String::from_utf8_lossy(&output.stdout);
        let rows: Vec<Vec<&str>> = stdout.lines().skip(1).map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 101, "{stdout}");
        let mut theory = TheoryModel::new(10.0).unwrap();
        for (i, row) in rows.iter().enumerate() {
            let (commanded, stretch): (f64, f64) = (row[1].parse().unwrap(), row[2].parse().unwrap());
            assert_eq!(commanded, stretch, "an answer to another rig's command: {row:?}");
            assert_eq!(row[0], (i + 1).to_string());
            assert!((from..=to).contains(&stretch), "{row:?}");
            // Its own cylinder: the theory fed this rig's commands alone, from rest.
            let tension: f64 = row[3].parse().unwrap();
            assert_eq!(tension, theory.step(stretch).unwrap().tension, "{row:?}");
        }
    }
    assert!(solver_err.contains("stopped after 202 answers, 0 rejected"), "{solver_err}");
}
