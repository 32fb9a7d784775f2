//! The benches of issue 13, on tiny cases (seconds). `bench stiff`: each case runs in a child
//! process that streams its commands; the table row is built from them with the case's own peak
//! RSS, and the budget stops a case even within a single long command. `bench accuracy`: the
//! table, the figure and the per-command CSV agree, and its budget fails the commands left.

use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_stretch-rig");

fn bench_stiff(args: &[&str]) -> (Output, Duration) {
    let started = Instant::now();
    let output = Command::new(BIN).args(["bench", "stiff"]).args(args).output().unwrap();
    (output, started.elapsed())
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The table row of the case `key`, split at whitespace.
fn row(stdout: &str, key: &str) -> Vec<String> {
    let line = stdout
        .lines()
        .find(|l| l.starts_with(&format!("{key} ")))
        .unwrap_or_else(|| panic!("no row {key}:\n{stdout}"));
    line.split_whitespace().map(str::to_owned).collect()
}

/// The last column: the case's peak RSS in MiB.
fn peak_mib(row: &[String]) -> f64 {
    row.last().unwrap().parse().unwrap()
}

#[test]
fn a_tiny_cycle_answers_every_command_in_its_own_process() {
    let (out, _) = bench_stiff(&["--gammas", "8", "--groups", "cycles", "--commands", "4"]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "{stdout}\n{stderr}");
    // key, the 5 words of the name, then cmds, fail, met.
    let row = row(&stdout, "gamma8");
    assert_eq!(row[1..6].join(" "), "cycle Gamma 8 L 40", "{stdout}");
    assert_eq!((row[6].as_str(), row[7].as_str(), row[8].as_str()), ("9", "0", "9"), "{stdout}");
    // The largest mesh arrives with the child's last line.
    assert!(row[row.len() - 2].contains('x'), "{stdout}");
    // The child's own peak, not this process's: a few tens of MiB, well under a GiB.
    let peak = peak_mib(&row);
    assert!(peak > 5.0 && peak < 1024.0, "{stdout}");
    assert!(!stdout.contains("stopped by the budget") && !stdout.contains("case failed"), "{stdout}");
    // Without a terminal, a progress line per command on stderr.
    for i in 1..=9 {
        assert!(stderr.contains(&format!("gamma8 {i}/9: stretch ")), "{stderr}");
    }
}

#[test]
fn the_budget_stops_a_case_within_a_long_command() {
    // The Gamma 100 cycle's second command (the jump to 9.52 in 4 commands each way) runs for
    // minutes: the budget of 2 s kills the child during it.
    let (out, elapsed) =
        bench_stiff(&["--gammas", "100", "--groups", "cycles", "--commands", "4", "--budget", "2"]);
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(elapsed < Duration::from_secs(30), "the child was not stopped: {elapsed:?}");
    assert!(
        stdout
            .contains("stopped by the budget after 1 of 9 commands, during the command to stretch 9.5237 ("),
        "{stdout}"
    );
    let into: f64 =
        stdout.split("9.5237 (").nth(1).and_then(|t| t.split(' ').next()).unwrap().parse().unwrap();
    assert!(into > 0.5 && into <= 2.0, "{stdout}");
    let row = row(&stdout, "gamma100");
    assert_eq!(row[6], "1", "{stdout}");
    // Stopped: no largest mesh, but the peak read from /proc before the kill.
    assert_eq!(row[row.len() - 2], "-", "{stdout}");
    assert!(peak_mib(&row) > 5.0, "{stdout}");
}

#[test]
fn cases_picks_single_cases_and_names_the_ones_there_are() {
    let (out, _) = bench_stiff(&["--cases", "jump-far", "--commands", "4"]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", text(&out.stderr));
    // The rows: not the lines under them, nor the legend under the table.
    let rows: Vec<&str> =
        stdout.lines().skip(2).filter(|l| !l.starts_with("    ") && !l.starts_with("up/dn ")).collect();
    assert_eq!(rows.len(), 1, "{stdout}");
    assert!(rows[0].starts_with("jump-far "), "{stdout}");

    let (out, _) = bench_stiff(&["--cases", "gamma12", "--gammas", "8", "--groups", "cycles"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains(
            "--cases: no case \"gamma12\" in the selected --groups and --gammas; there are: gamma8"
        ),
        "{}",
        text(&out.stderr)
    );
}

/// `bench accuracy`'s rows of `path`, split at commas (the error field last, quoted).
fn csv_rows(path: &std::path::Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("model,command,stretch,phase,tension,"), "{text}");
    lines.map(|l| l.splitn(13, ',').map(str::to_owned).collect()).collect()
}

#[test]
fn bench_accuracy_writes_the_table_the_figure_and_every_command() {
    let dir = std::env::temp_dir().join(format!("bench-accuracy-{}", std::process::id()));
    let (csv, png) = (dir.join("rows.csv"), dir.join("figure.png"));
    let run = |budget: &str| {
        let output = Command::new(BIN)
            .args(["bench", "accuracy", "--from", "0.3", "--to", "2", "--step", "0.85", "--meshes", "2x40"])
            .args(["--accuracies", "1e-2", "--reference", "1e-4", "--budget", budget])
            .args(["--csv".as_ref(), csv.as_os_str(), "--plot".as_ref(), png.as_os_str()])
            .output()
            .unwrap();
        let (stdout, stderr) = (text(&output.stdout), text(&output.stderr));
        assert!(output.status.success(), "{stdout}\n{stderr}");
        (stdout, stderr)
    };
    let (stdout, stderr) = run("600");
    // 0.3 -> 2 -> 0.3 at 0.85: 5 commands for each of the 5 models.
    let rows = csv_rows(&csv);
    assert_eq!(rows.len(), 25, "{rows:?}");
    for model in ["reference", "fixed 2x40", "adaptive 1e-2", "theory (L = inf)", "wall1d"] {
        assert!(stdout.lines().any(|l| l.starts_with(model)), "no row {model}:\n{stdout}");
        let progress = model.split(" (").next().unwrap();
        assert!(stderr.contains(&format!("{progress}: 5 commands in ")), "{stderr}");
        let of_model: Vec<_> = rows.iter().filter(|r| r[0] == model).collect();
        assert_eq!(of_model.len(), 5, "{model}: {rows:?}");
        assert!(of_model.iter().all(|r| r[12].is_empty()), "{model} failed: {rows:?}");
    }
    // Against itself the reference's true error is exactly 0; the FEM rows carry estimates.
    for r in rows.iter().filter(|r| r[0] == "reference") {
        assert_eq!((r[8].as_str(), r[9].as_str()), ("0e0", "0e0"), "{r:?}");
    }
    let separated =
        rows.iter().find(|r| r[0] == "adaptive 1e-2" && r[3] == "Separated").expect("2.0 separates");
    let [tension, estimate, truth] = [4, 6, 8].map(|i| separated[i].parse::<f64>().unwrap());
    // The answer meets its accuracy in truth, and its estimate is not zero.
    assert!(estimate > 0.0 && truth < 1e-2 * tension, "{separated:?}");
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);

    // A budget spent after the first command: the rest of each cycle fail with the reason.
    let (stdout, _) = run("1e-9");
    assert!(
        stdout.contains(
            "not run: the cycle's budget of 0.000000001 s (--budget) was spent after 1 of 5 commands"
        ),
        "{stdout}"
    );
    assert!(stdout.contains("no figure: every cycle had a failure"), "{stdout}");
    let failed = csv_rows(&csv).into_iter().filter(|r| r[12].contains("budget")).count();
    assert_eq!(failed, 5 * 4, "every model answered its first command only");
    std::fs::remove_dir_all(&dir).ok();
}
