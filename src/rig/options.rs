//! How the rig waits: its discovery, settle and answer timeouts, their defaults and limits, in
//! one place for the `rig` flags, the scene's `[ros]` keys and the nodes.

use std::time::Duration;

use crate::numfmt::Short;

/// Seconds the rig waits for the solver to be discovered (`--discovery-timeout`,
/// `[ros] discovery_timeout_s`).
pub const DEFAULT_DISCOVERY_TIMEOUT_S: f64 = 15.0;
/// Seconds the rig waits for each answer (`--answer-timeout`, `[ros] answer_timeout_s`).
pub const DEFAULT_ANSWER_TIMEOUT_S: f64 = 10.0;
/// Seconds the rig waits after discovery before the first command (`--settle`,
/// `[ros] settle_s`).
pub const DEFAULT_SETTLE_S: f64 = 1.0;

/// The longest settle the rig takes, in s: the settle covers RustDDS's late-joiner delay (about
/// 1 s); a minute is generous, and `1e300` is a typo.
pub const MAX_SETTLE_S: f64 = 60.0;
/// The longest discovery or answer timeout, in s (a day: a slow FEM command fits, `1e20` does
/// not, and every value converts to a `Duration`).
pub const MAX_TIMEOUT_S: f64 = 86_400.0;

/// A rig wait given in seconds that is not one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} must be a number of seconds from 0 to {}, got {}", Short(*max), Short(*value))]
pub struct WaitError {
    pub name: &'static str,
    pub value: f64,
    pub max: f64,
}

/// `value` seconds as a `Duration`, if it is finite and within `[0, max]`.
pub fn wait_seconds(name: &'static str, value: f64, max: f64) -> Result<Duration, WaitError> {
    if value.is_finite() && (0.0..=max).contains(&value) {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(WaitError { name, value, max })
    }
}

/// How the rig waits.
#[derive(Debug, Clone, PartialEq)]
pub struct RigOptions {
    /// How long to wait for the solver to be discovered.
    pub discovery_timeout: Duration,
    /// Extra wait after both directions matched: RustDDS can report a match before the remote
    /// reader accepts samples, and a volatile sample sent then is lost (a late-joiner effect).
    pub settle: Duration,
    /// How long to wait for each answer.
    pub answer_timeout: Duration,
    /// Commands in flight: 1 is the quasi-static protocol; more pipelines (benchmarks). At most
    /// [`COMMAND_STATE_DEPTH`](crate::ros::COMMAND_STATE_DEPTH), so no reliable sample is overwritten before it is acknowledged.
    pub window: usize,
}

impl RigOptions {
    /// The quasi-static options from seconds, each checked against [`MAX_TIMEOUT_S`] or
    /// [`MAX_SETTLE_S`]; `names` are what the caller calls the three (flags or scene keys), in
    /// the order discovery timeout, answer timeout, settle.
    pub fn from_seconds(
        discovery_timeout: f64,
        answer_timeout: f64,
        settle: f64,
        names: [&'static str; 3],
    ) -> Result<Self, WaitError> {
        Ok(Self {
            discovery_timeout: wait_seconds(names[0], discovery_timeout, MAX_TIMEOUT_S)?,
            answer_timeout: wait_seconds(names[1], answer_timeout, MAX_TIMEOUT_S)?,
            settle: wait_seconds(names[2], settle, MAX_SETTLE_S)?,
            window: 1,
        })
    }
}

impl Default for RigOptions {
    fn default() -> Self {
        Self {
            discovery_timeout: Duration::from_secs_f64(DEFAULT_DISCOVERY_TIMEOUT_S),
            settle: Duration::from_secs_f64(DEFAULT_SETTLE_S),
            answer_timeout: Duration::from_secs_f64(DEFAULT_ANSWER_TIMEOUT_S),
            window: 1,
        }
    }
}
