//! Recordings written and read back: time selection, encodings, the
//! transform tree, and every kind of bad recording getting an error that
//! names its topic.

use std::path::{Path, PathBuf};

use ssr_core::{Grid, HeightmapGrid};
use ssr_geometry::episode::EpisodeView;
use ssr_geometry::{Camera, Episode, Intrinsics, RgbdFrame};
use ssr_ros::bag_write::{camera_info, color_image, depth_image};
use ssr_ros::msgs::{CameraInfo, Header, Image, StringMsg, TfMessage, Time, TransformStamped};
use ssr_ros::{
    read_bag, write_bag, BagConfig, BagQuery, BagWriter, CameraTopics, ChunkCompression,
    ExportOptions, RosError,
};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

/// A small camera looking down from 0.8 m.
fn camera() -> Result<Camera> {
    let pose = Camera::pose_from_position_xyzw([0.5, 0.0, 0.8], [1.0, 0.0, 0.0, 0.0])?;
    Ok(Camera::new(
        (6, 8),
        Intrinsics {
            fx: 10.0,
            fy: 10.0,
            cx: 4.0,
            cy: 3.0,
        },
        [0.01, 10.0],
        pose,
    )?)
}

/// A view whose colour encodes `shade`, so that frames can be told apart.
fn view(name: &str, shade: u8) -> Result<EpisodeView> {
    let camera = camera()?;
    let frame = RgbdFrame::new(
        Grid::from_fn(6, 8, |p| [shade, p.row as u8, p.col as u8]),
        // Whole millimetres, as an episode folder stores depth.
        Grid::from_fn(6, 8, |p| f32::from(700 + p.col as u16) / 1000.0),
    )?;
    Ok(EpisodeView {
        dir: name.into(),
        camera,
        frame,
        extra: serde_json::Map::new(),
    })
}

fn at(ms: u64) -> Time {
    Time::from_nanos(1_767_225_600_000_000_000 + ms * 1_000_000)
}

fn header(name: &str, ms: u64) -> Header {
    Header {
        stamp: at(ms),
        frame_id: CameraTopics::realsense_frame(name),
    }
}

fn tf(names: &[&str]) -> Result<Vec<u8>> {
    let c = camera()?;
    let (translation, rotation) = ssr_ros::tf::translation_xyzw(c.world_from_camera());
    Ok(TfMessage {
        transforms: names
            .iter()
            .map(|n| TransformStamped {
                header: Header {
                    stamp: at(0),
                    frame_id: "base_link".into(),
                },
                child_frame_id: CameraTopics::realsense_frame(n),
                translation,
                rotation,
            })
            .collect(),
    }
    .encode())
}

/// Writes camera `name`'s calibration and colour at `ms`, and its depth if
/// given, as they are.
fn write_messages(
    bag: &mut BagWriter,
    name: &str,
    ms: u64,
    color: &Image,
    depth: Option<&Image>,
) -> Result<()> {
    let t = CameraTopics::realsense(name);
    let v = view(name, 0)?;
    bag.write(
        &t.info_topic,
        CameraInfo::TYPE,
        at(ms),
        &camera_info(&v, header(name, ms)).encode(),
    )?;
    bag.write(&t.color_topic, Image::TYPE, at(ms), &color.encode())?;
    if let Some(depth) = depth {
        bag.write(&t.depth_topic, Image::TYPE, at(ms), &depth.encode())?;
    }
    Ok(())
}

/// Writes camera `name`'s three messages with colour at `color_ms` and
/// depth at `depth_ms`.
fn write_frames(
    bag: &mut BagWriter,
    name: &str,
    shade: u8,
    color_ms: u64,
    depth_ms: u64,
) -> Result<()> {
    let v = view(name, shade)?;
    let color = color_image(&v, header(name, color_ms));
    write_messages(bag, name, color_ms, &color, None)?;
    let depth = depth_image(&v, header(name, depth_ms));
    let topic = CameraTopics::realsense(name).depth_topic;
    bag.write(&topic, Image::TYPE, at(depth_ms), &depth.encode())?;
    Ok(())
}

fn new_bag(dir: &Path, file: &str, names: &[&str]) -> Result<(BagWriter, PathBuf)> {
    let path = dir.join(file);
    let mut bag = BagWriter::create(&path)?;
    bag.write("/tf_static", TfMessage::TYPE, at(0), &tf(names)?)?;
    bag.write(
        "/ssr/instruction",
        StringMsg::TYPE,
        at(0),
        &StringMsg {
            data: "pick the red block".into(),
        }
        .encode(),
    )?;
    Ok((bag, path))
}

fn shade_of(frames: &ssr_ros::BagFrames, camera: usize) -> u8 {
    frames.episode.views()[camera].frame.color.as_slice()[0][0]
}

#[test]
fn an_episode_reads_back_as_the_same_frames_and_grid() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let grid = HeightmapGrid::new(
        ssr_core::WorkspaceBounds::from_array([[0.2, 0.8], [-0.4, 0.4], [0.0, 0.3]])?,
        0.005,
    )?;
    let mut episode = Episode::new(
        "put the blue block in the bowl",
        vec![view("top", 10)?, view("side", 20)?],
        grid,
    )?;
    episode.extra.insert("seed".into(), serde_json::json!(7));
    let path = dir.path().join("ep.mcap");
    write_bag(&episode, &path, &ExportOptions::default())?;
    let read = read_bag(&path, &BagConfig::default(), &BagQuery::default())?;
    assert_eq!(read.episode.instruction(), episode.instruction());
    assert_eq!(read.episode.grid(), episode.grid());
    assert_eq!(read.episode.extra, episode.extra);
    // Cameras are found by topic name, in name order.
    let names: Vec<_> = read
        .episode
        .views()
        .iter()
        .map(|v| v.dir.as_str())
        .collect();
    assert_eq!(names, ["side", "top"]);
    for v in read.episode.views() {
        let original = episode
            .views()
            .iter()
            .find(|o| o.dir == v.dir)
            .ok_or("camera lost")?;
        assert_eq!(v.frame, original.frame, "{}", v.dir);
        assert_eq!(v.camera.intrinsics(), original.camera.intrinsics());
        assert!((v.camera.position() - original.camera.position()).norm() < 1e-12);
        let (a, b) = (
            v.camera.world_from_camera().rotation,
            original.camera.world_from_camera().rotation,
        );
        assert!(a.angle_to(&b) < 1e-12);
    }
    // Writing over an existing recording is refused.
    assert!(write_bag(&episode, &path, &ExportOptions::default()).is_err());

    // Compressed chunks (as `ros2 bag record` can write them) read the same.
    for compression in [ChunkCompression::Zstd, ChunkCompression::Lz4] {
        let packed = dir.path().join(format!("{compression:?}.mcap"));
        let options = ExportOptions {
            compression,
            ..ExportOptions::default()
        };
        write_bag(&episode, &packed, &options)?;
        assert!(std::fs::metadata(&packed)?.len() < std::fs::metadata(&path)?.len());
        let again = read_bag(&packed, &BagConfig::default(), &BagQuery::default())?;
        assert_eq!(again.episode, read.episode, "{compression:?}");
    }
    Ok(())
}

#[test]
fn the_time_picks_the_latest_synchronised_set_before_it() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mut bag, path) = new_bag(dir.path(), "three.mcap", &["a", "b"])?;
    // Sets at 0, 33 and 66 ms; at 66 camera b's depth lags by 40 ms.
    for (k, ms) in [0u64, 33, 66].into_iter().enumerate() {
        let shade = 10 * (k as u8 + 1);
        write_frames(&mut bag, "a", shade, ms, ms)?;
        write_frames(
            &mut bag,
            "b",
            shade,
            ms + 2,
            if ms == 66 { ms + 40 } else { ms + 1 },
        )?;
    }
    bag.finish()?;
    let config = BagConfig::default();
    let read = |time_s| {
        read_bag(
            &path,
            &config,
            &BagQuery {
                time_s,
                instruction: None,
            },
        )
    };

    // The last set's lagging depth (106 ms) lies past 66 + 30 ms: at the
    // end of the recording the set anchored at 66 pairs b's depth 106 with
    // a's 66, outside the window, so the set at 33 is read.
    let last = read(None)?;
    assert_eq!((shade_of(&last, 0), shade_of(&last, 1)), (20, 20));
    assert!(last.spread_s <= 0.03);
    // Up to 10 ms after the start only the first set exists.
    let first = read(Some(0.010))?;
    assert_eq!((shade_of(&first, 0), shade_of(&first, 1)), (10, 10));
    assert_eq!(first.stamp, at(0));
    // A tighter window than the 2 ms skew refuses every set, naming a topic.
    let tight = BagConfig {
        sync_window_s: 0.001,
        ..BagConfig::default()
    };
    let err = read_bag(&path, &tight, &BagQuery::default()).unwrap_err();
    assert!(
        matches!(&err, RosError::Unsynchronised { topic, .. } if topic.starts_with("/b/")),
        "{err}"
    );
    // A negative time is an error, not the start.
    assert!(read(Some(-1.0)).is_err());
    Ok(())
}

#[test]
fn bgr_and_metre_depth_read_as_rgb_and_millimetres_do() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mut bag, path) = new_bag(dir.path(), "enc.mcap", &["a"])?;
    let v = view("a", 99)?;
    let mut color = color_image(&v, header("a", 0));
    color.encoding = "bgr8".into();
    for px in color.data.chunks_mut(3) {
        px.swap(0, 2);
    }
    let depth_mm = depth_image(&v, header("a", 0));
    let metres: Vec<u8> = depth_mm
        .data
        .chunks(2)
        .flat_map(|b| (f32::from(u16::from_le_bytes([b[0], b[1]])) / 1000.0).to_le_bytes())
        .collect();
    let depth = Image {
        encoding: "32FC1".into(),
        step: depth_mm.width * 4,
        data: metres,
        ..depth_mm
    };
    write_messages(&mut bag, "a", 0, &color, Some(&depth))?;
    bag.finish()?;
    let read = read_bag(&path, &BagConfig::default(), &BagQuery::default())?;
    let expected = ssr_geometry::episode::depth_to_mm;
    let got = &read.episode.views()[0].frame;
    assert_eq!(got.color, v.frame.color);
    assert_eq!(
        got.depth.map(|&d| expected(d)),
        v.frame.depth.map(|&d| expected(d))
    );
    Ok(())
}

#[test]
fn bad_recordings_name_their_topic() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let read =
        |path: &Path| read_bag(path, &BagConfig::default(), &BagQuery::default()).map(|_| ());

    // No depth topic for camera a.
    let (mut bag, missing) = new_bag(dir.path(), "missing.mcap", &["a"])?;
    let v = view("a", 1)?;
    let t = CameraTopics::realsense("a");
    write_messages(&mut bag, "a", 0, &color_image(&v, header("a", 0)), None)?;
    bag.finish()?;
    let err = read(&missing).unwrap_err();
    assert!(
        matches!(&err, RosError::MissingTopic { topic, .. } if topic == "/a/aligned_depth_to_color/image_raw"),
        "{err}"
    );

    // A YUV colour image.
    let (mut bag, yuv) = new_bag(dir.path(), "yuv.mcap", &["a"])?;
    let mut color = color_image(&v, header("a", 0));
    color.encoding = "yuv422".into();
    let depth = depth_image(&v, header("a", 0));
    write_messages(&mut bag, "a", 0, &color, Some(&depth))?;
    bag.finish()?;
    let err = read(&yuv).unwrap_err();
    assert!(
        matches!(&err, RosError::UnsupportedEncoding { topic, encoding, .. } if topic == "/a/color/image_raw" && encoding == "yuv422"),
        "{err}"
    );

    // A depth stream that stops: the only depth is 500 ms before the colour.
    let (mut bag, stalled) = new_bag(dir.path(), "stalled.mcap", &["a"])?;
    write_frames(&mut bag, "a", 1, 600, 100)?;
    bag.finish()?;
    let err = read(&stalled).unwrap_err();
    assert!(
        matches!(&err, RosError::Unsynchronised { topic, .. } if topic == "/a/aligned_depth_to_color/image_raw"),
        "{err}"
    );

    // Poses for another camera only.
    let (mut bag, no_tf) = new_bag(dir.path(), "no_tf.mcap", &["other"])?;
    write_frames(&mut bag, "a", 1, 0, 0)?;
    bag.finish()?;
    let err = read(&no_tf).unwrap_err();
    assert!(
        matches!(&err, RosError::MissingTransform { frame, .. } if frame == "a_color_optical_frame"),
        "{err}"
    );
    assert!(
        err.to_string().contains("other_color_optical_frame"),
        "{err}"
    );

    // A depth image of another size than the colour.
    let (mut bag, sizes) = new_bag(dir.path(), "sizes.mcap", &["a"])?;
    let mut depth = depth_image(&v, header("a", 0));
    depth.height = 3;
    depth.data.truncate((depth.step * 3) as usize);
    write_messages(
        &mut bag,
        "a",
        0,
        &color_image(&v, header("a", 0)),
        Some(&depth),
    )?;
    bag.finish()?;
    let err = read(&sizes).unwrap_err();
    assert!(
        matches!(&err, RosError::BadMessage { topic, .. } if topic == "/a/aligned_depth_to_color/image_raw"),
        "{err}"
    );

    // A good recording cut short: the container reader says so.
    let (mut bag, good) = new_bag(dir.path(), "good.mcap", &["a"])?;
    write_frames(&mut bag, "a", 1, 0, 0)?;
    bag.finish()?;
    read(&good)?;
    let bytes = std::fs::read(&good)?;
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3])?;
    let err = read(&cut).unwrap_err();
    assert!(
        matches!(&err, RosError::Container { path, .. } if path == &cut),
        "{err}"
    );

    // A colour topic of another type.
    let (mut bag, typed) = new_bag(dir.path(), "typed.mcap", &["a"])?;
    bag.write(
        &t.color_topic,
        StringMsg::TYPE,
        at(0),
        &StringMsg::default().encode(),
    )?;
    bag.finish()?;
    let err = read(&typed).unwrap_err();
    assert!(
        matches!(&err, RosError::WrongType { topic, .. } if topic == "/a/color/image_raw"),
        "{err}"
    );

    // Not a recording at all.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file")?;
    assert!(matches!(read(&junk), Err(RosError::Container { .. })));
    Ok(())
}

#[test]
fn a_calibration_file_places_cameras_without_tf() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("cal.mcap");
    let mut bag = BagWriter::create(&path)?;
    write_frames(&mut bag, "a", 5, 0, 0)?;
    bag.write(
        "/ssr/instruction",
        StringMsg::TYPE,
        at(0),
        &StringMsg {
            data: "pick the red block".into(),
        }
        .encode(),
    )?;
    bag.finish()?;
    let cal = dir.path().join("calibration.json");
    std::fs::write(
        &cal,
        r#"{"base_frame": "base_link", "cameras": {"a": {"position": [0.1, 0.2, 0.9], "rotation": [1, 0, 0, 0]}}}"#,
    )?;
    let cfg = dir.path().join("bag.json");
    std::fs::write(
        &cfg,
        r#"{"cameras": ["a"], "calibration": "calibration.json"}"#,
    )?;
    let read = read_bag(&path, &BagConfig::read(&cfg)?, &BagQuery::default())?;
    let p = read.episode.views()[0].camera.position();
    assert!(
        (p.coords - nalgebra::Vector3::new(0.1, 0.2, 0.9)).norm() < 1e-12,
        "{p}"
    );

    // Without one, the missing transforms are named.
    let err = read_bag(&path, &BagConfig::default(), &BagQuery::default()).unwrap_err();
    assert!(err.to_string().contains("no static transforms"), "{err}");
    Ok(())
}
