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

/// `ssr ARGS`, which must succeed, and the JSON object it prints.
fn json_of(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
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

/// Every relation, and each held-out composition, is generated with its
/// labels and shown; the middle task's episodes stay as they were.
#[test]
fn every_relation_generates_and_shows() {
    let tmp = tempfile::tempdir().unwrap();
    for task in ["in", "on", "left-of", "right-of", "in-front-of", "behind"] {
        let out = tmp.path().join(task);
        let args = [
            "generate",
            "--task",
            task,
            "--episodes",
            "1",
            "--partition",
            "test",
        ];
        let res = ssr(&args, &out);
        assert!(
            res.status.success(),
            "{}",
            String::from_utf8_lossy(&res.stderr)
        );
        let ep = ssr_geometry::Episode::read(out.join(format!("{task}-seen-2000000000"))).unwrap();
        assert_eq!(ep.extra["task"], task);
        assert!(ep.extra["success"]["kind"].is_string());
        let roles: Vec<&serde_json::Value> = ep.extra["objects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| &o["roles"])
            .collect();
        assert_eq!(
            roles
                .iter()
                .filter(|r| r.as_array().unwrap().iter().any(|x| x == "pick"))
                .count(),
            1
        );

        let shown = tmp.path().join(format!("show-{task}"));
        let res = ssr(&["show", "--task", task, "--seed", "4"], &shown);
        assert!(
            res.status.success(),
            "{}",
            String::from_utf8_lossy(&res.stderr)
        );
        let instruction = std::fs::read_to_string(shown.join("instruction.txt")).unwrap();
        assert!(
            instruction.starts_with("put the ") || instruction.starts_with("stack the "),
            "{instruction}"
        );
    }
    for composition in ["nearest-pick", "behind-block"] {
        let out = tmp.path().join(composition);
        let res = ssr(
            &[
                "generate",
                "--composition",
                composition,
                "--episodes",
                "1",
                "--partition",
                "test",
            ],
            &out,
        );
        assert!(
            res.status.success(),
            "{}",
            String::from_utf8_lossy(&res.stderr)
        );
        let ep = ssr_geometry::Episode::read(out.join(format!("{composition}-seen-2000000000")))
            .unwrap();
        assert_eq!(ep.extra["composition"], composition);
    }
    let middle = ssr(
        &[
            "generate",
            "--task",
            "middle",
            "--episodes",
            "1",
            "--partition",
            "test",
        ],
        &tmp.path().join("m"),
    );
    assert!(middle.status.success());
    let ep = ssr_geometry::Episode::read(tmp.path().join("m/seen-2000000000")).unwrap();
    assert!(
        ep.extra.get("task").is_none(),
        "the middle task's labels are unchanged"
    );
    for bad in [
        vec!["generate", "--task", "next-to", "--episodes", "1"],
        vec![
            "generate",
            "--task",
            "in",
            "--composition",
            "behind-block",
            "--episodes",
            "1",
        ],
    ] {
        let res = ssr(&bad, &tmp.path().join("bad"));
        assert!(!res.status.success());
    }
}

/// `ssr eval --task` runs a relation's test episodes. The shipped networks
/// were trained on every relation, so each agent acts on them (the
/// middle task's networks refused every one as untrained).
#[test]
fn eval_runs_a_relation_with_every_shipped_agent() {
    for agent in ["cliport", "cliport-oracle", "ssr-all-mask", "ssr-detector"] {
        let v = json_of(&[
            "eval",
            "--agent",
            agent,
            "--view",
            "cameras",
            "--task",
            "left-of",
            "--episodes",
            "2",
            "--json",
        ]);
        assert_eq!(v["task"], "left-of");
        assert_eq!(v["episodes"].as_u64(), Some(2), "{v}");
        assert!(v["refused"].as_f64().unwrap() < 1.0, "{agent}: {v}");
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .args([
            "eval",
            "--agent",
            "cliport",
            "--task",
            "under",
            "--episodes",
            "1",
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(stderr.contains("`under` is not a task"), "{stderr}");
    // The message lists the relations and the tasks of several moves.
    assert!(
        stderr.contains("left-of") && stderr.contains("pyramid"),
        "{stderr}"
    );
}

/// A network trained on relations (`--tasks`) records them, and the CLIPort
/// oracle agent then acts on their instructions and refuses the others.
#[test]
fn a_network_trained_on_relations_acts_on_them_only() {
    let tmp = tempfile::tempdir().unwrap();
    let net = tmp.path().join("net");
    let res = ssr(
        &[
            "train",
            "affordance",
            "--attention",
            "oracle",
            "--tasks",
            "middle,left-of",
            "--demos",
            "4",
            "--steps",
            "2",
            "--batch-size",
            "2",
            "--validate-every",
            "2",
            "--validation-demos",
            "2",
        ],
        &net,
    );
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(net.join("affordance.json")).unwrap()).unwrap();
    assert_eq!(
        meta["training"]["tasks"],
        serde_json::json!(["middle", "left-of"])
    );
    let weights = net.to_string_lossy().into_owned();
    let eval = |task: &str| {
        json_of(&[
            "eval",
            "--agent",
            "cliport-oracle",
            "--task",
            task,
            "--episodes",
            "2",
            "--json",
            "--weights",
            &weights,
        ])
    };
    assert_eq!(eval("left-of")["refused"].as_f64(), Some(0.0));
    assert_eq!(eval("in")["refused"].as_f64(), Some(1.0));
    let bad = ssr(
        &[
            "train",
            "affordance",
            "--tasks",
            "under",
            "--demos",
            "2",
            "--steps",
            "1",
        ],
        &tmp.path().join("bad"),
    );
    assert!(!bad.status.success());
}

/// Files under `dir` (relative path, bytes), sorted, temporaries left out.
fn tree(dir: &std::path::Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.to_string_lossy().contains(".tmp-") {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

/// `ssr generate` killed with SIGKILL at several points, then rerun,
/// writes the same bytes as an uninterrupted run, and every episode
/// visible after a kill reads back whole. One thread or two write the
/// same dataset.
#[test]
fn generate_survives_kills_and_is_identical_across_thread_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "generate",
        "--split",
        "seen",
        "--episodes",
        "12",
        "--seed",
        "40",
    ];
    let whole = tmp.path().join("whole");
    assert!(ssr(&args, &whole).status.success());
    let reference = tree(&whole);
    assert!(reference.len() >= 12 * 7, "{} files", reference.len());

    let killed = tmp.path().join("killed");
    let mut cut_short = 0;
    // Kill sooner or later until two kills have landed mid-run (the delays
    // grow, so a slow machine still gets there).
    for attempt in 0..60u64 {
        if cut_short >= 2 {
            break;
        }
        let delay_ms = 20 + 15 * attempt;
        let mut child = Command::new(env!("CARGO_BIN_EXE_ssr"))
            .args(args)
            .arg("--out")
            .arg(&killed)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(delay_ms));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        if killed.is_dir() {
            let mut visible = 0;
            for entry in std::fs::read_dir(&killed).unwrap() {
                let p = entry.unwrap().path();
                if !p.to_string_lossy().contains(".tmp-") {
                    ssr_geometry::Episode::read(&p)
                        .unwrap_or_else(|e| panic!("after a kill at {delay_ms} ms: {e}"));
                    visible += 1;
                }
            }
            cut_short += usize::from((1..12).contains(&visible));
        }
    }
    assert!(cut_short > 0, "no kill landed in the middle of the run");
    assert!(ssr(&args, &killed).status.success());
    assert!(tree(&killed) == reference, "the resumed dataset differs");

    let one_thread = tmp.path().join("one-thread");
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .env("RAYON_NUM_THREADS", "1")
        .args(args)
        .arg("--out")
        .arg(&one_thread)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(
        tree(&one_thread) == reference,
        "one thread wrote another dataset"
    );
}

/// A full disk stops `ssr generate` with an error naming the file, leaves
/// only whole episodes visible and no temporary behind; an output path
/// under a regular file is refused the same way. The full disk is a
/// 600 kB tmpfs where this process may mount one (root on Linux);
/// elsewhere only the second case runs, and the test says so.
#[test]
fn write_failures_name_the_path_and_leave_nothing_half_written() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("a-file");
    std::fs::write(&file, b"not a folder").unwrap();
    let blocked = ssr(&["generate", "--episodes", "1"], &file.join("ds"));
    assert!(!blocked.status.success());
    let stderr = String::from_utf8_lossy(&blocked.stderr);
    assert!(stderr.contains("a-file"), "{stderr}");

    let mount_point = tmp.path().join("small");
    std::fs::create_dir(&mount_point).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=600k", "tmpfs"])
        .arg(&mount_point)
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        eprintln!("no tmpfs could be mounted here: the full-disk case did not run");
        return;
    }
    /// Unmounts on drop, so that a failing assertion leaves no mount.
    struct Unmount(std::path::PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = Command::new("umount").arg(&self.0).status();
        }
    }
    let _unmount = Unmount(mount_point.clone());
    let out = mount_point.join("ds");
    let full = ssr(&["generate", "--episodes", "12"], &out);
    let listing: Vec<std::path::PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert!(!full.status.success(), "12 episodes cannot fit in 600 kB");
    let stderr = String::from_utf8_lossy(&full.stderr);
    assert!(
        stderr.contains("No space left") && stderr.contains(&*out.to_string_lossy()),
        "{stderr}"
    );
    assert!(!listing.is_empty(), "the episodes that fitted are kept");
    for p in &listing {
        assert!(
            !p.to_string_lossy().contains(".tmp-"),
            "a temporary was left: {}",
            p.display()
        );
        ssr_geometry::Episode::read(p).unwrap();
    }
}

/// `ssr eval --task T` runs the closed loop on a task of several moves and
/// reports task and step success, moves beside the oracle's, refusals;
/// `generate` and `show` take the task too.
#[test]
fn a_task_of_several_moves_is_evaluated_generated_and_shown() {
    let v = json_of(&[
        "eval",
        "--agent",
        "ssr-detector",
        "--view",
        "cameras",
        "--task",
        "stack",
        "--episodes",
        "3",
        "--json",
    ]);
    assert_eq!(v["task"], "stack", "{v}");
    assert_eq!(v["episodes"].as_u64(), Some(3), "{v}");
    assert!(v["success"].as_f64().unwrap() > 0.5, "{v}");
    assert!(v["step_success"].as_f64().unwrap() >= v["success"].as_f64().unwrap());
    assert_eq!(v["moves_per_success"], v["oracle_moves_per_success"], "{v}");
    let tmp = tempfile::tempdir().unwrap();
    let eps = tmp.path().join("eps");
    let out = ssr(
        &[
            "generate",
            "--task",
            "pyramid",
            "--partition",
            "test",
            "--episodes",
            "1",
        ],
        &eps,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let episode = eps.join("pyramid-seen-2000000000/episode.json");
    let labels: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(episode).unwrap()).unwrap();
    assert_eq!(labels["task"], "pyramid");
    assert_eq!(labels["goals"].as_array().unwrap().len(), 6, "{labels}");
    assert_eq!(labels["move_limit"], 6);
    let shown = tmp.path().join("show");
    let out = ssr(&["show", "--task", "pyramid", "--seed", "7"], &shown);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(shown.join("fused_color.png").is_file());
}
