//! The evaluation commands on the relations family, with the shipped
//! weights: `ssr robustness --task`, `ssr demo --task`, `ssr table --tasks`
//! and `ssr eval-reasoner --task`, each run from outside the repository.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

use ssr_tabletop::RELATION_WORDINGS;

/// Runs `ssr ARGS` in `dir` and returns its stdout, failing on an error.
fn ssr(args: &[&str], dir: &std::path::Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "ssr {args:?}: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

/// Every wording family of a relation gets its row, each parses (nothing
/// refused), and the canonical wording decides as the plain camera view
/// does: the same observation and text.
#[test]
fn robustness_reads_a_relation_in_every_wording_family() {
    let dir = tempfile::tempdir().unwrap();
    let stdout = ssr(
        &[
            "robustness",
            "--cpu",
            "--task",
            "left-of",
            "--episodes",
            "2",
            "--json",
        ],
        dir.path(),
    );
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(report["task"], "left-of");
    for family in RELATION_WORDINGS {
        let row = &report["wording"][family];
        assert_eq!(row["episodes"], 2, "{family}: {row}");
        assert_eq!(row["refused"], 0, "{family}: {row}");
        assert_eq!(row["errors"], 0, "{family}: {row}");
    }
    assert_eq!(
        report["wording"]["canonical"]["success_at_0.10"],
        report["visual"]["none"]["success_at_0.10"],
        "{report}"
    );
}

/// `ssr demo --task` runs a relation's scene and reads its instruction in
/// the relation's canonical wording; a composition's scene too.
#[test]
fn demo_runs_a_relation_and_a_composition() {
    let dir = tempfile::tempdir().unwrap();
    let stdout = ssr(
        &["demo", "--cpu", "--task", "in", "--png", "in.png"],
        dir.path(),
    );
    assert!(stdout.contains("scene: in seen test seed 0"), "{stdout}");
    let read = stdout
        .lines()
        .find_map(|l| l.strip_prefix("read as:     "))
        .unwrap();
    assert!(
        read.starts_with("put the ") && read.contains(" in the "),
        "{stdout}"
    );
    assert!(dir.path().join("in.png").is_file());
    let stdout = ssr(
        &[
            "demo",
            "--cpu",
            "--composition",
            "behind-block",
            "--png",
            "c.png",
        ],
        dir.path(),
    );
    assert!(stdout.contains("scene: behind-block seen"), "{stdout}");
    assert!(stdout.contains(" behind the "), "{stdout}");
}

/// `ssr table --tasks` evaluates every agent on every relation asked for
/// and on each held-out composition, both splits, into Markdown and JSON.
#[test]
fn table_covers_every_agent_relation_and_composition() {
    let dir = tempfile::tempdir().unwrap();
    let stdout = ssr(
        &[
            "table",
            "--cpu",
            "--tasks",
            "on",
            "--episodes",
            "1",
            "--out",
            "rel",
        ],
        dir.path(),
    );
    assert!(stdout.contains("held-out compositions"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("rel.json")).unwrap()).unwrap();
    let cells = json["cells"].as_array().unwrap();
    let mut seen: Vec<(String, String)> = cells
        .iter()
        .map(|c| {
            (
                c["agent"].as_str().unwrap().to_string(),
                c["set"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    seen.sort();
    let mut want = Vec::new();
    for agent in ["cliport", "cliport-oracle", "ssr-all-mask", "ssr-detector"] {
        for set in [
            "on",
            "region",
            "nearest-pick",
            "behind-block",
            "ordinal-pick",
            "ordinal-reference",
        ] {
            want.push((agent.to_string(), set.to_string()));
        }
    }
    want.sort();
    assert_eq!(seen, want);
    for c in cells {
        assert_eq!(c["seen"]["episodes"], 1, "{c}");
        assert_eq!(c["unseen"]["episodes"], 1, "{c}");
    }
    let md = std::fs::read_to_string(dir.path().join("rel.md")).unwrap();
    assert!(md.contains("| ssr-detector |"), "{md}");
}

/// The shipped reasoner selects a relation's reference and the block to
/// pick on its test scenes (ground-truth masks), the held-out composition
/// whose pick is named by distance included.
#[test]
fn the_shipped_reasoner_selects_the_objects_of_every_form() {
    let dir = tempfile::tempdir().unwrap();
    for set in [["--task", "behind"], ["--composition", "nearest-pick"]] {
        let stdout = ssr(
            &[
                "eval-reasoner",
                "--cpu",
                set[0],
                set[1],
                "--episodes",
                "40",
                "--json",
            ],
            dir.path(),
        );
        let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(v["task"], set[1]);
        for role in ["place_exact", "pick_exact"] {
            let rate = v[role].as_f64().unwrap();
            assert!(rate >= 0.8, "{set:?} {role}: {v}");
        }
    }
}

/// `ssr eval --no-place-guide` runs the cascade without the weighting
/// about the selected references' target and says so; with the guide the
/// shipped cascade places beside a reference on these episodes at least as
/// well as without it.
#[test]
fn eval_runs_with_and_without_the_place_guide() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--agent",
            "ssr-detector",
            "--view",
            "cameras",
            "--task",
            "left-of",
            "--episodes",
            "20",
            "--json",
            "--cpu",
        ];
        args.extend_from_slice(extra);
        let v: serde_json::Value = serde_json::from_str(ssr(&args, dir.path()).trim()).unwrap();
        (
            v["place_guide"].as_bool().unwrap(),
            v["success_at_0.10"].as_f64().unwrap(),
        )
    };
    let (guided, with) = run(&[]);
    let (unguided, without) = run(&["--no-place-guide"]);
    assert!(guided && !unguided);
    assert!(with >= without, "guided {with}, unguided {without}");
    assert!(with >= 0.9, "guided {with}");
}
