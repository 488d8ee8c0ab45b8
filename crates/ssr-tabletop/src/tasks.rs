//! The task families of several moves (TASKS_SPEC, "Task families"):
//! blocks in bowls (a set move), sequences of two moves, stacks, a
//! pyramid, and the held-out sequence of three moves and stack of four.
//!
//! A [`TaskScene`] is a pure function of (task, colour split, seed), like
//! every scene of the simulator: its table, its instruction, the goals its
//! final table must meet, and the oracle's plan (one move per block, each
//! made on the table the previous ones left). Each task draws from a stream
//! of its own, so the same seed gives unrelated tables in two tasks.
//!
//! The goals are judged on the final table, whatever order the moves came
//! in: a block "on" another rests on it (its centre one block above the
//! lower block's, at any height of the stack), and a goal relative to a
//! block that moves is measured from where that block ends.

use nalgebra::Point3;
use serde_json::{json, Value};
use ssr_core::relation::reference_radius_m;
use ssr_core::{Action, Error, ObjectKind, Relation, Result, WorkspaceBounds};

use crate::objects::{TableObject, BLOCK_SIZE_M};
use crate::palette::{Color, ColorSplit};
use crate::relations::{relation_target, RelationScene, SuccessTest, IN_RADIUS_M, ON_RADIUS_M};
use crate::rng::SimRng;
use crate::scene::place_object;

/// A task of several moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Task {
    /// "put the {c} blocks in a {d} bowl": 1 to 3 blocks of colour c, at
    /// least as many bowls of colour d, six distractors.
    BlocksInBowls,
    /// Two moves joined by a sequence word, the second naming the first's
    /// block or not.
    Sequence,
    /// "stack the {a}, {b} and {c} blocks": 2 or 3 blocks.
    Stack,
    /// "build a pyramid with ...": six blocks in rows of 3, 2 and 1.
    Pyramid,
    /// Held out: a sequence of three moves.
    SequenceOfThree,
    /// Held out: a stack of four blocks.
    StackOfFour,
}

impl Task {
    /// Every task, the four families first, then the held-out compositions.
    pub const ALL: [Task; 6] = [
        Task::BlocksInBowls,
        Task::Sequence,
        Task::Stack,
        Task::Pyramid,
        Task::SequenceOfThree,
        Task::StackOfFour,
    ];

    /// Its name on the command line and in results: `blocks-in-bowls`,
    /// `sequence`, `stack`, `pyramid`, `sequence-of-three`, `stack-of-four`.
    pub fn name(self) -> &'static str {
        match self {
            Task::BlocksInBowls => "blocks-in-bowls",
            Task::Sequence => "sequence",
            Task::Stack => "stack",
            Task::Pyramid => "pyramid",
            Task::SequenceOfThree => "sequence-of-three",
            Task::StackOfFour => "stack-of-four",
        }
    }

    /// The task named `name` ([`Task::name`]).
    pub fn parse(name: &str) -> Result<Task> {
        Task::ALL
            .into_iter()
            .find(|t| t.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Task::ALL.iter().map(|t| t.name()).collect();
                Error::invalid_argument(
                    "task",
                    format!(
                        "`{name}` is not a task of several moves; expected one of {}",
                        names.join(", ")
                    ),
                )
            })
    }

    /// True for a held-out composition (never in training or validation).
    pub fn held_out(self) -> bool {
        matches!(self, Task::SequenceOfThree | Task::StackOfFour)
    }

    /// The salt of its stream of scenes.
    fn salt(self) -> u64 {
        0x7461_736b_0000_0000 + self as u64
    }
}

/// What the final table must show.
#[derive(Debug, Clone, PartialEq)]
pub enum Goal {
    /// Each block within [`IN_RADIUS_M`] of a different bowl's centre.
    InDistinctBowls {
        /// The blocks of the set.
        blocks: Vec<u32>,
        /// The bowls they may go in.
        bowls: Vec<u32>,
    },
    /// The block within [`IN_RADIUS_M`] of the bowl's centre.
    InBowl {
        /// The block.
        block: u32,
        /// The bowl.
        bowl: u32,
    },
    /// The block within [`ON_RADIUS_M`] (xy) of the lower block's centre,
    /// resting on it (its centre one block above the lower one's).
    On {
        /// The block.
        block: u32,
        /// The block it rests on.
        lower: u32,
    },
    /// The block within [`ON_RADIUS_M`] of the midpoint of two blocks'
    /// centres, resting on them (one block above the higher of the two).
    OnTwo {
        /// The block.
        block: u32,
        /// The blocks it rests on.
        lower: [u32; 2],
    },
    /// The block within [`ON_RADIUS_M`] of `offset` from the reference's
    /// centre, at its level (the pyramid's rows).
    Beside {
        /// The block.
        block: u32,
        /// The block it stands beside.
        reference: u32,
        /// The offset from the reference's centre, xy metres.
        offset: [f64; 2],
    },
    /// A relation of RELATIONS_SPEC to a reference, measured from where the
    /// reference ends (`in`, `on` and the side relations).
    Relation {
        /// The block.
        block: u32,
        /// The relation.
        relation: Relation,
        /// The reference.
        reference: u32,
    },
    /// A success test of a one-move scene whose references never move (a
    /// relation to a bowl, a table region).
    Test {
        /// The block.
        block: u32,
        /// The test.
        test: SuccessTest,
    },
}

/// Tolerance on a resting height, metres.
const LEVEL_TOLERANCE_M: f64 = 1e-3;

fn find(objects: &[TableObject], id: u32) -> Option<&TableObject> {
    objects.iter().find(|o| o.id == id)
}

fn xy_distance(a: &Point3<f64>, b: &Point3<f64>) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt()
}

impl Goal {
    /// True when `objects` (a final table) meet the goal.
    pub fn holds(&self, objects: &[TableObject]) -> bool {
        self.check(objects).unwrap_or(false)
    }

    /// The blocks the goal is about (not its references).
    pub fn blocks(&self) -> Vec<u32> {
        match self {
            Goal::InDistinctBowls { blocks, .. } => blocks.clone(),
            Goal::InBowl { block, .. }
            | Goal::On { block, .. }
            | Goal::OnTwo { block, .. }
            | Goal::Beside { block, .. }
            | Goal::Relation { block, .. }
            | Goal::Test { block, .. } => vec![*block],
        }
    }

    fn check(&self, objects: &[TableObject]) -> Option<bool> {
        Some(match self {
            Goal::InDistinctBowls { blocks, bowls } => {
                let blocks: Vec<&TableObject> = blocks
                    .iter()
                    .map(|&b| find(objects, b))
                    .collect::<Option<_>>()?;
                let bowls: Vec<&TableObject> = bowls
                    .iter()
                    .map(|&b| find(objects, b))
                    .collect::<Option<_>>()?;
                distinct_assignment(&blocks, &bowls, &mut vec![false; bowls.len()])
            }
            Goal::InBowl { block, bowl } => {
                xy_distance(
                    &find(objects, *block)?.position,
                    &find(objects, *bowl)?.position,
                ) < IN_RADIUS_M
            }
            Goal::On { block, lower } => {
                let (b, l) = (find(objects, *block)?, find(objects, *lower)?);
                xy_distance(&b.position, &l.position) < ON_RADIUS_M
                    && (b.position.z - l.position.z - BLOCK_SIZE_M).abs() < LEVEL_TOLERANCE_M
            }
            Goal::OnTwo { block, lower } => {
                let b = find(objects, *block)?;
                let (l0, l1) = (find(objects, lower[0])?, find(objects, lower[1])?);
                let mid = nalgebra::center(&l0.position, &l1.position);
                let top = l0.position.z.max(l1.position.z);
                xy_distance(&b.position, &mid) < ON_RADIUS_M
                    && (b.position.z - top - BLOCK_SIZE_M).abs() < LEVEL_TOLERANCE_M
            }
            Goal::Beside {
                block,
                reference,
                offset,
            } => {
                let (b, r) = (find(objects, *block)?, find(objects, *reference)?);
                let at = r.position + nalgebra::Vector3::new(offset[0], offset[1], 0.0);
                xy_distance(&b.position, &at) < ON_RADIUS_M
                    && (b.position.z - r.position.z).abs() < LEVEL_TOLERANCE_M
            }
            Goal::Relation {
                block,
                relation,
                reference,
            } => {
                let (b, r) = (find(objects, *block)?, find(objects, *reference)?);
                match relation {
                    Relation::On => {
                        return Goal::On {
                            block: *block,
                            lower: *reference,
                        }
                        .check(objects)
                    }
                    _ => relation_target(*relation, r)?.1.passes(&b.position),
                }
            }
            Goal::Test { block, test } => test.passes(&find(objects, *block)?.position),
        })
    }

    /// The goal as JSON (the `goals` of a task's labels).
    pub fn to_json(&self) -> Value {
        match self {
            Goal::InDistinctBowls { blocks, bowls } => {
                json!({"kind": "in-distinct-bowls", "blocks": blocks, "bowls": bowls, "radius": IN_RADIUS_M})
            }
            Goal::InBowl { block, bowl } => {
                json!({"kind": "in", "block": block, "bowl": bowl, "radius": IN_RADIUS_M})
            }
            Goal::On { block, lower } => {
                json!({"kind": "on", "block": block, "lower": lower, "radius": ON_RADIUS_M})
            }
            Goal::OnTwo { block, lower } => {
                json!({"kind": "on-two", "block": block, "lower": lower, "radius": ON_RADIUS_M})
            }
            Goal::Beside {
                block,
                reference,
                offset,
            } => {
                json!({"kind": "beside", "block": block, "reference": reference, "offset": offset, "radius": ON_RADIUS_M})
            }
            Goal::Relation {
                block,
                relation,
                reference,
            } => {
                json!({"kind": "relation", "block": block, "relation": relation.name(), "reference": reference})
            }
            Goal::Test { block, test } => {
                json!({"kind": "test", "block": block, "test": test.to_json()})
            }
        }
    }
}

/// True when each of `blocks` can be given a different bowl of `bowls`
/// (not yet `taken`) within [`IN_RADIUS_M`] of it.
fn distinct_assignment(
    blocks: &[&TableObject],
    bowls: &[&TableObject],
    taken: &mut [bool],
) -> bool {
    let Some((first, rest)) = blocks.split_first() else {
        return true;
    };
    for (j, bowl) in bowls.iter().enumerate() {
        if !taken[j] && xy_distance(&first.position, &bowl.position) < IN_RADIUS_M {
            taken[j] = true;
            if distinct_assignment(rest, bowls, taken) {
                return true;
            }
            taken[j] = false;
        }
    }
    false
}

/// One move of the oracle's plan: the block, and where its centre goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedMove {
    /// The block to move.
    pub block: u32,
    /// The target of its centre (xy; z is where it comes to rest).
    pub target: Point3<f64>,
}

/// One episode of a task of several moves.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskScene {
    /// The task.
    pub task: Task,
    /// The colour split.
    pub split: ColorSplit,
    /// The seed.
    pub seed: u64,
    /// The objects at the start, ids 1 to N.
    pub objects: Vec<TableObject>,
    /// The instruction.
    pub instruction: String,
    /// What the final table must show; the episode succeeds when every
    /// goal holds.
    pub goals: Vec<Goal>,
    /// The oracle's moves, in order.
    pub plan: Vec<PlannedMove>,
    /// The most moves an agent is given (TASKS_SPEC's move limit).
    pub move_limit: usize,
}

/// Draws before a seed is given up.
const MAX_DRAWS: usize = 2_000;

/// The clearance (metres, beyond both footprints' radii) a move's target
/// keeps from every object that is not part of the move.
const TARGET_CLEARANCE_M: f64 = 0.01;

impl TaskScene {
    /// The scene of `seed` of `task` in `split`.
    ///
    /// ```
    /// use ssr_tabletop::{execute_on, ColorSplit, Task, TaskScene};
    ///
    /// let scene = TaskScene::sample(Task::Pyramid, ColorSplit::Seen, 7)?;
    /// assert!(scene.instruction.contains("a pyramid with"));
    /// let mut objects = scene.objects.clone();
    /// for action in scene.oracle_actions()? {
    ///     objects = execute_on(&objects, &action)?.objects;
    /// }
    /// assert!(scene.succeeded(&objects));
    /// assert!(!scene.succeeded(&scene.objects));
    /// # Ok::<(), ssr_core::Error>(())
    /// ```
    pub fn sample(task: Task, split: ColorSplit, seed: u64) -> Result<Self> {
        let mut rng = SimRng::new(seed ^ task.salt().wrapping_mul(0x9e37_79b9_7f4a_7c15));
        for draw in 0..MAX_DRAWS {
            let drawn = match task {
                Task::BlocksInBowls => draw_blocks_in_bowls(split, &mut rng),
                Task::Stack => draw_stack(split, 2 + rng.below(2), &mut rng),
                Task::StackOfFour => draw_stack(split, 4, &mut rng),
                Task::Pyramid => draw_pyramid(split, &mut rng),
                Task::Sequence => draw_sequence(split, seed, draw as u64, 2, &mut rng),
                Task::SequenceOfThree => draw_sequence(split, seed, draw as u64, 3, &mut rng),
            };
            let Some(drawn) = drawn else { continue };
            let scene = TaskScene {
                task,
                split,
                seed,
                objects: drawn.objects,
                instruction: drawn.instruction,
                goals: drawn.goals,
                plan: drawn.plan,
                move_limit: drawn.move_limit,
            };
            // The plan must succeed, and no goal of a block it moves may
            // hold at the start.
            if scene.plan_succeeds() && scene.open_goals_at_start() {
                return Ok(scene);
            }
        }
        Err(Error::invalid_argument(
            "scene seed",
            format!(
                "no valid {} scene for seed {seed} after {MAX_DRAWS} draws",
                task.name()
            ),
        ))
    }

    /// True when no goal of a block the plan moves holds on the starting
    /// table.
    fn open_goals_at_start(&self) -> bool {
        self.goals
            .iter()
            .filter(|g| {
                g.blocks()
                    .iter()
                    .any(|b| self.plan.iter().any(|m| m.block == *b))
            })
            .all(|g| !g.holds(&self.objects))
    }

    fn plan_succeeds(&self) -> bool {
        let Ok(actions) = self.oracle_actions() else {
            return false;
        };
        let mut objects = self.objects.clone();
        for action in &actions {
            match crate::executor::execute_on(&objects, action) {
                Ok(e) if e.picked.is_some() => objects = e.objects,
                _ => return false,
            }
        }
        self.succeeded(&objects)
    }

    /// The oracle's actions, one per planned move: the block picked at its
    /// top face's centre on the table as the earlier moves leave it,
    /// released with its centre over the target and turned square to the
    /// table's axes.
    pub fn oracle_actions(&self) -> Result<Vec<Action>> {
        let mut objects = self.objects.clone();
        let mut actions = Vec::with_capacity(self.plan.len());
        for planned in &self.plan {
            let block = find(&objects, planned.block).ok_or_else(|| {
                Error::invalid_argument(
                    "plan",
                    format!("block {} is not on the table", planned.block),
                )
            })?;
            let action = oracle_move(block, &planned.target);
            objects = crate::executor::execute_on(&objects, &action)?.objects;
            actions.push(action);
        }
        Ok(actions)
    }

    /// True when every goal holds on `objects`.
    pub fn succeeded(&self, objects: &[TableObject]) -> bool {
        self.goals.iter().all(|g| g.holds(objects))
    }

    /// How many goals hold on `objects`.
    pub fn goals_met(&self, objects: &[TableObject]) -> usize {
        self.goals.iter().filter(|g| g.holds(objects)).count()
    }

    /// The labels of the episode: task, split, seed, instruction, goals,
    /// plan and move limit.
    pub fn labels(&self) -> Value {
        json!({
            "task": self.task.name(),
            "split": self.split.name(),
            "seed": self.seed,
            "instruction": self.instruction,
            "goals": self.goals.iter().map(Goal::to_json).collect::<Vec<_>>(),
            "plan": self.plan.iter().map(|m| json!({"block": m.block, "target": [m.target.x, m.target.y, m.target.z]})).collect::<Vec<_>>(),
            "move_limit": self.move_limit,
        })
    }
}

/// The oracle's action moving `block` to `target`, turning it square to
/// the table's axes (its yaw to the nearest multiple of a quarter turn).
fn oracle_move(block: &TableObject, target: &Point3<f64>) -> Action {
    let quarter = std::f64::consts::FRAC_PI_2;
    let turn = -(block.yaw_rad - (block.yaw_rad / quarter).round() * quarter);
    crate::executor::top_to_top(block, target, turn)
}

/// A drawn scene before its checks.
struct Drawn {
    objects: Vec<TableObject>,
    instruction: String,
    goals: Vec<Goal>,
    plan: Vec<PlannedMove>,
    move_limit: usize,
}

/// Places objects of these kinds and colours, ids 1 to N in a shuffled
/// order; `None` when the table cannot hold them.
fn lay_out(specs: &[(ObjectKind, Color)], rng: &mut SimRng) -> Option<Vec<TableObject>> {
    let mut ids: Vec<u32> = (1..=specs.len() as u32).collect();
    rng.shuffle(&mut ids);
    let mut placed: Vec<TableObject> = Vec::with_capacity(specs.len());
    for (&(kind, color), &id) in specs.iter().zip(&ids) {
        let mut o = place_object(rng, kind, color, &placed)?;
        o.id = id;
        placed.push(o);
    }
    Some(placed)
}

/// The ids of `objects` of `kind` and `color`, in id order.
fn ids_of(objects: &[TableObject], kind: ObjectKind, color: Color) -> Vec<u32> {
    let mut ids: Vec<u32> = objects
        .iter()
        .filter(|o| o.kind == kind && o.color == color)
        .map(|o| o.id)
        .collect();
    ids.sort_unstable();
    ids
}

fn draw_blocks_in_bowls(split: ColorSplit, rng: &mut SimRng) -> Option<Drawn> {
    let mut colors = split.colors();
    rng.shuffle(&mut colors);
    let (c, d) = (colors[0], colors[1]);
    let n = 1 + rng.below(3);
    let m = n + rng.below(4 - n);
    let mut specs: Vec<(ObjectKind, Color)> = Vec::new();
    specs.extend(std::iter::repeat_n((ObjectKind::Block, c), n));
    specs.extend(std::iter::repeat_n((ObjectKind::Bowl, d), m));
    for _ in 0..6 {
        let kind = *rng.choose(&[ObjectKind::Block, ObjectKind::Bowl]);
        specs.push((kind, *rng.choose(&colors[2..])));
    }
    let objects = lay_out(&specs, rng)?;
    let blocks = ids_of(&objects, ObjectKind::Block, c);
    let bowls = ids_of(&objects, ObjectKind::Bowl, d);
    let (c, d) = (c.name(), d.name());
    let instruction = match rng.below(4) {
        0 => format!("put the {c} blocks in a {d} bowl"),
        1 => format!("put all the {c} blocks in the {d} bowls"),
        2 => format!("put every {c} block in a {d} bowl"),
        _ => format!("place each {c} block in a {d} bowl"),
    };
    let plan = blocks
        .iter()
        .zip(&bowls)
        .map(|(&block, &bowl)| {
            let b = find(&objects, bowl)
                .map(|o| o.position)
                .unwrap_or_else(Point3::origin);
            PlannedMove {
                block,
                target: Point3::new(b.x, b.y, BLOCK_SIZE_M / 2.0),
            }
        })
        .collect();
    Some(Drawn {
        objects,
        instruction,
        goals: vec![Goal::InDistinctBowls { blocks, bowls }],
        plan,
        move_limit: n + 1,
    })
}

/// `the red, green and blue blocks` without the article: the colours
/// listed, `and` before the last.
fn listed(colors: &[Color]) -> String {
    let names: Vec<&str> = colors.iter().map(|c| c.name()).collect();
    match names.as_slice() {
        [one] => format!("{one} block"),
        [init @ .., last] => format!("{} and {last} blocks", init.join(", ")),
        [] => String::new(),
    }
}

fn draw_stack(split: ColorSplit, n: usize, rng: &mut SimRng) -> Option<Drawn> {
    let mut colors = split.colors();
    rng.shuffle(&mut colors);
    let stack: Vec<Color> = colors[..n].to_vec();
    let mut specs: Vec<(ObjectKind, Color)> =
        stack.iter().map(|&c| (ObjectKind::Block, c)).collect();
    for _ in n..6 {
        specs.push((ObjectKind::Block, *rng.choose(&colors[n..])));
    }
    for _ in 0..4 {
        specs.push((ObjectKind::Bowl, *rng.choose(&colors)));
    }
    let objects = lay_out(&specs, rng)?;
    let ids: Vec<u32> = stack
        .iter()
        .map(|&c| ids_of(&objects, ObjectKind::Block, c).first().copied())
        .collect::<Option<_>>()?;
    // The instruction lists the stack bottom first, or top first with
    // "from the top down".
    let instruction = match rng.below(3) {
        0 => format!("stack the {}", listed(&stack)),
        1 => format!("stack the {} from the bottom up", listed(&stack)),
        _ => {
            let reversed: Vec<Color> = stack.iter().rev().copied().collect();
            format!("stack the {} from the top down", listed(&reversed))
        }
    };
    let bottom = find(&objects, ids[0])?.position;
    let goals = ids
        .windows(2)
        .map(|w| Goal::On {
            block: w[1],
            lower: w[0],
        })
        .collect();
    let plan = ids[1..]
        .iter()
        .enumerate()
        .map(|(k, &block)| PlannedMove {
            block,
            target: Point3::new(bottom.x, bottom.y, bottom.z + BLOCK_SIZE_M * (k + 1) as f64),
        })
        .collect();
    Some(Drawn {
        objects,
        instruction,
        goals,
        plan,
        move_limit: n,
    })
}

/// The pyramid's spacing along a row: TASKS_SPEC's 0.05 m (Ravens' layout).
const PYRAMID_SPACING_M: f64 = ssr_language::NEXT_TO_M;

fn draw_pyramid(split: ColorSplit, rng: &mut SimRng) -> Option<Drawn> {
    let mut colors = split.colors();
    rng.shuffle(&mut colors);
    let six: Vec<Color> = colors[..6].to_vec();
    let mut specs: Vec<(ObjectKind, Color)> = six.iter().map(|&c| (ObjectKind::Block, c)).collect();
    for _ in 0..3 {
        specs.push((ObjectKind::Bowl, *rng.choose(&colors)));
    }
    let objects = lay_out(&specs, rng)?;
    let ids: Vec<u32> = six
        .iter()
        .map(|&c| ids_of(&objects, ObjectKind::Block, c).first().copied())
        .collect::<Option<_>>()?;
    let a = find(&objects, ids[0])?.position;
    let right = |k: f64| Point3::new(a.x, a.y - PYRAMID_SPACING_M * k, BLOCK_SIZE_M / 2.0);
    let (tb, tc) = (right(1.0), right(2.0));
    // The base's targets: on the table, and free of every object but the
    // blocks that go there.
    let ws = WorkspaceBounds::ravens();
    let half = BLOCK_SIZE_M * std::f64::consts::FRAC_1_SQRT_2;
    for (t, mover) in [(tb, ids[1]), (tc, ids[2])] {
        if t.y < ws.y[0] + half {
            return None;
        }
        let clear = objects
            .iter()
            .filter(|o| o.id != mover && o.id != ids[0])
            .all(|o| {
                xy_distance(&o.position, &t)
                    >= BLOCK_SIZE_M / 2.0 + reference_radius_m(o.kind) + TARGET_CLEARANCE_M
            });
        if !clear {
            return None;
        }
    }
    let mid = |p: Point3<f64>, q: Point3<f64>, level: f64| {
        let m = nalgebra::center(&p, &q);
        Point3::new(m.x, m.y, BLOCK_SIZE_M * (level + 0.5))
    };
    let (td, te) = (mid(a, tb, 1.0), mid(tb, tc, 1.0));
    let tf = mid(td, te, 2.0);
    let [na, nb, nc, nd, ne, nf] = [0, 1, 2, 3, 4, 5].map(|k| six[k].name());
    let rows = [
        format!("the {na}, {nb} and {nc} blocks at the bottom"),
        format!("the {nd} and {ne} blocks in the middle"),
        format!("the {nf} block on top"),
    ];
    const ORDERS: [[usize; 3]; 3] = [[0, 1, 2], [2, 1, 0], [0, 2, 1]];
    let order = rng.choose(&ORDERS);
    let said: Vec<&str> = order.iter().map(|&k| rows[k].as_str()).collect();
    let instruction = format!(
        "{} a pyramid with {}, {} and {}",
        rng.choose(&["build", "make"]),
        said[0],
        said[1],
        said[2]
    );
    let offset = [0.0, -PYRAMID_SPACING_M];
    let goals = vec![
        Goal::Test {
            block: ids[0],
            test: SuccessTest::Radius {
                center: [a.x, a.y],
                radius: ON_RADIUS_M,
            },
        },
        Goal::Beside {
            block: ids[1],
            reference: ids[0],
            offset,
        },
        Goal::Beside {
            block: ids[2],
            reference: ids[1],
            offset,
        },
        Goal::OnTwo {
            block: ids[3],
            lower: [ids[0], ids[1]],
        },
        Goal::OnTwo {
            block: ids[4],
            lower: [ids[1], ids[2]],
        },
        Goal::OnTwo {
            block: ids[5],
            lower: [ids[3], ids[4]],
        },
    ];
    let plan = [(1, tb), (2, tc), (3, td), (4, te), (5, tf)]
        .map(|(k, target)| PlannedMove {
            block: ids[k],
            target,
        })
        .to_vec();
    Some(Drawn {
        objects,
        instruction,
        goals,
        plan,
        move_limit: 6,
    })
}

/// A sequence of `steps` moves: the first a move of the relations family
/// or of the region family (its table, its referent forms), each later one
/// a move of another block: stacked on the block moved before ("it"),
/// beside it, or into an empty bowl.
fn draw_sequence(
    split: ColorSplit,
    seed: u64,
    draw: u64,
    steps: usize,
    rng: &mut SimRng,
) -> Option<Drawn> {
    // The first move's scene, from a stream of its own.
    let first_seed = seed
        .wrapping_mul(31)
        .wrapping_add(draw)
        .wrapping_add(0x5e9_0000_0000 + steps as u64);
    let first = if rng.below(4) == 0 {
        RelationScene::sample_region(split, first_seed).ok()?
    } else {
        let relation = *rng.choose(&Relation::ALL[1..]);
        RelationScene::sample(relation, split, first_seed).ok()?
    };
    let mut objects_now = first.objects.clone();
    let mut plan = vec![PlannedMove {
        block: first.pick.id,
        target: first.target_place_position,
    }];
    let first_move = oracle_move(
        find(&objects_now, first.pick.id)?,
        &first.target_place_position,
    );
    objects_now = crate::executor::execute_on(&objects_now, &first_move)
        .ok()?
        .objects;
    let mut goals = vec![match first.region {
        Some(_) => Goal::Test {
            block: first.pick.id,
            test: first.success,
        },
        None => Goal::Relation {
            block: first.pick.id,
            relation: first.relation,
            reference: first.references[0].id,
        },
    }];
    let mut clauses = vec![first.instruction()];
    // Objects a later move must leave alone: the first move's referents.
    let mut fixed: Vec<u32> = first.referents().iter().map(|r| r.id).collect();
    let mut previous = first.pick.id;
    for _ in 1..steps {
        fixed.push(previous);
        let (clause, goal, target, block) = next_clause(&objects_now, previous, &fixed, rng)?;
        let action = oracle_move(find(&objects_now, block)?, &target);
        objects_now = crate::executor::execute_on(&objects_now, &action)
            .ok()?
            .objects;
        plan.push(PlannedMove { block, target });
        goals.push(goal);
        clauses.push(clause);
        previous = block;
    }
    let instruction = join_clauses(&clauses, rng);
    Some(Drawn {
        objects: first.objects,
        instruction,
        goals,
        plan,
        move_limit: steps + 1,
    })
}

/// One later move of a sequence: a block (of a colour no other block has,
/// not among `fixed`) stacked on `previous`, put beside it, or put in an
/// empty bowl of a colour no other bowl has. Returns the clause, its goal,
/// the target of the block's centre and the block.
fn next_clause(
    objects: &[TableObject],
    previous: u32,
    fixed: &[u32],
    rng: &mut SimRng,
) -> Option<(String, Goal, Point3<f64>, u32)> {
    let unique = |o: &TableObject| {
        objects
            .iter()
            .filter(|p| p.kind == o.kind && p.color == o.color)
            .count()
            == 1
    };
    let movers: Vec<&TableObject> = objects
        .iter()
        .filter(|o| o.kind == ObjectKind::Block && !fixed.contains(&o.id) && unique(o))
        .collect();
    let mover = *one_of(&movers, rng)?;
    let it = find(objects, previous)?;
    let name = mover.color.name();
    let clear_of = |t: &Point3<f64>, exempt: &[u32]| {
        objects.iter().filter(|o| !exempt.contains(&o.id)).all(|o| {
            xy_distance(&o.position, t)
                >= BLOCK_SIZE_M / 2.0 + reference_radius_m(o.kind) + TARGET_CLEARANCE_M
        })
    };
    match rng.below(3) {
        0 => {
            let target = Point3::new(it.position.x, it.position.y, it.position.z + BLOCK_SIZE_M);
            Some((
                format!("stack the {name} block on it"),
                Goal::On {
                    block: mover.id,
                    lower: it.id,
                },
                target,
                mover.id,
            ))
        }
        1 => {
            let relation = *rng.choose(&[
                Relation::LeftOf,
                Relation::RightOf,
                Relation::InFrontOf,
                Relation::Behind,
            ]);
            let (xy, _) = relation_target(relation, it)?;
            let target = Point3::new(xy[0], xy[1], BLOCK_SIZE_M / 2.0);
            let ws = WorkspaceBounds::ravens();
            let half = BLOCK_SIZE_M * std::f64::consts::FRAC_1_SQRT_2;
            let inside = ws.x[0] + half <= target.x
                && target.x <= ws.x[1] - half
                && ws.y[0] + half <= target.y
                && target.y <= ws.y[1] - half;
            if !inside || !clear_of(&target, &[mover.id]) {
                return None;
            }
            Some((
                format!("put the {name} block {} it", relation.words()),
                Goal::Relation {
                    block: mover.id,
                    relation,
                    reference: it.id,
                },
                target,
                mover.id,
            ))
        }
        _ => {
            let bowls: Vec<&TableObject> = objects
                .iter()
                .filter(|o| {
                    o.kind == ObjectKind::Bowl
                        && unique(o)
                        && !fixed.contains(&o.id)
                        && objects.iter().all(|b| {
                            b.kind != ObjectKind::Block
                                || xy_distance(&b.position, &o.position)
                                    >= reference_radius_m(ObjectKind::Bowl)
                        })
                })
                .collect();
            let bowl = *one_of(&bowls, rng)?;
            let target = Point3::new(bowl.position.x, bowl.position.y, BLOCK_SIZE_M / 2.0);
            Some((
                format!("put the {name} block in the {} bowl", bowl.color.name()),
                Goal::InBowl {
                    block: mover.id,
                    bowl: bowl.id,
                },
                target,
                mover.id,
            ))
        }
    }
}

/// One of `items`, drawn; `None` when there is none.
fn one_of<'a, T>(items: &'a [T], rng: &mut SimRng) -> Option<&'a T> {
    (!items.is_empty()).then(|| rng.choose(items))
}

/// The clauses joined by sequence words.
fn join_clauses(clauses: &[String], rng: &mut SimRng) -> String {
    match clauses {
        [a, b] => match rng.below(4) {
            0 => format!("{a}, then {b}"),
            1 => format!("{a} and then {b}"),
            2 => format!("{a}. Then {b}"),
            _ => format!("first {a}, then {b}"),
        },
        [a, b, c] => match rng.below(2) {
            0 => format!("first {a}, then {b}, and finally {c}"),
            _ => format!("{a}, then {b}, then {c}"),
        },
        other => other.join(", then "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::executor::execute_on;

    fn run_plan(scene: &TaskScene) -> Vec<TableObject> {
        let mut objects = scene.objects.clone();
        for action in scene.oracle_actions().unwrap() {
            objects = execute_on(&objects, &action).unwrap().objects;
        }
        objects
    }

    #[test]
    fn every_task_samples_a_scene_its_oracle_completes_within_the_limit() {
        for task in Task::ALL {
            for split in [ColorSplit::Seen, ColorSplit::Unseen] {
                for seed in 0..20 {
                    let scene = TaskScene::sample(task, split, seed).unwrap();
                    assert!(
                        scene.plan.len() < scene.move_limit,
                        "{} seed {seed}",
                        task.name()
                    );
                    assert!(
                        scene.succeeded(&run_plan(&scene)),
                        "{} seed {seed}",
                        task.name()
                    );
                    assert!(
                        !scene.succeeded(&scene.objects),
                        "{} seed {seed}",
                        task.name()
                    );
                }
            }
        }
    }

    #[test]
    fn the_reader_reads_every_task_instruction_into_its_steps() {
        for task in Task::ALL {
            for seed in 0..30 {
                let scene = TaskScene::sample(task, ColorSplit::Unseen, seed).unwrap();
                let program = ssr_language::read(&scene.instruction)
                    .unwrap_or_else(|e| panic!("{}: {e}", scene.instruction));
                let expected = match task {
                    Task::BlocksInBowls => 1,
                    _ => scene.plan.len(),
                };
                assert_eq!(program.steps.len(), expected, "{}", scene.instruction);
            }
        }
    }

    #[test]
    fn a_stack_goal_needs_the_block_resting_on_the_one_below() {
        let scene = TaskScene::sample(Task::Stack, ColorSplit::Seen, 3).unwrap();
        let done = run_plan(&scene);
        assert!(scene.succeeded(&done));
        // Lifted off the stack by a block's height, the top block fails.
        let top = scene.plan.last().unwrap().block;
        let lifted: Vec<TableObject> = done
            .iter()
            .map(|o| {
                let mut o = *o;
                if o.id == top {
                    o.position.z += BLOCK_SIZE_M;
                }
                o
            })
            .collect();
        assert!(!scene.succeeded(&lifted));
        assert_eq!(scene.goals_met(&lifted), scene.goals.len() - 1);
    }

    #[test]
    fn one_block_in_two_bowls_counts_once() {
        let blocks = [1, 2];
        let bowls = [3, 4];
        let at = |id: u32, kind: ObjectKind, x: f64| TableObject {
            id,
            kind,
            color: Color::Red,
            position: Point3::new(x, 0.0, 0.02),
            yaw_rad: 0.0,
        };
        let goal = Goal::InDistinctBowls {
            blocks: blocks.to_vec(),
            bowls: bowls.to_vec(),
        };
        // Both blocks near bowl 3 only: one bowl for two blocks fails.
        let crowded = [
            at(1, ObjectKind::Block, 0.50),
            at(2, ObjectKind::Block, 0.53),
            at(3, ObjectKind::Bowl, 0.515),
            at(4, ObjectKind::Bowl, 0.70),
        ];
        assert!(!goal.holds(&crowded));
        let apart = [
            at(1, ObjectKind::Block, 0.50),
            at(2, ObjectKind::Block, 0.70),
            at(3, ObjectKind::Bowl, 0.515),
            at(4, ObjectKind::Bowl, 0.69),
        ];
        assert!(goal.holds(&apart));
    }
}
