//! `ssr predict` refuses nonsense with a non-zero exit and no pose, and
//! reports how it read a typed instruction and how confident it is.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

use ssr_core::HeightmapGrid;
use ssr_geometry::Camera;

use ssr_tabletop::{scene_episode, task_episode, ColorSplit, Paraphrase, Scene, Task, TaskScene};

/// `ssr predict --cpu --json --episode DIR EXTRA...` from the repository
/// root, which must succeed, and the JSON object it prints.
fn predict_json(episode: &std::path::Path, extra: &[&std::ffi::OsStr]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .args(["predict", "--cpu", "--json", "--episode"])
        .arg(episode)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
}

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
    assert_eq!(refusal["refused"]["kind"], "unread_words", "{refusal}");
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
    // `please` and `kindly` are politeness words: taken, and no slot.
    assert_eq!(
        value["program"]["steps"].as_array().unwrap().len(),
        1,
        "{value}"
    );
    for key in ["relevance_margin", "pick_peak", "place_peak", "confidence"] {
        assert!(
            value["confidence"][key].as_f64().unwrap() > 0.0,
            "{key}: {value}"
        );
    }
    // Our own render: the open table is at its reference brightness.
    assert_eq!(value["exposure_gain"].as_f64(), Some(1.0), "{value}");
}

/// `ssr predict --program` decides from a program as from the words it
/// was read from, and `ssr parse` prints that program or marks the words a
/// refusal is about.
#[test]
fn predict_decides_from_a_program_that_parse_printed() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = Scene::sample(ColorSplit::Seen, 4).unwrap();
    scene_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
        .unwrap()
        .write(tmp.path().join("episode"))
        .unwrap();
    let ssr = env!("CARGO_BIN_EXE_ssr");
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let typed = scene.slots.render(Paraphrase::Fronted);
    let parsed = Command::new(ssr)
        .args(["parse", "--json", &typed])
        .output()
        .unwrap();
    assert!(
        parsed.status.success(),
        "{}",
        String::from_utf8_lossy(&parsed.stderr)
    );
    let program = tmp.path().join("program.json");
    std::fs::write(&program, &parsed.stdout).unwrap();
    let predict = |extra: &[&std::ffi::OsStr]| predict_json(&tmp.path().join("episode"), extra);
    let from_words = predict(&["--instruction".as_ref(), typed.as_ref()]);
    let from_program = predict(&["--program".as_ref(), program.as_os_str()]);
    assert_eq!(from_words["pick"], from_program["pick"]);
    assert_eq!(from_words["place"], from_program["place"]);
    assert_eq!(from_words["program"], from_program["program"]);

    // A program with a bad field is refused naming it.
    let mut bad: serde_json::Value = serde_json::from_slice(&parsed.stdout).unwrap();
    bad["steps"][0]["to"]["of"] = serde_json::json!([]);
    std::fs::write(&program, bad.to_string()).unwrap();
    let out = Command::new(ssr)
        .current_dir(root)
        .args(["predict", "--cpu", "--episode"])
        .arg(tmp.path().join("episode"))
        .arg("--program")
        .arg(&program)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("steps[0].to.of"), "{stderr}");

    // A refusal of the reader marks its words under the sentence.
    let text = "put the red block 10 cm behind the blue bowl";
    let out = Command::new(ssr).args(["parse", text]).output().unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("{text}\n{}^^^^^", " ".repeat(18))),
        "{stderr}"
    );
    assert!(stderr.contains("measure"), "{stderr}");
}

/// `ssr predict` in the closed loop: a program of several steps makes its
/// first move and prints the program still to do, which `--program` takes
/// back; with nothing left it prints `done` and no pose, and exits 0.
#[test]
fn predict_hands_back_the_program_still_to_do_and_says_done() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = TaskScene::sample(Task::Stack, ColorSplit::Seen, 1_000_000_004).unwrap();
    task_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
        .unwrap()
        .write(tmp.path().join("episode"))
        .unwrap();
    let predict = |extra: &[&std::ffi::OsStr]| predict_json(&tmp.path().join("episode"), extra);
    let first = predict(&[]);
    let steps = first["program"]["steps"].as_array().unwrap().len();
    assert_eq!(steps, scene.plan.len(), "{first}");
    assert_eq!(first["step"], 0, "{first}");
    assert_eq!(first["done"], false, "{first}");
    assert!(
        first["place"]["position"][2].as_f64().unwrap() > 0.07,
        "{first}"
    );
    let remaining = tmp.path().join("remaining.json");
    std::fs::write(&remaining, first["remaining"].to_string()).unwrap();
    let next = predict(&["--program".as_ref(), remaining.as_os_str()]);
    assert_eq!(
        next["program"]["steps"].as_array().unwrap().len(),
        steps - 1,
        "{next}"
    );
    std::fs::write(&remaining, r#"{"version": 1, "steps": []}"#).unwrap();
    let done = predict(&["--program".as_ref(), remaining.as_os_str()]);
    assert_eq!(done["done"], true, "{done}");
    assert!(done["step"].is_null() && done["pick"].is_null(), "{done}");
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

/// `--word-colors FILE` replaces the colour words' measured colours: the
/// shipped file gives the default decision, a file that is not word
/// colours (or is absent) is refused naming the flag and the file, and a
/// file that moves the pick's colour far from its objects makes the pick's
/// phrase name nothing.
#[test]
fn predict_takes_the_word_colours_from_a_file() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = Scene::sample(ColorSplit::Seen, 4).unwrap();
    let episode = tmp.path().join("episode");
    scene_episode(&scene, &Camera::ravens_rig(), HeightmapGrid::ravens())
        .unwrap()
        .write(&episode)
        .unwrap();
    let shipped = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../ssr-core/data/word_colors.json"
    );
    let default = predict_json(&episode, &[]);
    let same = predict_json(&episode, &["--word-colors".as_ref(), shipped.as_ref()]);
    assert_eq!(default["pick"], same["pick"]);
    assert_eq!(default["place"], same["place"]);

    let ssr = env!("CARGO_BIN_EXE_ssr");
    let run = |file: &std::path::Path| {
        Command::new(ssr)
            .args(["predict", "--cpu", "--episode"])
            .arg(&episode)
            .arg("--word-colors")
            .arg(file)
            .output()
            .unwrap()
    };
    let bad = tmp.path().join("bad.json");
    std::fs::write(&bad, "{\"measured\": 3}").unwrap();
    for file in [bad.clone(), tmp.path().join("absent.json")] {
        let out = run(&file);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{stderr}");
        assert!(
            stderr.contains("--word-colors") && stderr.contains(&*file.to_string_lossy()),
            "{stderr}"
        );
    }
    // The pick's colour measured as a colour no object has: its phrase
    // names nothing, and the refusal says so.
    let pick = scene.slots.pick_color.name();
    let mut colors: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shipped).unwrap()).unwrap();
    for m in colors["measured"].as_array_mut().unwrap() {
        if m["word"] == pick {
            m["lab"] = serde_json::json!([0.0, 0.0, 0.0]);
        }
    }
    let moved = tmp.path().join("moved.json");
    std::fs::write(&moved, colors.to_string()).unwrap();
    let out = run(&moved);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("no detected object matches"), "{stderr}");
}
