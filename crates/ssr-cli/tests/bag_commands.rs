//! `ssr export-bag` then `ssr predict --bag` decides as `ssr predict
//! --episode` does on the same frames, and a bad recording's error names
//! its topic.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::{Command, Output};

use ssr_core::HeightmapGrid;
use ssr_geometry::Camera;
use ssr_tabletop::{scene_episode, ColorSplit, Scene};

fn ssr(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .args(args)
        .output()
        .unwrap()
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn position(v: &serde_json::Value, key: &str) -> [f64; 3] {
    let p = &v[key]["position"];
    [0, 1, 2].map(|i| p[i].as_f64().unwrap())
}

fn os(s: &str) -> &std::ffi::OsStr {
    s.as_ref()
}

#[test]
fn a_recording_decides_as_its_episode_folder_does() {
    let tmp = tempfile::tempdir().unwrap();
    for (split, seed) in [(ColorSplit::Seen, 11), (ColorSplit::Unseen, 12)] {
        let dir = tmp.path().join(format!("ep{seed}"));
        let scene = Scene::sample(split, seed).unwrap();
        scene_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
            .unwrap()
            .write(&dir)
            .unwrap();
        let bag = tmp.path().join(format!("ep{seed}.mcap"));
        let out = ssr(&[
            os("export-bag"),
            os("--episode"),
            dir.as_os_str(),
            os("--out"),
            bag.as_os_str(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );

        let from_dir = json_of(&ssr(&[
            os("predict"),
            os("--cpu"),
            os("--json"),
            os("--episode"),
            dir.as_os_str(),
        ]));
        let from_bag = json_of(&ssr(&[
            os("predict"),
            os("--cpu"),
            os("--json"),
            os("--bag"),
            bag.as_os_str(),
        ]));
        assert_eq!(from_bag["instruction"], from_dir["instruction"]);
        for key in ["pick", "place"] {
            let (a, b) = (position(&from_bag, key), position(&from_dir, key));
            let d = (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
            assert!(
                d <= 1e-6,
                "{key}: {a:?} from the bag, {b:?} from the folder"
            );
            assert_eq!(from_bag[key]["yaw"], from_dir[key]["yaw"], "{key}");
        }
        assert_eq!(from_bag["objects"], from_dir["objects"]);
    }
}

#[test]
fn a_bad_recording_fails_naming_the_file_or_topic() {
    let tmp = tempfile::tempdir().unwrap();
    let junk = tmp.path().join("junk.mcap");
    std::fs::write(&junk, b"not a recording").unwrap();
    let out = ssr(&[os("predict"), os("--cpu"), os("--bag"), junk.as_os_str()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("junk.mcap") && stderr.contains("MCAP"),
        "{stderr}"
    );

    // A recording with no camera: the error lists what it holds.
    let dir = tmp.path().join("ep");
    let scene = Scene::sample(ColorSplit::Seen, 3).unwrap();
    scene_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
        .unwrap()
        .write(&dir)
        .unwrap();
    let bag = tmp.path().join("ep.mcap");
    assert!(ssr(&[
        os("export-bag"),
        os("--episode"),
        dir.as_os_str(),
        os("--out"),
        bag.as_os_str()
    ])
    .status
    .success());
    let config = tmp.path().join("bag.json");
    std::fs::write(&config, r#"{"cameras": ["wrist"]}"#).unwrap();
    let out = ssr(&[
        os("predict"),
        os("--cpu"),
        os("--bag"),
        bag.as_os_str(),
        os("--bag-config"),
        config.as_os_str(),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("/wrist/color/image_raw") && stderr.contains("/cam0/color/image_raw"),
        "{stderr}"
    );
    // Exporting over an existing file is refused.
    let again = ssr(&[
        os("export-bag"),
        os("--episode"),
        dir.as_os_str(),
        os("--out"),
        bag.as_os_str(),
    ]);
    assert!(!again.status.success());
}
