//! An affordance model as a [`Policy`]: CLIPort, and CLIPort with the
//! oracle attention map.

use ssr_core::{
    Action, AffordanceModel, AttentionMap, Error, Heightmap, Observation, PickHeatmap, Pixel,
    PlaceHeatmap, Policy, Pose, Result,
};

use crate::data::{oracle_attention, AttentionSource};

/// Picks at the pick heatmap's argmax and places at the place heatmap's
/// argmax (CLIPort's `act`), with the attention map that `attention` says.
#[derive(Debug, Clone)]
pub struct AffordancePolicy<M> {
    /// The affordance model.
    pub model: M,
    /// Where its attention map comes from ([`AttentionSource::Oracle`]
    /// reads the observation's ground-truth objects).
    pub attention: AttentionSource,
}

/// The world pose at the centre of `cell`, on the observed surface.
pub fn cell_pose(heightmap: &Heightmap, cell: Pixel, yaw_rad: f64) -> Result<Pose> {
    let position = heightmap.pixel_to_world(cell).ok_or_else(|| {
        Error::invalid_argument(
            "heatmap argmax",
            format!("{cell:?} is outside the heightmap"),
        )
    })?;
    Ok(Pose { position, yaw_rad })
}

impl<M: AffordanceModel> AffordancePolicy<M> {
    /// The attention map for `observation`, if this policy uses one.
    pub fn attention_map(&self, observation: &Observation) -> Result<Option<AttentionMap>> {
        match self.attention {
            AttentionSource::None => Ok(None),
            AttentionSource::Oracle => {
                let objects = observation.ground_truth.as_ref().ok_or_else(|| {
                    Error::invalid_argument(
                        "observation",
                        "the oracle attention map needs the ground-truth objects, and this \
                         observation has none",
                    )
                })?;
                Ok(Some(oracle_attention(&observation.heightmap, objects)?))
            }
        }
    }

    /// The action for `observation` given its attention map.
    pub fn act_with(
        &self,
        observation: &Observation,
        attention: Option<&AttentionMap>,
    ) -> Result<Action> {
        Ok(decide(&self.model, observation, attention)?.action)
    }
}

/// An affordance model's decision with the heatmaps it came from.
#[derive(Debug, Clone)]
pub struct AffordanceDecision {
    /// The pick probabilities.
    pub pick: PickHeatmap,
    /// The place probabilities (crop at the chosen pick cell).
    pub place: PlaceHeatmap,
    /// The chosen pick cell.
    pub pick_cell: Pixel,
    /// The chosen place rotation index and cell.
    pub place_cell: (usize, Pixel),
    /// The poses.
    pub action: Action,
}

/// CLIPort's `act`: pick at the pick heatmap's argmax, place at the place
/// heatmap's argmax given that pick.
pub fn decide<M: AffordanceModel + ?Sized>(
    model: &M,
    observation: &Observation,
    attention: Option<&AttentionMap>,
) -> Result<AffordanceDecision> {
    let hm = &observation.heightmap;
    let text = &observation.instruction;
    let pick = model.pick(hm, text, attention)?;
    let pick_cell = pick.argmax();
    let place = model.place(hm, text, attention, pick_cell)?;
    let (r, cell) = place.argmax();
    // Crop r is the pick region turned by world yaw -r * bin, so the block
    // turns by -rotation_rad(r) (CLIPort's sign chain).
    let action = Action {
        pick: cell_pose(hm, pick_cell, 0.0)?,
        place: cell_pose(hm, cell, -place.rotation_rad(r))?,
    };
    Ok(AffordanceDecision {
        pick,
        place,
        pick_cell,
        place_cell: (r, cell),
        action,
    })
}

impl<M: AffordanceModel> Policy for AffordancePolicy<M> {
    fn act(&mut self, observation: &Observation) -> Result<Action> {
        let attention = self.attention_map(observation)?;
        self.act_with(observation, attention.as_ref())
    }
}
