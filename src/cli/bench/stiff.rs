//! `stretch-rig bench stiff`: the acceptance matrix of the adaptive FEM on stiff and extreme
//! cases, each at one accuracy and with no mesh options. Every command must be answered with a
//! stable equilibrium whose estimated error meets the accuracy, or fail with a message that says
//! why, the state kept. Per case: answers, failures (the first message), answers whose estimate
//! meets the accuracy, the jumps against the infinite-cylinder predictor, the plateau against
//! the theory, the plateau's median command against the 1-D wall model on the same cylinder
//! (tension, amplitude, wall length), run time (total, slowest command), the largest mesh and
//! the case's peak RSS.
//! Each case runs in a child process ([`case_process`](super::case_process)): its budget stops
//! it even within a command, and its peak memory is its own.

use std::time::Instant;

use serde::{Deserialize, Serialize};
use stretch_rig::app::launch::RESOLVED_FLAG;
use stretch_rig::numfmt::Short;
use stretch_rig::physics::fem::adapt::{AMPLITUDE_FLOOR, TENSION_FLOOR};
use stretch_rig::physics::fem::rig::FemModel;
use stretch_rig::physics::hysteresis::{Phase, cycle_protocol};
use stretch_rig::physics::model::{RigModel, StepAnswer, TheoryModel};
use stretch_rig::physics::theory::{GradientCoefficient, Theory};
use stretch_rig::physics::wall1d::{ContinuumWall, WallConfig, solve};

use super::case_process::{self, Answer, End, Estimate, Event, Received};
use crate::cli::CliError;

pub struct Settings {
    pub gammas: Vec<f64>,
    pub accuracy: f64,
    /// Commands each way of a cycle.
    pub commands: usize,
    /// Seconds a case may run before it stops (the rest of its commands unanswered, said so).
    pub budget: f64,
    /// Which groups to run: cycles, jumps, extremes, lengths.
    pub groups: Vec<String>,
    /// Only the cases with these keys (empty: all of the groups).
    pub cases: Vec<String>,
}

/// One case, resolved: what its child process is handed (as JSON after `--resolved`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Case {
    /// What `--cases` selects it by.
    key: String,
    name: String,
    gamma: f64,
    length: f64,
    accuracy: f64,
    commands: Vec<f64>,
}

impl Answer {
    fn of(a: &StepAnswer) -> Self {
        Self {
            separated: a.phase == Phase::Separated,
            tension: a.tension,
            amplitude: a.amplitude,
            estimate: a.error_estimate.map(|e| Estimate { tension: e.tension, amplitude: e.amplitude }),
            wall_length: None,
        }
    }
}

/// The child's side of a case: its commands in order, one [`Event`] line each on stdout.
pub fn run_child(json: &str) -> Result<(), CliError> {
    let case: Case = serde_json::from_str(json)
        .map_err(|e| CliError::Usage(format!("{RESOLVED_FLAG}: not a bench case: {e}")))?;
    let mut model = FemModel::adaptive(case.gamma, case.length, case.accuracy)
        .map_err(|e| CliError::solve_in(case.name.clone(), e))?;
    let mut out = std::io::stdout().lock();
    case_process::emit(&mut out, &Event::Started { peak_rss: super::peak_rss() })?;
    for &stretch in &case.commands {
        let t0 = Instant::now();
        let answer = model
            .step(stretch)
            .map(|a| {
                let wall_length =
                    if a.phase == Phase::Separated { model.cylinder().wall_length() } else { None };
                Answer { wall_length, ..Answer::of(&a) }
            })
            .map_err(|e| e.to_string());
        let seconds = t0.elapsed().as_secs_f64();
        case_process::emit(
            &mut out,
            &Event::Command { stretch, seconds, peak_rss: super::peak_rss(), answer },
        )?;
    }
    let largest = model.adaptive_mesh().map_or((0, 0), |m| m.largest);
    case_process::emit(&mut out, &Event::Done { largest, peak_rss: super::peak_rss() })
}

/// Where each way of a cycle enters and leaves the separated branch: `[first, last]` separated
/// answer on the way up (the homogeneous cylinder's separation, the bead's loss at the string
/// end) and on the way down (the string's separation, the bead's loss at the bead end).
fn jumps(answers: &[Received], turn: usize) -> [Option<f64>; 4] {
    let separated = |a: &&Received| a.answer.as_ref().is_ok_and(|a| a.separated);
    let (up, down) = answers.split_at(turn.min(answers.len()));
    let stretch = |a: &Received| a.stretch;
    [
        up.iter().find(separated).map(stretch),
        up.iter().rev().find(separated).map(stretch),
        down.iter().find(separated).map(stretch),
        down.iter().rev().find(separated).map(stretch),
    ]
}

pub fn run(settings: &Settings) -> Result<(), CliError> {
    let accuracy = settings.accuracy;
    // The user's input is checked before any case runs.
    super::check_accuracy("--accuracy", accuracy)?;
    if settings.commands == 0 {
        return Err(CliError::Usage("--commands must be at least 1".into()));
    }
    super::check_budget(settings.budget)?;
    let cases = select(cases(settings)?, &settings.cases)?;
    let program = std::env::current_exe()?;
    println!(
        "adaptive FEM at accuracy {} (relative; floors {TENSION_FLOOR} pi mu a^2 in T, {AMPLITUDE_FLOOR} a in A), \
         no mesh options; budget {} s per case, each case in a process of its own (its peak RSS)",
        Short(accuracy),
        settings.budget
    );
    println!(
        "{:<10} {:<34} {:>5} {:>5} {:>5} {:>8} {:>17} {:>17} {:>17} {:>17} {:>10} {:>9} {:>8} {:>7} {:>24} {:>8} {:>8} {:>9} {:>9}",
        "key",
        "case",
        "cmds",
        "fail",
        "met",
        "max est",
        "up 1st sep F/thy",
        "up last sep F/thy",
        "dn 1st sep F/thy",
        "dn last sep F/thy",
        "T plat",
        "dT/T*",
        "A/A*",
        "l_wall",
        "vs 1-D dT/dA/dl",
        "time s",
        "max s",
        "mesh",
        "peak MiB"
    );
    for case in &cases {
        let json = serde_json::to_string(case).expect("a case serializes");
        let mut command = std::process::Command::new(&program);
        command.args(["bench", "stiff", RESOLVED_FLAG, &json]);
        let mut watch = case_process::Printed::new(&case.key, case.commands.len());
        let run = case_process::run(command, &case.commands, settings.budget, &mut watch)?;
        // The progress bar is cleared before the row.
        drop(watch);
        print_row(case, &run)?;
    }
    println!(
        "up/dn 1st/last sep: the first and the last separated answer of each way of the cycle, the FEM's and the \
         infinite-cylinder predictor's; T plat: median separated tension inside the plateau; A/A*: largest \
         amplitude there; l_wall, vs 1-D: the median command's wall length and its tension, amplitude and wall \
         length against the 1-D wall model on the same cylinder (FEM / 1-D - 1)"
    );
    Ok(())
}

/// The cases of the selected groups, in the table's order.
fn cases(settings: &Settings) -> Result<Vec<Case>, CliError> {
    let accuracy = settings.accuracy;
    let wants = |g: &str| settings.groups.iter().any(|x| x == g || x == "all");
    let mut cases = Vec::new();
    let cycle = |gamma: f64, n: usize| -> Result<Vec<f64>, CliError> {
        let theory = Theory::new(gamma).map_err(|e| CliError::Usage(e.to_string()))?;
        let top = theory.coexistence().map_or(3.0, |c| 1.2 * c.lambda2);
        let from = theory.lambda_min();
        cycle_protocol(from, top, (top - from) / n as f64).map_err(|e| CliError::Usage(e.to_string()))
    };
    if wants("cycles") {
        for &gamma in &settings.gammas {
            // Near the critical point the walls are long: the cylinder holds at least 12 of them.
            let l_wall = ContinuumWall::new(gamma, GradientCoefficient::NeoHookean).map_or(0.0, |w| w.l_wall);
            let length = 40f64.max(12.0 * l_wall).round();
            cases.push(Case {
                key: format!("gamma{gamma}"),
                name: format!("cycle Gamma {gamma} L {length}"),
                gamma,
                length,
                accuracy,
                commands: cycle(gamma, settings.commands)?,
            });
        }
    }
    if wants("jumps") {
        let co = Theory::new(10.0).ok().and_then(|t| t.coexistence()).expect("Gamma 10 separates");
        let lmin = Theory::new(10.0).map(|t| t.lambda_min()).unwrap_or(0.3);
        for (key, name, commands) in [
            ("jump-up", "jump lambda_min -> lambda2", vec![lmin, co.lambda2]),
            ("jump-down", "jump lambda2 -> lambda1", vec![lmin, co.lambda2, co.lambda1]),
            ("jump-far", "jump 0.3 -> 4", vec![0.3, 4.0]),
        ] {
            cases.push(Case {
                key: key.into(),
                name: format!("{name} (Gamma 10)"),
                gamma: 10.0,
                length: 40.0,
                accuracy,
                commands,
            });
        }
    }
    if wants("extremes") {
        cases.push(Case {
            key: "extremes".into(),
            name: "Gamma 10 to 50 and to 0.05".into(),
            gamma: 10.0,
            length: 40.0,
            accuracy,
            commands: vec![0.3, 1.0, 5.0, 10.0, 20.0, 50.0, 10.0, 1.0, 0.3, 0.1, 0.05, 0.3],
        });
    }
    if wants("lengths") {
        for length in [10.0, 100.0, 400.0] {
            cases.push(Case {
                key: format!("length{length}"),
                name: format!("cycle Gamma 10 L {length}"),
                gamma: 10.0,
                length,
                accuracy,
                commands: cycle(10.0, settings.commands)?,
            });
        }
    }
    Ok(cases)
}

/// The cases named by `--cases` (all when it is empty); an unknown key is a usage error that
/// lists the keys there are.
fn select(cases: Vec<Case>, keys: &[String]) -> Result<Vec<Case>, CliError> {
    if keys.is_empty() {
        return Ok(cases);
    }
    if let Some(unknown) = keys.iter().find(|k| !cases.iter().any(|c| &c.key == *k)) {
        let known: Vec<&str> = cases.iter().map(|c| c.key.as_str()).collect();
        return Err(CliError::Usage(format!(
            "--cases: no case {unknown:?} in the selected --groups and --gammas; there are: {}",
            known.join(", ")
        )));
    }
    Ok(cases.into_iter().filter(|c| keys.contains(&c.key)).collect())
}

/// The FEM's answer on the plateau, `(tension, stretch, amplitude, wall length)`, against the 1-D
/// wall model's state at the same stretch on the same cylinder: the relative differences of
/// tension, amplitude and wall length, `FEM / 1-D - 1` (the 1-D model is the slowly-varying
/// limit: it leaves out the radial shear, which grows as the walls sharpen with Gamma).
fn versus_wall1d(case: &Case, (tension, stretch, amplitude, wall): (f64, f64, f64, Option<f64>)) -> String {
    let mut config = WallConfig::new(case.gamma);
    config.length = Some(case.length);
    config.mean_stretch = Some(stretch);
    let Ok(report) = solve(&config) else { return "1-D failed".into() };
    let Some(w) = report.separated.wall else { return "1-D homogeneous".into() };
    let amplitude_1d = 1.0 / w.lambda_bead.sqrt() - 1.0 / w.lambda_string.sqrt();
    let rel = |fem: f64, one_d: f64| format!("{:+.1e}", fem / one_d - 1.0);
    format!(
        "{}/{}/{}",
        rel(tension, report.separated.tension),
        rel(amplitude, amplitude_1d),
        wall.map_or("-".into(), |l| rel(l, w.l_wall))
    )
}

/// The case's row, from the commands its process answered, and lines under it for a stop by
/// the budget, a failed process and the first failed commands.
fn print_row(case: &Case, run: &case_process::CaseRun) -> Result<(), CliError> {
    let accuracy = case.accuracy;
    let theory = Theory::new(case.gamma).map_err(|e| CliError::Usage(e.to_string()))?;
    let co = theory.coexistence();
    // The infinite-cylinder predictor through the same commands.
    let mut predictor = TheoryModel::new(case.gamma).map_err(|e| CliError::Usage(e.to_string()))?;
    let predicted: Vec<Received> = case
        .commands
        .iter()
        .map(|&s| Received {
            stretch: s,
            seconds: 0.0,
            answer: predictor.step(s).map(|a| Answer::of(&a)).map_err(|e| e.to_string()),
        })
        .collect();
    let turn = case.commands.len().div_ceil(2);
    let fem = jumps(&run.received, turn);
    let thy = jumps(&predicted, turn);
    let mut failures = Vec::new();
    let (mut met, mut worst) = (0, 0.0f64);
    // The plateau's separated answers: (tension, stretch, amplitude, wall length).
    let mut plateau: Vec<(f64, f64, f64, Option<f64>)> = Vec::new();
    let mut amplitude = 0.0f64;
    for received in &run.received {
        match &received.answer {
            Ok(a) => {
                if let Some(e) = a.estimate {
                    let rel = (e.tension / a.tension.abs().max(TENSION_FLOOR))
                        .max(e.amplitude / a.amplitude.abs().max(AMPLITUDE_FLOOR));
                    worst = worst.max(rel);
                    if rel <= accuracy {
                        met += 1;
                    }
                }
                if a.separated
                    && let Some(co) = co
                    && received.stretch > co.lambda1
                    && received.stretch < co.lambda2
                {
                    plateau.push((a.tension, received.stretch, a.amplitude, a.wall_length));
                    amplitude = amplitude.max(a.amplitude);
                }
            }
            Err(e) => failures.push(format!("{}: {e}", Short(received.stretch))),
        }
    }
    plateau.sort_by(|a, b| a.0.total_cmp(&b.0));
    let middle = plateau.get(plateau.len() / 2).copied();
    let median = middle.map(|m| m.0);
    let versus_1d = middle.map_or("-".into(), |m| versus_wall1d(case, m));
    let total: f64 = run.received.iter().map(|a| a.seconds).sum();
    let slowest = run.received.iter().map(|a| a.seconds).fold(0.0, f64::max);
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    println!(
        "{:<10} {:<34} {:>5} {:>5} {:>5} {:>8.1e} {:>17} {:>17} {:>17} {:>17} {:>10} {:>9} {:>8} {:>7} {:>24} {:>8.1} {:>8.2} {:>9} {:>9.1}",
        case.key,
        case.name,
        run.received.len(),
        failures.len(),
        met,
        worst,
        format!("{}/{}", show(fem[0]), show(thy[0])),
        format!("{}/{}", show(fem[1]), show(thy[1])),
        format!("{}/{}", show(fem[2]), show(thy[2])),
        format!("{}/{}", show(fem[3]), show(thy[3])),
        median.map_or("-".into(), |t| format!("{t:.5}")),
        match (median, co) {
            (Some(t), Some(co)) => format!("{:+.1e}", (t - co.tension) / co.tension),
            _ => "-".into(),
        },
        co.filter(|_| amplitude > 0.0).map_or("-".into(), |co| format!("{:.4}", amplitude / co.amplitude)),
        middle.and_then(|m| m.3).map_or("-".into(), |w| format!("{w:.3}")),
        versus_1d,
        total,
        slowest,
        // The largest mesh comes with the process's last line: unknown when it was stopped.
        if run.end == End::Done { format!("{}x{}", run.largest.0, run.largest.1) } else { "-".into() },
        run.peak_rss as f64 / (1024.0 * 1024.0),
    );
    match &run.end {
        End::Done => {}
        End::Stopped { stretch, into } => println!(
            "    stopped by the budget after {} of {} commands, during the command to stretch {} ({into:.1} s into it)",
            run.received.len(),
            case.commands.len(),
            stretch.map_or("?".into(), |s| format!("{s:.4}")),
        ),
        End::Failed(why) => println!(
            "    case failed after {} of {} commands: its process {why}",
            run.received.len(),
            case.commands.len()
        ),
    }
    for f in failures.iter().take(3) {
        println!("    failed at {f}");
    }
    Ok(())
}
