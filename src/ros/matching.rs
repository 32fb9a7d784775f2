//! Waiting for a publisher's or subscription's first match, without lost wake-ups.
//!
//! ros2-client's `wait_for_subscription` / `wait_for_publisher` futures learn of a match from a
//! bounded event channel (8 events) that drops events when it is full, and then wait for the next
//! match event. A discovery burst (four nodes with their parameter services and `/rosout`
//! announce a few dozen endpoints at once) can fill it before the waiting task runs, and if the
//! dropped event was the awaited match, no later event may ever come: a run once waited its whole
//! 60 s discovery timeout for a recorder whose readers had all matched. [`until_matched`] re-arms
//! the wait every [`REARM`]: a fresh future reads the match state itself first.

use std::future::Future;
use std::time::Duration;

/// How long one armed wait is trusted before the match state is read again.
pub const REARM: Duration = Duration::from_millis(100);

/// Resolves once the future that `wait` makes resolves; a new one is made every [`REARM`].
/// `wait` is e.g. `|| publisher.wait_for_subscription(node)`.
pub async fn until_matched<F: Future<Output = ()>>(mut wait: impl FnMut() -> F) {
    while tokio::time::timeout(REARM, wait()).await.is_err() {}
}
