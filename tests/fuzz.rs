//! Seeded fuzzing of the inputs a user or a peer controls (issue 14), outside the bags:
//!
//! * command values through the solver core in this process (subnormals, 1e-300 ... 1e300,
//!   exact jump-ratio boundaries, NaN and infinities, walks down and up): every answer that is
//!   not `PHASE_ERROR` is finite, a refused command leaves the cylinder (model and theory
//!   reference) as it was, and the solver never jams (a good command after any sequence is
//!   answered);
//! * scene files through `run --dry-run` and `report` (the command line): exit status 0, 1 or 2
//!   only (never a panic's 101 or an abort's 134), and a refused scene names its line.
//!
//! A bounded number of cases by default (seconds); `STRETCH_RIG_FUZZ_CASES=N` runs N command
//! sequences and N/5 scenes (a long run on demand), `STRETCH_RIG_FUZZ_SEED` another seed, and
//! `STRETCH_RIG_FUZZ_BIN` another build of the command line (e.g. an older one, to count its
//! panics). Each test prints how many cases ran and how many failed.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::Command;

use stretch_rig::physics::material::{Hyperelastic, Material};
use stretch_rig::physics::model::{RigModel, TheoryModel};
use stretch_rig::physics::theory::{
    GradientCoefficient, STRETCH_MAX, STRETCH_MIN, Theory, zero_tension_stretch,
};
use stretch_rig::physics::wall1d::Wall1dModel;
use stretch_rig::rig::core::{DEFAULT_MAX_JUMP_RATIO, SolverCore};
use stretch_rig::ros::msgs::{RigState, StretchCommand};

/// Command sequences per run in CI.
const DEFAULT_COMMAND_CASES: usize = 400;
/// Of which this one in N runs on the 1-D wall model (Newton, a profile) instead of the theory.
const WALL1D_EVERY: usize = 40;
/// Scene mutations per run in CI (each is one `run --dry-run`; every fourth also a `report`).
const DEFAULT_SCENE_CASES: usize = 40;
const DEFAULT_SEED: u64 = 0x5eed_2026_0014;

fn env_usize(name: &str) -> Option<usize> {
    std::env::var(name).ok().and_then(|v| v.trim().parse().ok())
}

fn seed() -> u64 {
    std::env::var("STRETCH_RIG_FUZZ_SEED").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(DEFAULT_SEED)
}

/// SplitMix64: small, seeded, reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (0 for an empty range).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// Values a hostile peer sends, regardless of the current state.
const HOSTILE: [f64; 24] = [
    5e-324,
    1e-310,
    2.2250738585072014e-308,
    1e-300,
    2.6e-155,
    1e-101,
    STRETCH_MIN,
    1e-100 * (1.0 - f64::EPSILON),
    1e100,
    STRETCH_MAX,
    1e100 * (1.0 + f64::EPSILON),
    1e300,
    f64::MAX,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    0.0,
    -0.0,
    -1.0,
    -1e-300,
    1.0,
    0.3,
    4.5,
    5.0,
];

/// The next stretch of a sequence, from the current one.
fn next_stretch(rng: &mut Rng, current: f64) -> f64 {
    match rng.below(8) {
        0 | 1 => *rng.pick(&HOSTILE),
        // Exact and nearly exact jump-ratio boundaries, both ways.
        2 => {
            current
                * *rng.pick(&[10.0, 0.1, 10.0 * (1.0 + 1e-15), 10.0 * (1.0 + 1e-9), 9.999_999_999])
                * if rng.below(2) == 0 { 1.0 } else { 0.1 }
        }
        3 => current / *rng.pick(&[10.0, 9.0, 10.0 * (1.0 + 1e-15), 10.0 * (1.0 + 1e-9)]),
        // Walks down and up by x9.
        4 => current / 9.0,
        5 => current * 9.0,
        // Log-uniform over the whole positive f64 range.
        6 => 10f64.powf(-323.0 + 631.0 * rng.unit()),
        // An ordinary step.
        _ => current * (0.8 + 0.4 * rng.unit()),
    }
}

#[derive(Default)]
struct Tally {
    cases: usize,
    commands: usize,
    refused: usize,
    panics: usize,
    violations: Vec<String>,
}

fn state_of(core: &SolverCore) -> Option<(f64, f64)> {
    Some((core.model("")?.stretch(), core.reference("")?.stretch()))
}

/// One sequence through a fresh core; violations go into `tally`.
fn command_case(rng: &mut Rng, case: usize, tally: &mut Tally) {
    let wall1d = case % WALL1D_EVERY == WALL1D_EVERY - 1;
    // Every third theory case a Gent (Jm = 20) cylinder: its chains lock at 0.087 and 4.75, and a
    // stretch there or beyond is refused like any other bad command (the state kept).
    let material =
        if !wall1d && case % 3 == 1 { Material::gent(20.0).unwrap() } else { Material::NEO_HOOKEAN };
    let model: Box<dyn RigModel> = if wall1d {
        Box::new(Wall1dModel::new(10.0, 20.0, GradientCoefficient::NeoHookean).unwrap())
    } else {
        Box::new(TheoryModel::with_material(10.0, material).unwrap())
    };
    let rest = if material.is_neo_hookean() {
        zero_tension_stretch(10.0)
    } else {
        Theory::with_material(10.0, material).unwrap().lambda_min()
    };
    let mut core = SolverCore::new(model, DEFAULT_MAX_JUMP_RATIO).unwrap();
    let length = if wall1d { 1 + rng.below(8) } else { 1 + rng.below(60) };
    let mut current = rest;
    let violate = |tally: &mut Tally, what: String| tally.violations.push(format!("case {case}: {what}"));
    for seq in 1..=length as u64 {
        let stretch = next_stretch(rng, current);
        let mut command = StretchCommand::quasi_static(seq, stretch);
        if rng.below(16) == 0 {
            command.has_rate = true;
            command.rate = *rng.pick(&[f64::NAN, f64::INFINITY, -1.0, 0.5]);
        }
        let before = state_of(&core);
        let (state, profile) = core.answer(&command);
        tally.commands += 1;
        let after = state_of(&core);
        if state.seq != seq || state.stretch.to_bits() != stretch.to_bits() && state.is_error() {
            violate(tally, format!("seq/stretch not echoed: {state:?}"));
        }
        if state.is_error() {
            tally.refused += 1;
            let unchanged = match before {
                Some(b) => after == Some(b),
                // The first command opens the session at rest, refused or not.
                None => after.is_none() || after == Some((rest, rest)),
            };
            if !unchanged {
                violate(tally, format!("refused {stretch:e} changed the state {before:?} -> {after:?}"));
            }
            // Short numbers: at most 17 significant digits and two leading zeros in a row.
            let digits = state.error.split(|c: char| !c.is_ascii_digit()).map(str::len).max().unwrap_or(0);
            if state.error.len() > 400 || digits > 19 {
                violate(tally, format!("long message: {}", state.error));
            }
            if profile.is_some() {
                violate(tally, "a refused command has a profile".into());
            }
        } else {
            let values = [
                state.stretch,
                state.tension,
                state.amplitude,
                state.bead_fraction,
                state.solve_time,
                state.residual,
                state.error_vs_theory,
                state.tension_error_estimate,
                state.amplitude_error_estimate,
            ];
            if values.iter().any(|v| !v.is_finite()) {
                violate(tally, format!("non-finite answer to {stretch:e}: {state:?}"));
            }
            if let Some(p) = &profile
                && p.z.iter().chain(&p.radius).chain(&p.stretch).chain(&p.pressure).any(|v| !v.is_finite())
            {
                violate(tally, format!("non-finite profile at {stretch:e}"));
            }
            if state.phase == RigState::PHASE_ERROR || !state.error.is_empty() {
                violate(tally, format!("an answer with an error text: {state:?}"));
            }
            current = stretch;
        }
        if let Some((model, _)) = after {
            current = model;
        }
    }
    // Never jammed: a modest step from wherever the cylinder is, is answered (the theory has no
    // solver that can legitimately fail).
    if !wall1d {
        let up = current * 1.5;
        let fits = up <= STRETCH_MAX && material.uniaxial_range().contains(up);
        let good = if fits { up } else { current / 1.5 };
        let (state, _) = core.answer(&StretchCommand::quasi_static(length as u64 + 1, good));
        tally.commands += 1;
        if state.is_error() {
            violate(tally, format!("jammed at {current:e}: {good:e} refused: {}", state.error));
        }
    }
}

#[test]
fn fuzzed_command_values_never_give_non_finite_answers_change_refused_state_or_jam_the_solver() {
    let cases = env_usize("STRETCH_RIG_FUZZ_CASES").unwrap_or(DEFAULT_COMMAND_CASES);
    let mut rng = Rng(seed());
    let mut tally = Tally::default();
    for case in 0..cases {
        let result = catch_unwind(AssertUnwindSafe(|| command_case(&mut rng, case, &mut tally)));
        tally.cases += 1;
        if result.is_err() {
            tally.panics += 1;
        }
    }
    println!(
        "command fuzz (seed {:#x}): {} cases, {} commands ({} refused), {} panics, {} violations",
        seed(),
        tally.cases,
        tally.commands,
        tally.refused,
        tally.panics,
        tally.violations.len()
    );
    assert_eq!(tally.panics, 0);
    assert!(tally.violations.is_empty(), "{:#?}", &tally.violations[..tally.violations.len().min(20)]);
}

// ---------------------------------------------------------------------------------------------
// Scene files through the command line.

fn bin() -> PathBuf {
    std::env::var_os("STRETCH_RIG_FUZZ_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_stretch-rig")))
}

/// The base scenes the mutations start from: small, theory (neo-Hookean and Gent) and 1-D wall
/// model (the report runs them in-process).
const BASE_SCENES: [&str; 3] = [BASE_SCENE, WALL1D_SCENE, GENT_SCENE];

const GENT_SCENE: &str = r#"[cylinder]
gamma = 10.0

[material]
law = "gent"
jm = 20.0

[model]
kind = "theory"

[protocol]
spec = "cycle:min:3:0.25"

[outputs]
record = false
"#;

const WALL1D_SCENE: &str = r#"[cylinder]
gamma = 10.0
length = 20.0

[model]
kind = "wall1d"

[protocol]
spec = "ramp:0.5:1.5:0.25"

[outputs]
record = false

[ros]
settle_s = 0.5
"#;

const BASE_SCENE: &str = r#"[scene]
name = "fuzz"
description = "fuzzed"

[cylinder]
gamma = 10.0
length = 40.0

[model]
kind = "theory"
max_jump_ratio = 10.0

[protocol]
segments = [{ kind = "ramp", from = "min", to = 2.0, step = 0.25 }, { kind = "hold", count = 2 }, { kind = "steps", stretches = [1.5, 1.0] }]

[outputs]
record = false

[ros]
domain_id = 0
settle_s = 1.0
discovery_timeout_s = 15.0
answer_timeout_s = 10.0
localhost_only = true
"#;

/// Values a mutation puts in place of a number (or anywhere).
const SCENE_VALUES: [&str; 24] = [
    "0",
    "-1",
    "1e-300",
    "1e300",
    "5e-324",
    "nan",
    "inf",
    "-inf",
    "1e20",
    "-0.0",
    "0.5",
    "3",
    "1e100",
    "1.7976931348623157e308",
    "18446744073709551616",
    "-9223372036854775808",
    "\"x\"",
    "\"min\"",
    "true",
    "[]",
    "{}",
    "1e-100",
    "2",
    "99999999999",
];

/// One mutation of the base scene: a number replaced, a line dropped or duplicated, bytes
/// flipped, or the text cut.
fn mutate(rng: &mut Rng) -> String {
    let mut text = (*rng.pick(&BASE_SCENES)).to_owned();
    for _ in 0..1 + rng.below(3) {
        text = match rng.below(6) {
            0..=2 => {
                // Replace one numeric literal.
                let spans: Vec<(usize, usize)> = numeric_spans(&text);
                if spans.is_empty() {
                    text
                } else {
                    let (start, end) = *rng.pick(&spans);
                    format!("{}{}{}", &text[..start], rng.pick(&SCENE_VALUES), &text[end..])
                }
            }
            _ if text.is_empty() => text,
            3 => {
                let mut lines: Vec<&str> = text.lines().collect();
                let i = rng.below(lines.len());
                if rng.below(2) == 0 {
                    lines.remove(i);
                } else {
                    lines.insert(i, lines[i]);
                }
                lines.join("\n") + "\n"
            }
            4 => {
                let mut bytes = text.into_bytes();
                let i = rng.below(bytes.len());
                bytes[i] ^= 1 << rng.below(8);
                String::from_utf8_lossy(&bytes).into_owned()
            }
            _ => {
                let cut = rng.below(text.len());
                let cut = (0..=cut).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
                text[..cut].to_owned()
            }
        };
    }
    text
}

/// Byte ranges of the numeric literals of a TOML text (a digit run with its sign, point and
/// exponent).
fn numeric_spans(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let starts = bytes[i].is_ascii_digit()
            && (i == 0 || !(bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_'));
        if starts {
            let start = if i > 0 && bytes[i - 1] == b'-' { i - 1 } else { i };
            let mut end = i;
            while end < bytes.len() && (bytes[end].is_ascii_alphanumeric() || b".+-".contains(&bytes[end])) {
                end += 1;
            }
            spans.push((start, end));
            i = end;
        } else {
            i += 1;
        }
    }
    spans
}

struct Outcome {
    code: Option<i32>,
    stderr: String,
}

fn run_cli(dir: &Path, args: &[&str]) -> Outcome {
    let output = Command::new(bin())
        .args(args)
        .current_dir(dir)
        .env("ROS_DOMAIN_ID", "0")
        .output()
        .expect("cannot run the stretch-rig binary");
    Outcome { code: output.status.code(), stderr: String::from_utf8_lossy(&output.stderr).into_owned() }
}

#[test]
fn fuzzed_scenes_exit_0_1_or_2_and_name_their_line() {
    let cases = env_usize("STRETCH_RIG_FUZZ_CASES").map_or(DEFAULT_SCENE_CASES, |n| (n / 5).max(1));
    let temp = tempfile::tempdir().unwrap();
    let mut rng = Rng(seed() ^ 0x5ce7e);
    let (mut runs, mut panics, mut refused) = (0, 0, 0);
    let mut problems = Vec::new();
    for case in 0..cases {
        let text = mutate(&mut rng);
        let dir = temp.path().join(format!("case{case}"));
        std::fs::create_dir(&dir).unwrap();
        let scene = dir.join("scene.toml");
        std::fs::write(&scene, &text).unwrap();
        let scene = scene.to_str().unwrap().to_owned();
        let mut commands = vec![vec!["run", "--dry-run", scene.as_str()]];
        if case % 4 == 0 {
            commands.push(vec!["report", scene.as_str(), "--out", "report"]);
        }
        for args in commands {
            let outcome = run_cli(&dir, &args);
            runs += 1;
            let crashed = !matches!(outcome.code, Some(0..=2)) || outcome.stderr.contains("panicked");
            if crashed {
                panics += 1;
                problems.push(format!(
                    "case {case} {:?}: exit {:?}\n{}\n--- scene:\n{text}",
                    args[0], outcome.code, outcome.stderr
                ));
            } else if args[0] == "report" && outcome.code == Some(0) {
                // A clean report holds no NaN passed off as a result.
                let md = std::fs::read_to_string(dir.join("report/report.md")).unwrap_or_default();
                if md.contains("NaN") || md.is_empty() {
                    problems.push(format!(
                        "case {case}: report exit 0 with NaN or no report.md\n--- scene:\n{text}"
                    ));
                }
            } else if outcome.code == Some(2) {
                refused += 1;
                // A refused scene says which file and (for the file's own values) which line.
                let names_it = outcome.stderr.contains("scene.toml")
                    && (outcome.stderr.contains("line ") || outcome.stderr.contains("cannot read scene"));
                if !names_it {
                    problems.push(format!(
                        "case {case} {:?}: exit 2 without file and line: {}",
                        args[0], outcome.stderr
                    ));
                }
            }
        }
    }
    println!(
        "scene fuzz (seed {:#x}, {}): {cases} scenes, {runs} runs ({refused} refused with exit 2), {panics} crashes, {} problems",
        seed(),
        bin().display(),
        problems.len()
    );
    assert!(problems.is_empty(), "{}", problems[..problems.len().min(5)].join("\n\n"));
}
