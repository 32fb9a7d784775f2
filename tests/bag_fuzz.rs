//! Fuzzing the bag reader: seeded mutations of a bag our writer writes (bit flips, random bytes
//! overwritten, truncation at every record boundary and at random bytes, random data appended, a
//! second copy appended), read in-process (`read_bag`, `read_bag_recovering`, `bag recover`)
//! and through the CLI (`bag info`, `bag export`, `report`, and `play` in a loopback-only network
//! namespace).
//!
//! Every case asserts: no panic (in-process under `catch_unwind`; an abort would end the test
//! binary, which is why every allocation of the reader is bounded), a CLI exit code of 0 or 1
//! (never 101, 134 or a signal), and no silent change: a bag that reads without error reads
//! exactly as the original; a damaged one yields an exact prefix of the original's messages
//! and an error naming the record and its byte offset.
//!
//! The only mutations that may read without error are those setting a CRC field to zero, which
//! the MCAP spec defines as "not computed": every other byte of the file is covered by the
//! data-section CRC (magic to Data End), the summary CRC (summary start through the Footer's
//! offsets), the magic, or the no-trailing-bytes rule. Such a bag must then read exactly.
//!
//! Counts: a bounded number of cases in CI (a few seconds); `STRETCH_RIG_FUZZ_CASES=N` runs N
//! in-process cases (and N/20 per CLI command) for a long run. `STRETCH_RIG_FUZZ_BIN=PATH` runs
//! the CLI cases against another build (e.g. an older one, to measure what it did).

mod common;

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::Command;

use stretch_rig::record::read::read_bag_recovering;
use stretch_rig::record::recorder::rig_topics;
use stretch_rig::record::recover::recover;
use stretch_rig::record::{BagContents, BagError, BagOptions, BagWriter, read_bag};
use stretch_rig::ros::NodeIdentity;
use stretch_rig::ros::msgs::{CylinderProfile, Float64, Header, RigState, StretchCommand, Time, to_cdr};

/// In-process cases per run in CI (each a full read of a ~60 KB bag: about a millisecond).
const DEFAULT_CASES: usize = 4000;

fn cases() -> usize {
    std::env::var("STRETCH_RIG_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(DEFAULT_CASES)
}

fn binary() -> PathBuf {
    std::env::var_os("STRETCH_RIG_FUZZ_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_stretch-rig")))
}

/// xorshift64*: seeded, so every failing case can be replayed by its number.
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A recorded run as our recorder writes it (the five rig topics, the run config, an attached
/// scene), 300 steps, a chunk closed every 30 steps (as the recorder's flush timer does): about
/// 60 KB in a dozen chunks.
fn write_fixture(parent: &Path) -> PathBuf {
    let options = BagOptions {
        parent: parent.to_owned(),
        scene: "fuzz".into(),
        run_config: Some(r#"{"gamma":10.0,"model":"theory"}"#.into()),
    };
    let mut bag = BagWriter::create(&options, &rig_topics(&NodeIdentity::new("/rig", "recorder"))).unwrap();
    let scene_metadata = BTreeMap::from([("name".to_owned(), "fuzz".to_owned())]);
    bag.attach(
        "scene.toml",
        "application/toml",
        b"name = \"fuzz\"\n",
        Some(("stretch_rig/scene", scene_metadata)),
    )
    .unwrap();
    let t0 = 1_800_000_000_000_000_000u64;
    for seq in 1..=300u64 {
        let t = t0 + seq * 1_000_000;
        let stretch = 1.0 + seq as f64 * 1e-3;
        let command = StretchCommand {
            header: Header { stamp: Time::new(1_800_000_000, seq as u32), frame_id: "rig".into() },
            seq,
            rig_id: String::new(),
            stretch,
            has_rate: false,
            rate: 0.0,
            control: StretchCommand::CONTROL_STRETCH,
            tension: f64::NAN,
        };
        let mut state = RigState::rejection(seq, stretch, 10.0, "theory", String::new());
        state.phase = RigState::PHASE_SEPARATED;
        state.tension = 0.5 + seq as f64 * 0.01;
        state.amplitude = 0.25;
        let z: Vec<f64> = (0..12).map(|i| i as f64 * 0.5).collect();
        let profile = CylinderProfile {
            header: Header::now(),
            seq,
            radius: z.iter().map(|v| 1.0 - 0.01 * v).collect(),
            stretch: vec![stretch; z.len()],
            z,
            pressure: vec![],
        };
        bag.write(0, t, t, &to_cdr(&command).unwrap()).unwrap();
        bag.write(1, t + 1, t + 1, &to_cdr(&state).unwrap()).unwrap();
        bag.write(2, t + 2, t + 2, &to_cdr(&profile).unwrap()).unwrap();
        bag.write(3, t + 3, t + 3, &to_cdr(&Float64 { data: state.tension }).unwrap()).unwrap();
        bag.write(4, t + 4, t + 4, &to_cdr(&Float64 { data: state.amplitude }).unwrap()).unwrap();
        if seq % 30 == 0 {
            bag.flush().unwrap();
        }
    }
    bag.finish().unwrap()
}

/// The top-level record boundaries of an MCAP file (walked by opcode + length, independently of
/// the reader under test).
fn record_boundaries(bytes: &[u8]) -> Vec<usize> {
    let mut cuts = vec![0, 8];
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        pos += 9 + len;
        if pos > bytes.len() {
            break;
        }
        cuts.push(pos);
    }
    cuts
}

#[derive(Debug, Clone)]
enum Mutation {
    BitFlip { pos: usize, bit: u8 },
    Overwrite { pos: usize, bytes: Vec<u8> },
    Truncate { len: usize },
    Append { bytes: Vec<u8> },
    AppendCopy,
}

impl Mutation {
    fn random(rng: &mut Rng, bytes: &[u8]) -> Self {
        let n = bytes.len();
        match rng.below(20) {
            0..=10 => Self::BitFlip { pos: rng.below(n), bit: rng.below(8) as u8 },
            11..=15 => {
                let len = 1 + rng.below(8);
                let pos = rng.below(n - len);
                Self::Overwrite { pos, bytes: (0..len).map(|_| rng.next() as u8).collect() }
            }
            16..=17 => Self::Truncate { len: rng.below(n) },
            18 => Self::Append { bytes: (0..1 + rng.below(64)).map(|_| rng.next() as u8).collect() },
            _ => Self::AppendCopy,
        }
    }

    fn apply(&self, original: &[u8]) -> Vec<u8> {
        let mut bytes = original.to_vec();
        match self {
            Self::BitFlip { pos, bit } => bytes[*pos] ^= 1 << bit,
            Self::Overwrite { pos, bytes: new } => bytes[*pos..*pos + new.len()].copy_from_slice(new),
            Self::Truncate { len } => bytes.truncate(*len),
            Self::Append { bytes: extra } => bytes.extend_from_slice(extra),
            Self::AppendCopy => bytes.extend_from_slice(original),
        }
        bytes
    }

    /// Could this leave every byte as it was? (An overwrite with the same bytes.)
    fn is_identity(&self, original: &[u8]) -> bool {
        match self {
            Self::Overwrite { pos, bytes } => &original[*pos..*pos + bytes.len()] == bytes.as_slice(),
            _ => false,
        }
    }
}

/// What one case did.
#[derive(Debug, Default)]
struct Tally {
    cases: usize,
    /// Read without error, exactly as the original.
    exact: usize,
    /// Refused with a located error (and, recovering, an exact prefix).
    refused: usize,
    /// Panics (in-process), exit 101 (CLI).
    panics: usize,
    /// Aborts: a signal (SIGABRT on a failed allocation) or exit 134.
    aborts: usize,
    silent_changes: usize,
    /// Refused, but the error does not say where or is not a damage error.
    unlocated: usize,
    /// `bag recover` outputs read back exactly.
    recovered_ok: usize,
    failures: Vec<String>,
}

impl Tally {
    fn fail(&mut self, what: String) {
        if self.failures.len() < 12 {
            self.failures.push(what);
        }
    }

    fn print(&self, name: &str) {
        println!(
            "{name}: {} cases, {} exit 0 / read exactly, {} refused naming where, {} refused without \
             saying where, {} panics, {} aborts, {} silent changes, {} recovered bags read back",
            self.cases,
            self.exact,
            self.refused,
            self.unlocated,
            self.panics,
            self.aborts,
            self.silent_changes,
            self.recovered_ok
        );
    }

    fn assert_clean(&self, name: &str) {
        assert!(
            self.panics == 0
                && self.aborts == 0
                && self.silent_changes == 0
                && self.unlocated == 0
                && self.failures.is_empty(),
            "{name}: {} panics, {} aborts, {} silent changes, {} unlocated errors in {} cases:\n{}",
            self.panics,
            self.aborts,
            self.silent_changes,
            self.unlocated,
            self.cases,
            self.failures.join("\n")
        );
    }
}

fn same_contents(a: &BagContents, b: &BagContents) -> bool {
    a.messages == b.messages
        && a.info.topics == b.info.topics
        && a.info.profile == b.info.profile
        && a.info.chunks == b.info.chunks
        && a.info.attachments == b.info.attachments
        && a.info.metadata == b.info.metadata
        && a.info.run_config == b.info.run_config
}

/// One mutated file through the library: read, read recovering and (when `recover_into` is
/// given and the file is damaged) `bag recover`.
fn check_in_process(
    tally: &mut Tally,
    original: &BagContents,
    file: &Path,
    label: &str,
    recover_into: Option<&Path>,
) {
    tally.cases += 1;
    let outcome = catch_unwind(AssertUnwindSafe(|| (read_bag(file), read_bag_recovering(file))));
    let Ok((read, recovering)) = outcome else {
        tally.panics += 1;
        tally.fail(format!("{label}: panicked"));
        return;
    };
    match read {
        Ok(contents) => {
            if same_contents(&contents, original) {
                tally.exact += 1;
            } else {
                tally.silent_changes += 1;
                tally.fail(format!("{label}: read without error but changed"));
            }
        }
        Err(error) => {
            let text = error.to_string();
            let located = matches!(
                error,
                BagError::Truncated { .. } | BagError::Damaged { .. } | BagError::Corrupt { .. }
            ) && text.contains(" at byte ");
            if !located {
                tally.unlocated += 1;
                tally.fail(format!("{label}: {text}"));
            }
            match recovering {
                Ok((part, Some(_))) => {
                    let n = part.messages.len();
                    if n > original.messages.len() || part.messages[..] != original.messages[..n] {
                        tally.silent_changes += 1;
                        tally.fail(format!("{label}: the recovered messages are not an exact prefix"));
                        return;
                    }
                    tally.refused += 1;
                    if let Some(out) = recover_into {
                        check_recovery(tally, file, out, &part, label);
                    }
                }
                Ok((_, None)) => {
                    tally.fail(format!("{label}: read_bag fails ({text}) but recovering finds nothing wrong"))
                }
                Err(_) => tally.refused += 1,
            }
        }
    }
}

/// `bag recover` writes a bag that reads without error and holds exactly the recovered messages.
fn check_recovery(tally: &mut Tally, file: &Path, out: &Path, part: &BagContents, label: &str) {
    let _ = std::fs::remove_dir_all(out);
    match catch_unwind(AssertUnwindSafe(|| recover(file, Some(out)))) {
        Err(_) => {
            tally.panics += 1;
            tally.fail(format!("{label}: recover panicked"));
        }
        Ok(Err(e)) => tally.fail(format!("{label}: recover failed: {e}")),
        Ok(Ok(recovery)) => match read_bag(&recovery.dir) {
            Ok(new) if new.messages == part.messages && new.info.chunks >= 1 => tally.recovered_ok += 1,
            Ok(_) => {
                tally.silent_changes += 1;
                tally.fail(format!("{label}: the recovered bag holds other messages"));
            }
            Err(e) => tally.fail(format!("{label}: the recovered bag does not read: {e}")),
        },
    }
}

struct Fixture {
    _temp: tempfile::TempDir,
    dir: PathBuf,
    bytes: Vec<u8>,
    original: BagContents,
    work: PathBuf,
}

fn fixture() -> Fixture {
    let temp = tempfile::tempdir().unwrap();
    let dir = write_fixture(&temp.path().join("bags"));
    let file = dir.join("fuzz_0.mcap");
    let bytes = std::fs::read(&file).unwrap();
    let original = read_bag(&dir).unwrap();
    assert!(original.info.chunks >= 10, "{} chunks", original.info.chunks);
    assert!(bytes.len() < 200_000, "{} bytes", bytes.len());
    let work = temp.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    Fixture { dir, bytes, original, work, _temp: temp }
}

#[test]
fn mutated_bags_read_exactly_or_are_refused_in_process() {
    let f = fixture();
    let file = f.work.join("mutated.mcap");
    let out = f.work.join("recovered");
    let mut tally = Tally::default();
    // Truncation at every record boundary, one byte either side of it, and the appended copy.
    for cut in record_boundaries(&f.bytes) {
        for len in [cut.saturating_sub(1), cut, cut + 1] {
            if len >= f.bytes.len() {
                continue;
            }
            std::fs::write(&file, &f.bytes[..len]).unwrap();
            let recover_into = (len == cut).then_some(out.as_path());
            check_in_process(&mut tally, &f.original, &file, &format!("cut at {len}"), recover_into);
        }
    }
    std::fs::write(&file, Mutation::AppendCopy.apply(&f.bytes)).unwrap();
    check_in_process(&mut tally, &f.original, &file, "a second copy appended", Some(&out));
    let boundaries = tally.cases;
    let mut rng = Rng::new(14);
    for case in 0..cases() {
        let mutation = Mutation::random(&mut rng, &f.bytes);
        if mutation.is_identity(&f.bytes) {
            continue;
        }
        std::fs::write(&file, mutation.apply(&f.bytes)).unwrap();
        // `bag recover` on every 25th case (it writes and rereads a bag).
        let recover_into = (case % 25 == 0).then_some(out.as_path());
        check_in_process(&mut tally, &f.original, &file, &format!("case {case}: {mutation:?}"), recover_into);
    }
    println!(
        "{boundaries} truncations at record boundaries and the appended copy, then {} random mutations",
        tally.cases - boundaries
    );
    tally.print("in-process");
    tally.assert_clean("in-process");
    assert!(tally.refused > tally.cases / 2 && tally.recovered_ok > 10, "{tally:?}");
}

/// One CLI run: its exit code must be 0 or 1; with 0, `same` must hold of its output.
fn check_cli(
    tally: &mut Tally,
    label: &str,
    command: &mut Command,
    same: impl FnOnce(&std::process::Output) -> bool,
) {
    tally.cases += 1;
    let output = command.output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    match output.status.code() {
        Some(0) if same(&output) => tally.exact += 1,
        Some(0) => {
            tally.silent_changes += 1;
            tally.fail(format!("{label}: exit 0 with changed output"));
        }
        Some(1) if stderr.contains(" at byte ") && !stderr.contains("panicked") => tally.refused += 1,
        Some(1) => {
            tally.unlocated += 1;
            tally.fail(format!("{label}: exit 1 without naming where: {stderr}"));
        }
        code => {
            if code == Some(101) {
                tally.panics += 1;
            } else {
                tally.aborts += 1;
            }
            let line = stderr.lines().find(|l| l.contains("panicked") || l.contains("memory")).unwrap_or("");
            tally.fail(format!("{label}: exit {code:?} {line}"));
        }
    }
}

/// The info text without the lines that name the file or its size.
fn info_text(output: &std::process::Output) -> String {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter(|l| !l.starts_with("bag:") && !l.starts_with("size:"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// A few mutations of each kind for the CLI: every record boundary cut would be too many
/// processes, so every 7th, plus random mutations.
fn cli_mutations(f: &Fixture, n: usize, seed: u64) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = record_boundaries(&f.bytes)
        .into_iter()
        .step_by(7)
        .filter(|&cut| cut < f.bytes.len())
        .map(|cut| (format!("cut at {cut}"), f.bytes[..cut].to_vec()))
        .collect();
    out.push(("a second copy appended".into(), Mutation::AppendCopy.apply(&f.bytes)));
    let mut rng = Rng::new(seed);
    while out.len() < n {
        let mutation = Mutation::random(&mut rng, &f.bytes);
        if !mutation.is_identity(&f.bytes) {
            out.push((format!("{mutation:?}"), mutation.apply(&f.bytes)));
        }
    }
    out
}

#[test]
fn mutated_bags_never_crash_bag_info_export_or_report() {
    let f = fixture();
    let bin = binary();
    let file = f.work.join("mutated.mcap");
    let n = (cases() / 20).max(120);
    let info = |path: &Path| Command::new(&bin).args(["bag", "info"]).arg(path).output().unwrap();
    let export =
        |path: &Path| Command::new(&bin).args(["bag", "export", "--csv"]).arg(path).output().unwrap();
    let original_info = info(&f.dir);
    let original_csv = export(&f.dir);
    assert!(original_info.status.success() && original_csv.status.success());
    let original_report = f.work.join("report-original");
    let report = |path: &Path, out: &Path| {
        let mut command = Command::new(&bin);
        command.arg("report").arg(path).arg("--out").arg(out);
        command
    };
    // The report names its source file: make the original's from the path the mutations use.
    std::fs::write(&file, &f.bytes).unwrap();
    assert!(report(&file, &original_report).output().unwrap().status.success());
    let report_md = std::fs::read_to_string(original_report.join("report.md")).unwrap_or_default();
    let (mut info_tally, mut export_tally, mut report_tally) =
        (Tally::default(), Tally::default(), Tally::default());
    for (i, (label, bytes)) in cli_mutations(&f, n, 41).into_iter().enumerate() {
        std::fs::write(&file, &bytes).unwrap();
        check_cli(&mut info_tally, &label, Command::new(&bin).args(["bag", "info"]).arg(&file), |o| {
            info_text(o) == info_text(&original_info)
        });
        check_cli(
            &mut export_tally,
            &label,
            Command::new(&bin).args(["bag", "export", "--csv"]).arg(&file),
            |o| o.stdout == original_csv.stdout,
        );
        // `report` draws figures (slower): every 6th case.
        if i % 6 == 0 {
            let out = f.work.join("report");
            let _ = std::fs::remove_dir_all(&out);
            check_cli(&mut report_tally, &label, &mut report(&file, &out), |_| {
                std::fs::read_to_string(out.join("report.md")).unwrap_or_default() == report_md
            });
        }
    }
    for (name, tally) in [("bag info", &info_tally), ("bag export", &export_tally), ("report", &report_tally)]
    {
        tally.print(name);
        for failure in tally.failures.iter().filter(|f| !f.contains("without naming where")) {
            println!("  {failure}");
        }
    }
    info_tally.assert_clean("bag info");
    export_tally.assert_clean("bag export");
    report_tally.assert_clean("report");
}

#[test]
fn mutated_bags_never_crash_play() {
    if !common::isolated("mutated_bags_never_crash_play") {
        return;
    }
    let f = fixture();
    let file = f.work.join("mutated.mcap");
    let mut tally = Tally::default();
    let total = f.original.messages.len();
    for (label, bytes) in cli_mutations(&f, (cases() / 100).max(40), 43) {
        std::fs::write(&file, &bytes).unwrap();
        let mut command = common::cli(66);
        if let Some(bin) = std::env::var_os("STRETCH_RIG_FUZZ_BIN") {
            command = Command::new(bin);
            command.env("ROS_DOMAIN_ID", "66");
        }
        command.args(["play", "--fast", "--wait", "0", "--settle", "0", "--localhost-only"]).arg(&file);
        check_cli(&mut tally, &label, &mut command, |o| {
            String::from_utf8_lossy(&o.stderr).contains(&format!("{total} of {total} messages republished"))
        });
    }
    tally.print("play");
    tally.assert_clean("play");
}
