//! The bridge's live sink: Rerun's gRPC sink, guarded so a missing viewer never blocks.
//!
//! Rerun's own gRPC client keeps retrying to connect and, until it has, takes no messages off its
//! 100-message queue: with no viewer, the SDK's pipeline fills within about a second of logging,
//! then `log` blocks, and dropping the recording waits forever for the queue to drain. This sink
//! holds messages itself while the client connects, hands them over (in order) once it is
//! connected, and after [`CONNECT_GRACE`] without a viewer, or once the viewer has gone, drops
//! everything with one warning. So `send` and `flush_blocking` are bounded and the recording
//! always shuts down.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rerun::log::{ChunkBatcherConfig, LogMsg};
use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};

/// How long a viewer may take to accept the connection (the SDK's own flush gives up after 5 s).
pub const CONNECT_GRACE: Duration = Duration::from_secs(5);

enum Mode {
    /// Not connected yet: messages are held here.
    Waiting {
        since: Instant,
        held: Vec<LogMsg>,
    },
    Live,
    /// No viewer (or it went away): messages are dropped.
    Dropping,
}

/// See the module documentation. `warning` is shared with the bridge for its report;
/// `finishing` is set by the bridge before its last flush, the only one that waits for a viewer
/// still connecting (the SDK also flushes when the sink is installed: that one must not wait).
pub struct GuardedGrpcSink {
    inner: GrpcSink,
    url: String,
    mode: Mutex<Mode>,
    warning: Arc<Mutex<Option<String>>>,
    finishing: Arc<AtomicBool>,
}

impl GuardedGrpcSink {
    pub fn new(
        url: &str,
        warning: Arc<Mutex<Option<String>>>,
        finishing: Arc<AtomicBool>,
    ) -> Result<Self, String> {
        let uri = url.parse().map_err(|e| format!("'{url}' is not a Rerun viewer address: {e}"))?;
        Ok(Self {
            inner: GrpcSink::new(uri),
            url: url.to_owned(),
            mode: Mutex::new(Mode::Waiting { since: Instant::now(), held: Vec::new() }),
            warning,
            finishing,
        })
    }

    fn warn(&self, text: String) {
        let mut warning = self.warning.lock().unwrap_or_else(|e| e.into_inner());
        if warning.is_none() {
            log::warn!("rerun: warning: {text}");
            *warning = Some(text);
        }
    }

    /// Moves the mode on from the client's connection state; called with the mode locked.
    fn advance(&self, mode: &mut Mode) {
        let status = self.inner.status();
        match (&mut *mode, status) {
            (Mode::Waiting { held, .. }, GrpcSinkConnectionState::Connected) => {
                for message in held.drain(..) {
                    self.inner.send(message);
                }
                *mode = Mode::Live;
            }
            (Mode::Waiting { since, .. }, GrpcSinkConnectionState::Connecting { .. })
                if since.elapsed() >= CONNECT_GRACE =>
            {
                self.warn(format!(
                    "no Rerun viewer at {} within {} s; the run goes on without drawing \
                     (start `rerun` first, or use --rerun save=FILE.rrd)",
                    self.url,
                    CONNECT_GRACE.as_secs()
                ));
                *mode = Mode::Dropping;
            }
            (Mode::Waiting { .. } | Mode::Live, GrpcSinkConnectionState::Disconnected(reason)) => {
                let why = match reason {
                    Ok(()) => "closed".to_owned(),
                    Err(e) => e.to_string(),
                };
                self.warn(format!(
                    "the connection to the Rerun viewer at {} ended ({why}); the run goes on without drawing",
                    self.url
                ));
                *mode = Mode::Dropping;
            }
            _ => {}
        }
    }
}

impl LogSink for GuardedGrpcSink {
    fn send(&self, message: LogMsg) {
        let mut mode = self.mode.lock().unwrap_or_else(|e| e.into_inner());
        self.advance(&mut mode);
        match &mut *mode {
            Mode::Waiting { held, .. } => held.push(message),
            // Connected: the client drains its queue, so this blocks only while a slow viewer
            // catches up (backpressure on the bridge's drawing thread, never on the nodes).
            Mode::Live => self.inner.send(message),
            Mode::Dropping => {}
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        let start = Instant::now();
        loop {
            {
                let mut mode = self.mode.lock().unwrap_or_else(|e| e.into_inner());
                self.advance(&mut mode);
                match &*mode {
                    Mode::Live => {
                        drop(mode);
                        return self.inner.flush_blocking(timeout.saturating_sub(start.elapsed()));
                    }
                    Mode::Dropping => return Ok(()),
                    // Held until the viewer connects (or the grace ends); only the last flush waits.
                    Mode::Waiting { .. } if !self.finishing.load(Ordering::Relaxed) => return Ok(()),
                    Mode::Waiting { .. } => {}
                }
            }
            if start.elapsed() >= timeout {
                return Err(SinkFlushError::Timeout);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        self.inner.default_batcher_config()
    }
}
