//! `stretch-rig report SCENE_OR_BAG... --out DIR`.

use std::path::{Path, PathBuf};

use stretch_rig::app::console::Progress;
use stretch_rig::app::report::{PROGRESS_INTERVAL, from_bag, run_in_process_with_progress};
use stretch_rig::report::{RunRecord, write, write_comparison};
use stretch_rig::rig::messages::RigState;
use stretch_rig::scene::Overrides;

use super::CliError;
use super::ros::load_scene;

#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// A scene (.toml: its protocol runs through its model in this process, without ROS) or a
    /// recorded bag (its folder or .mcap). Several: each gets its report in DIR/<scene>, and
    /// DIR/loops.png draws their loops together, each beside its own law's theory.
    #[arg(value_name = "SCENE_OR_BAG", required = true, num_args = 1..)]
    pub inputs: Vec<PathBuf>,
    /// Folder for the PNGs and report.md (default: out/report/<scene>; several inputs:
    /// out/report/compare).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

fn is_bag(path: &Path) -> bool {
    path.is_dir() || path.extension().is_some_and(|e| e == "mcap")
}

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    // Every input checked before any runs.
    for input in &args.inputs {
        if !input.exists() {
            return Err(CliError::Usage(format!(
                "no such scene or bag: {} (give a scene .toml, a bag folder or its .mcap)",
                input.display()
            )));
        }
        if !is_bag(input) {
            load_scene(Some(input), &Overrides::default())?;
        }
    }
    if let [input] = args.inputs.as_slice() {
        return report_one(input, args.out.clone());
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out/report/compare"));
    let mut records = Vec::new();
    let mut failure = None;
    for input in &args.inputs {
        let (record, outcome) = report_record(input, &out)?;
        failure = failure.or(outcome.err());
        records.push(record);
    }
    println!("{}", write_comparison(&records, &out)?.display());
    failure.map_or(Ok(()), Err)
}

/// One input's report into `out/<scene>`, with the record and whether its commands all passed.
fn report_record(input: &Path, out: &Path) -> Result<(RunRecord, Result<(), CliError>), CliError> {
    let record = record_of(input)?;
    let dir = out.join(&record.scene);
    let outcome = write_report(&record, &dir)?;
    Ok((record, outcome))
}

fn report_one(input: &Path, out: Option<PathBuf>) -> Result<(), CliError> {
    let record = record_of(input)?;
    let out = out.unwrap_or_else(|| PathBuf::from("out/report").join(&record.scene));
    write_report(&record, &out)?
}

/// The answers of a scene (run in this process) or a bag.
fn record_of(input: &Path) -> Result<RunRecord, CliError> {
    Ok(if is_bag(input) {
        from_bag(input)?
    } else {
        let scene = load_scene(Some(input), &Overrides::default())?;
        log::info!(
            "report: running scene {} in this process ({} commands, {} model; no ROS)",
            scene.name,
            scene.commands.len(),
            scene.model.kind()
        );
        // A bar on a terminal (a step per command), else a line every PROGRESS_INTERVAL.
        let bar = Progress::new(scene.commands.len() as u64, "commands");
        let every = if bar.is_shown() { std::time::Duration::ZERO } else { PROGRESS_INTERVAL };
        let record = run_in_process_with_progress(&scene, every, |p| {
            if bar.is_shown() {
                bar.step(|| format!("{} failed", p.failed));
            } else {
                log::info!(
                    "report: {} of {} commands ({} failed), {:.1} s",
                    p.done,
                    p.total,
                    p.failed,
                    p.elapsed_s
                )
            }
        })?;
        drop(bar);
        record
    })
}

/// Writes one record's report into `out`; the inner result says whether its commands all
/// passed (the report is written either way).
fn write_report(record: &RunRecord, out: &Path) -> Result<Result<(), CliError>, CliError> {
    let written = write(record, out)?;
    for path in &written {
        println!("{}", path.display());
    }
    // The report is written either way; a run with failed commands is not a clean result.
    let failed: Vec<&RigState> = record.states.iter().filter(|s| s.is_error()).collect();
    Ok(match failed.first() {
        None => Ok(()),
        Some(first) => Err(CliError::FailedCommands {
            failed: failed.len(),
            total: record.states.len(),
            listed_in: out.join("report.md"),
            seq: first.seq,
            error: first.error.clone(),
        }),
    })
}
