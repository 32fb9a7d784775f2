//! The answers' error estimates in Rerun (issue 13 item 1): the bridge logs
//! `error_estimate/tension` and `error_estimate/amplitude` for every answer whose model gives an
//! estimate (the theory: exactly 0), and nothing for one that gives none (the 1-D wall model,
//! `-1` on the wire). Needs the `rerun` feature and the bag venv's `rerun` CLI to read the .rrd.

mod common;

#[cfg(feature = "rerun")]
mod with_sdk {
    use super::common;

    #[test]
    fn error_estimates_are_a_series_of_their_own_and_absent_without_an_estimate() {
        let python = common::bag_venv_python();
        if !common::isolated(
            "with_sdk::error_estimates_are_a_series_of_their_own_and_absent_without_an_estimate",
        ) {
            return;
        }
        let rerun = python.with_file_name("rerun");
        let temp = tempfile::tempdir().unwrap();
        for (domain, model, expected_rows) in [(75, "theory", true), (76, "wall1d", false)] {
            let rrd = temp.path().join(format!("{model}.rrd"));
            let output = common::cli(domain)
                .args([
                    "run",
                    "--csv",
                    "-",
                    "--settle",
                    "0.3",
                    "--no-record",
                    "--no-report",
                    "--model",
                    model,
                ])
                .args(["--protocol", "ramp:1:2:0.25", "--rerun"])
                .arg(format!("save={}", rrd.display()))
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert!(output.status.success(), "{model}: {stderr}");
            let answers = String::from_utf8_lossy(&output.stdout).lines().count() as u64 - 1;
            assert_eq!(answers, 5);
            assert_eq!(common::rrd_rows(&rerun, &rrd, "/series/tension"), answers, "{model}");
            for entity in ["/error_estimate/tension", "/error_estimate/amplitude"] {
                let rows = common::rrd_rows(&rerun, &rrd, entity);
                assert_eq!(rows, if expected_rows { answers } else { 0 }, "{model}: {entity}");
            }
        }
    }
}
