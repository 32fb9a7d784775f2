//! Interop with real ROS 2 (rclpy on rmw_fastrtps_cpp, Kilted wheels from PyPI): an rclpy node
//! drives the Rust solver through `/rig/stretch_command` (the custom message) and receives
//! `/rig/tension` (std_msgs); and the Rust CDR bytes of every message match rclpy's encoder.
//! They build the venv of `tools/ros-python-env.sh` themselves when it is missing or stale
//! (`target/ros-venv`, or `$ROS_VENV`; about 35 s from scratch, needs PyPI), and run in a
//! loopback-only network namespace of their own (`common::isolated`).

mod common;

use std::path::PathBuf;
use std::process::{Command, Output, Stdio};

use stretch_rig::physics::model::{RigModel, TheoryModel};
use stretch_rig::ros::msgs::{CylinderProfile, Float64, Header, RigState, StretchCommand, Time, to_cdr};

const BIN: &str = env!("CARGO_BIN_EXE_stretch-rig");

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Builds the rclpy venv if it is missing or stale (this needs the network, so it comes before
/// the namespace), then runs the test in a loopback-only network namespace (`common::isolated`).
fn isolated_with_venv(test_name: &str) -> bool {
    common::ros_venv_setup();
    common::isolated(test_name)
}

/// `tools/ros_interop/peer.py ARGS` in the venv, not started yet.
fn peer_command(domain_id: u16, args: &[String]) -> Command {
    common::require_loopback_only_network();
    let setup = common::ros_venv_setup();
    let script = repo().join("tools/ros_interop/peer.py");
    let mut command = Command::new("bash");
    command
        .arg("-c")
        .arg(r#". "$1" && shift && exec timeout 90 python "$@""#)
        .arg("peer")
        .arg(setup)
        .arg(script)
        .args(args)
        .env("ROS_DOMAIN_ID", domain_id.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    command
}

/// Runs `tools/ros_interop/peer.py ARGS` in the venv.
fn peer(domain_id: u16, args: &[String]) -> Output {
    peer_command(domain_id, args).output().expect("cannot run bash")
}

/// `stretch-rig solver ARGS` on loopback in `domain_id`, its stderr piped.
fn solver(domain_id: u16, args: &[&str]) -> std::process::Child {
    node(domain_id, &[&["solver"], args].concat())
}

fn field<'a>(line: &'a str, key: &str) -> &'a str {
    let start =
        line.find(&format!("\"{key}\": ")).unwrap_or_else(|| panic!("no {key} in {line}")) + key.len() + 4;
    let rest = &line[start..];
    let end = if let Some(stripped) = rest.strip_prefix('"') {
        stripped.find('"').unwrap() + 2
    } else {
        rest.find([',', '}']).unwrap()
    };
    rest[..end].trim_matches('"')
}

/// `peer.py drive /rig COMMANDS` against a Gamma = 10 theory solver in `domain_id`; the peer's
/// stdout (one JSON line per answer) once both ended cleanly.
fn drive(domain_id: u16, commands: &[&str]) -> String {
    let mut solver = solver(domain_id, &["--gamma", "10"]);
    let mut args = vec!["drive".to_owned(), "/rig".to_owned()];
    args.extend(commands.iter().map(|s| s.to_string()));
    let output = peer(domain_id, &args);
    let _ = Command::new("kill").args(["-TERM", &solver.id().to_string()]).status();
    let solver_status = solver.wait().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "rclpy peer failed:\n{stdout}\n{stderr}");
    assert!(solver_status.success(), "the solver did not stop cleanly: {solver_status}");
    stdout
}

#[test]
fn an_rclpy_node_drives_the_rust_solver_and_receives_its_tension() {
    if !isolated_with_venv("an_rclpy_node_drives_the_rust_solver_and_receives_its_tension") {
        return;
    }
    let stretches = ["1.0", "1.5", "nan", "3.0", "0.9"];
    let stdout = drive(41, &stretches);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), stretches.len(), "{stdout}");
    let mut theory = TheoryModel::new(10.0).unwrap();
    for (i, (line, stretch)) in lines.iter().zip(stretches).enumerate() {
        assert_eq!(field(line, "seq"), (i + 1).to_string());
        assert_eq!(field(line, "rig_id"), "interop_peer", "the state echoes the command's rig_id");
        if stretch == "nan" {
            assert_eq!(field(line, "phase"), "255", "{line}");
            assert!(field(line, "error").contains("finite"), "{line}");
            assert_eq!(field(line, "tension_topic"), "null", "no /rig/tension for a rejected command");
            continue;
        }
        let expected = theory.step(stretch.parse().unwrap()).unwrap().tension;
        let via_state: f64 = field(line, "tension").parse().unwrap();
        let via_topic: f64 = field(line, "tension_topic").parse().unwrap();
        // JSON carries Python's shortest round-trip repr: exact.
        assert_eq!(via_state, expected, "{line}");
        assert_eq!(via_topic, expected, "{line}");
        assert_eq!(field(line, "model"), "theory");
    }
}

/// Issue 17: an rclpy node imposes tensions (`control = CONTROL_TENSION`, `stretch` left at
/// rclpy's default 0.0, which the solver does not read) between stretch commands; each RigState
/// carries the imposed tension and the stretch the cylinder took (the theory's, exactly, fed the
/// same commands: a snap to the string past T_max), /rig/tension the same tension; an unknown
/// control and bad tensions are refused by name and keep the cylinder where it was.
#[test]
fn an_rclpy_node_imposes_tensions_and_gets_stretch_and_tension_back() {
    if !isolated_with_venv("an_rclpy_node_imposes_tensions_and_gets_stretch_and_tension_back") {
        return;
    }
    use stretch_rig::physics::load_control::HomogeneousBranch;
    use stretch_rig::physics::theory::Theory;
    let commands = [
        "0.4",
        "tension=10",
        "tension=10.8",
        "control=7:9",
        "tension=nan",
        "tension=1e150",
        "tension=9",
        "1.0",
    ];
    let stdout = drive(47, &commands);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), commands.len(), "{stdout}");
    let theory = Theory::new(10.0).unwrap();
    let snap = theory.load_control().unwrap();
    let mut reference = TheoryModel::new(10.0).unwrap();
    for (line, command) in lines.iter().zip(commands) {
        let refused = |needle: &str| {
            assert_eq!(field(line, "phase"), "255", "{line}");
            assert!(field(line, "error").contains(needle), "{needle}: {line}");
            assert_eq!(field(line, "tension_topic"), "null", "no /rig/tension for a rejected command");
        };
        let expected = match command {
            "control=7:9" => {
                refused("CONTROL_TENSION (1");
                continue;
            }
            "tension=nan" => {
                refused("finite");
                continue;
            }
            "tension=1e150" => {
                refused("T must lie in [");
                continue;
            }
            c => match c.strip_prefix("tension=") {
                Some(t) => reference.step_tension(t.parse().unwrap()).unwrap(),
                None => reference.step(c.parse().unwrap()).unwrap(),
            },
        };
        let (stretch, tension): (f64, f64) =
            (field(line, "stretch").parse().unwrap(), field(line, "tension").parse().unwrap());
        assert_eq!((stretch, tension), (expected.stretch, expected.tension), "{command}: {line}");
        assert_eq!(field(line, "tension_topic").parse::<f64>().unwrap(), tension, "{line}");
        if let Some(t) = command.strip_prefix("tension=") {
            assert_eq!(tension, t.parse::<f64>().unwrap(), "the imposed tension: {line}");
        }
    }
    // The commands did what the theory says: T = 10 on the bead branch, past T_max = 10.738 a
    // snap to the string (kept by T = 9 > T_min after the refusals).
    let at = |i: usize| field(lines[i], "stretch").parse::<f64>().unwrap();
    let bead = theory.stretch_at_tension(10.0, HomogeneousBranch::Bead).unwrap().unwrap();
    assert!((at(1) - bead).abs() < 1e-12 && at(1) < snap.loading.from, "{}", lines[1]);
    assert!(at(2) > snap.loading.to && at(6) > snap.unloading.from, "{} {}", lines[2], lines[6]);
}

/// An encoder of our own for the test: CDR with positions of the alignment padding recorded,
/// because rclpy leaves padding bytes uninitialised.
#[derive(Default)]
struct Layout {
    bytes: Vec<u8>,
    padding: Vec<bool>,
}

impl Layout {
    fn align(&mut self, n: usize) {
        while !self.bytes.len().is_multiple_of(n) {
            self.bytes.push(0);
            self.padding.push(true);
        }
    }
    fn put(&mut self, align: usize, data: &[u8]) {
        self.align(align);
        self.bytes.extend_from_slice(data);
        self.padding.extend(std::iter::repeat_n(false, data.len()));
    }
    fn string(&mut self, s: &str) {
        self.put(4, &(s.len() as u32 + 1).to_le_bytes());
        self.put(1, s.as_bytes());
        self.put(1, &[0]);
    }
    fn header(&mut self, h: &Header) {
        let nanos = h.stamp.to_nanos();
        self.put(4, &(nanos.div_euclid(1_000_000_000) as i32).to_le_bytes());
        self.put(4, &(nanos.rem_euclid(1_000_000_000) as u32).to_le_bytes());
        self.string(&h.frame_id);
    }
    fn f64s(&mut self, values: &[f64]) {
        self.put(4, &(values.len() as u32).to_le_bytes());
        for v in values {
            self.put(8, &v.to_le_bytes());
        }
    }
}

fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header {
    Header { stamp: Time::new(sec, nanosec), frame_id: frame_id.into() }
}

/// The same values as `samples()` in peer.py, with their layout.
fn samples() -> Vec<(&'static str, Vec<u8>, Layout)> {
    let mut out = Vec::new();
    let float = Float64 { data: -2.5 };
    let mut l = Layout::default();
    l.put(8, &float.data.to_le_bytes());
    out.push(("Float64", to_cdr(&float).unwrap(), l));

    let command = StretchCommand {
        header: header(1_700_000_000, 123_456_789, "rig_frame"),
        seq: 42,
        rig_id: "/rig/rig#00ff00ff00ff00ff".into(),
        stretch: 1.75,
        has_rate: true,
        rate: -0.125,
        control: StretchCommand::CONTROL_TENSION,
        tension: 10.5,
    };
    let mut l = Layout::default();
    l.header(&command.header);
    l.put(8, &command.seq.to_le_bytes());
    l.string(&command.rig_id);
    l.put(8, &command.stretch.to_le_bytes());
    l.put(1, &[1]);
    l.put(8, &command.rate.to_le_bytes());
    l.put(1, &[command.control]);
    l.put(8, &command.tension.to_le_bytes());
    out.push(("StretchCommand", to_cdr(&command).unwrap(), l));

    let state = RigState {
        header: header(-5, 7, ""),
        seq: (1 << 40) + 3,
        rig_id: "odd".into(),
        stretch: 2.5,
        gamma: 10.0,
        tension: 9.25,
        amplitude: 1.2111097100082966,
        bead_fraction: 0.25,
        phase: RigState::PHASE_SEPARATED,
        model: "theory".into(),
        solve_time: 1.5e-7,
        newton_iterations: 17,
        residual: 3e-14,
        error_vs_theory: -0.0,
        tension_error_estimate: 2.5e-5,
        amplitude_error_estimate: RigState::NO_ESTIMATE,
        error: "odd len".into(),
    };
    let mut l = Layout::default();
    l.header(&state.header);
    l.put(8, &state.seq.to_le_bytes());
    l.string(&state.rig_id);
    for v in [state.stretch, state.gamma, state.tension, state.amplitude, state.bead_fraction] {
        l.put(8, &v.to_le_bytes());
    }
    l.put(1, &[state.phase]);
    l.string(&state.model);
    l.put(8, &state.solve_time.to_le_bytes());
    l.put(4, &state.newton_iterations.to_le_bytes());
    l.put(8, &state.residual.to_le_bytes());
    l.put(8, &state.error_vs_theory.to_le_bytes());
    l.put(8, &state.tension_error_estimate.to_le_bytes());
    l.put(8, &state.amplitude_error_estimate.to_le_bytes());
    l.string(&state.error);
    out.push(("RigState", to_cdr(&state).unwrap(), l));

    let profile = CylinderProfile {
        header: header(1_700_000_000, 123_456_789, "rig_frame"),
        seq: 9,
        z: vec![0.0, 0.5, 1.0],
        radius: vec![1.0, 0.9, 0.8],
        stretch: vec![1.0, 1.5, 2.0],
        pressure: vec![],
    };
    let mut l = Layout::default();
    l.header(&profile.header);
    l.put(8, &profile.seq.to_le_bytes());
    for values in [&profile.z, &profile.radius, &profile.stretch, &profile.pressure] {
        l.f64s(values);
    }
    out.push(("CylinderProfile", to_cdr(&profile).unwrap(), l));
    out
}

fn hex(text: &str) -> Vec<u8> {
    (0..text.len()).step_by(2).map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap()).collect()
}

#[test]
fn rust_cdr_bytes_match_rclpy_serialize_message() {
    if !isolated_with_venv("rust_cdr_bytes_match_rclpy_serialize_message") {
        return;
    }
    let output = peer(0, &["serialize".to_owned()]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    for (name, ours, layout) in samples() {
        let theirs = hex(field(&stdout, name));
        // 1. The serde encoder (cdr_encoding, what goes on the wire) equals the layout.
        assert_eq!(ours[..4], [0, 1, 0, 0], "{name}: little-endian plain CDR");
        assert_eq!(ours[4..], layout.bytes[..], "{name}: Rust encoder vs the test's layout");
        // 2. rclpy's bytes equal ours except in alignment padding (uninitialised there) and a
        //    tail padding the body to a multiple of 8.
        assert_eq!(theirs[..4], ours[..4], "{name}: encapsulation header");
        let body = &theirs[4..];
        assert!(body.len() >= layout.bytes.len() && body.len() - layout.bytes.len() < 8, "{name}: length");
        assert!(body.len().is_multiple_of(8) || body.len() == layout.bytes.len(), "{name}: tail");
        for (i, (&a, &b)) in layout.bytes.iter().zip(body).enumerate() {
            assert!(layout.padding[i] || a == b, "{name}: byte {i} differs: Rust {a:02x}, rclpy {b:02x}");
        }
        // 3. Our decoder reads rclpy's bytes back to the same message.
        assert_eq!(to_cdr(&decode(name, &theirs)).unwrap(), ours, "{name}");
    }
}

/// rclpy's bytes decoded by the Rust decoder and re-encoded (as one type-erased value).
fn decode(name: &str, bytes: &[u8]) -> Erased {
    use stretch_rig::ros::msgs::from_cdr;
    match name {
        "Float64" => Erased::F(from_cdr(bytes).unwrap()),
        "StretchCommand" => Erased::C(from_cdr(bytes).unwrap()),
        "RigState" => Erased::S(from_cdr(bytes).unwrap()),
        _ => Erased::P(from_cdr(bytes).unwrap()),
    }
}

#[derive(serde::Serialize)]
#[serde(untagged)]
enum Erased {
    F(Float64),
    C(StretchCommand),
    S(RigState),
    P(CylinderProfile),
}

/// The `RIHS01` type hashes the bags record are the ones the ROS 2 build computes: compared with
/// the `type_hashes` of the `.json` type descriptions that the Kilted `std_msgs` wheel ships and
/// that the cmake build of `msg/` writes.
#[test]
fn type_hashes_match_the_installed_type_descriptions() {
    use stretch_rig::ros::msgs::RosMessage;
    use stretch_rig::ros::type_hash::rihs01;
    let venv = common::ros_venv_setup().parent().unwrap().to_owned();
    let cases = [
        (RigState::type_name(), RigState::schema(), "install/share/stretch_rig_msgs/msg/RigState.json"),
        (
            StretchCommand::type_name(),
            StretchCommand::schema(),
            "install/share/stretch_rig_msgs/msg/StretchCommand.json",
        ),
        (
            CylinderProfile::type_name(),
            CylinderProfile::schema(),
            "install/share/stretch_rig_msgs/msg/CylinderProfile.json",
        ),
        (Float64::type_name(), Float64::schema(), "share/std_msgs/msg/Float64.json"),
    ];
    for (type_name, schema, json) in cases {
        let path = venv.join(json);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let installed: serde_json::Value = serde_json::from_str(&text).unwrap();
        let hashes = installed["type_hashes"].as_array().expect("type_hashes");
        let expected = hashes
            .iter()
            .find(|h| h["type_name"] == type_name.as_str())
            .and_then(|h| h["hash_string"].as_str())
            .unwrap_or_else(|| panic!("{type_name} not in {}", path.display()));
        let ours = rihs01(&type_name, &schema).unwrap();
        println!("{type_name}: {ours}");
        assert_eq!(ours, expected, "{type_name}");
        // Every referenced type's hash too (std_msgs/Header, builtin_interfaces/Time).
        for reference in hashes.iter().skip(1) {
            let name = reference["type_name"].as_str().unwrap();
            let short = name.replace("/msg/", "/");
            // The schema from the dependency's own definition on: its text, then its dependencies.
            let dependency_schema = schema.split(&format!("MSG: {short}\n")).nth(1).expect("in the schema");
            let ours = rihs01(name, dependency_schema).unwrap();
            assert_eq!(
                ours,
                reference["hash_string"].as_str().unwrap(),
                "{name} (referenced by {type_name})"
            );
        }
    }
}

/// Issue 16: the solver's settings are ROS 2 parameters, on the six parameter services
/// (`ros::params`). rclpy's parameter client lists and gets them (`-p` on the command line set
/// one), describes them (our ranges, read-only flags and descriptions), sets `max_jump_ratio`
/// (taken, and a parameter event: the next command's jump of x4.5, inside the start's x8, is
/// refused), and is refused a read-only `gamma`, an out-of-range ratio and an atomic set holding
/// a refused value, each with its reason; the rejection's log line reaches `/rosout` under the
/// node's logger name.
#[test]
fn an_rclpy_parameter_client_lists_gets_and_sets_the_solvers_parameters() {
    if !isolated_with_venv("an_rclpy_parameter_client_lists_gets_and_sets_the_solvers_parameters") {
        return;
    }
    let domain_id = 43;
    let solver =
        solver(domain_id, &["--gamma", "10", "--ros-args", "-p", "max_jump_ratio:=8", "-p", "model:=theory"]);
    let output = peer(domain_id, &["params".into(), "/rig".into(), "solver".into()]);
    let _ = Command::new("kill").args(["-TERM", &solver.id().to_string()]).status();
    let solver_out = solver.wait_with_output().unwrap();
    let solver_err = String::from_utf8_lossy(&solver_out.stderr);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "rclpy peer failed:\n{stdout}\n{}\nsolver: {solver_err}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(solver_out.status.success(), "{solver_err}");
    let seen: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    println!("parameter get round trip {:.2} ms, sets {}", seen["get_round_trip_ms"], seen["sets"]);
    let names: Vec<&str> = seen["names"].as_array().unwrap().iter().map(|n| n.as_str().unwrap()).collect();
    for name in ["gamma", "model", "max_jump_ratio", "publish_profile", "use_sim_time"] {
        assert!(names.contains(&name), "{name} not in {names:?}");
    }
    assert_eq!(seen["values"]["gamma"], 10.0);
    assert_eq!(seen["values"]["model"], "theory");
    assert_eq!(seen["values"]["max_jump_ratio"], 8.0, "set by -p max_jump_ratio:=8");
    assert_eq!(seen["gamma_type"], 3, "a double");
    let sets = seen["sets"].as_array().unwrap();
    assert_eq!(sets[0]["successful"], true, "{sets:?}");
    assert_eq!(sets[1]["successful"], false, "{sets:?}");
    assert!(
        sets[1]["reason"].as_str().unwrap().contains("gamma is read-only while the node runs"),
        "{sets:?}"
    );
    assert_eq!(sets[2]["successful"], false, "{sets:?}");
    assert!(
        sets[2]["reason"].as_str().unwrap().contains("max_jump_ratio must be in (1, 1e200], got 0.5"),
        "{sets:?}"
    );
    assert_eq!(seen["atomic"]["successful"], false, "{}", seen["atomic"]);
    assert!(seen["atomic"]["reason"].as_str().unwrap().contains("gamma is read-only"), "{}", seen["atomic"]);
    assert_eq!(seen["after"]["gamma"], 10.0);
    assert_eq!(seen["after"]["max_jump_ratio"], 4.0, "the refused atomic set took nothing");
    // describe_parameters answers our definitions: range, read-only flag, description.
    let described = &seen["descriptors"];
    let gamma = &described["gamma"];
    assert_eq!(gamma["read_only"], true, "{gamma}");
    assert_eq!(gamma["description"], stretch_rig::rig::params::GAMMA.description, "{gamma}");
    let (lo, hi) = stretch_rig::rig::params::GAMMA.range.unwrap();
    assert_eq!(gamma["floating_point_range"], serde_json::json!([[lo, hi, 0.0]]), "{gamma}");
    assert!(gamma["additional_constraints"].as_str().unwrap().starts_with("0 excluded"), "{gamma}");
    let ratio = &described["max_jump_ratio"];
    assert_eq!(ratio["read_only"], false, "{ratio}");
    assert_eq!(ratio["floating_point_range"], serde_json::json!([[1.0, 1e200, 0.0]]), "{ratio}");
    let profile = &described["publish_profile"];
    assert_eq!(
        (profile["type"].as_u64(), profile["read_only"].as_bool()),
        (Some(1), Some(true)),
        "{profile}"
    );
    assert_eq!(profile["floating_point_range"], serde_json::json!([]), "{profile}");
    // The taken set is a parameter event (the refused ones are none).
    assert_eq!(seen["parameter_events"], serde_json::json!([{"max_jump_ratio": 4.0}]), "{seen}");
    let answers = seen["answers"].as_array().unwrap();
    assert_eq!(
        answers[0]["phase"], 0,
        "0.5 (x2.3 from rest) is answered, homogeneous on loading: {answers:?}"
    );
    assert_eq!(answers[1]["phase"], 255, "0.5 -> 2.25, x4.5, is beyond the new limit x4: {answers:?}");
    assert!(answers[1]["error"].as_str().unwrap().contains("jump"), "{answers:?}");
    let rosout = seen["rosout"].as_array().unwrap();
    assert!(
        rosout.iter().any(|m| m["name"] == "rig.solver"
            && m["level"] == 30
            && m["msg"].as_str().unwrap().contains("rejected command seq 2")),
        "{rosout:?}"
    );
    assert!(rosout.iter().any(|m| m["msg"].as_str().unwrap().contains("max_jump_ratio = 4")), "{rosout:?}");
}

/// Runs `stretch-rig ARGS` (a node that runs until SIGTERM) on loopback in `domain_id`, its
/// stderr piped.
fn node(domain_id: u16, args: &[&str]) -> std::process::Child {
    Command::new(BIN)
        .args(args)
        .env("ROS_DOMAIN_ID", domain_id.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// SIGTERM, then the node's exit and stderr.
fn stop(child: std::process::Child) -> (std::process::ExitStatus, String) {
    let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
    let out = child.wait_with_output().unwrap();
    (out.status, String::from_utf8_lossy(&out.stderr).into_owned())
}

/// The one JSON object a peer printed (its failure, with `context`, otherwise).
fn peer_json(output: &Output, context: &str) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "rclpy peer failed:\n{stdout}\n{}\n{context}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// Issue 16: `/rig/state` and `/rig/profile` are transient-local, depth 1: an rclpy subscriber
/// that joins after the run gets the latest state and profile (transient-local reader), last.
/// RustDDS applies the depth when it cleans a writer's history (every 6 s, and only while a
/// reader is matched), so a subscriber that joins soon after a run may get the samples before the
/// latest too (in order); a volatile reader may as well (RustDDS sends a newly matched reader
/// what the writer holds). Volatile readers match: every other test here reads states with one.
#[test]
fn a_late_rclpy_subscriber_gets_the_latest_state_and_profile() {
    if !isolated_with_venv("a_late_rclpy_subscriber_gets_the_latest_state_and_profile") {
        return;
    }
    let domain_id = 44;
    let solver = node(domain_id, &["solver", "--gamma", "10", "--model", "wall1d", "--length", "20"]);
    let rig = Command::new(BIN)
        .args(["rig", "--protocol", "steps:1,1.5,2", "--discovery-timeout", "60", "--settle", "1"])
        .env("ROS_DOMAIN_ID", domain_id.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .output()
        .unwrap();
    assert!(rig.status.success(), "{}", String::from_utf8_lossy(&rig.stderr));
    let output = peer(domain_id, &["late".into(), "/rig".into()]);
    let (status, solver_err) = stop(solver);
    let seen = peer_json(&output, &solver_err);
    assert!(status.success(), "{solver_err}");
    println!("late joiner: latest state after {:.2} s", seen["waited_s"]);
    assert_eq!(seen["ok"], true, "{seen}");
    let state = seen["latched_state"].as_array().unwrap().last().expect("the latest state").clone();
    assert_eq!((&state["seq"], &state["stretch"]), (&3.into(), &2.0.into()), "the latest, last: {seen}");
    assert!(state["rig_id"].as_str().unwrap().starts_with("/rig/rig#"), "{seen}");
    let profile = seen["latched_profile"].as_array().unwrap().last().expect("the latest profile").clone();
    assert_eq!(profile["seq"], 3, "{seen}");
    assert!(profile["points"].as_u64().unwrap() > 10, "{seen}");
    for samples in [&seen["latched_state"], &seen["latched_profile"]] {
        let seqs: Vec<u64> = samples.as_array().unwrap().iter().map(|s| s["seq"].as_u64().unwrap()).collect();
        assert!(
            seqs.windows(2).all(|w| w[0] < w[1]) && seqs.len() <= 3,
            "in order, at most the run's: {seen}"
        );
    }
}

/// Issue 16: `srv/Reset.srv` on the solver. rclpy's service client resets its cylinder after two
/// commands: the answer is the rest state (seq 0, zero tension, homogeneous), and the next jump
/// is checked from the rest stretch (0.21 -> 2.5, x11.7, refused; -> 1.0 taken, the same
/// answer as the first command's).
#[test]
fn an_rclpy_client_resets_the_solvers_cylinder() {
    if !isolated_with_venv("an_rclpy_client_resets_the_solvers_cylinder") {
        return;
    }
    let domain_id = 45;
    let solver = solver(domain_id, &["--gamma", "10"]);
    let output = peer(domain_id, &["reset".into(), "/rig".into(), "solver".into()]);
    let (status, solver_err) = stop(solver);
    let seen = peer_json(&output, &solver_err);
    assert!(status.success(), "{solver_err}");
    println!("reset round trip {:.2} ms", seen["reset_ms"]);
    let rest = TheoryModel::new(10.0).unwrap().stretch();
    let reset = &seen["reset"];
    assert_eq!(reset["seq"], 0, "{seen}");
    assert_eq!(reset["rig_id"], "reset_peer", "{seen}");
    assert_eq!(reset["stretch"], rest, "{seen}");
    assert_eq!(reset["phase"], 0, "{seen}");
    assert!(reset["tension"].as_f64().unwrap().abs() < 1e-12, "{seen}");
    let after = seen["after"].as_array().unwrap();
    assert_eq!(after[0]["phase"], 255, "{seen}");
    assert!(after[0]["error"].as_str().unwrap().contains("jump"), "{seen}");
    assert_eq!(after[1]["tension"], seen["before"][0]["tension"], "from rest again: {seen}");
    assert!(solver_err.contains("rig 'reset_peer' reset to rest"), "{solver_err}");
}

/// Issue 16: the rig without `--protocol` serves `action/RunProtocol.action`. rclpy's
/// ActionClient: a cycle runs to its end with one feedback per command (k of n, in order) and a
/// result that sums it up; a long goal is canceled mid-way and stops after the command in
/// flight (its result says where); a goal sent while it runs and a goal whose protocol does not
/// parse are rejected, the reasons on `/rosout` under the rig's logger name.
#[test]
fn an_rclpy_action_client_runs_cancels_and_is_refused_protocols() {
    if !isolated_with_venv("an_rclpy_action_client_runs_cancels_and_is_refused_protocols") {
        return;
    }
    let domain_id = 46;
    let solver = solver(domain_id, &["--gamma", "10"]);
    let rig = node(domain_id, &["rig", "--gamma", "10", "--discovery-timeout", "60"]);
    let output = peer(domain_id, &["action".into(), "/rig".into(), "rig".into()]);
    let (rig_status, rig_err) = stop(rig);
    let (solver_status, solver_err) = stop(solver);
    let seen = peer_json(&output, &format!("rig: {rig_err}\nsolver: {solver_err}"));
    assert!(rig_status.success() && solver_status.success(), "rig: {rig_err}\nsolver: {solver_err}");
    println!(
        "goal -> first feedback {:.1} ms (first goal, 0.5 s settle included: {:.1} ms); feedback rate {:.0} /s",
        seen["second_feedback_latency_ms"], seen["first_feedback_latency_ms"], seen["feedback_rate_hz"]
    );
    let codes = &seen["status_codes"];
    // 1. Every feedback, in order, then the result.
    let total = stretch_rig::rig::protocol::parse_protocol("cycle:min:5:0.05", 10.0).unwrap().len();
    assert_eq!(seen["first_accepted"], true, "{seen}");
    let result = &seen["first_result"];
    assert_eq!(result["status"], codes["succeeded"], "{result}");
    assert_eq!(
        (result["commands"].as_u64(), result["total"].as_u64()),
        (Some(total as u64), Some(total as u64))
    );
    assert_eq!(
        (&result["rejected"], &result["stopped"], &result["recorded_in"]),
        (&0.into(), &"".into(), &"".into())
    );
    assert!(result["plateau_commands"].as_u64().unwrap() > 10, "{result}");
    assert_eq!(result["plateau_tension_error"], 0.0, "the theory model is the theory: {result}");
    let feedback = seen["first_feedback"].as_array().unwrap();
    assert_eq!(feedback.len(), total, "every feedback: {seen}");
    for (i, f) in feedback.iter().enumerate() {
        assert_eq!(
            (f[0].as_u64(), f[1].as_u64(), f[2].as_u64()),
            (Some(i as u64 + 1), Some(total as u64), Some(i as u64 + 1))
        );
    }
    assert_eq!(feedback[total - 1][3], feedback[0][3], "a cycle ends where it starts");
    // 2. Canceled mid-way, after the command in flight; 3. rejected while it ran.
    assert_eq!(seen["second_accepted"], true, "{seen}");
    assert_eq!(seen["third_accepted"], false, "one goal at a time: {seen}");
    assert_eq!(seen["cancel_goals"], 1, "{seen}");
    let second = &seen["second_result"];
    assert_eq!(second["status"], codes["canceled"], "{second}");
    let (done, of) = (second["commands"].as_u64().unwrap(), second["total"].as_u64().unwrap());
    assert!(done >= seen["seen_before_cancel"].as_u64().unwrap() && done < of / 10, "{seen}");
    assert_eq!(second["stopped"], format!("canceled after command {done} of {of}"), "{second}");
    assert!(seen["second_feedbacks"].as_u64().unwrap() <= done, "{seen}");
    // 4. A protocol that does not parse.
    assert_eq!(seen["bad_accepted"], false, "{seen}");
    let rosout = seen["rosout"].as_array().unwrap();
    let warned = |needle: &str| {
        rosout.iter().any(|m| {
            m["name"] == "rig.rig" && m["level"] == 30 && m["msg"].as_str().unwrap().contains(needle)
        })
    };
    assert!(warned("is running (command"), "the busy rejection's reason on /rosout: {rosout:?}");
    assert!(warned("ramp STEP must be finite and > 0"), "the bad protocol's reason on /rosout: {rosout:?}");
    assert!(
        rig_err.contains("stopped after 2 goals (1 succeeded, 1 canceled, 0 aborted), 2 rejected"),
        "{rig_err}"
    );
}

/// Issue 16: a rig stopped (SIGTERM) while a goal runs still answers it: the goal ends ABORTED
/// (status 6) and its result says after which command the rig stopped.
#[test]
fn a_goal_whose_rig_is_stopped_ends_aborted_saying_where() {
    if !isolated_with_venv("a_goal_whose_rig_is_stopped_ends_aborted_saying_where") {
        return;
    }
    use std::io::{BufRead, BufReader, Read};
    let domain_id = 47;
    let solver = solver(domain_id, &["--gamma", "10"]);
    let rig = node(domain_id, &["rig", "--gamma", "10", "--discovery-timeout", "60"]);
    let mut client = peer_command(domain_id, &["abort".into(), "/rig".into(), "rig".into()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(client.stdout.take().unwrap()).lines();
    let ready = lines.next().and_then(Result::ok);
    let (rig_status, rig_err) = stop(rig);
    let result = lines.next().and_then(Result::ok).unwrap_or_default();
    let mut client_err = String::new();
    let _ = client.stderr.take().unwrap().read_to_string(&mut client_err);
    let client_status = client.wait().unwrap();
    let (_, solver_err) = stop(solver);
    let context = format!("peer: {client_err}\nrig: {rig_err}\nsolver: {solver_err}");
    assert_eq!(ready.as_deref(), Some("ready"), "{context}");
    assert!(client_status.success() && rig_status.success(), "{context}");
    let seen: serde_json::Value =
        serde_json::from_str(&result).unwrap_or_else(|e| panic!("{e}: {result}\n{context}"));
    assert_eq!(seen["status"], 6, "ABORTED: {seen}");
    let (done, total) = (seen["commands"].as_u64().unwrap(), seen["total"].as_u64().unwrap());
    assert!(done >= 50 && done < total, "{seen}");
    assert_eq!(
        seen["stopped"],
        format!("the rig was stopped (SIGINT/SIGTERM) after command {done} of {total}"),
        "{seen}"
    );
    assert!(rig_err.contains("stopped after 1 goals (0 succeeded, 0 canceled, 1 aborted)"), "{rig_err}");
}
