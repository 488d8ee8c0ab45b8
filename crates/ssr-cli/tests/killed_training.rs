//! Both trainers killed with SIGKILL again and again (a checkpoint is
//! written every step, so kills land inside checkpoint writes too), each
//! time continued with `--resume` from the last complete checkpoint, end
//! with the same weights, to the byte, as an uninterrupted run.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;
use std::process::{Command, Stdio};

fn ok(out: std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs `args` (which end with `--out DIR`) once whole and once under
/// repeated kills, then compares `weights` in both folders.
fn killed_runs_match(args: &[&str], weights: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let run = |out: &Path| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_ssr"));
        cmd.args(args).arg("--out").arg(out);
        cmd
    };
    let whole = tmp.path().join("whole");
    ok(run(&whole).output().unwrap());

    let killed = tmp.path().join("killed");
    let meta_present = || {
        std::fs::read_dir(&killed).is_ok_and(|mut d| {
            d.any(|e| e.is_ok_and(|e| e.path().extension().is_some_and(|x| x == "json")))
        })
    };
    let (mut kills, mut resumed_kills, mut finished) = (0, 0, false);
    for attempt in 0..80u64 {
        let resuming = meta_present();
        let mut cmd = run(&killed);
        if resuming {
            cmd.arg("--resume");
        }
        let mut child = cmd
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        if !resuming {
            // Until the first checkpoint exists there is nothing to resume:
            // on a loaded machine, start-up and the first step can outlast
            // every kill delay below, so the first run gets to write one.
            let start = std::time::Instant::now();
            while !meta_present()
                && child.try_wait().unwrap().is_none()
                && start.elapsed() < std::time::Duration::from_secs(120)
            {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(30 + 10 * (attempt % 12)));
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            kills += 1;
            resumed_kills += usize::from(resuming);
            continue;
        }
        ok(child.wait_with_output().unwrap());
        finished = true;
        break;
    }
    if !finished {
        // Killed every time: let the last run finish.
        ok(run(&killed).arg("--resume").output().unwrap());
    }
    assert!(
        resumed_kills >= 2,
        "{kills} kills, only {resumed_kills} of them in a resumed run"
    );
    for file in weights {
        let (a, b) = (
            std::fs::read(whole.join(file)).unwrap(),
            std::fs::read(killed.join(file)).unwrap(),
        );
        assert!(a == b, "{file} differs after {kills} kills");
    }
}

#[test]
fn the_reasoner_trainer_resumes_to_the_same_weights_after_kills() {
    killed_runs_match(
        &[
            "train",
            "reasoner",
            "--preset",
            "tiny",
            "--scenes",
            "16",
            "--steps",
            "40",
            "--batch-size",
            "4",
            "--validation-scenes",
            "4",
            "--validate-every",
            "10",
            "--checkpoint-every",
            "1",
            "--seed",
            "3",
        ],
        &["reasoner.safetensors", "light_encoders.safetensors"],
    );
}

#[test]
fn the_affordance_trainer_resumes_to_the_same_weights_after_kills() {
    killed_runs_match(
        &[
            "train",
            "affordance",
            "--preset",
            "tiny",
            "--attention",
            "oracle",
            "--demos",
            "4",
            "--steps",
            "24",
            "--batch-size",
            "2",
            "--validation-demos",
            "2",
            "--validate-every",
            "8",
            "--checkpoint-every",
            "1",
            "--seed",
            "5",
        ],
        &["affordance.safetensors"],
    );
}
