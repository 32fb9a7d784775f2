//! The DDS participant of one node, built by hand: `ros2_client::Context::new` always joins
//! domain 0 and every interface, so it honours neither `ROS_DOMAIN_ID` nor
//! `ROS_AUTOMATIC_DISCOVERY_RANGE`.

use std::net::Ipv4Addr;

use ros2_client::Context;
use ros2_client::dds::rustdds::DomainParticipantBuilder;

use super::RosError;

/// The highest domain id whose RTPS ports (7400 + 250 id + ...) still fit in 16 bits.
pub const MAX_DOMAIN_ID: u16 = 232;

/// Which DDS domain a participant joins and which networks it uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParticipantOptions {
    pub domain_id: u16,
    /// Send, join multicast and advertise locators on 127.0.0.1 only.
    pub localhost_only: bool,
}

impl ParticipantOptions {
    /// `ROS_DOMAIN_ID` (default 0) and `ROS_AUTOMATIC_DISCOVERY_RANGE` (`LOCALHOST` means
    /// loopback only; the deprecated `ROS_LOCALHOST_ONLY=1` too), or'ed with the
    /// `--localhost-only` flag. A malformed value is an error, not silently domain 0.
    pub fn from_env(localhost_only_flag: bool) -> Result<Self, RosError> {
        let var =
            |name: &str| std::env::var(name).ok().map(|v| v.trim().to_owned()).filter(|v| !v.is_empty());
        let domain_id = match var("ROS_DOMAIN_ID") {
            None => 0,
            Some(text) => parse_domain_id(&text)?,
        };
        let range_localhost = match var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref() {
            None | Some("SUBNET") | Some("SYSTEM_DEFAULT") => false,
            Some("LOCALHOST") => true,
            Some(other) => {
                return Err(RosError::DiscoveryRange { value: other.to_owned() });
            }
        };
        let legacy_localhost = var("ROS_LOCALHOST_ONLY").as_deref() == Some("1");
        Ok(Self { domain_id, localhost_only: localhost_only_flag || range_localhost || legacy_localhost })
    }
}

/// A ROS domain id: an integer in `0..=232`.
pub fn parse_domain_id(text: &str) -> Result<u16, RosError> {
    match text.trim().parse::<u16>() {
        Ok(id) if id <= MAX_DOMAIN_ID => Ok(id),
        _ => Err(RosError::DomainId { value: text.to_owned() }),
    }
}

/// One node's Context (one DDS participant, with its discovery and event-loop threads).
pub fn make_context(options: ParticipantOptions) -> Result<Context, RosError> {
    let mut builder = DomainParticipantBuilder::new(options.domain_id);
    if options.localhost_only {
        builder = builder.with_only_networks([Ipv4Addr::LOCALHOST]);
    }
    let participant = builder.build().map_err(|e| RosError::dds("creating the DDS participant", e))?;
    Context::from_domain_participant(participant).map_err(|e| RosError::dds("creating the ROS 2 context", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids_are_checked() {
        assert_eq!(parse_domain_id(" 42 ").unwrap(), 42);
        assert_eq!(parse_domain_id("232").unwrap(), 232);
        for bad in ["233", "-1", "x", "", "1.5"] {
            let message = parse_domain_id(bad).unwrap_err().to_string();
            assert!(message.contains("ROS_DOMAIN_ID"), "{message}");
        }
    }
}
