//! `ssr ros` over DDS on loopback: a publisher of a recorded episode (its
//! three cameras, their calibration, /tf_static and the instruction) and
//! the node in two processes; the node's poses must be `ssr predict
//! --episode`'s.
//!
//! DDS discovers peers by multicast. So that nothing leaves this machine,
//! the test runs itself again inside a network namespace of its own with
//! only a loopback interface (`unshare --net`, as root), and both
//! participants are also told to use 127.0.0.1 alone. Where a namespace
//! cannot be made, the test is skipped with a message.
//!
//! `SSR_ROS_DECISIONS=200 SSR_ROS_LATENCY_OUT=FILE` measures the latency
//! from the last frame received to the poses published over 200 decisions
//! (docs/ros.md); the default is 5.

#![cfg(feature = "ros")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::io::Read;
use std::net::{IpAddr, Ipv4Addr};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use ssr_core::HeightmapGrid;
use ssr_geometry::{Camera, Episode};
use ssr_ros::bag_write::{camera_info, color_image, depth_image};
use ssr_ros::msgs::{
    CameraInfo, Header, Image, PoseStamped, StringMsg, TfMessage, Time, TransformStamped,
};
use ssr_ros::node::{self, NodeConfig};
use ssr_ros::CameraTopics;
use ssr_tabletop::{scene_episode, ColorSplit, Scene};

const INSIDE: &str = "SSR_ROS_NETNS";
const TEST: &str = "the_node_answers_on_loopback_with_the_poses_of_predict";
const DOMAIN: u16 = 61;

/// The network interfaces of this process's namespace (`/proc/net/dev`
/// follows the namespace; `/sys/class/net` follows sysfs's mount).
fn interfaces() -> Vec<String> {
    let text = std::fs::read_to_string("/proc/net/dev").unwrap_or_default();
    let mut names: Vec<String> = text
        .lines()
        .filter_map(|l| l.split_once(':'))
        .map(|(name, _)| name.trim().to_string())
        .collect();
    names.sort();
    names
}

fn now() -> Time {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_nanos(d.as_nanos() as u64)
}

#[test]
fn the_node_answers_on_loopback_with_the_poses_of_predict() {
    if std::env::var_os(INSIDE).is_none() {
        // Can this process make a network namespace at all?
        let probe = Command::new("unshare")
            .args(["--net", "--", "ip", "link", "set", "lo", "up"])
            .output();
        if !probe.as_ref().is_ok_and(|o| o.status.success()) {
            eprintln!(
                "skipped: cannot make a private network namespace here (needs root, unshare and ip): {}",
                probe.map_or_else(|e| e.to_string(), |o| String::from_utf8_lossy(&o.stderr).into_owned())
            );
            return;
        }
        let exe = std::env::current_exe().unwrap();
        let status = Command::new("unshare")
            .args([
                "--net",
                "--",
                "sh",
                "-c",
                // Loopback up, multicast on it, and a multicast route to it:
                // discovery stays inside the namespace.
                "ip link set lo up && ip link set lo multicast on && \
                 ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"",
            ])
            .arg(exe)
            .args(["--exact", TEST, "--nocapture", "--test-threads=1"])
            .env(INSIDE, "1")
            .status()
            .unwrap();
        assert!(
            status.success(),
            "the test failed inside its network namespace"
        );
        return;
    }
    // Nothing but loopback, before a single packet is sent.
    assert_eq!(interfaces(), ["lo"], "not in a loopback-only namespace");
    run_loopback();
}

fn run_loopback() {
    let decisions: usize = std::env::var("SSR_ROS_DECISIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    let tmp = tempfile::tempdir().unwrap();
    let scene = Scene::sample(ColorSplit::Seen, 5).unwrap();
    let dir = tmp.path().join("episode");
    scene_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
        .unwrap()
        .write(&dir)
        .unwrap();
    // The frames as a folder stores them (millimetre depth).
    let episode = Episode::read(&dir).unwrap();
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let ssr = env!("CARGO_BIN_EXE_ssr");
    let predicted = Command::new(ssr)
        .current_dir(root)
        .args(["predict", "--cpu", "--json", "--episode"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        predicted.status.success(),
        "{}",
        String::from_utf8_lossy(&predicted.stderr)
    );
    let expected: serde_json::Value = serde_json::from_slice(&predicted.stdout).unwrap();

    let names: Vec<String> = episode.views().iter().map(|v| v.dir.clone()).collect();
    let config = tmp.path().join("node.json");
    std::fs::write(&config, serde_json::json!({ "cameras": names }).to_string()).unwrap();
    let mut child = Command::new(ssr)
        .current_dir(root)
        .args([
            "ros",
            "--cpu",
            "--domain-id",
            &DOMAIN.to_string(),
            "--only-network",
            "127.0.0.1",
        ])
        .arg("--config")
        .arg(&config)
        .args(["--max-requests", &decisions.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();

    let (_context, mut peer) = node::create_node(&NodeConfig {
        domain_id: DOMAIN,
        only_networks: vec![IpAddr::V4(Ipv4Addr::LOCALHOST)],
        node_name: "ssr_test_rig".into(),
        ..NodeConfig::default()
    })
    .unwrap();
    let tf_pub = node::advertise_with::<TfMessage>(
        &mut peer,
        "/tf_static",
        TfMessage::TYPE,
        node::LATCHED_QOS,
    )
    .unwrap();
    let instruction_pub =
        node::advertise::<StringMsg>(&mut peer, "/ssr/instruction", StringMsg::TYPE).unwrap();
    let mut cams = Vec::new();
    for v in episode.views() {
        let t = CameraTopics::realsense(&v.dir);
        cams.push((
            v.clone(),
            node::advertise::<Image>(&mut peer, &t.color_topic, Image::TYPE).unwrap(),
            node::advertise::<Image>(&mut peer, &t.depth_topic, Image::TYPE).unwrap(),
            node::advertise::<CameraInfo>(&mut peer, &t.info_topic, CameraInfo::TYPE).unwrap(),
        ));
    }
    let status_sub =
        node::subscribe::<StringMsg>(&mut peer, "/ssr/status", StringMsg::TYPE, node::COMMAND_QOS)
            .unwrap();
    let pick_sub = node::subscribe::<PoseStamped>(
        &mut peer,
        "/ssr/pick",
        PoseStamped::TYPE,
        node::COMMAND_QOS,
    )
    .unwrap();
    let place_sub = node::subscribe::<PoseStamped>(
        &mut peer,
        "/ssr/place",
        PoseStamped::TYPE,
        node::COMMAND_QOS,
    )
    .unwrap();
    let panel_sub =
        node::subscribe::<Image>(&mut peer, "/ssr/panel", Image::TYPE, node::COMMAND_QOS).unwrap();

    let transforms = episode
        .views()
        .iter()
        .map(|v| {
            let (translation, rotation) =
                ssr_ros::tf::translation_xyzw(v.camera.world_from_camera());
            TransformStamped {
                header: Header {
                    stamp: now(),
                    frame_id: "base_link".into(),
                },
                child_frame_id: CameraTopics::realsense_frame(&v.dir),
                translation,
                rotation,
            }
        })
        .collect();
    tf_pub.publish(TfMessage { transforms }).unwrap();

    // The rig: a synchronised set every 100 ms, as a camera would stream.
    let stop = Arc::new(AtomicBool::new(false));
    let streaming = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let stamp = now();
                for (v, color, depth, info) in &cams {
                    let header = Header {
                        stamp,
                        frame_id: CameraTopics::realsense_frame(&v.dir),
                    };
                    info.publish(camera_info(v, header.clone())).unwrap();
                    color.publish(color_image(v, header.clone())).unwrap();
                    depth.publish(depth_image(v, header)).unwrap();
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        })
    };

    let deadline = Instant::now() + Duration::from_secs(60 + decisions as u64);
    let mut answers = Vec::new();
    let (mut picks, mut places, mut panels) = (Vec::new(), Vec::new(), 0usize);
    while answers.len() < decisions {
        assert!(
            Instant::now() < deadline,
            "no answer in time; answers so far: {answers:?}"
        );
        instruction_pub
            .publish(StringMsg {
                data: episode.instruction().to_string(),
            })
            .unwrap();
        // Until discovery completes an instruction may be lost: ask again
        // after 3 s without an answer.
        let asked = Instant::now();
        let before = answers.len();
        while answers.len() == before && asked.elapsed() < Duration::from_secs(3) {
            while let Ok(Some((s, _))) = status_sub.take() {
                answers.push(serde_json::from_str::<serde_json::Value>(&s.data).unwrap());
            }
            while let Ok(Some((p, _))) = pick_sub.take() {
                picks.push(p);
            }
            while let Ok(Some((p, _))) = place_sub.take() {
                places.push(p);
            }
            while let Ok(Some(_)) = panel_sub.take() {
                panels += 1;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    // The last poses may trail the last status by a moment.
    let settle = Instant::now();
    while (picks.len() < decisions || places.len() < decisions)
        && settle.elapsed() < Duration::from_secs(3)
    {
        while let Ok(Some((p, _))) = pick_sub.take() {
            picks.push(p);
        }
        while let Ok(Some((p, _))) = place_sub.take() {
            places.push(p);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    stop.store(true, Ordering::Relaxed);
    streaming.join().unwrap();

    let mut report = String::new();
    let exited = child.wait().unwrap();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut report)
        .unwrap();
    assert!(exited.success(), "ssr ros failed: {report}");

    for a in &answers {
        assert!(a.get("refused").is_none(), "refused: {a}");
        assert_eq!(a["frame_id"], "base_link");
        for key in ["pick", "place"] {
            for i in 0..3 {
                let (got, want) = (
                    a[key]["position"][i].as_f64().unwrap(),
                    expected[key]["position"][i].as_f64().unwrap(),
                );
                assert!(
                    (got - want).abs() <= 1e-6,
                    "{key}[{i}]: {got} from the node, {want} from predict"
                );
            }
        }
    }
    assert_eq!(picks.len(), decisions, "pick poses received");
    assert_eq!(places.len(), decisions, "place poses received");
    for (pose, key) in picks
        .iter()
        .map(|p| (p, "pick"))
        .chain(places.iter().map(|p| (p, "place")))
    {
        assert_eq!(pose.header.frame_id, "base_link");
        for i in 0..3 {
            let want = expected[key]["position"][i].as_f64().unwrap();
            assert!(
                (pose.position[i] - want).abs() <= 1e-6,
                "{key} pose[{i}]: {} vs {want}",
                pose.position[i]
            );
        }
        // A rotation about +z by the decision's yaw.
        let yaw = expected[key]["yaw"].as_f64().unwrap();
        let q = pose.orientation;
        assert!(q[0].abs() < 1e-9 && q[1].abs() < 1e-9, "{q:?}");
        let got = 2.0 * q[2].atan2(q[3]);
        let d = (got - yaw + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        assert!(d.abs() < 1e-9, "{key} yaw {got} vs {yaw}");
    }
    assert!(panels >= 1, "no explanation panel arrived");

    let report: serde_json::Value =
        serde_json::from_str(report.trim().lines().last().unwrap_or("{}")).unwrap();
    assert_eq!(report["decisions"], decisions, "{report}");
    eprintln!("loopback node over {decisions} decisions: {report}");
    if let Some(out) = std::env::var_os("SSR_ROS_LATENCY_OUT") {
        std::fs::write(out, report.to_string()).unwrap();
    }
}
