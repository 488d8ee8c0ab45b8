//! Datasets: seed ranges that are generated on the fly, and episodes written
//! to disk in the external episode format.
//!
//! Seeds are split so that training, validation and test can never overlap:
//! each [`Partition`] owns a disjoint range of seeds, and an index `i` of a
//! partition maps to the seed `partition.first_seed() + i`. The test seeds
//! are fixed constants: test episode `i` is always seed
//! [`TEST_FIRST_SEED`]` + i`, on either colour split.

use std::ops::Range;

use serde::{Deserialize, Serialize};
use ssr_core::{Action, Error, HeightmapGrid, Result};

use crate::executor::oracle_action;
use crate::objects::TableObject;
use crate::palette::ColorSplit;
use crate::randomize::{draw_perturbations, render_perturbed, Perturbation};
use crate::render::TopDown;
use crate::scene::Scene;
use crate::view::render_view;
use ssr_core::View;

/// First seed of the training partition.
pub const TRAIN_FIRST_SEED: u64 = 0;
/// First seed of the validation partition.
pub const VALIDATION_FIRST_SEED: u64 = 1_000_000_000;
/// First seed of the test partition (test episode `i` is this plus `i`).
pub const TEST_FIRST_SEED: u64 = 2_000_000_000;
/// First seed of the must-refuse set's scenes (`tests/must_refuse.rs`):
/// beyond the three partitions, so that no choice made on validation
/// scenes and no test figure shares a scene with it.
pub const MUST_REFUSE_FIRST_SEED: u64 = 3_000_000_000;
/// Number of seeds each partition owns.
pub const PARTITION_SIZE: u64 = 1_000_000_000;
/// Size of the paper's test sets (per colour split).
pub const TEST_EPISODES: usize = 100;

/// Which part of the seed space a dataset draws from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Partition {
    /// Training seeds.
    Train,
    /// Validation seeds (held apart from training).
    Validation,
    /// The fixed test seeds.
    Test,
}

impl Partition {
    /// The partition's first seed.
    pub fn first_seed(self) -> u64 {
        match self {
            Partition::Train => TRAIN_FIRST_SEED,
            Partition::Validation => VALIDATION_FIRST_SEED,
            Partition::Test => TEST_FIRST_SEED,
        }
    }

    /// `"train"`, `"validation"` or `"test"`.
    pub fn name(self) -> &'static str {
        match self {
            Partition::Train => "train",
            Partition::Validation => "validation",
            Partition::Test => "test",
        }
    }
}

impl std::str::FromStr for Partition {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "train" => Ok(Partition::Train),
            "validation" | "val" => Ok(Partition::Validation),
            "test" => Ok(Partition::Test),
            other => Err(format!(
                "unknown partition `{other}` (expected train, validation or test)"
            )),
        }
    }
}

/// `len` consecutive seeds of a partition, starting at index `offset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeedRange {
    /// The partition.
    pub partition: Partition,
    /// Index of the first seed within the partition.
    pub offset: u64,
    /// Number of seeds.
    pub len: u64,
}

impl SeedRange {
    /// Seeds `offset .. offset + len` of `partition`; fails if the range
    /// would leave the partition.
    pub fn new(partition: Partition, offset: u64, len: u64) -> Result<Self> {
        match offset.checked_add(len) {
            Some(end) if end <= PARTITION_SIZE => Ok(Self { partition, offset, len }),
            _ => Err(Error::invalid_argument(
                "seed range",
                format!(
                    "indices {offset}..{offset}+{len} leave the {} partition ({PARTITION_SIZE} seeds)",
                    partition.name()
                ),
            )),
        }
    }

    /// The paper's fixed test set: the first [`TEST_EPISODES`] test seeds.
    pub fn test_set() -> Self {
        Self {
            partition: Partition::Test,
            offset: 0,
            len: TEST_EPISODES as u64,
        }
    }

    /// The seeds, in order.
    pub fn seeds(&self) -> Range<u64> {
        let first = self.partition.first_seed() + self.offset;
        first..first + self.len
    }
}

/// One procedural training sample: the scene, how the dataset's view sees
/// it, and the oracle's action.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// The scene with its labels.
    pub scene: Scene,
    /// Heightmap, colour map and object ids: the top-down render, or the
    /// fused camera views (see [`ProceduralDataset::view`]).
    pub topdown: TopDown,
    /// The oracle demonstration.
    pub action: Action,
}

/// Scenes of one colour split over a seed range, generated on demand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProceduralDataset {
    /// Colour split.
    pub split: ColorSplit,
    /// Seeds.
    pub seeds: SeedRange,
    /// Heightmap grid of the renders.
    pub grid: HeightmapGrid,
    /// How each scene is observed (the top-down render unless set).
    pub view: View,
    /// Domain randomisation of the camera view: each scene is rendered
    /// under a seeded draw from these perturbations
    /// ([`draw_perturbations`] of its seed). Empty (the default) is off;
    /// the fixed test sets never use it.
    pub randomization: &'static [Perturbation],
}

impl ProceduralDataset {
    /// A dataset on the task's grid.
    pub fn new(split: ColorSplit, seeds: SeedRange) -> Self {
        Self {
            split,
            seeds,
            grid: HeightmapGrid::ravens(),
            view: View::TopDown,
            randomization: &[],
        }
    }

    /// The same scenes observed through `view`.
    pub fn with_view(self, view: View) -> Self {
        Self { view, ..self }
    }

    /// The same scenes rendered with domain randomisation (`on`) over the
    /// perturbations training draws from by default,
    /// [`Perturbation::RANDOMIZED`] (each scene then renders under
    /// [`random_perturbations`](crate::random_perturbations) of its seed).
    /// It perturbs the camera path: [`ProceduralDataset::get`] refuses it
    /// with the top-down view.
    pub fn with_randomization(self, on: bool) -> Self {
        let candidates: &'static [Perturbation] = if on { &Perturbation::RANDOMIZED } else { &[] };
        self.with_randomization_over(candidates)
    }

    /// The same scenes rendered with domain randomisation drawn from
    /// `candidates` (for example [`Perturbation::ALL`]); empty turns it
    /// off.
    ///
    /// ```
    /// use ssr_core::View;
    /// use ssr_tabletop::{ColorSplit, Partition, Perturbation, ProceduralDataset, SeedRange};
    ///
    /// let seeds = SeedRange::new(Partition::Train, 0, 4)?;
    /// let data = ProceduralDataset::new(ColorSplit::Seen, seeds)
    ///     .with_view(View::Cameras)
    ///     .with_randomization_over(&Perturbation::ALL);
    /// assert_eq!(data.randomization.len(), 11);
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    pub fn with_randomization_over(self, candidates: &'static [Perturbation]) -> Self {
        Self {
            randomization: candidates,
            ..self
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.seeds.len as usize
    }

    /// True when the dataset has no sample.
    pub fn is_empty(&self) -> bool {
        self.seeds.len == 0
    }

    /// The seed of sample `index`.
    pub fn seed(&self, index: usize) -> Result<u64> {
        if index >= self.len() {
            return Err(Error::invalid_argument(
                "sample index",
                format!("{index} is outside a dataset of {} samples", self.len()),
            ));
        }
        Ok(self.seeds.seeds().start + index as u64)
    }

    /// Sample `index`: scene, its render through the dataset's view and
    /// the oracle action.
    pub fn get(&self, index: usize) -> Result<Sample> {
        let seed = self.seed(index)?;
        let scene = Scene::sample(self.split, seed)?;
        let topdown = self.render(&scene.objects, seed)?;
        let action = oracle_action(&scene)?;
        Ok(Sample {
            scene,
            topdown,
            action,
        })
    }

    /// Renders `objects` as the dataset observes its scene of `seed`:
    /// through its view, under that seed's draw of its randomisation.
    pub fn render(&self, objects: &[TableObject], seed: u64) -> Result<TopDown> {
        match (self.randomization.is_empty(), self.view) {
            (true, view) => render_view(objects, &self.grid, view),
            (false, View::Cameras) => render_perturbed(
                objects,
                &self.grid,
                &draw_perturbations(self.randomization, seed),
                seed,
            ),
            (false, View::TopDown) => Err(Error::invalid_argument(
                "dataset randomisation",
                "domain randomisation perturbs the camera path: observe through the \
                 cameras (View::Cameras)",
            )),
        }
    }

    /// Every sample in order.
    pub fn iter(&self) -> impl Iterator<Item = Result<Sample>> + '_ {
        (0..self.len()).map(|i| self.get(i))
    }
}
