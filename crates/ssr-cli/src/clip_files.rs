//! Where the CLI finds CLIP's weights: a local folder, or (feature `hub`)
//! the Hugging Face hub.

use std::path::PathBuf;

use clap::Args;
use ssr_clip::ClipFiles;

/// CLIP weight options shared by the commands that can read CLIP.
#[derive(Debug, Clone, Default, Args)]
pub struct ClipArgs {
    /// Folder with CLIP's `model.safetensors` and `tokenizer.json` (and
    /// `config.json`; without it the sizes are ViT-B/32's), as in
    /// `openai/clip-vit-base-patch32`.
    #[arg(long)]
    clip_dir: Option<PathBuf>,
    /// Fetch CLIP from the Hugging Face hub (or its local cache) instead
    /// (builds with `--features hub` only).
    #[arg(long)]
    clip_hub: bool,
}

impl ClipArgs {
    /// The CLIP files these options point to, or `None` when neither
    /// option was given (for commands whose weights may or may not read
    /// CLIP: the loaders then say when they need it).
    pub fn optional(&self) -> anyhow::Result<Option<ClipFiles>> {
        if self.clip_dir.is_none() && !self.clip_hub {
            return Ok(None);
        }
        self.files().map(Some)
    }

    /// The CLIP files these options point to.
    pub fn files(&self) -> anyhow::Result<ClipFiles> {
        if let Some(dir) = &self.clip_dir {
            return Ok(ClipFiles::from_dir(dir)?);
        }
        if self.clip_hub {
            return hub();
        }
        anyhow::bail!(
            "the CLIP encoders need their weights: pass `--clip-dir DIR` (a folder with \
             model.safetensors and tokenizer.json of openai/clip-vit-base-patch32) or \
             `--clip-hub` (build with `--features hub`); `--encoder lexicon` or `light` needs no download"
        )
    }
}

#[cfg(feature = "hub")]
fn hub() -> anyhow::Result<ClipFiles> {
    Ok(ClipFiles::from_hub()?)
}

#[cfg(not(feature = "hub"))]
fn hub() -> anyhow::Result<ClipFiles> {
    anyhow::bail!(
        "this `ssr` was built without the hub: rebuild with `cargo build --release -p ssr-cli \
         --features hub`, or pass `--clip-dir DIR`"
    )
}
