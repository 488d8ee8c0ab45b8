//! The oracle demonstrator and a kinematic suction executor.
//!
//! Execution follows Ravens' pick-and-place primitive, without the arm:
//! the suction cup comes down at the pick pose's xy and attaches to the
//! first thing it touches, which must be a block's top face (bowls are fixed
//! and the table is not an object); the held block keeps its offset to the
//! cup, turns by the place yaw minus the pick yaw, and is released onto
//! whatever lies highest under its footprint at the place pose (the table,
//! a bowl's bottom or wall, another block). The poses' z values are ignored:
//! Ravens descends until contact.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use ssr_core::{Action, Error, ObjectKind, Pose, Result};

use crate::objects::{surface_at, TableObject, BLOCK_SIZE_M};
use crate::relations::RelationScene;
use crate::scene::Scene;

/// The success radii of TASK_SPEC: the paper's 0.10 m and CLIPort's 0.05 m.
pub const SUCCESS_RADII_M: [f64; 2] = [0.10, 0.05];

/// What happened when an action was executed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The block the suction cup attached to, if any.
    pub picked: Option<u32>,
    /// True when the picked block is the instruction's X block.
    pub picked_target: bool,
    /// Where the picked block came to rest.
    pub final_position: Option<Point3<f64>>,
    /// xy distance from the X block's final centre to the target (only when
    /// the X block was picked).
    pub distance_m: Option<f64>,
    /// Success at 0.10 m (the paper's criterion).
    pub success_010: bool,
    /// Success at 0.05 m.
    pub success_005: bool,
}

impl Outcome {
    /// Nothing picked: a failure (a pick that missed every block, or an
    /// episode the policy refused).
    pub fn nothing_picked() -> Self {
        Self {
            picked: None,
            picked_target: false,
            final_position: None,
            distance_m: None,
            success_010: false,
            success_005: false,
        }
    }
}

/// The oracle's demonstration: pick the X block at the centre of its top
/// face (yaw 0) and place it so that its centre lands on the target.
pub fn oracle_action(scene: &Scene) -> Result<Action> {
    let block = scene.object(scene.target_block_id).ok_or_else(|| {
        Error::invalid_argument(
            "scene",
            format!("target block {} is not in the scene", scene.target_block_id),
        )
    })?;
    let top = block.position.z + BLOCK_SIZE_M / 2.0;
    let pick = Pose {
        position: Point3::new(block.position.x, block.position.y, top),
        yaw_rad: 0.0,
    };
    let t = scene.target_place_position;
    let place = Pose {
        position: Point3::new(t.x, t.y, t.z + BLOCK_SIZE_M / 2.0),
        yaw_rad: 0.0,
    };
    Ok(Action { pick, place })
}

/// Executes `action` on `scene`, returning the outcome and the objects
/// afterwards (the moved block updated).
pub fn execute(scene: &Scene, action: &Action) -> Result<(Outcome, Vec<TableObject>)> {
    // The middle task scored as the relations family scores it: within
    // 0.10 m of the midpoint.
    RelationScene::from_middle(scene).execute(action)
}

/// What the executor did to a table.
#[derive(Debug, Clone, PartialEq)]
pub struct Executed {
    /// The picked block's id and where its centre came to rest; `None`
    /// when the cup touched no block's top.
    pub picked: Option<(u32, Point3<f64>)>,
    /// The objects afterwards.
    pub objects: Vec<TableObject>,
}

/// The physics of [`execute`] on any table, without scoring. A block
/// released over another block rests on it.
pub fn execute_on(objects: &[TableObject], action: &Action) -> Result<Executed> {
    for (name, pose) in [("pick pose", &action.pick), ("place pose", &action.place)] {
        if !(pose.position.coords.iter().all(|v| v.is_finite()) && pose.yaw_rad.is_finite()) {
            return Err(Error::invalid_argument(
                name,
                format!("must be finite, found {pose:?}"),
            ));
        }
    }
    let mut objects = objects.to_vec();
    let (px, py) = (action.pick.position.x, action.pick.position.y);
    let touched = surface_at(&objects, px, py);
    let picked = match touched.object {
        Some(id) if touched.block_top => Some(id),
        _ => None,
    };
    let Some(id) = picked else {
        return Ok(Executed {
            picked: None,
            objects,
        });
    };
    let index = objects.iter().position(|o| o.id == id).ok_or_else(|| {
        Error::invalid_argument(
            "scene",
            format!("picked object {id} is not in the scene's object list"),
        )
    })?;
    let held = objects[index];
    // The block turns with the cup; its offset to the cup turns with it.
    let turn = action.place.yaw_rad - action.pick.yaw_rad;
    let (s, c) = turn.sin_cos();
    let (ox, oy) = (held.position.x - px, held.position.y - py);
    let mut moved = TableObject {
        position: Point3::new(
            action.place.position.x + c * ox - s * oy,
            action.place.position.y + s * ox + c * oy,
            0.0,
        ),
        yaw_rad: held.yaw_rad + turn,
        ..held
    };
    let others: Vec<&TableObject> = objects.iter().filter(|o| o.id != id).collect();
    moved.position.z = support_height(&others, &moved) + BLOCK_SIZE_M / 2.0;
    objects[index] = moved;
    Ok(Executed {
        picked: Some((id, moved.position)),
        objects,
    })
}

/// The height at which a released block comes to rest: the highest surface
/// under its footprint (sampled on a 5 x 5 grid over the block's square).
fn support_height(others: &[&TableObject], block: &TableObject) -> f64 {
    debug_assert_eq!(block.kind, ObjectKind::Block);
    let (s, c) = block.yaw_rad.sin_cos();
    let h = BLOCK_SIZE_M / 2.0;
    let mut best: f64 = 0.0;
    for i in 0..5 {
        for j in 0..5 {
            let (u, v) = (-h + h * 0.5 * i as f64, -h + h * 0.5 * j as f64);
            let (x, y) = (
                block.position.x + c * u - s * v,
                block.position.y + s * u + c * v,
            );
            best = best.max(surface_at(others.iter().copied(), x, y).height_m);
        }
    }
    best
}

/// The suction action that takes `block` at its top face's centre and
/// releases it with its centre over `target` (the cup a block's half
/// height above it), turned by `turn` radians.
pub(crate) fn top_to_top(block: &TableObject, target: &Point3<f64>, turn: f64) -> Action {
    let up = nalgebra::Vector3::new(0.0, 0.0, BLOCK_SIZE_M / 2.0);
    Action {
        pick: Pose {
            position: block.position + up,
            yaw_rad: 0.0,
        },
        place: Pose {
            position: target + up,
            yaw_rad: turn,
        },
    }
}
