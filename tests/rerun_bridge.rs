//! The Rerun bridge end to end (feature `rerun`; each DDS test in a loopback-only network
//! namespace of its own via `common::isolated`): a live run saved to an .rrd passes
//! `rerun rrd verify` and renders headless to a non-blank picture; replaying the run's bag draws
//! the same picture; streaming to a running server delivers every state; connecting to no viewer
//! warns and never stalls the run; bad sinks fail before any node starts. Without the feature,
//! `--rerun` is a usage error.
//!
//! The viewer is the `rerun` of the bag venv (`target/bag-venv`, or `$BAG_VENV`, rerun-sdk
//! 0.36.3, built by `tools/bag-python-env.sh` when missing); the headless render needs a Vulkan
//! driver: the machine's lavapipe (Debian `mesa-vulkan-drivers`) or, when it has none, a copy
//! `common::vulkan_env` unpacks under `target/` (`tools/vulkan-driver-env.sh`).

#[cfg(feature = "rerun")]
mod common;

#[cfg(not(feature = "rerun"))]
#[test]
fn without_the_feature_rerun_is_a_usage_error() {
    // Fails on the sink before any node (or DDS participant) starts.
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_stretch-rig"))
        .args(["run", "--no-record", "--rerun", "save=never.rrd"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--features rerun"), "{stderr}");
    assert!(!std::path::Path::new("never.rrd").exists());
}

#[cfg(feature = "rerun")]
mod with_sdk {
    use std::ffi::OsString;
    use std::fs::File;
    use std::path::{Path, PathBuf};
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};

    use super::common;

    fn repo() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
    }

    /// The bridge's report line on stderr, without the sink.
    fn drawn_line(stderr: &str) -> String {
        let line = stderr.lines().find(|l| l.starts_with("rerun: ") && l.contains(" states ("));
        let line = line.unwrap_or_else(|| panic!("no bridge report in:\n{stderr}"));
        line.split(" drawn").next().unwrap().to_owned()
    }

    /// `rerun rrd verify FILE`.
    fn verify(rerun: &Path, rrd: &Path) {
        let output = Command::new(rerun).args(["rrd", "verify"]).arg(rrd).output().unwrap();
        assert!(
            output.status.success(),
            "rerun rrd verify {}:\n{}\n{}",
            rrd.display(),
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
    }

    /// Renders `rrd` in the headless viewer (with the Vulkan driver's environment `vulkan`, from
    /// `common::vulkan_env`) and returns the PNG's pixel standard deviation (0 for a blank image).
    fn render(python: &Path, vulkan: &[(String, OsString)], rrd: &Path, png: &Path) -> f64 {
        let rerun = python.with_file_name("rerun");
        let output = Command::new(&rerun)
            .args(["--headless", "--window-size", "1600x900", "--screenshot-to"])
            .arg(png)
            .arg(rrd)
            .envs(vulkan.iter().map(|(key, value)| (key, value)))
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert!(
            output.status.success() && png.is_file(),
            "the headless render failed (Vulkan driver: {vulkan:?}):\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let script = "import sys, numpy; from PIL import Image\n\
                      a = numpy.asarray(Image.open(sys.argv[1]).convert('RGB'), dtype=float)\n\
                      print(a.shape[1], a.shape[0], a.std(), len(numpy.unique(a.reshape(-1, 3), axis=0)))";
        let stats = Command::new(python).args(["-c", script]).arg(png).output().unwrap();
        let text = String::from_utf8_lossy(&stats.stdout);
        assert!(stats.status.success(), "{text}{}", String::from_utf8_lossy(&stats.stderr));
        let fields: Vec<f64> = text.split_whitespace().map(|v| v.parse().unwrap()).collect();
        println!(
            "screenshot {}: {} x {} px, pixel std {:.1} (of 255), {} distinct colours",
            png.display(),
            fields[0],
            fields[1],
            fields[2],
            fields[3]
        );
        assert!(fields[3] > 256.0, "too few colours for the drawn views: {text}");
        fields[2]
    }

    /// `play --fast` of the only bag in `bags` on domain `domain_id`, drawn into `rrd`.
    fn play_to_rrd(domain_id: u16, bags: &Path, rrd: &Path) -> std::process::Output {
        common::cli(domain_id)
            .args(["play", "--fast", "--wait", "10"])
            .arg(common::only_bag(bags))
            .arg("--rerun")
            .arg(format!("save={}", rrd.display()))
            .output()
            .unwrap()
    }

    #[test]
    fn a_live_run_saved_to_rrd_verifies_renders_and_replays_to_the_same_picture() {
        let python = common::bag_venv_python();
        let vulkan = common::vulkan_env();
        let icd = vulkan.iter().find(|(key, _)| key == "VK_ICD_FILENAMES");
        println!(
            "Vulkan driver: {}",
            icd.map_or("this machine's".into(), |(_, file)| file.to_string_lossy())
        );
        if !common::isolated(
            "with_sdk::a_live_run_saved_to_rrd_verifies_renders_and_replays_to_the_same_picture",
        ) {
            return;
        }
        let rerun = python.with_file_name("rerun");
        let temp = tempfile::tempdir().unwrap();
        let bags = temp.path().join("bags");
        let live = temp.path().join("live.rrd");
        // A wall1d cycle, then a ramp to mid-plateau (bead and string on screen), then a jump the
        // solver rejects (an error state, drawn as a TextLog).
        let protocol = "cycle:min:5:0.1;ramp:min:2.5:0.1;steps:40";
        let output = common::cli(71)
            .args([
                "run",
                "--csv",
                "-",
                "--settle",
                "0.3",
                // Discovery of the recorder's readers took over 15 s once on a busy machine.
                "--discovery-timeout",
                "60",
                "--model",
                "wall1d",
                "--protocol",
                protocol,
                "--bag-dir",
            ])
            .arg(&bags)
            .arg("--rerun")
            .arg(format!("save={}", live.display()))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "the jump to 40 is rejected:\n{stderr}");
        assert!(stderr.contains("the solver rejected 1 of"), "{stderr}");
        let answers = String::from_utf8_lossy(&output.stdout).lines().count() - 1;
        let expected = format!("rerun: {answers} states (1 errors), {} profiles", answers - 1);
        assert_eq!(drawn_line(&stderr), expected, "{stderr}");
        verify(&rerun, &live);

        let shot = temp.path().join("live.png");
        let std = render(&python, &vulkan, &live, &shot);
        assert!(std > 10.0, "the screenshot is blank (pixel std {std})");
        // Kept for a look (and the README's picture): target/rerun_bridge_live.png.
        let _ = std::fs::copy(&shot, repo().join("target/rerun_bridge_live.png"));

        // The bag of the same run, replayed through the same bridge, draws the same.
        let replay = temp.path().join("replay.rrd");
        let output = play_to_rrd(71, &bags, &replay);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "{stderr}");
        assert_eq!(drawn_line(&stderr), expected, "{stderr}");
        verify(&rerun, &replay);
        let std = render(&python, &vulkan, &replay, &temp.path().join("replay.png"));
        assert!(std > 10.0, "the replay's screenshot is blank (pixel std {std})");
    }

    /// Where the cylinder lies in the headless render `png` of the default layout, as margins
    /// (shares of the 3-D view's width and height) and its pixel count. The 3-D view's picture
    /// is the one tile whose background is a tinted gradient in every pixel (the 2-D views are
    /// black, bars and separators neutral grey): the rows, then the columns, that are tinted
    /// throughout. In it, the cylinder is the saturated (viridis) pixels: the background's
    /// saturation (max - min channel) stays under 40 of 255, the cylinder's is above 60.
    struct Framing {
        left: f64,
        right: f64,
        top: f64,
        bottom: f64,
        pixels: u64,
    }

    fn framing(python: &Path, png: &Path) -> Framing {
        let script = r#"
import sys, numpy
from PIL import Image
a = numpy.asarray(Image.open(sys.argv[1]).convert('RGB')).astype(int)
h, w, _ = a.shape
tinted = (a.max(axis=2) - a.min(axis=2)) >= 4
rows = tinted[:, : w // 3].mean(axis=1) > 0.8
y0 = int(numpy.argmax(rows)); y1 = y0 + int(numpy.argmin(rows[y0:]))
cols = tinted[y0:y1].mean(axis=0) > 0.8
x0 = int(numpy.argmax(cols)); x1 = x0 + int(numpy.argmin(cols[x0:]))
view = a[y0:y1, x0:x1]
mx, mn = view.max(axis=2), view.min(axis=2)
cyl = (mx - mn > 60) & (mx > 60)
ys, xs = numpy.nonzero(cyl)
vh, vw = y1 - y0, x1 - x0
if len(xs) == 0:
    print(0, 0, 0, 0, 0, vw, vh)
else:
    print(xs.min() / vw, 1 - (xs.max() + 1) / vw, ys.min() / vh, 1 - (ys.max() + 1) / vh, cyl.sum(), vw, vh)
"#;
        let output = Command::new(python).args(["-c", script]).arg(png).output().unwrap();
        let text = String::from_utf8_lossy(&output.stdout);
        assert!(output.status.success(), "{text}{}", String::from_utf8_lossy(&output.stderr));
        let f: Vec<f64> = text.split_whitespace().map(|v| v.parse().unwrap()).collect();
        // The default layout's 3-D view at 1600 x 900 (x2): about 1200 x 790 px.
        assert!(f[5] > 800.0 && f[6] > 500.0, "the 3-D view was not found: {text}");
        Framing { left: f[0], right: f[1], top: f[2], bottom: f[3], pixels: f[4] as u64 }
    }

    /// Issue 16: the 3-D view shows the whole cylinder, bead in the middle, framed at every
    /// state: a thick short cylinder near lambda_min, a bead on a string and a long thin string
    /// (Gamma 10, wall1d) each lie inside the view, centred, with a margin at both ends, and span
    /// a sensible share of its width (the bridge draws them at a uniform scale, the layout's eye
    /// is fixed). Rerun's default eye cut the thick and the thin one at the left edge.
    #[test]
    fn the_3d_view_frames_the_whole_cylinder_from_thick_and_short_to_a_long_string() {
        let python = common::bag_venv_python();
        let vulkan = common::vulkan_env();
        if !common::isolated(
            "with_sdk::the_3d_view_frames_the_whole_cylinder_from_thick_and_short_to_a_long_string",
        ) {
            return;
        }
        let temp = tempfile::tempdir().unwrap();
        // Near lambda_min (half-length 8 a, radius 1.6 a), a bead on a string mid-plateau, and
        // the string at lambda 6 (half-length 120 a, radius 0.4 a).
        let cases = [("thick", "steps:0.4"), ("bead", "ramp:min:2.5:0.25"), ("string", "ramp:min:6:0.25")];
        for (name, protocol) in cases {
            let rrd = temp.path().join(format!("{name}.rrd"));
            let output = common::cli(75)
                .args(["run", "--no-record", "--settle", "0.3", "--discovery-timeout", "60"])
                .args(["--model", "wall1d", "--gamma", "10", "--protocol", protocol, "--rerun"])
                .arg(format!("save={}", rrd.display()))
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert!(output.status.success(), "{stderr}");
            let png = temp.path().join(format!("{name}.png"));
            render(&python, &vulkan, &rrd, &png);
            // Kept for a look: target/rerun_frame_{thick,bead,string}.png.
            let _ = std::fs::copy(&png, repo().join(format!("target/rerun_frame_{name}.png")));
            let f = framing(&python, &png);
            println!(
                "{name}: cylinder {} px, margins of the 3-D view: left {:.3}, right {:.3}, top {:.3}, \
                 bottom {:.3}",
                f.pixels, f.left, f.right, f.top, f.bottom
            );
            assert!(f.pixels > 500, "{name}: no cylinder in the 3-D view ({} px)", f.pixels);
            for (side, margin) in [("left", f.left), ("right", f.right), ("top", f.top), ("bottom", f.bottom)]
            {
                assert!(margin > 0.03, "{name}: the cylinder touches the view's {side} edge ({margin:.3})");
            }
            let width = 1.0 - f.left - f.right;
            assert!((0.35..0.95).contains(&width), "{name}: the cylinder spans {width:.2} of the view");
            // The whole cylinder, the computed half and its mirror image, centred.
            assert!((f.left - f.right).abs() < 0.02, "{name}: not centred ({:.3} | {:.3})", f.left, f.right);
        }
    }

    /// Issue 17: a load-controlled run draws its loop as stretch against the imposed tension
    /// (`loop/load`: the answers, the theory's Z-loop and the Maxwell plateau), live (the scene's
    /// commands say which states are load-controlled) and replayed from its bag (the recorded
    /// commands say it).
    #[test]
    fn a_load_controlled_run_draws_its_loop_against_the_imposed_tension() {
        let python = common::bag_venv_python();
        let vulkan = common::vulkan_env();
        if !common::isolated("with_sdk::a_load_controlled_run_draws_its_loop_against_the_imposed_tension") {
            return;
        }
        let rerun = python.with_file_name("rerun");
        let temp = tempfile::tempdir().unwrap();
        let bags = temp.path().join("bags");
        let live = temp.path().join("load.rrd");
        let output = common::cli(72)
            .arg("run")
            .arg(repo().join("launch_scripts/gamma10_wall1d_load_cycle.toml"))
            .args(["--csv", "-", "--settle", "0.3", "--discovery-timeout", "60", "--no-report"])
            .args(["--protocol", "force-ramp:0:8:1;force-cycle:8:11:0.05", "--bag-dir"])
            .arg(&bags)
            .arg("--rerun")
            .arg(format!("save={}", live.display()))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "{stderr}");
        verify(&rerun, &live);
        let entities = |rrd: &Path| {
            let printed = Command::new(&rerun).args(["rrd", "print"]).arg(rrd).output().unwrap();
            String::from_utf8_lossy(&printed.stdout).into_owned()
        };
        let text = entities(&live);
        for part in ["/loop/load/measured", "/loop/load/theory", "/loop/load/maxwell", "/loop/load/axes"] {
            assert!(text.contains(part), "no {part} in the live recording");
        }
        // Kept for a look: target/rerun_bridge_load.png.
        let shot = temp.path().join("load.png");
        assert!(render(&python, &vulkan, &live, &shot) > 10.0, "the screenshot is blank");
        let _ = std::fs::copy(&shot, repo().join("target/rerun_bridge_load.png"));
        let replay = temp.path().join("replay.rrd");
        let output = play_to_rrd(72, &bags, &replay);
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        assert!(entities(&replay).contains("/loop/load/measured"), "the replay draws the load loop too");
    }

    #[test]
    fn streaming_to_a_running_viewer_delivers_every_state() {
        let python = common::bag_venv_python();
        if !common::isolated("with_sdk::streaming_to_a_running_viewer_delivers_every_state") {
            return;
        }
        use std::os::unix::process::CommandExt;
        let rerun = python.with_file_name("rerun");
        let temp = tempfile::tempdir().unwrap();
        let streamed = temp.path().join("streamed.rrd");
        // `rerun --save`: a gRPC server like the viewer's, writing what it receives to a file. Its
        // own process group, so the stop reaches the binary behind the Python launcher.
        let mut server = Command::new(&rerun)
            .args(["--port", "9877", "--save"])
            .arg(&streamed)
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .unwrap();
        let started = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", 9877)).is_err() {
            assert!(started.elapsed() < Duration::from_secs(60), "rerun --save did not listen within 60 s");
            std::thread::sleep(Duration::from_millis(100));
        }
        let output = common::cli(74)
            .args([
                "run",
                "--csv",
                "-",
                "--settle",
                "0.3",
                "--no-record",
                "--model",
                "wall1d",
                "--protocol",
                "cycle:min:5:0.1",
            ])
            .args(["--rerun", "connect=rerun+http://127.0.0.1:9877/proxy"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        std::thread::sleep(Duration::from_secs(1));
        unsafe { libc::kill(-(server.id() as i32), libc::SIGTERM) };
        let _ = server.wait();
        assert!(output.status.success(), "{stderr}");
        assert!(!stderr.contains("warning"), "{stderr}");
        let answers = String::from_utf8_lossy(&output.stdout).lines().count() - 1;
        assert!(
            stderr.contains(&format!(
                "rerun: {answers} states (0 errors), {answers} profiles drawn to the Rerun viewer at \
                 rerun+http://127.0.0.1:9877/proxy"
            )),
            "{stderr}"
        );
        // Every state and every shape reached the server.
        assert_eq!(common::rrd_rows(&rerun, &streamed, "/series/tension"), answers as u64);
        assert_eq!(common::rrd_rows(&rerun, &streamed, "/cylinder/surface"), answers as u64);
    }

    #[test]
    fn connecting_to_no_viewer_warns_and_never_stalls_the_run() {
        if !common::isolated("with_sdk::connecting_to_no_viewer_warns_and_never_stalls_the_run") {
            return;
        }
        // Nothing listens in this namespace. Long enough (thousands of states, seconds of
        // logging) to overflow the SDK's 100-message gRPC queue, which without a viewer would
        // block logging and the recording's shutdown for ever.
        // Output into files: the test waits without reading, and a full pipe would stall the run.
        let temp = tempfile::tempdir().unwrap();
        let (out, err) = (temp.path().join("stdout.csv"), temp.path().join("stderr.txt"));
        let mut child = common::cli(72)
            // The theory model, as when this test was written (the default scene is now the FEM's,
            // which takes minutes for these 19,145 commands).
            .args(["run", "--csv", "-", "--settle", "0.3", "--no-record"])
            .args(["--model", "theory", "--protocol", "cycle:min:5:0.0005"])
            .args(["--rerun", "connect=rerun+http://127.0.0.1:9876/proxy"])
            .stdout(File::create(&out).unwrap())
            .stderr(File::create(&err).unwrap())
            .spawn()
            .unwrap();
        let started = Instant::now();
        // A hang guard, not a timing assertion: the run takes seconds.
        while child.try_wait().unwrap().is_none() {
            if started.elapsed() > Duration::from_secs(300) {
                let _ = child.kill();
                panic!("the run with no viewer did not finish within 300 s");
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let status = child.wait().unwrap();
        let stderr = std::fs::read_to_string(&err).unwrap();
        assert!(status.success(), "{stderr}");
        println!("run with no viewer finished in {:.1} s", started.elapsed().as_secs_f64());
        assert!(
            stderr.contains("rerun: warning: no Rerun viewer at rerun+http://127.0.0.1:9876/proxy"),
            "{stderr}"
        );
        let answers = std::fs::read_to_string(&out).unwrap().lines().count() - 1;
        assert!(answers > 18_000, "{answers} answers");
        assert_eq!(drawn_line(&stderr), format!("rerun: {answers} states (0 errors), {answers} profiles"));
    }

    #[test]
    fn bad_rerun_sinks_fail_before_any_node_starts() {
        if !common::isolated("with_sdk::bad_rerun_sinks_fail_before_any_node_starts") {
            return;
        }
        let temp = tempfile::tempdir().unwrap();
        let bags = temp.path().join("bags");
        let output =
            common::cli(73).args(["run", "--rerun", "spawn", "--bag-dir"]).arg(&bags).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert!(stderr.contains("not a Rerun sink"), "{stderr}");
        // An .rrd that cannot be created: exit 1 naming it, and no bag is left behind.
        let output = common::cli(73)
            .args(["run", "--rerun", "save=/proc/no/such/run.rrd", "--bag-dir"])
            .arg(&bags)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains("rerun: cannot create /proc/no/such"), "{stderr}");
        assert!(!bags.exists(), "a bag was created although the run never started");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}
