//! An affordance model as a [`Policy`]: CLIPort, and CLIPort with the
//! oracle attention map.

use std::borrow::Cow;

use ssr_core::color_match::{self, ColorGroups, Naming};
use ssr_core::naming_calibration::{format_p, GapCalibration};
use ssr_core::request::{Distance, Referring, Request};
use ssr_core::word_colors::WordColors;
use ssr_core::{
    Action, AffordanceModel, AttentionMap, Error, FloatImage, Heightmap, HeightmapGrid, ObjectKind,
    Observation, ParsedInstruction, PickHeatmap, Pixel, PlaceHeatmap, Policy, Pose, Refusal,
    Result, SceneObject,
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
    /// The instruction as the middle task's parser reads it.
    pub instruction: ParsedInstruction,
    /// The wording the model read: the canonical one of the instruction's
    /// relation.
    pub text: String,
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

    /// The decision's confidence: the lower of the two peaks. A pick or a
    /// place spread thin over the table (the model saw nothing it knows)
    /// has a low peak.
    pub fn confidence(&self) -> f32 {
        self.pick_peak().min(self.place_peak())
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

/// How far (metres) the object a direction picks must lead the next one of
/// its colour and kind along that direction's axis: below it the
/// reference is ambiguous to a person ([`Refusal::Ambiguous`]). Half the
/// task generator's 0.04 m, so that detection noise on a valid scene does
/// not refuse it.
pub const MIN_DIRECTION_LEAD_M: f64 = 0.02;

/// What a detection is, as far as the detector or the ground truth says.
struct Identity<'a> {
    object: &'a SceneObject,
    kind: ObjectKind,
    /// The ground truth's colour name, when labelled.
    label_color: Option<&'a str>,
}

/// Refuses an instruction whose pick or reference does not name exactly
/// one detected object, when the objects say what they are (a ground-truth
/// label, or a detector's measured [`ssr_core::Appearance`]):
///
/// - [`Refusal::ReferentNotFound`]: no object has the phrase's kind and
///   colour;
/// - [`Refusal::Ambiguous`]: several have, and the phrase names no
///   direction (and its colour word does not name one of them surely and
///   the rest only possibly,
///   [`ssr_core::color_match::ColorGroups::sole_sure`]), or its
///   direction's extreme object leads the next by less than
///   [`MIN_DIRECTION_LEAD_M`] (unless the objects it ties with are ones
///   its colour word names only possibly, and the one it names surely
///   leads the other sure ones by that much).
///
/// A label names its object's colour exactly. A measured colour is
/// compared with the colour of the phrase's word
/// ([`ssr_core::word_colors::WordColors::shipped`]: the colour measured
/// for a seen colour's word, the lexicon's for any other) under `naming`'s
/// margin and spread ([`ssr_core::color_match::Naming`]). An object that says nothing of what it is (a
/// custom detector's) passes the check for every phrase.
pub fn require_referents(
    instruction: &ParsedInstruction,
    objects: &[SceneObject],
    grid: &HeightmapGrid,
    naming: &Naming,
) -> Result<()> {
    let phrases: Vec<Referring> = instruction
        .pick
        .iter()
        .chain(&instruction.references)
        .map(|p| Referring {
            color: p.color.clone(),
            kind: p.kind,
            direction: p.direction.clone(),
            anchor: None,
            ordinal: None,
        })
        .collect();
    require_phrases(&phrases, objects, grid, naming).map(|_| ())
}

/// [`require_referents`] for an instruction of any relation: the pick, each
/// reference and each anchor must name exactly one detected object. A
/// phrase measured from an anchor (`the red block nearest the blue bowl`)
/// chooses among the objects of its colour and kind by their distance to
/// the anchor's object, and is [`Refusal::Ambiguous`] when the nearest (or
/// farthest) leads the next by less than [`MIN_DIRECTION_LEAD_M`].
///
/// ```
/// use ssr_affordance::require_request_referents;
/// use ssr_core::color_match::Naming;
/// use ssr_core::request::Request;
/// use ssr_core::{Grid, HeightmapGrid, ObjectKind, ObjectLabel, SceneObject};
///
/// let grid = HeightmapGrid::ravens();
/// let labelled = |id: u32, kind: ObjectKind, color: &str, x: f64, y: f64| {
///     let (h, w) = grid.shape();
///     let cell = grid.world_to_pixel_clamped(&nalgebra::Point2::new(x, y));
///     SceneObject::new(id, Grid::new(h, w, true), cell, Grid::new(2, 2, [0u8; 3]))
///         .unwrap()
///         .with_label(ObjectLabel { kind, color: color.into(), roles: vec![] })
/// };
/// let objects = [
///     labelled(1, ObjectKind::Block, "brown", 0.40, 0.00),
///     labelled(2, ObjectKind::Block, "brown", 0.60, 0.20),
///     labelled(3, ObjectKind::Bowl, "red", 0.45, 0.05),
///     labelled(4, ObjectKind::Block, "green", 0.55, -0.20),
/// ];
/// let ask = |text: &str| require_request_referents(&Request::parse(text).unwrap(), &objects, &grid, &Naming::default());
/// ask("put the brown block nearest the red bowl behind the green block").unwrap();
/// // Two brown blocks and nothing to choose between them.
/// let refused = ask("put the brown block behind the green block").unwrap_err();
/// assert!(refused.to_string().contains("brown block"), "{refused}");
/// ```
pub fn require_request_referents(
    request: &Request,
    objects: &[SceneObject],
    grid: &HeightmapGrid,
    naming: &Naming,
) -> Result<()> {
    resolve_request_referents(request, objects, grid, naming).map(|_| ())
}

/// [`require_request_referents`], returning the id of the detection each
/// phrase names: the pick's first, then the references' in order. `None`
/// when the detections say nothing of what they are (a custom detector's),
/// so that no phrase can be resolved.
pub fn resolve_request_referents(
    request: &Request,
    objects: &[SceneObject],
    grid: &HeightmapGrid,
    naming: &Naming,
) -> Result<Option<Vec<u32>>> {
    let phrases: Vec<Referring> = std::iter::once(&request.pick)
        .chain(&request.references)
        .cloned()
        .collect();
    require_phrases(&phrases, objects, grid, naming)
}

/// The id of the detection each phrase names (the checks of
/// [`require_request_referents`]), for phrases that are not a relation's
/// (the block of a step to a table region); `None` when the detections say
/// nothing of what they are.
pub fn resolve_phrases(
    phrases: &[Referring],
    objects: &[SceneObject],
    grid: &HeightmapGrid,
    naming: &Naming,
) -> Result<Option<Vec<u32>>> {
    require_phrases(phrases, objects, grid, naming)
}

fn require_phrases(
    phrases: &[Referring],
    objects: &[SceneObject],
    grid: &HeightmapGrid,
    naming: &Naming,
) -> Result<Option<Vec<u32>>> {
    with_referents(phrases, objects, grid, naming, |referents| {
        phrases
            .iter()
            .map(|phrase| referents.resolve(phrase).map(|id| id.object.id))
            .collect::<Result<Vec<u32>>>()
    })
}

/// Every detection whose kind and colour `phrase` names, whatever its form
/// (a set step's blocks, the bowls they may go in), in the order of
/// `objects`; the colours named as [`resolve_phrases`] names them for the
/// words of `context` (every phrase of the step, `phrase` among them).
/// `None` when a detection does not say what it is.
///
/// ```
/// use ssr_affordance::detections_named;
/// use ssr_core::color_match::Naming;
/// use ssr_core::request::Referring;
/// use ssr_core::{Grid, HeightmapGrid, ObjectKind, ObjectLabel, Pixel, RgbImage, SceneObject};
///
/// let grid = HeightmapGrid::ravens();
/// let object = |id: u32, color: &str, col: usize| -> ssr_core::Result<SceneObject> {
///     let mut mask = Grid::new(160, 320, false);
///     mask[(80, col)] = true;
///     let label = ObjectLabel { kind: ObjectKind::Block, color: color.into(), roles: vec![] };
///     let patch = RgbImage::new(8, 8, [0, 0, 0]);
///     Ok(SceneObject::new(id, mask, Pixel { row: 80, col }, patch)?.with_label(label))
/// };
/// let objects = [object(1, "red", 40)?, object(2, "blue", 120)?, object(3, "red", 200)?];
/// let red = Referring {
///     color: Some("red".into()),
///     kind: Some(ObjectKind::Block),
///     direction: None,
///     anchor: None,
///     ordinal: None,
/// };
/// assert_eq!(detections_named(&red, &[red.clone()], &objects, &grid, &Naming::default())?, Some(vec![1, 3]));
/// # Ok::<(), ssr_core::Error>(())
/// ```
pub fn detections_named(
    phrase: &Referring,
    context: &[Referring],
    objects: &[SceneObject],
    grid: &HeightmapGrid,
    naming: &Naming,
) -> Result<Option<Vec<u32>>> {
    with_referents(context, objects, grid, naming, |referents| {
        let of_kind: Vec<&Identity> = referents
            .identities
            .iter()
            .filter(|id| phrase.kind.is_none_or(|k| k == id.kind))
            .collect();
        let named = match &phrase.color {
            None => of_kind,
            Some(color) => color_matches(color, phrase.kind, &of_kind, &referents.groups),
        };
        Ok(named.iter().map(|id| id.object.id).collect())
    })
}

/// Runs `f` on the referents of `objects` named for the colour words of
/// `phrases`; `None` when a detection does not say what it is.
fn with_referents<T>(
    phrases: &[Referring],
    objects: &[SceneObject],
    grid: &HeightmapGrid,
    naming: &Naming,
    f: impl FnOnce(&Referents) -> Result<T>,
) -> Result<Option<T>> {
    let Some(identities) = objects
        .iter()
        .map(|o| match (&o.label, &o.appearance) {
            (Some(l), _) => Some(Identity {
                object: o,
                kind: l.kind,
                label_color: Some(l.color.as_str()),
            }),
            (None, Some(a)) => Some(Identity {
                object: o,
                kind: a.kind,
                label_color: None,
            }),
            (None, None) => None,
        })
        .collect::<Option<Vec<_>>>()
    else {
        return Ok(None);
    };
    let mut words: Vec<(&str, Option<ObjectKind>)> = Vec::new();
    for p in phrases {
        p.push_color_words(&mut words);
    }
    let vocabulary = color_match::vocabulary(words.iter().map(|(c, _)| *c));
    words.truncate(6);
    let unlabelled: Vec<&SceneObject> = identities
        .iter()
        .filter(|id| id.label_color.is_none())
        .map(|id| id.object)
        .collect();
    let referents = Referents {
        identities: &identities,
        groups: ColorGroups::new(&unlabelled, &words, &vocabulary, naming),
        vocabulary: &vocabulary,
        grid,
        margin: naming.margin,
        colors: naming.colors(),
        min_light: naming.min_light,
    };
    f(&referents).map(Some)
}

/// The detections a phrase may name, and what naming needs.
struct Referents<'a> {
    identities: &'a [Identity<'a>],
    groups: ColorGroups,
    vocabulary: &'a [&'a str],
    grid: &'a HeightmapGrid,
    margin: f32,
    colors: &'a WordColors,
    /// [`Naming::min_light`]: how the refusal names a detection.
    min_light: f32,
}

impl<'a> Referents<'a> {
    /// The one detection `phrase` names, or the refusal saying why none is.
    fn resolve(&self, phrase: &Referring) -> Result<&'a Identity<'a>> {
        let of_kind: Vec<&Identity> = self
            .identities
            .iter()
            .filter(|id| phrase.kind.is_none_or(|k| k == id.kind))
            .collect();
        let matches = match &phrase.color {
            None => of_kind.clone(),
            Some(color) => color_matches(color, phrase.kind, &of_kind, &self.groups),
        };
        let ambiguous = |detail: String| -> Error {
            Refusal::Ambiguous {
                phrase: phrase.render(),
                matches: matches.len(),
                detail,
            }
            .into()
        };
        // An anchor must name one object whatever else tells the
        // candidates apart.
        let anchor = match &phrase.anchor {
            Some((distance, anchor)) => Some((distance, anchor, self.resolve(anchor)?)),
            None => None,
        };
        if let (Some((k, side)), false) = (&phrase.ordinal, matches.is_empty()) {
            return self.ordinal(phrase, &matches, *k, side);
        }
        match (matches.as_slice(), &phrase.direction, anchor) {
            ([], _, _) => {
                let mut found: Vec<String> = self
                    .identities
                    .iter()
                    .map(|id| id.describe(self.vocabulary, self.colors, self.min_light))
                    .collect();
                found.sort();
                found.dedup();
                // The group the colour word came nearest to naming.
                let nearest = phrase
                    .color
                    .as_deref()
                    .and_then(|c| self.groups.word(c, phrase.kind).map(|w| (c, w)))
                    .and_then(|(c, w)| {
                        let first = *self.groups.members.get(w.candidate?)?.first()?;
                        let id = self.identities.iter().find(|id| id.object.id == first)?;
                        let calibration = GapCalibration::shipped();
                        Some(format!(
                            "; the nearest is the {}, {:.1} farther from {c} than from its \
                             own colour word: {} that it is {c} (the naming margin {} \
                             stands for {})",
                            id.describe(self.vocabulary, self.colors, self.min_light),
                            w.gap,
                            format_p(calibration.probability(w.gap)),
                            self.margin,
                            format_p(calibration.probability(self.margin)),
                        ))
                    })
                    .unwrap_or_default();
                Err(Refusal::ReferentNotFound {
                    phrase: phrase.render(),
                    detail: format!(
                        "the {} detected objects are: {}{nearest}",
                        self.identities.len(),
                        found.join(", ")
                    ),
                }
                .into())
            }
            ([one], _, _) => Ok(one),
            (_, Some(direction), _) => {
                let score = |id: &Identity| {
                    let p = self.grid.pixel_to_world(id.object.center);
                    match direction.as_str() {
                        "front" => -p.x,
                        "back" => p.x,
                        "left" => p.y,
                        "right" => -p.y,
                        _ => f64::NAN,
                    }
                };
                let (best, lead) = ranked(&matches, score);
                if lead.is_nan() {
                    // An unknown direction word chooses nothing.
                    return Err(ambiguous(format!("`{direction}` is not a direction")));
                }
                if lead >= MIN_DIRECTION_LEAD_M {
                    return Ok(best);
                }
                // The extreme is a tie. Among the objects the colour word
                // names surely, one may still be the extreme: tied with
                // the overall extreme and leading the next sure one.
                self.surely_extreme(phrase, &matches, score(best), score)
                    .ok_or_else(|| {
                        ambiguous(format!(
                            "the {direction}most leads the next by {lead:.3} m, under \
                             {MIN_DIRECTION_LEAD_M} m"
                        ))
                    })
            }
            (_, None, Some((distance, anchor, anchor_object))) => {
                let from = self.grid.pixel_to_world(anchor_object.object.center);
                let sign = match distance {
                    Distance::Nearest => -1.0,
                    Distance::Farthest => 1.0,
                };
                let (best, lead) = ranked(&matches, |id| {
                    sign * (self.grid.pixel_to_world(id.object.center) - from).norm()
                });
                if lead < MIN_DIRECTION_LEAD_M {
                    let word = match distance {
                        Distance::Nearest => "nearest",
                        Distance::Farthest => "farthest",
                    };
                    return Err(ambiguous(format!(
                        "the {word} to the {} leads the next by {lead:.3} m, under \
                         {MIN_DIRECTION_LEAD_M} m",
                        anchor.render()
                    )));
                }
                Ok(best)
            }
            // Nothing else chooses: the one object the colour word names
            // surely, when it names others only possibly
            // (`ColorGroups::sole_sure`).
            (_, None, None) => phrase
                .color
                .as_deref()
                .and_then(|c| self.groups.sole_sure(c, phrase.kind))
                .and_then(|id| {
                    matches
                        .iter()
                        .find(|m| m.label_color.is_none() && m.object.id == id)
                })
                .copied()
                .ok_or_else(|| ambiguous("no direction chooses among them".to_string())),
        }
    }
}

impl<'a> Referents<'a> {
    /// Where `matches`' extreme by `score` (`extreme`) is a tie: the
    /// extreme of the matches that `phrase`'s colour word names surely
    /// ([`ColorGroups::named_surely`]; a labelled match is sure), when it
    /// lies within [`MIN_DIRECTION_LEAD_M`] of `extreme` and leads the next
    /// sure match by at least that. The objects it ties with are then
    /// named only possibly: one of a neighbouring colour that the light
    /// brought a hair nearer the word (a cyan block that reads blue).
    fn surely_extreme(
        &self,
        phrase: &Referring,
        matches: &[&'a Identity<'a>],
        extreme: f64,
        score: impl Fn(&Identity) -> f64,
    ) -> Option<&'a Identity<'a>> {
        let surely = self
            .groups
            .named_surely(phrase.color.as_deref()?, phrase.kind);
        let sure: Vec<&'a Identity<'a>> = matches
            .iter()
            .filter(|m| m.label_color.is_some() || surely.contains(&m.object.id))
            .copied()
            .collect();
        if sure.len() == matches.len() {
            return None;
        }
        let (best, lead) = match sure.as_slice() {
            [] => return None,
            [one] => (*one, f64::INFINITY),
            _ => ranked(&sure, &score),
        };
        (extreme - score(best) < MIN_DIRECTION_LEAD_M && lead >= MIN_DIRECTION_LEAD_M)
            .then_some(best)
    }

    /// The `k`th (1-based) of `matches` counted from `side`: refused when
    /// fewer than `k` match ([`Refusal::ReferentNotFound`]), or when the
    /// `k`th lies within [`MIN_DIRECTION_LEAD_M`] of a neighbour along the
    /// side's axis, so that the count could go either way
    /// ([`Refusal::Ambiguous`]).
    fn ordinal(
        &self,
        phrase: &Referring,
        matches: &[&'a Identity<'a>],
        k: u32,
        side: &str,
    ) -> Result<&'a Identity<'a>> {
        let key = |id: &Identity| {
            let p = self.grid.pixel_to_world(id.object.center);
            match side {
                "front" => -p.x,
                "back" => p.x,
                "left" => p.y,
                _ => -p.y,
            }
        };
        let mut sorted: Vec<(f64, &'a Identity<'a>)> =
            matches.iter().map(|id| (key(id), *id)).collect();
        sorted.sort_by(|a, b| b.0.total_cmp(&a.0));
        let k = k as usize;
        if k == 0 || k > sorted.len() {
            return Err(Refusal::ReferentNotFound {
                phrase: phrase.render(),
                detail: format!(
                    "{} detected object(s) match `{}`",
                    sorted.len(),
                    Referring {
                        ordinal: None,
                        ..phrase.clone()
                    }
                    .render()
                ),
            }
            .into());
        }
        let gap_before = (k > 1).then(|| sorted[k - 2].0 - sorted[k - 1].0);
        let gap_after = sorted.get(k).map(|next| sorted[k - 1].0 - next.0);
        let closest = gap_before
            .into_iter()
            .chain(gap_after)
            .fold(f64::INFINITY, f64::min);
        if closest < MIN_DIRECTION_LEAD_M {
            return Err(Refusal::Ambiguous {
                phrase: phrase.render(),
                matches: sorted.len(),
                detail: format!(
                    "counted from the {side}, the object lies {closest:.3} m from its \
                     neighbour, under {MIN_DIRECTION_LEAD_M} m"
                ),
            }
            .into());
        }
        Ok(sorted[k - 1].1)
    }
}

/// The object of `objects` (two or more) scoring highest by `score`, and
/// how far it leads the runner-up.
fn ranked<'a>(
    objects: &[&'a Identity<'a>],
    score: impl Fn(&Identity) -> f64,
) -> (&'a Identity<'a>, f64) {
    let mut scored: Vec<(f64, &'a Identity<'a>)> =
        objects.iter().map(|id| (score(id), *id)).collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    (scored[0].1, scored[0].0 - scored[1].0)
}

/// The objects of `candidates` that `color` names: labelled ones by their
/// label; measured ones by the colour group `groups` assigned to it.
fn color_matches<'a>(
    color: &str,
    kind: Option<ObjectKind>,
    candidates: &[&'a Identity<'a>],
    groups: &ColorGroups,
) -> Vec<&'a Identity<'a>> {
    let named = groups.named(color, kind);
    candidates
        .iter()
        .filter(|id| match id.label_color {
            Some(label) => label == color,
            None => named.contains(&id.object.id),
        })
        .copied()
        .collect()
}

impl Identity<'_> {
    /// `red block`: the label's colour, or the nearest word of
    /// `vocabulary` to the measured one by the words' `colors`, seen in as
    /// little as `min_light` of the light.
    fn describe(&self, vocabulary: &[&str], colors: &WordColors, min_light: f32) -> String {
        let color = match (self.label_color, &self.object.appearance) {
            (Some(c), _) => c,
            (None, Some(a)) => a
                .nearest_color_in_shade(vocabulary.iter().copied(), colors, min_light)
                .unwrap_or("unnamed"),
            (None, None) => "unnamed",
        };
        format!("{color} {}", self.kind.noun())
    }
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

/// An instruction read for a model: the program the reader made of it
/// ([`ssr_language::read`]), its one step as the referent checks' request,
/// and the canonical wording the model reads.
#[derive(Debug, Clone)]
pub struct Reading {
    /// The program read (one step).
    pub program: ssr_language::Program,
    /// Its step's relation, pick and references.
    pub request: Request,
    /// The canonical wording parsed as the middle task's parser reads it.
    pub instruction: ParsedInstruction,
    /// The canonical wording of the step's relation: what the models read.
    pub text: String,
}

/// Reads an instruction the way every policy must before acting: the
/// reader ([`ssr_language::read`]) takes every word or refuses; the program
/// must be one step that the stages ground ([`reading_of`]).
pub fn parse_instruction(text: &str) -> Result<(ParsedInstruction, String)> {
    parse_for(text, &[ssr_core::Relation::Middle])
}

/// [`parse_instruction`] for a model that grounds `relations`: a relation
/// outside them is refused ([`Refusal::UntrainedRelation`]). Returns the
/// canonical wording, parsed, and as text.
pub fn parse_for(
    text: &str,
    relations: &[ssr_core::Relation],
) -> Result<(ParsedInstruction, String)> {
    let reading = read_for(text, relations)?;
    Ok((reading.instruction, reading.text))
}

/// [`parse_for`] with everything the reading gave.
pub fn read_for(text: &str, relations: &[ssr_core::Relation]) -> Result<Reading> {
    reading_of(ssr_language::read(text)?, text, relations)
}

/// The reading of a program (read from `text`, or given by a caller, with
/// `text` what refusals quote): one step ([`ssr_language::single_step`])
/// that the stages ground ([`ssr_language::grounded_request`]), of a
/// relation in `relations`, every object of it named with a colour
/// ([`Refusal::Uncoloured`]: on this table colour tells objects apart).
pub fn reading_of(
    program: ssr_language::Program,
    text: &str,
    relations: &[ssr_core::Relation],
) -> Result<Reading> {
    let step = ssr_language::single_step(text, &program)?;
    let request = ssr_language::grounded_request(text, step)?;
    if !relations.contains(&request.relation) {
        return Err(Refusal::UntrainedRelation {
            text: text.to_string(),
            relation: request.relation.name().to_string(),
            trained: relations.iter().map(|r| r.name().to_string()).collect(),
        }
        .into());
    }
    let all = std::iter::once(&request.pick)
        .chain(&request.references)
        .flat_map(|r| std::iter::once(r).chain(r.anchor.as_ref().map(|(_, a)| a.as_ref())));
    if let Some(uncoloured) = all.clone().find(|p| p.color.is_none()) {
        return Err(Refusal::Uncoloured {
            text: text.to_string(),
            phrase: uncoloured.render(),
            unknown: Vec::new(),
        }
        .into());
    }
    let instruction = ParsedInstruction::parse(&request.text)?;
    Ok(Reading {
        text: request.text.clone(),
        program,
        request,
        instruction,
    })
}

/// The cell of `mask` nearest the centroid of its cells (a block's top
/// centre for a block's mask); `None` for an empty mask.
pub fn centroid_cell(mask: &ssr_core::Mask) -> Option<Pixel> {
    let (rows, cols) = mask.shape();
    let cells: Vec<(usize, usize)> = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| (r, c)))
        .filter(|&(r, c)| mask[(r, c)])
        .collect();
    let n = cells.len() as f64;
    let (sr, sc) = cells
        .iter()
        .fold((0.0, 0.0), |(a, b), &(r, c)| (a + r as f64, b + c as f64));
    let (cr, cc) = (sr / n, sc / n);
    let d = |p: &(usize, usize)| (p.0 as f64 - cr).powi(2) + (p.1 as f64 - cc).powi(2);
    cells
        .into_iter()
        .min_by(|a, b| d(a).total_cmp(&d(b)))
        .map(|(r, c)| Pixel::new(r, c))
}

/// CLIPort's `act`: pick at the pick heatmap's argmax, place at the place
/// heatmap's argmax given that pick.
///
/// Refuses, with [`Error::Refused`], an instruction that [`parse_for`]
/// rejects for the model's relations ([`AffordanceModel::relations`]) and a
/// heightmap that [`require_objects`] rejects. The model reads the
/// instruction's canonical wording.
pub fn decide<M: AffordanceModel + ?Sized>(
    model: &M,
    observation: &Observation,
    attention: Option<&AttentionMap>,
) -> Result<AffordanceDecision> {
    let instruction = parse_for(&observation.instruction, &model.relations())?;
    require_objects(&observation.heightmap)?;
    act_on(model, &observation.heightmap, instruction, attention)
}

/// [`decide`] for a program given instead of read from the observation's
/// instruction ([`reading_of`]; the instruction is only quoted by refusals).
pub fn decide_program<M: AffordanceModel + ?Sized>(
    model: &M,
    observation: &Observation,
    program: &ssr_language::Program,
    attention: Option<&AttentionMap>,
) -> Result<AffordanceDecision> {
    let reading = reading_of(
        program.clone(),
        &observation.instruction,
        &model.relations(),
    )?;
    require_objects(&observation.heightmap)?;
    act_on(
        model,
        &observation.heightmap,
        (reading.instruction, reading.text),
        attention,
    )
}

/// [`decide`]'s work once its checks have passed: `instruction` is what
/// [`parse_instruction`] returned, and the model reads its canonical
/// wording. For a caller that has parsed and checked already (the cascade).
pub fn act_on<M: AffordanceModel + ?Sized>(
    model: &M,
    hm: &Heightmap,
    instruction: (ParsedInstruction, String),
    attention: Option<&AttentionMap>,
) -> Result<AffordanceDecision> {
    act_within(model, hm, instruction, attention, None, None)
}

/// [`act_on`], with the pick restricted to `pick_region` when one is given
/// (the cells of the object a reasoner selected to pick): the pick
/// heatmap is zeroed outside it and renormalised, so the model still
/// chooses where on the object to pick, and its peak is the restricted
/// one; where the model put no mass on the region at all, the pick is the
/// region's cell nearest its centroid. A region with no cell of the
/// heatmap's shape is an error.
///
/// `place_weights` (one weight per cell, the heightmap's shape;
/// [`ssr_fusion::place_prior`]) multiply every rotation's place
/// probabilities, renormalised, before the argmax: the model still
/// chooses the cell and rotation, among those the weights leave. Weights
/// that leave no probability (all zero where the model placed any) leave
/// the heatmap as the model gave it.
pub fn act_within<M: AffordanceModel + ?Sized>(
    model: &M,
    hm: &Heightmap,
    (instruction, text): (ParsedInstruction, String),
    attention: Option<&AttentionMap>,
    pick_region: Option<&ssr_core::Mask>,
    place_weights: Option<&FloatImage>,
) -> Result<AffordanceDecision> {
    let mut pick = model.pick(hm, &text, attention)?;
    if let Some(region) = pick_region {
        if region.shape() != pick.probs.shape() || !region.as_slice().iter().any(|&m| m) {
            return Err(Error::shape_mismatch(
                "pick region",
                format!("a non-empty {:?} mask", pick.probs.shape()),
                format!("{:?}", region.shape()),
            ));
        }
        let probs = pick.probs.as_mut_slice();
        let mut inside = 0f32;
        for (p, &m) in probs.iter_mut().zip(region.as_slice()) {
            if m {
                inside += *p;
            } else {
                *p = 0.0;
            }
        }
        if inside > 0.0 {
            for p in probs.iter_mut() {
                *p /= inside;
            }
        } else {
            // The model put no mass on the region (its probabilities there
            // underflowed): the region's cell nearest its centroid, where a
            // suction cup on a block's top holds best.
            if let Some(c) = centroid_cell(region) {
                probs[c.row * region.shape().1 + c.col] = 1.0;
            }
        }
    }
    let pick_cell = pick.argmax();
    let mut place = model.place(hm, &text, attention, pick_cell)?;
    if let Some(weights) = place_weights {
        weigh_place(&mut place, weights)?;
    }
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
        text,
    })
}

/// Multiplies every rotation of `place` by `weights` and renormalises
/// ([`act_within`]).
fn weigh_place(place: &mut PlaceHeatmap, weights: &FloatImage) -> Result<()> {
    let shape = place.probs[0].shape();
    if weights.shape() != shape {
        return Err(Error::shape_mismatch(
            "place weights",
            format!("{shape:?} (the place heatmap)"),
            format!("{:?}", weights.shape()),
        ));
    }
    // The total first, so that weights leaving nothing leave the heatmap
    // untouched without a copy of it.
    let total: f64 = place
        .probs
        .iter()
        .flat_map(|map| map.as_slice().iter().zip(weights.as_slice()))
        .map(|(&p, &w)| f64::from(p * w))
        .sum();
    if total > 0.0 && total.is_finite() {
        for map in &mut place.probs {
            for (p, &w) in map.as_mut_slice().iter_mut().zip(weights.as_slice()) {
                *p = (f64::from(*p * w) / total) as f32;
            }
        }
    }
    Ok(())
}

impl<M: AffordanceModel> Policy for AffordancePolicy<M> {
    fn act(&mut self, observation: &Observation) -> Result<Action> {
        let attention = self.attention_map(observation)?;
        self.act_with(observation, attention.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ssr_core::{Grid, Relation};

    /// Uniform heatmaps, grounding the relations it is given.
    struct Uniform(Vec<Relation>);

    impl AffordanceModel for Uniform {
        fn pick(&self, hm: &Heightmap, _: &str, _: Option<&AttentionMap>) -> Result<PickHeatmap> {
            let (rows, cols) = hm.height().shape();
            Ok(PickHeatmap {
                probs: Grid::new(rows, cols, 1.0 / (rows * cols) as f32),
            })
        }

        fn place(
            &self,
            hm: &Heightmap,
            _: &str,
            _: Option<&AttentionMap>,
            _: Pixel,
        ) -> Result<PlaceHeatmap> {
            let (rows, cols) = hm.height().shape();
            PlaceHeatmap::new(vec![Grid::new(rows, cols, 1.0 / (rows * cols) as f32)])
        }

        fn relations(&self) -> Vec<Relation> {
            self.0.clone()
        }
    }

    fn observation(instruction: &str) -> Observation {
        let grid = HeightmapGrid::ravens();
        let mut height = Grid::new(grid.rows(), grid.cols(), 0.0f32);
        height[(100, 80)] = 0.04;
        Observation {
            instruction: instruction.into(),
            heightmap: Heightmap::new(grid, Grid::new(grid.rows(), grid.cols(), [0; 3]), height)
                .unwrap_or_else(|e| panic!("{e}")),
            ground_truth: None,
        }
    }

    fn kind(model: &Uniform, text: &str) -> std::result::Result<String, &'static str> {
        match decide(model, &observation(text), None) {
            Ok(d) => Ok(d.text),
            Err(Error::Refused(r)) => Err(r.kind()),
            Err(e) => panic!("{text}: {e}"),
        }
    }

    #[test]
    fn a_model_acts_on_the_relations_it_was_trained_on_and_refuses_the_rest() {
        let left = "Move the red cube left of the blue bowl.";
        let middle = "put the red block between the blue bowl and the green block";
        // The middle task's model reads every relation and refuses those
        // it was not trained on.
        let plain = Uniform(vec![Relation::Middle]);
        assert_eq!(kind(&plain, left), Err("untrained_relation"));
        assert_eq!(
            kind(&plain, middle).as_deref(),
            Ok("pick the red block in the middle of green block and blue bowl")
        );
        // A model of two relations reads both, canonically, and refuses a third.
        let two = Uniform(vec![Relation::Middle, Relation::LeftOf]);
        assert_eq!(
            kind(&two, left).as_deref(),
            Ok("put the red block to the left of the blue bowl")
        );
        assert_eq!(kind(&two, middle), kind(&plain, middle));
        assert_eq!(
            kind(&two, "put the red block in the blue bowl"),
            Err("untrained_relation")
        );
        assert_eq!(
            kind(&two, "put the red block next to the blue bowl"),
            Err("unknown_relation")
        );
    }

    /// Place weights choose among the model's cells (a uniform heatmap
    /// lands on the weights' peak), are renormalised, leave the heatmap as
    /// it was when they leave no probability, and must have its shape.
    #[test]
    fn place_weights_choose_among_the_models_cells() {
        let model = Uniform(vec![Relation::Middle]);
        let o = observation("put the red block between the blue bowl and the green block");
        let parsed = || parse_for(&o.instruction, &model.relations()).unwrap();
        let hm = &o.heightmap;
        let (rows, cols) = hm.height().shape();
        let peak = Pixel::new(200, 37);
        let weights = Grid::from_fn(rows, cols, |p| {
            let d2 = (p.row as f32 - 200.0).powi(2) + (p.col as f32 - 37.0).powi(2);
            (-d2 / 8.0).exp()
        });
        let d = act_within(&model, hm, parsed(), None, None, Some(&weights)).unwrap();
        assert_eq!(d.place_cell, (0, peak));
        let world = hm.pixel_to_world(peak).unwrap();
        assert!((d.action.place.position - world).norm() < 1e-12);
        let total: f32 = d.place.probs[0].as_slice().iter().sum();
        assert!((total - 1.0).abs() < 1e-4, "{total}");
        assert!(d.place_peak() > 100.0 / (rows * cols) as f32);
        // Zero weights: the model's own argmax (its first cell, all equal).
        let zero = Grid::new(rows, cols, 0.0f32);
        let d = act_within(&model, hm, parsed(), None, None, Some(&zero)).unwrap();
        assert_eq!(d.place_cell, (0, Pixel::new(0, 0)));
        assert!((d.place_peak() - 1.0 / (rows * cols) as f32).abs() < 1e-12);
        let small = Grid::new(4, 4, 1.0f32);
        let e = act_within(&model, hm, parsed(), None, None, Some(&small)).unwrap_err();
        assert!(e.to_string().contains("place weights"), "{e}");
    }

    /// A labelled object at world `(x, y)` on the Ravens grid.
    fn at(id: u32, kind: ObjectKind, color: &str, x: f64, y: f64) -> SceneObject {
        let grid = HeightmapGrid::ravens();
        let cell = grid.world_to_pixel_clamped(&nalgebra::Point2::new(x, y));
        SceneObject::new(
            id,
            Grid::new(grid.rows(), grid.cols(), true),
            cell,
            Grid::new(2, 2, [0u8; 3]),
        )
        .unwrap_or_else(|e| panic!("{e}"))
        .with_label(ssr_core::ObjectLabel {
            kind,
            color: color.into(),
            roles: vec![],
        })
    }

    fn referents(text: &str, objects: &[SceneObject]) -> std::result::Result<(), String> {
        let request = Request::parse(text).unwrap_or_else(|e| panic!("{text}: {e}"));
        match require_request_referents(
            &request,
            objects,
            &HeightmapGrid::ravens(),
            &Naming::default(),
        ) {
            Ok(()) => Ok(()),
            Err(Error::Refused(r)) => Err(format!("{}: {r}", r.kind())),
            Err(e) => panic!("{text}: {e}"),
        }
    }

    /// A phrase measured from an anchor names its object when the nearest
    /// (farthest) leads by the margin, and is refused as ambiguous when it
    /// does not; an anchor that names nothing, or names several without a
    /// direction, is refused too.
    #[test]
    fn anchored_referents_need_a_lead_and_an_anchor() {
        let (block, bowl) = (ObjectKind::Block, ObjectKind::Bowl);
        // Brown blocks 0.05 m and 0.20 m from the red bowl.
        let clear = [
            at(1, block, "brown", 0.45, 0.10),
            at(2, block, "brown", 0.60, 0.10),
            at(3, bowl, "red", 0.40, 0.10),
            at(4, block, "green", 0.50, -0.25),
        ];
        let nearest = "put the brown block nearest the red bowl behind the green block";
        let farthest = "put the brown block farthest from the red bowl behind the green block";
        assert_eq!(referents(nearest, &clear), Ok(()));
        assert_eq!(referents(farthest, &clear), Ok(()));
        let plain = referents("put the brown block behind the green block", &clear);
        assert!(
            plain.as_ref().is_err_and(|e| e.starts_with("ambiguous")),
            "{plain:?}"
        );
        // 0.050 m and 0.065 m: a lead of 0.015 m, under the 0.02 m margin.
        let close = [
            at(1, block, "brown", 0.45, 0.10),
            at(2, block, "brown", 0.40, 0.165),
            at(3, bowl, "red", 0.40, 0.10),
            at(4, block, "green", 0.50, -0.25),
        ];
        let refused = referents(nearest, &close).unwrap_err();
        assert!(
            refused.starts_with("ambiguous") && refused.contains("nearest"),
            "{refused}"
        );
        // No purple bowl to measure from.
        let absent = "put the brown block nearest the purple bowl behind the green block";
        let refused = referents(absent, &clear).unwrap_err();
        assert!(
            refused.starts_with("referent_not_found") && refused.contains("purple"),
            "{refused}"
        );
        // With one brown block the anchor is still checked.
        let refused = referents(absent, &clear[1..]).unwrap_err();
        assert!(refused.starts_with("referent_not_found"), "{refused}");
        // Two red bowls and no direction: the anchor itself is ambiguous.
        let mut two_bowls = clear.to_vec();
        two_bowls.push(at(5, bowl, "red", 0.70, 0.30));
        let refused = referents(nearest, &two_bowls).unwrap_err();
        assert!(
            refused.starts_with("ambiguous") && refused.contains("red bowl"),
            "{refused}"
        );
    }

    /// A measured object at world `(x, y)`: a block of CIELAB colour `lab`.
    fn measured(id: u32, lab: [f32; 3], x: f64, y: f64) -> SceneObject {
        let mut object = at(id, ObjectKind::Block, "", x, y);
        object.label = None;
        object.with_appearance(ssr_core::Appearance {
            kind: ObjectKind::Block,
            lab,
            height_m: 0.04,
            footprint_m2: 0.0017,
        })
    }

    /// The ids the referent check resolves `text`'s phrases to among
    /// `objects`, under the default naming.
    fn resolve_by(
        text: &str,
        objects: &[SceneObject],
        naming: &Naming,
    ) -> Result<Option<Vec<u32>>> {
        let request = Request::parse(text).unwrap_or_else(|e| panic!("{text}: {e}"));
        resolve_request_referents(&request, objects, &HeightmapGrid::ravens(), naming)
    }

    /// A joined lead of 6: the reddish-brown block (4.4 nearer brown than
    /// red) joins the brown group only possibly whatever lead is shipped.
    fn lead_six() -> Naming {
        Naming {
            joined_lead: 6.0,
            ..Naming::default()
        }
    }

    /// A reddish-brown block reads a hair nearer brown than red (16.3
    /// against 20.7; not a red in shade, whose chroma would keep a red's
    /// proportion to its lightness) and joins the brown block's colour
    /// group: under a lead of 6 a bare `brown block` takes the brown block,
    /// which its word names surely, while a direction still chooses among
    /// every object the word names, and two blocks that are plainly brown
    /// stay ambiguous.
    #[test]
    fn a_bare_phrase_takes_the_one_object_its_word_names_surely() {
        let (brown, reddish, red) = ([49.0, 9.7, 15.6], [50.0, 28.0, 21.0], [59.6, 56.6, 34.4]);
        let objects = [
            measured(1, brown, 0.45, 0.10),
            measured(2, reddish, 0.60, 0.10),
            measured(3, red, 0.40, -0.20),
        ];
        let ids = resolve_by(
            "put the brown block to the left of the red block",
            &objects,
            &lead_six(),
        );
        assert_eq!(ids.ok().flatten(), Some(vec![1, 3]));
        // `back` is larger x: the reddish block is the back one of the two.
        let ids = resolve_by(
            "put the back brown block to the left of the red block",
            &objects,
            &lead_six(),
        );
        assert_eq!(ids.ok().flatten(), Some(vec![2, 3]));
        let two_browns = [
            measured(1, brown, 0.45, 0.10),
            measured(2, [47.0, 10.5, 17.0], 0.60, 0.10),
            measured(3, red, 0.40, -0.20),
        ];
        let refused = resolve_by(
            "put the brown block to the left of the red block",
            &two_browns,
            &lead_six(),
        );
        assert!(
            matches!(refused, Err(Error::Refused(Refusal::Ambiguous { .. }))),
            "{refused:?}"
        );
    }

    #[test]
    fn a_direction_tied_with_an_object_named_only_possibly_takes_the_sure_one() {
        let (brown, reddish, red) = ([49.0, 9.7, 15.6], [50.0, 28.0, 21.0], [59.6, 56.6, 34.4]);
        let text = "put the back brown block to the left of the red block";
        // The reddish block, named brown only possibly, lies 5 mm
        // behind the brown one: under the direction lead, a tie; the brown
        // block is the back one of those it names surely.
        let tied = [
            measured(1, brown, 0.45, 0.10),
            measured(2, reddish, 0.455, 0.10),
            measured(3, red, 0.40, -0.20),
        ];
        assert_eq!(
            resolve_by(text, &tied, &lead_six()).ok().flatten(),
            Some(vec![1, 3])
        );
        // The sure one far in front of the tie is not the back one.
        let behind = [
            measured(1, brown, 0.30, 0.10),
            measured(2, reddish, 0.455, 0.10),
            measured(4, reddish, 0.46, 0.25),
            measured(3, red, 0.40, -0.20),
        ];
        let refused = resolve_by(text, &behind, &lead_six());
        assert!(
            matches!(refused, Err(Error::Refused(Refusal::Ambiguous { .. }))),
            "{refused:?}"
        );
        // Two plainly brown blocks 5 mm apart stay a tie.
        let two_browns = [
            measured(1, brown, 0.45, 0.10),
            measured(2, [47.0, 10.5, 17.0], 0.455, 0.10),
            measured(3, red, 0.40, -0.20),
        ];
        let refused = resolve_by(text, &two_browns, &lead_six());
        assert!(
            matches!(refused, Err(Error::Refused(Refusal::Ambiguous { .. }))),
            "{refused:?}"
        );
    }
}
