//! Hostile command-line input (issue 14 items 4 and 5, issue 13 item 5): every case exits with 2
//! naming the value and its limit before any node starts (none of these opens a DDS
//! participant), and `report` on a run with failed commands writes its report, lists the
//! failures and exits 1.

use std::path::Path;
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_stretch-rig");

fn cli_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(BIN).args(args).current_dir(dir).env("ROS_DOMAIN_ID", "0").output().unwrap()
}

#[test]
fn absurd_flags_exit_2_naming_the_flag_and_the_limit() {
    let temp = tempfile::tempdir().unwrap();
    for (args, needle) in [
        // Issue 14 item 5: this panicked ("cannot convert float seconds to Duration").
        (
            &["play", "--rate", "1e-300", "no-such-bag"][..],
            "--rate must be a number from 0.001 to 1000000 (times the recorded speed",
        ),
        (&["play", "--rate", "1e300", "no-such-bag"], "got 1e300"),
        (&["play", "--rate", "nan", "no-such-bag"], "got NaN"),
        (&["rig", "--settle", "1e300"], "--settle must be a number of seconds from 0 to 60, got 1e300"),
        (
            &["rig", "--answer-timeout", "1e20"],
            "--answer-timeout must be a number of seconds from 0 to 86400, got 1e20",
        ),
        (&["rig", "--protocol", "steps:1,1e-300"], "outside [1e-100, 1e100]"),
        (&["rig", "--protocol", "ramp:1:2:0"], "ramp STEP must be finite and > 0"),
        (&["rig", "--csv", "-"], "--csv needs --protocol"),
        (
            &["solver", "--model", "wall1d", "--length", "1e-300"],
            "length (L/a) must be a number from 0.1 to 10000 a, got 1e-300",
        ),
        (&["solver", "--gamma", "1e300"], "above 100000000"),
        (&["run", "--settle", "1e300", "--dry-run"], "settle_s must be a number of seconds from 0 to 60"),
        (&["launch", "--answer-timeout", "1e20", "--no-record"], "answer_timeout_s must be a number"),
        (&["bench", "stiff", "--accuracy", "nan"], "--accuracy must be finite and in [1e-8, 1e-1], got NaN"),
        (&["bench", "stiff", "--commands", "0"], "--commands must be at least 1"),
        (&["bench", "stiff", "--budget", "nan"], "--budget must be a finite number of seconds > 0, got NaN"),
        (&["bench", "stiff", "--budget=-1"], "got -1"),
        (
            &["bench", "stiff", "--cases", "gamma7.5"],
            "no case \"gamma7.5\" in the selected --groups and --gammas",
        ),
        (&["bench", "stiff", "--resolved", "{}"], "--resolved: not a bench case: missing field"),
        (
            &["bench", "accuracy", "--accuracies", "1e-3,1e-12"],
            "--accuracies must be finite and in [1e-8, 1e-1]",
        ),
        (&["bench", "accuracy", "--meshes", "0x5"], "element counts must be between 1 and 100000"),
        (
            &["bench", "accuracy", "--budget", "inf"],
            "--budget must be a finite number of seconds > 0, got inf",
        ),
        // Issue 18: the law's parameters and Gent's locking stretch, in every command that takes
        // a law.
        (&["solver", "--law", "gent", "--jm", "0"], "Gent locking parameter Jm must be finite and > 0"),
        (&["solver", "--law", "gent", "--jm", "-5"], "got -5"),
        (
            &["solver", "--law", "gent", "--jm", "inf"],
            "Jm must be finite and > 0 (Jm -> oo is neo-Hookean), got inf",
        ),
        (&["solver", "--law", "gent"], "law = \"gent\" needs jm (Gent's locking parameter, Jm > 0)"),
        (&["solver", "--jm", "20"], "jm is a parameter of gent; law = \"neo-hookean\" takes none"),
        (
            &["solver", "--law", "mooney-rivlin", "--i2-fraction", "1"],
            "Mooney-Rivlin I2 fraction f must be in [0, 1)",
        ),
        (&["rig", "--law", "mooney-rivlin", "--i2-fraction", "-0.5"], "got -0.5"),
        (&["solver", "--law", "ogden"], "invalid value 'ogden' for '--law <LAW>'"),
        (
            &["rig", "--law", "gent", "--jm", "20", "--protocol", "cycle:min:5:0.05"],
            "is beyond the locking stretches of the gent (Jm = 20) law: its chains lock at lambda = \
             0.08698513763382174 (compression) and 4.75174727809097 (tension)",
        ),
        (&["run", "--law", "gent", "--dry-run"], "(command line) [material] law = \"gent\" needs jm"),
        (
            &["run", "--law", "gent", "--jm", "-1", "--dry-run"],
            "[material] Gent locking parameter Jm must be",
        ),
        // The default scene cycles to 5, past the lock of Jm = 20.
        (&["launch", "--law", "gent", "--jm", "20", "--no-record"], "beyond the locking stretches"),
        (
            &["theory", "--law", "gent", "--jm", "20", "--cycle", "1:5:0.1"],
            "--cycle: stretch lambda = 4.8 is beyond",
        ),
        (&["plot", "theory", "--law", "mooney-rivlin"], "needs i2_fraction (the I2 fraction, in [0, 1))"),
    ] {
        let output = cli_in(temp.path(), args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: expected '{needle}' in: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert_eq!(std::fs::read_dir(temp.path()).unwrap().count(), 0, "nothing written");
}

/// `bench accuracy` wrote its CSV and figure after every cycle had run (minutes to an hour) and
/// then failed without naming the path: both paths are now checked before the first cycle, the
/// error names the path, and a file the check made is not left behind.
#[test]
fn bench_accuracy_output_paths_are_checked_before_the_first_cycle() {
    let temp = tempfile::tempdir().unwrap();
    std::fs::write(temp.path().join("blocker"), "a file where a folder is asked for").unwrap();
    for (args, path) in [
        (&["bench", "accuracy", "--csv", "blocker/table.csv"][..], "blocker/table.csv"),
        (&["bench", "accuracy", "--csv", "ok.csv", "--plot", "blocker/figure.png"], "blocker/figure.png"),
    ] {
        let output = cli_in(temp.path(), args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(&format!("cannot write {path}")), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(output.stdout.is_empty(), "no cycle ran: {}", String::from_utf8_lossy(&output.stdout));
    }
    let left: Vec<_> = std::fs::read_dir(temp.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["blocker"], "the CSV the check made is removed again");
}

/// Issue 14 item 4 / issue 13 item 5: `report` exited 0 on a run whose commands all failed, and
/// showed NaN and a solve time of 0 without the error messages.
#[test]
fn report_on_a_run_with_failed_commands_lists_them_and_exits_1() {
    let temp = tempfile::tempdir().unwrap();
    // 50 is a jump of more than x10 from 1.5; 1.6 is fine again.
    let scene = "[scene]\nname = \"failing\"\n[cylinder]\ngamma = 10\n[model]\nkind = \"theory\"\n\
                 [protocol]\nspec = \"steps:1.0,1.5,50,1.6\"\n[outputs]\nrecord = false\n";
    std::fs::write(temp.path().join("failing.toml"), scene).unwrap();
    let output = cli_in(temp.path(), &["report", "failing.toml", "--out", "report"]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("1 of 4 commands failed"), "{stderr}");
    assert!(stderr.contains("seq 3: stretch jump 1.5 -> 50"), "{stderr}");
    let md = std::fs::read_to_string(temp.path().join("report/report.md")).unwrap();
    assert!(md.contains("| commands (failed) | 4 (1 failed) |"), "{md}");
    assert!(md.contains("## Failed commands (1 of 4)"), "{md}");
    let row = md.lines().find(|l| l.starts_with("| 3 |")).expect("a row for the failed command");
    assert!(row.contains("| error |") && row.contains("stretch jump 1.5 -> 50 is a factor"), "{row}");
    assert!(!row.contains("NaN"), "{row}");
    // The theory's estimate column: exact (0) for every answered command.
    let ok = md.lines().find(|l| l.starts_with("| 2 |")).unwrap();
    assert!(ok.contains("| 0.000e0 |"), "{ok}");
}
