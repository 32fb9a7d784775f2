//! Shared by the tests that open DDS participants.

#![allow(dead_code)]

/// Stops a DDS test that is not inside a loopback-only network namespace: DDS discovery
/// multicasts on every interface it may use, and no test traffic may leave the machine.
/// (`/proc/self/net/dev` lists the interfaces of this process's own network namespace.)
pub fn require_loopback_only_network() {
    let dev = std::fs::read_to_string("/proc/self/net/dev").unwrap_or_default();
    let others: Vec<&str> = dev
        .lines()
        .skip(2)
        .filter_map(|line| line.split(':').next())
        .map(str::trim)
        .filter(|name| *name != "lo")
        .collect();
    assert!(
        others.is_empty(),
        "this DDS test must run in a loopback-only network namespace, but it sees {others:?}; run \
         `cargo test --release --no-run` and then `/work/shared/bin/lo-netns cargo test --release` \
         (or `unshare -n` as .ci/run does)"
    );
}
