//! A ROS 2 node in pure Rust (the `ros2-client` DDS client; no ROS
//! installation): it subscribes to each camera's colour, aligned depth and
//! calibration and to `/tf_static`, takes instructions on a topic, and for
//! each instruction publishes the pick and place as
//! `geometry_msgs/PoseStamped` in the base frame, the decision or refusal
//! as JSON on a status topic, and the explanation panel as an image.
//!
//! An instruction is served on the first synchronised set of frames that
//! arrives after it: every camera's colour and depth received after the
//! instruction, their header stamps within [`BagConfig::sync_window_s`]
//! ([`crate::sync`]). Frames received before the instruction are never
//! used, so a decision is never made on a stale set; if no such set
//! arrives within [`NodeConfig::request_timeout_s`] the node publishes a
//! refusal naming the topic that kept the set from forming.
//!
//! The cascade itself is the caller's ([`Decider`]); `ssr ros` plugs in
//! the shipped one.

/// The DDS client, at the version this module uses, for callers that
/// publish or subscribe beside the node (tests, bridges).
pub use ros2_client;

use std::collections::VecDeque;
use std::net::IpAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use serde_json::{json, Value};
use ssr_core::{HeightmapGrid, RgbImage};
use ssr_geometry::Episode;

use crate::config::{BagConfig, CameraTopics};
use crate::error::RosError;
use crate::frames::view_from_messages;
use crate::msgs::{CameraInfo, Header, Image, PoseStamped, StringMsg, TfMessage, Time};
use crate::sync::{synchronise, Stream};
use crate::tf::{translation_xyzw, Calibration, TransformTree};

/// Frames kept per stream while waiting for a synchronised set.
pub const FRAMES_KEPT: usize = 8;
/// The default time an instruction waits for a synchronised set, seconds.
pub const DEFAULT_REQUEST_TIMEOUT_S: f64 = 2.0;

/// Where the node publishes.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputTopics {
    /// `geometry_msgs/PoseStamped`: where to pick, in the base frame.
    pub pick: String,
    /// `geometry_msgs/PoseStamped`: where to place, in the base frame.
    pub place: String,
    /// `std_msgs/String`: the decision or the refusal, as JSON.
    pub status: String,
    /// `sensor_msgs/Image` (`rgb8`): the explanation panel, for rviz.
    pub panel: String,
}

impl Default for OutputTopics {
    fn default() -> Self {
        Self {
            pick: "/ssr/pick".into(),
            place: "/ssr/place".into(),
            status: "/ssr/status".into(),
            panel: "/ssr/panel".into(),
        }
    }
}

/// How the node is wired.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    /// Cameras (at least one), base frame, `/tf_static`, instruction topic,
    /// time window, calibration file and grid: as for a recording.
    pub topics: BagConfig,
    /// Where results go.
    pub outputs: OutputTopics,
    /// The DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// Use only the network interfaces with these addresses (empty: all,
    /// as ROS does); `127.0.0.1` keeps every packet on this machine.
    pub only_networks: Vec<IpAddr>,
    /// How long an instruction waits for a synchronised set, seconds.
    pub request_timeout_s: f64,
    /// The node's name.
    pub node_name: String,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            topics: BagConfig::default(),
            outputs: OutputTopics::default(),
            domain_id: 0,
            only_networks: Vec::new(),
            request_timeout_s: DEFAULT_REQUEST_TIMEOUT_S,
            node_name: "ssr".into(),
        }
    }
}

/// Draws the explanation panel once the poses are out.
pub type PanelFn = Box<dyn FnOnce() -> RgbImage>;

/// A decision to publish.
pub struct Answer {
    /// Pick pose in the base frame.
    pub pick: Isometry3<f64>,
    /// Place pose in the base frame.
    pub place: Isometry3<f64>,
    /// The decision as JSON (the node adds stamps and latency).
    pub status: Value,
    /// Draws the explanation panel, if one is wanted; called after the
    /// poses and the status are published, so that drawing it delays
    /// neither.
    pub panel: Option<PanelFn>,
}

impl std::fmt::Debug for Answer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Answer")
            .field("pick", &self.pick)
            .field("place", &self.place)
            .field("status", &self.status)
            .field("panel", &self.panel.is_some())
            .finish()
    }
}

/// The cascade the node asks: the instruction text and the synchronised
/// frames in, an answer or a refusal (as JSON) out.
pub trait Decider {
    /// Decides on one set of frames.
    fn decide(&mut self, instruction: &str, episode: &Episode) -> Result<Answer, Value>;
}

impl<F: FnMut(&str, &Episode) -> Result<Answer, Value>> Decider for F {
    fn decide(&mut self, instruction: &str, episode: &Episode) -> Result<Answer, Value> {
        self(instruction, episode)
    }
}

/// What a run of the node did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeReport {
    /// Instructions answered with poses.
    pub decisions: usize,
    /// Instructions answered with a refusal (by the cascade or for want of
    /// a synchronised set).
    pub refusals: usize,
    /// Per decision: from the last frame of its set received to the poses
    /// published, milliseconds.
    pub latencies_ms: Vec<f64>,
}

fn middleware(what: impl Into<String>, e: impl std::fmt::Display) -> RosError {
    RosError::Middleware {
        what: what.into(),
        reason: e.to_string(),
    }
}

/// A ROS type name `pkg/msg/Type` as the client's `(pkg, Type)`.
fn type_name(ros_type: &str) -> MessageTypeName {
    let mut parts = ros_type.split('/');
    let pkg = parts.next().unwrap_or_default();
    let ty = parts.next_back().unwrap_or_default();
    MessageTypeName::new(pkg, ty)
}

fn topic_name(topic: &str) -> Result<Name, RosError> {
    Name::parse(topic).map_err(|e| middleware(format!("topic name `{topic}`"), format!("{e:?}")))
}

/// The QoS of sensor streams: best effort, so that both best-effort and
/// reliable publishers match.
pub const SENSOR_QOS: QosProfile = QosProfile::subscription_default()
    .reliability_best_effort()
    .durability(Durability::Volatile)
    .history(History::KeepLast { depth: 4 });
/// `/tf_static`: reliable and transient local, as static broadcasters
/// publish it, so that transforms sent before the node started arrive.
pub const LATCHED_QOS: QosProfile = QosProfile::subscription_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::TransientLocal)
    .history(History::KeepLast { depth: 100 });
/// Instructions and results: reliable, volatile.
pub const COMMAND_QOS: QosProfile = QosProfile::publisher_default()
    .reliability_reliable(WhenFull::DEFAULT)
    .durability(Durability::Volatile)
    .history(History::KeepLast { depth: 10 });

/// A subscription of type `M` on `topic`.
pub fn subscribe<M: 'static>(
    node: &mut Node,
    topic: &str,
    ros_type: &str,
    qos: QosProfile,
) -> Result<Subscription<M>, RosError> {
    let t = node
        .create_topic(&topic_name(topic)?, type_name(ros_type), &qos)
        .map_err(|e| middleware(format!("topic `{topic}`"), e))?;
    node.create_subscription::<M>(&t, Some(qos))
        .map_err(|e| middleware(format!("subscribing to `{topic}`"), e))
}

/// A publisher of type `M` on `topic` (reliable, volatile).
pub fn advertise<M: serde::Serialize>(
    node: &mut Node,
    topic: &str,
    ros_type: &str,
) -> Result<Publisher<M>, RosError> {
    advertise_with(node, topic, ros_type, COMMAND_QOS)
}

/// A publisher of type `M` on `topic` with `qos`.
pub fn advertise_with<M: serde::Serialize>(
    node: &mut Node,
    topic: &str,
    ros_type: &str,
    qos: QosProfile,
) -> Result<Publisher<M>, RosError> {
    let t = node
        .create_topic(&topic_name(topic)?, type_name(ros_type), &qos)
        .map_err(|e| middleware(format!("topic `{topic}`"), e))?;
    node.create_publisher::<M>(&t, Some(qos))
        .map_err(|e| middleware(format!("advertising `{topic}`"), e))
}

/// Creates the DDS participant and a node on it.
pub fn create_node(config: &NodeConfig) -> Result<(Context, Node), RosError> {
    let mut builder = DomainParticipantBuilder::new(config.domain_id);
    if !config.only_networks.is_empty() {
        builder = builder.with_only_networks(config.only_networks.iter().copied());
    }
    let participant = builder
        .build()
        .map_err(|e| middleware("creating the DDS participant", e))?;
    let context = Context::from_domain_participant(participant)
        .map_err(|e| middleware("creating the ROS 2 context", e))?;
    let name = NodeName::new("/", &config.node_name).map_err(|e| {
        middleware(
            format!("node name `{}`", config.node_name),
            format!("{e:?}"),
        )
    })?;
    let node = context
        .new_node(name, NodeOptions::new().enable_rosout(false))
        .map_err(|e| middleware("creating the node", format!("{e:?}")))?;
    Ok((context, node))
}

/// A message and when it arrived.
struct Received<M> {
    msg: M,
    at: Instant,
}

/// One camera's subscriptions and what they brought.
struct CameraInput {
    topics: CameraTopics,
    color_sub: Subscription<Image>,
    depth_sub: Subscription<Image>,
    info_sub: Subscription<CameraInfo>,
    color: VecDeque<Received<Image>>,
    depth: VecDeque<Received<Image>>,
    info: Option<CameraInfo>,
}

/// Takes every message waiting on `sub` into `push`; whether any came.
fn drain<M: serde::de::DeserializeOwned + 'static>(
    sub: &Subscription<M>,
    topic: &str,
    mut push: impl FnMut(M),
) -> bool {
    let mut any = false;
    loop {
        match sub.take() {
            Ok(Some((msg, _))) => {
                push(msg);
                any = true;
            }
            Ok(None) => return any,
            // One message that cannot be read (a publisher of another
            // layout, a corrupt sample) must not stop the node: it is
            // skipped, and the next pass reads on.
            Err(e) => {
                eprintln!("ssr ros: skipped a message on `{topic}` that cannot be read: {e}");
                return any;
            }
        }
    }
}

fn keep(buffer: &mut VecDeque<Received<Image>>, msg: Image) {
    buffer.push_back(Received {
        msg,
        at: Instant::now(),
    });
    while buffer.len() > FRAMES_KEPT {
        buffer.pop_front();
    }
}

/// An instruction waiting for frames.
struct Pending {
    instruction: String,
    at: Instant,
    /// Why the latest attempt could not form a set.
    waiting_for: String,
}

/// The publishers.
struct Outputs {
    pick: Publisher<PoseStamped>,
    place: Publisher<PoseStamped>,
    status: Publisher<StringMsg>,
    panel: Publisher<Image>,
    topics: OutputTopics,
}

impl Outputs {
    /// Publishes a status; a failure is reported on stderr, not fatal.
    fn status(&self, value: &Value) {
        let sent = self.status.publish(StringMsg {
            data: value.to_string(),
        });
        if let Err(e) = sent {
            eprintln!(
                "ssr ros: could not publish on `{}`: {e}",
                self.topics.status
            );
        }
    }
}

fn pose_msg(pose: &Isometry3<f64>, header: &Header) -> PoseStamped {
    let (position, orientation) = translation_xyzw(pose);
    PoseStamped {
        header: header.clone(),
        position,
        orientation,
    }
}

/// Runs the node until `stop` is set or `max_requests` instructions have
/// been answered (`None`: no limit), and reports what it did.
///
/// A node whose decider picks at the first camera's position and places
/// 10 cm beside it, on three RealSense cameras under `base_link`, domain
/// 0 and loopback only (it runs until `stop` is set, so the example is
/// compiled, not run; `ssr ros` plugs in the cascade instead):
///
/// ```no_run
/// use std::sync::atomic::AtomicBool;
/// use nalgebra::{Isometry3, Translation3};
/// use ssr_ros::node::{run, Answer, NodeConfig};
/// use ssr_ros::{BagConfig, CameraTopics};
///
/// let config = NodeConfig {
///     topics: BagConfig {
///         cameras: ["cam0", "cam1", "cam2"].map(CameraTopics::realsense).to_vec(),
///         ..BagConfig::default()
///     },
///     only_networks: vec!["127.0.0.1".parse()?],
///     ..NodeConfig::default()
/// };
/// let mut decide = |instruction: &str, episode: &ssr_geometry::Episode| {
///     let at = episode.views()[0].camera.world_from_camera().translation.vector;
///     Ok(Answer {
///         pick: Isometry3::from_parts(Translation3::from(at), Default::default()),
///         place: Isometry3::from_parts(Translation3::new(at.x + 0.1, at.y, at.z), Default::default()),
///         status: serde_json::json!({"instruction": instruction}),
///         panel: None,
///     })
/// };
/// let stop = AtomicBool::new(false);
/// let report = run(&config, &mut decide, &stop, None)?;
/// println!("{} decisions", report.decisions);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run(
    config: &NodeConfig,
    decider: &mut dyn Decider,
    stop: &AtomicBool,
    max_requests: Option<usize>,
) -> Result<NodeReport, RosError> {
    let topics = &config.topics;
    if topics.cameras.is_empty() {
        return Err(RosError::BadMessage {
            topic: "(config)".into(),
            reason: "the node needs its cameras named (`cameras` in the config file)".into(),
        });
    }
    let calibration = topics
        .calibration
        .as_ref()
        .map(Calibration::read)
        .transpose()?;
    let grid = topics.grid.unwrap_or_else(HeightmapGrid::ravens);
    let (_context, mut node) = create_node(config)?;

    let mut cameras = Vec::with_capacity(topics.cameras.len());
    for c in &topics.cameras {
        cameras.push(CameraInput {
            color_sub: subscribe(&mut node, &c.color_topic, Image::TYPE, SENSOR_QOS)?,
            depth_sub: subscribe(&mut node, &c.depth_topic, Image::TYPE, SENSOR_QOS)?,
            info_sub: subscribe(&mut node, &c.info_topic, CameraInfo::TYPE, SENSOR_QOS)?,
            topics: c.clone(),
            color: VecDeque::new(),
            depth: VecDeque::new(),
            info: None,
        });
    }
    let tf_sub: Subscription<TfMessage> = subscribe(
        &mut node,
        &topics.tf_static_topic,
        TfMessage::TYPE,
        LATCHED_QOS,
    )?;
    let instruction_sub: Subscription<StringMsg> = subscribe(
        &mut node,
        &topics.instruction_topic,
        StringMsg::TYPE,
        COMMAND_QOS,
    )?;
    let outputs = Outputs {
        pick: advertise(&mut node, &config.outputs.pick, PoseStamped::TYPE)?,
        place: advertise(&mut node, &config.outputs.place, PoseStamped::TYPE)?,
        status: advertise(&mut node, &config.outputs.status, StringMsg::TYPE)?,
        panel: advertise(&mut node, &config.outputs.panel, Image::TYPE)?,
        topics: config.outputs.clone(),
    };

    let mut tree = TransformTree::default();
    let mut pending: Option<Pending> = None;
    let mut report = NodeReport::default();
    let timeout = Duration::from_secs_f64(config.request_timeout_s.max(0.0));
    while !stop.load(Ordering::Relaxed) {
        let mut busy = false;
        for cam in &mut cameras {
            let (color, depth) = (&mut cam.color, &mut cam.depth);
            busy |= drain(&cam.color_sub, &cam.topics.color_topic, |m| keep(color, m));
            busy |= drain(&cam.depth_sub, &cam.topics.depth_topic, |m| keep(depth, m));
            let info = &mut cam.info;
            busy |= drain(&cam.info_sub, &cam.topics.info_topic, |m| *info = Some(m));
        }
        let mut bad_tf = None;
        busy |= drain(&tf_sub, &topics.tf_static_topic, |m: TfMessage| {
            if let Err((frame, reason)) = tree.insert(&m.transforms) {
                bad_tf = Some(format!("transform to `{frame}`: {reason}"));
            }
        });
        if let Some(reason) = bad_tf {
            outputs.status(&json!({"refused": {"kind": "bad_transform", "message": reason}}));
        }
        busy |= drain(
            &instruction_sub,
            &topics.instruction_topic,
            |m: StringMsg| {
                // A newer instruction replaces one still waiting.
                pending = Some(Pending {
                    instruction: m.data,
                    at: Instant::now(),
                    waiting_for: "frames".into(),
                });
            },
        );

        if let Some(p) = &mut pending {
            match serve(
                config,
                &calibration,
                &grid,
                &cameras,
                &tree,
                p,
                decider,
                &outputs,
            )? {
                Served::Decided(latency_ms) => {
                    report.decisions += 1;
                    report.latencies_ms.push(latency_ms);
                    pending = None;
                }
                Served::Refused => {
                    report.refusals += 1;
                    pending = None;
                }
                Served::Waiting if p.at.elapsed() > timeout => {
                    outputs.status(&json!({
                        "instruction": p.instruction,
                        "refused": {
                            "kind": "no_synchronised_frames",
                            "message": format!(
                                "no synchronised set of frames arrived within {:.1} s of the instruction: {}",
                                timeout.as_secs_f64(), p.waiting_for
                            ),
                        },
                    }));
                    report.refusals += 1;
                    pending = None;
                }
                Served::Waiting => {}
            }
        }
        if max_requests.is_some_and(|n| report.decisions + report.refusals >= n) {
            break;
        }
        if !busy {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    Ok(report)
}

enum Served {
    Decided(f64),
    Refused,
    Waiting,
}

/// Tries to serve `pending` on frames received after it.
#[allow(clippy::too_many_arguments)]
fn serve(
    config: &NodeConfig,
    calibration: &Option<Calibration>,
    grid: &HeightmapGrid,
    cameras: &[CameraInput],
    tree: &TransformTree,
    pending: &mut Pending,
    decider: &mut dyn Decider,
    outputs: &Outputs,
) -> Result<Served, RosError> {
    let topics = &config.topics;
    // Fresh frames only: those received after the instruction.
    let fresh = |b: &VecDeque<Received<Image>>| -> Vec<usize> {
        let mut idx: Vec<usize> = (0..b.len()).filter(|&i| b[i].at >= pending.at).collect();
        idx.sort_by_key(|&i| b[i].msg.header.stamp);
        idx
    };
    let mut streams = Vec::new();
    let mut index = Vec::new();
    for cam in cameras {
        for (buffer, topic) in [
            (&cam.color, &cam.topics.color_topic),
            (&cam.depth, &cam.topics.depth_topic),
        ] {
            let idx = fresh(buffer);
            if idx.is_empty() {
                pending.waiting_for = format!("nothing on `{topic}` since the instruction");
                return Ok(Served::Waiting);
            }
            streams.push(Stream {
                topic: topic.clone(),
                stamps: idx
                    .iter()
                    .map(|&i| buffer[i].msg.header.stamp.as_nanos())
                    .collect(),
            });
            index.push(idx);
        }
    }
    let chosen = match synchronise(&streams, u64::MAX, topics.sync_window_s) {
        Ok(c) => c,
        Err(e) => {
            pending.waiting_for = e.to_string();
            return Ok(Served::Waiting);
        }
    };
    let mut views = Vec::with_capacity(cameras.len());
    let mut last_received = pending.at;
    for (k, cam) in cameras.iter().enumerate() {
        let color = &cam.color[index[2 * k][chosen.indices[2 * k]]];
        let depth = &cam.depth[index[2 * k + 1][chosen.indices[2 * k + 1]]];
        last_received = last_received.max(color.at).max(depth.at);
        let Some(info) = &cam.info else {
            pending.waiting_for = format!("no calibration on `{}` yet", cam.topics.info_topic);
            return Ok(Served::Waiting);
        };
        let frame = cam.topics.frame.clone().unwrap_or_else(|| {
            color
                .msg
                .header
                .frame_id
                .trim_start_matches('/')
                .to_string()
        });
        let pose = match calibration {
            Some(cal) => cal.pose(&cam.topics.name),
            None => tree.lookup(&topics.base_frame, &frame),
        };
        let Some(pose) = pose else {
            pending.waiting_for = format!(
                "no transform from `{}` to `{frame}` on `{}` (frames known: {})",
                topics.base_frame,
                topics.tf_static_topic,
                tree.frames().join(", ")
            );
            return Ok(Served::Waiting);
        };
        match view_from_messages(&cam.topics, info, &color.msg, &depth.msg, pose) {
            Ok(v) => views.push(v),
            Err(e) => {
                // A bad message does not fix itself by waiting.
                outputs.status(&json!({
                    "instruction": pending.instruction,
                    "refused": {"kind": "bad_frames", "message": e.to_string()},
                }));
                return Ok(Served::Refused);
            }
        }
    }
    let episode = match Episode::new(pending.instruction.clone(), views, *grid) {
        Ok(e) => e,
        Err(e) => {
            outputs.status(&json!({
                "instruction": pending.instruction,
                "refused": {"kind": "bad_frames", "message": e.to_string()},
            }));
            return Ok(Served::Refused);
        }
    };
    let header = Header {
        stamp: Time::from_nanos(chosen.anchor_ns),
        frame_id: topics.base_frame.clone(),
    };
    let stamps = json!({"stamp": header.stamp.as_secs_f64(), "spread_ms": chosen.spread_s * 1e3});
    match decider.decide(&pending.instruction, &episode) {
        Ok(answer) => {
            let sent = outputs
                .pick
                .publish(pose_msg(&answer.pick, &header))
                .map_err(|e| (&outputs.topics.pick, e.to_string()))
                .and_then(|()| {
                    outputs
                        .place
                        .publish(pose_msg(&answer.place, &header))
                        .map_err(|e| (&outputs.topics.place, e.to_string()))
                });
            if let Err((topic, reason)) = sent {
                let message = format!("could not publish on `{topic}`: {reason}");
                eprintln!("ssr ros: {message}");
                outputs.status(&json!({
                    "instruction": pending.instruction,
                    "refused": {"kind": "not_published", "message": message},
                }));
                return Ok(Served::Refused);
            }
            let latency_ms = last_received.elapsed().as_secs_f64() * 1e3;
            let mut status = answer.status;
            if let Value::Object(map) = &mut status {
                map.insert("frames".into(), stamps);
                map.insert("frame_id".into(), json!(topics.base_frame));
                map.insert("latency_ms".into(), json!(latency_ms));
            }
            outputs.status(&status);
            if let Some(draw) = answer.panel {
                let image = Image::rgb8(&draw(), header.clone());
                if let Err(e) = outputs.panel.publish(image) {
                    eprintln!(
                        "ssr ros: could not publish on `{}`: {e}",
                        outputs.topics.panel
                    );
                }
            }
            Ok(Served::Decided(latency_ms))
        }
        Err(refusal) => {
            outputs.status(&json!({
                "instruction": pending.instruction,
                "refused": refusal,
                "frames": stamps,
            }));
            Ok(Served::Refused)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::TransformStamped;

    /// The DDS client's serde CDR and this crate's encoder agree byte for
    /// byte (after the 4-byte encapsulation header the client adds itself).
    #[test]
    fn serde_cdr_matches_the_hand_encoder() -> Result<(), Box<dyn std::error::Error>> {
        let header = Header {
            stamp: Time { sec: 3, nanosec: 9 },
            frame_id: "cam0_color_optical_frame".into(),
        };
        let image = Image {
            header: header.clone(),
            height: 1,
            width: 2,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 4,
            data: vec![1, 2, 3, 4],
        };
        let info = CameraInfo {
            header: header.clone(),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [1.0; 9],
            r: [2.0; 9],
            p: [3.0; 12],
            binning_x: 0,
            binning_y: 1,
            roi: [1, 2, 3, 4],
            roi_do_rectify: true,
        };
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: header.clone(),
                child_frame_id: "x".into(),
                translation: [1.0, 2.0, 3.0],
                rotation: [0.0, 0.0, 0.0, 1.0],
            }],
        };
        let pose = PoseStamped {
            header,
            position: [0.1, 0.2, 0.3],
            orientation: [0.0, 0.0, 0.0, 1.0],
        };
        let s = StringMsg { data: "hi".into() };
        type Le = byteorder::LittleEndian;
        assert_eq!(cdr_encoding::to_vec::<_, Le>(&image)?, image.encode()[4..]);
        assert_eq!(cdr_encoding::to_vec::<_, Le>(&info)?, info.encode()[4..]);
        assert_eq!(cdr_encoding::to_vec::<_, Le>(&tf)?, tf.encode()[4..]);
        assert_eq!(cdr_encoding::to_vec::<_, Le>(&pose)?, pose.encode()[4..]);
        assert_eq!(cdr_encoding::to_vec::<_, Le>(&s)?, s.encode()[4..]);
        let (back, _) = cdr_encoding::from_bytes::<Image, Le>(&image.encode()[4..])?;
        assert_eq!(back, image);
        Ok(())
    }
}
