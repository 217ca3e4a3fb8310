//! The DDS participant, configured as ROS 2's own environment variables say: ros2-client
//! reads none of them itself (its `Context::new()` is domain 0 on every network).

use anyhow::Context as _;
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
        check_rmw(var("RMW_IMPLEMENTATION").as_deref().unwrap_or(""))?;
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
        let participant = b.build().context("cannot create the DDS participant")?;
        Context::from_domain_participant(participant).context("cannot create the ROS 2 context")
    }
}

/// The DDS middlewares of ROS 2: they all speak RTPS, so a node on any of them sees
/// arm-ros2.
const DDS_RMWS: [&str; 4] = [
    "rmw_fastrtps_cpp",
    "rmw_fastrtps_dynamic_cpp",
    "rmw_cyclonedds_cpp",
    "rmw_connextdds",
];

/// `RMW_IMPLEMENTATION` as the ROS 2 machine sets it: a DDS one (or none, DDS being the
/// default) is this node's; rmw_zenoh is arm-zenoh's, said by name rather than starting a
/// node nobody on that middleware would see.
fn check_rmw(rmw: &str) -> Result<(), String> {
    match rmw {
        "" => Ok(()),
        r if DDS_RMWS.contains(&r) => Ok(()),
        "rmw_zenoh_cpp" => Err(
            "RMW_IMPLEMENTATION=rmw_zenoh_cpp: arm-ros2 speaks DDS only \
             (ros2-client's Zenoh backend names no message type hash, which rmw_zenoh matches on: \
             docs/ros2.md); for rmw_zenoh run arm-zenoh, which publishes /joint_states and \
             follows /arm/joint_trajectory on rmw_zenoh's wire, or unset RMW_IMPLEMENTATION \
             for DDS"
                .into(),
        ),
        other => Err(format!(
            "RMW_IMPLEMENTATION={other:?} is not a middleware arm-ros2 speaks: one of {} \
             (DDS, all one wire), or unset",
            DDS_RMWS.join(", ")
        )),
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

    #[test]
    fn dds_middlewares_are_taken_and_rmw_zenoh_is_sent_to_arm_zenoh() {
        for rmw in ["rmw_fastrtps_cpp", "rmw_cyclonedds_cpp", ""] {
            assert!(env(&[("RMW_IMPLEMENTATION", rmw)]).is_ok(), "{rmw}");
        }
        let zenoh = env(&[("RMW_IMPLEMENTATION", "rmw_zenoh_cpp")]).unwrap_err();
        assert!(zenoh.contains("run arm-zenoh"), "{zenoh}");
        let other = env(&[("RMW_IMPLEMENTATION", "rmw_foo")]).unwrap_err();
        assert!(other.contains("\"rmw_foo\"") && other.contains("rmw_fastrtps_cpp"));
    }
}
