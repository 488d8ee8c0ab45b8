//! The tabletop task simulator: the paper's "middle" task on the Ravens
//! geometry, fast enough that data is never the bottleneck.
//!
//! - [`Scene::sample`]: a pure function of (colour split, seed) that obeys
//!   every rule of the task spec (counts, colours, footprints, the 0.04 m
//!   unambiguity margin) and carries its labels;
//! - [`render_topdown`] (the fast path) and [`render_camera`] (the three
//!   RealSense cameras, fused by `ssr-geometry`), which agree;
//! - [`oracle_action`] and the kinematic suction executor [`execute`];
//! - [`RelationScene`]: the relations family (in, on, left of, right of,
//!   in front of, behind, and the middle task itself), with referents named
//!   by colour, direction and distance, and a success test per episode;
//! - [`ProceduralDataset`] over split-safe [`SeedRange`]s, and
//!   [`write_episodes`] for datasets on disk in the external episode format.
//!
//! ```
//! use ssr_tabletop::{execute, oracle_action, render_topdown, ColorSplit, Scene};
//! use ssr_core::HeightmapGrid;
//!
//! # fn main() -> ssr_core::Result<()> {
//! let scene = Scene::sample(ColorSplit::Seen, 7)?;
//! println!("{}", scene.instruction());
//! let topdown = render_topdown(&scene.objects, &HeightmapGrid::ravens());
//! assert_eq!(topdown.heightmap.grid().shape(), (320, 160));
//! let (outcome, _) = execute(&scene, &oracle_action(&scene)?)?;
//! assert!(outcome.success_005);
//! # Ok(()) }
//! ```

#![warn(missing_docs)]

pub mod dataset;
pub mod disk;
pub mod evaluate;
pub mod executor;
pub mod labels;
pub mod objects;
pub mod palette;
pub mod randomize;
pub mod relations;
pub mod render;
pub mod rng;
pub mod scene;
pub mod surroundings;
pub mod task_loop;
pub mod tasks;
pub mod view;

pub use dataset::{
    Partition, ProceduralDataset, Sample, SeedRange, MUST_REFUSE_FIRST_SEED, TEST_EPISODES,
};
pub use disk::{
    relation_episode, scene_episode, task_episode, write_episodes, write_set_episodes, EpisodeSet,
    Shard, WriteSummary,
};
pub use evaluate::{
    observe, observe_perturbed, observe_set_perturbed, run_episodes, run_perturbed_episodes,
    run_set_episodes, run_set_perturbed_episodes, EpisodeOutcome, EpisodeReport,
};
pub use executor::{execute, execute_on, oracle_action, Executed, Outcome, SUCCESS_RADII_M};
pub use labels::{ground_truth_objects, relation_ground_truth_objects};
pub use objects::{surface_at, BowlShape, TableObject, BLOCK_SIZE_M, BOWL};
pub use palette::{Color, ColorSplit};
pub use randomize::{
    draw_perturbations, parse_perturbations, perturb_topdown_colors, random_perturbations,
    render_cameras_perturbed, render_perturbed, Perturbation,
};
pub use relations::{
    ordinal_word, Composition, Form, Referent, Region, Relation, RelationScene, SuccessTest,
    RELATION_WORDINGS,
};
pub use render::{
    fuse_object_ids, render_camera, render_camera_lit, render_cameras, render_cameras_lit,
    render_topdown, CameraView, Light, TopDown,
};
pub use rng::SimRng;
pub use scene::{Direction, InstructionSlots, Paraphrase, Scene, UNAMBIGUITY_MARGIN_M};
pub use task_loop::{
    observe_table, run_task_episode, run_task_episodes, PlanReplay, TaskEpisode, TaskReport,
};
pub use tasks::{Goal, PlannedMove, Task, TaskScene};
pub use view::render_view;
