//! `ssr train affordance` and `ssr eval` end to end, tiny preset.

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

fn train(out: &str, attention: &str, steps: &str, resume: bool) -> std::process::Output {
    let mut args = vec![
        "train",
        "affordance",
        "--preset",
        "tiny",
        "--attention",
        attention,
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
        "--out",
        out,
    ];
    if resume {
        args.push("--resume");
    }
    ssr(&args)
}

#[test]
fn train_resume_and_evaluate_both_agents() {
    let tmp = tempfile::tempdir().unwrap();
    let oracle = tmp.path().join("oracle");
    let oracle_s = oracle.to_str().unwrap();
    let first = ok(&train(oracle_s, "oracle", "2", false));
    assert!(first.contains("step      2: train loss"), "{first}");
    let second = ok(&train(oracle_s, "oracle", "4", true));
    assert!(second.contains("from step 2"), "{second}");
    assert!(second.contains("done: 4 steps"), "{second}");

    let panels = tmp.path().join("panels");
    let json = ok(&ssr(&[
        "eval",
        "--agent",
        "cliport-oracle",
        "--episodes",
        "2",
        "--weights",
        oracle_s,
        "--json",
        "--panels",
        panels.to_str().unwrap(),
    ]));
    let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
    // One explanation panel per failed episode, named by its scene index.
    let failed = (2.0 * (1.0 - v["success_at_0.10"].as_f64().unwrap())).round() as usize;
    let mut written: Vec<String> = std::fs::read_dir(&panels)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().into_string().unwrap())
                .collect()
        })
        .unwrap_or_default();
    written.sort();
    assert_eq!(written.len(), failed, "{written:?}");
    // A network trained four steps fails at least one of the two.
    assert!(failed >= 1);
    for name in &written {
        assert!(name == "episode-0.png" || name == "episode-1.png", "{name}");
        let panel = ssr_core::io::read_rgb_png(&panels.join(name)).unwrap();
        assert_eq!(panel.shape(), (744, 1632));
    }
    for key in [
        "agent",
        "split",
        "episodes",
        "success_at_0.10",
        "success_at_0.05",
        "pick_accuracy",
        "ms_per_decision",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {json}");
    }
    assert_eq!(v["agent"], "cliport-oracle");
    assert_eq!(v["episodes"], 2);
    assert_eq!(v["trained_steps"], 4);
    assert_eq!(v["view"], "topdown");

    // Exported in half precision, the weights serve the same agent, here
    // seeing the scenes through the fused cameras.
    let half = tmp.path().join("half");
    let half_s = half.to_str().unwrap();
    let said = ok(&ssr(&[
        "export",
        "affordance",
        "--from",
        oracle_s,
        "--to",
        half_s,
        "--dtype",
        "f16",
    ]));
    assert!(said.contains("as F16"), "{said}");
    let json = ok(&ssr(&[
        "eval",
        "--agent",
        "cliport-oracle",
        "--episodes",
        "2",
        "--weights",
        half_s,
        "--view",
        "cameras",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
    assert_eq!(
        (v["view"].as_str(), v["trained_steps"].as_u64()),
        (Some("cameras"), Some(4))
    );

    // The cascades read the shipped reasoner and report relevance_exact:
    // the reasoner, not the four-step network, selects, and it selects the
    // references of both episodes exactly.
    let reasoner = concat!(env!("CARGO_MANIFEST_DIR"), "/../../weights/reasoner");
    for agent in ["ssr-all-mask", "ssr-detector"] {
        let json = ok(&ssr(&[
            "eval",
            "--agent",
            agent,
            "--episodes",
            "2",
            "--weights",
            oracle_s,
            "--reasoner-weights",
            reasoner,
            "--json",
        ]));
        let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
        assert_eq!(v["relevance_exact"].as_f64(), Some(1.0), "{agent}: {json}");
    }

    // Weights trained with the attention map do not serve the plain agent.
    let wrong = ssr(&[
        "eval",
        "--agent",
        "cliport",
        "--episodes",
        "1",
        "--weights",
        oracle_s,
    ]);
    assert!(!wrong.status.success());
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("trained with attention"));

    let plain = tmp.path().join("plain");
    let plain_s = plain.to_str().unwrap();
    // The plain agent, trained on scenes seen through the fused cameras.
    let trained = ok(&ssr(&[
        "train",
        "affordance",
        "--preset",
        "tiny",
        "--attention",
        "none",
        "--view",
        "cameras",
        "--randomize-all",
        "--demos",
        "2",
        "--steps",
        "1",
        "--batch-size",
        "2",
        "--validation-demos",
        "1",
        "--out",
        plain_s,
    ]));
    assert!(
        trained.contains("seen by the fused cameras, domain-randomised over 11 perturbations"),
        "{trained}"
    );
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(plain.join("affordance.json")).unwrap()).unwrap();
    assert_eq!(meta["training"]["view"], "cameras");
    assert_eq!(meta["training"]["randomize"], true);
    assert_eq!(meta["training"]["randomize_all"], true);

    // Evaluated under perturbations of the cameras: the JSON names them,
    // and the top-down view refuses them.
    let json = ok(&ssr(&[
        "eval",
        "--agent",
        "cliport",
        "--episodes",
        "1",
        "--weights",
        plain_s,
        "--view",
        "cameras",
        "--perturb",
        "arm, light-direction",
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
    assert_eq!(
        v["perturbations"],
        serde_json::json!(["arm", "light-direction"])
    );
    assert_eq!(v["episodes"], 1);
    let topdown = ssr(&[
        "eval",
        "--agent",
        "cliport",
        "--episodes",
        "1",
        "--weights",
        plain_s,
        "--perturb",
        "all",
    ]);
    assert!(!topdown.status.success());
    assert!(
        String::from_utf8_lossy(&topdown.stderr).contains("--view cameras"),
        "{}",
        String::from_utf8_lossy(&topdown.stderr)
    );
    let table = ok(&ssr(&[
        "eval",
        "--agent",
        "cliport",
        "--split",
        "unseen",
        "--episodes",
        "2",
        "--weights",
        plain_s,
    ]));
    assert!(table.contains("success at 0.10 m"), "{table}");
}

#[test]
fn missing_weights_say_how_to_get_them() {
    let tmp = tempfile::tempdir().unwrap();
    let none = tmp.path().join("none");
    let out = ssr(&[
        "eval",
        "--agent",
        "cliport-oracle",
        "--weights",
        none.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("ssr train affordance"), "{err}");
}

#[test]
fn trains_from_episodes_on_disk() {
    let tmp = tempfile::tempdir().unwrap();
    let episodes = tmp.path().join("episodes");
    let episodes_s = episodes.to_str().unwrap();
    ok(&ssr(&["generate", "--episodes", "2", "--out", episodes_s]));
    let out = tmp.path().join("ckpt");
    let log = ok(&ssr(&[
        "train",
        "affordance",
        "--preset",
        "tiny",
        "--demos",
        "2",
        "--demos-dir",
        episodes_s,
        "--steps",
        "1",
        "--batch-size",
        "2",
        "--validation-demos",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(log.contains("on 2 demonstrations from"), "{log}");
    assert!(log.contains("done: 1 steps"), "{log}");
}

#[test]
fn predict_on_a_recorded_episode() {
    let tmp = tempfile::tempdir().unwrap();
    let episodes = tmp.path().join("episodes");
    let episodes_s = episodes.to_str().unwrap();
    ok(&ssr(&[
        "generate",
        "--episodes",
        "1",
        "--partition",
        "test",
        "--out",
        episodes_s,
    ]));
    let episode = std::fs::read_dir(&episodes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let weights = tmp.path().join("oracle");
    ok(&train(weights.to_str().unwrap(), "oracle", "1", false));
    let png = tmp.path().join("panel.png");
    let reasoner = concat!(env!("CARGO_MANIFEST_DIR"), "/../../weights/reasoner");
    // A network trained for one step is not confident of anything: the
    // threshold is off to test the plumbing.
    let json = ok(&ssr(&[
        "predict",
        "--min-confidence",
        "0",
        "--episode",
        episode.to_str().unwrap(),
        "--weights",
        weights.to_str().unwrap(),
        "--reasoner-weights",
        reasoner,
        "--json",
        "--png",
        png.to_str().unwrap(),
    ]));
    let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
    for pose in ["pick", "place"] {
        let p = v[pose]["position"].as_array().unwrap();
        let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
        assert!(
            (0.25..0.75).contains(&x) && (-0.5..0.5).contains(&y),
            "{json}"
        );
        assert!(v[pose]["yaw"].is_number());
    }
    let objects = v["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 12, "{json}");
    assert!(objects.iter().any(|o| o["selected"] == true));
    assert!(objects[0]["pixel"].as_array().unwrap().len() == 2);
    assert!(png.is_file());

    let refused = ssr(&[
        "predict",
        "--episode",
        episode.to_str().unwrap(),
        "--agent",
        "ssr-all-mask",
    ]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("ground-truth"));
}

#[test]
fn the_table_lays_out_every_agent_beside_the_paper_per_encoder() {
    let tmp = tempfile::tempdir().unwrap();
    let oracle = tmp.path().join("oracle");
    ok(&train(oracle.to_str().unwrap(), "oracle", "1", false));
    let plain = tmp.path().join("plain");
    ok(&train(plain.to_str().unwrap(), "none", "1", false));
    // A second oracle network without the colour lexicon: its own rows.
    let light = tmp.path().join("light");
    ok(&ssr(&[
        "train",
        "affordance",
        "--preset",
        "tiny",
        "--encoder",
        "light",
        "--demos",
        "4",
        "--steps",
        "1",
        "--batch-size",
        "2",
        "--validation-demos",
        "2",
        "--out",
        light.to_str().unwrap(),
    ]));
    let reasoner = concat!(env!("CARGO_MANIFEST_DIR"), "/../../weights/reasoner");
    let prefix = tmp.path().join("table");
    let table = |encoders: &[&str]| {
        let mut args = vec![
            "table",
            "--affordance",
            plain.to_str().unwrap(),
            "--affordance",
            oracle.to_str().unwrap(),
            "--affordance",
            light.to_str().unwrap(),
            "--reasoner",
            reasoner,
            "--episodes",
            "1",
            "--out",
            prefix.to_str().unwrap(),
        ];
        args.extend(encoders);
        let out = ok(&ssr(&args));
        let md = std::fs::read_to_string(prefix.with_extension("md")).unwrap();
        assert!(out.contains(&md), "{out}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(prefix.with_extension("json")).unwrap())
                .unwrap();
        (md, json)
    };
    let (md, json) = table(&[]);
    let cells = json["cells"].as_array().unwrap();
    let families: std::collections::BTreeSet<&str> = cells
        .iter()
        .map(|c| c["encoder"].as_str().unwrap())
        .collect();
    assert!(
        families.contains("light") && families.contains("lexicon"),
        "{families:?}"
    );
    // CLIPort and its oracle for each network, both SSR agents for the reasoner.
    assert_eq!(cells.len(), 5, "{md}");
    for row in [
        "| cliport (lexicon) |",
        "| cliport-oracle (lexicon) |",
        "| cliport-oracle (light) |",
    ] {
        assert!(md.contains(row), "{md}");
    }
    assert!(
        md.contains("ssr-all-mask (") && md.contains("ssr-detector ("),
        "{md}"
    );
    assert!(md.contains("(0.90 / 0.59)"), "{md}");
    assert!(
        md.contains("Unseen split by colour") && md.contains("| colour |"),
        "{md}"
    );
    // Each cell: agent, size, both splits' spread, and its runs in full.
    for c in cells {
        for key in ["agent", "size", "seen", "unseen", "training_s"] {
            assert!(!c[key].is_null(), "{key} missing: {c}");
        }
        assert_eq!(c["seen"]["count"], 1, "{c}");
        let runs = c["runs"].as_array().unwrap();
        assert_eq!(runs.len(), 1, "{c}");
        assert!(runs[0]["unseen_by_color"]["colors"].is_object(), "{c}");
        assert_eq!(runs[0]["seen"]["success_at_0.10"], c["seen"]["mean"], "{c}");
    }
    assert!(md.contains("Training time per run"), "{md}");

    // One family only: its rows, unlabelled.
    let (md, json) = table(&["--encoders", "lexicon"]);
    let cells = json["cells"].as_array().unwrap();
    assert!(cells.iter().all(|c| c["encoder"] == "lexicon"), "{json}");
    assert!(
        md.contains("| cliport-oracle |") && !md.contains("(light)"),
        "{md}"
    );
    let bad = ssr(&["table", "--encoders", "words"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("lexicon"));
}
