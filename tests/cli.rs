//! The `stretch-rig` command line as a user meets it: outputs, formats, exit codes.

use std::path::Path;
use std::process::{Command, Output};

fn stretch_rig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stretch-rig")).args(args).output().expect("the binary runs")
}

fn stdout(output: &Output) -> String {
    String::from_utf8(output.stdout.clone()).unwrap()
}

fn stderr(output: &Output) -> String {
    String::from_utf8(output.stderr.clone()).unwrap()
}

#[test]
fn theory_json_is_one_object_with_the_documented_keys_at_full_precision() {
    let out = stretch_rig(&["theory", "--gamma", "10", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let value: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("exactly one JSON value");
    let object = value.as_object().expect("a JSON object");
    for key in [
        "gamma",
        "eps",
        "lambda_min",
        "lambda_minus",
        "lambda_plus",
        "lambda1",
        "lambda2",
        "tension_plateau",
        "amplitude",
        "l_wall_asymptotic",
    ] {
        assert!(object.get(key).is_some_and(serde_json::Value::is_f64), "{key} missing or not a number");
    }
    // Full f64 precision: the printed numbers round-trip to the library's values.
    let theory = stretch_rig::physics::theory::Theory::new(10.0).unwrap();
    let co = theory.coexistence().unwrap();
    assert_eq!(object["lambda1"].as_f64(), Some(co.lambda1));
    assert_eq!(object["tension_plateau"].as_f64(), Some(co.tension));
    assert_eq!(object["amplitude"].as_f64(), Some(co.amplitude));
}

#[test]
fn theory_json_has_nulls_below_the_critical_point() {
    let out = stretch_rig(&["theory", "--gamma", "5", "--json"]);
    assert!(out.status.success());
    let value: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(value["phase_separates"], serde_json::Value::Bool(false));
    for key in [
        "lambda_minus",
        "lambda_plus",
        "lambda1",
        "lambda2",
        "tension_plateau",
        "amplitude",
        "l_wall_asymptotic",
    ] {
        assert!(value[key].is_null(), "{key} should be null");
    }
    assert!(value["lambda_min"].is_f64());
    let text = stretch_rig(&["theory", "--gamma", "5"]);
    assert!(stdout(&text).contains("no phase separation"));
}

#[test]
fn theory_text_names_every_quantity() {
    let out = stretch_rig(&["theory"]);
    assert!(out.status.success());
    let text = stdout(&out);
    for key in
        ["lambda_min", "lambda_minus", "lambda_plus", "lambda1", "lambda2", "tension_plateau", "amplitude"]
    {
        assert!(text.contains(key), "{key} missing from\n{text}");
    }
}

#[test]
fn printed_gradient_term_gives_narrower_walls() {
    let wall = |gradient: &str| {
        let out = stretch_rig(&["theory", "--gamma", "6", "--json", "--gradient", gradient]);
        let value: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        value["l_wall_asymptotic"].as_f64().unwrap()
    };
    let ratio = wall("paper-printed") / wall("neo-hookean");
    assert!((ratio - (33.0f64 / 34.0).sqrt()).abs() < 1e-15, "ratio {ratio}");
}

#[test]
fn cycle_csv_is_the_hysteresis_loop() {
    let out = stretch_rig(&["theory", "--gamma", "10", "--cycle", "0.3:5:0.1"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("stretch,branch,tension,amplitude,phase,bead_fraction"));
    let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    assert_eq!(rows.len(), 2 * 47 + 1);
    let first = &rows[0];
    assert_eq!((first[0].as_str(), first[1].as_str(), first[4].as_str()), ("0.3", "loading", "homogeneous"));
    // Separated at 2.75 (just below lambda_+ = 2.7505) on the way back, homogeneous on the way up.
    let at = |stretch: f64, branch: &str| {
        rows.iter()
            .find(|r| (r[0].parse::<f64>().unwrap() - stretch).abs() < 1e-9 && r[1] == branch)
            .unwrap_or_else(|| panic!("no row at {stretch} {branch}"))
            .clone()
    };
    assert_eq!(at(0.5, "loading")[4], "homogeneous");
    assert_eq!(at(0.6, "loading")[4], "separated");
    assert_eq!(at(4.4, "loading")[4], "separated");
    assert_eq!(at(4.6, "loading")[4], "homogeneous");
    assert_eq!(at(2.8, "unloading")[4], "homogeneous");
    assert_eq!(at(2.7, "unloading")[4], "separated");
    assert_eq!(at(0.4, "unloading")[4], "separated");
    assert_eq!(at(0.3, "unloading")[4], "homogeneous");
}

#[test]
fn bad_arguments_exit_with_2_and_a_message_naming_the_problem() {
    let cases: [(&[&str], &str); 9] = [
        (&["theory", "--gamma", "nan"], "NaN"),
        (&["theory", "--gamma", "-3"], "-3"),
        (&["theory", "--gamma", "0"], "> 0"),
        (&["theory", "--gamma", "inf"], "inf"),
        (&["theory", "--gamma", "ten"], "not a number"),
        (&["theory", "--cycle", "0.3:5"], "FROM:TO:STEP"),
        (&["theory", "--cycle", "0.3:5:0"], "STEP"),
        (&["theory", "--cycle", "-1:5:0.1"], "FROM"),
        (&["theory", "--cycle", "0.3:nan:0.1"], "TO"),
    ];
    for (args, needle) in cases {
        let out = stretch_rig(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let message = stderr(&out);
        assert!(message.contains(needle), "{args:?}: '{needle}' not in {message}");
        assert!(!message.contains("panicked"), "{message}");
        assert!(out.stdout.is_empty(), "{args:?} printed to stdout");
    }
    let out = stretch_rig(&["theory", "--json", "--cycle", "1:2:0.5"]);
    assert_eq!(out.status.code(), Some(2));
    let out = stretch_rig(&["no-such-command"]);
    assert_eq!(out.status.code(), Some(2));
}

fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn plot_theory_writes_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("figures");
    let out = stretch_rig(&["plot", "theory", "--out", out_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let written: Vec<&str> = std::str::from_utf8(&out.stdout).unwrap().lines().collect();
    assert_eq!(written.len(), 3);
    for name in ["fig2_energy_tension.png", "fig3_tension_amplitude_loop.png", "wall_length_asymptotic.png"] {
        let path = out_dir.join(name);
        let (w, h) = png_size(&path);
        assert!(w >= 800 && h >= 600, "{name}: {w}x{h}");
        // Not blank: a drawn figure compresses far worse than a white page.
        assert!(std::fs::metadata(&path).unwrap().len() > 20_000, "{name} looks empty");
    }
}

#[test]
fn the_laws_figures_and_the_phase_diagram_are_written() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("figures");
    let out =
        stretch_rig(&["plot", "theory", "--law", "gent", "--jm", "20", "--out", out_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let out = stretch_rig(&["plot", "phase-diagram", "--out", out_dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    for name in [
        "fig2_energy_tension_gent_jm20.png",
        "fig3_tension_amplitude_loop_gent_jm20.png",
        "phase_diagram.png",
    ] {
        let path = out_dir.join(name);
        let (w, h) = png_size(&path);
        assert!(w >= 1400 && h >= 600, "{name}: {w}x{h}");
        assert!(std::fs::metadata(&path).unwrap().len() > 20_000, "{name} looks empty");
    }
    // The neo-Hookean files are not written for another law (they would be the paper's).
    assert!(!out_dir.join("fig2_energy_tension.png").exists());
}

#[test]
fn theory_of_a_law_reports_its_critical_point_and_plateau() {
    let out = stretch_rig(&["theory", "--gamma", "10", "--law", "gent", "--jm", "20", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let value: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("one JSON object");
    assert_eq!(value["material"], serde_json::json!({"law": "gent", "jm": 20.0}));
    let theory = stretch_rig::physics::theory::Theory::with_material(
        10.0,
        stretch_rig::physics::material::Material::gent(20.0).unwrap(),
    )
    .unwrap();
    let c = theory.coexistence().unwrap();
    assert_eq!(value["tension_plateau"].as_f64(), Some(c.tension));
    assert_eq!(value["lambda2"].as_f64(), Some(c.lambda2));
    assert_eq!(value["gamma_critical"].as_f64(), Some(theory.critical().gamma));
    // Neo-Hookean: the keys of before the laws, no material.
    let out = stretch_rig(&["theory", "--gamma", "10", "--json"]);
    let value: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert!(value.get("material").is_none() && value.get("gamma_critical").is_none(), "{value}");
    // Mooney-Rivlin beads below sqrt(32): Gamma = 5 separates at f = 0.5 (Gamma_c = 3.915).
    let out = stretch_rig(&["theory", "--gamma", "5", "--law", "mooney-rivlin", "--i2-fraction", "0.5"]);
    let text = stdout(&out);
    assert!(text.contains("gamma_critical     3.91498283402") && text.contains("tension_plateau"), "{text}");
}

#[test]
fn plot_into_an_unwritable_place_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("a-file");
    std::fs::write(&blocker, b"not a folder").unwrap();
    let out = stretch_rig(&["plot", "theory", "--out", blocker.join("sub").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("cannot create figure folder"), "{}", stderr(&out));
}

#[test]
fn wall_json_reports_the_wall_and_the_profile_csv_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("profile.csv");
    let out = stretch_rig(&["wall", "--gamma", "6", "--json", "--profile", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let value: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("one JSON object");
    for key in
        ["l_wall", "l_wall_current", "lambda_bead", "lambda_string", "tension", "wall_position", "seconds"]
    {
        assert!(value[key].is_f64(), "{key} missing");
    }
    assert_eq!(value["phase"], "separated");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("z,current_z,stretch,radius"));
    assert_eq!(lines.count(), value["dofs"].as_u64().unwrap() as usize);
    assert!(!dir.path().join("profile.csv.partial").exists());
}

#[test]
fn wall_bad_arguments_exit_2_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("profile.csv");
    let csv = csv.to_str().unwrap();
    for (args, needle) in [
        (vec!["wall", "--gamma", "5", "--profile", csv], "sqrt(32)"),
        (vec!["wall", "--gamma", "nan", "--profile", csv], "NaN"),
        (vec!["wall", "--mean-stretch", "-1", "--profile", csv], "stretch"),
        (vec!["wall", "--length", "0", "--profile", csv], "length"),
        (vec!["wall", "--elements", "0", "--profile", csv], "element"),
        (vec!["wall", "--degree", "12", "--profile", csv], "degree"),
    ] {
        let out = stretch_rig(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{args:?}: {}", stderr(&out));
        assert!(!std::path::Path::new(csv).exists(), "{args:?} wrote a profile");
    }
}

#[test]
fn plot_walls_writes_the_figure() {
    let dir = tempfile::tempdir().unwrap();
    let out = stretch_rig(&["plot", "walls", "--out", dir.path().to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let (w, h) = png_size(&dir.path().join("fig4_walls.png"));
    assert!(w >= 1000 && h >= 500);
}

/// Issue 16: a RUST_LOG that is not a filter, and ROS 2 parameters that are not the node's,
/// are the user's input: exit 2, naming the value, before any node starts. Parameters from
/// `-p` and `--params-file` are checked as their flags (the dry run shows them applied).
#[test]
fn bad_log_filters_and_parameters_exit_2_and_good_ones_apply() {
    let bad_filter = Command::new(env!("CARGO_BIN_EXE_stretch-rig"))
        .args(["theory", "--gamma", "10"])
        .env("RUST_LOG", "stretch_rig=loud")
        .output()
        .unwrap();
    assert_eq!(bad_filter.status.code(), Some(2), "{}", stderr(&bad_filter));
    assert!(
        stderr(&bad_filter).contains("RUST_LOG=\"stretch_rig=loud\" is not a log filter"),
        "{}",
        stderr(&bad_filter)
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("params.yaml");
    std::fs::write(&file, "/**:\n  ros__parameters:\n    gamma: 8\n    protocol: \"steps:1,2,3\"\n").unwrap();
    let file = file.to_str().unwrap();
    for (args, needle) in [
        (vec!["solver", "--ros-args", "-p", "gamma:=x"], "gamma is a Double parameter, got x"),
        (vec!["solver", "--ros-args", "-p", "gamma:=-1"], "--gamma"),
        (vec!["solver", "--ros-args", "-p", "speed:=3"], "no parameter 'speed'"),
        (vec!["rig", "--ros-args", "--params-file", "/no/such.yaml"], "--params-file /no/such.yaml"),
        (vec!["run", "--ros-args", "-p", "radial:=4"], "`run` has no parameter 'radial'"),
    ] {
        let out = stretch_rig(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{args:?}: {}", stderr(&out));
        assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
    }
    let out =
        stretch_rig(&["run", "--dry-run", "--ros-args", "--params-file", file, "-p", "max_jump_ratio:=4"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).contains("overrides: gamma=8, max_jump_ratio=4, protocol=steps:1,2,3"),
        "{}",
        stdout(&out)
    );
}
