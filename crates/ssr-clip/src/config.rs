//! CLIP sizes as a serde config (candle's configs have no serde), with the
//! ViT-B/32 preset and a tiny one for tests.

use candle_transformers::models::clip::text_model::{Activation, ClipTextConfig};
use candle_transformers::models::clip::vision_model::ClipVisionConfig;
use serde::{Deserialize, Serialize};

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
