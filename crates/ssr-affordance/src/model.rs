//! The affordance network: pick attention and place transport, each a
//! spatial and a semantic stream, and the sentence encoder they share.

use std::sync::Arc;

use candle_core::{Device, Tensor};
use candle_nn::{Linear, Module, VarBuilder};
use ssr_clip::LightTextEncoder;
use ssr_core::tensor::TextEncoder;
use ssr_core::{Error, Heightmap, Pixel, Result, RgbImage};

use crate::blocks::{cat_channels, Conv};
use crate::clip_backbone::ClipBackbone;
use crate::config::AffordanceConfig;
use crate::input::{round_up, stack, Planes, StreamInput};
use crate::streams::{to_nchw, SemanticStream, SpatialStream};
use ssr_nn::correlation::correlate;
use ssr_nn::relu;

/// The sentence feature. With the light word encoder: its token features
/// (word + position embeddings) of the whole padded instruction, flattened
/// and projected; flattening keeps which colour word sits where (a mean
/// over tokens would not tell the block to pick from the referenced ones).
/// With CLIP: CLIP's pooled text feature, projected.
#[derive(Debug, Clone)]
pub struct SentenceEncoder {
    text: SentenceText,
    project: Linear,
}

#[derive(Debug, Clone)]
enum SentenceText {
    Light {
        words: Box<LightTextEncoder>,
        max_tokens: usize,
    },
    Clip(Arc<ClipBackbone>),
}

impl SentenceEncoder {
    /// Under `vb` (`words.*` and `project.*`; with `clip`, `clip.*` only).
    pub fn new(
        config: &AffordanceConfig,
        clip: Option<&Arc<ClipBackbone>>,
        vb: VarBuilder,
    ) -> Result<Self> {
        if let Some(backbone) = clip {
            return Ok(Self {
                text: SentenceText::Clip(Arc::clone(backbone)),
                project: candle_nn::linear(
                    backbone.sentence_dim(),
                    config.sentence_dim,
                    vb.pp("clip"),
                )?,
            });
        }
        let t = &config.text;
        Ok(Self {
            text: SentenceText::Light {
                words: Box::new(LightTextEncoder::new(t, vb.pp("words"))?),
                max_tokens: t.max_tokens,
            },
            project: candle_nn::linear(
                t.max_tokens * t.dim,
                config.sentence_dim,
                vb.pp("project"),
            )?,
        })
    }

    /// # Shapes
    /// output: `(texts.len(), sentence_dim)`.
    pub fn encode(&self, texts: &[&str]) -> Result<Tensor> {
        let flat = match &self.text {
            SentenceText::Clip(backbone) => backbone.sentences(texts)?,
            SentenceText::Light { words, max_tokens } => {
                let f = words.encode(texts)?;
                let (b, l, d) = f.tokens.dims3()?;
                // Padding positions carry the position embedding: zero them.
                let mask = f.mask.to_dtype(f.tokens.dtype())?.unsqueeze(2)?;
                let tokens = f.tokens.broadcast_mul(&mask)?;
                let tokens = if l < *max_tokens {
                    tokens.pad_with_zeros(1, 0, max_tokens - l)?
                } else {
                    tokens
                };
                tokens.reshape((b, max_tokens * d))?
            }
        };
        Ok(self.project.forward(&flat)?)
    }
}

/// A spatial and a semantic stream over the same input.
#[derive(Debug, Clone)]
struct TwoStreams {
    spatial: SpatialStream,
    semantic: SemanticStream,
    /// CLIPort's place fusion (concatenate, ReLU, 1 x 1 convolution); the
    /// pick fusion is a sum.
    fuse: Option<Conv>,
}

impl TwoStreams {
    fn new(
        config: &AffordanceConfig,
        out: usize,
        conv_fusion: bool,
        clip: Option<&Arc<ClipBackbone>>,
        vb: VarBuilder,
    ) -> Result<Self> {
        let spatial = SpatialStream::new(
            &config.spatial,
            config.spatial_channels(),
            out,
            vb.pp("spatial"),
        )?;
        let semantic = SemanticStream::new(
            &config.semantic,
            &config.spatial.lateral_channels(),
            config.sentence_dim,
            out,
            clip,
            vb.pp("semantic"),
        )?;
        let fuse = if conv_fusion {
            Some(Conv::new(2 * out, out, 1, 1, false, vb.pp("fuse"))?)
        } else {
            None
        };
        Ok(Self {
            spatial,
            semantic,
            fuse,
        })
    }

    /// # Shapes
    /// spatial_in `(H, W, N, Cs)`, rgb `(H, W, N, 3)`, sentence `(N, S)`;
    /// output `(H, W, N, out)`.
    fn forward(&self, spatial_in: &Tensor, rgb: &Tensor, sentence: &Tensor) -> Result<Tensor> {
        let (x1, laterals) = self.spatial.forward(spatial_in)?;
        let x2 = self.semantic.forward(rgb, &laterals, sentence)?;
        match &self.fuse {
            Some(conv) => conv.forward(&relu(&cat_channels(&[&x1, &x2])?)?),
            None => Ok((x1 + x2)?),
        }
    }
}

/// Pick attention and place transport (see [`AffordanceConfig`]).
#[derive(Debug, Clone)]
pub struct AffordanceNet {
    config: AffordanceConfig,
    sentence: SentenceEncoder,
    pick: TwoStreams,
    key: TwoStreams,
    query: TwoStreams,
    device: Device,
}

impl AffordanceNet {
    /// Builds the network under `vb` (`sentence.*`, `pick.*`, `key.*`,
    /// `query.*`). A network that reads CLIP ([`AffordanceConfig::clip`])
    /// needs [`AffordanceNet::with_clip`].
    pub fn new(config: AffordanceConfig, vb: VarBuilder) -> Result<Self> {
        Self::with_clip(config, vb, None)
    }

    /// Builds the network under `vb`, reading the frozen `clip` when the
    /// config says so ([`AffordanceConfig::clip`]; load it with
    /// [`crate::clip_backbone::backbone_for`]).
    ///
    /// # Errors
    /// CLIP given to a network without it, or missing for one with it, or
    /// of other sizes than the config's.
    pub fn with_clip(
        config: AffordanceConfig,
        vb: VarBuilder,
        clip: Option<Arc<ClipBackbone>>,
    ) -> Result<Self> {
        config.validate()?;
        match (&config.clip, &clip) {
            (Some(_), None) => {
                return Err(Error::invalid_argument(
                    "CLIP weights",
                    "this affordance network reads frozen CLIP features (its config has \
                     `clip`): build it with AffordanceNet::with_clip, or give `--clip-dir DIR`",
                ))
            }
            (None, Some(_)) => {
                return Err(Error::invalid_argument(
                    "CLIP weights",
                    "this affordance network has no `clip` in its config and reads no CLIP",
                ))
            }
            (Some(spec), Some(backbone)) if spec != backbone.spec() => {
                return Err(Error::shape_mismatch(
                    "CLIP sizes of the affordance network",
                    format!("{spec:?}"),
                    format!("{:?}", backbone.spec()),
                ))
            }
            _ => {}
        }
        let c = config.transport_channels;
        let clip = clip.as_ref();
        Ok(Self {
            sentence: SentenceEncoder::new(&config, clip, vb.pp("sentence"))?,
            pick: TwoStreams::new(&config, 1, false, clip, vb.pp("pick"))?,
            key: TwoStreams::new(&config, c, true, clip, vb.pp("key"))?,
            query: TwoStreams::new(&config, c, true, clip, vb.pp("query"))?,
            device: vb.device().clone(),
            config,
        })
    }

    /// The sizes.
    pub fn config(&self) -> &AffordanceConfig {
        &self.config
    }

    /// The device the parameters live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The input planes of one observation, checking that the attention
    /// map is given exactly when the network reads one.
    pub fn planes(&self, heightmap: &Heightmap, attention: Option<&RgbImage>) -> Result<Planes> {
        match (self.config.attention_input, attention.is_some()) {
            (true, false) => Err(Error::invalid_argument(
                "attention map",
                "this network was built to read an attention map (attention_input) but none was given",
            )),
            (false, true) => Err(Error::invalid_argument(
                "attention map",
                "this network was built without an attention-map input (attention_input = false)",
            )),
            _ => Planes::from_heightmap(heightmap, attention, self.config.downsample),
        }
    }

    /// Sentence features of a batch of instructions, `(N, sentence_dim)`.
    ///
    /// Each instruction is read in its canonical wording
    /// ([`ssr_core::instruction::model_text`]), in training and at decision
    /// time alike, so that articles, verbs, the references' order, case and
    /// punctuation do not move the feature. A network with an attention
    /// input reads it without the anchor clauses
    /// ([`ssr_core::request::without_anchors`]): the map already lights the
    /// references, and `the red block nearest the blue bowl` to pick then
    /// reads as a reference's anchored phrase does.
    pub fn sentences(&self, instructions: &[&str]) -> Result<Tensor> {
        let texts: Vec<String> = instructions
            .iter()
            .map(|t| {
                let text = ssr_core::instruction::model_text(t);
                if self.config.attention_input {
                    ssr_core::request::without_anchors(&text)
                } else {
                    text
                }
            })
            .collect();
        let texts: Vec<&str> = texts.iter().map(String::as_str).collect();
        self.sentence.encode(&texts)
    }

    fn same_size(inputs: &[&Planes]) -> Result<(usize, usize)> {
        let first = inputs
            .first()
            .ok_or_else(|| Error::invalid_argument("network inputs", "the batch is empty"))?;
        for p in inputs {
            if (p.rows, p.cols) != (first.rows, first.cols) {
                return Err(Error::shape_mismatch(
                    "input planes of one batch",
                    format!("{} x {}", first.rows, first.cols),
                    format!("{} x {}", p.rows, p.cols),
                ));
            }
        }
        Ok((first.rows, first.cols))
    }

    fn spatial_input(&self) -> StreamInput {
        StreamInput::Spatial {
            attention: self.config.attention_input,
        }
    }

    /// Pick logits over the network's cells.
    ///
    /// # Shapes
    /// sentence `(N, S)`; output `(N, rows * cols)`, row-major.
    pub fn pick_logits(&self, inputs: &[&Planes], sentence: &Tensor) -> Result<Tensor> {
        let (rows, cols) = Self::same_size(inputs)?;
        let g = self.config.granularity();
        let (h, w) = (round_up(rows, g), round_up(cols, g));
        let (top, left) = ((h - rows) / 2, (w - cols) / 2);
        let dev = &self.device;
        let x = stack(inputs, h, w, top, left, self.spatial_input(), dev)?;
        let rgb = stack(inputs, h, w, top, left, StreamInput::Semantic, dev)?;
        let out = self.pick.forward(&x, &rgb, sentence)?; // (h, w, N, 1)
        let out = out.narrow(0, top, rows)?.narrow(1, left, cols)?;
        Ok(out
            .squeeze(3)?
            .permute((2, 0, 1))?
            .reshape((inputs.len(), rows * cols))?)
    }

    /// Place logits over rotations and cells, given each sample's pick cell
    /// (in network cells).
    ///
    /// # Shapes
    /// sentence `(N, S)`; output `(N, rotations * rows * cols)`,
    /// rotation-major (CLIPort's flattening).
    pub fn place_logits(
        &self,
        inputs: &[&Planes],
        picks: &[Pixel],
        sentence: &Tensor,
    ) -> Result<Tensor> {
        let (rows, cols) = Self::same_size(inputs)?;
        if picks.len() != inputs.len() {
            return Err(Error::shape_mismatch(
                "pick cells (one per sample)",
                inputs.len(),
                picks.len(),
            ));
        }
        if let Some(p) = picks.iter().find(|p| p.row >= rows || p.col >= cols) {
            return Err(Error::invalid_argument(
                "pick cell",
                format!("{p:?} is outside the {rows} x {cols} network grid"),
            ));
        }
        let (n, r) = (inputs.len(), self.config.rotations);
        let side = self.config.crop_side();
        let g = self.config.granularity();
        let (hk, wk) = (round_up(rows + side, g), round_up(cols + side, g));
        let dev = &self.device;
        let half = side / 2;
        let x = stack(inputs, hk, wk, half, half, self.spatial_input(), dev)?;
        let rgb = stack(inputs, hk, wk, half, half, StreamInput::Semantic, dev)?;
        let key = to_nchw(&self.key.forward(&x, &rgb, sentence)?)?; // (N, C, hk, wk)

        let crops: Vec<Planes> = inputs
            .iter()
            .zip(picks)
            .flat_map(|(p, &pick)| {
                (0..r).map(move |i| {
                    p.rotated_crop(pick, side, i as f64 * std::f64::consts::TAU / r as f64)
                })
            })
            .collect();
        let crops: Vec<&Planes> = crops.iter().collect();
        let qx = stack(&crops, side, side, 0, 0, self.spatial_input(), dev)?;
        let qrgb = stack(&crops, side, side, 0, 0, StreamInput::Semantic, dev)?;
        let owner: Vec<u32> = (0..n as u32)
            .flat_map(|b| std::iter::repeat_n(b, r))
            .collect();
        let qsentence = sentence.index_select(&Tensor::new(owner, dev)?, 0)?;
        let query = to_nchw(&self.query.forward(&qx, &qrgb, &qsentence)?)?; // (N R, C, s, s)
        let c = self.config.transport_channels;
        let kernels = query.reshape((n, r, c, side, side))?;
        let out = correlate(&key, &kernels)?; // (N, R, hk - s + 1, wk - s + 1)
        let out = out.narrow(2, 0, rows)?.narrow(3, 0, cols)?;
        Ok(out.reshape((n, r * rows * cols))?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::DType;
    use candle_nn::VarMap;
    use ssr_core::HeightmapGrid;

    fn tiny() -> (AffordanceNet, VarMap) {
        let varmap = VarMap::new();
        let vb = ssr_nn::train::seeded_var_builder(&varmap, 1, DType::F32, &Device::Cpu);
        (
            AffordanceNet::new(AffordanceConfig::tiny(), vb).unwrap(),
            varmap,
        )
    }

    fn scene_planes(net: &AffordanceNet) -> Planes {
        let mut hm = Heightmap::empty(HeightmapGrid::ravens());
        {
            let (color, height) = hm.maps_mut();
            for r in 100..120 {
                for c in 40..60 {
                    color[(r, c)] = [237, 201, 72];
                    height[(r, c)] = 0.04;
                }
            }
        }
        let att = hm.color().clone();
        net.planes(&hm, Some(&att)).unwrap()
    }

    #[test]
    fn pick_and_place_logits_have_the_documented_shapes() {
        let (net, _) = tiny();
        let p = scene_planes(&net);
        assert_eq!((p.rows, p.cols), (80, 40));
        let s = net
            .sentences(&["pick the red block", "put it there"])
            .unwrap();
        assert_eq!(s.dims(), &[2, 8]);
        let pick = net.pick_logits(&[&p, &p], &s).unwrap();
        assert_eq!(pick.dims(), &[2, 80 * 40]);
        let place = net
            .place_logits(&[&p, &p], &[Pixel::new(27, 12), Pixel::new(0, 39)], &s)
            .unwrap();
        assert_eq!(place.dims(), &[2, 2 * 80 * 40]);
    }

    #[test]
    fn bad_inputs_are_named() {
        let (net, _) = tiny();
        let hm = Heightmap::empty(HeightmapGrid::ravens());
        let e = net.planes(&hm, None).unwrap_err().to_string();
        assert!(e.contains("attention map"), "{e}");
        let p = scene_planes(&net);
        let s = net.sentences(&["x"]).unwrap();
        let e = net
            .place_logits(&[&p], &[Pixel::new(80, 0)], &s)
            .unwrap_err()
            .to_string();
        assert!(e.contains("outside"), "{e}");
        let e = net.pick_logits(&[], &s).unwrap_err().to_string();
        assert!(e.contains("empty"), "{e}");
    }
}
