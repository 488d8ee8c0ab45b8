//! Reading one synchronised set of frames from a ROS 2 recording (MCAP)
//! into an [`Episode`], exactly the episode the same frames would make as
//! a folder.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use std::fs::File;
use std::io::{BufReader, Read};

use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde_json::{Map, Value};
use ssr_core::{HeightmapGrid, WorkspaceBounds};
use ssr_geometry::Episode;

use crate::bag_write::EPISODE_METADATA;
use crate::config::{BagConfig, CameraTopics};
use crate::error::RosError;
use crate::frames::view_from_messages;
use crate::msgs::{CameraInfo, Image, StringMsg, TfMessage, Time};
use crate::sync::{synchronise, Stream};
use crate::tf::{Calibration, TransformTree};

/// The RealSense colour topic suffix that camera discovery looks for.
const COLOR_SUFFIX: &str = "/color/image_raw";

/// Which frames to read.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BagQuery {
    /// Seconds after the recording's first message; the latest synchronised
    /// set at or before it is read. `None`: the latest in the recording.
    pub time_s: Option<f64>,
    /// The instruction; `None` takes the latest on the instruction topic at
    /// or before the frames.
    pub instruction: Option<String>,
}

/// What [`read_bag`] read.
#[derive(Debug, Clone)]
pub struct BagFrames {
    /// The frames as an episode (one view per camera, folder = camera name).
    pub episode: Episode,
    /// The header stamp of the first camera's colour frame.
    pub stamp: Time,
    /// Latest minus earliest header stamp of the set, seconds.
    pub spread_s: f64,
    /// The header stamp used from each image topic.
    pub stamps: Vec<(String, Time)>,
}

/// One message's place in the recording.
#[derive(Debug, Clone, Copy)]
struct Entry {
    /// Its position in the message stream.
    ordinal: usize,
    /// Header stamp (images, calibrations) or log time (anything else), ns.
    stamp_ns: u64,
}

fn container(path: &Path, e: impl std::fmt::Display) -> RosError {
    RosError::Container {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

fn decode_err(topic: &str, log_time: u64, source: crate::cdr::CdrError) -> RosError {
    RosError::Decode {
        topic: topic.into(),
        stamp_s: log_time as f64 * 1e-9,
        source,
    }
}

/// Whether schema name `found` is ROS type `expected` (`ros2 bag record`
/// names types `pkg/msg/Type`; older tools `pkg/Type`).
fn same_type(found: &str, expected: &str) -> bool {
    found == expected || found == expected.replacen("/msg/", "/", 1)
}

/// Checks that `channel` carries CDR messages of `expected`.
fn check_channel(channel: &mcap::Channel<'_>, expected: &str) -> Result<(), RosError> {
    let found = channel
        .schema
        .as_ref()
        .map_or("(no schema)", |s| s.name.as_str());
    if !same_type(found, expected) {
        return Err(RosError::WrongType {
            topic: channel.topic.clone(),
            expected: expected.into(),
            found: found.into(),
        });
    }
    if channel.message_encoding != "cdr" {
        return Err(RosError::WrongType {
            topic: channel.topic.clone(),
            expected: "message encoding `cdr`".into(),
            found: format!("`{}`", channel.message_encoding),
        });
    }
    Ok(())
}

fn open(path: &Path) -> Result<BufReader<File>, RosError> {
    File::open(path)
        .map(BufReader::new)
        .map_err(|e| RosError::Io {
            path: path.to_path_buf(),
            source: e,
        })
}

/// The recording's messages in file order, streamed from the file: memory
/// holds one chunk at a time, however long the recording.
fn messages(
    path: &Path,
) -> Result<impl Iterator<Item = Result<mcap::Message<'static>, RosError>>, RosError> {
    let file = open(path)?;
    let path = path.to_path_buf();
    Ok(mcap::io::MessageReader::new(file).map(move |m| m.map_err(|e| container(&path, e))))
}

/// The recording's [`EPISODE_METADATA`] record, if it has one (chunks are
/// skipped, not decompressed).
fn episode_metadata(path: &Path) -> Result<Option<Value>, RosError> {
    let mut file = open(path)?;
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_emit_chunks(true));
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| container(path, e))? {
            LinearReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).map_err(|e| RosError::Io {
                    path: path.to_path_buf(),
                    source: e,
                })?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } if opcode == op::METADATA => {
                let record = mcap::parse_record(opcode, data).map_err(|e| container(path, e))?;
                let Record::Metadata(m) = record else {
                    continue;
                };
                if m.name == EPISODE_METADATA {
                    let text = m.metadata.get("json").map_or("{}", String::as_str);
                    return serde_json::from_str(text).map(Some).map_err(|e| {
                        container(path, format!("metadata `{EPISODE_METADATA}`: {e}"))
                    });
                }
            }
            LinearReadEvent::Record { .. } => {}
        }
    }
    Ok(None)
}

/// Reads the latest synchronised set of frames at or before
/// `query.time_s` from the MCAP recording at `path`.
///
/// Per camera (the config's, or every `/NAME/color/image_raw` the
/// recording holds) it takes the colour and depth images whose header
/// stamps lie within `config.sync_window_s` of each other (see
/// [`crate::sync`]), the latest calibration at or before them, and the
/// camera's pose in `config.base_frame` from the calibration file or
/// `/tf_static`. Errors name the topic: a missing topic, an unknown
/// encoding, frames that never synchronise, a truncated file.
pub fn read_bag(
    path: impl AsRef<Path>,
    config: &BagConfig,
    query: &BagQuery,
) -> Result<BagFrames, RosError> {
    let path = path.as_ref();
    let calibration = config
        .calibration
        .as_ref()
        .map(Calibration::read)
        .transpose()?;

    // Pass 1: index every message; decode only headers, transforms and
    // instructions.
    let mut by_topic: BTreeMap<String, Vec<Entry>> = BTreeMap::new();
    let mut types: BTreeMap<String, String> = BTreeMap::new();
    let mut tree = TransformTree::default();
    let mut instructions: Vec<(u64, String)> = Vec::new();
    let mut first_log = u64::MAX;
    let mut channels: BTreeMap<String, std::sync::Arc<mcap::Channel<'static>>> = BTreeMap::new();
    for (ordinal, message) in messages(path)?.enumerate() {
        let message = message?;
        let topic = message.channel.topic.as_str();
        first_log = first_log.min(message.log_time);
        let ty = message
            .channel
            .schema
            .as_ref()
            .map_or_else(String::new, |s| s.name.clone());
        types.entry(topic.to_string()).or_insert(ty.clone());
        channels
            .entry(topic.to_string())
            .or_insert_with(|| message.channel.clone());
        let stamp_ns = if topic == config.tf_static_topic {
            check_channel(&message.channel, TfMessage::TYPE)?;
            let tf = TfMessage::decode(&message.data)
                .map_err(|e| decode_err(topic, message.log_time, e))?;
            tree.insert(&tf.transforms)
                .map_err(|(frame, reason)| RosError::BadMessage {
                    topic: topic.into(),
                    reason: format!("transform to `{frame}`: {reason}"),
                })?;
            message.log_time
        } else if topic == config.instruction_topic {
            check_channel(&message.channel, StringMsg::TYPE)?;
            let s = StringMsg::decode(&message.data)
                .map_err(|e| decode_err(topic, message.log_time, e))?;
            instructions.push((message.log_time, s.data));
            message.log_time
        } else if same_type(&ty, Image::TYPE) || same_type(&ty, CameraInfo::TYPE) {
            // Image and CameraInfo both open with a header.
            Image::decode_header(&message.data)
                .map_err(|e| decode_err(topic, message.log_time, e))?
                .stamp
                .as_nanos()
        } else {
            message.log_time
        };
        by_topic
            .entry(topic.to_string())
            .or_default()
            .push(Entry { ordinal, stamp_ns });
    }
    let present = || {
        if types.is_empty() {
            "none".to_string()
        } else {
            types
                .iter()
                .map(|(t, ty)| format!("`{t}` ({ty})"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let missing = |topic: &str, what: &str| RosError::MissingTopic {
        path: path.to_path_buf(),
        topic: topic.into(),
        what: what.into(),
        present: present(),
    };

    let metadata = episode_metadata(path)?;
    let meta_zrange = |name: &str| -> Option<[f64; 2]> {
        serde_json::from_value(metadata.as_ref()?.get("zrange")?.get(name)?.clone()).ok()
    };
    let cameras: Vec<CameraTopics> = if config.cameras.is_empty() {
        let names: BTreeSet<&str> = by_topic
            .keys()
            .filter_map(|t| t.strip_suffix(COLOR_SUFFIX)?.strip_prefix('/'))
            .filter(|n| !n.is_empty())
            .collect();
        if names.is_empty() {
            return Err(missing(
                &format!("/NAME{COLOR_SUFFIX}"),
                "colour images of any camera; name the cameras in a config file",
            ));
        }
        names
            .into_iter()
            .map(|n| CameraTopics {
                zrange: meta_zrange(n).unwrap_or(crate::config::DEFAULT_ZRANGE),
                ..CameraTopics::realsense(n)
            })
            .collect()
    } else {
        config.cameras.clone()
    };

    // Each topic's entries by stamp, once: the streams' stamps and the
    // synchronised indices both read this order.
    for entries in by_topic.values_mut() {
        entries.sort_by_key(|e| e.stamp_ns);
    }
    // The streams to synchronise: each camera's colour, then its depth.
    let mut streams = Vec::new();
    for c in &cameras {
        for (topic, what, ty) in [
            (&c.color_topic, "colour images", Image::TYPE),
            (
                &c.depth_topic,
                "depth images aligned to colour",
                Image::TYPE,
            ),
            (
                &c.info_topic,
                "the colour camera's calibration",
                CameraInfo::TYPE,
            ),
        ] {
            let channel = channels
                .get(topic.as_str())
                .ok_or_else(|| missing(topic, what))?;
            check_channel(channel, ty)?;
        }
        for topic in [&c.color_topic, &c.depth_topic] {
            streams.push(Stream {
                topic: topic.clone(),
                stamps: by_topic[topic.as_str()]
                    .iter()
                    .map(|e| e.stamp_ns)
                    .collect(),
            });
        }
    }
    let at_ns = match query.time_s {
        Some(t) if t.is_finite() && t >= 0.0 => first_log.saturating_add((t * 1e9).round() as u64),
        Some(t) => {
            return Err(RosError::Config {
                path: path.to_path_buf(),
                field: "time".into(),
                reason: format!("need a time >= 0 s after the recording's start, found {t}"),
            })
        }
        None => u64::MAX,
    };
    let chosen = synchronise(&streams, at_ns, config.sync_window_s)?;

    // Which message of each topic to decode in pass 2.
    let mut wanted: BTreeMap<usize, (usize, &'static str)> = BTreeMap::new();
    let mut stamps = Vec::new();
    for (k, c) in cameras.iter().enumerate() {
        for (slot, topic, role) in [
            (2 * k, &c.color_topic, "color"),
            (2 * k + 1, &c.depth_topic, "depth"),
        ] {
            let entry = by_topic[topic.as_str()][chosen.indices[slot]];
            wanted.insert(entry.ordinal, (k, role));
            stamps.push((topic.clone(), Time::from_nanos(entry.stamp_ns)));
        }
        let infos = &by_topic[c.info_topic.as_str()];
        // The latest calibration at or before the anchor, else the first.
        let i = infos.partition_point(|e| e.stamp_ns <= chosen.anchor_ns);
        let entry = infos[i.saturating_sub(1)];
        wanted.insert(entry.ordinal, (k, "info"));
    }

    // Pass 2: decode the chosen messages.
    let mut decoded: Vec<(Option<Image>, Option<Image>, Option<CameraInfo>)> =
        vec![(None, None, None); cameras.len()];
    for (ordinal, message) in messages(path)?.enumerate() {
        let message = message?;
        let Some(&(k, role)) = wanted.get(&ordinal) else {
            continue;
        };
        let topic = message.channel.topic.as_str();
        let err = |e| decode_err(topic, message.log_time, e);
        match role {
            "color" => decoded[k].0 = Some(Image::decode(&message.data).map_err(err)?),
            "depth" => decoded[k].1 = Some(Image::decode(&message.data).map_err(err)?),
            _ => decoded[k].2 = Some(CameraInfo::decode(&message.data).map_err(err)?),
        }
    }

    let mut views = Vec::with_capacity(cameras.len());
    for (c, (color, depth, info)) in cameras.iter().zip(decoded) {
        let (Some(color), Some(depth), Some(info)) = (color, depth, info) else {
            return Err(container(
                path,
                "the message stream changed between two reads",
            ));
        };
        let frame = c
            .frame
            .clone()
            .unwrap_or_else(|| color.header.frame_id.trim_start_matches('/').to_string());
        let pose = match &calibration {
            Some(cal) => cal
                .pose(&c.name)
                .ok_or_else(|| RosError::MissingTransform {
                    base: cal.base_frame.clone(),
                    frame: frame.clone(),
                    topic: config
                        .calibration
                        .as_ref()
                        .map_or_else(String::new, |p| p.display().to_string()),
                    detail: format!(
                        ": the calibration has no camera `{}` (it has {:?})",
                        c.name,
                        cal.cameras.keys().collect::<Vec<_>>()
                    ),
                })?,
            None => tree.lookup(&config.base_frame, &frame).ok_or_else(|| {
                RosError::MissingTransform {
                    base: config.base_frame.clone(),
                    frame: frame.clone(),
                    topic: config.tf_static_topic.clone(),
                    detail: if tree.is_empty() {
                        " (the recording has no static transforms; give a calibration file)".into()
                    } else {
                        format!(" (frames known: {})", tree.frames().join(", "))
                    },
                }
            })?,
        };
        views.push(view_from_messages(c, &info, &color, &depth, pose)?);
    }

    let grid = match (&config.grid, &metadata) {
        (Some(grid), _) => *grid,
        (None, Some(meta)) => grid_from_metadata(path, meta)?,
        (None, None) => HeightmapGrid::ravens(),
    };
    let instruction = match &query.instruction {
        Some(text) => text.clone(),
        None => instructions
            .iter()
            .filter(|(t, _)| *t <= chosen.anchor_ns.max(first_log))
            .max_by_key(|(t, _)| *t)
            .or_else(|| instructions.first())
            .map(|(_, s)| s.clone())
            .ok_or_else(|| missing(&config.instruction_topic, "the instruction (or pass one)"))?,
    };
    let mut episode = Episode::new(instruction, views, grid)?;
    if let Some(Value::Object(extra)) = metadata.as_ref().and_then(|m| m.get("extra")) {
        episode.extra = extra.clone();
    } else {
        episode.extra = Map::new();
    }
    Ok(BagFrames {
        episode,
        stamp: Time::from_nanos(chosen.anchor_ns),
        spread_s: chosen.spread_s,
        stamps,
    })
}

fn grid_from_metadata(path: &Path, meta: &Value) -> Result<HeightmapGrid, RosError> {
    let bad = |field: &str, reason: String| RosError::Config {
        path: PathBuf::from(format!(
            "{} (metadata `{EPISODE_METADATA}`)",
            path.display()
        )),
        field: field.into(),
        reason,
    };
    let ravens = HeightmapGrid::ravens();
    let bounds = match meta.get("workspace_bounds") {
        Some(v) => {
            let b: [[f64; 2]; 3] = serde_json::from_value(v.clone())
                .map_err(|e| bad("workspace_bounds", e.to_string()))?;
            WorkspaceBounds::from_array(b).map_err(|e| bad("workspace_bounds", e.to_string()))?
        }
        None => *ravens.bounds(),
    };
    let pixel = meta
        .get("pixel_size")
        .and_then(Value::as_f64)
        .unwrap_or(ravens.pixel_size_m());
    HeightmapGrid::new(bounds, pixel).map_err(|e| bad("pixel_size", e.to_string()))
}
