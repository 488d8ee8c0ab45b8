//! `ssr train reasoner` and `ssr eval-reasoner` end to end, tiny preset.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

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

#[test]
fn train_resume_and_evaluate() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("reasoner");
    let out_s = out.to_str().unwrap();
    let train = |steps: &str, resume: bool| {
        let mut args = vec![
            "train",
            "reasoner",
            "--preset",
            "tiny",
            "--scenes",
            "8",
            "--steps",
            steps,
            "--batch-size",
            "4",
            "--validation-scenes",
            "4",
            "--validate-every",
            "2",
            "--checkpoint-every",
            "2",
            "--out",
            out_s,
        ];
        if resume {
            args.push("--resume");
        }
        ssr(&args)
    };
    let first = ok(&train("2", false));
    assert!(first.contains("step      2: train loss"), "{first}");
    assert!(first.contains("done: 2 steps"), "{first}");
    let second = ok(&train("4", true));
    assert!(second.contains("from step 2"), "{second}");
    assert!(second.contains("done: 4 steps"), "{second}");

    let eval = ok(&ssr(&[
        "eval-reasoner",
        "--weights",
        out_s,
        "--episodes",
        "3",
        "--split",
        "unseen",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(eval.trim()).unwrap();
    assert_eq!(v["split"], "unseen");
    assert_eq!(v["episodes"], 3);
    assert_eq!(v["trained_steps"], 4);
    for key in [
        "place_exact",
        "pick_exact",
        "place_precision",
        "place_recall",
    ] {
        let x = v[key].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&x), "{key} = {x}");
    }
    let table = ok(&ssr(&[
        "eval-reasoner",
        "--weights",
        out_s,
        "--episodes",
        "2",
        "--select",
        "top-k:2",
    ]));
    assert!(table.contains("| place |"), "{table}");

    // Per colour: every scene counted once per role, and the JSON agrees
    // with the overall rate (one scene per pass in both).
    let eval = ok(&ssr(&[
        "eval-reasoner",
        "--weights",
        out_s,
        "--episodes",
        "4",
        "--split",
        "unseen",
        "--batch-size",
        "1",
        "--by-color",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(eval.trim()).unwrap();
    let colors = v["place_exact_by_color"].as_object().unwrap();
    let (mut scenes, mut exact) = (0, 0);
    for t in colors.values() {
        scenes += t["pick"]["episodes"].as_u64().unwrap();
        exact += t["pick"]["successes"].as_u64().unwrap();
    }
    assert_eq!(scenes, 4, "{eval}");
    assert!(
        (exact as f64 / 4.0 - v["place_exact"].as_f64().unwrap()).abs() < 1e-9,
        "{eval}"
    );
    let table = ok(&ssr(&[
        "eval-reasoner",
        "--weights",
        out_s,
        "--episodes",
        "2",
        "--by-color",
    ]));
    assert!(table.contains("pick exact set by colour"), "{table}");
}

/// `--tasks` trains on relation scenes beside the middle task's, the
/// checkpoint records the relations (the middle one is always there), and
/// `eval-reasoner --task` reads a relation's test scenes.
#[test]
fn a_reasoner_trained_on_relations_records_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("reasoner");
    let out_s = out.to_str().unwrap();
    let first = ok(&ssr(&[
        "train",
        "reasoner",
        "--preset",
        "tiny",
        "--scenes",
        "8",
        "--steps",
        "2",
        "--batch-size",
        "4",
        "--validation-scenes",
        "4",
        "--validate-every",
        "2",
        "--tasks",
        "middle,in,behind",
        "--out",
        out_s,
    ]));
    assert!(first.contains("on scenes of in, behind"), "{first}");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("reasoner.json")).unwrap()).unwrap();
    assert_eq!(
        meta["training"]["tasks"],
        serde_json::json!(["in", "behind"])
    );
    let eval = ok(&ssr(&[
        "eval-reasoner",
        "--weights",
        out_s,
        "--task",
        "behind",
        "--episodes",
        "3",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(eval.trim()).unwrap();
    assert_eq!(
        (v["task"].as_str(), v["episodes"].as_u64()),
        (Some("behind"), Some(3))
    );
    let refused = ssr(&[
        "eval-reasoner",
        "--weights",
        out_s,
        "--task",
        "behind",
        "--by-color",
    ]);
    assert!(!refused.status.success());
}

#[test]
fn clear_errors_for_missing_weights_and_clip_files() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("none");
    let out = ssr(&["eval-reasoner", "--weights", missing.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("reasoner.json") && err.contains("ssr train reasoner"),
        "{err}"
    );

    let out = ssr(&[
        "train",
        "reasoner",
        "--encoder",
        "clip",
        "--out",
        tmp.path().join("c").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--clip-dir"), "{err}");

    let out = ssr(&["eval-reasoner", "--select", "most:3"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a selection"));
}
