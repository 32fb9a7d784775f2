//! What the process writes to the terminal besides its data: log lines and a progress bar.
//!
//! One `tracing` subscriber writes every log line to stderr: this crate's and RustDDS's (the
//! `log` facade, bridged), ros2-client's (`tracing`). Lines are filtered like `RUST_LOG`
//! (`RUST_LOG=debug`, `RUST_LOG=warn,stretch_rig::ros=debug`, ...; default
//! [`DEFAULT_FILTER`]: this program's info lines and every crate's warnings). This program's info
//! lines print as they are; every other line starts with its level (`[WARN]`), and lines of other
//! crates name their origin (`[WARN] [rustdds::...]`). The nodes' lines also go to `/rosout`
//! ([`crate::ros::rosout`]); ros2-client's own echo of those is switched off, so a line prints
//! once.
//!
//! On a terminal, [`Progress`] draws a bar on stderr, and log lines are printed above it.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use tracing_log::NormalizeEvent;
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// The filter without `RUST_LOG`: this program's info lines, every crate's warnings, except two
/// that say nothing wrong here: ros2-client's "ROS_DISTRO is not set" (no ROS installation is
/// needed; a *different* ROS_DISTRO is still an error line), and RustDDS's warning for every
/// discovery datagram longer than an Ethernet frame (the parameter services' discovery data are,
/// and loopback carries 64 KiB).
pub const DEFAULT_FILTER: &str =
    "warn,stretch_rig=info,ros2_client::distributions=error,rustdds::network::udp_sender=error";
/// Always added: ros2-client echoes each `/rosout` line as a `tracing` event, which would print
/// the nodes' lines twice.
const ROSOUT_ECHO_OFF: &str = "ros2_client::rosout=off";

/// `RUST_LOG` that does not parse as a filter.
#[derive(Debug, thiserror::Error)]
#[error(
    "RUST_LOG={value:?} is not a log filter ({source}); e.g. RUST_LOG=info or RUST_LOG=warn,stretch_rig=debug"
)]
pub struct LogFilterError {
    pub value: String,
    pub source: tracing_subscriber::filter::ParseError,
}

/// Installs the stderr logger (once per process; a second call changes nothing).
pub fn init_logging() -> Result<(), LogFilterError> {
    let text = std::env::var("RUST_LOG").ok().filter(|t| !t.trim().is_empty());
    let directives = text.clone().unwrap_or_else(|| DEFAULT_FILTER.to_owned());
    let filter = EnvFilter::builder()
        .parse(format!("{directives},{ROSOUT_ECHO_OFF}"))
        .map_err(|source| LogFilterError { value: text.unwrap_or_default(), source })?;
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| StderrAboveBar)
        .event_format(LineFormat)
        .try_init();
    Ok(())
}

/// `message`, `[LEVEL] message` or `[LEVEL] [target] message` (see the module docs).
struct LineFormat;

impl<S, N> FormatEvent<S, N> for LineFormat
where
    S: tracing::Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        context: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &tracing::Event<'_>,
    ) -> std::fmt::Result {
        let normalized = event.normalized_metadata();
        let metadata = normalized.as_ref().unwrap_or_else(|| event.metadata());
        let ours = metadata.target().starts_with("stretch_rig");
        if !(ours && *metadata.level() == tracing::Level::INFO) {
            write!(writer, "[{}] ", metadata.level())?;
        }
        if !ours {
            write!(writer, "[{}] ", metadata.target())?;
        }
        context.field_format().format_fields(writer.by_ref(), event)?;
        writeln!(writer)
    }
}

/// The bar on stderr, when one is showing.
static BAR: Mutex<Option<ProgressBar>> = Mutex::new(None);

/// Runs `print` with the progress bar (if any) cleared, and draws it again after.
pub fn above_bar<R>(print: impl FnOnce() -> R) -> R {
    let bar = BAR.lock().unwrap_or_else(|e| e.into_inner()).clone();
    match bar {
        Some(bar) => bar.suspend(print),
        None => print(),
    }
}

/// stderr, written above the progress bar.
struct StderrAboveBar;

impl Write for StderrAboveBar {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        above_bar(|| std::io::stderr().lock().write_all(bytes))?;
        Ok(bytes.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

/// A progress bar of `total` steps on stderr, only when stderr is a terminal (otherwise every
/// call does nothing). Finished (and cleared) when dropped.
pub struct Progress {
    bar: Option<ProgressBar>,
}

impl Progress {
    /// `label` names what is counted ("commands", "messages").
    pub fn new(total: u64, label: &str) -> Self {
        if !std::io::stderr().is_terminal() || total == 0 {
            return Self { bar: None };
        }
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template("{bar:30} {pos}/{len} {prefix} {msg} [{elapsed}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(label.to_owned());
        *BAR.lock().unwrap_or_else(|e| e.into_inner()) = Some(bar.clone());
        Self { bar: Some(bar) }
    }

    /// Whether the bar is drawn (stderr is a terminal).
    pub fn is_shown(&self) -> bool {
        self.bar.is_some()
    }

    /// One more step done; `message` says where it is (e.g. the last stretch).
    pub fn step(&self, message: impl FnOnce() -> String) {
        if let Some(bar) = &self.bar {
            bar.set_message(message());
            bar.inc(1);
        }
    }

    /// Says where it is without a step done (e.g. how long the current step has run).
    pub fn say(&self, message: String) {
        if let Some(bar) = &self.bar {
            bar.set_message(message);
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
            *BAR.lock().unwrap_or_else(|e| e.into_inner()) = None;
        }
    }
}
