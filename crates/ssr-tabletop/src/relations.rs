//! The relations task family (RELATIONS_SPEC): where the picked block goes
//! relative to the objects the instruction names, and which object each
//! phrase names.
//!
//! A [`RelationScene`] is a pure function of (relation, colour split, seed)
//! like the middle task's [`Scene`]; the middle relation *is* that task, so
//! its scenes, seeds and test sets are the middle task's own, unchanged.
//! Every other relation draws six blocks and six bowls, a block to pick and
//! its references in one of three referent forms (unique, extreme, nearest
//! or farthest from an anchor), and redraws until every referent is met with
//! its 0.04 m margin and the target place is inside the workspace, free,
//! and not already where the block stands.
//!
//! Two compositions never occur in the training and validation streams
//! ([`Composition`]); each has a test set of its own.

use nalgebra::Point3;
use serde_json::{json, Map, Value};
pub use ssr_core::Relation;
use ssr_core::{Action, Error, ObjectKind, Result, WorkspaceBounds};

use crate::disk::object_labels;
use crate::executor::{execute_on, Executed, Outcome, SUCCESS_RADII_M};
use crate::objects::{TableObject, BLOCK_SIZE_M};
use crate::palette::{Color, ColorSplit};
use crate::rng::SimRng;
use crate::scene::{place_object, Direction, Scene, UNAMBIGUITY_MARGIN_M};

pub use ssr_core::relation::{reference_radius_m, SIDE_CLEARANCE_M};
/// A side relation succeeds with the offset along `u` in `r +` this range.
pub const SIDE_ALONG_M: [f64; 2] = [0.02, 0.12];
/// A side relation's largest sideways offset.
pub const SIDE_SIDEWAYS_M: f64 = 0.05;
/// `in` succeeds within this of the bowl's centre (CLIPort's tolerance).
pub const IN_RADIUS_M: f64 = 0.05;
/// `on` succeeds within this of the lower block's centre.
pub const ON_RADIUS_M: f64 = 0.02;
/// `middle` succeeds within this of the midpoint (the middle task's).
pub const MIDDLE_RADIUS_M: f64 = SUCCESS_RADII_M[0];

/// How a phrase names its object.
#[derive(Debug, Clone, PartialEq)]
pub enum Form {
    /// "the red block": the only object of its colour and kind.
    Unique,
    /// "the front red block": the extreme one of two or more in a direction.
    Extreme(Direction),
    /// "the red block nearest the blue bowl": of two or more, the one whose
    /// centre is nearest the anchor's.
    Nearest(Box<Referent>),
    /// "the red block farthest from the blue bowl".
    Farthest(Box<Referent>),
    /// "the second red block from the left": of two or more, the Kth
    /// (1-based) counted from a side along its axis, every consecutive pair
    /// at least [`UNAMBIGUITY_MARGIN_M`] apart along it (TASKS_SPEC).
    Ordinal(u32, Direction),
}

/// `first`, `second`, ... (1 to 10), as an instruction says an ordinal.
pub fn ordinal_word(k: u32) -> &'static str {
    const WORDS: [&str; 10] = [
        "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth",
        "tenth",
    ];
    WORDS
        .get((k as usize).wrapping_sub(1))
        .copied()
        .unwrap_or("last")
}

/// The wording families of [`RelationScene::wordings`], in its order.
pub const RELATION_WORDINGS: [&str; 5] =
    ["canonical", "verbs", "synonyms", "postposed", "sentence"];

/// A phrase that names one object by colour and kind, in one form.
#[derive(Debug, Clone, PartialEq)]
pub struct Referent {
    /// The object it names.
    pub id: u32,
    /// Its colour.
    pub color: Color,
    /// Its kind.
    pub kind: ObjectKind,
    /// How it is told apart from the others of its colour and kind.
    pub form: Form,
}

impl Referent {
    /// The form's name in labels: `unique`, `extreme`, `nearest`, `farthest`.
    pub fn form_name(&self) -> &'static str {
        match self.form {
            Form::Unique => "unique",
            Form::Extreme(_) => "extreme",
            Form::Nearest(_) => "nearest",
            Form::Farthest(_) => "farthest",
            Form::Ordinal(..) => "ordinal",
        }
    }

    /// The phrase, with its article: `the front red block`, `the red block
    /// nearest the blue bowl`.
    pub fn phrase(&self) -> String {
        let noun = format!("{} {}", self.color.name(), self.kind.noun());
        match &self.form {
            Form::Unique => format!("the {noun}"),
            Form::Extreme(d) => format!("the {} {noun}", d.name()),
            Form::Nearest(anchor) => format!("the {noun} nearest {}", anchor.phrase()),
            Form::Farthest(anchor) => format!("the {noun} farthest from {}", anchor.phrase()),
            Form::Ordinal(k, d) => format!("the {} {noun} from the {}", ordinal_word(*k), d.name()),
        }
    }

    /// The phrase worded after the noun where the form allows: `the red
    /// block on the left`, `the red block in front`, `the red block closest
    /// to the blue bowl`, `the red block furthest from ...` (a unique
    /// referent as [`Referent::phrase`]).
    pub fn postposed(&self) -> String {
        let noun = format!("{} {}", self.color.name(), self.kind.noun());
        match &self.form {
            Form::Unique => format!("the {noun}"),
            Form::Extreme(d) => match d.name() {
                "front" => format!("the {noun} in front"),
                "back" => format!("the {noun} at the back"),
                side => format!("the {noun} on the {side}"),
            },
            Form::Nearest(anchor) => format!("the {noun} closest to {}", anchor.postposed()),
            Form::Farthest(anchor) => format!("the {noun} furthest from {}", anchor.postposed()),
            Form::Ordinal(k, d) => {
                format!("the {} {noun} from the {} side", ordinal_word(*k), d.name())
            }
        }
    }

    /// The anchor a nearest or farthest referent is measured from.
    pub fn anchor(&self) -> Option<&Referent> {
        match &self.form {
            Form::Nearest(a) | Form::Farthest(a) => Some(a),
            _ => None,
        }
    }

    /// The object the phrase names among `objects`, by RELATIONS_SPEC's
    /// rules and margins: `None` when the scene does not meet them (no
    /// candidate, a unique form with several, or a lead under 0.04 m).
    pub fn resolve(&self, objects: &[TableObject]) -> Option<u32> {
        let candidates: Vec<&TableObject> = objects
            .iter()
            .filter(|o| o.kind == self.kind && o.color == self.color)
            .collect();
        match &self.form {
            Form::Unique => match candidates.as_slice() {
                [only] => Some(only.id),
                _ => None,
            },
            Form::Extreme(d) => leader(&candidates, |o| d.key(&o.position)).map(|o| o.id),
            Form::Nearest(anchor) | Form::Farthest(anchor) => {
                let a = anchor.resolve(objects)?;
                let a = objects.iter().find(|o| o.id == a)?.position;
                let sign = if matches!(self.form, Form::Nearest(_)) {
                    -1.0
                } else {
                    1.0
                };
                leader(&candidates, |o| sign * xy_distance(&o.position, &a)).map(|o| o.id)
            }
            Form::Ordinal(k, d) => {
                let k = *k as usize;
                if candidates.len() < 2 || k == 0 || k > candidates.len() {
                    return None;
                }
                let mut sorted = candidates.clone();
                sorted.sort_by(|a, b| d.key(&b.position).total_cmp(&d.key(&a.position)));
                let spaced = sorted
                    .windows(2)
                    .all(|w| d.key(&w[0].position) - d.key(&w[1].position) >= UNAMBIGUITY_MARGIN_M);
                spaced.then(|| sorted[k - 1].id)
            }
        }
    }
}

/// Of two or more candidates, the one with the largest key, when it leads
/// the runner-up by at least [`UNAMBIGUITY_MARGIN_M`].
fn leader<'a>(
    candidates: &[&'a TableObject],
    key: impl Fn(&TableObject) -> f64,
) -> Option<&'a TableObject> {
    if candidates.len() < 2 {
        return None;
    }
    let mut sorted = candidates.to_vec();
    sorted.sort_by(|a, b| key(b).total_cmp(&key(a)));
    (key(sorted[0]) - key(sorted[1]) >= UNAMBIGUITY_MARGIN_M).then_some(sorted[0])
}

fn xy_distance(a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
}

/// The success test of an episode, stated with its numbers so that any
/// scorer can apply it without knowing the relation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SuccessTest {
    /// The block's final centre within `radius` of `center` (xy).
    Radius {
        /// The target, xy metres.
        center: [f64; 2],
        /// The radius, metres.
        radius: f64,
    },
    /// Stacked: within `radius` of the lower block's centre and resting on
    /// it.
    On {
        /// The lower block.
        reference_id: u32,
        /// Its centre, xy metres.
        center: [f64; 2],
        /// The radius, metres.
        radius: f64,
    },
    /// Beside a reference: the offset `s = (P - R) . direction` within
    /// `along`, the sideways offset at most `sideways`.
    Side {
        /// The reference object.
        reference_id: u32,
        /// Its centre, xy metres.
        reference: [f64; 2],
        /// The unit vector `u`.
        direction: [f64; 2],
        /// The range of `s`, metres.
        along: [f64; 2],
        /// The largest sideways offset, metres.
        sideways: f64,
    },
    /// Past a line toward an edge of the table: `(P - point) . direction
    /// >= 0` (a side of the table, TASKS_SPEC).
    Beyond {
        /// A point of the line, xy metres.
        point: [f64; 2],
        /// The unit vector toward the edge.
        direction: [f64; 2],
    },
}

impl SuccessTest {
    /// True when a block resting at `final_position` (its centre) meets the
    /// test.
    pub fn passes(&self, final_position: &Point3<f64>) -> bool {
        let p = [final_position.x, final_position.y];
        match *self {
            SuccessTest::Radius { center, radius } => dist2(p, center) < radius,
            SuccessTest::On { center, radius, .. } => {
                // Resting on the block: its centre one block above the
                // lower block's centre, which stands on the table.
                let on_top = (final_position.z - 1.5 * BLOCK_SIZE_M).abs() < 1e-3;
                dist2(p, center) < radius && on_top
            }
            SuccessTest::Side {
                reference,
                direction: u,
                along,
                sideways,
                ..
            } => {
                let d = [p[0] - reference[0], p[1] - reference[1]];
                let s = d[0] * u[0] + d[1] * u[1];
                let t = (d[0] * -u[1] + d[1] * u[0]).abs();
                along[0] <= s && s <= along[1] && t <= sideways
            }
            SuccessTest::Beyond {
                point,
                direction: u,
            } => (p[0] - point[0]) * u[0] + (p[1] - point[1]) * u[1] >= 0.0,
        }
    }

    /// The test as the `success` label of `episode.json`.
    pub fn to_json(&self) -> Value {
        match *self {
            SuccessTest::Radius { center, radius } => {
                json!({"kind": "radius", "center": center, "radius": radius})
            }
            SuccessTest::On {
                reference_id,
                center,
                radius,
            } => {
                json!({"kind": "on", "reference_id": reference_id, "center": center, "radius": radius})
            }
            SuccessTest::Side {
                reference_id,
                reference,
                direction,
                along,
                sideways,
            } => json!({
                "kind": "side",
                "reference_id": reference_id,
                "reference": reference,
                "direction": direction,
                "along": along,
                "sideways": sideways,
            }),
            SuccessTest::Beyond { point, direction } => {
                json!({"kind": "beyond", "point": point, "direction": direction})
            }
        }
    }
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// The compositions that never occur in training or validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Composition {
    /// A nearest or farthest referent naming the block to pick (in training
    /// these forms name only references).
    NearestPick,
    /// `behind` with a block as its reference (in training `behind` takes
    /// only bowls).
    BehindBlock,
    /// An ordinal naming the block to pick (`the second red block from
    /// the left`). No training scene has an ordinal: the cascade resolves
    /// ordinals from its detections, and nothing of them is learned.
    OrdinalPick,
    /// An ordinal naming a reference (`... behind the second blue bowl
    /// from the left`; TASKS_SPEC's held-out composition).
    OrdinalReference,
}

impl Composition {
    /// Every held-out composition.
    pub const ALL: [Composition; 4] = [
        Composition::NearestPick,
        Composition::BehindBlock,
        Composition::OrdinalPick,
        Composition::OrdinalReference,
    ];

    /// The name on the command line and in labels.
    pub fn name(self) -> &'static str {
        match self {
            Composition::NearestPick => "nearest-pick",
            Composition::BehindBlock => "behind-block",
            Composition::OrdinalPick => "ordinal-pick",
            Composition::OrdinalReference => "ordinal-reference",
        }
    }

    /// The composition named `name`.
    pub fn parse(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|c| c.name() == name)
            .ok_or_else(|| {
                Error::invalid_argument(
                    "composition",
                    format!(
                        "`{name}` is not a held-out composition; expected one of {}",
                        Self::ALL.map(Self::name).join(", ")
                    ),
                )
            })
    }
}

/// A region of the table a block is put in (TASKS_SPEC's `region`
/// family): a corner, the centre, or a side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Region {
    /// The corner of a front/back edge and a left/right edge.
    Corner(Direction, Direction),
    /// The centre of the table.
    Centre,
    /// The middle of one edge.
    Side(Direction),
}

impl Region {
    /// Every region: four corners, the centre, four sides.
    pub const ALL: [Region; 9] = [
        Region::Corner(Direction::Front, Direction::Left),
        Region::Corner(Direction::Front, Direction::Right),
        Region::Corner(Direction::Back, Direction::Left),
        Region::Corner(Direction::Back, Direction::Right),
        Region::Centre,
        Region::Side(Direction::Left),
        Region::Side(Direction::Right),
        Region::Side(Direction::Front),
        Region::Side(Direction::Back),
    ];

    /// The region in the canonical wording: `in the front left corner of
    /// the table`, `in the centre of the table`, `on the left side of the
    /// table`.
    pub fn words(self) -> String {
        match self {
            Region::Corner(a, b) => format!("in the {} {} corner of the table", a.name(), b.name()),
            Region::Centre => "in the centre of the table".to_string(),
            Region::Side(d) => format!("on the {} side of the table", d.name()),
        }
    }

    /// The region as geometry ([`ssr_core::relation::TableRegion`]).
    pub fn table_region(self) -> ssr_core::relation::TableRegion {
        let unit = |d: Direction| match d {
            Direction::Left => [0.0, 1.0],
            Direction::Right => [0.0, -1.0],
            Direction::Front => [-1.0, 0.0],
            Direction::Back => [1.0, 0.0],
        };
        let toward = match self {
            Region::Corner(a, b) => vec![unit(a), unit(b)],
            Region::Centre => vec![],
            Region::Side(d) => vec![unit(d)],
        };
        ssr_core::relation::TableRegion { toward }
    }

    /// The success test of a block put in it: a corner or the centre
    /// within [`ssr_core::relation::REGION_RADIUS_M`] of the target, a side
    /// past the line [`ssr_core::relation::REGION_INSET_M`] inside its edge.
    pub fn success(self) -> SuccessTest {
        let region = self.table_region();
        let target = region.target(&WorkspaceBounds::ravens());
        match region.toward.as_slice() {
            [u] => SuccessTest::Beyond {
                point: target,
                direction: *u,
            },
            _ => SuccessTest::Radius {
                center: target,
                radius: ssr_core::relation::REGION_RADIUS_M,
            },
        }
    }
}

/// One episode of the relations family.
#[derive(Debug, Clone, PartialEq)]
pub struct RelationScene {
    /// The relation.
    pub relation: Relation,
    /// The colour split.
    pub split: ColorSplit,
    /// The seed.
    pub seed: u64,
    /// The held-out composition it belongs to, if any.
    pub composition: Option<Composition>,
    /// The twelve objects, ids 1 to 12 (shuffled: neither id nor order
    /// gives a role away).
    pub objects: Vec<TableObject>,
    /// The block to pick.
    pub pick: Referent,
    /// The references that fix the target place.
    pub references: Vec<Referent>,
    /// Where the picked block's centre should end up.
    pub target_place_position: Point3<f64>,
    /// The success test.
    pub success: SuccessTest,
    /// The table region the block goes to, in a scene of the `region`
    /// family (then `references` is empty, and `relation` is only the
    /// relation whose layout the table was drawn with).
    pub region: Option<Region>,
}

/// Draws before a seed is given up.
const MAX_DRAWS: usize = 10_000;

impl RelationScene {
    /// The scene of `seed` for `relation` in `split`, from the training and
    /// validation stream: never a held-out composition. The middle relation
    /// gives the middle task's own scene ([`Scene::sample`]).
    pub fn sample(relation: Relation, split: ColorSplit, seed: u64) -> Result<Self> {
        if relation == Relation::Middle {
            return Ok(Self::from_middle(&Scene::sample(split, seed)?));
        }
        Self::draw(relation, split, seed, None)
    }

    /// The scene of `seed` of a held-out composition (`behind` with a block
    /// reference, or any one-reference relation with a nearest or farthest
    /// block to pick).
    pub fn sample_composition(
        composition: Composition,
        split: ColorSplit,
        seed: u64,
    ) -> Result<Self> {
        let relation = match composition {
            Composition::BehindBlock => Relation::Behind,
            Composition::NearestPick | Composition::OrdinalPick | Composition::OrdinalReference => {
                // The relation is drawn from the seed, so the set spans them.
                let mut rng = SimRng::new(seed ^ 0x6e65_6172_6573_7421);
                *rng.choose(&Relation::ALL[1..])
            }
        };
        Self::draw(relation, split, seed, Some(composition))
    }

    /// The middle task's scene in this family's terms.
    pub fn from_middle(scene: &Scene) -> Self {
        let object = |id: u32| scene.object(id).copied();
        let referent = |id: u32, form: Form| {
            let o = object(id).unwrap_or(scene.objects[0]);
            Referent {
                id,
                color: o.color,
                kind: o.kind,
                form,
            }
        };
        let t = scene.target_place_position;
        Self {
            relation: Relation::Middle,
            split: scene.split,
            seed: scene.seed,
            composition: None,
            objects: scene.objects.clone(),
            pick: referent(scene.target_block_id, Form::Unique),
            references: vec![
                referent(
                    scene.referenced_block_id,
                    Form::Extreme(scene.slots.block_direction),
                ),
                referent(
                    scene.referenced_bowl_id,
                    Form::Extreme(scene.slots.bowl_direction),
                ),
            ],
            target_place_position: t,
            success: SuccessTest::Radius {
                center: [t.x, t.y],
                radius: MIDDLE_RADIUS_M,
            },
            region: None,
        }
    }

    /// The scene of `seed` of the `region` family: one block, named in any
    /// referent form (unique, extreme, ordinal), to a corner, the centre or
    /// a side of the table, whose target no other object covers. The table
    /// is laid out as a relation scene's (its reference a distractor).
    pub fn sample_region(split: ColorSplit, seed: u64) -> Result<Self> {
        let mut rng = SimRng::new(seed ^ 0x7265_6769_6f6e_2121);
        for _ in 0..MAX_DRAWS {
            let relation = *rng.choose(&Relation::ALL[1..]);
            let composition = *rng.choose(&[None, Some(Composition::OrdinalPick)]);
            let region = *rng.choose(&Region::ALL);
            let Some(mut scene) = try_draw(relation, split, seed, composition, &mut rng) else {
                continue;
            };
            // Where the block should end up: the region's target (for a
            // side, the middle of its band).
            let target = region.table_region().aim(&WorkspaceBounds::ravens());
            let target = Point3::new(target[0], target[1], BLOCK_SIZE_M / 2.0);
            let success = region.success();
            let pick = scene.pick.id;
            let free = scene.objects.iter().filter(|o| o.id != pick).all(|o| {
                xy_distance(&o.position, &target) >= 0.02 + reference_radius_m(o.kind) + 0.01
            });
            let already = scene
                .object(pick)
                .is_some_and(|p| success.passes(&p.position));
            if !free || already {
                continue;
            }
            scene.composition = None;
            scene.references.clear();
            scene.target_place_position = target;
            scene.success = success;
            scene.region = Some(region);
            return Ok(scene);
        }
        Err(Error::invalid_argument(
            "scene seed",
            format!("no valid region scene for seed {seed} after {MAX_DRAWS} draws"),
        ))
    }

    fn draw(
        relation: Relation,
        split: ColorSplit,
        seed: u64,
        composition: Option<Composition>,
    ) -> Result<Self> {
        // Each relation (and each held-out set) draws from its own stream.
        let salt = Relation::ALL
            .iter()
            .position(|r| *r == relation)
            .unwrap_or(0) as u64
            + composition.map_or(0, |c| 16 + c as u64);
        let mut rng = SimRng::new(seed ^ (salt.wrapping_mul(0x9e37_79b9_7f4a_7c15)));
        for _ in 0..MAX_DRAWS {
            if let Some(scene) = try_draw(relation, split, seed, composition, &mut rng) {
                return Ok(scene);
            }
        }
        Err(Error::invalid_argument(
            "scene seed",
            format!(
                "no valid {} scene for seed {seed} after {MAX_DRAWS} draws",
                relation.name()
            ),
        ))
    }

    /// The instruction in the canonical wording: `put the front red block
    /// to the left of the blue bowl`, `stack the green block on the yellow
    /// block`; the middle relation in the paper's template.
    pub fn instruction(&self) -> String {
        if let Some(region) = self.region {
            return format!("put {} {}", self.pick.phrase(), region.words());
        }
        match self.relation {
            Relation::Middle => {
                let [a, b] = [&self.references[0], &self.references[1]];
                let strip = |r: &Referent| r.phrase().trim_start_matches("the ").to_string();
                format!(
                    "pick the {} block in the middle of {} and {}",
                    self.pick.color.name(),
                    strip(a),
                    strip(b)
                )
            }
            Relation::On => format!(
                "stack {} on {}",
                self.pick.phrase(),
                self.references[0].phrase()
            ),
            r => format!(
                "put {} {} {}",
                self.pick.phrase(),
                r.words(),
                self.references[0].phrase()
            ),
        }
    }

    /// The instruction in each of [`RELATION_WORDINGS`]' families, as a
    /// person might type it (`canonical` is [`RelationScene::instruction`]):
    /// other verbs, other words for the relation (`into`, `on top of`, `on
    /// the left side of`), referents worded after the noun (`the red block
    /// on the left`, `closest to`, `furthest from`), and a sentence with
    /// capitals and a full stop. Each reads as one step in the canonical
    /// wording (`ssr_language::read`). The middle relation has its own
    /// families (`crate::Paraphrase`); for it every entry is the canonical
    /// wording.
    ///
    /// ```
    /// use ssr_tabletop::{ColorSplit, Relation, RelationScene};
    ///
    /// let scene = RelationScene::sample(Relation::LeftOf, ColorSplit::Seen, 3)?;
    /// for (family, text) in scene.wordings() {
    ///     let program = ssr_language::read(&text)?;
    ///     assert_eq!(program.steps[0].model_text(), scene.instruction(), "{family}: {text}");
    /// }
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    pub fn wordings(&self) -> Vec<(&'static str, String)> {
        let canonical = self.instruction();
        if let Some(region) = self.region {
            let p = &self.pick;
            let (to, synonym) = match region {
                Region::Corner(a, b) => (
                    format!("to the {} {} corner", a.name(), b.name()),
                    format!("into the {} {} corner of the table", b.name(), a.name()),
                ),
                Region::Centre => (
                    "to the center of the table".to_string(),
                    "in the middle of the table".to_string(),
                ),
                Region::Side(d) => (
                    format!("to the {} side of the table", d.name()),
                    match d {
                        Direction::Front | Direction::Back => {
                            format!("at the {} of the table", d.name())
                        }
                        _ => format!("on the {} hand side of the table", d.name()),
                    },
                ),
            };
            let mut sentence = format!("Place {} {}.", p.phrase(), region.words());
            sentence[..1].make_ascii_uppercase();
            let families = [
                canonical.clone(),
                format!("move {} {to}", p.phrase()),
                format!("put {} {synonym}", p.phrase()),
                format!("put {} {}", p.postposed(), region.words()),
                sentence,
            ];
            return RELATION_WORDINGS.iter().copied().zip(families).collect();
        }
        if self.relation == Relation::Middle {
            return RELATION_WORDINGS
                .iter()
                .map(|f| (*f, canonical.clone()))
                .collect();
        }
        let (p, r) = (&self.pick, &self.references[0]);
        let (verbs, synonyms) = match self.relation {
            Relation::In => ("into", "inside"),
            Relation::On => ("on top of", "onto"),
            Relation::LeftOf => ("left of", "on the left side of"),
            Relation::RightOf => ("right of", "on the right hand side of"),
            Relation::InFrontOf => ("in front of", "in front of"),
            Relation::Behind | Relation::Middle => ("behind", "behind"),
        };
        let sentence = {
            let mut text = format!("Move {} {} {}.", p.phrase(), verbs, r.phrase());
            text = text.replace(" block", " cube");
            text
        };
        vec![
            ("canonical", canonical),
            (
                "verbs",
                format!("place {} {verbs} {}", p.phrase(), r.phrase()),
            ),
            (
                "synonyms",
                format!("set {} {synonyms} {}", p.phrase(), r.phrase()),
            ),
            (
                "postposed",
                format!(
                    "put {} {} {}",
                    p.postposed(),
                    self.relation.words(),
                    r.postposed()
                ),
            ),
            ("sentence", sentence),
        ]
    }

    /// The object with `id`.
    pub fn object(&self, id: u32) -> Option<&TableObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// The roles of object `id`: `pick`, `place` (a reference) and `anchor`
    /// (an object a referent is measured from).
    pub fn roles(&self, id: u32) -> Vec<&'static str> {
        let mut roles = Vec::new();
        if self.pick.id == id {
            roles.push("pick");
        }
        if self.references.iter().any(|r| r.id == id) {
            roles.push("place");
        }
        if self.anchors().any(|a| a.id == id) {
            roles.push("anchor");
        }
        roles
    }

    /// Every referent of the instruction: the pick, the references, and
    /// their anchors.
    pub fn referents(&self) -> Vec<&Referent> {
        let mut out = Vec::new();
        for r in std::iter::once(&self.pick).chain(&self.references) {
            let mut next = Some(r);
            while let Some(r) = next {
                out.push(r);
                next = r.anchor();
            }
        }
        out
    }

    fn anchors(&self) -> impl Iterator<Item = &Referent> {
        self.referents()
            .into_iter()
            .filter(|r| r.id != self.pick.id && !self.references.iter().any(|p| p.id == r.id))
            .collect::<Vec<_>>()
            .into_iter()
    }

    /// The labels of `episode.json` (RELATIONS_SPEC's keys beside the
    /// objects): `task`, `target_place_position`, `success`, each object's
    /// roles, and the referent forms used.
    pub fn labels(&self) -> Map<String, Value> {
        let objects: Vec<Value> = self
            .objects
            .iter()
            .map(|o| {
                let mut m = object_labels(o);
                m.insert("roles".into(), json!(self.roles(o.id)));
                Value::Object(m)
            })
            .collect();
        let forms: Vec<&str> = self.referents().iter().map(|r| r.form_name()).collect();
        let mut m = Map::new();
        match self.region {
            Some(region) => {
                m.insert("task".into(), json!("region"));
                m.insert("region".into(), json!(region.words()));
            }
            None => {
                m.insert("task".into(), json!(self.relation.name()));
            }
        }
        m.insert("split".into(), json!(self.split));
        m.insert("seed".into(), json!(self.seed));
        if let Some(c) = self.composition {
            m.insert("composition".into(), json!(c.name()));
        }
        m.insert("objects".into(), Value::Array(objects));
        m.insert("target_block_id".into(), json!(self.pick.id));
        m.insert(
            "target_place_position".into(),
            json!(self.target_place_position),
        );
        m.insert("success".into(), self.success.to_json());
        m.insert("referent_forms".into(), json!(forms));
        m.insert(
            "relevant_object_ids".into(),
            json!(self.references.iter().map(|r| r.id).collect::<Vec<_>>()),
        );
        m
    }

    /// The oracle's demonstration: the block to pick at its top face's
    /// centre, released with its centre over the target.
    pub fn oracle_action(&self) -> Result<Action> {
        let block = self.object(self.pick.id).ok_or_else(|| {
            Error::invalid_argument(
                "scene",
                format!("block {} is not in the scene", self.pick.id),
            )
        })?;
        Ok(crate::executor::top_to_top(
            block,
            &self.target_place_position,
            0.0,
        ))
    }

    /// Executes `action` with the suction executor and scores it with the
    /// episode's success test (`success_010` holds the test's verdict;
    /// `success_005` whether the block also came within 0.05 m of the
    /// target place).
    pub fn execute(&self, action: &Action) -> Result<(Outcome, Vec<TableObject>)> {
        let Executed { picked, objects } = execute_on(&self.objects, action)?;
        let Some((id, moved)) = picked else {
            return Ok((Outcome::nothing_picked(), objects));
        };
        let picked_target = id == self.pick.id;
        let t = self.target_place_position;
        let distance = picked_target.then(|| xy_distance(&moved, &t));
        Ok((
            Outcome {
                picked: Some(id),
                picked_target,
                final_position: Some(moved),
                distance_m: distance,
                success_010: picked_target && self.success.passes(&moved),
                success_005: distance.is_some_and(|d| d < SUCCESS_RADII_M[1]),
            },
            objects,
        ))
    }
}

/// The target place (xy) of a block put in `relation` to the reference `r`
/// where it stands, and the success test of RELATIONS_SPEC for it (the
/// middle relation, of two references, is not one of these: `None`).
pub(crate) fn relation_target(
    relation: Relation,
    r: &TableObject,
) -> Option<([f64; 2], SuccessTest)> {
    Some(match relation {
        Relation::In => (
            [r.position.x, r.position.y],
            SuccessTest::Radius {
                center: [r.position.x, r.position.y],
                radius: IN_RADIUS_M,
            },
        ),
        Relation::On => (
            [r.position.x, r.position.y],
            SuccessTest::On {
                reference_id: r.id,
                center: [r.position.x, r.position.y],
                radius: ON_RADIUS_M,
            },
        ),
        side => {
            let u = side.side()?;
            let rr = reference_radius_m(r.kind);
            (
                side.target_place(&[([r.position.x, r.position.y], r.kind)])?,
                SuccessTest::Side {
                    reference_id: r.id,
                    reference: [r.position.x, r.position.y],
                    direction: u,
                    along: [rr + SIDE_ALONG_M[0], rr + SIDE_ALONG_M[1]],
                    sideways: SIDE_SIDEWAYS_M,
                },
            )
        }
    })
}

/// What one draw lays out before placing: for each referent of the scene,
/// its colour, kind and form kind.
fn try_draw(
    relation: Relation,
    split: ColorSplit,
    seed: u64,
    composition: Option<Composition>,
    rng: &mut SimRng,
) -> Option<RelationScene> {
    let mut colors = split.colors();
    rng.shuffle(&mut colors);
    // The pick: a block, unique or extreme (nearest / farthest only in the
    // held-out composition).
    let pick_form = match composition {
        Some(Composition::NearestPick) => *rng.choose(&[FormKind::Nearest, FormKind::Farthest]),
        Some(Composition::OrdinalPick) => FormKind::Ordinal,
        _ => *rng.choose(&[FormKind::Unique, FormKind::Extreme]),
    };
    let ref_kind = match (relation, composition) {
        (Relation::In, _) => ObjectKind::Bowl,
        (Relation::On, _) | (_, Some(Composition::BehindBlock)) => ObjectKind::Block,
        (Relation::Behind, _) => ObjectKind::Bowl,
        _ => *rng.choose(&[ObjectKind::Block, ObjectKind::Bowl]),
    };
    let ref_form = match pick_form {
        _ if composition == Some(Composition::OrdinalReference) => FormKind::Ordinal,
        // One anchor per scene keeps twelve objects enough.
        FormKind::Nearest | FormKind::Farthest => {
            *rng.choose(&[FormKind::Unique, FormKind::Extreme])
        }
        _ => *rng.choose(&[
            FormKind::Unique,
            FormKind::Extreme,
            FormKind::Nearest,
            FormKind::Farthest,
        ]),
    };
    // Colours: the pick's, the reference's (another colour), and an
    // anchor's when a form needs one.
    let (cp, cr, ca) = (colors[0], colors[1], colors[2]);
    let anchor_kind = *rng.choose(&[ObjectKind::Block, ObjectKind::Bowl]);
    let needs_anchor = pick_form.has_anchor() || ref_form.has_anchor();

    // How many objects of each (colour, kind) the forms need.
    let mut groups: Vec<(ObjectKind, Color, usize)> = Vec::new();
    let count = |form: FormKind, rng: &mut SimRng| match form {
        FormKind::Unique => 1,
        _ => 2 + rng.below(2),
    };
    let n_pick = count(pick_form, rng);
    groups.push((ObjectKind::Block, cp, n_pick));
    let n_ref = count(ref_form, rng);
    groups.push((ref_kind, cr, n_ref));
    if needs_anchor {
        let anchor_form = *rng.choose(&[FormKind::Unique, FormKind::Extreme]);
        let n_anchor = count(anchor_form, rng);
        groups.push((anchor_kind, ca, n_anchor));
    }
    let blocks: usize = groups
        .iter()
        .filter(|g| g.0 == ObjectKind::Block)
        .map(|g| g.2)
        .sum();
    let bowls: usize = groups
        .iter()
        .filter(|g| g.0 == ObjectKind::Bowl)
        .map(|g| g.2)
        .sum();
    if blocks > 6 || bowls > 6 {
        return None;
    }
    // The rest of each kind in the colours no referent of that kind uses.
    let used = |kind: ObjectKind| -> Vec<Color> {
        groups.iter().filter(|g| g.0 == kind).map(|g| g.1).collect()
    };
    let mut specs: Vec<(ObjectKind, Color)> = Vec::with_capacity(12);
    for (kind, n) in [
        (ObjectKind::Bowl, 6 - bowls),
        (ObjectKind::Block, 6 - blocks),
    ] {
        for g in groups.iter().filter(|g| g.0 == kind) {
            specs.extend(std::iter::repeat_n((g.0, g.1), g.2));
        }
        let taken = used(kind);
        let free: Vec<Color> = colors
            .iter()
            .copied()
            .filter(|c| !taken.contains(c))
            .collect();
        for _ in 0..n {
            specs.push((kind, *rng.choose(&free)));
        }
    }
    let mut placed: Vec<TableObject> = Vec::with_capacity(12);
    for (kind, color) in specs {
        let object = place_object(rng, kind, color, &placed)?;
        placed.push(object);
    }
    // Shuffle, then number 1..=12.
    let mut order: Vec<usize> = (0..placed.len()).collect();
    rng.shuffle(&mut order);
    let objects: Vec<TableObject> = order
        .iter()
        .enumerate()
        .map(|(new, &old)| TableObject {
            id: new as u32 + 1,
            ..placed[old]
        })
        .collect();

    // The referents, formed and resolved against the laid-out table.
    let anchor = if needs_anchor {
        let n = objects
            .iter()
            .filter(|o| o.kind == anchor_kind && o.color == ca)
            .count();
        Some(make_referent(
            &objects,
            anchor_kind,
            ca,
            if n == 1 {
                FormKind::Unique
            } else {
                FormKind::Extreme
            },
            None,
            rng,
        )?)
    } else {
        None
    };
    let pick = make_referent(
        &objects,
        ObjectKind::Block,
        cp,
        pick_form,
        anchor.as_ref(),
        rng,
    )?;
    let reference = make_referent(&objects, ref_kind, cr, ref_form, anchor.as_ref(), rng)?;
    let p = objects.iter().find(|o| o.id == pick.id)?;
    let r = objects.iter().find(|o| o.id == reference.id)?;

    let (target_xy, success) = relation_target(relation, r)?;
    let z = match relation {
        Relation::On => r.position.z + BLOCK_SIZE_M,
        _ => BLOCK_SIZE_M / 2.0,
    };
    let target = Point3::new(target_xy[0], target_xy[1], z);

    // The target place's rules.
    let ws = WorkspaceBounds::ravens();
    let half = BLOCK_SIZE_M * std::f64::consts::FRAC_1_SQRT_2;
    let inside = ws.x[0] + half <= target.x
        && target.x <= ws.x[1] - half
        && ws.y[0] + half <= target.y
        && target.y <= ws.y[1] - half;
    let exempt = |o: &TableObject| {
        o.id == p.id || (matches!(relation, Relation::In | Relation::On) && o.id == r.id)
    };
    let free = objects
        .iter()
        .filter(|o| !exempt(o))
        .all(|o| xy_distance(&o.position, &target) >= 0.02 + reference_radius_m(o.kind) + 0.01);
    let already = success.passes(&p.position);
    if !inside || !free || already {
        return None;
    }
    Some(RelationScene {
        relation,
        split,
        seed,
        composition,
        objects,
        pick,
        references: vec![reference],
        target_place_position: target,
        success,
        region: None,
    })
}

/// A referent form before its object is known.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FormKind {
    Unique,
    Extreme,
    Nearest,
    Farthest,
    Ordinal,
}

impl FormKind {
    fn has_anchor(self) -> bool {
        matches!(self, FormKind::Nearest | FormKind::Farthest)
    }
}

/// The referent of (`kind`, `color`) in `form` on `objects`, checked with
/// [`Referent::resolve`]; `None` when the table does not meet the form's
/// margin (the draw is then redone). An extreme form tries the four
/// directions from a seeded start.
fn make_referent(
    objects: &[TableObject],
    kind: ObjectKind,
    color: Color,
    form: FormKind,
    anchor: Option<&Referent>,
    rng: &mut SimRng,
) -> Option<Referent> {
    let with = |form: Form| Referent {
        id: 0,
        color,
        kind,
        form,
    };
    let candidates: Vec<Form> = match form {
        FormKind::Unique => vec![Form::Unique],
        FormKind::Extreme => {
            let start = rng.below(4);
            (0..4)
                .map(|k| Form::Extreme(Direction::ALL[(start + k) % 4]))
                .collect()
        }
        FormKind::Nearest => vec![Form::Nearest(Box::new(anchor?.clone()))],
        FormKind::Farthest => vec![Form::Farthest(Box::new(anchor?.clone()))],
        FormKind::Ordinal => {
            let n = objects
                .iter()
                .filter(|o| o.kind == kind && o.color == color)
                .count();
            let k = 1 + rng.below(n.max(1)) as u32;
            let start = rng.below(4);
            (0..4)
                .map(|i| Form::Ordinal(k, Direction::ALL[(start + i) % 4]))
                .collect()
        }
    };
    candidates.into_iter().find_map(|f| {
        let r = with(f);
        r.resolve(objects).map(|id| Referent { id, ..r })
    })
}
