//! Sizes of the reasoner, with the paper's preset and a CPU preset.

use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result, Role};

/// The training loss.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// The paper's: L1 distance between the softmax of the object scores
    /// and the softmax of the binary labels (over the real objects), mean.
    #[default]
    SoftmaxL1,
    /// Binary cross-entropy of each object's score (as a logit) against
    /// its label, mean over the real objects.
    BinaryCrossEntropy,
    /// Cross-entropy between the softmax of the object scores and the
    /// labels normalised to sum to one (each relevant object of `k` gets
    /// `1 / k`, the others 0), mean over the examples: the paper's
    /// softmax over objects with hard targets.
    SoftmaxCrossEntropy,
}

/// Every size of the reasoner. Tokens are `feature_dim + position_dim +
/// 2 * embed_dim` wide: an MLP of the encoder feature, the encoded (u, v)
/// position (zeros for words), a learned slot embedding and a learned
/// token-type embedding (0 text, 1 object), concatenated as in the
/// authors' code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReasonerConfig {
    /// Width of the word features from the text encoder.
    pub text_dim: usize,
    /// Width of the patch features from the image encoder.
    pub image_dim: usize,
    /// Hidden width of the word and object MLPs.
    pub mlp_hidden: usize,
    /// Output width of the word and object MLPs.
    pub feature_dim: usize,
    /// Width of the object position encoding (Linear(2, p) + ReLU).
    pub position_dim: usize,
    /// Width of each of the slot and type embeddings.
    pub embed_dim: usize,
    /// Attention heads.
    pub heads: usize,
    /// Feed-forward width of each encoder layer.
    pub ff_dim: usize,
    /// Encoder layers (ReLU).
    pub layers: usize,
    /// Pre-norm layers (layer norm before attention and feed-forward, and
    /// once after the stack) instead of the authors' post-norm.
    #[serde(default)]
    pub norm_first: bool,
    /// Dropout in the encoder layers.
    pub dropout: f32,
    /// Word slots.
    pub max_words: usize,
    /// Object slots.
    pub max_objects: usize,
    /// Hidden widths of each role head's MLP.
    pub head_hidden: [usize; 2],
    /// ReLU on the head's output too (the authors' code does this).
    pub final_relu: bool,
    /// The roles that get a head (one score per object each).
    pub roles: Vec<Role>,
    /// The roles whose loss is trained.
    pub trained_roles: Vec<Role>,
    /// The loss.
    pub loss: LossKind,
    /// What the binary labels are multiplied by before the target softmax
    /// of [`LossKind::SoftmaxL1`] (the paper's: 1; other losses ignore it).
    ///
    /// With 12 objects and 1, the target gives each irrelevant object
    /// 0.065 (two relevant) or 0.073 (one), just under the above-mean
    /// selection threshold 1/12 = 0.083; a larger scale sharpens the
    /// target and widens that margin (4: 0.008 and 0.015).
    #[serde(default = "paper_label_scale")]
    pub label_scale: f32,
    /// Width of each object's colour-match feature
    /// ([`crate::data::color_match_features`]: per colour word of the
    /// instruction, whether the detector's colour groups give the object
    /// that word, and how far its measured colour lies from the word's
    /// lexicon colour), added to its object token through a linear layer;
    /// 0 (checkpoints saved before the field existed) reads none.
    #[serde(default)]
    pub color_match_dim: usize,
    /// Replace every colour word of the text the model reads by `colour`,
    /// so that the colour-match feature is the only way to tell which
    /// object a colour word names: the model compares colours instead of
    /// memorising the training colours' words. The anchor clauses go too
    /// ([`crate::data::without_anchors`]): the feature's slot of an
    /// anchored phrase names the one object the clause picks out.
    #[serde(default)]
    pub mask_color_words: bool,
}

/// The paper's label scale, and the default of checkpoints saved before
/// the field existed.
fn paper_label_scale() -> f32 {
    1.0
}

impl ReasonerConfig {
    /// The paper's sizes, from the authors' `SSPTransformer`: CLIP features
    /// (512-d for ViT-B/32) through MLPs to 240, position 256, embeddings
    /// 8 + 8 (tokens 512 wide), 8 layers, 32 heads, feed-forward 16,
    /// dropout 0.1, post-norm; 20 word and 12 object slots; heads
    /// 512 -> 1024 -> 512 -> 1 with ReLU after every layer.
    pub fn paper() -> Self {
        Self {
            text_dim: 512,
            image_dim: 512,
            mlp_hidden: 512,
            feature_dim: 240,
            position_dim: 256,
            embed_dim: 8,
            heads: 32,
            ff_dim: 16,
            layers: 8,
            norm_first: false,
            dropout: 0.1,
            max_words: 20,
            max_objects: 12,
            head_hidden: [1024, 512],
            final_relu: true,
            roles: vec![Role::Place, Role::Pick],
            trained_roles: vec![Role::Place],
            loss: LossKind::SoftmaxL1,
            label_scale: 1.0,
            color_match_dim: 0,
            mask_color_words: false,
        }
    }

    /// A preset that trains in minutes on a 2-core CPU with the light
    /// encoders (64-d features): tokens 96 wide, 3 layers, 4 heads,
    /// feed-forward 192, no dropout, no ReLU on the head output, the
    /// paper's loss.
    ///
    /// The paper's loss learnt fastest of the three here: after 1250 steps
    /// of 32 (10k scenes) it reached 0.62 place exact-set accuracy on the
    /// validation scenes, binary cross-entropy 0.10; the softmax
    /// cross-entropy found the referenced colours (recall 0.97) but not yet
    /// the referenced objects (0.00) after 1000.
    pub fn cpu() -> Self {
        Self {
            text_dim: 64,
            image_dim: 64,
            mlp_hidden: 128,
            feature_dim: 56,
            position_dim: 32,
            embed_dim: 4,
            heads: 4,
            ff_dim: 192,
            layers: 3,
            // Pre-norm learnt slower here: 0.065 place exact-set accuracy
            // after 750 steps against post-norm's 0.155.
            norm_first: false,
            dropout: 0.0,
            max_words: 24,
            max_objects: 16,
            head_hidden: [128, 64],
            final_relu: false,
            roles: vec![Role::Place, Role::Pick],
            trained_roles: vec![Role::Place, Role::Pick],
            loss: LossKind::SoftmaxL1,
            label_scale: 1.0,
            color_match_dim: crate::data::COLOR_MATCH_DIM,
            mask_color_words: true,
        }
    }

    /// A tiny preset for tests.
    pub fn tiny() -> Self {
        Self {
            text_dim: 8,
            image_dim: 8,
            mlp_hidden: 16,
            feature_dim: 12,
            position_dim: 8,
            embed_dim: 2,
            heads: 2,
            ff_dim: 16,
            layers: 2,
            norm_first: false,
            dropout: 0.0,
            max_words: 24,
            max_objects: 14,
            head_hidden: [16, 8],
            final_relu: false,
            roles: vec![Role::Place, Role::Pick],
            trained_roles: vec![Role::Place, Role::Pick],
            loss: LossKind::SoftmaxL1,
            label_scale: 1.0,
            color_match_dim: crate::data::COLOR_MATCH_DIM,
            mask_color_words: false,
        }
    }

    /// Token width.
    pub fn d_model(&self) -> usize {
        self.feature_dim + self.position_dim + 2 * self.embed_dim
    }

    /// Checks the sizes fit together.
    pub fn validate(&self) -> Result<()> {
        if self.heads == 0 || !self.d_model().is_multiple_of(self.heads) {
            return Err(Error::invalid_argument(
                "reasoner config",
                format!(
                    "token width {} is not divisible by {} heads",
                    self.d_model(),
                    self.heads
                ),
            ));
        }
        if self.roles.is_empty() || self.trained_roles.iter().any(|r| !self.roles.contains(r)) {
            return Err(Error::invalid_argument(
                "reasoner config",
                format!(
                    "trained roles {:?} must be among the heads {:?}",
                    self.trained_roles, self.roles
                ),
            ));
        }
        if !(self.label_scale.is_finite() && self.label_scale > 0.0) {
            return Err(Error::invalid_argument(
                "reasoner config",
                format!("label scale {} is not a positive number", self.label_scale),
            ));
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(Error::invalid_argument(
                "reasoner config",
                format!("dropout {} is outside [0, 1)", self.dropout),
            ));
        }
        Ok(())
    }
}
