//! The three ROS 2 messages `sans drive` speaks, in the CDR encoding ROS 2 uses (OMG
//! XCDR1, little-endian: the encapsulation header `00 01 00 00`, then each primitive
//! aligned to its size, counted from the end of the header; a string is a `u32` length
//! with its NUL, the bytes, the NUL). Decoding never trusts its input: a short, long or
//! malformed message is an error, not a panic.

/// `geometry_msgs/msg/PoseStamped`, the parts SANS reads and writes.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseStamped {
    /// `header.stamp`: seconds and nanoseconds.
    pub stamp: (i32, u32),
    /// `header.frame_id`.
    pub frame_id: String,
    /// `pose.position`.
    pub position: [f64; 3],
    /// `pose.orientation`, `(x, y, z, w)`.
    pub orientation: [f64; 4],
}

impl PoseStamped {
    /// The heading (rotation about z) of the orientation.
    #[must_use]
    pub fn yaw(&self) -> f64 {
        let [x, y, z, w] = self.orientation;
        libm::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    }

    /// A pose at `(x, y)` with heading `yaw`.
    #[must_use]
    pub fn planar(stamp: (i32, u32), frame_id: &str, x: f64, y: f64, yaw: f64) -> Self {
        let (s, c) = libm::sincos(yaw / 2.0);
        Self { stamp, frame_id: frame_id.to_string(), position: [x, y, 0.0], orientation: [0.0, 0.0, s, c] }
    }
}

/// `geometry_msgs/msg/Twist`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// `linear` (x, y, z), m/s.
    pub linear: [f64; 3],
    /// `angular` (x, y, z), rad/s.
    pub angular: [f64; 3],
}

/// Why bytes are not the message they should be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// Not the little-endian CDR header.
    #[error("not little-endian CDR (header {0:02x?})")]
    Header(Vec<u8>),
    /// Fewer bytes than the message needs.
    #[error("cut short: {needed} bytes needed at offset {at}, {have} there")]
    Short {
        /// Bytes the next field needs.
        needed: usize,
        /// Where.
        at: usize,
        /// Bytes left.
        have: usize,
    },
    /// A string that is not NUL-terminated UTF-8, or longer than allowed.
    #[error("a malformed string ({0})")]
    String(&'static str),
    /// Bytes left over after the message.
    #[error("{0} bytes after the message")]
    Trailing(usize),
}

/// The encapsulation header of little-endian CDR.
pub const HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The longest `frame_id` SANS accepts, bytes.
pub const MAX_FRAME_ID: usize = 256;

struct Writer(Vec<u8>);

impl Writer {
    fn new() -> Self {
        Writer(HEADER.to_vec())
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - HEADER.len()).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn f64(&mut self, x: f64) {
        self.align(8);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn u32(&mut self, x: u32) {
        self.align(4);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8]) -> Result<Self, CdrError> {
        if bytes.len() < 4 || bytes[..4] != HEADER {
            return Err(CdrError::Header(bytes[..bytes.len().min(4)].to_vec()));
        }
        Ok(Reader { bytes, at: 4 })
    }
    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8], CdrError> {
        while !(self.at - HEADER.len()).is_multiple_of(align) {
            self.at += 1;
        }
        let have = self.bytes.len().saturating_sub(self.at);
        if have < n {
            return Err(CdrError::Short { needed: n, at: self.at, have });
        }
        let out = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(out)
    }
    fn f64(&mut self) -> Result<f64, CdrError> {
        let b = self.take(8, 8)?;
        Ok(f64::from_le_bytes(b.try_into().unwrap_or_default()))
    }
    fn u32(&mut self) -> Result<u32, CdrError> {
        let b = self.take(4, 4)?;
        Ok(u32::from_le_bytes(b.try_into().unwrap_or_default()))
    }
    fn string(&mut self) -> Result<String, CdrError> {
        let n = self.u32()? as usize;
        if n == 0 || n > MAX_FRAME_ID + 1 {
            return Err(CdrError::String("its length is 0 or too long"));
        }
        let b = self.take(n, 1)?;
        if b[n - 1] != 0 {
            return Err(CdrError::String("no NUL"));
        }
        String::from_utf8(b[..n - 1].to_vec()).map_err(|_| CdrError::String("not UTF-8"))
    }
    fn end(self) -> Result<(), CdrError> {
        // Up to 3 bytes of padding may follow (some writers pad to 4).
        match self.bytes.len() - self.at {
            0..=3 => Ok(()),
            n => Err(CdrError::Trailing(n)),
        }
    }
}

/// A `PoseStamped`'s bytes.
#[must_use]
pub fn encode_pose(p: &PoseStamped) -> Vec<u8> {
    let mut w = Writer::new();
    w.u32(p.stamp.0 as u32);
    w.u32(p.stamp.1);
    w.string(&p.frame_id);
    for x in p.position.iter().chain(&p.orientation) {
        w.f64(*x);
    }
    w.0
}

/// A `PoseStamped` from its bytes.
pub fn decode_pose(bytes: &[u8]) -> Result<PoseStamped, CdrError> {
    let mut r = Reader::new(bytes)?;
    let sec = r.u32()? as i32;
    let nanosec = r.u32()?;
    let frame_id = r.string()?;
    let mut v = [0.0; 7];
    for x in &mut v {
        *x = r.f64()?;
    }
    r.end()?;
    Ok(PoseStamped {
        stamp: (sec, nanosec),
        frame_id,
        position: [v[0], v[1], v[2]],
        orientation: [v[3], v[4], v[5], v[6]],
    })
}

/// A `Twist`'s bytes.
#[must_use]
pub fn encode_twist(t: &Twist) -> Vec<u8> {
    let mut w = Writer::new();
    for x in t.linear.iter().chain(&t.angular) {
        w.f64(*x);
    }
    w.0
}

/// A `Twist` from its bytes.
pub fn decode_twist(bytes: &[u8]) -> Result<Twist, CdrError> {
    let mut r = Reader::new(bytes)?;
    let mut v = [0.0; 6];
    for x in &mut v {
        *x = r.f64()?;
    }
    r.end()?;
    Ok(Twist { linear: [v[0], v[1], v[2]], angular: [v[3], v[4], v[5]] })
}

/// A `std_msgs/msg/Float64`'s bytes.
#[must_use]
pub fn encode_float64(x: f64) -> Vec<u8> {
    let mut w = Writer::new();
    w.f64(x);
    w.0
}

/// A `Float64` from its bytes.
pub fn decode_float64(bytes: &[u8]) -> Result<f64, CdrError> {
    let mut r = Reader::new(bytes)?;
    let x = r.f64()?;
    r.end()?;
    Ok(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_read_back_and_have_the_sizes_ros_gives_them() {
        let p = PoseStamped::planar((12, 345), "world", 1.5, -2.0, 0.7);
        let bytes = encode_pose(&p);
        // Header 4, stamp 8, frame_id 4 + 6, padding to 8 (6 bytes), 7 doubles.
        assert_eq!(bytes.len(), 4 + 8 + 10 + 6 + 56);
        assert_eq!(decode_pose(&bytes).unwrap(), p);
        assert!((p.yaw() - 0.7).abs() < 1e-15);
        let t = Twist { linear: [0.1, -0.2, 0.0], angular: [0.0, 0.0, 0.3] };
        assert_eq!(encode_twist(&t).len(), 52);
        assert_eq!(decode_twist(&encode_twist(&t)).unwrap(), t);
        assert_eq!(encode_float64(2.5), [0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 4, 64]);
        assert_eq!(decode_float64(&encode_float64(-7.25)).unwrap(), -7.25);
    }

    #[test]
    fn malformed_bytes_are_errors_never_panics() {
        let good = encode_pose(&PoseStamped::planar((1, 2), "map", 0.0, 0.0, 0.0));
        for n in 0..good.len() {
            assert!(decode_pose(&good[..n]).is_err(), "cut at {n}");
        }
        let mut big = good.clone();
        big[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(decode_pose(&big), Err(CdrError::String(_))));
        let mut big_endian = good.clone();
        big_endian[1] = 0x00;
        assert!(matches!(decode_pose(&big_endian), Err(CdrError::Header(_))));
        assert!(decode_float64(&[0, 1, 0, 0, 1, 2]).is_err());
        let mut long = encode_float64(1.0);
        long.extend_from_slice(&[0; 8]);
        assert_eq!(decode_float64(&long), Err(CdrError::Trailing(8)));
        // Any bytes at all: an answer, never a panic.
        let mut x: u32 = 7;
        for len in 0..200 {
            let bytes: Vec<u8> = (0..len)
                .map(|_| {
                    x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    (x >> 24) as u8
                })
                .collect();
            let _ = (decode_pose(&bytes), decode_twist(&bytes), decode_float64(&bytes));
        }
    }
}

#[cfg(test)]
mod rosbags {
    use super::*;

    /// Python's `math.sin(0.35)` and `math.cos(0.35)`, the quaternion of a yaw of 0.7.
    const SIN_035: f64 = 0.342_897_807_455_451_34;
    const COS_035: f64 = 0.939_372_712_847_378_9;

    fn hex(s: &str) -> Vec<u8> {
        (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
    }

    /// Bytes `rosbags` 0.11.9 (`Stores.ROS2_JAZZY`, `serialize_cdr`) writes for the same
    /// messages: an independent serialiser.
    #[test]
    fn sans_writes_the_bytes_rosbags_writes() {
        let pose = PoseStamped {
            stamp: (12, 345),
            frame_id: "world".to_string(),
            position: [1.5, -2.0, 0.0],
            orientation: [0.0, 0.0, SIN_035, COS_035],
        };
        let want = "000100000c0000005901000006000000776f726c6400000000000000000000000000f83f00000000000000c00000000000000000000000000000000000000000000000008b0a39a509f2d53fb7e50d5d570fee3f";
        assert_eq!(encode_pose(&pose), hex(want));
        assert_eq!(decode_pose(&hex(want)).unwrap(), pose);
        assert_eq!(encode_float64(2.5), hex("000100000000000000000440"));
        let twist = Twist { linear: [0.1, -0.2, 0.0], angular: [0.0, 0.0, 0.3] };
        let want =
            "000100009a9999999999b93f9a9999999999c9bf000000000000000000000000000000000000000000000000333333333333d33f";
        assert_eq!(encode_twist(&twist), hex(want));
    }
}
