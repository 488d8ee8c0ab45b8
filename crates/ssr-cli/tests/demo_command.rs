//! `ssr demo`, run from outside the repository with a typed instruction:
//! the shipped weights are found from the executable, and an instruction
//! with a word no rule reads (an unknown colour among them) is refused,
//! naming the word, rather than acted on with the word dropped.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

fn demo(elsewhere: &std::path::Path, instruction: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(elsewhere)
        .args([
            "demo",
            "--cpu",
            "--scene",
            "11",
            "--instruction",
            instruction,
        ])
        .output()
        .unwrap()
}

#[test]
fn demo_runs_from_another_directory_and_refuses_the_words_no_rule_reads() {
    let elsewhere = tempfile::tempdir().unwrap();
    let out = demo(
        elsewhere.path(),
        "Please move the green cube midway between the cyan bowl on the right and the right blue block",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("read as:"), "{stdout}");
    assert!(elsewhere.path().join("target/demo/panel.png").is_file());

    let out = demo(
        elsewhere.path(),
        "Please move the green cube zorp midway between the cyan bowl on the right and the right blue block",
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("`zorp` (word 6)"), "{stderr}");

    // A colour the lexicon lacks leaves the block unnamed: refused, and
    // the refusal names the word.
    let out = demo(
        elsewhere.path(),
        "Please move the mauve block between the bowls",
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("refused") && stderr.contains("mauve"),
        "{stderr}"
    );
}

#[test]
fn an_unreadable_huge_page_switch_is_refused_naming_the_variable() {
    let elsewhere = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(elsewhere.path())
        .env("SSR_HUGE_PAGES", "yes")
        .args(["demo", "--cpu", "--scene", "11"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("SSR_HUGE_PAGES") && stderr.contains("`yes`"),
        "{stderr}"
    );
    // 0 turns the advice off.
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(elsewhere.path())
        .env("SSR_HUGE_PAGES", "0")
        .args(["demo", "--cpu", "--scene", "11"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
