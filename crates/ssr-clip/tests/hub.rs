//! Feature `hub`: cached files are used without the network, and offline
//! with an empty cache the error names the file, the cache and the way out.
//! Run with `cargo test -p ssr-clip --features hub --test hub`.

#![cfg(feature = "hub")]
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::PathBuf;

use ssr_clip::{Clip, ClipFiles, ClipSpec};

#[test]
fn hub_uses_the_cache_and_fails_clearly_offline() {
    let tmp = tempfile::tempdir().unwrap();
    // Nothing listens on the discard port of the loopback address: every
    // download attempt fails at once, as it would without network.
    std::env::set_var("HF_ENDPOINT", "http://127.0.0.1:9");

    std::env::set_var("HF_HOME", tmp.path().join("empty"));
    let err = ClipFiles::from_hub().unwrap_err().to_string();
    assert!(
        err.contains("model.safetensors") && err.contains("openai/clip-vit-base-patch32"),
        "{err}"
    );
    assert!(
        err.contains(&tmp.path().join("empty/hub").display().to_string()),
        "{err}"
    );
    assert!(err.contains("copy the file"), "{err}");

    // A cache laid out as hf-hub lays it out, holding the tiny fixture.
    let home = tmp.path().join("home");
    let repo = home.join("hub/models--openai--clip-vit-base-patch32");
    std::fs::create_dir_all(repo.join("refs/refs/pr")).unwrap();
    std::fs::write(repo.join("refs/refs/pr/15"), "0123abcd").unwrap();
    let snapshot = repo.join("snapshots/0123abcd");
    std::fs::create_dir_all(&snapshot).unwrap();
    let fixture = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny_clip");
    for f in ["model.safetensors", "tokenizer.json"] {
        std::fs::copy(fixture.join(f), snapshot.join(f)).unwrap();
    }
    std::env::set_var("HF_HOME", &home);
    let files = ClipFiles::from_hub().unwrap();
    assert_eq!(files.weights, snapshot.join("model.safetensors"));
    assert!(Clip::load(ClipSpec::tiny(), &files, &candle_core::Device::Cpu).is_ok());
}
