//! One bench case in a child process of this executable, so that a budget can stop it in the
//! middle of a command and its peak memory is its own (issue 13).
//!
//! The physics has no cancellation: a single FEM command may run for twenty minutes, and a
//! budget checked between commands cannot stop it. So the parent spawns
//! `stretch-rig bench stiff --resolved JSON` (the resolved case, not a rebuilt argv), reads the
//! child's [`Event`]s (one JSON line per answered or failed command on its stdout), shows
//! progress, and kills the child (SIGKILL) when the case's budget is spent. The child's peak
//! resident memory is the largest of the `VmHWM` it reports with each line and the one the parent
//! reads from `/proc/<pid>/status` while it waits (so a killed child's peak up to the kill is
//! kept). A child that crashes or exits non-zero ends its case as failed, with the last line of
//! its stderr.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Deserializer, Serialize};

use crate::cli::CliError;

/// How often the parent wakes while a command runs: reads the child's peak memory, checks the
/// budget, redraws the progress line.
const TICK: Duration = Duration::from_millis(200);
/// Without a terminal, how often a command still running says so (a log shows the case alive).
const ALIVE_EVERY_S: f64 = 60.0;

/// One line of the child's stdout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The model is built; the first command starts now.
    Started { peak_rss: u64 },
    /// One command done (answered, or failed with its message, the state kept).
    Command { stretch: f64, seconds: f64, peak_rss: u64, answer: Result<Answer, String> },
    /// Every command done.
    Done { largest: (usize, usize), peak_rss: u64 },
}

/// What the table needs of one answer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    pub separated: bool,
    #[serde(deserialize_with = "nan_if_null")]
    pub tension: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub amplitude: f64,
    pub estimate: Option<Estimate>,
    /// Of a separated state: its wall's length in the reference, in `a`
    /// (`Cylinder::wall_length`).
    #[serde(default)]
    pub wall_length: Option<f64>,
}

/// Estimated absolute errors of one answer (as [`ErrorEstimate`](stretch_rig::physics::model::ErrorEstimate)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    #[serde(deserialize_with = "nan_if_null")]
    pub tension: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub amplitude: f64,
}

/// serde_json writes a non-finite number as `null`.
fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The child's side: writes one event as a line and flushes it (the parent reads as it comes).
pub fn emit(out: &mut impl Write, event: &Event) -> Result<(), CliError> {
    let line = serde_json::to_string(event).expect("an event serializes");
    writeln!(out, "{line}")?;
    out.flush()?;
    Ok(())
}

/// One command the parent received.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    pub stretch: f64,
    pub seconds: f64,
    pub answer: Result<Answer, String>,
}

/// How a case ended.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// Every command done.
    Done,
    /// The budget was spent while the command to `stretch` had run for `into` seconds.
    Stopped { stretch: Option<f64>, into: f64 },
    /// The child exited without finishing: its status and the last line of its stderr.
    Failed(String),
}

/// What one case's child did.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseRun {
    pub received: Vec<Received>,
    pub largest: (usize, usize),
    /// The child's peak resident memory (`VmHWM`), in bytes (0 where /proc is missing).
    pub peak_rss: u64,
    pub end: End,
}

/// Who watches the case: told each command and, while one runs, each tick.
pub trait Watch {
    /// The command `index` (0-based) to `stretch` is done.
    fn command(&mut self, index: usize, received: &Received);
    /// The command `index` to `stretch` has run for `seconds`.
    fn running(&mut self, index: usize, stretch: Option<f64>, seconds: f64);
}

/// The parent's side: runs `command` (whose stdout must carry [`Event`] lines) until it ends or
/// `budget` seconds have passed; `commands` are the case's stretches, in order (to name the one
/// the budget stopped).
pub fn run(
    mut command: Command,
    commands: &[f64],
    budget: f64,
    watch: &mut dyn Watch,
) -> Result<CaseRun, CliError> {
    command.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    stretch_rig::app::launch::die_with_parent(&mut command);
    let started = Instant::now();
    let mut child = command.spawn()?;
    let stdout = child.stdout.take().expect("stdout is piped");
    let stderr = child.stderr.take().expect("stderr is piped");
    let (lines_tx, lines) = mpsc::channel();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if lines_tx.send(line).is_err() {
                break;
            }
        }
    });
    // All of stderr is read (a child blocked on a full pipe would look hung); only the last
    // non-empty line is kept (RUST_LOG=debug makes a lot of it).
    let errors = std::thread::spawn(move || {
        let (mut stderr, mut line, mut last) = (BufReader::new(stderr), Vec::new(), String::new());
        while stderr.read_until(b'\n', &mut line).is_ok_and(|n| n > 0) {
            let text = String::from_utf8_lossy(&line);
            if !text.trim().is_empty() {
                last = text.trim_end().to_owned();
            }
            line.clear();
        }
        last
    });
    let pid = child.id();
    let mut run = CaseRun { received: Vec::new(), largest: (0, 0), peak_rss: 0, end: End::Done };
    let mut done = false;
    let mut protocol_error = None;
    let mut since = started;
    loop {
        let left = budget - started.elapsed().as_secs_f64();
        if left <= 0.0 && !done {
            // VmHWM never falls: read just before the kill, it is the child's peak.
            run.peak_rss = run.peak_rss.max(super::peak_rss_of(&format!("/proc/{pid}/status")));
            let _ = child.kill();
            let _ = child.wait();
            // The reader threads are not joined: they end when the pipes close (at once, unless
            // the child left a process of its own holding them).
            run.end = End::Stopped {
                stretch: commands.get(run.received.len()).copied(),
                into: since.elapsed().as_secs_f64(),
            };
            return Ok(run);
        }
        let wait = if done { TICK } else { TICK.min(Duration::from_secs_f64(left)) };
        match lines.recv_timeout(wait) {
            Ok(line) => match serde_json::from_str::<Event>(&line) {
                Ok(Event::Started { peak_rss }) => {
                    run.peak_rss = run.peak_rss.max(peak_rss);
                    since = Instant::now();
                }
                Ok(Event::Command { stretch, seconds, peak_rss, answer }) => {
                    run.peak_rss = run.peak_rss.max(peak_rss);
                    let received = Received { stretch, seconds, answer };
                    watch.command(run.received.len(), &received);
                    run.received.push(received);
                    since = Instant::now();
                }
                Ok(Event::Done { largest, peak_rss }) => {
                    run.peak_rss = run.peak_rss.max(peak_rss);
                    run.largest = largest;
                    done = true;
                }
                Err(e) => {
                    protocol_error.get_or_insert(format!("wrote an unreadable line ({e}): {line}"));
                }
            },
            Err(RecvTimeoutError::Timeout) => {
                run.peak_rss = run.peak_rss.max(super::peak_rss_of(&format!("/proc/{pid}/status")));
                let into = since.elapsed().as_secs_f64();
                let index = run.received.len();
                watch.running(index, commands.get(index).copied(), into);
            }
            // stdout closed: the child has ended (or is about to).
            Err(RecvTimeoutError::Disconnected) => {
                let status = child.wait()?;
                run.end = ended(status, done, protocol_error.take(), errors.join().unwrap_or_default());
                let _ = reader.join();
                return Ok(run);
            }
        }
    }
}

/// How a child that closed its stdout ended.
fn ended(status: ExitStatus, done: bool, protocol_error: Option<String>, last_stderr: String) -> End {
    if let Some(e) = protocol_error {
        return End::Failed(e);
    }
    if status.success() && done {
        return End::Done;
    }
    let how = match (status.code(), std::os::unix::process::ExitStatusExt::signal(&status)) {
        (Some(code), _) => format!("exited with status {code}"),
        (None, Some(signal)) => format!("killed by signal {signal}"),
        _ => format!("ended ({status})"),
    };
    let how = if status.success() { "exited before its last command".to_owned() } else { how };
    End::Failed(if last_stderr.is_empty() { how } else { format!("{how}: {last_stderr}") })
}

/// The watch that prints: on a terminal a progress bar of the case's commands whose message says
/// which command runs and for how long; otherwise a log line per command and, every
/// [`ALIVE_EVERY_S`], one for a command still running.
pub struct Printed {
    key: String,
    total: usize,
    bar: stretch_rig::app::console::Progress,
    last_alive: f64,
}

impl Printed {
    pub fn new(key: &str, total: usize) -> Self {
        let bar = stretch_rig::app::console::Progress::new(total as u64, &format!("commands of {key}"));
        Self { key: key.to_owned(), total, bar, last_alive: 0.0 }
    }
}

impl Watch for Printed {
    fn command(&mut self, index: usize, received: &Received) {
        self.last_alive = 0.0;
        let what = match &received.answer {
            Ok(_) => "answered".to_owned(),
            Err(e) => format!("failed ({e})"),
        };
        if self.bar.is_shown() {
            self.bar.step(|| format!("stretch {:.4} {what} in {:.1} s", received.stretch, received.seconds));
        } else {
            tracing::info!(
                "  {} {}/{}: stretch {:.4} {what} in {:.2} s",
                self.key,
                index + 1,
                self.total,
                received.stretch,
                received.seconds
            );
        }
    }

    fn running(&mut self, index: usize, stretch: Option<f64>, seconds: f64) {
        let stretch = stretch.map_or("?".to_owned(), |s| format!("{s:.4}"));
        if self.bar.is_shown() {
            self.bar.say(format!("solving stretch {stretch} ({seconds:.0} s)"));
        } else if seconds - self.last_alive >= ALIVE_EVERY_S {
            self.last_alive = seconds;
            tracing::info!(
                "  {} {}/{}: stretch {stretch} still solving after {seconds:.0} s",
                self.key,
                index + 1,
                self.total
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Silent;
    impl Watch for Silent {
        fn command(&mut self, _: usize, _: &Received) {}
        fn running(&mut self, _: usize, _: Option<f64>, _: f64) {}
    }

    fn sh(script: &str) -> Command {
        let mut command = Command::new("sh");
        command.args(["-c", script]);
        command
    }

    #[test]
    fn a_crashing_child_is_a_failed_case_with_its_last_stderr_line() {
        let line = serde_json::to_string(&Event::Command {
            stretch: 1.5,
            seconds: 0.25,
            peak_rss: 1 << 20,
            answer: Err("no equilibrium".into()),
        })
        .unwrap();
        let script = format!("echo '{line}'; echo first >&2; echo 'the last words' >&2; exit 3");
        let case = run(sh(&script), &[1.5, 2.0], 10.0, &mut Silent).unwrap();
        assert_eq!(case.received.len(), 1);
        assert_eq!(case.received[0].answer, Err("no equilibrium".into()));
        assert_eq!(case.peak_rss, 1 << 20);
        assert_eq!(case.end, End::Failed("exited with status 3: the last words".into()));
        // Killed by a signal, and a clean exit before the last command.
        let case = run(sh("kill -SEGV $$"), &[1.0], 10.0, &mut Silent).unwrap();
        assert_eq!(case.end, End::Failed("killed by signal 11".into()));
        let case = run(sh("exit 0"), &[1.0], 10.0, &mut Silent).unwrap();
        assert_eq!(case.end, End::Failed("exited before its last command".into()));
        let case = run(sh("echo garbage"), &[1.0], 10.0, &mut Silent).unwrap();
        assert!(
            matches!(case.end, End::Failed(ref e) if e.contains("unreadable line") && e.contains("garbage"))
        );
    }

    #[test]
    fn the_budget_kills_a_long_command_and_names_it() {
        let started = serde_json::to_string(&Event::Started { peak_rss: 0 }).unwrap();
        let t0 = Instant::now();
        let case =
            run(sh(&format!("echo '{started}'; exec sleep 30")), &[0.5, 2.0], 0.4, &mut Silent).unwrap();
        assert!(t0.elapsed() < Duration::from_secs(5), "the child was not killed");
        match case.end {
            End::Stopped { stretch, into } => {
                assert_eq!(stretch, Some(0.5));
                assert!(into > 0.2 && into < 2.0, "{into}");
            }
            other => panic!("{other:?}"),
        }
        // The shell's own peak memory, read from /proc before the kill.
        assert!(case.peak_rss > 0);
    }

    #[test]
    fn non_finite_numbers_survive_the_line() {
        let event = Event::Command {
            stretch: 2.0,
            seconds: 0.0,
            peak_rss: 0,
            answer: Ok(Answer {
                separated: false,
                tension: f64::NAN,
                amplitude: 0.0,
                estimate: None,
                wall_length: None,
            }),
        };
        let back: Event = serde_json::from_str(&serde_json::to_string(&event).unwrap()).unwrap();
        let Event::Command { answer: Ok(a), .. } = back else { panic!("{back:?}") };
        assert!(a.tension.is_nan());
    }
}
