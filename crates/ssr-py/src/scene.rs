//! `ssr.Scene`: the tabletop simulator from Python: sample a scene, render
//! it through the Ravens cameras, and score a decision by executing it.

use std::path::PathBuf;

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use ssr_core::HeightmapGrid;
use ssr_geometry::episode::camera_entry_json;
use ssr_geometry::Camera;
use ssr_tabletop::{
    render_cameras, ColorSplit, EpisodeSet, Partition, RelationScene, TEST_EPISODES,
};

use crate::arrays::{float_array, rgb_array};
use crate::decision::{py_bool, Decision, Pose};
use crate::errors::{invalid, OrPyErr};

/// The colour split named `name`.
pub(crate) fn split_of(name: &str) -> PyResult<ColorSplit> {
    match name {
        "seen" => Ok(ColorSplit::Seen),
        "unseen" => Ok(ColorSplit::Unseen),
        other => Err(invalid(format!(
            "`split` must be \"seen\" or \"unseen\", found {other:?}"
        ))),
    }
}

/// `objects` rendered through the Ravens rig's three RGB-D cameras, as the
/// keyword arguments of `Cascade.decide`: `colors`, `depths`, `cameras`.
pub(crate) fn cameras_dict<'py>(
    py: Python<'py>,
    objects: &[ssr_tabletop::TableObject],
) -> PyResult<Bound<'py, PyDict>> {
    let cameras = Camera::ravens_rig();
    let views = py.detach(|| render_cameras(objects, &cameras));
    let (colors, depths, entries) = (PyList::empty(py), PyList::empty(py), PyList::empty(py));
    let loads = py.import("json")?.getattr("loads")?;
    for (i, (view, camera)) in views.iter().zip(&cameras).enumerate() {
        colors.append(rgb_array(py, &view.frame.color)?)?;
        depths.append(float_array(py, &view.frame.depth)?)?;
        entries.append(loads.call1((camera_entry_json(&format!("cam{i}"), camera),))?)?;
    }
    let out = PyDict::new(py);
    out.set_item("colors", colors)?;
    out.set_item("depths", depths)?;
    out.set_item("cameras", entries)?;
    Ok(out)
}

/// A scene of the task: six blocks and six bowls on the table, an
/// instruction, and its ground truth. A pure function of (split, seed)
/// and its task: the middle relation (the paper's), another relation of
/// the relations family, or a held-out composition.
#[pyclass(module = "ssr", frozen)]
pub struct Scene {
    set: EpisodeSet,
    scene: RelationScene,
}

/// What executing a decision in the simulator gave.
#[pyclass(module = "ssr", frozen, get_all)]
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Success: the instruction's block picked and released where its
    /// task's test asks (the middle task: within 0.10 m of its target, the
    /// paper's criterion).
    pub success: bool,
    /// The same within 0.05 m.
    pub success_005: bool,
    /// The id of the block the suction cup attached to, if any.
    pub picked: Option<u32>,
    /// True when that block is the instruction's block.
    pub picked_target: bool,
    /// Its xy distance to the target after release, metres.
    pub distance_m: Option<f64>,
    /// Where it came to rest, metres.
    pub final_position: Option<(f64, f64, f64)>,
}

#[pymethods]
impl Outcome {
    fn __repr__(&self) -> String {
        format!(
            "Outcome(success={}, distance_m={}, picked={}, picked_target={})",
            py_bool(self.success),
            self.distance_m
                .map_or("None".to_string(), |d| format!("{d:.4}")),
            self.picked.map_or("None".to_string(), |id| id.to_string()),
            py_bool(self.picked_target)
        )
    }
}

#[pymethods]
impl Scene {
    /// The scene of `seed` drawn from `split` (`"seen"` or `"unseen"`), of
    /// `task` (`"middle"`, the default, `"in"`, `"on"`, `"left-of"`,
    /// `"right-of"`, `"in-front-of"`, `"behind"`) or of a held-out
    /// `composition` (`"nearest-pick"`, `"behind-block"`). Seeds from
    /// 2,000,000,000 on are the test set (see `Scene.test`).
    #[staticmethod]
    #[pyo3(signature = (split, seed, task = None, composition = None))]
    fn sample(
        split: &str,
        seed: u64,
        task: Option<&str>,
        composition: Option<&str>,
    ) -> PyResult<Self> {
        let set = EpisodeSet::from_names(task, composition).py_err()?;
        let scene = set.scene(split_of(split)?, seed).py_err()?;
        Ok(Self { set, scene })
    }

    /// Test episode `index` of `split` (and `task` or `composition`): the
    /// paper's test set is indices 0 to 99.
    #[staticmethod]
    #[pyo3(signature = (split, index, task = None, composition = None))]
    fn test(
        split: &str,
        index: u64,
        task: Option<&str>,
        composition: Option<&str>,
    ) -> PyResult<Self> {
        Self::sample(
            split,
            Partition::Test.first_seed() + index,
            task,
            composition,
        )
    }

    /// The number of test episodes in the paper's protocol.
    #[classattr]
    const TEST_EPISODES: usize = TEST_EPISODES;

    /// `"seen"` or `"unseen"`.
    #[getter]
    fn split(&self) -> &'static str {
        self.scene.split.name()
    }

    /// The seed it was drawn with.
    #[getter]
    fn seed(&self) -> u64 {
        self.scene.seed
    }

    /// The task: `"middle"`, another relation's name, or the held-out
    /// composition's.
    #[getter]
    fn task(&self) -> &'static str {
        self.set.name()
    }

    /// The instruction, in its relation's canonical wording (the middle
    /// task's: the paper's template).
    #[getter]
    fn instruction(&self) -> String {
        self.scene.instruction()
    }

    /// The instruction in each wording family of the relations family:
    /// `(family, text)` pairs (for the middle task, the canonical wording
    /// in each).
    fn wordings(&self) -> Vec<(&'static str, String)> {
        self.scene.wordings()
    }

    /// The task's success test with its numbers, as the episode labels
    /// state it (for example `{"kind": "radius", "radius": 0.05}`).
    fn success_test<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?
            .getattr("loads")?
            .call1((self.scene.success.to_json().to_string(),))
    }

    /// Where the instruction's block should end up, `(x, y, z)` metres.
    #[getter]
    fn target_place_position(&self) -> (f64, f64, f64) {
        let p = self.scene.target_place_position;
        (p.x, p.y, p.z)
    }

    /// The twelve objects: dicts with `id`, `kind`, `color`, `position`,
    /// `yaw` and `roles` (`"pick"`, `"place"` and / or `"anchor"`).
    #[getter]
    fn objects<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for o in &self.scene.objects {
            let d = PyDict::new(py);
            d.set_item("id", o.id)?;
            d.set_item("kind", o.kind.noun())?;
            d.set_item("color", o.color.name())?;
            d.set_item("position", (o.position.x, o.position.y, o.position.z))?;
            d.set_item("yaw", o.yaw_rad)?;
            d.set_item("roles", self.scene.roles(o.id))?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// Renders the scene through the Ravens rig's three RGB-D cameras: a
    /// dict with `colors` (uint8, H x W x 3 each), `depths` (float32
    /// metres, H x W each) and `cameras` (dicts of the episode format), the
    /// keyword arguments of `Cascade.decide`.
    fn render_cameras<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        cameras_dict(py, &self.scene.objects)
    }

    /// The direct top-down render: heights above the table in metres,
    /// `float32` of the Ravens heightmap's shape (320, 160).
    fn topdown_heightmap<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let grid = HeightmapGrid::ravens();
        let top = ssr_tabletop::render_topdown(&self.scene.objects, &grid);
        float_array(py, top.heightmap.height())
    }

    /// Writes the scene, rendered through the three cameras, as an episode
    /// folder of the external episode format (labels in `episode.json`),
    /// atomically. Fails if `path` exists.
    fn write_episode(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| {
            self.set
                .episode(
                    self.scene.split,
                    self.scene.seed,
                    &Camera::ravens_rig(),
                    HeightmapGrid::ravens(),
                )?
                .write(&path)
        })
        .py_err()
    }

    /// The oracle's demonstration: `(pick, place)` poses that succeed.
    fn oracle(&self) -> PyResult<(Pose, Pose)> {
        let action = self.scene.oracle_action().py_err()?;
        Ok((action.pick.into(), action.place.into()))
    }

    /// Executes a decision (a `Decision`, or a `(pick, place)` pair of
    /// `Pose`s) with the suction executor (a block released over a block
    /// rests on it) and scores it by the task's success test.
    fn execute(&self, decision: &Bound<'_, PyAny>) -> PyResult<Outcome> {
        let action = if let Ok(d) = decision.cast::<Decision>() {
            d.get().action()?
        } else if let Ok((pick, place)) = decision.extract::<(Pose, Pose)>() {
            ssr_core::Action {
                pick: pick.into(),
                place: place.into(),
            }
        } else {
            return Err(invalid(
                "`decision` must be an ssr.Decision or a (pick, place) pair of ssr.Pose",
            ));
        };
        let (outcome, _) = self.scene.execute(&action).py_err()?;
        Ok(Outcome {
            success: outcome.success_010,
            success_005: outcome.success_005,
            picked: outcome.picked,
            picked_target: outcome.picked_target,
            distance_m: outcome.distance_m,
            final_position: outcome.final_position.map(|p| (p.x, p.y, p.z)),
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene(task={:?}, split={:?}, seed={}, instruction={:?})",
            self.task(),
            self.split(),
            self.scene.seed,
            self.scene.instruction()
        )
    }
}
