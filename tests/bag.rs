//! Bags without DDS: write known messages, read them back, cut the file and recover.

use std::path::{Path, PathBuf};
use std::process::Command;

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
        control: StretchCommand::CONTROL_STRETCH,
        // Not read under stretch control (0.0: what a peer leaving it at its default sends; NaN,
        // what our rig sends, would not compare equal to itself).
        tension: 0.0,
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
    assert!(yaml.contains("name: /rig/state") && yaml.contains("type: stretch_rig_msgs/msg/RigState"));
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
    let states = contents.messages.iter().filter(|m| m.type_name == "stretch_rig_msgs/msg/RigState");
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
        assert_eq!(n, expected, "cut {cut}: {n} recovered, {expected} in complete chunks");
        // `bag info` counts the chunks it recovered (the first holds the schemas and channels).
        let complete =
            summary.chunk_indexes.iter().filter(|c| c.chunk_start_offset + c.chunk_length <= cut as u64);
        assert_eq!(recovered.info.chunks, complete.count(), "cut {cut}");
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

const BIN: &str = env!("CARGO_BIN_EXE_stretch-rig");

/// The top-level records of an MCAP file: (offset, opcode, body length).
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() - 8 {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        out.push((pos, bytes[pos], len));
        pos += 9 + len;
    }
    out
}

/// The offset of the first record with `opcode` after `after`.
fn find_record(bytes: &[u8], opcode: u8, after: usize) -> (usize, usize) {
    records(bytes)
        .into_iter()
        .find(|&(offset, op, _)| op == opcode && offset > after)
        .map(|(offset, _, len)| (offset, len))
        .unwrap_or_else(|| panic!("no record {opcode:#x} after {after}"))
}

const CHUNK: u8 = 0x06;
const METADATA: u8 = 0x0C;
const DATA_END: u8 = 0x0F;
const STATISTICS: u8 = 0x0B;
const CHUNK_INDEX: u8 = 0x08;
const FOOTER: u8 = 0x02;

fn put_u64(bytes: &mut [u8], at: usize, value: u64) {
    bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
}

/// Sets the Footer's summary CRC to 0 ("not computed"), so that the summary's own cross-checks
/// are what must catch a change in it.
fn without_summary_crc(bytes: &mut [u8]) {
    let (footer, _) = find_record(bytes, FOOTER, 0);
    bytes[footer + 9 + 16..footer + 9 + 20].fill(0);
}

/// `bag info` and `bag export` on a damaged file: exit 1 naming the damage and where, no panic.
fn assert_cli_refuses(file: &Path, expected: &[&str]) {
    for args in [&["bag", "info"][..], &["bag", "export", "--csv"][..]] {
        let output = Command::new(BIN).args(args).arg(file).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        for text in expected {
            assert!(stderr.contains(text), "{args:?}: {text:?} not in {stderr}");
        }
    }
}

/// Issue 14: a bit flip in a chunk's declared size made the mcap crate allocate 2^57 bytes and
/// abort (exit 134), or overflow a capacity and panic (exit 101).
#[test]
fn a_chunk_declaring_an_absurd_size_is_refused_before_any_allocation() {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_bag(&temp.path().join("bags"), 500);
    let file = dir.join("unit_0.mcap");
    let good = std::fs::read(&file).unwrap();
    let (first, _) = find_record(&good, CHUNK, 0);
    let (chunk, _) = find_record(&good, CHUNK, first);
    // uncompressed_size (after the two times), then the records' length (after the CRC and the
    // compression string "zstd").
    let cases: [(usize, u64, &[&str]); 3] = [
        (chunk + 9 + 16, 144_115_188_075_855_881, &["Chunk record at byte", "uncompressed bytes, more than"]),
        (chunk + 9 + 16, 1 << 40, &["Chunk record at byte", "uncompressed bytes, more than"]),
        (chunk + 9 + 36, u64::MAX - 3, &["Chunk record at byte", "`records` needs"]),
    ];
    for (at, value, expected) in cases {
        let mut bytes = good.clone();
        put_u64(&mut bytes, at, value);
        std::fs::write(&file, &bytes).unwrap();
        let error = read_bag(&dir).unwrap_err();
        let text = error.to_string();
        assert!(matches!(error, BagError::Damaged { .. }), "{text}");
        assert!(text.contains(&format!("at byte {chunk}")), "{text}");
        for e in expected {
            assert!(text.contains(e), "{e:?} not in {text}");
        }
        assert_cli_refuses(&file, expected);
    }
}

/// Issue 14: about one flip in ten made `bag export` exit 0 with changed values, although the
/// bag carries chunk CRCs. Every bit flip in a chunk's compressed data is refused, by the data
/// section CRC and, with that CRC left out, by the chunk's own.
#[test]
fn no_bit_flip_in_a_chunk_passes_as_good() {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_bag(&temp.path().join("bags"), 500);
    let file = dir.join("unit_0.mcap");
    let good = std::fs::read(&file).unwrap();
    let original = read_bag(&dir).unwrap();
    let (first, _) = find_record(&good, CHUNK, 0);
    let (chunk, len) = find_record(&good, CHUNK, first);
    let (data_end, _) = find_record(&good, DATA_END, 0);
    for without_data_crc in [false, true] {
        let mut base = good.clone();
        if without_data_crc {
            base[data_end + 9..data_end + 13].fill(0);
            std::fs::write(&file, &base).unwrap();
            assert_eq!(read_bag(&dir).unwrap().messages, original.messages, "a zero CRC is \"not computed\"");
        }
        let mut refused = 0;
        let mut harmless = Vec::new();
        // Every byte of the chunk's header fields (times, sizes, CRC, compression, records
        // length: 44 bytes), then every 5th byte of its zstd data (a flip each: ~5000 reads).
        let positions: Vec<usize> =
            (chunk + 9..chunk + 9 + 44).chain((chunk + 9 + 44..chunk + 9 + len).step_by(5)).collect();
        for &pos in &positions {
            let mut bytes = base.clone();
            bytes[pos] ^= 1 << (pos % 8);
            std::fs::write(&file, &bytes).unwrap();
            match read_bag(&dir) {
                Ok(contents) => {
                    assert_eq!(
                        contents.messages, original.messages,
                        "flip at {pos} read as good, but changed"
                    );
                    harmless.push((pos - (chunk + 9 + 44), pos % 8));
                }
                Err(e) => {
                    assert!(e.to_string().contains(" at byte "), "{e}");
                    refused += 1;
                }
            }
            // What a damaged bag yields is an exact prefix.
            if pos % 10 == 0
                && let Ok((part, _)) = read_bag_recovering(&dir)
            {
                assert_eq!(part.messages[..], original.messages[..part.messages.len()], "flip at {pos}");
            }
        }
        // With the data-section CRC, every flip is refused. Without it, the chunk CRC covers
        // the decompressed records: a flip zstd decodes to the same bytes (a few header bits of
        // the compressed frame) reads exactly, which is right, not a silent change.
        let n = positions.len();
        println!(
            "data CRC {}: {refused} of {n} flips refused; exact despite the flip: {harmless:?} (offset in the zstd data, bit)",
            !without_data_crc
        );
        if without_data_crc {
            // How many flips decode to the same bytes depends on the compressed stream (13 of
            // 4595 on the bag of this test's model): every one was checked exact above; here
            // only that they stay rare (under 1%).
            assert!(refused + harmless.len() == n && harmless.len() * 100 <= n, "{harmless:?}");
        } else {
            assert_eq!(refused, n, "every flip in the chunk is refused");
        }
    }
    let mut bytes = good.clone();
    bytes[chunk + 9 + 40] ^= 0x10;
    std::fs::write(&file, &bytes).unwrap();
    assert_cli_refuses(&file, &["damaged", "at byte"]);
}

/// Issue 14: a flip inside the summary made `bag info` list a phantom topic (`/rig/teNsion`).
/// The summary CRC refuses it; with that CRC left out, the check of the summary's channels
/// against the data section does.
#[test]
fn a_changed_summary_is_refused_by_its_crc_and_by_the_cross_check() {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_bag(&temp.path().join("bags"), 50);
    let file = dir.join("unit_0.mcap");
    let good = std::fs::read(&file).unwrap();
    let (data_end, _) = find_record(&good, DATA_END, 0);
    let needle = b"/rig/tension";
    let at = data_end + good[data_end..].windows(needle.len()).position(|w| w == needle).unwrap() + 7;
    assert_eq!(good[at], b'n');
    let mut bytes = good.clone();
    bytes[at] ^= 0x20; // "/rig/teNsion"
    std::fs::write(&file, &bytes).unwrap();
    let text = read_info(&dir).unwrap_err().to_string();
    assert!(text.contains("Footer record at byte") && text.contains("summary CRC"), "{text}");
    assert_cli_refuses(&file, &["summary CRC"]);
    without_summary_crc(&mut bytes);
    std::fs::write(&file, &bytes).unwrap();
    let text = read_info(&dir).unwrap_err().to_string();
    assert!(text.contains("Channel record at byte") && text.contains("teNsion"), "{text}");
    // The statistics and the chunk indexes are checked the same way.
    let mut bytes = good.clone();
    without_summary_crc(&mut bytes);
    let (stats, _) = find_record(&bytes, STATISTICS, data_end);
    put_u64(&mut bytes, stats + 9, 149);
    std::fs::write(&file, &bytes).unwrap();
    let text = read_info(&dir).unwrap_err().to_string();
    assert!(text.contains("Statistics record at byte") && text.contains("message_count is 149"), "{text}");
    let mut bytes = good.clone();
    without_summary_crc(&mut bytes);
    let (index, _) = find_record(&bytes, CHUNK_INDEX, data_end);
    bytes[index + 9 + 16] ^= 1; // chunk_start_offset
    std::fs::write(&file, &bytes).unwrap();
    let text = read_info(&dir).unwrap_err().to_string();
    assert!(text.contains("Chunk Index record at byte"), "{text}");
}

/// A metadata record (the run configuration) has no CRC of its own: the data-section CRC covers
/// it, so a changed run configuration is refused rather than printed.
#[test]
fn a_changed_run_config_is_refused() {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_bag(&temp.path().join("bags"), 50);
    let file = dir.join("unit_0.mcap");
    let mut bytes = std::fs::read(&file).unwrap();
    let (metadata, len) = find_record(&bytes, METADATA, 0);
    let at =
        metadata + 9 + bytes[metadata + 9..metadata + 9 + len].windows(4).position(|w| w == b"10.0").unwrap();
    bytes[at] = b'9';
    std::fs::write(&file, &bytes).unwrap();
    let text = read_info(&dir).unwrap_err().to_string();
    assert!(text.contains("Data End record at byte") && text.contains("data section CRC"), "{text}");
}

/// Issue 14: a bag with a second copy of itself appended passed as good.
#[test]
fn bytes_after_the_closing_magic_are_refused() {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_bag(&temp.path().join("bags"), 50);
    let file = dir.join("unit_0.mcap");
    let good = std::fs::read(&file).unwrap();
    let original = read_bag(&dir).unwrap();
    for extra in [good.clone(), vec![0u8], b"\n".to_vec()] {
        let mut bytes = good.clone();
        bytes.extend_from_slice(&extra);
        std::fs::write(&file, &bytes).unwrap();
        let text = read_bag(&dir).unwrap_err().to_string();
        assert!(
            text.contains(&format!(
                "magic at byte {}: {} bytes follow the closing magic",
                good.len(),
                extra.len()
            )),
            "{text}"
        );
        let (part, damage) = read_bag_recovering(&dir).unwrap();
        assert!(damage.is_some());
        assert_eq!(part.messages, original.messages, "everything before the extra bytes is readable");
        assert_cli_refuses(&file, &["follow the closing magic"]);
    }
}

/// Issue 14, item 6: `bag recover` turns the readable part of a cut bag into a complete bag that
/// every reader accepts (ours here; Python `mcap` with CRC validation and `rosbags` in
/// tests/bag_record.rs, on a SIGKILLed recording).
#[test]
fn bag_recover_writes_a_complete_bag_from_a_cut_one() {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_bag(&temp.path().join("bags"), 20_000);
    let file = dir.join("unit_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let full = read_bag(&dir).unwrap();
    std::fs::write(&file, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let (part, damage) = read_bag_recovering(&dir).unwrap();
    assert!(damage.unwrap().is_truncation());
    let n = part.messages.len();
    assert!(n > 0 && n < full.messages.len());
    let out = temp.path().join("recovered");
    let output =
        Command::new(BIN).args(["bag", "recover"]).arg(&dir).arg("--out").arg(&out).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "{stdout}{stderr}");
    assert!(
        stdout.contains(&format!("recovered {n} messages ({} complete chunks)", part.info.chunks)),
        "{stdout}"
    );
    assert!(stderr.contains("truncated") || stderr.contains("ends"), "{stderr}");
    let new = read_bag(&out).unwrap();
    assert_eq!(new.messages, part.messages, "exactly the recovered messages");
    assert_eq!(new.messages[..], full.messages[..n]);
    assert_eq!(
        new.info.topics.iter().map(|t| &t.topic).collect::<Vec<_>>(),
        full.info.topics.iter().map(|t| &t.topic).collect::<Vec<_>>()
    );
    assert_eq!(new.info.run_config, full.info.run_config);
    assert_eq!(new.info.attachments, full.info.attachments);
    assert!(new.info.chunks >= 1);
    // metadata.yaml as the writer writes it, with the recovered counts and the same QoS.
    let yaml = std::fs::read_to_string(out.join("metadata.yaml")).unwrap();
    let original_yaml = std::fs::read_to_string(dir.join("metadata.yaml")).unwrap();
    assert!(yaml.contains(&format!("message_count: {n}")) && yaml.contains("unit_0.mcap"), "{yaml}");
    let qos = |y: &str| {
        y.lines()
            .filter(|l| l.contains("reliability") || l.contains("depth") || l.contains("hash"))
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    assert_eq!(qos(&yaml), qos(&original_yaml));
    // Our other readers accept it.
    for args in [&["bag", "info"][..], &["bag", "export", "--csv"][..]] {
        let output = Command::new(BIN).args(args).arg(&out).output().unwrap();
        assert!(output.status.success(), "{args:?}: {}", String::from_utf8_lossy(&output.stderr));
    }
    // Never over an existing bag.
    let again = Command::new(BIN).args(["bag", "recover"]).arg(&dir).arg("--out").arg(&out).output().unwrap();
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("not empty"));
    // The default folder is BAG-recovered; a complete bag recovers into a copy.
    std::fs::write(&file, &bytes).unwrap();
    let copy = stretch_rig::record::recover::recover(&dir, None).unwrap();
    assert!(copy.damage.is_none());
    assert_eq!(
        copy.dir.file_name().unwrap().to_string_lossy(),
        format!("{}-recovered", dir.file_name().unwrap().to_string_lossy())
    );
    assert_eq!(read_bag(&copy.dir).unwrap().messages, full.messages);
}

/// Issue 17: bags recorded before StretchCommand had its control mode hold the shorter layout
/// (no `control`, no `tension`), here under the even older package name too. The reader, `bag
/// export` and the player's decoder (`RosMessage::decode`) take them as stretch commands; the
/// report reads the run as displacement-controlled.
#[test]
fn a_bag_of_stretch_commands_without_a_control_mode_reads_as_stretch_control() {
    use stretch_rig::ros::msgs::LegacyStretchCommand;
    let temp = tempfile::tempdir().unwrap();
    let old_name = |t: String| t.replace("stretch_rig_msgs/msg/", "stretch_rig/msg/");
    // The schema the recorder then wrote: the .msg without the two new fields.
    let old_schema = |s: String| {
        s.lines()
            .filter(|l| !l.starts_with("uint8 control") && !l.starts_with("float64 tension"))
            .map(|l| format!("{l}\n"))
            .collect::<String>()
    };
    let topics: Vec<BagTopic> = topics()
        .into_iter()
        .map(|t| {
            let schema =
                if t.type_name.ends_with("StretchCommand") { old_schema(t.schema) } else { t.schema };
            BagTopic { type_name: old_name(t.type_name), schema, ..t }
        })
        .collect();
    assert!(!topics[0].schema.contains("float64 tension") && topics[0].schema.contains("float64 rate"));
    let options = BagOptions { parent: temp.path().to_owned(), scene: "old".into(), run_config: None };
    let mut bag = BagWriter::create(&options, &topics).unwrap();
    let t0 = 1_700_000_000_000_000_000u64;
    for seq in 1..=3u64 {
        let t = t0 + seq * 1_000_000;
        let c = command(seq);
        let old = LegacyStretchCommand {
            header: c.header,
            seq,
            rig_id: c.rig_id,
            stretch: c.stretch,
            has_rate: c.has_rate,
            rate: c.rate,
        };
        bag.write(0, t, t, &to_cdr(&old).unwrap()).unwrap();
        bag.write(1, t + 1, t + 1, &to_cdr(&state(seq)).unwrap()).unwrap();
    }
    let dir = bag.finish().unwrap();
    let contents = read_bag(&dir).unwrap();
    let commands: Vec<StretchCommand> = contents
        .messages
        .iter()
        .filter(|m| m.type_name == StretchCommand::type_name())
        .map(|m| {
            assert!(from_cdr::<StretchCommand>(&m.data).is_err(), "the old layout is shorter");
            StretchCommand::decode(&m.data).unwrap()
        })
        .collect();
    assert_eq!(commands.len(), 3);
    for (seq, c) in (1..=3u64).zip(&commands) {
        assert_eq!(
            (c.seq, c.stretch, c.control),
            (seq, command(seq).stretch, StretchCommand::CONTROL_STRETCH)
        );
        assert_eq!(c.command(), Ok(stretch_rig::rig::protocol::Command::Stretch(command(seq).stretch)));
    }
    let export = Command::new(BIN).args(["bag", "export", "--csv"]).arg(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&export.stdout);
    assert!(export.status.success(), "{}", String::from_utf8_lossy(&export.stderr));
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].starts_with("time_s,seq,commanded,stretch,") && lines[0].ends_with(",control"),
        "{text}"
    );
    for (seq, line) in (1..=3u64).zip(&lines[1..]) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields[2].parse::<f64>().unwrap(), command(seq).stretch, "{line}");
        assert_eq!(*fields.last().unwrap(), "stretch", "{line}");
    }
    let record = stretch_rig::app::report::from_bag(&dir).unwrap();
    assert_eq!(record.commands, stretch_rig::report::RunRecord::stretch_commands(&record.states));
}

/// Issue 16: bags recorded before the interface package became `stretch_rig_msgs` name their
/// types `stretch_rig/msg/...` (same definitions, same CDR). The reader takes them as the current
/// types: `bag info` says what they were recorded as, `bag export` and the reader's messages
/// decode them. (The fixture is written here with the old names, as the recorder then did.)
#[test]
fn a_bag_with_the_old_package_name_reads_as_the_current_types() {
    let temp = tempfile::tempdir().unwrap();
    let old_name = |t: String| t.replace("stretch_rig_msgs/msg/", "stretch_rig/msg/");
    let topics: Vec<BagTopic> = topics()
        .into_iter()
        .map(|t| BagTopic { type_name: old_name(t.type_name), schema: t.schema, ..t })
        .collect();
    assert_eq!(topics[1].type_name, "stretch_rig/msg/RigState");
    let options = BagOptions { parent: temp.path().to_owned(), scene: "old".into(), run_config: None };
    let mut bag = BagWriter::create(&options, &topics).unwrap();
    let t0 = 1_700_000_000_000_000_000u64;
    for seq in 1..=3u64 {
        let t = t0 + seq * 1_000_000;
        bag.write(0, t, t, &to_cdr(&command(seq)).unwrap()).unwrap();
        bag.write(1, t + 1, t + 1, &to_cdr(&state(seq)).unwrap()).unwrap();
        bag.write(2, t + 2, t + 2, &to_cdr(&Float64 { data: seq as f64 }).unwrap()).unwrap();
    }
    let dir = bag.finish().unwrap();
    let contents = read_bag(&dir).unwrap();
    let state_topic = contents.info.topics.iter().find(|t| t.topic == "/rig/state").unwrap();
    assert_eq!(state_topic.type_name, RigState::type_name());
    assert_eq!(state_topic.recorded_as.as_deref(), Some("stretch_rig/msg/RigState"));
    let float_topic = contents.info.topics.iter().find(|t| t.topic == "/rig/tension").unwrap();
    assert_eq!((float_topic.type_name.as_str(), &float_topic.recorded_as), ("std_msgs/msg/Float64", &None));
    let tensions: Vec<f64> = contents
        .messages
        .iter()
        .filter(|m| m.type_name == RigState::type_name())
        .map(|m| from_cdr::<RigState>(&m.data).unwrap().tension)
        .collect();
    assert_eq!(tensions, (1..=3).map(|seq| state(seq).tension).collect::<Vec<_>>());
    assert!(contents.messages.iter().any(|m| m.type_name == StretchCommand::type_name()));
    let info = Command::new(BIN).args(["bag", "info"]).arg(&dir).output().unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success(), "{}", String::from_utf8_lossy(&info.stderr));
    assert!(
        text.contains("stretch_rig_msgs/msg/RigState")
            && text.contains("recorded as stretch_rig/msg/RigState"),
        "{text}"
    );
    let export = Command::new(BIN).args(["bag", "export", "--csv"]).arg(&dir).output().unwrap();
    assert!(export.status.success(), "{}", String::from_utf8_lossy(&export.stderr));
    assert_eq!(String::from_utf8_lossy(&export.stdout).lines().count(), 1 + 3, "a header and the 3 states");
}
