//! `stretch-rig bench stiff` (issue 13): each case runs in a child process that streams its
//! commands; the table row is built from them with the case's own peak RSS, and the budget stops
//! a case even within a single long command. Tiny cases only (seconds).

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
    let rows: Vec<&str> = stdout.lines().skip(2).filter(|l| !l.starts_with("    ")).collect();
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
