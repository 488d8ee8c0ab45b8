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
//!    `cargo install --path crates/ssr-cli` built from a checkout);
//! 5. with feature `hub`, for the shipped folders ([`SHIPPED`]), the
//!    Hugging Face repository [`WEIGHTS_REPO`] at [`WEIGHTS_REVISION`],
//!    through the usual cache (a crate from the registry carries no
//!    weights: it fetches them once, and later runs need no network).
//!
//! A folder that is in none of them gives [`Error::MissingAsset`] listing
//! every place looked at.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The environment variable naming a weights root.
pub const WEIGHTS_ENV: &str = "SSR_WEIGHTS";

/// The Hugging Face repository that holds the shipped weights, one folder
/// per checkpoint as under `weights/` (`reasoner/reasoner.json`, ...).
pub const WEIGHTS_REPO: &str = "ssr-rs/ssr-weights";

/// The revision of [`WEIGHTS_REPO`] this version reads: the tag of its
/// release, so that a build always gets the weights it was made with.
pub const WEIGHTS_REVISION: &str = concat!("v", env!("CARGO_PKG_VERSION"));

/// The shipped checkpoint folders (names under `weights/`) and their files.
pub const SHIPPED: &[(&str, &[&str])] = &[
    ("reasoner", REASONER_FILES),
    ("reasoner-light", REASONER_FILES),
    ("cliport-oracle", AFFORDANCE_FILES),
    ("cliport-oracle-light", AFFORDANCE_FILES),
    ("cliport", AFFORDANCE_FILES),
];

const REASONER_FILES: &[&str] = &[
    "reasoner.json",
    "reasoner.safetensors",
    "light_encoders.json",
    "light_encoders.safetensors",
];
const AFFORDANCE_FILES: &[&str] = &["affordance.json", "affordance.safetensors"];

/// The files of the shipped folder `name` (`"reasoner"`), if it is one.
pub fn shipped_files(name: &str) -> Option<&'static [&'static str]> {
    SHIPPED.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

/// The shipped folder `name` from [`WEIGHTS_REPO`] (cache first): the
/// folder of the cache's snapshot that holds its files.
#[cfg(feature = "hub")]
pub fn fetch_shipped(name: &str) -> Result<PathBuf> {
    let files = shipped_files(name).ok_or_else(|| {
        Error::invalid_argument(
            "weights folder",
            format!(
                "`{name}` is not a shipped folder (those are {})",
                SHIPPED
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })?;
    let mut folder = None;
    for file in files {
        let path =
            crate::hub::fetch_file(WEIGHTS_REPO, WEIGHTS_REVISION, &format!("{name}/{file}"))?;
        folder = path.parent().map(Path::to_path_buf);
    }
    folder
        .ok_or_else(|| Error::invalid_argument("weights folder", format!("`{name}` lists no file")))
}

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

/// The name under `weights/` of a relative path (`weights/reasoner` ->
/// `reasoner`), when it names a shipped folder.
fn shipped_name(path: &Path) -> Option<&str> {
    if path.is_absolute() {
        return None;
    }
    let name = path.strip_prefix("weights").unwrap_or(path).to_str()?;
    shipped_files(name).map(|_| name)
}

/// The first folder of [`candidates`] that exists; else, with feature
/// `hub` and a shipped folder's name, that folder from [`WEIGHTS_REPO`].
pub fn locate(path: &Path) -> Result<PathBuf> {
    let tried = candidates(path);
    if let Some(found) = tried.iter().find(|p| p.is_dir()) {
        return Ok(found.clone());
    }
    let shipped = shipped_name(path);
    #[cfg(feature = "hub")]
    let hub = match shipped.map(fetch_shipped) {
        Some(Ok(folder)) => return Ok(folder),
        Some(Err(e)) => format!("; the Hugging Face hub: {e}"),
        None => String::new(),
    };
    #[cfg(not(feature = "hub"))]
    let hub = match shipped {
        Some(_) => format!(
            "; or build with feature `hub` to fetch it from the Hugging Face repository \
             {WEIGHTS_REPO} (revision {WEIGHTS_REVISION})"
        ),
        None => String::new(),
    };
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
             contents, or pass the checkpoint folder explicitly{hub}"
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The list the hub fallback fetches is the checkout's `weights/`.
    #[test]
    fn the_shipped_list_is_the_weights_folder() {
        let root = source_root().join("weights");
        let mut on_disk: Vec<String> = std::fs::read_dir(&root)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        on_disk.sort();
        let mut listed: Vec<String> = SHIPPED.iter().map(|(n, _)| n.to_string()).collect();
        listed.sort();
        assert_eq!(listed, on_disk);
        for (name, files) in SHIPPED {
            let mut present: Vec<String> = std::fs::read_dir(root.join(name))
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            present.sort();
            let mut files = files.to_vec();
            files.sort_unstable();
            assert_eq!(present, files, "{name}");
        }
        assert_eq!(
            shipped_name(Path::new("weights/reasoner")),
            Some("reasoner")
        );
        assert_eq!(shipped_name(Path::new("cliport")), Some("cliport"));
        assert_eq!(shipped_name(Path::new("runs/mine")), None);
        assert_eq!(shipped_name(Path::new("/weights/reasoner")), None);
    }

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
