//! Shared by the tests that open DDS participants: they run only inside a loopback-only network
//! namespace, which they make for themselves; and what the tests provision for themselves, so that
//! `cargo test --release --features rerun` needs nothing installed by hand: the rclpy venv of the
//! interop tests, the bag venv (Python bag readers and the `rerun` viewer) and a Vulkan driver for
//! the headless render.
//!
//! No DDS traffic may leave the machine (discovery multicasts on every interface it may use).
//! A DDS test starts with
//!
//! ```ignore
//! if !common::isolated("the_test_name") { return; }
//! ```
//!
//! Outside a loopback-only namespace, `isolated` re-runs that one test (this test executable,
//! `--exact NAME --nocapture`) in a new network namespace made with `unshare -n` (root) or
//! `unshare -rn` (a user namespace, for anyone else) whose only interface is `lo`, up, with
//! multicast routed to it; it then returns `false` if the child passed and panics with the
//! child's output if it failed. Inside one (the child, or a run under `tools/lo-netns`) it returns
//! `true` and the test goes on. Processes the test spawns inherit the namespace. It never lets a
//! test run outside one: when no namespace can be made, the test fails and says why.

#![allow(dead_code)]

use std::ffi::OsString;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Mutex, OnceLock};

/// Set (to the test's name) in the environment of the re-run child.
const CHILD_ENV: &str = "STRETCH_RIG_TEST_NETNS_CHILD";

/// Brings up the loopback of a fresh network namespace for DDS ($1 is the `ip` to use).
const NETNS_SETUP: &str = r#"ip=$1; shift; "$ip" link set lo up && "$ip" link set lo multicast on && "$ip" route add 224.0.0.0/4 dev lo || exit 97; exec "$@""#;

/// The interfaces of this process's network namespace other than `lo`
/// (`/proc/self/net/dev` lists those of the process's own namespace).
fn non_loopback_interfaces() -> Result<Vec<String>, String> {
    let dev = std::fs::read_to_string("/proc/self/net/dev").map_err(|e| {
        format!("cannot read /proc/self/net/dev ({e}), so cannot tell which network this test is on")
    })?;
    Ok(dev
        .lines()
        .skip(2)
        .filter_map(|line| line.split(':').next())
        .map(str::trim)
        .filter(|name| !name.is_empty() && *name != "lo")
        .map(str::to_owned)
        .collect())
}

/// Whether this process is in a network namespace whose only interface is `lo`.
pub fn in_loopback_only_namespace() -> bool {
    non_loopback_interfaces().is_ok_and(|others| others.is_empty())
}

/// A last guard for code that opens DDS participants: panics outside a loopback-only namespace.
pub fn require_loopback_only_network() {
    match non_loopback_interfaces() {
        Ok(others) if others.is_empty() => {}
        Ok(others) => panic!(
            "this DDS code must run in a loopback-only network namespace, but it sees {others:?}; \
             call `common::isolated(\"<test name>\")` first in the test"
        ),
        Err(e) => panic!("{e}"),
    }
}

/// See the module documentation: `true` means "run the test body here", `false` means "it ran,
/// and passed, in an isolated child".
pub fn isolated(test_name: &str) -> bool {
    // libtest runs each test on a thread named after it: catch a wrong name here, since the
    // child would otherwise run no test at all.
    if let Some(thread) = std::thread::current().name()
        && thread != "main"
    {
        assert!(
            thread == test_name,
            "the test {thread} calls common::isolated(\"{test_name}\"): give it its own name"
        );
    }
    let others = non_loopback_interfaces().unwrap_or_else(|e| panic!("{e}"));
    if others.is_empty() {
        return true;
    }
    if std::env::var_os(CHILD_ENV).is_some() {
        panic!("the network namespace made for this test is not loopback-only: it sees {others:?}");
    }
    let isolation = isolation().as_ref().unwrap_or_else(|e| panic!("{e}"));
    let exe = std::env::current_exe().expect("cannot find the test executable");
    let output = isolation
        .command()
        .arg(&exe)
        .args(["--exact", test_name, "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, test_name)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", isolation.describe()));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let ran_one = stdout.lines().any(|line| line.starts_with("test result: ok. 1 passed; 0 failed"));
    if !output.status.success() || !ran_one {
        panic!(
            "{test_name}, re-run in a loopback-only network namespace ({}), failed ({}{}):\n\
             ---- child stdout ----\n{stdout}\n---- child stderr ----\n{stderr}",
            isolation.describe(),
            output.status,
            if output.status.success() { ", but it ran no test" } else { "" },
        );
    }
    print!("{test_name}: passed in a loopback-only network namespace ({})\n{stdout}", isolation.describe());
    eprint!("{stderr}");
    false
}

/// How to run a command in a new loopback-only network namespace.
struct Isolation {
    unshare: PathBuf,
    flags: &'static str,
    ip: PathBuf,
}

impl Isolation {
    fn command(&self) -> Command {
        let mut command = Command::new(&self.unshare);
        command.args([self.flags, "sh", "-c", NETNS_SETUP, "netns"]).arg(&self.ip);
        command
    }
    fn describe(&self) -> String {
        format!("`unshare {}` + `ip` from {}", self.flags, self.ip.display())
    }
}

/// The first way of making a namespace that works here (tried once per test executable).
fn isolation() -> &'static Result<Isolation, String> {
    static ISOLATION: OnceLock<Result<Isolation, String>> = OnceLock::new();
    ISOLATION.get_or_init(|| {
        let unshare = find_program("unshare").ok_or(
            "the DDS tests isolate themselves in a network namespace with `unshare`, which is not \
             installed: install util-linux (`apt-get install util-linux`)",
        )?;
        let ip = find_program("ip").ok_or(
            "the DDS tests set up the loopback of their network namespace with `ip`, which is not \
             installed: `apt-get install iproute2`",
        )?;
        // Root makes the namespace directly; anyone else (or root without CAP_SYS_ADMIN) needs a
        // user namespace too.
        let root = unsafe { libc::geteuid() } == 0;
        let mut failures = Vec::new();
        for flags in if root { ["-n", "-rn"].as_slice() } else { ["-rn"].as_slice() } {
            let isolation = Isolation { unshare: unshare.clone(), flags, ip: ip.clone() };
            let probe = isolation.command().args(["cat", "/proc/self/net/dev"]).stdin(Stdio::null()).output();
            match probe {
                Ok(out) if out.status.success() => {
                    let dev = String::from_utf8_lossy(&out.stdout);
                    let others: Vec<&str> = dev
                        .lines()
                        .skip(2)
                        .filter_map(|l| l.split(':').next().map(str::trim))
                        .filter(|name| *name != "lo")
                        .collect();
                    if others.is_empty() {
                        return Ok(isolation);
                    }
                    failures.push(format!("{}: the namespace still sees {others:?}", isolation.describe()));
                }
                Ok(out) => failures.push(format!(
                    "{}: {} {}",
                    isolation.describe(),
                    out.status,
                    String::from_utf8_lossy(&out.stderr).trim()
                )),
                Err(e) => failures.push(format!("{}: {e}", isolation.describe())),
            }
        }
        Err(format!(
            "the DDS tests must run in a loopback-only network namespace and cannot make one here \
             ({}); run them as root, or enable unprivileged user namespaces, or run \
             `cargo test --release` inside such a namespace yourself; they never run outside one",
            failures.join("; ")
        ))
    })
}

/// `name` on PATH, or in the sbin directories a non-root PATH may leave out.
fn find_program(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/sbin", "/usr/bin", "/bin"].map(PathBuf::from))
        .map(|dir| dir.join(name))
        .find(|candidate| candidate.is_file())
}

// ---------------------------------------------------------------------------------------------
// What the tests provision: the rclpy venv, the bag venv, the Vulkan driver.
// ---------------------------------------------------------------------------------------------

/// Written into a provisioned directory when its script finished: for the rclpy venv, the digest of
/// the inputs `tools/ros-python-env.sh` names; for the others, a copy of their script.
const PROVISIONED_STAMP: &str = ".stretch-rig-provisioned";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `$ROS_VENV`, or `target/ros-venv`.
pub fn ros_venv_dir() -> PathBuf {
    std::env::var_os("ROS_VENV").map(PathBuf::from).unwrap_or_else(|| repo().join("target/ros-venv"))
}

/// What the venv is built from: the script, msg/ and where both live (FNV-1a, so the stamp
/// means the same to every build of the tests).
fn venv_inputs_digest(venv: &Path) -> String {
    fn files(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() { files(&path, out) } else { out.push(path) }
        }
    }
    let repo = repo();
    let mut inputs = vec![repo.join("tools/ros-python-env.sh")];
    files(&repo.join("msg"), &mut inputs);
    inputs.sort();
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes.iter().chain(&[0xff]) {
            hash = (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(venv.as_os_str().as_encoded_bytes());
    for path in &inputs {
        eat(path.as_os_str().as_encoded_bytes());
        eat(&std::fs::read(path).unwrap_or_default());
    }
    format!("{hash:016x}\n")
}

fn venv_is_fresh(venv: &Path, digest: &str) -> bool {
    venv.join("setup.sh").is_file()
        && venv.join("bin/python").exists()
        && std::fs::read_to_string(venv.join(PROVISIONED_STAMP)).is_ok_and(|stamp| stamp == digest)
}

/// `VENV/setup.sh` of an up-to-date rclpy venv. When the venv is missing or stale (the script
/// or msg/ changed since it was built), builds it with `tools/ros-python-env.sh VENV` (needs
/// PyPI and Debian's packages: call this before `isolated`, outside the namespace), under an
/// exclusive lock on `VENV.lock` so parallel tests and test processes build it once.
pub fn ros_venv_setup() -> PathBuf {
    // Held while building; remembers a failure, so the other tests of this process fail at once.
    static IN_PROCESS: Mutex<Option<String>> = Mutex::new(None);
    let venv = ros_venv_dir();
    let setup = venv.join("setup.sh");
    let digest = venv_inputs_digest(&venv);
    if venv_is_fresh(&venv, &digest) {
        return setup;
    }
    if std::env::var_os(CHILD_ENV).is_some() {
        panic!(
            "the rclpy venv {} is missing or stale inside the test's network namespace, where it \
             cannot be built (no network): it should have been built before",
            venv.display()
        );
    }
    let mut in_process = IN_PROCESS.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(failure) = in_process.as_ref() {
        panic!("{failure}");
    }
    if let Some(parent) = venv.parent() {
        std::fs::create_dir_all(parent)
            .unwrap_or_else(|e| panic!("cannot create {} for the rclpy venv: {e}", parent.display()));
    }
    let mut lock_path = OsString::from(venv.as_os_str());
    lock_path.push(".lock");
    let lock = File::options()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .unwrap_or_else(|e| panic!("cannot open the venv lock {}: {e}", Path::new(&lock_path).display()));
    lock.lock().unwrap_or_else(|e| panic!("cannot lock {}: {e}", Path::new(&lock_path).display()));
    // Someone else may have built it while this test waited for the lock.
    if venv_is_fresh(&venv, &digest) {
        return setup;
    }
    let _ = std::fs::remove_file(venv.join(PROVISIONED_STAMP));
    let script = repo().join("tools/ros-python-env.sh");
    let output = Command::new("bash")
        .arg(&script)
        .arg(&venv)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("cannot run bash {}: {e}", script.display()));
    let log = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() || !setup.is_file() {
        let tail: Vec<&str> = log.lines().rev().take(40).collect::<Vec<_>>().into_iter().rev().collect();
        let failure = format!(
            "the ROS 2 interop tests need an rclpy venv, and building it with `{} {}` failed ({}); \
             it downloads wheels from PyPI (and Debian packages if some are missing), so it needs \
             the network. Its last output:\n{}",
            script.display(),
            venv.display(),
            output.status,
            tail.join("\n")
        );
        *in_process = Some(failure.clone());
        panic!("{failure}");
    }
    eprint!("{log}");
    std::fs::write(venv.join(PROVISIONED_STAMP), &digest)
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", venv.join(PROVISIONED_STAMP).display()));
    drop(lock);
    setup
}

/// `$BAG_VENV` or `target/bag-venv`: Python with mcap, mcap-ros2-support, rosbags and rerun-sdk (the `rerun`
/// viewer CLI), built by `tools/bag-python-env.sh` when missing or stale (call it before
/// `common::isolated`: it needs PyPI).
pub fn bag_venv_python() -> PathBuf {
    let venv =
        std::env::var_os("BAG_VENV").map(PathBuf::from).unwrap_or_else(|| repo().join("target/bag-venv"));
    let python = venv.join("bin/python");
    provision_with_script(&venv, "bag-python-env.sh", || python.exists(), "the bag venv", "PyPI");
    python
}

/// The environment the headless Rerun viewer needs for a Vulkan driver: empty when the machine
/// has Mesa's lavapipe (Debian `mesa-vulkan-drivers`) or the caller set `VK_ICD_FILENAMES` /
/// `VK_DRIVER_FILES`; otherwise a copy unpacked by `tools/vulkan-driver-env.sh` into
/// `$VULKAN_DRIVER_DIR` or `target/vulkan-driver` (when missing or stale; call it before
/// `common::isolated`: it downloads Debian packages), and the variables that point the Vulkan
/// loader at it.
pub fn vulkan_env() -> Vec<(String, OsString)> {
    if ["VK_ICD_FILENAMES", "VK_DRIVER_FILES"].iter().any(|var| std::env::var_os(var).is_some())
        || system_has_lavapipe()
    {
        return Vec::new();
    }
    let dir = std::env::var_os("VULKAN_DRIVER_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target/vulkan-driver"));
    let env_file = dir.join("vulkan.env");
    provision_with_script(
        &dir,
        "vulkan-driver-env.sh",
        || env_file.is_file(),
        "the Vulkan driver copy",
        "the Debian mirror",
    );
    let text = std::fs::read_to_string(&env_file)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", env_file.display()));
    text.lines()
        .filter_map(|line| line.split_once('='))
        .map(|(key, value)| {
            let mut value = OsString::from(value);
            if key == "LD_LIBRARY_PATH"
                && let Some(old) = std::env::var_os(key).filter(|old| !old.is_empty())
            {
                value.push(":");
                value.push(old);
            }
            (key.to_owned(), value)
        })
        .collect()
}

/// Whether the Vulkan loader finds lavapipe on this machine: `libvulkan.so.1` in a system library
/// directory and a `lvp_icd*.json` in an ICD directory whose library exists.
fn system_has_lavapipe() -> bool {
    let multiarch = format!("{}-linux-gnu", std::env::consts::ARCH);
    let lib_dirs = [
        format!("/usr/lib/{multiarch}"),
        format!("/lib/{multiarch}"),
        "/usr/lib64".into(),
        "/usr/lib".into(),
        "/usr/local/lib".into(),
    ];
    let loader = lib_dirs.iter().any(|dir| Path::new(dir).join("libvulkan.so.1").is_file());
    let icd_dirs = ["/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d"];
    let driver =
        icd_dirs.iter().filter_map(|dir| std::fs::read_dir(dir).ok()).flatten().flatten().any(|entry| {
            let name = entry.file_name();
            let is_lvp = name.to_string_lossy().starts_with("lvp_icd");
            let library = std::fs::read_to_string(entry.path())
                .ok()
                .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
                .and_then(|icd| icd["ICD"]["library_path"].as_str().map(PathBuf::from));
            is_lvp && library.is_some_and(|library| library.is_file())
        });
    loader && driver
}

/// Runs `bash tools/SCRIPT DIR` unless DIR holds a copy of the script (the stamp the script
/// leaves when it finished) and `ready()` holds, under an exclusive lock on `DIR.lock` so
/// parallel tests and test processes run it once. It needs the network (`source`), so it refuses
/// to run inside a loopback-only namespace: call it before `common::isolated`.
fn provision_with_script(dir: &Path, script: &str, ready: impl Fn() -> bool, what: &str, source: &str) {
    let script = repo().join("tools").join(script);
    let fresh = || ready() && std::fs::read(dir.join(PROVISIONED_STAMP)).ok() == std::fs::read(&script).ok();
    if fresh() {
        return;
    }
    assert!(
        !in_loopback_only_namespace(),
        "{what} {} is missing or stale, and this loopback-only namespace has no network to \
         build it: run `bash {}` first",
        dir.display(),
        script.display()
    );
    std::fs::create_dir_all(dir.parent().unwrap()).unwrap();
    let mut lock_path = dir.as_os_str().to_owned();
    lock_path.push(".lock");
    let lock = File::options().create(true).truncate(false).write(true).open(&lock_path).unwrap();
    lock.lock().unwrap();
    if !fresh() {
        let output = Command::new("bash").arg(&script).arg(dir).stdin(Stdio::null()).output().unwrap();
        assert!(
            output.status.success() && fresh(),
            "building {what} with {} failed (it needs {source}):\n{}",
            script.display(),
            String::from_utf8_lossy(&output.stderr)
        );
        eprint!("{}", String::from_utf8_lossy(&output.stderr));
    }
}

/// `stretch-rig` on the test's DDS domain with loopback-only discovery (call it inside the test's
/// namespace: it checks that the network is loopback-only).
pub fn cli(domain_id: u16) -> Command {
    require_loopback_only_network();
    let mut command = Command::new(env!("CARGO_BIN_EXE_stretch-rig"));
    command.env("ROS_DOMAIN_ID", domain_id.to_string()).env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    command
}

/// The one bag folder under `parent`.
pub fn only_bag(parent: &Path) -> PathBuf {
    let bags: Vec<PathBuf> = std::fs::read_dir(parent).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(bags.len(), 1, "{bags:?}");
    bags.into_iter().next().unwrap()
}

/// Rows logged to `entity` in the Rerun recording `rrd` (`rerun rrd print`: one line per chunk,
/// "with N rows"; also reads a file streamed without footer).
pub fn rrd_rows(rerun: &Path, rrd: &Path, entity: &str) -> u64 {
    let output = Command::new(rerun).args(["rrd", "print"]).arg(rrd).output().unwrap();
    let text = String::from_utf8_lossy(&output.stdout);
    let suffix = format!(" - {entity} - ");
    text.lines()
        .filter(|l| l.starts_with("Chunk(") && l.contains(&suffix))
        .map(|l| l.split(" with ").nth(1).and_then(|r| r.split(' ').next()).unwrap().parse::<u64>().unwrap())
        .sum()
}
