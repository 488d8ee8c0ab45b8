//! The cascade as a [`Policy`]: detector -> reasoner -> fusion ->
//! affordance -> poses.

use ssr_affordance::{decide, AffordanceDecision};
use ssr_core::{
    Action, AffordanceModel, AttentionMap, Detector, Observation, Policy, Reasoner, Relevance,
    Result, Role, SceneObject,
};
use ssr_fusion::{fuse, Selection};

/// Everything one decision of the cascade produced, for explanations.
#[derive(Debug, Clone)]
pub struct CascadeDecision {
    /// The detected objects.
    pub objects: Vec<SceneObject>,
    /// The reasoner's `place` relevance per object.
    pub relevance: Relevance,
    /// The fused attention map (and the selected ids).
    pub attention: AttentionMap,
    /// The affordance stage's heatmaps, cells and poses.
    pub affordance: AffordanceDecision,
}

impl CascadeDecision {
    /// True when the selected objects are exactly the objects of `truth`
    /// holding `role`, matched by centre within `tolerance_m` (detected
    /// objects carry their own ids, so they are matched by place).
    pub fn selects_exactly(
        &self,
        truth: &[SceneObject],
        role: Role,
        grid: &ssr_core::HeightmapGrid,
        tolerance_m: f64,
    ) -> bool {
        let near = |a: &SceneObject, b: &SceneObject| {
            let (p, q) = (grid.pixel_to_world(a.center), grid.pixel_to_world(b.center));
            (p - q).norm() <= tolerance_m
        };
        let selected: Vec<&SceneObject> = self
            .objects
            .iter()
            .filter(|o| self.attention.selected.contains(&o.id))
            .collect();
        let relevant: Vec<&SceneObject> = truth.iter().filter(|o| o.has_role(role)).collect();
        selected.len() == relevant.len()
            && relevant
                .iter()
                .all(|r| selected.iter().filter(|s| near(r, s)).count() == 1)
    }
}

/// The paper's agent: the detector's objects scored by the reasoner
/// (`place` role), the selected objects fused into the attention map, and
/// the affordance model's argmax pick and place.
#[derive(Debug, Clone)]
pub struct CascadePolicy<D, R, A> {
    /// Finds the objects.
    pub detector: D,
    /// Scores them.
    pub reasoner: R,
    /// Predicts pick and place from the heightmap and attention map.
    pub affordance: A,
    /// How scores become a selection (the paper: above the mean).
    pub selection: Selection,
}

impl<D: Detector, R: Reasoner, A: AffordanceModel> CascadePolicy<D, R, A> {
    /// One decision with everything it went through.
    pub fn decide(&self, observation: &Observation) -> Result<CascadeDecision> {
        let objects = self.detector.detect(observation)?;
        let relevance = self
            .reasoner
            .relevance(&observation.instruction, &objects, Role::Place)?;
        let attention = fuse(&observation.heightmap, &objects, &relevance, self.selection)?;
        let affordance = decide(&self.affordance, observation, Some(&attention))?;
        Ok(CascadeDecision {
            objects,
            relevance,
            attention,
            affordance,
        })
    }
}

impl<D: Detector, R: Reasoner, A: AffordanceModel> Policy for CascadePolicy<D, R, A> {
    fn act(&mut self, observation: &Observation) -> Result<Action> {
        Ok(self.decide(observation)?.affordance.action)
    }
}
