//! `ssr generate` and `ssr show` end to end.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

fn ssr(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ssr"))
        .args(args)
        .arg("--out")
        .arg(dir)
        .output()
        .unwrap()
}

#[test]
fn generate_writes_readable_episodes_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let args = [
        "generate",
        "--split",
        "unseen",
        "--episodes",
        "2",
        "--seed",
        "5",
        "--partition",
        "validation",
    ];
    let first = ssr(&args, &out);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(String::from_utf8_lossy(&first.stdout).contains("wrote 2 episodes, 0 already present"));
    let again = ssr(&args, &out);
    assert!(String::from_utf8_lossy(&again.stdout).contains("wrote 0 episodes, 2 already present"));
    let ep = ssr_geometry::Episode::read(out.join("unseen-1000000005")).unwrap();
    assert_eq!(ep.extra["seed"], 1_000_000_005u64);
    assert_eq!(ep.extra["split"], "unseen");

    let bad = ssr(&["generate", "--episodes", "2", "--shard", "3/2"], &out);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("shard"));
}

#[test]
fn show_writes_the_pictures() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("show");
    let res = ssr(&["show", "--split", "seen", "--seed", "3"], &out);
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let instruction = std::fs::read_to_string(out.join("instruction.txt")).unwrap();
    assert!(instruction.starts_with("pick the "));
    for f in [
        "cam0_front.png",
        "cam1_left.png",
        "cam2_right.png",
        "fused_color.png",
        "fused_height.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let labelled: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("labelled_seen_3_pick_the_"))
        .collect();
    assert_eq!(labelled.len(), 1);
    let img = ssr_core::io::read_rgb_png(&out.join(&labelled[0])).unwrap();
    assert_eq!(img.shape(), (640, 320));
}
