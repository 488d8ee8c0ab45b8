//! Files from the Hugging Face hub (feature `hub`): the usual cache first,
//! then a download into it, and offline an error that names the file, the
//! repository and the cache.

use std::path::PathBuf;

use hf_hub::api::sync::ApiBuilder;
use hf_hub::{Cache, Repo, RepoType};

use crate::error::{Error, Result};

/// `file` of the model repository `repo_id` at `revision`, from the cache
/// (`HF_HOME`, default `~/.cache/huggingface/hub`) when it is there, with
/// no network; otherwise downloaded into it (`HF_ENDPOINT` names another
/// hub). Returns the file's path in the cache.
pub fn fetch_file(repo_id: &str, revision: &str, file: &str) -> Result<PathBuf> {
    let repo = Repo::with_revision(repo_id.into(), RepoType::Model, revision.into());
    let cache = Cache::from_env();
    if let Some(path) = cache.repo(repo.clone()).get(file) {
        return Ok(path);
    }
    let cache_dir = cache.path().clone();
    let what = format!("{file} of {repo_id} (revision {revision})");
    let api = ApiBuilder::from_env()
        .build()
        .map_err(|e| Error::MissingAsset {
            what: what.clone(),
            path: cache_dir.clone(),
            hint: format!("the Hugging Face hub client could not start ({e})"),
        })?;
    api.repo(repo).get(file).map_err(|e| Error::MissingAsset {
        what,
        path: cache_dir,
        hint: format!(
            "it is not in the cache and the download failed ({e}); on a machine without network, \
             copy the file into a folder and pass that folder instead"
        ),
    })
}
