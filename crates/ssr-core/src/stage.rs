//! The stage traits: one per bracket of the cascade, so that any stage can
//! be swapped (a different detector, CLIP instead of the light encoder, a
//! real camera rig instead of the simulator) without touching the others.

use crate::decision::{Action, AttentionMap, PickHeatmap, PlaceHeatmap, Relevance};
use crate::error::Result;
use crate::grid::Pixel;
use crate::heightmap::Heightmap;
use crate::object::{Role, SceneObject};
use crate::relation::Relation;

/// What a policy sees at decision time.
#[derive(Debug, Clone)]
pub struct Observation {
    /// The instruction, e.g. `pick the cyan block in the middle of left
    /// yellow block and front gray bowl`.
    pub instruction: String,
    /// The fused top-down heightmap.
    pub heightmap: Heightmap,
    /// Ground-truth objects, where the source knows them (a simulator, a
    /// labelled recording). Only oracle stages may read this.
    pub ground_truth: Option<Vec<SceneObject>>,
}

/// Finds the objects on the table from what a sensor gives: the fused
/// heightmap, never the ground truth (that is only the oracle's, which is
/// not a `Detector`; see `ssr_pipeline::ObjectSource`).
pub trait Detector {
    /// Objects with mask, centre pixel and patch, in any order.
    fn detect(&self, heightmap: &Heightmap) -> Result<Vec<SceneObject>>;
}

/// Decides which objects an instruction is about.
pub trait Reasoner {
    /// One relevance score per object of `objects`, in the same order, for `role`.
    fn relevance(
        &self,
        instruction: &str,
        objects: &[SceneObject],
        role: Role,
    ) -> Result<Relevance>;
}

/// Predicts where to pick and where to place.
pub trait AffordanceModel {
    /// Pick probabilities over the heightmap cells.
    fn pick(
        &self,
        heightmap: &Heightmap,
        instruction: &str,
        attention: Option<&AttentionMap>,
    ) -> Result<PickHeatmap>;

    /// Place probabilities over rotations and cells, given the pick cell
    /// (the transport crop is taken around it).
    fn place(
        &self,
        heightmap: &Heightmap,
        instruction: &str,
        attention: Option<&AttentionMap>,
        pick: Pixel,
    ) -> Result<PlaceHeatmap>;

    /// The relations the model grounds (what it was trained on); by
    /// default the middle task's alone. A policy refuses an instruction of
    /// any other relation ([`crate::Refusal::UntrainedRelation`]).
    fn relations(&self) -> Vec<Relation> {
        vec![Relation::Middle]
    }
}

/// Maps an observation to a pick-and-place action.
pub trait Policy {
    /// Decides one action. `&mut self` lets a policy keep caches between calls.
    fn act(&mut self, observation: &Observation) -> Result<Action>;
}
