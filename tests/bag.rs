//! Bags without DDS: write known messages, read them back, cut the file and recover.

use std::path::{Path, PathBuf};

use stretch_rig::record::read::read_bag_recovering;
use stretch_rig::record::{BagError, BagOptions, BagTopic, BagWriter, QosRecord, read_bag, read_info};
use stretch_rig::ros::msgs::{Float64, Header, RigState, RosMessage, StretchCommand, Time, from_cdr, to_cdr};

fn topics() -> Vec<BagTopic> {
    vec![
        BagTopic {
            topic: "/rig/stretch_command".into(),
            type_name: StretchCommand::type_name(),
            schema: StretchCommand::schema(),
            qos: QosRecord::reliable(1000),
        },
        BagTopic {
            topic: "/rig/state".into(),
            type_name: RigState::type_name(),
            schema: RigState::schema(),
            qos: QosRecord::reliable(1000),
        },
        BagTopic {
            topic: "/rig/tension".into(),
            type_name: Float64::type_name(),
            schema: Float64::schema(),
            qos: QosRecord::reliable(100),
        },
    ]
}

fn command(seq: u64) -> StretchCommand {
    StretchCommand {
        header: Header { stamp: Time::new(seq as i32, 7), frame_id: "rig".into() },
        seq,
        rig_id: String::new(),
        stretch: 1.0 + seq as f64 * 1e-3,
        has_rate: false,
        rate: 0.0,
    }
}

fn state(seq: u64) -> RigState {
    let mut s = RigState::rejection(seq, 1.0 + seq as f64 * 1e-3, 10.0, "theory", String::new());
    s.phase = RigState::PHASE_SEPARATED;
    s.tension = 0.5 + seq as f64;
    s.amplitude = 0.25;
    s
}

/// A finished bag of `n` commands, `n` states and `n` tensions, 1 ms apart in log time.
fn write_bag(parent: &Path, n: u64) -> PathBuf {
    let options = BagOptions {
        parent: parent.to_owned(),
        scene: "unit".into(),
        run_config: Some(r#"{"gamma":10.0,"model":"theory"}"#.into()),
    };
    let mut bag = BagWriter::create(&options, &topics()).unwrap();
    let t0 = 1_800_000_000_000_000_000u64;
    for seq in 0..n {
        let t = t0 + seq * 1_000_000;
        bag.write(0, t, t - 10, &to_cdr(&command(seq)).unwrap()).unwrap();
        bag.write(1, t + 1, t - 5, &to_cdr(&state(seq)).unwrap()).unwrap();
        bag.write(2, t + 2, t - 5, &to_cdr(&Float64 { data: seq as f64 }).unwrap()).unwrap();
    }
    bag.finish().unwrap()
}

#[test]
fn a_bag_reads_back_exactly() {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_bag(&temp.path().join("bags"), 500);
    let name = dir.file_name().unwrap().to_string_lossy().into_owned();
    assert!(name.starts_with("unit-") && name.ends_with('Z'), "{name}");
    assert!(dir.join("unit_0.mcap").is_file());
    let yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(yaml.contains("version: 9") && yaml.contains("message_count: 1500"), "{yaml}");
    assert!(yaml.contains("name: /rig/state") && yaml.contains("type: stretch_rig/msg/RigState"));
    // REP-2011 type hashes (src/ros/type_hash.rs; checked against the ROS 2 build in ros_interop.rs).
    let hashes: Vec<&str> =
        yaml.lines().filter_map(|l| l.trim().strip_prefix("type_description_hash: ")).collect();
    assert_eq!(hashes.len(), 3, "{yaml}");
    assert!(hashes.iter().all(|h| h.starts_with("RIHS01_") && h.len() == 71), "{hashes:?}");
    let contents = read_bag(&dir).unwrap();
    let info = &contents.info;
    assert_eq!(info.profile.as_deref(), Some("ros2"));
    assert_eq!(info.message_count, 1500);
    assert_eq!(info.topics.len(), 3);
    for t in &info.topics {
        assert_eq!(
            (t.count, t.schema_encoding.as_str(), t.message_encoding.as_str()),
            (500, "ros2msg", "cdr")
        );
        let hash = t.type_hash.as_deref().expect("topic_type_hash in the channel metadata");
        assert!(hashes.contains(&hash), "{hash} not in metadata.yaml");
    }
    assert!((info.duration_s() - 0.499000002).abs() < 1e-9, "{}", info.duration_s());
    assert!(info.chunks >= 1);
    assert_eq!(info.attachments, ["run_config.json"]);
    assert!(info.run_config.as_deref().unwrap().contains("\"gamma\":10.0"));
    let commands: Vec<StretchCommand> = contents
        .messages
        .iter()
        .filter(|m| m.topic == "/rig/stretch_command")
        .map(|m| from_cdr(&m.data).unwrap())
        .collect();
    assert_eq!(commands, (0..500).map(command).collect::<Vec<_>>());
    let states = contents.messages.iter().filter(|m| m.type_name == "stretch_rig/msg/RigState");
    for (seq, m) in states.enumerate() {
        assert_eq!(from_cdr::<RigState>(&m.data).unwrap().tension, 0.5 + seq as f64);
        assert_eq!(m.publish_time + 6, m.log_time);
    }
}

#[test]
fn a_cut_bag_recovers_every_complete_chunk() {
    let temp = tempfile::tempdir().unwrap();
    // Enough for several 256 KiB chunks.
    let dir = write_bag(&temp.path().join("bags"), 20_000);
    let file = dir.join("unit_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let full = read_bag(&dir).unwrap();
    assert!(full.info.chunks >= 3, "{} chunks", full.info.chunks);
    let total = full.messages.len();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    for cut in [bytes.len() / 2, bytes.len() * 9 / 10, bytes.len() - 10] {
        std::fs::write(&file, &bytes[..cut]).unwrap();
        let error = read_info(&dir).unwrap_err();
        let text = error.to_string();
        assert!(matches!(error, BagError::Truncated { .. }), "{text}");
        assert!(text.contains("truncated") && text.contains("unit_0.mcap"), "{text}");
        let (recovered, problem) = read_bag_recovering(&dir).unwrap();
        assert!(problem.is_some());
        let n = recovered.messages.len();
        assert!(n > 0 && n <= total, "cut {cut}: {n} of {total}");
        assert_eq!(recovered.messages[..], full.messages[..n], "the recovered prefix is exact");
        // Exactly the messages of the chunks that end before the cut (log times increase).
        let last_complete = summary
            .chunk_indexes
            .iter()
            .filter(|c| c.chunk_start_offset + c.chunk_length <= cut as u64)
            .map(|c| c.message_end_time)
            .max();
        let expected =
            last_complete.map_or(0, |end| full.messages.iter().filter(|m| m.log_time <= end).count());
        assert!(n >= expected, "cut {cut}: {n} recovered, {expected} in complete chunks");
        assert!(n < total || cut > bytes.len() - 100, "cut {cut}");
    }
    std::fs::write(&file, &bytes[..4]).unwrap();
    assert!(matches!(read_info(&dir), Err(BagError::Corrupt { .. })));
    std::fs::write(&file, b"not a bag at all").unwrap();
    assert!(read_info(&dir).unwrap_err().to_string().contains("MCAP magic"));
}

#[test]
fn an_unwritable_folder_fails_at_start_and_leaves_nothing() {
    let temp = tempfile::tempdir().unwrap();
    let blocker = temp.path().join("file");
    std::fs::write(&blocker, b"").unwrap();
    let options = BagOptions { parent: blocker.join("bags"), scene: "unit".into(), run_config: None };
    let error = BagWriter::create(&options, &topics()).err().unwrap();
    assert!(error.to_string().contains("cannot record into"), "{error}");
    assert!(!blocker.join("bags").exists());
    // Read-only folder (not enforced for root, who can write anyway).
    let readonly = temp.path().join("ro");
    std::fs::create_dir(&readonly).unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&readonly, std::fs::Permissions::from_mode(0o555)).unwrap();
    let is_root = unsafe { libc::geteuid() } == 0;
    let result = BagWriter::create(&BagOptions { parent: readonly.clone(), ..options }, &topics());
    if !is_root {
        assert!(result.err().unwrap().to_string().contains("not writable"));
    }
    assert_eq!(std::fs::read_dir(&readonly).unwrap().count(), usize::from(is_root));
}

/// Runs the calling test again, alone, in a private mount namespace (`unshare -m` as root,
/// `unshare -rm` otherwise) where it may mount small tmpfs file systems; returns true in that
/// child. Returns false (after checking the child) in the parent, and skips with a message where
/// the machine allows no mount namespace.
fn in_private_mount_namespace(test_name: &str) -> bool {
    const CHILD: &str = "STRETCH_RIG_TEST_MOUNT_NS_CHILD";
    if std::env::var_os(CHILD).is_some() {
        return true;
    }
    let is_root = unsafe { libc::geteuid() } == 0;
    let flags = if is_root { "-m" } else { "-rm" };
    let probe = std::process::Command::new("unshare").args([flags, "true"]).status();
    if !probe.is_ok_and(|s| s.success()) {
        println!("SKIPPED {test_name}: `unshare {flags}` is not permitted here (no mount namespace)");
        return false;
    }
    let output = std::process::Command::new("unshare")
        .arg(flags)
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", test_name, "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    print!("{stdout}");
    assert!(
        output.status.success() && stdout.contains("1 passed"),
        "{test_name} in a mount namespace failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    false
}

fn mount_tmpfs(dir: &Path, megabytes: u32) {
    std::fs::create_dir_all(dir).unwrap();
    let status = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", &format!("size={megabytes}m"), "tmpfs"])
        .arg(dir)
        .status()
        .unwrap();
    assert!(status.success(), "mount tmpfs on {}", dir.display());
}

/// A full disk: refused at start with the free space named (nothing left behind); and when the
/// disk fills up mid-run anyway (another process took the space), the writer returns a clear
/// error instead of panicking and every chunk completed before stays readable.
#[test]
fn a_full_disk_is_refused_at_start_and_a_disk_filling_mid_run_keeps_what_was_written() {
    if !in_private_mount_namespace(
        "a_full_disk_is_refused_at_start_and_a_disk_filling_mid_run_keeps_what_was_written",
    ) {
        return;
    }
    let temp = tempfile::tempdir().unwrap();
    let small = temp.path().join("small");
    mount_tmpfs(&small, 8);
    let options = BagOptions { parent: small.join("bags"), scene: "unit".into(), run_config: None };
    let error = BagWriter::create(&options, &topics()).err().expect("8 MiB free must be refused");
    println!("8 MiB tmpfs: {error}");
    assert!(error.to_string().contains("MiB free"), "{error}");
    assert!(!small.join("bags").exists(), "nothing may be left behind");

    let filling = temp.path().join("filling");
    mount_tmpfs(&filling, 24);
    let options = BagOptions { parent: filling.join("bags"), ..options };
    let mut bag = BagWriter::create(&options, &topics()).expect("24 MiB free is enough to start");
    let dir = bag.dir().to_owned();
    let t0 = 1_700_000_000_000_000_000u64;
    let mut written = 0u64;
    for seq in 0..200 {
        let t = t0 + seq * 1_000_000;
        bag.write(1, t, t, &to_cdr(&state(seq)).unwrap()).unwrap();
        written += 1;
    }
    bag.flush().unwrap();
    // Another process fills the file system.
    let filler = filling.join("filler");
    {
        use std::io::Write;
        let mut file = std::fs::File::create(&filler).unwrap();
        let block = vec![0u8; 1 << 20];
        while file.write_all(&block).is_ok() {}
    }
    let mut failure = None;
    for seq in 200..200_000 {
        let t = t0 + seq * 1_000_000;
        let result = bag.write(1, t, t, &to_cdr(&state(seq)).unwrap()).and_then(|_| bag.flush());
        if let Err(e) = result {
            failure = Some(e);
            break;
        }
        written += 1;
    }
    let failure = failure.expect("writing to a full disk must fail");
    println!("disk full mid-run after {written} messages: {failure}");
    assert!(matches!(failure, BagError::Write { .. }), "{failure:?}");
    assert!(failure.to_string().to_lowercase().contains("no space"), "{failure}");
    drop(bag);
    std::fs::remove_file(&filler).unwrap();
    // Everything flushed before the disk filled up is readable (the file has no footer).
    let (contents, problem) = read_bag_recovering(&dir).expect("the bag is unreadable after a full disk");
    let recovered = contents.messages.len();
    println!("recovered {recovered} of {written} messages written before the failure ({problem:?})");
    for (seq, m) in contents.messages.iter().enumerate() {
        let decoded: RigState = from_cdr(&m.data).unwrap();
        assert!(
            decoded.seq == seq as u64 && decoded.tension == 0.5 + seq as f64,
            "not an exact prefix at {seq}"
        );
    }
    assert!(recovered >= 200, "the 200 messages flushed before the disk filled up are lost");
}
