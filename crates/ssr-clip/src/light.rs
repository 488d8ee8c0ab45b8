//! The light encoder pair: a word-level tokenizer with learned embeddings,
//! and a small CNN for 50 x 50 patches. Both train from scratch with the
//! models that read them (no download, no pretrained weights), and are
//! saved and loaded with their config.

use std::path::Path;

use candle_core::{DType, Device, Module, Tensor, D};
use candle_nn::{Conv2dConfig, Embedding, Linear, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use ssr_core::conv::GemmConv2d;
use ssr_core::io::write_atomic;
use ssr_core::{Error, ImageEncoder, Result, RgbImage, TextEncoder, TextFeatures};
use tokenizers::Tokenizer;

use crate::preprocess::{resize_bicubic, CLIP_MEAN, CLIP_STD};

/// Token id of padding.
pub const PAD_ID: u32 = 0;
/// Token id of words outside the vocabulary.
pub const UNK_ID: u32 = 1;

/// Sizes and vocabulary of the light encoders.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LightConfig {
    /// Known words (lower case); ids start at 2 after `[PAD]` and `[UNK]`.
    pub vocabulary: Vec<String>,
    /// Feature width of both encoders. Default 64.
    pub dim: usize,
    /// Longest token sequence (longer texts are truncated). Default 32.
    pub max_tokens: usize,
    /// Channels of the CNN's three stride-2 convolutions. Default [16, 32, 64].
    pub channels: [usize; 3],
    /// Side the patches are resized to before the CNN (the task preset: 25,
    /// half the paper's 50 x 50 patch).
    pub patch_size: usize,
}

impl LightConfig {
    /// The words of the task's instructions (template, paraphrases, every
    /// palette colour, every direction): the CPU preset, width 64.
    pub fn task() -> Self {
        let words = [
            "pick", "put", "place", "the", "a", "block", "blocks", "bowl", "bowls", "in", "into",
            "on", "middle", "of", "and", "between", "left", "right", "front", "back", "blue",
            "red", "green", "orange", "yellow", "purple", "pink", "cyan", "brown", "white", "gray",
        ];
        Self {
            vocabulary: words.iter().map(|w| w.to_string()).collect(),
            dim: 64,
            max_tokens: 32,
            channels: [16, 32, 64],
            // Half the paper's 50 x 50 patch: colour and shape survive, and
            // the CNN (trained with the reasoner on every step) costs a
            // quarter (a training step at batch 32: 0.40 s instead of 0.71 s).
            patch_size: ssr_core::PATCH_SIZE / 2,
        }
    }

    /// A tiny preset for tests (width 8, channels [4, 8, 8]).
    pub fn tiny() -> Self {
        Self {
            dim: 8,
            channels: [4, 8, 8],
            ..Self::task()
        }
    }
}

/// Word-level tokenizer (tokenizers' `WordLevel`, lower-cased, split on
/// whitespace and punctuation); unknown words map to [`UNK_ID`].
#[derive(Debug, Clone)]
pub struct WordTokenizer {
    tokenizer: Tokenizer,
}

impl WordTokenizer {
    /// A tokenizer for `vocabulary` (duplicates and case are folded).
    pub fn new(vocabulary: &[String]) -> Result<Self> {
        let mut vocab = serde_json::Map::new();
        vocab.insert("[PAD]".into(), PAD_ID.into());
        vocab.insert("[UNK]".into(), UNK_ID.into());
        for w in vocabulary {
            let w = w.to_lowercase();
            if !vocab.contains_key(&w) {
                let id = vocab.len();
                vocab.insert(w, id.into());
            }
        }
        let json = serde_json::json!({
            "version": "1.0", "truncation": null, "padding": null, "added_tokens": [],
            "normalizer": {"type": "Lowercase"},
            "pre_tokenizer": {"type": "Whitespace"},
            "post_processor": null, "decoder": null,
            "model": {"type": "WordLevel", "vocab": vocab, "unk_token": "[UNK]"}
        });
        let tokenizer: Tokenizer = json.to_string().parse().map_err(|e| {
            Error::invalid_argument("word vocabulary", format!("cannot build a tokenizer: {e}"))
        })?;
        Ok(Self { tokenizer })
    }

    /// Number of ids (vocabulary plus `[PAD]` and `[UNK]`).
    pub fn vocab_size(&self) -> usize {
        self.tokenizer.get_vocab_size(true)
    }

    /// The ids of `text`'s words.
    pub fn encode(&self, text: &str) -> Result<Vec<u32>> {
        Ok(self
            .tokenizer
            .encode(text, false)
            .map_err(|e| Error::invalid_argument("text", format!("cannot tokenize `{text}`: {e}")))?
            .get_ids()
            .to_vec())
    }
}

/// Learned word and position embeddings; the pooled feature is the mean
/// over the text's tokens.
#[derive(Debug, Clone)]
pub struct LightTextEncoder {
    tokenizer: WordTokenizer,
    words: Embedding,
    positions: Embedding,
    max_tokens: usize,
    dim: usize,
}

impl LightTextEncoder {
    /// Builds the encoder under `vb` (`words`, `positions`).
    pub fn new(cfg: &LightConfig, vb: VarBuilder) -> Result<Self> {
        let tokenizer = WordTokenizer::new(&cfg.vocabulary)?;
        let words = candle_nn::embedding(tokenizer.vocab_size(), cfg.dim, vb.pp("words"))?;
        let positions = candle_nn::embedding(cfg.max_tokens, cfg.dim, vb.pp("positions"))?;
        Ok(Self {
            tokenizer,
            words,
            positions,
            max_tokens: cfg.max_tokens,
            dim: cfg.dim,
        })
    }

    /// The tokenizer.
    pub fn tokenizer(&self) -> &WordTokenizer {
        &self.tokenizer
    }
}

impl TextEncoder for LightTextEncoder {
    fn dim(&self) -> usize {
        self.dim
    }

    /// # Shapes
    /// tokens: `(B, L, dim)`, mask: `(B, L)`, pooled: `(B, dim)`.
    fn encode(&self, texts: &[&str]) -> Result<TextFeatures> {
        if texts.is_empty() {
            return Err(Error::invalid_argument("texts", "need at least one text"));
        }
        let device = self.words.embeddings().device();
        let rows: Vec<Vec<u32>> = texts
            .iter()
            .map(|t| {
                Ok(self
                    .tokenizer
                    .encode(t)?
                    .into_iter()
                    .take(self.max_tokens)
                    .collect())
            })
            .collect::<Result<_>>()?;
        let len = rows.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let mut ids = Vec::with_capacity(texts.len() * len);
        let mut mask = Vec::with_capacity(texts.len() * len);
        for r in &rows {
            ids.extend(
                r.iter()
                    .copied()
                    .chain(std::iter::repeat_n(PAD_ID, len - r.len())),
            );
            mask.extend((0..len).map(|i| f32::from(u8::from(i < r.len()))));
        }
        let ids = Tensor::from_vec(ids, (texts.len(), len), device)?;
        let positions = Tensor::arange(0u32, len as u32, device)?;
        let tokens = self
            .words
            .forward(&ids)?
            .broadcast_add(&self.positions.forward(&positions)?)?;
        let maskf = Tensor::from_vec(mask, (texts.len(), len), device)?;
        let counts = maskf.sum_keepdim(D::Minus1)?.clamp(1.0, f64::MAX)?;
        let pooled = tokens
            .broadcast_mul(&maskf.unsqueeze(D::Minus1)?)?
            .sum(1)?
            .broadcast_div(&counts)?;
        Ok(TextFeatures {
            tokens,
            mask: maskf.to_dtype(DType::U8)?,
            pooled,
        })
    }
}

/// A small CNN for object patches: three 3 x 3 stride-2 convolutions with
/// ReLU, then a linear head over the flattened final feature map.
///
/// The head reads the whole map, not its average: which colour sits at the
/// centre of the patch (the object) and which at its edge (a neighbour)
/// is the information the reasoner needs, and global average pooling
/// erases it. (With average pooling the CPU reasoner had learnt only 0.12
/// place exact-set accuracy after 750 steps.)
#[derive(Debug, Clone)]
pub struct PatchCnn {
    // im2col + matmul convolutions: candle's own conv2d backward is slow on
    // a CPU, and these train with the reasoner.
    convs: Vec<GemmConv2d>,
    head: Linear,
    patch_size: usize,
    dim: usize,
}

impl PatchCnn {
    /// Builds the CNN under `vb` (`conv0`..`conv2`, `head`).
    pub fn new(cfg: &LightConfig, vb: VarBuilder) -> Result<Self> {
        let conv = Conv2dConfig {
            padding: 1,
            stride: 2,
            ..Default::default()
        };
        let mut convs = Vec::with_capacity(3);
        let mut c_in = 3;
        for (i, &c) in cfg.channels.iter().enumerate() {
            convs.push(GemmConv2d::new(candle_nn::conv2d(
                c_in,
                c,
                3,
                conv,
                vb.pp(format!("conv{i}")),
            )?));
            c_in = c;
        }
        let side = (0..cfg.channels.len()).fold(cfg.patch_size, |s, _| s.saturating_sub(1) / 2 + 1);
        let head = candle_nn::linear(c_in * side * side, cfg.dim, vb.pp("head"))?;
        Ok(Self {
            convs,
            head,
            patch_size: cfg.patch_size,
            dim: cfg.dim,
        })
    }

    /// Patches as a normalised batch (resized to the configured side when needed).
    ///
    /// # Shapes
    /// output: `(N, 3, S, S)`.
    pub fn pixels(&self, patches: &[&RgbImage], device: &Device) -> Result<Tensor> {
        let s = self.patch_size;
        let n = s * s;
        let mut data = vec![0f32; patches.len() * 3 * n];
        for (b, p) in patches.iter().enumerate() {
            let resized;
            let img = if p.shape() == (s, s) {
                *p
            } else {
                resized = resize_bicubic(p, s, s)?;
                &resized
            };
            for (i, px) in img.as_slice().iter().enumerate() {
                for c in 0..3 {
                    data[(b * 3 + c) * n + i] =
                        (f32::from(px[c]) / 255.0 - CLIP_MEAN[c]) / CLIP_STD[c];
                }
            }
        }
        Ok(Tensor::from_vec(data, (patches.len(), 3, s, s), device)?)
    }

    /// # Shapes
    /// pixels: `(N, 3, S, S)`; output: `(N, dim)`.
    pub fn forward(&self, pixels: &Tensor) -> Result<Tensor> {
        // (H, W, N, C) between the layers: see `GemmConv2d::forward_spatial_major`.
        let mut x = pixels.permute((2, 3, 0, 1))?.contiguous()?;
        for c in &self.convs {
            x = c.forward_spatial_major(&x)?.relu()?;
        }
        let (h, w, n, c) = x.dims4()?;
        let flat = x.permute((2, 0, 1, 3))?.reshape((n, h * w * c))?;
        Ok(self.head.forward(&flat)?)
    }
}

impl ImageEncoder for PatchCnn {
    fn dim(&self) -> usize {
        self.dim
    }

    fn encode_patches(&self, patches: &[&RgbImage]) -> Result<Tensor> {
        let device = self.head.weight().device().clone();
        if patches.is_empty() {
            return Ok(Tensor::zeros((0, self.dim), DType::F32, &device)?);
        }
        self.forward(&self.pixels(patches, &device)?)
    }
}

/// Both light encoders with their parameters, saved and loaded together.
pub struct LightEncoders {
    /// The sizes and vocabulary.
    pub config: LightConfig,
    /// Every parameter (`text.*`, `image.*`), for the optimiser and for saving.
    pub varmap: VarMap,
    /// The text encoder.
    pub text: LightTextEncoder,
    /// The patch encoder.
    pub image: PatchCnn,
}

/// File names inside a saved light-encoder folder.
pub const LIGHT_CONFIG_JSON: &str = "light_encoders.json";
/// Weights file inside a saved light-encoder folder.
pub const LIGHT_WEIGHTS: &str = "light_encoders.safetensors";

impl LightEncoders {
    /// Freshly initialised encoders (candle's unseeded initialisation).
    pub fn new(config: LightConfig, device: &Device) -> Result<Self> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, device);
        Self::build(config, varmap, vb)
    }

    /// Freshly initialised encoders, the same for the same `seed` (see
    /// [`ssr_core::train::seeded_var_builder`]).
    pub fn seeded(config: LightConfig, seed: u64, device: &Device) -> Result<Self> {
        let varmap = VarMap::new();
        let vb = ssr_core::train::seeded_var_builder(&varmap, seed, DType::F32, device);
        Self::build(config, varmap, vb)
    }

    fn build(config: LightConfig, varmap: VarMap, vb: VarBuilder) -> Result<Self> {
        let text = LightTextEncoder::new(&config, vb.pp("text"))?;
        let image = PatchCnn::new(&config, vb.pp("image"))?;
        Ok(Self {
            config,
            varmap,
            text,
            image,
        })
    }

    /// Writes `light_encoders.json` and `light_encoders.safetensors` into
    /// `dir`, each atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        ssr_core::train::save_varmap(&self.varmap, &dir.join(LIGHT_WEIGHTS))?;
        let json = serde_json::to_vec_pretty(&self.config).map_err(|source| Error::Json {
            path: dir.join(LIGHT_CONFIG_JSON),
            source,
        })?;
        write_atomic(&dir.join(LIGHT_CONFIG_JSON), &json)
    }

    /// Loads encoders saved by [`LightEncoders::save`].
    pub fn load(dir: &Path, device: &Device) -> Result<Self> {
        let config_path = dir.join(LIGHT_CONFIG_JSON);
        let weights = dir.join(LIGHT_WEIGHTS);
        for (path, what) in [
            (&config_path, "light encoder config"),
            (&weights, "light encoder weights"),
        ] {
            if !path.is_file() {
                return Err(Error::MissingAsset {
                    what: what.into(),
                    path: path.clone(),
                    hint: "save the encoders with `LightEncoders::save` (the trainers do) into that folder".into(),
                });
            }
        }
        let text = std::fs::read_to_string(&config_path).map_err(|e| Error::io(&config_path, e))?;
        let config: LightConfig = serde_json::from_str(&text).map_err(|source| Error::Json {
            path: config_path.clone(),
            source,
        })?;
        let mut enc = Self::new(config, device)?;
        enc.varmap.load(&weights).map_err(|e| Error::InvalidField {
            file: weights.clone(),
            field: "tensors".into(),
            reason: e.to_string(),
        })?;
        // Rebuild the modules so that they read the loaded values.
        let vb = VarBuilder::from_varmap(&enc.varmap, DType::F32, device);
        enc.text = LightTextEncoder::new(&enc.config, vb.pp("text"))?;
        enc.image = PatchCnn::new(&enc.config, vb.pp("image"))?;
        Ok(enc)
    }
}
