//! Issue 17 through the ROS rig: the shipped load-controlled scene run end to end (`stretch-rig
//! run`: solver, rig and recorder in one process over DDS, inside a loopback-only network
//! namespace of its own), its snap-throughs against the theory's tension maximum and minimum; the
//! scene, CLI and action checks of bad tensions.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use stretch_rig::physics::theory::Theory;
use stretch_rig::record::read_bag;
use stretch_rig::ros::msgs::{RosMessage, StretchCommand};
use stretch_rig::scene::{Overrides, Scene};

const BIN: &str = env!("CARGO_BIN_EXE_stretch-rig");

fn launch_scripts() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("launch_scripts")
}

fn cli_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).current_dir(dir).args(args).output().unwrap()
}

/// One `run` CSV row: (control, commanded, stretch, tension, phase).
fn rows(csv: &str) -> Vec<(String, f64, f64, f64, String)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("{name}"));
    let (c, v, s, t, p) =
        (column("control"), column("commanded"), column("stretch"), column("tension"), column("phase"));
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .map(|f| {
            (
                f[c].to_owned(),
                f[v].parse().unwrap(),
                f[s].parse().unwrap(),
                f[t].parse().unwrap(),
                f[p].to_owned(),
            )
        })
        .collect()
}

/// The load-controlled Gamma = 10 cycle of the 1-D wall model (L = 100 a) over DDS: every command
/// goes out as CONTROL_TENSION, every answer carries the imposed tension exactly and the stretch
/// the cylinder took, homogeneous; the cylinder snaps to the string between two commands within
/// 1 % of the theory's T_max and back within 1 % of T_min (the commands are 0.02 apart, 0.2 %);
/// the bag, its export and the report say which control each command had.
#[test]
fn the_load_scene_runs_over_ros_and_snaps_at_the_theorys_tension_maximum_and_minimum() {
    if !common::isolated("the_load_scene_runs_over_ros_and_snaps_at_the_theorys_tension_maximum_and_minimum")
    {
        return;
    }
    common::require_loopback_only_network();
    let temp = tempfile::tempdir().unwrap();
    let scene = launch_scripts().join("gamma10_wall1d_load_cycle.toml");
    let output = Command::new(BIN)
        .current_dir(temp.path())
        .env("ROS_DOMAIN_ID", "83")
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .args(["run", scene.to_str().unwrap(), "--csv", "out/run.csv", "--settle", "1"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let rows = rows(&std::fs::read_to_string(temp.path().join("out/run.csv")).unwrap());
    let n = Scene::load(&scene, &Overrides::default()).unwrap().commands.len();
    assert_eq!(rows.len(), n);
    for (control, commanded, _, tension, phase) in &rows {
        assert_eq!((control.as_str(), phase.as_str()), ("tension", "homogeneous"));
        assert_eq!(tension, commanded, "the answer carries the imposed tension");
    }
    let theory = Theory::new(10.0).unwrap();
    let snap = theory.load_control().unwrap();
    let (t_max, t_min) = (snap.loading.tension, snap.unloading.tension);
    // Jumps: consecutive commands whose stretches lie on the two sides of the spinodal region.
    let (bead, string) = (snap.loading.from, snap.unloading.from);
    let mut loading = None;
    let mut unloading = None;
    for pair in rows.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        if a.2 < bead && b.2 > string {
            assert!(loading.is_none(), "one loading jump: {pair:?}");
            loading = Some((a.3, b.3, b.2));
        }
        if a.2 > string && b.2 < bead {
            assert!(unloading.is_none(), "one unloading jump: {pair:?}");
            unloading = Some((a.3, b.3, b.2));
        }
    }
    let (before, after, landed) = loading.expect("a loading jump");
    println!("loading jump between T = {before} and {after} (T_max = {t_max}), to stretch {landed}");
    assert!(before < t_max + 0.01 * t_max && after > t_max - 0.01 * t_max, "{before} {after} vs {t_max}");
    assert!((before - t_max).abs() < 0.01 * t_max && (after - t_max).abs() < 0.01 * t_max);
    assert!((landed - snap.loading.to).abs() < 0.05 * snap.loading.to, "{landed} vs {}", snap.loading.to);
    let (before, after, landed) = unloading.expect("an unloading jump");
    println!("unloading jump between T = {before} and {after} (T_min = {t_min}), to stretch {landed}");
    assert!((before - t_min).abs() < 0.01 * t_min && (after - t_min).abs() < 0.01 * t_min);
    assert!(landed < bead, "{landed}");
    // The bag holds the tension commands as sent (CONTROL_TENSION, the stretch NaN).
    let bags = temp.path().join("bags");
    let bag = std::fs::read_dir(&bags).unwrap().next().unwrap().unwrap().path();
    let contents = read_bag(&bag).unwrap();
    let commands: Vec<StretchCommand> = contents
        .messages
        .iter()
        .filter(|m| m.type_name == StretchCommand::type_name())
        .map(|m| StretchCommand::decode(&m.data).unwrap())
        .collect();
    assert_eq!(commands.len(), n);
    assert!(commands.iter().all(|c| c.control == StretchCommand::CONTROL_TENSION && c.stretch.is_nan()));
    let export = Command::new(BIN).args(["bag", "export", "--csv"]).arg(&bag).output().unwrap();
    let text = String::from_utf8_lossy(&export.stdout);
    assert!(export.status.success() && text.lines().skip(1).all(|l| l.ends_with(",tension")), "{text}");
    // The report of the run (the scene's) and of the bag draw the load loop and compare stretches.
    for dir in [temp.path().join("out/report/gamma10_wall1d_load_cycle"), temp.path().join("from_bag")] {
        if dir.ends_with("from_bag") {
            let output =
                Command::new(BIN).args(["report"]).arg(&bag).arg("--out").arg(&dir).output().unwrap();
            assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        }
        assert!(dir.join("load_control.png").is_file(), "{}", dir.display());
        let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
        assert!(md.contains(&format!("over {n} commands")) && md.contains("| tension |"), "{md}");
    }
}

/// A scene's tension that no state carries, or NaN, exits 2 naming the limit and its line, for
/// `run` and `launch`, before any node starts (nothing is written); the rig's `--protocol` too.
#[test]
fn bad_tensions_exit_2_naming_the_limit() {
    let temp = tempfile::tempdir().unwrap();
    let head = "[cylinder]\ngamma = 10.0\nlength = 100.0\n[model]\nkind = \"wall1d\"\n[protocol]\n";
    let cases = [
        (
            "nan.toml",
            "segments = [{ kind = \"force-steps\", tensions = [9.0, nan] }]",
            "a tension must be finite",
        ),
        (
            "compressed.toml",
            "segments = [{ kind = \"force-steps\", tensions = [-1e250] }]",
            "is beyond what any homogeneous state carries in the models' stretch range [1e-100, 1e100]: T must lie in [",
        ),
        (
            "above.toml",
            "spec = \"force-ramp:8:9:0.5; force-steps:1e150\"",
            "tension T = 1e150 (pi mu a^2) is beyond what any homogeneous state carries",
        ),
        (
            "word.toml",
            "segments = [{ kind = \"force-ramp\", from = \"min\", to = 9.0, step = 0.5 }]",
            "is not a tension",
        ),
        ("spec_nan.toml", "spec = \"force-cycle:8:nan:0.1\"", "tension must be finite"),
    ];
    let work = temp.path().join("work");
    std::fs::create_dir(&work).unwrap();
    for (name, protocol, needle) in cases {
        let path = temp.path().join(name);
        std::fs::write(&path, format!("{head}{protocol}\n")).unwrap();
        for command in ["run", "launch"] {
            let output = cli_in(&work, &[command, path.to_str().unwrap()]);
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert_eq!(output.status.code(), Some(2), "{name}: {stderr}");
            assert!(stderr.contains(needle) && stderr.contains("line 7:"), "{name}: {needle}: {stderr}");
            assert!(!stderr.contains("panicked") && output.stdout.is_empty(), "{stderr}");
        }
    }
    // The limit named is the theory's: T(1e-100) and T(1e100) of Gamma = 10.
    let theory = Theory::new(10.0).unwrap();
    let (lo, hi) = theory.tension_range();
    assert!(lo < -1e199 && hi > 1e99, "{lo} {hi}");
    let output = cli_in(&work, &["rig", "--protocol", "force-steps:9,1e150", "--discovery-timeout", "0"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("force-steps:9,1e150") && stderr.contains("T must lie in ["), "{stderr}");
    assert!(std::fs::read_dir(&work).unwrap().next().is_none(), "bad scenes wrote nothing");
}
