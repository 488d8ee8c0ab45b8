//! The object-token transformer.
//!
//! Everything trained here avoids candle's fused kernels that have no
//! backward (`LayerNorm`'s fused path, `softmax_last_dim`): layer norm is
//! `ops::layer_norm_slow`, softmax is `ops::softmax`.

use std::collections::BTreeMap;

use candle_core::{DType, Device, Module, Tensor, D};
use candle_nn::{ops, Dropout, Embedding, VarBuilder};
use ssr_core::{Error, Result, Role};
use ssr_nn::linear::{linear, Linear};
use ssr_nn::macs;

use crate::config::{LossKind, ReasonerConfig};

/// A value far below any score, used to mask padded positions.
const MASKED: f64 = -1e9;

/// One transformer encoder layer, PyTorch's `TransformerEncoderLayer`
/// with ReLU: post-norm (`norm_first = False`, the authors') or pre-norm.
#[derive(Debug, Clone)]
struct EncoderLayer {
    q: Linear,
    k: Linear,
    v: Linear,
    out: Linear,
    norm1: (Tensor, Tensor),
    ff1: Linear,
    ff2: Linear,
    norm2: (Tensor, Tensor),
    heads: usize,
    dropout: Dropout,
    norm_first: bool,
}

fn layer_norm_params(d: usize, vb: VarBuilder) -> Result<(Tensor, Tensor)> {
    Ok((
        vb.get_with_hints(d, "weight", candle_nn::Init::Const(1.0))?,
        vb.get_with_hints(d, "bias", candle_nn::Init::Const(0.0))?,
    ))
}

impl EncoderLayer {
    fn new(cfg: &ReasonerConfig, vb: VarBuilder) -> Result<Self> {
        let d = cfg.d_model();
        Ok(Self {
            q: linear(d, d, vb.pp("self_attn.q_proj"))?,
            k: linear(d, d, vb.pp("self_attn.k_proj"))?,
            v: linear(d, d, vb.pp("self_attn.v_proj"))?,
            out: linear(d, d, vb.pp("self_attn.out_proj"))?,
            norm1: layer_norm_params(d, vb.pp("norm1"))?,
            ff1: linear(d, cfg.ff_dim, vb.pp("linear1"))?,
            ff2: linear(cfg.ff_dim, d, vb.pp("linear2"))?,
            norm2: layer_norm_params(d, vb.pp("norm2"))?,
            heads: cfg.heads,
            dropout: Dropout::new(cfg.dropout),
            norm_first: cfg.norm_first,
        })
    }

    /// Self-attention (output projection and dropout included).
    fn attention(&self, x: &Tensor, key_bias: &Tensor, train: bool) -> Result<Tensor> {
        let (b, t, d) = x.dims3()?;
        let dh = d / self.heads;
        let split = |y: Tensor| -> candle_core::Result<Tensor> {
            y.reshape((b, t, self.heads, dh))?
                .transpose(1, 2)?
                .contiguous()
        };
        let q = split(self.q.forward(x)?)?;
        let k = split(self.k.forward(x)?)?;
        let v = split(self.v.forward(x)?)?;
        // Q K^T and the weights times V: each B x heads x T x T x dh.
        macs::add(2 * (b * self.heads * t * t * dh) as u64);
        let scores = (q.matmul(&k.transpose(2, 3)?.contiguous()?)? / (dh as f64).sqrt())?
            .broadcast_add(key_bias)?;
        let weights = self
            .dropout
            .forward(&ops::softmax(&scores, D::Minus1)?, train)?;
        let ctx = weights.matmul(&v)?.transpose(1, 2)?.reshape((b, t, d))?;
        Ok(self.dropout.forward(&self.out.forward(&ctx)?, train)?)
    }

    /// The feed-forward block (dropout included).
    fn feed_forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let h = self.dropout.forward(&self.ff1.forward(x)?.relu()?, train)?;
        Ok(self.dropout.forward(&self.ff2.forward(&h)?, train)?)
    }

    /// # Shapes
    /// x: `(B, T, D)`; key_bias: `(B, 1, 1, T)` (0 for real tokens, a large
    /// negative value for padding); output `(B, T, D)`.
    fn forward(&self, x: &Tensor, key_bias: &Tensor, train: bool) -> Result<Tensor> {
        let norm = |y: &Tensor, (w, b): &(Tensor, Tensor)| ops::layer_norm_slow(y, w, b, 1e-5);
        if self.norm_first {
            let x = (x + self.attention(&norm(x, &self.norm1)?, key_bias, train)?)?;
            Ok((&x + self.feed_forward(&norm(&x, &self.norm2)?, train)?)?)
        } else {
            let x = norm(&(x + self.attention(x, key_bias, train)?)?, &self.norm1)?;
            Ok(norm(&(&x + self.feed_forward(&x, train)?)?, &self.norm2)?)
        }
    }
}

/// Two linear layers with ReLU after each.
#[derive(Debug, Clone)]
struct Mlp2 {
    a: Linear,
    b: Linear,
}

impl Mlp2 {
    fn new(input: usize, hidden: usize, output: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            a: linear(input, hidden, vb.pp("0"))?,
            b: linear(hidden, output, vb.pp("1"))?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        Ok(self.b.forward(&self.a.forward(x)?.relu()?)?.relu()?)
    }
}

/// A role head: d -> h0 -> h1 -> 1, ReLU between (and optionally after).
#[derive(Debug, Clone)]
struct RoleHead {
    layers: [Linear; 3],
    final_relu: bool,
}

impl RoleHead {
    fn new(cfg: &ReasonerConfig, vb: VarBuilder) -> Result<Self> {
        let [h0, h1] = cfg.head_hidden;
        Ok(Self {
            layers: [
                linear(cfg.d_model(), h0, vb.pp("0"))?,
                linear(h0, h1, vb.pp("1"))?,
                linear(h1, 1, vb.pp("2"))?,
            ],
            final_relu: cfg.final_relu,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let h = self.layers[1]
            .forward(&self.layers[0].forward(x)?.relu()?)?
            .relu()?;
        let s = self.layers[2].forward(&h)?;
        Ok(if self.final_relu { s.relu()? } else { s })
    }
}

/// A batch of reasoner inputs, padded.
#[derive(Debug, Clone)]
pub struct ReasonerBatch {
    /// Word features, `(B, W, text_dim)`.
    pub words: Tensor,
    /// 1 for real words, `(B, W)`, f32.
    pub word_mask: Tensor,
    /// Object (patch) features, `(B, M, image_dim)`.
    pub objects: Tensor,
    /// Object centres as `(row / H, col / W)` of the heightmap, `(B, M, 2)`.
    pub positions: Tensor,
    /// 1 for real objects, `(B, M)`, f32.
    pub object_mask: Tensor,
    /// Each object's colour-match feature, `(B, M, COLOR_MATCH_DIM)`
    /// ([`crate::data::color_match_features`]); read by models whose
    /// `color_match_dim` is not 0.
    pub color_match: Tensor,
}

/// The semantic-spatial reasoner: word tokens and object tokens through a
/// transformer encoder; a head per role scores every object token.
#[derive(Debug, Clone)]
pub struct ReasonerModel {
    cfg: ReasonerConfig,
    word_mlp: Mlp2,
    object_mlp: Mlp2,
    /// Colour-match feature -> object feature, added to the object MLP's
    /// output (`None` when `color_match_dim` is 0).
    color_match: Option<Linear>,
    position: Linear,
    slots: Embedding,
    types: Embedding,
    layers: Vec<EncoderLayer>,
    /// The last layer norm of a pre-norm stack (PyTorch's encoder `norm`).
    final_norm: Option<(Tensor, Tensor)>,
    heads: Vec<(Role, RoleHead)>,
    /// How the colour-match features name the objects
    /// ([`crate::data::color_match_features`]).
    feature_naming: ssr_core::color_match::Naming,
}

impl ReasonerModel {
    /// Builds the model under `vb`.
    pub fn new(cfg: ReasonerConfig, vb: VarBuilder) -> Result<Self> {
        cfg.validate()?;
        let layers = (0..cfg.layers)
            .map(|i| EncoderLayer::new(&cfg, vb.pp(format!("encoder.layers.{i}"))))
            .collect::<Result<_>>()?;
        let heads = cfg
            .roles
            .iter()
            .map(|&r| {
                Ok((
                    r,
                    RoleHead::new(&cfg, vb.pp(format!("head_{}", role_name(r))))?,
                ))
            })
            .collect::<Result<_>>()?;
        Ok(Self {
            word_mlp: Mlp2::new(
                cfg.text_dim,
                cfg.mlp_hidden,
                cfg.feature_dim,
                vb.pp("word_mlp"),
            )?,
            object_mlp: Mlp2::new(
                cfg.image_dim,
                cfg.mlp_hidden,
                cfg.feature_dim,
                vb.pp("object_mlp"),
            )?,
            color_match: if cfg.color_match_dim > 0 {
                Some(linear(
                    cfg.color_match_dim,
                    cfg.feature_dim,
                    vb.pp("color_match"),
                )?)
            } else {
                None
            },
            position: linear(2, cfg.position_dim, vb.pp("position"))?,
            slots: candle_nn::embedding(
                cfg.max_words + cfg.max_objects,
                cfg.embed_dim,
                vb.pp("slot_embedding"),
            )?,
            types: candle_nn::embedding(2, cfg.embed_dim, vb.pp("type_embedding"))?,
            layers,
            final_norm: if cfg.norm_first {
                Some(layer_norm_params(cfg.d_model(), vb.pp("encoder.norm"))?)
            } else {
                None
            },
            heads,
            cfg,
            feature_naming: crate::data::FEATURE_NAMING,
        })
    }

    /// The sizes.
    pub fn config(&self) -> &ReasonerConfig {
        &self.cfg
    }

    /// How the colour-match features name the objects:
    /// [`crate::data::FEATURE_NAMING`] unless set.
    pub fn feature_naming(&self) -> &ssr_core::color_match::Naming {
        &self.feature_naming
    }

    /// Sets how the colour-match features name the objects. The model
    /// learned on [`crate::data::FEATURE_NAMING`]'s features; a cascade
    /// moves only the settings that decide which detections join a word's
    /// group ([`ssr_core::color_match::Naming::joined_gap`] and
    /// [`ssr_core::color_match::Naming::joined_lead`]), which on clean
    /// renders join none.
    pub fn set_feature_naming(&mut self, naming: ssr_core::color_match::Naming) {
        self.feature_naming = naming;
    }

    /// Raw scores per role (higher is more relevant); padded objects get
    /// arbitrary values: normalise with [`masked_softmax`].
    ///
    /// # Shapes
    /// each score tensor: `(B, M)`.
    pub fn forward(&self, batch: &ReasonerBatch, train: bool) -> Result<BTreeMap<Role, Tensor>> {
        let (b, w, dt) = batch.words.dims3()?;
        let (b2, m, di) = batch.objects.dims3()?;
        let cfg = &self.cfg;
        if b != b2 {
            return Err(Error::shape_mismatch("object batch", b, b2));
        }
        if dt != cfg.text_dim || di != cfg.image_dim {
            return Err(Error::shape_mismatch(
                "encoder features (text, image)",
                format!("({}, {})", cfg.text_dim, cfg.image_dim),
                format!("({dt}, {di})"),
            ));
        }
        if w > cfg.max_words || m > cfg.max_objects || m == 0 {
            return Err(Error::invalid_argument(
                "reasoner batch",
                format!(
                    "{w} words and {m} objects; the model takes up to {} words and 1 to {} objects",
                    cfg.max_words, cfg.max_objects
                ),
            ));
        }
        let device = batch.words.device();
        let slot = |start: usize, n: usize| -> Result<Tensor> {
            let ids = Tensor::arange(start as u32, (start + n) as u32, device)?;
            Ok(self
                .slots
                .forward(&ids)?
                .unsqueeze(0)?
                .broadcast_as((b, n, cfg.embed_dim))?)
        };
        let kind = |t: u32, n: usize| -> Result<Tensor> {
            let ids = Tensor::full(t, n, device)?;
            Ok(self
                .types
                .forward(&ids)?
                .unsqueeze(0)?
                .broadcast_as((b, n, cfg.embed_dim))?)
        };
        let words = Tensor::cat(
            &[
                self.word_mlp.forward(&batch.words)?,
                Tensor::zeros((b, w, cfg.position_dim), DType::F32, device)?,
                slot(0, w)?,
                kind(0, w)?,
            ],
            D::Minus1,
        )?;
        let mut object_features = self.object_mlp.forward(&batch.objects)?;
        if let Some(color_match) = &self.color_match {
            let (_, m2, k) = batch.color_match.dims3()?;
            if m2 != m || k != cfg.color_match_dim {
                return Err(Error::shape_mismatch(
                    "colour-match features",
                    format!("({b}, {m}, {})", cfg.color_match_dim),
                    format!("{:?}", batch.color_match.dims()),
                ));
            }
            object_features = (object_features + color_match.forward(&batch.color_match)?)?;
        }
        let objects = Tensor::cat(
            &[
                object_features,
                self.position.forward(&batch.positions)?.relu()?,
                slot(cfg.max_words, m)?,
                kind(1, m)?,
            ],
            D::Minus1,
        )?;
        let mut x = Tensor::cat(&[words, objects], 1)?;
        let mask = Tensor::cat(&[&batch.word_mask, &batch.object_mask], 1)?;
        let key_bias = ((mask.ones_like()? - &mask)? * MASKED)?.reshape((b, 1, 1, w + m))?;
        for layer in &self.layers {
            x = layer.forward(&x, &key_bias, train)?;
        }
        if let Some((w, b)) = &self.final_norm {
            x = ops::layer_norm_slow(&x, w, b, 1e-5)?;
        }
        let object_tokens = x.narrow(1, w, m)?;
        let mut out = BTreeMap::new();
        for (role, head) in &self.heads {
            out.insert(*role, head.forward(&object_tokens)?.squeeze(D::Minus1)?);
        }
        Ok(out)
    }

    /// The loss of `scores` against binary `labels` over the real objects.
    ///
    /// # Shapes
    /// scores, labels, mask: `(B, M)`; output: a scalar.
    pub fn loss(&self, scores: &Tensor, labels: &Tensor, mask: &Tensor) -> Result<Tensor> {
        loss(self.cfg.loss, self.cfg.label_scale, scores, labels, mask)
    }
}

/// `"place"` or `"pick"`.
pub fn role_name(role: Role) -> &'static str {
    match role {
        Role::Place => "place",
        Role::Pick => "pick",
    }
}

/// Softmax over the real objects (padded ones get probability 0).
///
/// # Shapes
/// scores, mask: `(B, M)`; output `(B, M)`.
pub fn masked_softmax(scores: &Tensor, mask: &Tensor) -> Result<Tensor> {
    let bias = ((mask.ones_like()? - mask)? * MASKED)?;
    Ok((ops::softmax(&(scores + bias)?, D::Minus1)? * mask)?)
}

/// The loss `kind` of `scores` against binary `labels` over the real objects;
/// `label_scale` multiplies the labels inside the target softmax of
/// [`LossKind::SoftmaxL1`] (1 is the paper's).
pub fn loss(
    kind: LossKind,
    label_scale: f32,
    scores: &Tensor,
    labels: &Tensor,
    mask: &Tensor,
) -> Result<Tensor> {
    let n = mask.sum_all()?;
    Ok(match kind {
        LossKind::SoftmaxL1 => {
            let target = masked_softmax(&(labels * f64::from(label_scale))?, mask)?;
            let diff = (masked_softmax(scores, mask)? - target)?.abs()?;
            (diff * mask)?.sum_all()?.broadcast_div(&n)?
        }
        LossKind::BinaryCrossEntropy => {
            // log(1 + e^s) - y s, written stably as relu(s) - y s + log(1 + e^-|s|).
            let pos = scores.relu()?;
            let soft = (scores.abs()?.neg()?.exp()? + 1.0)?.log()?;
            let per = ((pos - labels.mul(scores)?)? + soft)?;
            (per * mask)?.sum_all()?.broadcast_div(&n)?
        }
        LossKind::SoftmaxCrossEntropy => {
            let bias = ((mask.ones_like()? - mask)? * MASKED)?;
            let log_p = ops::log_softmax(&(scores + bias)?, D::Minus1)?;
            let target = (labels * mask)?;
            let count = target.sum_keepdim(D::Minus1)?.clamp(1.0, f64::MAX)?;
            let target = target.broadcast_div(&count)?;
            let examples = scores.dim(0)?.max(1) as f64;
            ((target * log_p)?.sum_all()?.neg()? / examples)?
        }
    })
}

/// A batch of `b` examples with `w` words and `m` objects, all zero (for
/// shape checks and benchmarks).
pub fn zeros_batch(
    cfg: &ReasonerConfig,
    b: usize,
    w: usize,
    m: usize,
    device: &Device,
) -> Result<ReasonerBatch> {
    Ok(ReasonerBatch {
        words: Tensor::zeros((b, w, cfg.text_dim), DType::F32, device)?,
        word_mask: Tensor::ones((b, w), DType::F32, device)?,
        objects: Tensor::zeros((b, m, cfg.image_dim), DType::F32, device)?,
        positions: Tensor::zeros((b, m, 2), DType::F32, device)?,
        object_mask: Tensor::ones((b, m), DType::F32, device)?,
        color_match: Tensor::zeros((b, m, cfg.color_match_dim.max(1)), DType::F32, device)?,
    })
}
