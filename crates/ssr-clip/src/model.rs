//! CLIP (ViT) text and image encoders on candle, behind the core traits.

use std::path::{Path, PathBuf};

use candle_core::{DType, Device, IndexOp, Module, Tensor, D};
use candle_nn::{Init, Linear, VarBuilder, VarMap};
use candle_transformers::models::clip::text_model::ClipTextTransformer;
use candle_transformers::models::clip::vision_model::ClipVisionTransformer;
use ssr_core::{Error, ImageEncoder, Result, RgbImage, TextEncoder, TextFeatures};

use crate::config::ClipSpec;
use crate::preprocess::clip_pixels;
use crate::tokenizer::ClipTokenizer;

/// Where a CLIP model's files are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClipFiles {
    /// `model.safetensors` with Hugging Face `CLIPModel` tensor names.
    pub weights: PathBuf,
    /// `tokenizer.json`.
    pub tokenizer: PathBuf,
    /// The model's `config.json`, when there is one: it gives the sizes
    /// ([`ClipFiles::spec`]).
    pub config: Option<PathBuf>,
}

/// The Hugging Face repository of the default model.
pub const CLIP_REPO: &str = "openai/clip-vit-base-patch32";
/// The revision of [`CLIP_REPO`] that has `model.safetensors` (candle's
/// example pins the same; the main branch long shipped only a `.bin`).
pub const CLIP_REVISION: &str = "refs/pr/15";

impl ClipFiles {
    /// `model.safetensors` and `tokenizer.json` in `dir` (and its
    /// `config.json` when present); fails, naming the missing file and how
    /// to provide it, unless both exist.
    pub fn from_dir(dir: &Path) -> Result<Self> {
        let config = dir.join("config.json");
        let files = Self {
            weights: dir.join("model.safetensors"),
            tokenizer: dir.join("tokenizer.json"),
            config: config.is_file().then_some(config),
        };
        files.check()?;
        Ok(files)
    }

    /// The model's sizes: from `config.json` when the files have one,
    /// otherwise ViT-B/32's ([`ClipSpec::vit_base_patch32`], the model of
    /// [`CLIP_REPO`]).
    pub fn spec(&self) -> Result<ClipSpec> {
        match &self.config {
            Some(path) => ClipSpec::from_hf_config(path),
            None => Ok(ClipSpec::vit_base_patch32()),
        }
    }

    /// Checks that both files exist.
    pub fn check(&self) -> Result<()> {
        let hint = format!(
            "download it from the Hugging Face repository {CLIP_REPO} (revision {CLIP_REVISION}) into that folder, \
             or build with the `hub` feature to fetch it into the Hugging Face cache"
        );
        for (path, what) in [
            (&self.weights, "CLIP weights (model.safetensors)"),
            (&self.tokenizer, "CLIP tokenizer (tokenizer.json)"),
        ] {
            if !path.is_file() {
                return Err(Error::MissingAsset {
                    what: what.into(),
                    path: path.clone(),
                    hint: hint.clone(),
                });
            }
        }
        Ok(())
    }

    /// Fetches [`CLIP_REPO`]'s files with hf-hub into the usual cache
    /// (`HF_HOME`, default `~/.cache/huggingface/hub`); files already in the
    /// cache are used without the network. Offline and uncached, the error
    /// names the file and the cache folder.
    #[cfg(feature = "hub")]
    pub fn from_hub() -> Result<Self> {
        let fetch = |file: &str| ssr_core::hub::fetch_file(CLIP_REPO, CLIP_REVISION, file);
        Ok(Self {
            weights: fetch("model.safetensors")?,
            tokenizer: fetch("tokenizer.json")?,
            // The sizes are ViT-B/32's without it (`spec`): a missing
            // config alone does not stop the model.
            config: fetch("config.json").ok(),
        })
    }
}

/// CLIP's two towers and projections.
///
/// Features come from the same tensors as Hugging Face `CLIPModel`:
/// per-token text features are the final-layer-norm outputs through
/// `text_projection`; the pooled text feature is the row at each text's
/// end-of-text token; image features are `visual_projection` of the
/// post-layer-norm class token.
pub struct Clip {
    spec: ClipSpec,
    text: ClipTextTransformer,
    text_projection: Linear,
    vision: ClipVisionTransformer,
    visual_projection: Linear,
    tokenizer: ClipTokenizer,
    device: Device,
    per_word: bool,
}

impl std::fmt::Debug for Clip {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Clip")
            .field("spec", &self.spec)
            .field("per_word", &self.per_word)
            .finish_non_exhaustive()
    }
}

impl Clip {
    /// Builds the model from a `VarBuilder` whose names are Hugging Face's.
    pub fn new(spec: ClipSpec, vb: VarBuilder, tokenizer: ClipTokenizer) -> Result<Self> {
        let device = vb.device().clone();
        let text = ClipTextTransformer::new(vb.pp("text_model"), &spec.text_config())?;
        let text_projection = candle_nn::linear_no_bias(
            spec.text.embed_dim,
            spec.projection_dim,
            vb.pp("text_projection"),
        )?;
        let vision = ClipVisionTransformer::new(vb.pp("vision_model"), &spec.vision_config())?;
        let visual_projection = candle_nn::linear_no_bias(
            spec.vision.embed_dim,
            spec.projection_dim,
            vb.pp("visual_projection"),
        )?;
        Ok(Self {
            spec,
            text,
            text_projection,
            vision,
            visual_projection,
            tokenizer,
            device,
            per_word: false,
        })
    }

    /// Loads weights and tokenizer from files.
    pub fn load(spec: ClipSpec, files: &ClipFiles, device: &Device) -> Result<Self> {
        files.check()?;
        let tokenizer = ClipTokenizer::from_file(&files.tokenizer)?;
        let tensors = candle_core::safetensors::load(&files.weights, device).map_err(|e| {
            Error::InvalidField {
                file: files.weights.clone(),
                field: "safetensors".into(),
                reason: e.to_string(),
            }
        })?;
        for name in [
            "vision_model.embeddings.class_embedding",
            "text_projection.weight",
            "visual_projection.weight",
        ] {
            if !tensors.contains_key(name) {
                return Err(Error::InvalidField {
                    file: files.weights.clone(),
                    field: name.into(),
                    reason: "tensor missing: not a Hugging Face CLIPModel checkpoint".into(),
                });
            }
        }
        let vb = VarBuilder::from_tensors(tensors, DType::F32, device);
        Self::new(spec, vb, tokenizer).map_err(|e| match e {
            Error::Candle(c) => Error::InvalidField {
                file: files.weights.clone(),
                field: "tensors".into(),
                reason: c.to_string(),
            },
            other => other,
        })
    }

    /// Random weights in a `VarMap` (for benchmarks and fixtures), with
    /// `class_embedding` and `logit_scale` registered so that the map holds
    /// (and saves) every parameter.
    pub fn random(
        spec: ClipSpec,
        varmap: &VarMap,
        tokenizer: ClipTokenizer,
        device: &Device,
    ) -> Result<Self> {
        varmap.get(
            spec.vision.embed_dim,
            "vision_model.embeddings.class_embedding",
            Init::Randn {
                mean: 0.0,
                stdev: 0.02,
            },
            DType::F32,
            device,
        )?;
        varmap.get((), "logit_scale", Init::Const(2.6592), DType::F32, device)?;
        let vb = VarBuilder::from_varmap(varmap, DType::F32, device);
        Self::new(spec, vb, tokenizer)
    }

    /// Encode each word of a text as its own sequence (the paper's
    /// reasoner does this) instead of the text as one sequence.
    pub fn with_per_word(mut self, per_word: bool) -> Self {
        self.per_word = per_word;
        self
    }

    /// The sizes.
    pub fn spec(&self) -> &ClipSpec {
        &self.spec
    }

    /// The tokenizer.
    pub fn tokenizer(&self) -> &ClipTokenizer {
        &self.tokenizer
    }

    /// Per-token features in the joint space and the pooled feature of each text.
    ///
    /// # Shapes
    /// tokens: `(B, L, projection_dim)`, mask: `(B, L)`, pooled: `(B, projection_dim)`.
    pub fn encode_text(&self, texts: &[&str]) -> Result<TextFeatures> {
        let batch = self.tokenizer.encode_batch(texts, &self.device)?;
        let hidden = self.text.forward_with_mask(&batch.ids, usize::MAX)?;
        let tokens = self.text_projection.forward(&hidden)?;
        let pooled = Tensor::cat(
            &batch
                .eot_index
                .iter()
                .enumerate()
                .map(|(b, &i)| tokens.i((b, i))?.unsqueeze(0))
                .collect::<candle_core::Result<Vec<_>>>()?,
            0,
        )?;
        Ok(TextFeatures {
            tokens,
            mask: batch.mask,
            pooled,
        })
    }

    /// Each whitespace-separated word of each text encoded alone; tokens
    /// are the words' pooled features, padded to the longest text.
    ///
    /// # Shapes
    /// tokens: `(B, W, projection_dim)`, mask: `(B, W)`, pooled: the whole
    /// texts' pooled features `(B, projection_dim)`.
    pub fn encode_words(&self, texts: &[&str]) -> Result<TextFeatures> {
        let words: Vec<Vec<&str>> = texts
            .iter()
            .map(|t| t.split_whitespace().collect())
            .collect();
        let max_words = words.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let flat: Vec<&str> = words.iter().flatten().copied().collect();
        let d = self.spec.projection_dim;
        let word_features = if flat.is_empty() {
            None
        } else {
            Some(self.encode_text(&flat)?.pooled)
        };
        let mut rows = Vec::with_capacity(texts.len());
        let mut mask = Vec::with_capacity(texts.len() * max_words);
        let mut start = 0;
        for w in &words {
            let mut parts = Vec::new();
            if let (Some(f), false) = (&word_features, w.is_empty()) {
                parts.push(f.narrow(0, start, w.len())?);
            }
            if w.len() < max_words {
                parts.push(Tensor::zeros(
                    (max_words - w.len(), d),
                    DType::F32,
                    &self.device,
                )?);
            }
            rows.push(Tensor::cat(&parts, 0)?.unsqueeze(0)?);
            mask.extend((0..max_words).map(|i| u8::from(i < w.len())));
            start += w.len();
        }
        Ok(TextFeatures {
            tokens: Tensor::cat(&rows, 0)?,
            mask: Tensor::from_vec(mask, (texts.len(), max_words), &self.device)?,
            pooled: self.encode_text(texts)?.pooled,
        })
    }

    /// Image features in the joint space of preprocessed pixels.
    ///
    /// # Shapes
    /// pixels: `(N, 3, S, S)` normalised; output: `(N, projection_dim)`.
    pub fn image_features(&self, pixels: &Tensor) -> Result<Tensor> {
        Ok(self
            .visual_projection
            .forward(&self.vision.forward(pixels)?)?)
    }

    /// The per-patch grid of the last encoder layer (before the final
    /// layer norm, Hugging Face's `last_hidden_state` without the class
    /// token), for dense features of a whole image.
    ///
    /// # Shapes
    /// pixels: `(N, 3, S, S)`; output: `(N, vision.embed_dim, S / P, S / P)`.
    pub fn image_grid(&self, pixels: &Tensor) -> Result<Tensor> {
        let hidden = self.vision.output_hidden_states(pixels)?;
        let last = hidden
            .get(self.spec.vision.num_hidden_layers.saturating_sub(1))
            .ok_or_else(|| Error::invalid_argument("vision model", "has no layers"))?;
        let (n, tokens, d) = last.dims3()?;
        let side = self.spec.grid_side();
        if tokens != side * side + 1 {
            return Err(Error::shape_mismatch(
                "vision tokens",
                side * side + 1,
                tokens,
            ));
        }
        Ok(last
            .narrow(1, 1, side * side)?
            .transpose(1, 2)?
            .reshape((n, d, side, side))?)
    }

    /// CLIP's preprocessing of images for this model.
    pub fn pixels(&self, images: &[&RgbImage]) -> Result<Tensor> {
        clip_pixels(images, self.spec.vision.image_size, &self.device)
    }
}

impl TextEncoder for Clip {
    fn dim(&self) -> usize {
        self.spec.projection_dim
    }

    fn encode(&self, texts: &[&str]) -> Result<TextFeatures> {
        if self.per_word {
            self.encode_words(texts)
        } else {
            self.encode_text(texts)
        }
    }
}

impl ImageEncoder for Clip {
    fn dim(&self) -> usize {
        self.spec.projection_dim
    }

    fn encode_patches(&self, patches: &[&RgbImage]) -> Result<Tensor> {
        if patches.is_empty() {
            return Ok(Tensor::zeros(
                (0, self.spec.projection_dim),
                DType::F32,
                &self.device,
            )?);
        }
        self.image_features(&self.pixels(patches)?)
    }
}

/// L2-normalises the last dimension (CLIP compares features by cosine).
pub fn l2_normalize(x: &Tensor) -> Result<Tensor> {
    Ok(x.broadcast_div(&x.sqr()?.sum_keepdim(D::Minus1)?.sqrt()?)?)
}
