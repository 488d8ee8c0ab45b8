//! The ROS 2 messages a tabletop rig records and the cascade answers with,
//! with their CDR encoding and their `ros2msg` definitions (the schema text
//! an MCAP bag stores, which any reader of the bag parses).
//!
//! Only the fields ROS defines are encoded, in ROS's order; decoding checks
//! lengths and names the field that is wrong. With the `node` feature the
//! types also implement serde in the same field order, which is what a
//! DDS client's CDR serialiser needs (checked byte for byte against
//! [`crate::cdr`]).

use crate::cdr::{CdrError, CdrReader, CdrWriter};

/// `builtin_interfaces/Time`: seconds and nanoseconds since the epoch.
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds within the second, `0..1e9`.
    pub nanosec: u32,
}

impl Time {
    /// The time `ns` nanoseconds after the epoch (saturating at `i32` seconds).
    pub fn from_nanos(ns: u64) -> Self {
        let sec = i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX);
        Self {
            sec,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch; times before it count as 0.
    pub fn as_nanos(&self) -> u64 {
        u64::try_from(self.sec).map_or(0, |s| s * 1_000_000_000) + u64::from(self.nanosec)
    }

    /// Seconds since the epoch.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/Header`.
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Header {
    /// When the data was acquired.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: String,
}

impl Header {
    fn encode(&self, w: &mut CdrWriter) {
        w.i32(self.stamp.sec);
        w.u32(self.stamp.nanosec);
        w.string(&self.frame_id);
    }

    fn decode(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let sec = r.i32("header.stamp.sec")?;
        let nanosec = r.u32("header.stamp.nanosec")?;
        let frame_id = r.string("header.frame_id")?;
        Ok(Self {
            stamp: Time { sec, nanosec },
            frame_id,
        })
    }
}

/// `sensor_msgs/Image`: one camera image, row-major, `step` bytes a row.
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`rgb8`, `bgr8`, `16UC1`, `32FC1`, ...).
    pub encoding: String,
    /// Whether multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    #[cfg_attr(feature = "node", serde(with = "serde_bytes"))]
    pub data: Vec<u8>,
}

impl Image {
    /// The ROS type name.
    pub const TYPE: &'static str = "sensor_msgs/msg/Image";

    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.header.encode(&mut w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(&self.data);
        w.finish()
    }

    /// Decodes a CDR payload.
    pub fn decode(buf: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(buf)?;
        Ok(Self {
            header: Header::decode(&mut r)?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            encoding: r.string("encoding")?,
            is_bigendian: r.u8("is_bigendian")?,
            step: r.u32("step")?,
            data: r.bytes("data")?.to_vec(),
        })
    }

    /// An `rgb8` image of `color` (row-major, no padding).
    pub fn rgb8(color: &ssr_core::RgbImage, header: Header) -> Self {
        let (rows, cols) = color.shape();
        Self {
            header,
            height: rows as u32,
            width: cols as u32,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: (cols * 3) as u32,
            data: color.as_slice().iter().flatten().copied().collect(),
        }
    }

    /// Decodes only the header, to index a recording without copying pixels.
    pub fn decode_header(buf: &[u8]) -> Result<Header, CdrError> {
        Header::decode(&mut CdrReader::new(buf)?)
    }
}

/// `sensor_msgs/CameraInfo`: a camera's calibration.
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CameraInfo {
    /// Stamp and optical frame.
    pub header: Header,
    /// Image rows.
    pub height: u32,
    /// Image columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, `equidistant`, or empty.
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsics, row-major 3 x 3.
    pub k: [f64; 9],
    /// Rectification rotation, row-major 3 x 3.
    pub r: [f64; 9],
    /// Projection, row-major 3 x 4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest `[x_offset, y_offset, height, width]`.
    pub roi: [u32; 4],
    /// Whether the region of interest is rectified.
    pub roi_do_rectify: bool,
}

impl CameraInfo {
    /// The ROS type name.
    pub const TYPE: &'static str = "sensor_msgs/msg/CameraInfo";

    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.header.encode(&mut w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.f64_seq(&self.d);
        for v in self.k.iter().chain(&self.r).chain(&self.p) {
            w.f64(*v);
        }
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        for v in self.roi {
            w.u32(v);
        }
        w.u8(u8::from(self.roi_do_rectify));
        w.finish()
    }

    /// Decodes a CDR payload.
    pub fn decode(buf: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(buf)?;
        Ok(Self {
            header: Header::decode(&mut r)?,
            height: r.u32("height")?,
            width: r.u32("width")?,
            distortion_model: r.string("distortion_model")?,
            d: r.f64_seq("d")?,
            k: r.f64_array("k")?,
            r: r.f64_array("r")?,
            p: r.f64_array("p")?,
            binning_x: r.u32("binning_x")?,
            binning_y: r.u32("binning_y")?,
            roi: [
                r.u32("roi.x_offset")?,
                r.u32("roi.y_offset")?,
                r.u32("roi.height")?,
                r.u32("roi.width")?,
            ],
            roi_do_rectify: r.u8("roi.do_rectify")? != 0,
        })
    }
}

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in
/// `header.frame_id` (a point in the child frame maps to the parent as
/// `rotation * p + translation`).
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// Translation, metres.
    pub translation: [f64; 3],
    /// Rotation quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

/// `tf2_msgs/TFMessage`: what `/tf` and `/tf_static` carry.
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl TfMessage {
    /// The ROS type name.
    pub const TYPE: &'static str = "tf2_msgs/msg/TFMessage";

    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.len(self.transforms.len());
        for t in &self.transforms {
            t.header.encode(&mut w);
            w.string(&t.child_frame_id);
            for v in t.translation.iter().chain(&t.rotation) {
                w.f64(*v);
            }
        }
        w.finish()
    }

    /// Decodes a CDR payload.
    pub fn decode(buf: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(buf)?;
        // Each transform takes at least 8 (stamp) + 4 + 4 + 56 bytes.
        let n = r.len("transforms", 72)?;
        let mut transforms = Vec::with_capacity(n);
        for _ in 0..n {
            transforms.push(TransformStamped {
                header: Header::decode(&mut r)?,
                child_frame_id: r.string("transforms.child_frame_id")?,
                translation: r.f64_array("transforms.transform.translation")?,
                rotation: r.f64_array("transforms.transform.rotation")?,
            });
        }
        Ok(Self { transforms })
    }
}

/// `std_msgs/String`.
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

impl StringMsg {
    /// The ROS type name.
    pub const TYPE: &'static str = "std_msgs/msg/String";

    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.string(&self.data);
        w.finish()
    }

    /// Decodes a CDR payload.
    pub fn decode(buf: &[u8]) -> Result<Self, CdrError> {
        Ok(Self {
            data: CdrReader::new(buf)?.string("data")?,
        })
    }
}

/// `geometry_msgs/PoseStamped`: a pose in `header.frame_id`.
#[cfg_attr(feature = "node", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// Position, metres.
    pub position: [f64; 3],
    /// Orientation quaternion `[x, y, z, w]`.
    pub orientation: [f64; 4],
}

impl PoseStamped {
    /// The ROS type name.
    pub const TYPE: &'static str = "geometry_msgs/msg/PoseStamped";

    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.header.encode(&mut w);
        for v in self.position.iter().chain(&self.orientation) {
            w.f64(*v);
        }
        w.finish()
    }

    /// Decodes a CDR payload.
    pub fn decode(buf: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(buf)?;
        Ok(Self {
            header: Header::decode(&mut r)?,
            position: r.f64_array("pose.position")?,
            orientation: r.f64_array("pose.orientation")?,
        })
    }
}

const SEPARATOR: &str =
    "================================================================================\n";

const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";

fn with_dependencies(main: &str, deps: &[(&str, &str)]) -> String {
    let mut text = main.to_string();
    for (name, body) in deps {
        text.push_str(SEPARATOR);
        text.push_str("MSG: ");
        text.push_str(name);
        text.push('\n');
        text.push_str(body);
    }
    text
}

/// The `ros2msg` schema text of a message type this crate encodes: the
/// definition followed by each type it uses, as `ros2 bag record` stores
/// it. `None` for any other type.
pub fn schema_text(type_name: &str) -> Option<String> {
    let header = [
        ("std_msgs/Header", HEADER_MSG),
        ("builtin_interfaces/Time", TIME_MSG),
    ];
    Some(match type_name {
        Image::TYPE => with_dependencies(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
            &header,
        ),
        CameraInfo::TYPE => {
            let mut deps = header.to_vec();
            deps.push((
                "sensor_msgs/RegionOfInterest",
                "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
            ));
            with_dependencies(
                "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n",
                &deps,
            )
        }
        TfMessage::TYPE => with_dependencies(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                (
                    "geometry_msgs/TransformStamped",
                    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
                ),
                header[0],
                header[1],
                (
                    "geometry_msgs/Transform",
                    "Vector3 translation\nQuaternion rotation\n",
                ),
                ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
                (
                    "geometry_msgs/Quaternion",
                    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
                ),
            ],
        ),
        StringMsg::TYPE => "string data\n".to_string(),
        PoseStamped::TYPE => with_dependencies(
            "std_msgs/Header header\nPose pose\n",
            &[
                header[0],
                header[1],
                ("geometry_msgs/Pose", "Point position\nQuaternion orientation\n"),
                ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
                (
                    "geometry_msgs/Quaternion",
                    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
                ),
            ],
        ),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header {
            stamp: Time {
                sec: 17,
                nanosec: 5,
            },
            frame_id: "cam0_color_optical_frame".into(),
        }
    }

    #[test]
    fn every_message_round_trips() -> Result<(), CdrError> {
        let image = Image {
            header: header(),
            height: 2,
            width: 3,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 9,
            data: (0..18).collect(),
        };
        assert_eq!(Image::decode(&image.encode())?, image);
        assert_eq!(Image::decode_header(&image.encode())?, image.header);

        let info = CameraInfo {
            header: header(),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [450.0, 0.0, 320.0, 0.0, 450.0, 240.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [0.5; 12],
            binning_x: 0,
            binning_y: 0,
            roi: [1, 2, 3, 4],
            roi_do_rectify: true,
        };
        assert_eq!(CameraInfo::decode(&info.encode())?, info);

        let tf = TfMessage {
            transforms: vec![
                TransformStamped {
                    header: header(),
                    child_frame_id: "a".into(),
                    translation: [1.0, 2.0, 3.0],
                    rotation: [0.0, 0.0, 0.0, 1.0],
                };
                2
            ],
        };
        assert_eq!(TfMessage::decode(&tf.encode())?, tf);

        let s = StringMsg {
            data: "pick the red block".into(),
        };
        assert_eq!(StringMsg::decode(&s.encode())?, s);

        let pose = PoseStamped {
            header: header(),
            position: [0.5, -0.1, 0.02],
            orientation: [0.0, 0.0, 0.38, 0.92],
        };
        assert_eq!(PoseStamped::decode(&pose.encode())?, pose);
        Ok(())
    }

    #[test]
    fn an_image_payload_has_the_layout_rmw_writes() {
        // Header 4 + stamp 8 + frame "f" (4 + 2, pad 2) + height/width 8 +
        // "rgb8" (4 + 5) + is_bigendian 1 + pad 2 + step 4 + count 4 + data.
        let image = Image {
            header: Header {
                stamp: Time::default(),
                frame_id: "f".into(),
            },
            height: 1,
            width: 1,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 3,
            data: vec![1, 2, 3],
        };
        let buf = image.encode();
        assert_eq!(buf.len(), 4 + 8 + 6 + 2 + 8 + 9 + 1 + 2 + 4 + 4 + 3);
        assert_eq!(&buf[buf.len() - 3..], &[1, 2, 3]);
    }

    #[test]
    fn schemas_name_every_dependency_once() {
        for ty in [
            Image::TYPE,
            CameraInfo::TYPE,
            TfMessage::TYPE,
            StringMsg::TYPE,
            PoseStamped::TYPE,
        ] {
            let text = schema_text(ty).unwrap_or_default();
            assert!(!text.is_empty(), "{ty}");
            let mut names: Vec<_> = text.lines().filter(|l| l.starts_with("MSG: ")).collect();
            let n = names.len();
            names.dedup();
            assert_eq!(names.len(), n, "{ty}");
        }
        assert!(schema_text("sensor_msgs/msg/PointCloud2").is_none());
    }

    #[test]
    fn time_converts_both_ways() {
        let t = Time::from_nanos(3_000_000_007);
        assert_eq!(t, Time { sec: 3, nanosec: 7 });
        assert_eq!(t.as_nanos(), 3_000_000_007);
    }
}
