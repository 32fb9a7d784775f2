//! Scenes: every shipped scene loads and `--dry-run`s (starting and writing nothing); bad scenes
//! exit 2 naming the problem (and its line) and write nothing; a theory scene runs end to end
//! with its bag (scene attached) and report; `report` works on a bag and on a scene; a short FEM
//! scene runs under `launch` with the launcher's recorder. DDS tests run in a loopback-only
//! network namespace of their own (`common::isolated`).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use stretch_rig::physics::fem::FemConfig;
use stretch_rig::physics::material::Material;
use stretch_rig::physics::theory::{GradientCoefficient, Theory};
use stretch_rig::physics::wall1d::ContinuumWall;
use stretch_rig::record::read::read_attachment;
use stretch_rig::record::read_bag;
use stretch_rig::rig::material::LawKind;
use stretch_rig::rig::model::{ModelSpec, largest_axial_element};
use stretch_rig::scene::{DEFAULT_SCENE_TOML, Overrides, SCENE_ATTACHMENT, Scene, SceneError};

const BIN: &str = env!("CARGO_BIN_EXE_stretch-rig");

fn launch_scripts() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("launch_scripts")
}

fn shipped_scenes() -> Vec<PathBuf> {
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(launch_scripts())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    scenes.sort();
    scenes
}

/// Runs the CLI in `dir` (so relative outputs would land there).
fn cli_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).current_dir(dir).args(args).output().unwrap()
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn every_shipped_scene_loads_and_dry_runs_without_starting_or_writing_anything() {
    let scenes = shipped_scenes();
    assert!(scenes.len() >= 6, "{scenes:?}");
    let temp = tempfile::tempdir().unwrap();
    for path in &scenes {
        let text = std::fs::read_to_string(path).unwrap();
        let needs_rerun = text.lines().any(|l| l.trim_start().starts_with("rerun") && !l.contains("\"off\""));
        for command in ["run", "launch"] {
            let output = cli_in(temp.path(), &[command, path.to_str().unwrap(), "--dry-run"]);
            let (stdout, stderr) =
                (String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
            if needs_rerun && !cfg!(feature = "rerun") {
                assert_eq!(output.status.code(), Some(2), "{}: {stderr}", path.display());
                assert!(
                    stderr.contains("needs cargo feature `rerun`: rebuild with --features rerun"),
                    "{stderr}"
                );
                continue;
            }
            assert!(output.status.success(), "{command} {}: {stderr}", path.display());
            let scene = Scene::load(path, &Overrides::default()).unwrap();
            assert!(stdout.contains(&format!("scene:    {}", scene.name)), "{stdout}");
            assert!(stdout.contains(&format!("{} model", scene.model.kind())), "{stdout}");
            assert!(stdout.contains(&format!("material: {}", scene.material)), "{stdout}");
            assert!(stdout.contains(&format!("({} commands", scene.commands.len())), "{stdout}");
            // Only what the scene needs: a profile topic only with a consumer-facing model that
            // publishes it, a recorder only when recording.
            assert_eq!(stdout.contains("/rig/profile"), scene.outputs.profile, "{stdout}");
            assert_eq!(stdout.contains("/recorder"), scene.outputs.record, "{stdout}");
            if matches!(scene.model, ModelSpec::Theory) {
                assert!(stdout.contains("no mesh") && !scene.outputs.profile, "{stdout}");
            }
        }
    }
    assert!(entries(temp.path()).is_empty(), "a dry run wrote {:?}", entries(temp.path()));
    // No SCENE: the embedded default, the FEM cycle at Gamma = 10, recorded, with a report.
    let output = cli_in(temp.path(), &["run", "--dry-run"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success());
    assert!(stdout.contains("scene:    gamma10_fem_cycle (<embedded default scene>)"), "{stdout}");
    assert!(stdout.contains("fem (axisymmetric") && stdout.contains("Gamma = 10"), "{stdout}");
    assert!(stdout.contains("report:  out/report/gamma10_fem_cycle"), "{stdout}");
    assert_eq!(
        DEFAULT_SCENE_TOML,
        std::fs::read_to_string(launch_scripts().join("gamma10_fem_cycle.toml")).unwrap()
    );
    // Flags override the scene, and the dry run says so.
    let output =
        cli_in(temp.path(), &["run", "--model", "theory", "--gamma", "8", "--no-record", "--dry-run"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert!(stdout.contains("overrides: gamma=8, model=theory, record=false"), "{stdout}");
    assert!(stdout.contains("theory (closed form") && !stdout.contains("/recorder"), "{stdout}");
    assert!(entries(temp.path()).is_empty());
}

/// The cases of the bad-scene test: (file name, text, what the message says, its line).
fn bad_scenes() -> Vec<(&'static str, String, &'static str, Option<usize>)> {
    let g10 = "[cylinder]\ngamma = 10.0\n";
    vec![
        (
            "unknown_key.toml",
            format!("{g10}\n[model]\nkind = \"fem\"\nradiall = 2\n"),
            "unknown field `radiall`",
            Some(6),
        ),
        ("unknown_section.toml", format!("{g10}[modle]\nkind = \"fem\"\n"), "unknown field `modle`", Some(3)),
        ("bad_type.toml", "[cylinder]\ngamma = \"ten\"\n".into(), "invalid type", Some(2)),
        (
            "length.toml",
            format!("{g10}length = -1.0\n"),
            "length (L/a) must be a number from 0.1 to 10000 a, got -1",
            Some(3),
        ),
        (
            "length_zero.toml",
            format!("{g10}length = 0\n[model]\nkind = \"wall1d\"\n"),
            "length (L/a) must be a number from 0.1 to 10000 a, got 0",
            Some(3),
        ),
        // Issue 14 item 4: every command of this one was rejected at run time, and `report`
        // exited 0 with NaN.
        (
            "length_tiny.toml",
            format!("{g10}length = 1e-300\n[model]\nkind = \"wall1d\"\n"),
            "length (L/a) must be a number from 0.1 to 10000 a, got 1e-300",
            Some(3),
        ),
        (
            "settle.toml",
            format!("{g10}[ros]\nsettle_s = 1e300\n"),
            "[ros] settle_s must be a number of seconds from 0 to 60, got 1e300",
            Some(4),
        ),
        (
            "answer_timeout.toml",
            format!("{g10}[ros]\nanswer_timeout_s = 1e20\n"),
            "[ros] answer_timeout_s must be a number of seconds from 0 to 86400, got 1e20",
            Some(4),
        ),
        (
            "discovery_timeout.toml",
            format!("{g10}[ros]\ndiscovery_timeout_s = -1\n"),
            "[ros] discovery_timeout_s must be a number of seconds from 0 to 86400, got -1",
            Some(4),
        ),
        (
            "ramp_step.toml",
            format!(
                "{g10}[protocol]\nsegments = [{{ kind = \"ramp\", from = 1.0, to = 2.0, step = 0.0 }}]\n"
            ),
            "ramp STEP must be finite and > 0, got 0",
            Some(4),
        ),
        ("ramp_spec_step.toml", format!("{g10}[protocol]\nspec = \"ramp:1:2:-1\"\n"), "ramp STEP", Some(4)),
        (
            "stretch_tiny.toml",
            format!("{g10}[protocol]\nspec = \"steps:1,1e-300\"\n"),
            "outside [1e-100, 1e100]",
            Some(4),
        ),
        ("gamma_huge.toml", "[cylinder]\ngamma = 1e300\n".into(), "above 100000000", Some(2)),
        (
            "jump_ratio.toml",
            format!("{g10}[model]\nmax_jump_ratio = 1e300\n"),
            "max_jump_ratio must be > 1 and at most 1e200",
            Some(4),
        ),
        ("gamma_nan.toml", "[cylinder]\ngamma = nan\n".into(), "must be finite and > 0, got NaN", Some(2)),
        ("gamma_negative.toml", "[cylinder]\ngamma = -3\n".into(), "must be finite and > 0", Some(2)),
        ("no_gamma.toml", "[model]\nkind = \"theory\"\n".into(), "[cylinder] needs gamma", Some(1)),
        (
            "coarse.toml",
            format!("{g10}length = 40.0\n[model]\nkind = \"fem\"\naxial = 10\n"),
            "too coarse to represent a wall",
            Some(6),
        ),
        (
            "both_gammas.toml",
            format!("{g10}gamma_si = 0.04\nmu = 1000.0\nradius = 5e-6\n"),
            "not both",
            Some(2),
        ),
        (
            "si_incomplete.toml",
            "[cylinder]\ngamma_si = 0.04\nmu = 1000.0\n".into(),
            "missing radius",
            Some(2),
        ),
        (
            "mesh_on_theory.toml",
            format!("{g10}[model]\nkind = \"theory\"\naxial = 40\n"),
            "is a FEM option",
            Some(5),
        ),
        (
            "kind.toml",
            format!("{g10}[model]\nkind = \"spectral\"\n"),
            "not one of \"theory\", \"wall1d\", \"fem\"",
            Some(4),
        ),
        (
            "wall1d_subcritical.toml",
            "[cylinder]\ngamma = 5.0\n[model]\nkind = \"wall1d\"\n".into(),
            "needs phase separation",
            Some(4),
        ),
        (
            "accuracy.toml",
            format!("{g10}[model]\nkind = \"fem\"\naccuracy = 1e-15\n"),
            "accuracy (relative error of tension and amplitude) must be in [1e-8, 0.1], got 1e-15",
            Some(5),
        ),
        (
            "accuracy_and_mesh.toml",
            format!("{g10}[model]\nkind = \"fem\"\naxial = 60\naccuracy = 1e-4\n"),
            "give either accuracy or axial",
            Some(6),
        ),
        (
            "tolerance.toml",
            format!("{g10}[model]\nkind = \"fem\"\ntolerance = 1e-10\n"),
            "tolerance",
            Some(5),
        ),
        (
            "segment.toml",
            format!("{g10}[protocol]\nsegments = [{{ kind = \"cycle\", from = \"min\", to = 5.0 }}]\n"),
            "needs step",
            Some(4),
        ),
        ("protocol.toml", format!("{g10}[protocol]\nspec = \"steps:1,-2\"\n"), "finite and > 0", Some(4)),
        (
            "spec_and_segments.toml",
            format!("{g10}[protocol]\nspec = \"steps:1\"\nsegments = [{{ kind = \"hold\", count = 2 }}]\n"),
            "either spec or segments",
            Some(5),
        ),
        (
            "record_topics.toml",
            format!("{g10}[outputs]\nrecord = false\ntopics = [\"state\"]\n"),
            "record = false",
            Some(5),
        ),
        (
            "bad_topic.toml",
            format!("{g10}[outputs]\ntopics = [\"state\", \"stress\"]\n"),
            "'stress' is not a rig topic",
            Some(4),
        ),
        (
            "profile_topic.toml",
            format!("{g10}[outputs]\ntopics = [\"profile\"]\n"),
            "no profile is published",
            Some(4),
        ),
        (
            "profile_rerun.toml",
            format!("{g10}[model]\nkind = \"wall1d\"\n[outputs]\nrerun = \"connect\"\nprofile = false\n"),
            "profile = false with rerun on",
            Some(7),
        ),
        (
            "rerun_syntax.toml",
            format!("{g10}[outputs]\nrerun = \"upload\"\n"),
            "is not one of \"off\"",
            Some(4),
        ),
        (
            "domain.toml",
            format!("{g10}[ros]\ndomain_id = 233\n"),
            "domain_id must be an integer from 0 to 232",
            Some(4),
        ),
        ("namespace.toml", format!("{g10}[ros]\nnamespace = \"rig\"\n"), "invalid node name", Some(4)),
        ("figure.toml", format!("{g10}[outputs]\nfigures = [\"fig9\"]\n"), "'fig9' is not one of", Some(4)),
        // Issue 18: the law's parameters, each naming its limit and its line.
        (
            "law_unknown.toml",
            format!("{g10}[material]\nlaw = \"ogden\"\n"),
            "[material] law = \"ogden\" is not one of \"neo-hookean\", \"mooney-rivlin\", \"gent\"",
            Some(4),
        ),
        (
            "jm_zero.toml",
            format!("{g10}[material]\nlaw = \"gent\"\njm = 0.0\n"),
            "[material] Gent locking parameter Jm must be finite and > 0",
            Some(5),
        ),
        (
            "jm_negative.toml",
            format!("{g10}[material]\nlaw = \"gent\"\njm = -3.0\n"),
            "Jm must be finite and > 0 (Jm -> oo is neo-Hookean), got -3",
            Some(5),
        ),
        (
            "jm_missing.toml",
            format!("{g10}[material]\nlaw = \"gent\"\n"),
            "[material] law = \"gent\" needs jm (Gent's locking parameter, Jm > 0)",
            Some(4),
        ),
        (
            "fraction_one.toml",
            format!("{g10}[material]\nlaw = \"mooney-rivlin\"\ni2_fraction = 1.0\n"),
            "I2 fraction f must be in [0, 1)",
            Some(5),
        ),
        (
            "fraction_negative.toml",
            format!("{g10}[material]\nlaw = \"mooney-rivlin\"\ni2_fraction = -0.1\n"),
            "I2 fraction f must be in [0, 1)",
            Some(5),
        ),
        (
            "parameter_of_another_law.toml",
            format!("{g10}[material]\nlaw = \"mooney-rivlin\"\ni2_fraction = 0.2\njm = 20.0\n"),
            "jm is a parameter of gent; law = \"mooney-rivlin\" takes i2_fraction",
            Some(6),
        ),
        (
            "beyond_locking.toml",
            format!("{g10}[material]\nlaw = \"gent\"\njm = 20.0\n[protocol]\nspec = \"cycle:min:5:0.05\"\n"),
            "is beyond the locking stretches of the gent (Jm = 20) law: its chains lock at lambda = \
             0.08698513763382174 (compression) and 4.75174727809097 (tension)",
            Some(7),
        ),
    ]
}

#[test]
fn bad_scenes_exit_2_name_the_problem_and_its_line_and_write_nothing() {
    let temp = tempfile::tempdir().unwrap();
    let work = temp.path().join("work");
    std::fs::create_dir(&work).unwrap();
    let scenes = temp.path().join("scenes");
    std::fs::create_dir(&scenes).unwrap();
    let mut cases = bad_scenes();
    if !cfg!(feature = "rerun") {
        cases.push((
            "feature.toml",
            "[cylinder]\ngamma = 10.0\n[model]\nkind = \"wall1d\"\n[outputs]\nrerun = \"save=x.rrd\"\n"
                .into(),
            "needs cargo feature `rerun`: rebuild with --features rerun",
            None,
        ));
    }
    for (name, text, needle, line) in &cases {
        // Every bad scene records by default into `bags` below `work`, so anything written shows.
        let text = format!("{text}\n");
        let path = scenes.join(name);
        std::fs::write(&path, &text).unwrap();
        for command in ["run", "launch"] {
            let output = cli_in(&work, &[command, path.to_str().unwrap()]);
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert_eq!(output.status.code(), Some(2), "{name}: {stderr}");
            assert!(stderr.contains(needle), "{name}: expected '{needle}' in: {stderr}");
            if let Some(line) = line {
                assert!(
                    stderr.contains(&format!("line {line}:")),
                    "{name}: expected line {line} in: {stderr}"
                );
            }
            assert!(stderr.contains(name) && !stderr.contains("panicked"), "{stderr}");
            assert!(output.stdout.is_empty(), "{name}: nothing ran");
        }
        // The library's error for the same text.
        let error = Scene::parse(&text, name, "x", &Overrides::default()).unwrap_err();
        match (&error, line) {
            (SceneError::Syntax { line: l, .. } | SceneError::Invalid { line: l, .. }, Some(line)) => {
                assert_eq!(*l, Some(*line), "{name}: {error}")
            }
            (SceneError::FeatureMissing { feature, .. }, None) => assert_eq!(*feature, "rerun"),
            _ => panic!("{name}: unexpected {error:?}"),
        }
    }
    let missing = cli_in(&work, &["run", "no-such-scene.toml"]);
    assert_eq!(missing.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(stderr.contains("cannot read scene no-such-scene.toml"), "{stderr}");
    let missing = cli_in(&work, &["report", "no-such-scene.toml"]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no such scene or bag"));
    assert!(entries(&work).is_empty(), "bad scenes wrote {:?}", entries(&work));
}

#[test]
fn the_wall_resolution_bound_and_the_si_conversion_are_exact() {
    // Gamma = 10, L = 40 a: the FEM needs its largest axial element <= l_wall / 2.
    let wall = ContinuumWall::new(10.0, GradientCoefficient::NeoHookean).unwrap();
    let needed = (40.0 / wall.l_wall).ceil() as usize;
    println!("Gamma 10: l_wall = {:.6} a, so L = 40 a needs axial >= {needed} (uniform)", wall.l_wall);
    let scene = |axial: usize, grading: f64| {
        let text = format!(
            "[cylinder]\ngamma = 10\nlength = 40\n[model]\nkind = \"fem\"\naxial = {axial}\ngrading = {grading}\n"
        );
        Scene::parse(&text, "t", "t", &Overrides::default())
    };
    assert!(scene(needed, 1.0).is_ok());
    assert!(scene(needed - 1, 1.0).unwrap_err().to_string().contains("too coarse"));
    // Grading makes the outermost element the largest one.
    let mut config = FemConfig::new(10.0, 40.0, 2, 40);
    config.axial_grading = 1.05;
    let h = largest_axial_element(&config);
    let expected = 20.0 * 1.05_f64.powi(39) * (1.05 - 1.0) / (1.05_f64.powi(40) - 1.0);
    assert!((h - expected).abs() < 1e-12, "{h} vs {expected}");
    assert_eq!(scene(40, 1.05).is_ok(), h <= 0.5 * wall.l_wall);
    // SI input: Gamma = gamma / (mu a).
    let fig2 =
        Scene::load(&launch_scripts().join("fig2_energy_tension.toml"), &Overrides::default()).unwrap();
    let gamma = 0.04 / (1000.0 * 5e-6);
    println!("fig2 scene: Gamma = {} from SI (error {:e})", fig2.gamma, (fig2.gamma - gamma).abs());
    assert_eq!(fig2.gamma, gamma);
    assert!((fig2.gamma - 8.0).abs() < 1e-12);
    assert_eq!(fig2.gamma_si, Some((0.04, 1000.0, 5e-6)));
}

#[test]
fn report_on_a_scene_runs_its_models_in_process() {
    let temp = tempfile::tempdir().unwrap();
    let out = temp.path().join("report");
    let scene = launch_scripts().join("fig2_energy_tension.toml");
    let output = cli_in(temp.path(), &["report", scene.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("in this process") && stderr.contains("no ROS"), "{stderr}");
    for file in
        ["tension_amplitude.png", "fig2_energy_tension.png", "fig3_tension_amplitude_loop.png", "report.md"]
    {
        assert!(out.join(file).is_file(), "{file}: {:?}", entries(&out));
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let commands = Scene::load(&scene, &Overrides::default()).unwrap().commands.len();
    // The theory model against the theory: no error at all.
    assert!(md.contains(&format!("| commands (failed) | {commands} (0 failed) |")), "{md}");
    assert!(md.contains("| phase differs from the theory | 0 commands |"), "{md}");
    assert!(md.contains("max abs tension error vs T* | 0.000e0"), "{md}");
    assert!(md.lines().any(|l| l.starts_with("| ") && l.contains(" | separated | separated | ")), "{md}");
    assert_eq!(entries(temp.path()), ["report"]);
}

fn cli(domain_id: u16, dir: &Path) -> Command {
    common::require_loopback_only_network();
    let mut command = Command::new(BIN);
    command
        .current_dir(dir)
        .env("ROS_DOMAIN_ID", domain_id.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    command
}

fn only_entry(dir: &Path) -> PathBuf {
    let mut all: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(all.len(), 1, "{all:?}");
    all.remove(0)
}

#[test]
fn a_theory_scene_runs_end_to_end_with_its_bag_and_report() {
    if !common::isolated("a_theory_scene_runs_end_to_end_with_its_bag_and_report") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let text = "# a short theory cycle\n[scene]\nname = \"short_theory\"\n[cylinder]\ngamma = 10\n\
                [model]\nkind = \"theory\"\n[protocol]\nsegments = [{ kind = \"cycle\", from = \"min\", to = 5.0, step = 0.5 }]\n\
                [outputs]\ntopics = [\"stretch_command\", \"state\", \"tension\"]\nbag_dir = \"bags\"\n\
                csv = \"out/run.csv\"\nreport = \"out/report\"\n[ros]\nsettle_s = 1.0\nlocalhost_only = true\n";
    let scene_path = temp.path().join("short_theory.toml");
    std::fs::write(&scene_path, text).unwrap();
    let scene = Scene::load(&scene_path, &Overrides::default()).unwrap();
    let n = scene.commands.len();
    let output = cli(71, temp.path()).args(["run", "short_theory.toml"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    // The CSV goes where the scene says (below), and stdout stays empty (issue 16).
    assert!(output.stdout.is_empty(), "{}", String::from_utf8_lossy(&output.stdout));
    assert!(stderr.contains(&format!("recorder: {} messages", 3 * n)), "{stderr}");
    // bags/<scene>-<UTC timestamp>/<scene>_0.mcap, with only the listed topics.
    let bag = only_entry(&temp.path().join("bags"));
    let folder = bag.file_name().unwrap().to_string_lossy().into_owned();
    let stamp = folder.strip_prefix("short_theory-").expect(&folder);
    assert!(stamp.len() == 16 && stamp.ends_with('Z') && stamp.as_bytes()[8] == b'T', "{folder}");
    let contents = read_bag(&bag).unwrap();
    let topics: Vec<&str> = contents.info.topics.iter().map(|t| t.topic.as_str()).collect();
    assert_eq!(topics, ["/rig/state", "/rig/stretch_command", "/rig/tension"]);
    assert!(contents.info.topics.iter().all(|t| t.count == n as u64));
    // The bag alone reproduces the run: the scene text and the resolved configuration.
    assert_eq!(read_attachment(&bag, SCENE_ATTACHMENT).unwrap().unwrap(), text.as_bytes());
    let config: serde_json::Value = serde_json::from_str(contents.info.run_config.as_ref().unwrap()).unwrap();
    assert_eq!(config["solver"]["gamma"], 10.0);
    assert_eq!(config["solver"]["model"], "theory");
    assert_eq!(config["rig"]["protocol"], scene.protocol.to_string());
    assert!(contents.info.metadata.iter().any(|m| m == "stretch_rig/scene"));
    let info = Command::new(BIN).args(["bag", "info"]).arg(&bag).output().unwrap();
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(info.contains("attachments: run_config.json, scene.toml"), "{info}");
    assert!(info.contains("scene (scene.toml):") && info.contains("  | name = \"short_theory\""), "{info}");
    // The CSV and the report the scene asked for.
    assert_eq!(std::fs::read_to_string(temp.path().join("out/run.csv")).unwrap().lines().count(), n + 1);
    let md = std::fs::read_to_string(temp.path().join("out/report/report.md")).unwrap();
    assert!(md.contains(&format!("| commands (failed) | {n} (0 failed) |")), "{md}");
    assert!(temp.path().join("out/report/tension_amplitude.png").is_file());
    // `report BAG` gives the same table from the bag.
    let again = temp.path().join("from_bag");
    let output = Command::new(BIN).args(["report"]).arg(&bag).arg("--out").arg(&again).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let from_bag = std::fs::read_to_string(again.join("report.md")).unwrap();
    assert!(
        from_bag.contains("# Report: scene `short_theory`") && from_bag.contains("source: bag "),
        "{from_bag}"
    );
    let table = |md: &str| {
        md.lines()
            .filter(|l| l.starts_with("| ") && l.split('|').count() > 12)
            .map(|l| {
                // Everything but the solve-time columns, which the live run and the bag share too.
                l.split('|').take(11).collect::<Vec<_>>().join("|")
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(table(&md), table(&from_bag));
    assert!(again.join("tension_amplitude.png").is_file());
}

/// The plateau tension and amplitude of the theory of Gamma = 10, Gent Jm = 20.
fn gent20_plateau() -> (f64, f64) {
    let theory = Theory::with_material(10.0, Material::gent(20.0).unwrap()).unwrap();
    let c = theory.coexistence().unwrap();
    (c.tension, c.amplitude)
}

/// The plateau rows (`phase` = separated) of a `run` CSV: `(tension, amplitude, model)`.
fn plateau_rows(csv: &str) -> Vec<(f64, f64, String)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("{name}"));
    let (t, a, phase, model) = (column("tension"), column("amplitude"), column("phase"), column("model"));
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|f| f[phase] == "separated")
        .map(|f| (f[t].parse().unwrap(), f[a].parse().unwrap(), f[model].to_owned()))
        .collect()
}

#[test]
fn the_shipped_gent_scene_runs_end_to_end_on_gents_plateau() {
    if !common::isolated("the_shipped_gent_scene_runs_end_to_end_on_gents_plateau") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let scene = launch_scripts().join("gamma10_gent_theory_cycle.toml");
    let output = cli(75, temp.path())
        .args(["run", scene.to_str().unwrap(), "--csv", "out/run.csv", "--settle", "1"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    // The solver node's answers are the Gent theory's, exactly (the neo-Hookean T* is 9.1622).
    let (tension, amplitude) = gent20_plateau();
    let rows = plateau_rows(&std::fs::read_to_string(temp.path().join("out/run.csv")).unwrap());
    assert!(rows.len() > 50, "{}", rows.len());
    for (t, a, model) in &rows {
        assert_eq!((*t, *a, model.as_str()), (tension, amplitude, "theory gent jm=20"));
    }
    assert!((tension - 9.552354530956343).abs() < 1e-12, "{tension}");
    // `launch` hands the law to its child nodes in their resolved configurations.
    let output = cli(75, temp.path())
        .args(["launch", scene.to_str().unwrap(), "--no-record", "--no-report", "--csv", "out/launch.csv"])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let launched = plateau_rows(&std::fs::read_to_string(temp.path().join("out/launch.csv")).unwrap());
    assert_eq!(launched, rows);
    // The bag records the law in the resolved configuration and in every RigState.
    let bag = only_entry(&temp.path().join("bags"));
    let contents = read_bag(&bag).unwrap();
    let config: serde_json::Value = serde_json::from_str(contents.info.run_config.as_ref().unwrap()).unwrap();
    assert_eq!(config["solver"]["material"], serde_json::json!({"law": "gent", "jm": 20.0}));
    // `report BAG` reads the law back from the states: the run against Gent's theory, no error.
    let again = temp.path().join("from_bag");
    let output = Command::new(BIN).args(["report"]).arg(&bag).arg("--out").arg(&again).output().unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let md = std::fs::read_to_string(again.join("report.md")).unwrap();
    assert!(md.contains("* Gamma = 10, gent (Jm = 20) law;"), "{md}");
    assert!(md.contains("max abs tension error vs T* | 0.000e0"), "{md}");
    assert!(md.contains(&format!("T* = {tension:.9} pi mu a^2")), "{md}");
}

#[test]
fn the_law_is_carried_and_neo_hookean_is_the_default_unchanged() {
    let dir = launch_scripts();
    let neo = Scene::load(&dir.join("gamma10_theory_cycle.toml"), &Overrides::default()).unwrap();
    assert_eq!(neo.material, Material::NEO_HOOKEAN);
    // An explicit neo-Hookean section is the same scene as none.
    let text = std::fs::read_to_string(dir.join("gamma10_theory_cycle.toml")).unwrap();
    let explicit = format!("{text}\n[material]\nlaw = \"neo-hookean\"\n");
    let same = Scene::parse(&explicit, "explicit", "gamma10_theory_cycle", &Overrides::default()).unwrap();
    assert_eq!((same.material, &same.commands, same.model), (neo.material, &neo.commands, neo.model));
    // Overrides: --law gent --jm 20 on the neo-Hookean scene, whose cycle to 5 passes the lock.
    let overrides = Overrides { law: Some(LawKind::Gent), jm: Some(20.0), ..Default::default() };
    let error = Scene::parse(&text, "o", "o", &overrides).unwrap_err().to_string();
    assert!(error.contains("(command line)") || error.contains("line"), "{error}");
    assert!(error.contains("beyond the locking stretches of the gent (Jm = 20) law"), "{error}");
    let overrides = Overrides { protocol: vec!["cycle:min:4:0.05".into()], ..overrides };
    let gent = Scene::parse(&text, "o", "o", &overrides).unwrap();
    assert_eq!(gent.overrides, ["law=gent", "jm=20", "protocol=cycle:min:4:0.05"]);
    let shipped = Scene::load(&dir.join("gamma10_gent_theory_cycle.toml"), &Overrides::default()).unwrap();
    assert_eq!((gent.material, &gent.commands), (shipped.material, &shipped.commands));
    // `min` is the law's own zero-tension stretch, not neo-Hookean's.
    let rest = Theory::with_material(10.0, shipped.material).unwrap().lambda_min();
    assert_eq!(shipped.commands[0], stretch_rig::rig::protocol::Command::Stretch(rest));
    assert!((rest - neo.commands[0].value()).abs() > 0.03, "{rest} {}", neo.commands[0]);
    // A law other than the scene's drops the scene's parameter (as --model drops the mesh).
    let gent_text = std::fs::read_to_string(dir.join("gamma10_gent_theory_cycle.toml")).unwrap();
    let to_neo = Overrides { law: Some(LawKind::NeoHookean), ..Default::default() };
    assert_eq!(Scene::parse(&gent_text, "o", "o", &to_neo).unwrap().material, Material::NEO_HOOKEAN);
    // The resolved configuration records the law (neo-Hookean too, explicitly).
    let config: serde_json::Value = serde_json::from_str(&shipped.config_json()).unwrap();
    assert_eq!(config["solver"]["material"], serde_json::json!({"law": "gent", "jm": 20.0}));
    let config: serde_json::Value = serde_json::from_str(&neo.config_json()).unwrap();
    assert_eq!(config["solver"]["material"], serde_json::json!({"law": "neo-hookean"}));
}

#[test]
fn report_draws_the_gent_loop_beside_the_neo_hookean_one() {
    let temp = tempfile::tempdir().unwrap();
    let out = temp.path().join("compare");
    let dir = launch_scripts();
    let output = cli_in(
        temp.path(),
        &[
            "report",
            dir.join("gamma10_theory_cycle.toml").to_str().unwrap(),
            dir.join("gamma10_gent_theory_cycle.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    assert_eq!(entries(&out), ["gamma10_gent_theory_cycle", "gamma10_theory_cycle", "loops.png"]);
    let (tension, _) = gent20_plateau();
    let gent = std::fs::read_to_string(out.join("gamma10_gent_theory_cycle/report.md")).unwrap();
    assert!(gent.contains(&format!("T* = {tension:.9} pi mu a^2")), "{gent}");
    let neo = std::fs::read_to_string(out.join("gamma10_theory_cycle/report.md")).unwrap();
    assert!(neo.contains("T* = 9.162") && !neo.contains(" law;"), "{neo}");
    for md in [&gent, &neo] {
        assert!(md.contains("max abs tension error vs T* | 0.000e0"), "{md}");
    }
}

#[test]
fn a_short_fem_scene_runs_under_launch_with_the_launchers_recorder() {
    if !common::isolated("a_short_fem_scene_runs_under_launch_with_the_launchers_recorder") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let text = "[scene]\nname = \"short_fem\"\n[cylinder]\ngamma = 10\nlength = 40\n\
                [model]\nkind = \"fem\"\nradial = 2\naxial = 40\n[protocol]\nspec = \"steps:0.5,1.0,1.5\"\n\
                [outputs]\nprofile = true\nreport = \"report\"\n[ros]\nsettle_s = 0.3\n";
    std::fs::write(temp.path().join("short_fem.toml"), text).unwrap();
    let output = cli(72, temp.path()).args(["launch", "short_fem.toml", "--csv", "-"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(stdout.lines().count(), 4, "{stdout}");
    assert!(stdout.contains(",separated,fem,"), "{stdout}");
    // Every topic, profiles included, in the bag the launcher recorded, with the scene attached.
    let bag = only_entry(&temp.path().join("bags"));
    let contents = read_bag(&bag).unwrap();
    assert_eq!(contents.info.topics.len(), 5, "{:?}", contents.info.topics);
    assert!(contents.info.topics.iter().all(|t| t.count == 3), "{:?}", contents.info.topics);
    assert_eq!(read_attachment(&bag, SCENE_ATTACHMENT).unwrap().unwrap(), text.as_bytes());
    let md = std::fs::read_to_string(temp.path().join("report/report.md")).unwrap();
    assert!(md.contains("| commands (failed) | 3 (0 failed) |") && md.contains("model: `fem`"), "{md}");
    // No child left behind.
    let line = stderr.lines().find(|l| l.starts_with("launch: solver pid")).unwrap();
    for pid in line.split(|c: char| !c.is_ascii_digit()).filter(|t| !t.is_empty()) {
        assert!(!Path::new(&format!("/proc/{pid}")).exists(), "pid {pid} is still running");
    }
}

#[test]
fn launch_with_a_recorder_stops_cleanly_on_sigterm_and_closes_the_bag() {
    if !common::isolated("launch_with_a_recorder_stops_cleanly_on_sigterm_and_closes_the_bag") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    // A long hold, so the run is still going when it is stopped.
    let text = "[scene]\nname = \"long_hold\"\n[cylinder]\ngamma = 10\n[protocol]\nspec = \"steps:1;hold:1000000\"\n\
                [outputs]\nreport = \"report\"\n[ros]\nsettle_s = 0.3\n";
    std::fs::write(temp.path().join("long_hold.toml"), text).unwrap();
    let mut launch = cli(73, temp.path())
        .args(["launch", "long_hold.toml"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = launch.stderr.take().unwrap();
    let reader = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap());
    std::thread::sleep(std::time::Duration::from_secs(3));
    let status = Command::new("kill").args(["-TERM", &launch.id().to_string()]).status().unwrap();
    assert!(status.success());
    let status = launch.wait().unwrap();
    let stderr = reader.join().unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("interrupted") && !stderr.contains("panicked"), "{stderr}");
    // The bag is closed (summary, footer): every message readable, the scene attached.
    let bag = only_entry(&temp.path().join("bags"));
    let contents = read_bag(&bag).unwrap();
    let states = contents.info.topics.iter().find(|t| t.topic == "/rig/state").unwrap().count;
    println!("{states} states recorded before the SIGTERM");
    assert!(states > 10, "{:?}", contents.info.topics);
    assert!(read_attachment(&bag, SCENE_ATTACHMENT).unwrap().is_some());
    assert!(!temp.path().join("report").exists(), "an interrupted run writes no report");
    let line = stderr.lines().find(|l| l.starts_with("launch: solver pid")).unwrap();
    for pid in line.split(|c: char| !c.is_ascii_digit()).filter(|t| !t.is_empty()) {
        assert!(!Path::new(&format!("/proc/{pid}")).exists(), "pid {pid} is still running");
    }
}

/// The bag venv's `rerun` viewer CLI (the venv is built when missing or stale).
#[cfg(feature = "rerun")]
fn venv_rerun() -> PathBuf {
    common::bag_venv_python().with_file_name("rerun")
}

#[test]
fn report_draws_fig1_the_fem_shapes_across_gamma() {
    // The homogeneous cylinder's axis pressure in closed form: the surface's radial stress
    // mu/lambda - p balances the Laplace pressure -gamma/r at r = a/sqrt(lambda), so
    // p = mu (1/lambda + Gamma sqrt(lambda)) all along.
    let homogeneous = stretch_rig::report::fig1::shape(5.0).unwrap();
    let lambda = homogeneous.stretch;
    let closed_form = 1.0 / lambda + 5.0 * lambda.sqrt();
    let pressure_error =
        homogeneous.pressure.iter().map(|p| (p - closed_form).abs()).fold(0.0, f64::max) / closed_form;
    println!(
        "fig1: Gamma = 5 at lambda = {lambda}: max |p - p_exact| / p_exact = {pressure_error:.3e} (p_exact = {closed_form:.6} mu)"
    );
    assert!(pressure_error < 1e-6, "{pressure_error:e}");

    // A one-command theory run: the figure's FEM sweep is the cost.
    let temp = tempfile::tempdir().unwrap();
    let scene = temp.path().join("fig1_small.toml");
    std::fs::write(
        &scene,
        "[cylinder]\ngamma = 10.0\n[model]\nkind = \"theory\"\n[protocol]\nspec = \"ramp:min:1:1\"\n\
         [outputs]\nrecord = false\nfigures = [\"fig1\"]\n",
    )
    .unwrap();
    let out = temp.path().join("report");
    let output = cli_in(temp.path(), &["report", scene.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let png = out.join("fig1_shapes.png");
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", png.display());
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    assert_eq!((be(16), be(20)), (1600, 150 + 190 * 5));
    // A blank (white) picture of that size deflates to a few kB; five filled shapes do not.
    assert!(bytes.len() > 40_000, "{} is {} bytes: blank?", png.display(), bytes.len());

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let rows: Vec<Vec<&str>> = md
        .lines()
        .skip_while(|l| !l.starts_with("## Fig. 1"))
        .filter(|l| l.starts_with("| ") && !l.starts_with("| Gamma"))
        .map(|l| l.split('|').map(str::trim).filter(|c| !c.is_empty()).collect())
        .collect();
    assert_eq!(rows.len(), 5, "{md}");
    for row in &rows {
        let (gamma, phase): (f64, &str) = (row[0].parse().unwrap(), row[2]);
        let (amplitude, theory): (f64, f64) = (row[3].parse().unwrap(), row[4].parse().unwrap());
        println!("fig1: Gamma = {gamma}: {phase}, A = {amplitude} a (theory {theory} a), {} s", row[7]);
        if gamma < stretch_rig::physics::theory::GAMMA_CRITICAL {
            assert_eq!((phase, amplitude), ("homogeneous", 0.0), "{row:?}");
        } else {
            // The finite (L = 40 a) cylinder's bead is a little smaller than the infinite one's.
            assert_eq!(phase, "separated", "{row:?}");
            assert!(amplitude < theory && amplitude > 0.85 * theory, "{row:?}");
        }
    }
    let rrd = out.join("fig1_shapes.rrd");
    #[cfg(feature = "rerun")]
    {
        let verify = Command::new(venv_rerun()).args(["rrd", "verify"]).arg(&rrd).output().unwrap();
        assert!(
            verify.status.success(),
            "rerun rrd verify {}:\n{}{}",
            rrd.display(),
            String::from_utf8_lossy(&verify.stdout),
            String::from_utf8_lossy(&verify.stderr)
        );
    }
    #[cfg(not(feature = "rerun"))]
    {
        assert!(!rrd.exists());
        assert!(stderr.contains("--features rerun") && md.contains("--features rerun"), "{stderr}\n{md}");
    }
}

/// Issue 14 item 4: a launch whose rig failed left an empty bag behind. A run that fails before
/// any message (here: no solver within a discovery timeout of 0 s) removes its empty bag; under
/// both `run` and `launch`.
#[test]
fn a_run_that_fails_before_any_message_leaves_no_bag() {
    if !common::isolated("a_run_that_fails_before_any_message_leaves_no_bag") {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let text = "[scene]\nname = \"no_solver\"\n[cylinder]\ngamma = 10\n[protocol]\nspec = \"steps:1\"\n\
                [ros]\ndiscovery_timeout_s = 0\nsettle_s = 0\n";
    std::fs::write(temp.path().join("no_solver.toml"), text).unwrap();
    for (domain, command) in [(77, "run"), (78, "launch")] {
        let output = cli(domain, temp.path()).args([command, "no_solver.toml"]).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{command}: {stderr}");
        assert!(stderr.contains("removed the empty bag"), "{command}: {stderr}");
        let left: Vec<_> =
            std::fs::read_dir(temp.path().join("bags")).map(|d| d.count()).into_iter().collect();
        assert!(left.is_empty() || left == [0], "{command} left {left:?} entries in bags/: {stderr}");
    }
}
