//! How a reasoner is trained: the recipe a checkpoint records.

use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result};
use ssr_nn::run::Recipe;
use ssr_nn::Schedule;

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
    /// Also train on the first `camera_scenes` scenes seen through the
    /// three fused cameras, each with a seeded draw of every visual
    /// perturbation ([`CameraExamples`](crate::data::CameraExamples)),
    /// interleaved one for one with the top-down examples
    /// ([`Interleaved`](crate::data::Interleaved)). 0: top-down only.
    #[serde(default)]
    pub camera_scenes: usize,
    /// Relations other than the middle one whose scenes (RELATIONS_SPEC,
    /// [`RelationExamples`](crate::data::RelationExamples), train seeds
    /// `0..scenes`) are interleaved one for one with the middle task's;
    /// empty (the default, and every checkpoint saved before the field
    /// existed) trains on the middle task alone.
    #[serde(default)]
    pub tasks: Vec<ssr_core::Relation>,
    /// Validation scenes (procedural validation seeds `0..n`).
    pub validation_scenes: usize,
    /// Start from the weights of this reasoner checkpoint folder (same
    /// model sizes and encoders) instead of the seeded initialisation: a
    /// fine-tune. The optimiser starts fresh.
    #[serde(default)]
    pub init_from: Option<std::path::PathBuf>,
    /// Batch, steps, learning rate, weight decay, seed and cadence
    /// (flattened: the fields sit at this config's top level in JSON).
    #[serde(flatten)]
    pub schedule: Schedule,
}

impl TrainConfig {
    /// The CPU recipe for [`ReasonerConfig::cpu`](crate::ReasonerConfig::cpu) with the light encoders:
    /// 100 000 scenes with direction augmentation, batch 32, 3000 steps,
    /// weight decay 0.01.
    pub fn cpu() -> Self {
        Self {
            scenes: 100_000,
            augment: true,
            paraphrase: false,
            randomize_colors: false,
            camera_scenes: 0,
            tasks: Vec::new(),
            validation_scenes: 200,
            init_from: None,
            schedule: Schedule {
                batch_size: 32,
                weight_decay: 0.01,
                ..Schedule::default()
            },
        }
    }
}

impl Recipe for TrainConfig {
    fn schedule_mut(&mut self) -> &mut Schedule {
        &mut self.schedule
    }

    /// Checks the values make a run; the error names the field.
    fn validate(&self) -> Result<()> {
        if self.scenes == 0 {
            return Err(Error::invalid_argument(
                "scenes",
                "need at least one training scene",
            ));
        }
        self.schedule.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_recipe_is_a_valid_run_and_an_empty_one_is_refused() {
        let c = TrainConfig::cpu();
        c.validate().unwrap();
        assert_eq!(c.schedule.batch_size, 32);
        let empty = TrainConfig {
            scenes: 0,
            ..TrainConfig::cpu()
        };
        assert!(empty.validate().unwrap_err().to_string().contains("scenes"));
    }
}
