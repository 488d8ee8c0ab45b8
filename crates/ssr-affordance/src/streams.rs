//! The two streams: the spatial (transporter ResNet) and the semantic
//! (image encoder + LingUNet decoder with lateral connections).

use std::sync::Arc;

use candle_core::Tensor;
use candle_nn::{Linear, Module, VarBuilder};
use ssr_core::{Error, Result};
use ssr_nn::relu;

use crate::blocks::{avg_pool2, cat_channels, upsample2, Conv, FuseConv, ResBlock, Stage};
use crate::clip_backbone::{resize_spatial_major, ClipBackbone};
use crate::config::{SemanticConfig, SpatialConfig};

/// CLIPort's ResNet45_10s shape (see [`SpatialConfig`]): returns its
/// output and the lateral features.
#[derive(Debug, Clone)]
pub struct SpatialStream {
    stem: Conv,
    encoder: Vec<Stage>,
    decoder: Vec<Stage>,
    head: [ResBlock; 2],
    output_level: i32,
}

impl SpatialStream {
    /// `in_channels -> out_channels`, under `vb`.
    pub fn new(
        cfg: &SpatialConfig,
        in_channels: usize,
        out_channels: usize,
        vb: VarBuilder,
    ) -> Result<Self> {
        let stem = Conv::new(in_channels, cfg.stem, 3, 1, true, vb.pp("stem"))?;
        let mut prev = cfg.stem;
        let mut encoder = Vec::new();
        for (i, &w) in cfg.encoder.iter().enumerate() {
            let stride = if i == 0 { 1 } else { 2 };
            encoder.push(Stage::new(prev, w, stride, vb.pp(format!("encoder.{i}")))?);
            prev = w;
        }
        let mut decoder = Vec::new();
        for (i, &w) in cfg.decoder.iter().enumerate() {
            decoder.push(Stage::new(prev, w, 1, vb.pp(format!("decoder.{i}")))?);
            prev = w;
        }
        let (h, o) = (cfg.head, out_channels);
        let head = [
            ResBlock::new(prev, [h, h, o], 1, false, vb.pp("head.0"))?,
            ResBlock::new(o, [h, h, o], 1, false, vb.pp("head.1"))?,
        ];
        Ok(Self {
            stem,
            encoder,
            decoder,
            head,
            output_level: cfg.output_level(),
        })
    }

    /// # Shapes
    /// x: `(H, W, N, in)`, sides multiples of the config's granularity;
    /// output `(H, W, N, out)` and the laterals, coarsest first.
    pub fn forward(&self, x: &Tensor) -> Result<(Tensor, Vec<Tensor>)> {
        let mut x = self.stem.forward_relu(x)?;
        for s in &self.encoder {
            x = s.forward(&x)?;
        }
        let mut laterals = Vec::with_capacity(self.decoder.len() + 1);
        for s in &self.decoder {
            laterals.push(x.clone());
            x = upsample2(&s.forward(&x)?)?;
        }
        laterals.push(x.clone());
        let mut x = self.head[1].forward(&self.head[0].forward(&x)?)?;
        for _ in 0..self.output_level {
            x = avg_pool2(&x)?;
        }
        Ok((x, laterals))
    }
}

/// A 3 x 3 convolution with bias and ReLU, twice (CLIPort's `DoubleConv`
/// without its batch norms).
#[derive(Debug, Clone)]
struct DoubleConv(Conv, Conv);

impl DoubleConv {
    fn new(cin: usize, mid: usize, cout: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self(
            Conv::new(cin, mid, 3, 1, true, vb.pp("0"))?,
            Conv::new(mid, cout, 3, 1, true, vb.pp("1"))?,
        ))
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.1.forward_relu(&self.0.forward_relu(x)?)
    }
}

/// One language-and-skip upsampling of the LingUNet decoder.
#[derive(Debug, Clone)]
struct UpStage {
    language: Linear,
    conv: DoubleConv,
    lateral: FuseConv,
}

/// One residual upsampling of the decoder's tail.
#[derive(Debug, Clone)]
struct TailStage {
    language: Option<Linear>,
    stage: Stage,
    lateral: FuseConv,
}

/// Where the semantic stream's image features come from.
#[derive(Debug, Clone)]
enum ImageFeatures {
    /// A stem and bottleneck stages, learned (gradients stop at their
    /// outputs when the config freezes them).
    Conv {
        stem: Conv,
        stages: Vec<Vec<ResBlock>>,
    },
    /// Frozen CLIP's patch grid, projected per stage by a learned 1 x 1
    /// convolution (a linear map of the channels) and resized to the
    /// stage's resolution.
    Clip {
        backbone: Arc<ClipBackbone>,
        project: Vec<Linear>,
    },
}

impl ImageFeatures {
    /// The feature of each encoder stage, finest first.
    fn forward(&self, rgb: &Tensor, frozen: bool) -> Result<Vec<Tensor>> {
        match self {
            Self::Conv { stem, stages } => {
                let mut x = avg_pool2(&stem.forward_relu(rgb)?)?;
                let mut features = Vec::with_capacity(stages.len());
                for blocks in stages {
                    for b in blocks {
                        x = b.forward(&x)?;
                    }
                    features.push(if frozen { x.detach() } else { x.clone() });
                }
                Ok(features)
            }
            Self::Clip { backbone, project } => {
                let (h, w, _, _) = rgb.dims4()?;
                let grid = backbone.grid(rgb)?; // (G, G, N, D), no gradient
                let (g1, g2, n, d) = grid.dims4()?;
                let flat = grid.reshape((g1 * g2 * n, d))?;
                project
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let shift = i + 2; // stage i sits at 1 / 2^(i + 2)
                        let c = p.weight().dim(0)?;
                        let x = p.forward(&flat)?.reshape((g1, g2, n, c))?;
                        relu(&resize_spatial_major(&x, h >> shift, w >> shift)?)
                    })
                    .collect()
            }
        }
    }
}

/// The semantic stream (see [`SemanticConfig`]).
#[derive(Debug, Clone)]
pub struct SemanticStream {
    image: ImageFeatures,
    frozen: bool,
    bottleneck: Conv,
    up: Vec<UpStage>,
    tail: Vec<TailStage>,
    out: Conv,
    output_level: i32,
}

impl SemanticStream {
    /// RGB in, `out_channels` out; `lateral_channels` are the spatial
    /// stream's, coarsest first; `sentence_dim` the sentence feature's
    /// width; with `clip`, the image features are its patch grid's
    /// (`clip.{i}` projections) instead of a convolutional encoder's.
    pub fn new(
        cfg: &SemanticConfig,
        lateral_channels: &[usize],
        sentence_dim: usize,
        out_channels: usize,
        clip: Option<&Arc<ClipBackbone>>,
        vb: VarBuilder,
    ) -> Result<Self> {
        if lateral_channels.len() != cfg.up.len() + cfg.tail.len() {
            return Err(Error::shape_mismatch(
                "lateral features of the spatial stream",
                cfg.up.len() + cfg.tail.len(),
                lateral_channels.len(),
            ));
        }
        let skips: Vec<usize> = cfg.encoder.iter().map(|st| st.channels).collect();
        let image = match clip {
            Some(backbone) => ImageFeatures::Clip {
                project: skips
                    .iter()
                    .enumerate()
                    .map(|(i, &c)| {
                        candle_nn::linear(backbone.grid_dim(), c, vb.pp(format!("clip.{i}")))
                    })
                    .collect::<candle_core::Result<_>>()?,
                backbone: Arc::clone(backbone),
            },
            None => {
                let stem = Conv::new(3, cfg.stem, 3, 2, false, vb.pp("stem"))?;
                let mut prev = cfg.stem;
                let mut stages = Vec::new();
                for (i, st) in cfg.encoder.iter().enumerate() {
                    let vbs = vb.pp(format!("encoder.{i}"));
                    let stride = if i == 0 { 1 } else { 2 };
                    let narrow = (st.channels / 4).max(1);
                    let mut blocks = vec![ResBlock::new(
                        prev,
                        [narrow, narrow, st.channels],
                        stride,
                        true,
                        vbs.pp("0"),
                    )?];
                    for b in 1..st.blocks.max(1) {
                        blocks.push(ResBlock::new(
                            st.channels,
                            [narrow, narrow, st.channels],
                            1,
                            true,
                            vbs.pp(b.to_string()),
                        )?);
                    }
                    stages.push(blocks);
                    prev = st.channels;
                }
                ImageFeatures::Conv { stem, stages }
            }
        };
        let prev = *skips
            .last()
            .ok_or_else(|| Error::invalid_argument("semantic encoder", "has no stage"))?;
        let bottleneck = Conv::new(prev, cfg.bottleneck, 3, 1, false, vb.pp("bottleneck"))?;
        let mut prev = cfg.bottleneck;
        let mut up = Vec::new();
        let mut lat = lateral_channels.iter();
        let missing = || Error::invalid_argument("lateral features", "too few for the decoder");
        for (k, &w) in cfg.up.iter().enumerate() {
            let vbk = vb.pp(format!("up.{k}"));
            let skip = skips[skips.len() - 2 - k];
            let cin = skip + prev;
            up.push(UpStage {
                language: candle_nn::linear(sentence_dim, prev, vbk.pp("language"))?,
                conv: DoubleConv::new(cin, cin / 2, w, vbk.pp("conv"))?,
                lateral: FuseConv::new(w, *lat.next().ok_or_else(missing)?, w, vbk.pp("lateral"))?,
            });
            prev = w;
        }
        let mut tail = Vec::new();
        for (k, &w) in cfg.tail.iter().enumerate() {
            let vbk = vb.pp(format!("tail.{k}"));
            let language = if k < cfg.tail_language {
                Some(candle_nn::linear(sentence_dim, prev, vbk.pp("language"))?)
            } else {
                None
            };
            tail.push(TailStage {
                language,
                stage: Stage::new(prev, w, 1, vbk.pp("stage"))?,
                lateral: FuseConv::new(w, *lat.next().ok_or_else(missing)?, w, vbk.pp("lateral"))?,
            });
            prev = w;
        }
        let out = Conv::new(prev, out_channels, 1, 1, true, vb.pp("out"))?;
        let output_level = cfg.lateral_levels().last().copied().unwrap_or(0);
        Ok(Self {
            image,
            frozen: cfg.frozen_encoder,
            bottleneck,
            up,
            tail,
            out,
            output_level,
        })
    }

    /// # Shapes
    /// rgb: `(H, W, N, 3)`, sides multiples of the config's granularity;
    /// laterals as [`SpatialStream::forward`] returns them; sentence
    /// `(N, sentence_dim)`; output `(H, W, N, out)`.
    pub fn forward(&self, rgb: &Tensor, laterals: &[Tensor], sentence: &Tensor) -> Result<Tensor> {
        let features = self.image.forward(rgb, self.frozen)?;
        let mut x =
            relu(
                &self.bottleneck.forward(features.last().ok_or_else(|| {
                    Error::invalid_argument("semantic encoder", "has no stage")
                })?)?,
            )?;
        let mut lat = laterals.iter();
        let missing = || Error::invalid_argument("lateral features", "too few for the decoder");
        let n_feat = features.len();
        for (k, st) in self.up.iter().enumerate() {
            x = language_product(&x, &st.language, sentence)?;
            let skip = &features[n_feat - 2 - k];
            x = st.conv.forward(&cat_channels(&[skip, &upsample2(&x)?])?)?;
            x = st.lateral.forward(&x, lat.next().ok_or_else(missing)?)?;
        }
        for st in &self.tail {
            if let Some(language) = &st.language {
                x = language_product(&x, language, sentence)?;
            }
            x = upsample2(&st.stage.forward(&x)?)?;
            x = st.lateral.forward(&x, lat.next().ok_or_else(missing)?)?;
        }
        let mut x = self.out.forward(&x)?;
        for _ in 0..self.output_level {
            x = avg_pool2(&x)?;
        }
        Ok(x)
    }
}

/// LingUNet's language fusion: the map times the projected sentence
/// feature, per sample and channel.
fn language_product(x: &Tensor, language: &Linear, sentence: &Tensor) -> Result<Tensor> {
    let l = language.forward(sentence)?; // (N, C)
    Ok(x.broadcast_mul(&l.unsqueeze(0)?.unsqueeze(0)?)?)
}

/// Spatial-major `(H, W, N, C)` to `(N, C, H, W)`.
pub fn to_nchw(x: &Tensor) -> Result<Tensor> {
    Ok(x.permute((2, 3, 0, 1))?.contiguous()?)
}
