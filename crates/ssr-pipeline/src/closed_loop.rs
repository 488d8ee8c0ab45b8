//! The cascade in a closed loop (TASKS_SPEC, "Acting in a closed loop"):
//! one move of a program per observation.
//!
//! [`CascadePolicy::decide_next`] detects the objects once and walks the
//! program's steps in order:
//!
//! - a **set step** ("put all the red blocks in the blue bowls") is judged
//!   afresh on the detections: a block of the set within
//!   [`IN_BOWL_RADIUS_M`] of a bowl's centre, each bowl holding at most one,
//!   is in place. When every block is, the step is done and the walk goes
//!   on; otherwise the move takes the unplaced block and free bowl nearest
//!   each other (through the learned stages, both resolved from the
//!   detections), and the step stays in the program handed back, so a
//!   failed move is tried again;
//! - a **single-move step** is served: through the learned stages for a
//!   relation of RELATIONS_SPEC (its block and references those the
//!   referent checks resolve on the detections), computed for a table
//!   region, for a place on two blocks and for a place next to a block
//!   (the midpoint of the two, or [`NEXT_TO_M`] to a side). The program
//!   handed back starts after it, a later `moved` reference to its block
//!   rewritten as a phrase that names that block where the move leaves it
//!   (its colour alone, nearest its reference, its extreme direction, or
//!   nearest an object in view near the place).
//!
//! What is learned and what computed: the affordance network chooses the
//! pick and place cells of a relation step, its place weighted about the
//! target of the references resolved from the detections; the set's
//! bookkeeping, the choice of block and bowl, which objects a step names, a
//! place on two
//! blocks or next to one, and the heights of the poses are computed from
//! the detections and the heightmap.

use ssr_core::color_match::Naming;
use ssr_core::request::Referring;
use ssr_core::{
    AffordanceModel, Error, HeightmapGrid, Mask, ObjectKind, Observation, Reasoner, Refusal,
    Relation, Result, SceneObject,
};
use ssr_language::{
    Dir, Form, NextMove, Object, Place, PlaceRelation, Program, ProgramPolicy, Step, Target,
    NEXT_TO_M,
};

use crate::cascade::{quoted, CascadeDecision, CascadePolicy, Detected, Prepared};
use crate::detect::ObjectSource;

/// A block of a set is in a bowl when its centre lies within this of the
/// bowl's centre (TASKS_SPEC's blocks-in-bowls success test), metres.
pub const IN_BOWL_RADIUS_M: f64 = 0.05;

/// How far apart (centre to centre, metres) two blocks may stand for a
/// block to rest on both (TASKS_SPEC's `on-two`), widened on each side by
/// [`MEASURE_TOLERANCE_M`] for the detected centres' error.
pub const ON_TWO_SPAN_M: [f64; 2] = [0.04, 0.06];

/// How far (metres) the tops of two blocks may differ for a block to rest
/// on both (TASKS_SPEC's `on-two`).
pub const ON_TWO_LEVEL_M: f64 = 0.01;

/// The error of a detected centre allowed when a measured span is checked
/// against [`ON_TWO_SPAN_M`], metres: a quarter of the 0.02 m success
/// radius.
pub const MEASURE_TOLERANCE_M: f64 = 0.005;

/// The height of a block (the task simulator's 0.04 m cube), metres: a
/// place pose stands this far above the surface the block comes to rest on,
/// where a gripper holding the block by its top releases it.
pub const BLOCK_HEIGHT_M: f64 = 0.04;

/// One decision of the closed loop.
#[derive(Debug, Clone)]
pub struct LoopDecision {
    /// The program decided on.
    pub program: Program,
    /// The index (in `program`) of the step this move serves; `None` when
    /// nothing is left to do.
    pub step: Option<usize>,
    /// The program still to do after this move (the next decision takes
    /// it); empty when done.
    pub remaining: Program,
    /// The move and everything it went through; `None` when done. Its
    /// pick pose stands on the block's top (the heightmap at the pick
    /// cell), its place pose [`BLOCK_HEIGHT_M`] above the highest surface
    /// under the block's footprint at the place (the table, a bowl's floor,
    /// the top of the stack it goes on), so that a gripper that descends to
    /// contact needs nothing else.
    pub decision: Option<CascadeDecision>,
}

impl LoopDecision {
    /// True when nothing is left to do in the observation.
    pub fn done(&self) -> bool {
        self.step.is_none()
    }
}

impl<D: ObjectSource, R: Reasoner, A: AffordanceModel> CascadePolicy<D, R, A> {
    /// The next move of `program` on `observation`, or done (module docs:
    /// a set step judged afresh, a single step served, the program still to
    /// do handed back). Refuses as [`CascadePolicy::decide`] does for the
    /// step it serves, and a program that fails validation, a set with more
    /// blocks than bowls or another number of blocks than the words said,
    /// and a later reference to a moved block that no phrase can name
    /// after the move.
    pub fn decide_next(
        &self,
        observation: &Observation,
        program: &Program,
    ) -> Result<LoopDecision> {
        program.validate().map_err(|e| e.in_file("program"))?;
        let quoted = quoted(observation, program);
        let mut detected: Option<Detected<'_>> = None;
        for (i, step) in program.steps.iter().enumerate() {
            match &step.target {
                Target::Each(object) => {
                    let d = self.detected(&mut detected, observation)?;
                    let Some((pick, bowl)) = self.set_move(d, step, object, &quoted)? else {
                        continue;
                    };
                    // The move of one block of the set, worded for the
                    // learned stages, its block and bowl those chosen.
                    let one = Step::move_to(
                        Object {
                            count: None,
                            ..object.clone()
                        },
                        step.to.clone(),
                    );
                    let prepared = self.prepare(&one, &quoted)?;
                    let mut decision =
                        self.serve(d, &one, &prepared, &quoted, Some(&[pick, bowl]))?;
                    set_place_height(d, &mut decision);
                    let remaining = program.from_step(i).map_err(|e| e.in_file("program"))?;
                    return Ok(LoopDecision {
                        program: program.clone(),
                        step: Some(i),
                        remaining,
                        decision: Some(decision),
                    });
                }
                Target::Move(object) => {
                    let prepared = self.prepare(step, &quoted)?;
                    let d = self.detected(&mut detected, observation)?;
                    // The block and references of a relation step are those
                    // the referent checks resolve on the detections: a later
                    // step names its earlier blocks by where they now stand
                    // (`the red block nearest the blue bowl`), which the
                    // referent checks read and the reasoner was not trained on.
                    let forced = match &prepared {
                        Prepared::Learned(reading) => ssr_affordance::resolve_request_referents(
                            &reading.request,
                            &d.objects,
                            d.observation.heightmap.grid(),
                            &self.naming,
                        )?,
                        _ => None,
                    };
                    let mut decision =
                        self.serve(d, step, &prepared, &quoted, forced.as_deref())?;
                    set_place_height(d, &mut decision);
                    let description =
                        after_move(d, &decision, object, step, i, &quoted, &self.naming)?;
                    let remaining = program
                        .after_move(i, &description)
                        .map_err(|e| e.in_file("program"))?;
                    return Ok(LoopDecision {
                        program: program.clone(),
                        step: Some(i),
                        remaining,
                        decision: Some(decision),
                    });
                }
            }
        }
        Ok(LoopDecision {
            program: program.clone(),
            step: None,
            remaining: Program::default(),
            decision: None,
        })
    }

    /// The detections of `observation`, detected on first use.
    fn detected<'s, 'o>(
        &self,
        slot: &'s mut Option<Detected<'o>>,
        observation: &'o Observation,
    ) -> Result<&'s Detected<'o>> {
        if slot.is_none() {
            *slot = Some(self.detect_objects(observation)?);
        }
        slot.as_ref()
            .ok_or_else(|| Error::invalid_argument("detections", "none after detecting"))
    }

    /// The block and bowl of a set step's next move, or `None` when every
    /// block of the set is in a bowl of its own.
    fn set_move(
        &self,
        d: &Detected<'_>,
        step: &Step,
        object: &Object,
        quoted: &str,
    ) -> Result<Option<(u32, u32)>> {
        let not_grounded = |what: String| -> Error {
            Refusal::NotGrounded {
                text: quoted.to_string(),
                what,
            }
            .into()
        };
        let bowl = match &step.to {
            Place::Relation {
                relation: PlaceRelation::Spec(Relation::In),
                of,
            } if of[0].form == Form::Unique => &of[0],
            _ => {
                return Err(not_grounded(format!(
                    "a set of blocks moved elsewhere than into bowls named by colour ({})",
                    step.describe()
                )))
            }
        };
        let (Some(block_phrase), Some(bowl_phrase)) = (object.referring(), bowl.referring()) else {
            return Err(not_grounded(format!("the set `{}`", step.describe())));
        };
        if block_phrase.color.is_none() || bowl_phrase.color.is_none() {
            return Err(Refusal::Uncoloured {
                text: quoted.to_string(),
                phrase: if block_phrase.color.is_none() {
                    block_phrase.render()
                } else {
                    bowl_phrase.render()
                },
                unknown: Vec::new(),
            }
            .into());
        }
        let grid = d.observation.heightmap.grid();
        let context = [block_phrase.clone(), bowl_phrase.clone()];
        let named = |phrase: &Referring| -> Result<Vec<&SceneObject>> {
            let ids =
                ssr_affordance::detections_named(phrase, &context, &d.objects, grid, &self.naming)?
                    .ok_or_else(|| {
                        not_grounded("a set with a detector that does not say what it sees".into())
                    })?;
            Ok(d.objects.iter().filter(|o| ids.contains(&o.id)).collect())
        };
        let (blocks, bowls) = (named(&block_phrase)?, named(&bowl_phrase)?);
        if blocks.is_empty() || bowls.is_empty() {
            let phrase = if blocks.is_empty() {
                &block_phrase
            } else {
                &bowl_phrase
            };
            // The referent checks' own refusal, naming what was detected.
            ssr_affordance::resolve_phrases(
                std::slice::from_ref(phrase),
                &d.objects,
                grid,
                &self.naming,
            )?;
            return Err(Refusal::ReferentNotFound {
                phrase: phrase.render(),
                detail: format!("none of the {} detected objects", d.objects.len()),
            }
            .into());
        }
        if let Some(n) = object.count.filter(|&n| n as usize != blocks.len()) {
            return Err(Refusal::ReferentNotFound {
                phrase: format!("{n} {}s", block_phrase.render()),
                detail: format!("{} detected", blocks.len()),
            }
            .into());
        }
        if blocks.len() > bowls.len() {
            return Err(not_grounded(format!(
                "{} {}s, one per {}, with {} such bowl(s) detected",
                blocks.len(),
                block_phrase.render(),
                bowl_phrase.render(),
                bowls.len()
            )));
        }
        let at = |o: &SceneObject| grid.pixel_to_world(o.center);
        // Blocks already in a bowl of their own: nearest pairs first.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, b) in blocks.iter().enumerate() {
            for (j, w) in bowls.iter().enumerate() {
                pairs.push(((at(b) - at(w)).norm(), i, j));
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut block_placed, mut bowl_taken) =
            (vec![false; blocks.len()], vec![false; bowls.len()]);
        for &(dist, i, j) in &pairs {
            if dist <= IN_BOWL_RADIUS_M && !block_placed[i] && !bowl_taken[j] {
                block_placed[i] = true;
                bowl_taken[j] = true;
            }
        }
        if block_placed.iter().all(|&p| p) {
            return Ok(None);
        }
        // A free bowl holds no block at all; one holding another block is
        // taken only when no bowl is free.
        let holds_block = |w: &SceneObject| {
            d.objects.iter().any(|o| {
                o.id != w.id
                    && o.appearance
                        .map(|a| a.kind)
                        .or(o.label.as_ref().map(|l| l.kind))
                        == Some(ObjectKind::Block)
                    && (at(o) - at(w)).norm() <= IN_BOWL_RADIUS_M
            })
        };
        let choice = |allow_occupied: bool| {
            pairs.iter().find(|&&(_, i, j)| {
                !block_placed[i] && !bowl_taken[j] && (allow_occupied || !holds_block(bowls[j]))
            })
        };
        let Some(&(_, i, j)) = choice(false).or_else(|| choice(true)) else {
            return Err(not_grounded(format!(
                "a move of the set: every {} holds a block",
                bowl_phrase.render()
            )));
        };
        Ok(Some((blocks[i].id, bowls[j].id)))
    }

    /// One move of a block to a place computed from the detections: on two
    /// blocks (the midpoint of their centres, refused unless they stand
    /// [`ON_TWO_SPAN_M`] apart with tops level within [`ON_TWO_LEVEL_M`]),
    /// or next to a block ([`NEXT_TO_M`] from its centre toward a side).
    /// The block is picked at its cell nearest the centroid of its cells
    /// and turned so that it lands square to the table's axes (its yaw
    /// measured from its cells, [`square_yaw`]), so that the blocks of a
    /// row stand side by side. The affordance network's heatmaps, for the
    /// nearest relation's wording, are kept for the explanation.
    pub(crate) fn decide_computed(
        &self,
        d: &Detected<'_>,
        relation: PlaceRelation,
        phrases: &[Referring],
        quoted: &str,
    ) -> Result<CascadeDecision> {
        let not_grounded = |what: String| -> Error {
            Refusal::NotGrounded {
                text: quoted.to_string(),
                what,
            }
            .into()
        };
        let hm = &d.observation.heightmap;
        let grid = hm.grid();
        let ids = ssr_affordance::resolve_phrases(phrases, &d.objects, grid, &self.naming)?
            .ok_or_else(|| {
                not_grounded(
                    "a computed place with a detector that does not say what it sees".into(),
                )
            })?;
        let find = |id: u32| {
            d.objects.iter().find(|o| o.id == id).ok_or_else(|| {
                Error::invalid_argument("detections", "a resolved object is not among them")
            })
        };
        let pick = find(ids[0])?;
        let references = ids[1..]
            .iter()
            .map(|&id| find(id))
            .collect::<Result<Vec<_>>>()?;
        // Centres to a fraction of a cell: the mean of each object's cells.
        let centre =
            |o: &SceneObject| mask_centroid(&o.mask, grid).unwrap_or(grid.pixel_to_world(o.center));
        let target = match relation {
            PlaceRelation::OnTwo => {
                let (a, b) = (references[0], references[1]);
                let span = (centre(a) - centre(b)).norm();
                let (ha, hb) = (top_height(hm, &a.mask), top_height(hm, &b.mask));
                let [lo, hi] = ON_TWO_SPAN_M;
                if span < lo - MEASURE_TOLERANCE_M
                    || span > hi + MEASURE_TOLERANCE_M
                    || (ha - hb).abs() > ON_TWO_LEVEL_M
                {
                    // A place no block can rest on.
                    return Err(Refusal::WrongReference {
                        text: quoted.to_string(),
                        relation: relation.name().to_string(),
                        phrase: format!("{} and {}", phrases[1].render(), phrases[2].render()),
                        expected: format!(
                            "two blocks {lo} to {hi} m apart with tops level within \
                             {ON_TWO_LEVEL_M} m for a block to rest on both (these stand \
                             {span:.3} m apart, their tops {:.3} m apart in height)",
                            (ha - hb).abs()
                        ),
                    }
                    .into());
                }
                nalgebra::center(&centre(a), &centre(b))
            }
            PlaceRelation::NextTo(dir) => {
                let [ux, uy] = dir.unit();
                centre(references[0]) + nalgebra::Vector2::new(ux, uy) * NEXT_TO_M
            }
            PlaceRelation::Spec(r) => {
                return Err(Error::invalid_argument(
                    "relation",
                    format!("`{}` goes through the learned stages", r.name()),
                ))
            }
        };
        let bounds = grid.bounds();
        let inside = |v: f64, [lo, hi]: [f64; 2]| {
            lo + BLOCK_HEIGHT_M / 2.0 <= v && v <= hi - BLOCK_HEIGHT_M / 2.0
        };
        if !(inside(target.x, bounds.x) && inside(target.y, bounds.y)) {
            return Err(not_grounded(format!(
                "a place off the table: ({:.3}, {:.3}) m",
                target.x, target.y
            )));
        }
        let place_cell = grid.world_to_pixel_clamped(&target);
        let turn = -square_yaw(&pick.mask, grid).unwrap_or(0.0);
        let text = proxy_wording(relation, phrases);
        let mut decision = self.computed_move(d, pick, &ids[1..], text, place_cell, turn)?;
        // The grip at the block's centroid and the place at the target, to a
        // fraction of a cell; the heights stay the heightmap's.
        let action = &mut decision.affordance.action;
        let grip = centre(pick);
        (action.pick.position.x, action.pick.position.y) = (grip.x, grip.y);
        (action.place.position.x, action.place.position.y) = (target.x, target.y);
        decision.place_target = Some([target.x, target.y]);
        Ok(decision)
    }
}

impl<D: ObjectSource, R: Reasoner, A: AffordanceModel> ProgramPolicy for CascadePolicy<D, R, A> {
    fn next_move(&mut self, observation: &Observation, program: &Program) -> Result<NextMove> {
        let decided = self.decide_next(observation, program)?;
        Ok(match (decided.step, decided.decision) {
            (Some(step), Some(decision)) => NextMove::Move {
                action: decision.affordance.action,
                step,
                remaining: decided.remaining,
            },
            _ => NextMove::Done,
        })
    }
}

/// The canonical wording of the relation nearest a computed place, which
/// the affordance network reads for the explanation's heatmaps: `stack
/// ... on ...` for a place on two blocks, the side relation for a place
/// next to a block.
fn proxy_wording(relation: PlaceRelation, phrases: &[Referring]) -> String {
    let plain = |p: &Referring| {
        let kind = p.kind.unwrap_or(ObjectKind::Block).noun();
        match &p.color {
            Some(c) => format!("{c} {kind}"),
            None => kind.to_string(),
        }
    };
    let side = match relation {
        PlaceRelation::NextTo(Dir::Left) => Relation::LeftOf,
        PlaceRelation::NextTo(Dir::Right) => Relation::RightOf,
        PlaceRelation::NextTo(Dir::Front) => Relation::InFrontOf,
        PlaceRelation::NextTo(Dir::Back) => Relation::Behind,
        _ => Relation::On,
    };
    match side {
        Relation::On => format!(
            "stack the {} on the {}",
            plain(&phrases[0]),
            plain(&phrases[1])
        ),
        r => format!(
            "put the {} {} the {}",
            plain(&phrases[0]),
            r.words(),
            plain(&phrases[1])
        ),
    }
}

/// The mean of `mask`'s cells on the table (world xy, metres); `None` for
/// an empty mask.
fn mask_centroid(mask: &Mask, grid: &HeightmapGrid) -> Option<nalgebra::Point2<f64>> {
    let (rows, cols) = mask.shape();
    let (mut sum, mut n) = (nalgebra::Vector2::zeros(), 0usize);
    for r in 0..rows {
        for c in 0..cols {
            if mask[(r, c)] {
                sum += grid.pixel_to_world(ssr_core::Pixel::new(r, c)).coords;
                n += 1;
            }
        }
    }
    (n > 0).then(|| nalgebra::Point2::from(sum / n as f64))
}

/// The highest observed height (metres) among `mask`'s cells: a block's
/// top.
fn top_height(hm: &ssr_core::Heightmap, mask: &Mask) -> f64 {
    let (rows, cols) = mask.shape();
    let mut top = 0f32;
    for r in 0..rows {
        for c in 0..cols {
            if mask[(r, c)] {
                top = top.max(hm.height()[(r, c)]);
            }
        }
    }
    f64::from(top)
}

/// The yaw (radians, in `[-pi/4, pi/4)`) of the square whose top `mask`
/// shows, in world axes: the angle whose two perpendicular extents of the
/// cells sum least (a square's projections are narrowest along its
/// edges), searched in steps of one degree. `None` for fewer than 9 cells.
pub fn square_yaw(mask: &Mask, grid: &HeightmapGrid) -> Option<f64> {
    let (rows, cols) = mask.shape();
    let points: Vec<nalgebra::Point2<f64>> = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| (r, c)))
        .filter(|&(r, c)| mask[(r, c)])
        .map(|(r, c)| grid.pixel_to_world(ssr_core::Pixel::new(r, c)))
        .collect();
    if points.len() < 9 {
        return None;
    }
    let extent = |u: [f64; 2]| {
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                let s = p.x * u[0] + p.y * u[1];
                (lo.min(s), hi.max(s))
            });
        hi - lo
    };
    (-45..45)
        .map(|deg| {
            let a = f64::from(deg).to_radians();
            let (s, c) = a.sin_cos();
            (a, extent([c, s]) + extent([-s, c]))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(a, _)| a)
}

/// How far inside a block's footprint (metres) [`support_height`] looks:
/// two cells, so that a neighbour's edge, which the fused views blur over
/// a cell or two, does not count as support.
const FOOTPRINT_INSET_M: f64 = 0.00625;

/// The highest observed surface (metres) under a block's footprint
/// centred at `xy` (a square of [`BLOCK_HEIGHT_M`] a side, axis-aligned,
/// inset by [`FOOTPRINT_INSET_M`]).
fn support_height(hm: &ssr_core::Heightmap, xy: nalgebra::Point2<f64>) -> f64 {
    let grid = hm.grid();
    let h = BLOCK_HEIGHT_M / 2.0 - FOOTPRINT_INSET_M;
    let (lo, hi) = (
        grid.world_to_pixel_clamped(&nalgebra::Point2::new(xy.x - h, xy.y - h)),
        grid.world_to_pixel_clamped(&nalgebra::Point2::new(xy.x + h, xy.y + h)),
    );
    let mut top = 0f32;
    for r in lo.row.min(hi.row)..=lo.row.max(hi.row) {
        for c in lo.col.min(hi.col)..=lo.col.max(hi.col) {
            top = top.max(hm.height()[(r, c)]);
        }
    }
    f64::from(top)
}

/// Sets the place pose's height: [`BLOCK_HEIGHT_M`] above the highest
/// surface under the block's footprint at the place.
fn set_place_height(d: &Detected<'_>, decision: &mut CascadeDecision) {
    let place = &mut decision.affordance.action.place;
    let xy = nalgebra::Point2::new(place.position.x, place.position.y);
    place.position.z = support_height(&d.observation.heightmap, xy) + BLOCK_HEIGHT_M;
}

/// How many of the objects nearest a move's place [`after_move`] tries as
/// the anchor of a phrase naming the moved block.
const MAX_LANDMARKS: usize = 6;

/// The phrase that names the block `decision` moves as the move leaves it
/// (its centre at the place), for the later steps' `moved` references:
/// its colour alone when no other detected block shares it, else nearest
/// the step's first reference, else its extreme direction, else nearest
/// one of the [`MAX_LANDMARKS`] objects nearest the place; each checked by
/// the referent checks on the detections with the block at the place.
fn after_move(
    d: &Detected<'_>,
    decision: &CascadeDecision,
    object: &Object,
    step: &Step,
    index: usize,
    quoted: &str,
    naming: &Naming,
) -> Result<Object> {
    let grid = d.observation.heightmap.grid();
    let action = &decision.affordance.action;
    let picked = decision.pick_object.or_else(|| {
        let cell = decision.affordance.pick_cell;
        d.objects
            .iter()
            .find(|o| o.mask[(cell.row, cell.col)])
            .map(|o| o.id)
    });
    let place = grid.world_to_pixel_clamped(&nalgebra::Point2::new(
        action.place.position.x,
        action.place.position.y,
    ));
    // The table as the move leaves it: the block at the place, and a block
    // it comes to rest on hidden under it (a bowl it lies in stays in
    // view), so that no phrase names the block by what can no longer be
    // seen.
    let target = nalgebra::Point2::new(action.place.position.x, action.place.position.y);
    let covered = |o: &SceneObject| {
        let kind = o
            .label
            .as_ref()
            .map(|l| l.kind)
            .or(o.appearance.map(|a| a.kind));
        kind == Some(ObjectKind::Block)
            && (grid.pixel_to_world(o.center) - target).norm() < BLOCK_HEIGHT_M
    };
    let after: Vec<SceneObject> = d
        .objects
        .iter()
        .filter(|o| Some(o.id) == picked || !covered(o))
        .map(|o| {
            let mut o = o.clone();
            if Some(o.id) == picked {
                o.center = place;
            }
            o
        })
        .collect();
    let plain = Object {
        form: Form::Unique,
        count: None,
        ..object.clone()
    };
    // Each candidate, and the object its anchor must name on the table
    // the move leaves (a phrase must not lean on a hidden object, nor on
    // another that the colour words happen to name once it is gone).
    let mut candidates: Vec<(Object, Option<u32>)> = vec![(plain.clone(), None)];
    let resolve = |phrase: &Referring, objects: &[SceneObject]| {
        ssr_affordance::resolve_phrases(std::slice::from_ref(phrase), objects, grid, naming)
            .ok()
            .flatten()
            .and_then(|ids| ids.first().copied())
    };
    if let Place::Relation { of, .. } = &step.to {
        let anchor = of[0].referring().and_then(|p| resolve(&p, &d.objects));
        if let Some(anchor) = anchor.filter(|id| after.iter().any(|o| o.id == *id)) {
            candidates.push((
                Object {
                    form: Form::Nearest(Box::new(of[0].clone())),
                    ..plain.clone()
                },
                Some(anchor),
            ));
        }
    }
    candidates.extend(Dir::ALL.map(|dir| {
        (
            Object {
                form: Form::Extreme(dir),
                ..plain.clone()
            },
            None,
        )
    }));
    // Nearest another object in view, those nearest the place first.
    let mut landmarks: Vec<(f64, Object, u32)> = after
        .iter()
        .filter(|o| Some(o.id) != picked)
        .filter_map(|o| {
            let (kind, color) = match (&o.label, &o.appearance) {
                (Some(l), _) => (l.kind, Some(l.color.as_str())),
                (None, Some(a)) => (
                    a.kind,
                    a.nearest_color_in_shade(
                        ssr_core::instruction::COLOR_WORDS,
                        naming.colors(),
                        naming.min_light,
                    ),
                ),
                (None, None) => return None,
            };
            let distance = (grid.pixel_to_world(o.center) - target).norm();
            Some((
                distance,
                Object::new(kind, Some(color?), Form::Unique),
                o.id,
            ))
        })
        .collect();
    landmarks.sort_by(|a, b| a.0.total_cmp(&b.0));
    candidates.extend(landmarks.into_iter().take(MAX_LANDMARKS).map(|(_, o, id)| {
        (
            Object {
                form: Form::Nearest(Box::new(o)),
                ..plain.clone()
            },
            Some(id),
        )
    }));
    for (candidate, anchor) in candidates {
        let Some(phrase) = candidate.referring() else {
            continue;
        };
        let anchored = match (&phrase.anchor, anchor) {
            (Some((_, a)), Some(id)) => resolve(a, &after) == Some(id),
            (None, _) => true,
            (Some(_), None) => false,
        };
        if anchored && picked.is_some() && resolve(&phrase, &after) == picked {
            return Ok(candidate);
        }
    }
    Err(Refusal::NotGrounded {
        text: quoted.to_string(),
        what: format!(
            "the block moved by step {index} as a later step's referent: where the move leaves \
             it, no phrase names it apart from the other {}s",
            plain.describe()
        ),
    }
    .into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_yaw_of_a_square_is_read_from_its_cells() {
        let grid = HeightmapGrid::ravens();
        for yaw_deg in [-40.0f64, -20.0, 0.0, 10.0, 30.0] {
            let yaw = yaw_deg.to_radians();
            let (s, c) = yaw.sin_cos();
            let centre = nalgebra::Point2::new(0.5, 0.0);
            let mut mask = Mask::new(grid.rows(), grid.cols(), false);
            for r in 0..grid.rows() {
                for col in 0..grid.cols() {
                    let p = grid.pixel_to_world(ssr_core::Pixel::new(r, col)) - centre;
                    let (u, v) = (c * p.x + s * p.y, -s * p.x + c * p.y);
                    mask[(r, col)] = u.abs() <= 0.02 && v.abs() <= 0.02;
                }
            }
            let found = square_yaw(&mask, &grid).unwrap();
            assert!(
                (found - yaw).abs() < 3f64.to_radians(),
                "a square at {yaw_deg} deg read as {} deg",
                found.to_degrees()
            );
        }
    }
}
