//! ROS 2 on the same wire: `sensor_msgs/msg/JointState` on `/joint_states` exactly as
//! rmw_zenoh_cpp (Jazzy ≥ 0.2.4, Kilted, Rolling) publishes a topic, so that a ROS 2
//! machine with `RMW_IMPLEMENTATION=rmw_zenoh_cpp` on the same router sees the arm without a
//! bridge of its own. docs/ros2.md cites the rmw_zenoh_cpp source each format follows.

use armd_client::clock::WallClock;
use armd_ipc_types::State;
use armd_plan::ros::msgs::{Header, Time};
use serde::Serialize;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::{Session, Wait};

/// `rosidl`'s RIHS01 hash of `sensor_msgs/msg/JointState` (unchanged since Iron).
pub const JOINT_STATE_HASH: &str =
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
/// rmw_zenoh's mangled DDS name of the type.
pub const JOINT_STATE_TYPE: &str = "sensor_msgs::msg::dds_::JointState_";
/// The ROS 2 node the bridge appears as, in namespace `/`.
pub const NODE: &str = "arm_zenoh";
/// The joints' names in every message.
pub use armd_plan::ros::JOINTS;
/// rmw_zenoh's QoS field of a token: reliable, volatile (written out: rmw_zenoh's default
/// durability changed in Jazzy 0.2.3, an explicit 2 reads the same in every version),
/// keep-last 10, everything else the default (an empty slot).
const QOS: &str = ":2:,10:,:,:,,";

/// The CDR bytes (with the little-endian encapsulation header) of the JointState of `s`:
/// q, the filtered q̇ and the saturated torque, stamped `stamp_ns` (ns since the epoch:
/// the system-clock instant of the sample, as tf2 and RViz expect).
pub fn joint_state(s: &State, stamp_ns: i64) -> Vec<u8> {
    let msg = JointState {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            // As arm-ros2's and joint_state_broadcaster's.
            frame_id: "base_link".to_string(),
        },
        name: &JOINTS,
        position: &s.q,
        velocity: &s.qd,
        effort: &s.tau,
    };
    cdr::serialize::<_, _, cdr::CdrLe>(&msg, cdr::Infinite).expect("a JointState always serializes")
}

/// Slices, not arrays: ROS's `string[]` and `float64[]` are sequences (a length, then the
/// items), which is how serde's CDR writes a slice; an array would go without the length.
#[derive(Serialize)]
struct JointState<'a> {
    header: Header,
    name: &'a [&'a str],
    position: &'a [f64],
    velocity: &'a [f64],
    effort: &'a [f64],
}

/// rmw_zenoh's `/` → `%` in a token's names.
fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The liveliness token of the bridge's node.
pub fn node_token(domain: u32, zid: &str) -> String {
    format!("@ros2_lv/{domain}/{zid}/0/0/NN/%/%/{NODE}")
}

/// The liveliness token of a publisher (`MP`) or subscription (`MS`) of the node.
pub fn entity_token(
    domain: u32,
    zid: &str,
    id: u32,
    kind: &str,
    topic: &str,
    ty: &str,
    hash: &str,
) -> String {
    format!(
        "@ros2_lv/{domain}/{zid}/0/{id}/{kind}/%/%/{NODE}/{}/{ty}/{hash}/{QOS}",
        mangle(topic)
    )
}

/// The data key of a topic: the domain, the name without its leading `/`, type, hash.
pub fn topic_key(domain: u32, topic: &str, ty: &str, hash: &str) -> String {
    format!("{domain}/{}/{ty}/{hash}", topic.trim_matches('/'))
}

/// The 33-byte attachment rmw_zenoh requires on every sample: sequence number and source
/// time (ns since the UNIX epoch), i64 little-endian, then the GID as a 16-byte sequence
/// (zenoh-ext's serialization: a LEB128 length, 0x10, then the bytes).
pub fn attachment(seq: i64, unix_ns: i64, gid: &[u8; 16]) -> [u8; 33] {
    let mut a = [0u8; 33];
    a[..8].copy_from_slice(&seq.to_le_bytes());
    a[8..16].copy_from_slice(&unix_ns.to_le_bytes());
    a[16] = 16;
    a[17..].copy_from_slice(gid);
    a
}

/// rmw_zenoh's GID of an entity: XXH3-128 of its liveliness token, little-endian.
pub fn gid(token: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(token.as_bytes()).to_le_bytes()
}

/// The bridge's ROS 2 publisher of `/joint_states`.
pub struct Ros2 {
    publisher: Publisher<'static>,
    _tokens: [LivelinessToken; 2],
    gid: [u8; 16],
    seq: i64,
    clock: WallClock,
}

impl Ros2 {
    pub fn new(session: &Session, domain: u32) -> anyhow::Result<Self> {
        let zid = session.zid().to_string();
        let topic = "/joint_states";
        let key = topic_key(domain, topic, JOINT_STATE_TYPE, JOINT_STATE_HASH);
        let publisher_token = entity_token(
            domain,
            &zid,
            1,
            "MP",
            topic,
            JOINT_STATE_TYPE,
            JOINT_STATE_HASH,
        );
        let declare = |k: String| {
            session
                .liveliness()
                .declare_token(k.clone())
                .wait()
                .map_err(|e| anyhow::anyhow!("cannot declare `{k}`: {e}"))
        };
        let publisher = session
            .declare_publisher(key.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("cannot publish on `{key}`: {e}"))?;
        Ok(Self {
            publisher,
            gid: gid(&publisher_token),
            _tokens: [
                declare(node_token(domain, &zid))?,
                declare(publisher_token)?,
            ],
            seq: 0,
            clock: WallClock::new(),
        })
    }

    /// Publishes the JointState of `s`.
    pub fn publish(&mut self, s: &State) {
        self.seq += 1;
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as i64);
        // Fails only while the session closes; the bridge's loop sees the stop next.
        let _ = self
            .publisher
            .put(joint_state(s, self.clock.stamp_ns(s.t_ns)))
            .attachment(attachment(self.seq, now, &self.gid).to_vec())
            .wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The research's reference message, serialized by rosbags 0.11.9 (docs/ros2.md):
    /// names joint1..3, position 0.1, 0.2, 0.3, empty velocity and effort, stamp 1 s 2 ns.
    const ROSBAGS_JOINT_STATE: &str = "000100000100000002000000010000000000000003000000\
        070000006a6f696e74310000070000006a6f696e74320000070000006a6f696e7433000003000000\
        000000009a9999999999b93f9a9999999999c93f333333333333d33f0000000000000000";

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    #[test]
    fn the_cdr_of_a_joint_state_is_byte_for_byte_what_rosbags_writes() {
        let msg = JointState {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: String::new(),
            },
            name: &JOINTS,
            position: &[0.1, 0.2, 0.3],
            velocity: &[],
            effort: &[],
        };
        let b = cdr::serialize::<_, _, cdr::CdrLe>(&msg, cdr::Infinite).unwrap();
        assert_eq!(hex(&b), ROSBAGS_JOINT_STATE);
    }

    #[test]
    fn keys_tokens_and_attachment_follow_rmw_zenoh() {
        assert_eq!(
            topic_key(0, "/joint_states", JOINT_STATE_TYPE, JOINT_STATE_HASH),
            "0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
        );
        let zid = "49fdeed06bdfb6ede8427f5c0ee90248";
        assert_eq!(
            node_token(0, zid),
            format!("@ros2_lv/0/{zid}/0/0/NN/%/%/arm_zenoh")
        );
        let t = entity_token(7, zid, 1, "MS", "/arm/joint_trajectory", "T_", "H");
        assert_eq!(
            t,
            format!(
                "@ros2_lv/7/{zid}/0/1/MS/%/%/arm_zenoh/%arm%joint_trajectory/T_/H/:2:,10:,:,:,,"
            )
        );
        // The research's example: seq 1, ts 1700000000123456789 and its GID, as a Python
        // zenoh-ext z_serialize((Int64, Int64, bytes)) wrote them.
        let g: [u8; 16] = [
            0x8d, 0xe6, 0x9d, 0x6d, 0xe8, 0xcd, 0xc5, 0x69, 0x15, 0x0a, 0x9c, 0x1f, 0x22, 0x61,
            0xde, 0x79,
        ];
        assert_eq!(
            hex(&attachment(1, 1_700_000_000_123_456_789, &g)),
            "010000000000000015cd853dfe9c9717108de69d6de8cdc569150a9c1f2261de79"
        );
    }

    #[test]
    fn the_gid_is_xxh3_128_of_the_token_as_rmw_zenoh_computes_it() {
        // rmw_zenoh's own simplified XXH3, compiled from its source, gave this GID for the
        // research's MP token (zid 49fd…, node `armd`); docs/ros2.md.
        let token = "@ros2_lv/0/49fdeed06bdfb6ede8427f5c0ee90248/0/1/MP/%/%/armd/%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e/::,10:,:,:,,";
        assert_eq!(hex(&gid(token)), "8de69d6de8cdc569150a9c1f2261de79");
    }
}
