//! Reports: a run's answers against the infinite-cylinder theory fed the same protocol — PNG
//! figures (tension and amplitude against stretch, the theory's loop beside the model's points;
//! for a run with load-controlled commands the two loops of [`load`]) and a markdown table of the errors against solve time, per command and summarised.
//!
//! The answers ([`RunRecord`]) come from a recorded bag, from a live run, or from the models run
//! in this process without ROS (the solver node's own command handling,
//! [`SolverCore`](crate::rig::core::SolverCore), so the numbers are the ones a node would
//! publish, minus the transport); [`crate::app::report`] gathers them. This module depends on
//! [`crate::rig`] and the physics only.

pub mod fig1;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::numfmt::Short;
use crate::physics::hysteresis::Phase;
use crate::physics::material::Material;
use crate::physics::model::{ModelError, RigModel, StepAnswer, TheoryModel};
use crate::physics::theory::{GradientCoefficient, Theory, TheoryError};
use crate::plot::{Legend, PALETTE, Panel, PlotError, Series, Stroke, render_png};
use crate::rig::messages::RigState;
use crate::rig::protocol::Command;

pub mod load;
use crate::viz::VizError;

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The run's Gamma is not one the theory takes.
    #[error(transparent)]
    Gamma(#[from] TheoryError),
    /// The theory refuses a command of the run.
    #[error("seq {seq}: {source}")]
    Stretch { seq: u64, source: ModelError },
    /// Fig. 1's FEM cylinder at `gamma` failed.
    #[error("fig1: Gamma = {gamma}: {source}")]
    Fig1 { gamma: f64, source: Box<dyn std::error::Error + Send + Sync> },
    /// Fig. 1's gallery (.rrd) could not be written.
    #[error("{}", match .0 { VizError::Sink(m) | VizError::Node(m) => m.clone(), other => other.to_string() })]
    Gallery(VizError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: std::io::Error },
}

/// Paper figures the report draws from the theory and the wall model beside the run's own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PaperFigure {
    /// Fig. 1: FEM equilibrium shapes across Gamma, coloured by pressure (PNG, and an .rrd in a
    /// build with the feature `rerun`).
    Fig1,
    /// Fig. 2a-c (energy and tension at several Gamma) and Fig. 3a-b (amplitude vs Gamma).
    Fig2,
    Fig3,
    /// Fig. 4b-c: wall profiles and l_wall against Gamma (the 1-D wall model).
    Fig4,
}

impl PaperFigure {
    pub fn name(self) -> &'static str {
        match self {
            Self::Fig1 => "fig1",
            Self::Fig2 => "fig2",
            Self::Fig3 => "fig3",
            Self::Fig4 => "fig4",
        }
    }
}

/// The answers of one run and where they came from.
#[derive(Debug, Clone)]
pub struct RunRecord {
    pub scene: String,
    /// How the answers were obtained (a bag, a ROS run, an in-process run).
    pub source: String,
    pub gamma: f64,
    /// The cylinder's law (the theory beside the run is this law's).
    pub material: Material,
    /// The fidelity (`theory`, `wall1d`, `fem`).
    pub model: String,
    /// The model's description (mesh, length), when known.
    pub model_detail: Option<String>,
    /// One state per command, in command order (rejections included).
    pub states: Vec<RigState>,
    /// What each state's command imposed, beside `states` (a bag without the commands: the
    /// answered stretches, see [`RunRecord::stretch_commands`]).
    pub commands: Vec<Command>,
    /// Paper figures to draw beside the run's.
    pub figures: Vec<PaperFigure>,
    /// Wall-clock time of the whole run, when known, in s.
    pub wall_time_s: Option<f64>,
}

impl RunRecord {
    /// The commands of states whose commands are not known: each imposed the stretch it
    /// answered (every run before load control).
    pub fn stretch_commands(states: &[RigState]) -> Vec<Command> {
        states.iter().map(|s| Command::Stretch(s.stretch)).collect()
    }

    /// The states with their commands.
    pub fn answered(&self) -> impl Iterator<Item = (&RigState, Command)> {
        self.states.iter().zip(self.commands.iter().copied())
    }
}

/// One command against the theory.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandRow {
    pub seq: u64,
    /// What the command imposed (the other of stretch and tension is the answer).
    pub control: &'static str,
    pub stretch: f64,
    /// The theory's stretch under the same commands (the imposed one under stretch control).
    pub theory_stretch: f64,
    /// `(lambda - lambda_theory) / lambda_theory`: the error of a load-controlled answer.
    pub stretch_error: f64,
    pub phase: String,
    pub theory_phase: &'static str,
    /// In `pi mu a^2`.
    pub tension: f64,
    pub theory_tension: f64,
    /// `(T - T_theory) / T*` (T* the plateau tension; without phase separation, the largest
    /// theory tension of the run).
    pub tension_error: f64,
    /// In `a`.
    pub amplitude: f64,
    pub theory_amplitude: f64,
    /// `A - A_theory`, in `a`.
    pub amplitude_error: f64,
    /// The model's own estimate of its discretisation error in `tension` (`pi mu a^2`) and in
    /// `amplitude` (`a`); `None` when it gives none.
    pub tension_error_estimate: Option<f64>,
    pub amplitude_error_estimate: Option<f64>,
    /// Time spent on the command, a failed one included.
    pub solve_time_s: f64,
    pub rejected: bool,
    /// Why the command failed (empty when it did not).
    pub error: String,
}

/// The summary rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub commands: usize,
    pub rejected: usize,
    /// Commands where the model and the theory are in different phases (finite cylinders
    /// jump later and drop earlier than the infinite one).
    pub phase_mismatches: usize,
    /// Max |tension error| and max |amplitude error| where both are phase-separated (the
    /// plateau: T against T*, A against the theory's amplitude).
    pub plateau_tension_error: f64,
    pub plateau_amplitude_error: f64,
    /// Median |tension error| on the plateau (the max sits near the finite cylinder's jumps).
    pub plateau_tension_error_median: f64,
    pub plateau_commands: usize,
    /// The same where both are homogeneous (stretch-controlled commands).
    pub homogeneous_tension_error: f64,
    pub homogeneous_commands: usize,
    /// Load-controlled commands, and the max and median |stretch error| over them (the max sits
    /// at a finite cylinder's jumps, which it takes a command away from the theory's).
    pub load_commands: usize,
    pub load_stretch_error: f64,
    pub load_stretch_error_median: f64,
    pub solve_total_s: f64,
    pub solve_median_s: f64,
    pub solve_max_s: f64,
    /// The tension scale of the errors (T*, or the largest theory tension).
    pub tension_scale: f64,
    /// Whether the theory separates at the run's Gamma and law (the scale is then T*).
    pub phase_separates: bool,
}

/// The theory's state after the rest (a free cylinder).
fn rest_state(model: &TheoryModel) -> StepAnswer {
    let stretch = model.stretch();
    StepAnswer {
        stretch,
        tension: 0.0,
        amplitude: 0.0,
        bead_fraction: 1.0,
        phase: Phase::Homogeneous,
        newton_iterations: 0,
        residual: 0.0,
        profile: None,
        error_estimate: None,
    }
}

/// One command to the theory (the solver's own reference model: stretch or load control).
fn theory_step(model: &mut TheoryModel, command: Command) -> Result<StepAnswer, ModelError> {
    match command {
        Command::Stretch(s) => model.step(s),
        Command::Tension(t) => model.step_tension(t),
    }
}

/// Feeds the theory the run's accepted commands, in order (rejected commands leave both
/// untouched), and compares: under stretch control the tension, under load control the stretch.
pub fn compare(record: &RunRecord) -> Result<(Vec<CommandRow>, Summary), ReportError> {
    let theory = Theory::with_material(record.gamma, record.material)?;
    let mut model = TheoryModel::with_material(record.gamma, record.material)
        .map_err(|source| ReportError::Stretch { seq: 0, source })?;
    let mut last = rest_state(&model);
    let mut rows = Vec::with_capacity(record.states.len());
    let mut predictions = Vec::with_capacity(record.states.len());
    for (state, command) in record.answered() {
        let rejected = state.is_error();
        if !rejected {
            // The stretch the cylinder was held at (under load: the tension it carried).
            let imposed = match command {
                Command::Stretch(_) => Command::Stretch(state.stretch),
                Command::Tension(_) => Command::Tension(state.tension),
            };
            last = theory_step(&mut model, imposed)
                .map_err(|source| ReportError::Stretch { seq: state.seq, source })?;
        }
        predictions.push((state, command, last.clone(), rejected));
    }
    let tension_scale = theory.coexistence().map(|c| c.tension).unwrap_or_else(|| {
        predictions.iter().map(|(_, _, p, _)| p.tension.abs()).fold(0.0, f64::max).max(1e-300)
    });
    for (state, command, p, rejected) in predictions {
        rows.push(CommandRow {
            seq: state.seq,
            control: command.control_name(),
            stretch: state.stretch,
            theory_stretch: p.stretch,
            stretch_error: (state.stretch - p.stretch) / p.stretch,
            phase: state.phase_name(),
            theory_phase: p.phase.as_str(),
            tension: state.tension,
            theory_tension: p.tension,
            tension_error: (state.tension - p.tension) / tension_scale,
            amplitude: state.amplitude,
            theory_amplitude: p.amplitude,
            amplitude_error: state.amplitude - p.amplitude,
            tension_error_estimate: estimate(state.tension_error_estimate),
            amplitude_error_estimate: estimate(state.amplitude_error_estimate),
            solve_time_s: state.solve_time,
            rejected,
            error: state.error.clone(),
        });
    }
    let good: Vec<&CommandRow> = rows.iter().filter(|r| !r.rejected).collect();
    let max_abs = |it: &mut dyn Iterator<Item = f64>| it.map(f64::abs).fold(0.0, f64::max);
    let plateau: Vec<&&CommandRow> = good
        .iter()
        .filter(|r| r.phase == "separated" && r.theory_phase == Phase::Separated.as_str())
        .collect();
    let stretch_controlled = |r: &&&CommandRow| r.control == "stretch";
    let homogeneous: Vec<&&CommandRow> = good
        .iter()
        .filter(|r| r.phase == "homogeneous" && r.theory_phase == Phase::Homogeneous.as_str())
        .filter(stretch_controlled)
        .collect();
    let mut load: Vec<f64> =
        good.iter().filter(|r| r.control == "tension").map(|r| r.stretch_error.abs()).collect();
    load.sort_by(f64::total_cmp);
    // Failing costs time too (a FEM command can spend many seconds before it gives up).
    let mut solves: Vec<f64> = rows.iter().map(|r| r.solve_time_s).collect();
    solves.sort_by(f64::total_cmp);
    let summary = Summary {
        commands: rows.len(),
        rejected: rows.len() - good.len(),
        phase_mismatches: good.iter().filter(|r| r.phase != r.theory_phase).count(),
        plateau_tension_error: max_abs(&mut plateau.iter().map(|r| r.tension_error)),
        plateau_amplitude_error: max_abs(&mut plateau.iter().map(|r| r.amplitude_error)),
        plateau_tension_error_median: {
            let mut e: Vec<f64> = plateau.iter().map(|r| r.tension_error.abs()).collect();
            e.sort_by(f64::total_cmp);
            e.get(e.len() / 2).copied().unwrap_or(f64::NAN)
        },
        plateau_commands: plateau.len(),
        homogeneous_tension_error: max_abs(&mut homogeneous.iter().map(|r| r.tension_error)),
        homogeneous_commands: homogeneous.len(),
        load_commands: load.len(),
        load_stretch_error: load.last().copied().unwrap_or(0.0),
        load_stretch_error_median: load.get(load.len() / 2).copied().unwrap_or(f64::NAN),
        solve_total_s: solves.iter().sum(),
        solve_median_s: solves.get(solves.len() / 2).copied().unwrap_or(f64::NAN),
        solve_max_s: solves.last().copied().unwrap_or(f64::NAN),
        tension_scale,
        phase_separates: theory.phase_separates(),
    };
    Ok((rows, summary))
}

/// A `RigState` estimate field as an option ([`RigState::NO_ESTIMATE`] and anything negative or
/// non-finite: none).
fn estimate(value: f64) -> Option<f64> {
    (value.is_finite() && value >= 0.0).then_some(value)
}

/// A duration in s or ms, whichever reads better.
fn seconds(t: f64) -> String {
    if t >= 1.0 { format!("{t:.3} s") } else { format!("{:.3} ms", t * 1e3) }
}

/// The markdown report.
pub fn markdown(record: &RunRecord, rows: &[CommandRow], summary: &Summary) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Report: scene `{}`\n", record.scene);
    let _ = writeln!(md, "* source: {}", record.source);
    let _ = writeln!(
        md,
        "* model: `{}`{}",
        record.model,
        record.model_detail.as_ref().map(|d| format!(" — {d}")).unwrap_or_default()
    );
    let _ = writeln!(
        md,
        "* Gamma = {}{}; reference: the infinite-cylinder theory with its hysteresis predictor, fed the same commands",
        record.gamma,
        if record.material.is_neo_hookean() { String::new() } else { format!(", {} law", record.material) }
    );
    let _ = writeln!(
        md,
        "* tension errors are `(T - T_theory) / {}` with {} = {:.9} pi mu a^2; amplitude errors `A - A_theory` in a\n",
        if summary.phase_separates { "T*" } else { "T_max" },
        if summary.phase_separates { "T*" } else { "T_max" },
        summary.tension_scale
    );
    let _ = writeln!(md, "## Summary\n\n| quantity | value |\n|---|---|");
    let rows_summary = [
        ("commands (failed)", format!("{} ({} failed)", summary.commands, summary.rejected)),
        ("phase differs from the theory", format!("{} commands", summary.phase_mismatches)),
        (
            "plateau (both separated): max abs tension error vs T*",
            format!("{:.3e} over {} commands", summary.plateau_tension_error, summary.plateau_commands),
        ),
        ("plateau: median abs tension error vs T*", format!("{:.3e}", summary.plateau_tension_error_median)),
        ("plateau: max abs amplitude error", format!("{:.3e} a", summary.plateau_amplitude_error)),
        (
            "homogeneous (both): max abs tension error",
            format!(
                "{:.3e} over {} commands",
                summary.homogeneous_tension_error, summary.homogeneous_commands
            ),
        ),
        (
            "solve time (failed commands included): total / median / max",
            format!(
                "{} / {} / {}",
                seconds(summary.solve_total_s),
                seconds(summary.solve_median_s),
                seconds(summary.solve_max_s)
            ),
        ),
        ("run wall time", record.wall_time_s.map_or("unknown".into(), seconds)),
    ];
    let load_rows = [(
        "load control: max / median abs stretch error (lambda - lambda_theory) / lambda_theory",
        format!(
            "{:.3e} / {:.3e} over {} commands",
            summary.load_stretch_error, summary.load_stretch_error_median, summary.load_commands
        ),
    )];
    let rows_summary: Vec<(&str, String)> =
        rows_summary.into_iter().chain(load_rows.into_iter().filter(|_| summary.load_commands > 0)).collect();
    for (k, v) in rows_summary {
        let _ = writeln!(md, "| {k} | {v} |");
    }
    let failures: Vec<&CommandRow> = rows.iter().filter(|r| r.rejected).collect();
    if !failures.is_empty() {
        let _ = writeln!(md, "\n## Failed commands ({} of {})\n", failures.len(), rows.len());
        for r in &failures {
            let _ = writeln!(
                md,
                "* seq {}, {} {}, after {}: {}",
                r.seq,
                r.control,
                Short(if r.control == "tension" { r.tension } else { r.stretch }),
                seconds(r.solve_time_s),
                table_text(&r.error)
            );
        }
    }
    let _ = writeln!(
        md,
        "\n## Per command\n\nT error est. and A error est. are the model's own estimates of its discretisation \
         error (absolute; `none`: the model gives none), beside the difference from the theory.\n\n\
         `control` says what the command imposed (`stretch`, or `tension` under load control, where the \
         stretch is the answer and `λ theory` the theory's).\n\n\
         | seq | control | stretch | λ theory | phase | theory phase | T [pi mu a^2] | T theory | T error | T error est. [pi mu a^2] | A [a] | A theory | A error [a] | A error est. [a] | solve [ms] | cumulative solve [s] | error |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut cumulative = 0.0;
    for r in rows {
        cumulative += r.solve_time_s;
        if r.rejected {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.6} | {} | {} | {} | {:.9} | – | – | – | {:.6} | – | – | {:.3} | {:.3} | {} |",
                r.seq,
                r.control,
                // A refused tension command has no stretch (NaN): a dash, as for what was not measured.
                if r.stretch.is_finite() { Short(r.stretch).to_string() } else { "–".to_owned() },
                r.theory_stretch,
                r.phase,
                r.theory_phase,
                // The commanded tension of a refused load-controlled command; nothing was measured.
                if r.control == "tension" { Short(r.tension).to_string() } else { "–".to_owned() },
                r.theory_tension,
                r.theory_amplitude,
                r.solve_time_s * 1e3,
                cumulative,
                table_text(&r.error)
            );
            continue;
        }
        let _ = writeln!(
            md,
            "| {} | {} | {:.6} | {:.6} | {} | {} | {:.9} | {:.9} | {:.3e} | {} | {:.6} | {:.6} | {:.3e} | {} | {:.3} | {:.3} | |",
            r.seq,
            r.control,
            r.stretch,
            r.theory_stretch,
            r.phase,
            r.theory_phase,
            r.tension,
            r.theory_tension,
            r.tension_error,
            estimate_text(r.tension_error_estimate),
            r.amplitude,
            r.theory_amplitude,
            r.amplitude_error,
            estimate_text(r.amplitude_error_estimate),
            r.solve_time_s * 1e3,
            cumulative
        );
    }
    md
}

/// An error estimate in a table cell.
fn estimate_text(estimate: Option<f64>) -> String {
    estimate.map_or_else(|| "none".to_owned(), |e| format!("{e:.3e}"))
}

/// Text in a markdown table cell: `|` and line breaks would end the cell or the row.
fn table_text(text: &str) -> String {
    text.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// Sub-steps per command of [`theory_loop`].
const LOOP_SUBSTEPS: usize = 20;

/// The theory's loop along the run's commands: a point per command, plus the two sides of each
/// jump, found by ramping through 20 sub-steps per command (a stretch or a tension ramp, as the
/// command imposed; a change of control steps straight to the new command), so the jumps sit
/// where the theory puts them, and the steep homogeneous branches of a stretch ramp stay as
/// command-long segments, which draw cleanly: `(stretch, tension, amplitude)`.
pub fn theory_loop(record: &RunRecord) -> Vec<(f64, f64, f64)> {
    let Ok(mut model) = TheoryModel::with_material(record.gamma, record.material) else { return Vec::new() };
    let mut points = Vec::new();
    let mut previous: Option<Command> = None;
    let mut last = rest_state(&model);
    for (_, command) in record.answered().filter(|(s, _)| !s.is_error()) {
        let substeps: Vec<Command> = match (previous, command) {
            (Some(Command::Stretch(from)), Command::Stretch(to)) => (1..=LOOP_SUBSTEPS)
                .map(|k| Command::Stretch(from + (to - from) * k as f64 / LOOP_SUBSTEPS as f64))
                .collect(),
            (Some(Command::Tension(from)), Command::Tension(to)) => (1..=LOOP_SUBSTEPS)
                .map(|k| Command::Tension(from + (to - from) * k as f64 / LOOP_SUBSTEPS as f64))
                .collect(),
            _ => vec![command],
        };
        let n = substeps.len();
        for (k, sub) in substeps.into_iter().enumerate() {
            let Ok(p) = theory_step(&mut model, sub) else { continue };
            // A jump within the command: both of its sides (a phase change under stretch
            // control, a snap-through of the stretch under load control).
            let snapped = matches!(sub, Command::Tension(_)) && theory_snapped(&last, &p);
            if (p.phase != last.phase || snapped) && k + 1 < n {
                points.push((last.stretch, last.tension, last.amplitude));
                points.push((p.stretch, p.tension, p.amplitude));
            }
            last = p;
        }
        points.push((last.stretch, last.tension, last.amplitude));
        previous = Some(command);
    }
    points
}

/// Whether a load-controlled theory step crossed from the bead to the string branch or back:
/// its homogeneous bead fraction (1 on the bead side, 0 on the string side) changed.
fn theory_snapped(before: &StepAnswer, after: &StepAnswer) -> bool {
    before.bead_fraction != after.bead_fraction
}

/// `, gent (Jm = 20)` after a figure's Gamma; nothing for neo-Hookean (its titles as before).
fn law_title(material: &Material) -> String {
    if material.is_neo_hookean() { String::new() } else { format!(", {material}") }
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = 0.05 * (hi - lo).max(1e-9);
    (lo - pad, hi + pad)
}

/// Writes `report.md`, `tension_amplitude.png` and the scene's paper figures into `dir`.
pub fn write(record: &RunRecord, dir: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let (rows, summary) = compare(record)?;
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write { path: dir.to_owned(), source })?;
    let mut written = Vec::new();
    let good: Vec<&RigState> = record.states.iter().filter(|s| !s.is_error()).collect();
    let curve = theory_loop(record);
    let x_range = range(good.iter().map(|s| s.stretch).chain(curve.iter().map(|c| c.0)));
    let label = format!("{} (run)", record.model);
    let tension_panel = {
        let series = vec![
            Series::new(
                "theory loop (same protocol)",
                curve.iter().map(|c| (c.0, c.1)).collect(),
                PALETTE[1],
                Stroke::Solid,
            ),
            Series::new(
                label.clone(),
                good.iter().map(|s| (s.stretch, s.tension)).collect(),
                PALETTE[0],
                Stroke::Markers,
            ),
        ];
        Panel {
            title: format!("Tension, Γ = {}{}", record.gamma, law_title(&record.material)),
            x_label: "stretch λ".into(),
            y_label: "T [π μ a²]".into(),
            x_range,
            y_range: range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1))),
            log_x: false,
            log_y: false,
            series,
            legend: Legend::LowerRight,
        }
    };
    let amplitude_panel = {
        let series = vec![
            Series::new(
                "theory loop (same protocol)",
                curve.iter().map(|c| (c.0, c.2)).collect(),
                PALETTE[1],
                Stroke::Solid,
            ),
            Series::new(
                label,
                good.iter().map(|s| (s.stretch, s.amplitude)).collect(),
                PALETTE[0],
                Stroke::Markers,
            ),
        ];
        Panel {
            title: format!("Amplitude, Γ = {}{}", record.gamma, law_title(&record.material)),
            x_label: "stretch λ".into(),
            y_label: "A [a]".into(),
            x_range,
            // Headroom above the curves for the legend.
            y_range: {
                let (lo, hi) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).chain([0.0]));
                (lo, hi + 0.3 * (hi - lo))
            },
            log_x: false,
            log_y: false,
            series,
            legend: Legend::UpperMiddle,
        }
    };
    let png = dir.join("tension_amplitude.png");
    render_png(&png, &[tension_panel, amplitude_panel], 2, (1400, 560))?;
    written.push(png);
    written.extend(load::write_figure(record, dir)?);
    if record.figures.iter().any(|f| matches!(f, PaperFigure::Fig2 | PaperFigure::Fig3)) {
        written.extend(crate::plot::theory::write_figures(dir, GradientCoefficient::NeoHookean)?);
    }
    if record.figures.contains(&PaperFigure::Fig4) {
        written.extend(crate::plot::walls::write_figures(dir)?);
    }
    let mut md = markdown(record, &rows, &summary);
    if record.figures.contains(&PaperFigure::Fig1) {
        let fig1 = fig1::write_figures(dir)?;
        written.extend(fig1.written);
        md.push('\n');
        md.push_str(&fig1.markdown);
    }
    let md_path = dir.join("report.md");
    std::fs::write(&md_path, md).map_err(|source| ReportError::Write { path: md_path.clone(), source })?;
    written.push(md_path);
    Ok(written)
}

/// Writes `loops.png` into `dir`: the tension and amplitude loops of several runs (a Gent
/// cylinder's beside a neo-Hookean one at the same Gamma, say), each run's answers as markers
/// with its own law's theory loop along the same protocol as a line of the same colour.
pub fn write_comparison(records: &[RunRecord], dir: &Path) -> Result<PathBuf, ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write { path: dir.to_owned(), source })?;
    let mut tension = Vec::new();
    let mut amplitude = Vec::new();
    for (i, record) in records.iter().enumerate() {
        let color = PALETTE[(2 * i) % PALETTE.len()];
        let theory_color = PALETTE[(2 * i + 1) % PALETTE.len()];
        let curve = theory_loop(record);
        let good: Vec<&RigState> = record.states.iter().filter(|s| !s.is_error()).collect();
        let name = format!("{}, Γ = {}, {}", record.scene, record.gamma, record.material);
        for (panel, value) in [(&mut tension, 0), (&mut amplitude, 1)] {
            let pick = |s: &RigState| if value == 0 { s.tension } else { s.amplitude };
            let pick_curve = |c: &(f64, f64, f64)| if value == 0 { c.1 } else { c.2 };
            panel.push(Series::new(
                format!("theory, {}", record.material),
                curve.iter().map(|c| (c.0, pick_curve(c))).collect(),
                theory_color,
                Stroke::Solid,
            ));
            panel.push(Series::new(
                format!("{} ({})", name, record.model),
                good.iter().map(|s| (s.stretch, pick(s))).collect(),
                color,
                Stroke::Markers,
            ));
        }
    }
    let x_range = range(tension.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
    let panel = |title: &str, y_label: &str, series: Vec<Series>, legend| {
        let (lo, hi) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).chain([0.0]));
        Panel {
            title: title.into(),
            x_label: "stretch λ".into(),
            y_label: y_label.into(),
            x_range,
            // Headroom above the curves for the legend.
            y_range: (lo, hi + 0.45 * (hi - lo)),
            log_x: false,
            log_y: false,
            series,
            legend,
        }
    };
    let png = dir.join("loops.png");
    render_png(
        &png,
        &[
            panel("Tension loops", "T [π μ a²]", tension, Legend::UpperLeft),
            panel("Amplitude loops", "A [a]", amplitude, Legend::UpperMiddle),
        ],
        2,
        (1400, 600),
    )?;
    Ok(png)
}
