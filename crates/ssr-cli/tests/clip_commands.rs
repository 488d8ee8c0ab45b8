//! Both stages on frozen CLIP, end to end through the CLI with the
//! committed tiny CLIP (`crates/ssr-clip/tests/data/tiny_clip`, sizes from
//! its `config.json`): `ssr train reasoner --encoder clip` and `ssr train
//! affordance --encoder clip` train a few steps (and resume), then `ssr
//! predict` decides on a recorded episode with both checkpoints; without
//! the CLIP files every command says how to give them.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

use ssr_core::HeightmapGrid;
use ssr_geometry::Camera;
use ssr_tabletop::{scene_episode, ColorSplit, Scene};

const TINY_CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../ssr-clip/tests/data/tiny_clip"
);

fn ssr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ssr"))
        .args(args)
        .output()
        .unwrap()
}

fn ok(out: &std::process::Output) -> String {
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn err(out: &std::process::Output) -> String {
    assert!(!out.status.success(), "expected a failure");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn both_stages_train_on_tiny_clip_and_predict_decides_with_them() {
    let tmp = tempfile::tempdir().unwrap();
    let reasoner = tmp.path().join("reasoner");
    let affordance = tmp.path().join("affordance");
    let (reasoner_s, affordance_s) = (reasoner.to_str().unwrap(), affordance.to_str().unwrap());

    let trained = ok(&ssr(&[
        "train",
        "reasoner",
        "--encoder",
        "clip",
        "--clip-dir",
        TINY_CLIP,
        "--preset",
        "tiny",
        "--scenes",
        "4",
        "--steps",
        "2",
        "--batch-size",
        "2",
        "--validation-scenes",
        "2",
        "--validate-every",
        "2",
        "--checkpoint-every",
        "2",
        "--cpu",
        "--out",
        reasoner_s,
    ]));
    assert!(trained.contains("done: 2 steps"), "{trained}");

    let affordance_run = |steps: &str, resume: bool, clip: bool| {
        let mut args = vec![
            "train",
            "affordance",
            "--encoder",
            "clip",
            "--preset",
            "tiny",
            "--demos",
            "4",
            "--steps",
            steps,
            "--batch-size",
            "2",
            "--validation-demos",
            "2",
            "--validate-every",
            "2",
            "--checkpoint-every",
            "2",
            "--no-augment",
            "--cpu",
            "--out",
            affordance_s,
        ];
        if clip {
            args.extend(["--clip-dir", TINY_CLIP]);
        }
        if resume {
            args.push("--resume");
        }
        ssr(&args)
    };
    let first = ok(&affordance_run("2", false, true));
    assert!(first.contains("step      2: train loss"), "{first}");
    let e = err(&affordance_run("4", true, false));
    assert!(e.contains("--clip-dir"), "{e}");
    let second = ok(&affordance_run("4", true, true));
    assert!(second.contains("from step 2"), "{second}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(affordance.join("affordance.json")).unwrap())
            .unwrap();
    assert_eq!(meta["network"]["clip"]["projection_dim"], 16);
    assert_eq!(meta["step"], 4);

    let scene = Scene::sample(ColorSplit::Seen, 3).unwrap();
    let episode = tmp.path().join("episode");
    scene_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
        .unwrap()
        .write(&episode)
        .unwrap();
    let predict = |clip: bool| {
        let mut args = vec![
            "predict",
            "--cpu",
            "--json",
            "--episode",
            episode.to_str().unwrap(),
            "--weights",
            affordance_s,
            "--reasoner-weights",
            reasoner_s,
            // Tiny networks are not confident of anything.
            "--min-confidence",
            "0",
        ];
        if clip {
            args.extend(["--clip-dir", TINY_CLIP]);
        }
        ssr(&args)
    };
    let decided = ok(&predict(true));
    let v: serde_json::Value = serde_json::from_str(decided.trim()).unwrap();
    for key in ["pick", "place"] {
        assert_eq!(
            v[key]["position"].as_array().map(Vec::len),
            Some(3),
            "{key}: {v}"
        );
    }
    assert!(
        v["objects"].as_array().is_some_and(|o| !o.is_empty()),
        "{v}"
    );
    let e = err(&predict(false));
    assert!(e.contains("CLIP") && e.contains("--clip-dir"), "{e}");
}
