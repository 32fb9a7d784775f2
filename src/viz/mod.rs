//! The Rerun visual-debugging bridge: a ROS 2 node that subscribes to the rig's topics and
//! draws each message in the Rerun viewer, live (`--rerun connect[=URL]`) or into a file
//! (`--rerun save=FILE.rrd`). Live runs and `play BAG` replays go through this one node, so a
//! replay gives the live picture.
//!
//! Layers, so no Rerun type leaves this module and the physics and node code know nothing of it:
//! * [`geometry`]: messages to plain geometry (meshes, plot frames, colours); always built and
//!   unit-tested.
//! * `archetypes`, `sink`, `entities`, `blueprint`, `bridge` (feature `rerun`): geometry to Rerun
//!   archetypes, the Rerun recording and its sinks, the entity paths and timelines, the default
//!   viewer layout (on the entity paths), the node (which logs to them and sends the layout).
//!
//! Without the `rerun` feature the types here still parse `--rerun`, and starting a bridge is a
//! clear error, so the command line is the same in every build.

pub mod geometry;

#[cfg(feature = "rerun")]
mod archetypes;
#[cfg(feature = "rerun")]
mod blueprint;
#[cfg(feature = "rerun")]
mod bridge;
#[cfg(feature = "rerun")]
mod entities;
#[cfg(feature = "rerun")]
mod gallery;
#[cfg(feature = "rerun")]
mod sink;

use crate::rig::protocol::Command;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use tokio::sync::watch;

use crate::ros::ParticipantOptions;

/// Where the viewer of a running Rerun listens by default (`rerun` with no arguments).
pub const DEFAULT_CONNECT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";
/// Node name of the bridge.
pub const DEFAULT_BRIDGE_NODE: &str = "rerun_bridge";
/// Application id of the recordings (the viewer groups recordings by it).
pub const APPLICATION_ID: &str = "stretch_rig";

/// Where the bridge sends its Rerun recording: the value of `--rerun`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunSink {
    /// Stream over gRPC to a running viewer (`connect` or `connect=URL`).
    Connect(String),
    /// Write an .rrd file (`save=FILE.rrd`).
    Save(PathBuf),
}

impl FromStr for RerunSink {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (kind, value) = match text.split_once('=') {
            Some((kind, value)) => (kind.trim(), Some(value.trim())),
            None => (text.trim(), None),
        };
        match (kind, value) {
            ("connect", None) => Ok(Self::Connect(DEFAULT_CONNECT_URL.to_owned())),
            ("connect", Some(url)) => {
                let valid =
                    ["rerun://", "rerun+http://", "rerun+https://"].iter().any(|s| url.starts_with(s))
                        && url.trim_end_matches('/').ends_with("/proxy");
                if valid {
                    Ok(Self::Connect(url.to_owned()))
                } else {
                    Err(format!(
                        "'{url}' is not a Rerun viewer address: use rerun+http://HOST:PORT/proxy \
                         (default {DEFAULT_CONNECT_URL})"
                    ))
                }
            }
            ("save", Some(path)) if !path.is_empty() => Ok(Self::Save(PathBuf::from(path))),
            ("save", _) => Err("--rerun save needs a file: save=FILE.rrd".to_owned()),
            _ => Err(format!(
                "'{text}' is not a Rerun sink: use connect, connect=rerun+http://HOST:PORT/proxy or save=FILE.rrd"
            )),
        }
    }
}

impl RerunSink {
    /// The value of a scene's `[outputs] rerun`: `off` (`None`) or a sink in the `--rerun` syntax,
    /// so the scene key and the flag are one syntax with one parser.
    pub fn parse_optional(text: &str) -> Result<Option<Self>, String> {
        match text.trim() {
            "off" => Ok(None),
            text => text.parse().map(Some),
        }
    }
}

impl fmt::Display for RerunSink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Connect(url) => write!(f, "the Rerun viewer at {url}"),
            Self::Save(path) => write!(f, "{}", path.display()),
        }
    }
}

/// The `--rerun` option of the commands that run or replay the rig (`run`, `play`, scenes).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RerunArgs {
    /// Draw the run in Rerun: `connect` (a viewer at rerun+http://127.0.0.1:9876/proxy),
    /// `connect=URL`, or `save=FILE.rrd`. Needs a build with `--features rerun`.
    #[arg(long, value_name = "SINK")]
    pub rerun: Option<RerunSink>,
}

/// What the bridge subscribes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BridgeTopics {
    /// The solver's outputs the picture needs (`state`, `profile`): for live runs, where the
    /// rig counts the readers of its commands.
    Outputs,
    /// Every rig topic (the scalars and commands are counted, not drawn), so a player waiting
    /// for a subscriber on every topic starts at once.
    All,
}

/// How a bridge node runs.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeOptions {
    pub participant: ParticipantOptions,
    /// The rig's namespace (`/rig`).
    pub namespace: String,
    pub topics: BridgeTopics,
    /// Name of the Rerun recording (shown in the viewer), e.g. the scene or bag name.
    pub recording_name: String,
    /// The run's commands, when known beforehand (a scene's: state `seq` k answers the k-th), so
    /// load-controlled answers are drawn as such; with [`BridgeTopics::All`] the recorded
    /// commands say it too.
    pub commands: Vec<Command>,
}

/// Why the bridge could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error(
        "--rerun needs the Rerun SDK, which this build leaves out: rebuild with \
         `cargo build --release --features rerun`"
    )]
    NotBuilt,
    /// The sink cannot be opened (e.g. the .rrd cannot be created).
    #[error("rerun: {0}")]
    Sink(String),
    #[error("rerun bridge: {0}")]
    Node(String),
}

/// What the bridge drew.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BridgeReport {
    pub states: u64,
    pub profiles: u64,
    pub errors: u64,
    /// Messages that could not be drawn (e.g. inconsistent profile arrays), with the first reason.
    pub rejected: u64,
    pub first_rejection: Option<String>,
    /// Scalar and command messages seen (not drawn: the states carry the same numbers).
    pub other: u64,
    /// A warning about the sink (e.g. no viewer), printed once.
    pub sink_warning: Option<String>,
}

/// A running bridge: its node runs on a thread of its own (own DDS participant, own runtime) and
/// draws on another, so neither the solver nor the rig ever waits for Rerun.
pub struct BridgeHandle {
    /// `None` once finished (by `finish`, or on drop: an early return still closes the sink).
    #[cfg(feature = "rerun")]
    inner: Option<bridge::Running>,
    ready: watch::Receiver<bool>,
    sink: RerunSink,
}

impl BridgeHandle {
    /// Opens the sink (an .rrd that cannot be created fails here, before any node starts) and
    /// starts the bridge node.
    pub fn start(sink: &RerunSink, options: &BridgeOptions) -> Result<Self, VizError> {
        #[cfg(feature = "rerun")]
        {
            let (inner, ready) = bridge::Running::start(sink, options)?;
            Ok(Self { inner: Some(inner), ready, sink: sink.clone() })
        }
        #[cfg(not(feature = "rerun"))]
        {
            let _ = (sink, options);
            Err(VizError::NotBuilt)
        }
    }

    /// Turns true once the bridge's reader of the solver's states has matched a publisher (a rig
    /// can wait for it before its first command, as for the recorder).
    pub fn ready(&self) -> watch::Receiver<bool> {
        self.ready.clone()
    }

    pub fn sink(&self) -> &RerunSink {
        &self.sink
    }

    /// Stops the node after it has drained what is in flight, flushes the recording, closes the
    /// sink and prints the report on stderr. Bounded: a sink that cannot flush (no viewer) is
    /// given up with a warning, never waited for.
    pub fn finish(self) -> Result<BridgeReport, VizError> {
        #[cfg(feature = "rerun")]
        {
            let mut handle = self;
            let inner = handle.inner.take().ok_or_else(|| VizError::Node("finished twice".into()))?;
            let report = inner.finish()?;
            print_report(&handle.sink, &report);
            Ok(report)
        }
        #[cfg(not(feature = "rerun"))]
        {
            Err(VizError::NotBuilt)
        }
    }
}

impl Drop for BridgeHandle {
    fn drop(&mut self) {
        #[cfg(feature = "rerun")]
        if let Some(inner) = self.inner.take() {
            let _ = inner.finish();
        }
    }
}

impl RerunArgs {
    /// The bridge for `--rerun`, if given: the one call a command that runs or replays the rig
    /// makes before its nodes start (then `ready()` for its rig's gate, `finish()` at the end).
    pub fn start(
        &self,
        participant: ParticipantOptions,
        namespace: &str,
        recording_name: &str,
        topics: BridgeTopics,
    ) -> Result<Option<BridgeHandle>, VizError> {
        let Some(sink) = &self.rerun else { return Ok(None) };
        let options = BridgeOptions {
            participant,
            namespace: namespace.to_owned(),
            topics,
            recording_name: recording_name.to_owned(),
            commands: Vec::new(),
        };
        BridgeHandle::start(sink, &options).map(Some)
    }
}

/// One shape of a gallery .rrd ([`write_gallery_rrd`]): a meridian `radius(z)` (in `a`, the
/// whole cylinder) revolved about its axis, one colour per node, placed at `offset` (`x` along
/// the axes, `y` across them, in `a`) and labelled.
#[derive(Debug, Clone, PartialEq)]
pub struct GalleryShape {
    pub label: String,
    pub z: Vec<f64>,
    pub radius: Vec<f64>,
    pub colors: Vec<[u8; 4]>,
    pub offset: [f64; 2],
}

/// Whether this build can write .rrd files (the cargo feature `rerun`).
pub const RERUN_BUILT: bool = cfg!(feature = "rerun");

/// Writes `shapes` as one static 3-D picture, with `caption` (markdown) beside it, into the
/// .rrd `path` (its folder created). Without the feature `rerun`: [`VizError::NotBuilt`].
pub fn write_gallery_rrd(
    path: &Path,
    recording_name: &str,
    shapes: &[GalleryShape],
    caption: &str,
) -> Result<(), VizError> {
    #[cfg(feature = "rerun")]
    {
        gallery::write(path, recording_name, shapes, caption)
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (path, recording_name, shapes, caption);
        Err(VizError::NotBuilt)
    }
}

/// Waits until `gate` (e.g. [`BridgeHandle::ready`]) is open, for at most `timeout`; `false` if
/// it did not open (the caller goes on: a bridge that missed the first states is no failure).
pub async fn wait_until_open(gate: Option<watch::Receiver<bool>>, timeout: std::time::Duration) -> bool {
    match gate {
        None => true,
        Some(mut gate) => {
            matches!(tokio::time::timeout(timeout, gate.wait_for(|open| *open)).await, Ok(Ok(_)))
        }
    }
}

/// Prints the bridge's report on stderr (as the recorder does; a sink warning was printed when
/// it happened).
#[cfg_attr(not(feature = "rerun"), allow(dead_code))]
fn print_report(sink: &RerunSink, report: &BridgeReport) {
    let delivery = match &report.sink_warning {
        None => format!("drawn to {sink}"),
        Some(_) => format!("drawn, but not delivered to {sink} (see the warning above)"),
    };
    eprintln!(
        "rerun: {} states ({} errors), {} profiles {delivery}{}",
        report.states,
        report.errors,
        report.profiles,
        match &report.first_rejection {
            Some(reason) => format!("; {} messages not drawn, first: {reason}", report.rejected),
            None => String::new(),
        }
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinks_parse_and_bad_ones_are_named() {
        assert_eq!("connect".parse::<RerunSink>().unwrap(), RerunSink::Connect(DEFAULT_CONNECT_URL.into()));
        assert_eq!(
            "connect=rerun+http://127.0.0.1:9000/proxy".parse::<RerunSink>().unwrap(),
            RerunSink::Connect("rerun+http://127.0.0.1:9000/proxy".into())
        );
        assert_eq!("save=out/run.rrd".parse::<RerunSink>().unwrap(), RerunSink::Save("out/run.rrd".into()));
        for (bad, says) in [
            ("save", "needs a file"),
            ("save=", "needs a file"),
            ("connect=http://x", "not a Rerun viewer address"),
            ("spawn", "not a Rerun sink"),
        ] {
            let message = bad.parse::<RerunSink>().unwrap_err();
            assert!(message.contains(says), "{bad}: {message}");
        }
    }

    #[test]
    fn a_scene_value_is_off_or_a_sink() {
        assert_eq!(RerunSink::parse_optional(" off ").unwrap(), None);
        assert_eq!(RerunSink::parse_optional("save=a.rrd").unwrap(), Some(RerunSink::Save("a.rrd".into())));
        assert!(RerunSink::parse_optional("offf").unwrap_err().contains("not a Rerun sink"));
    }
}
