//! Scenes of the middle task: a pure function of (colour split, seed).
//!
//! Six blocks (one of colour X, three of colour A, two distractors) and six
//! bowls (three of colour B, three distractors) on the Ravens workspace;
//! distractor colours come from the split's remaining colours, so the X
//! block is the only block of its colour. The referenced A block is the
//! extreme A block in direction `a`, the referenced B bowl the extreme B
//! bowl in direction `b`; a scene is redrawn unless each leads its runner-up
//! by at least [`UNAMBIGUITY_MARGIN_M`] along that axis. The target is the
//! xy midpoint of the two references.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use ssr_core::{Error, ObjectKind, Result, Role, WorkspaceBounds};

use crate::objects::{TableObject, BLOCK_SIZE_M};
use crate::palette::{Color, ColorSplit};
use crate::rng::SimRng;

/// How far the referenced object must lead the runner-up along its axis.
pub const UNAMBIGUITY_MARGIN_M: f64 = 0.04;

/// Gap kept between footprints (on top of their bounding circles).
pub const FOOTPRINT_GAP_M: f64 = 0.002;

/// A direction as seen by a person at the robot base facing +x.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Largest y.
    Left,
    /// Smallest y.
    Right,
    /// Smallest x (nearest the robot).
    Front,
    /// Largest x.
    Back,
}

impl Direction {
    /// All four directions.
    pub const ALL: [Direction; 4] = [
        Direction::Left,
        Direction::Right,
        Direction::Front,
        Direction::Back,
    ];

    /// The word in instructions.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Left => "left",
            Direction::Right => "right",
            Direction::Front => "front",
            Direction::Back => "back",
        }
    }

    /// How far `p` lies in this direction (larger is more extreme).
    pub fn key(self, p: &Point3<f64>) -> f64 {
        match self {
            Direction::Left => p.y,
            Direction::Right => -p.y,
            Direction::Front => -p.x,
            Direction::Back => p.x,
        }
    }
}

/// The slots of the instruction template.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct InstructionSlots {
    /// X: the colour of the block to pick.
    pub pick_color: Color,
    /// A: the colour of the referenced block.
    pub block_color: Color,
    /// B: the colour of the referenced bowl.
    pub bowl_color: Color,
    /// a: which A block.
    pub block_direction: Direction,
    /// b: which B bowl.
    pub bowl_direction: Direction,
}

/// Ways of saying the same instruction: a grammar of wording families for
/// the middle task, from the paper's template to what a person types.
///
/// The learned stages read every family through its canonical wording
/// ([`ssr_core::instruction::model_text`]); the families are what tests and
/// `ssr robustness` check that against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Paraphrase {
    /// The paper's template:
    /// `pick the {X} block in the middle of {a} {A} block and {b} {B} bowl`.
    Paper,
    /// With articles (Ravens' own wording):
    /// `pick the {X} block in the middle of the {a} {A} block and the {b} {B} bowl`.
    Articles,
    /// `put the {X} block between the {a} {A} block and the {b} {B} bowl`.
    Between,
    /// `pick up the {X} block and put it in the middle of the {a} {A} block
    /// and the {b} {B} bowl`.
    PickUpPutIt,
    /// `place the {X} block halfway between the {a} {A} block and the {b} {B} bowl`.
    Halfway,
    /// The references in the other order:
    /// `pick the {X} block in the middle of the {b} {B} bowl and the {a} {A} block`.
    Swapped,
    /// `move the {X} block midway between the {b} {B} bowl and the {a} {A} block`.
    MidwaySwapped,
    /// Directions after the nouns:
    /// `put the {X} block between the {A} block on the {a} and the {B} bowl on the {b}`
    /// (`in front`, `at the back` for those two directions).
    PostModifiers,
    /// The references first:
    /// `Between the {a} {A} block and the {b} {B} bowl, place the {X} block.`
    Fronted,
    /// Capitals, punctuation and stray spaces:
    /// `  Pick the {X} Block,  in the middle of the {a} {A} block   and the {b} {B} bowl!! `.
    Typed,
    /// Other words for the same things (`grab`, `cube`, `set it down`,
    /// `grey` for gray):
    /// `grab the {X} cube and set it down between the {a} {A} cube and the {b} {B} bowl`.
    Synonyms,
}

impl Paraphrase {
    /// Every wording family.
    pub const ALL: [Paraphrase; 11] = [
        Paraphrase::Paper,
        Paraphrase::Articles,
        Paraphrase::Between,
        Paraphrase::PickUpPutIt,
        Paraphrase::Halfway,
        Paraphrase::Swapped,
        Paraphrase::MidwaySwapped,
        Paraphrase::PostModifiers,
        Paraphrase::Fronted,
        Paraphrase::Typed,
        Paraphrase::Synonyms,
    ];

    /// The family's name, as `ssr robustness` prints it.
    pub fn name(self) -> &'static str {
        match self {
            Paraphrase::Paper => "paper",
            Paraphrase::Articles => "articles",
            Paraphrase::Between => "between",
            Paraphrase::PickUpPutIt => "pick-up-put-it",
            Paraphrase::Halfway => "halfway",
            Paraphrase::Swapped => "swapped",
            Paraphrase::MidwaySwapped => "midway-swapped",
            Paraphrase::PostModifiers => "post-modifiers",
            Paraphrase::Fronted => "fronted",
            Paraphrase::Typed => "typed",
            Paraphrase::Synonyms => "synonyms",
        }
    }
}

/// `on the left`, `on the right`, `in front`, `at the back`.
fn direction_after_noun(d: Direction) -> &'static str {
    match d {
        Direction::Left => "on the left",
        Direction::Right => "on the right",
        Direction::Front => "in front",
        Direction::Back => "at the back",
    }
}

/// `Gray`: the word with a capital first letter.
fn capitalised(word: &str) -> String {
    let mut c = word.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

impl InstructionSlots {
    /// The instruction in the given wording.
    pub fn render(&self, wording: Paraphrase) -> String {
        let (x, a, b) = (
            self.pick_color.name(),
            self.block_color.name(),
            self.bowl_color.name(),
        );
        let (da, db) = (self.block_direction.name(), self.bowl_direction.name());
        match wording {
            Paraphrase::Paper => {
                format!("pick the {x} block in the middle of {da} {a} block and {db} {b} bowl")
            }
            Paraphrase::Articles => {
                format!(
                    "pick the {x} block in the middle of the {da} {a} block and the {db} {b} bowl"
                )
            }
            Paraphrase::Between => {
                format!("put the {x} block between the {da} {a} block and the {db} {b} bowl")
            }
            Paraphrase::PickUpPutIt => format!(
                "pick up the {x} block and put it in the middle of the {da} {a} block and the \
                 {db} {b} bowl"
            ),
            Paraphrase::Halfway => format!(
                "place the {x} block halfway between the {da} {a} block and the {db} {b} bowl"
            ),
            Paraphrase::Swapped => format!(
                "pick the {x} block in the middle of the {db} {b} bowl and the {da} {a} block"
            ),
            Paraphrase::MidwaySwapped => format!(
                "move the {x} block midway between the {db} {b} bowl and the {da} {a} block"
            ),
            Paraphrase::PostModifiers => format!(
                "put the {x} block between the {a} block {} and the {b} bowl {}",
                direction_after_noun(self.block_direction),
                direction_after_noun(self.bowl_direction)
            ),
            Paraphrase::Fronted => format!(
                "Between the {da} {a} block and the {db} {b} bowl, place the {x} block."
            ),
            Paraphrase::Typed => format!(
                "  Pick the {} Block,  in the middle of the {da} {} block   and the {db} {b} bowl!! ",
                capitalised(x),
                a.to_uppercase()
            ),
            Paraphrase::Synonyms => {
                let grey = |c: &'static str| if c == "gray" { "grey" } else { c };
                format!(
                    "grab the {} cube and set it down between the {da} {} cube and the {db} {} bowl",
                    grey(x),
                    grey(a),
                    grey(b)
                )
            }
        }
    }
}

/// One episode's table: objects, instruction and labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The colour split it was drawn from.
    pub split: ColorSplit,
    /// The seed it was drawn with.
    pub seed: u64,
    /// The twelve objects, ids 1 to 12 in this order; ids and order are
    /// shuffled, so neither reveals an object's role.
    pub objects: Vec<TableObject>,
    /// The instruction's slots.
    pub slots: InstructionSlots,
    /// The X block (role `pick`).
    pub target_block_id: u32,
    /// The referenced A block (role `place`).
    pub referenced_block_id: u32,
    /// The referenced B bowl (role `place`).
    pub referenced_bowl_id: u32,
    /// Where the X block's centre should end up: the xy midpoint of the
    /// references, at the height of a block resting on the table.
    pub target_place_position: Point3<f64>,
}

impl Scene {
    /// Draws the scene of `seed` from `split`. Deterministic: the same
    /// arguments give the same scene on every machine.
    pub fn sample(split: ColorSplit, seed: u64) -> Result<Self> {
        let mut rng = SimRng::new(seed);
        const MAX_ATTEMPTS: usize = 10_000;
        for _ in 0..MAX_ATTEMPTS {
            if let Some(scene) = Self::try_sample(split, seed, &mut rng) {
                return Ok(scene);
            }
        }
        Err(Error::invalid_argument(
            "scene seed",
            format!("no valid scene for seed {seed} after {MAX_ATTEMPTS} draws"),
        ))
    }

    fn try_sample(split: ColorSplit, seed: u64, rng: &mut SimRng) -> Option<Self> {
        let mut colors = split.colors();
        rng.shuffle(&mut colors);
        let (x, a, b) = (colors[0], colors[1], colors[2]);
        let rest = &colors[3..];
        let slots = InstructionSlots {
            pick_color: x,
            block_color: a,
            bowl_color: b,
            block_direction: *rng.choose(&Direction::ALL),
            bowl_direction: *rng.choose(&Direction::ALL),
        };
        // (kind, colour), bowls first: the big footprints are the hard ones to place.
        let mut specs: Vec<(ObjectKind, Color)> = Vec::with_capacity(12);
        specs.extend([b, b, b].map(|c| (ObjectKind::Bowl, c)));
        for _ in 0..3 {
            specs.push((ObjectKind::Bowl, *rng.choose(rest)));
        }
        specs.push((ObjectKind::Block, x));
        specs.extend([a, a, a].map(|c| (ObjectKind::Block, c)));
        for _ in 0..2 {
            specs.push((ObjectKind::Block, *rng.choose(rest)));
        }
        let mut placed: Vec<TableObject> = Vec::with_capacity(12);
        for (kind, color) in specs {
            let object = place_object(rng, kind, color, &placed)?;
            placed.push(object);
        }
        // Role lookup by draw order, before the shuffle hides it.
        let extreme = |first: usize, count: usize, dir: Direction| -> Option<usize> {
            let mut idx: Vec<usize> = (first..first + count).collect();
            idx.sort_by(|&i, &j| {
                dir.key(&placed[j].position)
                    .total_cmp(&dir.key(&placed[i].position))
            });
            let lead = dir.key(&placed[idx[0]].position) - dir.key(&placed[idx[1]].position);
            (lead >= UNAMBIGUITY_MARGIN_M).then_some(idx[0])
        };
        let ref_bowl = extreme(0, 3, slots.bowl_direction)?;
        let ref_block = extreme(7, 3, slots.block_direction)?;
        let pick = 6;

        // Shuffle, then number 1..=12 in the new order.
        let mut order: Vec<usize> = (0..placed.len()).collect();
        rng.shuffle(&mut order);
        let mut objects = Vec::with_capacity(12);
        let mut id_of = vec![0u32; placed.len()];
        for (new, &old) in order.iter().enumerate() {
            let id = new as u32 + 1;
            id_of[old] = id;
            objects.push(TableObject { id, ..placed[old] });
        }
        let (pa, pb) = (placed[ref_block].position, placed[ref_bowl].position);
        Some(Self {
            split,
            seed,
            objects,
            slots,
            target_block_id: id_of[pick],
            referenced_block_id: id_of[ref_block],
            referenced_bowl_id: id_of[ref_bowl],
            target_place_position: Point3::new(
                (pa.x + pb.x) / 2.0,
                (pa.y + pb.y) / 2.0,
                BLOCK_SIZE_M / 2.0,
            ),
        })
    }

    /// The instruction in the paper's wording.
    pub fn instruction(&self) -> String {
        self.slots.render(Paraphrase::Paper)
    }

    /// The object with `id`.
    pub fn object(&self, id: u32) -> Option<&TableObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// The roles of object `id`.
    pub fn roles(&self, id: u32) -> Vec<Role> {
        let mut roles = Vec::new();
        if id == self.target_block_id {
            roles.push(Role::Pick);
        }
        if id == self.referenced_block_id || id == self.referenced_bowl_id {
            roles.push(Role::Place);
        }
        roles
    }

    /// Ids of the objects with `role`, ascending.
    pub fn ids_with_role(&self, role: Role) -> Vec<u32> {
        let mut ids: Vec<u32> = match role {
            Role::Pick => vec![self.target_block_id],
            Role::Place => vec![self.referenced_block_id, self.referenced_bowl_id],
        };
        ids.sort_unstable();
        ids
    }

    /// The objects the attention map should cover (the `place` role, as the
    /// paper trains and the authors' code stores them).
    pub fn relevant_object_ids(&self) -> Vec<u32> {
        self.ids_with_role(Role::Place)
    }

    /// The same table with the instruction's directions replaced by
    /// `block_direction` and `bowl_direction`, references, target and labels
    /// recomputed; `None` when either new reference would be ambiguous
    /// (leads its runner-up by less than [`UNAMBIGUITY_MARGIN_M`]).
    ///
    /// This is the paper's augmentation: one scene, every direction pair.
    pub fn with_directions(
        &self,
        block_direction: Direction,
        bowl_direction: Direction,
    ) -> Option<Self> {
        let extreme = |kind: ObjectKind, color: Color, dir: Direction| -> Option<&TableObject> {
            let mut candidates: Vec<&TableObject> = self
                .objects
                .iter()
                .filter(|o| o.kind == kind && o.color == color)
                .collect();
            candidates.sort_by(|a, b| dir.key(&b.position).total_cmp(&dir.key(&a.position)));
            let lead = match candidates.as_slice() {
                [first, second, ..] => dir.key(&first.position) - dir.key(&second.position),
                [_] => f64::INFINITY,
                [] => return None,
            };
            (lead >= UNAMBIGUITY_MARGIN_M).then(|| candidates[0])
        };
        let block = extreme(ObjectKind::Block, self.slots.block_color, block_direction)?;
        let bowl = extreme(ObjectKind::Bowl, self.slots.bowl_color, bowl_direction)?;
        let (pa, pb) = (block.position, bowl.position);
        Some(Self {
            slots: InstructionSlots {
                block_direction,
                bowl_direction,
                ..self.slots
            },
            referenced_block_id: block.id,
            referenced_bowl_id: bowl.id,
            target_place_position: Point3::new(
                (pa.x + pb.x) / 2.0,
                (pa.y + pb.y) / 2.0,
                BLOCK_SIZE_M / 2.0,
            ),
            ..self.clone()
        })
    }

    /// Every unambiguous rewrite of the scene over the 16 direction pairs
    /// (the scene's own pair included).
    pub fn direction_rewrites(&self) -> Vec<Self> {
        Direction::ALL
            .iter()
            .flat_map(|&a| Direction::ALL.iter().map(move |&b| (a, b)))
            .filter_map(|(a, b)| self.with_directions(a, b))
            .collect()
    }
}

/// Draws a pose for one object that keeps its footprint inside the
/// workspace and clear of `placed`; `None` when 200 draws all collide.
pub(crate) fn place_object(
    rng: &mut SimRng,
    kind: ObjectKind,
    color: Color,
    placed: &[TableObject],
) -> Option<TableObject> {
    let ws = WorkspaceBounds::ravens();
    let probe = TableObject {
        id: 0,
        kind,
        color,
        position: Point3::origin(),
        yaw_rad: 0.0,
    };
    // A margin of the bounding circle keeps the whole footprint inside.
    let r = probe.footprint_radius() + 1e-3;
    let z = match kind {
        ObjectKind::Block => BLOCK_SIZE_M / 2.0,
        ObjectKind::Bowl => 0.0,
    };
    for _ in 0..200 {
        let x = rng.uniform(ws.x[0] + r, ws.x[1] - r);
        let y = rng.uniform(ws.y[0] + r, ws.y[1] - r);
        let yaw_rad = rng.uniform(0.0, std::f64::consts::TAU);
        let clear = placed.iter().all(|o| {
            let d = ((o.position.x - x).powi(2) + (o.position.y - y).powi(2)).sqrt();
            d >= o.footprint_radius() + probe.footprint_radius() + FOOTPRINT_GAP_M
        });
        if clear {
            return Some(TableObject {
                position: Point3::new(x, y, z),
                yaw_rad,
                ..probe
            });
        }
    }
    None
}
