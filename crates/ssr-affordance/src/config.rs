//! Sizes of the affordance network, with CLIPort's and a compact CPU preset.

use serde::{Deserialize, Serialize};
use ssr_clip::{ClipSpec, LightConfig};
use ssr_core::{Error, Result};

/// The spatial stream: a transporter-style residual encoder-decoder over
/// colour, height (and the attention map).
///
/// A stem convolution, then one stage (a bottleneck block and an identity
/// block) per `encoder` entry, the first at full resolution and each later
/// one halving it; then one stage per `decoder` entry, each followed by a
/// 2x upsampling; then a head of two blocks. The inputs of the decoder
/// stages and of the head are the lateral features the semantic stream
/// reads.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SpatialConfig {
    /// Width of the stem convolution.
    pub stem: usize,
    /// Widths of the encoder stages.
    pub encoder: Vec<usize>,
    /// Widths of the decoder stages.
    pub decoder: Vec<usize>,
    /// Bottleneck width inside the head's blocks.
    pub head: usize,
}

impl SpatialConfig {
    /// log2 of the resolution (relative to the input) of each lateral
    /// feature: the decoder stages' inputs, then the head's.
    pub fn lateral_levels(&self) -> Vec<i32> {
        let bottom = -(self.encoder.len() as i32 - 1);
        (0..=self.decoder.len() as i32)
            .map(|j| bottom + j)
            .collect()
    }

    /// Channels of each lateral feature.
    pub fn lateral_channels(&self) -> Vec<usize> {
        let mut out = vec![*self.encoder.last().unwrap_or(&self.stem)];
        out.extend(self.decoder.iter().copied());
        out
    }

    /// log2 of the output's resolution before the final resize.
    pub fn output_level(&self) -> i32 {
        self.lateral_levels().last().copied().unwrap_or(0)
    }

    /// The input sides must be multiples of this.
    pub fn granularity(&self) -> usize {
        1 << (self.encoder.len().saturating_sub(1))
    }
}

/// One stage of the semantic stream's image encoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EncoderStage {
    /// Output channels.
    pub channels: usize,
    /// Bottleneck blocks in the stage.
    pub blocks: usize,
}

/// The semantic stream: an image encoder (the place of CLIP's RN50 in
/// CLIPort) and a LingUNet decoder that multiplies its features by the
/// projected sentence feature before each of its first upsamplings, with a
/// lateral connection from the spatial stream after every upsampling.
///
/// The encoder is a stride-2 stem convolution and a 2x average pool (1/4
/// resolution), then one stage per `encoder` entry, the first at 1/4 and
/// each later one halving it (RN50: 256, 512, 1024, 2048 channels at 1/4 to
/// 1/32). The decoder: a 3 x 3 convolution to `bottleneck` channels, then
/// for each `up` entry a language product, a 2x upsampling, the encoder's
/// skip feature of that resolution and a double convolution; then for each
/// `tail` entry a residual stage and a 2x upsampling.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SemanticConfig {
    /// Width of the stem convolution.
    pub stem: usize,
    /// The encoder's stages (at least two).
    pub encoder: Vec<EncoderStage>,
    /// Stop gradients at the encoder's outputs (CLIPort's CLIP is frozen).
    pub frozen_encoder: bool,
    /// Width of the decoder's first convolution.
    pub bottleneck: usize,
    /// Widths of the upsamplings with language and skip features (one fewer
    /// than the encoder's stages).
    pub up: Vec<usize>,
    /// Widths of the residual upsampling stages after them.
    pub tail: Vec<usize>,
    /// How many of the first tail stages also multiply by the sentence
    /// feature (CLIPort: 0, its three products all come before skips).
    #[serde(default)]
    pub tail_language: usize,
}

impl SemanticConfig {
    /// log2 of the resolution of each decoder output that takes a lateral.
    pub fn lateral_levels(&self) -> Vec<i32> {
        let s = self.encoder.len() as i32;
        (0..(self.up.len() + self.tail.len()) as i32)
            .map(|k| -s + k)
            .collect()
    }

    /// The input sides must be multiples of this.
    pub fn granularity(&self) -> usize {
        1 << (self.encoder.len() + 1)
    }
}

/// The whole affordance network: pick attention (one spatial and one
/// semantic stream, added) and place transport (key and query, each a
/// spatial and a semantic stream fused by a 1 x 1 convolution), and the
/// sentence encoder they share.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AffordanceConfig {
    /// The spatial streams' sizes.
    pub spatial: SpatialConfig,
    /// The semantic streams' sizes.
    pub semantic: SemanticConfig,
    /// The networks see the heightmap average-pooled by this factor
    /// (1 = full resolution, as CLIPort).
    pub downsample: usize,
    /// Side of the transport crop in heightmap cells (CLIPort: 64, 0.2 m).
    pub crop_cells: usize,
    /// Rotations of the transport crop (CLIPort: 36; 1 where rotation does
    /// not matter, as in this task).
    pub rotations: usize,
    /// Feature channels that the transport correlates (CLIPort: 3).
    pub transport_channels: usize,
    /// Stack the attention map of the selected objects (3 channels) onto
    /// the spatial streams' input (the paper's change to CLIPort).
    pub attention_input: bool,
    /// The word encoder of the sentence feature (unused when `clip` is
    /// set).
    pub text: LightConfig,
    /// Width of the sentence feature.
    pub sentence_dim: usize,
    /// Read frozen CLIP of these sizes instead of learning from scratch:
    /// the semantic streams take CLIP's image patch grid in place of
    /// their convolutional encoder (one learned 1 x 1 projection per
    /// encoder stage, the grid resized to that stage's resolution), and
    /// the sentence feature is CLIP's pooled text feature, projected.
    /// CLIP's weights come from its own files, not the checkpoint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip: Option<ClipSpec>,
}

impl AffordanceConfig {
    /// CLIPort's sizes: ResNet45_10s spatial streams, an RN50-shaped
    /// semantic encoder (256-2048 channels, 3-4-6-3 blocks, frozen) with
    /// CLIPort's LingUNet decoder, full resolution, 64-cell crops, 36
    /// rotations, 3 transport channels, a 1024-wide sentence feature.
    ///
    /// Built with random weights (candle has no CLIP RN50), so it serves
    /// the benchmarks: its compute equals CLIPort's.
    pub fn paper() -> Self {
        Self {
            spatial: SpatialConfig {
                stem: 64,
                encoder: vec![64, 128, 256, 512, 1024],
                decoder: vec![512, 256, 128, 64, 32],
                head: 16,
            },
            semantic: SemanticConfig {
                stem: 64,
                encoder: vec![
                    EncoderStage {
                        channels: 256,
                        blocks: 3,
                    },
                    EncoderStage {
                        channels: 512,
                        blocks: 4,
                    },
                    EncoderStage {
                        channels: 1024,
                        blocks: 6,
                    },
                    EncoderStage {
                        channels: 2048,
                        blocks: 3,
                    },
                ],
                frozen_encoder: true,
                bottleneck: 1024,
                up: vec![512, 256, 128],
                tail: vec![64, 32, 16],
                tail_language: 0,
            },
            downsample: 1,
            crop_cells: 64,
            rotations: 36,
            transport_channels: 3,
            attention_input: true,
            text: LightConfig::task(),
            sentence_dim: 1024,
            clip: None,
        }
    }

    /// The compact preset that trains on a 2-core CPU: CLIPort's topology
    /// one level shallower and at an eighth of the widths, on the
    /// heightmap pooled 4x (80 x 40 cells of 12.5 mm: a block is 3 x 3
    /// cells), with the 0.2 m crop (16 cells), one rotation (the task's
    /// success ignores rotation) and a trainable semantic encoder. The
    /// language product comes at three scales, as in CLIPort: before both
    /// skip upsamplings and the first tail stage.
    pub fn cpu() -> Self {
        let stage = |channels| EncoderStage {
            channels,
            blocks: 1,
        };
        Self {
            spatial: SpatialConfig {
                stem: 16,
                encoder: vec![16, 32, 64, 128],
                decoder: vec![64, 32, 16],
                head: 16,
            },
            semantic: SemanticConfig {
                stem: 16,
                encoder: vec![stage(32), stage(64), stage(128)],
                frozen_encoder: false,
                bottleneck: 64,
                up: vec![64, 32],
                tail: vec![16, 16],
                tail_language: 1,
            },
            downsample: 4,
            crop_cells: 64,
            rotations: 1,
            transport_channels: 3,
            attention_input: true,
            text: LightConfig {
                dim: 32,
                ..LightConfig::task()
            },
            sentence_dim: 64,
            clip: None,
        }
    }

    /// A tiny network for tests: quarter resolution, two rotations.
    pub fn tiny() -> Self {
        let stage = |channels| EncoderStage {
            channels,
            blocks: 1,
        };
        Self {
            spatial: SpatialConfig {
                stem: 4,
                encoder: vec![4, 8, 8],
                decoder: vec![8, 4],
                head: 4,
            },
            semantic: SemanticConfig {
                stem: 4,
                encoder: vec![stage(8), stage(8)],
                frozen_encoder: false,
                bottleneck: 8,
                up: vec![8],
                tail: vec![4, 4],
                tail_language: 1,
            },
            downsample: 4,
            crop_cells: 32,
            rotations: 2,
            transport_channels: 2,
            attention_input: true,
            text: LightConfig {
                dim: 8,
                ..LightConfig::tiny()
            },
            sentence_dim: 8,
            clip: None,
        }
    }

    /// Channels of the spatial streams' input: RGB, height three times
    /// (as CLIPort), and the attention map's RGB when enabled.
    pub fn spatial_channels(&self) -> usize {
        if self.attention_input {
            9
        } else {
            6
        }
    }

    /// The text encoder family, as the tables name it: `"clip"` when the
    /// network reads CLIP, else the light encoder's (`"lexicon"` or
    /// `"light"`).
    pub fn family(&self) -> &'static str {
        if self.clip.is_some() {
            "clip"
        } else {
            self.text.family()
        }
    }

    /// Side of the transport crop at the networks' resolution.
    pub fn crop_side(&self) -> usize {
        self.crop_cells / self.downsample
    }

    /// Input sides of every stream must be multiples of this.
    pub fn granularity(&self) -> usize {
        self.spatial.granularity().max(self.semantic.granularity())
    }

    /// Checks that the streams fit together and the sizes make sense.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: String| Err(Error::invalid_argument(field, why));
        if self.spatial.encoder.is_empty() {
            return bad("spatial.encoder", "needs at least one stage".into());
        }
        if self.semantic.encoder.len() < 2 {
            return bad("semantic.encoder", "needs at least two stages".into());
        }
        if self.semantic.up.len() + 1 != self.semantic.encoder.len() {
            return bad(
                "semantic.up",
                format!(
                    "needs one entry per encoder stage but the last ({} expected, found {})",
                    self.semantic.encoder.len() - 1,
                    self.semantic.up.len()
                ),
            );
        }
        let (spatial, semantic) = (
            self.spatial.lateral_levels(),
            self.semantic.lateral_levels(),
        );
        if spatial != semantic {
            return bad(
                "spatial / semantic",
                format!(
                    "the semantic decoder's resolutions {semantic:?} (log2) must match the \
                     spatial stream's lateral features {spatial:?}"
                ),
            );
        }
        if self.spatial.output_level() < 0 {
            return bad(
                "spatial.decoder",
                "the decoder must come back to at least the input resolution".into(),
            );
        }
        if !self.downsample.is_power_of_two() {
            return bad(
                "downsample",
                format!("{} is not a power of two", self.downsample),
            );
        }
        let crop = self.crop_side();
        if crop == 0 || !crop.is_multiple_of(2) || !self.crop_cells.is_multiple_of(self.downsample)
        {
            return bad(
                "crop_cells",
                format!(
                    "{} cells must give an even crop side at downsample {}",
                    self.crop_cells, self.downsample
                ),
            );
        }
        if !crop.is_multiple_of(self.granularity()) {
            return bad(
                "crop_cells",
                format!(
                    "the crop side {crop} (network cells) must be a multiple of the streams' \
                     granularity {}",
                    self.granularity()
                ),
            );
        }
        if self.semantic.tail_language > self.semantic.tail.len() {
            return bad(
                "semantic.tail_language",
                format!(
                    "{} language products but only {} tail stages",
                    self.semantic.tail_language,
                    self.semantic.tail.len()
                ),
            );
        }
        if self.rotations == 0 || self.transport_channels == 0 || self.sentence_dim == 0 {
            return bad(
                "rotations / transport_channels / sentence_dim",
                "must be at least 1".into(),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_presets_fit_together() {
        for c in [
            AffordanceConfig::paper(),
            AffordanceConfig::cpu(),
            AffordanceConfig::tiny(),
        ] {
            c.validate().unwrap();
        }
        // CLIPort's laterals: 1/16 .. 2x.
        assert_eq!(
            AffordanceConfig::paper().spatial.lateral_levels(),
            vec![-4, -3, -2, -1, 0, 1]
        );
    }

    #[test]
    fn mismatched_streams_are_refused_with_the_levels() {
        let mut c = AffordanceConfig::cpu();
        c.semantic.tail.pop();
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("must match"), "{e}");
    }
}
