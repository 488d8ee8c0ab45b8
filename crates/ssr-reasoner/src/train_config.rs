//! How a reasoner is trained: the recipe a checkpoint records.

use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result};
use ssr_nn::run::{validate_schedule, Cadence};
use ssr_nn::train::warmup_cosine;

/// How a reasoner is trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Training scenes (procedural train seeds `0..scenes`).
    pub scenes: usize,
    /// Rewrite each drawn scene's instruction with one of its direction
    /// pairs (the paper's augmentation).
    pub augment: bool,
    /// Also draw the instruction's wording among the paraphrases.
    #[serde(default)]
    pub paraphrase: bool,
    /// Recolour each drawn scene with the colour perturbations of a real
    /// rig ([`ProceduralExamples::randomize_colors`](crate::data::ProceduralExamples)).
    #[serde(default)]
    pub randomize_colors: bool,
    /// Examples per step.
    pub batch_size: usize,
    /// Optimiser steps of the whole run.
    pub steps: u64,
    /// Peak learning rate.
    pub learning_rate: f64,
    /// Steps of linear warm-up from 0 to the peak.
    pub warmup_steps: u64,
    /// The cosine decay ends at this fraction of the peak.
    pub final_lr_fraction: f64,
    /// AdamW's decoupled weight decay.
    pub weight_decay: f64,
    /// Seed of the initialisation, the batch order and the augmentation.
    pub seed: u64,
    /// Validation scenes (procedural validation seeds `0..n`).
    pub validation_scenes: usize,
    /// Validate every this many steps (and at the end).
    pub validate_every: u64,
    /// Save a checkpoint every this many steps (and at the end).
    pub checkpoint_every: u64,
}

impl TrainConfig {
    /// The CPU recipe for [`ReasonerConfig::cpu`](crate::ReasonerConfig::cpu) with the light encoders.
    pub fn cpu() -> Self {
        Self {
            scenes: 100_000,
            augment: true,
            paraphrase: false,
            randomize_colors: false,
            batch_size: 32,
            steps: 3000,
            learning_rate: 1e-3,
            warmup_steps: 100,
            final_lr_fraction: 0.05,
            weight_decay: 0.01,
            seed: 0,
            validation_scenes: 200,
            validate_every: 250,
            checkpoint_every: 250,
        }
    }

    /// Checks the values make a run.
    pub fn validate(&self) -> Result<()> {
        if self.scenes == 0 {
            return Err(Error::invalid_argument(
                "scenes",
                "need at least one training scene",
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

    /// The learning rate of step `step` (0-based): linear warm-up, then a
    /// cosine from the peak down to `final_lr_fraction` of it at the last step.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_warms_up_then_decays_to_its_floor() {
        let c = TrainConfig {
            steps: 1000,
            warmup_steps: 100,
            ..TrainConfig::cpu()
        };
        assert!((c.learning_rate_at(0) - 1e-5).abs() < 1e-12);
        assert!((c.learning_rate_at(99) - 1e-3).abs() < 1e-12);
        assert!((c.learning_rate_at(100) - 1e-3).abs() < 1e-12);
        let mid = c.learning_rate_at(550);
        assert!((mid - (0.05e-3 + 0.95e-3 * 0.5)).abs() < 1e-9, "{mid}");
        assert!((c.learning_rate_at(1000) - 0.05e-3).abs() < 1e-12);
        assert!((c.learning_rate_at(5000) - 0.05e-3).abs() < 1e-12);
    }
}
