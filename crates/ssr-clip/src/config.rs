//! CLIP sizes as a serde config (candle's configs have no serde), with the
//! ViT-B/32 preset and a tiny one for tests, and the sizes read from a
//! Hugging Face `config.json`.

use std::path::Path;

use candle_transformers::models::clip::text_model::{Activation, ClipTextConfig};
use candle_transformers::models::clip::vision_model::ClipVisionConfig;
use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result};

/// The text tower's sizes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TextSpec {
    /// Vocabulary size (49408 for CLIP's BPE).
    pub vocab_size: usize,
    /// Width of the transformer.
    pub embed_dim: usize,
    /// Width of the MLPs.
    pub intermediate_size: usize,
    /// Context length (77).
    pub max_position_embeddings: usize,
    /// Number of layers.
    pub num_hidden_layers: usize,
    /// Number of attention heads.
    pub num_attention_heads: usize,
}

/// The vision tower's sizes.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct VisionSpec {
    /// Width of the transformer.
    pub embed_dim: usize,
    /// Width of the MLPs.
    pub intermediate_size: usize,
    /// Number of layers.
    pub num_hidden_layers: usize,
    /// Number of attention heads.
    pub num_attention_heads: usize,
    /// Input side in pixels (224).
    pub image_size: usize,
    /// Patch side in pixels (32).
    pub patch_size: usize,
}

/// A CLIP model's sizes (Hugging Face `CLIPConfig` names).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClipSpec {
    /// Text tower.
    pub text: TextSpec,
    /// Vision tower.
    pub vision: VisionSpec,
    /// Width of the joint embedding space.
    pub projection_dim: usize,
}

impl ClipSpec {
    /// `openai/clip-vit-base-patch32` (its `config.json`): text 12 x 512,
    /// vision 12 x 768 on 224 x 224 in 32 x 32 patches, joint space 512.
    pub fn vit_base_patch32() -> Self {
        Self {
            text: TextSpec {
                vocab_size: 49408,
                embed_dim: 512,
                intermediate_size: 2048,
                max_position_embeddings: 77,
                num_hidden_layers: 12,
                num_attention_heads: 8,
            },
            vision: VisionSpec {
                embed_dim: 768,
                intermediate_size: 3072,
                num_hidden_layers: 12,
                num_attention_heads: 12,
                image_size: 224,
                patch_size: 32,
            },
            projection_dim: 512,
        }
    }

    /// A tiny CLIP with the same tensor names, for tests and fixtures:
    /// 2 layers, width 32 (text) and 48 (vision), 32 x 32 images in 8 x 8
    /// patches, joint space 16, CLIP's full vocabulary ids.
    pub fn tiny() -> Self {
        Self {
            text: TextSpec {
                vocab_size: 49408,
                embed_dim: 32,
                intermediate_size: 64,
                max_position_embeddings: 77,
                num_hidden_layers: 2,
                num_attention_heads: 4,
            },
            vision: VisionSpec {
                embed_dim: 48,
                intermediate_size: 96,
                num_hidden_layers: 2,
                num_attention_heads: 4,
                image_size: 32,
                patch_size: 8,
            },
            projection_dim: 16,
        }
    }

    /// The sizes in a Hugging Face `CLIPModel` `config.json`
    /// (`text_config`, `vision_config`, `projection_dim`). A key the file
    /// leaves out takes transformers' default, which is ViT-B/32's value,
    /// as transformers itself reads such a file.
    ///
    /// # Errors
    /// An unreadable file, invalid JSON, or sizes that make no model (zero
    /// widths, a width that the heads do not divide, an image side that
    /// the patch side does not divide).
    pub fn from_hf_config(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let hf: HfConfig = serde_json::from_str(&text).map_err(|source| Error::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let spec = Self {
            text: TextSpec {
                vocab_size: hf.text_config.vocab_size,
                embed_dim: hf.text_config.hidden_size,
                intermediate_size: hf.text_config.intermediate_size,
                max_position_embeddings: hf.text_config.max_position_embeddings,
                num_hidden_layers: hf.text_config.num_hidden_layers,
                num_attention_heads: hf.text_config.num_attention_heads,
            },
            vision: VisionSpec {
                embed_dim: hf.vision_config.hidden_size,
                intermediate_size: hf.vision_config.intermediate_size,
                num_hidden_layers: hf.vision_config.num_hidden_layers,
                num_attention_heads: hf.vision_config.num_attention_heads,
                image_size: hf.vision_config.image_size,
                patch_size: hf.vision_config.patch_size,
            },
            projection_dim: hf.projection_dim,
        };
        spec.check()
            .map_err(|(field, reason)| Error::InvalidField {
                file: path.to_path_buf(),
                field: field.into(),
                reason,
            })?;
        Ok(spec)
    }

    /// Sizes that make a model: `(field, why not)` otherwise.
    fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        let t = &self.text;
        let v = &self.vision;
        for (field, value) in [
            ("text_config.vocab_size", t.vocab_size),
            ("text_config.hidden_size", t.embed_dim),
            ("text_config.intermediate_size", t.intermediate_size),
            (
                "text_config.max_position_embeddings",
                t.max_position_embeddings,
            ),
            ("text_config.num_hidden_layers", t.num_hidden_layers),
            ("text_config.num_attention_heads", t.num_attention_heads),
            ("vision_config.hidden_size", v.embed_dim),
            ("vision_config.intermediate_size", v.intermediate_size),
            ("vision_config.num_hidden_layers", v.num_hidden_layers),
            ("vision_config.num_attention_heads", v.num_attention_heads),
            ("vision_config.image_size", v.image_size),
            ("vision_config.patch_size", v.patch_size),
            ("projection_dim", self.projection_dim),
        ] {
            if value == 0 {
                return Err((field, "must be at least 1".into()));
            }
        }
        if !t.embed_dim.is_multiple_of(t.num_attention_heads) {
            return Err((
                "text_config.num_attention_heads",
                format!(
                    "{} heads do not divide the width {}",
                    t.num_attention_heads, t.embed_dim
                ),
            ));
        }
        if !v.embed_dim.is_multiple_of(v.num_attention_heads) {
            return Err((
                "vision_config.num_attention_heads",
                format!(
                    "{} heads do not divide the width {}",
                    v.num_attention_heads, v.embed_dim
                ),
            ));
        }
        if !v.image_size.is_multiple_of(v.patch_size) {
            return Err((
                "vision_config.patch_size",
                format!(
                    "{} does not divide the image side {}",
                    v.patch_size, v.image_size
                ),
            ));
        }
        Ok(())
    }

    /// Patches per side of the vision grid.
    pub fn grid_side(&self) -> usize {
        self.vision.image_size / self.vision.patch_size
    }

    /// candle's text config.
    pub fn text_config(&self) -> ClipTextConfig {
        ClipTextConfig {
            vocab_size: self.text.vocab_size,
            embed_dim: self.text.embed_dim,
            activation: Activation::QuickGelu,
            intermediate_size: self.text.intermediate_size,
            max_position_embeddings: self.text.max_position_embeddings,
            pad_with: None,
            num_hidden_layers: self.text.num_hidden_layers,
            num_attention_heads: self.text.num_attention_heads,
            projection_dim: self.projection_dim,
        }
    }

    /// candle's vision config.
    pub fn vision_config(&self) -> ClipVisionConfig {
        ClipVisionConfig {
            embed_dim: self.vision.embed_dim,
            activation: Activation::QuickGelu,
            intermediate_size: self.vision.intermediate_size,
            num_hidden_layers: self.vision.num_hidden_layers,
            num_attention_heads: self.vision.num_attention_heads,
            projection_dim: self.projection_dim,
            num_channels: 3,
            image_size: self.vision.image_size,
            patch_size: self.vision.patch_size,
        }
    }
}

/// The part of a Hugging Face `CLIPModel` `config.json` that sizes the model.
#[derive(Debug, Deserialize)]
struct HfConfig {
    #[serde(default)]
    text_config: HfText,
    #[serde(default)]
    vision_config: HfVision,
    #[serde(default = "default_projection_dim")]
    projection_dim: usize,
}

fn default_projection_dim() -> usize {
    ClipSpec::vit_base_patch32().projection_dim
}

/// `CLIPTextConfig`; absent keys take transformers' defaults (ViT-B/32's).
#[derive(Debug, Deserialize)]
#[serde(default)]
struct HfText {
    vocab_size: usize,
    hidden_size: usize,
    intermediate_size: usize,
    max_position_embeddings: usize,
    num_hidden_layers: usize,
    num_attention_heads: usize,
}

impl Default for HfText {
    fn default() -> Self {
        let t = ClipSpec::vit_base_patch32().text;
        Self {
            vocab_size: t.vocab_size,
            hidden_size: t.embed_dim,
            intermediate_size: t.intermediate_size,
            max_position_embeddings: t.max_position_embeddings,
            num_hidden_layers: t.num_hidden_layers,
            num_attention_heads: t.num_attention_heads,
        }
    }
}

/// `CLIPVisionConfig`; absent keys take transformers' defaults (ViT-B/32's).
#[derive(Debug, Deserialize)]
#[serde(default)]
struct HfVision {
    hidden_size: usize,
    intermediate_size: usize,
    num_hidden_layers: usize,
    num_attention_heads: usize,
    image_size: usize,
    patch_size: usize,
}

impl Default for HfVision {
    fn default() -> Self {
        let v = ClipSpec::vit_base_patch32().vision;
        Self {
            hidden_size: v.embed_dim,
            intermediate_size: v.intermediate_size,
            num_hidden_layers: v.num_hidden_layers,
            num_attention_heads: v.num_attention_heads,
            image_size: v.image_size,
            patch_size: v.patch_size,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(json: &str) -> Result<ClipSpec> {
        let dir = tempfile::tempdir().map_err(|e| Error::io(Path::new("tempdir"), e))?;
        let path = dir.path().join("config.json");
        std::fs::write(&path, json).map_err(|e| Error::io(&path, e))?;
        ClipSpec::from_hf_config(&path)
    }

    #[test]
    fn absent_keys_take_the_vit_b32_defaults_as_transformers_does() {
        assert_eq!(read("{}").ok(), Some(ClipSpec::vit_base_patch32()));
    }

    #[test]
    fn the_tiny_fixture_config_reads_as_the_tiny_spec() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny_clip/config.json");
        assert_eq!(ClipSpec::from_hf_config(&path).ok(), Some(ClipSpec::tiny()));
    }

    #[test]
    fn sizes_that_make_no_model_name_the_key() {
        let e = read(r#"{"vision_config": {"hidden_size": 50, "num_attention_heads": 4}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("vision_config.num_attention_heads"), "{e}");
        let e = read(r#"{"projection_dim": 0}"#).unwrap_err().to_string();
        assert!(e.contains("projection_dim"), "{e}");
        let e = read(r#"{"text_config": {"hidden_size": "wide"}}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("invalid JSON"), "{e}");
    }
}
