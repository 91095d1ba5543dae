//! How ROS 2's `rmw_zenoh` lays a ROS 2 graph out on Zenoh, as SANS follows it: the layout
//! of `rmw_zenoh` 0.2.4-0.2.5 (ROS 2 Jazzy; `github.com/ros2/rmw_zenoh`, `docs/design.md` and
//! `rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`, `attachment_helpers.cpp`).
//!
//! - A topic's data is on `<domain>/<topic without its outer slashes>/<DDS type
//!   name>/<RIHS01 type hash>`, CDR with its encapsulation header, no Zenoh encoding.
//! - Every message carries a 33-byte attachment: sequence number (i64, from 1), source
//!   timestamp (i64 ns since the UNIX epoch), then the publisher's 16-byte GID after
//!   its length byte `0x10`, all little-endian.
//! - Nodes, publishers and subscriptions are announced by liveliness tokens under
//!   `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/<namespace>/
//!   <node>[/<topic>/<type>/<hash>/<qos>]`, every `/` inside a field written `%`.

/// A ROS 2 message type as `rmw_zenoh` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RosType {
    /// `pkg/msg/Name`.
    pub name: &'static str,
    /// `pkg::msg::dds_::Name_`.
    pub dds: &'static str,
    /// The type description's hash (REP 2011), Jazzy's.
    pub hash: &'static str,
}

/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: RosType = RosType {
    name: "geometry_msgs/msg/PoseStamped",
    dds: "geometry_msgs::msg::dds_::PoseStamped_",
    hash: "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
};

/// `geometry_msgs/msg/Twist`.
pub const TWIST: RosType = RosType {
    name: "geometry_msgs/msg/Twist",
    dds: "geometry_msgs::msg::dds_::Twist_",
    hash: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
};

/// `std_msgs/msg/Float64`.
pub const FLOAT64: RosType = RosType {
    name: "std_msgs/msg/Float64",
    dds: "std_msgs::msg::dds_::Float64_",
    hash: "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a",
};

/// The history depth of every SANS topic (reliable, volatile, keep last 10: rclpy's
/// `create_publisher(..., 10)`).
pub const QOS_DEPTH: u32 = 10;

/// A reliable, volatile, keep-last-`depth` quality of service as `rmw_zenoh`'s
/// `qos_to_keyexpr` writes it: only what differs from its defaults (reliable, volatile,
/// keep last 42), so `::,10:,:,:,,` for SANS's depth of 10.
#[must_use]
pub fn qos(depth: u32) -> String {
    if depth == 42 { "::,:,:,:,,".to_string() } else { format!("::,{depth}:,:,:,,") }
}

/// The key expression of a topic's data.
#[must_use]
pub fn topic_key(domain: u32, topic: &str, ty: &RosType) -> String {
    format!("{domain}/{}/{}/{}", topic.trim_matches('/'), ty.dds, ty.hash)
}

/// A name as a liveliness token's field: `/` written `%`.
#[must_use]
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// A ROS 2 node's identity on the graph.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The Zenoh session's id, as Zenoh writes it.
    pub zid: String,
    /// The node's id within the session.
    pub id: u64,
    /// The node's name.
    pub name: String,
}

/// Which kind of entity a token announces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entity {
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

impl Node {
    /// The node's liveliness token (enclave and namespace `/`).
    #[must_use]
    pub fn token(&self) -> String {
        format!("@ros2_lv/{}/{}/{}/{}/NN/%/%/{}", self.domain, self.zid, self.id, self.id, mangle(&self.name))
    }

    /// An entity's liveliness token, at SANS's [`QOS_DEPTH`].
    #[must_use]
    pub fn entity_token(&self, entity_id: u64, kind: Entity, topic: &str, ty: &RosType) -> String {
        self.entity_token_at_depth(entity_id, kind, topic, ty, QOS_DEPTH)
    }

    /// An entity's liveliness token with history depth `depth`.
    #[must_use]
    pub fn entity_token_at_depth(&self, entity_id: u64, kind: Entity, topic: &str, ty: &RosType, depth: u32) -> String {
        let kind = match kind {
            Entity::Publisher => "MP",
            Entity::Subscription => "MS",
        };
        format!(
            "@ros2_lv/{}/{}/{}/{entity_id}/{kind}/%/%/{}/{}/{}/{}/{}",
            self.domain,
            self.zid,
            self.id,
            mangle(&self.name),
            mangle(topic),
            mangle(ty.dds),
            ty.hash,
            qos(depth)
        )
    }
}

/// A publisher's GID as `rmw_zenoh` makes it: XXH3-128 (seed 0) of its liveliness token,
/// low 64 bits then high, each little-endian.
#[must_use]
pub fn gid(token: &str) -> [u8; 16] {
    let h = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut out = [0; 16];
    out[..8].copy_from_slice(&(h as u64).to_le_bytes());
    out[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    out
}

/// A message's attachment.
#[must_use]
pub fn attachment(sequence: i64, timestamp_ns: i64, gid: &[u8; 16]) -> [u8; 33] {
    let mut out = [0; 33];
    out[..8].copy_from_slice(&sequence.to_le_bytes());
    out[8..16].copy_from_slice(&timestamp_ns.to_le_bytes());
    out[16] = 0x10;
    out[17..].copy_from_slice(gid);
    out
}

/// An attachment's sequence number, timestamp and GID; `None` for anything else.
#[must_use]
pub fn parse_attachment(bytes: &[u8]) -> Option<(i64, i64, [u8; 16])> {
    if bytes.len() != 33 || bytes[16] != 0x10 {
        return None;
    }
    let i = |r: std::ops::Range<usize>| i64::from_le_bytes(bytes[r].try_into().unwrap_or_default());
    Some((i(0..8), i(8..16), bytes[17..].try_into().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_tokens_are_laid_out_as_rmw_zenoh_lays_them() {
        assert_eq!(
            topic_key(0, "/robot/pose", &POSE_STAMPED),
            "0/robot/pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
        let node = Node {
            domain: 0,
            zid: "aac3178e146ba6f1fc6e6a4085e77f21".to_string(),
            id: 0,
            name: "listener".to_string(),
        };
        assert_eq!(node.token(), "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener");
        // `rmw_zenoh`'s design document's listener, with Float64 for String.
        assert_eq!(
            node.entity_token(10, Entity::Subscription, "/chatter", &FLOAT64),
            "@ros2_lv/0/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::Float64_/RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a/::,10:,:,:,,"
        );
    }

    /// `std_msgs/msg/String`, the type of `rmw_zenoh`'s design document's examples.
    const STRING: RosType = RosType {
        name: "std_msgs/msg/String",
        dds: "std_msgs::msg::dds_::String_",
        hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    };

    #[test]
    fn the_design_documents_own_examples_verbatim() {
        // rmw_zenoh's docs/design.md, "Topic and Service name mapping to Zenoh key
        // expressions" and "Graph Cache": its talker and listener on `chatter`.
        assert_eq!(
            topic_key(0, "/chatter", &STRING),
            "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        assert_eq!(
            topic_key(0, "/robot1/chatter", &STRING),
            "0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
        );
        let node = |zid: &str, name: &str| Node { domain: 2, zid: zid.to_string(), id: 0, name: name.to_string() };
        let listener = node("aac3178e146ba6f1fc6e6a4085e77f21", "listener");
        assert_eq!(listener.token(), "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener");
        assert_eq!(
            listener.entity_token(10, Entity::Subscription, "/chatter", &STRING),
            "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
        );
        let talker = node("8b20917502ee955ac4476e0266340d5c", "talker");
        assert_eq!(
            talker.entity_token_at_depth(10, Entity::Publisher, "/chatter", &STRING, 7),
            "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,"
        );
        // The attachment, as the document lays it out: 8 bytes of sequence number and 8
        // of timestamp (int64, little-endian), 1 byte of GID length (16), the GID.
        let gid = gid(&talker.entity_token_at_depth(10, Entity::Publisher, "/chatter", &STRING, 7));
        let a = attachment(1, 2, &gid);
        assert_eq!(
            (a.len(), &a[..8], &a[8..16], a[16], &a[17..]),
            (33, &1i64.to_le_bytes()[..], &2i64.to_le_bytes()[..], 16, &gid[..])
        );
    }

    #[test]
    fn attachments_are_33_bytes_and_read_back() {
        let g: [u8; 16] = std::array::from_fn(|i| i as u8);
        let a = attachment(1, 1_700_000_000_000_000_500, &g);
        assert_eq!(&a[..17], &[1, 0, 0, 0, 0, 0, 0, 0, 0xf4, 0x01, 0x2a, 0x36, 0xfe, 0x9c, 0x97, 0x17, 0x10]);
        assert_eq!(parse_attachment(&a), Some((1, 1_700_000_000_000_000_500, g)));
        assert_eq!(parse_attachment(&a[..32]), None);
        assert_ne!(gid("a"), gid("b"));
    }
}
