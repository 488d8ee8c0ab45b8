//! Where shipped weights are found, whatever the current directory.
//!
//! Checkpoint folders are named relative to a weights root
//! (`weights/reasoner`, `weights/cliport-oracle`). [`locate`] tries, in
//! order:
//!
//! 1. the path as given, when it exists (an explicit or absolute folder);
//! 2. `$SSR_WEIGHTS/<name>`, with `<name>` the path less its leading
//!    `weights/` (`SSR_WEIGHTS=/opt/ssr/weights`);
//! 3. `<dir>/<path>` for every ancestor `<dir>` of the running executable
//!    (a binary under `target/release/` finds the repository's folder);
//! 4. the workspace this crate was built from (a path dependency or
//!    `cargo install --path crates/ssr-cli` built from a checkout).
//!
//! A folder that is in none of them gives [`Error::MissingAsset`] listing
//! every place looked at.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The environment variable naming a weights root.
pub const WEIGHTS_ENV: &str = "SSR_WEIGHTS";

/// The workspace root this crate was compiled in (it holds `weights/`
/// in a checkout; absent in a registry build).
fn source_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every place [`locate`] looks for `path`, in order.
pub fn candidates(path: &Path) -> Vec<PathBuf> {
    let mut out = vec![path.to_path_buf()];
    if path.is_absolute() {
        return out;
    }
    let name = path.strip_prefix("weights").unwrap_or(path);
    if let Some(root) = std::env::var_os(WEIGHTS_ENV) {
        out.push(PathBuf::from(root).join(name));
    }
    if let Ok(exe) = std::env::current_exe() {
        out.extend(exe.ancestors().skip(1).map(|dir| dir.join(path)));
    }
    out.push(source_root().join(path));
    out
}

/// The first folder of [`candidates`] that exists.
pub fn locate(path: &Path) -> Result<PathBuf> {
    let tried = candidates(path);
    if let Some(found) = tried.iter().find(|p| p.is_dir()) {
        return Ok(found.clone());
    }
    let also: Vec<String> = tried[1..].iter().map(|p| p.display().to_string()).collect();
    let looked = if also.is_empty() {
        String::new()
    } else {
        format!("also looked in: {}; ", also.join(", "))
    };
    Err(Error::MissingAsset {
        what: format!("weights folder `{}`", path.display()),
        path: path.to_path_buf(),
        hint: format!(
            "{looked}set {WEIGHTS_ENV} to the folder that holds the shipped `weights/` \
             contents, or pass the checkpoint folder explicitly"
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_folders_are_found_from_anywhere_and_misses_list_the_search() {
        // The checkout's own weights, whatever the current directory.
        let found = locate(Path::new("weights/reasoner")).unwrap();
        assert!(found.join("reasoner.json").is_file(), "{}", found.display());
        let err = locate(Path::new("weights/no-such-model")).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("no-such-model") && text.contains("also looked in"),
            "{text}"
        );
        let abs = Path::new("/definitely/not/here");
        assert_eq!(candidates(abs), vec![abs.to_path_buf()]);
    }
}
