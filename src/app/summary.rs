//! What a run prints when it ends: the round-trip summary, the recorder's counts.

use crate::record::recorder::RecordReport;
use crate::report::{RunRecord, compare};
use crate::rig::messages::RigState;
use crate::rig::protocol::Command;
use crate::ros::rig::Answer;
use crate::ros::solver::SolverReport;

use super::AppError;

/// Percentile (nearest rank) of sorted values.
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// What the progress bar says after an answer: the stretch and the phase (or "rejected").
pub fn step_message(answer: &Answer) -> String {
    let state = &answer.state;
    // Four significant digits: the bar's line stays short.
    let short = |x: f64| if (1e-3..1e4).contains(&x.abs()) { format!("{x:.4}") } else { format!("{x:.3e}") };
    let imposed = answer.commanded.control_name();
    if state.is_error() {
        format!("{imposed} {}: rejected", short(answer.commanded.value()))
    } else {
        match answer.commanded {
            Command::Stretch(_) => format!("stretch {}: {}", short(state.stretch), state.phase_name()),
            Command::Tension(t) => format!("tension {} -> stretch {}", short(t), short(state.stretch)),
        }
    }
}

/// Prints the answers' round trips (and the solver's counts); rejected commands fail the run.
pub fn summarize(answers: &[Answer], report: Option<SolverReport>) -> Result<(), AppError> {
    use std::io::Write;
    let rejected: Vec<&Answer> = answers.iter().filter(|a| a.state.is_error()).collect();
    let mut trips: Vec<f64> = answers.iter().map(|a| a.round_trip.as_secs_f64() * 1e6).collect();
    trips.sort_by(f64::total_cmp);
    eprintln!(
        "rig: {} commands answered ({} rejected); round trip p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        answers.len(),
        rejected.len(),
        percentile(&trips, 50.0),
        percentile(&trips, 99.0),
        trips.last().copied().unwrap_or(f64::NAN),
    );
    if let Some(report) = report {
        eprintln!("solver: {} answers, {} rejected commands", report.answered, report.rejected);
    }
    std::io::stdout().flush()?;
    match rejected.first() {
        None => Ok(()),
        Some(first) => Err(AppError::Rejected {
            rejected: rejected.len(),
            total: answers.len(),
            seq: first.state.seq,
            error: first.state.error.clone(),
        }),
    }
}

/// The plateau of a run's states against the theory at `gamma` (and the law they name), as the
/// run report compares them: (commands where both are phase-separated, their max |T - T_theory| / T*); (0, NaN) when
/// the states cannot be compared.
pub fn plateau_error(gamma: f64, commands: &[Command], states: &[RigState]) -> (usize, f64) {
    let record = RunRecord {
        scene: String::new(),
        source: String::new(),
        gamma,
        // The law the states name (neo-Hookean where they name none).
        material: states
            .first()
            .and_then(|s| crate::rig::material::parse_model_field(&s.model))
            .map_or(crate::physics::material::Material::NEO_HOOKEAN, |(_, material)| material),
        model: states.first().map(|s| s.model.clone()).unwrap_or_default(),
        model_detail: None,
        states: states.to_vec(),
        commands: commands.to_vec(),
        figures: Vec::new(),
        wall_time_s: None,
    };
    match compare(&record) {
        Ok((_, summary)) => (summary.plateau_commands, summary.plateau_tension_error),
        Err(_) => (0, f64::NAN),
    }
}

pub fn print_record_report(report: &RecordReport) {
    let counts: Vec<String> = report.counts.iter().map(|(topic, n)| format!("{topic} {n}")).collect();
    eprintln!("recorder: {} messages in {} ({})", report.total(), report.bag.display(), counts.join(", "));
}

/// Removes the bag of a failed run when it holds no message at all (a run that failed before its
/// first command leaves nothing behind; a bag with messages is kept: it shows what happened).
pub fn discard_empty_bag(report: &RecordReport) {
    if report.total() == 0 && std::fs::remove_dir_all(&report.bag).is_ok() {
        log::info!("recorder: removed the empty bag {} of the failed run", report.bag.display());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let values: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&values, 50.0), 50.0);
        assert_eq!(percentile(&values, 99.0), 99.0);
        assert_eq!(percentile(&values, 100.0), 100.0);
        assert!(percentile(&[], 50.0).is_nan());
    }
}
