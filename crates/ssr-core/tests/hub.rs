//! Feature `hub`: a shipped weights folder comes from the hub's cache with
//! no network, and offline with an empty cache the error names the file,
//! the repository, its revision and the cache.
//! Run with `cargo test -p ssr-core --features hub --test hub`.

#![cfg(feature = "hub")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::Path;

use ssr_core::weights::{fetch_shipped, shipped_files, WEIGHTS_REPO, WEIGHTS_REVISION};

#[test]
fn shipped_weights_come_from_the_cache_and_fail_clearly_offline() {
    let tmp = tempfile::tempdir().unwrap();
    // Nothing listens on the discard port of the loopback address: every
    // download attempt fails at once, as it would without network.
    std::env::set_var("HF_ENDPOINT", "http://127.0.0.1:9");

    std::env::set_var("HF_HOME", tmp.path().join("empty"));
    let err = fetch_shipped("reasoner").unwrap_err().to_string();
    assert!(
        err.contains("reasoner/reasoner.json")
            && err.contains(WEIGHTS_REPO)
            && err.contains(WEIGHTS_REVISION),
        "{err}"
    );
    assert!(
        err.contains(&tmp.path().join("empty/hub").display().to_string()),
        "{err}"
    );
    let err = fetch_shipped("no-such-model").unwrap_err().to_string();
    assert!(err.contains("not a shipped folder"), "{err}");

    // A cache laid out as hf-hub lays it out, holding a copy of the
    // checkout's shipped reasoner folder.
    let home = tmp.path().join("home");
    let repo = home.join(format!("hub/models--{}", WEIGHTS_REPO.replace('/', "--")));
    std::fs::create_dir_all(repo.join("refs")).unwrap();
    std::fs::write(repo.join("refs").join(WEIGHTS_REVISION), "0123abcd").unwrap();
    let snapshot = repo.join("snapshots/0123abcd/reasoner");
    std::fs::create_dir_all(&snapshot).unwrap();
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/reasoner");
    for file in shipped_files("reasoner").unwrap() {
        std::fs::copy(shipped.join(file), snapshot.join(file)).unwrap();
    }
    std::env::set_var("HF_HOME", &home);
    assert_eq!(fetch_shipped("reasoner").unwrap(), snapshot);
}
