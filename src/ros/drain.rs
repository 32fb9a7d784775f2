//! Stopping a listening node without losing what is still in flight.

use std::time::{Duration, Instant};

/// After a stop request a listening node (recorder, Rerun bridge) keeps reading until no message
/// came for `idle`, or `max` has passed. `idle` is longer than RustDDS's reliable-repair round (a
/// sample lost on a loaded loopback comes back with the writer's next heartbeat, up to about a
/// second later), so a quiet gap before a repaired tail does not end the reading early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Drain {
    pub idle: Duration,
    pub max: Duration,
}

impl Default for Drain {
    fn default() -> Self {
        Self { idle: Duration::from_millis(1200), max: Duration::from_secs(5) }
    }
}

/// Where a node is in its drain.
#[derive(Debug, Clone, Copy)]
pub struct Draining {
    drain: Drain,
    stopping: Option<Instant>,
    last_message: Instant,
}

impl Draining {
    pub fn new(drain: Drain) -> Self {
        Self { drain, stopping: None, last_message: Instant::now() }
    }

    /// The stop request has come (the drain's clock starts).
    pub fn stop(&mut self) {
        self.stopping.get_or_insert_with(Instant::now);
    }

    pub fn is_stopping(&self) -> bool {
        self.stopping.is_some()
    }

    /// A message came.
    pub fn message(&mut self) {
        self.last_message = Instant::now();
    }

    /// Stopping, and quiet for `idle` or stopping for `max`.
    pub fn is_done(&self) -> bool {
        self.stopping.is_some_and(|since| {
            self.last_message.elapsed() >= self.drain.idle || since.elapsed() >= self.drain.max
        })
    }
}
