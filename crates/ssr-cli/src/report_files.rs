//! A report written as a pair of files beside each other: `PREFIX.md` for
//! people and `PREFIX.json` for programs.

use std::path::{Path, PathBuf};

use ssr_core::io::write_atomic;

/// Writes `markdown` to `PREFIX.md` and `json` to `PREFIX.json`, each
/// atomically, creating the parent folder; returns both paths.
pub fn write_report(
    prefix: &Path,
    markdown: &str,
    json: &str,
) -> ssr_core::Result<(PathBuf, PathBuf)> {
    let (md, json_path) = (prefix.with_extension("md"), prefix.with_extension("json"));
    if let Some(parent) = md.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| ssr_core::Error::io(parent, e))?;
    }
    write_atomic(&md, markdown.as_bytes())?;
    write_atomic(&json_path, json.as_bytes())?;
    Ok((md, json_path))
}
