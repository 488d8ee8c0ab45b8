//! `ssr heightmap` on the shipped episode fixture.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::PathBuf;
use std::process::Command;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/box_scene")
}

#[test]
fn writes_the_colour_map_and_the_height_array() {
    let out = tempfile::tempdir().unwrap();
    let prefix = out.path().join("maps/box");
    let status = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .args(["heightmap", "--json", "--episode"])
        .arg(fixture())
        .arg("--out")
        .arg(&prefix)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    assert_eq!(summary["rows"], 320);
    assert_eq!(summary["cols"], 160);
    assert_eq!(summary["cameras"], 3);

    let color = ssr_core::io::read_rgb_png(&out.path().join("maps/box.color.png")).unwrap();
    assert_eq!(color.shape(), (320, 160)); // 160 wide, 320 tall
    let height = ssr_core::io::read_npy_f32(&out.path().join("maps/box.height.npy")).unwrap();
    assert_eq!(height.shape(), (320, 160));
    // The red box (top at 5 cm) is centred at world (0.5, 0.1): row 192, column 80.
    assert!(
        (height[(192, 80)] - 0.05).abs() < 0.002,
        "{}",
        height[(192, 80)]
    );
    assert_eq!(color[(192, 80)], [255, 87, 89]);
}

#[test]
fn a_bad_episode_fails_with_a_message_naming_it() {
    let out = tempfile::tempdir().unwrap();
    let result = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .args(["heightmap", "--episode"])
        .arg(out.path().join("missing"))
        .arg("--out")
        .arg(out.path().join("x"))
        .output()
        .unwrap();
    assert!(!result.status.success());
    let err = String::from_utf8_lossy(&result.stderr);
    assert!(
        err.contains("missing/episode.json") && err.contains("does not exist"),
        "{err}"
    );
    assert!(!out.path().join("x.color.png").exists());
}
