//! How an affordance network is trained: the recipe a checkpoint records.

use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result, View};
use ssr_nn::run::{validate_schedule, Cadence};
use ssr_nn::train::warmup_cosine;

use crate::data::{AttentionSource, Se2Augment};

/// How an affordance network is trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Training demonstrations (procedural train seeds `0..demos`, or the
    /// first `demos` episodes of `demos_dir`).
    pub demos: usize,
    /// A folder of labelled episodes to train on instead of procedural
    /// scenes (see `DiskDemos`).
    #[serde(default)]
    pub demos_dir: Option<std::path::PathBuf>,
    /// The attention map the network reads.
    pub attention: AttentionSource,
    /// Start from the weights of this checkpoint folder (same network
    /// sizes and attention input) instead of a seeded initialisation:
    /// fine-tuning. The optimiser and the schedule start fresh. The text
    /// encoder may differ (the colour lexicon turned on, a larger
    /// vocabulary): what still fits is copied, words row by row, and the
    /// rest starts seeded ([`AffordanceTrainer::fresh_tensors`](crate::AffordanceTrainer::fresh_tensors)).
    #[serde(default)]
    pub init_from: Option<std::path::PathBuf>,
    /// How the procedural training and validation scenes are observed
    /// (episodes from `demos_dir` are always fused from their own cameras).
    /// Checkpoints saved before the field existed were trained top-down.
    #[serde(default)]
    pub view: View,
    /// Domain randomisation of the procedural camera views
    /// ([`ssr_tabletop::random_perturbations`]); needs `view` cameras.
    #[serde(default)]
    pub randomize: bool,
    /// CLIPort's SE(2) augmentation, or none.
    pub augment: Option<Se2Augment>,
    /// Demonstrations per step.
    pub batch_size: usize,
    /// Optimiser steps of the whole run.
    pub steps: u64,
    /// Peak learning rate.
    pub learning_rate: f64,
    /// Steps of linear warm-up.
    pub warmup_steps: u64,
    /// The cosine decay ends at this fraction of the peak.
    pub final_lr_fraction: f64,
    /// AdamW's decoupled weight decay.
    pub weight_decay: f64,
    /// Seed of the initialisation, batch order and augmentation.
    pub seed: u64,
    /// Validation demonstrations (procedural validation seeds `0..n`).
    pub validation_demos: usize,
    /// Validate every this many steps (and at the end).
    pub validate_every: u64,
    /// Checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
}

impl TrainConfig {
    /// The CPU recipe for [`AffordanceConfig::cpu`](crate::AffordanceConfig::cpu): 1000 demonstrations,
    /// the oracle attention map, CLIPort's augmentation, batch 8.
    pub fn cpu() -> Self {
        Self {
            demos: 1000,
            demos_dir: None,
            attention: AttentionSource::Oracle,
            init_from: None,
            view: View::TopDown,
            randomize: false,
            augment: Some(Se2Augment::cliport()),
            batch_size: 8,
            steps: 3000,
            learning_rate: 1e-3,
            warmup_steps: 100,
            final_lr_fraction: 0.05,
            weight_decay: 0.0,
            seed: 0,
            validation_demos: 64,
            validate_every: 250,
            checkpoint_every: 250,
        }
    }

    /// Checks the values make a run.
    pub fn validate(&self) -> Result<()> {
        if self.demos == 0 {
            return Err(Error::invalid_argument(
                "demos",
                "need at least one demonstration",
            ));
        }
        if self.randomize && self.view != View::Cameras {
            return Err(Error::invalid_argument(
                "randomize",
                "domain randomisation perturbs the camera path: train with view `cameras`",
            ));
        }
        validate_schedule(
            self.batch_size,
            self.learning_rate,
            self.final_lr_fraction,
            self.cadence(),
        )
    }

    /// When the run validates and checkpoints.
    pub fn cadence(&self) -> Cadence {
        Cadence {
            validate_every: self.validate_every,
            checkpoint_every: self.checkpoint_every,
        }
    }

    /// The learning rate of step `step` (warm-up, then cosine).
    pub fn learning_rate_at(&self, step: u64) -> f64 {
        warmup_cosine(
            self.learning_rate,
            self.warmup_steps,
            self.steps,
            self.final_lr_fraction,
            step,
        )
    }
}
