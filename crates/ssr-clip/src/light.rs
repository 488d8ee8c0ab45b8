//! The light encoder pair: a word-level tokenizer with learned embeddings,
//! and a small CNN for 50 x 50 patches. Both train from scratch with the
//! models that read them (no download, no pretrained weights), and are
//! saved and loaded with their config.

use std::path::Path;

use candle_core::{DType, Device, Module, Tensor, D};
use candle_nn::{Conv2dConfig, Embedding, VarBuilder, VarMap};
use serde::{Deserialize, Serialize};
use ssr_core::color_lexicon;
use ssr_core::io::write_atomic;
use ssr_core::{Error, ImageEncoder, Result, RgbImage, TextEncoder, TextFeatures};
use ssr_nn::conv::GemmConv2d;
use ssr_nn::linear::{linear, Linear};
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
    /// Embed colour words as a learned linear function of their CIELAB
    /// coordinates in the [colour lexicon](ssr_core::color_lexicon), with
    /// no parameter of their own: a colour word never seen in training
    /// lands where its colour lies among those that were. Every lexicon
    /// name is then a colour token, and colour words in `vocabulary` are
    /// ignored. Off for configs saved before the lexicon existed (their
    /// weights hold a row per colour word).
    #[serde(default)]
    pub color_lexicon: bool,
}

impl LightConfig {
    /// The words of the task's instructions (template, paraphrases, every
    /// palette colour, every direction) and of the relations family's
    /// canonical wordings (`stack`, `to`, `behind`, `nearest`, `farthest`,
    /// `from`): the CPU preset, width 64.
    pub fn task() -> Self {
        let words = [
            "pick", "put", "place", "the", "a", "block", "blocks", "bowl", "bowls", "in", "into",
            "on", "middle", "of", "and", "between", "left", "right", "front", "back", "blue",
            "red", "green", "orange", "yellow", "purple", "pink", "cyan", "brown", "white", "gray",
            "stack", "to", "behind", "nearest", "farthest", "from",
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
            color_lexicon: true,
        }
    }

    /// The words that get a learned row of their own: `vocabulary`, less
    /// the lexicon's colour names when [`LightConfig::color_lexicon`] is on.
    pub fn word_vocabulary(&self) -> Vec<String> {
        self.vocabulary
            .iter()
            .filter(|w| !(self.color_lexicon && color_lexicon::is_color(&w.to_lowercase())))
            .cloned()
            .collect()
    }

    /// `"lexicon"` when colour words come from the colour lexicon,
    /// `"light"` when each has a learned row: how reports name the two.
    pub fn family(&self) -> &'static str {
        if self.color_lexicon {
            "lexicon"
        } else {
            "light"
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
        Ok(self.encoding(text)?.get_ids().to_vec())
    }

    /// The id of each of `text`'s words, with the word itself (lower case).
    pub fn encode_words(&self, text: &str) -> Result<Vec<(u32, String)>> {
        let enc = self.encoding(text)?;
        Ok(enc
            .get_ids()
            .iter()
            .zip(enc.get_offsets())
            .map(|(&id, &(start, end))| {
                let word = text.get(start..end).unwrap_or_default().to_lowercase();
                (id, word)
            })
            .collect())
    }

    /// The id of `word` (lower case) if it is in the vocabulary.
    pub fn id(&self, word: &str) -> Option<u32> {
        self.tokenizer.token_to_id(word)
    }

    fn encoding(&self, text: &str) -> Result<tokenizers::Encoding> {
        self.tokenizer
            .encode(text, false)
            .map_err(|e| Error::invalid_argument("text", format!("cannot tokenize `{text}`: {e}")))
    }
}

/// One token of the light text encoder's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightToken {
    /// A word with a learned row (or [`UNK_ID`]).
    Word(u32),
    /// A colour word of the lexicon: its CIELAB coordinates scaled to about
    /// [-1, 1] (`L / 100`, `a / 128`, `b / 128`).
    Color([f32; 3]),
}

impl LightToken {
    /// The token of a lexicon colour name, if `word` is one.
    pub fn color(word: &str) -> Option<Self> {
        color_lexicon::lab(word).map(|[l, a, b]| Self::Color([l / 100.0, a / 128.0, b / 128.0]))
    }
}

/// Learned word and position embeddings; the pooled feature is the mean
/// over the text's tokens. With [`LightConfig::color_lexicon`], a colour
/// word's embedding is a linear function of its lexicon colour instead of a
/// row of its own.
#[derive(Debug, Clone)]
pub struct LightTextEncoder {
    tokenizer: WordTokenizer,
    words: Embedding,
    /// CIELAB (scaled) -> embedding, shared by every colour word.
    colors: Option<Linear>,
    positions: Embedding,
    max_tokens: usize,
    dim: usize,
}

impl LightTextEncoder {
    /// Builds the encoder under `vb` (`words`, `positions`, and `colors`
    /// with the colour lexicon).
    pub fn new(cfg: &LightConfig, vb: VarBuilder) -> Result<Self> {
        let tokenizer = WordTokenizer::new(&cfg.word_vocabulary())?;
        let words = candle_nn::embedding(tokenizer.vocab_size(), cfg.dim, vb.pp("words"))?;
        let colors = cfg
            .color_lexicon
            .then(|| linear(3, cfg.dim, vb.pp("colors")))
            .transpose()?;
        let positions = candle_nn::embedding(cfg.max_tokens, cfg.dim, vb.pp("positions"))?;
        Ok(Self {
            tokenizer,
            words,
            colors,
            positions,
            max_tokens: cfg.max_tokens,
            dim: cfg.dim,
        })
    }

    /// The tokenizer of the words with learned rows.
    pub fn tokenizer(&self) -> &WordTokenizer {
        &self.tokenizer
    }

    /// `text` as the encoder reads it (at most `max_tokens` tokens).
    pub fn tokens(&self, text: &str) -> Result<Vec<LightToken>> {
        let words = self.tokenizer.encode_words(text)?;
        Ok(words
            .into_iter()
            .take(self.max_tokens)
            .map(|(id, word)| match self.colors {
                Some(_) => LightToken::color(&word).unwrap_or(LightToken::Word(id)),
                None => LightToken::Word(id),
            })
            .collect())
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
        let rows: Vec<Vec<LightToken>> = texts
            .iter()
            .map(|t| self.tokens(t))
            .collect::<Result<_>>()?;
        let len = rows.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let n = texts.len() * len;
        let mut ids = Vec::with_capacity(n);
        let mut mask = Vec::with_capacity(n);
        let mut labs = Vec::with_capacity(3 * n);
        let mut is_color = Vec::with_capacity(n);
        for r in &rows {
            for i in 0..len {
                let token = r.get(i).copied();
                mask.push(f32::from(u8::from(token.is_some())));
                match token {
                    Some(LightToken::Word(id)) => {
                        ids.push(id);
                        labs.extend([0.0; 3]);
                        is_color.push(0f32);
                    }
                    Some(LightToken::Color(lab)) => {
                        ids.push(PAD_ID);
                        labs.extend(lab);
                        is_color.push(1.0);
                    }
                    None => {
                        ids.push(PAD_ID);
                        labs.extend([0.0; 3]);
                        is_color.push(0.0);
                    }
                }
            }
        }
        let ids = Tensor::from_vec(ids, (texts.len(), len), device)?;
        let mut words = self.words.forward(&ids)?;
        if let Some(colors) = &self.colors {
            // A colour position reads the colour map, every other its row.
            let is_color = Tensor::from_vec(is_color, (texts.len(), len, 1), device)?;
            let labs = Tensor::from_vec(labs, (texts.len(), len, 3), device)?;
            let colored = colors.forward(&labs)?;
            words =
                (words.broadcast_mul(&(1.0 - &is_color)?)? + colored.broadcast_mul(&is_color)?)?;
        }
        let positions = Tensor::arange(0u32, len as u32, device)?;
        let tokens = words.broadcast_add(&self.positions.forward(&positions)?)?;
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
        let head = linear(c_in * side * side, cfg.dim, vb.pp("head"))?;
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
            x = ssr_nn::relu(&c.forward_spatial_major(&x)?)?;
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
    /// [`ssr_nn::train::seeded_var_builder`]).
    pub fn seeded(config: LightConfig, seed: u64, device: &Device) -> Result<Self> {
        let varmap = VarMap::new();
        let vb = ssr_nn::train::seeded_var_builder(&varmap, seed, DType::F32, device);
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
        ssr_nn::train::save_varmap(&self.varmap, &dir.join(LIGHT_WEIGHTS))?;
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
