//! `ssr predict` refuses nonsense with a non-zero exit and no pose, and
//! reports how it read a typed instruction and how confident it is.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

use ssr_core::HeightmapGrid;
use ssr_geometry::Camera;

use ssr_tabletop::{scene_episode, ColorSplit, Paraphrase, Scene};

#[test]
fn predict_exits_non_zero_on_a_refusal_and_reports_confidence_otherwise() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = Scene::sample(ColorSplit::Seen, 4).unwrap();
    scene_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
        .unwrap()
        .write(tmp.path().join("episode"))
        .unwrap();
    let ssr = env!("CARGO_BIN_EXE_ssr");
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let run = |instruction: &str| {
        Command::new(ssr)
            .current_dir(root)
            .args(["predict", "--cpu", "--json", "--episode"])
            .arg(tmp.path().join("episode"))
            .args(["--instruction", instruction])
            .output()
            .unwrap()
    };
    let refused = run("zorp blick quux");
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("refused") && stderr.contains("zorp"),
        "{stderr}"
    );
    // With --json the refusal is one JSON object, and no pose.
    let refusal: serde_json::Value = serde_json::from_slice(&refused.stdout).unwrap();
    assert_eq!(refusal["refused"]["kind"], "unknown_words", "{refusal}");
    assert!(
        refusal["pick"].is_null(),
        "a refusal prints no pose: {refusal}"
    );

    let typed = scene.slots.render(Paraphrase::Fronted);
    let ok = run(&format!("{typed} Please, kindly."));
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let value: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert_eq!(value["canonical_instruction"], scene.instruction());
    assert_eq!(value["unknown_words"], serde_json::json!(["kindly"]));
    for key in ["relevance_margin", "pick_peak", "place_peak", "confidence"] {
        assert!(
            value["confidence"][key].as_f64().unwrap() > 0.0,
            "{key}: {value}"
        );
    }
    // Our own render: the open table is at its reference brightness.
    assert_eq!(value["exposure_gain"].as_f64(), Some(1.0), "{value}");
}

/// The same episode and weights give the same decision, to the bit, run
/// after run and with one or two threads.
#[test]
fn decisions_are_bit_identical_across_runs_and_thread_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = Scene::sample(ColorSplit::Seen, 6).unwrap();
    scene_episode(
        &scene,
        &ssr_geometry::Camera::ravens_rig(),
        HeightmapGrid::ravens(),
    )
    .unwrap()
    .write(tmp.path().join("episode"))
    .unwrap();
    let run = |threads: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
            .env("RAYON_NUM_THREADS", threads)
            .args(["predict", "--cpu", "--json", "--episode"])
            .arg(tmp.path().join("episode"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let first = run("2");
    assert_eq!(run("2"), first, "two runs, two threads");
    assert_eq!(run("1"), first, "one thread against two");
}

/// A short soak: latencies are reported in order and resident memory stays
/// flat after warm-up.
#[test]
fn a_short_soak_keeps_memory_flat() {
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .args([
            "soak",
            "--cpu",
            "--json",
            "--decisions",
            "60",
            "--scenes",
            "6",
            "--warmup",
            "12",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let l = &v["latency_ms"];
    let (median, p99, max) = (
        l["median"].as_f64().unwrap(),
        l["p99"].as_f64().unwrap(),
        l["max"].as_f64().unwrap(),
    );
    assert!(0.0 < median && median <= p99 && p99 <= max, "{v}");
    // The six scenes are all decided (a refusal would be counted here, and
    // the soak would go on).
    assert_eq!(v["refused"].as_u64(), Some(0), "{v}");
    let growth = v["growth_after_warmup"].as_f64().unwrap();
    assert!(
        growth < 0.10,
        "resident memory grew by {growth} after warm-up: {v}"
    );
}
