//! The encoder pair a reasoner reads, chosen by a serde spec: the light
//! encoders (trained with the reasoner, saved with it) or frozen CLIP
//! (loaded from its own files, patch features cached).

use std::path::Path;

use candle_core::Device;
use candle_nn::VarMap;
use serde::{Deserialize, Serialize};
use ssr_clip::{Clip, ClipFiles, ClipSpec, FeatureCache, LightConfig, LightEncoders};
use ssr_core::{Error, ImageEncoder, Result, TextEncoder};

/// Which encoders feed the reasoner; saved in every checkpoint.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EncoderSpec {
    /// The word-embedding text encoder and the patch CNN, trained from
    /// scratch with the reasoner.
    Light {
        /// Their sizes and vocabulary.
        config: LightConfig,
    },
    /// Pretrained CLIP, frozen.
    Clip {
        /// Its sizes.
        spec: ClipSpec,
        /// Encode each word as its own text (the paper's reasoner does).
        per_word: bool,
    },
}

impl EncoderSpec {
    /// The light encoders for the task's vocabulary (width 64), colour
    /// words embedded from the colour lexicon.
    pub fn light() -> Self {
        Self::Light {
            config: LightConfig::task(),
        }
    }

    /// Frozen CLIP ViT-B/32 with per-word text features (width 512).
    pub fn clip() -> Self {
        Self::Clip {
            spec: ClipSpec::vit_base_patch32(),
            per_word: true,
        }
    }

    /// Feature width of the text and image encoders.
    pub fn dims(&self) -> (usize, usize) {
        match self {
            Self::Light { config } => (config.dim, config.dim),
            Self::Clip { spec, .. } => (spec.projection_dim, spec.projection_dim),
        }
    }

    /// `"light"` or `"clip"`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Light { .. } => "light",
            Self::Clip { .. } => "clip",
        }
    }

    /// What reports call these encoders: `"light"` (a learned row per
    /// word), `"lexicon"` (light, colour words from the colour lexicon) or
    /// `"clip"`.
    pub fn family(&self) -> &'static str {
        match self {
            Self::Light { config } => config.family(),
            Self::Clip { .. } => "clip",
        }
    }
}

/// A built encoder pair.
pub enum Encoders {
    /// Light encoders; their parameters train with the reasoner.
    Light(Box<LightEncoders>),
    /// Frozen CLIP; patch features are computed once per distinct patch.
    Clip {
        /// The sizes and word mode it was built with.
        spec: EncoderSpec,
        /// CLIP behind a feature cache (the text side reads `inner()`).
        model: Box<FeatureCache<Clip>>,
    },
}

impl std::fmt::Debug for Encoders {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_tuple("Encoders").field(&self.spec()).finish()
    }
}

impl Encoders {
    /// Fresh encoders for `spec`: light ones initialised from `seed`, or
    /// CLIP loaded from `clip_files` (required for CLIP).
    pub fn build(
        spec: &EncoderSpec,
        seed: u64,
        clip_files: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<Self> {
        match spec {
            EncoderSpec::Light { config } => Ok(Self::Light(Box::new(LightEncoders::seeded(
                config.clone(),
                seed,
                device,
            )?))),
            EncoderSpec::Clip { .. } => Self::clip(spec, clip_files, device),
        }
    }

    fn clip(spec: &EncoderSpec, clip_files: Option<&ClipFiles>, device: &Device) -> Result<Self> {
        let EncoderSpec::Clip {
            spec: clip_spec,
            per_word,
        } = spec
        else {
            return Err(Error::invalid_argument("encoder spec", "not a CLIP spec"));
        };
        let files = clip_files.ok_or_else(|| {
            Error::invalid_argument(
                "CLIP weights",
                "the reasoner reads CLIP features: give the CLIP files (`--clip-dir DIR` \
                 with model.safetensors and tokenizer.json, or the hub)",
            )
        })?;
        let clip = Clip::load(clip_spec.clone(), files, device)?.with_per_word(*per_word);
        Ok(Self::Clip {
            spec: spec.clone(),
            model: Box::new(FeatureCache::new(clip, device.clone())),
        })
    }

    /// Encoders as saved in `dir` by [`Encoders::save`] (light), or CLIP
    /// from `clip_files`.
    pub fn load(
        spec: &EncoderSpec,
        dir: &Path,
        clip_files: Option<&ClipFiles>,
        device: &Device,
    ) -> Result<Self> {
        match spec {
            EncoderSpec::Light { config } => {
                let enc = LightEncoders::load(dir, device)?;
                if &enc.config != config {
                    return Err(Error::InvalidField {
                        file: dir.join(ssr_clip::light::LIGHT_CONFIG_JSON),
                        field: "config".into(),
                        reason: "differs from the encoder spec saved with the reasoner".into(),
                    });
                }
                Ok(Self::Light(Box::new(enc)))
            }
            EncoderSpec::Clip { .. } => Self::clip(spec, clip_files, device),
        }
    }

    /// Writes what must be saved (the light encoders' config and weights)
    /// into `dir`; CLIP saves nothing (its files stay where they are).
    pub fn save(&self, dir: &Path) -> Result<()> {
        match self {
            Self::Light(enc) => enc.save(dir),
            Self::Clip { .. } => Ok(()),
        }
    }

    /// The spec these encoders were built from.
    pub fn spec(&self) -> EncoderSpec {
        match self {
            Self::Light(enc) => EncoderSpec::Light {
                config: enc.config.clone(),
            },
            Self::Clip { spec, .. } => spec.clone(),
        }
    }

    /// The text encoder.
    pub fn text(&self) -> &dyn TextEncoder {
        match self {
            Self::Light(enc) => &enc.text,
            Self::Clip { model, .. } => model.inner(),
        }
    }

    /// The patch encoder.
    pub fn image(&self) -> &dyn ImageEncoder {
        match self {
            Self::Light(enc) => &enc.image,
            Self::Clip { model, .. } => model.as_ref(),
        }
    }

    /// The parameters that train with the reasoner (light encoders only).
    pub fn trainable(&self) -> Option<&VarMap> {
        match self {
            Self::Light(enc) => Some(&enc.varmap),
            Self::Clip { .. } => None,
        }
    }
}
