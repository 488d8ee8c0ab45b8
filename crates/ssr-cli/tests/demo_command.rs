//! `ssr demo`, run from outside the repository with a typed instruction:
//! the shipped weights are found from the executable, and the words it
//! could not read are named rather than dropped in silence.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::Command;

#[test]
fn demo_runs_from_another_directory_and_names_the_words_it_ignored() {
    let elsewhere = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_ssr"))
        .current_dir(elsewhere.path())
        .args(["demo", "--cpu", "--scene", "11", "--instruction"])
        .arg("Please move the mauve block between the bowls")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("unknown words (ignored): mauve"),
        "{stdout}"
    );
    assert!(elsewhere.path().join("target/demo/panel.png").is_file());
}
