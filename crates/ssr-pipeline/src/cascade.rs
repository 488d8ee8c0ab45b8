//! The cascade as a [`Policy`]: detector -> reasoner -> fusion ->
//! affordance -> poses.

use ssr_affordance::{
    act_within, denoised, reading_of, require_detections, require_objects,
    resolve_request_referents, AffordanceDecision,
};
use ssr_core::color_match::Naming;
use ssr_core::request::Request;
use ssr_core::{
    Action, AffordanceModel, AttentionMap, ObjectKind, Observation, Policy, Reasoner, Refusal,
    Relation, Relevance, Result, Role, SceneObject,
};
use ssr_fusion::{fuse, place_prior, selected_target, Selection};
use ssr_language::Program;

use crate::detect::ObjectSource;
use crate::exposure::Exposure;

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
    /// The gain the patches were scaled by before the reasoner read them
    /// ([`Exposure`]; 1 without compensation).
    pub exposure_gain: f32,
    /// The object the reasoner selected to pick, whose cells the pick was
    /// restricted to ([`CascadePolicy::guide_pick`]); `None` without.
    pub pick_object: Option<u32>,
    /// The target place (world xy, metres) computed from the selected
    /// references that weighted the place
    /// ([`CascadePolicy::guide_place_sigma_m`]); `None` when the place was
    /// not weighted.
    pub place_target: Option<[f64; 2]>,
}

impl CascadeDecision {
    /// The relevance margin: the lowest score of a selected object minus
    /// the highest score of an unselected one (negative when the selection
    /// rule kept an object scored below one it dropped; the lowest selected
    /// score when every object is selected).
    pub fn relevance_margin(&self) -> f32 {
        let (mut lowest_in, mut highest_out) = (f32::INFINITY, 0f32);
        for (o, &s) in self.objects.iter().zip(&self.relevance.scores) {
            if self.attention.selected.contains(&o.id) {
                lowest_in = lowest_in.min(s);
            } else {
                highest_out = highest_out.max(s);
            }
        }
        if lowest_in.is_finite() {
            lowest_in - highest_out
        } else {
            0.0
        }
    }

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
        let near = |a: &SceneObject, b: &SceneObject| near(grid, a, b, tolerance_m);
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

    /// True when the detected objects are exactly those of `truth`: one
    /// detection within `tolerance_m` of each (by centre), and no other.
    pub fn finds_every_object(
        &self,
        truth: &[SceneObject],
        grid: &ssr_core::HeightmapGrid,
        tolerance_m: f64,
    ) -> bool {
        self.objects.len() == truth.len()
            && truth.iter().all(|t| {
                self.objects
                    .iter()
                    .filter(|o| near(grid, t, o, tolerance_m))
                    .count()
                    == 1
            })
    }
}

/// True when the centres of `a` and `b` lie within `tolerance_m` on the table.
fn near(
    grid: &ssr_core::HeightmapGrid,
    a: &SceneObject,
    b: &SceneObject,
    tolerance_m: f64,
) -> bool {
    let (p, q) = (grid.pixel_to_world(a.center), grid.pixel_to_world(b.center));
    (p - q).norm() <= tolerance_m
}

/// The selected objects as references of the relation (centre cell and
/// kind): a one-reference relation takes its kind from the instruction's
/// phrase, else from what the detector measured; `None` when a selected
/// id is not among `objects`.
fn selected_references(
    attention: &AttentionMap,
    objects: &[SceneObject],
    request: Option<&Request>,
) -> Option<Vec<(ssr_core::Pixel, ObjectKind)>> {
    let phrase_kind = request
        .filter(|r| r.references.len() == 1)
        .and_then(|r| r.references[0].kind);
    attention
        .selected
        .iter()
        .map(|id| {
            let o = objects.iter().find(|o| o.id == *id)?;
            let kind = phrase_kind
                .or(o.appearance.map(|a| a.kind))
                .or(o.label.as_ref().map(|l| l.kind))
                // The middle relation's midpoint does not read the kind.
                .unwrap_or(ObjectKind::Block);
            Some((o.center, kind))
        })
        .collect()
}

/// The paper's agent: the detector's objects scored by the reasoner
/// (`place` role), the selected objects fused into the attention map, and
/// the affordance model's argmax pick and place.
#[derive(Debug, Clone)]
pub struct CascadePolicy<D, R, A> {
    /// Finds the objects: any [`ssr_core::Detector`] (it sees the
    /// heightmap only), or [`crate::OracleDetector`] (the ground truth).
    pub detector: D,
    /// Scores them.
    pub reasoner: R,
    /// Predicts pick and place from the heightmap and attention map.
    pub affordance: A,
    /// How scores become a selection (the paper: above the mean).
    pub selection: Selection,
    /// Exposure compensation of the detected patches before the reasoner
    /// reads them (`None`: the patches as detected).
    pub exposure: Option<Exposure>,
    /// Decisions whose confidence
    /// ([`AffordanceDecision::confidence`]) lies below this are refused
    /// ([`ssr_core::Refusal::LowConfidence`]); 0 refuses none.
    pub min_confidence: f32,
    /// Restrict the pick to the object the reasoner scores highest for
    /// [`Role::Pick`] (the affordance model still chooses where on it): the
    /// reasoner's object-level selection guides the pick as its place
    /// selection guides the place. A reasoner without a pick head leaves
    /// the pick to the affordance model alone.
    pub guide_pick: bool,
    /// Restrict a pick on a selected object (by [`Self::guide_pick`] or a
    /// direction the referent check resolved) to the object's innermost
    /// cells ([`ssr_geometry::appearance::innermost_cells`]) rather than all
    /// of them: a suction cup holds a block best at the middle of its top,
    /// and a detection's outline is its least certain part (a view's
    /// fringe, depth noise, a neighbour's edge). The affordance model still
    /// chooses among them.
    pub pick_innermost: bool,
    /// Weight the place heatmap by a Gaussian of this standard deviation
    /// (metres) about the target place that RELATIONS_SPEC defines for the
    /// selected references ([`ssr_fusion::selected_target`],
    /// [`ssr_fusion::place_prior`]: the midpoint of
    /// two, a bowl's or block's centre, `r + 0.06 m` beside a reference),
    /// measured from their detected centres: the selection guides the
    /// place as it guides the pick. Applied only when the reasoner selected
    /// as many objects as the relation takes references; the affordance
    /// model still chooses cell and rotation. `None` leaves the place to
    /// the attention map alone (the paper's cascade).
    pub guide_place_sigma_m: Option<f64>,
    /// How measured colours are matched to the instruction's colour words
    /// in the referent checks: which detections a word names, and which
    /// words name none and are refused. The reasoner's colour-match
    /// features keep the naming it was trained with.
    pub naming: Naming,
}

/// The confidence below which the trained cascade refuses
/// ([`CascadePolicy::min_confidence`]), chosen on 300 seen validation
/// scenes of the middle task through the cameras to refuse at most 0.5% of
/// them, with the middle task's networks (`cargo run --release --example
/// choose_min_confidence -- 300 0.005` gave 0.00021). With the shipped
/// cascade of every relation (its place guided by the selected
/// references) it refuses none of 350 validation scenes of the seven
/// relations (their lowest confidence is 0.00308, the median 0.00621;
/// refusing 0.5% would take 0.00352).
pub const DEFAULT_MIN_CONFIDENCE: f32 = 0.0002;

/// How tightly the selected references guide the trained cascade's place
/// ([`CascadePolicy::guide_place_sigma_m`]), metres. On 50 seen validation
/// scenes of each of the seven relations through the cameras, success is
/// 0.997 for every standard deviation from 0.01 to 0.05 m (0.963 without
/// the guide, 0.986 at 0.08 m; `cargo run --release --example
/// choose_place_sigma -- 50`); this is the middle of that plateau.
pub const DEFAULT_PLACE_SIGMA_M: f64 = 0.03;

impl<D, R, A> CascadePolicy<D, R, A> {
    /// The cascade of these stages with the paper's selection rule
    /// ([`Selection::AboveMean`]) and no exposure compensation; set
    /// `selection` or `exposure` for another. (The cascade of trained
    /// checkpoints, [`CascadePolicy::from_trained`], compensates for the
    /// task simulator's table.)
    pub fn new(detector: D, reasoner: R, affordance: A) -> Self {
        Self {
            detector,
            reasoner,
            affordance,
            selection: Selection::AboveMean,
            exposure: None,
            min_confidence: 0.0,
            guide_pick: false,
            pick_innermost: false,
            guide_place_sigma_m: None,
            naming: Naming::default(),
        }
    }
}

impl<D: ObjectSource, R: Reasoner, A: AffordanceModel> CascadePolicy<D, R, A> {
    /// One decision with everything it went through.
    ///
    /// With [`CascadePolicy::exposure`] set, the detected patches are
    /// scaled by its gain first; the affordance model reads the heightmap
    /// as observed.
    ///
    /// Refuses ([`ssr_core::Error::Refused`]) instead of acting blindly: an
    /// instruction the reader refuses ([`ssr_language::read`]), a program
    /// of more than one step or one the stages do not ground, a relation
    /// the affordance model was not trained on
    /// ([`ssr_affordance::reading_of`]), a table with nothing on it, no
    /// detected object, and (when the detector reports kinds and colours) a
    /// pick, reference or anchor that names no single detection
    /// ([`ssr_affordance::resolve_request_referents`]). The reasoner and the
    /// affordance model read the step's canonical wording.
    pub fn decide(&self, observation: &Observation) -> Result<CascadeDecision> {
        let program = ssr_language::read(&observation.instruction)?;
        self.decide_program(observation, &program)
    }

    /// [`CascadePolicy::decide`] for a program given instead of read from
    /// the observation's instruction (a caller's own reader or language
    /// model wrote it; [`ssr_language::Program::from_json`]). The
    /// observation's instruction is only quoted by refusals. The program
    /// must be one step that the stages ground
    /// ([`ssr_affordance::reading_of`]).
    pub fn decide_program(
        &self,
        observation: &Observation,
        program: &Program,
    ) -> Result<CascadeDecision> {
        let quoted = quoted(observation, program);
        let step = ssr_language::single_step(&quoted, program)?;
        let prepared = self.prepare(step, &quoted)?;
        let detected = self.detect_objects(observation)?;
        self.serve(&detected, step, &prepared, &quoted, None)
    }

    /// What a step needs before anything is detected, with the refusals
    /// that need no detection: a region's or a computed place's phrases,
    /// or the learned stages' reading of the step.
    pub(crate) fn prepare(&self, step: &ssr_language::Step, quoted: &str) -> Result<Prepared> {
        if let Some(region) = step.to.region() {
            let phrase = coloured_phrase(quoted, moved_object(step))?;
            return Ok(Prepared::Region(region, phrase));
        }
        if let ssr_language::Place::Relation { relation, of } = &step.to {
            if matches!(
                relation,
                ssr_language::PlaceRelation::OnTwo | ssr_language::PlaceRelation::NextTo(_)
            ) {
                let mut phrases = vec![coloured_phrase(quoted, moved_object(step))?];
                for o in of {
                    phrases.push(coloured_phrase(quoted, Some(o))?);
                }
                return Ok(Prepared::Computed(*relation, phrases));
            }
        }
        let program = Program::new(vec![step.clone()]);
        Ok(Prepared::Learned(Box::new(reading_of(
            program,
            quoted,
            &self.affordance.relations(),
        )?)))
    }

    /// One move of `step` on the detections: a region or a computed place
    /// ([`CascadePolicy::decide_region`], [`CascadePolicy::decide_computed`]),
    /// else the learned stages. `forced` gives the ids of the block to pick
    /// and of the references (a set step's block and bowl, chosen from the
    /// detections) in place of the referent check's.
    pub(crate) fn serve(
        &self,
        detected: &Detected<'_>,
        step: &ssr_language::Step,
        prepared: &Prepared,
        quoted: &str,
        forced: Option<&[u32]>,
    ) -> Result<CascadeDecision> {
        match prepared {
            Prepared::Region(region, phrase) => {
                self.decide_region(detected, step, region, phrase, quoted)
            }
            Prepared::Computed(relation, phrases) => {
                self.decide_computed(detected, *relation, phrases, quoted)
            }
            Prepared::Learned(reading) => self.decide_learned(detected, reading, forced),
        }
    }

    /// One move through the learned stages: the reasoner's selection (or
    /// the references the detections resolve) fused into the attention
    /// map, the affordance network's pick and place.
    fn decide_learned(
        &self,
        detected: &Detected<'_>,
        reading: &ssr_affordance::Reading,
        forced: Option<&[u32]>,
    ) -> Result<CascadeDecision> {
        let reading = reading.clone();
        // Forms the learned stages do not read (their wording names the
        // object by colour alone) are resolved from the detections: an
        // ordinal, and a direction on the middle relation's block.
        let resolved_pick = forced.is_some()
            || reading.request.pick.ordinal.is_some()
            || (reading.request.pick.direction.is_some()
                && reading.request.relation == Relation::Middle);
        let resolved_references = forced.is_some()
            || reading
                .request
                .references
                .iter()
                .any(|r| r.ordinal.is_some());
        // Another relation than the middle one guides the place by the
        // kind its phrase names.
        let request = Some(reading.request.clone()).filter(|r| r.relation != Relation::Middle);
        let instruction = (reading.instruction, reading.text);
        let Detected {
            observation,
            objects,
            gain: exposure_gain,
        } = detected;
        let (objects, exposure_gain) = (objects.clone(), *exposure_gain);
        let hm = &observation.heightmap;
        let resolved = match forced {
            Some(ids) => Some(ids.to_vec()),
            None => resolve_request_referents(&reading.request, &objects, hm.grid(), &self.naming)?,
        };
        let relevance = self
            .reasoner
            .relevance(&instruction.1, &objects, Role::Place)?;
        let attention = match resolved.as_ref().filter(|_| resolved_references) {
            // The references the detections resolved, in place of the
            // reasoner's selection.
            Some(ids) => fuse_chosen(hm, &objects, &ids[1..])?.1,
            None => fuse(hm, &objects, &relevance, self.selection)?,
        };
        // The middle template names the block to pick by colour alone; a
        // direction the person gave it picks the block the referent check
        // resolved, computed from the detections.
        let resolved_pick = resolved
            .as_ref()
            .filter(|_| resolved_pick)
            .and_then(|ids| objects.iter().find(|o| o.id == ids[0]));
        let pick_object = if let Some(object) = resolved_pick {
            Some(object)
        } else if self.guide_pick {
            self.reasoner
                .relevance(&instruction.1, &objects, Role::Pick)
                .ok()
                .and_then(|r| {
                    r.scores
                        .iter()
                        .zip(&objects)
                        .max_by(|a, b| a.0.total_cmp(b.0))
                        .map(|(_, o)| o)
                })
        } else {
            None
        };
        let relation = request.as_ref().map_or(Relation::Middle, |r| r.relation);
        let guide = self.guide_place_sigma_m.and_then(|sigma| {
            let references = selected_references(&attention, &objects, request.as_ref())?;
            let target = selected_target(hm.grid(), relation, &references)?;
            Some((place_prior(hm.grid(), target, sigma), target))
        });
        let pick_region = pick_object.map(|o| {
            if self.pick_innermost {
                std::borrow::Cow::Owned(ssr_geometry::appearance::innermost_cells(&o.mask))
            } else {
                std::borrow::Cow::Borrowed(&o.mask)
            }
        });
        let affordance = act_within(
            &self.affordance,
            hm,
            instruction,
            Some(&attention),
            pick_region.as_deref(),
            guide.as_ref().map(|(weights, _)| weights),
        )?;
        let place_target = guide.map(|(_, target)| target);
        let pick_object = pick_object.map(|o| o.id);
        let confidence = affordance.confidence();
        if confidence < self.min_confidence {
            return Err(Refusal::LowConfidence {
                confidence,
                threshold: self.min_confidence,
            }
            .into());
        }
        Ok(CascadeDecision {
            objects,
            relevance,
            attention,
            affordance,
            exposure_gain,
            pick_object,
            place_target,
        })
    }
}

impl<D: ObjectSource, R: Reasoner, A: AffordanceModel> CascadePolicy<D, R, A> {
    /// The observation as every decision reads it (a noisy sensor's table
    /// re-levelled), its detected objects (their patches scaled by
    /// [`CascadePolicy::exposure`]) and the gain; refuses an empty table
    /// and a table with no detection.
    pub(crate) fn detect_objects<'o>(&self, observation: &'o Observation) -> Result<Detected<'o>> {
        require_objects(&observation.heightmap)?;
        let observation = denoised(observation);
        let mut objects = self.detector.objects(&observation)?;
        require_detections(&observation.heightmap, &objects)?;
        let gain = self.exposure.map_or(1.0, |exposure| {
            exposure.apply(&observation.heightmap, &mut objects)
        });
        Ok(Detected {
            observation,
            objects,
            gain,
        })
    }

    /// One move of a block to a table region (TASKS_SPEC): the block is
    /// the detection its phrase resolves to (computed from the detections,
    /// as an ordinal is), picked at its cell nearest the centroid of its
    /// cells, and the place is the region's target (computed from the
    /// heightmap's workspace: 0.10 m inside the edges it names; for a side,
    /// the middle of its band, [`ssr_core::relation::TableRegion::aim`]),
    /// on the observed surface, with no rotation. Nothing of a region is learned;
    /// the affordance network's heatmaps are kept for the explanation.
    fn decide_region(
        &self,
        detected: &Detected<'_>,
        step: &ssr_language::Step,
        region: &ssr_core::relation::TableRegion,
        phrase: &ssr_core::request::Referring,
        quoted: &str,
    ) -> Result<CascadeDecision> {
        let (hm, objects) = (&detected.observation.heightmap, &detected.objects);
        let ids = ssr_affordance::resolve_phrases(
            std::slice::from_ref(phrase),
            objects,
            hm.grid(),
            &self.naming,
        )?
        .ok_or_else(|| Refusal::NotGrounded {
            text: quoted.to_string(),
            what: "a table region with a detector that does not say what it sees".into(),
        })?;
        let pick = objects.iter().find(|o| o.id == ids[0]).ok_or_else(|| {
            ssr_core::Error::invalid_argument("detections", "the resolved block is not among them")
        })?;
        // A region has no reference: nothing is selected for the place.
        let target = region.aim(hm.grid().bounds());
        let cell = hm
            .grid()
            .world_to_pixel_clamped(&nalgebra::Point2::new(target[0], target[1]));
        let mut decision = self.computed_move(detected, pick, &[], step.model_text(), cell, 0.0)?;
        decision.place_target = Some(target);
        Ok(decision)
    }
}

impl<D: ObjectSource, R: Reasoner, A: AffordanceModel> CascadePolicy<D, R, A> {
    /// A move whose place is computed (a table region, a place on two
    /// blocks or next to one): `references` fused into the attention map
    /// (none for a region), the affordance network's heatmaps for `text`
    /// with the pick restricted to `pick`'s cell nearest the centroid of
    /// its cells, kept for the explanation, and the place set to
    /// `place_cell` turned by `place_yaw`. The caller sets the place
    /// target.
    pub(crate) fn computed_move(
        &self,
        detected: &Detected<'_>,
        pick: &SceneObject,
        references: &[u32],
        text: String,
        place_cell: ssr_core::Pixel,
        place_yaw: f64,
    ) -> Result<CascadeDecision> {
        let (hm, objects) = (&detected.observation.heightmap, &detected.objects);
        let (relevance, attention) = fuse_chosen(hm, objects, references)?;
        let centre = ssr_affordance::centroid_cell(&pick.mask).ok_or_else(|| {
            ssr_core::Error::invalid_argument("detections", "the resolved block has no cell")
        })?;
        let mut at_centre = ssr_core::Grid::new(pick.mask.shape().0, pick.mask.shape().1, false);
        at_centre[(centre.row, centre.col)] = true;
        let instruction = (ssr_core::ParsedInstruction::parse(&text)?, text);
        let mut affordance = act_within(
            &self.affordance,
            hm,
            instruction,
            Some(&attention),
            Some(&at_centre),
            None,
        )?;
        affordance.place_cell = (0, place_cell);
        affordance.action.place = ssr_affordance::cell_pose(hm, place_cell, place_yaw)?;
        Ok(CascadeDecision {
            objects: objects.clone(),
            relevance,
            attention,
            affordance,
            exposure_gain: detected.gain,
            pick_object: Some(pick.id),
            place_target: None,
        })
    }
}

/// `chosen` (object ids) as the selection, scored 1 and the rest 0, fused
/// into the attention map.
fn fuse_chosen(
    hm: &ssr_core::Heightmap,
    objects: &[SceneObject],
    chosen: &[u32],
) -> Result<(Relevance, AttentionMap)> {
    let relevance = Relevance {
        scores: objects
            .iter()
            .map(|o| if chosen.contains(&o.id) { 1.0 } else { 0.0 })
            .collect(),
    };
    let attention = fuse(hm, objects, &relevance, Selection::Threshold(0.5))?;
    Ok((relevance, attention))
}

/// An observation as the stages read it, with its detected objects.
pub(crate) struct Detected<'o> {
    /// The observation (a noisy sensor's table re-levelled).
    pub(crate) observation: std::borrow::Cow<'o, Observation>,
    /// The detections, their patches scaled by the exposure gain.
    pub(crate) objects: Vec<SceneObject>,
    /// That gain (1 without compensation).
    pub(crate) gain: f32,
}

/// A step ready to be served: what [`CascadePolicy::prepare`] checked.
pub(crate) enum Prepared {
    /// A table region and the phrase of the block to move there.
    Region(
        ssr_core::relation::TableRegion,
        ssr_core::request::Referring,
    ),
    /// A place computed from the detections (on two blocks, next to one):
    /// the phrases of the block and of its references.
    Computed(
        ssr_language::PlaceRelation,
        Vec<ssr_core::request::Referring>,
    ),
    /// The learned stages' reading of the step.
    Learned(Box<ssr_affordance::Reading>),
}

/// What refusals quote: the observation's instruction, or the program's
/// JSON when the observation has none.
pub(crate) fn quoted(observation: &Observation, program: &Program) -> String {
    if observation.instruction.trim().is_empty() {
        program.to_json()
    } else {
        observation.instruction.clone()
    }
}

/// The one block a step moves; `None` for a set step.
fn moved_object(step: &ssr_language::Step) -> Option<&ssr_language::Object> {
    match &step.target {
        ssr_language::Target::Move(o) => Some(o),
        ssr_language::Target::Each(_) => None,
    }
}

/// The referent checks' phrase of `object` (a step's block or reference),
/// refused when the stages cannot resolve its form (a set, an earlier
/// step's block) or it names no colour.
fn coloured_phrase(
    quoted: &str,
    object: Option<&ssr_language::Object>,
) -> Result<ssr_core::request::Referring> {
    let Some(object) = object else {
        return Err(Refusal::NotGrounded {
            text: quoted.to_string(),
            what: "a set of blocks moved one per target".into(),
        }
        .into());
    };
    let phrase = object.referring().ok_or_else(|| Refusal::NotGrounded {
        text: quoted.to_string(),
        what: format!("the block `{}`", object.describe()),
    })?;
    if phrase.color.is_none() {
        return Err(Refusal::Uncoloured {
            text: quoted.to_string(),
            phrase: phrase.render(),
            unknown: Vec::new(),
        }
        .into());
    }
    Ok(phrase)
}

impl<D: ObjectSource, R: Reasoner, A: AffordanceModel> Policy for CascadePolicy<D, R, A> {
    fn act(&mut self, observation: &Observation) -> Result<Action> {
        Ok(self.decide(observation)?.affordance.action)
    }
}
