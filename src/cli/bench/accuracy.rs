//! `stretch-rig bench accuracy`: what each digit costs. The same stretch cycle on fixed meshes and
//! on the adaptive mesh at a ladder of accuracies; every answer's true error (against a reference
//! cycle on the adaptive mesh at a much finer accuracy), its estimate and their ratio (the
//! effectivity); the theory and the 1-D wall model as points; a table and a log-log figure.

use std::path::{Path, PathBuf};
use std::time::Instant;

use stretch_rig::app::csv::write_record;
use stretch_rig::numfmt::Short;
use stretch_rig::physics::fem::FemConfig;
use stretch_rig::physics::fem::rig::FemModel;
use stretch_rig::physics::model::{RigModel, StepAnswer, TheoryModel};
use stretch_rig::physics::theory::{GradientCoefficient, Theory};
use stretch_rig::physics::wall1d::Wall1dModel;
use stretch_rig::plot::{Legend, PALETTE, Panel, Series, Stroke, render_png};

use crate::cli::CliError;

pub struct Settings {
    pub gamma: f64,
    pub length: f64,
    pub accuracies: Vec<f64>,
    pub meshes: Vec<(usize, usize)>,
    pub reference: f64,
    pub from: f64,
    pub to: f64,
    pub step: f64,
    /// Seconds each cycle may run; checked between commands.
    pub budget: f64,
    pub plot: PathBuf,
    /// Where to write every command of every model with its true error (none: not written).
    pub csv: Option<PathBuf>,
}

// The floors of the relative errors are the adaptive mesh's own.
use stretch_rig::physics::fem::adapt::{AMPLITUDE_FLOOR, TENSION_FLOOR};

/// One model's cycle: answers (or the error message) and the time of each command.
struct Cycle {
    answers: Vec<Result<StepAnswer, String>>,
    millis: Vec<f64>,
    /// Largest mesh the adaptive solver used (`radial x axial`), when there is one.
    largest_mesh: Option<(usize, usize)>,
    peak_rss: u64,
}

impl Cycle {
    fn seconds(&self) -> f64 {
        self.millis.iter().sum::<f64>() / 1e3
    }
}

/// Commands slower than this are named on stderr as they finish, so a long bench shows where its
/// time goes before the table is printed.
const SLOW_COMMAND_SECONDS: f64 = 2.0;

/// Runs `commands` on `model`, with progress on stderr (slow commands, the first failure, the
/// cycle's total). Once the cycle has run `budget` seconds the commands left are failures that
/// say so; a command in progress runs to its end, and the first command always runs.
fn run_cycle<M: RigModel>(label: &str, mut model: M, commands: &[f64], budget: f64) -> (Cycle, M) {
    let mut answers = Vec::with_capacity(commands.len());
    let mut millis = Vec::with_capacity(commands.len());
    let start = Instant::now();
    for (k, &stretch) in commands.iter().enumerate() {
        if k > 0 && start.elapsed().as_secs_f64() > budget {
            let message = format!(
                "not run: the cycle's budget of {budget} s (--budget) was spent after {k} of {} commands",
                commands.len()
            );
            answers.resize(commands.len(), Err(message));
            millis.resize(commands.len(), 0.0);
            break;
        }
        let t0 = Instant::now();
        let answer = model.step(stretch).map_err(|e| e.to_string());
        let seconds = t0.elapsed().as_secs_f64();
        if seconds > SLOW_COMMAND_SECONDS {
            eprintln!("{label}: command {k} (stretch {stretch:.4}) took {seconds:.1} s");
        }
        if let Err(message) = &answer
            && answers.iter().all(Result::is_ok)
        {
            eprintln!("{label}: first failure, command {k} (stretch {stretch:.4}): {message}");
        }
        millis.push(seconds * 1e3);
        answers.push(answer);
    }
    let failures = answers.iter().filter(|a| a.is_err()).count();
    eprintln!(
        "{label}: {} commands in {:.1} s, {failures} failed",
        commands.len(),
        start.elapsed().as_secs_f64()
    );
    (Cycle { answers, millis, largest_mesh: None, peak_rss: super::peak_rss() }, model)
}

/// [`run_cycle`] of the FEM, with the largest mesh the adaptive solver used.
fn run_fem(label: &str, model: FemModel, commands: &[f64], budget: f64) -> Cycle {
    let (mut cycle, model) = run_cycle(label, model, commands, budget);
    cycle.largest_mesh = model.adaptive_mesh().map(|m| m.largest);
    cycle
}

/// Errors of one cycle against the reference.
#[derive(Default)]
struct Errors {
    /// Worst relative true error of T and of A over the commands both answered in the same phase.
    tension: f64,
    amplitude: f64,
    /// Worst relative estimated error (FEM only).
    estimated: f64,
    /// Effectivities est/true of T and A where the true error is well above the reference's own.
    effectivity: Vec<f64>,
    /// The answers whose effectivity lies outside [`EFFECTIVITY_RANGE`]: (command, quantity,
    /// answer, estimate, true error), so a user sees where the estimate cannot be trusted.
    outliers: Vec<(usize, &'static str, f64, f64, f64)>,
    phase_mismatches: usize,
    failures: usize,
    first_failure: Option<String>,
}

/// The effectivities the issue asks of an estimate that is used (estimate / true error).
const EFFECTIVITY_RANGE: (f64, f64) = (0.5, 5.0);

fn compare(cycle: &Cycle, reference: &Cycle) -> Errors {
    let mut e = Errors::default();
    for (k, (a, r)) in cycle.answers.iter().zip(&reference.answers).enumerate() {
        let (a, r) = match (a, r) {
            (Ok(a), Ok(r)) => (a, r),
            (Err(message), _) => {
                e.failures += 1;
                e.first_failure.get_or_insert_with(|| message.clone());
                continue;
            }
            (Ok(_), Err(_)) => continue,
        };
        if a.phase != r.phase {
            e.phase_mismatches += 1;
            continue;
        }
        let t_scale = r.tension.abs().max(TENSION_FLOOR);
        let a_scale = r.amplitude.abs().max(AMPLITUDE_FLOOR);
        let (dt, da) = ((a.tension - r.tension).abs(), (a.amplitude - r.amplitude).abs());
        e.tension = e.tension.max(dt / t_scale);
        e.amplitude = e.amplitude.max(da / a_scale);
        // A model without discretisation (the theory: estimate exactly 0) differs from the FEM by
        // modelling, not by error: no effectivity for it.
        let discretised = a.error_estimate.filter(|e| e.tension > 0.0 || e.amplitude > 0.0);
        if let (Some(est), Some(rest)) = (discretised, r.error_estimate) {
            e.estimated = e.estimated.max((est.tension / t_scale).max(est.amplitude / a_scale));
            // Trust the true error only well above the reference's own error and rounding.
            for (quantity, value, estimate, truth, floor) in [
                ("T", a.tension, est.tension, dt, 10.0 * rest.tension + 1e-11 * t_scale),
                ("A", a.amplitude, est.amplitude, da, 10.0 * rest.amplitude + 1e-11 * a_scale),
            ] {
                if truth > floor {
                    let effectivity = estimate / truth;
                    e.effectivity.push(effectivity);
                    if !(EFFECTIVITY_RANGE.0..=EFFECTIVITY_RANGE.1).contains(&effectivity) {
                        e.outliers.push((k, quantity, value, estimate, truth));
                    }
                }
            }
        }
    }
    e
}

/// The signed true error of `quantity` ("T" or "A") at command `k`, where both answered in the
/// same phase.
fn signed_error(cycle: &Cycle, reference: &Cycle, k: usize, quantity: &str) -> Option<f64> {
    match (cycle.answers.get(k)?, reference.answers.get(k)?) {
        (Ok(a), Ok(r)) if a.phase == r.phase => {
            Some(if quantity == "T" { a.tension - r.tension } else { a.amplitude - r.amplitude })
        }
        _ => None,
    }
}

/// Where the true error changes sign between neighbouring commands it passes through zero, and an
/// estimate (which measures the error's size on that mesh, not its phase) overestimates it there
/// by any factor: the signed errors at `k - 1`, `k`, `k + 1` when they do not share one sign.
fn sign_change(cycle: &Cycle, reference: &Cycle, k: usize, quantity: &str) -> Option<[f64; 3]> {
    let at = |j: usize| signed_error(cycle, reference, j, quantity);
    let errors = [at(k.checked_sub(1)?)?, at(k)?, at(k + 1)?];
    (errors.iter().any(|&e| e > 0.0) && errors.iter().any(|&e| e < 0.0)).then_some(errors)
}

pub fn run(settings: &Settings) -> Result<(), CliError> {
    let &Settings { gamma, length, reference, step, budget, .. } = settings;
    let usage = |m: String| CliError::Usage(m);
    // The user's input is checked before the first (long) cycle runs.
    super::check_accuracy("--reference", reference)?;
    super::check_budget(budget)?;
    for &accuracy in &settings.accuracies {
        super::check_accuracy("--accuracies", accuracy)?;
    }
    if let Some(path) = &settings.csv {
        check_writable(path)?;
    }
    check_writable(&settings.plot)?;
    let theory = Theory::new(gamma).map_err(|e| usage(e.to_string()))?;
    let co = theory.coexistence().ok_or_else(|| usage(format!("Gamma {gamma} has no phase separation")))?;
    let from = if settings.from > 0.0 { settings.from } else { theory.lambda_min() };
    let to = if settings.to > 0.0 { settings.to } else { 1.2 * co.lambda2 };
    if !(from.is_finite() && to.is_finite() && from < to && step.is_finite() && step > 0.0) {
        return Err(usage(format!("need 0 < --from < --to and --step > 0, got {from}, {to}, {step}")));
    }
    let count = (((to - from) / step).round() as usize).max(1);
    let up: Vec<f64> = (0..=count).map(|i| from + (to - from) * i as f64 / count as f64).collect();
    let commands: Vec<f64> = up.iter().chain(up.iter().rev().skip(1)).copied().collect();
    println!(
        "error against run time: Gamma {gamma}, L = {length} a, cycle {from:.4} -> {to:.4} -> {from:.4} in {} \
         commands; true errors against the adaptive FEM at accuracy {reference:e}",
        commands.len()
    );
    let fem_error = |e: stretch_rig::physics::fem::FemError| CliError::solve(e);
    let reference_cycle = run_fem(
        "reference",
        FemModel::adaptive(gamma, length, reference).map_err(fem_error)?,
        &commands,
        budget,
    );
    let mut cycles = Vec::new();
    for &(nr, nz) in &settings.meshes {
        let model = FemModel::new(FemConfig::new(gamma, length, nr, nz)).map_err(fem_error)?;
        let label = format!("fixed {nr}x{nz}");
        let cycle = run_fem(&label, model, &commands, budget);
        cycles.push((label, cycle));
    }
    for &accuracy in &settings.accuracies {
        let model = FemModel::adaptive(gamma, length, accuracy).map_err(fem_error)?;
        let label = format!("adaptive {accuracy:e}");
        let cycle = run_fem(&label, model, &commands, budget);
        cycles.push((label, cycle));
    }
    let theory_model = TheoryModel::new(gamma).map_err(|e| usage(e.to_string()))?;
    let (theory_cycle, _) = run_cycle("theory", theory_model, &commands, budget);
    let wall = Wall1dModel::new(gamma, length, GradientCoefficient::NeoHookean).map_err(CliError::solve)?;
    let (wall_cycle, _) = run_cycle("wall1d", wall, &commands, budget);
    println!(
        "{:<18} {:>9} {:>10} {:>11} {:>11} {:>11} {:>22} {:>6} {:>6}",
        "model",
        "cycle[s]",
        "max ms",
        "true dT/T",
        "true dA/A",
        "est. max",
        "effectivity min/med/max",
        "phase",
        "fail"
    );
    let mut points: Vec<(String, f64, f64)> = Vec::new();
    let mut rows = vec![("reference".to_string(), &reference_cycle)];
    rows.extend(cycles.iter().map(|(l, c)| (l.clone(), c)));
    rows.push(("theory (L = inf)".into(), &theory_cycle));
    rows.push(("wall1d".into(), &wall_cycle));
    for (label, cycle) in &rows {
        let e = compare(cycle, &reference_cycle);
        let mut eff = e.effectivity.clone();
        eff.sort_by(f64::total_cmp);
        let eff_text = if eff.is_empty() {
            "-".to_string()
        } else {
            format!("{:.2}/{:.2}/{:.2}", eff[0], eff[eff.len() / 2], eff[eff.len() - 1])
        };
        let max_ms = cycle.millis.iter().copied().fold(0.0, f64::max);
        println!(
            "{:<18} {:>9.3} {:>10.1} {:>11.2e} {:>11.2e} {:>11.2e} {:>22} {:>6} {:>6}",
            label,
            cycle.seconds(),
            max_ms,
            e.tension,
            e.amplitude,
            e.estimated,
            eff_text,
            e.phase_mismatches,
            e.failures
        );
        if let Some(message) = &e.first_failure {
            println!("{:<18} first failure: {message}", "");
        }
        for &(k, quantity, value, estimate, truth) in &e.outliers {
            let why = match sign_change(cycle, &reference_cycle, k, quantity) {
                Some([before, here, after]) => format!(
                    "; the true error changes sign here ({before:+.1e}, {here:+.1e}, {after:+.1e} at commands {}, {k}, {})",
                    k - 1,
                    k + 1
                ),
                None => String::new(),
            };
            println!(
                "{:<18} effectivity {:.2} outside [{}, {}]: command {k} (stretch {}), {quantity} = {value:.9}, estimate {estimate:.2e}, true error {truth:.2e}{why}",
                "",
                estimate / truth,
                EFFECTIVITY_RANGE.0,
                EFFECTIVITY_RANGE.1,
                commands[k],
            );
        }
        if let Some((nr, nz)) = cycle.largest_mesh {
            println!("{:<18} largest mesh {nr}x{nz}, peak RSS {:.1} MB", "", cycle.peak_rss as f64 / 1e6);
        }
        if label != "reference" && e.failures == 0 {
            points.push((label.clone(), cycle.seconds().max(1e-6), e.tension.max(e.amplitude).max(1e-16)));
        }
    }
    println!(
        "true dT/T, dA/A: worst over the commands answered in the reference's phase, relative to max(|T|, 1 pi mu a^2) \
         and max(A, 0.01 a); phase: commands answered in another phase than the reference (hysteresis points a \
         command apart); effectivity: estimate / true error where the true error exceeds 10x the reference's estimate"
    );
    let accuracies = match settings.accuracies.as_slice() {
        [] => "none".to_string(),
        [one] => Short(*one).to_string(),
        [first, .., last] => format!("{} ... {}", Short(*first), Short(*last)),
    };
    if let Some(path) = &settings.csv {
        write_csv(path, &commands, &rows, &reference_cycle)?;
        println!("per-command table: {}", path.display());
    }
    if points.is_empty() {
        println!("no figure: every cycle had a failure (a cycle with one is left out of it)");
    } else {
        plot(&settings.plot, gamma, length, &accuracies, &points)?;
        println!("figure: {}", settings.plot.display());
    }
    Ok(())
}

/// Checks that `path` can be written before the cycles run, so that a bad path fails in a second
/// and not after an hour of cycles: its folder is made and the file opened for writing. An
/// existing file is not truncated (it stays until the new one is written); a new one is removed
/// again at once, so an interrupted run leaves no empty file behind.
fn check_writable(path: &Path) -> Result<(), CliError> {
    let unwritable = |source| CliError::OutputPath { path: path.to_owned(), source };
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(unwritable)?;
    }
    let existed = path.exists();
    std::fs::OpenOptions::new().write(true).create(true).truncate(false).open(path).map_err(unwritable)?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// One record per command of each model: the answer, its estimate and its true error against
/// the reference (empty fields where a side failed or has no estimate), so each effectivity of
/// the table can be traced to its command.
fn write_csv(
    path: &Path,
    commands: &[f64],
    rows: &[(String, &Cycle)],
    reference: &Cycle,
) -> Result<(), CliError> {
    const HEADER: [&str; 13] = [
        "model",
        "command",
        "stretch",
        "phase",
        "tension",
        "amplitude",
        "estimate_tension",
        "estimate_amplitude",
        "true_error_tension",
        "true_error_amplitude",
        "reference_phase",
        "ms",
        "error",
    ];
    let mut out = Vec::new();
    write_record(&mut out, HEADER.iter())?;
    let number = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
    for (label, cycle) in rows {
        for (k, (answer, truth)) in cycle.answers.iter().zip(&reference.answers).enumerate() {
            let mut fields = vec![label.clone(), k.to_string(), commands[k].to_string()];
            match answer {
                Ok(a) => {
                    let truth = truth.as_ref().ok();
                    let est = a.error_estimate;
                    fields.extend([
                        format!("{:?}", a.phase),
                        format!("{:e}", a.tension),
                        format!("{:e}", a.amplitude),
                        number(est.map(|e| e.tension)),
                        number(est.map(|e| e.amplitude)),
                        number(truth.map(|r| (a.tension - r.tension).abs())),
                        number(truth.map(|r| (a.amplitude - r.amplitude).abs())),
                        truth.map_or(String::new(), |r| format!("{:?}", r.phase)),
                        format!("{:.3}", cycle.millis[k]),
                        String::new(),
                    ]);
                }
                Err(message) => {
                    fields.extend(std::iter::repeat_n(String::new(), 8));
                    fields.extend([format!("{:.3}", cycle.millis[k]), message.clone()]);
                }
            }
            write_record(&mut out, fields.iter())?;
        }
    }
    std::fs::write(path, out).map_err(|source| CliError::OutputPath { path: path.to_owned(), source })
}

fn plot(
    path: &Path,
    gamma: f64,
    length: f64,
    accuracies: &str,
    points: &[(String, f64, f64)],
) -> Result<(), CliError> {
    let (t_lo, t_hi) = points.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
    let (e_lo, e_hi) = points.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), p| (lo.min(p.2), hi.max(p.2)));
    let mut series = Vec::new();
    let fixed: Vec<(f64, f64)> =
        points.iter().filter(|p| p.0.starts_with("fixed")).map(|p| (p.1, p.2)).collect();
    let adaptive: Vec<(f64, f64)> =
        points.iter().filter(|p| p.0.starts_with("adaptive")).map(|p| (p.1, p.2)).collect();
    series.push(Series::new("FEM, fixed uniform meshes", fixed.clone(), PALETTE[0], Stroke::Solid));
    series.push(Series::new("", fixed, PALETTE[0], Stroke::Markers));
    series.push(Series::new(
        format!("FEM, adaptive (accuracy {})", accuracies),
        adaptive.clone(),
        PALETTE[1],
        Stroke::Solid,
    ));
    series.push(Series::new("", adaptive, PALETTE[1], Stroke::Markers));
    for (i, name) in ["theory", "wall1d"].iter().enumerate() {
        let p: Vec<(f64, f64)> =
            points.iter().filter(|p| p.0.starts_with(name)).map(|p| (p.1, p.2)).collect();
        series.push(Series::new(
            format!("{name} (vs the FEM reference)"),
            p,
            PALETTE[2 + i],
            Stroke::Markers,
        ));
    }
    let panel = Panel {
        title: format!("Gamma {gamma}, L = {length} a: worst true error per cycle against cycle time"),
        x_label: "cycle time [s]".into(),
        y_label: "worst relative error of T and A".into(),
        x_range: (t_lo / 2.0, t_hi * 2.0),
        y_range: (e_lo / 3.0, e_hi * 3.0),
        log_x: true,
        log_y: true,
        series,
        legend: Legend::UpperMiddle,
    };
    Ok(render_png(path, &[panel], 1, (1400, 900))?)
}
