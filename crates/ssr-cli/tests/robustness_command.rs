//! `ssr robustness` on one test episode with the shipped weights: every
//! wording family and every visual perturbation gets its row, and the
//! report says which perturbations the affordance network's recorded
//! recipe randomised over.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

use ssr_affordance::AffordanceMeta;
use ssr_tabletop::{Paraphrase, Perturbation};

#[test]
fn robustness_reports_every_row_and_the_networks_randomisation() {
    let elsewhere = tempfile::tempdir().unwrap();
    let prefix = elsewhere.path().join("report");
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(elsewhere.path())
        .args(["robustness", "--cpu", "--episodes", "1", "--json", "--out"])
        .arg(&prefix)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(report["episodes"], 1);
    for family in Paraphrase::ALL {
        let row = &report["wording"][family.name()];
        assert_eq!(row["episodes"], 1, "{}: {row}", family.name());
    }
    let rows = ["none", "randomized", "all"]
        .into_iter()
        .chain(Perturbation::ALL.iter().map(|p| p.name()));
    for name in rows {
        let row = &report["visual"][name];
        assert_eq!(row["episodes"], 1, "{name}: {row}");
        assert!(row["success_at_0.10"].as_f64().is_some(), "{name}: {row}");
    }
    // The first seen test episode succeeds with the shipped weights when
    // nothing is perturbed, and under every wording.
    assert_eq!(report["visual"]["none"]["success_at_0.10"], 1.0, "{report}");
    for family in Paraphrase::ALL {
        let row = &report["wording"][family.name()];
        assert_eq!(row["success_at_0.10"], 1.0, "{}: {row}", family.name());
    }

    // The shipped network's own recipe, as its checkpoint records it.
    let shipped =
        ssr_core::weights::locate(std::path::Path::new(ssr_affordance::DEFAULT_ORACLE_DIR))
            .unwrap();
    let recipe = AffordanceMeta::read(&shipped)
        .unwrap()
        .run
        .training
        .unwrap();
    let expected: Vec<&str> = recipe.randomization().iter().map(|p| p.name()).collect();
    let reported: Vec<&str> = report["affordance_randomization"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(reported, expected);

    // The Markdown form marks each perturbation trained with or held out.
    let markdown = std::fs::read_to_string(prefix.with_extension("md")).unwrap();
    for p in Perturbation::ALL {
        let mark = if expected.contains(&p.name()) {
            "yes"
        } else {
            "no (held out)"
        };
        assert!(
            markdown.contains(&format!("| {} | {mark} |", p.name())),
            "{}: {markdown}",
            p.name()
        );
    }
}
