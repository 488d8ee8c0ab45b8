//! An affordance model as a [`Policy`]: CLIPort, and CLIPort with the
//! oracle attention map.

use std::borrow::Cow;

use ssr_core::{
    Action, AffordanceModel, AttentionMap, Error, Heightmap, ObjectLabel, Observation,
    ParsedInstruction, PickHeatmap, Pixel, PlaceHeatmap, Policy, Pose, Refusal, Result,
    SceneObject,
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

    /// The whole decision (heatmaps, cells, poses) for `observation` given
    /// its attention map.
    pub fn decide_with(
        &self,
        observation: &Observation,
        attention: Option<&AttentionMap>,
    ) -> Result<AffordanceDecision> {
        decide(&self.model, &denoised(observation), attention)
    }

    /// The action for `observation` given its attention map.
    pub fn act_with(
        &self,
        observation: &Observation,
        attention: Option<&AttentionMap>,
    ) -> Result<Action> {
        Ok(self.decide_with(observation, attention)?.action)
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
    /// The instruction as parsed (its canonical wording is what the model read).
    pub instruction: ParsedInstruction,
}

impl AffordanceDecision {
    /// The pick heatmap's peak probability (its value at the chosen cell).
    pub fn pick_peak(&self) -> f32 {
        self.pick.probs[(self.pick_cell.row, self.pick_cell.col)]
    }

    /// The place heatmap's peak probability (its value at the chosen
    /// rotation and cell).
    pub fn place_peak(&self) -> f32 {
        let (r, cell) = self.place_cell;
        self.place.probs[r][(cell.row, cell.col)]
    }
}

/// The observation with a noisy sensor's table re-levelled and its spikes
/// filtered ([`ssr_geometry::denoise_heights`]); a noiseless one is
/// borrowed as it is. Every policy reads its heightmap through this.
pub fn denoised(observation: &Observation) -> Cow<'_, Observation> {
    match ssr_geometry::denoise_heights(&observation.heightmap) {
        Cow::Borrowed(_) => Cow::Borrowed(observation),
        Cow::Owned(heightmap) => Cow::Owned(Observation {
            heightmap,
            instruction: observation.instruction.clone(),
            ground_truth: observation.ground_truth.clone(),
        }),
    }
}

/// The refusal of a heightmap on which no object was found.
fn no_objects(heightmap: &Heightmap) -> Error {
    let heights = heightmap.height().as_slice();
    Refusal::NoObjects {
        observed_cells: heights.iter().filter(|&&h| h > 0.0).count(),
        cells: heights.len(),
    }
    .into()
}

/// The refusal of a heightmap on which a detector found no object
/// ([`Refusal::NoObjects`]).
pub fn require_detections<T>(heightmap: &Heightmap, detections: &[T]) -> Result<()> {
    if detections.is_empty() {
        return Err(no_objects(heightmap));
    }
    Ok(())
}

/// Refuses an instruction whose pick or reference names an object that
/// none of `objects` is ([`Refusal::ReferentNotFound`]), when the detector
/// reports what its objects are: every object carries a label (kind and
/// colour). A phrase matches an object of its kind (when it names one) and
/// its colour (when it names one); directions are left to the reasoner.
/// Objects without labels say nothing of colour, so with any unlabelled
/// object the check passes.
pub fn require_referents(instruction: &ParsedInstruction, objects: &[SceneObject]) -> Result<()> {
    let Some(labels) = objects
        .iter()
        .map(|o| o.label.as_ref())
        .collect::<Option<Vec<_>>>()
    else {
        return Ok(());
    };
    let phrases = instruction.pick.iter().chain(&instruction.references);
    for phrase in phrases {
        let matches = |label: &&ObjectLabel| {
            phrase.kind.is_none_or(|k| k == label.kind)
                && phrase.color.as_ref().is_none_or(|c| *c == label.color)
        };
        if !labels.iter().any(matches) {
            let mut found: Vec<String> = labels
                .iter()
                .map(|l| format!("{} {}", l.color, l.kind.noun()))
                .collect();
            found.sort();
            found.dedup();
            return Err(Refusal::ReferentNotFound {
                phrase: phrase.render(),
                detail: format!(
                    "the {} detected objects are: {}",
                    labels.len(),
                    found.join(", ")
                ),
            }
            .into());
        }
    }
    Ok(())
}

/// Height above the table from which a heightmap cell counts as an object
/// surface for [`require_objects`] (a quarter of the 0.04 m block).
pub const SURFACE_MIN_HEIGHT_M: f32 = 0.01;

/// Refuses a heightmap with nothing on the table ([`Refusal::NoObjects`]):
/// no cell higher than [`SURFACE_MIN_HEIGHT_M`] (all depth invalid, a
/// camera pointing elsewhere, an empty table).
pub fn require_objects(heightmap: &Heightmap) -> Result<()> {
    if !heightmap
        .height()
        .as_slice()
        .iter()
        .any(|&h| h > SURFACE_MIN_HEIGHT_M)
    {
        return Err(no_objects(heightmap));
    }
    Ok(())
}

/// Parses an instruction the way every policy must before acting: it
/// names something known ([`Refusal::UnknownWords`]) and has an object to
/// pick and a reference ([`Refusal::Incomplete`]). Returns the parse and
/// its canonical wording.
pub fn parse_instruction(text: &str) -> Result<(ParsedInstruction, String)> {
    let parsed = ParsedInstruction::parse(text)?;
    let canonical = parsed.canonical()?;
    Ok((parsed, canonical))
}

/// CLIPort's `act`: pick at the pick heatmap's argmax, place at the place
/// heatmap's argmax given that pick.
///
/// Refuses, with [`Error::Refused`], an instruction that
/// [`parse_instruction`] rejects and a heightmap that [`require_objects`]
/// rejects. The model reads the instruction's canonical wording.
pub fn decide<M: AffordanceModel + ?Sized>(
    model: &M,
    observation: &Observation,
    attention: Option<&AttentionMap>,
) -> Result<AffordanceDecision> {
    let instruction = parse_instruction(&observation.instruction)?;
    require_objects(&observation.heightmap)?;
    act_on(model, &observation.heightmap, instruction, attention)
}

/// [`decide`]'s work once its checks have passed: `instruction` is what
/// [`parse_instruction`] returned, and the model reads its canonical
/// wording. For a caller that has parsed and checked already (the cascade).
pub fn act_on<M: AffordanceModel + ?Sized>(
    model: &M,
    hm: &Heightmap,
    (instruction, text): (ParsedInstruction, String),
    attention: Option<&AttentionMap>,
) -> Result<AffordanceDecision> {
    let pick = model.pick(hm, &text, attention)?;
    let pick_cell = pick.argmax();
    let place = model.place(hm, &text, attention, pick_cell)?;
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
        instruction,
    })
}

impl<M: AffordanceModel> Policy for AffordancePolicy<M> {
    fn act(&mut self, observation: &Observation) -> Result<Action> {
        let attention = self.attention_map(observation)?;
        self.act_with(observation, attention.as_ref())
    }
}
