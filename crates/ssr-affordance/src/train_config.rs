//! How an affordance network is trained: the recipe a checkpoint records.

use serde::{Deserialize, Serialize};
use ssr_core::{Error, Result, View};
use ssr_nn::run::Recipe;
use ssr_nn::Schedule;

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
    /// (`ssr_tabletop::random_perturbations`); needs `view` cameras.
    #[serde(default)]
    pub randomize: bool,
    /// Randomise over every visual perturbation, shadows, floor, arm and
    /// light direction included (the default draws from the seven of
    /// `ssr_tabletop::Perturbation::RANDOMIZED`); needs `randomize`.
    /// Checkpoints saved before the field existed drew the seven.
    #[serde(default)]
    pub randomize_all: bool,
    /// The relations the procedural demonstrations cover (RELATIONS_SPEC),
    /// drawn in turn ([`RelationDemos`](crate::RelationDemos)); empty (the
    /// default, and every checkpoint saved before the field existed) is the
    /// middle task's own scenes.
    #[serde(default)]
    pub tasks: Vec<ssr_core::Relation>,
    /// CLIPort's SE(2) augmentation, or none.
    pub augment: Option<Se2Augment>,
    /// Validation demonstrations (procedural validation seeds `0..n`).
    pub validation_demos: usize,
    /// Batch, steps, learning rate, weight decay, seed and cadence
    /// (flattened: the fields sit at this config's top level in JSON).
    #[serde(flatten)]
    pub schedule: Schedule,
}

impl TrainConfig {
    /// The CPU recipe for [`AffordanceConfig::cpu`](crate::AffordanceConfig::cpu): 1000 demonstrations,
    /// the oracle attention map, CLIPort's augmentation, and the default
    /// [`Schedule`] (batch 8, 3000 steps, no weight decay).
    pub fn cpu() -> Self {
        Self {
            demos: 1000,
            demos_dir: None,
            attention: AttentionSource::Oracle,
            init_from: None,
            view: View::TopDown,
            randomize: false,
            randomize_all: false,
            tasks: Vec::new(),
            augment: Some(Se2Augment::cliport()),
            validation_demos: 64,
            schedule: Schedule::default(),
        }
    }
}

#[cfg(feature = "tabletop")]
impl TrainConfig {
    /// The perturbations the procedural camera views are randomised over:
    /// none, [`ssr_tabletop::Perturbation::RANDOMIZED`] or, with
    /// `randomize_all`, [`ssr_tabletop::Perturbation::ALL`].
    pub fn randomization(&self) -> &'static [ssr_tabletop::Perturbation] {
        use ssr_tabletop::Perturbation;
        match (self.randomize, self.randomize_all) {
            (false, _) => &[],
            (true, false) => &Perturbation::RANDOMIZED,
            (true, true) => &Perturbation::ALL,
        }
    }
}

impl TrainConfig {
    /// The relations the network was trained on: `tasks`, or the middle
    /// relation alone when it is empty.
    pub fn relations(&self) -> Vec<ssr_core::Relation> {
        if self.tasks.is_empty() {
            vec![ssr_core::Relation::Middle]
        } else {
            self.tasks.clone()
        }
    }
}

impl Recipe for TrainConfig {
    fn schedule_mut(&mut self) -> &mut Schedule {
        &mut self.schedule
    }

    /// Checks the values make a run; the error names the field.
    fn validate(&self) -> Result<()> {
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
        if !self.tasks.is_empty() && self.demos_dir.is_some() {
            return Err(Error::invalid_argument(
                "tasks",
                "labelled episodes carry their own relations: give the tasks to `ssr generate \
                 --task`, not to a training run on `demos_dir`",
            ));
        }
        if self.randomize_all && !self.randomize {
            return Err(Error::invalid_argument(
                "randomize_all",
                "widens domain randomisation: set `randomize` too",
            ));
        }
        self.schedule.validate()
    }
}
