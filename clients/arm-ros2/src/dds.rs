//! The DDS participant, configured as ROS 2's own environment variables say: ros2-client
//! reads none of them itself (its `Context::new()` is domain 0 on every network).

use ros2_client::Context;
use rustdds::DomainParticipantBuilder;
use std::net::{IpAddr, Ipv4Addr};

/// What the environment asks of the participant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Env {
    pub domain_id: u16,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (Jazzy) or `ROS_LOCALHOST_ONLY=1` (its
    /// deprecated predecessor): loopback only, no multicast on any other interface.
    pub localhost_only: bool,
}

impl Env {
    pub fn from_process() -> Result<Self, String> {
        Self::from_vars(|k| std::env::var(k).ok())
    }

    /// From `var`, which returns a variable's value; every value that ROS 2 would refuse is
    /// refused here too, by name.
    pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> Result<Self, String> {
        // ROS 2 allows 0..=232 on Linux (the port arithmetic of the DDS spec overflows above).
        let domain_id = match var("ROS_DOMAIN_ID").filter(|v| !v.is_empty()) {
            None => 0,
            Some(v) => match v.trim().parse::<u16>() {
                Ok(d) if d <= 232 => d,
                _ => return Err(format!("ROS_DOMAIN_ID must be 0..=232, got {v:?}")),
            },
        };
        let range = var("ROS_AUTOMATIC_DISCOVERY_RANGE").unwrap_or_default();
        let localhost_only = match range.as_str() {
            "LOCALHOST" => true,
            "" | "SUBNET" | "SYSTEM_DEFAULT" => var("ROS_LOCALHOST_ONLY").as_deref() == Some("1"),
            "OFF" => {
                return Err(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF (static peers) is not supported".into(),
                )
            }
            other => {
                return Err(format!(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE must be LOCALHOST, SUBNET, OFF or \
                     SYSTEM_DEFAULT, got {other:?}"
                ))
            }
        };
        Ok(Self {
            domain_id,
            localhost_only,
        })
    }

    /// The ROS 2 context on its own participant.
    pub fn context(&self) -> anyhow::Result<Context> {
        let mut b = DomainParticipantBuilder::new(self.domain_id);
        if self.localhost_only {
            b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
        }
        let participant = b
            .build()
            .map_err(|e| anyhow::anyhow!("cannot create the DDS participant: {e:?}"))?;
        Context::from_domain_participant(participant)
            .map_err(|e| anyhow::anyhow!("cannot create the ROS 2 context: {e:?}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(pairs: &[(&str, &str)]) -> Result<Env, String> {
        Env::from_vars(|k| {
            pairs
                .iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        })
    }

    #[test]
    fn the_ros_variables_choose_domain_and_range_and_bad_ones_are_named() {
        assert_eq!(
            env(&[]),
            Ok(Env {
                domain_id: 0,
                localhost_only: false
            })
        );
        let local = env(&[
            ("ROS_DOMAIN_ID", "78"),
            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        ]);
        assert_eq!(
            local,
            Ok(Env {
                domain_id: 78,
                localhost_only: true
            })
        );
        assert!(env(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap().localhost_only);
        assert!(env(&[("ROS_DOMAIN_ID", "233")])
            .unwrap_err()
            .contains("ROS_DOMAIN_ID"));
        assert!(env(&[("ROS_DOMAIN_ID", "x")])
            .unwrap_err()
            .contains("\"x\""));
        let bad = env(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "lan")]).unwrap_err();
        assert!(bad.contains("ROS_AUTOMATIC_DISCOVERY_RANGE"), "{bad}");
    }
}
