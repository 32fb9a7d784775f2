//! `stretch-rig report SCENE_OR_BAG --out DIR`.

use std::path::{Path, PathBuf};

use stretch_rig::app::console::Progress;
use stretch_rig::app::report::{PROGRESS_INTERVAL, from_bag, run_in_process_with_progress};
use stretch_rig::report::{RunRecord, write};
use stretch_rig::rig::messages::RigState;
use stretch_rig::scene::Overrides;

use super::CliError;
use super::ros::load_scene;

#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// A scene (.toml: its protocol runs through its model in this process, without ROS) or a
    /// recorded bag (its folder or .mcap).
    #[arg(value_name = "SCENE_OR_BAG")]
    pub input: PathBuf,
    /// Folder for the PNGs and report.md (default: out/report/<scene>).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

fn is_bag(path: &Path) -> bool {
    path.is_dir() || path.extension().is_some_and(|e| e == "mcap")
}

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let input = &args.input;
    if !input.exists() {
        return Err(CliError::Usage(format!(
            "no such scene or bag: {} (give a scene .toml, a bag folder or its .mcap)",
            input.display()
        )));
    }
    let record: RunRecord = if is_bag(input) {
        from_bag(input)?
    } else {
        let scene = load_scene(Some(input), &Overrides::default())?;
        log::info!(
            "report: running scene {} in this process ({} commands, {} model; no ROS)",
            scene.name,
            scene.stretches.len(),
            scene.model.kind()
        );
        // A bar on a terminal (a step per command), else a line every PROGRESS_INTERVAL.
        let bar = Progress::new(scene.stretches.len() as u64, "commands");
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
    };
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("out/report").join(&record.scene));
    let written = write(&record, &out)?;
    for path in &written {
        println!("{}", path.display());
    }
    // The report is written either way; a run with failed commands is not a clean result.
    let failed: Vec<&RigState> = record.states.iter().filter(|s| s.is_error()).collect();
    match failed.first() {
        None => Ok(()),
        Some(first) => Err(CliError::FailedCommands {
            failed: failed.len(),
            total: record.states.len(),
            listed_in: out.join("report.md"),
            seq: first.seq,
            error: first.error.clone(),
        }),
    }
}
