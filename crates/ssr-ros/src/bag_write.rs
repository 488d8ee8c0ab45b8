//! Writing ROS 2 recordings: any message onto any topic ([`BagWriter`]),
//! and an episode folder as the topics a RealSense rig records
//! ([`write_bag`]).

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde_json::{json, Map, Value};
use ssr_core::io::temporary_sibling;
use ssr_geometry::{episode::depth_to_mm, Episode};

use crate::config::{
    CameraTopics, DEFAULT_BASE_FRAME, DEFAULT_INSTRUCTION_TOPIC, DEFAULT_TF_STATIC_TOPIC,
};
use crate::error::RosError;
use crate::msgs::{
    schema_text, CameraInfo, Header, Image, StringMsg, TfMessage, Time, TransformStamped,
};
use crate::tf::translation_xyzw;

/// The name of the MCAP metadata record in which [`write_bag`] keeps what
/// ROS messages do not carry: the heightmap grid, each camera's depth
/// range and the episode's labels.
pub const EPISODE_METADATA: &str = "ssr_episode";

/// The QoS that `ros2 bag record` notes for a latched topic such as
/// `/tf_static` (transient local, reliable), so that a replay latches too.
const LATCHED_QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";
/// The QoS of a sensor stream (volatile, reliable).
const STREAM_QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

/// Writes a ROS 2 recording in MCAP (profile `ros2`, CDR messages with
/// their `ros2msg` schemas), atomically: messages go to a temporary sibling
/// file that [`BagWriter::finish`] renames into place, so an interrupted
/// write leaves no half-written bag.
pub struct BagWriter {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    path: PathBuf,
    tmp: PathBuf,
    channels: BTreeMap<String, (u16, String)>,
    sequence: u32,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter")
            .field("path", &self.path)
            .field("topics", &self.channels.keys().collect::<Vec<_>>())
            .finish()
    }
}

/// How a recording's chunks are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChunkCompression {
    /// Stored as they are: the quickest to write and to read.
    #[default]
    None,
    /// Zstandard, as `ros2 bag record` writes with a zstd storage preset.
    Zstd,
    /// LZ4.
    Lz4,
}

impl ChunkCompression {
    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::None => None,
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::Lz4 => Some(mcap::Compression::Lz4),
        }
    }
}

impl BagWriter {
    /// Starts a recording with uncompressed chunks that
    /// [`BagWriter::finish`] writes to `path`; fails if `path` exists.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RosError> {
        Self::create_with(path, ChunkCompression::None)
    }

    /// [`BagWriter::create`] with chunks compressed by `compression`.
    pub fn create_with(
        path: impl AsRef<Path>,
        compression: ChunkCompression,
    ) -> Result<Self, RosError> {
        let path = path.as_ref().to_path_buf();
        if path.exists() {
            return Err(RosError::Io {
                path,
                source: std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "refusing to overwrite an existing file",
                ),
            });
        }
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| RosError::Io {
                path: parent.to_path_buf(),
                source: e,
            })?;
        }
        let tmp = temporary_sibling(&path);
        let file = std::fs::File::create(&tmp).map_err(|e| RosError::Io {
            path: tmp.clone(),
            source: e,
        })?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("ssr-ros ", env!("CARGO_PKG_VERSION")))
            .compression(compression.mcap())
            .create(BufWriter::new(file))
            .map_err(|e| container(&tmp, e))?;
        Ok(Self {
            writer,
            path,
            tmp,
            channels: BTreeMap::new(),
            sequence: 0,
        })
    }

    fn channel(&mut self, topic: &str, type_name: &str, latched: bool) -> Result<u16, RosError> {
        if let Some((id, ty)) = self.channels.get(topic) {
            if ty != type_name {
                return Err(RosError::WrongType {
                    topic: topic.into(),
                    expected: ty.clone(),
                    found: type_name.into(),
                });
            }
            return Ok(*id);
        }
        let schema = schema_text(type_name).ok_or_else(|| RosError::WrongType {
            topic: topic.into(),
            expected: "a message type this crate encodes".into(),
            found: type_name.into(),
        })?;
        let schema_id = self
            .writer
            .add_schema(type_name, "ros2msg", schema.as_bytes())
            .map_err(|e| container(&self.tmp, e))?;
        let qos = if latched { LATCHED_QOS } else { STREAM_QOS };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.to_string())]);
        let id = self
            .writer
            .add_channel(schema_id, topic, "cdr", &metadata)
            .map_err(|e| container(&self.tmp, e))?;
        self.channels
            .insert(topic.to_string(), (id, type_name.to_string()));
        Ok(id)
    }

    /// Appends one CDR payload of ROS type `type_name` (one of
    /// [`crate::msgs`]'s) to `topic`, logged at `log_time`.
    pub fn write(
        &mut self,
        topic: &str,
        type_name: &str,
        log_time: Time,
        payload: &[u8],
    ) -> Result<(), RosError> {
        let latched = topic.ends_with("tf_static");
        let channel_id = self.channel(topic, type_name, latched)?;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: log_time.as_nanos(),
            publish_time: log_time.as_nanos(),
        };
        self.writer
            .write_to_known_channel(&header, payload)
            .map_err(|e| container(&self.tmp, e))
    }

    /// Adds an MCAP metadata record.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), RosError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.to_string(),
                metadata: entries,
            })
            .map_err(|e| container(&self.tmp, e))
    }

    /// Writes the summary and moves the file into place.
    pub fn finish(mut self) -> Result<PathBuf, RosError> {
        let result = self
            .writer
            .finish()
            .map_err(|e| container(&self.tmp, e))
            .and_then(|_| {
                std::fs::rename(&self.tmp, &self.path).map_err(|e| RosError::Io {
                    path: self.path.clone(),
                    source: e,
                })
            });
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        result.map(|()| self.path.clone())
    }
}

fn container(path: &Path, e: mcap::McapError) -> RosError {
    RosError::Container {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// How [`write_bag`] stamps and names what it writes.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// The header stamp and log time of every message.
    pub stamp: Time,
    /// The frame the camera poses are given in.
    pub base_frame: String,
    /// Whether to record the instruction on [`DEFAULT_INSTRUCTION_TOPIC`].
    pub with_instruction: bool,
    /// How the chunks are compressed.
    pub compression: ChunkCompression,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            // 2026-01-01T00:00:00Z: any fixed stamp serves; a real one reads better.
            stamp: Time {
                sec: 1_767_225_600,
                nanosec: 0,
            },
            base_frame: DEFAULT_BASE_FRAME.into(),
            with_instruction: true,
            compression: ChunkCompression::None,
        }
    }
}

/// The colour image of a view as `rgb8`.
pub fn color_image(episode_view: &ssr_geometry::episode::EpisodeView, header: Header) -> Image {
    Image::rgb8(&episode_view.frame.color, header)
}

/// The depth image of a view as `16UC1` millimetres (0 = no reading), the
/// resolution of the episode format and of the RealSense driver.
pub fn depth_image(episode_view: &ssr_geometry::episode::EpisodeView, header: Header) -> Image {
    let depth = &episode_view.frame.depth;
    let (rows, cols) = depth.shape();
    Image {
        header,
        height: rows as u32,
        width: cols as u32,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: (cols * 2) as u32,
        data: depth
            .as_slice()
            .iter()
            .flat_map(|&d| depth_to_mm(d).to_le_bytes())
            .collect(),
    }
}

/// The calibration of a view's camera (no distortion, the pinhole the
/// episode states).
pub fn camera_info(
    episode_view: &ssr_geometry::episode::EpisodeView,
    header: Header,
) -> CameraInfo {
    let camera = &episode_view.camera;
    let (rows, cols) = camera.image_size();
    let k = camera.intrinsics().to_rows();
    let [[fx, _, cx], [_, fy, cy], _] = k;
    CameraInfo {
        header,
        height: rows as u32,
        width: cols as u32,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [k[0], k[1], k[2]].concat().try_into().unwrap_or([0.0; 9]),
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: [0; 4],
        roi_do_rectify: false,
    }
}

/// Writes `episode` as a ROS 2 recording at `path`: per camera (named by
/// its folder, `NAME`) the RealSense driver's topics `/NAME/color/image_raw`
/// (`rgb8`), `/NAME/aligned_depth_to_color/image_raw` (`16UC1`, mm) and
/// `/NAME/color/camera_info`, frame `NAME_color_optical_frame`; the camera
/// poses in the base frame on `/tf_static`; the instruction on
/// `/ssr/instruction`; and an [`EPISODE_METADATA`] record with the grid,
/// depth ranges and labels. [`crate::read_bag`] reads it back into the same
/// episode.
pub fn write_bag(
    episode: &Episode,
    path: impl AsRef<Path>,
    options: &ExportOptions,
) -> Result<PathBuf, RosError> {
    let mut bag = BagWriter::create_with(path, options.compression)?;
    let stamp = options.stamp;
    let transforms = episode
        .views()
        .iter()
        .map(|v| {
            let (translation, rotation) = translation_xyzw(v.camera.world_from_camera());
            TransformStamped {
                header: Header {
                    stamp,
                    frame_id: options.base_frame.clone(),
                },
                child_frame_id: CameraTopics::realsense_frame(&v.dir),
                translation,
                rotation,
            }
        })
        .collect();
    bag.write(
        DEFAULT_TF_STATIC_TOPIC,
        TfMessage::TYPE,
        stamp,
        &TfMessage { transforms }.encode(),
    )?;
    if options.with_instruction {
        bag.write(
            DEFAULT_INSTRUCTION_TOPIC,
            StringMsg::TYPE,
            stamp,
            &StringMsg {
                data: episode.instruction().to_string(),
            }
            .encode(),
        )?;
    }
    for v in episode.views() {
        let topics = CameraTopics::realsense(&v.dir);
        let header = Header {
            stamp,
            frame_id: CameraTopics::realsense_frame(&v.dir),
        };
        bag.write(
            &topics.info_topic,
            CameraInfo::TYPE,
            stamp,
            &camera_info(v, header.clone()).encode(),
        )?;
        bag.write(
            &topics.color_topic,
            Image::TYPE,
            stamp,
            &color_image(v, header.clone()).encode(),
        )?;
        bag.write(
            &topics.depth_topic,
            Image::TYPE,
            stamp,
            &depth_image(v, header).encode(),
        )?;
    }
    let zrange: Map<String, Value> = episode
        .views()
        .iter()
        .map(|v| (v.dir.clone(), json!(v.camera.z_range())))
        .collect();
    let metadata = json!({
        "workspace_bounds": episode.grid().bounds().to_array(),
        "pixel_size": episode.grid().pixel_size_m(),
        "zrange": zrange,
        "extra": episode.extra,
    });
    bag.metadata(
        EPISODE_METADATA,
        BTreeMap::from([("json".to_string(), metadata.to_string())]),
    )?;
    bag.finish()
}
