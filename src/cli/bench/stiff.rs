//! `stretch-rig bench stiff`: the acceptance matrix of the adaptive FEM on stiff and extreme
//! cases, each at one accuracy and with no mesh options. Every command must be answered with a
//! stable equilibrium whose estimated error meets the accuracy, or fail with a message that says
//! why, the state kept. Per case: answers, failures (the first message), answers whose estimate
//! meets the accuracy, the jumps against the infinite-cylinder predictor, the plateau against
//! the theory, run time (total, slowest command), the largest mesh and the peak RSS.

use std::time::Instant;

use stretch_rig::numfmt::Short;
use stretch_rig::physics::fem::adapt::{AMPLITUDE_FLOOR, TENSION_FLOOR};
use stretch_rig::physics::fem::rig::FemModel;
use stretch_rig::physics::hysteresis::{Phase, cycle_protocol};
use stretch_rig::physics::model::{RigModel, StepAnswer, TheoryModel};
use stretch_rig::physics::theory::{GradientCoefficient, Theory};
use stretch_rig::physics::wall1d::ContinuumWall;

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
}

struct Case {
    name: String,
    gamma: f64,
    length: f64,
    commands: Vec<f64>,
}

/// What one case did.
struct Outcome {
    answers: Vec<(f64, Result<StepAnswer, String>, f64)>,
    stopped: bool,
    largest: (usize, usize),
}

fn run_case(case: &Case, accuracy: f64, budget: f64) -> Result<Outcome, CliError> {
    let mut model = FemModel::adaptive(case.gamma, case.length, accuracy)
        .map_err(|e| CliError::solve_in(case.name.clone(), e))?;
    let started = Instant::now();
    let mut answers = Vec::with_capacity(case.commands.len());
    let mut stopped = false;
    for &stretch in &case.commands {
        if started.elapsed().as_secs_f64() > budget {
            stopped = true;
            break;
        }
        let t0 = Instant::now();
        let answer = model.step(stretch).map_err(|e| e.to_string());
        answers.push((stretch, answer, t0.elapsed().as_secs_f64()));
    }
    let largest = model.adaptive_mesh().map_or((0, 0), |m| m.largest);
    Ok(Outcome { answers, stopped, largest })
}

/// Stretches of the first separated answer on the way up and of the last one on the way down.
fn jumps(answers: &[(f64, Result<StepAnswer, String>, f64)], turn: usize) -> (Option<f64>, Option<f64>) {
    let separated = |a: &Result<StepAnswer, String>| a.as_ref().is_ok_and(|a| a.phase == Phase::Separated);
    let up = answers[..turn.min(answers.len())].iter().find(|a| separated(&a.1)).map(|a| a.0);
    let down = answers.get(turn..).and_then(|d| d.iter().rev().find(|a| separated(&a.1))).map(|a| a.0);
    (up, down)
}

pub fn run(settings: &Settings) -> Result<(), CliError> {
    let accuracy = settings.accuracy;
    // The user's input is checked before any case runs.
    super::check_accuracy("--accuracy", accuracy)?;
    if settings.commands == 0 {
        return Err(CliError::Usage("--commands must be at least 1".into()));
    }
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
                name: format!("cycle Gamma {gamma} L {length}"),
                gamma,
                length,
                commands: cycle(gamma, settings.commands)?,
            });
        }
    }
    if wants("jumps") {
        let co = Theory::new(10.0).ok().and_then(|t| t.coexistence()).expect("Gamma 10 separates");
        let lmin = Theory::new(10.0).map(|t| t.lambda_min()).unwrap_or(0.3);
        for (name, commands) in [
            ("jump lambda_min -> lambda2", vec![lmin, co.lambda2]),
            ("jump lambda2 -> lambda1", vec![lmin, co.lambda2, co.lambda1]),
            ("jump 0.3 -> 4", vec![0.3, 4.0]),
        ] {
            cases.push(Case { name: format!("{name} (Gamma 10)"), gamma: 10.0, length: 40.0, commands });
        }
    }
    if wants("extremes") {
        cases.push(Case {
            name: "Gamma 10 to 50 and to 0.05".into(),
            gamma: 10.0,
            length: 40.0,
            commands: vec![0.3, 1.0, 5.0, 10.0, 20.0, 50.0, 10.0, 1.0, 0.3, 0.1, 0.05, 0.3],
        });
    }
    if wants("lengths") {
        for length in [10.0, 100.0, 400.0] {
            cases.push(Case {
                name: format!("cycle Gamma 10 L {length}"),
                gamma: 10.0,
                length,
                commands: cycle(10.0, settings.commands)?,
            });
        }
    }
    println!(
        "adaptive FEM at accuracy {} (relative; floors {TENSION_FLOOR} pi mu a^2 in T, {AMPLITUDE_FLOOR} a in A), \
         no mesh options; budget {} s per case",
        Short(accuracy),
        settings.budget
    );
    println!(
        "{:<34} {:>5} {:>5} {:>5} {:>8} {:>17} {:>17} {:>10} {:>9} {:>8} {:>8} {:>8} {:>9}",
        "case",
        "cmds",
        "fail",
        "met",
        "max est",
        "jump up FEM/thy",
        "jump dn FEM/thy",
        "T plat",
        "dT/T*",
        "A/A*",
        "time s",
        "max s",
        "mesh"
    );
    for case in &cases {
        let outcome = run_case(case, accuracy, settings.budget)?;
        let theory = Theory::new(case.gamma).map_err(|e| CliError::Usage(e.to_string()))?;
        let co = theory.coexistence();
        // The infinite-cylinder predictor through the same commands.
        let mut predictor = TheoryModel::new(case.gamma).map_err(|e| CliError::Usage(e.to_string()))?;
        let predicted: Vec<(f64, Result<StepAnswer, String>, f64)> =
            case.commands.iter().map(|&s| (s, predictor.step(s).map_err(|e| e.to_string()), 0.0)).collect();
        let turn = case.commands.len().div_ceil(2);
        let (up, down) = jumps(&outcome.answers, turn);
        let (up_t, down_t) = jumps(&predicted, turn);
        let mut failures = Vec::new();
        let (mut met, mut worst) = (0, 0.0f64);
        let mut plateau = Vec::new();
        let mut amplitude = 0.0f64;
        for (stretch, answer, _) in &outcome.answers {
            match answer {
                Ok(a) => {
                    if let Some(e) = a.error_estimate {
                        let rel = (e.tension / a.tension.abs().max(TENSION_FLOOR))
                            .max(e.amplitude / a.amplitude.abs().max(AMPLITUDE_FLOOR));
                        worst = worst.max(rel);
                        if rel <= accuracy {
                            met += 1;
                        }
                    }
                    if a.phase == Phase::Separated
                        && let Some(co) = co
                        && *stretch > co.lambda1
                        && *stretch < co.lambda2
                    {
                        plateau.push(a.tension);
                        amplitude = amplitude.max(a.amplitude);
                    }
                }
                Err(e) => failures.push(format!("{}: {e}", Short(*stretch))),
            }
        }
        plateau.sort_by(f64::total_cmp);
        let median = plateau.get(plateau.len() / 2).copied();
        let total: f64 = outcome.answers.iter().map(|a| a.2).sum();
        let slowest = outcome.answers.iter().map(|a| a.2).fold(0.0, f64::max);
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
        println!(
            "{:<34} {:>5} {:>5} {:>5} {:>8.1e} {:>17} {:>17} {:>10} {:>9} {:>8} {:>8.1} {:>8.2} {:>9}",
            case.name,
            outcome.answers.len(),
            failures.len(),
            met,
            worst,
            format!("{}/{}", show(up), show(up_t)),
            format!("{}/{}", show(down), show(down_t)),
            median.map_or("-".into(), |t| format!("{t:.5}")),
            match (median, co) {
                (Some(t), Some(co)) => format!("{:+.1e}", (t - co.tension) / co.tension),
                _ => "-".into(),
            },
            co.filter(|_| amplitude > 0.0)
                .map_or("-".into(), |co| format!("{:.4}", amplitude / co.amplitude)),
            total,
            slowest,
            format!("{}x{}", outcome.largest.0, outcome.largest.1),
        );
        if outcome.stopped {
            println!(
                "    stopped by the budget after {} of {} commands",
                outcome.answers.len(),
                case.commands.len()
            );
        }
        for f in failures.iter().take(3) {
            println!("    failed at {f}");
        }
    }
    println!("peak RSS {:.1} MiB", super::peak_rss() as f64 / (1024.0 * 1024.0));
    Ok(())
}
