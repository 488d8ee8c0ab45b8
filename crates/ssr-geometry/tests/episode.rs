//! The external episode format: round trips, and a typed error naming the
//! file and field for each kind of bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::{Path, PathBuf};

use ssr_core::{io, Error, Grid, HeightmapGrid};
use ssr_geometry::synthetic::BoxScene;
use ssr_geometry::{Camera, Episode, Intrinsics};

/// The Ravens rig at 1/20 of the resolution: 24 x 32 images.
fn small_rig() -> Vec<Camera> {
    Camera::ravens_rig()
        .iter()
        .map(|c| {
            let k = Intrinsics {
                fx: 22.5,
                fy: 22.5,
                cx: 16.0,
                cy: 12.0,
            };
            Camera::new((24, 32), k, c.z_range(), *c.world_from_camera()).unwrap()
        })
        .collect()
}

fn write_small_episode(dir: &Path) -> Episode {
    let cams = small_rig();
    let scene = BoxScene::demo();
    let frames = cams.iter().map(|c| scene.render(c)).collect();
    let mut ep =
        Episode::from_cameras("pick the red box", &cams, frames, HeightmapGrid::ravens()).unwrap();
    ep.extra.insert("seed".into(), serde_json::json!(7));
    ep.write(dir).unwrap();
    ep
}

fn edit_json(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("episode.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
}

/// A fresh valid episode in a temporary folder.
fn fixture() -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ep");
    write_small_episode(&dir);
    (tmp, dir)
}

#[test]
fn write_then_read_round_trips() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ep");
    let original = write_small_episode(&dir);
    let back = Episode::read(&dir).unwrap();
    assert_eq!(back.instruction(), "pick the red box");
    assert_eq!(back.grid(), original.grid());
    assert_eq!(back.extra["seed"], 7);
    for (a, b) in original.views().iter().zip(back.views()) {
        assert_eq!(a.dir, b.dir);
        assert_eq!(a.camera.intrinsics(), b.camera.intrinsics());
        assert!((a.camera.position() - b.camera.position()).norm() < 1e-12);
        assert!(
            a.camera
                .world_from_camera()
                .rotation
                .angle_to(&b.camera.world_from_camera().rotation)
                < 1e-9
        );
        assert_eq!(a.frame.color, b.frame.color);
        // Depth is stored in whole millimetres.
        for (x, y) in a
            .frame
            .depth
            .as_slice()
            .iter()
            .zip(b.frame.depth.as_slice())
        {
            assert!((x - y).abs() <= 0.0005 + 1e-6, "{x} vs {y}");
        }
    }
    // Writing over an existing episode is refused and leaves it intact.
    let err = original.write(&dir).unwrap_err().to_string();
    assert!(err.contains("already exists"), "{err}");
    assert!(Episode::read(&dir).is_ok());
    // No temporary folder is left behind.
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
}

#[test]
fn unknown_keys_are_ignored_and_kept() {
    let (_tmp, dir) = fixture();
    edit_json(&dir, |v| {
        v["recorder"] = serde_json::json!({"name": "pybullet", "objects": [1, 2]});
        v["cameras"][0]["serial"] = serde_json::json!("D415-1234");
    });
    let ep = Episode::read(&dir).unwrap();
    assert_eq!(ep.extra["recorder"]["name"], "pybullet");
    assert_eq!(ep.views()[0].extra["serial"], "D415-1234");
}

fn read_err(dir: &Path) -> String {
    let err = Episode::read(dir).unwrap_err();
    err.to_string()
}

#[test]
fn missing_files_are_named() {
    let (tmp, dir) = fixture();
    std::fs::remove_file(dir.join("cam1/depth.png")).unwrap();
    let err = read_err(&dir);
    assert!(
        err.contains("cam1/depth.png") && err.contains("depth image of camera `cam1`"),
        "{err}"
    );

    let err = read_err(&tmp.path().join("nowhere"));
    assert!(
        err.contains("episode.json") && err.contains("does not exist"),
        "{err}"
    );
}

#[test]
fn missing_and_mistyped_keys_are_named() {
    let (_tmp, dir) = fixture();
    edit_json(&dir, |v| {
        v.as_object_mut().unwrap().remove("pixel_size");
    });
    let err = read_err(&dir);
    assert!(
        err.contains("episode.json") && err.contains("missing field `pixel_size`"),
        "{err}"
    );

    let (_tmp, dir) = fixture();
    edit_json(&dir, |v| {
        v["cameras"][2]
            .as_object_mut()
            .unwrap()
            .remove("zrange")
            .map(drop)
            .unwrap()
    });
    assert!(read_err(&dir).contains("missing field `zrange`"));

    let (_tmp, dir) = fixture();
    edit_json(&dir, |v| {
        v["cameras"][0]["image_size"] = serde_json::json!("480x640")
    });
    assert!(read_err(&dir).contains("invalid type"));

    let (_tmp, dir) = fixture();
    std::fs::write(dir.join("episode.json"), "{ not json").unwrap();
    assert!(read_err(&dir).contains("invalid JSON"));
}

#[test]
fn image_size_mismatch_is_named() {
    let (_tmp, dir) = fixture();
    edit_json(&dir, |v| {
        v["cameras"][1]["image_size"] = serde_json::json!([48, 64])
    });
    let err = read_err(&dir);
    assert!(
        err.contains("cam1/color.png")
            && err.contains("expected 48 x 64")
            && err.contains("found 24 x 32"),
        "{err}"
    );
    // A depth image of another size than the colour image.
    let (_tmp, dir) = fixture();
    io::write_u16_png(&dir.join("cam0/depth.png"), &Grid::new(10, 10, 500)).unwrap();
    let err = read_err(&dir);
    assert!(
        err.contains("cam0/depth.png") && err.contains("found 10 x 10"),
        "{err}"
    );
    // A colour image where depth should be.
    let (_tmp, dir) = fixture();
    std::fs::copy(dir.join("cam0/color.png"), dir.join("cam0/depth.png")).unwrap();
    let err = read_err(&dir);
    assert!(
        err.contains("cam0/depth.png") && err.contains("16-bit"),
        "{err}"
    );
}

#[test]
fn bad_calibration_values_are_named() {
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|v| v["cameras"][1]["rotation"] = serde_json::json!([0.0, 0.0, 0.0, 0.0])),
            "cameras[1].rotation",
        ),
        (
            Box::new(|v| v["cameras"][0]["rotation"] = serde_json::json!([1.0, 1.0, 0.0, 0.0])),
            "unit norm",
        ),
        (
            Box::new(|v| v["cameras"][2]["intrinsics"][0][0] = serde_json::json!(-450.0)),
            "cameras[2].intrinsics",
        ),
        (
            Box::new(|v| v["cameras"][0]["intrinsics"][2][2] = serde_json::json!(0.0)),
            "[2][2] must be 1",
        ),
        (
            Box::new(|v| v["cameras"][0]["zrange"] = serde_json::json!([1.0, 0.1])),
            "cameras[0].zrange",
        ),
        (
            Box::new(|v| v["cameras"][0]["image_size"] = serde_json::json!([0, 32])),
            "cameras[0].image_size",
        ),
        (
            Box::new(|v| v["cameras"][0]["dir"] = serde_json::json!("../elsewhere")),
            "cameras[0].dir",
        ),
        (
            Box::new(|v| v["cameras"][1]["dir"] = serde_json::json!("cam0")),
            "used by two cameras",
        ),
        (
            Box::new(|v| v["cameras"] = serde_json::json!([])),
            "at least one camera",
        ),
        (
            Box::new(|v| v["workspace_bounds"][0] = serde_json::json!([0.75, 0.25])),
            "workspace_bounds",
        ),
        (
            Box::new(|v| v["pixel_size"] = serde_json::json!(0.0)),
            "pixel_size",
        ),
        (
            Box::new(|v| v["instruction"] = serde_json::json!("  ")),
            "instruction",
        ),
    ];
    for (edit, needle) in cases {
        let (_tmp, dir) = fixture();
        edit_json(&dir, |v| edit(v));
        let err = Episode::read(&dir).unwrap_err();
        assert!(matches!(err, Error::InvalidField { .. }), "{err:?}");
        let msg = err.to_string();
        assert!(
            msg.contains("episode.json") && msg.contains(needle),
            "want `{needle}` in: {msg}"
        );
    }
}

#[test]
fn read_back_episode_fuses_like_the_original() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("full");
    let cams = Camera::ravens_rig();
    let scene = BoxScene::demo();
    let frames = cams.iter().map(|c| scene.render(c)).collect();
    let ep =
        Episode::from_cameras("pick the red box", &cams, frames, HeightmapGrid::ravens()).unwrap();
    ep.write(&dir).unwrap();
    let a = ep.fuse().unwrap();
    let b = Episode::read(&dir).unwrap().fuse().unwrap();
    let ha = a.heightmap.height().as_slice();
    let hb = b.heightmap.height().as_slice();
    // Millimetre depth moves points by under a millimetre; most cells agree to 2 mm.
    let close = ha
        .iter()
        .zip(hb)
        .filter(|(x, y)| (*x - *y).abs() < 0.002)
        .count();
    assert!(close as f64 > 0.97 * ha.len() as f64, "{close}");
}
